"""What every command prints and returns: deterministic JSON, exit statuses, progress on stderr.

Results go to stdout (``--json``: exactly one JSON object, :func:`dumps`); progress and messages
go to stderr.  Exit status (DESIGN.md "Command line"): :data:`EXIT_OK` done, :data:`EXIT_EXPECT`
an expectation failed, :data:`EXIT_BAD_INPUT` bad input, :data:`EXIT_BROKEN_PIPE` stdout closed by its
reader.  Output files named on the command line are checked before any work (:func:`output_file`).
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from alignlab.models.errors import ConfigError

EXIT_OK, EXIT_EXPECT, EXIT_BAD_INPUT = 0, 1, 2
#: the reader of stdout closed the pipe: 128 + SIGPIPE, what a shell reports for a tool SIGPIPE ended
EXIT_BROKEN_PIPE = 141

T = TypeVar("T")


def dumps(obj: Any) -> str:
    """Deterministic JSON: NaN/inf become null; same input, same bytes."""
    return json.dumps(_clean(obj), allow_nan=False, separators=(", ", ": "))


def _clean(o):
    if isinstance(o, float):
        return o if o == o and o not in (float("inf"), float("-inf")) else None
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_clean(v) for v in o]
    if hasattr(o, "item") and callable(o.item):
        return _clean(o.item())
    return o


def output_file(path: str | Path, flag: str) -> Path:
    """An output file named on the command line, checked before any work is done.

    Its folder is created if missing; the file is opened for writing once (and removed again if
    it did not exist), so that a path that cannot be written fails now, not after the run.

    Parameters
    ----------
    path : the path given; flag : the option that gave it (``--log``), for the message

    Raises
    ------
    ConfigError
        one line naming ``flag``, the path and the reason (a directory, a folder that cannot be
        created, no permission, a read-only file system ...).
    """
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"{flag} {path}: is a directory; give a file name, e.g. {p / 'run.mcap'}", key=flag)
    existed = p.exists()
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        with open(p, "ab"):
            pass
    except OSError as e:
        raise ConfigError(f"{flag} {path}: cannot be written ({e.strerror or type(e).__name__})", key=flag) from None
    if not existed:
        os.unlink(p)
    return p


#: a bar appears after this many seconds (tqdm's ``delay``): a short command shows none
BAR_DELAY_S = 3.0


class _DelayedBar:
    """A tqdm bar made only once :data:`BAR_DELAY_S` have passed: before that tqdm would show nothing
    (its ``delay``), so a short command does not import tqdm at all (~20-45 ms of start-up,
    ``python -X importtime``).  ``update`` and ``close`` as tqdm's."""

    def __init__(self, **kwargs):
        self.kwargs = kwargs
        self.t0 = time.time()
        self.n = 0.0
        self.bar = None

    def update(self, n: float = 1) -> None:
        if self.bar is not None:
            self.bar.update(n)
            return
        self.n += n
        if time.time() - self.t0 >= BAR_DELAY_S:
            from tqdm import tqdm  # here, not at module level: see the class docstring

            self.bar = tqdm(initial=self.n, delay=BAR_DELAY_S, **self.kwargs)
            # as if made at the start of the job: elapsed, rate, and when tqdm shows it (delay, mininterval)
            self.bar.start_t = self.bar.last_print_t = self.t0
            self.bar.update(0)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def progress_bar(total: float, unit: str, desc: str) -> _DelayedBar:
    """A tqdm bar on stderr, shown after :data:`BAR_DELAY_S`: live on a terminal; in a log file an update
    every 15 s at most."""
    tty = sys.stderr.isatty()
    return _DelayedBar(total=total, unit=unit, desc=desc, file=sys.stderr, mininterval=1.0 if tty else 15.0,
                       leave=not tty, dynamic_ncols=tty, ascii=not tty,
                       bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} {unit} [{elapsed}<{remaining}]")


def run_with_progress(sc: Any, job: Callable[[Callable[[float], None]], T], desc: str | None = None) -> T:
    """Call ``job(progress)`` with a progress callback (simulated time, s) that drives a bar on stderr
    over the scenario's ``duration_s``, labelled ``desc`` (default the scenario's name)."""
    bar = progress_bar(sc.duration_s, "sim-s", desc or sc.name)
    last = [0.0]

    def progress(t: float) -> None:
        bar.update(t - last[0])
        last[0] = t

    try:
        return job(progress)
    finally:
        bar.close()
