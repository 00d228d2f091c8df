"""``alignlab run SCENARIO``: one run, or a Monte Carlo over the sensor errors, optionally logged to MCAP."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from alignlab.envs.cli.output import EXIT_EXPECT, EXIT_OK, dumps, output_file, progress_bar, run_with_progress
from alignlab.envs.run.frames import FRAMES, convert_result
from alignlab.envs.run.montecarlo import draw_run, import_ray, run_monte_carlo
from alignlab.envs.run.pipeline import pipelined_truth
from alignlab.envs.run.runner import Run
from alignlab.envs.run.score import expect_block, verdict_lines
from alignlab.envs.scenario.schema import Scenario, load_scenario
from alignlab.models.errors import ConfigError, PhysicsGuardError

FRAME_NAMES = tuple(FRAMES)


def configure(r: argparse.ArgumentParser) -> None:
    """The options of ``alignlab run`` and its handler."""
    r.add_argument("scenario", help="scenario TOML file, or a built-in scenario name")
    r.add_argument("--seed", type=int, default=None, help="override the scenario seed")
    r.add_argument("--runs", type=int, default=1, help="Monte Carlo runs over sensor errors (truth reused)")
    r.add_argument("--run", type=int, default=None, metavar="K",
                   help="run draw K of a Monte Carlo alone (bit-identical to draw K of --runs N)")
    r.add_argument("--jobs", type=int, default=1,
                   help="local worker processes for --runs; with a single run, 2 or more simulate the vehicle on a "
                        "process of its own while this one runs the sensors and the strategy (the same result)")
    r.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="where --runs execute: local processes, or a Ray cluster (optional extra alignlab[ray])")
    r.add_argument("--address", default=None, help="Ray cluster address host:port (default: RAY_ADDRESS, else local)")
    r.add_argument("--vary-disturbances", action="store_true",
                   help="Monte Carlo also over the vehicle disturbances (one physics run per draw, no truth reuse)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key (dotted path, TOML value); repeatable")
    r.add_argument("--log", default=None, metavar="PATH.mcap", help="record the run to an MCAP file")
    r.add_argument("--start-time", default=None, metavar="ISO-8601",
                   help="with --log: the wall-clock time of simulated t = 0 in the log (e.g. 2026-06-01T08:00:00Z; "
                        "default: the scenario's site.date at 00:00 UTC)")
    r.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    r.add_argument("--frame", choices=FRAME_NAMES, default="nwu",
                   help="navigation convention of the printed angles and vectors: nwu (North-West-Up, body FLU; "
                        "the default), ned (North-East-Down, body FRD), enu (East-North-Up, body FLU, ROS); "
                        "the JSON says which under \"frame\" (the log stays NWU)")
    r.set_defaults(func=cmd_run)


def cmd_run(args: argparse.Namespace) -> int:
    """``alignlab run``: the result on stdout; exit 1 if an ``[expect]`` check failed or the vehicle
    tripped the physics guard (one line on stderr naming the time and the cause)."""
    try:
        return _cmd_run(args)
    except PhysicsGuardError as e:
        print(f"alignlab run: {e}", file=sys.stderr)
        return EXIT_EXPECT


def _cmd_run(args: argparse.Namespace) -> int:
    sc = load_scenario(args.scenario, args.set, args.seed)
    if args.runs < 1:
        raise ConfigError(f"--runs must be >= 1, got {args.runs}", key="--runs")
    if args.jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {args.jobs}", key="--jobs")
    if args.run is not None and args.run < 0:
        raise ConfigError(f"--run must be >= 0, got {args.run}", key="--run")
    if args.run is not None and args.runs > 1:
        raise ConfigError("--run K runs one draw of a Monte Carlo; use it without --runs", key="--run")
    if args.log and args.runs > 1:
        raise ConfigError("--log records a single run; use it without --runs", key="--log")
    start_ns = log_start_ns(sc, args.start_time)
    log_path = output_file(args.log, "--log") if args.log else None
    if args.backend == "ray":
        import_ray()
    if args.runs > 1:
        bar = progress_bar(args.runs, "runs", sc.name)
        try:
            res = run_monte_carlo(sc, args.runs, jobs=args.jobs, progress=bar.update, backend=args.backend,
                                  address=args.address, vary_disturbances=args.vary_disturbances)
        finally:
            bar.close()
    elif log_path is not None:
        res = run_with_progress(sc, lambda progress: _run_logged(sc, log_path, progress, args.run,
                                                                 args.vary_disturbances, start_ns, args.jobs))
    elif args.run is not None:
        res = run_with_progress(sc, lambda progress: draw_run(sc, args.run, args.vary_disturbances).run(progress),
                                desc=f"{sc.name} draw {args.run}")
    else:
        # --jobs 2+: the vehicle on a second process (envs/run/pipeline.py), the same bytes
        res = run_with_progress(sc, lambda progress: Run(sc, truth=pipelined_truth(sc) if args.jobs > 1 else None)
                                .run(progress))
    res.update(expect_block(sc, res))
    filled = preset_filled(sc)
    if filled and isinstance(res.get("sensors", {}).get("gnss"), dict):
        res["sensors"]["gnss"]["preset_filled"] = filled
    fails = res.get("expect", {}).get("failures", [])
    for w in res["final"].get("warnings") or ():  # the strategy's own warnings (final.warnings), one line each
        print(f"alignlab run: warning: {w}", file=sys.stderr)
    res = convert_result(res, args.frame)
    if args.json:
        print(dumps(res))
    else:
        print(human_summary(res))
        for line in fails:
            print(f"  EXPECTATION FAILED: {line}")
    return EXIT_EXPECT if fails or res.get("monte_carlo", {}).get("guard_tripped") else EXIT_OK


def preset_filled(sc: Scenario) -> dict:
    """The ``[gnss]`` keys its ``preset`` filled because the file did not set them (``{"preset", "keys": {...}}``),
    or {} without ``[gnss]``: what ``run`` says in its summary (a preset fills only what is not set)."""
    from alignlab.models.sensors.config import GNSS_PRESETS

    table = sc.raw.get("gnss")
    if not isinstance(table, dict):
        return {}
    preset = table.get("preset", "sps")
    keys = {k: v for k, v in GNSS_PRESETS.get(preset, {}).items() if k not in table}
    return {"preset": preset, "keys": keys} if keys else {}


def log_start_ns(sc: Scenario, start_time: str | None) -> int:
    """The log time (ns since the epoch) of simulated t = 0: ``--start-time`` (ISO 8601; UTC when it
    names no zone), else the scenario's ``site.date`` at 00:00 UTC."""
    import datetime as dt

    from alignlab.envs.records.logtime import start_time_ns_of

    if start_time is None:
        return start_time_ns_of(sc.site.date)
    try:
        when = dt.datetime.fromisoformat(start_time.replace("Z", "+00:00"))
    except ValueError:
        raise ConfigError(f"--start-time {start_time!r}: not an ISO 8601 date-time (e.g. 2026-06-01T08:00:00Z)",
                          key="--start-time") from None
    if when.year < 1970:
        raise ConfigError(f"--start-time {start_time!r}: must be after 1970-01-01", key="--start-time")
    return start_time_ns_of(when)


