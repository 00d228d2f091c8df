"""Heading from an external sensor (paper section IV): the ``magnetometer`` and
``dual-antenna`` strategies.

Both are stationary alignments: roll and pitch come from levelling (the mean
specific force over the window, ``roll = atan2(f_y, f_z)``,
``pitch = atan2(f_x, hypot(f_y, f_z))``, one-sigma ``sqrt((b_a/g)^2 +
(VRW/(g sqrt T))^2)``), and the heading from the sensor averaged over the
window.  The aid blocks are duck-typed (this package does not import the
sensor models); the fields used are listed in each class.

``magnetometer`` (Eq. 41-42)
    The mean field ``m_b`` is levelled, ``u = C_lev m_b`` with
    ``C_lev = Ry(-pitch) Rx(roll)``; the magnetic heading is
    ``atan2(u_y, u_x)`` (NWU/FLU: clockwise from magnetic North) and the true
    heading adds the declination of the INS's magnetic model
    (``[strategy] declination_correction``, default true).  One-sigma::

        sigma^2 = (e^2 + n^2 / N) / H^2 + tan(I)^2 sigma_tilt^2 + sigma_D^2

    with ``e`` the residual field error the INS assumes (Eq. 41-42: bias or
    disturbance over the horizontal field ``H``), ``n`` the noise over ``N``
    samples, ``I`` the inclination (a tilt error about the horizontal field
    axis turns the levelled field by ``tan(I)`` times it) and ``sigma_D`` the
    model's declination uncertainty -- or the whole declination ``D`` when the
    correction is off (the estimate is then magnetic, not true, heading).

``dual-antenna`` (Eq. 43-44)
    Each baseline fix is carried to the end of the data by the full attitude
    integrated from the gyros in the inertial frame (a rolling, pitching,
    yawing hull needs no still period), and the heading is that of the
    attitude fitted to the carried fixes about the inertial-frame vertical.
    One-sigma ``sqrt(max(mean(sigma_44^2), spread^2) / N_eff + sigma_mounting^2
    + carry + level terms)``, with ``N_eff = N (1 - a) / (1 + a)``,
    ``a = exp(-period / tau)`` for time-correlated relative errors (``N`` when
    white); see :class:`DualAntennaHeading`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from alignlab.estimator.alignment.coarse import level_from_f
from alignlab.estimator.alignment.motion import TILT_INVALID_RAD, MotionMonitor, judge_static, sway_sigmas
from alignlab.estimator.alignment.strategies import AlignmentContext, Estimate, Strategy, StrategyOptions, register
from alignlab.estimator.nav.kernels import inertial_integrals_kernel
from alignlab.estimator.nav.strapdown import as_increments
from alignlab.models.earth import earth_rate_n, normal_gravity, transport_rate_n
from alignlab.models.rotations import dcm_to_euler, euler_to_dcm, rotvec_to_dcm

TWO_PI = 2.0 * math.pi


class _Levelling:
    """Roll and pitch from the mean specific force of a stationary IMU."""

    def __init__(self, ctx: AlignmentContext):
        self.ctx = ctx
        self.g = float(normal_gravity(ctx.lat_rad, ctx.h_m))
        self.sum_dv = np.zeros(3)
        self.n = 0
        self.t_s = math.nan
        self.theta = np.zeros(3)  # rad -- the summed angle increments so far (small-angle body rotation)
        self.sum_theta = np.zeros(3)  # rad -- the sum of ``theta`` after each sample
        self._V_ends: list[NDArray] = []  # (samples, summed dv_b) at each block's end: the velocity wander

    def add(self, imu: Any) -> None:
        dv = np.asarray(imu.dv_b, float)
        if len(dv):
            self.sum_dv += dv.sum(axis=0)
            cum = self.theta + np.cumsum(np.asarray(imu.dtheta_b, float), axis=0)
            self.sum_theta += cum.sum(axis=0)
            self.theta = cum[-1].copy()
            self.n += len(dv)
            self.t_s = float(imu.t_s[-1])
            self._V_ends.append(np.concatenate([[self.n], self.sum_dv]))

    def end_rotation(self) -> NDArray:
        """rad -- the body's rotation from its mean attitude over the window to the attitude at the end, from
        the gyros less their window-mean rate (the Earth rate and the bias, which would otherwise read as a
        rotation): ``delta = theta(T) t_mean / T - mean(theta)`` (small angles; a rotation beyond the static
        allowance is judged by the motion monitor).  The mean rate is the chord from the start to the end: of a
        sway that ends its window away from its mean, it takes half for a rate (a yaw of the waves: half the
        heading offset at the end is left, which the heading sigma counts, :attr:`Motion.yaw_sway_rad`)."""
        if self.n == 0:
            return np.zeros(3)
        return self.theta * (0.5 * (self.n + 1) / self.n) - self.sum_theta / self.n

    def angles(self) -> tuple[float, float, float]:
        """roll, pitch (rad) at the end of the window and their one-sigma (rad, per axis).

        The mean specific force gives the level of the mean attitude over the window; a hull that rolls
        with the waves (or a car that sways) ends the window at another attitude, which the gyros measure
        (:meth:`end_rotation`): the mean vertical is turned into the body axes at the end,
        ``u_T = u - delta x u``."""
        if self.n == 0:
            return math.nan, math.nan, math.inf
        T = self.n / self.ctx.imu_rate_hz
        f = self.sum_dv / T
        f = f - np.cross(self.end_rotation(), f)
        roll, pitch = level_from_f(f)
        e = self.ctx.imu_errors
        # the accelerometer triad's misalignment leaks g into the horizontal axes, M[i, z] g: a tilt of
        # M[i, z] rad, indistinguishable from a bias (as in the level strategy's tilt sigma, coarse.py)
        sigma = math.hypot(math.hypot(e.accel_bias_total_mps2, e.accel_vrw_mpsps / math.sqrt(T)) / self.g,
                           e.accel_misalignment_rad)
        return roll, pitch, math.hypot(sigma, self._wander_tilt(T, f))

    def _wander_tilt(self, T: float, f: NDArray) -> float:
        """rad -- the tilt that the velocity the vehicle gains or loses over the window leaves in the mean
        specific force (Eq. 4: an acceleration read as a tilt): the mean horizontal acceleration is
        ``(v(T) - v(0)) / T``, one-sigma ``sqrt(2) sigma_v / (g T)`` with ``sigma_v`` the RMS of the
        horizontal part of the integrated specific force about a quadratic in time (the waves' orbital
        velocity, a car's sway; as the dual-antenna carry's level term)."""
        V = np.asarray(self._V_ends)
        if len(V) < 5:
            return 0.0
        tau = V[:, 0] / V[-1, 0]
        A = np.column_stack([np.ones_like(tau), tau, tau * tau])
        r = V[:, 1:] - A @ np.linalg.lstsq(A, V[:, 1:], rcond=None)[0]
        up = f / np.linalg.norm(f)
        r = r - np.outer(r @ up, up)
        return math.sqrt(2.0 * float(np.mean(np.sum(r * r, axis=1)))) / (self.g * T)


class MagneticOptions(StrategyOptions):
    """The option of a strategy that takes a heading from the magnetometer (shared with ``auto``)."""

    declination_correction: bool = Field(True, description=(
        "add the magnetic model's declination to the magnetic heading (true heading); false: "
        "magnetic heading, the whole declination counted in the sigma"))


class _AidedStrategy(Strategy):
    uses_earth_rate = False

    #: the heading is an average of the sensor's heading in body axes: a rotation ruins it
    rotation_ruins_heading: ClassVar[bool] = True

    def __init__(self, ctx: AlignmentContext) -> None:
        super().__init__(ctx)
        self.level = _Levelling(ctx)
        self.motion = MotionMonitor(ctx)

    def _estimate(self, heading: float, heading_sigma: float, **extra) -> Estimate:
        roll, pitch, s = self.level.angles()
        mo = self.motion.motion()
        tilt = judge_static(self, mo, self.level.g, uses_rotation=self.rotation_ruins_heading)
        if not self.rotation_ruins_heading and mo.accelerated:
            tilt = mo.accel_rms_mps2 / self.level.g
            self.warn("acceleration", f"acceleration in window: {mo.accel_rms_mps2:.2g} m/s^2 RMS specific-force "
                      f"scatter, tilt sigma +{math.degrees(tilt):.2g} deg", invalid=tilt > TILT_INVALID_RAD)
        s = math.hypot(s, tilt)
        if mo.level_moving:
            # the level moves (block-to-block scatter beyond the noise: a rocking hull, occupants): the level at
            # the end is known to the scatter of a mean over the last TILT_END_S, not to the window's noise
            # (population seed 1 member 184, a drifting boat: roll 0.024 deg off at 0.004 deg, 5.9 sigma)
            s = math.hypot(s, mo.tilt_change_sigma_rad / math.sqrt(2.0))
        sr, sp = sway_sigmas(self, mo, s, end_turned=True)
        if math.isfinite(heading):
            heading = heading % TWO_PI
        return Estimate(self.level.t_s, roll, pitch, heading, sr, sp, heading_sigma, extra=extra)


@register
class MagnetometerHeading(_AidedStrategy):
    """``magnetometer``: levelled magnetometer heading with the model's declination.

    Uses ``aids["magnetometer"]`` fields: ``m_b_nt`` (m, 3), ``declination_rad``,
    ``declination_sigma_rad``, ``inclination_rad``, ``field_horizontal_nt``,
    ``error_sigma_nt``, ``noise_nt``.  Option: ``declination_correction`` (:class:`MagneticOptions`).
    """

    name = "magnetometer"
    requires = ("magnetometer",)
    Options = MagneticOptions

    def __init__(self, ctx: AlignmentContext) -> None:
        super().__init__(ctx)
        self.correct = self.options.declination_correction
        self.sum_m = np.zeros(3)
        self.n = 0
        self.block: Any = None

    def process(self, imu: Any, aids: Mapping[str, Any]) -> None:
        self.level.add(imu)
        self.motion.add(imu, aids)
        b = aids.get("magnetometer")
        if b is not None and len(b.t_s):
            m = np.asarray(b.m_b_nt, float)
            ok = np.all(np.isfinite(m), axis=1)
            self.sum_m += m[ok].sum(axis=0)
            self.n += int(ok.sum())
            self.block = b

    def estimate(self) -> Estimate:
        roll, pitch, s_tilt = self.level.angles()
        b = self.block
        if self.n == 0 or not math.isfinite(roll):
            return self._estimate(math.nan, math.inf)
        m = self.sum_m / self.n
        # the mean field is that of the mean attitude over the window: turned to the attitude at the end by the
        # gyros, as the mean vertical is (population seed 1 member 1788, a drifting boat yawing 4 deg in its
        # window: heading 6 deg off at a sigma of 0.9 deg, now 0.63 deg)
        m = m - np.cross(self.level.end_rotation(), m)
        u = euler_to_dcm(roll, pitch, 0.0) @ m
        psi_m = math.atan2(u[1], u[0])
        D = float(b.declination_rad)
        H = float(b.field_horizontal_nt)
        var = (b.error_sigma_nt**2 + b.noise_nt**2 / self.n) / H**2
        var += (math.tan(b.inclination_rad) * s_tilt) ** 2
        var += float(b.declination_sigma_rad) ** 2 if self.correct else D**2
        # the turn to the end leaves half the yaw's change over the window (_Levelling.end_rotation)
        var += 0.5 * self.motion.motion().yaw_sway_rad ** 2
        heading = psi_m + D if self.correct else psi_m
        return self._estimate(
            heading, math.sqrt(var), magnetic_heading_rad=psi_m % TWO_PI, declination_rad=D, samples=self.n
        )


@register
class DualAntennaHeading(_AidedStrategy):
    """``dual-antenna``: dual-antenna GNSS heading carried by the gyros, roll and pitch from levelling.

    Every fix is carried to the end of the data through the full attitude integrated from the gyros in the
    inertial frame [b0] (the body at the start, fixed in inertial space; the increments with coning, as
    ``inertial-frame``): the baseline of fix ``k`` is ``b_b0k = C_b0b(t_k) b_b`` in [b0], its measured direction
    ``d_n(t_k)`` (heading and elevation) is turned into the inertial navigation frame [n0] by the Earth rate
    (and the transport rate of a declared drift), ``d_n0k = Exp([omega_in_n x] t_k) d_n(t_k)``, so that a
    rolling, pitching and yawing hull needs no still period and no heading for the Earth-rate removal.
    ``C_n0b0`` is the rotation that takes the mean specific force in [b0] to the mean vertical of [n0]
    (levelling in the inertial frame), turned about that vertical by the circular mean of the fixes' angles
    ``phi_k`` between ``C_0 b_b0k`` and ``d_n0k``; the heading is that of
    ``C_nb(T) = Exp(-[omega_in_n x] T) C_n0b0 C_b0b(T)``.

    Heading one-sigma (quadrature): the baseline noise ``max(mean(sigma_44^2), spread^2) / N_eff`` (the
    fixes' Eq. 44 sigma, or the carried fixes' own fix-to-fix spread ``spread`` when larger: what the carry
    or the baseline left), ``N_eff = N (1 - a) / (1 + a)``, ``a = exp(-period / tau)`` for time-correlated
    relative errors (``N`` when white); the mounting sigma; the gyro bias and ARW over the mean age of the
    fixes; the level error of the inertial-frame vertical (accelerometer bias and noise, the wave velocity
    left in the mean specific force) times the tangent of the baseline elevation.

    Uses ``aids["dual_antenna"]`` fields: ``t_s``, ``heading_rad``, ``pitch_rad``, ``sigma_rad``, ``valid``,
    ``baseline_b`` (3,), ``mounting_sigma_rad``, ``correlation_time_s``.
    """

    name = "dual-antenna"
    requires = ("dual_antenna",)
    rotation_ruins_heading = False  # the fixes are carried by the gyros (the rotation is measured)

    def __init__(self, ctx: AlignmentContext) -> None:
        super().__init__(ctx)
        self.block: Any = None
        drift = ctx.drift_velocity_nw_mps
        w_in = earth_rate_n(ctx.lat_rad)
        if drift is not None:
            w_in = w_in + transport_rate_n(ctx.lat_rad, ctx.h_m, np.array([drift[0], drift[1], 0.0]))
        #: rad/s -- the rotation of the navigation frame in inertial space (Earth rate + declared transport)
        self._w_in = np.asarray(w_in, float)
        self._dt0 = 1.0 / ctx.imu_rate_hz
        self._C = np.eye(3)  # C_b0b at the end of the data
        self._prev = np.zeros(6)
        self._V = np.zeros(3)  # int C_b0b f_b dt
        self._P = np.zeros(3)
        self._t0 = math.nan
        self._t = math.nan
        self._V_ends: list[np.ndarray] = []  # (tau, V) at each block's end: the velocity wander
        self._b_b0: list[NDArray] = []
        self._d_n0: list[NDArray] = []
        self._var: list[NDArray] = []
        self._tf: list[NDArray] = []

    def _carry(self, imu: Any) -> tuple[NDArray, NDArray, NDArray]:
        """Integrate the block; (times (m+1,), C_b0b (m+1, 3, 3) at them, increments (m, 3))."""
        t, a, u = as_increments(imu.t_s, imu.dtheta_b, imu.dv_b)
        if not math.isfinite(self._t0):
            self._t0 = self._t = float(t[0]) - self._dt0
        C_start = self._C.copy()
        tt = np.concatenate([[self._t], t])
        m = len(t)
        Cs, Vs, Ps = np.empty((m, 3, 3)), np.empty((m, 3)), np.empty((m, 3))
        inertial_integrals_kernel(a, u, np.diff(tt), self._C, self._prev, self._V, self._P, Cs, Vs, Ps)
        self._t = float(t[-1])
        self._V_ends.append(np.concatenate([[self._t - self._t0], self._V]))
        return tt, np.concatenate([C_start[None], Cs]), a

    def process(self, imu: Any, aids: Mapping[str, Any]) -> None:
        self.level.add(imu)
        self.motion.add(imu, aids)
        if len(imu.t_s):
            tt, Cs, a = self._carry(imu)
        else:
            tt, Cs, a = np.array([self._t]), self._C[None].copy(), np.zeros((0, 3))
        b = aids.get("dual_antenna")
        if b is None or not len(b.t_s):
            return
        ok = np.asarray(b.valid, bool) & np.isfinite(b.heading_rad) & np.isfinite(b.pitch_rad)
        if not ok.any():
            return
        t = np.asarray(b.t_s, float)[ok]
        # C_b0b at each fix: the attitude at the IMU sample before it, turned by its share of the next increment
        if len(a) and math.isfinite(tt[0]):
            j = np.clip(np.searchsorted(tt, t, side="right") - 1, 0, len(a) - 1)
            frac = np.clip((t - tt[j]) / (tt[j + 1] - tt[j]), 0.0, 1.0)
            C_f = Cs[j] @ rotvec_to_dcm(frac[:, None] * a[j])
        else:
            C_f = np.broadcast_to(Cs[-1], (len(t), 3, 3))
        self._b_b0.append(C_f @ np.asarray(b.baseline_b, float))
        h = np.asarray(b.heading_rad, float)[ok]
        p = np.asarray(b.pitch_rad, float)[ok]
        d_n = np.column_stack([np.cos(p) * np.cos(h), -np.cos(p) * np.sin(h), np.sin(p)])
        tau = t - (self._t0 if math.isfinite(self._t0) else t[0])
        self._d_n0.append(np.einsum("kij,kj->ki", rotvec_to_dcm(tau[:, None] * self._w_in), d_n))
        self._var.append(np.square(np.asarray(b.sigma_rad, float)[ok]))
        self._tf.append(t)
        self.block = b

    def _tilt_sigma(self, T: float, g: float) -> float:
        """rad -- one-sigma of the inertial-frame vertical: accelerometer bias and noise over the window, the triad's
        misalignment (as the level's, :func:`~alignlab.estimator.alignment.coarse._tilt_sigma`), and the
        velocity the waves (or sway) leave in the mean specific force, ``sqrt(2) sigma_v / (g T)`` with
        ``sigma_v`` the RMS of the integrated specific force about a quadratic in time (gravity turning with
        the Earth is quadratic)."""
        e = self.ctx.imu_errors
        # the triad's misalignment too: an off-diagonal element m reads m g of gravity on a horizontal axis
        s = math.hypot(math.hypot(e.accel_bias_total_mps2, e.accel_vrw_mpsps / math.sqrt(T)) / g,
                       e.accel_misalignment_rad)
        V = np.asarray(self._V_ends)
        if len(V) >= 5:
            tau = V[:, 0] / T
            A = np.column_stack([np.ones_like(tau), tau, tau * tau])
            r = V[:, 1:] - A @ np.linalg.lstsq(A, V[:, 1:], rcond=None)[0]
            s = math.hypot(s, math.sqrt(2.0 * float(np.mean(np.sum(r * r, axis=1)))) / (g * T))
        return s

    def estimate(self) -> Estimate:
        b = self.block
        T = self._t - self._t0 if math.isfinite(self._t0) else 0.0
        if b is None or not self._tf or T <= 0 or not self.level.n:
            return self._estimate(math.nan, math.inf)
        b_b0, d_n0 = np.concatenate(self._b_b0), np.concatenate(self._d_n0)
        var_k, t_f = np.concatenate(self._var), np.concatenate(self._tf)
        n = len(t_f)
        # levelling in the inertial frame: the mean specific force in [b0] is the mean vertical of [n0]
        # (the vertical turns about the Earth axis: its mean over the window is the one at T / 2)
        u_b0 = self._V / np.linalg.norm(self._V)
        u_n0 = rotvec_to_dcm(self._w_in * (0.5 * T)) @ np.array([0.0, 0.0, 1.0])
        ax = np.cross(u_b0, u_n0)
        s_ax = float(np.linalg.norm(ax))
        C_0 = rotvec_to_dcm(ax / s_ax * math.atan2(s_ax, float(u_b0 @ u_n0))) if s_ax > 1e-15 else np.eye(3)
        # each fix's angle about the vertical between the carried baseline and the measured one
        p = b_b0 @ C_0.T
        p = p - np.outer(p @ u_n0, u_n0)
        q = d_n0 - np.outer(d_n0 @ u_n0, u_n0)
        phi = np.arctan2(np.cross(p, q) @ u_n0, np.sum(p * q, axis=1))
        phi_mean = math.atan2(float(np.sin(phi).sum()), float(np.cos(phi).sum()))
        resid = (phi - phi_mean + math.pi) % TWO_PI - math.pi
        C_n0b0 = rotvec_to_dcm(u_n0 * phi_mean) @ C_0
        C_nb = rotvec_to_dcm(-self._w_in * T) @ C_n0b0 @ self._C
        heading = float(dcm_to_euler(C_nb)[2])
        d_T = C_nb @ np.asarray(b.baseline_b, float)
        psi_baseline = math.atan2(-d_T[1], d_T[0])
        n_eff = float(n)
        tau = float(getattr(b, "correlation_time_s", 0.0) or 0.0)
        if tau > 0 and n > 1:
            period = (float(t_f[-1]) - float(t_f[0])) / (n - 1)
            a = math.exp(-period / tau)
            n_eff = max(1.0, n * (1.0 - a) / (1.0 + a))
        var_fix = float(np.mean(var_k))
        spread2 = float(np.mean(resid * resid)) * n / (n - 1) if n > 1 else 0.0
        var = max(var_fix, spread2) / n_eff + float(b.mounting_sigma_rad) ** 2
        # the carry over the mean age of the fixes: gyro bias and ARW
        e = self.ctx.imu_errors
        age = max(0.0, self._t - float(t_f.mean()))
        var += (e.gyro_bias_total_rps * age) ** 2 + e.gyro_arw_rpss**2 * age
        # a level error turns an elevated baseline's azimuth by the tangent of its elevation
        elev = np.arcsin(np.clip(d_n0 @ u_n0, -1.0, 1.0))
        tan_rms = math.sqrt(float(np.mean(np.tan(elev) ** 2)))
        var += (self._tilt_sigma(T, self.level.g) * tan_rms) ** 2
        return self._estimate(heading, math.sqrt(var), baseline_heading_rad=psi_baseline % TWO_PI, samples=n,
                              fix_spread_rad=math.sqrt(spread2))
