"""Fine alignment strategies around :class:`~alignlab.estimator.nav.filter.InsFilter`:
``static-fine``, ``multi-position``, ``gnss-inmotion``, ``gnss-odometer`` and ``auto``.

Every strategy has two stages.  The coarse stage brings the attitude within
the filter's linear range; the fine stage is the error-state filter with the
aiding the strategy uses.

Large initial heading errors
----------------------------
The filter is linear in the attitude error, which the paper says needs the
heading within about 6 deg (0.1 rad).  We choose to *guarantee this in the
coarse stage*: the filter never starts before a heading source gives a
heading whose one-sigma is below :data:`MAX_START_HEADING_SIGMA_DEG` (2 deg,
so that 3 sigma stays within 6 deg).  Heading sources, tried in each
strategy's order:

* ``given``: ``[strategy] initial_heading_deg`` (one-sigma ``initial_heading_sigma_deg``, default 2);
* ``gyrocompass`` / ``inertial-frame`` (``[strategy] coarse``) over the first ``coarse_s``
  (default 30 s) of a static start, accepted if its sigma is below the limit
  (so a strategy using it needs a North-finding IMU: ``check`` refuses otherwise);
* ``dual_antenna``: the first valid baseline heading after levelling (Eq. 43-44);
* ``magnetometer``: the levelled magnetic heading plus the model declination (Eq. 41-42);
* ``track``: for a car, the GNSS course over ground once the speed exceeds
  ``track_speed_mps``, taken as the heading of the forward axis (no sideslip;
  ``track_heading_sigma_deg`` allows for sideslip and IMU mounting).  A drift over
  ground seen by the GNSS before the vehicle moves on its own (a steady velocity
  below ``track_speed_mps``: a boat carried by a current and the wind, which the
  IMU cannot see) is subtracted from the track first (the course through the
  water), and the drift's crab angle across the track stays in the heading sigma
  (the leeway under way differs from the leeway at rest).  A strapdown
  started from the last levelled attitude carries roll and pitch from the start
  of the motion; the heading is then rotated onto the track and the filter starts.

Roll and pitch come from the mean specific force over the latest static
stretch (Eq. 2-4).  The priors of the filter are inflated (x5) over the
coarse sigmas, because the coarse errors are fully correlated with bias
states the filter also carries (a level error *is* ``b_a / g``, Eq. 3; a
gyrocompass heading error *is* ``b_E / (Omega cos L)``, Eq. 13): without
inflation the filter would count the same information twice.

Static periods are detected from the IMU (windows of ``static_window_s``:
sub-window means of the specific force and angular rate steady to within a few
noise sigmas or a vibration floor, no change from the previous window), the
filter's speed, the odometer and the GNSS speed; in a static window the filter
applies a zero-velocity and a zero-angular-rate update.
"""

from __future__ import annotations

import importlib
import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, ClassVar, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from alignlab.estimator.alignment.coarse import Gyrocompass, InertialFrame, level_from_f
from alignlab.estimator.alignment.heading import MagneticOptions
from alignlab.estimator.alignment.motion import LevelTurn, MotionMonitor, judge_static, transport_heading_rad
from alignlab.estimator.alignment.strategies import AlignmentContext, Estimate, Strategy, register
from alignlab.estimator.nav.strapdown import NavState, Strapdown, as_increments
from alignlab.models.earth import OMEGA_IE, normal_gravity, radii
from alignlab.models.errors import ConfigError
from alignlab.models.rotations import dcm_to_euler, dcm_to_rotvec, euler_to_dcm
from alignlab.models.units import G0_MPS2

if TYPE_CHECKING:
    from alignlab.estimator.nav.filter import InsFilter


class _LazyModule:
    """A module imported on first use: the filter and its measurement models (and the filter library
    under them, ~3 s) load only when a fine strategy starts its filter, not when a scenario is
    validated or a coarse strategy runs."""

    def __init__(self, name: str) -> None:
        self._name = name

    def __getattr__(self, attr: str) -> Any:
        return getattr(importlib.import_module(self._name), attr)


meas = _LazyModule("alignlab.estimator.nav.measurements")
_flt = _LazyModule("alignlab.estimator.nav.filter")

_NAN = float("nan")
TWO_PI = 2.0 * math.pi
#: the filter starts only from a heading known to this one-sigma (3 sigma within the paper's 6 deg)
MAX_START_HEADING_SIGMA_DEG = 2.0
#: floor of the start heading's one-sigma (deg): a zero-noise IMU gyrocompasses to ~1e-6 deg, a prior
#: 1e-8 of the tilt's that the Euler-angle sigmas of the start lose to rounding (NaN); every real grade's
#: start sigma (x PRIOR_INFLATION) is far above it
MIN_START_SIGMA_DEG = 0.01
#: inflation of the coarse sigmas into the filter's priors (see the module docstring)
PRIOR_INFLATION = 5.0
#: GNSS position updates refused in a row that re-initialise the filter (5 s at 5 Hz): a filter whose
#: covariance no longer covers its error refuses every fix and never recovers (a lock-out); the same
#: count of DVL or odometer updates refused in a row re-initialises the velocity from that sensor
REINIT_REFUSALS = 25
#: the odometer's noise from its own innovations (covariance matching, Mehra, IEEE Trans. AC 15(2), 1970;
#: Mohamed & Schwarz, J. Geodesy 73, 1999): over the last ODOMETER_ADAPT_WINDOW updates the mean squared
#: innovation less the filter's mean ``H P H^T`` estimates the variance of what the odometer reads beyond the
#: car's forward speed at the site: the sensor noise declared, and the wheel's own motion relative to the body
#: (on a rough road the wheel spins over the profile's bumps and its loaded radius and slip follow the tyre's
#: load: on the simulated ISO 8608 class C road at 17 m/s the rear wheels' speed scatters by 0.05 m/s white
#: about the axle's, 0.10 m/s accelerating; class A 0.016 m/s; a flat road < 1 mm/s,
#: tests/estimator/test_vehicle_frame.py).  The filter uses that variance when it exceeds ODOMETER_ADAPT_RATIO
#: times the declared one (a 20-sample mean of a declared-noise chi-square scatters by sqrt(2 / 20) = 0.32;
#: a window of 50, the NIS monitor's, answered too late to the onset of an acceleration: population seed 1
#: members 1062, 1166, 1193 stayed flagged), never less than the sensor's own noise
ODOMETER_ADAPT_WINDOW = 20
ODOMETER_ADAPT_MIN = 10
ODOMETER_ADAPT_RATIO = 1.2
#: the magnetometer's azimuth bias (``mb``) through a turn (``auto``): a body-fixed field error (hard iron, the
#: residual per-axis error ``error_sigma_nt`` the INS assumes) of one-sigma ``s`` per horizontal axis reads as
#: an azimuth error ``s / H`` that turns with the body: after a heading change ``d`` its change ``(R(d) - I) b``
#: has a variance ``4 sin^2(d / 2) (s / H)^2`` per axis, which a random walk in the heading,
#: ``MAG_TURN_Q (s / H)^2 |d|``, covers for every ``d`` (the largest of ``4 sin^2(d / 2) / d`` is 1.449, at
#: d = 2.33 rad), applied in steps of MAG_TURN_STEP_DEG of net heading change (a yaw oscillation within the
#: step adds nothing).  Without it the ``mb`` learnt on one heading was carried as a constant into the next
#: (population seed 1 member 1309, navigation car with a dual antenna and a magnetometer of 200 nT hard iron,
#: rotated by 180 deg: heading 0.10 deg off at 0.008 deg, -12 sigma; 1161, industrial car turning 165 deg,
#: -5.6 sigma)
MAG_TURN_Q = 1.45
MAG_TURN_STEP_DEG = 5.0
#: s -- a run of refusals spanning this long re-initialises the filter whatever the sensor's rate, once it
#: counts at least :data:`REINIT_MIN_REFUSALS` (the 5 s that 25 fixes span at 5 Hz; at 1 Hz the 25 took
#: 25 s: a 40 s run of a boat that started from its track 10 deg off ended with 24 fixes refused in a row,
#: 10 deg and 0.86 m/s off at 0.9 deg and 0.09 m/s, valid: population seed 1 member 141)
REINIT_WINDOW_S = 5.0
REINIT_MIN_REFUSALS = 5
#: s -- a GNSS restart this soon after the previous one shows that the previous did not recover; the tilt
#: prior doubles at each such restart, up to REINIT_MAX_TILT_DEG.  A level taken inside an acceleration that
#: 1 Hz fixes cannot show (one fix per window) is off by a / g (population seed 1 member 82, a navigation car
#: ramping at 1.15 m/s^2 with 1 Hz RTK: pitch 6.7 deg off at the start, the 0.5 deg restart prior never
#: covered it, the filter restarted every 6 s for 180 s and refused 153 fixes of 183)
REINIT_STREAK_S = 15.0
REINIT_MAX_TILT_DEG = 10.0
#: one-sigma of the velocity (m/s) after a re-initialisation (GNSS track, DVL or odometer)
REINIT_VELOCITY_SIGMA_MPS = 0.5
#: refused updates of one aiding sensor (more than accepted) that make the result invalid
REFUSED_INVALID_MIN = 50
#: the filter's own constraints (not an aiding sensor): their refusals are the gate doing its job
CONSTRAINT_KINDS = ("zupt", "zaru", "nhc")
#: the static updates whose NIS warnings do not invalidate (see :meth:`_FineStrategy._consistency_verdict`)
STATIC_KINDS = ("zupt", "zaru", "still-vertical-rate")
#: the states a magnetometer azimuth update does not correct (it *considers* them, a Schmidt update): the
#: position and velocity, the accelerometer errors tied to the tilt, the gyro scale factor and misalignment,
#: and, of the attitude and the gyro bias, all but the heading and the bias along the vertical (whose
#: integral the heading is).  The azimuth sees the tilt through the field's vertical component (Eq. 41-42,
#: ``tan I``), but a vehicle whose heading comes from the magnetometer itself has no heading to tell the two
#: apart, and the vertical field's errors (hard and soft iron, anomalies) read as a tilt.  Taken as tilt
#: information, the magnetic updates of population seed 1 member 13 (a hovering quadrotor, consumer IMU,
#: magnetometer only) pulled the pitch 5 deg off at a 1.2 deg sigma over 60 s of hover (their innovations
#: zero-mean all along) and the forward accelerometer bias state to 4.6 times its grade; a gain left on the
#: velocity (which the tilt drives, and from which the zero-velocity updates read the tilt) left member
#: 176's roll 5.5 deg off at its 5.9 deg prior after 20 s of hover.  Considered, these states still enter
#: the innovation's covariance (its gate and the heading's gain know the tilt's uncertainty) and their
#: covariance stays true.
MAG_CONSIDER_BLOCKS = ("pos", "vel", "ba", "sa", "ma", "sg", "mg")
#: the states a dual-antenna heading update considers (as :data:`MAG_CONSIDER_BLOCKS`; its own mounting state
#: it corrects): the baseline's azimuth sees the tilt only through the baseline's elevation (``tan`` of it, the
#: slope's pitch for a fore-aft baseline), a tilt that a heading error of ``tan(elev)`` times it equals, and the
#: receiver's vertical relative error reads as a tilt.  Taken as tilt information, the dual-antenna updates of
#: population seed 1 member 380 (a consumer car on a 3.4 deg slope, 43 mg accelerometers, magnetometer and
#: dual antenna) took its roll sigma from 12 deg to 0.7 deg in 2 s of the first hold, linearised at a pitch
#: 3.7 deg off, and it ended 1.55 deg off at a 0.22 deg sigma (7 sigma)
DUAL_ANTENNA_CONSIDER_BLOCKS = MAG_CONSIDER_BLOCKS
#: the measurement kinds applied as Schmidt updates, whose NIS window only warns (:meth:`_FineStrategy._consistency_verdict`)
SCHMIDT_KINDS = ("magnetometer",)
#: correlation time of the in-run biases (s) when neither the options nor the IMU model give one
DEFAULT_BIAS_CORR_TIME_S = 1000.0
#: m/s -- the filter's own speed (relative to a declared drift) above which a static window gets no
#: zero-velocity update: the vehicle is under way, or the filter's velocity has diverged
ZUPT_SPEED_MPS = 0.5
#: m/s -- one-sigma per horizontal axis of a declared drift (``AlignmentContext.drift_velocity_nw_mps``) taken as
#: the velocity over ground of a floating vehicle (static-fine, multi-position): the current is declared, the
#: leeway is not (a small craft's leeway is a few percent of the wind speed, Allen & Plourde, "Review of leeway:
#: field experiments and implementation", US Coast Guard R&D Center report CG-D-08-99, 1999: 0.2 m/s at
#: 5-7 m/s of wind).  It enters the position sigma (times the time since the start) and, through Eq. 18-21,
#: the heading sigma
DRIFT_SIGMA_MPS = 0.2
#: static windows whose zero-velocity and zero-rate updates were refused in a row, at the end of a
#: static-fine or multi-position run, that make it invalid (5 s of 0.5 s windows): the filter and the
#: still-vehicle model disagree for good, its sigma is not its error's (population seed 1 member 996, a boat
#: in sea state 1, ideal IMU: every static window refused, heading 7.7 deg off at 0.059 deg, valid)
STATIC_LOCKOUT_WINDOWS = 10
#: s -- IMU-still windows in which the filter's speed exceeded :data:`ZUPT_SPEED_MPS` that make a static-fine or
#: multi-position result invalid: the vehicle travelled at a constant velocity, which the static test cannot see,
#: or the filter diverged and its zero-velocity updates stopped (population seed 1 members 1311 and 1822; for
#: multi-position only the windows after the settling time of a rotation whose zero-velocity update the gate
#: refused count: :meth:`MultiPosition._apply_zupt`).  A re-initialisation of the
#: velocity there (the vehicle is still by assumption) was tried: on consumer gyros whose bias state had taken
#: the rotation, the zero-rate update of the same window was refused again and the velocity diverged again
#: within a second (member 1875: 90 re-initialisations, pitch 52 sigma off)
STILL_FAST_S = 3.0
#: s -- IMU-still windows in a row with the filter's speed over :data:`ZUPT_SPEED_MPS` (no still update taken)
#: after which a multi-position filter restarts (:attr:`StaticFine.restarts_still`) from the still vehicle
#: (:meth:`StaticFine._restart_still`): the velocity of the still (or drifting) vehicle, the position where it
#: was last still plus the drift since, the level of the window's specific force and the horizontal gyro bias
#: back to its prior.  The velocity alone (above) did not hold: the tilt and the bias that had diverged with it
#: drove it off again.  Population seed 1 member 1591 (a consumer boat drifting in sea state 1 through a
#: 180 deg multi-position rotation: its wave rotation refused the zero-rate updates and the velocity diverged)
#: ended 1354 m and 64 m/s off at sigmas of 120 m and 6 m/s, invalid and locked out.  The result stays invalid
#: (:data:`STILL_FAST_S`): the restart recovers the navigation, not the alignment's assumption
#: windows (of ``static_window_s``) an IMU-quiet stretch needs before its mean gyro rate counts as a bias
#: (:meth:`_FineStrategy._still_gyro_bias`): the scatter of fewer means cannot show a slow rotation (a hull
#: rolling in waves, 2 windows: its x gyro's mean 23 sigma off the bias)
QUIET_MIN_WINDOWS = 4
STILL_RESTART_S = 3.0


