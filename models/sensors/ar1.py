"""First-order recursive (AR(1)) filter along the first axis, compiled and cached.

``ar1_filter(a, x, z)`` is ``scipy.signal.lfilter([1.0], [1.0, -a], x, axis=0, zi=z[None, :])[0]``
bit for bit (the same operations in the same order: ``y[k] = z + x[k]``, ``z = a y[k]``), without
importing :mod:`scipy.signal` (about 3 s of start-up): the sensor error models (Gauss-Markov biases,
correlated GNSS errors) need nothing else from it.

A short run does not load numba for it either (:mod:`alignlab.models.jit`): while the process has
not loaded a kernel and its fallbacks stay within their budget (:func:`alignlab.models.jit.fallback`),
the same loop runs on Python floats, which is the same IEEE arithmetic in the same order (the same
bits, ``tests/models/test_ar1.py``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from alignlab.models import jit
from alignlab.models.jit import njit

#: estimated cost of the Python loop per element, s (measured ~0.1 us on the 2-core machine, quiet)
PYTHON_ELEMENT_S = 1.5e-7


@njit(cache=True, nogil=True)
def _ar1(a, x, z, y):  # pragma: no cover - compiled
    n, m = x.shape
    for j in range(m):
        s = z[j]
        for k in range(n):
            v = s + x[k, j]
            y[k, j] = v
            s = a * v
    return y


def _ar1_python(a: float, x: NDArray, z: NDArray, y: NDArray) -> NDArray:
    """:func:`_ar1` on Python floats (the same operations in the same order)."""
    for j in range(x.shape[1]):
        s = float(z[j])
        col = x[:, j].tolist()
        for k, xk in enumerate(col):
            v = s + xk
            col[k] = v
            s = a * v
        y[:, j] = col
    return y


def ar1_filter(a: float, x: NDArray, z: NDArray, *, compiled: bool | None = None) -> NDArray:
    """``y[k] = a y[k-1] + x[k]`` along axis 0 with ``y[-1]`` such that ``a y[-1] = z``.

    Parameters
    ----------
    a : the pole; x : input, shape (n, m); z : initial condition ``a y[-1]``, shape (m,)
    compiled : True: the numba kernel; False: the Python loop; None (default): the Python loop while
        :func:`alignlab.models.jit.fallback` allows it (the same bits either way)

    Returns
    -------
    y : shape (n, m), float64
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    z = np.ascontiguousarray(z, dtype=np.float64).reshape(x.shape[1])
    if compiled is None:
        compiled = not jit.fallback(x.size * PYTHON_ELEMENT_S)
    return (_ar1 if compiled else _ar1_python)(float(a), x, z, np.empty_like(x))
