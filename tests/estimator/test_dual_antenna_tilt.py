"""Honest tilt from a dual-antenna-aided still vehicle (issue 14, population seed 1 member 380).

Member 380 is ``auto`` on a consumer car parked on a slope (roll -0.4 deg, pitch -3.4 deg) with GNSS, a
dual antenna and a magnetometer, 43.5 mg accelerometers: 25 s still, then a straight acceleration run.
On main at 05d27a2 its roll ended 1.55 deg off at a 0.22 deg sigma, called valid (6.9 sigma).  In the
first two seconds of the hold the dual-antenna updates took the roll sigma from 12 deg to 0.7 deg: the
azimuth of a fore-aft baseline sees a tilt about it only through the baseline's elevation (``tan`` of the
slope's pitch, 0.06), a tilt that a heading error of 0.06 times it equals, and the filter linearised it
at a pitch 3.7 deg off.  The updates are now Schmidt (consider) updates for the tilt and the
accelerometer errors (:data:`~alignlab.estimator.alignment.fine.DUAL_ANTENNA_CONSIDER_BLOCKS`).

With that alone, the same hold took the pitch sigma from 2.4 deg to 0.8 deg between 15 and 20 s, 4 deg off
(with or without the dual antenna and the GNSS; not with ideal gyros): the still stretch's held specific
force was compensated with the moving bias estimate, which the updates moved along the tilt-bias direction
as the 1520 deg/h gyro bias was learnt; its horizontal part let the vertical channel see the tilt.  It is
now compensated with the stretch's first bias estimate
(:meth:`~alignlab.estimator.nav.filter.InsFilter.hold_linearization`).

What a still vehicle allows (Eq. 3): a tilt and a horizontal accelerometer bias read the same,
``delta_tilt = b_a / g``; nothing of a parked car (no turn, no acceleration; consumer gyros far above the
Earth rate) tells them apart, so the level's sigma stays at the bias's ``b_a / g`` (2.5 deg here).
"""

from __future__ import annotations

import math

from alignlab.envs.run.runner import Run
from alignlab.envs.scenario.schema import validate_scenario

#: member 380's car, sensors and site with its plan cut to the hold
PARKED = {
    "name": "pop-1-380-hold", "duration_s": 20.0, "seed": 256135727,
    "manoeuvre": [{"hold_s": 20.0}],
    "site": {"lat_deg": 56.511, "lon_deg": -173.279, "height_m": 988.0, "date": "2027-03-12"},
    "vehicle": {"kind": "car", "heading_deg": 118.7, "slope_roll_deg": -0.4, "slope_pitch_deg": -3.4},
    "imu": {"grade": "consumer", "rate_hz": 100,
            "gyro": {"arw_dpsh": 0.919, "bias_repeatability_dph": 1520.0, "bias_instability_dph": 20.5,
                     "misalignment_mrad": 0.0, "scale_factor_ppm": 0.0},
            "accel": {"vrw_ugpsqhz": 247.0, "bias_repeatability_mg": 43.5, "bias_instability_mg": 0.0626,
                      "misalignment_mrad": 0.0, "scale_factor_ppm": 0.0}},
    "gnss": {"preset": "sps", "rate_hz": 5},
    "dual_antenna": {"rate_hz": 10, "relative_sigma_m": 0.0056},
    "strategy": {"method": "auto", "initial_heading_deg": 118.57, "initial_heading_sigma_deg": 0.94,
                 "coarse_s": 5.0},
}
ACCEL_BIAS_MG = 43.5


def test_a_parked_car_keeps_its_level_as_uncertain_as_its_accelerometer_bias():
    """The roll and pitch sigmas stay at the accelerometer bias's ``b_a / g`` (within 20 %: the filter's
    bias instability and the level's noise); the dual antenna's heading is taken (its sigma well below the
    0.94 deg given)."""
    run = Run(validate_scenario(PARKED, source="test_dual_antenna_tilt"))
    f = run.run()["final"]
    floor = math.degrees(ACCEL_BIAS_MG * 9.80665e-3 / 9.81)  # Eq. 3: 2.5 deg
    assert f["heading_source"] in ("given", "dual_antenna"), f["heading_source"]
    assert f["roll_sigma_deg"] > 0.8 * floor and f["pitch_sigma_deg"] > 0.8 * floor, (f, floor)
    assert f["heading_sigma_deg"] < 0.5, f
    for a in ("roll", "pitch", "heading"):
        assert abs(f[f"{a}_error_deg"]) < 3.0 * f[f"{a}_sigma_deg"], (a, f)
