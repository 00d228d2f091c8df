"""The truth on a process of its own: the vehicle physics and the estimator on two cores, one run.

A run is a pipeline of two stages per chunk (:class:`~alignlab.envs.run.runner.Run`): the truth
(MuJoCo, the driver, the truth increments) and the rest (IMU and aiding-sensor synthesis, the
strategy, the score).  Run one after the other, a chunk costs their sum; here the truth of chunk
``k + 1`` is simulated in a forked child process while this process turns chunk ``k`` into
measurements and an estimate, so that a long run costs about the slower of the two.  On the
1800 s drive of ``alignlab bench --drive`` the truth is ~60 % of a serial run at 500 Hz physics
(docs/physics.md "The truth on a second process").

The child runs exactly the generator of :func:`~alignlab.envs.run.runner.simulate_truth` that a
serial run would, on the vehicle built (and settled) here before the fork, so the chunks, and the
run's result, are the same bytes (``tests/envs/test_pipeline.py``).  Each chunk crosses a pipe as
a pickle (~110 kB a simulated second at 500 Hz: well under a millisecond).  The child runs ahead of
the reader by at most one chunk and the pipe's buffer (64 kB on Linux: a 1 s chunk is larger, so
its ``send`` returns only once this process reads it), which bounds the memory.  An exception in the
child (a physics-guard trip, a MuJoCo warning) is raised here, the same type and message, at the
chunk where the serial run would raise it.  Closing the stream early (a caller that stops reading,
an exception in the strategy) or dropping it unread stops the child.

Needs the ``fork`` start method (Linux, macOS): elsewhere :func:`pipelined_truth` returns the
serial stream.  It is used by ``alignlab run SCENARIO --jobs 2`` (a single run) and measured by
``alignlab bench --drive``; the Monte Carlo, the suites and the population keep one process per
run (their parallelism is across runs).
"""

from __future__ import annotations

import os
import pickle
import sys
import weakref
from collections.abc import Iterator

from alignlab.envs.run.runner import TruthSource, simulate_truth
from alignlab.envs.scenario.schema import Scenario
from alignlab.models.truth import TruthChunk

_CHUNK, _END, _ERROR = "chunk", "end", "error"


def _mp():
    # here, not at module level: ~10-20 ms of the start-up of every single run (python -X importtime),
    # as in alignlab.envs.run.montecarlo
    import multiprocessing

    return multiprocessing


def fork_available() -> bool:
    """Whether this platform can fork a child that inherits the built vehicle (Linux, macOS)."""
    return "fork" in _mp().get_all_start_methods()


def _produce(chunks: Iterator[TruthChunk], timers: dict, conn) -> None:  # pragma: no cover - child process
    """The child: send each chunk (with the truth timers so far), then the end or the exception."""
    try:
        for chunk in chunks:
            conn.send((_CHUNK, chunk, dict(timers)))
        conn.send((_END, None, dict(timers)))
    except (BrokenPipeError, EOFError, KeyboardInterrupt):
        pass                                            # the reader has gone (closed early or interrupted)
    except Exception as e:                              # every failure of the truth is the reader's to raise
        try:
            pickle.dumps(e)
        except Exception:                               # an exception that does not pickle: its type and text
            e = RuntimeError(f"{type(e).__name__}: {e}")
        try:
            conn.send((_ERROR, e, dict(timers)))
        except (BrokenPipeError, EOFError):
            pass
    finally:
        conn.close()


def forked_stream(chunks: Iterator[TruthChunk], timers: dict, label: str) -> Iterator[TruthChunk]:
    """The items of ``chunks`` produced in a forked child process and read here (module docstring);
    ``timers`` (the producer's, e.g. ``TruthSource.timers``) is updated here from the child's copy with
    each item.  The child is started at once (it inherits everything built so far); closing the
    returned generator before its end stops it.  ``label`` names the stream in an error."""
    ctx = _mp().get_context("fork")
    recv_end, send_end = ctx.Pipe(duplex=False)
    for stream in (sys.stdout, sys.stderr):             # nothing buffered here is written twice by the child
        if stream is not None:
            stream.flush()
    proc = ctx.Process(target=_produce, args=(chunks, timers, send_end), daemon=True,
                       name=f"alignlab-truth-{os.getpid()}")
    proc.start()
    send_end.close()

    def stop() -> None:
        recv_end.close()
        proc.join(timeout=0.5)
        if proc.is_alive():
            proc.kill()
            proc.join()

    def read() -> Iterator[TruthChunk]:
        try:
            while True:
                try:
                    kind, payload, tm = recv_end.recv()
                except EOFError:
                    raise RuntimeError(f"{label}: the truth process ended without a result "
                                       f"(exit code {proc.exitcode})") from None
                timers.update(tm)
                if kind == _END:
                    return
                if kind == _ERROR:
                    raise payload
                yield payload
        finally:
            stop()

    gen = read()
    weakref.finalize(gen, stop)                         # a stream dropped unread (a run that failed to start)
    return gen


def pipelined_truth(sc: Scenario, run_index: int = 0) -> TruthSource:
    """:func:`~alignlab.envs.run.runner.simulate_truth` with the chunks simulated in a forked child
    process (:func:`forked_stream`, module docstring); the serial stream without ``fork``.

    The vehicle is built here (its settling included) and the child inherits it; the returned
    source's ``vehicle`` is that object at t = 0 (its static properties: sites, lever arms), and its
    ``timers`` are the child's, updated with each chunk read."""
    src = simulate_truth(sc, run_index)
    if not fork_available():
        return src
    return TruthSource(src.initial, forked_stream(iter(src.chunks), src.timers, sc.name), src.vehicle, src.timers)
