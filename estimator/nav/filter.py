"""The fine alignment filter: an error-state (indirect) extended Kalman filter
around the numba strapdown (:class:`~alignlab.estimator.nav.strapdown.Strapdown`).

The filter knows the inertial navigation and the IMU; it knows no aiding sensor.
Each measurement is built elsewhere (:mod:`alignlab.estimator.nav.measurements`:
one builder per aid returning ``(kind, z, H, R)``) and applied by the one gated
update, :meth:`InsFilter.update_stack`.

Error states (all *estimate minus truth*, the project's convention)
--------------------------------------------------------------------
========  ====  =================================================================
name      size  meaning
========  ====  =================================================================
``pos``   3     position error, local level NWU, m
``vel``   3     velocity error, NWU, m/s
``att``   3     attitude error ``psi`` (rad), defined by ``C_nb_est = (I - [psi x]) C_nb``
``bg``    3     gyro bias error, body FLU, rad/s
``ba``    3     accelerometer bias error, body FLU, m/s^2
``sg``    3     gyro scale factor error (optional)
``sa``    3     accelerometer scale factor error (optional)
``ma``    6     accelerometer misalignment error (optional): the off-diagonal elements of ``M`` in
                ``f_measured = (I + M) f`` (the axis misalignment and non-orthogonality), in the order
                FL, FU, LF, LU, UF, UL (:data:`MA_PAIRS`)
``mg``    6     gyro misalignment error (optional): likewise for ``w_measured = (I + M_g) w``; a turn
                of angle A about one body axis tilts the other two by ``m A``
========  ====  =================================================================

followed by the auxiliary blocks that measurement models carry (their names, sizes and
meaning are declared with the models, :data:`alignlab.estimator.nav.measurements.AUX_STATES`).
The filter holds their estimates in :attr:`InsFilter.aux`; each is a random constant, or a
first-order Gauss-Markov process when it has a correlation time (``markov_tau_s``).

Sign convention of the attitude error: ``psi`` is the small rotation, in [n],
that takes the estimated frame back to the truth, ``C_nb = Exp(psi) C_nb_est``.
For a level vehicle a heading error ``dH`` (estimate minus truth, clockwise)
is ``psi_U = +dH`` (the estimated body is turned by ``-dH`` about Up), and
:func:`attitude_error_jacobian` maps roll/pitch/heading errors to ``psi`` in
general (``tests/estimator/test_filter.py`` checks it against :func:`dcm_to_euler`).

Error dynamics (NWU, first order; Groves ch. 14 / Savage, with our signs)::

    d(pos)/dt = vel
    d(vel)/dt = [f_n x] psi - C_nb (ba + diag(f_b) sa + G(f_b) ma) - [(2 w_ie + w_en) x] vel
                + [v x] (2 dw_ie + dw_en) + dg
    d(psi)/dt = -[w_in x] psi + dw_in + C_nb (bg + diag(w_ib) sg + G(w_ib) mg)

with ``G(f_b) ma = M_err f_b`` (row i: ``sum_j ma_ij f_j``, j != i), ``dw_en = A vel`` (transport-rate error), ``dw_ie`` from the latitude error
and ``dg_U = 2 g / R pos_U`` (vertical channel).  Gyro and accelerometer
white noise drive ``psi`` (ARW^2) and ``vel`` (VRW^2); the in-run biases are
random walks of intensity ``2 sigma_GM^2 / tau`` (the short-time behaviour of
the simulator's Gauss-Markov bias, ``sigma_GM = 1.076 B``); a Gauss-Markov
auxiliary block has ``d(e)/dt = -e / tau + w``, ``Qc = 2 sigma^2 / tau``; every
other state is a random constant.

Propagation and discretisation
------------------------------
The strapdown runs on every IMU sample (one numba call per block); the
covariance is propagated at ``covariance_rate_hz`` (10 Hz by default), with
``F`` built from the strapdown's means over the interval (``f_n = sum C dv / T``,
``sum C diag(dv)``, ``sum C diag(dtheta)``).  The discretisation is the
truncation of van Loan's exponential, ``Phi = I + F T + (F T)^2 / 2`` and
``Qd = Q T + (F Q + Q F^T) T^2 / 2 + (F^2 Q + 2 F Q F^T + Q F^2T) T^3 / 6``;
:func:`van_loan` is the exact form (``tests/estimator/test_filter.py`` checks both on a
constant-velocity model against the analytic exponential).

Updates
-------
Each measurement is ``z = h(x_est) - y_measured = H dx + noise``; the update
algebra is that of filterpy's :class:`~filterpy.kalman.KalmanFilter.update` (Joseph form
``P = (I - K H) P (I - K H)^T + K R K^T``), compiled in one call (:func:`_joseph_update`, tested
against filterpy), after which the estimated error is
removed from the nominal state (:meth:`InsFilter.correct`, through the strapdown's
public :meth:`~alignlab.estimator.nav.strapdown.Strapdown.correct`) and reset to zero
(closed loop).  Before any update the normalised innovation squared ``z^T S^-1 z`` is
compared with the chi-square quantile of ``gate_probability`` for ``len(z)`` degrees of
freedom; a rejected measurement is not applied and is recorded (:attr:`InsFilter.rejections`).
A measurement may also be applied as a Schmidt (consider) update (``gain_projection``,
:func:`_schmidt_update`): its gain is projected off the states it must not correct (an azimuth aid's
off the tilt), whose uncertainty still enters its innovation covariance.
Every measurement offered, applied or not, is kept with its predicted one-sigma ``sqrt(diag(S))``
(:attr:`InsFilter.innovations`, :class:`Innovation`; the logs' ``/estimate/innovations/<kind>`` topics).

While the vehicle is still, the couplings of the sensor error states to the navigation errors
(``C_nb`` in the error dynamics) may be held at the attitude of the stretch's start
(:meth:`InsFilter.hold_linearization`): linearised along the filter's own moving estimate, a still
vehicle's unobservable tilt / horizontal accelerometer bias pair became observable.

Consistency monitor
-------------------
Every gated measurement's NIS (applied or refused) enters a window of the last :data:`NIS_WINDOW`
measurements of its kind; when the window is full and its sum exceeds the chi-square quantile
:data:`NIS_PROBABILITY` of the window's degrees of freedom and :data:`NIS_RATIO` times their number,
the filter is over-confident for that kind and :attr:`InsFilter.warnings` gets one line (at most once
per window).  A NIS far *below* its
expectation is not warned about: the sigmas of some constraints are conservative by design.
:meth:`InsFilter.refused_in_a_row` counts the refusals of a kind since its last accepted update: a
strategy that sees a run of them re-initialises the filter (:meth:`InsFilter.reinitialise`).
"""

from __future__ import annotations

import functools
import math
from collections import deque
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm
from scipy.special import gammaincinv

from alignlab.estimator.nav.kernels import normal_gravity_s, radii_s
from alignlab.estimator.nav.strapdown import NavState, Strapdown, exp_so3
from alignlab.models.earth import OMEGA_IE
from alignlab.models.jit import njit
from alignlab.models.rotations import dcm_to_euler, dcm_to_rotvec

#: sigma of the simulator's Gauss-Markov in-run bias per unit of datasheet bias instability
#: (IEEE flicker floor 0.6643 / GM Allan peak 0.6174; see alignlab.models.sensors.imu)
GM_SIGMA_PER_INSTABILITY = 1.0760

