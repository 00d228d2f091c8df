"""The compiled AR(1) filter is scipy.signal.lfilter([1], [1, -a], x, zi=z) bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from alignlab.models.sensors.ar1 import ar1_filter


@pytest.mark.parametrize("a", [0.0, 0.3, 0.999999, -0.5])
def test_ar1_matches_lfilter_bit_for_bit(a):
    rng = np.random.default_rng(3)
    x = rng.standard_normal((257, 3)) * 1e-3
    z = rng.standard_normal(3)
    ref, zf = lfilter([1.0], [1.0, -a], x, axis=0, zi=z[None, :])
    y = ar1_filter(a, x, z)
    assert y.tobytes() == ref.tobytes()
    assert (a * y[-1]).tobytes() == zf[0].tobytes()


def test_ar1_closed_form():
    # a unit impulse with y[-1] = 1: y[k] = a^(k+1) + a^k for the impulse at k = 0 ... checked by hand
    a = 0.5
    x = np.zeros((4, 1))
    x[0, 0] = 1.0
    y = ar1_filter(a, x, np.array([a * 1.0]))
    assert y[:, 0].tolist() == [1.5, 0.75, 0.375, 0.1875]


def test_python_loop_and_kernel_give_the_same_bits():
    """A short run filters without loading numba (the Python loop): the same bits as the kernel."""
    rng = np.random.default_rng(5)
    x = rng.standard_normal((513, 7)) * 1e-2
    z = rng.standard_normal(7)
    for a in (0.0, 0.3, 0.999999, -0.5):
        y_py = ar1_filter(a, x, z, compiled=False)
        y_nb = ar1_filter(a, x, z, compiled=True)
        assert y_py.tobytes() == y_nb.tobytes()
        ref, _ = lfilter([1.0], [1.0, -a], x, axis=0, zi=z[None, :])
        assert y_py.tobytes() == ref.tobytes()
