"""Numba kernels of the estimator (private): the strapdown loop and the
inertial-frame integrals.  Everything here works on plain float arrays; the
public wrappers are in :mod:`alignlab.estimator.nav.strapdown` and
:mod:`alignlab.estimator.alignment.coarse`.

The WGS84 formulas are copies of :mod:`alignlab.models.earth` (scalar, for
numba); ``tests/estimator/test_strapdown.py`` checks that they agree.
"""

from __future__ import annotations

import math

import numpy as np

from alignlab.models.earth import A_M, E2, GAMMA_E, K_SOMIGLIANA, M_RATIO, OMEGA_IE, F
from alignlab.models.jit import njit


@njit(cache=True, fastmath=False)
def normal_gravity_s(lat: float, h: float) -> float:
    """Scalar copy of :func:`alignlab.models.earth.normal_gravity` (m/s^2)."""
    s2 = math.sin(lat) ** 2
    g0 = GAMMA_E * (1.0 + K_SOMIGLIANA * s2) / math.sqrt(1.0 - E2 * s2)
    return g0 * (1.0 - 2.0 / A_M * (1.0 + F + M_RATIO - 2.0 * F * s2) * h + 3.0 * h * h / (A_M * A_M))


@njit(cache=True)
def radii_s(lat: float) -> tuple[float, float]:
    """Scalar copy of :func:`alignlab.models.earth.radii`: (R_N, R_E) in m."""
    d = 1.0 - E2 * math.sin(lat) ** 2
    return A_M * (1.0 - E2) / d**1.5, A_M / math.sqrt(d)


@njit(cache=True)
def _exp_so3(rx: float, ry: float, rz: float, out: np.ndarray) -> None:
    """Rodrigues formula: ``out`` = Exp([r x]) (3, 3); series for small angles."""
    th2 = rx * rx + ry * ry + rz * rz
    if th2 < 1e-12:
        a = 1.0 - th2 / 6.0 + th2 * th2 / 120.0
        b = 0.5 - th2 / 24.0 + th2 * th2 / 720.0
    else:
        th = math.sqrt(th2)
        a = math.sin(th) / th
        b = (1.0 - math.cos(th)) / th2
    # I + a K + b K^2, K = [r x], K^2 = r r^T - th2 I
    out[0, 0] = 1.0 + b * (rx * rx - th2)
    out[1, 1] = 1.0 + b * (ry * ry - th2)
    out[2, 2] = 1.0 + b * (rz * rz - th2)
    out[0, 1] = -a * rz + b * rx * ry
    out[1, 0] = a * rz + b * rx * ry
    out[0, 2] = a * ry + b * rx * rz
    out[2, 0] = -a * ry + b * rx * rz
    out[1, 2] = -a * rx + b * ry * rz
    out[2, 1] = a * rx + b * ry * rz


