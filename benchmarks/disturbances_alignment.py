"""Gyrocompass and inertial-frame on the calibrated parked car (``car-parked-occupied``), one 300 s window
per seed, as on the real laser-gyro recording (docs/disturbances.md).

    python benchmarks/disturbances_alignment.py [--seeds 6] [--json OUT.json]

Prints, per seed, each strategy's heading error, its claimed sigma, error / sigma and the verdict; then the
acceptance figures of issue 15: the fraction of gyrocompass windows that miss by more than 1 deg, whether
every gyrocompass result is flagged invalid or within 3 sigma, and the largest inertial-frame error.
One truth per seed serves both strategies.
"""

from __future__ import annotations

import argparse
import json
import math

from alignlab.envs.run.runner import Run, cached_truth
from alignlab.envs.scenario.schema import load_scenario


def window(seed: int, duration_s: float = 300.0) -> dict:
    """{strategy: final} for one seed of car-parked-occupied."""
    sc = load_scenario("car-parked-occupied", [f"duration_s={duration_s:g}"], seed=seed)
    truth = cached_truth(sc)
    out = {}
    for method in ("gyrocompass", "inertial-frame"):
        s = sc.with_overrides([f"strategy.method='{method}'"])
        res = Run(s, 0, truth).run()
        out[method] = res["final"]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--duration-s", type=float, default=300.0)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    rows = []
    for seed in range(1, a.seeds + 1):
        r = window(seed, a.duration_s)
        rows.append({"seed": seed, **r})
        for m, f in r.items():
            e, s = f["heading_error_deg"], f["heading_sigma_deg"]
            print(f"seed {seed}  {m:15s} heading error {e:+8.3f} deg  sigma {s:7.3f} deg  error/sigma "
                  f"{e / s if s else math.inf:+7.2f}  valid {f['valid']}  {'; '.join(f.get('warnings', []))[:120]}",
                  flush=True)
    gc = [r["gyrocompass"] for r in rows]
    miss = sum(abs(f["heading_error_deg"]) > 1.0 for f in gc)
    honest = all((not f["valid"]) or abs(f["heading_error_deg"]) <= 3 * f["heading_sigma_deg"] for f in gc)
    worst_if = max(abs(r["inertial-frame"]["heading_error_deg"]) for r in rows)
    print(f"gyrocompass: {miss} of {len(gc)} windows miss by > 1 deg; every result flagged invalid or within "
          f"3 sigma: {honest}")
    print(f"inertial-frame: largest |heading error| {worst_if:.3f} deg (acceptance: <= 0.15 deg)")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
