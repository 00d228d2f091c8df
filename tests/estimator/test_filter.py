"""The error-state filter against closed forms: Kalman algebra, van Loan, attitude-error signs, the gate."""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter

from alignlab.estimator.nav.filter import (
    InsFilter,
    ProcessNoise,
    StateLayout,
    _chi2_ppf,
    _joseph_update,
    attitude_error_jacobian,
    discretize,
    van_loan,
)
from alignlab.estimator.nav.measurements import gnss_position
from alignlab.estimator.nav.strapdown import NavState, Strapdown, exp_so3
from alignlab.models.earth import earth_rate_n, normal_gravity
from alignlab.models.rotations import dcm_to_euler, dcm_to_rotvec, euler_to_dcm, rotvec_to_dcm

LAT = math.radians(45.0)
RATE = 200.0


def _filter(C_nb=None, sigma=None, layout=None, lat=LAT) -> InsFilter:
    C = euler_to_dcm(0.0, 0.0, math.radians(30.0)) if C_nb is None else C_nb
    nav = NavState(0.0, lat, 0.0, 0.0, np.zeros(3), C)
    s = sigma or {"pos": 1.0, "vel": 0.1, "att": 1e-3, "bg": 1e-6, "ba": 1e-3}
    return InsFilter(nav, s, ProcessNoise(0.0, 0.0), layout or StateLayout(), RATE)


def _static_increments(C_nb, n, dt=1.0 / RATE, lat=LAT):
    g = float(normal_gravity(lat, 0.0))
    w_b = C_nb.T @ earth_rate_n(lat)
    f_b = C_nb.T @ np.array([0.0, 0.0, g])
    t = dt * np.arange(1, n + 1)
    return t, np.tile(w_b * dt, (n, 1)), np.tile(f_b * dt, (n, 1))


def test_filterpy_update_is_joseph_form():
    src = inspect.getsource(KalmanFilter.update)
    assert "I_KH = self._I - dot(self.K, H)" in src
    assert "dot(dot(I_KH, self.P), I_KH.T) + dot(dot(self.K, R), self.K.T)" in src


