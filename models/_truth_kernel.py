"""Compiled kernel of :class:`alignlab.models.truth.TruthIntegrator` (one pass per chunk).

The same formulas as the module docstring of :mod:`alignlab.models.truth`,
evaluated step by step at the mid-step state: radii of curvature, Earth and
transport rates, normal gravity (Somigliana with the height term), the exact
body rotation relative to inertial space and the mid-step specific force.
"""

from __future__ import annotations

import math

import numpy as np

from alignlab.models import earth
from alignlab.models.jit import njit

_A = earth.A_M
_E2 = earth.E2
_F = earth.F
_W = earth.OMEGA_IE
_GE = earth.GAMMA_E
_K = earth.K_SOMIGLIANA
_M = earth.M_RATIO


@njit(cache=True, fastmath=False)
def _exp(rv, out):
    th2 = rv[0] * rv[0] + rv[1] * rv[1] + rv[2] * rv[2]
    if th2 < 1e-12:
        a = 1.0 - th2 / 6.0 + th2 * th2 / 120.0
        b = 0.5 - th2 / 24.0 + th2 * th2 / 720.0
    else:
        th = math.sqrt(th2)
        a = math.sin(th) / th
        b = (1.0 - math.cos(th)) / th2
    x, y, z = rv[0], rv[1], rv[2]
    out[0, 0] = 1.0 - b * (y * y + z * z)
    out[0, 1] = -a * z + b * x * y
    out[0, 2] = a * y + b * x * z
    out[1, 0] = a * z + b * x * y
    out[1, 1] = 1.0 - b * (x * x + z * z)
    out[1, 2] = -a * x + b * y * z
    out[2, 0] = -a * y + b * x * z
    out[2, 1] = a * x + b * y * z
    out[2, 2] = 1.0 - b * (x * x + y * y)


@njit(cache=True, fastmath=False)
def _log(C, out):
    vx = 0.5 * (C[2, 1] - C[1, 2])
    vy = 0.5 * (C[0, 2] - C[2, 0])
    vz = 0.5 * (C[1, 0] - C[0, 1])
    s = math.sqrt(vx * vx + vy * vy + vz * vz)
    c = 0.5 * (C[0, 0] + C[1, 1] + C[2, 2] - 1.0)
    th = math.atan2(s, c)
    f = 1.0 + th * th / 6.0 if s < 1e-9 else th / s
    out[0] = vx * f
    out[1] = vy * f
    out[2] = vz * f