#: floors of the white noises that :meth:`ProcessNoise.from_imu_errors` gives the filter: a tenth of the
#: best grade of the catalog (strategic: 3e-4 deg/sqrt(h), 5 ug/sqrt(Hz)), so no real IMU reaches them.
#: A zero-noise model (grade ``ideal``) otherwise gives a filter with no process noise at all, whose
#: covariance, driven by measurements of variance ~1e-37 (the sub-window scatter of exact data), lost
#: positive definiteness to rounding: ``static-fine`` on ideal data ended 2.8 deg off with a 0.001 deg sigma.
#: What the floors stand for physically: the truth's own discretisation (the physics integrates at
#: ``physics_hz``, the ideal IMU sums its increments) and rounding, far below them.
GYRO_ARW_FLOOR_RPSS = 3e-5 * math.pi / 180.0 / 60.0  # 3e-5 deg/sqrt(h) in rad/sqrt(s)
ACCEL_VRW_FLOOR_MPSPS = 0.5e-6 * 9.80665  # 0.5 ug/sqrt(Hz) in m/s/sqrt(s)

#: innovations the filter keeps (:attr:`InsFilter.innovations`): a reader each ~1 s block needs far fewer
INNOVATION_HISTORY = 4096
#: measurements of one kind in the NIS consistency window
NIS_WINDOW = 50
#: the window's NIS sum beyond this chi-square quantile is a warning (over-confident filter) ...
NIS_PROBABILITY = 0.999
#: ... when it is also this many times its expectation: successive position-fix innovations are
#: correlated (the error state moves slowly between 5 Hz fixes), and the reference scenarios, whose sigmas are
#: honest over 50 Monte Carlo draws, reached 1.4-1.6 times the expectation (above the 0.999 bound)
NIS_RATIO = 2.0

_BASE = (("pos", 3), ("vel", 3), ("att", 3), ("bg", 3), ("ba", 3))
#: the IMU's optional error blocks (scale factor errors, accelerometer and gyro misalignment), in their fixed order
IMU_OPTIONAL = (("sg", 3), ("sa", 3), ("ma", 6), ("mg", 6))
#: (row, column) of ``M`` of each accelerometer (``ma``) and gyro (``mg``) misalignment state, body FLU
MA_PAIRS = ((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1))


class StateLayout:
    """Index slices of the error state: the base blocks, the IMU's optional blocks, then the
    auxiliary blocks in the order given.

    Parameters
    ----------
    optional : names of the IMU's optional blocks to include (``sg``, ``sa``)
    aux : ``(name, size)`` of the auxiliary blocks (measurement models' states), in order
    """

    def __init__(self, optional: Iterable[str] = (), aux: Sequence[tuple[str, int]] = ()):
        optional = set(optional)
        unknown = optional - {n for n, _ in IMU_OPTIONAL}
        if unknown:
            raise ValueError(f"unknown optional IMU states {sorted(unknown)}; auxiliary states go in aux")
        names = [n for n, _ in _BASE + IMU_OPTIONAL] + [n for n, _ in aux]
        if len(set(names)) != len(names):
            raise ValueError(f"auxiliary state names {[n for n, _ in aux]} repeat a block name")
        self.blocks: dict[str, slice] = {}
        self.aux: tuple[str, ...] = tuple(n for n, _ in aux)
        i = 0
        for name, size in _BASE + tuple(b for b in IMU_OPTIONAL if b[0] in optional) + tuple(aux):
            self.blocks[name] = slice(i, i + int(size))
            i += int(size)
        self.n = i

    def __contains__(self, name: str) -> bool:
        return name in self.blocks

    def __getitem__(self, name: str) -> slice:
        return self.blocks[name]

    def size(self, name: str) -> int:
        """Number of states of block ``name``."""
        s = self.blocks[name]
        return s.stop - s.start


class Measurement(NamedTuple):
    """One measurement for :meth:`InsFilter.update_stack`: ``z = h(x_est) - y = H dx + v``, ``E[v v^T] = R``.

    Attributes
    ----------
    kind : str -- what it is (counted in :attr:`InsFilter.updates`, named in rejections)
    z : (m,) innovation, predicted minus measured
    H : (m, n) Jacobian with respect to the error state
    R : (m, m) measurement noise covariance
    """

    kind: str
    z: NDArray
    H: NDArray
    R: NDArray


@dataclass(frozen=True)
class ProcessNoise:
    """Continuous-time noise intensities (per axis).

    Attributes
    ----------
    gyro_arw_rpss : rad/sqrt(s); accel_vrw_mpsps : m/s/sqrt(s)
    gyro_bias_rw : rad/s/sqrt(s) -- in-run gyro bias random walk
    accel_bias_rw : m/s^2/sqrt(s)
    """

    gyro_arw_rpss: float
    accel_vrw_mpsps: float
    gyro_bias_rw: float = 0.0
    accel_bias_rw: float = 0.0

    @classmethod
    def from_imu_errors(cls, e, corr_time_s: float, accel_corr_time_s: float | None = None) -> ProcessNoise:
        """From an :class:`~alignlab.estimator.alignment.strategies.ImuErrorModel` and the bias correlation
        times (s): ``corr_time_s`` of the gyro biases, ``accel_corr_time_s`` of the accelerometer biases
        (the gyros' when None); the white noises are at least :data:`GYRO_ARW_FLOOR_RPSS` and
        :data:`ACCEL_VRW_FLOOR_MPSPS`."""
        tau_a = corr_time_s if accel_corr_time_s is None else accel_corr_time_s
        k_g = GM_SIGMA_PER_INSTABILITY * math.sqrt(2.0 / corr_time_s)
        k_a = GM_SIGMA_PER_INSTABILITY * math.sqrt(2.0 / tau_a)
        return cls(max(e.gyro_arw_rpss, GYRO_ARW_FLOOR_RPSS), max(e.accel_vrw_mpsps, ACCEL_VRW_FLOOR_MPSPS),
                   k_g * e.gyro_bias_instability_rps, k_a * e.accel_bias_instability_mps2)


@dataclass(frozen=True, slots=True)
class Innovation:
    """One gated (or ungated) measurement as the filter saw it before its update (:attr:`InsFilter.innovations`).

    Attributes
    ----------
    t_s : s -- the filter time of the update
    kind : str -- the measurement's kind (:attr:`Measurement.kind`)
    z : (m,) innovation, predicted minus measured, in the measurement's units
    sigma : (m,) its predicted one-sigma, ``sqrt(diag(S))`` with ``S = H P H^T + R``
    nis : float -- ``z^T S^-1 z`` (nan when not gated)
    accepted : bool -- applied (False: refused by the gate, or with a joint measurement)
    """

    t_s: float
    kind: str
    z: NDArray
    sigma: NDArray
    nis: float
    accepted: bool


@dataclass
class Rejection:
    """A measurement refused by the chi-square gate."""

    t_s: float
    kind: str
    nis: float
    threshold: float

    @property
    def reason(self) -> str:
        if not math.isfinite(self.nis):
            return f"{self.kind} at t = {self.t_s:.3f} s: refused with a joint measurement of the same epoch"
        return f"{self.kind} at t = {self.t_s:.3f} s: NIS {self.nis:.1f} > {self.threshold:.1f} (chi-square gate)"


# --------------------------------------------------------------------------- discretisation



def van_loan(F: NDArray, Qc: NDArray, T: float) -> tuple[NDArray, NDArray]:
    """Exact discretisation of ``dx/dt = F x + w``, ``E[w w^T] = Qc delta(t)``, over ``T`` (van Loan 1978).

    Returns ``Phi = expm(F T)`` and ``Qd = int_0^T Phi(s) Qc Phi(s)^T ds``.
    """
    n = F.shape[0]
    A = np.zeros((2 * n, 2 * n))
    A[:n, :n] = -F
    A[:n, n:] = Qc
    A[n:, n:] = F.T
    B = expm(A * T)
    Phi = B[n:, n:].T
    return Phi, Phi @ B[:n, n:]