# --------------------------------------------------------------------------- static detection


@dataclass(frozen=True)
class Window:
    """One detection window: end time (s), static flag, mean raw gyro rate (3,) rad/s,
    mean specific force (3,) m/s^2, variance of the mean rate (3,) (rad/s)^2, duration (s)."""

    t_s: float
    t_start_s: float
    static: bool
    omega_b: NDArray
    f_b: NDArray
    omega_var: NDArray
    T: float


class StaticDetector:
    """IMU stationarity test on fixed windows (carried across blocks).

    A window is static when the means of its sub-windows (50 ms) stay within
    ``k`` noise sigmas (or a vibration floor: 0.5 m/s^2, 0.02 rad/s) of the window
    mean, and the window mean has not changed from the previous window by more
    than ``k`` sigmas of a window mean (or a floor: 0.1 m/s^2, 0.02 rad/s).  The
    scatter floors admit a parked vehicle with its engine running: on the real
    lasergyro recording (engine idling) the 50 ms means scatter by 0.10 m/s^2
    (median) to 0.14 m/s^2 (95th percentile) about the window mean, the
    simulated idling car by a few 0.1 m/s^2; vibration averages out of the
    window means, so the tighter change floors still see a vehicle start moving.
    """

    SUB_S = 0.05
    F_FLOOR = 0.5
    W_FLOOR = 0.02
    DF_FLOOR = 0.1
    DW_FLOOR = 0.02
    K = 6.0

    def __init__(self, imu_rate_hz: float, window_s: float, arw: float, vrw: float):
        self.n_sub = max(1, int(round(self.SUB_S * imu_rate_hz)))
        self.n_subs = max(2, int(round(window_s * imu_rate_hz / self.n_sub)))
        self.n_win = self.n_sub * self.n_subs
        T_sub = self.n_sub / imu_rate_hz
        self.thr_f = max(self.F_FLOOR, self.K * vrw / math.sqrt(T_sub))
        self.thr_w = max(self.W_FLOOR, self.K * arw / math.sqrt(T_sub))
        T_win = self.n_win / imu_rate_hz
        self.thr_df = max(self.DF_FLOOR, self.K * vrw * math.sqrt(2.0 / T_win))
        self.thr_dw = max(self.DW_FLOOR, self.K * arw * math.sqrt(2.0 / T_win))
        self.arw = arw
        self._buf: tuple[NDArray, NDArray, NDArray] | None = None
        self._prev: tuple[NDArray, NDArray] | None = None
        self._t_last = _NAN
        self._dt0 = 1.0 / imu_rate_hz

    def windows(self, t: NDArray, a: NDArray, u: NDArray) -> list[Window]:
        if self._buf is not None:
            t = np.concatenate([self._buf[0], t])
            a = np.concatenate([self._buf[1], a])
            u = np.concatenate([self._buf[2], u])
        nw = len(t) // self.n_win
        k = nw * self.n_win
        self._buf = (t[k:], a[k:], u[k:])
        if nw == 0:
            return []
        t0 = t[0] - self._dt0 if not math.isfinite(self._t_last) else self._t_last
        self._t_last = float(t[k - 1])
        tt = t[:k].reshape(nw, self.n_win)
        t_start = np.concatenate([[t0], tt[:-1, -1]])
        T = tt[:, -1] - t_start
        Ts = T / self.n_subs
        A = a[:k].reshape(nw, self.n_subs, self.n_sub, 3).sum(axis=2) / Ts[:, None, None]
        U = u[:k].reshape(nw, self.n_subs, self.n_sub, 3).sum(axis=2) / Ts[:, None, None]
        wm, fm = A.mean(axis=1), U.mean(axis=1)
        dev_w = np.linalg.norm(A - wm[:, None], axis=2).max(axis=1)
        dev_f = np.linalg.norm(U - fm[:, None], axis=2).max(axis=1)
        wvar = np.maximum(A.var(axis=1, ddof=1) / self.n_subs, (self.arw**2 / T)[:, None])
        ok = (dev_w < self.thr_w) & (dev_f < self.thr_f)
        pw = np.vstack([wm[:1] if self._prev is None else self._prev[0][None], wm[:-1]])
        pf = np.vstack([fm[:1] if self._prev is None else self._prev[1][None], fm[:-1]])
        ok &= (np.linalg.norm(wm - pw, axis=1) < self.thr_dw) & (np.linalg.norm(fm - pf, axis=1) < self.thr_df)
        self._prev = (wm[-1], fm[-1])
        te, ts = tt[:, -1].tolist(), t_start.tolist()
        return [Window(te[i], ts[i], bool(ok[i]), wm[i], fm[i], wvar[i], float(T[i])) for i in range(nw)]


#: m/s -- an odometer's mean speed over a window beyond this (and ODOMETER_MOVING_SIGMAS sigmas of that mean)
#: shows motion
ODOMETER_MOVING_MPS = 0.05
ODOMETER_MOVING_SIGMAS = 4.0


def _aids_say_moving(w: Window, aids: Mapping[str, Any]) -> bool:
    """An odometer or GNSS speed in the window shows motion that the IMU alone may miss
    (a smooth constant acceleration looks like a tilt to a stationarity test).

    The odometer's mean speed over the window against :data:`ODOMETER_MOVING_MPS` plus
    :data:`ODOMETER_MOVING_SIGMAS` sigmas of that mean: a still car's wheel-speed signal carries its
    white noise (population seed 1 members 167, 243 and 296, at 0.025-0.04 m/s: one sample of the ten or
    twenty in a window beyond 0.05 m/s read as motion, the filter never started on a parked car and its
    result was called invalid, 'the vehicle moved')."""
    o = aids.get("odometer")
    if o is not None and len(o.t_s):
        sel = (o.t_s > w.t_start_s) & (o.t_s <= w.t_s) & o.valid
        sp = np.asarray(o.speed_mps, float)[sel]
        sp = sp[np.isfinite(sp)]
        if len(sp) and abs(float(sp.mean())) > ODOMETER_MOVING_MPS + ODOMETER_MOVING_SIGMAS * float(
                o.noise_mps) / math.sqrt(len(sp)):
            return True
    g = aids.get("gnss")
    if g is not None and len(g.t_s):
        sel = (g.t_s > w.t_start_s) & (g.t_s <= w.t_s) & g.valid
        if np.any(np.hypot(g.v_n[sel, 0], g.v_n[sel, 1]) > 0.2 + 3 * g.velocity_sigma_mps):
            return True
    return False


def _level_sigma(e, T: float, g: float) -> float:
    """rad -- one-sigma of a level from ``T`` s of still specific force (Eq. 2-4): the accelerometer bias, its
    white noise averaged over the stretch, and the triad's misalignment, whose off-diagonal element ``m`` reads
    ``m g`` of gravity on a horizontal axis, a tilt of ``m`` rad (as the coarse level's sigma,
    :func:`~alignlab.estimator.alignment.coarse._tilt_sigma`).  Left out, a consumer IMU's 10 mrad (0.57 deg) was
    missing: a consumer car with a 0.5 mg accelerometer waiting for motion reported its level at 0.03 deg, valid,
    0.6 deg off (roll NRMS 17 over 24 draws; tests/estimator/test_level_misalignment.py)."""
    return math.sqrt((e.accel_bias_total_mps2**2 + e.accel_vrw_mpsps**2 / T) / g**2 + e.accel_misalignment_rad**2)


def _dvl_says_moving(w: Window, aids: Mapping[str, Any]) -> bool:
    """A DVL velocity over ground in the window beyond 0.05 m/s and three times its noise: a boat
    carried by a current (or drifting) looks still to the IMU, a zero-velocity update there would
    contradict the DVL and the gate would then refuse every DVL update (a lock-out)."""
    d = aids.get("dvl")
    if d is None or not len(d.t_s):
        return False
    sel = (d.t_s > w.t_start_s) & (d.t_s <= w.t_s) & d.valid
    v = np.asarray(d.v_b, float)[sel]
    return bool(len(v)) and bool(np.any(np.linalg.norm(v, axis=1) > 0.05 + 3.0 * float(d.noise_mps)))


def _speed_change_rate(tt: NDArray, speed: NDArray, sigma: float) -> tuple[float, float]:
    """(|speed change| / time, its 3-sigma noise) over the samples of one window; (0, inf) if < 2."""
    if len(tt) < 2 or tt[-1] <= tt[0]:
        return 0.0, math.inf
    dt = float(tt[-1] - tt[0])
    return abs(float(speed[-1] - speed[0])) / dt, 3.0 * math.sqrt(2.0) * sigma / dt


#: s -- the longest span between the two GNSS fixes that bracket a detection window for their velocity change
#: to tell whether the window was accelerated (:func:`_aids_say_accelerating`)
ACCEL_BRACKET_S = 2.5
#: m/s^2 -- the velocity change rate across bracketing fixes that marks a window accelerated (the within-window
#: test's 0.1).  It also stops some boats in sea state 4 and a hovering quadrotor under 1 Hz fixes from levelling
#: (population seed 1 members 718, 1221, 1264: invalid, "the filter never started", valid before at 2.0, 3.7 and
#: 0.05 sigma); at 0.25 member 1264 levelled from the windows left between its wave accelerations and ended
#: 10.6 sigma off in roll, valid: a level that may be wrong is not taken
ACCEL_BRACKET_MPS2 = 0.1


def _aids_say_accelerating(w: Window, aids: Mapping[str, Any],
                           gnss_before: tuple[float, NDArray] | None = None) -> bool:
    """The odometer or GNSS speed changes within the window by more than 0.1 m/s^2 (and its noise):
    levelling there would take the acceleration for a tilt (Eq. 4).  The GNSS velocity is compared across
    the two fixes that bracket the window (the last at or before its start, from ``gnss_before``, the
    ``(t_s, v_n)`` of the last valid fix before this block, when the block has none; the first at or after
    its end), at most :data:`ACCEL_BRACKET_S` apart: a 0.5 s window holds at most one fix of a 1 Hz receiver,
    and a boat that ramped its speed at 0.7 m/s^2 under 1 Hz RTK levelled 3.9 deg off in pitch and started
    its filter there at a 0.05 deg sigma (population seed 1, CI member 141)."""
    o = aids.get("odometer")
    if o is not None and len(o.t_s):
        sel = (o.t_s > w.t_start_s) & (o.t_s <= w.t_s) & o.valid
        rate, noise = _speed_change_rate(o.t_s[sel], o.speed_mps[sel], float(o.noise_mps))
        if rate > max(0.1, noise):
            return True
    g = aids.get("gnss")
    if g is not None and len(g.t_s):
        ok = np.asarray(g.valid, bool) & np.all(np.isfinite(np.asarray(g.v_n, float)[:, :2]), axis=1)
        tt = np.asarray(g.t_s, float)[ok]
        vv = np.asarray(g.v_n, float)[ok, :2]
        if gnss_before is not None and (not len(tt) or gnss_before[0] < tt[0]):
            tt = np.concatenate([[gnss_before[0]], tt])
            vv = np.vstack([np.asarray(gnss_before[1], float)[:2], vv])
        inside = (tt > w.t_start_s) & (tt <= w.t_s)
        if np.count_nonzero(inside) >= 2:  # the window's own fixes
            dt = float(tt[inside][-1] - tt[inside][0])
            d = vv[inside][-1] - vv[inside][0]
            if dt > 0.0 and float(np.hypot(*d)) / dt > max(0.1, 3.0 * math.sqrt(2.0) * float(g.velocity_sigma_mps) / dt):
                return True
            return False
        i0 = int(np.searchsorted(tt, w.t_start_s + 1e-9, side="right")) - 1  # last fix at or before the start
        i1 = int(np.searchsorted(tt, w.t_s - 1e-9, side="left"))  # first fix at or after the end
        if i0 < 0:
            i0 = int(np.searchsorted(tt, w.t_start_s, side="left"))
        i1 = min(i1, len(tt) - 1)
        if 0 <= i0 < i1:
            dt = float(tt[i1] - tt[i0])
            if 0.0 < dt <= ACCEL_BRACKET_S:
                rate = float(np.hypot(*(vv[i1] - vv[i0]))) / dt
                if rate > max(ACCEL_BRACKET_MPS2, 3.0 * math.sqrt(2.0) * float(g.velocity_sigma_mps) / dt):
                    return True
    return False


# --------------------------------------------------------------------------- helpers


def north_finding_sigma_rad(ctx: AlignmentContext) -> float:
    """Floor of a static gyrocompass heading (rad): gyro bias over the horizontal Earth rate (Eq. 13/16)."""
    return ctx.imu_errors.gyro_bias_total_rps / (OMEGA_IE * math.cos(ctx.lat_rad))


def _default(value: bool | None, strategy_default: bool) -> bool:
    """An option that is the strategy's default when None."""
    return strategy_default if value is None else bool(value)


def _wrap(a: float) -> float:
    return (a + math.pi) % TWO_PI - math.pi


def _azimuth(v: NDArray) -> float:
    return math.atan2(-v[1], v[0])


def _add_offset(lat: float, lon: float, h: float, d_n: NDArray) -> tuple[float, float, float]:
    R_N, R_E = (float(x) for x in radii(lat))
    return lat + d_n[0] / (R_N + h), lon - d_n[1] / ((R_E + h) * math.cos(lat)), h + d_n[2]


