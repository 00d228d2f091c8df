"""``alignlab bench``: speed and memory figures, as ratios measured in the same run.

The reference is raw MuJoCo stepping of the same vehicle model (constant
controls, no driver, no data extraction) for the same number of physics steps.
The default scenario is the 600 s car drive (``car-drive-free-inertial``:
accelerations, turns, a slope, engine vibration, 200 Hz IMU), run through the
one runner with the wall time of each stage: physics (MuJoCo + driver +
kinematics), IMU synthesis (ideal increments from the truth + the IMU error
model), strategy (the estimator), aiding sensors and recording.

Optional comparisons, each measured in the same process right after the main run:

* ``--sensors``: the same run with every aiding sensor the vehicle allows
  (GNSS, dual antenna, odometer, magnetometer), as a ratio of wall times;
* ``--log``: the same run recorded to MCAP (ratio of wall times, bytes per
  simulated second);
* ``--hour``: peak memory of a one-hour run in a fresh child process;
* ``--mc-runs N``: a Monte Carlo of N runs of the 600 s parked car
  (``parked-gyrocompass``) on 2 local workers (and on a local 2-CPU Ray instance
  with ``--ray``), as a multiple of one run and in runs per minute.
"""

from __future__ import annotations

import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from importlib.metadata import version
from pathlib import Path

import numpy as np

from alignlab.envs.records.writer import RunRecorder
from alignlab.envs.run.montecarlo import run_monte_carlo
from alignlab.envs.run.pipeline import fork_available, pipelined_truth
from alignlab.envs.run.runner import Run, make_vehicle, rng_for, simulate_truth
from alignlab.envs.scenario.schema import Scenario, load_scenario

SCENARIO = "car-drive-free-inertial"
ALL_SENSORS = ["gnss={rate_hz=5, horizontal_sigma_m=0.03}", "dual_antenna={rate_hz=5, baseline_m=1.5}",
               "odometer={rate_hz=10}", "magnetometer={rate_hz=10}"]


#: navigation grade white noise (models/sensors/imu_config.py): ARW 0.002 deg/sqrt(h), VRW 10 ug/sqrt(Hz)
NAV_ARW_RAD_SQRT_S = math.radians(0.002) / 60.0
NAV_VRW_MPS_SQRT_S = 10e-6 * 9.80665


def truth_on_imu_grid(name: str, sets: list[str]) -> dict:
    """The truth of scenario ``name`` with ``sets`` on its IMU grid, and its CPU cost."""
    sc = load_scenario(name, sets)
    r = int(round(sc.physics_hz / sc.imu.rate_hz))
    c0 = time.process_time()
    src = simulate_truth(sc)
    parts: dict[str, list] = {"t": [], "pos": [], "v": [], "C": [], "dth": [], "dv": []}
    for ch in src.chunks:
        t, dth, dv = ch.summed_increments(r)
        parts["t"].append(t)
        parts["pos"].append(ch.pos_w[r - 1::r])
        parts["v"].append(ch.v_n[r - 1::r])
        parts["C"].append(ch.C_nb[r - 1::r])
        parts["dth"].append(dth)
        parts["dv"].append(dv)
    cpu = time.process_time() - c0
    out = {k: np.concatenate(v) for k, v in parts.items()}
    out.update(cpu_s=cpu, physics_hz=sc.physics_hz, imu_rate_hz=sc.imu.rate_hz, duration_s=sc.duration_s)
    return out


