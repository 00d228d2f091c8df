"""The on-disk cache of results that are the same in every process: fits and settled physics states.

An entry is a file of float64 bytes named by a key that hashes everything the result depends on,
so a stale entry is never found (a different input is a different file).  An entry that cannot be
read or written is simply recomputed: the cache only saves start-up time, it never changes a result
(what is stored are the exact float64 bytes the computation produced).

Where: ``ALIGNLAB_CACHE_DIR``, else ``$XDG_CACHE_HOME/alignlab`` (``~/.cache/alignlab``).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray


def cache_dir() -> Path:
    """Where alignlab keeps results it can reuse between processes: ``ALIGNLAB_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/alignlab`` (``~/.cache/alignlab``)."""
    env = os.environ.get("ALIGNLAB_CACHE_DIR")
    if env:
        return Path(env)
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "alignlab"


def digest(*parts: bytes | str) -> str:
    """A hex key over ``parts`` (bytes, or text encoded as UTF-8), each length-prefixed so that
    two different splits of the same bytes give different keys."""
    h = hashlib.sha256()
    for p in parts:
        b = p.encode() if isinstance(p, str) else bytes(p)
        h.update(len(b).to_bytes(8, "little"))
        h.update(b)
    return h.hexdigest()[:32]


def load_floats(name: str, size: int | None = None) -> NDArray | None:
    """The float64 array of cache entry ``name`` (a file name), or None if absent, unreadable or not
    ``size`` long."""
    try:
        a = np.frombuffer((cache_dir() / name).read_bytes(), dtype="<f8")
    except OSError:
        return None
    if size is not None and a.shape != (size,):
        return None
    return a.astype(float)


def store_floats(name: str, values: NDArray) -> None:
    """Write cache entry ``name`` (atomically: another process sees the whole file or none); an
    entry that cannot be written is left out."""
    path = cache_dir() / name
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_bytes(np.ascontiguousarray(values, dtype="<f8").tobytes())
        os.replace(tmp, path)
    except OSError:
        pass
