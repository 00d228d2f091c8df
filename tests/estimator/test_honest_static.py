"""Static strategies check their own assumption (issue #14): motion in the window is measured and
either inflates the sigma by its effect or makes the result invalid, with a warning naming the cause."""

from __future__ import annotations

import math

import pytest

from alignlab.envs.run.runner import Run
from alignlab.estimator.alignment.motion import transport_heading_rad
from alignlab.models.earth import OMEGA_IE
from tests.conftest import TRUTH_GROUPS, make_scenario, truth_for


def _final(sc) -> dict:
    return Run(sc, truth=truth_for(sc)).run()["final"]


DRIVE = [{"hold_s": 5.0}, {"accelerate": {"to_speed_mps": 5.0, "over_s": 5.0}},
         {"turn": {"by_deg": 90.0, "rate_dps": 10.0}}]


@pytest.mark.parametrize("method", ["gyrocompass", "level"])
def test_static_method_on_a_car_that_drives_and_turns_is_invalid(method):
    sc = make_scenario(duration_s=20.0, manoeuvre=DRIVE, strategy={"method": method})
    f = _final(sc)
    assert f["valid"] is False
    rot = [w for w in f["warnings"] if w.startswith("rotation in window")]
    assert rot, f["warnings"]
    deg = float(rot[0].split(":")[1].split()[0])
    assert 80.0 < deg < 100.0  # the 90 deg turn (plus a little Earth rate and the ramp's yaw)


def test_parked_car_stays_valid_and_silent():
    sc = make_scenario(duration_s=30.0, manoeuvre=[{"hold_s": 30.0}])
    f = _final(sc)
    assert f["valid"] is True and f["warnings"] == []


def test_gyrocompass_with_a_consumer_imu_cannot_find_north():
    sc = make_scenario(duration_s=10.0, manoeuvre=[{"hold_s": 10.0}], imu={"grade": "consumer", "rate_hz": 100})
    f = _final(sc)
    assert f["valid"] is False
    assert any(w.startswith("cannot find North: gyro bias") and "horizontal Earth rate" in w for w in f["warnings"])


def test_drifting_boat_gyrocompass_sigma_includes_eq21():
    """Built-in boat-drifting-gyrocompass: 2 m/s North current at 45 deg, ideal IMU; Eq. 21 gives
    v_N / (R Omega cos L) = 0.35 deg, and the error (0.336 deg) must lie within it."""
    from alignlab.envs.scenario.schema import load_scenario

    sc = load_scenario("boat-drifting-gyrocompass")
    f = Run(sc).run()["final"]
    eq21 = math.degrees(2.0 / (6.389e6 * OMEGA_IE * math.cos(math.radians(45.0))))
    assert f["heading_sigma_deg"] == pytest.approx(eq21, rel=0.01)
    assert abs(f["heading_error_deg"]) < 2.0 * f["heading_sigma_deg"]
    assert f["valid"] is True and any("Eq. 21" in w for w in f["warnings"])


def test_transport_heading_formula():
    from alignlab.estimator.alignment.strategies import AlignmentContext, ImuErrorModel

    ctx = AlignmentContext(math.radians(60.0), 0.0, 0.0, 100.0, ImuErrorModel(0, 0, 0, 0, 0, 0))
    # 1 m/s North at 60 deg: 1 / (6.39e6 * 7.29e-5 * 0.5) = 4.3e-3 rad (0.123 deg: 0.13 x V_N x sec L / 2... Eq. 21)
    assert transport_heading_rad(ctx, 1.0) == pytest.approx(1.0 / (6.394e6 * OMEGA_IE * 0.5), rel=2e-3)
    assert transport_heading_rad(ctx, -1.0) == transport_heading_rad(ctx, 1.0)


#: the drifting launch in sea state 2 (issue 16's hulls and cos-2s seas roll, pitch and yaw it together)
_YAWING_BOAT = dict(duration_s=60.0, manoeuvre=[{"hold_s": 60.0}],
                    vehicle={"kind": "boat", "heading_deg": 30.0, "engine": False, "sea_state": 2},
                    dual_antenna={}, strategy={"method": "dual-antenna"},
                    site={"lat_deg": 45.0, "lon_deg": -4.5, "height_m": 0.0})


