"""Gymnasium environments: an agent chooses the manoeuvres of the alignment period.

``alignlab/CarAlign-v0``, ``alignlab/BoatAlign-v0``, ``alignlab/QuadAlign-v0``: thin
adapters over the task definitions of :mod:`alignlab.envs.gym.task` (observation,
primitives, reward: :func:`~alignlab.envs.gym.task.observe`,
:class:`~alignlab.envs.gym.task.EpisodeScorer`) and the one runner
(:class:`~alignlab.envs.run.runner.Run`): each step appends the chosen manoeuvre to the
MuJoCo vehicle's plan (``append_manoeuvres``) and advances the run by one decision
period (one runner chunk: ``simulation.chunk_s`` is set to the decision period), so the
vehicle, sensors, strategy and scoring are exactly those of ``alignlab run``.

Use::

    import gymnasium
    env = gymnasium.make("alignlab/CarAlign-v0", budget_s=120.0)   # no alignlab import needed
    obs, info = env.reset(seed=0)

The ids are registered when gymnasium is imported, by the start-up hook that alignlab installs
(``alignlab-gym-autoload.pth``, :mod:`alignlab.envs.gym.autoload`: gymnasium 1.x no longer
loads entry-point plugins), and again (idempotently) by :func:`register_envs`: the package's
``gymnasium.envs`` entry point, also run when this module is imported.  Without the hook
(``python -S``) use the module-qualified id ``"alignlab.envs.gym.env:alignlab/CarAlign-v0"``.
Options, spaces, the reward and the speed figures are in ``docs/gym.md``.
"""

from __future__ import annotations

import copy
import json
import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.envs import registration

from alignlab.envs.gym import task as T
from alignlab.envs.gym.autoload import register
from alignlab.envs.records.writer import RunRecorder, start_time_ns_of
from alignlab.envs.run.runner import Run
from alignlab.envs.scenario.schema import apply_overrides, load_toml, resolve_scenario_path, validate_scenario
from alignlab.models.errors import ConfigError
from alignlab.models.vehicles import check_plan, vehicle_class

ENV_IDS = {"car": "alignlab/CarAlign-v0", "boat": "alignlab/BoatAlign-v0", "quadrotor": "alignlab/QuadAlign-v0"}

_SITE = {"lat_deg": 45.0, "lon_deg": -4.5, "height_m": 20.0}
_IMU = {"grade": "industrial", "rate_hz": 100}
_GNSS = {"preset": "sps", "rate_hz": 5}
#: physics rate of the default car scenario, Hz.  500 Hz (2 ms steps, a fifth of the tyre contact's
#: 10 ms time constant) halves the cost of the car physics against ``alignlab run``'s 1 kHz default
#: with the same truth accuracy (docs/gym.md "Speed"); ``overrides=["simulation.physics_hz=1000"]``
#: gives the 1 kHz physics.  A scenario passed by the user keeps its own rate.
CAR_ENV_PHYSICS_HZ = 500.0
#: the scenario each environment uses when none is given: MEMS (industrial) IMU + GNSS, gnss-inmotion
DEFAULT_SCENARIOS: dict[str, dict] = {
    "car": {"name": "car-align-env", "duration_s": 120.0, "seed": 0, "site": _SITE,
            "vehicle": {"kind": "car", "heading_deg": 30.0}, "imu": _IMU, "gnss": _GNSS,
            "strategy": {"method": "gnss-inmotion"}, "simulation": {"physics_hz": CAR_ENV_PHYSICS_HZ}},
    "boat": {"name": "boat-align-env", "duration_s": 120.0, "seed": 0, "site": _SITE,
             "vehicle": {"kind": "boat", "heading_deg": 30.0}, "imu": _IMU, "gnss": _GNSS,
             "strategy": {"method": "gnss-inmotion"}},
    "quadrotor": {"name": "quad-align-env", "duration_s": 120.0, "seed": 0, "site": _SITE,
                  "vehicle": {"kind": "quadrotor", "heading_deg": 30.0}, "imu": _IMU, "gnss": _GNSS,
                  "strategy": {"method": "gnss-inmotion"}},
}


class RenderingUnavailable(RuntimeError):
    """MuJoCo offscreen rendering needs a GL backend that this process does not have."""