def compare_truth(a: dict, ref: dict) -> dict:
    """Errors of truth ``a`` against the reference ``ref`` (same IMU grid)."""
    if not np.allclose(a["t"], ref["t"], atol=1e-9, rtol=0.0):
        raise ValueError("the two truths are not on the same IMU grid")
    rel = np.einsum("kji,kjl->kil", ref["C"], a["C"])
    ang = np.degrees(np.arccos(np.clip(0.5 * (np.trace(rel, axis1=1, axis2=2) - 1.0), -1.0, 1.0)))
    T = 1.0 / a["imu_rate_hz"]
    sig_th, sig_v = NAV_ARW_RAD_SQRT_S * math.sqrt(T), NAV_VRW_MPS_SQRT_S * math.sqrt(T)
    e_th = np.linalg.norm(a["dth"] - ref["dth"], axis=1) / math.sqrt(3.0)   # per axis
    e_v = np.linalg.norm(a["dv"] - ref["dv"], axis=1) / math.sqrt(3.0)
    return {"position_m": float(np.abs(a["pos"] - ref["pos"]).max()),
            "velocity_mps": float(np.abs(a["v"] - ref["v"]).max()),
            "attitude_deg": float(ang.max()),
            "dtheta_rms_rad": float(np.sqrt(np.mean(e_th**2))), "dv_rms_mps": float(np.sqrt(np.mean(e_v**2))),
            "dtheta_per_nav_noise": float(np.sqrt(np.mean(e_th**2)) / sig_th),
            "dv_per_nav_noise": float(np.sqrt(np.mean(e_v**2)) / sig_v)}


def _raw_physics_s(sc: Scenario, n_steps: int) -> float:
    vehicle = make_vehicle(sc, rng_for(sc.seed, "vehicle"))
    vehicle.initial()
    t0 = time.perf_counter()
    vehicle.raw_step(n_steps)
    return time.perf_counter() - t0


def _timed_run(sc: Scenario, recorder=None, pipelined: bool = False) -> tuple[float, Run, dict]:
    """Wall time, the run and its result of one run of ``sc``; ``pipelined``: its truth on a second
    process (:func:`~alignlab.envs.run.pipeline.pipelined_truth`, ``alignlab run --jobs 2``)."""
    t0 = time.perf_counter()
    run = Run(sc, truth=pipelined_truth(sc) if pipelined else None, recorder=recorder)
    res = run.run()
    return time.perf_counter() - t0, run, res


def measure(duration_s: float = 600.0, sets: list[str] | None = None, scenario: str = SCENARIO,
            sensors: bool = False, log: bool = False) -> dict:
    """Run the benchmark scenario once and the raw physics once; return the figures."""
    sets = list(sets or [])
    sc = load_scenario(scenario, [f"duration_s={duration_s}", *sets])
    n_steps = int(round(sc.duration_s * sc.physics_hz))
    # warm the compiled kernels (numba) so that compilation is not counted
    Run(load_scenario(scenario, ["duration_s=2", *sets])).run()

    raw_s = _raw_physics_s(sc, n_steps)
    wall, run, res = _timed_run(sc)
    tt, tm = run.truth.timers, run.timers
    imu_synth = tt["increments"] + tm["imu"]
    fig = {
        "scenario": sc.name,
        "method": sc.strategy.method,
        "vehicle": sc.vehicle.kind,
        "simulated_s": sc.duration_s,
        "physics_hz": sc.physics_hz,
        "imu_rate_hz": sc.imu.rate_hz,
        "physics_steps": n_steps,
        "wall_s": wall,
        "realtime_factor": sc.duration_s / wall,
        "raw_mujoco_s": raw_s,
        "ratio_run_to_raw": wall / raw_s,
        "stages_s": {"physics": tt["physics"], "imu_synthesis": imu_synth, "strategy": tm["strategy"],
                     "sensors": tm["sensors"], "record": tm["record"]},
        "stage_shares": {"physics": tt["physics"] / wall, "estimator": tm["strategy"] / wall},
        "ratio_physics_stage_to_raw": tt["physics"] / raw_s,
        "ratio_imu_and_strapdown_to_raw": (imu_synth + tm["strategy"]) / raw_s,
        "estimator_realtime_factor": sc.duration_s / max(tm["strategy"], 1e-9),
        "final": res["final"],
    }
    if sensors:
        kind = sc.vehicle.kind
        extra = [s for s in ALL_SENSORS if kind == "car" or not s.startswith("odometer")]
        absent = [s for s in extra if s.split("=", 1)[0] not in sc.aiding]
        sc2 = load_scenario(scenario, [f"duration_s={duration_s}", *sets, *absent])
        wall2, run2, _ = _timed_run(sc2)
        fig["with_all_sensors"] = {"sensors": sorted(sc2.aiding), "wall_s": wall2, "ratio_to_base": wall2 / wall,
                                   "sensor_stage_s": run2.timers["sensors"]}
    if log:
        with tempfile.TemporaryDirectory() as d:
            path = Path(d) / "bench.mcap"
            t0 = time.perf_counter()
            with RunRecorder(path, scenario_toml=sc.to_toml(), scenario_name=sc.name, seed=sc.seed,
                             version=version("alignlab"), origin=(sc.lat_rad, sc.lon_rad, sc.site.height_m)) as rec:
                run3 = Run(sc, recorder=rec)
                res3 = run3.run()
                rec.result(res3)
            wall3 = time.perf_counter() - t0
            size = os.path.getsize(path)
        fig["with_log"] = {"wall_s": wall3, "ratio_to_base": wall3 / wall, "bytes": size,
                           "bytes_per_simulated_s": size / sc.duration_s, "record_stage_s": run3.timers["record"]}
    return fig