def test_dual_antenna_on_a_yawing_drifting_boat_is_honest():
    """Sea state 2, engine off: the boat yaws, rolls and pitches; each baseline fix is carried to the end by the
    full attitude integrated from the gyros, so the heading at the end is right within its sigma (averaging the
    moving heading was 2-3 deg at 0.005 deg; a carry with the rate about the mean vertical alone, 0.082 deg at
    0.0041 deg: it missed the coupling of the pitch rate with the roll)."""
    sc = make_scenario(**_YAWING_BOAT)
    f = _final(sc)
    assert f["heading_sigma_deg"] is not None and f["heading_error_deg"] is not None
    assert abs(f["heading_error_deg"]) < 3.0 * f["heading_sigma_deg"], f
    assert f["heading_sigma_deg"] < 0.01, f  # Eq. 44 over 300 fixes: 0.0717 / sqrt(300) = 0.0041 deg
    assert f["valid"] is True, f


def test_dual_antenna_sigma_is_honest_over_sensor_draws_and_a_wrong_carry_fails():
    """Monte Carlo over sensor draws on one yawing-boat truth (the truth of the test above, reused): the heading
    error over its sigma has an RMS in [0.6, 1.5] (60 draws: 1.11) and the sigma stays at the fixes' Eq. 44 value
    (0.0041-0.0046 deg).  The same data with the gyro increments' sign flipped (a carry turning the wrong way)
    must fail the same check: its fixes, carried apart, spread by the hull's yaw, which the sigma owns up to (or
    the error is out of its sigma)."""
    from types import SimpleNamespace

    import numpy as np

    from alignlab.estimator.alignment.heading import DualAntennaHeading
    from alignlab.models.rotations import dcm_to_euler

    sc = make_scenario(**_YAWING_BOAT)

    def z_and_sigma(est, truth) -> tuple[float, float]:
        err = (est.heading_rad - float(dcm_to_euler(truth.C_nb[-1])[2]) + math.pi) % (2.0 * math.pi) - math.pi
        return err / est.heading_sigma_rad, math.degrees(est.heading_sigma_rad)

    good, wrong = [], []
    for k in range(12):
        run = Run(sc, run_index=k, truth=truth_for(sc))
        flipped = DualAntennaHeading(run.ctx)
        while run.step():
            b = run.last_imu
            flipped.process(SimpleNamespace(t_s=b.t_s, dtheta_b=-np.asarray(b.dtheta_b), dv_b=b.dv_b), run.last_aids)
        good.append(z_and_sigma(run.last_estimate, run.last_truth))
        wrong.append(z_and_sigma(flipped.estimate(), run.last_truth))

    def passes(rows) -> bool:
        z, s = np.array(rows).T
        nrms = float(np.sqrt(np.mean(z * z)))
        return 0.6 <= nrms <= 1.5 and float(np.max(np.abs(z))) < 4.0 and float(np.max(s)) < 0.006

    assert passes(good), good
    assert not passes(wrong), wrong


def test_inertial_frame_on_a_rocking_yawing_hull_is_valid_and_honest():
    """The drifting launch in sea state 2 rolls, pitches and yaws beyond the static allowance; inertial-frame
    compensates the rotation with the gyros, so the rotation itself is no error (counted as a rate it made
    boat-sea-state 'no usable heading': 1055 deg).  What the fit leaves (heave and sway, 0.01 m RMS over 60 s)
    enters the sigma by its first-order effect: 0.29-0.32 deg on 60 s (1.7-2.0 deg with the 3x Cauchy-Schwarz
    bound before); the error (0.05-0.42 deg) is within it, and without it (0.15 deg from the still-case terms)
    it would be up to 4 sigma off."""
    sc = make_scenario(**{**_YAWING_BOAT, "strategy": {"method": "inertial-frame"}})
    for k in range(3):
        f = Run(sc, run_index=k, truth=truth_for(sc)).run()["final"]
        assert f["valid"] is True, f["warnings"]
        assert any(w.startswith("motion left in the inertial-frame fit") for w in f["warnings"]), f["warnings"]
        assert abs(f["heading_error_deg"]) < 3.0 * f["heading_sigma_deg"] < 10.0, f


