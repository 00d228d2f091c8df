"""A random population of valid scenarios, run as a test and as a benchmark (issue 14, item 7).

:func:`run_population` draws ``n`` members of a seed
(:mod:`alignlab.envs.tools.population_sampler`), validates each through the
project's loader and runs it through the one runner
(:class:`alignlab.envs.run.runner.Run`), each in its own ``try``: a crash is
counted with its type and the member's index and never stops the population;
each run has a wall-time limit.  With ``jobs > 1`` the members run on local
worker processes (forked, as in :mod:`alignlab.envs.run.montecarlo`), one
pipe per worker, so that a worker that dies or overruns its limit by more
than :data:`HARD_LIMIT_GRACE_S` is killed, its member counted, and a fresh
worker takes its place.

How a member is classified (one status each, in this order):

* ``refused``: the loader refused it (ConfigError) -- a finding about the sampler
  or the loader, reported by message class;
* ``crash``: any other exception while validating or running (type, message, where);
* ``timeout``: the run overran ``time_limit_s``;
* ``invalid``: the result's ``final.valid`` is False (a missing field counts as valid);
* ``valid``: everything else.

Among the runs that finished (valid or invalid), a **lock-out** (:func:`lockout_reason`)
is a filter whose final position error exceeds :data:`LOCKOUT_SIGMAS` times its own
sigma and :data:`LOCKOUT_POSITION_M`, or whose velocity error exceeds ``LOCKOUT_SIGMAS``
sigmas and :data:`LOCKOUT_VELOCITY_MPS`, or that refused more updates of an aiding sensor
than it accepted (at least :data:`LOCKOUT_REFUSED_MIN` refused).  A run whose
``final.warnings`` names a re-initialisation (:data:`REINIT_PATTERN`), or an invalid run whose
warnings name the lock-out itself (:data:`LOCKOUT_PATTERN`: a filter with no aid to restart from),
detected its lock-out: it is counted as "recovered" when the criteria no longer hold at the end, as
a "detected" lock-out otherwise.

Among valid runs, per strategy: the normalised RMS (error / sigma) of heading, roll and
pitch, the share within 3 sigma, and the worst ``|error| / sigma`` with its member's
index.  A zero sigma with a non-zero error is an infinite normalised error; a missing
or infinite sigma (the strategy says it does not know) leaves that angle out.

``python -m alignlab.envs.tools.population --n N --seed S [--jobs J] [--json]`` runs it;
``--member K [--out PATH]`` writes member K's scenario (TOML) instead.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import multiprocessing.connection as mpc
import os
import re
import signal
import sys
import threading
import time
import traceback
import warnings
from collections import Counter, deque
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from tqdm import tqdm

from alignlab.envs.run.runner import Run
from alignlab.envs.scenario.schema import validate_scenario
from alignlab.envs.tools.population_sampler import (
    DURATION_RANGE_S,
    STRATEGY_VEHICLES,
    population_member,
    population_scenario,
    population_toml,
    write_population_scenario,
)
from alignlab.models.errors import ConfigError

__all__ = ["PopulationConfig", "load_report", "lockout_reason", "main", "main_population", "normalised_errors", "population_scenario",
           "run_member", "run_population", "summarise", "text_table", "write_population_scenario"]

ANGLES = ("heading", "roll", "pitch")
#: lock-out thresholds (see the module docstring)
LOCKOUT_SIGMAS = 10.0
LOCKOUT_POSITION_M = 100.0
LOCKOUT_VELOCITY_MPS = 10.0
LOCKOUT_REFUSED_MIN = 50
#: filter updates that are not an aiding sensor (the filter's own static constraints)
CONSTRAINT_UPDATES = ("zupt", "zaru", "nhc")
#: a warning that names a re-initialisation of the filter
REINIT_PATTERN = re.compile(r"re-?initiali[sz]|reinit|re-?start|reset", re.IGNORECASE)
#: a warning of an invalid result that names its lock-out (a filter with no aid to restart from, e.g. a
#: static-update filter on a drifting hull: "... refused in a row ... (a lock-out)", "... the filter diverged")
LOCKOUT_PATTERN = re.compile(r"lock-?out|diverged", re.IGNORECASE)
#: default wall-time limit of one run (s)
TIME_LIMIT_S = 120.0
#: a worker is killed this long after its run's limit (the in-process limit did not fire)
HARD_LIMIT_GRACE_S = 30.0
#: a valid run beyond this many sigmas is listed among the worst
WORST_LISTED = 10


@dataclass(frozen=True)
class PopulationConfig:
    """What every member of one population shares (picklable: it goes to the workers).

    Attributes
    ----------
    seed : population seed
    duration_range_s : (low, high) simulated duration of a member, s
    time_limit_s : wall-time limit of one run, s
    """

    seed: int
    duration_range_s: tuple[float, float] = DURATION_RANGE_S
    time_limit_s: float = TIME_LIMIT_S


class RunTimeLimit(BaseException):
    """Raised in a run that overran its wall-time limit (a BaseException: code under test that
    catches ``Exception`` cannot swallow it)."""


# --------------------------------------------------------------------------- one member


def normalised_errors(final: dict) -> dict[str, float | None]:
    """``error / sigma`` of heading, roll and pitch from a result's ``final``.

    None where the angle has no error or no finite sigma; ``inf`` for a zero sigma with a
    non-zero error (0 for both zero).
    """
    out: dict[str, float | None] = {}
    for a in ANGLES:
        e, s = final.get(f"{a}_error_deg"), final.get(f"{a}_sigma_deg")
        if e is None or s is None or not math.isfinite(e) or not math.isfinite(s):
            out[a] = None
        elif s > 0:
            out[a] = float(e) / float(s)
        else:
            out[a] = 0.0 if e == 0 else math.copysign(math.inf, e)
    return out


def lockout_reason(final: dict, velocity_sigma_mps: float | None = None, position_sigma_m: float | None = None,
                   updates: dict | None = None, refused: dict | None = None) -> str | None:
    """Why a finished run is a filter lock-out, or None (criteria in the module docstring).

    Parameters
    ----------
    final : the result's ``final`` (``position_error_m``, ``velocity_error_mps``), m and m/s
    velocity_sigma_mps, position_sigma_m : the estimate's own sigmas (None: not given)
    updates, refused : accepted and refused filter updates by kind (``gnss-position``, ...)
    """
    reasons = []
    pe, ve = final.get("position_error_m"), final.get("velocity_error_mps")
    ps = position_sigma_m if position_sigma_m is not None and math.isfinite(position_sigma_m) else 0.0
    vs = velocity_sigma_mps if velocity_sigma_mps is not None and math.isfinite(velocity_sigma_mps) else 0.0
    if pe is not None and pe > LOCKOUT_POSITION_M and pe > LOCKOUT_SIGMAS * ps:
        reasons.append(f"position error {pe:.4g} m at sigma {ps:.3g} m")
    if ve is not None and ve > LOCKOUT_VELOCITY_MPS and ve > LOCKOUT_SIGMAS * vs:
        reasons.append(f"velocity error {ve:.4g} m/s at sigma {vs:.3g} m/s")
    for kind, n in sorted((refused or {}).items()):
        ok = (updates or {}).get(kind, 0)
        if kind not in CONSTRAINT_UPDATES and n >= LOCKOUT_REFUSED_MIN and n > ok:
            reasons.append(f"{n} {kind} updates refused, {ok} accepted")
    return "; ".join(reasons) or None


def _error(exc: BaseException, stage: str) -> dict:
    """The record of an exception: type, first line of the message, where it was raised, stage."""
    msg = str(exc).strip().splitlines()
    return {"type": type(exc).__name__, "message": msg[0][:300] if msg else "", "where": _where(exc), "stage": stage}


def _where(exc: BaseException) -> str:
    tb = traceback.extract_tb(exc.__traceback__)
    if not tb:
        return ""
    f = tb[-1]
    path = f.filename
    for root in ("/estimator/", "/models/", "/envs/", "/site-packages/"):
        if root in path:
            path = path[path.index(root) + 1:]
            break
    return f"{path}:{f.lineno}"


class _Alarm:
    """Raise :class:`RunTimeLimit` in this thread after ``seconds`` (main thread only; a no-op elsewhere).

    An alarm already set by someone else (pytest-timeout uses SIGALRM) is put back on exit,
    less the time spent inside, and fires within ours if it is due first.
    """

    def __init__(self, seconds: float) -> None:
        self.seconds = float(seconds)
        self.armed = (self.seconds > 0 and threading.current_thread() is threading.main_thread()
                      and hasattr(signal, "setitimer"))
        self.old_handler = None
        self.old_delay = 0.0
        self.t0 = 0.0

    def __enter__(self) -> _Alarm:
        if self.armed:
            def fire(signum, frame):
                raise RunTimeLimit(f"over the time limit of {self.seconds:g} s")

            self.t0 = time.monotonic()
            self.old_handler = signal.signal(signal.SIGALRM, fire)
            self.old_delay = signal.setitimer(signal.ITIMER_REAL, self.seconds)[0]
            if 0 < self.old_delay < self.seconds:  # the earlier alarm is due first: keep its handler
                signal.signal(signal.SIGALRM, self.old_handler)
                signal.setitimer(signal.ITIMER_REAL, self.old_delay)
        return self

    def __exit__(self, *exc) -> None:
        if self.armed:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, self.old_handler)
            if self.old_delay > 0:
                signal.setitimer(signal.ITIMER_REAL, max(1e-3, self.old_delay - (time.monotonic() - self.t0)))


def _base_record(index: int, cfg: PopulationConfig) -> tuple[dict, dict]:
    """The identity part of member ``index``'s record, and its scenario table."""
    m = population_member(cfg.seed, index, cfg.duration_range_s)
    sc = m.scenario
    return {"index": index, "vehicle": sc["vehicle"]["kind"], "strategy": sc["strategy"]["method"],
            "grade": sc["imu"]["grade"], "family": m.family, "tags": list(m.tags),
            "duration_s": sc["duration_s"], "lat_deg": sc["site"]["lat_deg"],
            "sensors": [s for s in ("gnss", "dual_antenna", "odometer", "dvl", "magnetometer") if s in sc],
            "status": None}, sc