def discretize(F: NDArray, Qc: NDArray, T: float) -> tuple[NDArray, NDArray]:
    """Truncated :func:`van_loan` (cheap, for the 10-20 Hz covariance rate): ``Phi`` to second order
    in ``T`` and ``Qd`` to third order (errors O(T^3) and O(T^4))."""
    FT = F * T
    Phi = np.eye(F.shape[0]) + FT + 0.5 * FT @ FT
    FQ = F @ Qc
    FFQ = F @ FQ
    Qd = Qc * T + (FQ + FQ.T) * (0.5 * T * T) + (FFQ + FFQ.T + 2.0 * FQ @ F.T) * (T**3 / 6.0)
    return Phi, Qd


MA_ROW = np.array([p[0] for p in MA_PAIRS], dtype=np.int64)
MA_COL = np.array([p[1] for p in MA_PAIRS], dtype=np.int64)


@functools.lru_cache(maxsize=256)
def _chi2_ppf(p: float, dof: int) -> float:
    """``scipy.stats.chi2.ppf(p, dof)``, remembered: the same few (p, dof) come back at every update of
    the NIS monitor, and one scipy.stats call costs ~1 ms (6 % of a gymnasium step, cProfile).  Computed
    as scipy.stats does it (``chi2._ppf``: ``2 gammaincinv(dof / 2, p)``, the same bits), from
    scipy.special alone: importing scipy.stats costs ~1.1 s more at the start of every filter's process
    (2026-12-18, the 2-core machine, idle)."""
    return float(2 * gammaincinv(dof / 2, p))


@njit(cache=True)
def _fill_F(F, lat, h, vN, vW, vU, C, Cdf, Cdw, i_sg, i_sa, i_ma, i_mg):  # pragma: no cover - numba
    """Fill ``F`` (n, n), zeroed here, with the error dynamics (see the module docstring)."""
    F[:, :] = 0.0
    R_N, R_E = radii_s(lat)
    rn = R_N + h
    re = R_E + h
    cL = math.cos(lat)
    sL = math.sin(lat)
    tL = sL / cL
    wie0 = OMEGA_IE * cL
    wie2 = OMEGA_IE * sL
    wen0 = -vW / re
    wen1 = vN / rn
    wen2 = -vW * tL / re
    # pos 0-2, vel 3-5, att 6-8, bg 9-11, ba 12-14
    F[0, 3] = 1.0
    F[1, 4] = 1.0
    F[2, 5] = 1.0
    # vel-vel: -[(2 w_ie + w_en) x] + [v x] A,  A = d(w_en)/d(vel) = [[0,-1/re,0],[1/rn,0,0],[0,-tL/re,0]]
    k0 = 2.0 * wie0 + wen0
    k1 = wen1
    k2 = 2.0 * wie2 + wen2
    F[3, 3] = -vU / rn
    F[3, 4] = k2 - vW * tL / re
    F[3, 5] = -k1
    F[4, 3] = -k2
    F[4, 4] = (vN * tL - vU) / re
    F[4, 5] = k0
    F[5, 3] = k1 + vN / rn
    F[5, 4] = -k0 + vW / re
    # vel-pos: [v x] (2 d(w_ie)/d(pos_N)); vertical channel 2 g / R
    dw0 = -OMEGA_IE * sL / rn
    dw2 = OMEGA_IE * cL / rn
    F[3, 0] = 2.0 * vW * dw2
    F[4, 0] = 2.0 * (vU * dw0 - vN * dw2)
    F[5, 0] = -2.0 * vW * dw0
    F[5, 2] = 2.0 * normal_gravity_s(lat, h) / math.sqrt(rn * re)
    # vel-att: [f_n x]; vel-ba: -C
    f0 = Cdf[0, 0] + Cdf[0, 1] + Cdf[0, 2]
    f1 = Cdf[1, 0] + Cdf[1, 1] + Cdf[1, 2]
    f2 = Cdf[2, 0] + Cdf[2, 1] + Cdf[2, 2]
    F[3, 7] = -f2
    F[3, 8] = f1
    F[4, 6] = f2
    F[4, 8] = -f0
    F[5, 6] = -f1
    F[5, 7] = f0
    # att-att: -[w_in x]; att-vel: A; att-pos: d(w_ie)/d(pos_N); att-bg: C
    w0 = wie0 + wen0
    w1 = wen1
    w2 = wie2 + wen2
    F[6, 7] = w2
    F[6, 8] = -w1
    F[7, 6] = -w2
    F[7, 8] = w0
    F[8, 6] = w1
    F[8, 7] = -w0
    F[6, 4] = -1.0 / re
    F[7, 3] = 1.0 / rn
    F[8, 4] = -tL / re
    F[6, 0] = dw0
    F[8, 0] = dw2
    for i in range(3):
        for j in range(3):
            F[3 + i, 12 + j] = -C[i, j]
            F[6 + i, 9 + j] = C[i, j]
            if i_sg >= 0:
                F[6 + i, i_sg + j] = Cdw[i, j]
            if i_sa >= 0:
                F[3 + i, i_sa + j] = -Cdf[i, j]
    if i_ma >= 0:
        # vel-ma: -C G(f_b), with the interval's mean f_b = sum_r C[r, c] (C diag(f_b))[r, c]
        fb = np.zeros(3)
        for c in range(3):
            for r in range(3):
                fb[c] += C[r, c] * Cdf[r, c]
        for k in range(6):
            i, j = MA_ROW[k], MA_COL[k]
            for r in range(3):
                F[3 + r, i_ma + k] = -C[r, i] * fb[j]
    if i_mg >= 0:
        # att-mg: C G(w_b) (the gyro's M w_b, as att-sg is C diag(w_b)), the interval's mean w_b likewise
        wb = np.zeros(3)
        for c in range(3):
            for r in range(3):
                wb[c] += C[r, c] * Cdw[r, c]
        for k in range(6):
            i, j = MA_ROW[k], MA_COL[k]
            for r in range(3):
                F[6 + r, i_mg + k] = C[r, i] * wb[j]


@njit(cache=True)
def _nis(S, z):  # pragma: no cover - numba
    """Normalised innovation squared ``z^T S^-1 z``."""
    return z @ np.linalg.solve(S, z)


@njit(cache=True)
def _joseph_update(P, z, H, R, dx):  # pragma: no cover - numba
    """The Kalman update of an error state that is zero before it (closed loop), in place:
    ``K = P H^T (H P H^T + R)^-1``, ``dx = K z``, ``P <- (I - K H) P (I - K H)^T + K R K^T``,
    symmetrised.  The algebra of filterpy's ``KalmanFilter.update`` (Joseph form, ``inv(S)``), in
    one compiled call: filterpy's own costs ~0.3 ms of Python per update, 40 % of an in-motion
    Monte Carlo draw.  ``tests/estimator/test_filter.py`` checks it against filterpy."""
    n = P.shape[0]
    PHT = P @ H.T
    S = H @ PHT + R
    K = PHT @ np.linalg.inv(S)
    x = K @ z
    for i in range(n):
        dx[i] = x[i]
    IKH = -(K @ H)
    for i in range(n):
        IKH[i, i] += 1.0
    Pn = IKH @ P @ IKH.T + K @ R @ K.T
    for i in range(n):
        for j in range(n):
            P[i, j] = 0.5 * (Pn[i, j] + Pn[j, i])


@njit(cache=True)
def _schmidt_update(P, z, H, R, dx, Pi):  # pragma: no cover - numba
    """:func:`_joseph_update` with the gain projected, ``K <- Pi K`` (``Pi`` (n, n)): a Schmidt
    (consider) update.  The directions ``Pi`` removes (a state, or a component of a block) are not
    corrected, but their uncertainty enters the innovation covariance ``S`` and their
    cross-covariances are carried; the Joseph form keeps ``P`` the true covariance of the error for
    any gain (Schmidt 1966; Simon, *Optimal State Estimation*, 2006, section 7.5)."""
    n = P.shape[0]
    PHT = P @ H.T
    S = H @ PHT + R
    K = Pi @ (PHT @ np.linalg.inv(S))
    x = K @ z
    for i in range(n):
        dx[i] = x[i]
    IKH = -(K @ H)
    for i in range(n):
        IKH[i, i] += 1.0
    Pn = IKH @ P @ IKH.T + K @ R @ K.T
    for i in range(n):
        for j in range(n):
            P[i, j] = 0.5 * (Pn[i, j] + Pn[j, i])


