"""The paper's rules reproduced by simulation: real MuJoCo car, IMU model, strategies.

Each test states its closed form.  Fixed biases are given in body axes
(F, L, U); with the car at heading psi the East axis in [b] is
``[sin psi, -cos psi, 0]`` and North is ``[cos psi, sin psi, 0]``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from alignlab.envs.run.montecarlo import stats
from alignlab.envs.run.runner import Run
from alignlab.models import earth
from alignlab.models.units import DPH_TO_RPS, MG_TO_MPS2, RAD_TO_DEG
from tests.conftest import make_scenario, truth_for

LAT = 45.0


def ideal_with(gyro=None, accel=None, rate_hz=200):
    imu = {"grade": "ideal", "rate_hz": rate_hz}
    if gyro:
        imu["gyro"] = gyro
    if accel:
        imu["accel"] = accel
    return imu


def run_on_cached(sc, run_index=0):
    return Run(sc, run_index=run_index, truth=truth_for(sc)).run()


def g_at(lat_deg):
    return float(earth.normal_gravity(math.radians(lat_deg), 20.0))


# ----------------------------------------------------------------------------- levelling (Eq. 3)


@pytest.mark.parametrize("bias_mg", [[1.0, 0.0, 0.0], [0.0, -2.0, 0.0]])
def test_levelling_error_is_bias_over_g(bias_mg):
    """Eq. 3: pitch error = b_F / g and roll error = b_L / g (rad), within 5%."""
    sc = make_scenario(duration_s=20.0, manoeuvre=[{"hold_s": 20.0}], imu=ideal_with(accel={"bias_mg": bias_mg}),
                       strategy={"method": "level"})
    f = run_on_cached(sc)["final"]
    g = g_at(LAT)
    exp_pitch = bias_mg[0] * MG_TO_MPS2 / g * RAD_TO_DEG
    exp_roll = bias_mg[1] * MG_TO_MPS2 / g * RAD_TO_DEG
    big, other = ("pitch", "roll") if bias_mg[0] else ("roll", "pitch")
    expected = exp_pitch if big == "pitch" else exp_roll
    assert f[f"{big}_error_deg"] == pytest.approx(expected, rel=0.05)
    assert abs(f[f"{other}_error_deg"]) < 0.05 * abs(expected)
    assert f["heading_error_deg"] is None


# ----------------------------------------------------------------------------- gyrocompass (Eq. 13-16)


@pytest.mark.parametrize("lat_deg", [30.0, 60.0])
def test_gyrocompass_heading_error_from_east_gyro_bias(lat_deg):
    """Eq. 13: heading error = -b_E / (Omega cos L) rad (an East bias turns the
    apparent North towards East, so the heading reads low), within 10%.

    The paper's rounded '4 x bias (deg/h) deg seclat' is 3.81 with WGS84's Omega."""
    psi = 30.0
    b_E_dph = 0.05
    E_b = np.array([math.sin(math.radians(psi)), -math.cos(math.radians(psi)), 0.0])
    bias = (b_E_dph * E_b).tolist()
    sc = make_scenario(duration_s=60.0, manoeuvre=[{"hold_s": 60.0}], site={"lat_deg": lat_deg},
                       imu=ideal_with(gyro={"bias_dph": bias}), strategy={"method": "gyrocompass"})
    f = run_on_cached(sc)["final"]
    expected = -(b_E_dph * DPH_TO_RPS) / (earth.OMEGA_IE * math.cos(math.radians(lat_deg))) * RAD_TO_DEG
    assert f["heading_error_deg"] == pytest.approx(expected, rel=0.10)
    seclat_factor = (180 / math.pi) * DPH_TO_RPS / earth.OMEGA_IE
    assert seclat_factor == pytest.approx(3.81, abs=0.005)


@pytest.mark.slow
def test_gyrocompass_arw_convergence_eq40():
    """Eq. 40 (no bias): std of the heading error at time t = ARW / (sqrt(t) Omega cos L),
    i.e. 3.81 * 60 * ARW[deg/sqrt(h)] / sqrt(t[s]) deg seclat, over 40 Monte Carlo runs, within 25%.

    The truth (a parked car) is simulated once and reused for every draw."""
    arw = 0.005
    sc = make_scenario(duration_s=120.0, manoeuvre=[{"hold_s": 120.0}], imu=ideal_with(gyro={"arw_dpsh": arw}),
                       strategy={"method": "gyrocompass"})
    runs = [run_on_cached(sc, i) for i in range(40)]
    t = np.array(runs[0]["timeline"]["t_s"])
    errs = np.array([r["timeline"]["heading_error_deg"] for r in runs], dtype=float)
    coslat = math.cos(math.radians(LAT))
    for t_check in (30.0, 60.0, 120.0):
        k = int(np.argmin(np.abs(t - t_check)))
        expected = (arw * math.pi / 180 / 60) / math.sqrt(t[k]) / (earth.OMEGA_IE * coslat) * RAD_TO_DEG
        assert np.std(errs[:, k], ddof=1) == pytest.approx(expected, rel=0.25), t_check
    # the filter's own sigma says the same
    assert runs[0]["final"]["heading_sigma_deg"] == pytest.approx(
        (arw * math.pi / 180 / 60) / math.sqrt(120.0) / (earth.OMEGA_IE * coslat) * RAD_TO_DEG, rel=0.25)
    s = stats([r["final"] for r in runs])
    assert s["heading_within_3sigma_fraction"] >= 0.9


# ----------------------------------------------------------------------------- inertial frame (Eq. 30-31)


def test_inertial_frame_north_accel_bias_drift_eq30():
    """Eq. 30: a North accelerometer bias drift b_dot gives a heading error
    b_dot / (Omega cos L g) rad, within 20%.  Heading 0: North is the forward axis.
    Sign: the drift tilts the measured acceleration derivative (East) towards North,
    so the estimated frame turns anticlockwise and the heading reads high."""
    drift_mgps = 1e-3  # 1 micro-g per second, the paper's numerical example
    sc = make_scenario(duration_s=300.0, vehicle={"kind": "car", "heading_deg": 0.0},
                       manoeuvre=[{"hold_s": 300.0}], imu=ideal_with(accel={"bias_drift_mgps": [drift_mgps, 0, 0]}),
                       strategy={"method": "inertial-frame"})
    f = run_on_cached(sc)["final"]
    g = g_at(LAT)
    expected = drift_mgps * MG_TO_MPS2 / (earth.OMEGA_IE * math.cos(math.radians(LAT)) * g) * RAD_TO_DEG
    assert f["heading_error_deg"] == pytest.approx(expected, rel=0.20)


# ----------------------------------------------------------------------------- vibration


#: sensor draws per truth in the engine-idle test: the engine-off and idling runs of one draw share its sensor
#: seed (run index), so the ratio compares the two truths draw by draw and its sensitivity to the vibration does
#: not grow with the draw count (8 draws before: inertial-frame 0.04735 / 0.04735 deg, ratio 1.0000; 4 draws:
#: 0.04068 / 0.04068, 1.0000)
IDLE_DRAWS = 4


def _heading_rms(sc, runs=IDLE_DRAWS):
    finals = [run_on_cached(sc, i)["final"] for i in range(runs)]
    return stats(finals)["heading_error_deg"]["rms"]


@pytest.mark.slow
def test_engine_idle_vibration(record_property):
    """Engine idling, navigation-grade IMU, 300 s: inertial-frame stays within 1.5x of its
    engine-off result (RMS over the same IDLE_DRAWS sensor draws); gyrocompass is reported.  One test for
    both methods: the two 300 s truths (engine off, idling) are simulated once for both."""
    for method in ("inertial-frame", "gyrocompass"):
        common = dict(duration_s=300.0, manoeuvre=[{"hold_s": 300.0}], imu={"grade": "navigation", "rate_hz": 200},
                      strategy={"method": method})
        off = _heading_rms(make_scenario(vehicle={"kind": "car", "heading_deg": 30.0}, **common))
        idle = _heading_rms(make_scenario(vehicle={"kind": "car", "heading_deg": 30.0, "engine_idle": True}, **common))
        record_property(f"{method}_heading_rms_deg_engine_off", off)
        record_property(f"{method}_heading_rms_deg_engine_idle", idle)
        print(f"{method}: heading RMS engine off {off:.4f} deg, idling {idle:.4f} deg, ratio {idle / off:.2f}")
        if method == "inertial-frame":
            assert idle <= 1.5 * off
