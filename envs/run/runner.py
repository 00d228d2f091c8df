"""The one runner: scenario -> vehicle truth -> sensors -> strategy -> score -> record.

``alignlab run``, the suites, Monte Carlo and the gymnasium environment all go
through :class:`Run`.  Data flows one way, one chunk (1 s by default) at a time,
so that a long run never holds its physics-rate truth in memory.

Randomness (DESIGN.md "Randomness"): every random source has its own
``numpy.random.Generator`` made from ``SeedSequence(seed, spawn_key=(run, crc32(name)))``,
so that switching one sensor on or off does not change another's noise, and
the same scenario and seed give bit-identical results.  Run 0 of a Monte Carlo
is the single run.
"""

from __future__ import annotations

import time
import zlib
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from alignlab.envs.run.feed import Feed, timeline_keys
from alignlab.envs.run.score import finite_or_none, score_estimate, time_to_sigma_fields, verdict_fields
from alignlab.envs.scenario.context import alignment_context
from alignlab.envs.scenario.schema import Scenario
from alignlab.estimator.alignment.strategies import get_strategy
from alignlab.models import earth
from alignlab.models.sensors.imu import ImuModel
from alignlab.models.truth import TruthChunk, TruthIntegrator, TruthState
from alignlab.models.vehicles import MujocoVehicle, vehicle_class


def rng_for(seed: int, name: str, run_index: int = 0) -> np.random.Generator:
    """The named generator of one random source for run ``run_index`` of a scenario seed."""
    ss = np.random.SeedSequence(entropy=int(seed), spawn_key=(int(run_index), zlib.crc32(name.encode())))
    return np.random.Generator(np.random.PCG64(ss))


# --------------------------------------------------------------------------- building blocks


def make_vehicle(sc: Scenario, rng: np.random.Generator) -> MujocoVehicle:
    """The MuJoCo vehicle of a scenario (truth source): ``[vehicle] kind`` car | boat | quadrotor."""
    cls = vehicle_class(sc.vehicle.kind)
    g = float(earth.normal_gravity(sc.lat_rad, sc.site.height_m))
    opts = sc.vehicle.model_dump(exclude={"kind"}, exclude_none=True)
    return cls(list(sc.manoeuvres), physics_hz=sc.physics_hz, gravity_mps2=g, rng=rng,
               solver=sc.simulation.solver_options(sc.vehicle.kind) or None, **opts)


def make_sensors(sc: Scenario, vehicle: MujocoVehicle, run_index: int) -> dict[str, Any]:
    """The aiding sensors, each with its own named generator."""
    if not sc.aiding:
        return {}
    # here, not at module level: the sensor models (GNSS, odometer, magnetometer, dual antenna) are
    # ~15 ms of the start-up of a run that has none (python -X importtime)
    from alignlab.models.sensors.factory import build_sensor

    return {
        name: build_sensor(name, cfg, vehicle=vehicle, site=sc.site,
                           rng=rng_for(sc.seed, f"sensor.{name}", run_index))
        for name, cfg in sc.aiding.items()
    }


# --------------------------------------------------------------------------- truth


@dataclass
class TruthSource:
    """Physics-rate truth for a scenario: streamed from MuJoCo, or replayed from a cache."""

    initial: TruthState
    chunks: Iterable[TruthChunk]
    vehicle: Any
    #: wall time (s) in MuJoCo + driver ("physics") and in the truth integrator ("increments")
    timers: dict | None = None


def simulate_truth(sc: Scenario, run_index: int = 0) -> TruthSource:
    """Stream the truth of a scenario chunk by chunk from its MuJoCo vehicle."""
    vehicle = make_vehicle(sc, rng_for(sc.seed, "vehicle", run_index))
    integ = TruthIntegrator(sc.lat_rad, sc.lon_rad, sc.site.height_m, vehicle.initial())
    initial = integ.state
    n_chunk = int(round(sc.physics_hz * sc.simulation.chunk_s))
    n_total = int(round(sc.duration_s * sc.physics_hz))

    timers = {"physics": 0.0, "increments": 0.0}

    def gen() -> Iterator[TruthChunk]:
        done = 0
        clock = time.perf_counter
        while done < n_total:
            n = min(n_chunk, n_total - done)
            t0 = clock()
            kin = vehicle.step(n)
            t1 = clock()
            chunk = integ.process(kin)
            timers["physics"] += t1 - t0
            timers["increments"] += clock() - t1
            yield chunk
            done += n

    return TruthSource(initial, gen(), vehicle, timers)


