"""Wall-time cost of the car's ``typical`` disturbances: a 600 s parked run with the engine running,
``disturbances = "none"`` against ``"typical"``, measured in the same process (issue 15: at most +15 %).

    python benchmarks/disturbances_cost.py [--duration-s 600] [--repeats 2]

Each configuration is run ``--repeats`` times, alternating, after one short warm-up of each (numba kernels
compiled or loaded from the cache); the best time of each is compared.  Prints both times and the ratio.
"""

from __future__ import annotations

import argparse
import time

from alignlab.envs.run.runner import run_scenario
from alignlab.envs.scenario.schema import load_scenario


def timed(preset: str, duration_s: float) -> float:
    sc = load_scenario("car-parked-occupied", [f"duration_s={duration_s:g}", f"vehicle.disturbances='{preset}'",
                                               "strategy.method='inertial-frame'"])
    t0 = time.perf_counter()
    run_scenario(sc)
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=600.0)
    ap.add_argument("--repeats", type=int, default=2)
    a = ap.parse_args()
    for p in ("none", "typical"):
        timed(p, 5.0)
    best = {"none": float("inf"), "typical": float("inf")}
    for _ in range(a.repeats):
        for p in ("none", "typical"):
            best[p] = min(best[p], timed(p, a.duration_s))
            print(f"{p:8s} {best[p]:7.2f} s (best so far)", flush=True)
    ratio = best["typical"] / best["none"]
    print(f"{a.duration_s:g} s parked run, engine running: none {best['none']:.2f} s, typical {best['typical']:.2f} s, "
          f"ratio {ratio:.3f} (acceptance: <= 1.15)")
    return 0 if ratio <= 1.15 else 1


if __name__ == "__main__":
    raise SystemExit(main())