def env_scenario_raw(kind: str, scenario: str | Path | Mapping | None, overrides: Sequence[str],
                     budget_s: float, period_s: float) -> dict:
    """The raw scenario table an environment runs: the file (or built-in name, or table, or the
    default of ``kind``) with ``overrides`` applied, the plan emptied (the agent commands it), the
    duration set to ``budget_s`` and the runner's chunk to the decision period."""
    if scenario is None:
        raw = copy.deepcopy(DEFAULT_SCENARIOS[kind])
    elif isinstance(scenario, Mapping):
        raw = copy.deepcopy(dict(scenario))
    else:
        try:
            raw = load_toml(resolve_scenario_path(scenario))
        except ConfigError as e:
            raise ConfigError(f"scenario {str(scenario)!r}: {e}", "scenario") from None
    raw = apply_overrides(raw, list(overrides))
    got = (raw.get("vehicle") or {}).get("kind") if isinstance(raw.get("vehicle"), dict) else None
    if got != kind:
        raise ConfigError(f"scenario {raw.get('name', scenario)!r}: vehicle.kind = {got!r}, but {ENV_IDS[kind]} "
                          f"needs a {kind!r} scenario (use {ENV_IDS.get(got, 'another environment')})",
                          "vehicle.kind")
    raw["manoeuvre"] = []
    raw["duration_s"] = float(budget_s)
    sim = dict(raw.get("simulation") or {})
    sim["chunk_s"] = float(period_s)
    raw["simulation"] = sim
    return raw


#: named difficulty levels: what each draws per episode on top of the true heading (docs/gym.md)
DIFFICULTIES = ("easy", "default", "hard")
#: latitude range of the hard level, deg (Earth rate and gravity change with it)
HARD_LAT_DEG = (-60.0, 60.0)
#: the keys ``reset(options=...)`` takes (each for that episode only)
RESET_OPTIONS = ("heading_deg", "site", "imu_grade", "sensors", "sea_state", "overrides")


def apply_task_settings(raw: dict, kind: str, *, site: Mapping | None = None, imu_grade: str | None = None,
                        sensors: Mapping | None = None, sea_state: int | None = None,
                        heading_deg: float | None = None, where: str = "") -> dict:
    """``raw`` (a scenario table, changed in place and returned) with the task settings applied: the
    site (``lat_deg``, ``lon_deg``, ``height_m``, any subset), the IMU grade, aiding sensor sections
    (``{name: table}``; ``None`` removes the sensor), the boat's sea state, the true heading."""
    if site is not None:
        if not isinstance(site, Mapping) or not set(site) <= {"lat_deg", "lon_deg", "height_m", "date"}:
            raise ConfigError(f"{where}site must be a table of lat_deg, lon_deg, height_m, date; got {site!r}",
                              f"{where}site")
        raw["site"] = {**(raw.get("site") or {}), **dict(site)}
    if imu_grade is not None:
        raw["imu"] = {**(raw.get("imu") or {}), "grade": str(imu_grade)}
    if sensors is not None:
        if not isinstance(sensors, Mapping):
            raise ConfigError(f"{where}sensors must be a table of aiding sections, got {sensors!r}", f"{where}sensors")
        for name, tab in sensors.items():
            if name not in T.AIDS:
                raise ConfigError(f"{where}sensors.{name}: unknown sensor; allowed: {', '.join(T.AIDS)}",
                                  f"{where}sensors.{name}")
            if tab is None or tab is False:
                raw.pop(name, None)
            else:
                raw[name] = dict(tab)
    if sea_state is not None:
        if kind != "boat":
            raise ConfigError(f"{where}sea_state applies to the boat only ({ENV_IDS[kind]})", f"{where}sea_state")
        raw["vehicle"]["sea_state"] = sea_state
    if heading_deg is not None:
        raw["vehicle"]["heading_deg"] = float(heading_deg)
    return raw


def _check_number(name: str, v: Any, lo: float, hi: float, lo_open: bool = True) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
            or not ((v > lo) if lo_open else (v >= lo)) or v > hi:
        raise ConfigError(f"{name} must be a number in {'(' if lo_open else '['}{lo:g}, {hi:g}], got {v!r}", name)
    return float(v)


