"""free-inertial's sigma covers the gyro scale factor and misalignment on a rotation (issue 14).

Population seed 1: free-inertial was 9 of the 36 valid results beyond 6 sigma over 300 members, all
of them vehicles that turned or rotated (member 206: a strategic-grade car, two in-place rotations,
heading 0.0013 deg off at a 3.5e-5 deg sigma).  Its sigma had the gyro bias and noise only; a
rotation by ``Theta`` leaves ``s Theta`` of attitude error for a scale-factor error ``s``.
"""

from __future__ import annotations

import math

from alignlab.envs.run.runner import Run
from alignlab.envs.scenario.schema import validate_scenario

SF_PPM = 300.0  # the gyro scale-factor sigma: its 180 deg term (0.054 deg) dwarfs the bias and noise


def test_free_inertial_sigma_has_the_scale_factor_times_the_angle_turned():
    d = {"name": "free-inertial-rotate", "duration_s": 16.0, "seed": 3,
         "site": {"lat_deg": 40.0, "lon_deg": 10.0, "height_m": 100.0},
         "vehicle": {"kind": "car", "heading_deg": 30.0},
         "manoeuvre": [{"hold_s": 3.0}, {"rotate": {"by_deg": 180.0}}, {"hold_s": 3.0}],
         "imu": {"grade": "navigation", "rate_hz": 100,
                 "gyro": {"scale_factor_ppm": SF_PPM, "misalignment_mrad": 0.0}},
         "strategy": {"method": "free-inertial"}}
    r = Run(validate_scenario(d))
    f = r.run()["final"]
    strat = r.strategy
    rot = strat.rotation_attitude_sigma()
    # the closed form: s * pi for a half turn about the (nearly vertical) body axis
    assert abs(math.degrees(rot) - SF_PPM * 1e-6 * 180.0) < 0.05 * SF_PPM * 1e-6 * 180.0
    print(f"\nfree-inertial after a half turn: heading error {f['heading_error_deg']:.4f} deg, "
          f"sigma {f['heading_sigma_deg']:.4f} deg (rotation term {math.degrees(rot):.4f} deg)")
    s_b = strat.rotation_attitude_sigmas_b()
    assert f["heading_sigma_deg"] >= math.degrees(s_b[2]) > 0.95 * math.degrees(rot)
    # no misalignment: roll and pitch keep only the small rotations about the forward and left axes
    assert f["roll_sigma_deg"] < 0.2 * f["heading_sigma_deg"] and f["pitch_sigma_deg"] < 0.2 * f["heading_sigma_deg"]
    assert abs(f["heading_error_deg"]) < 3.0 * f["heading_sigma_deg"]