def monte_carlo(runs: int, ray: bool = False, scenario: str = "parked-gyrocompass", duration_s: float = 600.0) -> dict:
    """Wall time of ``runs`` Monte Carlo runs (truth reused) against one single run."""
    sc = load_scenario(scenario, [f"duration_s={duration_s}", f"manoeuvre=[{{hold_s={duration_s}}}]"])
    Run(load_scenario(scenario, ["duration_s=2", "manoeuvre=[{hold_s=2}]"])).run()
    t0 = time.perf_counter()
    Run(sc).run()
    single = time.perf_counter() - t0
    out = {"scenario": sc.name, "simulated_s": sc.duration_s, "runs": runs, "single_run_s": single}
    backends = ["local"] + (["ray"] if ray else [])
    stats = {}
    for backend in backends:
        if backend == "ray":
            import ray as _ray  # an optional extra (alignlab[ray])

            _ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        try:
            t0 = time.perf_counter()
            res = run_monte_carlo(sc, runs, jobs=2, backend=backend)
            dt = time.perf_counter() - t0
        finally:
            if backend == "ray":
                _ray.shutdown()
        stats[backend] = res["stats"]
        out[backend] = {"wall_s": dt, "ratio_to_single_run": dt / single, "runs_per_minute": 60.0 * runs / dt}
    if ray:
        out["identical_stats"] = stats["local"] == stats["ray"]
    return out


def peak_memory_mib(duration_s: float, scenario: str = SCENARIO) -> float:
    """Peak resident memory (MiB) of a fresh ``alignlab run`` child process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    proc = subprocess.run([sys.executable, "-m", "alignlab.envs.cli.main", "run", scenario, "--set",
                           f"duration_s={duration_s}", "--json"], stdout=subprocess.DEVNULL)
    if proc.returncode not in (0, 1):  # 1: an [expect] check failed, which does not matter here
        raise RuntimeError(f"benchmark run failed with exit status {proc.returncode}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return max(after, before) / 1024.0


# ------------------------------------------------------------------ the 1800 s drive (issue 18)

#: the drive of ``alignlab bench --drive``: the car of ``car-gnss-inmotion`` (gnss-inmotion estimator)
#: on a 100 Hz IMU and 10 Hz GNSS, 30 s still, then 8 laps of cruise / turns / speed changes (~1900 s)
DRIVE_SCENARIO = "car-gnss-inmotion"
_LAP = ("{cruise_s=50},{turn={by_deg=90,rate_dps=6}},{cruise_s=40},{turn={by_deg=-90,rate_dps=6}},"
        "{accelerate={to_speed_mps=20,over_s=10}},{cruise_s=40},{decelerate={to_speed_mps=12,over_s=8}}")
DRIVE_SETS = ["manoeuvre=[{hold_s=30},{accelerate={to_speed_mps=12,over_s=15}}," + ",".join([_LAP] * 8) + "]",
              "imu.rate_hz=100", "gnss.rate_hz=10"]
PROFILES = ("fast", "default")


def _raw_driving_s(sc: Scenario, n_steps: int, drive_s: float = 45.0) -> float:
    """Wall time of ``n_steps`` raw ``mj_step`` of the scenario's vehicle while it rolls (after
    ``drive_s`` of its plan, the controls then held): MuJoCo's floor for the same model and motion."""
    vehicle = make_vehicle(sc, rng_for(sc.seed, "vehicle"))
    vehicle.step(int(round(drive_s * sc.physics_hz)))
    t0 = time.perf_counter()
    vehicle.raw_step(n_steps)
    return time.perf_counter() - t0