class FineOptions(MagneticOptions):
    """``[strategy]`` options of the fine strategies (they share one implementation, so one model;
    an option about an aid a strategy does not use has no effect there)."""

    # the start of the filter
    initial_heading_deg: float | None = Field(None, ge=-360.0, le=360.0, description=(
        "deg: an operator's heading to start the filter from (the 'given' heading source)"))
    initial_heading_sigma_deg: float = Field(MAX_START_HEADING_SIGMA_DEG, gt=0.0, le=180.0, description=(
        "deg: one-sigma of initial_heading_deg (at most 3 x 2 deg: the filter's linear range)"))
    coarse: Literal["gyrocompass", "inertial-frame"] = Field("inertial-frame", description=(
        "the coarse method of the 'gyrocompass' heading source"))
    coarse_s: float = Field(30.0, gt=0.0, description="s: the coarse stage of a static start")
    level_s: float = Field(5.0, gt=0.0, description="s: levelling before the filter starts from a heading source")
    track_speed_mps: float = Field(2.0, gt=0.0, description=(
        "m/s: the GNSS speed from which the course over ground gives the heading (the 'track' source)"))
    track_heading_sigma_deg: float = Field(1.0, gt=0.0, le=6.0, description=(
        "deg: one-sigma allowed for sideslip and mounting of the track heading"))
    # the filter
    covariance_rate_hz: float = Field(10.0, gt=0.0, le=1000.0, description="Hz: covariance propagation rate")
    gate_probability: float = Field(0.9999, gt=0.5, lt=1.0, description="chi-square gate probability")
    bias_corr_time_s: float | None = Field(None, gt=0.0, description=(
        f"s: correlation time of the in-run biases (default: the IMU's imu.gyro/accel.bias_corr_time_s, "
        f"else {DEFAULT_BIAS_CORR_TIME_S:g})"))
    estimate_scale_factors: bool = Field(False, description="carry gyro and accelerometer scale factor states")
    gyro_scale_factor_ppm: float | None = Field(None, ge=0.0, description=(
        "ppm: gyro scale factor and misalignment one-sigma (the sg prior, default 100; when given, "
        "multi-position adds their error after each rotation)"))
    accel_scale_factor_ppm: float = Field(100.0, ge=0.0, description="ppm: accelerometer scale factor one-sigma")
    estimate_accel_misalignment: bool = Field(True, description=(
        "carry the accelerometer misalignment as states (six, prior the IMU's imu.accel.misalignment_mrad) "
        "when the IMU has one: under acceleration it reads as a tilt"))
    estimate_gyro_misalignment: bool | None = Field(None, description=(
        "carry the gyro misalignment as states (six, prior the IMU's imu.gyro.misalignment_mrad) when the "
        "IMU has one: a turn of angle A about one axis tilts the other two by m A (default: the strategies "
        "that follow a moving vehicle, gnss-inmotion, gnss-odometer, auto, gnss-at-sea)"))
    # static windows
    zupt: bool | None = Field(None, description=(
        "zero-velocity and zero-rate updates in static windows (default: both, except for gnss-inmotion, "
        "gnss-odometer and auto on a floating vehicle that is not moored, the zero-rate update alone: a hull "
        "that holds is still through the water, carried by the current and moved by the waves, not over ground)"))
    zupt_sigma_mps: float = Field(0.01, gt=0.0, description="m/s: zero-velocity update one-sigma")
    static_window_s: float = Field(0.5, gt=0.0, le=10.0, description="s: static detection window")
    # aids
    use_gnss_velocity: bool = Field(True, description="GNSS velocity updates besides the position")
    estimate_lever_arm: bool = Field(False, description="carry the GNSS antenna lever arm as states")
    lever_arm_sigma_m: float = Field(0.05, gt=0.0, description="m: one-sigma of the lever arm states")
    estimate_gnss_error: bool = Field(True, description=(
        "carry the GNSS position error's declared Gauss-Markov part as states"))
    estimate_odometer_scale: bool = Field(True, description="carry the odometer scale factor state")
    odometer_lever_arm_m: tuple[float, float, float] | None = Field(None, description=(
        "m, body FLU: the odometer site when the sensor does not give it (default the IMU)"))
    nhc_sigma_mps: float = Field(0.05, gt=0.0, description="m/s: lateral non-holonomic constraint one-sigma")
    nhc_vertical_sigma_mps: float | None = Field(None, gt=0.0, description=(
        "m/s: vertical non-holonomic constraint one-sigma (default max(nhc_sigma_mps, 0.05))"))
    estimate_mounting: bool = Field(True, description="carry the dual-antenna mounting state")
    estimate_vehicle_pitch: bool | None = Field(None, description=(
        "carry the car body's pitch relative to the road as states (vp: an offset and a gradient per m/s^2 of "
        "forward specific force) in the vertical non-holonomic constraint (default: gnss-odometer)"))
    vehicle_pitch_sigma_deg: float = Field(0.5, gt=0.0, description=(
        "deg: one-sigma of the body-to-road pitch offset (IMU mounting, chassis rake)"))
    pitch_gradient_sigma_deg_per_g: float = Field(5.0, gt=0.0, description=(
        "deg per g: one-sigma of the suspension's pitch gradient under forward specific force"))
    estimate_wheel_slip: bool | None = Field(None, description=(
        "carry the driven wheels' longitudinal slip per m/s^2 of forward specific force as a state (ks) in "
        "the odometer speed (default: gnss-odometer)"))
    wheel_slip_sigma_pct_per_mps2: float = Field(1.0, gt=0.0, description=(
        "percent per m/s^2: one-sigma of the wheel slip state"))
    estimate_axle_slip: bool | None = Field(None, description=(
        "carry the odometer axle's slip angle per m/s^2 of lateral specific force as a state (vy) in the lateral "
        "non-holonomic constraint (default: gnss-odometer)"))
    axle_slip_sigma_deg_per_g: float = Field(3.0, gt=0.0, description=(
        "deg per g: one-sigma of the axle's cornering compliance (slip angle per lateral specific force)"))