@njit(cache=True, fastmath=False)
def integrate(t, v, C, t0, lat0, lon0, h0, v0, C0, lat, lon, h, dtheta, dv):
    """Fill lat, lon, h (n,), dtheta, dv (n, 3) from t (n,), v (n, 3), C (n, 3, 3) and the previous state."""
    n = t.shape[0]
    A = np.empty((3, 3))
    B = np.empty((3, 3))
    Crel = np.empty((3, 3))
    Cmid = np.empty((3, 3))
    w_in = np.empty(3)
    rv = np.empty(3)
    dth = np.empty(3)
    tp, latp, lonp, hp = t0, lat0, lon0, h0
    vp = v0.copy()
    Cp = C0.copy()
    for k in range(n):
        dt = t[k] - tp
        vN = 0.5 * (v[k, 0] + vp[0])
        vW = 0.5 * (v[k, 1] + vp[1])
        vU = 0.5 * (v[k, 2] + vp[2])
        h_mid = hp + 0.5 * vU * dt
        lat_mid = latp
        dlat = 0.0
        for _ in range(2):
            s2 = math.sin(lat_mid) ** 2
            d = 1.0 - _E2 * s2
            R_N = _A * (1.0 - _E2) / d**1.5
            dlat = vN / (R_N + h_mid) * dt
            lat_mid = latp + 0.5 * dlat
        s = math.sin(lat_mid)
        c = math.cos(lat_mid)
        s2 = s * s
        d = 1.0 - _E2 * s2
        R_N = _A * (1.0 - _E2) / d**1.5
        R_E = _A / math.sqrt(d)
        re = R_E + h_mid
        dlon = -vW / (re * c) * dt
        lat[k] = latp + dlat
        lon[k] = lonp + dlon
        h[k] = hp + vU * dt
        # rates of [n] relative to inertial space at mid-step
        wie0, wie2 = _W * c, _W * s
        wen0, wen1, wen2 = -vW / re, vN / (R_N + h_mid), -vW * s / c / re
        w_in[0] = wie0 + wen0
        w_in[1] = wen1
        w_in[2] = wie2 + wen2
        # attitude increment: C_b(k-1)b(k) = Cp^T Exp(w_in dt) C_k
        rv[0], rv[1], rv[2] = w_in[0] * dt, w_in[1] * dt, w_in[2] * dt
        _exp(rv, A)
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for m in range(3):
                    acc += A[i, m] * C[k, m, j]
                B[i, j] = acc
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for m in range(3):
                    acc += Cp[m, i] * B[m, j]
                Crel[i, j] = acc
        _log(Crel, dth)
        dtheta[k, 0], dtheta[k, 1], dtheta[k, 2] = dth[0], dth[1], dth[2]
        # specific force over the step, in [n]
        g = _GE * (1.0 + _K * s2) / math.sqrt(d)
        g = g * (1.0 - 2.0 / _A * (1.0 + _F + _M - 2.0 * _F * s2) * h_mid + 3.0 * h_mid * h_mid / (_A * _A))
        cx, cy, cz = 2.0 * wie0 + wen0, wen1, 2.0 * wie2 + wen2
        cor0 = cy * vU - cz * vW
        cor1 = cz * vN - cx * vU
        cor2 = cx * vW - cy * vN
        f0 = (v[k, 0] - vp[0]) + cor0 * dt
        f1 = (v[k, 1] - vp[1]) + cor1 * dt
        f2 = (v[k, 2] - vp[2]) + (g + cor2) * dt
        # mid-step attitude: Exp(-w_in dt/2) Cp Exp(dtheta/2)
        rv[0], rv[1], rv[2] = -0.5 * rv[0], -0.5 * rv[1], -0.5 * rv[2]
        _exp(rv, A)
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for m in range(3):
                    acc += A[i, m] * Cp[m, j]
                B[i, j] = acc
        rv[0], rv[1], rv[2] = 0.5 * dth[0], 0.5 * dth[1], 0.5 * dth[2]
        _exp(rv, A)
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for m in range(3):
                    acc += B[i, m] * A[m, j]
                Cmid[i, j] = acc
        dv[k, 0] = Cmid[0, 0] * f0 + Cmid[1, 0] * f1 + Cmid[2, 0] * f2
        dv[k, 1] = Cmid[0, 1] * f0 + Cmid[1, 1] * f1 + Cmid[2, 1] * f2
        dv[k, 2] = Cmid[0, 2] * f0 + Cmid[1, 2] * f1 + Cmid[2, 2] * f2
        tp, latp, lonp, hp = t[k], lat[k], lon[k], h[k]
        vp[0], vp[1], vp[2] = v[k, 0], v[k, 1], v[k, 2]
        for i in range(3):
            for j in range(3):
                Cp[i, j] = C[k, i, j]


# --------------------------------------------------------------------------- the same without numba
#
# ``integrate_numpy`` is :func:`integrate` bit for bit, for short runs that should not pay for loading
# numba (:mod:`alignlab.models.jit`): the position recursion (latitude, longitude, height and the
# mid-step radii) runs as a scalar loop on Python floats, with ``math``'s functions (the C library's,
# which numba calls too), and everything else is vectorised over the chunk with the same IEEE
# operations in the same order as the kernel (``acc = 0.0; acc += ...`` sums included: ``0.0 + x``
# turns -0.0 into +0.0 in both).  Transcendental functions stay ``math``'s, element by element,
# because numpy's own may differ from the C library's in the last bit.