#: population seed 1 members 104 (a car's tight 270 deg turn, tactical IMU, 13.8 sigma off when the rotation term
#: was dropped) and 124 (a quadrotor hovering in 1 m/s gusts, ideal IMU: 1.9 deg at a zero sigma)
_BLUNT = {
    "car-rotates": dict(duration_s=36.0, seed=584083322, manoeuvre=[{"hold_s": 15.0}, {"rotate": {"by_deg": 270.0}},
                                                                  {"hold_s": 21.0}],
                        site={"lat_deg": -75.838, "lon_deg": 99.378, "height_m": 1934.0},
                        vehicle={"kind": "car", "heading_deg": 352.8}, imu={"grade": "tactical", "rate_hz": 200},
                        strategy={"method": "inertial-frame"}),
    "quadrotor-gusts": dict(duration_s=40.0, seed=1691176663, manoeuvre=[{"hold_s": 40.0}],
                            site={"lat_deg": 71.448, "lon_deg": -40.108, "height_m": 794.0},
                            vehicle={"kind": "quadrotor", "heading_deg": 21.5, "start": "hover", "altitude_m": 17.0,
                                     "wind_nw_mps": [-1.47, -2.5], "gust_sigma_mps": 1.0},
                            imu={"grade": "ideal", "rate_hz": 100}, strategy={"method": "inertial-frame"}),
}


@pytest.mark.parametrize("case", sorted(_BLUNT))
def test_inertial_frame_still_catches_a_vehicle_that_wanders(case):
    """The blunt cases stay caught: the motion the fit leaves (2.2 m and 0.076 m RMS) is in the sigmas.  The car's
    turn makes the heading sigma hundreds of degrees, 'no usable heading', invalid; the quadrotor in gusts (ideal
    IMU, 1.9 deg off at a zero sigma before) is valid at an honest 14 deg (the residual's first-order effect, no
    longer a worst-case bound), or invalid: never a small sigma on that error."""
    f = _final(make_scenario(**_BLUNT[case]))
    assert any(w.startswith("motion left in the inertial-frame fit") for w in f["warnings"]), f["warnings"]
    if case == "car-rotates":
        assert f["valid"] is False, f
        assert any("no usable heading" in w for w in f["warnings"]), f["warnings"]
    elif f["valid"]:
        for a in ("heading", "roll", "pitch"):
            assert abs(f[f"{a}_error_deg"]) < 3.0 * f[f"{a}_sigma_deg"], (a, f)


@pytest.mark.slow
@pytest.mark.xdist_group(name=TRUTH_GROUPS["boat-sea-state"])  # the guard's full run shares the truth
def test_boat_sea_state_passes_its_expect():
    """Built-in boat-sea-state (the launch drifting in sea state 4, 600 s, waves abeam): inertial-frame is valid,
    -0.011 deg at a 0.11 deg sigma (was 'no usable heading', a 1055 deg sigma from 33 deg of yaw rocking)."""
    from alignlab.envs.run.score import expect_block
    from alignlab.envs.scenario.schema import load_scenario

    sc = load_scenario("boat-sea-state")
    res = Run(sc, truth=truth_for(sc)).run()
    assert expect_block(sc, res)["expect"]["passed"], res["final"]
    f = res["final"]
    assert f["valid"] is True and abs(f["heading_error_deg"]) < 3.0 * f["heading_sigma_deg"] < 0.5, f


