"""The truth integrator's compiled kernel against a vectorised numpy statement of the same equations."""

from __future__ import annotations

import numpy as np

from alignlab.models import earth
from alignlab.models.rotations import dcm_to_rotvec, euler_to_dcm, rotvec_to_dcm
from alignlab.models.truth import Kinematics, TruthIntegrator


def reference(lat0, lon0, h0, t0, v0, C0, t, v, C):
    """The module docstring's equations, evaluated with numpy at the mid-step state."""
    t_prev = np.concatenate([[t0], t[:-1]])
    v_prev = np.concatenate([v0[None], v[:-1]])
    C_prev = np.concatenate([C0[None], C[:-1]])
    dt = t - t_prev
    v_mid = 0.5 * (v + v_prev)
    lat = np.empty(len(t))
    lon = np.empty(len(t))
    h = np.empty(len(t))
    la, lo, hh = lat0, lon0, h0
    lat_mid = np.empty(len(t))
    h_mid = np.empty(len(t))
    for k in range(len(t)):  # reference only: a plain loop is clearest
        hm = hh + 0.5 * v_mid[k, 2] * dt[k]
        lm = la
        for _ in range(2):
            R_N, _ = earth.radii(lm)
            lm = la + 0.5 * v_mid[k, 0] / (R_N + hm) * dt[k]
        R_N, R_E = earth.radii(lm)
        la, lo, hh = (la + v_mid[k, 0] / (R_N + hm) * dt[k], lo - v_mid[k, 1] / ((R_E + hm) * np.cos(lm)) * dt[k],
                      hh + v_mid[k, 2] * dt[k])
        lat[k], lon[k], h[k], lat_mid[k], h_mid[k] = la, lo, hh, lm, hm
    w_ie = earth.earth_rate_n(lat_mid)
    w_en = earth.transport_rate_n(lat_mid, h_mid, v_mid)
    w_in = w_ie + w_en
    dtheta = dcm_to_rotvec(np.swapaxes(C_prev, -1, -2) @ rotvec_to_dcm(w_in * dt[:, None]) @ C)
    dv_sf = (v - v_prev) - (earth.gravity_n(lat_mid, h_mid) - np.cross(2 * w_ie + w_en, v_mid)) * dt[:, None]
    C_mid = rotvec_to_dcm(-0.5 * w_in * dt[:, None]) @ C_prev @ rotvec_to_dcm(0.5 * dtheta)
    dv = np.einsum("kji,kj->ki", C_mid, dv_sf)
    return lat, lon, h, dtheta, dv


