"""Feeding an alignment strategy block by block: the one path of every run and every replay.

A strategy sees consecutive blocks of IMU increments (about 1 s each) with the aiding
measurements of the same window, ``process`` then ``estimate()`` after each
(:mod:`alignlab.estimator.alignment.strategies`).  :class:`Feed` does exactly that, scores the
estimate with the caller's function (against the truth in a run, as plain angles in a replay),
appends the row to the timeline (one entry per block: 1 Hz with the default 1 s blocks) and,
with a recorder, writes the block to the MCAP log (truth, IMU, sensors, estimate, the filter's
innovations of the block, end of block).  :class:`~alignlab.envs.run.runner.Run` and :func:`alignlab.envs.replay.replay.replay`
both go through it, so a recording replayed through a strategy is fed the way the simulation
fed it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import Any

from alignlab.envs.run.score import ANGLES
from alignlab.models.sensors.imu import ImuBlock
from alignlab.models.truth import TruthChunk


def timeline_keys(value: str) -> tuple[str, ...]:
    """The timeline's fields besides ``t_s``: per angle (heading, roll, pitch) ``<angle><value>`` and
    ``<angle>_sigma_deg``; ``value`` is ``"_error_deg"`` for a run (truth known), ``"_deg"`` for a replay."""
    return tuple(f"{a}{s}" for a in ANGLES for s in (value, "_sigma_deg"))


class Feed:
    """Feeds one strategy, block by block, and keeps its timeline.

    Parameters
    ----------
    strategy : a strategy instance (``process(imu, aids)``, ``estimate()``, and ``verdict(est)`` that fills the
        estimate's ``valid`` and ``warnings``, :meth:`alignlab.estimator.alignment.strategies.Strategy.verdict`)
    keys : the row fields kept in the timeline (:func:`timeline_keys`)
    recorder : an MCAP recorder (:class:`alignlab.envs.records.writer.RunRecorder`) or None
    record_scores : also record each row as the estimate's errors (``/estimate/attitude``; a run's
        rows are its errors against the truth)
    timers : a dict whose ``"strategy"`` and ``"record"`` entries accumulate the wall time (s) spent
        in the strategy (with the scoring) and in the recorder; a new one when None

    Attributes
    ----------
    timeline : ``{"t_s": [...], key: [...] ...}`` -- one entry per block, ``t_s`` the block's end (s)
    estimate : the strategy's estimate after the last block (None before the first)
    row : the score of the last block (None before the first)
    """

    def __init__(self, strategy: Any, keys: tuple[str, ...], recorder: Any = None, record_scores: bool = False,
                 timers: dict[str, float] | None = None):
        self.strategy = strategy
        self.recorder = recorder
        self.record_scores = bool(record_scores)
        self.timers = timers if timers is not None else {"strategy": 0.0, "record": 0.0}
        self.timeline: dict[str, list] = {"t_s": [], **{k: [] for k in keys}}
        self.estimate: Any = None
        self.row: dict | None = None
        self._filter: Any = None      # the strategy's filter whose innovations were last recorded ...
        self._seen = 0                # ... and how many of them

    def step(self, imu: ImuBlock, aids: Mapping[str, Any], t_end_s: float, score: Callable[[Any], dict],
             truth: TruthChunk | None = None) -> dict:
        """Feed one block and return its score.

        Parameters
        ----------
        imu : the IMU block (``t_s`` (m,) s, ``dtheta_b`` (m, 3) rad, ``dv_b`` (m, 3) m/s)
        aids : the aiding measurements of the same window, by sensor section name
        t_end_s : s -- the end of the block's window (the timeline's time, the recorder's flush time)
        score : the estimate's row (must hold the timeline's keys)
        truth : the truth of the window, recorded before the measurements (a run), or None (a replay)
        """
        clock = time.perf_counter
        t0 = clock()
        self.strategy.process(imu, aids)
        est = self.strategy.estimate()
        verdict = getattr(self.strategy, "verdict", None)  # a duck-typed strategy may have none
        if verdict is not None:
            est = verdict(est)
        row = score(est)
        t1 = clock()
        self.timers["strategy"] += t1 - t0
        tl = self.timeline
        tl["t_s"].append(round(float(t_end_s), 9))
        for k, v in tl.items():
            if k != "t_s":
                v.append(row[k])
        rec = self.recorder
        if rec is not None:
            if truth is not None:
                rec.truth(truth)
            rec.imu(imu)
            for name, b in aids.items():
                rec.sensor(name, b)
            rec.estimate(est, row if self.record_scores else None)
            innovations = self._new_innovations()
            if innovations and hasattr(rec, "innovations"):
                rec.innovations(innovations)
            rec.end_block(float(t_end_s))
            self.timers["record"] += clock() - t1
        self.estimate, self.row = est, row
        return row

    def _new_innovations(self) -> list:
        """The innovations the strategy's filter (its public ``filter``, an
        :class:`~alignlab.estimator.nav.filter.InsFilter`; static strategies have none) made since the last
        block."""
        f = getattr(self.strategy, "filter", None)
        if f is None or not hasattr(f, "innovations_since"):
            return []
        if f is not self._filter:                  # a new filter (the fine phase started): from its first
            self._filter, self._seen = f, 0
        out = f.innovations_since(self._seen)
        self._seen = f.innovation_count
        return out