def drive(duration_s: float = 1800.0, truth_s: float = 300.0, profiles: tuple[str, ...] = PROFILES,
          sets: list[str] | None = None) -> dict:
    """The drive with each physics profile (``fast`` first: the car at ~500 Hz; ``default``: the MJCF settings at ~1 kHz), measured
    in the same process: simulated seconds per wall second of the whole run and of its stages, the
    raw-physics floor, and the truth error of each profile against the converged 4 kHz reference
    over the first ``truth_s`` seconds."""
    base = [*DRIVE_SETS, *(sets or [])]
    Run(load_scenario(DRIVE_SCENARIO, [*base, "duration_s=40"])).run()   # compile the kernels first
    out: dict = {"scenario": DRIVE_SCENARIO, "simulated_s": duration_s, "profiles": {}}
    for prof in profiles:
        sc = load_scenario(DRIVE_SCENARIO, [*base, f"duration_s={duration_s:g}", f'simulation.physics="{prof}"'])
        n_steps = int(round(sc.duration_s * sc.physics_hz))
        raw = _raw_driving_s(sc, n_steps)
        wall, run, res = _timed_run(sc)
        tt, tm = run.truth.timers, run.timers
        synth = tt["increments"] + tm["imu"] + tm["sensors"]
        out["profiles"][prof] = {
            "physics_hz": sc.physics_hz, "wall_s": wall, "raw_mujoco_s": raw,
            "realtime": {"whole_run": duration_s / wall, "raw_physics": duration_s / raw,
                         "physics_stage": duration_s / tt["physics"], "imu_gnss_synthesis": duration_s / synth,
                         "estimator": duration_s / max(tm["strategy"], 1e-9)},
            "ratio_run_to_raw": wall / raw, "ratio_imu_and_strapdown_to_raw": (synth + tm["strategy"]) / raw,
            "heading_error_deg": res["final"].get("heading_error_deg")}
        if fork_available():        # the same run with its truth on a second process (alignlab run --jobs 2)
            wall2, _, res2 = _timed_run(sc, pipelined=True)
            out["profiles"][prof]["two_processes"] = {
                "wall_s": wall2, "whole_run": duration_s / wall2, "ratio_run_to_raw": wall2 / raw,
                "same_result": res2 == res}
    if len(profiles) > 1:
        a, b = (out["profiles"][p]["wall_s"] for p in profiles[:2])
        out["speedup_over_" + profiles[1]] = b / a
    if truth_s > 0:
        d = [*base, f"duration_s={truth_s:g}"]
        ref = truth_on_imu_grid(DRIVE_SCENARIO, [*d, 'simulation.physics="converged"'])
        out["truth_s"] = truth_s
        for prof in profiles:
            a = truth_on_imu_grid(DRIVE_SCENARIO, [*d, f'simulation.physics="{prof}"'])
            out["profiles"][prof]["truth_error"] = compare_truth(a, ref)
    return out


def monte_carlo_vary(runs: int, scenario: str = "car-idle-inertial-frame", duration_s: float = 60.0,
                     jobs: int = 2) -> dict:
    """``runs`` draws of a Monte Carlo over the vehicle disturbances (one physics run each) on 1 and on
    ``jobs`` local workers: wall times, their ratio and whether the statistics are identical."""
    sc = load_scenario(scenario, [f"duration_s={duration_s:g}", f"manoeuvre=[{{hold_s={duration_s:g}}}]"])
    Run(load_scenario(scenario, ["duration_s=2", "manoeuvre=[{hold_s=2}]"])).run()   # kernels loaded
    out: dict = {"scenario": sc.name, "simulated_s": sc.duration_s, "runs": runs}
    stats = {}
    for j in (1, jobs):
        t0 = time.perf_counter()
        res = run_monte_carlo(sc, runs, jobs=j, vary_disturbances=True)
        out[f"jobs_{j}_s"] = time.perf_counter() - t0
        stats[j] = res["stats"]
    out["ratio"] = out[f"jobs_{jobs}_s"] / out["jobs_1_s"]
    out["identical_stats"] = stats[1] == stats[jobs]
    return out
