"""Coarse alignment strategies and the strategy registry against the paper's closed forms.

Synthetic stationary increments are exact: dtheta = C_bn omega_ie_n dt, dv = C_bn [0, 0, g] dt,
plus fixed biases (body axes), an accelerometer bias drift, and white noise from a Generator.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from alignlab.estimator.alignment.coarse import K_ARW, K_VRW
from alignlab.estimator.alignment.strategies import (
    ARW_FLOOR_RPSS,
    STRATEGIES,
    VRW_FLOOR_MPSPS,
    AlignmentContext,
    Estimate,
    ImuErrorModel,
    Strategy,
    available,
    get_strategy,
)
from alignlab.estimator.nav.strapdown import NavState
from alignlab.models import earth
from alignlab.models.errors import ConfigError
from alignlab.models.rotations import dcm_to_euler, euler_to_dcm
from alignlab.models.truth import Kinematics, TruthIntegrator
from alignlab.models.units import DPH_TO_RPS, DPSH_TO_RPSS, MG_TO_MPS2, UGPSQHZ_TO_MPSSS

RATE = 200.0
NO_ERRORS = ImuErrorModel(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
ROLL, PITCH, HEADING = 0.02, -0.01, math.radians(30.0)
C0 = euler_to_dcm(ROLL, PITCH, HEADING)
E_N, E_W = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
#: latitudes of the latitude-dependent checks: both hemispheres, and away from 45 deg where sin L = cos L
LATS_DEG = (-60.0, 20.0, 45.0, 70.0)


def stationary(lat, duration_s, C_nb=C0, bg_b=(0, 0, 0), ba_b=(0, 0, 0), badot_b=(0, 0, 0),
               arw=0.0, vrw=0.0, rng=None):
    """Increments of an IMU at rest, with fixed biases (rad/s, m/s^2), a bias drift (m/s^3) and white noise."""
    dt = 1.0 / RATE
    m = int(round(duration_s * RATE))
    t = np.arange(1, m + 1) * dt
    g = earth.normal_gravity(lat, 0.0)
    a = np.tile((C_nb.T @ earth.earth_rate_n(lat) + np.asarray(bg_b, float)) * dt, (m, 1))
    u = np.tile((C_nb.T @ np.array([0.0, 0.0, g]) + np.asarray(ba_b, float)) * dt, (m, 1))
    u += np.outer(t - 0.5 * dt, badot_b) * dt
    if arw or vrw:
        a += rng.normal(0.0, arw * math.sqrt(dt), (m, 3))
        u += rng.normal(0.0, vrw * math.sqrt(dt), (m, 3))
    return t, a, u


def run(name, lat, incr, errors=NO_ERRORS, block=200, options=None):
    ctx = AlignmentContext(lat, 0.0, 0.0, RATE, errors, options or {})
    cls = get_strategy(name)
    cls.check(ctx)
    s = cls(ctx)
    t, a, u = incr
    for i in range(0, len(t), block):
        s.process(SimpleNamespace(t_s=t[i:i + block], dtheta_b=a[i:i + block], dv_b=u[i:i + block]), {})
    return s.estimate()


def dpsi(e: Estimate, truth=HEADING):
    return (e.heading_rad - truth + math.pi) % (2 * math.pi) - math.pi


# ---------------------------------------------------------------- registry


def test_registry_and_errors():
    assert {"free-inertial", "level", "gyrocompass", "inertial-frame"} <= set(available())
    assert get_strategy("gyrocompass").uses_earth_rate and not get_strategy("level").uses_earth_rate
    with pytest.raises(ConfigError, match=r"strategy.method: unknown 'nope'; allowed: .*gyrocompass"):
        get_strategy("nope")

    class NeedsGnss(Strategy):
        name = "needs-gnss-test"
        requires = ("gnss",)

    ctx = AlignmentContext(0.5, 0.0, 0.0, RATE, NO_ERRORS, {})
    with pytest.raises(ConfigError, match=r"strategy.method = 'needs-gnss-test' needs \[gnss\]"):
        NeedsGnss.check(ctx)
    NeedsGnss.check(AlignmentContext(0.5, 0.0, 0.0, RATE, NO_ERRORS, {}, sensors=frozenset({"gnss"})))
    assert "needs-gnss-test" not in STRATEGIES
    get_strategy("free-inertial").check(ctx)  # validation happens before the truth exists
    with pytest.raises(ValueError, match="initial_state"):
        get_strategy("free-inertial")(ctx)


@pytest.mark.parametrize("lat_deg", [90.0, -89.5])
def test_poles_refused_for_earth_rate_methods(lat_deg):
    ctx = AlignmentContext(math.radians(lat_deg), 0.0, 0.0, RATE, NO_ERRORS, {})
    for name in ("gyrocompass", "inertial-frame"):
        with pytest.raises(ConfigError, match=rf"site.lat_deg = {lat_deg:g}: {name} needs \|latitude\| <= 89 deg"):
            get_strategy(name).check(ctx)
    get_strategy("level").check(ctx)  # levelling works anywhere
    get_strategy("gyrocompass").check(AlignmentContext(math.radians(89.0), 0.0, 0.0, RATE, NO_ERRORS, {}))


# ---------------------------------------------------------------- level (Eq. 2-4)


@pytest.mark.parametrize("lat_deg", LATS_DEG)
def test_level_error_is_bias_over_g(lat_deg):
    lat = math.radians(lat_deg)
    C = euler_to_dcm(0.0, 0.0, HEADING)
    g = earth.normal_gravity(lat, 0.0)
    b = 1.0 * MG_TO_MPS2
    e = run("level", lat, stationary(lat, 10.0, C, ba_b=(b, 0, 0)))
    assert math.isnan(e.heading_rad) and math.isnan(e.heading_sigma_rad)
    assert e.pitch_rad == pytest.approx(b / g, rel=1e-3) and abs(e.roll_rad) < 1e-9  # forward bias -> +pitch
    e = run("level", lat, stationary(lat, 10.0, C, ba_b=(0, b, 0)))
    assert e.roll_rad == pytest.approx(b / g, rel=1e-3) and abs(e.pitch_rad) < 1e-9  # left bias -> +roll
    e = run("level", lat, stationary(lat, 10.0))  # error free, tilted
    assert abs(e.roll_rad - ROLL) < 1e-12 and abs(e.pitch_rad - PITCH) < 1e-12
    err = ImuErrorModel(0, 0, 0, 0.3 * MG_TO_MPS2, 0.4 * MG_TO_MPS2, 0.0)
    e = run("level", lat, stationary(lat, 10.0), errors=err)
    assert e.roll_sigma_rad == pytest.approx(0.5 * MG_TO_MPS2 / g, rel=1e-6)  # Eq. 3, rss of both (and the 0.5 ug/sqrt(Hz) VRW floor: 5e-8)


@pytest.mark.parametrize("lat_deg", LATS_DEG)
def test_level_sees_the_accelerometer_misalignment_and_its_sigma_counts_it(lat_deg):
    """An accelerometer triad whose x axis picks up M[x, z] = m of the vertical reads m g of gravity: level's
    pitch is off by m (up to the attitude), and the tilt sigma is sqrt((b/g)^2 + m^2), not Eq. 3's b/g alone
    (a level IMU with 0.05 mrad misalignment and a 0.05 mg bias: sqrt(2) x Eq. 3)."""
    import dataclasses

    lat = math.radians(lat_deg)
    C = euler_to_dcm(0.0, 0.0, HEADING)
    g = earth.normal_gravity(lat, 0.0)
    m = 0.5e-3
    t, a, u = stationary(lat, 10.0, C)
    M = np.eye(3)
    M[0, 2] = m
    e = run("level", lat, (t, a, u @ M.T))
    assert e.pitch_rad == pytest.approx(m, rel=1e-3) and abs(e.roll_rad) < 1e-9  # forward axis reads +m g: +pitch
    b = 0.05 * MG_TO_MPS2
    err = ImuErrorModel(0, 0, 0, b, 0.0, 0.0)
    s0 = run("level", lat, stationary(lat, 10.0), errors=err).roll_sigma_rad
    s1 = run("level", lat, stationary(lat, 10.0),
             errors=dataclasses.replace(err, accel_misalignment_rad=b / g)).roll_sigma_rad
    assert s0 == pytest.approx(b / g, rel=1e-4)  # (the white-noise floors and the level resolution: ~6e-5)
    assert s1 == pytest.approx(math.sqrt(2.0) * b / g, rel=1e-4)


# ---------------------------------------------------------------- gyrocompass (Eq. 11-16)


@pytest.mark.parametrize("lat_deg", LATS_DEG)
def test_gyrocompass_east_gyro_bias(lat_deg):
    """Eq. 13 with its sign: a positive East gyro bias gives a heading error -b_E / (Omega cos L)."""
    lat = math.radians(lat_deg)
    wh = earth.OMEGA_IE * math.cos(lat)
    b = 0.05 * DPH_TO_RPS
    e_east_b = C0.T @ -E_W
    e = run("gyrocompass", lat, stationary(lat, 60.0, bg_b=b * e_east_b))
    assert dpsi(e) == pytest.approx(-b / wh, rel=0.01)
    assert abs(e.roll_rad - ROLL) < 1e-12 and abs(e.pitch_rad - PITCH) < 1e-12
    # a North gyro bias changes the horizontal magnitude only (Eq. 12): no first-order heading error
    e = run("gyrocompass", lat, stationary(lat, 60.0, bg_b=b * (C0.T @ E_N)))
    assert abs(dpsi(e)) < 1e-12


@pytest.mark.parametrize("lat_deg", LATS_DEG)
def test_gyrocompass_left_gyro_bias_body_axes_and_sigma(lat_deg):
    """Level IMU at heading 0: East = -Left, so b_L = +0.05 deg/h gives +b_L/(Omega cos L); the
    predicted sigma for 0.1 deg/h repeatability is Eq. 16 (4 deg seclat per deg/h, exactly 57.3/15.04)."""
    lat = math.radians(lat_deg)
    wh = earth.OMEGA_IE * math.cos(lat)
    C = np.eye(3)
    b = 0.05 * DPH_TO_RPS
    e = run("gyrocompass", lat, stationary(lat, 60.0, C, bg_b=(0, b, 0)), errors=ImuErrorModel(
        0.1 * DPH_TO_RPS, 0, 0, 0, 0, 0))
    assert dpsi(e, 0.0) == pytest.approx(b / wh, rel=0.01)
    assert math.degrees(e.heading_sigma_rad) * math.cos(lat) == pytest.approx(
        0.1 * DPH_TO_RPS / earth.OMEGA_IE * 180 / math.pi, rel=1e-5)  # (the ARW floor of a zero-noise model: 3e-6)
    assert math.degrees(e.heading_sigma_rad) * math.cos(lat) == pytest.approx(0.4, rel=0.06)  # Eq. 16 rule of thumb


@pytest.mark.parametrize("lat_deg", LATS_DEG)
def test_gyrocompass_levelling_coupling(lat_deg):
    """A West accelerometer bias tilts the vertical about North and leaks Omega sin L into the
    horizontal: heading error -tan(L) b_W / g (Eq. 35; positive in the southern hemisphere)."""
    lat = math.radians(lat_deg)
    g = earth.normal_gravity(lat, 0.0)
    b = 1.0 * MG_TO_MPS2
    e = run("gyrocompass", lat, stationary(lat, 60.0, ba_b=b * (C0.T @ E_W)))
    # first order in the tilt b/g; the body's own roll and pitch (0.02, 0.01 rad) couple with the tilt
    # in the Euler heading, up to 3 % of b/g (2.4 % of the expected value at 20 deg, where tan L is small)
    assert dpsi(e) == pytest.approx(-math.tan(lat) * b / g, abs=0.03 * b / g)


# ---------------------------------------------------------------- inertial-frame (Eq. 22-36)


@pytest.mark.parametrize("lat_deg", LATS_DEG)
def test_inertial_frame_error_free_and_block_size(lat_deg):
    lat = math.radians(lat_deg)
    incr = stationary(lat, 300.0)
    e = run("inertial-frame", lat, incr)
    assert abs(dpsi(e)) < 2e-6 and abs(e.roll_rad - ROLL) < 1e-7 and abs(e.pitch_rad - PITCH) < 1e-7
    e2 = run("inertial-frame", lat, incr, block=37)
    assert abs(e2.heading_rad - e.heading_rad) < 1e-9
    # below min_duration_s: level only, from the mean specific force in [b0] (the mid-window
    # attitude, off by the Earth rotation over half the window, Omega T / 2 = 1.1e-4 rad)
    e3 = run("inertial-frame", lat, stationary(lat, 3.0))
    assert math.isnan(e3.heading_rad)
    assert abs(e3.roll_rad - ROLL) < earth.OMEGA_IE * 3.0 / 2 and abs(e3.pitch_rad - PITCH) < earth.OMEGA_IE * 3.0 / 2


@pytest.mark.parametrize("lat_deg", LATS_DEG)
def test_inertial_frame_north_accel_bias_drift(lat_deg):
    """Eq. 30 with its sign: a North accelerometer bias drift bdot > 0 gives +bdot / (Omega cos L g)."""
    lat = math.radians(lat_deg)
    g = earth.normal_gravity(lat, 0.0)
    bdot = 1.0 * MG_TO_MPS2 / 1000.0  # 1 micro-g / s: Eq. 31 numerical application, 0.85 deg seclat
    e = run("inertial-frame", lat, stationary(lat, 300.0, badot_b=bdot * (C0.T @ E_N)))
    pred = bdot / (earth.OMEGA_IE * math.cos(lat) * g)
    assert dpsi(e) == pytest.approx(pred, rel=0.05)
    # Eq. 31 quotes 8.5e4 deg seclat per m/s^3 (rounded Omega, g); exactly 57.3 / (Omega g) = 8.0e4
    assert math.degrees(pred) * math.cos(lat) == pytest.approx(0.85, rel=0.1)
    # the gyrocompass does not see a drift to first order (it averages the rate)
    assert abs(dpsi(run("gyrocompass", lat, stationary(lat, 300.0, badot_b=bdot * (C0.T @ E_N))))) < 1e-6


@pytest.mark.parametrize("lat_deg", LATS_DEG)
def test_inertial_frame_gyro_and_accel_bias_signs(lat_deg):
    lat = math.radians(lat_deg)
    wh = earth.OMEGA_IE * math.cos(lat)
    g = earth.normal_gravity(lat, 0.0)
    b = 0.05 * DPH_TO_RPS
    e = run("inertial-frame", lat, stationary(lat, 300.0, bg_b=b * (C0.T @ -E_W)))
    assert dpsi(e) == pytest.approx(-b / wh, rel=0.01)
    ba = 1.0 * MG_TO_MPS2
    e = run("inertial-frame", lat, stationary(lat, 300.0, ba_b=ba * (C0.T @ E_W)))
    assert dpsi(e) == pytest.approx(-math.tan(lat) * ba / g, abs=0.03 * ba / g)  # as in the levelling coupling


def sway_truth(lat, duration_s, heading):
    """A swaying, vibrating IMU: roll 1 deg, pitch 0.5 deg, yaw 0.3 deg oscillations and
    translations of 5-10 cm at 0.1-0.25 Hz (a moored boat), truth increments at 200 Hz."""
    t = np.arange(0, int(duration_s * RATE) + 1) / RATE
    C = euler_to_dcm(math.radians(1.0) * np.sin(2 * np.pi * 0.2 * t + 0.3),
                     math.radians(0.5) * np.sin(2 * np.pi * 0.13 * t + 1.0),
                     heading + math.radians(0.3) * np.sin(2 * np.pi * 0.07 * t + 2.0))
    amp, w, ph = np.array([0.10, 0.08, 0.05]), 2 * np.pi * np.array([0.17, 0.11, 0.23]), np.array([0.5, 1.5, 2.5])
    pos = amp * np.sin(np.outer(t, w) + ph)
    vel = amp * w * np.cos(np.outer(t, w) + ph)
    ti = TruthIntegrator(lat, 0.0, 0.0, Kinematics(t[:1], pos[:1], C[:1], vel[:1]))
    return ti.process(Kinematics(t[1:], pos[1:], C[1:], vel[1:]))


def test_inertial_frame_tolerates_sway():
    lat, heading = math.radians(45.0), math.radians(120.0)
    ch = sway_truth(lat, 300.0, heading)
    incr = (ch.t_s, ch.dtheta_b, ch.dv_b)
    roll, pitch, psi = (float(x) for x in dcm_to_euler(ch.C_nb[-1]))
    e = run("inertial-frame", lat, incr)
    print(f"sway 300 s: inertial-frame heading error {math.degrees(dpsi(e, psi)):.4f} deg")
    assert abs(dpsi(e, psi)) < 1e-3  # 0.06 deg (measured 2e-4 rad)
    assert abs(e.roll_rad - roll) < 2e-5 and abs(e.pitch_rad - pitch) < 2e-5
    e_gc = run("gyrocompass", lat, incr)
    assert abs(dpsi(e_gc, psi)) > 10 * abs(dpsi(e, psi))  # the static method is not static-proof


def test_inertial_frame_noise_factors():
    """K_ARW and K_VRW: std of the t^3/6 coefficient of the fit (regressors t, t^2/2, t^3/6) for
    the double integral of a Wiener process (ARW) and its single integral (VRW), T = 1."""
    n, dt = 1500, 1.0 / 1500
    t = np.arange(1, n + 1) * dt
    X = np.stack([t, t**2 / 2, t**3 / 6], 1)
    h = np.linalg.solve(X.T @ X, X.T)[2]
    L = np.tril(np.ones((n, n)))
    W = L  # W_k = sum of the unit increments; each increment has variance dt
    A_vrw = (L * dt) @ W
    A_arw = (L * dt) @ A_vrw
    assert math.sqrt(np.sum((h @ A_arw) ** 2) * dt) == pytest.approx(K_ARW, rel=0.01)
    assert math.sqrt(np.sum((h @ A_vrw) ** 2) * dt) == pytest.approx(K_VRW, rel=0.01)


@pytest.mark.parametrize("name, duration_s, lat_deg", [("gyrocompass", 60.0, 45.0), ("inertial-frame", 120.0, 45.0),
                                                       ("gyrocompass", 60.0, -60.0)])
def test_monte_carlo_sigma_is_honest(name, duration_s, lat_deg):
    """Biases drawn from the error model, white noise from a Generator: the heading error over its
    sigma has an RMS near 1 (the inertial-frame sigma adds a drift term absent here: a bit below 1);
    also at 60 deg S, where the levelling coupling tan(L) b_a / g changes sign and doubles."""
    lat = math.radians(lat_deg)
    err = ImuErrorModel(0.02 * DPH_TO_RPS, 0.0, 0.01 * DPSH_TO_RPSS, 0.1 * MG_TO_MPS2, 0.0, 20 * UGPSQHZ_TO_MPSSS)
    rng = np.random.default_rng(20240601)
    z = []
    for _ in range(40):
        bg = rng.normal(0.0, err.gyro_bias_rps, 3)
        ba = rng.normal(0.0, err.accel_bias_mps2, 3)
        e = run(name, lat, stationary(lat, duration_s, bg_b=bg, ba_b=ba, arw=err.gyro_arw_rpss,
                                      vrw=err.accel_vrw_mpsps, rng=rng), errors=err, block=2000)
        z.append(dpsi(e) / e.heading_sigma_rad)
    rms = float(np.sqrt(np.mean(np.square(z))))
    print(f"{name}: RMS(heading error / sigma) = {rms:.2f} over {len(z)} runs")
    assert 0.6 < rms < 1.4


# ---------------------------------------------------------------- free-inertial


@pytest.mark.parametrize("lat_deg", LATS_DEG)
def test_free_inertial_stays_at_truth_when_stationary(lat_deg):
    lat = math.radians(lat_deg)
    incr = stationary(lat, 60.0)
    s0 = NavState(0.0, lat, 0.0, 0.0, np.zeros(3), C0)
    err = ImuErrorModel(0.01 * DPH_TO_RPS, 0, 0, 0.05 * MG_TO_MPS2, 0, 0)
    ctx = AlignmentContext(lat, 0.0, 0.0, RATE, err, {}, initial_state=s0)
    cls = get_strategy("free-inertial")
    cls.check(ctx)
    s = cls(ctx)
    t, a, u = incr
    s.process(SimpleNamespace(t_s=t, dtheta_b=a, dv_b=u), {})
    e = s.estimate()
    assert e.t_s == pytest.approx(60.0)
    assert abs(dpsi(e)) < 1e-10 and abs(e.roll_rad - ROLL) < 1e-10 and np.abs(e.v_n).max() < 1e-9
    # the white noises at their floors (an error-free IMU still leaves the strapdown's discretisation)
    assert e.heading_sigma_rad == pytest.approx(math.hypot(0.01 * DPH_TO_RPS * 60.0, ARW_FLOOR_RPSS * math.sqrt(60.0)),
                                                rel=1e-9)
    assert e.velocity_sigma_mps == pytest.approx(math.sqrt((0.05 * MG_TO_MPS2 * 60) ** 2 + VRW_FLOOR_MPSPS**2 * 60
                                                           + (earth.normal_gravity(lat, 0) * 0.01 * DPH_TO_RPS * 1800)
                                                           ** 2), rel=1e-6)


def test_free_inertial_with_an_ideal_imu_keeps_a_floor():
    """Grade ``ideal``: the sigmas are the floors' random walks, not 0 (population seed 1 members 475, 670,
    1017, 1025, 1091, 1505, 1913: 5e-8 to 5e-7 deg of attitude error at a sigma of exactly 0)."""
    lat = math.radians(45.0)
    t, a, u = stationary(lat, 60.0)
    ctx = AlignmentContext(lat, 0.0, 0.0, RATE, NO_ERRORS, {}, initial_state=NavState(0.0, lat, 0.0, 0.0,
                                                                                       np.zeros(3), C0))
    s = get_strategy("free-inertial")(ctx)
    s.process(SimpleNamespace(t_s=t, dtheta_b=a, dv_b=u), {})
    e = s.estimate()
    for sig in (e.roll_sigma_rad, e.pitch_sigma_rad, e.heading_sigma_rad):
        assert sig == pytest.approx(ARW_FLOOR_RPSS * math.sqrt(60.0), rel=1e-6)
    assert e.velocity_sigma_mps == pytest.approx(VRW_FLOOR_MPSPS * math.sqrt(60.0), rel=1e-6)