@pytest.mark.parametrize("lat_deg", [45.0, 60.0])
def test_inertial_frame_converges_on_ideal_data(lat_deg):
    """Zero-error increments of a still IMU over 1800 s: the fixed point is solved to convergence
    (3 iterations left -4.7e-3 deg at 45N and -8.7e-3 deg at 60N, growing as T^3)."""
    from types import SimpleNamespace

    import numpy as np

    from alignlab.estimator.alignment.coarse import InertialFrame
    from alignlab.estimator.alignment.strategies import AlignmentContext, ImuErrorModel
    from alignlab.models.earth import earth_rate_n, normal_gravity
    from alignlab.models.rotations import euler_to_dcm

    lat, rate, psi = math.radians(lat_deg), 50.0, math.radians(30.0)
    s = InertialFrame(AlignmentContext(lat, 0.0, 0.0, rate, ImuErrorModel(0, 0, 0, 0, 0, 0)))
    C = euler_to_dcm(math.radians(1.0), math.radians(-2.0), psi)
    w_b, f_b = C.T @ earth_rate_n(lat), C.T @ np.array([0.0, 0.0, float(normal_gravity(lat, 0.0))])
    n, dt = int(rate), 1.0 / rate
    for k in range(1800):
        t = (k * n + np.arange(1, n + 1)) * dt
        s.process(SimpleNamespace(t_s=t, dtheta_b=np.tile(w_b * dt, (n, 1)), dv_b=np.tile(f_b * dt, (n, 1))), {})
    e = s.estimate()
    err = math.degrees((e.heading_rad - psi + math.pi) % (2.0 * math.pi) - math.pi)
    assert abs(err) < 1e-6


def test_inertial_frame_on_a_boat_underway_is_invalid_or_honest():
    """A boat cruising at 5 m/s: the fit's velocity term shows the motion (5.7 deg at 76 sigma before)."""
    sc = make_scenario(duration_s=120.0, manoeuvre=[{"accelerate": {"to_speed_mps": 5.0, "over_s": 10.0}},
                                                    {"cruise_s": 110.0}],
                       vehicle={"kind": "boat", "heading_deg": 30.0, "engine": True, "sea_state": 0},
                       strategy={"method": "inertial-frame"}, site={"lat_deg": 45.0, "lon_deg": -4.5, "height_m": 0.0})
    f = _final(sc)
    if f["valid"]:
        assert abs(f["heading_error_deg"]) < 3.0 * f["heading_sigma_deg"], f
    else:
        assert any(w.startswith("vehicle moved") for w in f["warnings"]), f["warnings"]


@pytest.mark.parametrize("method", ["static-fine", "multi-position"])
def test_fine_static_methods_on_a_car_that_drives_and_turns_are_invalid(method):
    """The car drives off after 5 s and turns 90 deg: static-fine's filter never starts (its coarse stage
    needs 30 s still) and it levelled on the steady turn, which its static detector passes (no change
    between windows): roll 5.3 deg off at a 0.003 deg sigma, valid, no warning.  Now the motion before the
    filter starts is judged as a static method's window: invalid, the rotation and the acceleration named,
    the acceleration's tilt in the roll and pitch sigma."""
    man = DRIVE if method == "static-fine" else \
        DRIVE + [{"decelerate": {"to_speed_mps": 0.0, "over_s": 5.0}}, {"rotate": {"by_deg": 180.0}}, {"hold_s": 20.0}]
    sc = make_scenario(duration_s=20.0 if method == "static-fine" else 40.0, manoeuvre=man, strategy={"method": method})
    f = _final(sc)
    assert f["valid"] is False, f
    rot = [w for w in f["warnings"] if w.startswith("rotation in window")]
    assert rot and any(w.startswith("acceleration in window") for w in f["warnings"]), f["warnings"]
    assert float(rot[0].split(":")[1].split()[0]) > 80.0  # the 90 deg turn at least
    if method == "static-fine":  # it levelled on the turn
        assert abs(f["roll_error_deg"]) > 1.0 and abs(f["roll_error_deg"]) < 3.0 * f["roll_sigma_deg"]


def test_static_fine_passes_on_its_coarse_methods_warnings():
    """static-fine on the drifting boat (2 m/s North current, declared): its inner gyrocompass sees the
    Eq. 21 transport term; that warning reaches the static-fine verdict (it was dropped)."""
    from alignlab.envs.scenario.schema import load_scenario, validate_scenario

    d = dict(load_scenario("boat-drifting-gyrocompass").raw)
    d["strategy"] = {"method": "static-fine", "coarse": "gyrocompass"}
    d["duration_s"] = 40.0
    d["manoeuvre"] = [{"hold_s": 40.0}]
    f = Run(validate_scenario(d)).run()["final"]
    assert any(w.startswith("North speed 2 m/s (declared drift)") and "Eq. 21" in w for w in f["warnings"]), f
