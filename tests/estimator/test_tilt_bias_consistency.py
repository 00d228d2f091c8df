"""A tilt the data cannot tell from an accelerometer bias stays as uncertain as the bias (issue 14, Eq. 3).

A body that keeps its heading cannot separate a tilt from a horizontal accelerometer bias: only ``g psi - C b_a``
reaches its velocity, so the roll of a car driving straight ends ``b_y / g`` off whatever the filter does, and an
honest filter says so.  Three ways in which the in-motion filter learnt a tilt that its data do not hold:

* each attitude correction turned the bias's coupling ``-C b_a`` with the estimate while the tilt stayed, which
  the filter read as a small rotation of the body (``InsFilter._turn_bias_tilt``); and a still stretch held the
  bias's coupling at its first attitude while ``[f_n x]`` followed the corrected estimate
  (``InsFilter.hold_linearization``).  A straight drive (tactical gyros, 20 mg accelerometers, RTK) ended its
  roll 1.6 deg off (RMS of 24 draws) at a 0.3 deg sigma: roll NRMS 4.2;
* the still stretch at the end of that drive: each fix moved the roll along the tilt-bias direction, which the
  linearised model reads through its own tilt error (the vertical channel sees the lateral bias through the
  estimate's ``sin(roll)``), and 9 s of them took draw 20 from 1.3 to 3.7 deg off at a 0.75 deg sigma (roll
  NRMS 2.00, roll - b_y/g RMS 0.61 deg); a stop now corrects the tilt-bias sum through the bias alone
  (``InsFilter.hold_linearization(..., tilt_from_bias=True)``): NRMS 1.35, 0.155 deg;
* a level taken inside a speed ramp that a 1 Hz receiver shows only across windows (CI population member 141:
  a boat ramping at 0.7 m/s^2 levelled 3.9 deg off in pitch, its filter started there at a 0.05 deg sigma).

The closed form checked per draw: the roll error is the lateral bias over gravity, ``-b_y / g`` (Eq. 3), within
the tactical grade's other terms; over the draws the roll NRMS is in [0.7, 1.5] and the heading, which the
drive's acceleration makes observable (Eq. 45-46), is still learnt.
"""

from __future__ import annotations

import math

import numpy as np

from alignlab.envs.run.runner import Run
from alignlab.envs.scenario.schema import validate_scenario
from alignlab.envs.tools.population_sampler import population_member
from alignlab.models.earth import normal_gravity
from tests.conftest import truth_for

LAT_DEG = -19.0
#: hold, a 0.5 m/s^2 ramp to 3 m/s, cruise, a 0.75 m/s^2 stop, hold: the heading never changes
STRAIGHT = {
    "name": "straight-drive-20mg",
    "duration_s": 29.0,
    "seed": 428848959,
    "manoeuvre": [{"hold_s": 4.0}, {"accelerate": {"to_speed_mps": 3.0, "over_s": 6.0}}, {"cruise_s": 6.0},
                  {"decelerate": {"to_speed_mps": 0.0, "over_s": 4.0}}, {"hold_s": 9.0}],
    "site": {"lat_deg": LAT_DEG, "lon_deg": -56.9, "height_m": 1010.0},
    "vehicle": {"kind": "car", "heading_deg": 329.3},
    "imu": {"grade": "tactical", "rate_hz": 200, "accel": {"bias_repeatability_mg": 20.0}},
    "gnss": {"preset": "rtk", "rate_hz": 5},
    "strategy": {"method": "gnss-inmotion"},
}
DRAWS = 24


