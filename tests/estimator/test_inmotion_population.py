"""``gnss-inmotion`` and ``auto`` over the random population (issue 14): each failure class of population seed 1,
reproduced on a short scenario, with the physics that bounds it.

* The track start's strapdown carried the gyro bias from the first motion (member 1736: a consumer quadrotor
  settling into its hover in its first second, then 8 s quiet): it must start from the last quiet level, so its
  tilt error at the filter's start is at most the level's error plus the true gyro bias over the time since.
* ``gnss-inmotion`` without the gyro scale factor states (member 1514: a turn of angle A reads as A (1 + s)):
  after turning back and forth by 330 deg with a 300 ppm gyro scale factor its heading must be within 3 sigma
  (without the states the run's innovations show the unmodelled scale factor and it is flagged invalid).
* A GNSS restart whose tilt prior does not cover the error restarts again and again (member 82: a car levelled
  inside its 1.15 m/s^2 ramp, which 1 Hz fixes cannot show within a window, 6.7 deg off in pitch; the 0.5 deg
  restart prior never covered it: a restart every 6 s for 180 s, 153 of 183 fixes refused).  Each restart
  that does not hold doubles the tilt prior: the filter recovers and the fixes are accepted.
* ``auto``'s magnetometer azimuth bias carried as a constant through a rotation (member 1309: a body-fixed hard
  iron reads as an azimuth error that turns with the body): after a 180 deg rotation, within 3 sigma (-6.6 before).

Each fails without its fix: start roll 21.7 deg against a 10.4 deg bound; the turning run invalid; fixes
refused all along; -6.6 sigma.
8-25 s each (slow).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from alignlab.envs.run.runner import Run
from alignlab.envs.run.score import score_estimate
from alignlab.envs.scenario.schema import validate_scenario
from alignlab.envs.tools.population_sampler import population_scenario


def _start_errors(sc: dict) -> tuple[dict, float]:
    """The scored estimate at the filter's first fine step and the scenario's true gyro bias norm (rad/s)."""
    run = Run(validate_scenario(sc))
    while run.step():
        est = run.last_estimate
        if (est.extra or {}).get("phase") == "fine":
            return score_estimate(est, run.last_truth), float(np.linalg.norm(run.imu.true_errors["gyro_bias"]))
    raise AssertionError("the filter never started")


@pytest.mark.slow
def test_track_start_levels_afresh_after_a_quiet_hover():
    sc = population_scenario(1, 1736)
    assert sc["manoeuvre"][:2] == [{"hold_s": 8.0}, {"accelerate": {"to_speed_mps": 7.0, "over_s": 4.0}}]
    sc["duration_s"] = 11.0
    s, bg = _start_errors(sc)
    # quiet from about 1 s to 8 s, the filter starts from the track at about 10 s: at most 2.5 s of the gyro bias
    # (2.3 deg/s drawn) on top of three level sigmas (20 mg of accelerometer bias: 1.15 deg); 21.7 deg before
    bound = math.degrees(bg) * 2.5 + 3.0 * 1.149
    print(f"\nstart: roll {s['roll_error_deg']:.2f} pitch {s['pitch_error_deg']:.2f} deg, bound {bound:.2f} deg")
    assert abs(s["roll_error_deg"]) < bound and abs(s["pitch_error_deg"]) < bound


def _z(f: dict, angle: str) -> float:
    return f[f"{angle}_error_deg"] / f[f"{angle}_sigma_deg"]


@pytest.mark.slow
def test_gnss_inmotion_carries_the_gyro_scale_factor_through_turns():
    sc = population_scenario(1, 1514)
    # the member's turns (-165 deg at 20 deg/s, +165 deg at 3 deg/s), shorter holds, a 300 ppm gyro scale factor
    sc["manoeuvre"] = [{"hold_s": 10.0}, {"accelerate": {"to_speed_mps": 9.0, "over_s": 7.0}}, {"cruise_s": 10.0},
                       {"turn": {"by_deg": -165.0, "rate_dps": 20.0}}, {"turn": {"by_deg": 165.0, "rate_dps": 6.0}},
                       {"cruise_s": 20.0}]
    sc["duration_s"] = 83.0
    sc["imu"] = {"grade": "navigation", "rate_hz": 100, "gyro": {"scale_factor_ppm": 300.0}}
    f = Run(validate_scenario(sc)).run()["final"]
    print(f"\nheading {f['heading_error_deg']:.4f} at {f['heading_sigma_deg']:.4f} deg ({_z(f, 'heading'):+.2f} sigma)")
    assert f["valid"] is not False
    assert abs(_z(f, "heading")) < 3.0


@pytest.mark.slow
def test_auto_magnetic_bias_turns_with_the_body():
    sc = population_scenario(1, 1309)
    assert sc["manoeuvre"] == [{"hold_s": 90.0}, {"rotate": {"by_deg": -180.0}}, {"hold_s": 99.0}]
    sc["manoeuvre"] = [{"hold_s": 30.0}, {"rotate": {"by_deg": -180.0}}, {"hold_s": 40.0}]
    sc["duration_s"] = 85.0
    f = Run(validate_scenario(sc)).run()["final"]
    print(f"\nheading {f['heading_error_deg']:.4f} at {f['heading_sigma_deg']:.4f} deg ({_z(f, 'heading'):+.2f} sigma)")
    assert abs(_z(f, "heading")) < 3.0


@pytest.mark.slow
def test_gnss_restarts_that_do_not_hold_widen_their_tilt_prior():
    sc = population_scenario(1, 82)
    assert sc["gnss"]["rate_hz"] == 1 and sc["manoeuvre"][1] == {"accelerate": {"to_speed_mps": 19.5, "over_s": 17.0}}
    sc["manoeuvre"] = sc["manoeuvre"][:3]
    sc["duration_s"] = 80.0
    run = Run(validate_scenario(sc))
    res = run.run()
    f, rej = res["final"], (run.last_estimate.extra or {}).get("rejected_by_kind", {})
    upd = (run.last_estimate.extra or {}).get("updates", {})
    print(f"\npitch {f['pitch_error_deg']:.3f} at {f['pitch_sigma_deg']:.3f} deg; fixes {upd} refused {rej}")
    # before: one fix accepted per restart, the rest refused (30 accepted, 153 refused over the member's 210 s);
    # now 37 accepted, 16 refused in the first 20 s of the ramp
    assert upd.get("gnss-position", 0) > 2 * rej.get("gnss-position", 0)
    assert abs(_z(f, "pitch")) < 3.0 and abs(_z(f, "roll")) < 3.0
