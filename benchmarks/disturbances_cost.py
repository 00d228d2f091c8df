"""Wall-time cost of the car's ``typical`` disturbances: a 600 s parked run with the engine running,
``disturbances = "none"`` against ``"typical"``, measured in the same process (issue 15: at most +15 %).

    python benchmarks/disturbances_cost.py [--duration-s 600] [--repeats 2]

Each configuration is run ``--repeats`` times, alternating, after one short warm-up of each (numba kernels
compiled or loaded from the cache); the best wall time of each is compared (and the CPU time, less sensitive
to other processes on a shared machine).  Prints both and the ratios.
"""

from __future__ import annotations

import argparse
import time

from alignlab.envs.run.runner import run_scenario
from alignlab.envs.scenario.schema import load_scenario


def timed(preset: str, duration_s: float) -> tuple[float, float]:
    """(wall, CPU) seconds of one run."""
    sc = load_scenario("car-parked-occupied", [f"duration_s={duration_s:g}", f"vehicle.disturbances='{preset}'",
                                               "strategy.method='inertial-frame'"])
    t0, c0 = time.perf_counter(), time.process_time()
    run_scenario(sc)
    return time.perf_counter() - t0, time.process_time() - c0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=600.0)
    ap.add_argument("--repeats", type=int, default=2)
    a = ap.parse_args()
    for p in ("none", "typical"):
        timed(p, 5.0)
    best = {"none": [float("inf")] * 2, "typical": [float("inf")] * 2}
    for _ in range(a.repeats):
        for p in ("none", "typical"):
            w, c = timed(p, a.duration_s)
            best[p] = [min(best[p][0], w), min(best[p][1], c)]
            print(f"{p:8s} wall {w:7.2f} s  CPU {c:7.2f} s", flush=True)
    ratio = best["typical"][0] / best["none"][0]
    cpu = best["typical"][1] / best["none"][1]
    print(f"{a.duration_s:g} s parked run, engine running, best of {a.repeats}: none {best['none'][0]:.2f} s, typical "
          f"{best['typical'][0]:.2f} s wall: ratio {ratio:.3f} (CPU time ratio {cpu:.3f}; acceptance: <= 1.15)")
    return 0 if ratio <= 1.15 else 1


if __name__ == "__main__":
    raise SystemExit(main())