@njit(cache=True)
def _cov_step(P, F, Qc, T):  # pragma: no cover - numba
    """``P <- Phi P Phi^T + Qd`` with the second-order :func:`discretize` (``Qc`` diagonal, (n,))."""
    n = P.shape[0]
    FT = F * T
    Phi = np.eye(n) + FT + 0.5 * (FT @ FT)
    FQ = F * Qc[None, :]
    FFQ = F @ FQ
    Qd = (FQ + FQ.T) * (0.5 * T * T) + (FFQ + FFQ.T + 2.0 * (FQ @ F.T)) * (T**3 / 6.0)
    for i in range(n):
        Qd[i, i] += Qc[i] * T
    Pn = Phi @ P @ Phi.T + Qd
    for i in range(n):
        for j in range(n):
            P[i, j] = 0.5 * (Pn[i, j] + Pn[j, i])


class _NisWindow:
    """The last :data:`NIS_WINDOW` (NIS, degrees of freedom) of one measurement kind, with running sums:
    the monitor reads the sum after every update, and re-adding 50 floats each time was 5 % of an
    in-motion run.  :meth:`total` is the exact sum in order (the one compared with the bound)."""

    __slots__ = ("items", "running", "dof", "_ops")

    def __init__(self) -> None:
        self.items: deque[tuple[float, int]] = deque()
        self.running = 0.0
        self.dof = 0
        self._ops = 0

    def append(self, nis: float, dof: int) -> None:
        self.items.append((nis, dof))
        self.running += nis
        self.dof += dof
        self._ops += 1
        if len(self.items) > NIS_WINDOW:
            old, k = self.items.popleft()
            self.running -= old
            self.dof -= k
            if old > 1e6 or self._ops >= NIS_WINDOW:  # keep the rounding of the running sum below ~1e-8
                self.running = self.total()
                self._ops = 0

    def total(self) -> float:
        return sum(w[0] for w in self.items)


# --------------------------------------------------------------------------- attitude errors


def attitude_error_jacobian(C_nb: NDArray) -> NDArray:
    """``M`` (3, 3) with ``psi = M [d_roll, d_pitch, d_heading]`` (rad) for ``C_est = Exp(-psi) C``.

    Columns: roll about the body forward axis seen in [n] (``-Rz(-h) Ry(-p) e_x``),
    pitch about the horizontal right axis (``Rz(-h) e_y``), heading about Up (``e_z``).
    """
    roll, pitch, heading = (float(x) for x in dcm_to_euler(C_nb))
    ch, sh = math.cos(heading), math.sin(heading)
    cp, sp = math.cos(pitch), math.sin(pitch)
    # Rz(-h) = [[ch, sh, 0], [-sh, ch, 0], [0, 0, 1]];  Ry(-p) e_x = [cp, 0, sp]
    col_roll = -np.array([ch * cp, -sh * cp, sp])
    col_pitch = np.array([sh, ch, 0.0])
    return np.column_stack([col_roll, col_pitch, [0.0, 0.0, 1.0]])


def euler_covariance(C_nb: NDArray, P_att: NDArray) -> NDArray:
    """Covariance (3, 3) of [roll, pitch, heading] errors (rad^2) from that of ``psi``."""
    Minv = np.linalg.inv(attitude_error_jacobian(C_nb))
    return Minv @ P_att @ Minv.T



# --------------------------------------------------------------------------- the filter


# the sums over the current covariance interval, one array: T, sum C diag(dv) (9), sum C diag(dtheta) (9),
# sum dv_b (3), sum dtheta_b (3)
_ACC_T, _ACC_CDV, _ACC_CDTH, _ACC_DV, _ACC_DTH = 0, 1, 10, 19, 22


@njit(cache=True)
def _cov_from_acc(lat, h, v, C, acc, P, F, Qc, i_sg, i_sa, i_ma, i_mg, gm_i, gm_tau, wf, hold,
                  C_hold, f_shift):  # pragma: no cover - numba
    """Propagate ``P`` over the accumulated interval (``F`` at the interval's end), reset the sums;
    ``wf`` (6,) receives the interval's mean body rate and specific force.  ``gm_i`` (k,) are the
    indices of the Gauss-Markov states, ``gm_tau`` (k,) their correlation times (s).  ``hold``: the
    body-to-navigation couplings of the sensor error states are linearised at ``C_hold`` (3, 3)
    instead of the interval's attitude (:meth:`InsFilter.hold_linearization`), and so is the specific
    force of ``[f_n x]`` (``C_hold`` times the interval's mean body specific force, compensated with the
    accelerometer bias estimate of the hold's start: ``f_shift`` (3,) m/s^2 is the current estimate less it)."""
    T = acc[_ACC_T]
    if T > 0.0:
        Cdf = acc[_ACC_CDV:_ACC_CDV + 9].copy().reshape(3, 3) / T
        Cdw = acc[_ACC_CDTH:_ACC_CDTH + 9].copy().reshape(3, 3) / T
        if hold:
            fbm = np.empty(3)
            wbm = np.empty(3)
            for c in range(3):
                fbm[c] = acc[_ACC_DV + c] / T + f_shift[c]
                wbm[c] = acc[_ACC_DTH + c] / T
            _fill_F(F, lat, h, v[0], v[1], v[2], C_hold, C_hold * fbm[None, :], C_hold * wbm[None, :],
                    i_sg, i_sa, i_ma, i_mg)
        else:
            _fill_F(F, lat, h, v[0], v[1], v[2], C, Cdf, Cdw, i_sg, i_sa, i_ma, i_mg)
        for j in range(gm_i.shape[0]):
            F[gm_i[j], gm_i[j]] = -1.0 / gm_tau[j]
        _cov_step(P, F, Qc, T)
        for c in range(3):
            wf[c] = acc[_ACC_DTH + c] / T
            wf[3 + c] = acc[_ACC_DV + c] / T
    acc[:] = 0.0


@njit(cache=True)
def _compensate(t, a_raw, u_raw, t_prev, bg, ba, sg, sa, ma, mg, use_sg, use_sa, use_ma, use_mg, a,
                u):  # pragma: no cover - numba
    """Remove the bias (and scale factor, accelerometer and gyro misalignment) estimates from raw increments into
    ``a``, ``u`` (m, 3); False if the times do not increase from ``t_prev``."""
    tp = t_prev
    for k in range(t.shape[0]):
        dt = t[k] - tp
        if not dt > 0.0:
            return False
        tp = t[k]
        for c in range(3):
            ak = a_raw[k, c] - dt * bg[c]
            uk = u_raw[k, c] - dt * ba[c]
            if use_sg:
                ak /= 1.0 + sg[c]
            if use_sa:
                uk /= 1.0 + sa[c]
            a[k, c] = ak
            u[k, c] = uk
        if use_ma:  # (I + M)^-1 to first order: u - M u
            u0, u1, u2 = u[k, 0], u[k, 1], u[k, 2]
            u[k, 0] = u0 - ma[0] * u1 - ma[1] * u2
            u[k, 1] = u1 - ma[2] * u0 - ma[3] * u2
            u[k, 2] = u2 - ma[4] * u0 - ma[5] * u1
        if use_mg:  # the gyros' likewise
            a0, a1, a2 = a[k, 0], a[k, 1], a[k, 2]
            a[k, 0] = a0 - mg[0] * a1 - mg[1] * a2
            a[k, 1] = a1 - mg[2] * a0 - mg[3] * a2
            a[k, 2] = a2 - mg[4] * a0 - mg[5] * a1
    return True


