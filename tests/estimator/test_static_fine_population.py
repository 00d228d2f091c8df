"""static-fine and multi-position on floating and diverging vehicles (issue 14, population seed 1).

A floating boat is never still: it drifts with the current (a velocity over ground its IMU cannot see) and
its hull heaves, sways and rocks.  Each test reproduces one failure class of the population's members on a
short scenario (the member's own, or a shorter one of the same physics) and holds the strategy to an honest
verdict: within three sigma, or invalid with its cause named.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from alignlab.envs.run.runner import Run
from alignlab.envs.scenario.context import declared_drift_nw_mps
from alignlab.envs.scenario.schema import validate_scenario
from alignlab.estimator.nav import measurements as meas
from alignlab.estimator.nav.filter import InsFilter, ProcessNoise
from alignlab.estimator.nav.strapdown import NavState
from alignlab.models.earth import OMEGA_IE, radii
from alignlab.models.rotations import euler_to_dcm


def _final(raw: dict) -> dict:
    sc = validate_scenario({"name": "static-fine-population", **raw}, source="test_static_fine_population")
    return Run(sc).run()["final"]


def _z(f: dict, angle: str) -> float:
    return f[f"{angle}_error_deg"] / f[f"{angle}_sigma_deg"]


def _honest(f: dict) -> bool:
    """Invalid, or every angle within three sigma."""
    return f["valid"] is False or all(abs(_z(f, a)) < 3.0 for a in ("heading", "roll", "pitch"))


# --------------------------------------------------------------------------- the measurements


def test_zero_rate_of_a_drifting_body_counts_its_transport_rate():
    """A body still in water that flows North at 2 m/s at 75 N: its gyros read ``C_bn (w_ie + w_en)``.
    Relative to the drift the zero-rate residual is nil; about the Earth rate alone it is the transport
    rate, whose West component ``v_N / (R_N + h)`` read as a gyro bias is the heading error of Eq. 21,
    ``v_N / (R Omega cos L)`` (0.95 deg here)."""
    lat, h, v = math.radians(75.0), 0.0, np.array([2.0, 0.0, 0.0])
    C = euler_to_dcm(math.radians(1.0), math.radians(-2.0), math.radians(40.0))
    f = InsFilter(NavState(0.0, lat, 0.0, h, v, C), {}, ProcessNoise(0.0, 0.0), meas.state_layout(()), 200.0)
    w_in = OMEGA_IE * np.array([math.cos(lat), 0.0, math.sin(lat)]) + meas.transport_rate_n(lat, h, v)
    w_b = C.T @ w_in
    assert np.max(np.abs(meas.zero_rate(f, w_b, np.full(3, 1e-12), v).z)) < 1e-17
    z_earth = C @ meas.zero_rate(f, w_b, np.full(3, 1e-12)).z  # in [n]
    R_N = float(radii(lat)[0])
    assert z_earth[1] == pytest.approx(v[0] / (R_N + h), rel=1e-9)  # West: + v_N / R_N (a sign error fails)
    assert abs(z_earth[0]) < 1e-15
    heading = math.degrees(z_earth[1] / (OMEGA_IE * math.cos(lat)))
    assert heading == pytest.approx(0.95, abs=0.01)
    zv = meas.zero_velocity(f, 0.01, v)
    assert np.allclose(zv.z, 0.0) and np.allclose(meas.zero_velocity(f, 0.01).z, v)


def test_a_boat_holding_in_a_current_declares_its_drift():
    """A boat under power that only holds and rotates keeps zero speed through the water: it drifts with the
    current (member 1021, 1.5 m/s: static-fine ended 330 m off at a 17 m sigma); under way, or moored, not."""
    base = {"name": "holding-in-a-current", "duration_s": 20.0, "site": {"lat_deg": 8.6, "lon_deg": 122.0},
            "vehicle": {"kind": "boat", "engine": True, "current_nw_mps": [0.18, -1.48]},
            "manoeuvre": [{"hold_s": 10.0}, {"rotate": {"by_deg": 90.0}}, {"hold_s": 10.0}],
            "imu": {"grade": "navigation"}, "strategy": {"method": "multi-position"}}
    assert declared_drift_nw_mps(validate_scenario(base, source="t")) == (0.18, -1.48)
    under_way = {**base, "manoeuvre": [{"hold_s": 10.0}, {"accelerate": {"to_speed_mps": 2.0, "over_s": 5.0}}],
                 "strategy": {"method": "static-fine"}}
    assert declared_drift_nw_mps(validate_scenario(under_way, source="t")) is None
    moored = {**base, "vehicle": {**base["vehicle"], "moored": True}}
    assert declared_drift_nw_mps(validate_scenario(moored, source="t")) is None


# --------------------------------------------------------------------------- the runs


@pytest.mark.slow  # 2 s of its own; alone in a fresh session its 256 s are the first run long enough to compile the
# numba kernels (about 2 minutes on a loaded machine)
def test_static_fine_on_a_boat_drifting_south_follows_the_drift():
    """Member 1141: a navigation-grade boat drifting at 1.43 m/s (engine off, current declared) at 71.9 N:
    zero-velocity and zero-rate updates about the Earth alone left the heading off by Eq. 21 (the South drift's
    -1.36 m/s: -0.54 deg; measured -0.79 deg at 0.18, 4.3 sigma) and the position 410 m off at a 17 m sigma;
    relative to the declared drift the heading is within three sigma and the position follows the drift."""
    raw = {"duration_s": 256.0, "seed": 2110079843, "site": {"lat_deg": 71.87, "lon_deg": 71.72, "height_m": 0.0},
           "vehicle": {"kind": "boat", "heading_deg": 76.9, "engine": False, "current_nw_mps": [-1.37, -0.42],
                       "sea_state": 1, "wave_from_deg": 254.0, "wind_nw_mps": [-0.04, -1.02]},
           # no bias instability: its flicker-noise fit costs a fresh test session two minutes, and the drift's
           # heading error is a bias of the zero-rate updates, not a noise
           "manoeuvre": [{"hold_s": 256.0}], "imu": {"grade": "navigation", "rate_hz": 400,
                                                     "gyro": {"bias_instability_dph": 0.0},
                                                     "accel": {"bias_instability_mg": 0.0}},
           "strategy": {"method": "static-fine", "initial_heading_deg": 76.31, "initial_heading_sigma_deg": 1.1}}
    f = _final(raw)
    assert f["valid"] is True
    assert abs(_z(f, "heading")) < 3.0 and abs(f["heading_error_deg"]) < 0.4
    assert f["position_error_m"] < 100.0  # of 366 m of drift


def test_static_fine_on_an_ideal_imu_boat_in_waves_is_honest():
    """Member 996: a boat in sea state 1, ideal IMU, 38 s: the inertial-frame fit read its few cm/s of wave
    velocity as heading (7.7 deg off at 0.059 deg, every static window refused, valid); now the coarse
    heading carries the fit's residual term and the result is within three sigma.  (Until the boat under power
    started in its hold's steady state, it started from the engine-off drift, which the hold then slowed, and the
    result was 3.6 deg off at a 2.8 deg sigma; now 0.02 deg at 0.33 deg.)"""
    raw = {"duration_s": 38.0, "seed": 1541019141, "site": {"lat_deg": 14.854, "lon_deg": 78.237, "height_m": 0.0},
           "vehicle": {"kind": "boat", "heading_deg": 33.7, "engine": True, "sea_state": 1, "wave_from_deg": 78.0,
                       "wind_nw_mps": [2.08, 3.66]},
           "manoeuvre": [{"hold_s": 38.0}], "imu": {"grade": "ideal", "rate_hz": 200},
           "strategy": {"method": "static-fine"}}
    f = _final(raw)
    assert _honest(f), f
    # the waves' heading is in the sigma: the ideal IMU alone gyrocompasses to 1e-6 deg
    assert f["heading_sigma_deg"] > 0.1


def test_static_fine_on_a_boat_that_gets_under_way_is_invalid():
    """Member 1050: static-fine on a boat that holds 10 s, then accelerates to 3 m/s and turns: a constant
    speed passes the static test, the filter's own speed (16 m/s by the end) stopped its zero-velocity
    updates (roll 5.9 sigma off, valid); now invalid, the filter's speed named."""
    raw = {"duration_s": 92.0, "seed": 165537020, "site": {"lat_deg": 39.646, "lon_deg": -100.291, "height_m": 0.0},
           "vehicle": {"kind": "boat", "heading_deg": 86.5, "engine": True, "sea_state": 1, "wave_from_deg": 54.0},
           "manoeuvre": [{"hold_s": 10.0}, {"accelerate": {"to_speed_mps": 3.0, "over_s": 12.0}}, {"cruise_s": 7.0},
                         {"turn": {"by_deg": 135.0, "rate_dps": 7.5}}, {"turn": {"by_deg": 165.0, "rate_dps": 5.0}},
                         {"cruise_s": 12.0}],
           "imu": {"grade": "industrial", "rate_hz": 400,
                   "gyro": {"arw_dpsh": 0.0618, "bias_repeatability_dph": 559.0, "bias_instability_dph": 3.79},
                   "accel": {"vrw_ugpsqhz": 37.5, "bias_repeatability_mg": 0.674, "bias_instability_mg": 0.0611}},
           "strategy": {"method": "static-fine", "initial_heading_deg": 86.54, "initial_heading_sigma_deg": 0.51,
                        "coarse_s": 8.0}}
    f = _final(raw)
    assert f["valid"] is False
    msg = [w for w in f["warnings"] if w.startswith("filter speed up to")]
    assert msg, f["warnings"]
    assert float(msg[0].split()[4]) > 2.0  # m/s: the boat's 3 m/s (or more: the filter's drift on top)