def _exp_np(x, y, z):
    """:func:`_exp` of the rotation vectors (x, y, z) (arrays, shape (n,)): the 9 entries, row by row."""
    th2 = x * x + y * y + z * z
    small = th2 < 1e-12
    a = 1.0 - th2 / 6.0 + th2 * th2 / 120.0
    b = 0.5 - th2 / 24.0 + th2 * th2 / 720.0
    big = np.flatnonzero(~small)
    if big.size:
        th = np.sqrt(th2[big])
        a[big] = [math.sin(t) / t for t in th.tolist()]
        b[big] = [(1.0 - math.cos(t)) / t2 for t, t2 in zip(th.tolist(), th2[big].tolist(), strict=True)]
    return (1.0 - b * (y * y + z * z), -a * z + b * x * y, a * y + b * x * z,
            a * z + b * x * y, 1.0 - b * (x * x + z * z), -a * x + b * y * z,
            -a * y + b * x * z, a * x + b * y * z, 1.0 - b * (x * x + y * y))


def _mul_np(P, Q, transpose_p=False):
    """The 9 entries of ``P @ Q`` (or ``P^T @ Q``), each ``acc = 0.0; acc += p q`` over m as in the kernel."""
    out = []
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for m in range(3):
                p = P[3 * m + i] if transpose_p else P[3 * i + m]
                acc = acc + p * Q[3 * m + j]
            out.append(acc)
    return out


def _radii_at_rest(lat: float, h: float) -> tuple[float, float, float, float, float]:
    """sin and cos of the latitude, R_N, R_E + h and h (the mid-step values of a step without motion)."""
    s, c = math.sin(lat), math.cos(lat)
    d = 1.0 - _E2 * (s * s)
    return s, c, _A * (1.0 - _E2) / d**1.5, _A / math.sqrt(d) + h, h


