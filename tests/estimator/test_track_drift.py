"""The GNSS track start allows for the drift a current gives a boat (issue 14, honest verdicts).

Population seed 1 member 141: ``gnss-inmotion`` on a boat held 11 s in a 0.69 m/s current
(``current_nw_mps = [-0.04, -0.69]``), strategic IMU, RTK at 1 Hz, then 0 -> 4 m/s over 7 s and turns.
The waves keep the IMU from ever looking still, so the filter started from the GNSS course over ground
at 2 m/s, during the acceleration, taking it for the heading with a 1 deg sigma: the current's crab
angle there is atan(0.63 / 2) ~ 15 deg (track azimuth 43.8 deg, true heading 28.6 deg).  The filter
refused five fixes, re-initialised with a 2 deg heading sigma and ended at 3.55 sigma in heading and
5.95 sigma in pitch (0.82 deg at 0.23 deg, 0.026 deg at 0.0044 deg).  The track start now subtracts
the GNSS drift seen before the vehicle moved on its own (the course through the water) and keeps the
drift's crab angle in the heading sigma (leeway and current cannot be told apart).

Since the boat under power starts in its hold's steady state (no slowing from the engine-off drift in its first
seconds), its first quiet stretch is a single 0.5 s window at t = 0, and the hull rocks 0.5 deg in roll: the
strapdown of the track start starts from that level turned by the gyros to its own start instant.
"""

from __future__ import annotations

import math

import pytest

from alignlab.envs.run.runner import Run
from alignlab.envs.scenario.schema import validate_scenario
from alignlab.envs.tools.population_sampler import population_scenario


def _z(f: dict, axis: str) -> float:
    return f[f"{axis}_error_deg"] / f[f"{axis}_sigma_deg"]


@pytest.mark.slow  # ~20 s: a MuJoCo boat in waves
def test_boat_in_a_current_track_start_sees_the_crab_angle():
    """22 s at 100 Hz (the start at t=14 s and the first 8 GNSS fixes after it): without the drift the
    heading is 13.5 deg off at a 2 deg sigma after a re-initialisation."""
    sc = population_scenario(1, 141)
    sc["duration_s"] = 22.0
    sc["imu"]["rate_hz"] = 100
    res = Run(validate_scenario(sc)).run()
    f, tl = res["final"], res["timeline"]
    k = next(i for i, h in enumerate(tl["heading_error_deg"]) if h is not None)  # the filter's first second
    print(f"\nmember 141 at 22 s: heading {f['heading_error_deg']:.3g} at {f['heading_sigma_deg']:.3g} deg; "
          f"{f['warnings']}; start t={tl['t_s'][k]:.0f} s roll {tl['roll_error_deg'][k]:.3f} deg")
    # the track start's strapdown starts from the level turned to that instant by the gyros (LevelTurn), not
    # the mean level of its 0.5 s stretch: 0.13 deg off in roll; from the mean, 0.46 deg at a 0.05 deg sigma,
    # and the run ended 7.9 deg off in heading at a 1.16 deg sigma, 8.5 sigma in roll
    assert abs(tl["roll_error_deg"][k]) < 0.25
    assert abs(_z(f, "roll")) < 3.0 and abs(_z(f, "pitch")) < 3.0
    assert f["heading_source"] == "track"
    assert not any(w.startswith("filter re-initialised") for w in f["warnings"])
    assert abs(_z(f, "heading")) < 3.0
    assert math.radians(f["heading_sigma_deg"]) < math.radians(5.0)
