"""Time to a heading sigma of ``gnss-at-sea``: its coarse stage's closed form, then a covariance analysis.

The budget of the at-sea alignment (:mod:`alignlab.estimator.alignment.at_sea`) follows the strategy's two
stages on the scenario's nominal motion, without noise draws (a covariance analysis: what the filter's
covariance does on that motion; the simulation's sensor draws move its estimate, not its covariance).

1. **Coarse stage** (velocity-aided inertial-frame alignment, Wu and Pan 2013; Silson 2011), until
   ``at_sea_coarse_s``: the heading is read from the Earth's rotation of gravity in the inertial frame.
   Its one-sigma after a window ``T`` is the strategy's closed form: the East gyro bias ``eps / (Omega cos L)``
   (Eq. 16), the ARW ``sqrt(12) ARW / (Omega cos L sqrt(T))`` (Eq. 40 for a straight-line fit), the levelling
   ``tan L`` times the tilt, and the GNSS velocity noise against the East drift of gravity,
   ``sqrt(12) 2 sigma_v / (g Omega cos L T^2)`` (the end points of a quadratic fit).

2. **Filter** (from ``at_sea_coarse_s``, or from ``at_sea_level_s`` on the dual antenna's heading): a linear
   Kalman covariance recursion at the GNSS epochs of the psi-angle error model with the filter's states and
   priors (position, velocity, attitude, gyro and accelerometer biases as first-order Gauss-Markov
   processes, the GNSS position error's correlated part as Gauss-Markov states)::

       d(dp)/dt  = dv
       d(dv)/dt  = f_n x psi - 2 Omega_ie x dv + C_nb b_a + w_a      (Titterton & Weston 2004, 12.3)
       d(psi)/dt = -Omega_ie x psi - C_nb b_g + w_g

   with ``f_n`` the nominal specific force (gravity and the planned speed changes): its horizontal part
   turns a heading error into a velocity error (Eq. 45), its vertical part turns the tilt the Earth's rate
   builds from a heading error, ``Omega cos L psi``, into the velocity error ``g Omega cos L psi t^2 / 2``
   the filter reads (gyrocompassing in the filter).  Measurements: the GNSS position at the antenna
   (``dp + [C_nb l x] psi + gp``, its white part), the GNSS velocity, the dual antenna's heading.  The start
   position carries the start attitude's error through the mast lever arm ``l`` (``dp_0 = n - [C l x] psi``,
   as the strategy's start).

What it leaves out: the wave-induced motion (the hull's orbital accelerations and the mast's swing add
heading information the nominal motion does not hold: the prediction is the slower side), scale-factor,
misalignment and lever-arm states, Schuler dynamics (5 minutes against 84).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from alignlab.models.earth import OMEGA_IE, normal_gravity


def _expm(A: np.ndarray) -> np.ndarray:
    """scipy's matrix exponential, imported at the first call: this module is on the import path of every
    ``alignlab run`` (the gnss-at-sea strategy registers with the others) and scipy costs a coarse run
    ~0.5-1 s (tests/envs/test_startup.py)."""
    from scipy.linalg import expm

    return expm(A)

#: the filter's inflation of the GNSS start position sigma (m) and of the start velocity sigma (m/s)
#: (estimator/alignment/fine.py, at_sea.py: the last fix is up to a GNSS period old, the hull accelerates)
_START_POS_PAD_M = 0.05
_START_VEL_WAVES_MPS = 0.2
#: the filter's Gauss-Markov intensity per unit bias instability (estimator/nav/filter.py)
_GM_PER_INSTABILITY = 1.0760
#: smallest start tilt sigma (rad) of the strategy
_MIN_TILT_RAD = math.radians(0.05)
#: the strategy's inflation of the coarse sigmas into the priors of its backtracking start, and the largest
#: such heading prior (estimator/alignment/fine.py PRIOR_INFLATION, 3 x MAX_START_HEADING_SIGMA_DEG)
_PRIOR_INFLATION = 5.0
_MAX_START_HEADING_RAD = math.radians(2.0)
_MAX_PRIOR_HEADING_RAD = math.radians(6.0)


@dataclass(frozen=True)
class AtSeaInputs:
    """SI inputs of the at-sea covariance analysis (per axis one-sigma; see the module docstring)."""

    lat_rad: float
    h_m: float
    duration_s: float
    heading_rad: float
    gyro_bias_rps: float                 # repeatability and instability combined
    gyro_instability_rps: float
    gyro_arw_rpss: float
    gyro_corr_time_s: float
    accel_bias_mps2: float
    accel_instability_mps2: float
    accel_vrw_mpsps: float
    accel_corr_time_s: float
    accel_misalignment_rad: float
    gnss_horizontal_sigma_m: float
    gnss_vertical_sigma_m: float
    gnss_velocity_sigma_mps: float
    gnss_rate_hz: float
    gnss_correlated_fraction: float = 0.0
    gnss_correlation_time_s: float = 0.0
    lever_arm_b: tuple = (0.0, 0.0, 0.0)         # the GNSS antenna from the IMU, body FLU (m)
    speed_profile: tuple = ()                    # ((t_s, forward speed m/s), ...) knots of the plan
    coarse_s: float = 180.0
    level_s: float = 20.0
    dual_antenna_sigma_rad: float | None = None  # one fix's heading sigma (with the mounting), None: absent
    dual_antenna_rate_hz: float = 1.0
    roll_rms_rad: float = 0.0                    # the wave-induced roll (nominal, sinusoidal) and its period
    roll_period_s: float = 10.0
    reprocess: bool = True                       # the strategy's at_sea_reprocess (the backtracking start)


def coarse_sigmas(inp: AtSeaInputs, T: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
    """(tilt, heading) one-sigma (rad) of the velocity-aided coarse stage after a window ``T`` (s)."""
    T = np.maximum(np.asarray(T, float), 1e-3)
    g = float(normal_gravity(inp.lat_rad, inp.h_m))
    sv = inp.gnss_velocity_sigma_mps
    tilt = np.sqrt((inp.accel_bias_mps2 / g) ** 2 + (sv / (g * T)) ** 2 + inp.accel_misalignment_rad ** 2
                   + (0.5 * inp.gyro_bias_rps * T) ** 2 + inp.gyro_arw_rpss ** 2 * T)
    wh = OMEGA_IE * math.cos(inp.lat_rad)
    h2 = ((inp.gyro_bias_rps / wh) ** 2 + 12.0 * (inp.gyro_arw_rpss / wh) ** 2 / T
          + (math.tan(inp.lat_rad) * tilt) ** 2 + 12.0 * (2.0 * sv / (g * wh * T * T)) ** 2)
    return tilt, np.sqrt(h2)


def wave_roll_rms_rad(spectrum, rel_from_rad: float, speed_mps: float, spreading_s: float, roll_period_s: float,
                      zeta: float, zeta_q10: float = 0.0, g: float = 9.80665) -> float:
    """Roll one-sigma (rad) of a hull in an irregular sea: the linear roll RAO on the wave slope.

    ``spectrum(omega)`` is the one-sided wave spectrum (m^2 s/rad); ``rel_from_rad`` the mean direction the
    waves come from relative to the bow (0: head seas, pi/2: beam seas); the roll is excited by the wave
    slope across the hull ``k a sin(beta)`` (a hull small against the wave length, Froude-Krylov; Lewis (ed.),
    *Principles of Naval Architecture* III (1989) 8.3; Fossen, *Handbook of Marine Craft Hydrodynamics and
    Motion Control* (2011) 8.2) through the single-degree-of-freedom response
    ``1 / sqrt((1 - r^2)^2 + (2 zeta r)^2)``, ``r = omega_e / omega_4``, at the encounter frequency
    ``omega_e = |omega + k U cos(beta)|`` (beta from the bow); the directions spread as cos-2s about the mean.  The quadratic
    (bilge-keel) damping ``zeta_q10`` (its equivalent linear ratio at 10 deg of roll) is linearised at the
    roll amplitude ``sqrt(2) sigma`` (Himeno 1981), by fixed-point iteration.
    """
    w = np.linspace(0.05, 4.0, 800)
    S = np.asarray(spectrum(w), float)
    th = np.linspace(-math.pi, math.pi, 181)
    D = np.cos(0.5 * th) ** (2.0 * spreading_s) if spreading_s > 0 else (np.abs(th) < 1e-9).astype(float)
    D = D / D.sum()
    beta = rel_from_rad + th                                        # per direction
    k = w * w / g
    we = np.abs(w[:, None] + k[:, None] * speed_mps * np.cos(beta)[None, :])
    slope2 = (k * k * S)[:, None] * (np.sin(beta) ** 2 * D)[None, :]
    r = we * roll_period_s / (2.0 * math.pi)
    dw = float(w[1] - w[0])
    sigma = 0.0
    for _ in range(20):
        z = zeta + zeta_q10 * math.sqrt(2.0) * sigma / math.radians(10.0)
        rao2 = 1.0 / ((1.0 - r * r) ** 2 + (2.0 * z * r) ** 2)
        new = math.sqrt(float(np.sum(slope2 * rao2)) * dw)
        if abs(new - sigma) < 1e-6 * max(new, 1e-9):
            return new
        sigma = 0.5 * (sigma + new) if sigma else new
    return sigma


def _skew(v) -> np.ndarray:
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _forward_accel(profile: tuple, t: np.ndarray) -> np.ndarray:
    """The planned forward acceleration (m/s^2) at times ``t``: the slope of the speed knots."""
    if len(profile) < 2:
        return np.zeros_like(t)
    tk = np.array([p[0] for p in profile], float)
    uk = np.array([p[1] for p in profile], float)
    dt = np.diff(tk)
    slope = np.where(dt > 0, np.diff(uk) / np.where(dt > 0, dt, 1.0), 0.0)
    i = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, len(slope) - 1)
    return np.where((t >= tk[0]) & (t < tk[-1]), slope[i], 0.0)


@functools.lru_cache(maxsize=64)
def heading_sigma_timeline(inp: AtSeaInputs, step_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(t_s, heading one-sigma rad) over ``[0, duration_s]``: the coarse stage, then the filter (cached: the
    arrays are shared, do not modify them)."""
    T = float(inp.duration_s)
    dt = 1.0 / inp.gnss_rate_hz if step_s is None else float(step_s)
    da = inp.dual_antenna_sigma_rad
    t0 = inp.level_s if da is not None else inp.coarse_s
    if da is None:
        # the strategy starts its filter at the first block end (1 s) from coarse_s on whose coarse heading sigma
        # is below its limit (MAX_START_HEADING_SIGMA_DEG, 2 deg)
        tt = np.arange(math.ceil(t0), math.ceil(T) + 1.0, 1.0)
        ok = np.nonzero(coarse_sigmas(inp, tt)[1] < _MAX_START_HEADING_RAD)[0]
        t0 = float(tt[ok[0]]) if len(ok) else math.inf
    t_c = np.arange(1.0, min(t0, T) + 1e-9, 1.0)
    if len(t_c) == 0:       # less than a second of coarse stage: its end alone (`recommend` asked at 0.5 s)
        t_c = np.array([max(min(t0, T), 1e-3)])
    _, s_c = coarse_sigmas(inp, t_c)
    if T <= t0:
        return t_c, s_c
    tilt0, sh0 = (float(x) for x in coarse_sigmas(inp, t0))
    sh0 = max(sh0, math.radians(0.01))
    # the backtracking start (the strategy's _backtrack): the filter runs from the first fix over the stored
    # data, from the coarse solve's priors inflated; its sigma is shown from the coarse stage's end on
    t_f = t0
    if da is None and inp.reprocess:
        t_f = 1.0 / inp.gnss_rate_hz
        tilt0, sh0 = _PRIOR_INFLATION * tilt0, min(_PRIOR_INFLATION * sh0, _MAX_PRIOR_HEADING_RAD)
    if da is not None:
        sh0 = max(float(da), math.radians(0.01))
    tilt0 = max(tilt0, _MIN_TILT_RAD)
    L = inp.lat_rad
    g = float(normal_gravity(L, inp.h_m))
    # NED: Earth rate, the body's heading (level), the antenna lever arm (FLU -> FRD)
    w_ie = OMEGA_IE * np.array([math.cos(L), 0.0, -math.sin(L)])
    ch, sh = math.cos(inp.heading_rad), math.sin(inp.heading_rad)
    C = np.array([[ch, -sh, 0.0], [sh, ch, 0.0], [0.0, 0.0, 1.0]])
    lever = np.asarray(inp.lever_arm_b, float) * np.array([1.0, -1.0, -1.0])
    S_l = _skew(C @ lever)
    frac = inp.gnss_correlated_fraction if inp.gnss_correlation_time_s > 0 else 0.0
    n = 18
    P = np.zeros((n, n))
    sp = np.array([inp.gnss_horizontal_sigma_m, inp.gnss_horizontal_sigma_m, inp.gnss_vertical_sigma_m])
    P[0:3, 0:3] = np.diag((sp + _START_POS_PAD_M) ** 2)
    P[3:6, 3:6] = np.eye(3) * (inp.gnss_velocity_sigma_mps ** 2 + _START_VEL_WAVES_MPS ** 2)
    P[6:9, 6:9] = np.diag([tilt0 ** 2, tilt0 ** 2, sh0 ** 2])
    P[9:12, 9:12] = np.eye(3) * inp.gyro_bias_rps ** 2
    P[12:15, 12:15] = np.eye(3) * inp.accel_bias_mps2 ** 2
    gp = sp * math.sqrt(frac)
    P[15:18, 15:18] = np.diag(np.maximum(gp, 1e-6) ** 2)
    # the start position is the fix less the lever arm turned by the start attitude: dp_0 = n - [C l x] psi
    Paa = P[6:9, 6:9].copy()
    P[0:3, 0:3] += S_l @ Paa @ S_l.T
    P[0:3, 6:9] = -S_l @ Paa
    P[6:9, 0:3] = P[0:3, 6:9].T
    tau_g, tau_a = inp.gyro_corr_time_s, inp.accel_corr_time_s
    tau_p = inp.gnss_correlation_time_s if frac > 0 else 1e9
    qd = np.zeros(n)
    qd[3:6] = inp.accel_vrw_mpsps ** 2
    qd[6:9] = inp.gyro_arw_rpss ** 2
    qd[9:12] = (_GM_PER_INSTABILITY * inp.gyro_instability_rps) ** 2 * 2.0 / tau_g
    qd[12:15] = (_GM_PER_INSTABILITY * inp.accel_instability_mps2) ** 2 * 2.0 / tau_a
    qd[15:18] = gp ** 2 * 2.0 / tau_p
    H_p = np.zeros((3, n))
    H_p[:, 0:3] = np.eye(3)
    H_p[:, 6:9] = S_l
    H_p[:, 15:18] = np.eye(3)
    H_v = np.zeros((3, n))
    H_v[:, 3:6] = np.eye(3)
    R_p = np.diag(sp ** 2 * (1.0 - frac))
    R_v = np.eye(3) * inp.gnss_velocity_sigma_mps ** 2
    H = np.vstack([H_p, H_v])
    R = np.zeros((6, 6))
    R[:3, :3], R[3:, 3:] = R_p, R_v
    ts = np.arange(t_f, T + 1e-9, dt) if t_f < t0 else np.arange(t0, T + 1e-9, dt)
    acc = _forward_accel(inp.speed_profile, ts)
    cache: dict = {}
    out = np.empty(len(ts))
    k_da = max(int(round(inp.gnss_rate_hz / inp.dual_antenna_rate_hz)), 1)
    w_r = 2.0 * math.pi / inp.roll_period_s
    amp = math.sqrt(2.0) * inp.roll_rms_rad
    for k in range(len(ts)):
        if amp > 0:
            ph = w_r * ts[k]
            r = amp * math.sin(ph)
            Cr = C @ np.array([[1.0, 0.0, 0.0], [0.0, math.cos(r), -math.sin(r)], [0.0, math.sin(r), math.cos(r)]])
            w_b = np.array([amp * w_r * math.cos(ph), 0.0, 0.0])
            H[0:3, 6:9] = _skew(Cr @ lever)
            H[3:6, 6:9] = _skew(Cr @ np.cross(w_b, lever))
        if k:
            key = round(float(acc[k - 1]), 9)
            if key not in cache:
                F = np.zeros((n, n))
                F[0:3, 3:6] = np.eye(3)
                f_n = np.array([ch * acc[k - 1], sh * acc[k - 1], -g])
                F[3:6, 6:9] = _skew(f_n)
                F[3:6, 3:6] = -2.0 * _skew(w_ie)
                F[3:6, 12:15] = C
                F[6:9, 6:9] = -_skew(w_ie)
                F[6:9, 9:12] = -C
                F[9:12, 9:12] = -np.eye(3) / tau_g
                F[12:15, 12:15] = -np.eye(3) / tau_a
                F[15:18, 15:18] = -np.eye(3) / tau_p
                # van Loan: the exact discrete transition and process noise of one step
                M = np.zeros((2 * n, 2 * n))
                M[:n, :n] = -F
                M[:n, n:] = np.diag(qd)
                M[n:, n:] = F.T
                E = _expm(M * dt)
                Phi = E[n:, n:].T
                cache[key] = (Phi, Phi @ E[:n, n:])
            Phi, Qd = cache[key]
            P = Phi @ P @ Phi.T + Qd
        P = _update(P, H, R)
        if da is not None and k % k_da == 0:
            h = np.zeros((1, n))
            h[0, 8] = 1.0
            P = _update(P, h, np.array([[da ** 2]]))
        out[k] = math.sqrt(max(P[8, 8], 0.0))
    shown = ts >= t0 - 1e-9
    return np.concatenate([t_c, ts[shown]]), np.concatenate([s_c, out[shown]])


def _update(P: np.ndarray, H: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The Joseph-form covariance update of a linear measurement."""
    S = H @ P @ H.T + R
    K = np.linalg.solve(S, H @ P).T
    A = np.eye(len(P)) - K @ H
    P = A @ P @ A.T + K @ R @ K.T
    return 0.5 * (P + P.T)


def time_to_sigma(t: np.ndarray, s: np.ndarray, level_rad: float) -> float | None:
    """First time (s) the sigma is at or below ``level_rad`` and stays there; None if it does not."""
    above = np.nonzero(~(s <= level_rad))[0]
    if not len(above):
        return float(t[0])
    i = int(above[-1]) + 1
    return round(float(t[i]), 3) if i < len(t) else None


__all__ = ["AtSeaInputs", "coarse_sigmas", "heading_sigma_timeline", "time_to_sigma"]