class _FineStrategy(Strategy):
    """Coarse stage, then the filter.  Subclasses set :attr:`heading_sources` and :attr:`aids_used`."""

    heading_sources: ClassVar[tuple[str, ...]] = ()
    aids_used: ClassVar[tuple[str, ...]] = ()
    nonholonomic: ClassVar[bool] = False
    #: carry the gyro misalignment states by default (``estimate_gyro_misalignment``): the in-motion
    #: strategies, whose vehicle turns while the filter runs, and static-fine and multi-position (rotations)
    gyro_misalignment_states: ClassVar[bool] = False
    #: the GNSS velocity's lever-arm term from the body rate at the fix, not the last interval's mean
    #: (:func:`~alignlab.estimator.nav.measurements.gnss_velocity`; gnss-at-sea: the mast on a rolling hull)
    lever_rate_now: ClassVar[bool] = False
    #: carry the car's body-to-road pitch (``vp``) and wheel slip (``ks``) states with an odometer by default
    #: (``estimate_vehicle_pitch``, ``estimate_wheel_slip``)
    vehicle_frame_states: ClassVar[bool] = False
    #: the odometer's noise from its innovations when they show more than declared (:data:`ODOMETER_ADAPT_WINDOW`)
    adapt_odometer_noise: ClassVar[bool] = False
    #: carry the gyro scale factor states (``sg``) at the IMU's declared scale factor (with its asymmetry's
    #: half) when it has one and ``estimate_scale_factors`` / ``gyro_scale_factor_ppm`` are not given
    gyro_scale_factor_states: ClassVar[bool] = False
    #: zero-velocity updates (``zupt``) by default on a floating vehicle that is not moored
    #: (``AlignmentContext.floating``): only the strategies whose still model carries the drift (static-fine,
    #: multi-position: the declared current); the others keep the zero-rate update alone
    still_updates_afloat: ClassVar[bool] = False
    Options = FineOptions
    options: FineOptions

    # ------------------------------------------------------------------ checks
    @classmethod
    def still_updates(cls, zupt: bool | None, floating: bool) -> tuple[bool, bool]:
        """Whether the still windows get (zero-velocity, zero-rate) updates: both or neither as the ``zupt``
        option says when given; else both, but on a floating vehicle that is not moored (``floating``) the
        zero-rate update alone for the strategies whose still model does not carry its drift
        (:attr:`still_updates_afloat`): a hull that holds turns with the Earth, but the current carries it."""
        if zupt is not None:
            return bool(zupt), bool(zupt)
        return cls.still_updates_afloat or not floating, True

    @classmethod
    def possible_sources(cls, ctx: AlignmentContext) -> list[str]:
        out = []
        o = cls.options_of(ctx)
        for s in cls.heading_sources:
            if s == "given" and o.initial_heading_deg is not None:
                out.append(s)
            elif s == "gyrocompass" and math.degrees(north_finding_sigma_rad(ctx)) < MAX_START_HEADING_SIGMA_DEG:
                out.append(s)
            elif s == "dual_antenna" and "dual_antenna" in ctx.sensors:
                out.append(s)
            elif s == "magnetometer" and "magnetometer" in ctx.sensors:
                out.append(s)
            elif s == "track" and "gnss" in ctx.sensors:
                out.append(s)
        return out

    @classmethod
    def check(cls, ctx: AlignmentContext) -> None:
        super().check(ctx)
        o = cls.options_of(ctx)
        sig = o.initial_heading_sigma_deg
        if o.initial_heading_deg is not None and sig > MAX_START_HEADING_SIGMA_DEG * 3:
            raise ConfigError(f"strategy.initial_heading_sigma_deg = {sig:g}: the filter needs a start heading "
                              f"within 6 deg (0.1 rad); give a sigma <= {3 * MAX_START_HEADING_SIGMA_DEG:g} deg "
                              "or leave initial_heading_deg out", key="strategy.initial_heading_sigma_deg")
        if not cls.possible_sources(ctx):
            floor = math.degrees(north_finding_sigma_rad(ctx))
            raise ConfigError(
                f"strategy.method = '{cls.name}' has no heading source to start its filter: "
                f"{cls._source_hint()} (this IMU gyrocompasses to {floor:.3g} deg, the filter needs "
                f"<= {MAX_START_HEADING_SIGMA_DEG:g} deg; or give strategy.initial_heading_deg)",
                key="strategy.method")

    @classmethod
    def _source_hint(cls) -> str:
        names = {"given": "strategy.initial_heading_deg", "gyrocompass": "a North-finding IMU",
                 "dual_antenna": "[dual_antenna]", "magnetometer": "[magnetometer]", "track": "[gnss]"}
        return "needs " + " or ".join(names[s] for s in cls.heading_sources)

    # ------------------------------------------------------------------ set-up
    def __init__(self, ctx: AlignmentContext) -> None:
        super().__init__(ctx)
        e = ctx.imu_errors
        self.g = float(normal_gravity(ctx.lat_rad, ctx.h_m))
        self.sources = self.possible_sources(ctx)
        self._gnss_refused_t0 = math.inf  # s -- the first GNSS fix of the current run of refusals
        self._last_reinit_t = -math.inf  # s -- the last GNSS restart (REINIT_STREAK_S)
        self._reinit_streak = 0  # GNSS restarts in a row that did not hold
        o = self.options
        # a floating hull never stands still over ground (the current carries it, the waves move it): no zero-velocity
        # update unless the strategy models the drift itself (static-fine, multi-position) or it is asked for; the
        # zero-rate update stays (in calm water a holding hull turns with the Earth: the only gyro bias a MEMS IMU
        # gets before it moves).  Population seed 23 member 265, a boat under power stopping after a run in sea
        # state 1 with a 0.13 m/s current, auto on a navigation IMU: pitch 8.1 sigma off (0.042 deg at 0.005 deg)
        # and the velocity 13 sigma with the zero-velocity updates; member 226, a consumer IMU on a boat holding
        # 14 s in calm water, then a run and a turn with a DVL: 37.5 deg of heading off at 4.4 deg (-8.5 sigma)
        # without the zero-rate updates of the hold
        self.zero_velocity, zero_rate = self.still_updates(o.zupt, ctx.floating)
        self.zupt = self.zero_velocity or zero_rate
        self.detector = StaticDetector(ctx.imu_rate_hz, o.static_window_s, e.gyro_arw_rpss, e.accel_vrw_mpsps)
        # inertial-frame by default: it tolerates sway and vibration, and equals gyrocompassing when still
        self._coarse_cls = InertialFrame if o.coarse == "inertial-frame" else Gyrocompass
        # the coarse stage runs with its own defaults (the fine options do not set it)
        coarse_ctx = replace(ctx, options=self._coarse_cls.Options())
        self._coarse = self._coarse_cls(coarse_ctx) if "gyrocompass" in self.sources else None
        self._coarse_s = o.coarse_s
        self._level_s = o.level_s
        self._moved = False
        self._lev_f = np.zeros(3)
        self._lev_T = 0.0
        self._lev_last_f = None
        #: the gyros' rotation over the level stretch: the level at the filter's start instant, not the stretch's
        #: mean (:meth:`_level`)
        self._lev_turn = LevelTurn(3.0 * e.gyro_bias_total_rps + OMEGA_IE)
        self._t = _NAN
        self.filter: InsFilter | None = None
        self._phaseB: Strapdown | None = None
        self._phaseB_t0 = _NAN
        self._phaseB_level = None
        #: (bias (3,) rad/s, covariance (3, 3)) of the gyros from the still windows before the first motion, which
        #: the track start's strapdown removes (:meth:`_still_gyro_bias`); None when it would not help
        self._phaseB_bg: tuple[NDArray, NDArray] | None = None
        self._heading_source = None
        self._start_t = _NAN
        self._used_through_t = -math.inf  # s: the aid samples up to this time are in the filter's start
        self._last_gnss = None
        self._last_da_t = -math.inf
        # time of the last accepted update of a body-velocity sensor (``dvl``, ``odometer``)
        self._aid_ok_t: dict[str, float] = {}
        #: the odometer's last innovations: (z^2, H P H^T) of each update offered (ODOMETER_ADAPT_WINDOW)
        self._odo_innov: deque[tuple[float, float]] = deque(maxlen=ODOMETER_ADAPT_WINDOW)
        #: the largest odometer one-sigma used (m/s; the declared one unless its innovations showed more)
        self.odometer_sigma_used_mps = 0.0
        # mean gyro rate over the still stretch before the first motion (for a filter that starts moving)
        self._still_w = np.zeros(3)
        self._still_var = np.zeros(3)
        self._still_n = 0
        #: the IMU-quiet stretch going on and the last one that ended, whatever the aids say (a hovering
        #: multirotor drifts in its gusts but hardly turns: its gyros show their bias): (n, sum of the windows'
        #: mean rates, sum of their variances, sum of the squared mean rates, first and last window's mean
        #: specific force, duration s)
        self._quiet: list = [0, np.zeros(3), np.zeros(3), np.zeros(3), None, None, 0.0]
        self._quiet_last: list | None = None
        # GNSS horizontal velocity (N, W) summed over the IMU-quiet windows before the start: the drift
        # of a boat carried by a current (and the wind) that the IMU cannot see (for the track start)
        self._drift_sum = np.zeros(2)
        self._drift_n = 0
        self._drift_open = True
        self._mag_start: tuple[NDArray, float, float] | None = None
        #: (t_s, v_n) of the last valid GNSS fix of the blocks before this one (:func:`_aids_say_accelerating`)
        self._gnss_before: tuple[float, NDArray] | None = None

    # ------------------------------------------------------------------ levelling
    def _level(self, at: Literal["mean", "end", "block_start"] = "mean") -> tuple[float, float, float]:
        """Roll, pitch (rad) and their one-sigma from the latest static stretch (Eq. 2-4): of the stretch's mean
        attitude (``"mean"``), or turned by the gyros to the attitude at the end of the last block (``"end"``)
        or at its start (``"block_start"``) with what the turn leaves in the sigma (:class:`LevelTurn`: a
        rocking hull ends its stretch away from its mean level; population seed 1 member 141, a boat under
        power in sea state 1 with a strategic IMU, started its filter 0.46 deg off in roll at a 0.05 deg sigma
        and ended 8 sigma off)."""
        if self._lev_T <= 0:
            return _NAN, _NAN, _NAN
        f = self._lev_f / self._lev_T
        s = _level_sigma(self.ctx.imu_errors, self._lev_T, self.g)
        if at != "mean":
            lt = self._lev_turn
            t_at = self._t_block_end if at == "end" else self._t_block_start
            delta, s_turn = lt.turn(lt.theta if at == "end" else lt.theta_before, t_at)
            f = f - np.cross(delta, f)
            s = math.hypot(s, s_turn)
        roll, pitch = level_from_f(f)
        return roll, pitch, s

    def _add_windows(self, windows: list[Window], aids: Mapping[str, Any]) -> bool:
        """Levelling sums over the latest unaccelerated stretch (Eq. 2-4: a quiet IMU that the
        GNSS or odometer do not see accelerating); returns whether the vehicle moved in these windows."""
        moved = False
        for w in windows:
            moving = not w.static or _aids_say_moving(w, aids)
            if w.static and not moving and not self._moved and not moved:
                self._still_w += w.omega_b
                self._still_var += w.omega_var
                self._still_n += 1
            q = self._quiet
            if w.static:
                q[0] += 1
                q[1] = q[1] + w.omega_b
                q[2] = q[2] + w.omega_var
                q[3] = q[3] + w.omega_b**2
                q[4] = w.f_b if q[4] is None else q[4]
                q[5] = w.f_b
                q[6] += w.T
            elif q[0]:
                if q[0] >= QUIET_MIN_WINDOWS:
                    self._quiet_last = q
                self._quiet = [0, np.zeros(3), np.zeros(3), np.zeros(3), None, None, 0.0]
            self._add_drift(w, aids)
            if w.static and not _aids_say_accelerating(w, aids, self._gnss_before):
                if self._lev_last_f is False:  # a new stretch after an acceleration
                    self._lev_f[:] = 0.0
                    self._lev_T = 0.0
                    self._lev_turn.reset()
                self._lev_f += w.f_b * w.T
                self._lev_T += w.T
                self._lev_turn.take(w.t_start_s, w.t_s, True)
                self._lev_last_f = True
            else:
                self._lev_turn.take(w.t_start_s, w.t_s, False)
                self._lev_last_f = False
            moved |= moving
        self._moved |= moved
        return moved

    def _add_drift(self, w: Window, aids: Mapping[str, Any]) -> None:
        """Sum the GNSS horizontal velocity of window ``w`` into the drift while the vehicle has not yet
        moved on its own: a steady GNSS velocity below ``track_speed_mps`` (a boat on a sea is never
        IMU-still, the waves move it, but its drift over ground is steady); closed for good at the
        first window whose GNSS speed changes (:func:`_aids_say_accelerating`) or reaches the track speed."""
        g = aids.get("gnss")
        if not self._drift_open or g is None or not len(g.t_s) or "gnss" not in self.aids_used:
            return
        sel = (g.t_s > w.t_start_s) & (g.t_s <= w.t_s) & g.valid
        v = np.asarray(g.v_n, float)[sel, :2]
        v = v[np.all(np.isfinite(v), axis=1)]
        if _aids_say_accelerating(w, aids) or np.any(np.hypot(v[:, 0], v[:, 1]) >= self.options.track_speed_mps):
            self._drift_open = False
            return
        self._drift_sum += v.sum(axis=0)
        self._drift_n += len(v)

    def _drift(self, g: Any) -> NDArray:
        """The drift velocity over ground (N, W; m/s) that the GNSS saw while the IMU was quiet: a boat
        held on its engine or drifting is carried by the current (and the wind's leeway), so once under
        way its course over ground is its heading plus the crab angle ``atan(v_cross / speed)``.  Zero
        unless the mean is beyond 3 sigma of the GNSS velocity noise averaged over its fixes (a still car)."""
        n = self._drift_n
        if n < 2:
            return np.zeros(2)
        d = self._drift_sum / n
        if float(np.hypot(*d)) <= 3.0 * float(g.velocity_sigma_mps) / math.sqrt(n):
            return np.zeros(2)
        return d

    # ------------------------------------------------------------------ processing
    def process(self, imu: Any, aids: Mapping[str, Any]) -> None:
        t, a, u = as_increments(imu.t_s, imu.dtheta_b, imu.dv_b)
        if not len(t):
            return
        windows = self.detector.windows(t, a, u)
        g = aids.get("gnss")
        if g is not None and len(g.t_s):  # the aid blocks are data (a replay's have no __len__)
            self._last_gnss = g
        if self.filter is None:
            self._coarse_stage(t, a, u, aids, windows)
        else:
            self._fine_stage(t, a, u, aids, windows)
        self._t = float(t[-1])
        if g is not None and len(g.t_s):
            ok = np.nonzero(np.asarray(g.valid, bool) & np.all(np.isfinite(np.asarray(g.v_n, float)[:, :2]), axis=1))[0]
            if len(ok):
                self._gnss_before = (float(g.t_s[ok[-1]]), np.asarray(g.v_n[ok[-1]], float).copy())

    def _coarse_stage(self, t, a, u, aids, windows) -> None:
        self._t_block_end = float(t[-1])
        self._t_block_start = float(t[0]) - 1.0 / self.ctx.imu_rate_hz
        self._lev_turn.add_block(t, a)
        moving_now = any(not w.static or _aids_say_moving(w, aids) for w in windows)
        if self._coarse is not None and not self._moved and not moving_now:
            self._coarse.process(_Block(t, a, u), aids)
        self._add_windows(windows, aids)
        if self._phaseB is not None:
            self._phaseB_process(t, a, u)
        start = self._try_start(t, a, u, aids, moving_now)
        if start is not None:
            self._start_filter(*start, aids=aids)

    def _try_start(self, t, a, u, aids, moving_now):
        """(C_nb, heading_sigma, tilt_sigma, v_n, v_sigma) to start the filter at the block end, or None."""
        roll, pitch, s_lev = self._level()
        # the filter starts at the block's end: from the level at that instant (the mean level gives the headings)
        start_level = self._level("end")
        for src in self.sources:
            if src == "given" and self._lev_T >= self._level_s and not self._moved:
                h = math.radians(self.options.initial_heading_deg)
                sh = math.radians(self.options.initial_heading_sigma_deg)
                return self._level_start(*start_level, h, sh, src, aids)
            if src == "gyrocompass" and self._coarse is not None and not self._moved:
                est = self._coarse_estimate()
                if self._lev_T >= self._coarse_s and math.isfinite(est.heading_rad) \
                        and math.degrees(est.heading_sigma_rad) < MAX_START_HEADING_SIGMA_DEG:
                    sh = min(PRIOR_INFLATION * est.heading_sigma_rad, math.radians(MAX_START_HEADING_SIGMA_DEG))
                    return self._level_start(est.roll_rad, est.pitch_rad, s_lev, est.heading_rad, sh, src, aids)
            if src == "dual_antenna" and self._lev_T >= self._level_s and not self._moved:
                r = self._dual_antenna_heading(aids.get("dual_antenna"), roll, pitch)
                if r is not None:
                    return self._level_start(*start_level, r[0], r[1], src, aids)
            if src == "magnetometer" and self._lev_T >= self._level_s and not self._moved:
                r = self._magnetic_heading(aids.get("magnetometer"), roll, pitch, s_lev)
                if r is not None and math.degrees(r[1]) < MAX_START_HEADING_SIGMA_DEG:
                    return self._level_start(*start_level, r[0], r[1], src, aids)
            if src == "track":
                r = self._track(t, a, u, aids, roll, pitch, moving_now)
                if r is not None:
                    return r
        return None

    def _coarse_estimate(self) -> Estimate:
        """The coarse method's estimate, for the ``gyrocompass`` heading source (a subclass may widen its sigmas)."""
        return self._coarse.estimate()

    def _level_start(self, roll, pitch, s_lev, heading, s_heading, src, aids):
        self._heading_source = src
        C = euler_to_dcm(roll, pitch, heading)
        s_tilt = max(PRIOR_INFLATION * s_lev, math.radians(0.05))
        s_heading = max(s_heading, math.radians(MIN_START_SIGMA_DEG))
        v, s_v = self._dvl_start_velocity(C, s_heading, aids)
        return C, s_heading, s_tilt, v, s_v

    def _dvl_start_velocity(self, C_nb, s_heading, aids) -> tuple[NDArray, float]:
        """The start velocity (NWU, m/s) and its one-sigma: still (0, 0.1 m/s), or, with a DVL in the
        aids, its last valid velocity over ground turned to North with the start attitude (a boat
        carried by a current moves at a constant velocity that the levelling cannot see); its sigma
        adds the DVL noise, the heading sigma's share of the speed and the lever arm's rotation term."""
        d = aids.get("dvl") if "dvl" in self.aids_used else None
        if d is None or not len(d.t_s) or not np.any(d.valid):
            return np.zeros(3), 0.1
        i = int(np.nonzero(d.valid)[0][-1])
        v_b = np.asarray(d.v_b[i], float)
        v = C_nb @ v_b
        s_v = math.sqrt(float(d.noise_mps) ** 2 + (float(np.linalg.norm(v_b)) * s_heading) ** 2 + 0.05**2)
        return v, s_v

    def _dual_antenna_heading(self, b, roll, pitch):
        if b is None or not len(b.t_s) or not np.any(b.valid) or not math.isfinite(roll):
            return None
        i = int(np.nonzero(b.valid)[0][-1])
        d = euler_to_dcm(roll, pitch, 0.0) @ np.asarray(b.baseline_b, float)
        h = (float(b.heading_rad[i]) - _azimuth(d)) % TWO_PI
        s = math.hypot(float(b.sigma_rad[i]), float(b.mounting_sigma_rad))
        return h, max(PRIOR_INFLATION * s, math.radians(0.5))

    def _magnetic_heading(self, b, roll, pitch, s_lev):
        if b is None or not len(b.t_s) or not math.isfinite(roll):
            return None
        m = np.asarray(b.m_b_nt, float)
        m = m[np.all(np.isfinite(m), axis=1)]
        if not len(m):
            return None
        uvec = euler_to_dcm(roll, pitch, 0.0) @ m.mean(axis=0)
        D = float(b.declination_rad) if self._declination() else 0.0
        h = (math.atan2(uvec[1], uvec[0]) + D) % TWO_PI
        s_white = b.noise_nt / b.field_horizontal_nt / math.sqrt(len(m))
        s = math.sqrt(self._mag_bias_var(b) + s_white**2 + (math.tan(b.inclination_rad) * s_lev) ** 2)
        # what the start's heading error is made of (:meth:`_correlate_magnetic_start`)
        self._mag_start = (m.mean(axis=0), D, s_white)
        return h, s

    def _declination(self) -> bool:
        return self.options.declination_correction

    def _mag_bias_var(self, b) -> float:
        v = (b.error_sigma_nt / b.field_horizontal_nt) ** 2
        return v + (float(b.declination_sigma_rad) ** 2 if self._declination() else float(b.declination_rad) ** 2)

    def _track(self, t, a, u, aids, roll, pitch, moving_now):
        """Course-over-ground heading once moving fast enough (a car's forward axis follows its track)."""
        if self._phaseB is not None and not moving_now and self._lev_last_f:
            # quiet again (a hovering multirotor settling, a car that crept and stopped): the attitude is
            # levelled afresh from here, so the track's strapdown restarts from that level at the next motion
            # instead of carrying the gyro bias integrated since the first motion (population seed 1 member
            # 1736, consumer quadrotor: 9 s of a 2 deg/s bias, a 22 deg tilt error at the filter's start,
            # and a roll 2.7 deg off at a 0.13 deg sigma at the end)
            self._phaseB = None
            return None
        if self._phaseB is None:
            if not (moving_now and math.isfinite(roll)):
                return None
            # start a strapdown at the start of this block from the last levelled attitude, heading 0
            # (the level turned to the attitude at that instant: a hull rocking in the waves is not at its mean)
            self._phaseB_level = self._level("block_start")
            nav = NavState(float(t[0]) - 1.0 / self.ctx.imu_rate_hz, self.ctx.lat_rad, self.ctx.lon_rad,
                           self.ctx.h_m, np.zeros(3), euler_to_dcm(*self._phaseB_level[:2], 0.0))
            self._phaseB = Strapdown(nav)
            self._phaseB_t0 = nav.t_s
            self._phaseB_bg = self._still_gyro_bias(roll, pitch)
            self._phaseB_process(t, a, u)
        g = aids.get("gnss")
        if g is None or not len(g.t_s) or not g.valid[-1]:
            return None
        v = np.asarray(g.v_n[-1], float)
        course = self._course_heading(g, v)
        if course is None:
            return None
        st = self._phaseB.state
        _, _, h_ins = dcm_to_euler(st.C_nb)
        delta = course[0] - float(h_ins)
        c, s = math.cos(delta), math.sin(delta)
        Rz = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # Rz(-delta): heading + delta
        C = Rz @ st.C_nb
        sh = course[1]
        TB = st.t_s - self._phaseB_t0
        e = self.ctx.imu_errors
        wh = OMEGA_IE * math.cos(self.ctx.lat_rad) * 2.0 * abs(math.sin(0.5 * delta))
        s_bg = e.gyro_bias_total_rps if self._phaseB_bg is None \
            else math.sqrt(float(np.linalg.eigvalsh(self._phaseB_bg[1])[-1]))
        s_tilt = math.sqrt((PRIOR_INFLATION * self._phaseB_level[2]) ** 2 + (wh * TB) ** 2
                           + (s_bg * TB) ** 2 + e.gyro_arw_rpss**2 * TB)
        self._heading_source = "track"
        return C, sh, max(s_tilt, math.radians(0.05)), v, math.hypot(g.velocity_sigma_mps, 0.05)

    def _course_heading(self, g: Any, v: NDArray) -> tuple[float, float] | None:
        """The heading (rad) the GNSS velocity ``v`` (NWU) gives and its one-sigma, once the horizontal speed
        reaches ``track_speed_mps``; None below.  The course through the water: the track less the drift seen
        while still (current + leeway).  Under way the current stays but the leeway changes (it cannot be
        told from the current), so the crab angle of the whole drift across the track stays in the sigma as
        one more term, with the speed noise's and ``track_heading_sigma_deg`` (sideslip, mounting)."""
        speed = math.hypot(v[0], v[1])
        if not speed >= self.options.track_speed_mps:
            return None
        d = self._drift(g)
        v_w = np.asarray(v, float).copy()
        v_w[:2] -= d
        if math.hypot(v_w[0], v_w[1]) < 0.5 * self.options.track_speed_mps:
            return None
        crab = abs(float(d[0] * v_w[1] - d[1] * v_w[0])) / float(np.hypot(v_w[0], v_w[1])) ** 2
        sh = math.hypot(g.velocity_sigma_mps / speed,
                        math.radians(self.options.track_heading_sigma_deg), math.atan(crab))
        return _azimuth(v_w), sh

    def _phaseB_process(self, t, a, u) -> None:
        """Run the track start's strapdown over a block, less the still gyro bias when there is one."""
        if self._phaseB_bg is not None:
            dt = np.diff(np.concatenate(([self._phaseB.state.t_s], np.asarray(t, float))))
            a = np.asarray(a, float) - dt[:, None] * self._phaseB_bg[0][None, :]
        self._phaseB.process(t, a, u)

    def _still_gyro_bias(self, roll: float, pitch: float) -> tuple[NDArray, NDArray] | None:
        """The gyro bias (3,) rad/s and its covariance (3, 3) from the mean rate of the latest IMU-quiet stretch
        (:attr:`_quiet`), for a gyro whose bias that mean shows: the mean is the bias plus the Earth rate, whose
        vertical part ``Omega sin L`` along the levelled Up is known and whose horizontal part (``Omega cos L``,
        its direction the unknown heading) is taken as noise, plus the body's own rotation over the stretch: when
        the windows' means scatter beyond their own noise, its share of the mean is taken as large as that excess
        scatter (a hover settling into a crosswind: 1 deg of roll in 2.5 s, window means from -1.19 to -0.50
        deg/s, 0.25 deg/s of scatter; a multirotor's specific force turns with its body and cannot show it); a
        Bayesian update of the IMU's bias prior.  None when it would not halve the
        prior (tactical and better: ``Omega cos L`` is 15 deg/h at most).

        Why: a start from the GNSS track integrates the gyros from the last level to the track speed without
        bias states, and with a consumer gyro's 2 deg/s that is a tilt of 10 deg in 5 s (population seed 1 CI
        member 194, a consumer quadrotor: 12.4 deg off at the filter's start; the filter's linearisation then
        took its roll sigma from 1.4 to 0.7 deg while it stayed 2.85 deg off, exactly ``b_y / g``)."""
        q = self._quiet if self._quiet[0] >= QUIET_MIN_WINDOWS else self._quiet_last
        if q is None or not (math.isfinite(roll) and math.isfinite(pitch)):
            return None
        n, w_sum, var_sum, w2_sum, f0, f1, T = q
        e = self.ctx.imu_errors
        lat = self.ctx.lat_rad
        u = euler_to_dcm(roll, pitch, 0.0)[2]  # the Up axis in body axes while still
        var = np.maximum(var_sum / n / n, meas.ZARU_SIGMA_FLOOR_RPS**2)
        # the windows' means scatter by their own noise (var_w each) on a still body; beyond 3 sigma of that
        # (chi-square, n - 1 degrees of freedom) the excess is the body's rotation, not averaged down
        var_w = var_sum / n
        scatter = np.maximum(w2_sum / n - (w_sum / n) ** 2, 0.0) * n / (n - 1)
        rotating = scatter > var_w * (1.0 + 3.0 * math.sqrt(2.0 / (n - 1)))
        # and the turn of its specific force across it, as a rate (a hull rolling in waves: the force stays
        # vertical as the body turns; a multirotor's turns with its body, whence the scatter above)
        turn = np.cross(f0 / np.linalg.norm(f0), f1 / np.linalg.norm(f1)) / T
        R = np.diag(var + np.where(rotating, scatter - var_w, 0.0) + turn**2) \
            + (OMEGA_IE * math.cos(lat)) ** 2 * (np.eye(3) - np.outer(u, u))
        p0 = e.gyro_bias_total_rps**2
        if not p0 > 4.0 * float(np.linalg.eigvalsh(R)[-1]):
            return None
        z = w_sum / n - OMEGA_IE * math.sin(lat) * u
        K = p0 * np.linalg.inv(p0 * np.eye(3) + R)
        P = (np.eye(3) - K) * p0
        return K @ z, 0.5 * (P + P.T)

    def _start_filter(self, C_nb, s_heading, s_tilt, v_n, s_v, aids, *, t0_s: float | None = None,
                      fix_index: int | None = None) -> None:
        """Start the filter at the block end (or at ``t0_s``), at the last valid fix of the latest GNSS block
        (or at its fix ``fix_index``, which the filter then does not apply again) less the lever arm."""
        ctx, e = self.ctx, self.ctx.imu_errors
        t0 = self._phaseB.state.t_s if self._phaseB is not None else self._lev_t_end()
        t0 = t0 if t0_s is None else float(t0_s)
        lat, lon, h = ctx.lat_rad, ctx.lon_rad, ctx.h_m
        s_pos = np.array([10.0, 10.0, 10.0])
        g = self._last_gnss
        lever = np.zeros(3)
        used_t = -math.inf
        if g is not None and "gnss" in self.aids_used:
            lever = np.asarray(g.lever_arm_b, float)
            ok = np.nonzero(g.valid)[0] if fix_index is None else [fix_index]
            if len(ok):
                i = int(ok[-1])
                lat, lon, h = _add_offset(float(g.lat_rad[i]), float(g.lon_rad[i]), float(g.h_m[i]), -C_nb @ lever)
                lat, lon, h = _add_offset(lat, lon, h, v_n * (t0 - float(g.t_s[i])))
                used_t = max(t0, float(g.t_s[i])) if fix_index is not None else used_t
                s_pos = np.array([g.horizontal_sigma_m, g.horizontal_sigma_m, g.vertical_sigma_m]) + 0.05
        elif self._phaseB is not None:
            st = self._phaseB.state
            lat, lon, h = st.lat_rad, st.lon_rad, st.h_m
        nav = NavState(t0, lat, lon, h, v_n, C_nb)
        o = self.options
        opt = set()
        sg_declared = math.hypot(e.gyro_scale_factor, 0.5 * e.gyro_scale_factor_asymmetry)
        if o.estimate_scale_factors:
            opt |= {"sg", "sa"}
        elif self.gyro_scale_factor_states and sg_declared > 0 and o.gyro_scale_factor_ppm is None:
            # the IMU's declared gyro scale factor as states: a turn of angle A reads as A (1 + s), and with a
            # consumer gyro's 1 % left out the 330 deg of turns of population seed 1 member 1743 (consumer car,
            # 19 m/s) left a heading error the filter could only take out through the roll: -1.6 deg at 0.33
            sg_prior = sg_declared
            opt.add("sg")
        if o.estimate_accel_misalignment and e.accel_misalignment_rad > 0:
            opt.add("ma")
        carry_mg = self.gyro_misalignment_states if o.estimate_gyro_misalignment is None \
            else o.estimate_gyro_misalignment
        if carry_mg and e.gyro_misalignment_rad > 0:
            opt.add("mg")
        if "odometer" in self.aids_used and "odometer" in ctx.sensors and o.estimate_odometer_scale:
            opt.add("ko")
        odo = "odometer" in self.aids_used and "odometer" in ctx.sensors
        if odo and self.nonholonomic and _default(o.estimate_vehicle_pitch, self.vehicle_frame_states):
            opt.add("vp")
        if odo and self.nonholonomic and _default(o.estimate_axle_slip, self.vehicle_frame_states):
            opt.add("vy")
        if odo and _default(o.estimate_wheel_slip, self.vehicle_frame_states):
            opt.add("ks")
        if "dual_antenna" in self.aids_used and "dual_antenna" in ctx.sensors and o.estimate_mounting:
            opt.add("mnt")
        if "gnss" in self.aids_used and "gnss" in ctx.sensors and o.estimate_lever_arm:
            opt.add("la")
        if "magnetometer" in self.aids_used and "magnetometer" in ctx.sensors:
            opt.add("mb")
        gp_tau, gp_sigma = self._gnss_error_model()
        if gp_tau is not None:
            opt.add("gp")
        layout = meas.state_layout(opt)
        tau_g, tau_a = self.bias_corr_times()
        sig0 = {
            "pos": s_pos, "vel": s_v, "att": [s_tilt, s_tilt, s_heading],
            "bg": max(e.gyro_bias_total_rps, 1e-9), "ba": max(e.accel_bias_total_mps2, 1e-7),
            "sg": sg_prior if "sg" in opt and not o.estimate_scale_factors else
                  (100.0 if o.gyro_scale_factor_ppm is None else o.gyro_scale_factor_ppm) * 1e-6,
            "sa": o.accel_scale_factor_ppm * 1e-6, "ma": e.accel_misalignment_rad,
            "mg": e.gyro_misalignment_rad,
            "ko": self._odometer_sf_sigma(aids), "mnt": self._mounting_sigma(aids),
            "la": o.lever_arm_sigma_m, "mb": self._mag_bias_sigma(aids),
            "gp": gp_sigma,
            "vp": [math.radians(o.vehicle_pitch_sigma_deg), math.radians(o.pitch_gradient_sigma_deg_per_g) / G0_MPS2],
            "ks": o.wheel_slip_sigma_pct_per_mps2 * 1e-2,
            "vy": math.radians(o.axle_slip_sigma_deg_per_g) / G0_MPS2,
        }
        self.filter = _flt.InsFilter(nav, sig0, _flt.ProcessNoise.from_imu_errors(e, tau_g, tau_a), layout, ctx.imu_rate_hz,
                                o.covariance_rate_hz, o.gate_probability, aux0={"la": lever},
                                markov_tau_s=None if gp_tau is None else {"gp": gp_tau})
        # psi is in [n]: the heading sigma sits on Up only for a level body; exact for the start attitude:
        M = _flt.attitude_error_jacobian(C_nb)
        Pe = np.diag([s_tilt**2, s_tilt**2, s_heading**2])
        a = layout["att"]
        self.filter.P[a, a] = M @ Pe @ M.T
        if self._heading_source == "magnetometer" and "mb" in layout and self._mag_start is not None:
            self._correlate_magnetic_start()
        if self._heading_source == "track" and self._phaseB_bg is not None:
            # the still windows' gyro bias that the track's strapdown removed (its vertical part included)
            b = layout["bg"]
            self.filter.bg[:] = self._phaseB_bg[0]
            self.filter.P[b, :] = 0.0
            self.filter.P[:, b] = 0.0
            self.filter.P[b, b] = self._phaseB_bg[1]
        elif self._heading_source == "track":
            self._still_vertical_rate()
        self._start_t = t0
        self._used_through_t = used_t
        self._phaseB = None

    def _correlate_magnetic_start(self) -> None:
        """Give the start heading error of a magnetic start its true make-up.  The heading was
        computed from the same magnetometer samples, through the same levelled tilt, as every later
        magnetic update (Eq. 41-42): its error *is* the azimuth error ``mb`` plus the tilt error seen
        through the field's vertical component (``tan I``) plus the mean noise of the samples, so that
        ``h_att psi - mb = -v`` at the start (``h`` the magnetic update's row).  A prior that took the
        heading independent of ``mb`` and of the tilt believed the combination ``mb - psi_U`` known to
        the heading sigma, and each still magnetic update then read the tilt through ``tan I`` out of
        it: population seed 1 member 13 (a hovering quadrotor, consumer IMU, magnetometer only) took
        the tilt sigma below what the accelerometer bias allows (0.55 deg against ~1.2 deg for 20 mg),
        drove the forward bias state to 4.6 times its grade and ended 6.4 deg off at 0.86 deg.  Here
        the Up component of ``psi`` is replaced by that linear function of the tilt, ``mb`` and the
        noise (the tilt and ``mb`` priors are kept), so the start's magnetic data count once."""
        f = self.filter
        m_mean, D, s_white = self._mag_start
        L = f.layout
        h = meas.magnetic_azimuth(f, m_mean, D, max(s_white, 1e-9)).H[0]
        a, mb = L["att"], L["mb"].start
        iu = a.start + 2
        hu = float(h[iu])
        if abs(hu) < 0.5:  # a field along Up (|I| near 90 deg): no heading from it; keep the prior
            return
        T = np.eye(f.n)
        T[iu, :] = 0.0
        T[iu, a.start] = -float(h[a.start]) / hu
        T[iu, a.start + 1] = -float(h[a.start + 1]) / hu
        T[iu, mb] = 1.0 / hu
        P = T @ f.P @ T.T
        P[iu, iu] += (s_white / hu) ** 2 + math.radians(MIN_START_SIGMA_DEG) ** 2
        f.P = 0.5 * (P + P.T)

    def bias_corr_times(self) -> tuple[float, float]:
        """Correlation times (s) of the in-run gyro and accelerometer biases the filter carries:
        ``[strategy] bias_corr_time_s`` for both when given, else the IMU's own
        (``imu.gyro.bias_corr_time_s``, ``imu.accel.bias_corr_time_s``: the error model's
        ``gyro_bias_corr_time_s``, ``accel_bias_corr_time_s``), else :data:`DEFAULT_BIAS_CORR_TIME_S`."""
        o = self.options.bias_corr_time_s
        if o is not None:
            return float(o), float(o)
        e = self.ctx.imu_errors

        def known(tau: float) -> float:
            return float(tau) if math.isfinite(tau) and tau > 0 else DEFAULT_BIAS_CORR_TIME_S

        return known(e.gyro_bias_corr_time_s), known(e.accel_bias_corr_time_s)

    def _still_vertical_rate(self) -> None:
        """A filter started once moving (heading from the GNSS track) has missed the zero-rate
        updates of the still period.  Their heading-free part is used here: the mean gyro rate
        along the levelled vertical is the vertical gyro bias plus the Earth rate's vertical
        component ``Omega sin L``, whatever the heading (the tilt terms are ``Omega cos L`` times
        the tilt error, 1e-3 of it).  One scalar update on the gyro bias states; without it
        a MEMS vertical gyro bias turns the heading freely from the start of the motion."""
        n = self._still_n
        lev = self._phaseB_level
        if n < 2 or lev is None or not math.isfinite(lev[0]):
            return
        f = self.filter
        u_b = euler_to_dcm(lev[0], lev[1], 0.0)[2]  # the Up axis in body axes while still
        w = self._still_w / n
        var = float(u_b**2 @ (self._still_var / n)) / n
        f.update_stack([meas.vertical_rate(f, w, var, u_b, self.ctx.lat_rad)])

    def _gnss_error_model(self) -> tuple[float | None, NDArray | None]:
        """(correlation time, per-axis sigma) of the GNSS position error's Gauss-Markov part as the
        receiver declares it, when the filter should carry it as states (``gp``); else (None, None).
        A filter that took a 200 s correlated error for white noise would average it as if it
        were independent fix to fix and be over-confident."""
        g = self._last_gnss
        if g is None or "gnss" not in self.aids_used or not self.options.estimate_gnss_error:
            return None, None
        tau, f = float(getattr(g, "correlation_time_s", 0.0)), float(getattr(g, "correlated_fraction", 0.0))
        if tau <= 0 or f <= 0:
            return None, None
        sig = np.array([g.horizontal_sigma_m, g.horizontal_sigma_m, g.vertical_sigma_m]) * math.sqrt(f)
        return tau, sig

    def _lev_t_end(self) -> float:
        return self._t_block_end

    def _odometer_sf_sigma(self, aids) -> float:
        b = aids.get("odometer")
        ppm = float(b.scale_factor_sigma_ppm) if b is not None else 0.0
        return max(ppm * 1e-6, 1e-4)

    def _mounting_sigma(self, aids) -> float:
        b = aids.get("dual_antenna")
        return max(float(b.mounting_sigma_rad), 1e-4) if b is not None else 1e-4

    def _mag_bias_sigma(self, aids) -> float:
        b = aids.get("magnetometer")
        return math.sqrt(max(self._mag_bias_var(b), 1e-8)) if b is not None else 1e-2

    # ------------------------------------------------------------------ fine stage
    def _fine_stage(self, t, a, u, aids, windows) -> None:
        f = self.filter
        events: list[tuple[float, int, str, Any]] = []
        g = aids.get("gnss") if "gnss" in self.aids_used else None
        use_vel = self.options.use_gnss_velocity
        if g is not None:
            for i in np.nonzero(g.valid)[0]:
                events.append((float(g.t_s[i]), 0, "gnss", (g, int(i), use_vel)))
        o = aids.get("odometer") if "odometer" in self.aids_used else None
        if o is not None:
            for i in np.nonzero(o.valid)[0]:
                events.append((float(o.t_s[i]), 1, "odometer", (o, int(i))))
        d = aids.get("dual_antenna") if "dual_antenna" in self.aids_used else None
        if d is not None:
            for i in np.nonzero(d.valid)[0]:
                events.append((float(d.t_s[i]), 2, "dual_antenna", (d, int(i))))
        m = aids.get("magnetometer") if "magnetometer" in self.aids_used else None
        if m is not None:
            for i in range(len(m.t_s)):
                events.append((float(m.t_s[i]), 3, "magnetometer", (m, i)))
        dv = aids.get("dvl") if "dvl" in self.aids_used else None
        if dv is not None:
            for i in np.nonzero(dv.valid)[0]:
                events.append((float(dv.t_s[i]), 4, "dvl", (dv, int(i))))
        if self.zupt:
            for w in windows:
                if w.static and w.t_start_s >= self._start_t - 1e-9:
                    events.append((w.t_s, 5, "zupt", (w, aids)))
                elif not w.static:  # the body may rotate from here: the couplings follow the estimate again
                    events.append((w.t_start_s, -1, "release", ()))
        events.sort(key=lambda ev: (ev[0], ev[1]))
        i0 = 0
        for te, _, kind, payload in events:
            k = int(np.searchsorted(t, te + 1e-7, side="right"))
            if k > i0:
                f.propagate(t[i0:k], a[i0:k], u[i0:k])
                i0 = k
            if te < self._start_t or te <= self._used_through_t:   # before the start, or the start's own fix
                continue
            getattr(self, f"_apply_{kind}")(te, *payload)
        if i0 < len(t):
            f.propagate(t[i0:], a[i0:], u[i0:])

    def _apply_gnss(self, te, g, i, use_vel) -> None:
        f = self.filter
        items = [meas.gnss_position(f, te, float(g.lat_rad[i]), float(g.lon_rad[i]), float(g.h_m[i]),
                                    g.horizontal_sigma_m, g.vertical_sigma_m, g.lever_arm_b,
                                    white_fraction=1.0 - float(getattr(g, "correlated_fraction", 0.0)))]
        if use_vel:
            items.append(meas.gnss_velocity(f, te, g.v_n[i], g.velocity_sigma_mps, g.lever_arm_b,
                                            rate_now=self.lever_rate_now))
        f.update_stack(items)
        n = f.refused_in_a_row("gnss-position")
        if n == 1:
            self._gnss_refused_t0 = te
        if n >= REINIT_REFUSALS or (n >= REINIT_MIN_REFUSALS
                                    and (te - self._gnss_refused_t0) * n / (n - 1) >= REINIT_WINDOW_S - 1e-6):
            self._reinitialise(te, g, i, items[0], n)

    def _reinitialise(self, te: float, g: Any, i: int, pos: meas.Measurement, n_refused: int) -> None:
        """Restart the filter from the GNSS track after ``n_refused`` position fixes refused in a row:
        the position from the fix (``pos``, its innovation, lever arm included), the velocity from the
        GNSS velocity when finite (else kept), the navigation covariance reset to the fix's sigmas,
        0.5 m/s and the start priors of the attitude (a tilt of :data:`PRIOR_INFLATION` times the level
        sigma, the heading's 2 deg), the bias states kept."""
        f = self.filter
        dx = np.zeros(9)
        dx[0:3] = pos.z
        v = np.asarray(g.v_n[i], float)
        s_head = math.radians(MAX_START_HEADING_SIGMA_DEG)
        how = ""
        if np.all(np.isfinite(v)):
            dx[3:6] = f.sd.v_n - v
            # a heading the track contradicts is the lock-out's cause (a given heading 15 deg off at a 1 deg
            # sigma: two restarts that kept it ended 12.8 deg off at a 1.85 deg sigma): the track's, as at a start
            course = self._course_heading(g, v)
            if course is not None:
                _, _, h_f = dcm_to_euler(f.sd.C_nb)
                dh = (course[0] - float(h_f) + math.pi) % TWO_PI - math.pi
                if abs(dh) > 3.0 * math.hypot(course[1], float(np.sqrt(f.P[f.layout["att"], f.layout["att"]][2, 2]))):
                    dx[8] = -dh                    # psi about Up = -heading change (C <- Exp(psi) C)
                    s_head = max(s_head, course[1])
                    how = f", heading {math.degrees(dh):+.1f} deg to the GNSS track"
        _, _, s_lev = self._level()
        s_tilt = max(PRIOR_INFLATION * s_lev, math.radians(0.5)) if math.isfinite(s_lev) else math.radians(1.0)
        # a restart that did not hold (the next within REINIT_STREAK_S): its priors did not cover the error,
        # so each such restart doubles them, up to REINIT_MAX_TILT_DEG for the tilt, 4 times for the heading
        self._reinit_streak = self._reinit_streak + 1 if te - self._last_reinit_t < REINIT_STREAK_S else 0
        self._last_reinit_t = te
        s_tilt = min(s_tilt * 2.0**self._reinit_streak, max(s_tilt, math.radians(REINIT_MAX_TILT_DEG)))
        s_head *= 2.0 ** min(self._reinit_streak, 2)
        s_pos = np.sqrt(np.diag(pos.R)) + 0.05
        f.reinitialise(dx, {"pos": s_pos, "vel": REINIT_VELOCITY_SIGMA_MPS, "att": [s_tilt, s_tilt, s_head]},
                       f"filter re-initialised at t={te:.0f} s: {n_refused} GNSS updates refused{how}")

    def _odo_lever(self, o) -> NDArray:
        la = getattr(o, "lever_arm_b", None)
        if la is None:
            la = self.options.odometer_lever_arm_m or (0.0, 0.0, 0.0)
        return np.asarray(la, float)

    def _apply_odometer(self, te, o, i) -> None:
        f = self.filter
        la = self._odo_lever(o)
        s_odo = max(float(o.noise_mps), 1e-3)
        m = meas.odometer(f, float(o.speed_mps[i]), s_odo, la)
        if self.adapt_odometer_noise:
            m = self._adapted_odometer(m, s_odo)
        items = [m]
        if self.nonholonomic:
            items.append(meas.nonholonomic(f, self.options.nhc_sigma_mps, la,
                                           sigma_vertical_mps=self.options.nhc_vertical_sigma_mps))
        ok = f.update_stack(items)
        if ok[0]:
            self._aid_ok_t["odometer"] = te
        n = f.refused_in_a_row("odometer")
        if n >= REINIT_REFUSALS:
            # the forward speed from the odometer, no lateral or vertical speed at its site (the car's
            # non-holonomic constraint): predicted minus measured, body axes at the site
            z_b = np.array([items[0].z[0], *(items[1].z if len(items) > 1 else (0.0, 0.0))])
            self._reinitialise_velocity(te, "odometer", z_b, n)

    def _adapted_odometer(self, m: meas.Measurement, s_odo: float) -> meas.Measurement:
        """The odometer update ``m`` with the variance its innovations show (:data:`ODOMETER_ADAPT_WINDOW`)
        when that exceeds :data:`ODOMETER_ADAPT_RATIO` times the declared ``s_odo`` squared."""
        f = self.filter
        h = m.H[0]
        self._odo_innov.append((float(m.z[0]) ** 2, float(h @ f.P @ h)))
        r = s_odo**2
        if len(self._odo_innov) >= ODOMETER_ADAPT_MIN:
            z2, hph = np.mean(np.asarray(self._odo_innov), axis=0)
            if z2 - hph > ODOMETER_ADAPT_RATIO * r:
                r = float(z2 - hph)
        self.odometer_sigma_used_mps = max(self.odometer_sigma_used_mps, math.sqrt(r))
        return meas.Measurement(m.kind, m.z, m.H, np.array([[r]]))

    def _apply_dual_antenna(self, te, d, i) -> None:
        if d.correlation_time_s > 0 and te - self._last_da_t < d.correlation_time_s:
            return  # time-correlated relative error: one update per correlation time
        self._last_da_t = te
        f = self.filter
        Pi = f.gain_projection(DUAL_ANTENNA_CONSIDER_BLOCKS, {"att": (0.0, 0.0, 1.0), "bg": f.sd.C_nb[2]})
        f.update(*meas.baseline_heading(f, float(d.heading_rad[i]), float(d.sigma_rad[i]), d.baseline_b),
                 gain_projection=Pi)

    def _apply_magnetometer(self, te, m, i) -> None:
        mb = np.asarray(m.m_b_nt[i], float)
        if not np.all(np.isfinite(mb)):
            return
        D = float(m.declination_rad) if self._declination() else 0.0
        f = self.filter
        Pi = f.gain_projection(MAG_CONSIDER_BLOCKS, {"att": (0.0, 0.0, 1.0), "bg": f.sd.C_nb[2]})
        f.update(*meas.magnetic_azimuth(f, mb, D, max(m.noise_nt, 1.0) / m.field_horizontal_nt),
                 gain_projection=Pi)

    def _apply_dvl(self, te, d, i) -> None:
        f = self.filter
        m = meas.body_velocity(f, d.v_b[i], max(float(d.noise_mps), 1e-3), np.asarray(d.lever_arm_b, float))
        if f.update(*m):
            self._aid_ok_t["dvl"] = te
        n = f.refused_in_a_row("dvl")
        if n >= REINIT_REFUSALS:
            self._reinitialise_velocity(te, "DVL", np.asarray(m.z, float), n)

    def _reinitialise_velocity(self, te: float, label: str, z_b: NDArray, n_refused: int) -> None:
        """Restart the filter's velocity from a body-velocity sensor (DVL, odometer) after
        ``n_refused`` of its updates refused in a row: ``z_b`` (3,) m/s is the predicted minus the
        measured velocity at the sensor's site, body axes, so the velocity error is ``C_nb z_b``.
        The position is kept (no fix) and its one-sigma grows by that velocity error over the time
        since the sensor's last accepted update (the error it has integrated since, at most); the
        velocity gets :data:`REINIT_VELOCITY_SIGMA_MPS`, the attitude the start priors (as the GNSS
        restart), the bias states are kept."""
        f = self.filter
        dv = f.nav.C_nb @ np.asarray(z_b, float)
        dx = np.zeros(9)
        dx[3:6] = dv
        kind = "dvl" if label == "DVL" else label
        elapsed = max(te - self._aid_ok_t.get(kind, self._start_t), 0.0)
        p = f.layout["pos"]
        s_pos = np.sqrt(np.diag(f.P)[p] + (float(np.linalg.norm(dv)) * elapsed) ** 2)
        _, _, s_lev = self._level()
        s_tilt = max(PRIOR_INFLATION * s_lev, math.radians(0.5)) if math.isfinite(s_lev) else math.radians(1.0)
        f.reinitialise(dx, {"pos": s_pos, "vel": REINIT_VELOCITY_SIGMA_MPS,
                            "att": [s_tilt, s_tilt, math.radians(MAX_START_HEADING_SIGMA_DEG)]},
                       f"filter re-initialised at t={te:.0f} s: {n_refused} {label} updates refused "
                       f"(velocity {float(np.linalg.norm(dv)):.2g} m/s off)")

    def _apply_release(self, te) -> None:
        self.filter.hold_linearization(False)

    def _apply_zupt(self, te, w: Window, aids) -> None:
        f = self.filter
        if np.linalg.norm(f.sd.v_n) > 0.5 or _aids_say_moving(w, aids) or _dvl_says_moving(w, aids):
            f.hold_linearization(False)
            return
        # the window's gyro noise also drove the attitude: its ZARU variance is doubled (not counted twice)
        zaru = meas.zero_rate(f, w.omega_b, 2.0 * w.omega_var)
        items = [meas.zero_velocity(f, self.options.zupt_sigma_mps), zaru] if self.zero_velocity else [zaru]
        ok = f.update_stack(items, joint=True)
        # a still body: the sensor error couplings keep the attitude of the stretch's first still window; a stop
        # after the vehicle moved corrects the tilt-bias sum through the bias (the first still stretch levels)
        f.hold_linearization(all(ok), tilt_from_bias=self._moved)

    # ------------------------------------------------------------------ output
    def estimate(self) -> Estimate:
        f = self.filter
        if f is None:
            roll, pitch, s = self._level()
            heading, sh = _NAN, _NAN
            if "given" in self.sources and not self._moved:
                # the given heading is the start's: once the vehicle has moved (turned) it says nothing of now
                # (population seed 41 member 80, a consumer quadrotor that never levelled in its gusty hover,
                # then turned by -45 deg: 11.4 deg off at the given 0.52 deg sigma)
                heading = math.radians(self.options.initial_heading_deg) % TWO_PI
                sh = math.radians(self.options.initial_heading_sigma_deg)
            elif self._coarse is not None and not self._moved:
                est = self._coarse_estimate()
                heading, sh = est.heading_rad, est.heading_sigma_rad
            if self._moved:
                # the filter never started and the vehicle moved: the level is re-estimated on every
                # stretch the static detector passes, a steady turn or cruise among them, where the
                # centripetal acceleration reads as a tilt (population seed 1 member 116: auto on a car
                # with no aid, roll 2.6 deg off at a 0.003 deg sigma after a turn)
                self.warn("no-filter", "filter never started: the vehicle moved before a heading source was "
                          "ready; the level comes from windows in motion", invalid=True)
            return Estimate(self._t, roll, pitch, heading, s, s, sh,
                            extra={"phase": "coarse", "rejected": 0})
        self.clear_warning("no-filter")  # an earlier block's verdict, before the filter started (from the track)
        roll, pitch, heading, sig = f.attitude()
        nav = f.nav
        rej = f.rejection_summary()
        extra = {
            "phase": "fine", "heading_source": self._heading_source, "filter_start_s": self._start_t,
            "rejected": int(sum(rej.values())), "rejected_by_kind": rej, "updates": dict(f.updates),
            "rejections": [r.reason for r in f.rejections[:20]],
            "gyro_bias_dph": (f.bg * 180.0 / math.pi * 3600.0).tolist(),
            "accel_bias_mg": (f.ba / 9.80665e-3).tolist(),
        }
        if "ko" in f.layout:
            extra["odometer_scale_factor_ppm"] = float(f.aux["ko"][0]) * 1e6
        if "mnt" in f.layout:
            extra["mounting_deg"] = math.degrees(float(f.aux["mnt"][0]))
        # the filter's events (consistency warnings, re-initialisations) go to the verdict, one cause each;
        # they do not invalidate the result: a re-initialised filter has recovered, and its sigma says so
        for k, w in enumerate(f.warnings):
            self.warn(f"filter-{k}", w)
        self._consistency_verdict(f, rej)
        return Estimate(nav.t_s, roll, pitch, heading, float(sig[0]), float(sig[1]), float(sig[2]),
                        C_nb=nav.C_nb, v_n=nav.v_n, lat_rad=nav.lat_rad, lon_rad=nav.lon_rad, h_m=nav.h_m,
                        velocity_sigma_mps=float(np.sqrt(np.trace(f.P[f.layout["vel"], f.layout["vel"]]))),
                        position_sigma_m=float(np.sqrt(np.trace(f.P[f.layout["pos"], f.layout["pos"]]))),
                        extra=extra)


    def _consistency_verdict(self, f: InsFilter, rejected: Mapping[str, int]) -> None:
        """The filter's own consistency makes the verdict: a filter whose innovations were over its
        NIS bound (:attr:`InsFilter.inconsistent`: its covariance did not cover its errors over a
        whole window of one kind) or that refused more updates of an aiding sensor than it
        accepted (at least :data:`REFUSED_INVALID_MIN`) has a model that does not hold on these
        data, and its sigma says nothing: the result is invalid (``filter-inconsistent``,
        ``filter-refused``).  The static updates (:data:`STATIC_KINDS`) only warn: the zero-rate
        windows that follow a rotation are over their bound in the reference multi-position runs
        (``car-multi-position``), whose sigmas are honest.  Population seed 1 (300 members): 12 of the 36 valid results beyond
        6 sigma carried such a warning and were still called valid.  The Schmidt updates
        (:data:`SCHMIDT_KINDS`) only warn too: the error of the states they consider (the tilt) is
        not corrected by them, so it is common to successive innovations, whose NIS over a window is
        then not the chi-square sum of independent terms (member 176: a tilt error seen through
        ``tan I`` kept the magnetic innovations 1.5 sigma off for seconds, NIS 146 of 50 over a
        window; its final errors were within 0.3 sigma)."""
        bad = {k: n for k, n in f.inconsistent.items() if k not in STATIC_KINDS and k not in SCHMIDT_KINDS}
        if bad:
            kinds = ", ".join(f"{k} x{n}" for k, n in sorted(bad.items()))
            self.warn("filter-inconsistent", f"filter inconsistent (NIS over its bound: {kinds}): its sigma is "
                      "not trustworthy", invalid=True)
        for kind, n in sorted(rejected.items()):
            ok = f.updates.get(kind, 0)
            if kind not in CONSTRAINT_KINDS and n >= REFUSED_INVALID_MIN and n > ok:
                self.warn(f"filter-refused-{kind}", f"{n} {kind} updates refused, {ok} accepted", invalid=True)