class AlignEnv(gym.Env):
    """Base class of the alignment environments (one per vehicle kind, :attr:`kind`).

    Parameters (keyword only; ``docs/gym.md`` has the full list)
    ----------
    scenario : path, built-in name, table or None -- site, vehicle options, sensors, strategy
        (its ``[[manoeuvre]]`` list is replaced by the agent's commands); None: the default
        (:data:`DEFAULT_SCENARIOS`).
    overrides : ``KEY=VALUE`` strings, as ``alignlab run --set``.
    decision_period_s : float, s -- simulated time per step (one runner chunk).
    budget_s : float, s -- the alignment time budget (episode length).
    action_mode : ``"discrete"`` (:data:`~alignlab.envs.gym.task.ACTIONS`) or ``"continuous"``
        (``[accel, turn]`` in [-1, 1]).
    reward_weights : mapping of ``heading``, ``time``, ``distance``, ``effort``.
    heading_ref_deg : the heading the sensors allow (deg); None: :func:`~alignlab.envs.gym.task.heading_reference_deg`.
    aligned_sigma_deg : the INS is aligned while its heading sigma is below this (deg); None: ``2 heading_ref_deg``.
    end_when_aligned : end the episode as soon as the INS is aligned.
    randomize_heading : draw the true initial heading from ``np_random`` at each reset.
    accel_mps2, turn_rate_dps, max_speed_mps, rotate_deg : primitive sizes (None: per vehicle).
    render_mode : None or ``"rgb_array"``; render_width, render_height : pixels.
    """

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"], "render_fps": 1}
    kind: ClassVar[str] = ""

    def __init__(self, *, scenario: str | Path | Mapping | None = None, overrides: Sequence[str] = (),
                 decision_period_s: float = 1.0, budget_s: float = 120.0, action_mode: str = "discrete",
                 reward_weights: Mapping[str, float] | T.RewardWeights | None = None,
                 heading_ref_deg: float | None = None, aligned_sigma_deg: float | None = None,
                 end_when_aligned: bool = False, randomize_heading: bool | None = None,
                 difficulty: str = "default", site: Mapping | None = None, imu_grade: str | None = None,
                 sensors: Mapping | None = None, sea_state: int | None = None,
                 accel_mps2: float | None = None, turn_rate_dps: float | None = None,
                 max_speed_mps: float | None = None, rotate_deg: float = 180.0,
                 max_lateral_accel_mps2: float | None = None, jerk_mps3: float | None = None,
                 render_mode: str | None = None, render_width: int = 320, render_height: int = 240,
                 **unknown: Any):
        self._init_kwargs = {k: v for k, v in locals().items() if k in _OPTIONS}
        if unknown:
            k = sorted(unknown)[0]
            raise ConfigError(f"{ENV_IDS[self.kind]}: unknown option {k!r}; allowed: {', '.join(_OPTIONS)}", k)
        self.decision_period_s = _check_number("decision_period_s", decision_period_s, 0.0, 10.0)
        self.budget_s = _check_number("budget_s", budget_s, 0.0, 86400.0)
        n = self.budget_s / self.decision_period_s
        if abs(n - round(n)) > 1e-9 * max(1.0, n):
            raise ConfigError(f"budget_s = {budget_s:g} must be a whole number of decision periods "
                              f"(decision_period_s = {decision_period_s:g})", "budget_s")
        self.max_steps = int(round(n))
        if action_mode not in T.ACTION_MODES:
            raise ConfigError(f"action_mode must be one of {', '.join(T.ACTION_MODES)}, got {action_mode!r}",
                              "action_mode")
        self.action_mode = action_mode
        self.weights = T.RewardWeights.from_any(reward_weights)
        if isinstance(overrides, str):
            overrides = [overrides]
        if difficulty not in DIFFICULTIES:
            raise ConfigError(f"difficulty must be one of {', '.join(DIFFICULTIES)}, got {difficulty!r}", "difficulty")
        self.difficulty = difficulty
        raw = env_scenario_raw(self.kind, scenario, overrides, self.budget_s, self.decision_period_s)
        if imu_grade is None and difficulty != "default":
            imu_grade = {"easy": "tactical", "hard": "consumer"}[difficulty]
        self._raw = apply_task_settings(raw, self.kind, site=site, imu_grade=imu_grade, sensors=sensors,
                                        sea_state=sea_state)
        try:
            self.scenario = validate_scenario(copy.deepcopy(self._raw), source=str(scenario or self.kind))
        except ConfigError as e:
            if e.key == "simulation.chunk_s":
                raise ConfigError(f"decision_period_s = {decision_period_s:g} must hold whole physics steps and "
                                  f"IMU samples ({e})", "decision_period_s") from None
            raise
        sc = self.scenario
        self.heading_ref_deg = (T.heading_reference_deg(sc) if heading_ref_deg is None
                                else _check_number("heading_ref_deg", heading_ref_deg, 0.0, 180.0))
        self.aligned_sigma_deg = (2.0 * self.heading_ref_deg if aligned_sigma_deg is None
                                  else _check_number("aligned_sigma_deg", aligned_sigma_deg, 0.0, 180.0))
        self._fixed_ref = heading_ref_deg is not None
        self._fixed_aligned = aligned_sigma_deg is not None
        self.end_when_aligned = bool(end_when_aligned)
        if randomize_heading is None:         # by default the true heading is drawn per episode (no leak)
            randomize_heading = sc.strategy.initial_heading_deg is None
        self.randomize_heading = bool(randomize_heading)
        if self.randomize_heading and sc.strategy.initial_heading_deg is not None:
            raise ConfigError("randomize_heading = True contradicts strategy.initial_heading_deg (an operator's "
                              "heading for a fixed true heading); leave one out", "randomize_heading")
        d = T.PRIMITIVE_DEFAULTS[self.kind]
        asked = T.PrimitiveSizes(
            accel_mps2=d["accel_mps2"] if accel_mps2 is None else _check_number("accel_mps2", accel_mps2, 0, 20),
            turn_rate_dps=d["turn_rate_dps"] if turn_rate_dps is None
            else _check_number("turn_rate_dps", turn_rate_dps, 0, 90),
            max_speed_mps=d["max_speed_mps"] if max_speed_mps is None
            else _check_number("max_speed_mps", max_speed_mps, 0, 60),
            rotate_deg=_check_number("rotate_deg", rotate_deg, -720, 720, lo_open=False))
        if asked.rotate_deg == 0:
            raise ConfigError("rotate_deg must be non-zero, got 0", "rotate_deg")
        self._vehicle_options = {**sc.vehicle.model_dump(exclude={"kind"}), "physics_hz": sc.physics_hz}
        vlim = vehicle_class(self.kind).plan_limits(**self._vehicle_options)
        self.limits, self.sizes, self.size_notes = T.action_limits(
            self.kind, vlim, asked, self.decision_period_s,
            jerk_mps3=None if jerk_mps3 is None else _check_number("jerk_mps3", jerk_mps3, 0, 100),
            lateral_mps2=None if max_lateral_accel_mps2 is None
            else _check_number("max_lateral_accel_mps2", max_lateral_accel_mps2, 0, 100))
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"render_mode must be None or one of {self.metadata['render_modes']}, "
                              f"got {render_mode!r}", "render_mode")
        self.render_mode = render_mode
        self.render_size = (int(render_height), int(render_width))
        self._renderer = None

        self.observation_space = spaces.Box(T.OBS_LOW, T.OBS_HIGH, dtype=np.float32)
        self.observation_names = T.OBS_NAMES
        if action_mode == "discrete":
            self.action_space = spaces.Discrete(len(T.ACTIONS))
        else:
            self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        #: called at reset with (scenario, episode index) to get an MCAP recorder, or None (see RecordEpisodes)
        self.recorder_factory: Callable[[Any, int], Any] | None = None
        self._recorder = None
        self.episode = -1
        self.run = None
        self._done = True
        self._actions: list = []
        self._rng_after_reset = None
        if render_mode is not None:
            self._check_gl()

    # ------------------------------------------------------------------ episode
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """A new episode.  Draws from ``np_random``, in this order: the scenario seed (all sensor
        noise and vehicle disturbances), the true heading (``randomize_heading``), then what the
        difficulty level randomises.  ``options`` (this episode only): ``heading_deg`` (the true
        heading, no draw used), ``site``, ``imu_grade``, ``sensors``, ``sea_state``, ``overrides``."""
        super().reset(seed=seed)
        options = dict(options or {})
        bad = sorted(set(options) - set(RESET_OPTIONS))
        if bad:
            raise ConfigError(f"reset(options=...): unknown option {bad[0]!r}; allowed: {', '.join(RESET_OPTIONS)}",
                              f"options.{bad[0]}")
        self._close_recorder()
        raw = copy.deepcopy(self._raw)
        rng = self.np_random
        raw["seed"] = int(rng.integers(0, 2**62))
        draws: dict[str, Any] = {}
        if self.randomize_heading:
            draws["heading_deg"] = float(rng.uniform(0.0, 360.0))
        if self.difficulty == "hard":
            draws["site"] = {"lat_deg": float(rng.uniform(*HARD_LAT_DEG))}
            if self.kind == "boat":
                draws["sea_state"] = int(rng.integers(0, 5))
        site = {**draws.get("site", {}), **dict(options.get("site") or {})} or None
        if options.get("overrides"):
            ov = options["overrides"]
            raw = apply_overrides(raw, [ov] if isinstance(ov, str) else list(ov))
        apply_task_settings(raw, self.kind, site=site, imu_grade=options.get("imu_grade"),
                            sensors=options.get("sensors"),
                            sea_state=options.get("sea_state", draws.get("sea_state")),
                            heading_deg=options.get("heading_deg", draws.get("heading_deg")), where="options.")
        sc = validate_scenario(raw, source=self.scenario.source)
        self._rng_after_reset = copy.deepcopy(rng.bit_generator.state)
        self._start(sc, raw)
        return self._obs.copy(), self._info(T.zero_terms(), None)

    def _start(self, sc, raw: dict) -> None:
        """Begin the episode of validated scenario ``sc`` (table ``raw``)."""
        self.episode += 1
        self.run_scenario = sc
        self._episode_raw = raw
        if self.recorder_factory is not None:
            self._recorder = self.recorder_factory(sc, self.episode)
        self.run = Run(sc, recorder=self._recorder)
        self.vehicle = self.run.truth.vehicle
        self.cmd = T.CommandState()
        self.plan: list = []
        self._actions = []
        ref = self.heading_ref_deg if self._fixed_ref else T.heading_reference_deg(sc)
        al = self.aligned_sigma_deg if self._fixed_aligned else 2.0 * ref
        self.episode_heading_ref_deg, self.episode_aligned_sigma_deg = ref, al
        self.scorer = T.EpisodeScorer(self.weights, self.budget_s, ref, al)
        self.steps = 0
        self._done = False
        self._obs = self._observe()

    # ------------------------------------------------------------------ state: planning, checkpoints, pickle
    def get_state(self) -> dict:
        """The episode's state, to restore with :meth:`set_state` (checkpoints, planning).

        A recipe, not a memory dump: the episode's scenario table, the generator state after its
        reset and the actions taken; :meth:`set_state` rebuilds the episode and replays the
        actions, which the one deterministic simulation path makes bit-identical (tested).  Costs
        the replay (about one step's time per step taken).  Plain Python data (picklable, JSON-able
        but for the generator state's integers)."""
        if self.run is None:
            return {"episode": self.episode, "np_random": copy.deepcopy(self.np_random.bit_generator.state)}
        return {"episode": self.episode - 1, "raw": copy.deepcopy(self._episode_raw),
                "rng_after_reset": copy.deepcopy(self._rng_after_reset),
                "np_random": copy.deepcopy(self.np_random.bit_generator.state),
                "actions": [np.asarray(a).tolist() for a in self._actions]}

    def set_state(self, state: Mapping) -> None:
        """Restore a state of :meth:`get_state` (of this environment or one built with the same options)."""
        self._close_recorder()
        self._np_random, _ = gym.utils.seeding.np_random(0)
        self._np_random.bit_generator.state = copy.deepcopy(state["np_random"])
        self.episode = int(state["episode"])
        if "raw" not in state:
            self.run, self._done = None, True
            return
        raw = copy.deepcopy(state["raw"])
        self._rng_after_reset = copy.deepcopy(state["rng_after_reset"])
        self._start(validate_scenario(copy.deepcopy(raw), source=self.scenario.source), raw)
        for a in state["actions"]:
            self.step(np.asarray(a, dtype=np.float32) if self.action_mode == "continuous" else int(a))
        self._np_random.bit_generator.state = copy.deepcopy(state["np_random"])

    def __getstate__(self):
        return {"kwargs": self._init_kwargs, "state": self.get_state()}

    def __setstate__(self, d):
        self.__init__(**d["kwargs"])
        self.set_state(d["state"])

    def _observe(self) -> np.ndarray:
        """The observation from the estimate, the measured blocks and the agent's commands (no truth)."""
        run = self.run
        est = run.last_estimate if run.last_estimate is not None else run.strategy.estimate()
        return T.observe(est, run.last_imu, run.last_aids, frozenset(self.run_scenario.aiding), self._elapsed(),
                         self.budget_s, self.cmd)

    def _elapsed(self) -> float:
        """Elapsed simulated time, s, counted from the runner chunks processed (a whole number of periods)."""
        tl = self.run.timeline["t_s"]
        return float(tl[-1]) if tl else 0.0

    def _primitive(self, action) -> tuple[str, str, list, list[str]]:
        """(requested primitive, applied primitive, manoeuvres, notes): the manoeuvre for ``action``
        inside the envelope (:attr:`limits`) that the vehicle can do now; every change from what was
        asked is one note."""
        if self.action_mode == "discrete":
            kind, a, r = T.ACTIONS[int(action)], 1.0, 1.0
        else:
            kind, a, r = T.continuous_kind(np.asarray(action, dtype=float), self.cmd)
        opts = {**self.run_scenario.vehicle.model_dump(exclude={"kind"}), "physics_hz": self.run_scenario.physics_hz}
        notes: list[str] = []
        queue = T.candidates(kind, a, r, self.cmd, self.sizes, self.decision_period_s, self.limits, notes)
        i = 0
        while i < len(queue):
            label, m = queue[i]
            if m is None:        # e.g. rotate while moving: brake first
                queue[i + 1:i + 1] = T.candidates(label, 1.0, 1.0, self.cmd, self.sizes, self.decision_period_s,
                                                  self.limits, notes)
                i += 1
                continue
            try:
                check_plan(self.kind, [*self.plan, m], opts)
            except ConfigError as e:
                notes.append(f"{label} refused by the vehicle: {e}")
                i += 1
                continue
            if label != kind and not notes:
                notes.append(f"{kind} not possible now: {label}")
            return kind, label, [m], notes
        raise RuntimeError(f"no feasible manoeuvre for {kind!r} (speed {self.cmd.speed_mps:g} m/s)")  # hold always is

    def step(self, action):
        if self._done:
            raise gym.error.ResetNeeded("the episode is over: call reset() before step()")
        if not self.action_space.contains(np.asarray(action, dtype=self.action_space.dtype)
                                          if self.action_mode == "continuous" else action):
            raise gym.error.InvalidAction(f"action {action!r} is outside the action space {self.action_space} "
                                          f"of {ENV_IDS[self.kind]} (action_mode = {self.action_mode!r})")
        requested, label, ms, notes = self._primitive(action)
        self._actions.append(np.asarray(action).copy() if self.action_mode == "continuous" else int(action))
        effort = 0.0
        for m in ms:
            effort += T.effort_units(m, self.cmd.speed_mps)[0]
            self.cmd.applied(m)
        self.vehicle.append_manoeuvres(ms)
        self.plan.extend(ms)
        if self._recorder is not None:
            self._recorder.event(self._elapsed(), "action", ms[0].describe(), action=label, step=self.steps)
        terms = T.zero_terms()
        first = True
        ran = False
        periods = 0
        # one decision period; a rotate lasts until it has ended (whole periods), within the budget
        while self.run.step():
            ran = True
            ct = self.scorer.chunk_terms(self.run.last_truth, self.run.last_estimate, effort if first else 0.0)
            first = False
            for k, v in ct.items():
                terms[k] += v
            self.steps += 1
            periods += 1
            if not (ms[-1].kind == "rotate" and not self.vehicle.finished):
                break
        if not ran:
            self._done = True
            raise RuntimeError("the run ended before the step")  # cannot happen: _done is set at the budget
        over = self._elapsed() >= self.budget_s - 1e-9
        terminated = over or (self.end_when_aligned and self.scorer.aligned)
        if terminated:
            terms["heading"] = self.scorer.end(self.run)
            self._done = True
        reward = float(sum(terms.values()))
        self._obs = self._observe()
        info = self._info(terms, label)
        info["action_requested"] = requested
        info["action_limited"] = notes
        info["periods"] = periods
        if terminated:
            info["episode_summary"] = self._summary()
            self._finish_recorder(info["episode_summary"])
        return self._obs.copy(), reward, terminated, False, info

    def _info(self, terms: dict, label: str | None) -> dict:
        """Truth-based scores for evaluation (never in the observation) and the reward terms."""
        f = (self.run.final if self.run is not None else None) or {}
        return {
            "t_s": self._elapsed(),
            "reward_terms": dict(terms),
            "action_applied": label,
            "action_requested": None,
            "action_limited": list(self.size_notes) if label is None else [],
            "periods": 0,
            "heading_error_deg": f.get("heading_error_deg"),
            "roll_error_deg": f.get("roll_error_deg"),
            "pitch_error_deg": f.get("pitch_error_deg"),
            "heading_sigma_deg": f.get("heading_sigma_deg"),
            "distance_m": self.scorer.distance_m,
            "aligned_at_s": self.scorer.aligned_at_s,
        }

    def _summary(self) -> dict:
        res = self.run.result()
        return {"final": res["final"], "plan": [m.describe() for m in self.plan], **self.scorer.summary(),
                "scenario_seed": self.run_scenario.seed,
                "true_initial_heading_deg": float(self.run_scenario.vehicle.heading_deg)}

    # ------------------------------------------------------------------ recording
    def _finish_recorder(self, summary: dict) -> None:
        if self._recorder is not None:
            res = self.run.result()
            res["episode"] = {k: v for k, v in summary.items() if k != "final"}
            self._recorder.result(res)
            self._close_recorder()

    def _close_recorder(self) -> None:
        if self._recorder is not None:
            self._recorder.close()
            self._recorder = None

    # ------------------------------------------------------------------ rendering
    #: the message of this process's first failed GL context, if any: a second attempt can abort the
    #: interpreter (GLFW without a display), so the failure is remembered and raised again at once
    _gl_failure: ClassVar[str | None] = None

    def _check_gl(self) -> None:
        if AlignEnv._gl_failure is not None:
            raise RenderingUnavailable(AlignEnv._gl_failure + " (remembered: this process's first attempt failed)")
        try:
            self._make_renderer()
        except RenderingUnavailable:
            raise
        except Exception as e:  # noqa: BLE001 - every GL failure becomes the one clear error
            AlignEnv._gl_failure = self._gl_message(e)
            raise RenderingUnavailable(AlignEnv._gl_failure) from e

    @staticmethod
    def _gl_message(e: BaseException) -> str:
        gl = os.environ.get("MUJOCO_GL")
        return (f"render_mode='rgb_array' needs MuJoCo offscreen rendering, which failed with MUJOCO_GL="
                f"{gl if gl else '(unset: glfw, needs a display)'}: {type(e).__name__}: {str(e).splitlines()[0]}. "
                "Set MUJOCO_GL=egl (GPU or Mesa EGL) or MUJOCO_GL=osmesa (software; apt install libosmesa6) "
                "in the environment before Python starts, or use render_mode=None.")

    def _make_renderer(self):
        if self._renderer is None:
            model = self.run.truth.vehicle.model if self.run is not None else self._probe_model()
            h, w = self.render_size
            model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), w)
            model.vis.global_.offheight = max(int(model.vis.global_.offheight), h)
            model.vis.headlight.ambient[:] = 0.45      # the default scenes are dark
            model.vis.headlight.diffuse[:] = 0.7
            self._renderer = mujoco.Renderer(model, h, w)
            self._render_model = model
            self._render_data = mujoco.MjData(model)
        return self._renderer

    @staticmethod
    def _probe_model():
        return mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='0.1'/></worldbody></mujoco>")

    def render(self):
        if self.render_mode is None:
            return None
        if self.run is None:
            raise gym.error.ResetNeeded("call reset() before render()")
        veh = self.run.truth.vehicle
        if getattr(self, "_render_model", None) is not veh.model:
            if self._renderer is not None:
                self._renderer.close()
            self._renderer = None
            self._check_gl()
        d = self._render_data
        d.qpos[:] = veh.data.qpos
        d.qvel[:] = veh.data.qvel
        mujoco.mj_forward(self._render_model, d)      # a copy: the simulation's mjData is not touched
        body = veh.model.body(veh.main_body).id
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING      # follows the vehicle
        cam.trackbodyid = body
        # frames the vehicle: 3.5 times its bounding radius, from behind and above its heading
        cam.distance = float(np.clip(3.5 * _body_radius(veh.model, body), 1.5, 60.0))
        cam.elevation = -20.0
        R = d.xmat[body].reshape(3, 3)
        cam.azimuth = float(np.degrees(np.arctan2(R[1, 0], R[0, 0]))) + 180.0 - 30.0
        self._renderer.update_scene(d, camera=cam)
        return self._renderer.render().copy()

    def close(self):
        self._close_recorder()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()