def test_multi_position_whose_velocity_diverged_in_the_rotation_is_invalid():
    """Member 1591: a consumer IMU on a boat rotating by 180 deg: the filter's velocity ran off during the
    rotation and never got a zero-velocity update again (74 m/s, roll and pitch 9-11 sigma, valid).  Then invalid
    and locked out (1354 m and 64 m/s off at sigmas of 120 m and 6 m/s); now it restarts from the still vehicle
    and its navigation ends within three of its sigmas (invalid still: its assumption did not hold)."""
    raw = {"duration_s": 65.0, "seed": 1474105188, "site": {"lat_deg": -72.858, "lon_deg": 161.048, "height_m": 0.0},
           "vehicle": {"kind": "boat", "heading_deg": 146.0, "engine": True, "current_nw_mps": [0.67, 0.9],
                       "sea_state": 1, "wave_from_deg": 94.0},
           "manoeuvre": [{"hold_s": 30.0}, {"rotate": {"by_deg": 180.0}}, {"hold_s": 35.0}],
           "imu": {"grade": "consumer", "rate_hz": 100,
                   "gyro": {"arw_dpsh": 0.367, "bias_repeatability_dph": 3300.0, "bias_instability_dph": 44.4,
                            "misalignment_mrad": 0.0, "scale_factor_ppm": 0.0},
                   "accel": {"vrw_ugpsqhz": 379.0, "bias_repeatability_mg": 6.97, "bias_instability_mg": 0.114,
                             "misalignment_mrad": 0.0, "scale_factor_ppm": 0.0}},
           "strategy": {"method": "multi-position", "initial_heading_deg": 147.05, "initial_heading_sigma_deg": 1.92,
                        "coarse_s": 24.0}}
    run = Run(validate_scenario({"name": "member-1591", **raw}, source="test_static_fine_population"))
    f, est = run.run()["final"], run.last_estimate
    assert f["valid"] is False and any(w.startswith("filter speed up to") for w in f["warnings"]), f["warnings"]
    assert any(w.startswith("filter re-initialised from the still vehicle") for w in f["warnings"]), f["warnings"]
    assert f["position_error_m"] < 3.0 * est.position_sigma_m, (f, est.position_sigma_m)
    assert f["velocity_error_mps"] < 3.0 * est.velocity_sigma_mps, (f, est.velocity_sigma_mps)


def test_multi_position_counts_the_gyro_scale_factor_of_its_rotation():
    """Member 1419: a consumer IMU (1 % gyro scale factor) rotated by 180 deg: the rotation reads as
    180 deg (1 + s), 2.5 deg of heading the zero-rate updates cannot tell from the heading (3.9 sigma);
    with the scale factor states, within three sigma."""
    raw = {"duration_s": 69.0, "seed": 809873733, "site": {"lat_deg": 2.686, "lon_deg": 76.784, "height_m": 0.0},
           "vehicle": {"kind": "boat", "heading_deg": 327.2, "engine": True, "current_nw_mps": [0.16, 0.57],
                       "sea_state": 0},
           "manoeuvre": [{"hold_s": 32.0}, {"rotate": {"by_deg": 180.0}}, {"hold_s": 37.0}],
           "imu": {"grade": "consumer", "rate_hz": 100},
           "strategy": {"method": "multi-position", "initial_heading_deg": 327.05, "initial_heading_sigma_deg": 0.55,
                        "coarse_s": 25.0}}
    f = _final(raw)
    assert f["valid"] is True and abs(_z(f, "heading")) < 3.0, f
