"""Ground truth from MuJoCo kinematics (DESIGN.md "Truth from MuJoCo").

MuJoCo moves the vehicle in a flat world whose axes are the local-level frame
[n] (NWU).  The truth is defined as:

* ``v_n``: MuJoCo world velocity of the IMU site;
* ``C_nb``: IMU site orientation relative to [n];
* latitude, longitude and height: integrated from ``v_n`` with the WGS84
  radii of curvature (trapezoidal rule at the physics rate).

The ideal IMU increments over each physics step follow from the navigation
equations, so that a correct strapdown integration of error-free increments
reproduces the truth:

* attitude: ``C_b(k-1)b(k) = C_nb(k-1)^T Exp(omega_in_n dt) C_nb(k)`` (the
  body rotation relative to inertial space, with [n] turning at
  ``omega_in_n = omega_ie_n + omega_en_n``); ``dtheta_b`` is its rotation vector;
* velocity: ``dv_b = C_b(mid)n [dv_n - (g_n - (2 omega_ie_n + omega_en_n) x v_n) dt]``
  with the mid-step attitude, velocity and position.

Truth is produced chunk by chunk so that a long run never holds every physics
sample in memory.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from alignlab.models import _truth_kernel, earth, jit

#: estimated cost of the numpy version of the truth kernel per physics step, s, moving and at rest
#: (measured ~5 and ~1 us on the 2-core machine, quiet): :func:`alignlab.models.jit.fallback`
NUMPY_STEP_S, NUMPY_REST_STEP_S = 8e-6, 1.5e-6


@dataclass(frozen=True)
class Kinematics:
    """Rigid-body kinematics of the IMU site after each of ``n`` physics steps.

    Attributes
    ----------
    t_s : ndarray, shape (n,), s
    pos_w : ndarray, shape (n, 3), m -- site position in the MuJoCo world (NWU from the origin)
    C_nb : ndarray, shape (n, 3, 3) -- site orientation (site FLU to world NWU)
    v_n : ndarray, shape (n, 3), m/s -- site linear velocity in the world
    extras : dict of ndarray, each shape (n, ...) -- vehicle-specific signals
        (wheel speeds, manoeuvre index, ...) passed through to the truth.
    """

    t_s: NDArray
    pos_w: NDArray
    C_nb: NDArray
    v_n: NDArray
    extras: dict[str, NDArray] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t_s)


@dataclass(frozen=True)
class TruthChunk:
    """Truth at the physics rate for one chunk of ``n`` steps.

    ``dtheta_b[k]`` and ``dv_b[k]`` are the ideal IMU increments over
    ``(t_s[k-1], t_s[k]]`` (rad, m/s), the first one over the step that ends
    at ``t_s[0]``.
    """

    t_s: NDArray
    lat_rad: NDArray
    lon_rad: NDArray
    h_m: NDArray
    pos_w: NDArray
    v_n: NDArray
    C_nb: NDArray
    dtheta_b: NDArray
    dv_b: NDArray
    extras: dict[str, NDArray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_sums", {})  # memo of summed_increments; not a field

    def __len__(self) -> int:
        return len(self.t_s)

    def summed_increments(self, r: int) -> tuple[NDArray, NDArray, NDArray]:
        """Ideal increments summed over groups of ``r`` physics steps: (t_s, dtheta_b, dv_b).

        Memoised, so that a chunk reused by many Monte Carlo runs is summed once;
        the arrays are shared and must not be modified.
        """
        got = self._sums.get(r)
        if got is None:
            n = len(self.t_s)
            if n % r:
                raise ValueError(f"truth chunk of {n} physics steps is not a whole number of groups of {r}")
            m = n // r
            got = (np.array(self.t_s[r - 1 :: r], dtype=float),
                   np.asarray(self.dtheta_b, dtype=float).reshape(m, r, 3).sum(axis=1),
                   np.asarray(self.dv_b, dtype=float).reshape(m, r, 3).sum(axis=1))
            for a in got:
                a.flags.writeable = False
            self._sums[r] = got
        return got


@dataclass(frozen=True)
class TruthState:
    """The truth at one instant (for initial conditions and scoring)."""

    t_s: float
    lat_rad: float
    lon_rad: float
    h_m: float
    v_n: NDArray
    C_nb: NDArray


class TruthIntegrator:
    """Turns successive :class:`Kinematics` chunks into :class:`TruthChunk`.

    Parameters
    ----------
    lat0_rad, lon0_rad, h0_m : geodetic position of the MuJoCo world origin
    initial : Kinematics of length 1 -- the site state before the first step
    """

    def __init__(self, lat0_rad: float, lon0_rad: float, h0_m: float, initial: Kinematics):
        self.lat0_rad = float(lat0_rad)
        self.lon0_rad = float(lon0_rad)
        self.h0_m = float(h0_m)
        p0 = initial.pos_w[-1]
        self._t = float(initial.t_s[-1])
        # the site may not start at the world origin: its latitude follows from its offset
        R_N, R_E = earth.radii(self.lat0_rad)
        self._lat = self.lat0_rad + p0[0] / (R_N + h0_m)
        self._lon = self.lon0_rad - p0[1] / ((R_E + h0_m) * np.cos(self.lat0_rad))
        self._h = self.h0_m + p0[2]
        self._C = np.array(initial.C_nb[-1], dtype=float)
        self._v = np.array(initial.v_n[-1], dtype=float)
        self._pos = np.array(p0, dtype=float)

    @property
    def state(self) -> TruthState:
        """The truth at the end of the last processed chunk."""
        return TruthState(self._t, self._lat, self._lon, self._h, self._v.copy(), self._C.copy())

    def process(self, kin: Kinematics) -> TruthChunk:
        t = np.ascontiguousarray(kin.t_s, dtype=float)
        v = np.ascontiguousarray(kin.v_n, dtype=float)
        C = np.ascontiguousarray(kin.C_nb, dtype=float)
        n = len(t)
        lat, lon, h = np.empty(n), np.empty(n), np.empty(n)
        dtheta_b, dv_b = np.empty((n, 3)), np.empty((n, 3))
        # the numba kernel, or its bit-identical numpy version while a short run need not load numba
        moving = bool(v.any() or self._v.any())
        integrate = _truth_kernel.integrate
        if jit.fallback(n * (NUMPY_STEP_S if moving else NUMPY_REST_STEP_S)):
            integrate = _truth_kernel.integrate_numpy
        integrate(t, v, C, self._t, self._lat, self._lon, self._h, self._v, self._C, lat, lon, h, dtheta_b, dv_b)
        self._t = float(t[-1])
        self._lat, self._lon, self._h = float(lat[-1]), float(lon[-1]), float(h[-1])
        self._v = v[-1].copy()
        self._C = C[-1].copy()
        self._pos = np.asarray(kin.pos_w[-1], dtype=float).copy()
        return TruthChunk(t, lat, lon, h, np.asarray(kin.pos_w, float), v, C, dtheta_b, dv_b, dict(kin.extras))
