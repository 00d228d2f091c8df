"""``alignlab bench``: speed and memory figures, as ratios measured in the same run (:mod:`alignlab.envs.tools.bench`)."""

from __future__ import annotations

import argparse
import json
import sys

from alignlab.envs.cli.output import EXIT_BAD_INPUT, EXIT_OK
from alignlab.envs.tools.bench import drive, measure, monte_carlo, monte_carlo_vary, peak_memory_mib
from alignlab.envs.tools.population import main_population


def configure(b: argparse.ArgumentParser) -> None:
    """The options of ``alignlab bench`` and its handler."""
    b.add_argument("--scenario", default="car-drive-free-inertial", help="scenario file or built-in name")
    b.add_argument("--duration-s", type=float, default=600.0, help="simulated seconds of the timed run")
    b.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key (dotted path, TOML value); repeatable")
    b.add_argument("--sensors", action="store_true", help="also run with every aiding sensor (cost ratio)")
    b.add_argument("--log", action="store_true", help="also run with an MCAP log (cost ratio, bytes/s)")
    b.add_argument("--hour", action="store_true", help="also measure the peak memory of a one-hour run")
    b.add_argument("--mc-runs", type=int, default=None, metavar="N",
                   help="instead: a Monte Carlo of N runs of the 600 s parked car against one run")
    b.add_argument("--ray", action="store_true", help="with --mc-runs: also on a local 2-CPU Ray instance")
    b.add_argument("--vary-disturbances", action="store_true",
                   help="with --mc-runs: draws over the vehicle disturbances of the idling car (one physics run "
                        "each), on 1 and on --jobs workers (wall-time ratio, identical statistics)")
    b.add_argument("--population", type=int, default=None, metavar="N",
                   help="instead: run N members of the random population of valid scenarios and report, per "
                        "strategy, refused / invalid / valid, normalised RMS, share within 3 sigma, crashes, lock-outs")
    b.add_argument("--seed", type=int, default=1, help="with --population: the population's seed")
    b.add_argument("--jobs", type=int, default=2, help="with --population or --mc-runs --vary-disturbances: local worker processes (>= 1)")
    b.add_argument("--drive", action="store_true",
                   help="instead: the 1800 s car drive (100 Hz IMU, 10 Hz GNSS, gnss-inmotion) with the fast and "
                        "the default physics in the same run, and their truth error against the 4 kHz reference")
    b.add_argument("--truth-s", type=float, default=300.0, help="with --drive: seconds of the truth-error comparison")
    b.add_argument("--physics", action="append", choices=("fast", "default", "converged"), default=None,
                   help="with --drive: the profiles to run (default: fast and default)")
    b.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    b.set_defaults(func=cmd_bench)


