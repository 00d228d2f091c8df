"""The MuJoCo quadrotor: hover (still, and holding position in gusts), blade-pass vibration in the
IMU spectrum, translate/turn/yaw in place, parked on the ground and take-off, refusals, and a
yaw-in-place 0/180 deg multi-position alignment end to end."""

from __future__ import annotations

import math

import numpy as np
import pytest

from alignlab.models.errors import ConfigError
from alignlab.models.rotations import dcm_to_euler
from alignlab.models.vehicles.manoeuvres import parse_manoeuvres
from alignlab.models.vehicles.quadrotor import Quadrotor
from tests.conftest import make_scenario, truth_for

DT = 1e-3


def _plan(*items):
    return parse_manoeuvres(list(items))


def _run(q, seconds):
    ks = [q.step(1000) for _ in range(int(seconds))]
    return {f: np.concatenate([getattr(k, f) for k in ks]) for f in ("t_s", "pos_w", "C_nb", "v_n")}


def test_hover_without_disturbance_is_exactly_still():
    q = Quadrotor(_plan({"hold_s": 5}), heading_deg=30.0)
    k0 = q.initial()
    d = _run(q, 3)
    assert np.abs(d["v_n"]).max() < 1e-12
    assert np.abs(d["pos_w"] - k0.pos_w).max() < 1e-12
    assert math.degrees(dcm_to_euler(d["C_nb"][-1])[2]) == pytest.approx(30.0, abs=1e-9)
    assert k0.pos_w[0, 2] == pytest.approx(10.01)                 # altitude 10 m, IMU 1 cm above the CoM


def test_hover_holds_position_in_gusts():
    """Mean wind 3 m/s North + gusts 1 m/s (Gauss-Markov 2 s): the position loop (2 rad/s, with
    integral) holds the hover point within 0.5 m horizontally, 0.1 m vertically (stated tolerance)."""
    q = Quadrotor(_plan({"hold_s": 60}), wind_nw_mps=(3.0, 0.0), gust_sigma_mps=1.0, rng=np.random.default_rng(4))
    k0 = q.initial()
    d = _run(q, 40)
    dev = d["pos_w"] - k0.pos_w
    h = np.hypot(dev[:, 0], dev[:, 1]).max()
    v = np.abs(dev[:, 2]).max()
    r, p, _ = dcm_to_euler(d["C_nb"])
    print(f"hover in gusts: max horizontal {h:.3f} m, vertical {v:.3f} m; tilt std "
          f"{np.degrees(r.std()):.2f} / {np.degrees(p.std()):.2f} deg, mean pitch {np.degrees(p.mean()):.2f} deg")
    assert h < 0.5 and v < 0.1
    # leans into the wind: drag 0.3 x 3 + rho CdA 3^2 / 2 = 1.12 N against m g -> 4.4 deg, heading North
    # with the wind blowing North: thrust tilted South = nose up
    assert np.degrees(p.mean()) == pytest.approx(math.degrees(math.atan(1.12 / (1.5 * 9.80665))), abs=0.5)
    assert h > 0.01                                               # the gusts do move it


def test_blade_pass_vibration_in_the_imu_spectrum():
    """IMU (500 Hz) in hover with rotor vibration at 170 Hz, 1.5 m/s^2: the accelerometer spectrum peaks
    at the blade-pass frequency, with the configured vertical amplitude."""
    from alignlab.models.sensors.imu import ImuModel

    sc = make_scenario(duration_s=4.0, vehicle={"kind": "quadrotor", "rotor_vibration": True, "blade_pass_hz": 170.0,
                                                 "vibration_mps2": 1.5},
                       manoeuvre=[{"hold_s": 4.0}], imu={"grade": "ideal", "rate_hz": 500})
    truth = truth_for(sc)
    imu = ImuModel(sc.imu, sc.physics_hz, np.random.default_rng(0), np.random.default_rng(1))
    blocks = [imu.process(c) for c in truth.chunks]
    f_b = np.concatenate([b.dv_b for b in blocks]) * sc.imu.rate_hz
    w_b = np.concatenate([b.dtheta_b for b in blocks]) * sc.imu.rate_hz
    fz = f_b[:, 2] - f_b[:, 2].mean()
    spec = np.abs(np.fft.rfft(fz))
    f = np.fft.rfftfreq(len(fz), 1.0 / sc.imu.rate_hz)
    peak = f[np.argmax(spec)]
    amp = 2.0 * spec.max() / len(fz)
    # the 500 Hz increments average over 2 ms: sinc attenuation of a 170 Hz sine
    att = abs(np.sinc(170.0 / 500.0))
    print(f"vibration: accel peak at {peak:.2f} Hz, amplitude {amp:.3f} m/s^2 (expected {1.5 * att:.3f} after the "
          f"{1 / 500 * 1e3:.0f} ms integration); gyro rms {np.degrees(w_b.std(0)).round(3)} deg/s")
    assert peak == pytest.approx(170.0, abs=0.5)
    assert amp == pytest.approx(1.5 * att, rel=0.1)
    ws = np.abs(np.fft.rfft(w_b[:, 0] - w_b[:, 0].mean()))
    assert f[np.argmax(ws)] == pytest.approx(170.0, abs=0.5)           # the frame rocks at blade pass too


