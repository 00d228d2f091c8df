"""Coarse alignment strategies: ``level``, ``gyrocompass``, ``inertial-frame``.

All three stream: each ``process`` call updates running sums or integrals
(vectorised within a block, numba for the inertial-frame integration), and
``estimate()`` may be called at any time.

Sign conventions (estimate minus truth, NWU/FLU, heading clockwise), derived
to first order for a level IMU and checked by ``tests/estimator/test_coarse.py``:

* level (Eq. 2-3): a forward accelerometer bias ``b_F`` gives a pitch error
  ``+b_F/g``; a left accelerometer bias ``b_L`` gives a roll error ``+b_L/g``.
* gyrocompass (Eq. 11-13): a gyro bias with an East component ``b_E > 0`` (the
  apparent Earth rate is turned from North towards East, clockwise) gives a
  heading error ``-b_E / (Omega cos L)``.  Body axes at heading 0: East is
  ``-Left``, so a Left gyro bias ``b_L`` gives ``+b_L / (Omega cos L)``.
  Levelling coupling: a West accelerometer bias ``b_W`` tilts the estimated
  vertical, which leaks the vertical Earth rate ``Omega sin L`` into the
  horizontal plane: heading error ``-tan(L) b_W / g`` (the magnitude of Eq. 35).
* inertial-frame (Eq. 22-30): a North accelerometer bias drift ``bdot_N > 0``
  turns the apparent East direction of the gravity motion towards North
  (anticlockwise): heading error ``+bdot_N / (Omega cos L g)`` (Eq. 30); the
  gyro bias and accelerometer bias terms have the gyrocompass signs above.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from alignlab.estimator.alignment.motion import (
    HEADING_INVALID_RAD,
    Motion,
    MotionMonitor,
    judge_static,
    sway_sigmas,
    transport_heading_rad,
)
from alignlab.estimator.alignment.strategies import (
    ARW_FLOOR_RPSS,
    VRW_FLOOR_MPSPS,
    AlignmentContext,
    Estimate,
    Strategy,
    StrategyOptions,
    register,
)
from alignlab.estimator.nav.kernels import inertial_integrals_kernel
from alignlab.estimator.nav.strapdown import as_increments
from alignlab.models.earth import OMEGA_IE, earth_rate_n, normal_gravity
from alignlab.models.rotations import dcm_to_euler, rotvec_to_dcm

_NAN = float("nan")

#: ARW and VRW factors of the inertial-frame least-squares fit (regressors t, t^2/2,
#: t^3/6, uniform weights): heading sigma = K_ARW ARW / (Omega cos L sqrt(T)) and
#: K_VRW VRW / (Omega cos L g T^1.5), computed from the fit's covariance for a
#: Wiener process (see ``tests/estimator/test_coarse.py::test_inertial_frame_noise_factors``).
K_ARW = 1.249
K_VRW = 4.718
#: m/s -- the inertial-frame fit's velocity term below this is sway or hover drift, not a voyage (no term);
#: above it its North component enters the heading sigma through Eq. 18-21; above
#: ``FIT_SPEED_INVALID_MPS`` the vehicle is underway (the fit's constant velocity no longer describes it): invalid
FIT_SPEED_ALLOWED_MPS = 0.2
FIT_SPEED_INVALID_MPS = 2.0
#: the North-column fixed point of ``InertialFrame._solve``: iterated until the column moves less than this
#: (a unit vector: 1e-13 rad) or this many times
_SOLVE_TOL = 1e-13
_SOLVE_MAX_ITER = 50
#: Hz -- the inertial-frame fit keeps its epochs at about this rate for its residual (the motion it leaves)
RESIDUAL_RATE_HZ = 10.0
#: the residual's heading and tilt terms times this: the fit absorbs part of the motion into its own regressors,
#: so the residual's variance and autocorrelation are thinned exactly where the fit's weights live (a synthetic
#: sway, tests/estimator/test_inertial_frame_residual.py: the error over the term without it has an RMS of 1.05-1.5
#: for correlation times of 1-10 s; population seed 1, the 23 valid inertial-frame members that rotate or move,
#: heading / roll / pitch normalised RMS 0.83 / 0.89 / 0.73 with it, worst 2.2 sigma)
RESIDUAL_FACTOR = 1.5
#: s -- the residual's slow part: its moving average over this span (longer than a wave or a hover's sway period)
RESIDUAL_SLOW_S = 10.0
#: m/s -- the slow residual's speed (its change over RESIDUAL_SLOW_S spans, RMS) beyond which the vehicle changed
#: its speed: the fit's model (a vehicle swaying about a point that moves at a constant velocity) does not hold and
#: the part of the motion it absorbed is beyond a first-order estimate: invalid.  Population seed 1: the valid
#: members that rotate or drift left at most 0.06 m/s (quad-hover-typical; boat-sea-state 0.024), the boats and
#: the quadrotor that accelerated, 14-10000 sigma off, 0.26-2.5 m/s (members 1427, 953, 1160)
RESIDUAL_SPEED_INVALID_MPS = 0.15
#: the residual's RMS (horizontal, m) beyond which it is no bound on the motion the fit absorbs: this share of the
#: displacement of the heading's own shape over the window, ``Omega cos L g T^3 / 6`` (0.16 m in 12 s at 37.5S,
#: 1.2 m in 22 s at 13S, 160 m in 120 s).  The fit's shapes (t, t^2/2, t^3/6) absorb the motion of the window's
#: own time scale unseen (1 deg of heading per 3 mm of the t^3 shape in 12 s:
#: tests/estimator/test_inertial_frame_displacement.py); what they leave, when it is a sizeable share of the
#: heading's signal, says that the part they absorbed may be as large as that signal: invalid.  The CI population
#: (seed 1, runs of 10-30 s): member 41, a quadrotor hovering against gusts for 12 s, 0.032 m (0.2 of 0.16 m), was
#: 67 deg off at a 3.5 deg sigma; member 81, a quadrotor flying off at 3.5 m/s and stopping in 22 s, 0.64 m (0.52
#: of 1.2 m), 125 deg off at 8.5 deg; synthetic hovers of 12 s, 0.16-0.37, 45-85 deg off at sigmas of 15-21 deg
RESIDUAL_SIGNAL_MAX = 0.05


def level_from_f(f_b: NDArray) -> tuple[float, float]:
    """Roll and pitch (rad) from a specific force at rest ``f_b`` (3,), m/s^2 (Eq. 2-4).

    ``f_b = g [sin(pitch), cos(pitch) sin(roll), cos(pitch) cos(roll)]``.
    """
    f = np.asarray(f_b, dtype=float)
    return float(math.atan2(f[1], f[2])), float(math.atan2(f[0], math.hypot(f[1], f[2])))


def analytic_c_nb(f_b: NDArray, omega_b: NDArray) -> NDArray:
    """Analytic (TRIAD) ``C_nb`` from the mean specific force and angular rate at rest.

    Up is along ``f_b``; North is the horizontal part of ``omega_b`` (the Earth
    rate, Eq. 10-11); West = Up x North.  Rows of ``C_nb`` are the NWU axes in [b].
    """
    up = np.asarray(f_b, float) / np.linalg.norm(f_b)
    w = np.asarray(omega_b, float)
    north = w - np.dot(w, up) * up
    north /= np.linalg.norm(north)
    west = np.array([up[1] * north[2] - up[2] * north[1], up[2] * north[0] - up[0] * north[2],
                     up[0] * north[1] - up[1] * north[0]])  # up x north, without np.cross's overhead
    return np.stack([north, west, up])




def _tilt_sigma(ctx: AlignmentContext, duration_s: float, g: float) -> float:
    """Roll/pitch one-sigma (rad): accelerometer bias (Eq. 3), VRW averaged over the window, and the
    accelerometer triad's misalignment: an off-diagonal element m reads m g of gravity on a horizontal axis
    (``f_x = M[x, z] g``), a tilt of m rad (the budget's "not in paper" levelling row; on the navigation grade
    0.05 mrad, as large as 0.05 mg / g)."""
    e = ctx.imu_errors
    vrw2 = max(e.accel_vrw_mpsps, VRW_FLOOR_MPSPS) ** 2 / duration_s if duration_s > 0 else math.inf
    return math.sqrt((e.accel_bias_total_mps2**2 + vrw2) / g**2 + e.accel_misalignment_rad**2)


def _gyro_heading_terms(ctx: AlignmentContext, duration_s: float, g: float, k_arw: float = 1.0) -> list[float]:
    """Heading one-sigma terms (rad) common to the Earth-rate methods: gyro bias (Eq. 13/16,
    repeatability and instability), ARW averaging (Eq. 38-40), levelling coupling tan(L) b_a/g (Eq. 35)."""
    e = ctx.imu_errors
    wh = OMEGA_IE * math.cos(ctx.lat_rad)
    arw = k_arw * max(e.gyro_arw_rpss, ARW_FLOOR_RPSS) / math.sqrt(duration_s) / wh if duration_s > 0 else math.inf
    return [e.gyro_bias_total_rps / wh, arw, abs(math.tan(ctx.lat_rad)) * _tilt_sigma(ctx, duration_s, g)]


#: the sway-rate heading term is named in the warnings when it is at least this share of the other terms (below,
#: it moves the sigma by under 0.5 %: an ideal IMU's sway of 1e-15 deg is no news)
SWAY_RATE_WARN = 0.1


def judge_heading(strategy: Strategy, m: Motion, terms: list[float], tilt_rad: float,
                  uses_rotation: bool = True, tilt_change: bool = False,
                  west_b: NDArray | None = None) -> list[float]:
    """The heading one-sigma terms (rad) of an Earth-rate method with the window's motion added, and the
    verdict on the heading recorded on ``strategy``.

    Added terms (each only when nonzero, so a still window's sigma is unchanged): the mean-rate error of a
    rotation beyond its allowance, ``rotation / (T Omega cos L)``; the levelling coupling of the motion's
    tilt, ``tan(L) tilt`` (Eq. 35); the transport rate of the North speed measured or declared,
    ``v_N / (R Omega cos L)`` (Eq. 18-21).  A gyro bias beyond :data:`HEADING_INVALID_RAD` times the
    horizontal Earth rate, or a total beyond :data:`HEADING_INVALID_RAD`, makes the result invalid.
    ``uses_rotation`` False: the method compensates rotations with the gyros (no rotation term).
    ``tilt_change`` (analytic gyrocompassing, which averages the rate): when the level moves
    (:attr:`Motion.level_moving`: occupants, loads, wind, each tilt well below the rotation floor), the change
    of the level between the start and the end of the window (:attr:`Motion.tilt_change_rad`) is a mean rate
    ``change / T`` read as Earth rate; the term ``hypot(change, its noise) / (T Omega cos L)``
    (docs/disturbances.md).  ``west_b`` (the method's West axis in body axes, analytic gyrocompassing): when the
    level sways (:attr:`Motion.sway_rad`), its change between the start and the end of the window about that
    axis, ``sqrt(2)`` times the sway's RMS about it (:attr:`Motion.sway_cov_rad2`), is a mean rate about West
    read as Earth rate: the term ``sqrt(2) sigma_W / (T Omega cos L)`` (population seed 1 member 1789, a
    drifting boat rocking 0.12 deg RMS: heading 6 deg off at a sigma of 1 deg).
    """
    ctx = strategy.ctx
    wh = OMEGA_IE * math.cos(ctx.lat_rad)
    out = list(terms)
    if uses_rotation and m.rotated and m.duration_s > 0:
        out.append(m.rotation_rad / m.duration_s / wh)
    if tilt_change and m.level_moving and m.duration_s > 0:
        term = math.hypot(m.tilt_change_rad, m.tilt_change_sigma_rad) / m.duration_s / wh
        out.append(term)
        strategy.warn("tilt-change", f"level moving: changed by {math.degrees(m.tilt_change_rad):.2g} deg "
                      f"(+- {math.degrees(m.tilt_change_sigma_rad):.2g}) over the window: heading term "
                      f"{math.degrees(term):.2g} deg in the sigma")
    else:
        strategy.clear_warning("tilt-change")
    sw2 = float(west_b @ m.sway_cov_rad2 @ west_b) if west_b is not None and m.sway_cov_rad2 is not None else 0.0
    term = math.sqrt(2.0 * sw2) / m.duration_s / wh if sw2 > 0.0 and max(m.sway_rad) > 0.0 and m.duration_s > 0 else 0.0
    if term > SWAY_RATE_WARN * math.sqrt(sum(x * x for x in out)):   # a warning when it moves the sigma
        strategy.warn("sway-rate", f"level swaying {math.degrees(math.sqrt(sw2)):.2g} deg RMS about West: its change "
                      f"over the window reads as Earth rate, heading term {math.degrees(term):.2g} deg in the sigma")
    else:
        strategy.clear_warning("sway-rate")
    if term > 0.0:
        out.append(term)
    if tilt_rad > 0:
        out.append(abs(math.tan(ctx.lat_rad)) * tilt_rad)
    tr = transport_heading_rad(ctx, m.north_speed_mps)
    if tr > 0:
        out.append(tr)
        strategy.warn("transport", f"North speed {m.north_speed_mps:.2g} m/s "
                      f"({'declared drift' if m.declared_speed_mps > 0 and m.speed_mps <= 0 else 'measured'}): "
                      f"Eq. 21 heading term {math.degrees(tr):.2g} deg in the sigma")
    else:
        strategy.clear_warning("transport")
    bias = ctx.imu_errors.gyro_bias_total_rps
    if bias > HEADING_INVALID_RAD * wh:
        strategy.warn("north", f"cannot find North: gyro bias {math.degrees(bias) * 3600:.3g} deg/h against "
                      f"horizontal Earth rate {math.degrees(wh) * 3600:.3g} deg/h", invalid=True)
    else:
        strategy.clear_warning("north")
        total = math.sqrt(sum(x * x for x in out))
        if total > HEADING_INVALID_RAD:
            strategy.warn("heading", f"heading sigma {math.degrees(total):.3g} deg: no usable heading", invalid=True)
        else:
            strategy.clear_warning("heading")
    return out


class _StaticMeans:
    """Running sums of the increments: mean specific force and angular rate in [b]."""

    def __init__(self, ctx: AlignmentContext) -> None:
        self.sum_dtheta = np.zeros(3)
        self.sum_dv = np.zeros(3)
        self.duration_s = 0.0
        self.t_s = _NAN
        self._dt0 = 1.0 / ctx.imu_rate_hz

    def add(self, imu: Any) -> None:
        t, a, u = as_increments(imu.t_s, imu.dtheta_b, imu.dv_b)
        if not len(t):
            return
        t_prev = self.t_s if math.isfinite(self.t_s) else t[0] - self._dt0
        self.duration_s += float(t[-1] - t_prev)
        self.sum_dtheta += a.sum(axis=0)
        self.sum_dv += u.sum(axis=0)
        self.t_s = float(t[-1])

    @property
    def f_b(self) -> NDArray:
        return self.sum_dv / self.duration_s

    @property
    def omega_b(self) -> NDArray:
        return self.sum_dtheta / self.duration_s


class _StaticStrategy(Strategy):
    """A static method on the mean specific force and angular rate (:class:`_StaticMeans`)."""

    def __init__(self, ctx: AlignmentContext) -> None:
        super().__init__(ctx)
        self._m = _StaticMeans(ctx)
        self._g = float(normal_gravity(ctx.lat_rad, ctx.h_m))
        self._motion = MotionMonitor(ctx)

    def process(self, imu: Any, aids: Mapping[str, Any]) -> None:
        self._m.add(imu)
        self._motion.add(imu, aids)


@register
class Level(_StaticStrategy):
    """``level``: roll and pitch from the mean specific force (Eq. 2-4); no heading.

    Sigma: accelerometer bias (repeatability and instability, Eq. 3) and the VRW
    averaged over the window, divided by g.
    """

    name = "level"

    def estimate(self) -> Estimate:
        m = self._m
        if m.duration_s <= 0:
            return Estimate(m.t_s, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN)
        roll, pitch = level_from_f(m.f_b)
        mo = self._motion.motion()
        s = math.hypot(_tilt_sigma(self.ctx, m.duration_s, self._g), judge_static(self, mo, self._g))
        sr, sp = sway_sigmas(self, mo, s)
        return Estimate(m.t_s, roll, pitch, _NAN, sr, sp, _NAN, extra={"f_b_mean_mps2": m.f_b.copy()})


@register
class Gyrocompass(_StaticStrategy):
    """``gyrocompass``: analytic alignment from the mean gyro and accelerometer outputs
    (Eq. 11-16): the vertical from the specific force, North from the horizontal part
    of the angular rate.  Needs a truly static IMU.

    Heading sigma: gyro bias (Eq. 13/16), ARW averaging (Eq. 38-40) and the
    levelling coupling ``tan(L) sigma_tilt`` (Eq. 35), combined in quadrature.
    """

    name = "gyrocompass"
    uses_earth_rate = True

    def estimate(self) -> Estimate:
        m = self._m
        if m.duration_s <= 0:
            return Estimate(m.t_s, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN)
        C = analytic_c_nb(m.f_b, m.omega_b)
        roll, pitch, heading = (float(x) for x in dcm_to_euler(C))
        mo = self._motion.motion()
        tilt = judge_static(self, mo, self._g, inertial_speed=True)
        s = math.hypot(_tilt_sigma(self.ctx, m.duration_s, self._g), tilt)
        sr, sp = sway_sigmas(self, mo, s)
        terms = judge_heading(self, mo, _gyro_heading_terms(self.ctx, m.duration_s, self._g),
                              math.hypot(tilt, mo.sway_tilt_rad), tilt_change=True, west_b=C[1])
        sh = math.sqrt(sum(x * x for x in terms))
        return Estimate(m.t_s, roll, pitch, heading, sr, sp, sh, C_nb=C,
                        extra={"f_b_mean_mps2": m.f_b.copy(), "omega_b_mean_rps": m.omega_b.copy()})


def _series_terms(x: NDArray) -> tuple[NDArray, NDArray, NDArray]:
    """``c1 = (1 - cos x)/x^2``, ``s1 = (x - sin x)/x^3``, ``c2 = 1/2 - c1`` without cancellation."""
    x2 = x * x
    small = x < 1e-2
    xs = np.where(small, 1.0, x)
    c1 = np.where(small, 0.5 - x2 / 24 + x2 * x2 / 720, 2.0 * np.sin(0.5 * xs) ** 2 / (xs * xs))
    s1 = np.where(small, 1 / 6 - x2 / 120 + x2 * x2 / 5040, (xs - np.sin(xs)) / xs**3)
    c2 = np.where(small, x2 / 24 - x2 * x2 / 720 + x2**3 / 40320, 0.5 - c1)
    return c1, s1, c2


def gravity_position_n0(tau_s: NDArray, lat_rad: float, g: float) -> NDArray:
    """Double integral of the specific force at rest in the inertial frame [n0]
    (the NWU frame at the start, fixed in inertial space), closed form.

    At rest ``f_n0(tau) = Exp([omega_ie_n x] tau) [0, 0, g]``: gravity turns about the
    Earth axis (its derivative is ``omega_ie x f``, East, Eq. 23-24).  Returns
    ``int_0^tau int_0^s f_n0 dr ds``, shape (m, 3), m.
    """
    tau = np.asarray(tau_s, dtype=float)
    k = np.array([math.cos(lat_rad), 0.0, math.sin(lat_rad)])
    e = np.array([0.0, 0.0, 1.0])
    kxe = np.cross(k, e)
    c1, s1, c2 = _series_terms(OMEGA_IE * tau)
    t2 = tau * tau
    return g * (np.outer(t2 * c1, e) + np.outer(OMEGA_IE * t2 * tau * s1, kxe) + np.outer(t2 * c2, k * k[2]))


class InertialFrameOptions(StrategyOptions):
    """``[strategy]`` options of ``inertial-frame``."""

    min_duration_s: float = Field(5.0, gt=0.0, description=(
        "s: no heading before this much data (roll and pitch then come from the mean specific force "
        "in [b0], i.e. the mid-window attitude, off by at most the Earth rotation over half the "
        "window, Omega T / 2)"))


@register
class InertialFrame(Strategy):
    """``inertial-frame``: the acceleration-derivative method (Eq. 22-29).

    The gyros are integrated into the inertial frame [b0] (the body at the
    start): ``C_b0b(t)``; the specific force is integrated twice in [b0]:
    ``P_b0(t)``.  At rest this double integral is ``C_b0n0 P_n0(t)`` with the
    closed form :func:`gravity_position_n0`: gravity turns about the Earth axis,
    its East drift ``Omega cos L g t^3 / 6`` giving the heading.  A least-squares
    fit over every epoch, ``P_b0(t) = A P_n0(t) + u t``, estimates the columns of
    ``A = C_b0n0`` (Up and West; North = West x Up, iterated for the tiny North
    part of ``P_n0``) and the nuisance ``u`` (the unknown initial velocity of a
    swaying vehicle).  Rotations are compensated by the gyros; translations
    (sway, vibration) are bounded in position and averaged by the fit.  Then
    ``C_nb(t) = C_n(t)n0 C_n0b0 C_b0b(t)``.

    Heading sigma (quadrature): gyro bias (Eq. 13/16), ARW through the fit
    (``K_ARW``, Eq. 38-40), levelling coupling (Eq. 35-36), VRW through the fit
    (``K_VRW``), and the accelerometer bias instability read as a drift
    ``b_ai / T`` over the window (Eq. 30-31; a heuristic, the datasheet gives no
    drift rate).  Roll/pitch sigma as ``level``.

    Options: :class:`InertialFrameOptions`.
    """

    name = "inertial-frame"
    uses_earth_rate = True

    Options = InertialFrameOptions

    def __init__(self, ctx: AlignmentContext) -> None:
        super().__init__(ctx)
        self._g = float(normal_gravity(ctx.lat_rad, ctx.h_m))
        self._w_n = earth_rate_n(ctx.lat_rad)
        self._min_T = self.options.min_duration_s
        self._dt0 = 1.0 / ctx.imu_rate_hz
        self._C = np.eye(3)
        self._V = np.zeros(3)
        self._P = np.zeros(3)
        self._prev = np.zeros(6)
        self._t0 = _NAN
        self._t = _NAN
        self._S = np.zeros((4, 4))  # sum phi phi^T, phi = [P_n0 (3), tau]
        self._R = np.zeros((4, 3))  # sum phi P_b0^T
        self._motion = MotionMonitor(ctx)
        self.fit_velocity_b0_mps = np.zeros(3)
        #: the fit's epochs kept for its residual (every ``_stride``-th sample: about 10 Hz): P_b0 (m) and the regressors
        self._stride = max(1, int(round(ctx.imu_rate_hz / RESIDUAL_RATE_HZ)))
        self._kept_P = np.zeros((0, 3))      # P_b0 at the kept epochs (capacity doubles), then their regressors
        self._kept_phi = np.zeros((0, 4))    # [P_n0, tau] (computed once, in process)
        self._kept_ang = np.zeros(0)         # rad -- the angle of C_b0b (the rotation since the start) there
        self._n_kept = 0
        self._n_seen = 0

    def process(self, imu: Any, aids: Mapping[str, Any]) -> None:
        t, a, u = as_increments(imu.t_s, imu.dtheta_b, imu.dv_b)
        m = len(t)
        self._motion.add(imu, aids)
        if not m:
            return
        if not math.isfinite(self._t0):
            self._t0 = self._t = float(t[0]) - self._dt0
        dt = np.diff(np.concatenate([[self._t], t]))
        Cs, Vs, Ps = np.empty((m, 3, 3)), np.empty((m, 3)), np.empty((m, 3))
        inertial_integrals_kernel(a, u, dt, self._C, self._prev, self._V, self._P, Cs, Vs, Ps)
        tau = t - self._t0
        phi = np.column_stack([gravity_position_n0(tau, self.ctx.lat_rad, self._g), tau])
        self._S += phi.T @ phi
        self._R += phi.T @ Ps
        self._t = float(t[-1])
        keep = (self._n_seen + np.arange(m)) % self._stride == 0
        # the kept epochs' regressors too: the residual, asked once per chunk, then needs no recomputation
        k, n = self._n_kept, int(np.count_nonzero(keep))
        if k + n > len(self._kept_P):
            cap = max(2 * len(self._kept_P), k + n, 1024)
            self._kept_P = np.concatenate([self._kept_P[:k], np.zeros((cap - k, 3))])
            self._kept_phi = np.concatenate([self._kept_phi[:k], np.zeros((cap - k, 4))])
            self._kept_ang = np.concatenate([self._kept_ang[:k], np.zeros(cap - k)])
        self._kept_P[k:k + n] = Ps[keep]
        self._kept_phi[k:k + n] = phi[keep]
        tr = np.trace(Cs[keep], axis1=1, axis2=2)
        self._kept_ang[k:k + n] = np.arccos(np.clip(0.5 * (tr - 1.0), -1.0, 1.0))
        self._n_kept = k + n
        self._n_seen += m

    def _solve(self) -> NDArray:
        """``C_n0b0`` from the accumulated normal equations."""
        S, R = self._S, self._R
        r = [1, 2, 3]  # West, Up, tau
        scale = np.sqrt(np.diag(S)[r])
        Sr = S[np.ix_(r, r)] / np.outer(scale, scale)
        a_N = np.zeros(3)
        # the iteration is a deterministic map of a_N: once an input comes back bit for bit (it hovers at the
        # rounding level above _SOLVE_TOL on a moving vehicle), the rest of the _SOLVE_MAX_ITER iterations
        # repeat that cycle, and the last one's outputs are read from it (the same bits, without the work)
        seen: dict[bytes, int] = {}
        done: list[tuple[NDArray, NDArray]] = []
        for i in range(_SOLVE_MAX_ITER):
            key = a_N.tobytes()
            if key in seen:
                j = seen[key]
                theta, a_N = done[j + (_SOLVE_MAX_ITER - 1 - j) % (i - j)]
                break
            seen[key] = i
            rhs = (R[r] - np.outer(S[r, 0], a_N)) / scale[:, None]
            theta = np.linalg.solve(Sr, rhs) / scale[:, None]
            a_N_new = np.cross(theta[0], theta[1])
            step = float(np.max(np.abs(a_N_new - a_N)))
            a_N = a_N_new
            done.append((theta, a_N))
            if step < _SOLVE_TOL:
                break
        a_W, a_U = theta[0], theta[1]
        #: m/s -- the fit's nuisance velocity (the vehicle's mean velocity over ground, in [b0])
        self.fit_velocity_b0_mps = theta[2].copy()
        self._theta = np.vstack([a_N, theta])  # rows: a_N, a_W, a_U, u (the fit's coefficients)
        up = a_U / np.linalg.norm(a_U)
        west = a_W - np.dot(a_W, up) * up
        west /= np.linalg.norm(west)
        north = np.cross(west, up)
        return np.stack([north, west, up])  # rows: n0 axes in [b0] -> C_n0b0

    def fit_residual(self, C_n0b0: NDArray) -> dict[str, float]:
        """The motion the fit leaves and its first-order effect on the heading and the level.

        The residual ``r_k = P_b0(t_k) - A P_n0(t_k) - u t_k`` over the kept epochs (what the gyros and the
        gravity model did not explain: translation, heave, sway), in [n0].  A displacement ``x`` of the vehicle
        moves the fit's West column towards North by ``c_W^T x_N`` and its Up column by ``c_U^T x_h``, with
        ``c`` the rows of the least-squares solution ``(Phi^T Phi)^-1 Phi^T``.  The residual itself is
        orthogonal to every such row, so its effect is taken as that of a stationary process of the
        residual's autocovariance ``gamma`` (the least-squares covariance with the residual's correlation,
        a heteroscedasticity-and-autocorrelation-consistent sandwich): ``var = sum_|k|<m gamma(k) R_c(k) +
        gamma(0) (sum c)^2``, ``R_c`` the autocorrelation of ``c`` (both by FFT, the biased estimate of
        ``gamma``), the lags up to the residual's first zero of ``gamma`` (its initial positive sequence), and
        the second term the start: ``P_b0`` is the displacement from where the sway had the vehicle at the
        first epoch, an offset of the sway's variance over the whole window.  Then times ``n_eff / (n_eff - 3)``
        for the three shapes the fit took out of ``n_eff = n / (1 + 2 sum rho)`` independent samples, and
        :data:`RESIDUAL_FACTOR`.  A white residual gives ``sigma sqrt(||c||^2 + (sum c)^2)``, a bounded
        oscillation (a hull's heave and sway, a hover's sway) a term that falls with its period, a slow wander a
        large one.

        Returns ``rms_m`` (horizontal RMS, m), ``slow_m`` (horizontal RMS of its :data:`RESIDUAL_SLOW_S` moving
        average, m), ``slow_v_mps`` (RMS change of that average over the same span, per second: the speed the
        vehicle gained or lost, m/s), ``n_eff``, ``heading_rad`` and ``tilt_rad`` (the one-sigma terms, rad).
        """
        n = self._n_kept
        out = {"rms_m": 0.0, "slow_m": 0.0, "slow_v_mps": 0.0, "n_eff": float(n), "heading_rad": 0.0, "tilt_rad": 0.0,
               "rotation_rad": 0.0}
        if n < 8:
            return out
        r_n0 = (self._kept_P[:n] - self._kept_phi[:n] @ self._theta) @ C_n0b0.T  # in [n0]
        h = r_n0[:, :2]
        out["rms_m"] = float(np.sqrt(np.mean(np.sum(h * h, axis=1))))
        dt_kept = self._stride / self.ctx.imu_rate_hz
        w = max(1, min(n // 2, int(round(RESIDUAL_SLOW_S / dt_kept))))
        cum = np.vstack([np.zeros((1, 2)), np.cumsum(h, axis=0)])
        slow = (cum[w:] - cum[:-w]) / w
        out["slow_m"] = float(np.sqrt(np.mean(np.sum(slow * slow, axis=1))))
        dv = (slow[w:] - slow[:-w]) / (w * dt_kept)
        out["slow_v_mps"] = float(np.sqrt(np.mean(np.sum(dv * dv, axis=1)))) if len(dv) else 0.0
        r = [1, 2, 3]  # West, Up, tau
        scale = np.sqrt(np.diag(self._S)[r])
        Sinv = np.linalg.inv(self._S[np.ix_(r, r)] / np.outer(scale, scale)) / np.outer(scale, scale)
        c = self._stride * (self._kept_phi[:n][:, r] @ Sinv[:2].T)  # (n, 2): the West and Up rows at the kept epochs
        nfft = 1 << int(math.ceil(math.log2(2 * n)))
        Rc = np.fft.irfft(np.abs(np.fft.rfft(c, nfft, axis=0)) ** 2, nfft, axis=0)[:n]  # (n, 2) autocorrelations
        ac = np.fft.irfft(np.abs(np.fft.rfft(h, nfft, axis=0)) ** 2, nfft, axis=0)[:n] / n  # (n, 2) biased
        n_eff, lags = float(n), [1, 1]
        for j in range(2):  # North, West: the initial positive sequence of the autocorrelation (Geyer)
            if ac[0, j] > 0:
                neg = np.nonzero(ac[:, j] <= 0.0)[0]
                lags[j] = int(neg[0]) if len(neg) else n
                n_eff = min(n_eff, n / (1.0 + 2.0 * float(ac[1:lags[j], j].sum() / ac[0, j])))
        out["n_eff"] = n_eff
        dof = n_eff / max(n_eff - 3.0, 1.0)

        sc = c.sum(axis=0)  # (2,) the response to a constant displacement

        def q(cj: int, rj: int) -> float:
            # sum_|k|<m gamma_r(k) R_c(k) (m the residual's first zero), plus the start: P_b0 is the displacement
            # from where the sway had the vehicle at the first epoch, a constant offset of the sway's variance
            m = lags[rj]
            return max(float(ac[0, rj] * (Rc[0, cj] + sc[cj] ** 2) + 2.0 * np.dot(ac[1:m, rj], Rc[1:m, cj])), 0.0)

        k = RESIDUAL_FACTOR * math.sqrt(dof)
        aW, aU = float(np.linalg.norm(self._theta[1])), float(np.linalg.norm(self._theta[2]))
        h2 = (k * k) * q(0, 0) / aW**2
        t2 = (k * k) * max(q(1, 0), q(1, 1)) / aU**2
        # the gyros' scale factor and misalignment under the rotation: C_b0b is off by about s A after a rotation
        # of angle A (s = hypot(scale factor, misalignment), one axis), which tilts the gravity the fit sees by
        # g s A from then on, a displacement x = g s int int A; its effect through the fit (c^T x, deterministic
        # in shape) and the end attitude's own error s A(T) (population seed 1 member 1422: a quadrotor turned by
        # 180 deg at 80N, tactical IMU, 171 deg off at a 23 deg sigma without it)
        e = self.ctx.imu_errors
        sg = math.hypot(e.gyro_scale_factor, e.gyro_misalignment_rad)
        if sg > 0:
            dt_k = self._stride / self.ctx.imu_rate_hz
            eps = sg * self._kept_ang[:n]
            x = self._g * np.cumsum(np.cumsum(eps) * dt_k) * dt_k
            out["rotation_rad"] = float(eps[-1])
            h2 += (float(c[:, 0] @ x) / aW) ** 2 + float(eps[-1]) ** 2
            t2 += (float(c[:, 1] @ x) / aU) ** 2 + float(eps[-1]) ** 2
        out["heading_rad"] = math.sqrt(h2)
        out["tilt_rad"] = math.sqrt(t2)
        return out

    def estimate(self) -> Estimate:
        T = self._t - self._t0 if math.isfinite(self._t0) else 0.0
        if T <= 0:
            return Estimate(self._t, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN)
        s_tilt = _tilt_sigma(self.ctx, T, self._g)
        if T < self._min_T:
            f_b = self._C.T @ self._V / T
            roll, pitch = level_from_f(f_b)
            return Estimate(self._t, roll, pitch, _NAN, s_tilt, s_tilt, _NAN)
        C_n0b0 = self._solve()
        C_nn0 = rotvec_to_dcm(-self._w_n * T)
        C = C_nn0 @ C_n0b0 @ self._C
        roll, pitch, heading = (float(x) for x in dcm_to_euler(C))
        e = self.ctx.imu_errors
        wh = OMEGA_IE * math.cos(self.ctx.lat_rad)
        terms = _gyro_heading_terms(self.ctx, T, self._g, K_ARW)
        terms.append(K_VRW * max(e.accel_vrw_mpsps, VRW_FLOOR_MPSPS) / (wh * self._g * T**1.5))
        terms.append(e.accel_bias_instability_mps2 / T / (wh * self._g))
        mo = self._motion.motion()
        judge_static(self, mo, self._g, uses_rotation=False)  # rotations are compensated, sway averaged
        # a vehicle that turns or rocks beyond the allowance, or whose fit shows a velocity: the rotations are
        # compensated by the gyros, what is left uncompensated is the motion the fit does not explain, its
        # effect propagated from its residual (:meth:`fit_residual`).  The window of a still vehicle keeps its
        # still-case sigma: the accelerations a parked car's occupants make are averaged by the fit
        # (tests/envs/test_replay.py on the laser-gyro recording).  (Counting the whole rotation instead, 33 deg
        # of a hull's yaw rocking over 600 s read as a rate, made boat-sea-state 'no usable heading'; with no
        # term, rotating and wandering population members were 14-28 sigma off, boats accelerating with no
        # rotation up to 10000 sigma: tests/estimator/test_honest_static.py)
        u = float(np.linalg.norm(self.fit_velocity_b0_mps))
        res = None
        if mo.rotated or u > FIT_SPEED_ALLOWED_MPS:
            res = self.fit_residual(C_n0b0)
            terms.append(res["heading_rad"])
            s_tilt = math.hypot(s_tilt, res["tilt_rad"])
            travel = res["slow_v_mps"] > RESIDUAL_SPEED_INVALID_MPS
            signal = OMEGA_IE * math.cos(self.ctx.lat_rad) * self._g * T**3 / 6.0
            hidden = res["rms_m"] > RESIDUAL_SIGNAL_MAX * signal
            self.warn("fit-residual", f"motion left in the inertial-frame fit: {res['rms_m']:.2g} m RMS horizontal "
                      f"residual, moving at {res['slow_v_mps']:.2g} m/s over {RESIDUAL_SLOW_S:g} s"
                      + (f" (beyond {RESIDUAL_SPEED_INVALID_MPS:g} m/s: the vehicle changed speed)" if travel else "")
                      + (f", {res['rms_m'] / signal:.2g} of the {signal:.2g} m the Earth rotation's heading shape moves "
                         f"over the window (beyond {RESIDUAL_SIGNAL_MAX:g}: the motion the fit absorbs unseen can "
                         f"be as large as that signal)" if hidden else "")
                      + f"; heading term {math.degrees(res['heading_rad']):.2g} deg and level term "
                      f"{math.degrees(res['tilt_rad']):.2g} deg in the sigmas", invalid=travel or hidden)
        else:
            # a window that neither rotated nor moved keeps its still-case sigma, but not a motion the fit absorbed
            # unseen: a hover whose tilts stay within the allowance (tests/estimator/test_inertial_frame_displacement.py)
            still = self.fit_residual(C_n0b0)
            if self.ctx.floating:
                # a floating hull is never still: what the fit leaves is its wave motion (heave, sway), not an
                # occupant's step the fit averages, and its level term stays in the tilt sigma (population seed 31
                # member 134, an ideal IMU on a boat in sea state 1: roll 9.7e-5 deg off at a 5e-6 deg sigma, the
                # VRW floor's, 19 sigma; the term is 2.0e-4 deg)
                s_tilt = math.hypot(s_tilt, still["tilt_rad"])
            signal = OMEGA_IE * math.cos(self.ctx.lat_rad) * self._g * T**3 / 6.0
            if still["rms_m"] > RESIDUAL_SIGNAL_MAX * signal:
                self.warn("fit-residual", f"motion left in the inertial-frame fit: {still['rms_m']:.2g} m RMS "
                          f"horizontal residual, {still['rms_m'] / signal:.2g} of the {signal:.2g} m the Earth "
                          f"rotation's heading shape moves over the window (beyond {RESIDUAL_SIGNAL_MAX:g}: the motion "
                          f"the fit absorbs unseen can be as large as that signal)", invalid=True)
            else:
                self.clear_warning("fit-residual")
        terms = judge_heading(self, mo, terms, 0.0, uses_rotation=False)
        if u > FIT_SPEED_ALLOWED_MPS:
            v_north = float((C_n0b0 @ self.fit_velocity_b0_mps)[0])
            tr = transport_heading_rad(self.ctx, v_north)
            terms.append(tr)
            self.warn("fit-speed", f"vehicle moved: {u:.2g} m/s mean velocity in the inertial-frame fit "
                      f"({v_north:+.2g} m/s North: Eq. 21 heading term {math.degrees(tr):.2g} deg in the sigma)",
                      invalid=u > FIT_SPEED_INVALID_MPS)
        else:
            self.clear_warning("fit-speed")
        sh = math.sqrt(sum(x * x for x in terms))
        extra: dict[str, Any] = {"C_n0b0": C_n0b0}
        if res is not None:
            extra["fit_residual"] = res
        return Estimate(self._t, roll, pitch, heading, s_tilt, s_tilt, sh, C_nb=C, extra=extra)