def run_member(index: int, cfg: PopulationConfig) -> dict:
    """Validate and run member ``index``; never raises (but KeyboardInterrupt).

    Returns
    -------
    dict : the member's record: ``index``, ``vehicle``, ``strategy``, ``grade``, ``family``, ``tags``,
        ``status`` (refused | crash | timeout | invalid | valid), ``wall_s``; for refusals and
        crashes ``error`` (type, message, where); for finished runs ``final`` (the errors and
        sigmas), ``z`` (:func:`normalised_errors`), ``warnings``, ``lockout`` (reason or None),
        ``reinit_warning`` (bool), ``refused_updates``, ``python_warnings``.
    """
    t0, c0 = time.perf_counter(), time.process_time()
    rec: dict[str, Any] = {"index": index, "status": None}
    stage = "sample"
    try:
        rec, raw = _base_record(index, cfg)
        stage = "validate"
        try:
            sc = validate_scenario(raw, source=f"population seed {cfg.seed} member {index}")
        except ConfigError as e:
            rec["status"] = "refused"
            rec["error"] = {"type": "ConfigError", "message": str(e), "key": e.key}
            return rec
        stage = "run"
        with warnings.catch_warnings(record=True) as caught, _Alarm(cfg.time_limit_s):
            warnings.simplefilter("always")
            run = Run(sc)
            res = run.run()
        _finished(rec, res, run.last_estimate, caught)
    except RunTimeLimit as e:
        rec["status"] = "timeout"
        rec["error"] = {**_error(e, stage), "type": "timeout"}
    except Exception as e:
        rec["status"] = "crash"
        rec["error"] = _error(e, stage)
    finally:
        rec["wall_s"] = round(time.perf_counter() - t0, 3)
        rec["cpu_s"] = round(time.process_time() - c0, 3)
    return rec