def test_translate_turn_and_yaw_in_place():
    q = Quadrotor(_plan({"hold_s": 1}, {"accelerate": {"to_speed_mps": 8, "over_s": 4}}, {"cruise_s": 2},
                        {"turn": {"by_deg": 90, "rate_dps": 15}}, {"decelerate": {"to_speed_mps": 0, "over_s": 4}},
                        {"hold_s": 2}, {"rotate": {"by_deg": -180}}, {"hold_s": 3}), heading_deg=0.0)
    d = _run(q, 30)
    t = d["t_s"]
    speed = np.linalg.norm(d["v_n"], axis=1)
    i = np.searchsorted(t, 3.0)
    assert speed[i] == pytest.approx(4.0, abs=0.3)                  # mid-ramp: 2 m/s^2 x 2 s
    assert speed[np.searchsorted(t, 6.5)] == pytest.approx(8.0, abs=0.2)
    h = np.degrees(np.unwrap(dcm_to_euler(d["C_nb"])[2]))
    j = np.searchsorted(t, 13.0) - 1                                # end of the turn (1 + 4 + 2 + 6 s)
    assert h[j] == pytest.approx(90.0, abs=4.0)                    # yaw loop (4 rad/s) lags the 15 deg/s turn
    assert h[np.searchsorted(t, 15.0)] == pytest.approx(90.0, abs=0.5)
    assert d["v_n"][j, 1] == pytest.approx(-8.0, abs=0.3)           # flying East (world y = West)
    assert np.abs(d["pos_w"][:, 2] - 10.01).max() < 0.1             # altitude held
    assert h[-1] == pytest.approx(-90.0, abs=0.5)                   # yawed -180 in place
    assert speed[-1000:].max() < 0.01
    assert q.finished or q.manoeuvre_name == "hold"


def test_parked_on_the_ground_then_take_off():
    q = Quadrotor(_plan({"hold_s": 2}, {"hold_s": 1}, {"rotate": {"by_deg": 90}}, {"hold_s": 5}), start="ground",
                  heading_deg=10.0, altitude_m=5.0, rotor_vibration=True, rng=np.random.default_rng(1))
    k0 = q.initial()
    k = q.step(2500)
    assert np.abs(k.v_n).max() == 0.0 and np.abs(k.pos_w - k0.pos_w).max() == 0.0   # rotors off: frozen
    d = _run(q, 20)
    z = d["pos_w"][:, 2]
    assert z.max() == pytest.approx(5.01, abs=0.15)
    assert np.degrees(dcm_to_euler(d["C_nb"][-1])[2]) == pytest.approx(100.0, abs=0.5)


@pytest.mark.parametrize("items, message", [
    ([{"turn": {"by_deg": 90, "rate_dps": 10}}], "manoeuvre[0].turn: the quadrotor cannot turn below 0.5 m/s (a turn changes the direction of flight"),
    ([{"accelerate": {"to_speed_mps": 20, "over_s": 10}}], "manoeuvre[0].accelerate.to_speed_mps must be <= 15"),
    ([{"accelerate": {"to_speed_mps": 10, "over_s": 1}}], "manoeuvre[0].accelerate.over_s = 1 s needs 10 m/s^2"),
    ([{"accelerate": {"to_speed_mps": 10, "over_s": 5}}, {"turn": {"by_deg": 90, "rate_dps": 30}}],
     "manoeuvre[1].turn.rate_dps = 30 at 10 m/s needs a lateral acceleration of 5.24 m/s^2; the quadrotor can do at most 4.53 m/s^2 (80 % of the 30 deg tilt limit)"),
    ([{"accelerate": {"to_speed_mps": 5, "over_s": 5}}, {"rotate": {"by_deg": 180}}],
     "manoeuvre[1].rotate: the quadrotor rotates by yawing in place in hover and must be stopped first"),
])
def test_quadrotor_refuses_what_it_cannot_do(items, message):
    with pytest.raises(ConfigError) as e:
        Quadrotor.check_plan(parse_manoeuvres(items))
    assert message in str(e.value)


def test_bad_quadrotor_options():
    with pytest.raises(ConfigError, match="vehicle.blade_pass_hz"):
        Quadrotor(_plan({"hold_s": 1}), blade_pass_hz=400.0)             # > physics_hz / 4
    with pytest.raises(ConfigError, match="odometer: the quadrotor has no wheels"):
        make_scenario(vehicle={"kind": "quadrotor"}, odometer={"rate_hz": 10})


def test_yaw_in_place_multi_position_runs_end_to_end():
    """Hover, yaw 180 deg in place, hover: the multi-position strategy runs end to end on the quadrotor
    and its heading lies within 3 sigma of the truth, with a usable sigma (0.56 deg on this draw: the hover is
    not still, so it is well above Eq. 16's 0.054 deg for the navigation-grade bias; no fallback to another
    method: a missing multi-position fails)."""
    from alignlab.envs.run.runner import run_scenario
    from alignlab.envs.scenario.schema import load_scenario

    sc = load_scenario("quad-yaw-multi-position", ['strategy.method="multi-position"', "duration_s=120",
                                                   "manoeuvre=[{hold_s=50},{rotate={by_deg=180}},{hold_s=60}]"])
    res = run_scenario(sc, truth=truth_for(sc))
    fin = res["final"]
    print(f"quadrotor yaw 0/180 (multi-position): heading error {fin['heading_error_deg']:.4f} deg, "
          f"sigma {fin['heading_sigma_deg']:.4f} deg, valid {fin['valid']}")
    assert fin["heading_error_deg"] is not None and fin["heading_sigma_deg"] is not None
    assert abs(fin["heading_error_deg"]) < 3.0 * fin["heading_sigma_deg"]
    assert 0.054 < fin["heading_sigma_deg"] < 1.0