@njit(cache=True)
def _accumulate(t, t_prev, a, u, lat, h, v, C, n_cov, n_acc, acc, P, F, Qc, i_sg, i_sa, i_ma, i_mg, gm_i, gm_tau,
                wf, hold, C_hold, f_shift):  # pragma: no cover - numba
    """Accumulate the interval sums over a block of compensated increments and the strapdown's
    solution at their ends, and propagate ``P`` at each covariance-interval end.  Returns the
    number of samples in the open interval."""
    tp = t_prev
    for k in range(t.shape[0]):
        acc[_ACC_T] += t[k] - tp
        tp = t[k]
        for c in range(3):
            acc[_ACC_DV + c] += u[k, c]
            acc[_ACC_DTH + c] += a[k, c]
            for r in range(3):
                acc[_ACC_CDV + 3 * r + c] += C[k, r, c] * u[k, c]
                acc[_ACC_CDTH + 3 * r + c] += C[k, r, c] * a[k, c]
        n_acc += 1
        if n_acc >= n_cov:
            _cov_from_acc(lat[k], h[k], v[k], C[k], acc, P, F, Qc, i_sg, i_sa, i_ma, i_mg, gm_i, gm_tau, wf,
                          hold, C_hold, f_shift)
            n_acc = 0
    return n_acc


