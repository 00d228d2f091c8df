"""gnss-at-sea says when it cannot find North (issue 14): its roll and pitch come from the same solve.

Population seed 1: three boats with industrial or consumer gyros ended the velocity-aided coarse
stage with a heading sigma of 700-12000 deg (honest: no heading) but roll and pitch 6-23 sigma off
(member 228: a drifting boat, consumer IMU, roll 40 deg off at a 3.1 deg sigma), and valid.
"""

from __future__ import annotations

import math

import pytest

from alignlab.envs.run.runner import Run
from alignlab.envs.scenario.schema import validate_scenario


@pytest.mark.slow
def test_gnss_at_sea_without_north_is_invalid_with_the_cause():
    d = {"name": "at-sea-consumer", "duration_s": 40.0, "seed": 5,
         "site": {"lat_deg": 49.0, "lon_deg": -4.0, "height_m": 0.0},
         "vehicle": {"kind": "boat", "heading_deg": 200.0, "engine": False, "current_nw_mps": [0.3, 0.2],
                     "sea_state": 2, "wave_from_deg": 250.0},
         "manoeuvre": [{"hold_s": 40.0}],
         "imu": {"grade": "consumer", "rate_hz": 100},
         "gnss": {"preset": "rtk", "rate_hz": 5},
         "strategy": {"method": "gnss-at-sea"}}
    r = Run(validate_scenario(d))
    f = r.run()["final"]
    print(f"\nat sea, consumer IMU: heading sigma {f['heading_sigma_deg']:.3g} deg, roll error "
          f"{f['roll_error_deg']:.3g} at {f['roll_sigma_deg']:.3g} deg; {f['warnings']}")
    assert f["heading_sigma_deg"] > math.degrees(0.5)  # no heading (the filter never started)
    assert f["valid"] is False
    assert any(w.startswith("cannot find North at sea") for w in f["warnings"])