@dataclass(frozen=True)
class _Block:
    t_s: NDArray
    dtheta_b: NDArray
    dv_b: NDArray


# --------------------------------------------------------------------------- the strategies


@register
class StaticFine(_FineStrategy):
    """``static-fine``: inertial-frame (or gyrocompass, ``[strategy] coarse``) over ``coarse_s``,
    then the filter with zero-velocity and zero-angular-rate updates (needs a North-finding IMU
    or ``initial_heading_deg``)."""

    name = "static-fine"
    still_updates_afloat = True     # its still model is relative to the declared drift (_apply_zupt)
    #: a rotation by Theta tilts the level by the gyro misalignment times Theta (att-mg = C G(w_b)): the
    #: multi-position subclass rotates by design, and a static-fine vehicle that rotates is measured the same
    #: way; without them multi-position's level ended 8-13 sigma off after a 90 deg turn (population seed 1
    #: members 12, 84, 265: pitch 13.4, 8.7, 12.5 sigma; with them 1.8, 2.0, 1.2), static-fine's on a rotating
    #: quadrotor 4.9 sigma (member 0; with them 0.9).  On a still vehicle they are not excited (w_b = Earth rate)
    gyro_misalignment_states = True
    uses_earth_rate = True
    heading_sources = ("given", "gyrocompass")
    aids_used = ()
    #: the inner coarse method's causes that concern the data, whatever the heading source (the others,
    #: about its heading, pass on only when that heading starts the filter)
    COARSE_MOTION_CAUSES = ("rotation", "speed", "acceleration")
    #: restart from the still vehicle when the filter's velocity diverged in IMU-still windows
    #: (:meth:`_restart_still`).  Not here: static-fine's fast still windows are as often a vehicle travelling at a
    #: constant velocity (which the IMU cannot tell from a diverged filter), and a restart to zero velocity turned
    #: four such members of population seed 1 (cars driven under static-fine: 391, 1371, 1542, 1843) into lock-outs,
    #: their filters having tracked the motion before.  Multi-position's rotations are in place by its premise, and
    #: its fast still windows follow a rotation whose zero-velocity update the gate refused (:meth:`MultiPosition._apply_zupt`)
    restarts_still = False

    def __init__(self, ctx: AlignmentContext) -> None:
        super().__init__(ctx)
        #: every block before the filter starts, moving or not: the coarse stage assumes a still vehicle,
        #: and its static detector passes a steady turn or a constant acceleration (no change between windows)
        self._pre_motion = MotionMonitor(ctx)
        #: (3,) m/s NWU -- the velocity over ground of the still vehicle: a declared drift (a floating vehicle
        #: carried by the current), else None (still on the Earth)
        drift = ctx.drift_velocity_nw_mps
        self._v_ref_n = None if drift is None else np.array([float(drift[0]), float(drift[1]), 0.0])
        #: s of IMU-still windows with the filter's speed over ZUPT_SPEED_MPS, the largest such speed (m/s), the first
        self._fast_still_s = 0.0
        self._fast_still_mps = 0.0
        self._fast_still_t = _NAN
        #: s -- the start of the data (the site is where the vehicle was then); the drift applied to the start
        self._t_first = _NAN
        self._drift_placed = False
        #: s of IMU-still windows in a row without a still update and the filter too fast (STILL_RESTART_S)
        self._fast_run_s = 0.0
        #: where the filter was still last: (t s, lat rad, lon rad, h m, position one-sigma (3,) m), or None
        self._still_at: tuple[float, float, float, float, NDArray] | None = None
        self._still_restarts = 0
        self._still_restart_first = (_NAN, _NAN)

    def _coarse_estimate(self) -> Estimate:
        """The inertial-frame coarse estimate with its heading sigma at least the term of the motion its fit leaves
        (:meth:`~alignlab.estimator.alignment.coarse.InertialFrame.fit_residual`: the heave, sway and drift the
        gyros do not compensate), when the coarse method has not counted it itself (it does so only past its
        rotation or fit-speed allowance).  A floating hull's wave velocity of a few cm/s against the
        ``g Omega cos L T^2 / 2`` that the heading is read from (0.3 m/s after 30 s at 15 deg of latitude) is
        degrees of heading: population seed 1 member 996 (a boat in sea state 1, ideal IMU) started its filter
        7.7 deg off at 0.059 deg (the coarse sigma 0.012 deg, its residual term 5.5 deg), member 1021 29.6 deg off.
        The larger of the two, not their quadrature: the residual holds the accelerometer noise's share too."""
        est = super()._coarse_estimate()
        c = self._coarse
        C_n0b0 = est.extra.get("C_n0b0") if est.extra else None
        if not isinstance(c, InertialFrame) or C_n0b0 is None or "fit_residual" in est.extra \
                or not math.isfinite(est.heading_sigma_rad):
            return est
        res = c.fit_residual(C_n0b0)
        h = float(res["heading_rad"])
        for k in ("roll_sigma_rad", "pitch_sigma_rad"):
            setattr(est, k, max(getattr(est, k), float(res["tilt_rad"])))
        if h > est.heading_sigma_rad:
            est.heading_sigma_rad = h
            self.warn("start-residual", f"motion left in the inertial-frame fit: heading term {math.degrees(h):.2g} "
                      "deg in the coarse heading sigma")
        else:
            self.clear_warning("start-residual")
        return est

    def _dvl_start_velocity(self, C_nb, s_heading, aids) -> tuple[NDArray, float]:
        """A still start (0, 0.1 m/s), or the declared drift with the same sigma (its own uncertainty,
        :data:`DRIFT_SIGMA_MPS`, is constant and unobservable: it is added to the final sigmas)."""
        if self._v_ref_n is None:
            return super()._dvl_start_velocity(C_nb, s_heading, aids)
        return self._v_ref_n.copy(), 0.1

    def _still_speed(self) -> float:
        """The filter's speed (m/s) relative to the still vehicle's velocity (zero, or the declared drift)."""
        v = self.filter.sd.v_n
        return float(np.linalg.norm(v if self._v_ref_n is None else v - self._v_ref_n))

    def _apply_zupt(self, te, w: Window, aids) -> None:
        """The zero-velocity and zero-rate updates of a still window, relative to the declared drift when there
        is one (its transport rate in the zero-rate update, Eq. 18-21); a window in which the filter's own speed
        exceeds :data:`ZUPT_SPEED_MPS` gets none (:meth:`_fast_still`)."""
        f = self.filter
        if _aids_say_moving(w, aids) or _dvl_says_moving(w, aids):
            f.hold_linearization(False)
            return
        speed = self._still_speed()
        if speed > ZUPT_SPEED_MPS:
            f.hold_linearization(False)
            self._fast_still(te, w, speed)
            return
        # the window's gyro noise also drove the attitude: its ZARU variance is doubled (not counted twice)
        ok = f.update_stack([meas.zero_velocity(f, self.options.zupt_sigma_mps, self._v_ref_n),
                             meas.zero_rate(f, w.omega_b, 2.0 * w.omega_var, self._v_ref_n)], joint=True)
        if all(ok):
            self._still_ok(te)
        # a still body: the sensor error couplings keep the attitude of the stretch's first still window
        f.hold_linearization(all(ok))

    def _still_ok(self, te: float) -> None:
        """A still update taken at ``te``: the filter is where the still vehicle is (the restart's position)."""
        f = self.filter
        self._aid_ok_t["zero-velocity"] = te
        self._fast_run_s = 0.0
        sd = f.sd
        self._still_at = (te, sd.lat_rad, sd.lon_rad, sd.h_m, np.sqrt(np.diag(f.P)[f.layout["pos"]]))

    def _fast_still(self, te: float, w: Window, speed: float) -> None:
        """An IMU-still window in which the filter moves at ``speed`` (m/s): counted for the verdict, and
        :data:`STILL_RESTART_S` of them in a row restart the filter (:meth:`_restart_still`)."""
        if not math.isfinite(self._fast_still_t):
            self._fast_still_t = w.t_start_s
        self._fast_still_s += w.T
        self._fast_still_mps = max(self._fast_still_mps, speed)
        self._fast_run_s += w.T
        if self.restarts_still and self._fast_run_s >= STILL_RESTART_S - 1e-9:
            self._restart_still(te, w, speed)

    def _restart_still(self, te: float, w: Window, speed: float) -> None:
        """Restart the filter from the still vehicle after its velocity diverged (a lock-out of the still
        updates): the velocity of the still vehicle (zero or the declared drift), 0.5 m/s; the position where
        the filter was last still (:meth:`_still_ok`) plus the drift since, its sigma then plus
        :data:`DRIFT_SIGMA_MPS` (or the zero-velocity sigma) times the time since (without a still epoch: kept,
        its sigma grown by the speed times the time since the start); roll and pitch levelled from the window's
        mean specific force (Eq. 2-4) at the start prior's tilt sigma (:data:`PRIOR_INFLATION` times the
        accelerometer's), the heading kept; the gyro bias sigma at least its prior (it took the divergence).
        One warning counts the restarts."""
        f = self.filter
        sd = f.sd
        self._fast_run_s = 0.0
        v_ref = np.zeros(3) if self._v_ref_n is None else self._v_ref_n
        dx = np.zeros(9)
        dx[3:6] = sd.v_n - v_ref
        R_N, R_E = (float(x) for x in radii(sd.lat_rad))
        if self._still_at is not None:
            t0, lat0, lon0, h0, s0 = self._still_at
            dt = max(te - t0, 0.0)
            lat_x = lat0 + v_ref[0] * dt / (R_N + h0)
            lon_x = lon0 - v_ref[1] * dt / ((R_E + h0) * math.cos(lat0))
            dx[0] = (sd.lat_rad - lat_x) * (R_N + sd.h_m)
            dx[1] = -(sd.lon_rad - lon_x) * (R_E + sd.h_m) * math.cos(sd.lat_rad)
            dx[2] = sd.h_m - (h0 + v_ref[2] * dt)
            s_v = DRIFT_SIGMA_MPS if self._v_ref_n is not None else self.options.zupt_sigma_mps
            s_pos = np.sqrt(s0**2 + (s_v * dt) ** 2)
        else:
            p = f.layout["pos"]
            s_pos = np.sqrt(np.diag(f.P)[p] + (speed * max(te - self._start_t, 0.0)) ** 2)
        C = sd.C_nb
        roll, pitch = level_from_f(w.f_b)
        _, _, heading = dcm_to_euler(C)
        dx[6:9] = dcm_to_rotvec(euler_to_dcm(roll, pitch, float(heading)) @ C.T)
        e = self.ctx.imu_errors
        s_lev = _level_sigma(e, max(w.T, 1e-3), self.g)
        s_tilt = max(PRIOR_INFLATION * s_lev, math.radians(0.5))
        s_head = float(np.sqrt(f.P[f.layout["att"], f.layout["att"]][2, 2]))
        f.reinitialise(dx, {"pos": s_pos, "vel": REINIT_VELOCITY_SIGMA_MPS, "att": [s_tilt, s_tilt, s_head],
                            "bg": [max(e.gyro_bias_total_rps, 1e-9)] * 2 + [0.0]}, None)
        self._still_restarts += 1
        if self._still_restarts == 1:
            self._still_restart_first = (te, speed)
        t1, v1 = self._still_restart_first
        self.warn("still-restart", f"filter re-initialised from the still vehicle {self._still_restarts} time(s) from "
                  f"t={t1:.0f} s: its velocity had diverged ({v1:.2g} m/s in IMU-still windows)", invalid=True)

    def _coarse_stage(self, t, a, u, aids, windows) -> None:
        if not math.isfinite(self._t_first):
            self._t_first = float(t[0]) - 1.0 / self.ctx.imu_rate_hz
        self._pre_motion.add(_Block(t, a, u), aids)
        super()._coarse_stage(t, a, u, aids, windows)
        if self.filter is not None and self._v_ref_n is not None and not self._drift_placed:
            # the filter starts at the site, where the data began: a drifting vehicle is a drift times the
            # coarse stage further on (correct() removes an error, estimate minus truth: minus the displacement)
            self._drift_placed = True
            dx = np.zeros(self.filter.n)
            dx[self.filter.layout["pos"]] = -self._v_ref_n * (self._start_t - self._t_first)
            self.filter.correct(dx)

    def estimate(self) -> Estimate:
        """The estimate with the verdict on the static assumption: the motion measured before the filter
        started (:func:`~alignlab.estimator.alignment.motion.judge_static`: a rotation, a specific-force
        scatter or a speed beyond their allowances warns, beyond the thresholds invalidates; the scatter's
        tilt enters the levelled roll and pitch sigma while the filter has not started) and the inner coarse
        method's own warnings (motion, cannot find North), under ``coarse-<cause>``."""
        est = super().estimate()
        if self.filter is None and self._coarse is not None and not self._moved and "given" not in self.sources:
            # the level's sigma from the coarse method's too (its floors, the motion its fit leaves): the mean
            # specific force of an ideal IMU has none, and a hull's wave tilt is not nothing (member 996)
            ce = self._coarse_estimate()
            for k in ("roll_sigma_rad", "pitch_sigma_rad"):
                if math.isfinite(getattr(ce, k)):
                    setattr(est, k, max(getattr(est, k), getattr(ce, k)))
        tilt = judge_static(self, self._pre_motion.motion(), self.g)
        if self.filter is None and tilt > 0:
            est.roll_sigma_rad = math.hypot(est.roll_sigma_rad, tilt)
            est.pitch_sigma_rad = math.hypot(est.pitch_sigma_rad, tilt)
        self._pass_coarse_notes()
        if self.filter is not None:
            self._static_verdict(est)
        return est

    def _static_verdict(self, est: Estimate) -> None:
        """The filter's verdict on the still-vehicle model, and the declared drift's uncertainty in the sigmas.

        * the last :data:`STATIC_LOCKOUT_WINDOWS` or more static windows refused in a row: a lock-out of the
          static updates (the filter's attitude or velocity left its covariance, or the vehicle is not still
          to the sensors' noise), invalid;
        * :data:`STILL_FAST_S` or more of IMU-still windows with the filter's speed over
          :data:`ZUPT_SPEED_MPS` (static-fine): the vehicle travelled, or the filter diverged and stopped its
          zero-velocity updates; invalid either way;
        * a declared drift: its one-sigma :data:`DRIFT_SIGMA_MPS` per horizontal axis times the time since the
          start in the position sigma, and its Eq. 18-21 heading error in the heading sigma."""
        f = self.filter
        n = f.refused_in_a_row("zupt")
        if n >= STATIC_LOCKOUT_WINDOWS:
            self.warn("static-refused", f"last {n} static windows refused in a row (zero-velocity and zero-rate "
                      "updates): the filter and the still-vehicle model disagree (a lock-out), its sigma is not "
                      "its error's", invalid=True)
        else:
            self.clear_warning("static-refused")
        if self._fast_still_s >= STILL_FAST_S - 1e-9:
            self.warn("static-speed", f"filter speed up to {self._fast_still_mps:.2g} m/s over "
                      f"{self._fast_still_s:.0f} s of IMU-still windows from t={self._fast_still_t:.0f} s: the "
                      "vehicle travelled (a static method needs it still) or the filter diverged; no "
                      "zero-velocity update there", invalid=True)
        if self._v_ref_n is not None and est.position_sigma_m is not None:
            elapsed = max(est.t_s - self._t_first, 0.0)
            est.position_sigma_m = math.hypot(est.position_sigma_m, math.sqrt(2.0) * DRIFT_SIGMA_MPS * elapsed)
            est.heading_sigma_rad = math.hypot(est.heading_sigma_rad, transport_heading_rad(self.ctx, DRIFT_SIGMA_MPS))

    def _pass_coarse_notes(self) -> None:
        c = self._coarse
        if c is None:
            return
        if self.filter is None and not self._moved:
            c.estimate()  # its verdict on the data it has (the estimate itself is not used here)
        heading_used = self._heading_source == "gyrocompass" or (self.filter is None and "given" not in self.sources)
        keep = {k: v for k, v in c.notes.items() if heading_used or k in self.COARSE_MOTION_CAUSES}
        for k in [k for k in self.notes if k.startswith("coarse-") and k[7:] not in keep]:
            self.clear_warning(k)
        for k, (msg, inv) in keep.items():
            self.warn(f"coarse-{k}", msg, invalid=inv)