@pytest.mark.parametrize("m", [1, 3, 6])
def test_compiled_update_equals_filterpy(m):
    """The filter's compiled Joseph-form update (``_joseph_update``) against filterpy's
    ``KalmanFilter.update`` from a zero state: the same gain, error estimate and covariance on a random
    27-state prior with a correlated measurement noise; and the covariance it leaves is symmetric."""
    rng = np.random.default_rng(m)
    n = 27
    A = rng.standard_normal((n, n))
    P = A @ A.T / n + 1e-3 * np.eye(n)
    H = rng.standard_normal((m, n))
    B = rng.standard_normal((m, m))
    R = B @ B.T / m + 0.1 * np.eye(m)
    z = rng.standard_normal(m)
    kf = KalmanFilter(dim_x=n, dim_z=m)
    kf.x = np.zeros((n, 1))
    kf.P = P.copy()
    kf.update(z.reshape(m, 1), R, H)
    P1 = P.copy()
    dx = np.empty(n)
    _joseph_update(P1, z, H, R, dx)
    np.testing.assert_allclose(dx, kf.x[:, 0], rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(P1, 0.5 * (kf.P + kf.P.T), rtol=1e-9, atol=1e-13)
    assert np.array_equal(P1, P1.T)
    # the update shrinks the covariance along H: H P+ H^T = R - R S^-1 R (the information form)
    S = H @ P @ H.T + R
    np.testing.assert_allclose(H @ P1 @ H.T, R - R @ np.linalg.solve(S, R), rtol=1e-8, atol=1e-12)


def test_scalar_update_equals_hand_computation():
    f = _filter()
    n = f.n
    p, r, z = 0.04, 0.01, 0.3  # prior variance of the North velocity error, measurement variance, innovation
    f.P = np.eye(n) * 1e-6
    f.P[3, 3] = p
    v0 = f.nav.v_n.copy()
    H = np.zeros((1, n))
    H[0, 3] = 1.0
    assert f.update("test", np.array([z]), H, np.array([[r]]), gate=False)
    k = p / (p + r)
    assert f.P[3, 3] == pytest.approx(p * r / (p + r), rel=1e-12)
    # the estimated error k z is removed from the nominal state (estimate minus truth)
    assert f.nav.v_n[0] - v0[0] == pytest.approx(-k * z, rel=1e-12)


def test_two_state_correlated_update_equals_hand_computation():
    f = _filter()
    n = f.n
    p1, p2, c, r, z = 0.04, 1e-4, 1.5e-3, 0.01, 0.2  # vel N, att U (heading) and their covariance
    f.P = np.eye(n) * 1e-8
    f.P[3, 3], f.P[8, 8], f.P[3, 8] = p1, p2, c
    f.P[8, 3] = c
    C0 = f.nav.C_nb
    H = np.zeros((1, n))
    H[0, 3] = 1.0
    f.update("test", np.array([z]), H, np.array([[r]]), gate=False)
    s = p1 + r
    assert f.P[8, 8] == pytest.approx(p2 - c * c / s, rel=1e-10)
    assert f.P[3, 8] == pytest.approx(c - p1 * c / s, rel=1e-10)
    # heading correction: psi_U estimate = c z / s; the heading estimate goes down by it
    dpsi = c * z / s
    dh = math.remainder(float(dcm_to_euler(f.nav.C_nb)[2] - dcm_to_euler(C0)[2]), 2 * math.pi)
    assert dh == pytest.approx(-dpsi, rel=1e-6)


def test_van_loan_constant_velocity_model_matches_analytic():
    q, T = 0.7, 0.3
    F = np.array([[0.0, 1.0], [0.0, 0.0]])
    Qc = np.diag([0.0, q])
    Phi_a = np.array([[1.0, T], [0.0, 1.0]])
    Qd_a = q * np.array([[T**3 / 3, T**2 / 2], [T**2 / 2, T]])
    Phi, Qd = van_loan(F, Qc, T)
    np.testing.assert_allclose(Phi, Phi_a, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(Qd, Qd_a, rtol=1e-12, atol=1e-14)
    Phi2, Qd2 = discretize(F, Qc, T)  # F^2 = 0: the second-order form is exact here
    np.testing.assert_allclose(Phi2, Phi_a, rtol=1e-12)
    np.testing.assert_allclose(Qd2, Qd_a, rtol=1e-12)


def test_second_order_discretisation_error_is_third_order():
    rng = np.random.default_rng(1)
    F = rng.normal(size=(6, 6))
    A = rng.normal(size=(6, 6))
    Qc = A @ A.T
    errs = []
    for T in (0.02, 0.01):
        Phi, Qd = van_loan(F, Qc, T)
        Phi2, Qd2 = discretize(F, Qc, T)
        errs.append((np.abs(Phi2 - Phi).max(), np.abs(Qd2 - Qd).max()))
    # halving T divides the truncation errors by ~8 (Phi, O(T^3)) and ~16 (Qd, O(T^4))
    assert 6.0 < errs[0][0] / errs[1][0] < 10.0
    assert 12.0 < errs[0][1] / errs[1][1] < 20.0


@pytest.mark.parametrize("euler_deg", [(0.0, 0.0, 30.0), (3.0, -2.0, 137.0), (-10.0, 15.0, 250.0)])
def test_attitude_error_jacobian_against_dcm_to_euler(euler_deg):
    C = euler_to_dcm(*np.radians(euler_deg))
    M = attitude_error_jacobian(C)
    rng = np.random.default_rng(2)
    psi = 1e-6 * rng.normal(size=3)
    C_est = rotvec_to_dcm(-psi) @ C  # C_est = (I - [psi x]) C
    d = np.array(dcm_to_euler(C_est)) - np.array(dcm_to_euler(C))
    d[2] = math.remainder(d[2], 2 * math.pi)
    np.testing.assert_allclose(d, np.linalg.solve(M, psi), rtol=1e-4, atol=1e-12)


def test_heading_error_is_plus_psi_up():
    """A heading error dH (estimate minus truth, clockwise) is psi_U = +dH for a level body."""
    C = euler_to_dcm(0.0, 0.0, math.radians(30.0))
    C_est = euler_to_dcm(0.0, 0.0, math.radians(30.0) + 1e-4)
    P = C_est @ C.T  # = I - [psi x]
    psi = np.array([P[2, 1] - P[1, 2], P[0, 2] - P[2, 0], P[1, 0] - P[0, 1]]) * -0.5
    assert psi[2] == pytest.approx(1e-4, rel=1e-6)
    assert abs(psi[0]) < 1e-12 and abs(psi[1]) < 1e-12


LATS_DEG = (-60.0, 20.0, 45.0, 70.0)


@pytest.mark.parametrize("lat_deg", LATS_DEG)
def test_gyro_bias_error_grows_heading_error_with_the_right_sign(lat_deg):
    """The filter over-estimates the Up gyro bias by b: its corrected rate under-reads the
    anticlockwise rotation, so its heading grows (clockwise): +b t, and so does P's model (F[att, bg] = C)."""
    lat = math.radians(lat_deg)
    C = euler_to_dcm(0.0, 0.0, math.radians(30.0))
    f = _filter(C, lat=lat)
    b = 1e-5  # rad/s
    f.bg = np.array([0.0, 0.0, b])
    t, a, u = _static_increments(C, 2000, lat=lat)
    f.propagate(t, a, u)
    dh = math.remainder(float(dcm_to_euler(f.nav.C_nb)[2]) - math.radians(30.0), 2 * math.pi)
    assert dh == pytest.approx(b * t[-1], rel=2e-3)
    Fm = f.dynamics_matrix(np.zeros((3, 3)), np.zeros((3, 3)), lat, 0.0, np.zeros(3), C)
    # d(psi_U)/dt per unit of the bias estimate error (estimate minus truth) along body Up
    assert Fm[8, 11] == pytest.approx(1.0)


@pytest.mark.parametrize("lat_deg", LATS_DEG)
def test_tilt_error_propagates_into_velocity_as_F_says(lat_deg):
    """A strapdown started with a tilt error psi_N against a perfect one: after 1 s the
    velocity error is [f_n x] psi t (West error +g psi_N t): the vel-att block of F."""
    lat = math.radians(lat_deg)
    C = euler_to_dcm(0.0, 0.0, math.radians(30.0))
    psi = np.array([2e-4, -1e-4, 0.0])
    truth = Strapdown(NavState(0.0, lat, 0.0, 0.0, np.zeros(3), C))
    est = Strapdown(NavState(0.0, lat, 0.0, 0.0, np.zeros(3), rotvec_to_dcm(-psi) @ C))
    t, a, u = _static_increments(C, 200, lat=lat)
    dv = est.process(t, a, u).v_n[-1] - truth.process(t, a, u).v_n[-1]
    f = _filter(C, lat=lat)
    g = float(normal_gravity(lat, 0.0))
    C_diag_f = C @ np.diag(C.T @ [0.0, 0.0, g])  # mean C diag(f_b) at rest
    Fm = f.dynamics_matrix(C_diag_f, np.zeros((3, 3)), lat, 0.0, np.zeros(3), C)
    pred = Fm[3:6, 6:9] @ psi * t[-1]
    np.testing.assert_allclose(dv, pred, rtol=2e-3, atol=1e-6)  # vertical: second order (g psi^2 / 2)
    assert dv[1] == pytest.approx(g * psi[0] * t[-1], rel=2e-3)


def test_gate_rejects_a_10_sigma_outlier_and_records_it():
    f = _filter()
    nav = f.nav
    sig = 0.03
    f.P[:3, :3] = np.eye(3) * 0.01**2
    P0 = f.P.copy()
    s_tot = math.sqrt(sig**2 + 0.01**2)
    from alignlab.models.earth import radii

    R_N, _ = radii(nav.lat_rad)
    lat_bad = nav.lat_rad + 10.0 * s_tot / (float(R_N) + nav.h_m)
    assert not f.update(*gnss_position(f, nav.t_s, lat_bad, nav.lon_rad, nav.h_m, sig, sig))
    assert len(f.rejections) == 1
    r = f.rejections[0]
    assert r.kind == "gnss-position"
    assert r.nis == pytest.approx(100.0, rel=1e-3)
    assert r.threshold < 25.0 and "chi-square" in r.reason
    np.testing.assert_array_equal(f.P, P0)
    assert f.rejection_summary() == {"gnss-position": 1}
    # a 2-sigma measurement passes
    lat_ok = nav.lat_rad + 2.0 * s_tot / (float(R_N) + nav.h_m)
    assert f.update(*gnss_position(f, nav.t_s, lat_ok, nav.lon_rad, nav.h_m, sig, sig))
    assert f.updates == {"gnss-position": 1}


def test_vector_update_equals_the_information_form():
    """Independent of filterpy's Joseph form: a 3-axis position update with a full, correlated prior.
    The posterior covariance is (P^-1 + H^T R^-1 H)^-1 and the estimated error P+ H^T R^-1 z; the
    nominal velocity and bias estimates move by minus that error (closed loop)."""
    f = _filter()
    n = f.n
    rng = np.random.default_rng(7)
    A = rng.normal(size=(n, n)) * np.r_[[1.0] * 3, [0.1] * 3, [1e-3] * 3, [1e-6] * 3, [1e-3] * 3][:, None]
    P = A @ A.T + np.diag(np.r_[[1.0] * 3, [0.01] * 3, [1e-6] * 3, [1e-12] * 3, [1e-6] * 3])
    f.P = P.copy()
    H = np.zeros((3, n))
    H[:, 0:3] = np.eye(3)
    R = np.diag([0.5, 0.7, 1.1]) ** 2
    z = np.array([0.4, -0.3, 0.8])
    v0, bg0, ba0 = f.nav.v_n.copy(), f.bg.copy(), f.ba.copy()
    f.update("test", z, H, R, gate=False)
    P_post = np.linalg.inv(np.linalg.inv(P) + H.T @ np.linalg.inv(R) @ H)
    dx = P_post @ H.T @ np.linalg.solve(R, z)
    # then the correction turns the part of the attitude error the accelerometer bias explains
    # (InsFilter._turn_bias_tilt): psi <- psi + (Exp(psi_hat) - I) A ba, A = P_psi,ba P_ba,ba^-1
    A = P_post[6:9, 12:15] @ np.linalg.inv(P_post[12:15, 12:15])
    T = np.eye(n)
    T[6:9, 12:15] = (exp_so3(dx[6:9]) - np.eye(3)) @ A
    np.testing.assert_allclose(f.P, T @ P_post @ T.T, rtol=1e-6, atol=1e-9 * np.abs(P_post).max())
    np.testing.assert_allclose(f.nav.v_n - v0, -dx[3:6], rtol=1e-8, atol=1e-14)
    np.testing.assert_allclose(f.ba - ba0, -dx[12:15], rtol=1e-8, atol=1e-16)
    np.testing.assert_allclose(f.bg - bg0, -dx[9:12], rtol=1e-8, atol=1e-18)


def test_repeated_updates_converge_as_one_over_n():
    """N scalar updates of a constant state with noise variance r: variance r p / (r + N p) and the
    estimate the weighted mean (here of a constant z: the correction sums to z N p / (r + N p))."""
    f = _filter()
    n = f.n
    p, r, z, N = 0.04, 0.01, 0.05, 8
    f.P = np.eye(n) * 1e-9
    f.P[4, 4] = p
    H = np.zeros((1, n))
    H[0, 4] = 1.0
    v0 = f.nav.v_n[1]
    for _ in range(N):
        # the innovation of each update: what is left of z after the corrections so far
        f.update("test", np.array([z - (v0 - f.nav.v_n[1])]), H, np.array([[r]]), gate=False)
    assert f.P[4, 4] == pytest.approx(r * p / (r + N * p), rel=1e-9)
    assert v0 - f.nav.v_n[1] == pytest.approx(z * N * p / (r + N * p), rel=1e-9)


@pytest.mark.parametrize("lat_deg", LATS_DEG)
def test_dynamics_position_columns_are_the_earth_rate_gradient(lat_deg):
    """F's attitude-position block is d(omega_ie_n)/d(pos_N) = Omega [-sin L, 0, cos L] / (R_N + h),
    checked against a central difference of models.earth.earth_rate_n at several latitudes (at 45 deg
    a cos for sin swap cannot be seen); and the velocity-position block at speed against
    2 [v x] of the same gradient (F[vel, pos] = d(-2 omega_ie x v)/d pos = 2 [v x] d omega_ie / d pos)."""
    from alignlab.models.earth import radii

    lat = math.radians(lat_deg)
    f = _filter()
    v = np.array([12.0, -7.0, 0.5])
    h = 150.0
    Fm = f.dynamics_matrix(np.zeros((3, 3)), np.zeros((3, 3)), lat, h, v, f.nav.C_nb)
    R_N = float(radii(lat)[0])
    d = 1e-6
    grad = (earth_rate_n(lat + d) - earth_rate_n(lat - d)) / (2 * d) / (R_N + h)
    np.testing.assert_allclose(Fm[6:9, 0], grad, rtol=1e-6, atol=1e-22)
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    np.testing.assert_allclose(Fm[3:6, 0], 2.0 * vx @ grad, rtol=1e-6, atol=1e-22)


@pytest.mark.parametrize("lat_deg", LATS_DEG)
def test_position_error_turns_the_attitude_as_F_says(lat_deg):
    """Physical check of the same block: a strapdown started 2 km North of the truth, fed the exact
    increments of a body at rest at the true site, computes the Earth rate at the wrong latitude; its
    attitude error grows as F[att, pos_N] dN t (20 s; the other couplings, second order, are 1e-3 of that)."""
    lat = math.radians(lat_deg)
    C = euler_to_dcm(0.01, -0.02, math.radians(30.0))
    from alignlab.models.earth import radii

    R_N = float(radii(lat)[0])
    dN = 2000.0
    g = float(normal_gravity(lat, 0.0))
    n = int(20 * RATE)
    t = np.arange(1, n + 1) / RATE
    a = np.tile(C.T @ earth_rate_n(lat) / RATE, (n, 1))
    u = np.tile(C.T @ np.array([0.0, 0.0, g]) / RATE, (n, 1))
    est = Strapdown(NavState(0.0, lat + dN / R_N, 0.0, 0.0, np.zeros(3), C), coriolis=False, gravity=False)
    C_est = est.process(t, a, u).C_nb[-1]
    P = C_est @ C.T  # = I - [psi x]
    psi = -0.5 * np.array([P[2, 1] - P[1, 2], P[0, 2] - P[2, 0], P[1, 0] - P[0, 1]])
    Fm = _filter(C).dynamics_matrix(np.zeros((3, 3)), np.zeros((3, 3)), lat, 0.0, np.zeros(3), C)
    np.testing.assert_allclose(psi, Fm[6:9, 0] * dN * t[-1], rtol=5e-3, atol=3e-3 * np.abs(Fm[6:9, 0]).max() * dN * t[-1])


@pytest.mark.parametrize("lat_deg", LATS_DEG)
def test_vertical_channel_is_the_gravity_gradient(lat_deg):
    """F[vel_U, pos_U] = -d g / d h = +2 g / R (the unstable vertical channel): against a central
    difference of models.earth.normal_gravity (within 1 %: F takes R = sqrt(R_N R_E), Eq. (4-3) a / (1 + f
    + m - 2 f sin^2 L)), and physically: a strapdown started 100 m above the truth, fed the exact
    increments of a body at rest at the true height, feels less gravity and climbs, v_U = F[5, 2] dh t."""
    lat = math.radians(lat_deg)
    C = euler_to_dcm(0.0, 0.0, math.radians(30.0))
    Fm = _filter(C, lat=lat).dynamics_matrix(np.zeros((3, 3)), np.zeros((3, 3)), lat, 0.0, np.zeros(3), C)
    d = 10.0
    grad = -(float(normal_gravity(lat, d)) - float(normal_gravity(lat, -d))) / (2 * d)
    assert grad > 0 and Fm[5, 2] == pytest.approx(grad, rel=1e-2)
    dh, n = 100.0, int(10 * RATE)
    t, a, u = _static_increments(C, n, lat=lat)
    v_up = Strapdown(NavState(0.0, lat, 0.0, dh, np.zeros(3), C)).process(t, a, u).v_n[-1, 2]
    assert v_up == pytest.approx(Fm[5, 2] * dh * t[-1], rel=1e-2)


# --------------------------------------------------------------------------- consistency monitor


def _velocity_innovations(f: InsFilter, scale: float, n: int, seed: int = 4) -> None:
    """``n`` North-velocity measurements whose innovations are ``scale`` times the filter's own sigma."""
    rng = np.random.default_rng(seed)
    H = np.zeros((1, f.n))
    H[0, 3] = 1.0
    R = np.array([[0.01**2]])
    for _ in range(n):
        s = math.sqrt(float(f.P[3, 3]) + R[0, 0])
        f.update("speed", np.array([scale * s * rng.standard_normal()]), H, R)


def test_nis_window_warns_when_innovations_exceed_the_covariance():
    """Innovations consistent with S: no warning in 4 windows; three times larger (NIS about 9 per
    update, most inside the 0.9999 gate of 15.1): the window sum (~450 for 50 expected) warns."""
    from alignlab.estimator.nav.filter import NIS_WINDOW

    ok = _filter()
    _velocity_innovations(ok, 1.0, 4 * NIS_WINDOW)
    assert ok.warnings == []
    bad = _filter()
    _velocity_innovations(bad, 3.0, NIS_WINDOW)
    assert len(bad.warnings) == 1 and bad.warnings[0].startswith("speed inconsistent")
    assert bad.updates["speed"] > NIS_WINDOW / 2  # most pass the gate: it alone does not see it


def test_refusal_run_and_reinitialise():
    """Refused measurements count in a row until one is accepted; ``reinitialise`` moves the nominal
    state by -dx, resets the navigation covariance to at least the given sigmas (no correlations left)
    and records its reason."""
    f = _filter()
    H = np.zeros((1, f.n))
    H[0, 0] = 1.0
    R = np.array([[0.01]])
    for k in range(3):
        assert not f.update("fix", np.array([100.0]), H, R)
        assert f.refused_in_a_row("fix") == k + 1
    assert f.update("fix", np.array([0.01]), H, R)
    assert f.refused_in_a_row("fix") == 0
    lat0 = f.nav.lat_rad
    v0 = f.nav.v_n.copy()
    f.P[0, 3] = f.P[3, 0] = 0.01
    bg_var = float(f.P[9, 9])
    dx = np.zeros(9)
    dx[0], dx[4] = 50.0, 0.2  # 50 m North too far, 0.2 m/s West too fast
    f.reinitialise(dx, {"pos": 2.0, "vel": 0.5, "att": 0.01}, "restarted")
    assert f.nav.lat_rad < lat0 and (lat0 - f.nav.lat_rad) * 6.37e6 == pytest.approx(50.0, rel=0.01)
    assert f.nav.v_n[1] == pytest.approx(v0[1] - 0.2, abs=1e-12)
    assert np.allclose(f.sigma("pos"), 2.0) and np.allclose(f.sigma("vel"), 0.5)
    assert f.P[0, 3] == 0.0 and float(f.P[9, 9]) == bg_var
    assert f.warnings == ["restarted"]


# --------------------------------------------------------------------------- accelerometer misalignment


def test_accelerometer_misalignment_states_propagate_and_compensate_as_F_says():
    """Accelerometers that read ``(I + M) f`` (off-diagonal M, 1 mrad-level elements) on a tilted IMU at
    rest (every component of f_b nonzero): a filter that does not know M (``ma`` estimate 0) drifts in
    velocity by ``F[vel, ma] (0 - m) t`` after 1 s, ``F[vel, ma] = -C G(f_b)`` with ``G`` built here by hand
    from :data:`MA_PAIRS`; a filter whose estimate is ``m`` follows the true strapdown (the increments are
    compensated) to second order in M."""
    from alignlab.estimator.nav.filter import MA_PAIRS

    C = euler_to_dcm(math.radians(20.0), math.radians(-10.0), math.radians(30.0))
    m = np.array([0.8e-3, -0.5e-3, 0.3e-3, 1.1e-3, -0.9e-3, 0.6e-3])
    M = np.zeros((3, 3))
    for k, (i, j) in enumerate(MA_PAIRS):
        M[i, j] = m[k]
    t, a, u = _static_increments(C, 200)
    u_meas = u @ (np.eye(3) + M).T
    truth = Strapdown(NavState(0.0, LAT, 0.0, 0.0, np.zeros(3), C)).process(t, a, u).v_n[-1]
    layout = StateLayout({"ma"})
    sig = {"pos": 1.0, "vel": 0.1, "att": 1e-3, "bg": 1e-6, "ba": 1e-3, "ma": 1e-3}
    blind = _filter(C, sig, layout)
    blind.propagate(t, a, u_meas)
    g = float(normal_gravity(LAT, 0.0))
    f_b = C.T @ np.array([0.0, 0.0, g])
    G = np.zeros((3, 6))
    for k, (i, j) in enumerate(MA_PAIRS):
        G[i, k] = f_b[j]
    Fm = blind.dynamics_matrix(C @ np.diag(f_b), np.zeros((3, 3)), LAT, 0.0, np.zeros(3), C)
    ma = layout["ma"]
    np.testing.assert_allclose(Fm[3:6, ma], -C @ G, rtol=1e-12, atol=1e-15)
    dv = blind.nav.v_n - truth
    np.testing.assert_allclose(dv, Fm[3:6, ma] @ (-m) * t[-1], rtol=5e-3, atol=1e-7)
    assert np.linalg.norm(dv) > 5e-3  # mm/s-level: the test sees a sign error
    knows = _filter(C, sig, layout)
    knows.ma[:] = m
    knows.propagate(t, a, u_meas)
    assert np.linalg.norm(knows.nav.v_n - truth) < 1e-2 * np.linalg.norm(dv)
    # the correction removes the estimated error: estimate -= dx
    dx = np.zeros(knows.n)
    dx[ma] = 1e-4
    knows.correct(dx)
    np.testing.assert_allclose(knows.ma, m - 1e-4)


def test_gyro_misalignment_states_are_the_tilt_of_a_turn():
    """``mg``: ``d(psi)/dt = C G(w_b) mg`` (the module docstring), checked against the strapdown: a
    body turning at (0.05, -0.03, 0.17) rad/s for 0.1 s under a gyro misalignment M (w_meas = (I + M) w)
    leaves a filter that does not know M with ``psi = -C M w T``, which the F column predicts; a filter
    that knows M follows the truth; the correction removes the estimated error."""
    from alignlab.estimator.nav.filter import MA_PAIRS
    from alignlab.models.rotations import dcm_to_rotvec

    C0 = euler_to_dcm(math.radians(10.0), math.radians(-5.0), math.radians(30.0))
    m = np.array([0.8e-3, -0.5e-3, 0.3e-3, 1.1e-3, -0.9e-3, 0.6e-3])
    M = np.zeros((3, 3))
    for k, (i, j) in enumerate(MA_PAIRS):
        M[i, j] = m[k]
    w_b = np.array([0.05, -0.03, 0.17])
    n = int(0.1 * RATE)
    t = np.arange(1, n + 1) / RATE
    a = np.tile(w_b / RATE, (n, 1))
    u = np.tile(C0.T @ np.array([0.0, 0.0, 9.8]) / RATE, (n, 1))
    truth = Strapdown(NavState(0.0, LAT, 0.0, 0.0, np.zeros(3), C0)).process(t, a, u).C_nb[-1]
    layout = StateLayout({"mg"})
    sig = {"pos": 1.0, "vel": 0.1, "att": 1e-3, "bg": 1e-6, "ba": 1e-3, "mg": 1e-3}
    blind = _filter(C0, sig, layout)
    blind.propagate(t, a @ (np.eye(3) + M).T, u)
    psi = dcm_to_rotvec(truth @ blind.nav.C_nb.T)
    C_mid = Strapdown(NavState(0.0, LAT, 0.0, 0.0, np.zeros(3), C0)).process(t[:n // 2], a[:n // 2], u[:n // 2]).C_nb[-1]
    G = np.zeros((3, 6))
    for k, (i, j) in enumerate(MA_PAIRS):
        G[i, k] = w_b[j]
    Fm = blind.dynamics_matrix(np.zeros((3, 3)), C_mid @ np.diag(w_b), LAT, 0.0, np.zeros(3), C_mid)
    mg = layout["mg"]
    np.testing.assert_allclose(Fm[6:9, mg], C_mid @ G, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(psi, Fm[6:9, mg] @ (-m) * t[-1], rtol=0.02, atol=2e-9)
    assert np.linalg.norm(psi) > 1e-5                       # 20 urad: the test sees a sign error
    knows = _filter(C0, sig, layout)
    knows.mg[:] = m
    knows.propagate(t, a @ (np.eye(3) + M).T, u)
    assert np.linalg.norm(dcm_to_rotvec(truth @ knows.nav.C_nb.T)) < 1e-2 * np.linalg.norm(psi)
    dx = np.zeros(knows.n)
    dx[mg] = 1e-4
    knows.correct(dx)
    np.testing.assert_allclose(knows.mg, m - 1e-4)


def test_the_rate_now_is_the_body_rate_at_the_filter_time_not_half_an_interval_before():
    """A roll oscillation ``w(t) = W cos(2 pi t / P)`` (a hull's, P = 7 s, W = 0.03 rad/s) in increments at 200 Hz
    (each the exact integral of the rate over its interval): the last increment's mean rate lags the rate at its end
    by half an interval, ``-dw/dt dt / 2`` (at most W 2 pi / P dt / 2 = 6.7e-5 rad/s), the extrapolated ``now`` rate
    is left with the curvature term ``dt^2 d2w/dt2 / 3`` (2.0e-7 rad/s).  A wrong sign of the half-interval step
    would double the lag instead of removing it."""
    f = _filter()
    W, P, dt = 0.03, 7.0, 1.0 / RATE
    t = dt * np.arange(1, 401)
    k = 2 * math.pi / P
    a = np.zeros((len(t), 3))
    a[:, 0] = W / k * (np.sin(k * t) - np.sin(k * (t - dt)))     # integral of W cos(k s) over (t - dt, t]
    u = np.tile(np.array([0.0, 0.0, float(normal_gravity(LAT, 0.0))]) * dt, (len(t), 1))
    errs_now, lag = [], []
    for i in range(0, 400, 40):                                  # blocks of 40 samples, as the fine stage cuts them
        f.propagate(t[i:i + 40], a[i:i + 40], u[i:i + 40])
        w_true = W * math.cos(k * t[i + 39])
        errs_now.append(abs(f.omega_ib_b_now[0] - w_true))
        lag.append(abs(a[i + 39, 0] / dt - w_true))               # the last increment's mean rate
    assert max(errs_now) < 1.05 * W * k * k * dt * dt / 3 < max(lag) / 100
    assert max(lag) == pytest.approx(W * k * dt / 2, rel=0.05)  # half an interval's lag, the closed form
    g = _filter()                                                # one sample per call: the rate carried across calls
    for i in range(3):
        g.propagate(t[i:i + 1], a[i:i + 1], u[i:i + 1])
    assert abs(g.omega_ib_b_now[0] - W * math.cos(k * t[2])) < 1.05 * W * k * k * dt * dt / 3


def test_a_hold_that_fixes_the_tilt_corrects_the_tilt_bias_sum_through_the_bias():
    """``hold_linearization(True, tilt_from_bias=True)``: an update corrects no horizontal tilt; its correction of
    the velocity's rate ``[f x] psi - C b_a`` (what a still body observes, Eq. 3) is the unprojected update's;
    the covariance is the Joseph form of the projected gain ``K' = Pi K`` computed here by hand."""
    C = euler_to_dcm(math.radians(5.0), math.radians(-3.0), math.radians(30.0))
    f = _filter(C, sigma={"pos": 1.0, "vel": 0.1, "att": 0.02, "bg": 1e-6, "ba": 0.2})
    n = f.n
    rng = np.random.default_rng(3)
    A = rng.normal(size=(n, n)) * 0.05
    f.P = f.P + A @ A.T * np.sqrt(np.outer(np.diag(f.P), np.diag(f.P)))  # correlated, positive definite
    P0 = f.P.copy()
    L = f.layout
    a, b, v = L["att"], L["ba"], L["vel"]
    g = float(normal_gravity(LAT, 0.0))
    f_n = np.array([0.0, 0.0, g])
    Fm = f.dynamics_matrix(C @ np.diag(C.T @ f_n), np.zeros((3, 3)), LAT, 0.0, np.zeros(3), C)
    f.hold_linearization(True, tilt_from_bias=True)
    H = np.zeros((3, n))
    H[:, v] = np.eye(3)
    R = np.diag([1e-4, 2e-4, 1e-4])
    z = np.array([0.01, -0.02, 0.005])
    C0, ba0 = f.sd.C_nb.copy(), f.ba.copy()
    assert f.update("zupt", z, H, R, gate=False)
    K = P0 @ H.T @ np.linalg.inv(H @ P0 @ H.T + R)
    dx_plain = K @ z
    # the applied correction, read from the state (estimate -= error; the attitude error psi turns C_nb by exp(psi))
    dba = ba0 - f.ba
    psi = dcm_to_rotvec(f.sd.C_nb @ C0.T)
    assert np.abs(psi[:2]).max() < 1e-12 * max(1.0, np.abs(dx_plain[a]).max())  # no horizontal tilt correction
    assert psi[2] == pytest.approx(dx_plain[a][2], rel=1e-9)  # the heading's is the update's
    dx = dx_plain.copy()
    dx[a] = [0.0, 0.0, dx_plain[a][2]]
    dx[b] = dba
    # the still body's observable: the velocity rate of the correction is the unprojected update's (a sign error
    # in the bias that hides the tilt doubles it instead)
    np.testing.assert_allclose(Fm[v] @ dx, Fm[v] @ dx_plain, rtol=1e-9, atol=1e-12)
    assert np.abs(dx_plain[a][:2]).max() > 1e-5  # the plain update would have turned the level
    Pi = np.eye(n)
    for j in range(2):
        u = np.eye(3)[j]
        col = np.zeros(n)
        col[a] = u
        col[b] = C.T @ np.cross(f_n, u)
        Pi[:, a.start + j] -= col
    Kp = Pi @ K
    IKH = np.eye(n) - Kp @ H
    np.testing.assert_allclose(f.P, IKH @ P0 @ IKH.T + Kp @ R @ Kp.T, rtol=1e-9, atol=1e-15)


def test_the_gate_and_monitor_quantiles_are_scipy_stats_chi2_bit_for_bit():
    """The filter computes chi-square quantiles from scipy.special (start-up: scipy.stats is ~1.1 s to import):
    the same bits as ``scipy.stats.chi2.ppf`` for the default gate and monitor probabilities and user gates, up
    to the monitor's window of 50 updates of 6 components; and the 99.99 % quantile of 1 dof is 15.137."""
    from scipy.stats import chi2

    for p in (0.9999, 0.999, 0.51, 0.9, 0.99, 0.999999):
        for dof in range(1, 301):
            assert _chi2_ppf(p, dof) == float(chi2.ppf(p, dof)), (p, dof)
    assert _chi2_ppf(0.9999, 1) == pytest.approx(15.137, abs=1e-3)
