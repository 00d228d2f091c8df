"""numba kernels compiled, or loaded from numba's disk cache, on first use.

``@jit.njit(cache=True, ...)`` is ``@numba.njit(cache=True, ...)`` without importing numba when the
module is imported.  Measured on the 2-core machine (quiet): importing numba costs ~0.3 s, and the
first call of any compiled kernel, even one loaded from numba's disk cache, ~0.5 s more (numba loads
its ~250 implementation registries, and scipy.linalg to find BLAS; 1-2 s each under load).  A
command that calls no kernel (``alignlab run`` of a short coarse scenario, ``--help``, ``schema``)
should pay neither.

A decorated function is a :class:`Kernel` until the first kernel of the process is needed: then
numba is imported and every :class:`Kernel` (and :class:`Lazy` value, e.g. a C symbol's numba type)
in the global namespace of every module that defined one is replaced by the real object, so that a
kernel that calls another finds a numba dispatcher in its globals when numba compiles it (numba
resolves globals at compile time).  Code that imported a kernel by name into a module without
kernels of its own keeps the :class:`Kernel`, whose call forwards to the dispatcher.  After that
first use, ``njit`` returns numba's dispatcher directly.

The compiled code is numba's own, with the same options, so results do not depend on when a kernel
was loaded.  :func:`compiled` gives the dispatcher of a kernel (for passing one kernel to another as
an argument); :func:`key` the Python function behind either (a dictionary key that survives the
replacement).
"""

from __future__ import annotations

import functools
import importlib
import math
import os
import sys
from collections.abc import Callable
from typing import Any

#: what the Python / numpy fallbacks of the kernels may spend in one process before numba is loaded
#: instead (s, estimated from the size of each call): about the ~0.8 s that loading numba and its
#: registries costs on a quiet machine, less a margin.  ``ALIGNLAB_JIT_FALLBACK_S`` overrides it
#: (0: always the kernels; ``inf``: the fallbacks whenever there is one).
FALLBACK_BUDGET_S = 0.3
_spent_s = 0.0

#: modules that defined a Kernel or a Lazy value before numba was loaded (their globals are replaced)
_MODULES: list[str] = []
_numba: Any = None


class Lazy:
    """A value made with numba once it is loaded: ``factory(numba)`` (e.g. an ``ExternalFunction`` type)."""

    def __init__(self, factory: Callable[[Any], Any]):
        self.factory = factory
        self._value: Any = None
        self._made = False
        _note_module(getattr(factory, "__module__", None))

    def value(self) -> Any:
        """The value (numba is loaded first)."""
        if not self._made:
            _load()
            if not self._made:
                self._value, self._made = self.factory(_numba), True
        return self._value


class Kernel:
    """A function to be compiled with ``numba.njit(**options)`` at its first use (module docstring)."""

    def __init__(self, py_func: Callable, options: dict[str, Any]):
        self.py_func = py_func
        self.options = options
        self._dispatcher: Any = None
        functools.update_wrapper(self, py_func)
        _note_module(py_func.__module__)

    @property
    def dispatcher(self) -> Any:
        """numba's dispatcher of this kernel (numba is loaded first)."""
        if self._dispatcher is None:
            _load()
            if self._dispatcher is None:
                self._dispatcher = _numba.njit(**self.options)(self.py_func)
        return self._dispatcher

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        d = self._dispatcher
        return (d if d is not None else self.dispatcher)(*args, **kwargs)

    def __repr__(self) -> str:
        return f"<numba kernel {self.py_func.__module__}.{self.py_func.__qualname__}, not loaded yet>"


def njit(**options: Any) -> Callable[[Callable], Any]:
    """``numba.njit(**options)``, applied at the kernel's first use (module docstring)."""

    def wrap(f: Callable) -> Any:
        if _numba is not None:
            return _numba.njit(**options)(f)
        return Kernel(f, options)

    return wrap


def fallback(cost_s: float) -> bool:
    """Whether a kernel with a bit-identical Python / numpy fallback should use the fallback for a call
    estimated to cost ``cost_s`` seconds that way: while numba is not loaded and the fallbacks of this
    process stay within :data:`FALLBACK_BUDGET_S` (then the cost is counted).  Both ways give the same
    bits, so the choice changes only the time."""
    global _spent_s
    if _numba is not None:
        return False
    env = os.environ.get("ALIGNLAB_JIT_FALLBACK_S")
    try:
        budget = float(env) if env else FALLBACK_BUDGET_S
    except ValueError:
        budget = FALLBACK_BUDGET_S
    if not (_spent_s + cost_s <= budget or math.isinf(budget) and budget > 0):
        return False
    _spent_s += cost_s
    return True


def compiled(fn: Any) -> Any:
    """The numba dispatcher of a kernel (a :class:`Kernel` or a dispatcher already); None stays None."""
    return fn.dispatcher if isinstance(fn, Kernel) else fn


def key(fn: Any) -> Any:
    """The Python function of a kernel, the same before and after numba is loaded."""
    return getattr(fn, "py_func", fn)


def loaded() -> bool:
    """True once numba has been imported for a kernel of this process."""
    return _numba is not None


def _note_module(name: str | None) -> None:
    if name and name not in _MODULES:
        _MODULES.append(name)


def _load() -> None:
    """Import numba and replace the kernels and lazy values in the modules that defined them."""
    global _numba
    if _numba is not None:
        return
    _numba = importlib.import_module("numba")  # here, not at module level: ~0.3-1 s (module docstring)
    for name in _MODULES:
        mod = sys.modules.get(name)
        if mod is None:
            continue
        space = vars(mod)
        for attr, obj in list(space.items()):
            if isinstance(obj, Kernel):
                space[attr] = obj.dispatcher
            elif isinstance(obj, Lazy):
                space[attr] = obj.value()
