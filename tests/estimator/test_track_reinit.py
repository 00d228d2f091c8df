"""A lock-out is detected in time, not only in count, and its restart takes the heading the track gives (issue 14,
no filter lock-out).

Population seed 1 member 141 (``gnss-inmotion`` on a boat in a 0.69 m/s current, strategic IMU, RTK at 1 Hz, 40 s)
once started from its GNSS track 10 deg off (the current's crab angle), refused 24 fixes in a row and ended 9.9 deg
and 0.86 m/s off at 0.88 deg and 0.09 m/s, valid and silent: the re-initialisation waited for 25 refusals (5 s at
5 Hz, 25 s at 1 Hz).  A run of refusals spanning 5 s now re-initialises it.  Since the track start subtracts the
drift (``test_track_drift.py``), the boat starts in its hold's steady state and the track start's level is turned
to the instant it starts from (``LevelTurn``), member 141 no longer locks out at all, even with its hold cut to 1 s.

The lock-out is built here as a user would: a car whose operator gives a heading 10 or 15 deg off at a 1 deg sigma,
RTK at 1 Hz.  The first fixes of the acceleration are refused; the restart comes 5 s later.  A restart that kept
the filter's heading and only widened its sigma to 2 deg left the 15 deg case 12.8 deg off at a 1.85 deg sigma
(valid, two restarts); the restart now turns the heading to the GNSS track when the track contradicts it.
"""

from __future__ import annotations

import copy

import pytest

from alignlab.envs.run.runner import Run
from alignlab.envs.scenario.schema import load_toml, resolve_scenario_path, validate_scenario


def _car(off_deg: float) -> dict:
    sc = copy.deepcopy(load_toml(resolve_scenario_path("car-gnss-inmotion")))
    sc["duration_s"] = 40.0
    sc["manoeuvre"] = [{"hold_s": 10.0}, {"accelerate": {"to_speed_mps": 10.0, "over_s": 10.0}}, {"cruise_s": 20.0}]
    sc["gnss"]["rate_hz"] = 1
    sc["imu"]["rate_hz"] = 100
    sc["strategy"]["initial_heading_deg"] = sc["vehicle"]["heading_deg"] + off_deg
    sc["strategy"]["initial_heading_sigma_deg"] = 1.0
    return sc


@pytest.mark.parametrize("off_deg", [10.0, 15.0])
def test_one_hz_gnss_lockout_reinitialises_within_5_s_onto_the_track(off_deg):
    f = Run(validate_scenario(_car(off_deg))).run()["final"]
    print(f"\n{off_deg} deg off: heading {f['heading_error_deg']:.3g} at {f['heading_sigma_deg']:.3g} deg; {f['warnings']}")
    restarts = [w for w in f["warnings"] if w.startswith("filter re-initialised at t=")]
    assert len(restarts) == 1, restarts
    # five fixes at 1 Hz (not 25), and the heading turned onto the track by about the error given
    assert ": 5 GNSS updates refused, heading " in restarts[0]
    turned = float(restarts[0].split("heading ")[1].split(" deg")[0])
    assert turned == pytest.approx(-off_deg, abs=2.0)
    assert f["valid"]
    assert abs(f["heading_error_deg"]) < 3.0 * f["heading_sigma_deg"]
    assert abs(f["heading_error_deg"]) < 2.0


@pytest.mark.slow  # ~20 s: a MuJoCo boat in waves
def test_member_141_with_a_1_s_hold_no_longer_locks_out():
    """Member 141 with its 11 s hold cut to 1 s (no drift measured before it accelerates): honest, no restart."""
    from alignlab.envs.tools.population_sampler import population_scenario

    sc = population_scenario(1, 141)
    assert sc["manoeuvre"][0] == {"hold_s": 11.0}
    sc["manoeuvre"][0] = {"hold_s": 1.0}
    f = Run(validate_scenario(sc)).run()["final"]
    print(f"\nmember 141: heading {f['heading_error_deg']:.3g} at {f['heading_sigma_deg']:.3g} deg; {f['warnings']}")
    assert not any(w.startswith("filter re-initialised") for w in f["warnings"])
    assert f["velocity_error_mps"] < 0.05  # 0.86 before
    assert abs(f["heading_error_deg"]) < 3.0 * f["heading_sigma_deg"]