@njit(cache=True)
def _mat3(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


@njit(cache=True)
def _reortho(C: np.ndarray, T: np.ndarray, U: np.ndarray) -> None:
    """One step of C <- 1.5 C - 0.5 C C^T C (keeps C a rotation to rounding)."""
    for i in range(3):
        for j in range(3):
            T[i, j] = C[i, 0] * C[j, 0] + C[i, 1] * C[j, 1] + C[i, 2] * C[j, 2]
    _mat3(T, C, U)
    for i in range(3):
        for j in range(3):
            C[i, j] = 1.5 * C[i, j] - 0.5 * U[i, j]


@njit(cache=True, inline="always")
def _sculled_dv(a0, a1, a2, u0, u1, u2, p0, p1, p2, q0, q1, q2):
    """Body-frame velocity increment with the rotation and sculling corrections:
    ``dv + 1/2 dtheta x dv + (dtheta_prev x dv + dv_prev x dtheta) / 12`` (``p``, ``q``: the previous
    increments)."""
    r0 = u0 + 0.5 * (a1 * u2 - a2 * u1) + (p1 * u2 - p2 * u1 + q1 * a2 - q2 * a1) / 12.0
    r1 = u1 + 0.5 * (a2 * u0 - a0 * u2) + (p2 * u0 - p0 * u2 + q2 * a0 - q0 * a2) / 12.0
    r2 = u2 + 0.5 * (a0 * u1 - a1 * u0) + (p0 * u1 - p1 * u0 + q0 * a1 - q1 * a0) / 12.0
    return r0, r1, r2


@njit(cache=True, inline="always")
def _coned_dtheta(a0, a1, a2, p0, p1, p2):
    """Rotation vector of the step with the two-sample coning correction ``dtheta + dtheta_prev x dtheta / 12``."""
    return a0 + (p1 * a2 - p2 * a1) / 12.0, a1 + (p2 * a0 - p0 * a2) / 12.0, a2 + (p0 * a1 - p1 * a0) / 12.0


@njit(cache=True, inline="always")
def _mat_vec(C, x0, x1, x2):
    """``C x`` for a (3, 3) matrix and a vector given by its components."""
    return (C[0, 0] * x0 + C[0, 1] * x1 + C[0, 2] * x2, C[1, 0] * x0 + C[1, 1] * x1 + C[1, 2] * x2,
            C[2, 0] * x0 + C[2, 1] * x1 + C[2, 2] * x2)


@njit(cache=True)
def strapdown_kernel(t, dtheta, dv, state, prev, C, flags, out_lat, out_lon, out_h, out_v, out_C):
    """Integrate one block of increments in place.

    Parameters
    ----------
    t : (m,) s -- end time of each increment
    dtheta, dv : (m, 3) rad, m/s -- increments over (t[k-1], t[k]]
    state : (8,) -- [t, lat, lon, h, vN, vW, vU, have_prev]; updated
    prev : (11,) -- [dtheta_prev (3), dv_prev (3), lat_prev, h_prev, vN_prev, vW_prev, vU_prev]
        (the increments and the state of the step before the current one, for the
        coning/sculling terms and the mid-interval extrapolation); updated
    C : (3, 3) -- C_nb; updated
    flags : (4,) bool -- earth_rate, transport_rate, coriolis, gravity
    out_* : outputs at each t[k]
    """
    use_ie, use_en, use_cor, use_g = flags[0], flags[1], flags[2], flags[3]
    E = np.empty((3, 3))
    T = np.empty((3, 3))
    T2 = np.empty((3, 3))
    T3 = np.empty((3, 3))
    t_prev = state[0]
    lat, lon, h = state[1], state[2], state[3]
    vN, vW, vU = state[4], state[5], state[6]
    have_prev = state[7] > 0.5
    for k in range(t.shape[0]):
        dt = t[k] - t_prev
        a0, a1, a2 = dtheta[k, 0], dtheta[k, 1], dtheta[k, 2]
        u0, u1, u2 = dv[k, 0], dv[k, 1], dv[k, 2]
        # extrapolated mid-interval navigation state
        if have_prev:
            lat_m = lat + 0.5 * (lat - prev[6])
            h_m = h + 0.5 * (h - prev[7])
            vNm = vN + 0.5 * (vN - prev[8])
            vWm = vW + 0.5 * (vW - prev[9])
            vUm = vU + 0.5 * (vU - prev[10])
            p0, p1, p2 = prev[0], prev[1], prev[2]
            q0, q1, q2 = prev[3], prev[4], prev[5]
        else:
            lat_m, h_m, vNm, vWm, vUm = lat, h, vN, vW, vU
            p0 = p1 = p2 = q0 = q1 = q2 = 0.0
        R_N, R_E = radii_s(lat_m)
        cL = math.cos(lat_m)
        sL = math.sin(lat_m)
        wie0 = OMEGA_IE * cL if use_ie else 0.0
        wie2 = OMEGA_IE * sL if use_ie else 0.0
        if use_en:
            wen0 = -vWm / (R_E + h_m)
            wen1 = vNm / (R_N + h_m)
            wen2 = -vWm * sL / cL / (R_E + h_m)
        else:
            wen0 = wen1 = wen2 = 0.0
        win0, win1, win2 = wie0 + wen0, wen1, wie2 + wen2
        # --- velocity (uses C_nb(k-1)) ---
        # body-frame terms: dv + 1/2 dtheta x dv + sculling
        r0, r1, r2 = _sculled_dv(a0, a1, a2, u0, u1, u2, p0, p1, p2, q0, q1, q2)
        n0, n1, n2 = _mat_vec(C, r0, r1, r2)
        # nav-frame rotation during the step: -1/2 [omega_in dt x] C dv
        c0, c1, c2 = _mat_vec(C, u0, u1, u2)
        n0 -= 0.5 * dt * (win1 * c2 - win2 * c1)
        n1 -= 0.5 * dt * (win2 * c0 - win0 * c2)
        n2 -= 0.5 * dt * (win0 * c1 - win1 * c0)
        # gravity and Coriolis at the mid-interval state
        if use_cor:
            k0, k1, k2 = 2.0 * wie0 + wen0, wen1, 2.0 * wie2 + wen2
            n0 -= dt * (k1 * vUm - k2 * vWm)
            n1 -= dt * (k2 * vNm - k0 * vUm)
            n2 -= dt * (k0 * vWm - k1 * vNm)
        if use_g:
            n2 -= dt * normal_gravity_s(lat_m, h_m)
        vN_new, vW_new, vU_new = vN + n0, vW + n1, vU + n2
        # --- position: trapezoid, radii at the mid point (two passes) ---
        h_new = h + 0.5 * (vU + vU_new) * dt
        hm = 0.5 * (h + h_new)
        vNa = 0.5 * (vN + vN_new)
        vWa = 0.5 * (vW + vW_new)
        R_N1, R_E1 = radii_s(lat_m)
        lat_new = lat + vNa / (R_N1 + hm) * dt
        lm = 0.5 * (lat + lat_new)
        R_N1, R_E1 = radii_s(lm)
        lat_new = lat + vNa / (R_N1 + hm) * dt
        lm = 0.5 * (lat + lat_new)
        R_N1, R_E1 = radii_s(lm)
        lon_new = lon - vWa / ((R_E1 + hm) * math.cos(lm)) * dt
        # --- attitude: C(k) = Exp(-omega_in dt) C(k-1) Exp(phi), two-sample coning ---
        f0, f1, f2 = _coned_dtheta(a0, a1, a2, p0, p1, p2)
        _exp_so3(f0, f1, f2, E)
        _mat3(C, E, T)
        _exp_so3(-win0 * dt, -win1 * dt, -win2 * dt, E)
        _mat3(E, T, C)
        _reortho(C, T2, T3)
        # --- shift the state ---
        prev[0], prev[1], prev[2] = a0, a1, a2
        prev[3], prev[4], prev[5] = u0, u1, u2
        prev[6], prev[7] = lat, h
        prev[8], prev[9], prev[10] = vN, vW, vU
        have_prev = True
        lat, lon, h = lat_new, lon_new, h_new
        vN, vW, vU = vN_new, vW_new, vU_new
        t_prev = t[k]
        out_lat[k] = lat
        out_lon[k] = lon
        out_h[k] = h
        out_v[k, 0] = vN
        out_v[k, 1] = vW
        out_v[k, 2] = vU
        for i in range(3):
            for j in range(3):
                out_C[k, i, j] = C[i, j]
    state[0] = t_prev
    state[1], state[2], state[3] = lat, lon, h
    state[4], state[5], state[6] = vN, vW, vU
    state[7] = 1.0 if have_prev else 0.0


@njit(cache=True)
def inertial_integrals_kernel(dtheta, dv, dt, C, prev, V, P, out_C, out_V, out_P):
    """Integrate attitude, velocity and position in the inertial frame [b0]
    (the body frame at the start, fixed in inertial space).

    ``C`` = C_b0_b, ``V`` = int C_b0_b f_b dt, ``P`` = int V dt, all updated
    in place; ``prev`` (6,) = previous dtheta, dv (coning/sculling), updated.
    ``dt`` (m,) s.  Outputs at the end of each increment.
    """
    E = np.empty((3, 3))
    T = np.empty((3, 3))
    T2 = np.empty((3, 3))
    T3 = np.empty((3, 3))
    for k in range(dtheta.shape[0]):
        a0, a1, a2 = dtheta[k, 0], dtheta[k, 1], dtheta[k, 2]
        u0, u1, u2 = dv[k, 0], dv[k, 1], dv[k, 2]
        p0, p1, p2 = prev[0], prev[1], prev[2]
        q0, q1, q2 = prev[3], prev[4], prev[5]
        r0, r1, r2 = _sculled_dv(a0, a1, a2, u0, u1, u2, p0, p1, p2, q0, q1, q2)
        d0, d1, d2 = _mat_vec(C, r0, r1, r2)
        h = dt[k]
        P[0] += (V[0] + 0.5 * d0) * h
        P[1] += (V[1] + 0.5 * d1) * h
        P[2] += (V[2] + 0.5 * d2) * h
        V[0] += d0
        V[1] += d1
        V[2] += d2
        f0, f1, f2 = _coned_dtheta(a0, a1, a2, p0, p1, p2)
        _exp_so3(f0, f1, f2, E)
        _mat3(C, E, T)
        for i in range(3):
            for j in range(3):
                C[i, j] = T[i, j]
        _reortho(C, T2, T3)
        prev[0], prev[1], prev[2] = a0, a1, a2
        prev[3], prev[4], prev[5] = u0, u1, u2
        for i in range(3):
            out_V[k, i] = V[i]
            out_P[k, i] = P[i]
            for j in range(3):
                out_C[k, i, j] = C[i, j]