_OPTIONS = ("scenario", "overrides", "decision_period_s", "budget_s", "action_mode", "reward_weights",
            "heading_ref_deg", "aligned_sigma_deg", "end_when_aligned", "randomize_heading", "difficulty", "site",
            "imu_grade", "sensors", "sea_state", "accel_mps2", "turn_rate_dps", "max_speed_mps", "rotate_deg",
            "max_lateral_accel_mps2", "jerk_mps3", "render_mode", "render_width", "render_height")


def _body_radius(model, body: int) -> float:
    """Bounding radius (m) of the geoms of ``body``'s subtree about the body (approximate: body offsets added)."""
    r = 0.5
    for g in range(model.ngeom):
        b = int(model.geom_bodyid[g])
        if b == 0 or int(model.body_rootid[b]) != int(model.body_rootid[body]):
            continue
        off = float(np.linalg.norm(model.geom_pos[g])) + (float(np.linalg.norm(model.body_pos[b])) if b != body else 0)
        r = max(r, off + float(model.geom_rbound[g]))
    return r


class CarAlignEnv(AlignEnv):
    """``alignlab/CarAlign-v0``: the MuJoCo car."""

    kind = "car"


class BoatAlignEnv(AlignEnv):
    """``alignlab/BoatAlign-v0``: the MuJoCo boat."""

    kind = "boat"