def cmd_bench(args: argparse.Namespace) -> int:
    """The figures as text, or one JSON object with ``--json``; progress on stderr."""
    for flag, n in (("--population", args.population), ("--mc-runs", args.mc_runs), ("--jobs", args.jobs)):
        if n is not None and n < 1:  # 0 would quietly run the default benchmark instead
            print(f"alignlab bench: {flag} must be >= 1, got {n}", file=sys.stderr)
            return EXIT_BAD_INPUT
    if args.population:
        return main_population(args.population, args.seed, args.jobs, args.json)
    if args.drive:
        return _print_drive(args)
    if args.mc_runs and args.vary_disturbances:
        print(f"alignlab bench: {args.mc_runs} disturbance draws on 1 and {args.jobs} workers ...", file=sys.stderr)
        mv = monte_carlo_vary(args.mc_runs, duration_s=args.duration_s, jobs=args.jobs)
        if args.json:
            print(json.dumps(mv))
            return EXIT_OK
        print(f"Monte Carlo over disturbances  {mv['runs']} draws of {mv['scenario']} ({mv['simulated_s']:g} s): "
              f"1 worker {mv['jobs_1_s']:.1f} s, {args.jobs} workers {mv[f'jobs_{args.jobs}_s']:.1f} s = "
              f"{mv['ratio']:.2f}x; identical statistics: {mv['identical_stats']}")
        return EXIT_OK
    if args.mc_runs:
        print(f"alignlab bench: Monte Carlo of {args.mc_runs} runs ...", file=sys.stderr)
        mc = monte_carlo(args.mc_runs, ray=args.ray)
        if args.json:
            print(json.dumps(mc))
            return EXIT_OK
        print(f"Monte Carlo              {mc['runs']} runs of {mc['scenario']} ({mc['simulated_s']:g} s), "
              f"one run {mc['single_run_s']:.2f} s")
        for b in ("local", "ray"):
            if b in mc:
                print(f"  {b:5s} (2 workers)      {mc[b]['wall_s']:.1f} s = {mc[b]['ratio_to_single_run']:.1f}x one run, "
                      f"{mc[b]['runs_per_minute']:.0f} runs/min")
        if "identical_stats" in mc:
            print(f"  identical statistics on both backends: {mc['identical_stats']}")
        return EXIT_OK
    print(f"alignlab bench: {args.scenario}, {args.duration_s:g} s simulated ...", file=sys.stderr)
    fig = measure(args.duration_s, args.set, args.scenario, sensors=args.sensors, log=args.log)
    fig["peak_memory_mib"] = {f"{args.duration_s:g}s": peak_memory_mib(args.duration_s, args.scenario)}
    if args.hour:
        print("alignlab bench: one-hour run for peak memory ...", file=sys.stderr)
        fig["peak_memory_mib"]["3600s"] = peak_memory_mib(3600.0, args.scenario)
    if args.json:
        print(json.dumps(fig))
        return EXIT_OK
    st = fig["stages_s"]
    print(f"scenario                 {fig['scenario']} ({fig['vehicle']}, {fig['method']}, {fig['simulated_s']:g} s "
          f"simulated, {fig['physics_hz']:g} Hz physics, {fig['imu_rate_hz']:g} Hz IMU)")
    print(f"wall time                {fig['wall_s']:.2f} s   ({fig['realtime_factor']:.0f}x real time)")
    print(f"raw MuJoCo stepping      {fig['raw_mujoco_s']:.2f} s   (same model, same {fig['physics_steps']} steps)")
    print(f"whole run / raw physics  {fig['ratio_run_to_raw']:.2f}")
    print(f"physics stage / raw      {fig['ratio_physics_stage_to_raw']:.2f}")
    print(f"IMU synthesis + strategy / raw physics  {fig['ratio_imu_and_strapdown_to_raw']:.3f}")
    print(f"estimator alone          {fig['estimator_realtime_factor']:.0f}x real time; shares of the run: "
          f"physics {100 * fig['stage_shares']['physics']:.0f}%, estimator {100 * fig['stage_shares']['estimator']:.0f}%")
    print(f"stages (s)               physics {st['physics']:.2f}, IMU synthesis {st['imu_synthesis']:.2f}, "
          f"strategy {st['strategy']:.2f}, sensors {st['sensors']:.2f}, record {st['record']:.2f}")
    if "with_all_sensors" in fig:
        w = fig["with_all_sensors"]
        print(f"with all sensors         {w['wall_s']:.2f} s, {w['ratio_to_base']:.3f}x the run without "
              f"({', '.join(w['sensors'])}; sensor stage {w['sensor_stage_s']:.2f} s)")
    if "with_log" in fig:
        w = fig["with_log"]
        print(f"with an MCAP log         {w['wall_s']:.2f} s, {w['ratio_to_base']:.3f}x the run without; "
              f"{w['bytes_per_simulated_s'] / 1000:.1f} kB per simulated second")
    for k, v in fig["peak_memory_mib"].items():
        print(f"peak memory ({k} run)    {v:.0f} MiB")
    return EXIT_OK


def _print_drive(args: argparse.Namespace) -> int:
    dur = args.duration_s if args.duration_s != 600.0 else 1800.0
    profiles = tuple(args.physics or ("fast", "default"))
    print(f"alignlab bench: the {dur:g} s drive with the {', '.join(profiles)} physics ...", file=sys.stderr)
    fig = drive(dur, args.truth_s, profiles, args.set)
    if args.json:
        print(json.dumps(fig))
        return EXIT_OK
    print(f"drive                    {fig['scenario']} plan of 8 laps, {fig['simulated_s']:g} s, 100 Hz IMU, 10 Hz GNSS")
    print("simulated s per wall s   whole run   raw physics  physics stage  IMU+GNSS synth  estimator  "
          "run/raw  (IMU+est)/raw")
    for p, f in fig["profiles"].items():
        r = f["realtime"]
        print(f"  {p:9s} {f['physics_hz']:5.0f} Hz   {r['whole_run']:8.1f}x  {r['raw_physics']:10.1f}x  "
              f"{r['physics_stage']:12.1f}x  {r['imu_gnss_synthesis']:13.0f}x  {r['estimator']:8.0f}x  "
              f"{f['ratio_run_to_raw']:6.2f}  {f['ratio_imu_and_strapdown_to_raw']:8.3f}")
        two = f.get("two_processes")
        if two:
            same = "same result" if two["same_result"] else "RESULT DIFFERS"
            print(f"    2 processes          {two['whole_run']:8.1f}x  (the truth on a second process, "
                  f"alignlab run --jobs 2; {same})    {two['ratio_run_to_raw']:6.2f}")
    for k, v in fig.items():
        if k.startswith("speedup_over_"):
            print(f"whole run speed-up       {v:.2f}x over {k[len('speedup_over_'):]} (same run)")
    if "truth_s" in fig:
        print(f"truth error against the converged 4 kHz reference, first {fig['truth_s']:g} s (max; IMU increments RMS "
              "per interval / navigation-grade noise):")
        for p, f in fig["profiles"].items():
            e = f.get("truth_error")
            if e:
                print(f"  {p:9s} position {e['position_m']:.2e} m, velocity {e['velocity_mps']:.2e} m/s, attitude "
                      f"{e['attitude_deg']:.2e} deg, dtheta {e['dtheta_per_nav_noise']:.2f}, dv {e['dv_per_nav_noise']:.2f}")
    return EXIT_OK