@register
class MultiPosition(StaticFine):
    """``multi-position``: static periods at different headings separated by in-place rotations
    (``rotate`` manoeuvres); the filter's bias states separate the East gyro bias from the heading
    (Eq. 5, Eq. 17), so the heading follows the bias instability rather than the repeatability.

    The first position's samples are not lost to the coarse stage: they are kept while the
    vehicle is still, and once the gyrocompass gives the start heading the filter starts at the
    first of them and replays them (ZUPT and ZARU windows included).  With equal weights on the
    two positions (the constant bias cancels only so), the ARW term is
    ``ARW sqrt(1/T1 + 1/T2) / (2 Omega cos L)`` (Eq. 39 per position): dropping the ``coarse_s``
    (30 s) of a 100 s first hold raised it by 13 % (paper scenario, 280 s first hold: 3 %).
    The start prior is still the inflated coarse sigma, so counting the replayed samples twice
    weighs 1/25 of them (``PRIOR_INFLATION``).
    """

    name = "multi-position"
    #: the IMU's declared gyro scale factor as states (as gnss-odometer): a rotation by Theta reads as Theta (1 + s),
    #: a heading error s Theta that the zero-rate updates after it cannot tell from the heading (population seed 1
    #: member 1419: a consumer IMU, 1 % of scale factor, 180 deg rotate: 2.5 deg off at a 0.63 deg sigma)
    gyro_scale_factor_states = True
    #: s of stillness (no motion, no refused update) before a static window is used (:meth:`_apply_zupt`)
    SETTLE_S = 3.0
    restarts_still = True

    @classmethod
    def check(cls, ctx: AlignmentContext) -> None:
        super().check(ctx)
        if "rotate" not in ctx.manoeuvres:
            raise ConfigError("strategy.method = 'multi-position' needs a rotate manoeuvre between static "
                              "periods, e.g. [[manoeuvre]] rotate = { by_deg = 180 }; the scenario has "
                              f"{', '.join(ctx.manoeuvres) or 'no manoeuvres'}", key="manoeuvre")

    def __init__(self, ctx: AlignmentContext) -> None:
        super().__init__(ctx)
        #: still blocks of the coarse stage, (t, dtheta, dv, aids, windows), to replay through the filter;
        #: None once the vehicle moved before the filter started (nothing to replay then)
        self._replay: list[tuple] | None = []
        self._last_motion_t = -math.inf
        self._motion_t: list[float] = []
        #: heading (rad) at the last accepted static update, and whether the vehicle moved since
        self._static_heading: float | None = None
        self._rotated = False
        #: end of the latest still window whose rate exceeds what the gyro errors explain (a rotation the static
        #: test passes: a steady one)
        self._rate_moving_t = -math.inf

    def _rate_still(self, w: Window) -> bool:
        """The window's mean rate is within what the Earth rate, the gyro bias (3 sigma), its noise over the window
        (5 sigma) and a hull's or a suspension's rocking (0.02 rad/s, the static test's floor) explain: a steady
        rotation, which the static test passes (no change between windows), is not."""
        e = self.ctx.imu_errors
        allowed = (OMEGA_IE + 3.0 * e.gyro_bias_total_rps + 5.0 * e.gyro_arw_rpss / math.sqrt(max(w.T, 1e-9))
                   + StaticDetector.W_FLOOR)
        return float(np.linalg.norm(w.omega_b)) <= allowed

    def _coarse_stage(self, t, a, u, aids, windows) -> None:
        if self._replay is not None:
            moving_now = any(not w.static or _aids_say_moving(w, aids) for w in windows)
            if self._coarse is None or self._moved or moving_now:
                self._replay = None
            else:
                self._replay.append((t, a, u, aids, windows))
        super()._coarse_stage(t, a, u, aids, windows)
        if self.filter is not None and self._replay:
            blocks, self._replay = self._replay, None
            # only a gyrocompass start goes back to the first kept sample (_lev_t_end); another
            # heading source starts the filter at the block end, after the kept samples
            if self._heading_source == "gyrocompass":
                for blk in blocks:
                    self._fine_stage(*blk)

    def _lev_t_end(self) -> float:
        """Filter start time: just before the first kept still sample (replayed), else the block end."""
        if self._replay and self._heading_source == "gyrocompass":
            return float(self._replay[0][0][0]) - 1.0 / self.ctx.imu_rate_hz
        return super()._lev_t_end()

    def _fine_stage(self, t, a, u, aids, windows) -> None:
        # end times of the moving windows: this block's, and the latest of the blocks before
        # (a block can be all motion and have no still window to see it)
        self._motion_t = [max(self._motion_t, default=-math.inf)] + [w.t_s for w in windows if not w.static]
        super()._fine_stage(t, a, u, aids, windows)

    def _heading_rad(self) -> float:
        return float(dcm_to_euler(self.filter.sd.C_nb)[2])

    def _rotation_consider(self) -> None:
        """Add to the attitude covariance the error that the unmodelled gyro scale factor and
        misalignment leave after a rotation of ``Theta`` since the last static update, when
        ``strategy.gyro_scale_factor_ppm`` is given (``k``, ppm = urad per rad, standing for both;
        a navigation-grade IMU has 50 ppm and 0.05 mrad): one sigma ``k Theta`` per axis.  About Up
        it is the scale factor, ``s Theta`` (not when the filter estimates it,
        ``estimate_scale_factors``); about North and West the misalignment of the horizontal gyros
        to the rotation axis (Eq. 1 leaves it out), whose leak rotates with the body and integrates
        to ``2 m sin(Theta / 2)`` (the chord), bounded by ``k Theta``.  Without it a 0.05 mrad
        misalignment left the filter with a 0.1 mrad tilt it thought known to 0.01 mrad: after
        the rotate of the paper scenario its zero-velocity updates were refused for good in 2 of
        150 draws (heading errors 0.26 and 0.31 deg).  Without ``gyro_scale_factor_ppm`` the
        filter is left as it is (an IMU without those errors, e.g. ``car-multi-position``)."""
        f = self.filter
        ppm = self.options.gyro_scale_factor_ppm
        theta = abs(_wrap(self._heading_rad() - self._static_heading))
        self._static_heading = self._heading_rad()
        if ppm is None:
            return
        var = (float(ppm) * 1e-6 * theta) ** 2
        f.flush()
        a = f.layout["att"]
        add = np.array([var, var, 0.0 if "sg" in f.layout else var])
        f.P[a, a] += np.diag(add)

    def _apply_zupt(self, te, w: Window, aids) -> None:
        """Zero-velocity and zero-rate updates only once the vehicle has settled: no motion
        (a moving window, a filter speed above 0.5 m/s, an aid that sees motion, a zero-rate
        update refused by the gate) within :attr:`SETTLE_S` before the window.  The first still
        window after a motion first adds the rotation's unmodelled errors (:meth:`_rotation_consider`).

        After a rotate the car creeps into its final heading and its body bounces on the
        springs when the brakes lock; the static test's floors (made for an idling engine)
        pass both.  The gate refuses most of those windows but not all: in the paper
        scenario the windows at 296.0 s (creep, 6e-4 rad/s about Up) and 310.0-311.5 s
        (bounce, 2e-5 to 2e-4 rad/s about the horizontal axes, 20 to 200 times the zero-rate
        noise) were used, and their real rotation went into the gyro bias and the heading
        (Eq. 13: a horizontal rate error over Omega cos L).
        """
        f = self.filter
        if self._static_heading is None:
            self._static_heading = self._heading_rad()
        moved = [x for x in self._motion_t if x <= w.t_start_s + 1e-9]
        if moved and max(moved) > self._last_motion_t:
            self._last_motion_t = max(moved)
            self._rotated = True
        if not self._rate_still(w):
            self._rate_moving_t = w.t_s
        if _aids_say_moving(w, aids):
            self._last_motion_t = te
            self._rotated = True
            return
        if self._still_speed() > ZUPT_SPEED_MPS:
            # the IMU still (no moving window, the rate within the gyro's errors) for longer than the settling time
            # and the filter moving: the vehicle ends a rotation still, so its velocity diverged in the rotation (a
            # consumer gyro).  Skipped for good, the zero-velocity updates never came back (a lock-out: population
            # seed 1 members 1591, 413, 1875 ended 30-220 m/s off, valid); offered alone to the gate, one is
            # accepted when the filter's covariance covers its velocity error (a consumer car after its U-turn,
            # members 27, 164: the attitude within 3 sigma), refused when it does not (member 1591: roll and
            # pitch 9-11 sigma), and the run of refusals makes the result invalid (:meth:`_static_verdict`).
            # Counting every such window for the verdict instead, without the offer, left 51 of the population's
            # 188 multi-position members valid (all within 3 sigma, roll NRMS 0.72: 42 honest results called
            # invalid), against 79 with it (heading 96.2 % within 3 sigma; members 472, 890, 621 at 3.1-3.6 sigma)
            still_since = max(max(self._motion_t, default=-math.inf), self._rate_moving_t, self._start_t)
            if w.t_start_s - still_since >= self.SETTLE_S - 1e-9:
                speed = self._still_speed()
                if f.update(*meas.zero_velocity(f, self.options.zupt_sigma_mps, self._v_ref_n)):
                    self._still_ok(te)
                else:
                    self._fast_still(te, w, speed)
            self._last_motion_t = te
            self._rotated = True
            return
        if self._rotated:
            self._rotation_consider()
            self._rotated = False
        if w.t_start_s < self._last_motion_t + self.SETTLE_S - 1e-9:
            return
        n_rej = len(f.rejections)
        super()._apply_zupt(te, w, aids)
        # a zero-rate update refused on its own (finite NIS) is a body rotation; a refused velocity
        # update is not (after a rotate it can be the filter's own velocity error, which would lock out)
        if any(r.kind == "zaru" and math.isfinite(r.nis) for r in f.rejections[n_rej:]):
            self._last_motion_t = te
        elif len(f.rejections) == n_rej:
            self._static_heading = self._heading_rad()


