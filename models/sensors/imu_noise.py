"""The IMU's in-run stochastic bias terms (IEEE Std 952 / 1293 Allan-variance model), vectorised.

Three generators, each producing the bias rate of ``m`` successive IMU intervals
for three axes at once, with its state carried across calls (so the output does
not depend on how a run is cut into chunks) and all its random numbers drawn
from the generator it is given:

* :class:`FlickerBias` -- bias instability B as a sum of first-order
  Gauss-Markov processes, two per decade of correlation time, whose variances
  are fitted (non-negative least squares on the closed-form Allan variance) so
  that the Allan deviation of the sum is flat at ``0.6643 B`` (IEEE flicker
  convention, ``sqrt(2 ln 2 / pi) B``) over a given band of cluster times.
  One Gauss-Markov process has a hump, not a floor: a sum of them with
  log-spaced correlation times approximates the 1/f spectrum (Keshner 1982;
  the classic "sum of Lorentzians" flicker generator).  With the fitted
  weights and one extra decade of components on each side, the closed-form
  Allan deviation of the sum is within 0.01 % of the floor over the band.
* :class:`RandomWalkBias` -- rate random walk K (gyro RRW, accelerometer AcRW):
  ``beta_k = beta_(k-1) + K sqrt(T) w_k``, zero at switch-on; Allan deviation
  ``K sqrt(tau / 3)``.
* :class:`GaussMarkovBias` -- the single Gauss-Markov in-run bias of earlier
  versions (``bias_model = "gauss-markov"``), sized so that its Allan peak is
  the flicker floor (``sigma_GM = 1.076 B``); kept for comparisons and for
  scenarios that want the old behaviour.

Each Gauss-Markov component is discretised exactly at the IMU interval T,
``beta_k = phi beta_(k-1) + sigma sqrt(1 - phi^2) w_k``, ``phi = exp(-T / tau_c)``,
started from its stationary distribution, and held constant over the interval
(the increment gets ``beta_k T``); the flicker bank's slow components are
updated every ``p`` intervals (see :class:`FlickerBias`).  No Python loop runs per
sample: each component is one compiled AR(1) filter call per chunk (:func:`~alignlab.models.sensors.ar1.ar1_filter`, bit-identical to ``scipy.signal.lfilter``).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numpy.typing import NDArray

from alignlab.models.cache import load_floats, store_floats
from alignlab.models.sensors.ar1 import ar1_filter

#: sqrt(2 ln 2 / pi): Allan floor of flicker bias noise per unit of bias instability (IEEE Std 952)
FLICKER_FLOOR_RATIO = math.sqrt(2.0 * math.log(2.0) / math.pi)
#: maximum of the Allan deviation of a Gauss-Markov process per unit of its stationary sigma
GM_PEAK_RATIO = 0.6173642831444393
#: tau of that maximum per unit of the correlation time
GM_PEAK_TAU_RATIO = 1.8926175608930165
#: sigma_GM per unit of datasheet bias instability (GM Allan peak = flicker floor)
GM_SIGMA_PER_BIAS_INSTABILITY = FLICKER_FLOOR_RATIO / GM_PEAK_RATIO
#: Gauss-Markov components per decade of correlation time in the flicker bank
FLICKER_PER_DECADE = 2
#: decades of components beyond each end of the flat band (keeps the band's ends flat)
FLICKER_EXTENSION_DECADES = 1.0


def gm_avar_unit(tau: NDArray, tau_c: float) -> NDArray:
    """Allan variance of a unit-variance first-order Gauss-Markov process (closed form).

    ``AVAR(tau) = (2 tau_c / tau) [1 - (tau_c / (2 tau)) (3 - 4 e^(-tau/tau_c) + e^(-2 tau/tau_c))]``.

    Parameters
    ----------
    tau : ndarray, s -- cluster times
    tau_c : correlation time, s

    Returns
    -------
    ndarray, same shape as ``tau``, per unit of the process variance
    """
    x = np.asarray(tau, dtype=float) / tau_c
    return (2.0 / x) * (1.0 - (3.0 - 4.0 * np.exp(-x) + np.exp(-2.0 * x)) / (2.0 * x))


def _nnls_weights(A: NDArray, n_fit: int, key: str) -> NDArray:
    """``scipy.optimize.nnls(A, ones)`` weights, kept on disk under ``key`` (the exact float64 bytes):
    importing scipy.optimize costs ~1-4 s of start-up, the fit is the same for the same band.
    A cache entry that cannot be read or written is simply recomputed."""
    name = f"flicker_nnls_v1_{key}_{A.shape[1]}.bin"
    w = load_floats(name, A.shape[1])
    if w is not None:
        return w
    from scipy.optimize import nnls

    w, _ = nnls(A, np.ones(n_fit))
    store_floats(name, w)
    return w


@functools.lru_cache(maxsize=64)
def flicker_components(tau_lo_s: float, tau_hi_s: float,
                       per_decade: int = FLICKER_PER_DECADE) -> tuple[NDArray, NDArray]:
    """Correlation times and sigmas (per unit B) of the Gauss-Markov bank of a flat Allan floor.

    The components' correlation times are log-spaced, ``per_decade`` per decade, from
    one decade below ``tau_lo_s`` to one decade above ``tau_hi_s / 1.89`` (the peak of
    a component's Allan deviation is at 1.89 tau_c); their variances are the
    non-negative least-squares fit of the closed-form Allan variance of the sum to
    ``(0.6643 B)^2`` on 40 points per decade over ``[tau_lo_s, tau_hi_s]``.

    Parameters
    ----------
    tau_lo_s, tau_hi_s : the band of cluster times where the floor is flat, s (0 < lo < hi)
    per_decade : components per decade

    Returns
    -------
    tau_c : ndarray, shape (K,), s
    sigma : ndarray, shape (K,), stationary sigma of each component per unit of B
    """
    if not 0.0 < tau_lo_s < tau_hi_s:
        raise ValueError(f"flicker band must satisfy 0 < lo < hi, got [{tau_lo_s!r}, {tau_hi_s!r}]")
    a = math.log10(tau_lo_s) - FLICKER_EXTENSION_DECADES
    b = math.log10(tau_hi_s / GM_PEAK_TAU_RATIO) + FLICKER_EXTENSION_DECADES
    k = int(math.ceil((b - a) * per_decade)) + 1
    tau_c = np.logspace(a, b, k)
    n_fit = max(20, int(40 * math.log10(tau_hi_s / tau_lo_s)))
    tau_fit = np.logspace(math.log10(tau_lo_s), math.log10(tau_hi_s), n_fit)
    A = np.stack([gm_avar_unit(tau_fit, tc) for tc in tau_c], axis=1) / FLICKER_FLOOR_RATIO**2
    w = _nnls_weights(A, n_fit, f"{tau_lo_s.hex()}_{tau_hi_s.hex()}_{per_decade}")
    keep = w > 0.0
    tau_c, sigma = tau_c[keep], np.sqrt(w[keep])
    tau_c.flags.writeable = False
    sigma.flags.writeable = False
    return tau_c, sigma


def flicker_adev(tau: NDArray, bias_instability: float, tau_lo_s: float, tau_hi_s: float) -> NDArray:
    """Closed-form Allan deviation of the :class:`FlickerBias` bank (same units as B)."""
    tau_c, sigma = flicker_components(float(tau_lo_s), float(tau_hi_s))
    t = np.asarray(tau, dtype=float)
    avar = sum(s * s * gm_avar_unit(t, tc) for tc, s in zip(tau_c, sigma, strict=True))
    return bias_instability * np.sqrt(avar)


class FlickerBias:
    """Bias instability with a flat Allan floor ``0.6643 B`` over ``[tau_lo_s, tau_hi_s]``.

    Each Gauss-Markov component draws from its own child generator (spawned from
    ``rng`` in the order of the components) and is updated every ``p`` intervals,
    ``p`` the largest power of two with ``p T <= tau_c / FLICKER_STEPS_PER_TAU``
    (held in between: the slow components, which carry the long-term floor, cost
    almost nothing; the update counter runs from switch-on, so the output does not
    depend on the chunking).

    Parameters
    ----------
    bias_instability : B, rad/s or m/s^2
    tau_lo_s, tau_hi_s : flat band of the Allan deviation, s
    dt_s : IMU interval T, s
    rng : the generator this term spawns its components' generators from
    """

    def __init__(self, bias_instability: float, tau_lo_s: float, tau_hi_s: float, dt_s: float,
                 rng: np.random.Generator):
        tau_c, sigma = flicker_components(float(tau_lo_s), float(tau_hi_s))
        self.k = len(tau_c)
        self.tau_c = tau_c
        self.band_s = (float(tau_lo_s), float(tau_hi_s))
        self._n = 0  # intervals produced so far
        self._comps: list[_HeldGaussMarkov] = []
        for tc, sg, g in zip(tau_c, sigma, rng.spawn(self.k), strict=True):
            ratio = tc / (FLICKER_STEPS_PER_TAU * dt_s)
            p = 1 if ratio < 2.0 else 2 ** int(math.floor(math.log2(ratio)))
            self._comps.append(_HeldGaussMarkov(bias_instability * sg, tc, p, dt_s, g))

    def step(self, m: int) -> NDArray:
        """The bias rate of the next ``m`` intervals, shape (m, 3)."""
        k0, k1 = self._n, self._n + m
        self._n = k1
        out = np.zeros((m, 3))
        if m == 0:
            return out
        by_p: dict[int, NDArray] = {}
        for c in self._comps:  # one AR(1) filter per component, on its own (coarse) steps
            v = c.values(k0, k1)
            by_p[c.p] = v if c.p not in by_p else by_p[c.p] + v
        for p, v in by_p.items():
            if p == 1:
                out += v
            else:
                _add_held(out, v, p, k0)
        return out

    @property
    def value(self) -> NDArray:
        """The bias of the last interval (its start value before any), shape (3,)."""
        return np.sum([c.state for c in self._comps], axis=0) if self._comps else np.zeros(3)


def _add_held(out: NDArray, v: NDArray, p: int, k0: int) -> None:
    """``out`` (m, 3), intervals k0 .. k0+m-1, += coarse values ``v`` (one per p intervals from k0 // p), in place."""
    m = out.shape[0]
    i = j = 0
    off = k0 % p
    if off:  # the end of a coarse step begun in the previous chunk
        i, j = min(p - off, m), 1
        out[:i] += v[0]
    n_full = (m - i) // p
    if n_full:
        out[i : i + n_full * p].reshape(n_full, p, 3)[...] += v[j : j + n_full, None, :]
        i, j = i + n_full * p, j + n_full
    if i < m:
        out[i:] += v[j]


#: updates per correlation time of a flicker component (at least; every interval when shorter)
FLICKER_STEPS_PER_TAU = 20.0


def window_difference_sigma(bias_instability: float, window1_s: tuple[float, float], window2_s: tuple[float, float],
                            tau_lo_s: float, tau_hi_s: float) -> float:
    """One-sigma of ``(mean bias over window 2) - (mean bias over window 1)`` for the flicker bank (closed form).

    For one component (variance s^2, correlation time c) and windows ``[a_i, b_i]`` of lengths
    ``T_i``: ``var(mean_i) = 2 s^2 (c / T_i) [1 - (c / T_i)(1 - e^(-T_i / c))]`` and
    ``cov = s^2 (c^2 / (T_1 T_2)) (1 - e^(-T_1 / c)) (1 - e^(-T_2 / c)) e^(-(a_2 - b_1) / c)``;
    the components are independent.  A two-position heading estimate keeps half of it.

    Parameters
    ----------
    bias_instability : B (any unit: the result has it)
    window1_s, window2_s : (start, end) of the two windows, s, window 1 first and not overlapping
    tau_lo_s, tau_hi_s : the flat band of the bank
    """
    tau_c, sigma = flicker_components(float(tau_lo_s), float(tau_hi_s))
    (a1, b1), (a2, b2) = window1_s, window2_s
    T1, T2, gap = b1 - a1, b2 - a2, a2 - b1
    if T1 <= 0 or T2 <= 0 or gap < 0:
        raise ValueError(f"windows must be ordered and non-empty, got {window1_s!r}, {window2_s!r}")
    var = 0.0
    for c, sg in zip(tau_c, sigma, strict=True):
        v1 = 2.0 * (c / T1) * (1.0 + (c / T1) * math.expm1(-T1 / c))
        v2 = 2.0 * (c / T2) * (1.0 + (c / T2) * math.expm1(-T2 / c))
        cov = (c * c / (T1 * T2)) * math.expm1(-T1 / c) * math.expm1(-T2 / c) * math.exp(-gap / c)
        var += sg * sg * (v1 + v2 - 2.0 * cov)
    return bias_instability * math.sqrt(var)


class _HeldGaussMarkov:
    """One Gauss-Markov process updated every ``p`` intervals (coarse step j covers intervals jp .. jp+p-1)."""

    def __init__(self, sigma: float, tau_c: float, p: int, dt_s: float, rng: np.random.Generator):
        self.p = int(p)
        self.phi = math.exp(-p * dt_s / tau_c)
        self.drive = sigma * math.sqrt(-math.expm1(-2.0 * p * dt_s / tau_c))
        self.rng = rng
        self.state = sigma * rng.standard_normal(3)  # value of coarse step j_last, stationary
        self.j_last = -1

    def values(self, k0: int, k1: int) -> NDArray:
        """Values of the coarse steps k0 // p .. (k1 - 1) // p, shape (j, 3)."""
        p = self.p
        j0, j1 = k0 // p, (k1 - 1) // p
        n_new = j1 - self.j_last
        parts = [self.state[None, :]] if j0 == self.j_last else []
        if n_new > 0:
            z = self.rng.standard_normal((n_new, 3))
            beta = ar1_filter(self.phi, self.drive * z, self.phi * self.state)
            self.state = beta[-1].copy()
            self.j_last = j1
            parts.append(beta)
        return parts[0] if len(parts) == 1 else np.concatenate(parts, axis=0)


class GaussMarkovBias:
    """One first-order Gauss-Markov in-run bias, sigma ``1.076 B`` (Allan peak = flicker floor of B).

    The normals come from the caller (the triad's own stream, for bit-compatibility
    with earlier versions): ``z0`` (3,) at construction, ``z`` (m, 3) per call.
    """

    def __init__(self, bias_instability: float, tau_c_s: float, dt_s: float, z0: NDArray):
        sigma = GM_SIGMA_PER_BIAS_INSTABILITY * bias_instability
        self.phi = math.exp(-dt_s / tau_c_s)
        self.drive = sigma * math.sqrt(-math.expm1(-2.0 * dt_s / tau_c_s))
        self.state = sigma * np.asarray(z0, dtype=float)  # beta_(-1), stationary

    def step(self, z: NDArray) -> NDArray:
        """The bias rate of the next m intervals, shape (m, 3), from standard normals ``z`` (m, 3)."""
        beta = ar1_filter(self.phi, self.drive * z, self.phi * self.state)
        self.state = beta[-1].copy()
        return beta

    @property
    def value(self) -> NDArray:
        """The bias of the last interval, shape (3,)."""
        return self.state.copy()


class RandomWalkBias:
    """Rate random walk (gyro RRW, accelerometer AcRW) K: Allan deviation ``K sqrt(tau / 3)``.

    Parameters
    ----------
    k : K, rad/s/sqrt(s) or m/s^2/sqrt(s)
    dt_s : IMU interval T, s
    rng : the generator this term draws from ((m, 3) normals per call)
    """

    def __init__(self, k: float, dt_s: float, rng: np.random.Generator):
        self.step_sigma = k * math.sqrt(dt_s)
        self.rng = rng
        self.state = np.zeros(3)  # zero at switch-on: the turn-on bias holds the initial value

    def step(self, m: int) -> NDArray:
        """The bias rate of the next ``m`` intervals, shape (m, 3)."""
        beta = self.state + np.cumsum(self.step_sigma * self.rng.standard_normal((m, 3)), axis=0)
        if m:
            self.state = beta[-1].copy()
        return beta

    @property
    def value(self) -> NDArray:
        """The bias of the last interval, shape (3,)."""
        return self.state.copy()
