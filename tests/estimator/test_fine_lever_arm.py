"""The odometer's geometry in a turning car (issue 21): the speed and the non-holonomic constraint hold at
the rear axle, 1 m behind the IMU (``odometer`` site at (-1.0, -0.1, -0.1) m), where the IMU slides sideways
at ``omega_U x r`` (0.15-0.18 m/s RMS in the 9-10 deg/s turns of ``car-gnss-odometer-turning``).

The 100-draw figures are measured by ``python benchmarks/honesty.py --only gnss-odometer-turning`` (and with
``--zero-odometer-lever-arm`` for the filter given a zero lever arm, as before issue 21); here a short
version: 20 draws with the real lever arm within a band that 20 draws of an honest filter hold (their
normalised RMS scatters by about 1 / sqrt(40) = 0.16), and 5 draws with a zero lever arm, whose heading is
4 sigma off in every draw, outside it.
"""

from __future__ import annotations

import numpy as np
import pytest

from alignlab.envs.run.montecarlo import McWorker
from alignlab.envs.scenario.schema import load_scenario
from tests.conftest import TRUTH_GROUPS, truth_for

SCENARIO = "car-gnss-odometer-turning"
#: every test here reads the scenario's one truth (``_worker``), as does the guard's full run of it
#: (tests/models/test_guard.py): all on one xdist worker, the truth simulated once
pytestmark = pytest.mark.xdist_group(name=TRUTH_GROUPS[SCENARIO])
#: the band of the normalised RMS over the short runs here (100 draws: [0.8, 1.25], benchmarks/honesty.py)
BAND = (0.6, 1.6)

_WORKER: dict = {}


def _worker(axle_slip: bool = True) -> McWorker:
    """The Monte Carlo worker of the scenario; ``axle_slip=False``: the filter without the rear axle's
    slip-angle state (``estimate_axle_slip``), on the same truth.  That state, the axle's cornering
    compliance (issue 14), also takes up most of the IMU's sideways slide ``omega_U x r = r f_L / v`` in a
    turn at a steady speed, so the lever arm's effect is shown without it."""
    key = "w" if axle_slip else "w-no-slip"
    if key not in _WORKER:
        sc = load_scenario(SCENARIO)
        if not axle_slip:
            sc = sc.with_overrides(["strategy.estimate_axle_slip=false"])
        w = McWorker(None, sc.source, sc=sc)
        w.truth = _worker().truth if not axle_slip else truth_for(sc)
        _WORKER[key] = w
    return _WORKER[key]


def _nrms(n: int, zero_lever: bool) -> dict[str, float]:
    z: dict[str, list[float]] = {"heading": [], "roll": [], "pitch": []}
    for i in range(n):
        run = _worker(axle_slip=not zero_lever).draw(i)
        if zero_lever:
            run.sensors["odometer"].lever_arm_b[:] = 0.0
        f = run.run()["final"]
        for a in z:
            z[a].append(f[f"{a}_error_deg"] / f[f"{a}_sigma_deg"])
    return {a: float(np.sqrt(np.mean(np.square(v)))) for a, v in z.items()}


def test_the_turning_car_gives_the_filter_the_rear_axle():
    run = _worker().draw(0)
    np.testing.assert_allclose(run.truth.vehicle.sensor_sites["odometer"], [-1.0, -0.1, -0.1], atol=1e-12)
    np.testing.assert_array_equal(run.sensors["odometer"].lever_arm_b, run.truth.vehicle.sensor_sites["odometer"])


def test_a_draw_s_lever_arm_is_its_own():
    """The sensors copy the vehicle's sensor sites: zeroing one draw's odometer lever arm (as the test below
    does) left every later draw of the shared truth, and the vehicle's ``sensor_sites``, at zero (an alias)."""
    _worker().draw(0).sensors["odometer"].lever_arm_b[:] = 0.0
    np.testing.assert_allclose(_worker().truth.vehicle.sensor_sites["odometer"], [-1.0, -0.1, -0.1], atol=1e-12)
    np.testing.assert_allclose(_worker().draw(1).sensors["odometer"].lever_arm_b, [-1.0, -0.1, -0.1], atol=1e-12)


@pytest.mark.slow
def test_turning_gnss_odometer_is_honest_with_the_real_lever_arm_and_not_without():
    real = _nrms(20, zero_lever=False)
    zero = _nrms(5, zero_lever=True)
    print(f"\n{SCENARIO}: normalised RMS, real lever arm (20 draws) {real}; zero lever arm (5 draws) {zero}")
    for a, v in real.items():
        assert BAND[0] <= v <= BAND[1], (a, v)
    # the constraint applied at the IMU fails the band: 1.88 over these 5 draws since the filter carries the
    # accelerometer misalignment and the NIS monitor (4.90 before; 5.27 over 100 draws, benchmarks/honesty.py);
    # with the axle slip-angle state 0.92 (it absorbs the slide), hence without it here
    assert zero["heading"] > BAND[1], zero