@register
class GnssInMotion(_FineStrategy):
    """``gnss-inmotion``: the paper's acceleration measurement (Eq. 45-46): levelling, a heading
    (``initial_heading_deg`` or the GNSS track once moving), then the filter with GNSS position
    (lever arm) and velocity, and zero-velocity updates while static."""

    name = "gnss-inmotion"
    requires = ("gnss",)
    heading_sources = ("given", "track")
    aids_used = ("gnss",)
    gyro_misalignment_states = True
    # the IMU's declared gyro scale factor as states, as gnss-odometer and auto: a turn of angle A reads as
    # A (1 + s); without them the 330 deg of turns of population seed 1 member 1514 (navigation quadrotor,
    # 50 ppm) left the heading 0.05 deg off at a 0.006 deg sigma (-8.1 sigma; with them 0.000 +- 0.009)
    gyro_scale_factor_states = True


@register
class GnssOdometer(GnssInMotion):
    """``gnss-odometer``: the paper's speed measurement (Eq. 47-49): as ``gnss-inmotion`` plus the
    odometer forward speed (scale factor state) and the car's non-holonomic constraints."""

    name = "gnss-odometer"
    requires = ("gnss", "odometer")
    aids_used = ("gnss", "odometer")
    nonholonomic = True
    vehicle_frame_states = True
    adapt_odometer_noise = True
    gyro_scale_factor_states = True
    # the antenna's lever-arm velocity from the body rate at the fix: the last interval's mean lags by 0.05 s,
    # which at a turn's start and end (the yaw rate changing by ~0.35 rad/s within ~0.3 s, an estimate) is of
    # order 0.05 m/s at a roof antenna against RTK's 0.02 m/s: 14 of population seed 1's 70 gnss-odometer
    # members were flagged for the GNSS velocity's NIS (2-3 times its expectation over 50 fixes), in turns
    lever_rate_now = True