def _finished(rec: dict, res: dict, est: Any, caught: list) -> None:
    final = res["final"]
    valid = final.get("valid", True)
    warn = [str(w) for w in (final.get("warnings") or [])]
    rec["status"] = "valid" if valid is not False else "invalid"
    keep = ("heading_error_deg", "roll_error_deg", "pitch_error_deg", "heading_sigma_deg", "roll_sigma_deg",
            "pitch_sigma_deg", "velocity_error_mps", "position_error_m")
    rec["final"] = {k: final.get(k) for k in keep}
    rec["z"] = normalised_errors(final)
    rec["warnings"] = warn
    extra = getattr(est, "extra", None) or {}
    vs = getattr(est, "velocity_sigma_mps", None)
    ps = getattr(est, "position_sigma_m", None)
    rec["final"]["velocity_sigma_mps"] = vs
    rec["final"]["position_sigma_m"] = ps
    rec["refused_updates"] = dict(extra.get("rejected_by_kind") or {})
    rec["lockout"] = lockout_reason(final, vs, ps, extra.get("updates"), extra.get("rejected_by_kind"))
    rec["reinit_warning"] = any(REINIT_PATTERN.search(w) for w in warn) or (
        rec["status"] == "invalid" and any(LOCKOUT_PATTERN.search(w) for w in warn))
    msgs = Counter(f"{w.category.__name__}: {w.message}" for w in caught)
    rec["python_warnings"] = {"count": sum(msgs.values()), "first": [m[:200] for m, _ in msgs.most_common(3)]}