class QuadAlignEnv(AlignEnv):
    """``alignlab/QuadAlign-v0``: the MuJoCo quadrotor."""

    kind = "quadrotor"


ENV_CLASSES = {"car": CarAlignEnv, "boat": BoatAlignEnv, "quadrotor": QuadAlignEnv}


class RecordEpisodes(gym.Wrapper):
    """Write one MCAP file per episode (``alignlab review`` / Foxglove), through the runner's recorder.

    Files: ``folder / f"{name_prefix}-episode-{n:04d}.mcap"``.  Each holds the episode's scenario
    (the agent's plan is in the ``/events`` actions and in the result's ``episode.plan``), the
    truth, sensors, estimates and the final result.  An unfinished episode's file is closed
    (status ``aborted``) at the next reset or at ``close()``.
    """

    def __init__(self, env: gym.Env, folder: str | Path, name_prefix: str = "alignlab"):
        super().__init__(env)
        self.folder = Path(folder)
        self.name_prefix = str(name_prefix)
        self.paths: list[Path] = []
        self.env.unwrapped.recorder_factory = self._open

    def _open(self, sc, episode: int):
        try:
            v = version("alignlab")
        except PackageNotFoundError:
            v = "0+unknown"
        path = self.folder / f"{self.name_prefix}-episode-{episode:04d}.mcap"
        self.paths.append(path)
        return RunRecorder(path, scenario_toml=sc.to_toml(), scenario_name=sc.name, seed=sc.seed, version=v,
                           origin=(sc.lat_rad, sc.lon_rad, sc.site.height_m), start_time_ns=start_time_ns_of(sc.site.date))


