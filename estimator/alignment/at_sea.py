"""Alignment at sea: a velocity-aided coarse stage on a moving, rolling vessel, then the filter.

``gnss-at-sea`` aligns an INS on a floating hull, underway or drifting, with no still period
and no zero-velocity update (a floating hull never stands still).

Coarse stage (velocity-aided inertial-frame / optimisation-based alignment: Wu and Pan,
"Velocity/position integration formula", IEEE TAES 49(2), 2013; Silson, "Coarse alignment of
a ship's strapdown inertial attitude reference system using velocity loci", IEEE TIM 60(6),
2011).  The attitude is split as ``C_nb(t) = C_n(t)n0 C_n0b0 C_b0b(t)``: ``C_b0b`` from the
gyros (the body frame at the start, fixed in inertial space), ``C_n(t)n0`` the Earth's rotation
of the navigation frame, and the constant ``C_n0b0`` solved from vector pairs.  Integrating the
velocity equation ``C_nb f = dv/dt + 2 omega_ie x v - g`` in the inertial frames:

* body side ``alpha(t) = int C_b0b f dt`` (the IMU), plus the GNSS lever arm
  ``C_b0b(t) (omega_b(t) x l) - omega_b(0) x l`` (the antenna on the mast moves with the roll);
* navigation side ``beta(t) = C_n0n(t) v(t) - v(0) + int C_n0n (omega_ie x v) dt - int C_n0n g dt``
  with ``v`` the GNSS velocity (the wave orbital accelerations are in both sides and cancel) and
  ``C_n0n`` integrated at ``omega_ie + omega_en`` (the transport rate of a vessel underway: without
  it a 10 kn course carries Eq. 21's ``v / (R Omega cos L)``, 0.9 deg, into the heading);

so that ``beta_k = C_n0b0 alpha_k`` at every GNSS epoch k; ``C_n0b0`` is the least-squares
(Wahba) rotation, by the singular value decomposition of ``sum beta_k alpha_k^T``.  The heading
is observed through the Earth's rotation of gravity in [n0] (as the inertial-frame gyrocompass,
Eq. 22-29), whatever the vessel's motion; its sigma: the gyro bias ``eps / (Omega cos L)``, the ARW
averaged over the window, the levelling coupling ``tan L`` times the tilt sigma and the GNSS
velocity noise against the East drift of gravity ``g Omega cos L T^2 / 2``.

Fine stage: the error-state filter of the fine strategies (GNSS position and velocity with the
lever arm; dual-antenna heading updates when ``[dual_antenna]`` is fitted, the heading between
fixes propagated by the gyros), started at the end of the coarse stage without a still period,
zero-velocity updates off, its covariance (and the rate its lever-arm terms use) at the IMU rate
unless ``covariance_rate_hz`` is given.  With a dual antenna the filter starts as soon as the tilt has
converged (``at_sea_level_s``), from the antennas' heading.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from alignlab.estimator.alignment.fine import MAX_START_HEADING_SIGMA_DEG, PRIOR_INFLATION, FineOptions, _FineStrategy
from alignlab.estimator.alignment.motion import HEADING_INVALID_RAD
from alignlab.estimator.alignment.strategies import AlignmentContext, Estimate, register
from alignlab.estimator.nav.kernels import inertial_integrals_kernel
from alignlab.models.earth import OMEGA_IE, earth_rate_n, normal_gravity, transport_rate_n
from alignlab.models.rotations import dcm_to_euler, euler_to_dcm, rotvec_to_dcm, skew

_NAN = float("nan")
#: s -- the longest coarse stage whose data are stored for the backtracking start (memory: ~60 MB at 100 Hz)
MAX_STORED_S = 1800.0


class VelocityAidedCoarse:
    """The coarse stage (module docstring): feed IMU blocks and GNSS blocks, read :meth:`attitude`."""

    def __init__(self, ctx: AlignmentContext) -> None:
        self.ctx = ctx
        self.g = float(normal_gravity(ctx.lat_rad, ctx.h_m))
        self.w_n = earth_rate_n(ctx.lat_rad)
        self._dt0 = 1.0 / ctx.imu_rate_hz
        self._C = np.eye(3)
        self._V = np.zeros(3)
        self._P = np.zeros(3)
        self._prev = np.zeros(6)
        self._t_imu = _NAN
        self._t0 = _NAN                 # the first GNSS epoch used: tau = 0
        self._alpha0 = None
        self._v0 = None
        self._last = None               # (tau, C_n0n v x, C_n0n g) of the previous epoch for the trapezoids
        self._int = np.zeros(3)         # int C_n0n (omega_ie x v - g) dt
        self._B = np.zeros((3, 3))
        self._C_n0n = np.eye(3)         # the navigation frame at the last epoch, in [n0]
        self._w_in = earth_rate_n(ctx.lat_rad)
        self._v_prev = np.zeros(3)
        self._tau_last = _NAN
        self.n_epochs = 0
        self.sigma_v = 0.05
        self.C_b0b = np.eye(3)
        self.C_b0b_first = np.eye(3)    # the body at the first GNSS epoch used (tau = 0), in [b0]
        self.t_s = _NAN
        # the sensitivity of the pairs to the IMU errors a rotation modulates (:meth:`rotation_sensitivity`):
        # running integrals from the IMU start, ``int C_b0b dt`` (accelerometer bias), ``Theta`` (3, 9) =
        # ``int C_b0b[:, i] w_b[j] dt`` (the attitude error of C_b0b per gyro error matrix element E_ij) and
        # ``int -[f_b0 x] Theta dt`` (its velocity error), their values at the first epoch, and the running sums
        # of the Wahba fit linearised on the navigation side (free of the IMU errors): ``sum [b x]^T [b x]`` and
        # ``sum_k ([b_k x]^T)[:, a] S_k[c, :]`` (3, 3, 3, 12), contracted with ``C_n0b0`` when read
        self._G = np.zeros((3, 3))
        self._Th = np.zeros((3, 9))
        self._Ga = np.zeros((3, 9))
        self._S0 = None
        self._Mn = np.zeros((3, 3))
        self._Tn = np.zeros((3, 3, 3, 12))

    def process(self, t, a, u, gnss) -> None:
        """One IMU block (increments at times ``t``) and the GNSS block of the same window (or None)."""
        m = len(t)
        if not m:
            return
        if not math.isfinite(self._t_imu):
            self._t_imu = float(t[0]) - self._dt0
        dt = np.diff(np.concatenate([[self._t_imu], t]))
        Cs, Vs, Ps = np.empty((m, 3, 3)), np.empty((m, 3)), np.empty((m, 3))
        inertial_integrals_kernel(a, u, dt, self._C, self._prev, self._V, self._P, Cs, Vs, Ps)
        self._t_imu = float(t[-1])
        self.C_b0b = Cs[-1].copy()
        self.t_s = float(t[-1])
        # the error integrals at each increment's end (block cumulative sums from the running values)
        G = self._G + np.cumsum(Cs * dt[:, None, None], axis=0)
        Th = self._Th + np.cumsum((Cs[:, :, :, None] * a[:, None, None, :]).reshape(m, 3, 9), axis=0)
        dv_b0 = np.einsum("kij,kj->ki", Cs, u)
        Ga = self._Ga - np.cumsum(np.cross(dv_b0[:, None, :], Th.transpose(0, 2, 1)).transpose(0, 2, 1), axis=0)
        self._G, self._Th, self._Ga = G[-1].copy(), Th[-1].copy(), Ga[-1].copy()
        if gnss is None or not len(gnss.t_s):
            return
        lever = np.asarray(gnss.lever_arm_b, float)
        self.sigma_v = float(gnss.velocity_sigma_mps)
        for i in np.nonzero(gnss.valid)[0]:
            te = float(gnss.t_s[i])
            k = int(np.searchsorted(t, te - 1e-9))
            if k >= m or abs(float(t[k]) - te) > 2 * self._dt0:
                continue
            w_b = a[k] / max(float(dt[k]), 1e-9)
            alpha = Vs[k] + Cs[k] @ np.cross(w_b, lever)
            v = np.asarray(gnss.v_n[i], float)
            if not math.isfinite(self._t0):
                self._t0, self._alpha0, self._v0, self._v_prev = te, alpha, v, v
                self.C_b0b_first = Cs[k].copy()
                self._S0 = (G[k].copy(), Ga[k].copy())
                self._last = (0.0, np.cross(self.w_n, v), np.array([0.0, 0.0, -self.g]))
                continue
            tau = te - self._t0
            t_prev, c_prev, g_prev = self._last
            # the navigation frame turns in [n0] at omega_ie + omega_en (the transport rate: a vessel
            # underway carries its local vertical round the Earth, Eq. 21's v / (R Omega cos L) otherwise)
            lat = float(gnss.lat_rad[i])
            w_in = earth_rate_n(lat) + transport_rate_n(lat, float(gnss.h_m[i]), 0.5 * (v + self._v_prev))
            self._C_n0n = self._C_n0n @ rotvec_to_dcm(w_in * (tau - t_prev))
            self._w_in = w_in
            self._v_prev = v
            C_n0n = self._C_n0n
            f_cor = C_n0n @ np.cross(earth_rate_n(lat), v)
            f_g = C_n0n @ np.array([0.0, 0.0, -self.g])
            self._int += 0.5 * (tau - t_prev) * ((f_cor + c_prev) - (f_g + g_prev))
            self._last = (tau, f_cor, f_g)
            self._tau_last = te
            beta = C_n0n @ v - self._v0 + self._int
            self._B += np.outer(beta, alpha - self._alpha0)
            self.n_epochs += 1
            bx = skew(beta)
            S = np.hstack([G[k] - self._S0[0] - tau * np.eye(3), Ga[k] - self._S0[1]])
            self._Mn += bx.T @ bx
            self._Tn += bx.T[:, :, None, None] * S[None, None, :, :]

    @property
    def duration_s(self) -> float:
        return self._last[0] if self._last is not None else 0.0

    @property
    def first_epoch_s(self) -> float:
        """s: the first GNSS epoch of the window (tau = 0, where [n0] is the navigation frame), nan before."""
        return self._t0

    def _C_n0b0(self) -> NDArray:
        """The Wahba rotation of the pairs so far (by the SVD of ``sum beta_k alpha_k^T``)."""
        U, _, Vt = np.linalg.svd(self._B)
        D = np.diag([1.0, 1.0, float(np.sign(np.linalg.det(U @ Vt)))])
        return U @ D @ Vt

    def attitude(self):
        """``C_nb`` at the end of the data (the Wahba solution), or None before 3 epochs."""
        if self.n_epochs < 3:
            return None
        C_n0n = self._C_n0n @ rotvec_to_dcm(self._w_in * (self.t_s - self._tau_last))   # to the block end
        return C_n0n.T @ self._C_n0b0() @ self.C_b0b

    def attitude_at_first_epoch(self):
        """``C_nb`` at :attr:`first_epoch_s` from the same solve (``[n] = [n0]`` there), or None before 3 epochs."""
        if self.n_epochs < 3:
            return None
        return self._C_n0b0() @ self.C_b0b_first

    def rotation_sensitivity(self) -> NDArray | None:
        """``J`` (3, 12): the attitude error at the end of the data, in [n] (rotation vector, NWU: North, West,
        Up), per unit of the IMU errors that a rotation of the body modulates: the accelerometer bias (m/s^2,
        body F, L, U; columns 0-2) and the gyro error matrix ``E`` (``w_meas = (I + E) w``; columns 3-11,
        ``E_ij`` row-major: the scale factors on the diagonal, the misalignments off it).  None before 3 epochs.

        A body that does not rotate sees a constant accelerometer bias as a constant tilt (the closed form's
        ``b_a / g`` and its ``tan L`` coupling into the heading): that part is left out here.  A rotation turns the
        bias with the body in [b0], and the gyro errors turn ``C_b0b``, so the pairs see a gravity that moves
        (after a 180 deg turn a 1 mg bias moves it by 2 mrad, against the Earth's 3.8 mrad in 100 s at 58 deg):
        ``delta alpha_k = S_k p`` with ``S_k = [int C_b0b dt - tau I, int -[f_b0 x] Theta dt]`` from the first
        epoch.  The Wahba fit linearised (``beta_k = C alpha_k``, the error ``C <- (I + [phi x]) C``) gives
        ``phi = (sum [b_k x]^T [b_k x])^-1 sum [b_k x]^T C S_k p`` in [n0], turned into [n] at the end: on the
        navigation side ``beta_k``, whose part across the vertical (the Earth's turn of gravity, what finds North)
        holds no IMU error; on the body side the errors of a tactical IMU in 100 s are as large as that part
        and made the sensitivity scatter by a factor of 2 from draw to draw.
        Population seed 1 members 462 and 1464 (a boat turning 2 x 180 deg or 2 x 270 deg on a tactical IMU
        in its coarse stage): 55 and -21 deg off at 12 and 7 deg sigmas (4.6 and 3.1 sigma) without it
        (``tests/estimator/test_at_sea_rotation.py``)."""
        if self.n_epochs < 3:
            return None
        N = np.einsum("iacj,ac->ij", self._Tn, self._C_n0b0())
        try:
            X = np.linalg.solve(self._Mn, N)
        except np.linalg.LinAlgError:
            return None
        C_n0n = self._C_n0n @ rotvec_to_dcm(self._w_in * (self.t_s - self._tau_last))
        J = C_n0n.T @ X
        return J if np.all(np.isfinite(J)) else None

    def sigmas(self) -> tuple[float, float]:
        """(tilt, heading) one-sigma (rad) after the window (module docstring)."""
        e = self.ctx.imu_errors
        T = max(self.duration_s, 1e-3)
        # the gyros carry the body frame over the window (C_b0b): a bias eps turns it by eps t, the Wahba fit
        # takes out the mean (eps T / 2), the end keeps the rest; the ARW's random walk over T with it.
        # Without them an industrial IMU ended a 200 s window 3 deg off in roll at a 0.13 deg sigma
        # (population seed 1 member 151)
        tilt = math.sqrt((e.accel_bias_total_mps2 / self.g) ** 2 + (self.sigma_v / (self.g * T)) ** 2
                         + e.accel_misalignment_rad**2 + (0.5 * e.gyro_bias_total_rps * T) ** 2
                         + e.gyro_arw_rpss**2 * T)
        wh = OMEGA_IE * math.cos(self.ctx.lat_rad)
        terms = [e.gyro_bias_total_rps / wh, e.gyro_arw_rpss / math.sqrt(T) / wh * math.sqrt(12.0),
                 abs(math.tan(self.ctx.lat_rad)) * tilt,
                 2.0 * self.sigma_v / (self.g * wh * T * T) * math.sqrt(12.0)]
        J = self.rotation_sensitivity()
        if J is not None:
            # its heading row only: the tilt rows hold the same turn of the frame as the coupling below, and the
            # constant bias's tilt the closed form has, so they are not added
            sd = np.concatenate([np.full(3, e.accel_bias_total_mps2),
                                 np.where(np.eye(3, dtype=bool), e.gyro_scale_factor, e.gyro_misalignment_rad).ravel()])
            terms.append(float(np.linalg.norm(J[2] * sd)))
        sh = math.sqrt(sum(x * x for x in terms))
        # a heading error is a rotation about the vertical of [n0], which the navigation frame's turn tilts by
        # |omega_in horizontal| (T / 2) from the vertical the fit levels on (the window's middle): it tilts the end
        # attitude by that angle times 2 sin(dpsi / 2) (population seed 1 member 1283, an ideal IMU on a calm
        # sea for 41 s: 65 deg off in heading at 25 deg, the pitch 0.051 deg off at a 0.007 deg sigma); for a
        # Gaussian dpsi of sigma s, E[(2 sin(dpsi / 2))^2] = 2 (1 - exp(-s^2 / 2))
        turn = float(np.linalg.norm(self._w_in[:2])) * 0.5 * T
        couple = turn * math.sqrt(2.0 * (1.0 - math.exp(-0.5 * sh * sh)))
        return math.hypot(tilt, couple), sh


class AtSeaOptions(FineOptions):
    """``[strategy]`` options of ``gnss-at-sea`` (besides those of the fine strategies)."""

    at_sea_coarse_s: float = Field(180.0, gt=0.0, description=(
        "s: the velocity-aided coarse stage before the filter starts (without a dual antenna)"))
    at_sea_level_s: float = Field(20.0, gt=0.0, description=(
        "s: the coarse stage before the filter starts from the dual antenna's heading"))
    at_sea_reprocess: bool = Field(True, description=(
        "when the coarse stage ends, start the filter at its first GNSS fix from the coarse solve's attitude "
        "there and run it over the stored IMU and GNSS data up to now (backtracking), so that the filter's "
        "heading holds the whole window's gyrocompassing, not only what follows the coarse stage"))


@register
class GnssAtSea(_FineStrategy):
    """``gnss-at-sea``: a vessel underway or drifting, with no still period: a velocity-aided inertial-frame coarse
    stage from the GNSS velocity (the heading from the Earth's rotation of gravity), then the filter with GNSS
    position and velocity and, where fitted, dual-antenna heading (see the module docstring)."""

    name = "gnss-at-sea"
    requires = ("gnss",)
    uses_earth_rate = True
    heading_sources = ("at_sea",)
    aids_used = ("gnss", "dual_antenna")
    gyro_misalignment_states = True
    lever_rate_now = True
    Options = AtSeaOptions
    options: AtSeaOptions

    @classmethod
    def possible_sources(cls, ctx: AlignmentContext) -> list[str]:
        return ["at_sea"] if "gnss" in ctx.sensors else []

    @classmethod
    def _source_hint(cls) -> str:
        return "needs [gnss]"

    @classmethod
    def still_updates(cls, zupt: bool | None, floating: bool) -> tuple[bool, bool]:
        return False, False                     # a floating hull never stands still

    def __init__(self, ctx: AlignmentContext) -> None:
        super().__init__(ctx)
        if "covariance_rate_hz" not in self.options.model_fields_set:
            # the lever-arm velocity of the mast antenna uses the filter's mean rate over a covariance
            # interval: at 10 Hz its 0.05 s lag on a rolling hull (10 m mast, 5 deg/s roll at a 7 s
            # period) is 0.04 m/s, twice an RTK velocity sigma; at the IMU rate it is gone
            self.options = self.options.model_copy(update={"covariance_rate_hz": ctx.imu_rate_hz})
        self.sea = VelocityAidedCoarse(ctx)
        #: the blocks of the coarse stage (t, a, u, aids, windows), for the filter's backtracking start
        self._stored: list[tuple] | None = [] if self.options.at_sea_reprocess else None
        self._online_t = _NAN

    def _coarse_stage(self, t, a, u, aids, windows) -> None:
        self._t_block_end = float(t[-1])
        if self._stored is not None:
            self._stored.append((t, a, u, aids, windows))
            if float(t[-1]) - float(self._stored[0][0][0]) > MAX_STORED_S:
                self._stored = None         # no North in this long: the filter starts as it comes, if ever
        self.sea.process(t, a, u, aids.get("gnss"))
        C = self.sea.attitude()
        if C is None:
            return
        tilt, sh = self.sea.sigmas()
        T = self.sea.duration_s
        g = aids.get("gnss")
        v = np.zeros(3)
        if g is not None and len(g.t_s):
            ok = np.nonzero(np.asarray(g.valid, bool) & np.all(np.isfinite(np.asarray(g.v_n, float)), axis=1))[0]
            if not len(ok):
                # no valid fix in this block (an outage): the start velocity would be NaN and the filter with it
                # (population seed 1 member 1786, an outage from 21 s: a NaN covariance, LinAlgError); wait
                return
            # the IMU's velocity: the antenna's last valid one less the lever arm's (the mast sweeps with the roll)
            w_b = a[-1] * self.ctx.imu_rate_hz
            v = np.asarray(g.v_n[int(ok[-1])], float) - C @ np.cross(w_b, np.asarray(g.lever_arm_b, float))
        # the last fix is up to a GNSS period old and the hull accelerates in the waves
        s_v = math.hypot(self.sea.sigma_v, 0.2)
        da = aids.get("dual_antenna") if "dual_antenna" in self.ctx.sensors else None
        if da is not None and T >= self.options.at_sea_level_s:
            roll, pitch, _ = (float(x) for x in dcm_to_euler(C))
            r = self._dual_antenna_heading(da, roll, pitch)
            if r is not None:
                self._heading_source = "dual_antenna"
                self._stored = None
                self._online_t = self._t_block_end
                self._start_filter(euler_to_dcm(roll, pitch, r[0]), r[1], max(tilt, math.radians(0.05)), v, s_v,
                                   aids)
                return
        if T >= self.options.at_sea_coarse_s and math.degrees(sh) < MAX_START_HEADING_SIGMA_DEG:
            self._heading_source = "at_sea"
            self._online_t = self._t_block_end
            if self._stored is not None and self._backtrack(sh, tilt):
                return
            self._start_filter(C, max(sh, math.radians(0.01)), max(tilt, math.radians(0.05)), v, s_v, aids)

    def _backtrack(self, s_heading: float, s_tilt: float) -> bool:
        """Start the filter at the coarse window's first GNSS fix and run it over the stored blocks to now.

        The coarse solve gives the attitude at its first epoch as well as at the end (``C_n0b0 C_b0b(t0)``,
        [n] = [n0] there); the filter starts there from the fix (less the mast lever arm turned by that
        attitude) and the antenna's velocity less the lever arm's, and processes the stored IMU increments and
        GNSS fixes that follow, as it would have in real time (Yan Gongmin et al., "SINS initial alignment
        based on backtracking", J. Chinese Inertial Technology 16(5), 2008: the "reverse/forward navigation"
        re-use of the stored alignment data).  The filter thus accumulates the Earth-rate tilt growth
        ``g Omega cos L dpsi t^2 / 2`` over the whole window, not over its part after the coarse stage.
        The start heading is only the linearisation point: the priors are the coarse sigmas inflated
        (:data:`PRIOR_INFLATION`), so that the filter does not count the same data twice (the coarse solve and
        the filter read the same fixes).  False (nothing done) when the first fix is no longer stored.
        """
        stored, self._stored = self._stored, None
        t0 = self.sea.first_epoch_s
        C0 = self.sea.attitude_at_first_epoch()
        if C0 is None or not math.isfinite(t0):
            return False
        j, i = self._first_fix(stored, t0)
        if j is None:
            return False
        t, a, _, aids, _ = stored[j]
        g = aids["gnss"]
        k = int(np.argmin(np.abs(t - t0)))
        dt = float(t[k] - t[k - 1]) if k > 0 else 1.0 / self.ctx.imu_rate_hz
        w_b = a[k] / max(dt, 1e-9)
        v0 = np.asarray(g.v_n[i], float) - C0 @ np.cross(w_b, np.asarray(g.lever_arm_b, float))
        last = self._last_gnss
        self._last_gnss = g
        sh = min(PRIOR_INFLATION * max(s_heading, math.radians(0.01)), math.radians(3 * MAX_START_HEADING_SIGMA_DEG))
        st = max(PRIOR_INFLATION * s_tilt, math.radians(0.05))
        self._start_filter(C0, sh, st, v0, math.hypot(self.sea.sigma_v, 0.2), aids, t0_s=float(t[k]), fix_index=i)
        self._last_gnss = last
        if self.filter is None:
            return False
        for t, a, u, aids, windows in stored[j:]:
            sel = t > self._start_t + 1e-9
            if np.any(sel):
                self._fine_stage(t[sel], a[sel], u[sel], aids, windows)
        return True

    def _start_filter(self, C_nb, s_heading, s_tilt, v_n, s_v, aids, **at) -> None:
        """Start the filter (the fine strategies' start) with the covariance of the start position.

        The IMU's start position is the antenna fix less the lever arm turned by the START attitude,
        ``p_0 = p_fix - C_nb l``, so its error holds the attitude error: ``dp_0 = n - [C l x] psi (- C dl)``
        (``z = dp + [C l x] psi + C dl`` is the position update's model).  Without that correlation the first
        fixes, which agree with the start by construction, read as a heading measurement through the lever
        arm: with RTK (0.02 m) and the ship's 42 m mast the heading sigma fell from 0.51 to 0.095 deg within
        5 s of the start while the coarse stage's 0.25 deg error stayed (heading NRMS 5.0 over 10 draws).
        """
        super()._start_filter(C_nb, s_heading, s_tilt, v_n, s_v, aids, **at)
        f, g = self.filter, self._last_gnss
        if f is None or g is None or not np.any(np.asarray(g.valid, bool)):
            return
        L, P = f.layout, f.P
        p, a = L["pos"], L["att"]
        S = skew(C_nb @ np.asarray(g.lever_arm_b, float))
        J = [(a, -S)]
        if "la" in L:
            J.append((L["la"], -np.asarray(C_nb, float)))
        # dp_0 = n + sum_j J_j dx_j over the states j it depends on (uncorrelated before): its covariance and
        # cross-covariances
        for j, Jj in J:
            for k, Jk in J:
                P[p, p] += Jj @ P[j, k] @ Jk.T
        for j, _ in J:
            P[p, j] = sum(Jk @ P[k, j] for k, Jk in J)
            P[j, p] = P[p, j].T

    @staticmethod
    def _first_fix(stored: list[tuple], t0: float) -> tuple[int | None, int]:
        """(stored block, fix index) of the valid GNSS fix at ``t0`` (s), or (None, 0)."""
        for j, blk in enumerate(stored):
            g = blk[3].get("gnss")
            if g is None or not len(g.t_s):
                continue
            hit = np.nonzero(np.asarray(g.valid, bool) & (np.abs(np.asarray(g.t_s, float) - t0) < 1e-9))[0]
            if len(hit):
                return j, int(hit[0])
        return None, 0

    def estimate(self) -> Estimate:
        if self.filter is not None:
            self.clear_warning("north")  # an early, short window's verdict: the filter started since
            est = super().estimate()
            # the filter's data start at filter_start_s; it came on line (the coarse stage's end) here
            est.extra["filter_online_s"] = self._online_t
            return est
        C = self.sea.attitude()
        if C is None:
            return Estimate(self._t, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN, extra={"phase": "coarse", "rejected": 0})
        roll, pitch, heading = (float(x) for x in dcm_to_euler(C))
        tilt, sh = self.sea.sigmas()
        if sh > HEADING_INVALID_RAD:
            # the Wahba solve finds roll, pitch and heading together: with no heading its tilt is the
            # best fit of a wrong frame too (population seed 1: three boats whose industrial or consumer
            # gyros could not find North, roll and pitch 6-23 sigma off)
            self.warn("north", f"cannot find North at sea: heading sigma {math.degrees(sh):.3g} deg after "
                      f"{self.sea.duration_s:.0f} s (gyro bias {math.degrees(self.ctx.imu_errors.gyro_bias_total_rps) * 3600:.3g}"
                      " deg/h); roll and pitch come from the same solve", invalid=True)
        else:
            self.clear_warning("north")
        return Estimate(self._t, roll, pitch, heading % (2 * math.pi), tilt, tilt, sh,
                        extra={"phase": "coarse", "rejected": 0})
