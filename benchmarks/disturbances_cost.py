"""Wall-time cost of the ``typical`` disturbances of each vehicle: a 600 s run, ``disturbances = "none"``
against ``"typical"``, measured in the same process (issue 15: at most +15 %).

    python benchmarks/disturbances_cost.py [--duration-s 600] [--repeats 2] [--vehicles car boat quadrotor]
        [--truth-only]

* car: ``car-parked-occupied`` (parked, engine running);
* boat: ``boat-moored-typical`` (the launch at the quay; ``none`` keeps the legacy bow spring);
* quadrotor: ``quad-hover-typical`` (hover; ``none`` flies on the true state).

Each configuration is run ``--repeats`` times, alternating, after one short warm-up of each (numba kernels
compiled or loaded from the cache); the best wall time of each is compared (and the CPU time, less sensitive
to other processes on a shared machine).  Prints both and the ratios; exit 1 if a wall ratio exceeds 1.15.
"""

from __future__ import annotations

import argparse
import time

from alignlab.envs.run.runner import run_scenario, simulate_truth
from alignlab.envs.scenario.schema import load_scenario

SCENARIOS = {"car": "car-parked-occupied", "boat": "boat-moored-typical", "quadrotor": "quad-hover-typical"}


def timed(vehicle: str, preset: str, duration_s: float, truth_only: bool = False) -> tuple[float, float]:
    """(wall, CPU) seconds of one run (``truth_only``: the vehicle's truth alone, no sensors, no strategy)."""
    over = [f"duration_s={duration_s:g}", f"vehicle.disturbances='{preset}'", "strategy.method='inertial-frame'"]
    if vehicle == "boat" and preset == "none":
        over.append("vehicle.disturbance={}")            # the built-in's wind and wake directions set nothing
    sc = load_scenario(SCENARIOS[vehicle], over)
    t0, c0 = time.perf_counter(), time.process_time()
    if truth_only:
        for _ in simulate_truth(sc).chunks:
            pass
    else:
        run_scenario(sc)
    return time.perf_counter() - t0, time.process_time() - c0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=600.0)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--vehicles", nargs="+", default=list(SCENARIOS), choices=list(SCENARIOS))
    ap.add_argument("--truth-only", action="store_true",
                    help="time the vehicle's truth alone (the disturbance models' own cost: no sensors, no strategy)")
    a = ap.parse_args()
    ok = True
    for v in a.vehicles:
        for p in ("none", "typical"):
            timed(v, p, 5.0, a.truth_only)
        best = {"none": [float("inf")] * 2, "typical": [float("inf")] * 2}
        for _ in range(a.repeats):
            for p in ("none", "typical"):
                w, c = timed(v, p, a.duration_s, a.truth_only)
                best[p] = [min(best[p][0], w), min(best[p][1], c)]
                print(f"{v:9s} {p:8s} wall {w:7.2f} s  CPU {c:7.2f} s", flush=True)
        ratio = best["typical"][0] / best["none"][0]
        cpu = best["typical"][1] / best["none"][1]
        ok &= ratio <= 1.15
        what = "truth only" if a.truth_only else "run"
        print(f"{v}: {a.duration_s:g} s {SCENARIOS[v]} ({what}), best of {a.repeats}: none {best['none'][0]:.2f} s, typical "
              f"{best['typical'][0]:.2f} s wall: ratio {ratio:.3f} (CPU time ratio {cpu:.3f}; acceptance: <= 1.15)",
              flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
