"""A navigation-grade car that turns while its GNSS in-motion filter runs (``car-acceleration-run``,
shortened): the gyro misalignment tilts the attitude by ``m A`` over a turn of angle A (0.05 mrad x 90 deg
= 0.0045 deg, against a roll sigma of 0.0003 deg without it). With the ``mg`` states the roll and pitch
are honest over 10 draws on one truth; without them (``estimate_gyro_misalignment = false``, the filter
before) they are several sigma off: the check that this test can fail."""

from __future__ import annotations

import numpy as np
import pytest

from alignlab.envs.run.montecarlo import McWorker
from alignlab.envs.run.runner import cached_truth
from alignlab.envs.scenario.schema import load_scenario

PLAN = ("manoeuvre=[{hold_s=60}, {accelerate={to_speed_mps=15.0, over_s=10.0}}, {cruise_s=40}, "
        "{turn={by_deg=90, rate_dps=6}}, {cruise_s=40}, {decelerate={to_speed_mps=0.0, over_s=10.0}}, {hold_s=25}]")
SETS = ["duration_s=200", PLAN]


def _nrms(carry: bool, n: int) -> dict[str, float]:
    sc = load_scenario("car-acceleration-run", [*SETS, f"strategy.estimate_gyro_misalignment={str(carry).lower()}"])
    w = McWorker(None, sc.source, sc=sc)
    w.truth = cached_truth(sc)
    z: dict[str, list[float]] = {"roll": [], "pitch": [], "heading": []}
    for i in range(n):
        f = w.draw(i).run()["final"]
        for a in z:
            z[a].append(f[f"{a}_error_deg"] / f[f"{a}_sigma_deg"])
    return {a: float(np.sqrt(np.mean(np.square(v)))) for a, v in z.items()}


@pytest.mark.slow
def test_a_turn_under_gyro_misalignment_keeps_the_level_honest():
    with_mg, without = _nrms(True, 10), _nrms(False, 4)
    print(f"\nturning nav-grade car, normalised RMS: with mg (10 draws) {with_mg}; without (4 draws) {without}")
    for a, v in with_mg.items():
        assert 0.5 <= v <= 1.6, (a, v)
    assert max(without["roll"], without["pitch"]) > 3.0, without