def _position_recursion(dt, vN, vW, vU, lat0, lon0, h0, lat, lon, h):
    """The kernel's position loop on Python floats: fills lat, lon, h (n,) and returns the mid-step
    sin and cos of the latitude, R_N, R_E + h and h (arrays, shape (n,))."""
    n = dt.shape[0]
    s_l, c_l, rn_l, re_l, hm_l = [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n
    lat_l, lon_l, h_l = [0.0] * n, [0.0] * n, [0.0] * n
    latp, lonp, hp = float(lat0), float(lon0), float(h0)
    sin, cos, sqrt = math.sin, math.cos, math.sqrt
    A_, E2_ = _A, _E2
    for k, (dt_k, vN_k, vW_k, vU_k) in enumerate(zip(dt.tolist(), vN.tolist(), vW.tolist(), vU.tolist(),
                                                     strict=True)):
        h_mid = hp + 0.5 * vU_k * dt_k
        lat_mid = latp
        dlat = 0.0
        for _ in range(2):
            sm = sin(lat_mid)
            d = 1.0 - E2_ * (sm * sm)
            R_N = A_ * (1.0 - E2_) / d**1.5
            dlat = vN_k / (R_N + h_mid) * dt_k
            lat_mid = latp + 0.5 * dlat
        s = sin(lat_mid)
        c = cos(lat_mid)
        d = 1.0 - E2_ * (s * s)
        R_N = A_ * (1.0 - E2_) / d**1.5
        re = A_ / sqrt(d) + h_mid
        latp = latp + dlat
        lonp = lonp + -vW_k / (re * c) * dt_k
        hp = hp + vU_k * dt_k
        s_l[k], c_l[k], rn_l[k], re_l[k], hm_l[k] = s, c, R_N, re, h_mid
        lat_l[k], lon_l[k], h_l[k] = latp, lonp, hp
    lat[:], lon[:], h[:] = lat_l, lon_l, h_l
    return tuple(np.array(x) for x in (s_l, c_l, rn_l, re_l, hm_l))


def integrate_numpy(t, v, C, t0, lat0, lon0, h0, v0, C0, lat, lon, h, dtheta, dv):
    """:func:`integrate` without numba (same arguments, same outputs bit for bit; see above)."""
    t_prev = np.concatenate([[t0], t[:-1]])
    v_prev = np.concatenate([np.asarray(v0, dtype=float).reshape(1, 3), v[:-1]])
    C_prev = np.concatenate([np.asarray(C0, dtype=float).reshape(1, 3, 3), C[:-1]])
    dt = t - t_prev
    vN = 0.5 * (v[:, 0] + v_prev[:, 0])
    vW = 0.5 * (v[:, 1] + v_prev[:, 1])
    vU = 0.5 * (v[:, 2] + v_prev[:, 2])
    if not (vN.any() or vW.any() or vU.any()) and 0.0 not in (lat0, lon0, h0):
        # at rest (a parked or frozen vehicle): every step adds a zero (of either sign) to a non-zero
        # latitude, longitude and height, which leaves them as they are; the loop below would too
        s, c, R_N, re, h_mid = _radii_at_rest(float(lat0), float(h0))
        lat[:], lon[:], h[:] = lat0, lon0, h0
    else:
        s, c, R_N, re, h_mid = _position_recursion(dt, vN, vW, vU, lat0, lon0, h0, lat, lon, h)
    s2 = s * s
    # rates of [n] relative to inertial space at mid-step
    wie0 = _W * c                          # (one name a line: benchmarks/mutation.py plants its truth
    wie2 = _W * s                          # mutants in the kernel's text, which must occur once)
    wen0, wen1, wen2 = -vW / re, vN / (R_N + h_mid), -vW * s / c / re
    w0, w1, w2 = wie0 + wen0, wen1, wie2 + wen2
    # attitude increment: C_b(k-1)b(k) = Cp^T Exp(w_in dt) C_k
    r0, r1, r2 = w0 * dt, w1 * dt, w2 * dt
    Ck = [C[:, i, j] for i in range(3) for j in range(3)]
    Cp = [C_prev[:, i, j] for i in range(3) for j in range(3)]
    Crel = _mul_np(Cp, _mul_np(_exp_np(r0, r1, r2), Ck), transpose_p=True)
    vx = 0.5 * (Crel[7] - Crel[5])
    vy = 0.5 * (Crel[2] - Crel[6])
    vz = 0.5 * (Crel[3] - Crel[1])
    sn = np.sqrt(vx * vx + vy * vy + vz * vz)
    cs = 0.5 * (Crel[0] + Crel[4] + Crel[8] - 1.0)
    th = np.array([math.atan2(a, b) for a, b in zip(sn.tolist(), cs.tolist(), strict=True)])
    f = np.where(sn < 1e-9, 1.0 + th * th / 6.0, th / np.where(sn < 1e-9, 1.0, sn))
    d0, d1, d2 = vx * f, vy * f, vz * f
    dtheta[:, 0], dtheta[:, 1], dtheta[:, 2] = d0, d1, d2
    # specific force over the step, in [n]
    d = 1.0 - _E2 * s2
    g = _GE * (1.0 + _K * s2) / np.sqrt(d)
    g = g * (1.0 - 2.0 / _A * (1.0 + _F + _M - 2.0 * _F * s2) * h_mid + 3.0 * h_mid * h_mid / (_A * _A))
    cx = 2.0 * wie0 + wen0
    cy = wen1
    cz = 2.0 * wie2 + wen2
    cor0 = cy * vU - cz * vW
    cor1 = cz * vN - cx * vU
    cor2 = cx * vW - cy * vN
    f0 = (v[:, 0] - v_prev[:, 0]) + cor0 * dt
    f1 = (v[:, 1] - v_prev[:, 1]) + cor1 * dt
    f2 = (v[:, 2] - v_prev[:, 2]) + (g + cor2) * dt
    # mid-step attitude: Exp(-w_in dt/2) Cp Exp(dtheta/2)
    Cm = _mul_np(_mul_np(_exp_np(-0.5 * r0, -0.5 * r1, -0.5 * r2), Cp), _exp_np(0.5 * d0, 0.5 * d1, 0.5 * d2))
    dv[:, 0] = Cm[0] * f0 + Cm[3] * f1 + Cm[6] * f2
    dv[:, 1] = Cm[1] * f0 + Cm[4] * f1 + Cm[7] * f2
    dv[:, 2] = Cm[2] * f0 + Cm[5] * f1 + Cm[8] * f2