class InsFilter:
    """Error-state EKF around the strapdown.

    Parameters
    ----------
    nav0 : NavState -- initial nominal state (its time is the filter's start)
    sigma0 : dict block name -> one-sigma (scalar or per component) of the initial error
    noise : ProcessNoise
    layout : StateLayout
    imu_rate_hz : IMU rate (Hz)
    covariance_rate_hz : rate of the covariance propagation (Hz)
    gate_probability : chi-square gate probability (a measurement whose NIS exceeds the quantile is refused)
    aux0 : initial estimates of auxiliary blocks by name (default zero)
    markov_tau_s : correlation time (s) of the auxiliary blocks that are first-order Gauss-Markov
        processes (``d(e)/dt = -e / tau + w``, ``Qc = 2 sigma^2 / tau`` with sigma their ``sigma0``)

    Attributes
    ----------
    sd : Strapdown -- the nominal navigation (read it through its public properties)
    bg, ba : (3,) -- gyro (rad/s) and accelerometer (m/s^2) bias estimates, body FLU
    sg, sa : (3,) -- gyro and accelerometer scale factor error estimates (zero without the states)
    ma : (6,) -- accelerometer misalignment estimates, :data:`MA_PAIRS` order (zero without the states)
    mg : (6,) -- gyro misalignment estimates, :data:`MA_PAIRS` order (zero without the states)
    aux : dict block name -> (size,) estimate of each auxiliary block of the layout
    omega_ib_b, f_b : (3,) -- mean body rate (rad/s) and specific force (m/s^2) over the last
        covariance interval
    """

    def __init__(self, nav0: NavState, sigma0: dict, noise: ProcessNoise, layout: StateLayout,
                 imu_rate_hz: float, covariance_rate_hz: float = 10.0, gate_probability: float = 0.9999,
                 aux0: Mapping[str, ArrayLike] | None = None, markov_tau_s: Mapping[str, float] | None = None):
        self.layout = L = layout
        self.n = L.n
        self.noise = noise
        self.sd = Strapdown(nav0)
        self.t_s = float(nav0.t_s)
        self.t0_s = self.t_s
        self.bg = np.zeros(3)
        self.ba = np.zeros(3)
        self.sg = np.zeros(3)
        self.sa = np.zeros(3)
        self.ma = np.zeros(6)
        self.mg = np.zeros(6)
        aux0 = aux0 or {}
        self.aux: dict[str, NDArray] = {
            name: np.broadcast_to(np.asarray(aux0.get(name, 0.0), float), (L.size(name),)).copy() for name in L.aux}
        markov = dict(markov_tau_s or {})
        bad = {k: v for k, v in markov.items() if k not in L.aux or not (math.isfinite(v) and v > 0)}
        if bad:
            raise ValueError(f"markov_tau_s {bad}: needs auxiliary blocks of the layout and finite tau > 0")
        self._markov_tau = markov
        self._markov_t = {name: self.t_s for name in markov}
        d = np.zeros(self.n)
        for name, s in sigma0.items():
            if name in L:
                d[L[name]] = np.broadcast_to(np.asarray(s, float), (L[name].stop - L[name].start,)) ** 2
        self.P = np.diag(d)
        self._n_cov = max(1, int(round(imu_rate_hz / covariance_rate_hz)))
        self._dt0 = 1.0 / imu_rate_hz
        self._n_acc = 0
        self._acc = np.zeros(25)
        self._gate_p = float(gate_probability)
        self._chi2: dict[int, float] = {}
        self.rejections: list[Rejection] = []
        self.updates: dict[str, int] = {}
        #: the last :data:`INNOVATION_HISTORY` measurements offered to :meth:`update_stack`, in order (the
        #: logs' innovation topics); :attr:`innovation_count` counts them all, so a reader that comes back
        #: takes the ``innovation_count - seen`` newest (:meth:`innovations_since`)
        self.innovations: deque[Innovation] = deque(maxlen=INNOVATION_HISTORY)
        self.innovation_count = 0
        #: consistency warnings and re-initialisations, one short line each (see the module docstring)
        self.warnings: list[str] = []
        #: consistency warnings by measurement kind (the NIS window over its bound), counted
        self.inconsistent: dict[str, int] = {}
        self._nis_win: dict[str, _NisWindow] = {}
        self._nis_since_warning: dict[str, int] = {}
        self._refused_run: dict[str, int] = {}
        #: mean body rate and specific force over the last covariance interval (views of one array)
        self._wf = np.zeros(6)
        self.omega_ib_b = self._wf[0:3]
        self.f_b = self._wf[3:6]
        #: body rate (rad/s) at the filter time: the last two increments' mean rates (at ``t - dt/2`` and
        #: ``t - 3 dt/2``) extrapolated to ``t``; the mean over the last interval lags by half of it (the rate of an
        #: offset site on a rolling hull: see the measurement builders)
        self._rate_tail: tuple | None = None
        Qc = np.zeros(self.n)
        Qc[L["att"]] = noise.gyro_arw_rpss**2
        Qc[L["vel"]] = noise.accel_vrw_mpsps**2
        Qc[L["bg"]] = noise.gyro_bias_rw**2
        Qc[L["ba"]] = noise.accel_bias_rw**2
        gm_i, gm_tau = [], []
        for name, tau in markov.items():
            Qc[L[name]] = 2.0 * d[L[name]] / tau
            gm_i += range(L[name].start, L[name].stop)
            gm_tau += [tau] * L.size(name)
        self._Qc = np.diag(Qc)
        self._Qc_diag = Qc
        self._F = np.zeros((self.n, self.n))
        #: the attitude the sensor error couplings are linearised at while still (:meth:`hold_linearization`)
        self._hold: NDArray | None = None
        #: m/s^2 -- the accelerometer bias estimate when the hold began (its [f_n x] is compensated with it)
        self._hold_ba = np.zeros(3)
        #: (n, n) gain projection of every update while held with ``tilt_from_bias`` (:meth:`hold_linearization`)
        self._hold_Pi: NDArray | None = None
        self._zero3 = np.zeros(3)
        self._eye3 = np.eye(3)
        self._i_sg = L["sg"].start if "sg" in L else -1
        self._i_sa = L["sa"].start if "sa" in L else -1
        self._i_ma = L["ma"].start if "ma" in L else -1
        self._i_mg = L["mg"].start if "mg" in L else -1
        self._gm_i = np.array(gm_i, dtype=np.int64)
        self._gm_tau = np.array(gm_tau, dtype=float)

    # ------------------------------------------------------------------ state access
    @property
    def nav(self) -> NavState:
        """The nominal navigation state (a copy)."""
        return self.sd.state

    def sigma(self, name: str) -> NDArray:
        """One-sigma (size,) of the error of block ``name``."""
        s = self.layout[name]
        return np.sqrt(np.diag(self.P)[s])

    @property
    def omega_ib_b_now(self) -> NDArray:
        """Body rate (rad/s) at the filter time: the last two increments' mean rates (at ``t - dt/2`` and
        ``t - 3 dt/2``) extrapolated to ``t``; the mean over the last interval lags by half of it (the rate of
        an offset site on a rolling hull: see the measurement builders).  Zero before any increment."""
        tail = self._rate_tail
        if tail is None:
            return np.zeros(3)
        t, a, before = tail
        w = a / np.diff(t)[:, None]
        if len(w) > 1:
            w_prev = w[0]
        else:  # a one-sample block: the previous block's last rate
            w_prev = None if before is None else (before[1] / np.diff(before[0])[:, None])[-1]
        return w[-1] if w_prev is None else 1.5 * w[-1] - 0.5 * w_prev

    def markov_mean(self, name: str, t_s: float) -> NDArray:
        """The estimate of Gauss-Markov block ``name`` carried to ``t_s`` (s): its mean decays as
        ``exp(-dt / tau)`` from the last time it was read (the estimate is updated in place)."""
        e = self.aux[name]
        e *= math.exp(-(t_s - self._markov_t[name]) / self._markov_tau[name])
        self._markov_t[name] = t_s
        return e

    # ------------------------------------------------------------------ propagation
    def propagate(self, t_s: NDArray, dtheta_b: NDArray, dv_b: NDArray) -> None:
        """Integrate raw IMU increments (the filter removes its bias and scale factor estimates).

        Three compiled calls per block: the compensation of the increments, the strapdown
        (:meth:`Strapdown.process_checked`), and the sums over each covariance interval with
        the covariance propagation at each interval boundary inside the block.
        """
        m = len(t_s)
        if m == 0:
            return
        t = np.ascontiguousarray(t_s, dtype=float)
        a_raw = np.ascontiguousarray(dtheta_b, dtype=float)
        u_raw = np.ascontiguousarray(dv_b, dtype=float)
        if a_raw.shape != (m, 3) or u_raw.shape != (m, 3):
            raise ValueError(f"increments must have shapes ({m}, 3); got {a_raw.shape}, {u_raw.shape}")
        L = self.layout
        a, u = np.empty((m, 3)), np.empty((m, 3))
        if not _compensate(t, a_raw, u_raw, self.t_s, self.bg, self.ba, self.sg, self.sa, self.ma, self.mg,
                           "sg" in L, "sa" in L, "ma" in L, "mg" in L, a, u):
            raise ValueError(f"increment times must increase from the filter time {self.t_s} s")
        nav = self.sd.process_checked(t, a, u)
        self.P = np.ascontiguousarray(self.P, dtype=float)
        self._n_acc = _accumulate(t, self.t_s, a, u, nav.lat_rad, nav.h_m, nav.v_n, nav.C_nb, self._n_cov,
                                  self._n_acc, self._acc, self.P, self._F, self._Qc_diag, self._i_sg, self._i_sa,
                                  self._i_ma, self._i_mg, self._gm_i, self._gm_tau, self._wf,
                                  self._hold is not None, self._hold_C(), self._hold_f_shift())
        # the last two increments and their intervals, for omega_ib_b_now (computed when read)
        before = self._rate_tail[:2] if self._rate_tail is not None else None
        self._rate_tail = (t[-3:].copy() if m > 2 else np.concatenate([[self.t_s], t])[-3:], a[-2:].copy(), before)
        self.t_s = float(t[-1])

    def flush(self) -> None:
        """Propagate the covariance over the part of the interval integrated so far (before an update)."""
        if self._n_acc:
            sd = self.sd
            self.P = np.ascontiguousarray(self.P, dtype=float)
            _cov_from_acc(sd.lat_rad, sd.h_m, sd.v_n.copy(), sd.C_nb.copy(), self._acc, self.P, self._F,
                          self._Qc_diag, self._i_sg, self._i_sa, self._i_ma, self._i_mg, self._gm_i, self._gm_tau,
                          self._wf, self._hold is not None, self._hold_C(), self._hold_f_shift())
            self._n_acc = 0

    def _hold_C(self) -> NDArray:
        return self._hold if self._hold is not None else self._eye3

    def _hold_f_shift(self) -> NDArray:
        """(3,) m/s^2: the accelerometer bias estimate less the hold's (zero when not held)."""
        return self.ba - self._hold_ba if self._hold is not None else self._zero3

    def hold_linearization(self, hold: bool, tilt_from_bias: bool = False) -> None:
        """Linearise the body-to-navigation couplings of the sensor error states (``-C b_a``, ``C b_g`` and
        the scale factor and misalignment columns) at the attitude of this moment while ``hold`` is True:
        for a vehicle that is still, whose true attitude does not change.

        Why: a still vehicle cannot tell a tilt from a horizontal accelerometer bias (only the sum
        ``g psi - C b_a`` reaches its velocity; Eq. 3), whatever the filter does.  Linearised at its own
        *estimate* instead, whose tilt moves by the degree or two the filter corrects, the vertical
        channel sees the horizontal bias through the tilt change (``dtheta b_a``, 0.7 mg for 2 deg and
        20 mg against a vertical bias known to 0.2 mg), and the filter learnt a tilt that the data do not
        hold: population seed 1 member 13 (a hovering quadrotor, consumer IMU) took its tilt sigma to
        0.55 deg (the bias allows ~1.2 deg) and ended its hover 1.6 deg off in pitch (the classical
        inconsistency of an EKF linearised along its own moving estimate; the cure here is the
        first-estimate Jacobian of the still stretch).  The specific force of ``[f_n x]`` is held with them
        (``C_hold f_b``): taken from the corrected estimate, it turned against the held bias coupling at each
        tilt correction and the stop at the end of a straight drive (tactical gyros, 20 mg accelerometers)
        took the roll sigma from 1.1 to 0.4 deg in 4 s of zero-velocity updates, 2.3 deg off.  That specific
        force is compensated with the accelerometer bias estimate of the hold's start: compensated with the
        moving estimate, the bias the updates learnt along the tilt-bias direction tilted the held specific force,
        whose horizontal part let the vertical channel see the tilt (a parked consumer car, 43 mg accelerometers:
        its pitch sigma fell from 2.4 to 0.8 deg in 15 s, 4 deg off; issue 14).
        Released (False), the couplings follow the attitude again: a real rotation makes the biases observable.

        ``tilt_from_bias`` (taken when the hold begins): while held, no update corrects the horizontal tilt; the
        part of a correction along the still body's tilt-bias directions (:meth:`_tilt_bias_projection`) is
        removed, so that the observable sum ``g psi - C b_a`` is corrected through the bias alone (a Schmidt
        update: the Joseph form keeps ``P`` true for that gain).  Why: after a straight drive (tactical gyros,
        20 mg accelerometers, RTK) each fix of the final still stretch moved the roll along that direction, by up
        to 0.2 deg, and 9 s of them took it from 1.3 to 3.7 deg off at a 0.75 deg sigma (roll NRMS 2.0 over 24
        draws).  Along it the linearised model sees the data only through its own tilt error: the vertical
        channel reads the lateral bias through ``sin(roll estimate)`` where the data hold ``sin(true roll)``, and
        the second-order terms of the corrections themselves (``g dpsi^2 / 2``, ``dpsi db``, a milli-g over a
        2 deg walk) come back as vertical innovations that the filter explained by walking further.  Still data
        hold nothing along that direction (Eq. 3); what is known along it is the accelerometer bias prior and
        what earlier motion taught, and both stay in ``P`` (the directions' sigma is not reset).  For a stop
        after the vehicle moved, by the in-motion strategies: the first still stretch still levels (a tilt prior
        wider than ``b_a / g`` comes down to it through the bias prior: the honesty Monte Carlos of
        tests/estimator/test_fine.py end at a roll NRMS of 0.45 when it cannot), and a multi-position alignment
        learns its level by comparing its still positions through exactly those correlations."""
        self.flush()
        if not hold:
            if self._hold is not None:
                # released: the couplings jump from the held attitude to the estimate's, which the corrections
                # of the still stretch turned (the turn of :meth:`_turn_bias_tilt`, held back until now)
                self._turn_bias_tilt(dcm_to_rotvec(self.sd.C_nb @ self._hold.T))
            self._hold = None
            self._hold_Pi = None
        elif self._hold is None:
            self._hold = np.ascontiguousarray(self.sd.C_nb, dtype=float).copy()
            self._hold_ba = self.ba.copy()
            self._hold_Pi = self._tilt_bias_projection(self._hold) if tilt_from_bias else None

    def _tilt_bias_projection(self, C: NDArray) -> NDArray:
        """(n, n) ``I - N S``: ``N`` (n, 2) the still body's tilt-bias directions at the attitude ``C`` (a tilt
        ``u`` about North or West with the bias ``C^T (f x u)`` that hides it, ``f`` the upward specific force of
        gravity: ``[f x] psi - C b_a`` unchanged, Eq. 3), ``S`` (2, n) picks the horizontal tilt: a gain ``Pi K``
        corrects no horizontal tilt and the bias instead."""
        L = self.layout
        a, b = L["att"], L["ba"]
        f_up = np.array([0.0, 0.0, normal_gravity_s(self.sd.lat_rad, self.sd.h_m)])
        Pi = np.eye(self.n)
        for j in range(2):
            u = np.zeros(3)
            u[j] = 1.0
            N = np.zeros(self.n)
            N[a] = u
            N[b] = C.T @ np.cross(f_up, u)
            Pi[:, a.start + j] -= N
        return Pi

    def dynamics_matrix(self, C_diag_f: NDArray, C_diag_w: NDArray, lat: float, h: float, v: NDArray,
                        C: NDArray) -> NDArray:
        """``F`` (n, n) at the nominal state ``lat, h, v, C``; ``C_diag_f = mean C diag(f_b)`` (m/s^2),
        ``C_diag_w = mean C diag(w_ib_b)`` (rad/s)."""
        F = np.zeros((self.n, self.n))
        _fill_F(F, float(lat), float(h), float(v[0]), float(v[1]), float(v[2]), np.ascontiguousarray(C, float),
                np.ascontiguousarray(C_diag_f, float), np.ascontiguousarray(C_diag_w, float), self._i_sg, self._i_sa,
                self._i_ma, self._i_mg)
        return F

    # ------------------------------------------------------------------ updates
    def _threshold(self, m: int) -> float:
        if m not in self._chi2:
            self._chi2[m] = _chi2_ppf(self._gate_p, m)
        return self._chi2[m]

    def _monitor(self, kind: str, nis: float, dof: int, accepted: bool) -> None:
        """Count a gated measurement in the refusal run and the NIS window of its kind."""
        self._refused_run[kind] = 0 if accepted else self._refused_run.get(kind, 0) + 1
        if not math.isfinite(nis):
            return
        win = self._nis_win.get(kind)
        if win is None:
            win = self._nis_win[kind] = _NisWindow()
        win.append(nis, dof)
        since = self._nis_since_warning.get(kind, NIS_WINDOW) + 1
        self._nis_since_warning[kind] = since
        if len(win.items) < NIS_WINDOW or since < NIS_WINDOW:
            return
        n = win.dof
        hi = max(_chi2_ppf(NIS_PROBABILITY, n), NIS_RATIO * n)
        if win.running > hi * (1.0 - 1e-6) and (total := win.total()) > hi:
            self.inconsistent[kind] = self.inconsistent.get(kind, 0) + 1
            self.warnings.append(f"{kind} inconsistent at t={self.t_s:.0f} s: NIS {total:.0f} over the last "
                                 f"{len(win.items)} updates, expected {n} (bound {hi:.0f})")
            self._nis_since_warning[kind] = 0

    def refused_in_a_row(self, kind: str) -> int:
        """Number of measurements of ``kind`` refused by the gate since the last one accepted."""
        return self._refused_run.get(kind, 0)

    def reinitialise(self, dx_nav: NDArray, sigma: Mapping[str, ArrayLike], reason: str | None) -> None:
        """Restart after a lock-out: remove ``dx_nav`` (9,) (pos NWU m, vel m/s, psi rad; estimate minus
        truth, e.g. the nominal minus a position fix) from the nominal state, drop the correlations of the
        navigation blocks and set their one-sigma to at least ``sigma`` (block name -> scalar or
        per component); the refusal runs and NIS windows restart and ``reason`` goes to :attr:`warnings` (None:
        the caller reports the restart itself)."""
        self.flush()
        L = self.layout
        dx = np.zeros(self.n)
        dx[:9] = np.asarray(dx_nav, float)
        self.correct(dx)
        nav = np.zeros(self.n, bool)
        for name in ("pos", "vel", "att"):
            nav[L[name]] = True
        d = np.diag(self.P).copy()
        for name, sg in sigma.items():
            sl = L[name]
            d[sl] = np.maximum(d[sl], np.broadcast_to(np.asarray(sg, float), (sl.stop - sl.start,)) ** 2)
        P = self.P.copy()
        P[nav, :] = 0.0
        P[:, nav] = 0.0
        P[np.diag_indices(self.n)] = d
        self.P = P
        self._refused_run.clear()
        self._nis_win.clear()
        self._nis_since_warning.clear()
        if reason is not None:
            self.warnings.append(reason)

    def update(self, kind: str, z: NDArray, H: NDArray, R: NDArray, gate: bool = True,
               gain_projection: NDArray | None = None) -> bool:
        """Apply ``z = H dx + v``, ``E[v v^T] = R`` (z = predicted minus measured); False if gated out."""
        return self.update_stack([(kind, z, H, R)], gate, gain_projection=gain_projection)[0]

    def gain_projection(self, consider: Sequence[str | int] = (),
                        along: Mapping[str, ArrayLike] | None = None) -> NDArray:
        """(n, n) projection of a Schmidt update's gain (:func:`_schmidt_update`): identity but for the
        ``consider`` states (block names or state indices: not corrected) and the blocks of ``along``
        (name -> unit vector (size,)): corrected along that direction only (e.g. ``att`` along Up)."""
        Pi = np.eye(self.n)
        for c in consider:
            if isinstance(c, str):
                if c in self.layout:
                    s = self.layout[c]
                    Pi[s, s] = 0.0
            else:
                Pi[int(c), int(c)] = 0.0
        for name, d in (along or {}).items():
            if name in self.layout:
                s = self.layout[name]
                u = np.asarray(d, float)
                Pi[s, s] = np.outer(u, u) / float(u @ u)
        return Pi

    def update_stack(self, items: Sequence[tuple[str, NDArray, NDArray, NDArray]], gate: bool = True,
                     joint: bool = False, gain_projection: NDArray | None = None) -> list[bool]:
        """Gate each ``(kind, z, H, R)`` (a :class:`Measurement`) on its own, then apply the accepted
        ones in one Joseph-form update (they are independent measurements of the same epoch).  ``joint``:
        all or none (one refused refuses the others, e.g. two constraints of one static window).
        ``gain_projection`` (n, n): a Schmidt update (:func:`_schmidt_update`, :meth:`gain_projection`):
        the directions it removes are not corrected, their uncertainty is in the innovation's and their
        covariance stays true."""
        self.flush()
        P = self.P
        zs = [np.atleast_1d(np.asarray(it[1], float)) for it in items]
        sizes = [len(z) for z in zs]
        m = sum(sizes)
        z = np.concatenate(zs) if len(zs) > 1 else zs[0]
        H = np.vstack([it[2] for it in items]) if len(items) > 1 else np.atleast_2d(items[0][2])
        R = np.zeros((m, m))
        i = 0
        for it, k in zip(items, sizes, strict=True):
            R[i:i + k, i:i + k] = it[3]
            i += k
        ok = [True] * len(items)
        nises: list[tuple[float, int]] = []
        S = H @ P @ H.T + R
        sig = np.sqrt(np.maximum(np.diag(S), 0.0))
        if gate:
            i = 0
            for j, (it, k) in enumerate(zip(items, sizes, strict=True)):
                zi = z[i:i + k]
                nis = float(_nis(np.ascontiguousarray(S[i:i + k, i:i + k]), np.ascontiguousarray(zi)))
                thr = self._threshold(k)
                if not nis <= thr:
                    self.rejections.append(Rejection(self.t_s, it[0], nis, thr))
                    ok[j] = False
                nises.append((nis, k))
                i += k
            if joint and not all(ok):
                for j, it in enumerate(items):
                    if ok[j]:
                        self.rejections.append(Rejection(self.t_s, it[0], float("nan"), float("nan")))
                for it, (nis, k) in zip(items, nises, strict=True):
                    self._monitor(it[0], nis, k, False)
                self._record_innovations(items, sizes, z, sig, nises, [False] * len(items))
                return [False] * len(items)
            self._record_innovations(items, sizes, z, sig, nises, ok)
            for it, o, (nis, k) in zip(items, ok, nises, strict=True):
                self._monitor(it[0], nis, k, o)
            if not all(ok):
                keep = np.concatenate([np.full(k, o) for k, o in zip(sizes, ok, strict=True)])
                if not keep.any():
                    return ok
                z, H, R = z[keep], H[keep], R[np.ix_(keep, keep)]
                m = len(z)
        if not gate:
            self._record_innovations(items, sizes, z, sig, [(float("nan"), k) for k in sizes], ok)
        for it, o in zip(items, ok, strict=True):
            if o:
                self.updates[it[0]] = self.updates.get(it[0], 0) + 1
        P = np.array(P, dtype=float, order="C")
        dx = np.empty(self.n)
        if self._hold_Pi is not None:
            gain_projection = self._hold_Pi if gain_projection is None else self._hold_Pi @ gain_projection
        if gain_projection is not None:
            _schmidt_update(P, np.ascontiguousarray(z, dtype=float), np.ascontiguousarray(H, dtype=float),
                            np.ascontiguousarray(R, dtype=float), dx,
                            np.ascontiguousarray(gain_projection, dtype=float))
        else:
            _joseph_update(P, np.ascontiguousarray(z, dtype=float), np.ascontiguousarray(H, dtype=float),
                           np.ascontiguousarray(R, dtype=float), dx)
        self.P = P
        self.correct(dx)
        return ok

    def _record_innovations(self, items, sizes, z, sig, nises, ok) -> None:
        i = 0
        for it, k, (nis, _k), o in zip(items, sizes, nises, ok, strict=True):
            self.innovations.append(Innovation(self.t_s, it[0], z[i:i + k].copy(), sig[i:i + k].copy(), nis, o))
            i += k
        self.innovation_count += len(items)

    def innovations_since(self, seen: int) -> list[Innovation]:
        """The innovations after the first ``seen`` (those of :attr:`innovation_count` beyond it that the
        history still holds, oldest first)."""
        n = min(max(self.innovation_count - int(seen), 0), len(self.innovations))
        dq = self.innovations
        return [dq[-j] for j in range(n, 0, -1)]

    def correct(self, dx: NDArray) -> None:
        """Remove an estimated error ``dx`` (n,) from the nominal state and the estimates (closed loop):
        the navigation through :meth:`Strapdown.correct`, then the biases, scale factors and auxiliary
        blocks (``estimate -= error``)."""
        L = self.layout
        sd = self.sd
        lat, h = sd.lat_rad, sd.h_m
        R_N, R_E = radii_s(lat)
        dp = dx[L["pos"]]
        sd.correct(dp[0] / (R_N + h), -dp[1] / ((R_E + h) * math.cos(lat)), dp[2], dx[L["vel"]], dx[L["att"]])
        if self._hold is None:  # while held, the couplings do not turn with the estimate (hold_linearization)
            self._turn_bias_tilt(dx[L["att"]])
        self.bg -= dx[L["bg"]]
        self.ba -= dx[L["ba"]]
        if "sg" in L:
            self.sg -= dx[L["sg"]]
        if "sa" in L:
            self.sa -= dx[L["sa"]]
        if "ma" in L:
            self.ma -= dx[L["ma"]]
        if "mg" in L:
            self.mg -= dx[L["mg"]]
        for name, e in self.aux.items():
            e -= dx[L[name]]

    def _turn_bias_tilt(self, psi: NDArray) -> None:
        """After an attitude correction ``psi`` (rad, [n]): turn the part of the attitude error that the
        accelerometer bias explains with the estimate, ``psi <- psi + (Exp(psi_hat) - I) A ba`` with
        ``A = P_psi,ba P_ba,ba^-1`` (``P <- T P T^T``).

        Why: a body that keeps its attitude cannot tell a tilt from a horizontal accelerometer bias (Eq. 3:
        only ``g psi - C b_a`` reaches the velocity, so the two are correlated, ``psi = A b_a + r``).  The bias
        is fixed in the body and the relation ``A`` with it: in body axes it does not change when the
        estimate is corrected.  ``psi`` is in [n], and left as it was, a correction turned the relation by
        ``psi_hat`` in the filter's model (the bias's coupling ``-C b_a`` turns with ``C``, the tilt does not),
        so that each correction read as a small rotation of the body, which separates tilt from bias: a
        straight drive with tactical gyros and 20 mg accelerometers (its filter started in motion,
        the first update correcting the tilt by 5 deg) ended its roll 1.6 deg off (RMS of 24 draws;
        the bias alone allows 1.15 deg) at a 0.3 deg sigma (roll NRMS 4.2), and the consumer quadrotors of
        population seed 1 members 928 and 194 12 and 9 sigma off (the classical inconsistency of an EKF
        linearised along its own moving estimate: Huang, Mourikis and Roumeliotis, 'Analysis and
        improvement of the consistency of extended Kalman filter based SLAM', ICRA 2008).  With the whole
        of ``psi`` turned (the error in body axes, a local attitude error) the same holds for the tilt, but
        the heading's uncertainty, fixed in [n], leaks into the tilt at every tilt correction (member 928,
        whose heading sigma grows to 12 deg in a straight cruise, ended 18 deg off in heading); only the
        part tied to the body-fixed bias is body-fixed."""
        if not np.any(psi):
            return
        L = self.layout
        a = L["att"]
        b = L["ba"]
        P = self.P
        try:
            A = np.linalg.solve(P[b, b], P[b, a]).T
        except np.linalg.LinAlgError:
            return
        T = np.eye(self.n)
        T[a, b] = (exp_so3(psi) - np.eye(3)) @ A
        P = T @ P @ T.T
        self.P = 0.5 * (P + P.T)

    # ------------------------------------------------------------------ output
    def attitude(self) -> tuple[float, float, float, NDArray]:
        """Roll, pitch, heading (rad, heading in [0, 2 pi)) and their one-sigma (3,) rad."""
        self.flush()
        C = self.sd.C_nb
        roll, pitch, heading = (float(x) for x in dcm_to_euler(C))
        Pe = euler_covariance(C, self.P[self.layout["att"], self.layout["att"]])
        return roll, pitch, heading % (2.0 * math.pi), np.sqrt(np.diag(Pe))

    def rejection_summary(self) -> dict:
        """Counts of rejected measurements by kind."""
        out: dict[str, int] = {}
        for r in self.rejections:
            out[r.kind] = out.get(r.kind, 0) + 1
        return out
