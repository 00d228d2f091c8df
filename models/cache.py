"""The on-disk cache of results alignlab can reuse between processes (fits, settled vehicles).

Entries are float64 arrays stored as their exact bytes under a name that digests everything they
depend on; a write goes to a temporary file renamed into place, so a reader never sees half an
entry, and an entry that cannot be read or written is simply recomputed.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray


def cache_dir() -> Path:
    """Where alignlab keeps what it can reuse between processes: ``ALIGNLAB_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/alignlab`` (``~/.cache/alignlab``)."""
    env = os.environ.get("ALIGNLAB_CACHE_DIR")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "alignlab"


def read_floats(name: str, size: int) -> NDArray | None:
    """The cached float64 array ``name`` if it is there with ``size`` values, else None."""
    try:
        a = np.frombuffer((cache_dir() / name).read_bytes(), dtype="<f8")
    except OSError:
        return None
    return a.copy() if a.shape == (size,) else None


def write_floats(name: str, a: NDArray) -> None:
    """Store the float64 array ``a`` as ``name`` (atomically; a failure to write is ignored)."""
    path = cache_dir() / name
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_bytes(np.ascontiguousarray(a, dtype="<f8").tobytes())
        os.replace(tmp, path)
    except OSError:
        pass