@register
class Auto(_FineStrategy):
    """``auto``: every sensor of the scenario; the heading from the first source available of
    ``initial_heading_deg``, dual antenna, gyrocompass, magnetometer, GNSS track."""

    name = "auto"
    heading_sources = ("given", "dual_antenna", "gyrocompass", "magnetometer", "track")
    aids_used = ("gnss", "odometer", "dual_antenna", "magnetometer", "dvl")
    gyro_misalignment_states = True
    vehicle_frame_states = True     # with an odometer: the car's body-to-road pitch and wheel slip, as gnss-odometer
    adapt_odometer_noise = True
    # as gnss-odometer: the IMU's declared gyro scale factor as states and the antenna's lever-arm velocity from the
    # rate at the fix (population seed 1 member 279, a car turning with an odometer: 4.6 sigma in heading without)
    gyro_scale_factor_states = True
    lever_rate_now = True

    def __init__(self, ctx: AlignmentContext) -> None:
        super().__init__(ctx)
        self.nonholonomic = "odometer" in ctx.sensors
        self._mag_ref_heading: float | None = None  # rad: the heading at the last turn step of ``mb``

    def _apply_magnetometer(self, te, m, i) -> None:
        """The magnetic update, after the azimuth bias's random walk in the heading (:data:`MAG_TURN_Q`)."""
        f = self.filter
        if "mb" in f.layout:
            h = float(dcm_to_euler(f.sd.C_nb)[2])
            if self._mag_ref_heading is None:
                self._mag_ref_heading = h
            d = abs(_wrap(h - self._mag_ref_heading))
            if d >= math.radians(MAG_TURN_STEP_DEG):
                a2 = (float(m.error_sigma_nt) / float(m.field_horizontal_nt)) ** 2
                f.flush()
                k = f.layout["mb"]
                f.P[k, k] += MAG_TURN_Q * a2 * d
                self._mag_ref_heading = h
        super()._apply_magnetometer(te, m, i)