def test_kernel_matches_numpy_reference():
    rng = np.random.default_rng(0)
    n, dt = 400, 1e-3
    t = dt * np.arange(1, n + 1)
    # a vehicle turning, pitching and accelerating at 12 m/s
    ang = np.column_stack([0.05 * np.sin(3 * t), 0.02 * np.cos(2 * t), 0.3 * t + 1.0])
    C = euler_to_dcm(ang[:, 0], ang[:, 1], ang[:, 2])
    v = np.column_stack([12 * np.cos(0.3 * t), -12 * np.sin(0.3 * t), 0.1 * np.sin(t)]) + rng.normal(0, 1e-3, (n, 3))
    C0 = euler_to_dcm(0.05 * 0, 0.02, 1.0)
    v0 = np.array([12.0, 0.0, 0.0])
    lat0, lon0, h0 = 0.7, -0.1, 50.0
    kin0 = Kinematics(np.array([0.0]), np.zeros((1, 3)), C0[None], v0[None])
    ti = TruthIntegrator(lat0, lon0, h0, kin0)
    out = ti.process(Kinematics(t, np.zeros((n, 3)), C, v))
    ref = reference(lat0, lon0, h0, 0.0, v0, C0, t, v, C)
    np.testing.assert_allclose(out.lat_rad, ref[0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(out.lon_rad, ref[1], rtol=0, atol=1e-15)
    np.testing.assert_allclose(out.h_m, ref[2], rtol=0, atol=1e-9)
    np.testing.assert_allclose(out.dtheta_b, ref[3], rtol=0, atol=1e-15)
    np.testing.assert_allclose(out.dv_b, ref[4], rtol=0, atol=1e-13)
    # the state carries over: a second chunk continues from the first
    out2 = ti.process(Kinematics(t + t[-1], np.zeros((n, 3)), C, v))
    assert out2.t_s[0] > out.t_s[-1] and abs(out2.lat_rad[0] - out.lat_rad[-1]) < 1e-5


def test_stationary_increments_are_earth_rate_and_gravity():
    n, dt = 100, 1e-3
    C0 = euler_to_dcm(0.01, -0.02, 0.5)
    L = 0.8
    ti = TruthIntegrator(L, 0.0, 0.0, Kinematics(np.array([0.0]), np.zeros((1, 3)), C0[None], np.zeros((1, 3))))
    out = ti.process(Kinematics(dt * np.arange(1, n + 1), np.zeros((n, 3)), np.repeat(C0[None], n, 0),
                                np.zeros((n, 3))))
    np.testing.assert_allclose(out.dtheta_b / dt, np.tile(C0.T @ earth.earth_rate_n(L), (n, 1)), atol=1e-16)
    np.testing.assert_allclose(out.dv_b / dt, np.tile(C0.T @ [0, 0, earth.normal_gravity(L)], (n, 1)), atol=1e-12)


def _kernel_inputs(rng, n, dt, moving, big_turns):
    """A chunk of kinematics (turning and accelerating, or at rest) and the state before it."""
    t0 = float(rng.uniform(0.0, 100.0))
    t = t0 + dt * np.arange(1, n + 1)
    rate = 2.0 if big_turns else 0.05
    ang = np.column_stack([0.05 * np.sin(3 * t), 0.02 * np.cos(2 * t), rate * t + 1.0])
    C = euler_to_dcm(ang[:, 0], ang[:, 1], ang[:, 2])
    v = (np.column_stack([12 * np.cos(0.3 * t), -12 * np.sin(0.3 * t), 0.1 * np.sin(t)]) + rng.normal(0, 1e-3, (n, 3))
         if moving else np.zeros((n, 3)))
    C0 = euler_to_dcm(0.05 * np.sin(3 * t0), 0.02 * np.cos(2 * t0), rate * t0 + 1.0)
    v0 = v[0] - 1e-3 if moving else np.zeros(3)
    return (t, v, np.ascontiguousarray(C), t0, float(rng.uniform(-1.4, 1.4)), float(rng.uniform(-3, 3)),
            float(rng.uniform(-50.0, 3000.0)), v0, C0)


def test_numpy_version_of_the_kernel_gives_the_same_bits():
    """A short run integrates its truth without numba (models/_truth_kernel.integrate_numpy): the same
    float64 bits as the compiled kernel, moving (the scalar position loop; small and large rotations per
    step: both branches of Exp) or at rest (constant position); a sign error or a changed order of
    operations in either fails here."""
    from alignlab.models._truth_kernel import integrate, integrate_numpy

    rng = np.random.default_rng(7)
    for n, dt, moving, big in [(400, 1e-3, True, False), (257, 1 / 1200, True, True), (300, 2e-3, False, False),
                               (1, 1e-3, True, True), (64, 1e-3, False, True)]:
        args = _kernel_inputs(rng, n, dt, moving, big)
        outs = []
        for f in (integrate, integrate_numpy):
            o = (np.empty(n), np.empty(n), np.empty(n), np.empty((n, 3)), np.empty((n, 3)))
            f(*args, *o)
            outs.append(o)
        for name, a, b in zip(("lat", "lon", "h", "dtheta", "dv"), *outs, strict=True):
            assert a.tobytes() == b.tobytes(), (name, n, moving, big, np.max(np.abs(a - b)))
