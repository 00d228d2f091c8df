"""Closed loop: error-free increments from the MuJoCo truth integrate back to the truth.

The 600 s drive (``car-drive-free-inertial``: accelerations, turns, a slope and
engine vibration at mid latitude) is simulated once; the same ideal IMU data
then go through the strapdown with every term, and with each of Earth rate,
transport rate, Coriolis and gravity left out, which must break the check.
"""

from __future__ import annotations

import numpy as np
import pytest

from alignlab.envs.run.runner import Run, rng_for
from alignlab.envs.scenario.schema import load_scenario
from alignlab.estimator.nav.strapdown import NavState, Strapdown
from alignlab.models import earth
from alignlab.models.rotations import dcm_to_rotvec
from alignlab.models.sensors.imu import ImuModel
from tests.conftest import TRUTH_GROUPS, truth_for

ATT_DEG, VEL_MPS, POS_M = 0.001, 0.02, 2.0
#: on the xdist worker of the guard's full run of the same drive (tests/models/test_guard.py): one truth for both
pytestmark = pytest.mark.xdist_group(name=TRUTH_GROUPS["car-drive-free-inertial"])


@pytest.fixture(scope="module")
def drive():
    sc = load_scenario("car-drive-free-inertial")
    truth = truth_for(sc)
    imu = ImuModel(sc.imu, sc.physics_hz, rng_for(sc.seed, "imu.gyro"), rng_for(sc.seed, "imu.accel"))
    blocks = [imu.process(c) for c in truth.chunks]
    return sc, truth, blocks


def _errors(nav0, blocks, final_truth, **switches):
    sd = Strapdown(nav0, **switches)
    for b in blocks:
        sd.process(b.t_s, b.dtheta_b, b.dv_b)
    s = sd.state
    att = np.degrees(np.linalg.norm(dcm_to_rotvec(s.C_nb @ final_truth.C_nb[-1].T)))
    vel = float(np.linalg.norm(s.v_n - final_truth.v_n[-1]))
    d = earth.local_offset_m(final_truth.lat_rad[-1], final_truth.lon_rad[-1], final_truth.h_m[-1],
                             s.lat_rad, s.lon_rad, s.h_m)
    return att, vel, float(np.hypot(d[0], d[1]))


@pytest.mark.slow
def test_drive_has_the_motion_it_claims(drive):
    sc, truth, _ = drive
    speed = np.concatenate([np.linalg.norm(c.v_n[:, :2], axis=1) for c in truth.chunks])
    assert speed.max() > 15.0  # accelerations up to 18 m/s
    C_end = truth.chunks[-1].C_nb[-1]
    assert np.degrees(np.linalg.norm(dcm_to_rotvec(C_end @ truth.initial.C_nb.T))) > 10.0  # it turned


@pytest.mark.slow
def test_free_inertial_stays_on_the_truth(drive):
    """Ideal IMU, exact start: within 0.001 deg, 0.02 m/s and 2 m horizontal after 600 s."""
    sc, truth, _ = drive
    res = Run(sc, truth=truth).run()
    f = res["final"]
    assert f["t_s"] == pytest.approx(600.0)
    for k in ("heading_error_deg", "roll_error_deg", "pitch_error_deg"):
        assert abs(f[k]) < ATT_DEG, (k, f[k])
    assert f["velocity_error_mps"] < VEL_MPS
    assert f["horizontal_position_error_m"] < POS_M
    print("free-inertial after 600 s:", {k: f[k] for k in ("heading_error_deg", "roll_error_deg", "pitch_error_deg",
                                                         "velocity_error_mps", "horizontal_position_error_m")})


@pytest.mark.slow
def test_direct_strapdown_matches(drive):
    sc, truth, blocks = drive
    i0 = truth.initial
    nav0 = NavState(i0.t_s, i0.lat_rad, i0.lon_rad, i0.h_m, np.array(i0.v_n), np.array(i0.C_nb))
    att, vel, pos = _errors(nav0, blocks, truth.chunks[-1])
    assert att < ATT_DEG and vel < VEL_MPS and pos < POS_M


@pytest.mark.slow
@pytest.mark.parametrize("term", ["earth_rate", "transport_rate", "coriolis", "gravity"])
def test_check_fails_without_each_term(drive, term):
    """Leaving one term of the navigation equations out breaks at least one bound."""
    sc, truth, blocks = drive
    i0 = truth.initial
    nav0 = NavState(i0.t_s, i0.lat_rad, i0.lon_rad, i0.h_m, np.array(i0.v_n), np.array(i0.C_nb))
    att, vel, pos = _errors(nav0, blocks, truth.chunks[-1], **{term: False})
    print(f"without {term}: attitude {att:.5f} deg, velocity {vel:.4f} m/s, position {pos:.2f} m")
    assert att > ATT_DEG or vel > VEL_MPS or pos > POS_M


def test_stationary_ideal_imu_reads_earth_rate_and_gravity():
    """Parked car, engine off, ideal IMU: omega_ib_b = C_bn omega_ie_n (1e-9 rad/s) and
    f_b = C_bn [0, 0, g] (1e-6 m/s^2), sample by sample."""
    sc = load_scenario("parked-gyrocompass", ["imu.grade='ideal'", "duration_s=20",
                                              "manoeuvre=[{hold_s=20}]"])
    truth = truth_for(sc)
    imu = ImuModel(sc.imu, sc.physics_hz, rng_for(sc.seed, "imu.gyro"), rng_for(sc.seed, "imu.accel"))
    dt = 1.0 / sc.imu.rate_hz
    for chunk in truth.chunks:
        b = imu.process(chunk)
        C_bn = np.swapaxes(chunk.C_nb[4::5], -1, -2)
        w_exp = C_bn @ earth.earth_rate_n(sc.lat_rad)
        g = earth.normal_gravity(chunk.lat_rad[4::5], chunk.h_m[4::5])
        f_exp = C_bn @ np.array([0.0, 0.0, 1.0]) * g[:, None]
        assert np.abs(b.dtheta_b / dt - w_exp).max() < 1e-9
        assert np.abs(b.dv_b / dt - f_exp).max() < 1e-6
