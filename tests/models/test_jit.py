"""models/jit.py: numba is imported at the first kernel call, kernels that call kernels compile, and the
fallbacks' budget decides only until numba is loaded (each case in a fresh interpreter)."""

from __future__ import annotations

import os
import subprocess
import sys

_LAZY = """
import sys
from alignlab.models import jit

@jit.njit(cache=False)
def inner(x):
    return 2.0 * x

@jit.njit(cache=False)
def outer(x):
    return inner(x) + 1.0

before = "numba" in sys.modules or jit.loaded()
kind = type(outer).__name__
y = outer(3.0)
print(before, kind, y, jit.loaded(), type(inner).__name__, jit.key(outer) is jit.key(jit.compiled(outer)))
"""

_BUDGET = """
from alignlab.models import jit
a = jit.fallback(0.1)            # within the default 0.3 s
b = jit.fallback(0.25)           # 0.35 s in all: over
c = jit.fallback(0.1)            # 0.2 s: within again
jit.compiled(jit.njit()(lambda x: x)) # numba loaded
d = jit.fallback(1e-9)
print(a, b, c, d)
"""


def _run(code: str, **env: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, **env}, timeout=300)
    return out.stdout.strip().splitlines()[-1]


def test_a_kernel_is_compiled_at_its_first_call_with_the_kernels_it_calls():
    assert _run(_LAZY) == "False Kernel 7.0 True CPUDispatcher True"


def test_fallback_budget_then_the_kernels():
    assert _run(_BUDGET, ALIGNLAB_JIT_FALLBACK_S="") == "True False True False"
    assert _run(_BUDGET, ALIGNLAB_JIT_FALLBACK_S="0") == "False False False False"
    assert _run(_BUDGET, ALIGNLAB_JIT_FALLBACK_S="inf") == "True True True False"