# --------------------------------------------------------------------------- workers


def _call(member_fn: Callable[[int, PopulationConfig], dict], i: int, cfg: PopulationConfig) -> dict:
    """``member_fn(i, cfg)``, or a crash record if it raises (it should not: :func:`run_member` does not)."""
    t0 = time.perf_counter()
    try:
        return member_fn(i, cfg)
    except Exception as e:
        rec = _lost(i, cfg, "crash", "", "", time.perf_counter() - t0)
        rec["error"] = _error(e, "member function")
        return rec


def _worker_main(conn, cfg: PopulationConfig, member_fn: Callable[[int, PopulationConfig], dict]) -> None:
    """A worker process: run the indices it receives until it gets None."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and ends its workers
    while True:
        try:
            i = conn.recv()
        except EOFError:
            return
        if i is None:
            return
        conn.send((i, _call(member_fn, i, cfg)))


class _Worker:
    def __init__(self, ctx, cfg: PopulationConfig, member_fn) -> None:
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker_main, args=(child, cfg, member_fn), daemon=True)
        self.proc.start()
        child.close()
        self.index: int | None = None
        self.t0 = 0.0

    def give(self, i: int) -> None:
        self.index, self.t0 = i, time.monotonic()
        self.conn.send(i)

    def stop(self, kill: bool = False) -> None:
        if kill:
            self.proc.kill()
        else:
            try:
                self.conn.send(None)
            except OSError:
                pass
        self.proc.join(5.0)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(5.0)
        self.conn.close()


def _lost(i: int, cfg: PopulationConfig, status: str, etype: str, message: str, wall: float) -> dict:
    try:
        rec, _ = _base_record(i, cfg)
    except Exception:
        rec = {"index": i}
    rec.update(status=status, error={"type": etype, "message": message, "where": "", "stage": "run"},
               wall_s=round(wall, 3))
    return rec


def _run_pool(indices: Sequence[int], cfg: PopulationConfig, jobs: int, member_fn,
              done: Callable[[dict], None]) -> None:
    """Run ``indices`` on ``jobs`` worker processes; ``done(record)`` for each, in completion order."""
    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    todo = deque(indices)
    hard = cfg.time_limit_s + HARD_LIMIT_GRACE_S
    workers = [_Worker(ctx, cfg, member_fn) for _ in range(min(jobs, len(todo)))]
    try:
        for w in workers:
            w.give(todo.popleft())
        while any(w.index is not None for w in workers):
            busy = [w for w in workers if w.index is not None]
            mpc.wait([w.conn for w in busy] + [w.proc.sentinel for w in busy], timeout=1.0)
            for k, w in enumerate(workers):
                if w.index is None:
                    continue
                rec = None
                replace = False
                try:
                    if w.conn.poll():
                        rec = w.conn.recv()[1]
                except (EOFError, OSError):
                    pass
                if rec is None and not w.proc.is_alive():
                    code = w.proc.exitcode
                    rec = _lost(w.index, cfg, "crash", "WorkerDied",
                                f"worker process died (exit code {code})", time.monotonic() - w.t0)
                    replace = True
                elif rec is None and time.monotonic() - w.t0 > hard:
                    rec = _lost(w.index, cfg, "timeout", "timeout",
                                f"over the hard limit of {hard:g} s (worker killed)", time.monotonic() - w.t0)
                    replace = True
                if rec is None:
                    continue
                w.index = None
                done(rec)
                if replace:
                    w.stop(kill=True)
                    if todo:
                        workers[k] = w = _Worker(ctx, cfg, member_fn)
                if todo:
                    w.give(todo.popleft())
    finally:
        for w in workers:
            w.stop(kill=w.index is not None)


def _warm_up() -> None:
    """Load the vehicles' numba kernels (cached on disk; compiled once per machine, about 1-3 s each)
    once in the parent, so that forked workers start with them."""
    for kind in ("car", "boat", "quadrotor"):
        raw = {"name": f"warm-{kind}", "duration_s": 1.0, "vehicle": {"kind": kind},
               "manoeuvre": [{"hold_s": 1.0}], "imu": {"grade": "ideal"}, "strategy": {"method": "free-inertial"}}
        try:
            Run(validate_scenario(raw)).run()
        except Exception:  # a crash here shows again, counted, in the members
            pass


def run_population(n: int, seed: int, jobs: int = 1, *, duration_range_s: tuple[float, float] = DURATION_RANGE_S,
                   time_limit_s: float = TIME_LIMIT_S, progress: bool = True,
                   member_fn: Callable[[int, PopulationConfig], dict] = run_member) -> dict:
    """Draw and run ``n`` members of population ``seed``; the report (:func:`summarise`).

    Parameters
    ----------
    n : number of members (indices 0 .. n-1), >= 1
    seed : population seed, >= 0
    jobs : local worker processes (1: in this process)
    duration_range_s : (low, high) simulated duration of a member, s
    time_limit_s : wall-time limit of one run, s
    progress : show progress on stderr
    member_fn : runs one member, ``member_fn(index, config) -> record`` (default :func:`run_member`;
        a module-level function, so that workers can receive it)

    Raises
    ------
    ConfigError : n < 1, seed < 0, jobs < 1 or time_limit_s <= 0
    """
    for name, v, ok, need in (("--n", n, n >= 1, ">= 1"), ("--seed", seed, seed >= 0, ">= 0"),
                              ("--jobs", jobs, jobs >= 1, ">= 1"), ("--time-limit", time_limit_s, time_limit_s > 0, "> 0")):
        if not ok:
            raise ConfigError(f"{name} must be {need}, got {v}", key=name)
    cfg = PopulationConfig(int(seed), (float(duration_range_s[0]), float(duration_range_s[1])), float(time_limit_s))
    records: dict[int, dict] = {}
    bar = None
    if progress:
        bar = tqdm(total=n, unit="run", desc=f"population {seed}", file=sys.stderr, mininterval=1.0 if
                   sys.stderr.isatty() else 15.0, delay=1.0)
    counts: Counter = Counter()

    def done(rec: dict) -> None:
        records[rec["index"]] = rec
        counts[rec["status"]] += 1
        if bar is not None:
            bar.set_postfix_str(", ".join(f"{k} {v}" for k, v in sorted(counts.items())), refresh=False)
            bar.update(1)

    t0 = time.perf_counter()
    try:
        if jobs <= 1 or n == 1:
            for i in range(n):
                done(_call(member_fn, i, cfg))
        else:
            _warm_up()
            _run_pool(range(n), cfg, jobs, member_fn, done)
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    report = summarise([records[i] for i in range(n)])
    cpu = sum(r.get("cpu_s", 0.0) for r in records.values())
    report["population"] = {**asdict(cfg), "n": n, "jobs": jobs, "wall_s": round(wall, 1),
                            "run_cpu_s": round(cpu, 1), "run_wall_s": round(sum(r.get("wall_s", 0.0) for r in
                                                                               records.values()), 1),
                            "cpu_count": os.cpu_count(), "lockout_rule": _lockout_rule()}
    return report


def _lockout_rule() -> str:
    return (f"position error > {LOCKOUT_SIGMAS:g} sigma and > {LOCKOUT_POSITION_M:g} m, or velocity error > "
            f"{LOCKOUT_SIGMAS:g} sigma and > {LOCKOUT_VELOCITY_MPS:g} m/s, or >= {LOCKOUT_REFUSED_MIN} updates of "
            "an aiding sensor refused and more refused than accepted")


# --------------------------------------------------------------------------- report


def _zmax(rec: dict, finite: bool = False) -> tuple[float, str | None]:
    """The largest ``|error| / sigma`` of a record over the angles and its angle (-1, None if none);
    ``finite``: leave out the zero sigmas."""
    best, which = -1.0, None
    for a in ANGLES:
        z = (rec.get("z") or {}).get(a)
        if z is not None and abs(z) > best and (math.isfinite(z) or not finite):
            best, which = abs(z), a
    return best, which


def _worst(valid: list[dict], finite: bool) -> dict | None:
    r = max(valid, key=lambda r: _zmax(r, finite)[0], default=None)
    if r is None or _zmax(r, finite)[1] is None:
        return None
    zm, a = _zmax(r, finite)
    return {"z": zm, "angle": a, "index": r["index"]}


def _stats_row(recs: list[dict]) -> dict:
    row: dict[str, Any] = {"members": len(recs)}
    st = Counter(r["status"] for r in recs)
    for k in ("refused", "crash", "timeout", "invalid", "valid"):
        row[k] = st.get(k, 0)
    ran = [r for r in recs if r["status"] in ("valid", "invalid")]
    row["lockouts"] = sum(1 for r in ran if r.get("lockout") and not r.get("reinit_warning"))
    row["lockouts_detected"] = sum(1 for r in ran if r.get("lockout") and r.get("reinit_warning"))
    row["recovered"] = sum(1 for r in ran if not r.get("lockout") and r.get("reinit_warning"))
    valid = [r for r in ran if r["status"] == "valid"]
    row["valid_without_heading"] = sum(1 for r in valid if r["z"]["heading"] is None)
    for a in ANGLES:
        z = np.array([r["z"][a] for r in valid if r["z"][a] is not None], dtype=float)
        fin = z[np.isfinite(z)]
        row[f"{a}_n"] = int(len(z))
        row[f"{a}_nrms"] = float(np.sqrt(np.mean(z * z))) if len(z) else None  # inf if a sigma was 0
        row[f"{a}_nrms_finite"] = float(np.sqrt(np.mean(fin * fin))) if len(fin) else None
        row[f"{a}_within_3sigma"] = float(np.mean(np.abs(z) <= 3.0)) if len(z) else None
    row["worst"] = _worst(valid, finite=False)
    row["worst_nonzero_sigma"] = _worst(valid, finite=True)
    row["beyond_6sigma"] = sum(1 for r in valid if _zmax(r)[0] > 6.0)
    row["zero_sigma"] = sum(1 for r in valid if math.isinf(_zmax(r)[0]))
    return row


def _message_class(msg: str) -> str:
    """A refusal message with its numbers and quoted values blanked, to group like refusals."""
    s = re.sub(r"\[\d+\]", "[k]", msg)
    s = re.sub(r"'[^']*'", "'…'", s)
    return re.sub(r"-?\d+(\.\d+)?(e-?\d+)?", "#", s)


def summarise(records: Sequence[dict]) -> dict:
    """The report of a population's member records (:func:`run_member`).

    Returns
    -------
    dict : ``strategies`` (one row per strategy, :func:`_stats_row`), ``total``, ``worst_valid``
        (the :data:`WORST_LISTED` valid runs of largest finite ``|error| / sigma``), ``zero_sigma``
        (valid runs with an error on a zero sigma), ``crashes``, ``timeouts``, ``refused_classes``,
        ``lockouts``, ``members`` (every record)
    """
    recs = list(records)
    by: dict[str, list[dict]] = {}
    for r in recs:
        by.setdefault(r.get("strategy", "?"), []).append(r)
    order = [s for s in STRATEGY_VEHICLES if s in by] + sorted(s for s in by if s not in STRATEGY_VEHICLES)
    valid = [r for r in recs if r["status"] == "valid"]
    worst = sorted((r for r in valid if _zmax(r, True)[1] is not None),
                   key=lambda r: -_zmax(r, True)[0])[:WORST_LISTED]
    classes: dict[str, dict] = {}
    for r in recs:
        if r["status"] == "refused":
            c = classes.setdefault(_message_class(r["error"]["message"]),
                                   {"count": 0, "example_index": r["index"], "example": r["error"]["message"]})
            c["count"] += 1
    return {
        "strategies": {s: _stats_row(by[s]) for s in order},
        "total": _stats_row(recs),
        "worst_valid": [_worst_entry(r, finite=True) for r in worst],
        "zero_sigma": [_worst_entry(r) for r in valid if math.isinf(_zmax(r)[0])],
        "crashes": [_brief(r) for r in recs if r["status"] == "crash"],
        "timeouts": [_brief(r) for r in recs if r["status"] == "timeout"],
        "refused_classes": sorted(classes.values(), key=lambda c: -c["count"]),
        "lockouts": [{**_brief(r), "lockout": r["lockout"], "reinit_warning": r.get("reinit_warning", False)}
                     for r in recs if r.get("lockout")],
        "members": recs,
    }


def _brief(r: dict) -> dict:
    out = {k: r.get(k) for k in ("index", "vehicle", "strategy", "grade", "family")}
    if "error" in r:
        out["error"] = r["error"]
    return out


def _worst_entry(r: dict, finite: bool = False) -> dict:
    zm, a = _zmax(r, finite)
    f = r["final"]
    return {**_brief(r), "tags": r.get("tags", []), "z": zm, "angle": a,
            "error_deg": f.get(f"{a}_error_deg"), "sigma_deg": f.get(f"{a}_sigma_deg"),
            "z_all": r["z"], "lockout": r.get("lockout"), "duration_s": r.get("duration_s"),
            "lat_deg": r.get("lat_deg"), "sensors": r.get("sensors")}


def _f(x: float | None, fmt: str = ".2f") -> str:
    """A number for the table: ``-`` for None, ``inf``, at most 8 characters in the default format."""
    if x is None:
        return "-"
    if math.isinf(x):
        return "inf"
    if fmt == ".2f" and abs(x) >= 1e4:
        return format(x, ".2e")
    return format(x, fmt)


def text_table(report: dict) -> str:
    """The report as a text table (one row per strategy, then the worst valid runs, crashes, refusals)."""
    head = (f"{'strategy':<15}{'n':>5}{'refus':>6}{'crash':>6}{'tmout':>6}{'inval':>6}{'valid':>6}{'no-h':>5}"
            f"{'lock':>5}{'det':>4}{'rec':>4} | {'nRMS h':>9}{'r':>9}{'p':>9} | {'3sig h':>7}{'r':>6}{'p':>6} |"
            f" {'>6s':>4}{'s=0':>4} {'worst |e|/s (angle, member)':<28}")
    lines = [head, "-" * len(head)]
    rows = [*report["strategies"].items(), None, ("ALL", report["total"])]
    for row in rows:
        if row is None:
            lines.append("-" * len(head))
            continue
        name, r = row
        w = r["worst_nonzero_sigma"]
        ws = f"{_f(w['z'], '.3g')} ({w['angle']}, #{w['index']})" if w else "-"
        lines.append(
            f"{name:<15}{r['members']:>5}{r['refused']:>6}{r['crash']:>6}{r['timeout']:>6}{r['invalid']:>6}"
            f"{r['valid']:>6}{r['valid_without_heading']:>5}{r['lockouts']:>5}{r['lockouts_detected']:>4}"
            f"{r['recovered']:>4} | {_f(r['heading_nrms_finite']):>9}{_f(r['roll_nrms_finite']):>9}"
            f"{_f(r['pitch_nrms_finite']):>9} | "
            f"{_f(r['heading_within_3sigma']):>7}{_f(r['roll_within_3sigma']):>6}{_f(r['pitch_within_3sigma']):>6} |"
            f" {r['beyond_6sigma']:>4}{r['zero_sigma']:>4} {ws:<28}")
    p = report.get("population")
    if p:
        lines.insert(0, f"population seed {p['seed']}: {p['n']} members, durations {p['duration_range_s'][0]:g}-"
                        f"{p['duration_range_s'][1]:g} s, {p['jobs']} job(s), wall {p['wall_s']:g} s (runs: CPU "
                        f"{p.get('run_cpu_s', 0):g} s, wall {p.get('run_wall_s', 0):g} s), time limit "
                        f"{p['time_limit_s']:g} s per run")
    lines += ["", "columns: refus = refused up front by the loader, tmout = over the time limit, inval = flagged "
              "invalid (final.valid false), no-h = valid without a heading sigma, lock = lock-outs not detected, "
              "det = detected (re-initialisation warning) but not recovered, rec = recovered; nRMS (error/sigma, zero "
              "sigmas left out) and 3sig over valid runs; >6s = valid runs beyond 6 sigma on any angle, s=0 = "
              "valid runs with an error on a zero sigma; worst: largest |error|/sigma on a non-zero sigma"]
    if report["zero_sigma"]:
        lines += ["", "valid runs with an error on a zero sigma:"]
        lines += [f"  #{w['index']:<5} {w['vehicle']:<9} {w['strategy']:<15} {w['grade']:<10} {w['angle']:<7} error "
                  f"{_f(w['error_deg'], '.4g')} deg" for w in report["zero_sigma"]]
    if report["worst_valid"]:
        lines += ["", "worst valid runs (|error| / sigma, non-zero sigma):"]
        for w in report["worst_valid"]:
            lines.append(f"  #{w['index']:<5} {w['vehicle']:<9} {w['strategy']:<15} {w['grade']:<10} {w['family']:<10}"
                         f" {w['angle']:<7} error {_f(w['error_deg'], '.4g')} deg, sigma {_f(w['sigma_deg'], '.3g')}"
                         f" deg ({_f(w['z'], '.3g')} sigma){'; LOCK-OUT: ' + w['lockout'] if w['lockout'] else ''}"
                         f"{' [' + ', '.join(w['tags']) + ']' if w['tags'] else ''}")
    for title, key in (("crashes", "crashes"), ("timeouts", "timeouts")):
        if report[key]:
            lines += ["", f"{title}:"]
            for c in report[key]:
                e = c["error"]
                lines.append(f"  #{c['index']:<5} {c.get('vehicle')} {c.get('strategy')}: {e['type']}: {e['message']}"
                             f"{' at ' + e['where'] if e.get('where') else ''}")
    if report["lockouts"]:
        lines += ["", "lock-outs:"]
        lines += [f"  #{x['index']:<5} {x['vehicle']} {x['strategy']}: {x['lockout']}" for x in report["lockouts"]]
    if report["refused_classes"]:
        lines += ["", "refused up front (by message class):"]
        lines += [f"  {c['count']:>4} x e.g. #{c['example_index']}: {c['example']}" for c in report["refused_classes"]]
    return "\n".join(lines)


def _json_ready(v: Any) -> Any:
    """Infinities and NaN as strings (strict JSON has neither)."""
    if isinstance(v, float) and not math.isfinite(v):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, dict):
        return {k: _json_ready(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_json_ready(x) for x in v]
    return v


def report_json(report: dict) -> str:
    """The report as one strict JSON object (infinities as the strings ``"inf"`` / ``"-inf"``)."""
    import json

    return json.dumps(_json_ready(report), allow_nan=False)


def _from_json(v: Any) -> Any:
    if v in ("inf", "-inf", "nan"):
        return float(v)
    if isinstance(v, dict):
        return {k: _from_json(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_from_json(x) for x in v]
    return v


def load_report(text: str) -> dict:
    """A report from its JSON (:func:`report_json`), infinities restored; ``summarise(r["members"])``
    re-computes its tables."""
    import json

    return _from_json(json.loads(text))


def main_population(n: int, seed: int, jobs: int = 1, json_out: bool = False, *,
                    duration_range_s: tuple[float, float] = DURATION_RANGE_S,
                    time_limit_s: float = TIME_LIMIT_S) -> int:
    """Run a population and print its report on stdout (JSON or a text table); the exit status.

    0 when done (crashes and lock-outs are reported, not an error), 2 for bad input.
    """
    try:
        report = run_population(n, seed, jobs, duration_range_s=duration_range_s, time_limit_s=time_limit_s)
    except ConfigError as e:
        print(f"alignlab bench --population: {e}", file=sys.stderr)
        return 2
    print(report_json(report) if json_out else text_table(report))
    return 0


def main(argv: list[str] | None = None) -> int:
    """The module's command line (``python -m alignlab.envs.tools.population``); the exit status."""
    ap = argparse.ArgumentParser(prog="python -m alignlab.envs.tools.population",
                                 description="Run a random population of valid scenarios (issue 14).")
    ap.add_argument("--n", type=int, default=200, help="members (default 200)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout")
    ap.add_argument("--duration", type=float, nargs=2, metavar=("LOW", "HIGH"), default=DURATION_RANGE_S,
                    help="simulated duration range of a member, s (default 30 300)")
    ap.add_argument("--time-limit", type=float, default=TIME_LIMIT_S, help="wall-time limit of one run, s")
    ap.add_argument("--member", type=int, help="write member K's scenario (TOML) instead of running")
    ap.add_argument("--out", help="with --member: the file to write (default stdout)")
    a = ap.parse_args(argv)
    dr = (float(a.duration[0]), float(a.duration[1]))
    if not 0 < dr[0] <= dr[1]:
        print(f"--duration: need 0 < LOW <= HIGH, got {dr[0]:g} {dr[1]:g}", file=sys.stderr)
        return 2
    if a.member is not None:
        if a.member < 0 or a.seed < 0:
            print("--member and --seed must be >= 0", file=sys.stderr)
            return 2
        if a.out:
            try:
                write_population_scenario(a.seed, a.member, a.out, dr)
            except OSError as e:
                print(f"--out {a.out}: {e.strerror or e}", file=sys.stderr)
                return 2
        else:
            sys.stdout.write(population_toml(a.seed, a.member, dr))
        return 0
    return main_population(a.n, a.seed, a.jobs, a.json, duration_range_s=dr, time_limit_s=a.time_limit)


if __name__ == "__main__":
    sys.exit(main())