def test_a_straight_drive_keeps_its_roll_as_uncertain_as_its_lateral_bias():
    sc = validate_scenario(STRAIGHT)
    truth = truth_for(sc)
    g = normal_gravity(math.radians(LAT_DEG), 1010.0)
    z_roll, z_head, dev, head = [], [], [], []
    for k in range(DRAWS):
        run = Run(sc, run_index=k, truth=truth)
        f = run.run()["final"]
        assert f["valid"], f["warnings"]
        b_y = float(run.imu.true_errors["accel_bias"][1])  # the lateral (left) accelerometer bias, m/s^2
        # Eq. 3 with FLU axes and right-side-down roll: a left bias reads as a roll to the right
        dev.append(f["roll_error_deg"] - math.degrees(b_y / g))
        z_roll.append(f["roll_error_deg"] / f["roll_sigma_deg"])
        z_head.append(f["heading_error_deg"] / f["heading_sigma_deg"])
        head.append(f["heading_sigma_deg"])
    nrms = float(np.sqrt(np.mean(np.square(z_roll))))
    dev_rms = float(np.sqrt(np.mean(np.square(dev))))
    print(f"\nroll NRMS {nrms:.2f}, roll - b_y/g RMS {dev_rms:.3f} deg, heading NRMS "
          f"{float(np.sqrt(np.mean(np.square(z_head)))):.2f}, heading sigma {np.median(head):.3f} deg")
    # 24 draws: the NRMS scatters by ~1/sqrt(48) = 14 %; it was 4.2 with the filter reading its own corrections
    # as a rotation (the sigma 0.3 deg against the bias's 1.15)
    assert 0.7 <= nrms <= 1.5
    # the roll error is the bias's (Eq. 3): what remains is the tactical grade's misalignment and the level noise
    # (a sign error in the comparison leaves the 2 x 1.15 deg RMS of the bias itself)
    assert dev_rms < 0.35
    # the acceleration still shows the heading (0.1 deg here; a filter that stops estimating the lateral bias
    # to keep its roll honest loses it: 1.1 deg)
    assert float(np.median(head)) < 0.3


def test_a_level_inside_a_ramp_under_1_hz_fixes_is_not_a_level():
    """CI population member 141 (a boat with engine, sea state 1, strategic IMU, 1 Hz RTK, 12 s): no IMU-quiet
    window between two fixes that differ by more than 0.1 m/s^2 levels it; the filter starts from a level that
    is one, or the result says it could not (before: pitch 3.87 deg off at a 0.5 deg sigma, valid)."""
    m = population_member(1, 141, (10.0, 30.0))
    assert m.scenario["gnss"]["rate_hz"] == 1 and m.scenario["imu"]["grade"] == "strategic"
    sc = validate_scenario(m.scenario)
    f = Run(sc, truth=truth_for(sc)).run()["final"]
    print(f"\nvalid {f['valid']}, pitch {f['pitch_error_deg']} / {f['pitch_sigma_deg']}, {f['warnings']}")
    if f["valid"]:
        assert abs(f["pitch_error_deg"]) <= 3.0 * f["pitch_sigma_deg"]
        assert abs(f["roll_error_deg"]) <= 3.0 * f["roll_sigma_deg"]


def test_a_track_start_removes_the_gyro_bias_of_the_still_hover():
    """CI population member 194 (a consumer quadrotor rolled 8.6 deg by a crosswind, 2 deg/s gyro biases, hover then
    a 3 m/s run, RTK): the filter starts from the GNSS track at 9 s, after 5 s of gyro integration from the hover's
    level.  With the hover's mean gyro rate removed (its Earth rate and its settling roll counted in the bias's
    sigma: ``_FineStrategy._still_gyro_bias``) the start tilt is 1.1 deg off; before, the 2 deg/s put it 11.7 deg
    off, outside the filter's linear range, and the run ended 2.85 deg off in roll at a 0.70 deg sigma (4.1 sigma)."""
    m = population_member(1, 194, (10.0, 30.0))
    assert m.scenario["imu"]["grade"] == "consumer" and m.scenario["vehicle"]["kind"] == "quadrotor"
    sc = validate_scenario(m.scenario)
    res = Run(sc, truth=truth_for(sc)).run()
    tl, f = res["timeline"], res["final"]
    k = next(i for i, h in enumerate(tl["heading_error_deg"]) if h is not None)  # the filter's first second
    tilt = max(abs(tl["roll_error_deg"][k]), abs(tl["pitch_error_deg"][k]))
    print(f"\nstart t={tl['t_s'][k]:.0f} s: tilt {tilt:.2f} deg off; final roll {f['roll_error_deg']:.2f} / "
          f"{f['roll_sigma_deg']:.2f} deg")
    assert tilt < 3.0
    assert f["valid"] and abs(f["roll_error_deg"]) < 3.0 * f["roll_sigma_deg"]
