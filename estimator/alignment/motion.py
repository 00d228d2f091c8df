"""Motion in a static window: what a static strategy measures of its own assumption.

A static method (levelling, gyrocompassing, a magnetometer or dual-antenna heading with
levelled roll and pitch) needs a still vehicle.  :class:`MotionMonitor` watches the window
it averages and measures what contradicts that, on the data alone:

* **rotation**: the attitude change integrated from the gyros, ``max_k |sum_{j<=k} omega_j dt_j|``
  over the window, beyond what the Earth rate and the gyro errors explain,
  ``(Omega + 3 b_g) t + 5 ARW sqrt(t)`` plus :data:`ROTATION_FLOOR_RAD` (sway);
* **specific-force scatter**: the RMS over the blocks (about 1 s) of the horizontal part of
  ``f_k - mean(f)`` less the tilts the gyros see (a rocking hull's level is the sway's, below), beyond what the accelerometer errors and a vehicle's vibration explain,
  ``3 VRW / sqrt(dt_k) + 3 b_ai`` plus :data:`ACCEL_FLOOR_MPS2`; its tilt effect is that RMS over g
  (Eq. 4: an acceleration read as a tilt);
* **speed**: the largest GNSS horizontal speed or odometer speed in the window, and a drift the
  scenario declares (``AlignmentContext.drift_velocity_nw_mps``: a floating vehicle moves with the
  current, invisible to the IMU); its gyrocompass effect is Eq. 18-21, the transport rate
  ``v_N / R`` read as an East gyro bias: heading error ``v_N / (R Omega cos L)``; without an aid, the
  speed the accelerometers integrate (a vehicle that drives off and stops again);
* **sway and vibration**: the level the gyros see move about its trend (a rocking hull), and what the
  rotation within each block does to the mean specific force (an engine's vibration locked to the blocks,
  sculling): a static method's mean level is not the level at the end of its window.

Thresholds (documented in the README): a rotation above :data:`ROTATION_INVALID_RAD`, a speed
measured above :data:`SPEED_INVALID_MPS` or a tilt effect above :data:`TILT_INVALID_RAD` make the
result invalid; smaller effects beyond the allowances inflate the sigmas, each with a warning.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from alignlab.estimator.alignment.strategies import AlignmentContext, Strategy
from alignlab.estimator.nav.strapdown import as_increments
from alignlab.models.earth import OMEGA_IE, radii

#: rad -- rotation the allowance always grants (a parked vehicle's sway, a moored boat's roll)
ROTATION_FLOOR_RAD = math.radians(0.5)
#: rad -- rotation beyond which a static average means nothing: invalid
ROTATION_INVALID_RAD = math.radians(5.0)
#: m/s^2 -- block-mean specific-force scatter a vehicle's vibration may leave after 1 s averaging
ACCEL_FLOOR_MPS2 = 0.01
#: rad -- tilt effect of the specific-force scatter beyond which the levelling is invalid
TILT_INVALID_RAD = math.radians(2.0)
#: m/s -- measured (GNSS, odometer) speed beyond which the vehicle is not static: invalid
SPEED_INVALID_MPS = 0.5
#: s -- the start and end of the window averaged for the level change (:attr:`Motion.tilt_change_rad`)
TILT_END_S = 10.0
#: m/s^2 -- block-to-block specific-force scatter below which the level never counts as moving (10 ug: a
#: level resolution of 0.0006 deg; an ideal IMU on a still vehicle has no noise to compare with)
LEVEL_FLOOR_MPS2 = 1e-4
#: rad -- a heading sigma beyond this is no heading: the static method cannot find North
HEADING_INVALID_RAD = math.radians(30.0)
#: the sway counts only when its variance exceeds this many times what the gyro noise alone leaves (so a still
#: window of a noisy IMU keeps its sigma; an ideal IMU has no noise and any measured sway counts)
SWAY_NOISE_FACTOR = 4.0
#: s -- the integrated horizontal specific force is smoothed over this before its largest value is taken (a hull's
#: orbital velocity in the waves is no speed; a car that drives off is)
INERTIAL_SPEED_SMOOTH_S = 10.0
#: blocks needed for a sway measure (a linear fit and a variance over them)
SWAY_MIN_BLOCKS = 8
#: rad -- the level resolution of a static method on simulated data (3e-5 deg): with an error-free IMU
#: (grade ``ideal``) the first-order turnings and what the 1 s blocks cannot resolve (a hovering quadrotor's
#: blade pass above the IMU's Nyquist rate) leave up to 2e-5 deg (population seed 1 members 786 and 862,
#: dual-antenna: 1.8e-5 deg at a sigma of 7e-7 deg); a strategic-grade IMU's level sigma is 20 times this
LEVEL_RESOLUTION_RAD = math.radians(3e-5)


@dataclass(frozen=True)
class Motion:
    """What :class:`MotionMonitor` measured over the window so far (SI).

    Attributes
    ----------
    duration_s : s -- the window
    rotation_rad, rotation_allowed_rad : rad -- the largest integrated attitude change, and its allowance
    accel_rms_mps2, accel_allowed_mps2 : m/s^2 -- horizontal block-mean specific-force scatter, and its allowance
    speed_mps : m/s -- largest measured speed (0 without a speed aid); speed_source: ``"GNSS"``, ``"odometer"`` or ""
    north_speed_mps : m/s -- the largest |North velocity| measured or declared (for Eq. 18-21)
    declared_speed_mps : m/s -- the declared drift speed (``drift_velocity_nw_mps``)
    tilt_change_rad, tilt_change_sigma_rad : rad -- the change of the level between the first and the last
        :data:`TILT_END_S` of the window seen by the accelerometers (horizontal part of the change of the mean
        specific force over g: a step tilt, which a gyrocompass reads as a mean rate), and the one-sigma noise of
        that difference from the block-to-block scatter of the specific force (robust: the median of the
        differences, which a step changes only once)
    level_moving : the block-to-block scatter exceeds 3 times what the accelerometer noise explains (the level
        moves: occupants, wind; a vehicle that is still, or shakes only at frequencies that 1 s blocks average
        out, does not)
    sway_rad : rad, (about body x, about body y) -- the RMS over the window of the attitude the gyros integrate,
        about its linear trend (the Earth rate and a steady drift), horizontal part, less what the gyro noise
        alone leaves (``ARW^2 T / 15``, the mean square of a random walk about its fitted line), 0 unless the
        variance exceeds :data:`SWAY_NOISE_FACTOR` times that.  A static method averages the level over the
        window while the truth is the level at its end: a rocking hull or a swaying car is off by the sway at
        that instant, whose one-sigma size is this RMS (population seed 1: members 396, 741 and 541, a drifting
        boat with a navigation-grade IMU, roll 0.03-0.09 deg off at a sigma of 0.004 deg; 1496 and 1515, an ideal
        IMU in a parked car, 0.002 deg off at 3e-6 deg)
    yaw_sway_rad : rad -- the same RMS about the vertical (a hull yawing in the waves), counted as the sway is
    end_phase_rad : rad, (roll, pitch) -- the level at the blocks' ends against their mean level, from the gyros:
        the mean over the blocks of the first part of :func:`_block_vibration` over g (lateral -> roll, forward ->
        pitch), 0 unless beyond 3 standard errors of its scatter over the blocks.  A vibration locked to the
        blocks (an engine idling at a whole number of Hz: every block ends at the same phase) leaves a steady
        offset between the mean level, which Eq. 2-4 give, and the level at the end, which the block-end
        :attr:`sway_rad` cannot see (population seed 1 member 1496, an ideal IMU in an idling parked car: a
        steady 0.00185 deg roll error at a sigma of 3e-6 deg); it holds the sculling too
    sculling_rad : rad, (roll, pitch) -- the correlation part (sculling: a body that rolls and sways in phase
        reads a steady horizontal specific force in its own axes that is no tilt), what is left for a levelling
        that turns its mean vertical to the end's attitude (:class:`~alignlab.estimator.alignment.heading._Levelling`;
        member 1010: 1.6e-5 deg)
    inertial_speed_mps, inertial_speed_allowed_mps : m/s -- the largest speed over the window that the
        accelerometers integrate (the horizontal specific force about its mean, less the share of the tilts the
        gyros see, ``-r x f``, and of a steady tilt rate, the change between the window's ends as a ramp,
        integrated and smoothed over :data:`INERTIAL_SPEED_SMOOTH_S`: a vehicle that drives off and stops again,
        which no aid may report), and what the accelerometer noise and bias drift allow,
        ``3 VRW sqrt(T) + 1.5 b_instability T``.  A constant drift (a current) is invisible to it
    sway_cov_rad2 : rad^2, (3, 3) body axes -- the covariance of the integrated attitude about its linear trend
        (horizontal part) less the gyro noise's share (``ARW^2 T / 15`` on the diagonal), from which
        :attr:`sway_rad` is taken; an analytic gyrocompass projects it on its East axis: the sway's change
        between the window's start and end, ``sqrt(2)`` times its RMS, is a mean rate ``/ T`` read as Earth rate
    """

    duration_s: float
    rotation_rad: float
    rotation_allowed_rad: float
    accel_rms_mps2: float
    accel_allowed_mps2: float
    speed_mps: float
    speed_source: str
    north_speed_mps: float
    declared_speed_mps: float
    tilt_change_rad: float = 0.0
    tilt_change_sigma_rad: float = 0.0
    level_moving: bool = False
    sway_rad: tuple[float, float] = (0.0, 0.0)
    sway_cov_rad2: np.ndarray | None = None
    yaw_sway_rad: float = 0.0
    end_phase_rad: tuple[float, float] = (0.0, 0.0)
    sculling_rad: tuple[float, float] = (0.0, 0.0)
    inertial_speed_mps: float = 0.0
    inertial_speed_allowed_mps: float = math.inf

    @property
    def sway_tilt_rad(self) -> float:
        """The sway and the end-phase vibration as one tilt (rad): the RMS of their two horizontal axes (an East
        tilt for Eq. 35)."""
        return math.sqrt(0.5 * sum(x * x for x in self.sway_rad + self.end_phase_rad))

    @property
    def rotated(self) -> bool:
        """The integrated rotation is beyond its allowance."""
        return self.rotation_rad > self.rotation_allowed_rad

    @property
    def accelerated(self) -> bool:
        """The specific-force scatter is beyond its allowance."""
        return self.accel_rms_mps2 > self.accel_allowed_mps2


class MotionMonitor:
    """Per-block means of the rate and specific force, and the aids' speeds, over a static window.

    Parameters
    ----------
    ctx : the strategy's context (IMU error model, rate, site, declared drift)
    """

    def __init__(self, ctx: AlignmentContext) -> None:
        self.ctx = ctx
        self._w: list[np.ndarray] = []
        self._f: list[np.ndarray] = []
        self._dt: list[float] = []
        self._scul: list[np.ndarray] = []  # per block: _block_vibration
        self._t = math.nan
        self._dt0 = 1.0 / ctx.imu_rate_hz
        self.speed_mps = 0.0
        self.speed_source = ""
        self.north_speed_mps = 0.0
        self._motion: Motion | None = None

    def add(self, imu: Any, aids: Mapping[str, Any]) -> None:
        """One block of IMU increments and the aids of the same window."""
        self._motion = None
        t, a, u = as_increments(imu.t_s, imu.dtheta_b, imu.dv_b)
        if len(t):
            t_prev = self._t if math.isfinite(self._t) else float(t[0]) - self._dt0
            dt = float(t[-1]) - t_prev
            if dt > 0:
                self._w.append(a.sum(axis=0) / dt)
                self._f.append(u.sum(axis=0) / dt)
                self._dt.append(dt)
                self._scul.append(_block_vibration(t - t_prev, a, u, dt))
            self._t = float(t[-1])
        g = aids.get("gnss")
        if g is not None and len(g.t_s) and getattr(g, "v_n", None) is not None:
            v = np.asarray(g.v_n, float)[np.asarray(g.valid, bool)]
            v = v[np.all(np.isfinite(v), axis=1)]
            if len(v):
                sp = float(np.max(np.hypot(v[:, 0], v[:, 1])))
                noise = 3.0 * float(getattr(g, "velocity_sigma_mps", 0.0) or 0.0)
                if sp - noise > self.speed_mps:
                    self.speed_mps, self.speed_source = sp - noise, "GNSS"
                self.north_speed_mps = max(self.north_speed_mps, float(np.max(np.abs(v[:, 0]))) - noise)
        o = aids.get("odometer")
        if o is not None and len(o.t_s):
            s = np.asarray(o.speed_mps, float)[np.asarray(o.valid, bool)]
            s = s[np.isfinite(s)]
            if len(s):
                sp = float(np.max(np.abs(s))) - 3.0 * float(getattr(o, "noise_mps", 0.0) or 0.0)
                if sp > self.speed_mps:
                    self.speed_mps, self.speed_source = sp, "odometer"

    def motion(self) -> Motion:
        """The motion measured so far (zeros before two blocks); kept until the next :meth:`add`
        (a fine strategy reads its pre-filter motion after every block)."""
        if self._motion is None:
            self._motion = self._measure()
        return self._motion

    def _measure(self) -> Motion:
        e = self.ctx.imu_errors
        drift = self.ctx.drift_velocity_nw_mps
        declared = math.hypot(*drift) if drift is not None else 0.0
        north = max(self.north_speed_mps, abs(drift[0]) if drift is not None else 0.0)
        dt = np.asarray(self._dt)
        T = float(dt.sum()) if len(dt) else 0.0
        if len(dt) < 2:
            return Motion(T, 0.0, math.inf, 0.0, math.inf, self.speed_mps, self.speed_source, north, declared)
        w, f = np.asarray(self._w), np.asarray(self._f)
        tk = np.cumsum(dt)
        cum = np.cumsum(w * dt[:, None], axis=0)
        allowed_k = (OMEGA_IE + 3.0 * e.gyro_bias_total_rps) * tk + 5.0 * e.gyro_arw_rpss * np.sqrt(tk)
        excess = np.linalg.norm(cum, axis=1) - allowed_k
        k = int(np.argmax(excess))
        rot = float(np.linalg.norm(cum[k]))
        rot_allowed = float(allowed_k[k]) + ROTATION_FLOOR_RAD
        fm = np.average(f, axis=0, weights=dt)
        up = fm / np.linalg.norm(fm)
        dev = f - fm
        dev_h = dev - np.outer(dev @ up, up)
        acc_h = _acceleration_h(dev_h, cum, tk, fm, up)
        a_rms = float(np.sqrt(np.average(np.sum(acc_h * acc_h, axis=1), weights=dt)))
        a_allowed = float(3.0 * e.accel_vrw_mpsps / math.sqrt(float(np.min(dt)))
                          + 3.0 * e.accel_bias_instability_mps2 + ACCEL_FLOOR_MPS2)
        tc, tc_sigma, moving = 0.0, 0.0, False
        n_end = int(np.searchsorted(tk, TILT_END_S))
        if len(dt) >= 4 * max(n_end, 1) and n_end >= 2:
            # the level at the end against the start; the noise of that difference from the block-to-block
            # differences (robust: a step tilt changes only one of them), both horizontal axes
            g = float(np.linalg.norm(fm))
            d = dev_h[-n_end:].mean(axis=0) - dev_h[:n_end].mean(axis=0)
            tc = float(np.linalg.norm(d)) / g
            step = np.diff(dev_h, axis=0)
            sig_blk = float(np.linalg.norm(np.median(np.abs(step), axis=0))) / (0.6745 * math.sqrt(2.0))
            tc_sigma = math.sqrt(2.0 / n_end) * sig_blk / g
            noise = math.sqrt(2.0) * e.accel_vrw_mpsps / math.sqrt(float(np.median(dt)))
            moving = sig_blk > 3.0 * noise + 3.0 * e.accel_bias_instability_mps2 + LEVEL_FLOOR_MPS2
        end_phase, sculling = self._vibration(up, float(np.linalg.norm(fm)), dt)
        v_in, v_allowed = self._inertial_speed(acc_h, tk, dt, up)
        return Motion(T, rot, rot_allowed, a_rms, a_allowed, self.speed_mps, self.speed_source, north, declared,
                      tc, tc_sigma, moving, *self._sway(cum, tk, dt, up, T), end_phase, sculling, v_in, v_allowed)

    def _vibration(self, up: np.ndarray, g: float, dt: np.ndarray) -> tuple[tuple[float, float], tuple[float, float]]:
        """:attr:`Motion.end_phase_rad` and :attr:`Motion.sculling_rad`: the mean over the blocks of each
        part of :func:`_block_vibration`, horizontal, over g (lateral -> roll, forward -> pitch), each axis 0
        unless the mean is beyond 3 standard errors of the blocks' scatter (the gyro and accelerometer noise
        alone averages out; a vibration locked to the blocks does not)."""
        B = np.asarray(self._scul)
        if len(B) < SWAY_MIN_BLOCKS:
            return (0.0, 0.0), (0.0, 0.0)
        out = []
        for part in (B[:, :3], B[:, 3:6]):
            h = part - np.outer(part @ up, up)
            mean = np.average(h, axis=0, weights=dt)
            se = np.sqrt(np.average((h - mean) ** 2, axis=0, weights=dt) / (len(h) - 1))
            out.append(tuple(float(abs(mean[i]) / g) if abs(mean[i]) > 3.0 * se[i] else 0.0 for i in (1, 0)))
        return out[0], out[1]

    def _inertial_speed(self, a: np.ndarray, tk: np.ndarray, dt: np.ndarray, up: np.ndarray) -> tuple[float, float]:
        """:attr:`Motion.inertial_speed_mps` and its allowance from the blocks' horizontal accelerations ``a``
        (:func:`_acceleration_h`)."""
        if len(dt) < SWAY_MIN_BLOCKS:
            return 0.0, math.inf
        # a steady tilt rate is in the gyros' trend with the Earth rate, so not in r: the change of the level
        # between the window's first and last TILT_END_S (a vehicle that drives off and stops has none) is
        # taken out as a ramp
        n_end = int(np.searchsorted(tk, TILT_END_S))
        if n_end >= 2 and len(dt) >= 4 * n_end:
            t_mid = tk - 0.5 * dt
            slope = (a[-n_end:].mean(axis=0) - a[:n_end].mean(axis=0)) / (t_mid[-n_end:].mean() - t_mid[:n_end].mean())
            a = a - np.outer(t_mid - np.average(t_mid, weights=dt), slope)
        V = np.cumsum(a * dt[:, None], axis=0)
        n = max(1, int(round(INERTIAL_SPEED_SMOOTH_S / float(np.median(dt)))))
        if len(V) > n:
            k = np.ones(n) / n
            V = np.stack([np.convolve(V[:, i], k, mode="valid") for i in range(3)], axis=1)
        T = float(dt.sum())
        e = self.ctx.imu_errors
        allowed = 3.0 * e.accel_vrw_mpsps * math.sqrt(T) + 1.5 * e.accel_bias_instability_mps2 * T
        return float(np.max(np.linalg.norm(V, axis=1))), allowed

    def _sway(self, cum: np.ndarray, tk: np.ndarray, dt: np.ndarray, up: np.ndarray,
              T: float) -> tuple[tuple[float, float], np.ndarray | None, float]:
        """:attr:`Motion.sway_rad`, :attr:`Motion.sway_cov_rad2` and :attr:`Motion.yaw_sway_rad` from the
        integrated rates at the block ends ``cum`` (rad, body axes)."""
        if len(dt) < SWAY_MIN_BLOCKS:
            return (0.0, 0.0), None, 0.0
        A = np.column_stack([np.ones_like(tk), tk])
        r = cum - A @ np.linalg.lstsq(A, cum, rcond=None)[0]
        noise = self.ctx.imu_errors.gyro_arw_rpss ** 2 * T / 15.0
        var_up = float(np.average((r @ up) ** 2, weights=dt))
        yaw = math.sqrt(var_up - noise) if var_up > SWAY_NOISE_FACTOR * noise else 0.0
        r = r - np.outer(r @ up, up)
        cov = (r * dt[:, None]).T @ r / float(dt.sum())
        var = np.diag(cov)[:2]
        s = np.where(var > SWAY_NOISE_FACTOR * noise, np.sqrt(np.maximum(var - noise, 0.0)), 0.0)
        return (float(s[0]), float(s[1])), cov - noise * np.eye(3), yaw


def transport_heading_rad(ctx: AlignmentContext, north_speed_mps: float) -> float:
    """Eq. 18-21: gyrocompass heading error of a North speed, ``v_N / (R Omega cos L)`` (rad)."""
    R_n, _ = radii(ctx.lat_rad)
    return abs(north_speed_mps) / ((float(R_n) + ctx.h_m) * OMEGA_IE * math.cos(ctx.lat_rad))


def judge_static(strategy: Strategy, m: Motion, g_mps2: float, uses_rotation: bool = True,
                 inertial_speed: bool = False) -> float:
    """Record the warnings of a static window's motion on ``strategy``; the tilt effect (rad, one sigma)
    to add in quadrature to roll and pitch (0 when the scatter is within its allowance).

    Parameters
    ----------
    strategy : the static strategy (its :meth:`~Strategy.warn` / :meth:`~Strategy.clear_warning`)
    m : the window's motion (:meth:`MotionMonitor.motion`)
    g_mps2 : m/s^2 -- gravity at the site
    uses_rotation : False for a method that compensates rotations with the gyros (``inertial-frame``)
    inertial_speed : without a speed aid, judge the speed the accelerometers integrate
        (:attr:`Motion.inertial_speed_mps`) as a measured one: a method whose answer the speed itself spoils
        (an analytic gyrocompass: the transport rate and the rotation of a vehicle driving, Eq. 18-21), not one
        that only needs no acceleration at the end (a level, a magnetometer heading)
    """
    if uses_rotation and m.rotated:
        strategy.warn("rotation", f"rotation in window: {math.degrees(m.rotation_rad):.3g} deg "
                      f"(allowed {math.degrees(m.rotation_allowed_rad):.2g} deg)",
                      invalid=m.rotation_rad > max(ROTATION_INVALID_RAD, m.rotation_allowed_rad))
    else:
        strategy.clear_warning("rotation")
    v_in = m.inertial_speed_mps - m.inertial_speed_allowed_mps
    if m.speed_mps > SPEED_INVALID_MPS:
        strategy.warn("speed", f"vehicle moved: {m.speed_mps:.2g} m/s {m.speed_source} speed", invalid=True)
    elif inertial_speed and v_in > SPEED_INVALID_MPS:
        strategy.warn("speed", f"vehicle moved: {m.inertial_speed_mps:.2g} m/s integrated from the accelerometers "
                      f"(allowed {m.inertial_speed_allowed_mps:.2g})", invalid=True)
    else:
        strategy.clear_warning("speed")
    tilt = 0.0
    if uses_rotation and m.accelerated:
        tilt = m.accel_rms_mps2 / g_mps2
        strategy.warn("acceleration", f"acceleration in window: {m.accel_rms_mps2:.2g} m/s^2 RMS specific-force "
                      f"scatter (allowed {m.accel_allowed_mps2:.2g}), tilt sigma +{math.degrees(tilt):.2g} deg",
                      invalid=tilt > TILT_INVALID_RAD)
    else:
        strategy.clear_warning("acceleration")
    return tilt


def sway_sigmas(strategy: Strategy, m: Motion, tilt_sigma_rad: float, end_turned: bool = False,
                sway: bool = True) -> tuple[float, float]:
    """Roll and pitch one-sigma (rad) of a static level: ``tilt_sigma_rad`` with the window's sway
    (:attr:`Motion.sway_rad`, about body x and y) and vibration (:attr:`Motion.end_phase_rad`, or
    :attr:`Motion.sculling_rad` when the method turns its mean vertical to the end's attitude, ``end_turned``)
    and the resolution :data:`LEVEL_RESOLUTION_RAD` in quadrature, and a ``sway`` / ``vibration`` warning when
    either is larger than the rest of the sigma (the level the method averages is not the level at the end)."""
    # a levelling that turns its mean vertical to the end's attitude with the gyros' chord rate is left with half
    # the sway's change between the start and the end (_Levelling.end_rotation): 1 / sqrt(2) of its RMS
    k = math.sqrt(0.5) if end_turned else 1.0
    sx, sy = (k * m.sway_rad[0], k * m.sway_rad[1]) if sway else (0.0, 0.0)
    rx, ry = m.sculling_rad if end_turned else m.end_phase_rad
    if max(sx, sy) > tilt_sigma_rad:
        strategy.warn("sway", f"level swaying: {math.degrees(sx):.2g} / {math.degrees(sy):.2g} deg RMS about "
                      f"the roll / pitch axes (gyros), in the roll / pitch sigma")
    else:
        strategy.clear_warning("sway")
    if max(rx, ry) > tilt_sigma_rad:
        strategy.warn("vibration", f"vibration: {math.degrees(rx):.2g} / {math.degrees(ry):.2g} deg of roll / pitch "
                      f"between the mean level and the level at the end (gyros x accelerometers), in the sigma")
    else:
        strategy.clear_warning("vibration")
    s2 = tilt_sigma_rad**2 + LEVEL_RESOLUTION_RAD**2
    return math.sqrt(s2 + sx * sx + rx * rx), math.sqrt(s2 + sy * sy + ry * ry)


def _acceleration_h(dev_h: np.ndarray, cum: np.ndarray, tk: np.ndarray, fm: np.ndarray, up: np.ndarray) -> np.ndarray:
    """The blocks' horizontal specific force about its mean ``dev_h`` less the share of the tilts the gyros see
    (the attitude at each block's middle about the window's linear trend ``r``: ``-r x f``), horizontal: what
    is acceleration, not tilt.  ``dev_h`` itself below :data:`SWAY_MIN_BLOCKS` blocks."""
    if len(tk) < SWAY_MIN_BLOCKS:
        return dev_h
    A = np.column_stack([np.ones_like(tk), tk])
    coef = np.linalg.lstsq(A, cum, rcond=None)[0]
    r = cum - A @ coef
    mid = 0.5 * (np.vstack([-coef[0], r[:-1]]) + r)
    a = dev_h + np.cross(mid, fm)
    return a - np.outer(a @ up, up)


def _block_vibration(tau: np.ndarray, a: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """What the body's rotation within one block does to its mean specific force (m/s^2, body axes), shape (6,):
    ``sum_j theta_j x dv_j / dt`` (the specific force in the axes of the block's end less its mean in the moving
    axes) and its correlation part ``sum_j (theta_j - mean theta) x (dv_j - mean dv) / dt`` (sculling: what
    remains once the mean attitude is turned to the end's).  ``theta_j``: the attitude at the middle of sample j
    integrated from the block's start, less the block's mean rate times the time (the Earth rate, a steady turn:
    zero at both ends of the block); ``tau``: the samples' end times from the block's start (s)."""
    th_end = a.sum(axis=0)
    mid = tau - 0.5 * np.diff(np.concatenate(([0.0], tau)))
    th = np.cumsum(a, axis=0) - 0.5 * a - np.outer(mid / dt, th_end)
    total = np.cross(th, u).sum(axis=0) / dt
    corr = np.cross(th - th.mean(axis=0), u - u.mean(axis=0)).sum(axis=0) / dt
    return np.concatenate([total, corr])


class LevelTurn:
    """The body's rotation from its mean attitude over a level stretch to the attitude at a given time,
    from the gyros (a rocking hull's level is the mean of its rocking; a filter that starts from it at one
    instant starts off by the sway at that instant).

    The stretch is a run of windows (``(t_start, t_end]``, in time order) whose samples are kept or not;
    :meth:`add_block` takes each block's angle increments (in the order the windows consume them),
    :meth:`take` one window.  With ``theta(t)`` the summed angle increments (small angles, body axes),
    ``theta_fit(t) = mean(theta) + beta (t - mean(t))`` its least-squares line over the kept samples (the
    Earth rate and the gyro bias, which must not read as a rotation; ``beta`` within ``beta_max`` of zero per
    axis, the largest trend the IMU's bias and the Earth rate can make, so that a short stretch's sway does not
    pass for one), the turn at ``t`` is ``theta(t) - theta_fit(t)`` (as the dual-antenna levelling's
    :meth:`~alignlab.estimator.alignment.heading._Levelling.end_rotation`, with a fitted line for its chord).
    """

    def __init__(self, beta_max_rps: float) -> None:
        self.beta_max = float(beta_max_rps)
        self.theta = np.zeros(3)          # rad: summed increments through the last block
        self.theta_before = np.zeros(3)   # rad: the same before the last block
        self._t_ref = math.nan
        self._bt = np.empty(0)            # samples not yet consumed by a window: times, theta
        self._bc = np.empty((0, 3))
        self.reset()

    def reset(self) -> None:
        """A new stretch."""
        self.n = 0
        self._s = np.zeros(3)     # sum theta
        self._st = 0.0            # sum tau
        self._stt = 0.0           # sum tau^2
        self._sth = np.zeros(3)   # sum tau theta
        self._sqq = np.zeros(3)   # sum theta^2

    def add_block(self, t: np.ndarray, dtheta: np.ndarray) -> None:
        if not len(t):
            return
        if not math.isfinite(self._t_ref):
            self._t_ref = float(t[0])
        cum = self.theta + np.cumsum(dtheta, axis=0)
        self.theta_before, self.theta = self.theta, cum[-1].copy()
        self._bt = np.concatenate([self._bt, np.asarray(t, float) - self._t_ref])
        self._bc = np.concatenate([self._bc, cum])

    def take(self, t_start_s: float, t_end_s: float, keep: bool) -> None:
        """Consume the samples of the window ``(t_start_s, t_end_s]``; into the stretch's sums if ``keep``."""
        j = int(np.searchsorted(self._bt, t_end_s - self._t_ref, side="right"))
        if keep:
            i = int(np.searchsorted(self._bt, t_start_s - self._t_ref, side="right"))
            tau, c = self._bt[i:j], self._bc[i:j]
            self.n += len(tau)
            self._s += c.sum(axis=0)
            self._st += float(tau.sum())
            self._stt += float(tau @ tau)
            self._sth += tau @ c
            self._sqq += np.einsum("ij,ij->j", c, c)
        self._bt, self._bc = self._bt[j:], self._bc[j:]

    def turn(self, theta_at: np.ndarray, t_s: float) -> tuple[np.ndarray, float]:
        """rad -- the rotation (3,) from the stretch's mean attitude to the attitude at ``t_s`` (``theta_at``
        its summed increments: :attr:`theta` at the last block's end, :attr:`theta_before` at its start), and
        the one-sigma (rad) of what it leaves: the slope's error over ``t_s - mean(t)`` (from the scatter
        about the line, capped at ``beta_max``) and the second-order part of the sway's mean, half its mean
        square.  Zero and 0 before two samples."""
        n = self.n
        if n < 2 or not math.isfinite(self._t_ref):
            return np.zeros(3), 0.0
        tm, qm = self._st / n, self._s / n
        stt = self._stt - n * tm * tm
        beta = (self._sth - n * tm * qm) / stt if stt > 0.0 else np.zeros(3)
        beta = np.clip(beta, -self.beta_max, self.beta_max)
        dt = t_s - self._t_ref - tm
        delta = np.asarray(theta_at, float) - qm - beta * dt
        # scatter about the line: sum (q - qm)^2 - beta^2 stt
        var = np.maximum(self._sqq / n - qm * qm - beta * beta * stt / n, 0.0)
        s_beta = np.minimum(np.sqrt(var / stt) if stt > 0.0 else np.full(3, self.beta_max), self.beta_max)
        horiz = float(np.sum(var))
        return delta, math.hypot(float(np.linalg.norm(s_beta)) * abs(dt), 0.5 * horiz)