def cached_truth(sc: Scenario) -> TruthSource:
    """Simulate once and keep every chunk (for Monte Carlo over sensor errors)."""
    src = simulate_truth(sc)
    return TruthSource(src.initial, list(src.chunks), src.vehicle, src.timers)


# --------------------------------------------------------------------------- the run


class Run:
    """One run of a scenario: step it chunk by chunk, or all at once with :meth:`run`.

    Each chunk of truth (``simulation.chunk_s``, 1 s by default) goes through the IMU model and
    the aiding sensors, and their blocks are fed to the strategy by a :class:`~alignlab.envs.run.feed.Feed`
    (the feeding a replay shares), which scores the estimate against the truth at the chunk's end
    (:func:`~alignlab.envs.run.score.score_estimate`) and writes the chunk to the recorder.

    Parameters
    ----------
    sc : the validated scenario
    run_index : Monte Carlo index (0 = the single run)
    truth : a cached :class:`TruthSource` to reuse (Monte Carlo over sensor errors), or None to simulate
    recorder : an MCAP recorder (``alignlab.envs.records.writer.RunRecorder``) or None

    Attributes
    ----------
    truth : the :class:`TruthSource`; its ``chunks`` are read from the first :meth:`step` on (a caller
        may wrap them before, to watch or alter the truth stream)
    strategy : the strategy instance; ctx : its AlignmentContext
    timeline : ``{"t_s", "<angle>_error_deg", "<angle>_sigma_deg" ...}``, one entry per chunk
    last_truth, last_estimate : the truth chunk and the estimate of the last step
    last_imu, last_aids : the measured blocks of the last step (what an agent may observe; never the truth)
    timers : wall time (s) of each stage (``truth``, ``imu``, ``sensors``, ``strategy``, ``record``)
    """

    def __init__(self, sc: Scenario, run_index: int = 0, truth: TruthSource | None = None, recorder=None):
        self.sc = sc
        self.run_index = run_index
        self.truth = truth or simulate_truth(sc, run_index)
        self.recorder = recorder
        seed = sc.seed
        self.imu = ImuModel(sc.imu, sc.physics_hz, rng_for(seed, "imu.gyro", run_index),
                            rng_for(seed, "imu.accel", run_index))
        self.sensors = make_sensors(sc, self.truth.vehicle, run_index)
        self.ctx = alignment_context(sc, self.truth.initial)
        cls = get_strategy(sc.strategy.method)
        cls.check(self.ctx)
        self.strategy = cls(self.ctx)
        #: wall time (s) spent in each stage, for ``alignlab bench``
        self.timers = {"truth": 0.0, "imu": 0.0, "sensors": 0.0, "strategy": 0.0, "record": 0.0}
        self.feed = Feed(self.strategy, timeline_keys("_error_deg"), recorder, record_scores=True, timers=self.timers)
        if recorder is not None and hasattr(recorder, "frames"):  # the static transform tree (sensor sites)
            recorder.frames(dict(getattr(self.truth.vehicle, "sensor_sites", {}) or {}))
        self.timeline = self.feed.timeline
        self.last_truth: TruthChunk | None = None
        self.last_estimate = None
        self.last_imu = None
        self.last_aids: dict[str, Any] = {}
        self._chunks: Iterator[TruthChunk] | None = None
        self._imu_blocks = self._bulk_imu() if isinstance(self.truth.chunks, list) else None

    @property
    def final(self) -> dict | None:
        """The score of the last chunk (:func:`~alignlab.envs.run.score.score_estimate`: errors against
        the truth at its end, sigmas, deg), None before the first step; :meth:`result` adds the run's
        summary keys to it."""
        return self.feed.row

    def _bulk_imu(self) -> Iterator:
        """IMU blocks of a cached truth, synthesised in one vectorised call and split per chunk
        (bit-identical to chunk-by-chunk synthesis; Monte Carlo reuse pays it once per run)."""
        t0 = time.perf_counter()
        blocks = self.imu.process_chunks(self.truth.chunks)
        self.timers["imu"] += time.perf_counter() - t0
        return iter(blocks)

    def step(self) -> bool:
        """Process one chunk; False when the scenario is over."""
        clock = time.perf_counter
        t0 = clock()
        if self._chunks is None:
            self._chunks = iter(self.truth.chunks)
        try:
            truth = next(self._chunks)
        except StopIteration:
            return False
        t1 = clock()
        block = next(self._imu_blocks) if self._imu_blocks is not None else self.imu.process(truth)
        t2 = clock()
        aids = {name: s.process(truth) for name, s in self.sensors.items()}
        t3 = clock()
        tm = self.timers
        tm["truth"] += t1 - t0
        tm["imu"] += t2 - t1
        tm["sensors"] += t3 - t2
        self.feed.step(block, aids, float(truth.t_s[-1]), lambda est: score_estimate(est, truth), truth=truth)
        self.last_truth, self.last_estimate = truth, self.feed.estimate
        # the measured blocks of this chunk (the gymnasium environment observes them; never the truth)
        self.last_imu, self.last_aids = block, aids
        return True

    def run(self, progress: Callable[[float], None] | None = None) -> dict:
        """Step to the end (``progress`` is called with the simulated time, s, after each chunk); the result."""
        while self.step():
            if progress is not None:
                progress(float(self.last_truth.t_s[-1]))
        return self.result()

    def result(self) -> dict:
        """The contracted result object (DESIGN.md ``run --json``) of the chunks run so far."""
        if self.last_truth is None:
            raise RuntimeError("nothing was run")
        res = {
            "scenario": self.sc.name,
            "seed": self.sc.seed,
            "run": self.run_index,
            "method": self.sc.strategy.method,
            "final": {k: finite_or_none(v) for k, v in self.final.items()},
            "timeline": self.timeline,
            "sensors": self.sensor_summary(),
        }
        res["final"]["t_s"] = float(self.last_truth.t_s[-1])
        res["final"].update(self.vector_fields())
        res["final"].update(time_to_sigma_fields(self.timeline))
        res["final"].update(verdict_fields(self.last_estimate))
        extra = getattr(self.last_estimate, "extra", None) or {}
        if extra.get("heading_source") is not None:  # the source a fine strategy (auto...) started from
            res["final"]["heading_source"] = extra["heading_source"]
        if "rejected" in extra:
            res["final"]["rejected_measurements"] = extra["rejected"]
        return res

    def vector_fields(self) -> dict:
        """The estimated and true velocity (m/s) and position (m, offset from the scenario's origin) at
        the end, navigation axes [north, west, up] (``--frame`` converts them); None where not estimated."""
        sc, tr, est = self.sc, self.last_truth, self.last_estimate
        origin = (sc.lat_rad, sc.lon_rad, sc.site.height_m)

        def offset(lat, lon, h):
            return [float(x) for x in earth.local_offset_m(*origin, lat, lon, h)]

        has_pos = est is not None and None not in (est.lat_rad, est.lon_rad, est.h_m)
        return {
            "velocity_mps": None if est is None or est.v_n is None else [float(x) for x in est.v_n],
            "position_m": offset(est.lat_rad, est.lon_rad, est.h_m) if has_pos else None,
            "truth_velocity_mps": [float(x) for x in tr.v_n[-1]],
            "truth_position_m": offset(tr.lat_rad[-1], tr.lon_rad[-1], tr.h_m[-1]),
        }

    def sensor_summary(self) -> dict:
        """Per sensor its rate and what it produced (the result's ``sensors``)."""
        imu = self.sc.imu
        out = {"imu": {"rate_hz": imu.rate_hz, "samples": int(round(self.last_truth.t_s[-1] * imu.rate_hz)),
                       "grade": imu.grade}}
        for name, s in self.sensors.items():
            out[name] = s.summary()
        return out


def run_scenario(sc: Scenario, run_index: int = 0, truth: TruthSource | None = None, recorder=None,
                 progress: Callable[[float], None] | None = None) -> dict:
    """Run a scenario once and return the contracted result dictionary."""
    return Run(sc, run_index, truth, recorder).run(progress)