def _run_logged(sc: Scenario, log_path: Path, progress, draw: int | None = None, vary: bool = False,
                start_ns: int | None = None, jobs: int = 1) -> dict:
    from importlib.metadata import version

    from alignlab.envs.records.logtime import start_time_ns_of
    from alignlab.envs.records.writer import RunRecorder  # only with --log (start-up: mcap)

    log_path.parent.mkdir(parents=True, exist_ok=True)
    # a draw of a Monte Carlo says which (``rerun`` runs the same draw); a plain run's log is unchanged
    draw_meta = None if draw is None else {"run_index": draw, "truth_reuse": not vary}
    with RunRecorder(log_path, scenario_toml=sc.to_toml(), scenario_name=sc.name, seed=sc.seed,
                     version=version("alignlab"), origin=(sc.lat_rad, sc.lon_rad, sc.site.height_m),
                     run_metadata=draw_meta,
                     start_time_ns=start_time_ns_of(sc.site.date) if start_ns is None else start_ns) as rec:
        if draw is not None:
            run = draw_run(sc, draw, vary, recorder=rec)
        else:
            run = Run(sc, truth=pipelined_truth(sc) if jobs > 1 else None, recorder=rec)
        res = run.run(progress)
        res.update(expect_block(sc, res))
        rec.result(res)
    return res


def _fmt(v, nd=4, spec: str = "") -> str:
    return "n/a" if v is None else f"{v:{spec}.{nd}f}"


def _col(v, width: int, sign: bool = False) -> str:
    """A number right-aligned in ``width`` characters (4 decimals, a sign when ``sign``); n/a likewise."""
    return f"{_fmt(v, 4, '+' if sign else ''):>{width}}"


def human_summary(res: dict) -> str:
    """A run result as text (``alignlab run`` and ``demo`` without ``--json``)."""
    f = res["final"]
    lines = [f"scenario {res['scenario']}  seed {res['seed']}  method {res['method']}  t = {f['t_s']:.1f} s"]
    frame = res.get("frame")
    if frame and frame.get("name") != "nwu":
        lines.append(f"  frame {frame['name']} ({frame['navigation']}, body {frame['body']}): {frame['angles']}")
    # fixed-width, right-aligned columns: the decimal points of the three angles line up
    for k in ("heading", "roll", "pitch"):
        lines.append(f"  {k:8s} {_col(f.get(k + '_deg'), 9)} deg   error {_col(f[k + '_error_deg'], 9, True)} deg   "
                     f"sigma {_col(f[k + '_sigma_deg'], 8)} deg")
    if f.get("velocity_error_mps") is not None:
        lines.append(f"  {'velocity':8s} error {_col(f['velocity_error_mps'], 9)} m/s")
    if f.get("position_error_m") is not None:
        lines.append(f"  {'position':8s} error {_col(f['position_error_m'], 9)} m")
    lines += verdict_lines(f)
    filled = (res.get("sensors", {}).get("gnss") or {}).get("preset_filled")
    if filled:
        keys = ", ".join(f"{k} = {v:g}" for k, v in filled["keys"].items())
        lines.append(f"  gnss: preset {filled['preset']!r} filled the keys not set: {keys}")
    if "stats" in res:
        s = res["stats"]
        lines.append(f"  Monte Carlo: {s['runs']} runs")
        for k in ("heading_error_deg", "roll_error_deg", "pitch_error_deg"):
            if s.get(k):
                lines.append(f"    {k:20s} mean {s[k]['mean']:+9.4f}  std {s[k]['std']:8.4f}  rms {s[k]['rms']:8.4f}")
        if s.get("heading_within_3sigma_fraction") is not None:
            lines.append(f"    |heading error| <= 3 sigma in {100 * s['heading_within_3sigma_fraction']:.0f}% of runs")
        failed = res.get("monte_carlo", {}).get("failed_draws")
        if failed:
            lines.append(f"    draws that failed [expect] or are invalid: {', '.join(str(d['run']) for d in failed)} "
                         f"(reproduce one with --run K)")
        tripped = res.get("monte_carlo", {}).get("guard_tripped")
        if tripped:
            lines.append(f"    draws that tripped the physics guard (not scored): {len(tripped)}")
            lines += [f"      draw {g['run']}: {g['message']}" for g in tripped]
    return "\n".join(lines)