def register_envs() -> None:
    """Register the three environments with gymnasium (idempotent; ids already registered are
    skipped, so there is no re-registration warning): the ``gymnasium.envs`` entry point.

    The same table and the same call as the start-up hook (:mod:`alignlab.envs.gym.autoload`),
    which normally has registered them already when gymnasium was imported."""
    register(registration)


# registration when gymnasium imports this module by a module-qualified id
# ("alignlab.envs.gym.env:alignlab/CarAlign-v0"): registering three specs, no simulation work
register_envs()


def benchmark(budget_s: float = 120.0, episodes: int = 2, seed: int = 0, physics_hz: float | None = None) -> dict:
    """Environment steps per second (1 s decision period, car, gnss-inmotion, MEMS + GNSS) on one core.

    A first episode (not timed) compiles the kernels and, 25 steps in (turning at 10 m/s), times
    raw MuJoCo stepping of the same model from that state for 10 decision periods (``mj_step``
    with the controls held, no driver, no data extraction; ``MujocoVehicle.raw_step``); then
    ``episodes`` timed episodes of a plan with holds, accelerations, turns and braking; the
    runner reference is the last episode's plan and seed as a scenario through ``Run.run`` (no
    environment), measured in the same process.  ``physics_hz``: None for the default scenario's
    rate (:data:`CAR_ENV_PHYSICS_HZ`), else ``simulation.physics_hz``.

    Returns ``env_steps_per_s``, ``reset_s`` (mean), ``steps``, ``runner_only_chunks_per_s``,
    ``env_overhead_ratio`` (environment time per step / runner time per chunk), ``physics_hz``,
    ``raw_mujoco_period_s`` (raw stepping of one decision period) and ``env_step_to_raw_ratio``
    (environment time per step / ``raw_mujoco_period_s``).
    """
    overrides = [] if physics_hz is None else [f"simulation.physics_hz={float(physics_hz):g}"]
    env = CarAlignEnv(budget_s=budget_s, overrides=overrides)
    actions = ([0] * 10 + [2] * 10 + [5] * 10 + [1] * 10 + [3] * 10 + [0] * 10) * int(budget_s // 60 + 1)
    period_steps = int(round(env.scenario.physics_hz * env.decision_period_s))
    raw: list[float] = []

    def warm_up(s: int) -> None:
        env.reset(seed=s)
        done, k = False, 0
        while not done:
            *_, term, trunc, _ = env.step(actions[k])
            done, k = term or trunc, k + 1
            if k == min(25, env.max_steps):                  # turning at 10 m/s (in the default plan)
                env.vehicle.raw_step(period_steps)          # its own mjData, from the current state
                t0 = time.perf_counter()
                env.vehicle.raw_step(10 * period_steps)
                raw.append((time.perf_counter() - t0) / 10)

    warm_up(seed + 1000)                             # warm-up: numba compilation; the raw reference
    steps, wall, resets = 0, 0.0, 0.0
    for ep in range(episodes):
        t0 = time.perf_counter()
        env.reset(seed=seed + ep)
        resets += time.perf_counter() - t0
        t1 = time.perf_counter()
        steps += _timed_rest(env, actions)
        wall += time.perf_counter() - t1
    raw_sc = copy.deepcopy(env.scenario.raw)
    raw_sc["manoeuvre"] = [{m.key: (m.duration_s if m.kind in ("hold", "cruise") else _table(m))} for m in env.plan]
    raw_sc["seed"] = env.run_scenario.seed
    t0 = time.perf_counter()
    Run(validate_scenario(raw_sc)).run()
    ref = time.perf_counter() - t0
    return {"env_steps_per_s": steps / wall, "reset_s": resets / episodes, "steps": steps,
            "runner_only_chunks_per_s": budget_s / ref, "env_overhead_ratio": (wall / steps) / (ref / budget_s),
            "physics_hz": env.scenario.physics_hz, "raw_mujoco_period_s": raw[0],
            "env_step_to_raw_ratio": (wall / steps) / raw[0]}


def _timed_rest(env, actions) -> int:
    done, k = False, 0
    while not done:
        *_, term, trunc, _ = env.step(actions[k])
        done, k = term or trunc, k + 1
    return k


def _table(m) -> dict:
    """The ``[[manoeuvre]]`` table value of a Manoeuvre (accelerate, decelerate, turn, rotate)."""
    if m.kind in ("accelerate", "decelerate"):
        return {"to_speed_mps": m.to_speed_mps, "over_s": m.duration_s}
    if m.kind == "turn":
        return {"by_deg": m.by_deg, "rate_dps": m.rate_dps}
    return {"by_deg": m.by_deg}


if __name__ == "__main__":
    if "--bench" in sys.argv:
        hz = float(sys.argv[sys.argv.index("--physics-hz") + 1]) if "--physics-hz" in sys.argv else None
        print(json.dumps(benchmark(physics_hz=hz)))
