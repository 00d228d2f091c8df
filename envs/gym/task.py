"""The alignment task: what the agent sees, what it can do, and how it is scored.

The gymnasium environments (:mod:`alignlab.envs.gym.env`) are thin adapters over the
definitions of this module and the one runner (:class:`~alignlab.envs.run.runner.Run`);
``alignlab search`` (:mod:`alignlab.envs.tools.search`) scores manoeuvre plans with the same
:class:`EpisodeScorer` through :func:`play_plan`, so that a plan's search score is the return an
agent would get by commanding the same manoeuvres.  Definitions (also in ``docs/gym.md``):

Observation (float32 vector, :data:`OBS_FIELDS`): only what an INS knows -- the
strategy's :class:`~alignlab.estimator.alignment.strategies.Estimate` (attitude, sigmas, speed),
the measured sensor blocks of the last decision period (availability, valid-sample
fractions, measured speeds, mean IMU specific force and angular rate), elapsed time,
and the agent's own commands (planned speed, commanded heading change).  It is computed
by :func:`observe`, whose arguments hold no truth.

Reward (:class:`RewardWeights`; the reward of a step is the sum of its terms, each in
``info["reward_terms"]``):

* ``heading`` (last step only): ``-w_heading * log10(1 + |dH| / heading_ref_deg)``, with
  ``dH`` the final heading error against the truth (180 deg when the INS has no heading) and
  ``heading_ref_deg`` what the sensors allow (:func:`heading_reference_deg`);
* ``time``: ``-w_time * dt / budget_s`` for each step that ends with the INS not aligned
  (its heading sigma unknown or above ``aligned_sigma_deg``, default twice ``heading_ref_deg``):
  ``-w_time`` for an alignment that never converges, 0 for one aligned at once and kept;
* ``distance``: ``-w_distance * d / 1000 m``, ``d`` the horizontal distance travelled in the
  step (truth);
* ``effort``: ``-w_effort * (|dV| / 10 m/s + |dpsi| / 180 deg)`` for the commanded speed
  change and heading change of the step's manoeuvre.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignlab.envs.run.runner import Run
from alignlab.envs.scenario.schema import Scenario
from alignlab.estimator.budget import equations as budget
from alignlab.models.errors import ConfigError
from alignlab.models.sensors.catalog import NORTH_FINDING_REPEATABILITY_DPH
from alignlab.models.units import RAD_TO_DEG, RPS_TO_DPH
from alignlab.models.vehicles.manoeuvres import Manoeuvre

#: discrete manoeuvre primitives (``action_mode = "discrete"``), in action-index order
ACTIONS = ("hold", "cruise", "accelerate", "brake", "turn_left", "turn_right", "rotate")
ACTION_MODES = ("discrete", "continuous")
#: aiding sensor sections whose availability is observed
AIDS = ("gnss", "odometer", "dvl", "dual_antenna", "magnetometer")
#: effort normalisation: a speed change of this size, or a heading change of 180 deg, is one unit
EFFORT_SPEED_MPS = 10.0
EFFORT_HEADING_DEG = 180.0
DISTANCE_SCALE_M = 1000.0
#: heading error (deg) scored when the INS has no heading at the end
NO_HEADING_ERROR_DEG = 180.0
#: the reward terms, in the order ``info["reward_terms"]`` lists them
REWARD_TERMS = ("heading", "time", "distance", "effort")
LOG_SIGMA_UNKNOWN = 2.5          # log10(deg) reported for an unknown sigma (316 deg)

#: the observation vector, in order: (name, low, high, meaning)
OBS_FIELDS: tuple[tuple[str, float, float, str], ...] = (
    ("time_fraction", 0.0, 1.0, "elapsed time / budget_s"),
    ("heading_sin", -1.0, 1.0, "sin of the INS heading (0 if unknown)"),
    ("heading_cos", -1.0, 1.0, "cos of the INS heading (0 if unknown)"),
    ("heading_known", 0.0, 1.0, "1 if the INS has a heading"),
    ("roll_rad", -math.pi, math.pi, "INS roll (0 if unknown)"),
    ("pitch_rad", -math.pi / 2, math.pi / 2, "INS pitch (0 if unknown)"),
    ("log10_heading_sigma_deg", -4.0, LOG_SIGMA_UNKNOWN, "INS heading one-sigma, log10(deg)"),
    ("log10_roll_sigma_deg", -4.0, LOG_SIGMA_UNKNOWN, "INS roll one-sigma, log10(deg)"),
    ("log10_pitch_sigma_deg", -4.0, LOG_SIGMA_UNKNOWN, "INS pitch one-sigma, log10(deg)"),
    ("filter_running", 0.0, 1.0, "1 once the strategy's fine stage runs"),
    ("ins_speed_mps", 0.0, 100.0, "horizontal speed of the INS velocity (0 if none)"),
    *((f"{a}_available", 0.0, 1.0, f"1 if the scenario has [{a}]") for a in AIDS),
    *((f"{a}_valid_fraction", 0.0, 1.0, f"valid {a} samples / samples in the last period") for a in AIDS),
    ("gnss_speed_mps", 0.0, 100.0, "horizontal speed of the last valid GNSS velocity"),
    ("odometer_speed_mps", -100.0, 100.0, "last valid odometer speed"),
    ("dvl_speed_mps", 0.0, 100.0, "horizontal speed of the last valid DVL velocity"),
    ("imu_f_forward_mps2", -200.0, 200.0, "mean measured specific force, forward, last period"),
    ("imu_f_left_mps2", -200.0, 200.0, "mean measured specific force, left"),
    ("imu_f_up_mps2", -200.0, 200.0, "mean measured specific force, up"),
    ("imu_rate_forward_dps", -1000.0, 1000.0, "mean measured angular rate, forward"),
    ("imu_rate_left_dps", -1000.0, 1000.0, "mean measured angular rate, left"),
    ("imu_rate_up_dps", -1000.0, 1000.0, "mean measured angular rate, up"),
    ("commanded_speed_mps", 0.0, 100.0, "planned speed at the end of the commanded manoeuvres"),
    ("commanded_turn_sin", -1.0, 1.0, "sin of the commanded heading change since the start"),
    ("commanded_turn_cos", -1.0, 1.0, "cos of the commanded heading change since the start"),
)
OBS_NAMES = tuple(f[0] for f in OBS_FIELDS)
OBS_LOW = np.array([f[1] for f in OBS_FIELDS], dtype=np.float32)
OBS_HIGH = np.array([f[2] for f in OBS_FIELDS], dtype=np.float32)

#: primitive sizes per vehicle kind: acceleration (m/s^2), turn rate (deg/s), top speed (m/s)
PRIMITIVE_DEFAULTS = {
    "car": {"accel_mps2": 1.0, "turn_rate_dps": 10.0, "max_speed_mps": 15.0},
    "boat": {"accel_mps2": 0.4, "turn_rate_dps": 5.0, "max_speed_mps": 6.0},
    "quadrotor": {"accel_mps2": 1.0, "turn_rate_dps": 15.0, "max_speed_mps": 8.0},
}


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (each term is documented in the module docstring)."""

    heading: float = 1.0
    time: float = 1.0
    distance: float = 0.5
    effort: float = 0.1

    @classmethod
    def from_any(cls, w: RewardWeights | Mapping[str, float] | None) -> RewardWeights:
        """Weights from a mapping (unknown keys: ConfigError naming them), or the defaults."""
        if w is None:
            return cls()
        if isinstance(w, RewardWeights):
            return w
        if not isinstance(w, Mapping):
            raise ConfigError(f"reward_weights must be a mapping of {', '.join(cls.names())}, got {w!r}",
                              "reward_weights")
        for k, v in w.items():
            if k not in cls.names():
                raise ConfigError(f"reward_weights.{k}: unknown term; allowed: {', '.join(cls.names())}",
                                  f"reward_weights.{k}")
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ConfigError(f"reward_weights.{k} must be a number >= 0, got {v!r}", f"reward_weights.{k}")
        return cls(**{k: float(v) for k, v in w.items()})

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))


# --------------------------------------------------------------------------- references


#: the time span (s) of the GNSS in-motion term of the heading reference: a fixed figure, so that the
#: reward scale does not depend on the episode's budget (scores at different budgets compare)
REFERENCE_SPAN_S = 120.0


def heading_reference_deg(sc: Scenario, span_s: float = REFERENCE_SPAN_S) -> float:
    """What the sensors of scenario ``sc`` allow for the heading (deg, one sigma), over a fixed
    span of ``span_s`` (default :data:`REFERENCE_SPAN_S`, 120 s, whatever the budget): the best of

    * Earth rate with bias separation (multi-position, Eq. 17): gyro bias instability / (Omega cos L),
      for a North-finding IMU (repeatability <= 0.1 deg/h);
    * GNSS in motion (``budget.gnss_inmotion_heading_sigma_rad``, Eq. 45): a 10 m/s speed change
      in the middle of ``span_s``, with the receiver's horizontal sigma;
    * dual antenna (Eq. 44): relative sigma / baseline;
    * magnetometer: the declination model's sigma;

    10 deg when none applies; at least 0.01 deg.
    """
    cands = []
    g = sc.imu.gyro
    lat = sc.lat_rad
    if g.bias_repeatability * RPS_TO_DPH <= NORTH_FINDING_REPEATABILITY_DPH and abs(math.degrees(lat)) < 89:
        cands.append(float(budget.eq17_heading_sigma_rad(max(g.bias_instability, 1e-12), lat)) * RAD_TO_DEG)
    half = 0.5 * float(span_s)
    if "gnss" in sc.aiding:
        hs = float(getattr(sc.aiding["gnss"], "horizontal_sigma_m", 0.0) or 0.0)
        cands.append(budget.gnss_inmotion_heading_sigma_rad(max(hs, 1e-3), 10.0, half, half) * RAD_TO_DEG)
    if "dual_antenna" in sc.aiding:
        da = sc.aiding["dual_antenna"]
        b = float(getattr(da, "baseline_m", 0.0) or 0.0)
        if b > 0:
            cands.append(float(budget.eq44_heading_sigma_rad(float(da.relative_sigma_m), b)) * RAD_TO_DEG)
    if "magnetometer" in sc.aiding:
        cands.append(float(getattr(sc.aiding["magnetometer"], "declination_sigma_deg", 0.5) or 0.5))
    return max(0.01, min(cands)) if cands else 10.0


# --------------------------------------------------------------------------- actions


@dataclass
class CommandState:
    """The agent's commands so far (what it knows of its own plan)."""

    speed_mps: float = 0.0          #: planned speed at the end of the plan
    turn_deg: float = 0.0           #: commanded heading change since the start (clockwise)
    n: int = 0                      #: manoeuvres appended
    lat_mps2: float = 0.0           #: commanded lateral acceleration of the last manoeuvre (v rate, right > 0)

    def applied(self, m: Manoeuvre) -> None:
        """Update the commands with manoeuvre ``m`` (speed, heading, lateral acceleration, count)."""
        _, v = effort_units(m, self.speed_mps)
        self.lat_mps2 = (math.copysign(self.speed_mps * math.radians(float(m.rate_dps)), float(m.by_deg))
                         if m.kind == "turn" else 0.0)
        self.speed_mps = v
        if m.by_deg is not None:
            self.turn_deg = (self.turn_deg + float(m.by_deg)) % 360.0
        self.n += 1


def effort_units(m: Manoeuvre, v_before: float) -> tuple[float, float]:
    """(effort units, planned speed after) of manoeuvre ``m`` from planned speed ``v_before``."""
    if m.kind == "hold":
        return abs(v_before) / EFFORT_SPEED_MPS, 0.0
    if m.kind in ("accelerate", "decelerate"):
        return abs(float(m.to_speed_mps) - v_before) / EFFORT_SPEED_MPS, float(m.to_speed_mps)
    if m.kind in ("turn", "rotate"):
        return abs(float(m.by_deg)) / EFFORT_HEADING_DEG, (v_before if m.kind == "turn" else 0.0)
    return 0.0, v_before


def plan_effort(plan: list[Manoeuvre]) -> float:
    """Total effort units of a plan from rest."""
    v, total = 0.0, 0.0
    for m in plan:
        e, v = effort_units(m, v)
        total += e
    return total


@dataclass(frozen=True)
class PrimitiveSizes:
    accel_mps2: float
    turn_rate_dps: float
    max_speed_mps: float
    rotate_deg: float = 180.0


#: per vehicle kind: largest change of the commanded acceleration per second (m/s^3) and the default
#: cap of the lateral (centripetal) acceleration of a turn (m/s^2).  Jerk: 2.5 m/s^3 for a car is the
#: upper end of "comfortable" longitudinal jerk in road-vehicle studies (e.g. Bae et al. 2019,
#: "Self-driving like a human driver instead of a robocar", arXiv:1909.11560, 0.9-2.5 m/s^3); the
#: lateral cap of 3 m/s^2 (0.3 g) is about the most a driver uses in normal driving (AASHTO "Green
#: Book" side friction factors 0.1-0.3 at road speeds), well inside the car model's 0.8 g of grip.
#: The boat and the quadrotor are bounded by their own plan limits (turn radius, yaw rate, tilt).
MOTION_DEFAULTS = {
    "car": {"jerk_mps3": 2.5, "lateral_mps2": 3.0, "rotate_yaw_dps": 19.5, "yaw_step_dps": 10.0},
    "boat": {"jerk_mps3": 0.8, "lateral_mps2": math.inf, "rotate_yaw_dps": 6.0, "yaw_step_dps": 5.0},
    "quadrotor": {"jerk_mps3": 4.0, "lateral_mps2": 3.0, "rotate_yaw_dps": 30.0, "yaw_step_dps": 15.0},
}
#: ``yaw_step_dps``: the commanded turn rate changes by at most this much from one period to the next
#: (a step of the yaw-rate reference makes the steering overshoot: at 3.7 m/s a 0 -> 38 deg/s step
#: gave twice the commanded lateral acceleration); the default primitive rates are within it.
#: ``rotate_yaw_dps``: the yaw rate of each vehicle's own ``rotate`` (car: 1.5 m/s on its 4.4 m
#: rotate radius, ``Car.ROTATE_SPEED_MPS`` and ``ROTATE_STEER_RAD``; boat and quadrotor:
#: ``ROTATE_RATE_DPS``), for the envelope of the yaw rate.


@dataclass(frozen=True)
class ActionLimits:
    """The envelope every action goes through: the vehicle's own plan limits (:class:`VehicleLimits`),
    the environment's jerk limit and lateral-acceleration cap.

    ``accel_mps2`` is the largest speed change rate a primitive commands: at most the vehicle's
    acceleration and deceleration limits and ``jerk_mps3 T / 2`` (so that reversing from full
    acceleration to full braking between two periods of ``T`` stays within the jerk limit)."""

    vehicle: Any                    #: the vehicle's VehicleLimits
    max_speed_mps: float
    accel_mps2: float
    jerk_mps3: float
    lateral_mps2: float
    yaw_step_dps: float = math.inf

    def turn_rate_dps(self, v_mps: float) -> tuple[float, str]:
        """The fastest turn at planned speed ``v_mps`` (deg/s) and what sets it: the vehicle's own
        limit (lateral grip, turn radius, yaw rate) or the lateral cap (``"lateral cap"``)."""
        if v_mps < self.vehicle.min_turn_speed_mps or v_mps <= 0:
            return 0.0, "speed"
        top, why = self.vehicle.max_turn_rate_dps(v_mps)
        if math.isfinite(self.lateral_mps2):
            cap = math.degrees(self.lateral_mps2 / v_mps)
            if cap < top:
                top, why = cap, "lateral cap"
        return top, why

    def max_yaw_rate_dps(self, v_max: float | None = None) -> float:
        """The fastest commanded turn over the speeds up to ``v_max`` (default ``max_speed_mps``), deg/s."""
        vs = np.linspace(max(self.vehicle.min_turn_speed_mps, 1e-3), v_max or self.max_speed_mps, 200)
        return float(max(self.turn_rate_dps(float(v))[0] for v in vs))


def action_limits(kind: str, vlim, sizes: PrimitiveSizes, period_s: float, jerk_mps3: float | None = None,
                  lateral_mps2: float | None = None) -> tuple[ActionLimits, PrimitiveSizes, list[str]]:
    """The envelope of vehicle ``kind`` (its VehicleLimits ``vlim``), and the primitive sizes clipped to
    it, with one note per clipped size (what was asked, what is used, which limit)."""
    d = MOTION_DEFAULTS[kind]
    j = d["jerk_mps3"] if jerk_mps3 is None else float(jerk_mps3)
    lat = d["lateral_mps2"] if lateral_mps2 is None else float(lateral_mps2)
    lat = min(lat, vlim.max_lateral_accel_mps2)
    notes = []
    a_top = min(vlim.max_accel_mps2, vlim.max_decel_mps2, 0.5 * j * period_s)
    acc = sizes.accel_mps2
    if acc > a_top:
        why = ("the vehicle's acceleration limit" if a_top < 0.5 * j * period_s
               else f"the jerk limit {j:g} m/s^3 over a {period_s:g} s period")
        notes.append(f"accel_mps2 = {acc:g} clipped to {a_top:.4g} m/s^2 ({why})")
        acc = a_top
    vmax = sizes.max_speed_mps
    if vmax > vlim.max_speed_mps:
        notes.append(f"max_speed_mps = {vmax:g} clipped to {vlim.max_speed_mps:g} m/s (the vehicle's top speed)")
        vmax = vlim.max_speed_mps
    lim = ActionLimits(vlim, vmax, acc, j, lat, d["yaw_step_dps"])
    return lim, PrimitiveSizes(acc, sizes.turn_rate_dps, vmax, sizes.rotate_deg), notes


def candidates(kind: str, a: float, r: float, cmd: CommandState, sz: PrimitiveSizes,
               period_s: float, lim: ActionLimits | None = None, notes: list[str] | None = None
               ) -> list[tuple[str, Manoeuvre | None]]:
    """Manoeuvres for one decision period, in order of preference (the first feasible is used).

    ``kind`` is a discrete primitive (:data:`ACTIONS`); ``a`` and ``r`` in [-1, 1] scale the
    acceleration and the turn rate (1 for discrete primitives).  With ``lim`` every candidate is
    inside the envelope: a ``hold`` while moving ramps the speed down at ``sz.accel_mps2`` (it
    does not drop the planned speed to 0 at once), a turn's rate is at most
    :meth:`ActionLimits.turn_rate_dps` at the planned speed; each such change is described in
    ``notes`` (the environment puts them in ``info["action_limited"]``).
    """
    v = cmd.speed_mps
    T = period_s
    out: list[tuple[str, Manoeuvre | None]] = []
    note = notes.append if notes is not None else (lambda _s: None)
    hold = ("hold", Manoeuvre("hold", T, index=cmd.n))
    cruise = ("cruise", Manoeuvre("cruise", T, index=cmd.n)) if v > 0 else hold
    if kind == "hold":
        if v > 0 and lim is not None:
            to = max(0.0, v - sz.accel_mps2 * T)
            note(f"hold at {v:.4g} m/s: braking at {sz.accel_mps2:.4g} m/s^2 to {to:.4g} m/s (the vehicle stops "
                 "within its limits)")
            return [("brake", Manoeuvre("decelerate", T, to_speed_mps=round(to, 9), index=cmd.n))]
        return [hold]
    if kind == "cruise":
        return [cruise]
    if kind == "accelerate":
        to = min(sz.max_speed_mps, v + abs(a) * sz.accel_mps2 * T)
        if to > v + 1e-9:
            out.append(("accelerate", Manoeuvre("accelerate", T, to_speed_mps=round(to, 9), index=cmd.n)))
        else:
            note(f"accelerate at the top speed {sz.max_speed_mps:g} m/s: cruise")
        return [*out, cruise]
    if kind == "brake":
        to = max(0.0, v - abs(a) * sz.accel_mps2 * T)
        if to < v - 1e-9:
            out.append(("brake", Manoeuvre("decelerate", T, to_speed_mps=round(to, 9), index=cmd.n)))
        return [*out, cruise]
    if kind in ("turn_left", "turn_right"):
        sgn = 1.0 if kind == "turn_right" else -1.0
        rate = abs(r) * sz.turn_rate_dps
        if lim is not None:
            top, why = lim.turn_rate_dps(v)
            # lateral jerk: the commanded lateral acceleration changes by at most jerk T per period
            prev = cmd.lat_mps2 * sgn
            jt = max(0.0, prev) + lim.jerk_mps3 * T
            if v > 0 and math.degrees(jt / v) < top:
                top, why = math.degrees(jt / v), f"lateral jerk {lim.jerk_mps3:g} m/s^3"
            ys = max(0.0, math.degrees(prev / v) if v > 0 else 0.0) + lim.yaw_step_dps
            if ys < top:
                top, why = ys, f"turn-rate step {lim.yaw_step_dps:g} deg/s per period"
            if top <= 1e-6:
                note(f"{kind} at {v:.4g} m/s: the vehicle cannot turn below "
                     f"{lim.vehicle.min_turn_speed_mps:g} m/s: {cruise[0]}")
                return [cruise]
            if rate > top:
                note(f"{kind} at {rate:.4g} deg/s clipped to {top:.4g} deg/s at {v:.4g} m/s ({why})")
                rate = top * (1.0 - 1e-9)
            if rate > 1e-6:
                out.append((kind, Manoeuvre("turn", None, by_deg=sgn * rate * T, rate_dps=rate, index=cmd.n)))
            return [*out, cruise]
        for f in (1.0, 0.5, 0.25):
            rt = rate * f
            if rt > 1e-6:
                out.append((kind, Manoeuvre("turn", None, by_deg=sgn * rt * T, rate_dps=rt, index=cmd.n)))
        return [*out, cruise]
    if kind == "rotate":
        if v > 0 and lim is not None:
            note(f"rotate at {v:.4g} m/s: the vehicle must stop first: braking")
            return candidates("brake", 1.0, 1.0, cmd, sz, period_s, lim, notes)
        return [("rotate", Manoeuvre("rotate", None, by_deg=sz.rotate_deg, index=cmd.n)), ("brake", None), cruise]
    raise ValueError(f"unknown primitive {kind!r}; allowed: {', '.join(ACTIONS)}")


def continuous_kind(action: NDArray, cmd: CommandState, deadband: float = 0.05) -> tuple[str, float, float]:
    """Primitive of a continuous action ``[accel, turn, rotate]`` in [-1, 1]^3: ``rotate`` when the
    third component is above 0.5 (by ``rotate_deg``; a moving vehicle brakes first); a turn when
    ``|turn|`` is above the dead band and larger than ``|accel|`` (the speed is then held), else a
    speed change, else hold (stopped) or cruise.  A 2-vector (no rotate) is accepted too."""
    a, r = float(action[0]), float(action[1])
    if len(action) > 2 and float(action[2]) > 0.5:
        return "rotate", 1.0, 1.0
    if abs(r) > deadband and abs(r) >= abs(a):
        return ("turn_right" if r > 0 else "turn_left"), 1.0, abs(r)
    if a > deadband:
        return "accelerate", a, 1.0
    if a < -deadband:
        return "brake", a, 1.0
    return ("cruise" if cmd.speed_mps > 0 else "hold"), 1.0, 1.0


# --------------------------------------------------------------------------- observation


def _log_sigma(x: float | None) -> float:
    if x is None or not np.isfinite(x) or x <= 0:
        return LOG_SIGMA_UNKNOWN
    return float(np.clip(math.log10(math.degrees(x)), -4.0, LOG_SIGMA_UNKNOWN))


def _valid(block) -> NDArray | None:
    if block is None:
        return None
    v = getattr(block, "valid", None)
    if v is None:
        t = getattr(block, "t_s", None)
        return None if t is None else np.ones(len(np.atleast_1d(t)), dtype=bool)
    return np.asarray(v, dtype=bool)


def observe(est, imu, aids: Mapping[str, Any], present: frozenset[str], t_s: float, budget_s: float,
            cmd: CommandState) -> NDArray:
    """The observation vector (:data:`OBS_FIELDS`) from what the INS knows.

    Parameters
    ----------
    est : Estimate -- the strategy's estimate at the end of the period
    imu : the measured IMU block of the period (``t_s``, ``dtheta_b``, ``dv_b``), or None
    aids : measured aiding blocks of the period, by section name
    present : aiding sections of the scenario
    t_s : float, s -- elapsed time; budget_s : float, s
    cmd : the agent's own commands

    Returns
    -------
    ndarray, shape (len(OBS_FIELDS),), float32 -- a new array (never a view)
    """
    o = np.zeros(len(OBS_FIELDS), dtype=np.float64)
    o[0] = t_s / budget_s
    h = est.heading_rad
    if h is not None and np.isfinite(h):
        o[1], o[2], o[3] = math.sin(h), math.cos(h), 1.0
    o[4] = est.roll_rad if np.isfinite(est.roll_rad) else 0.0
    o[5] = est.pitch_rad if np.isfinite(est.pitch_rad) else 0.0
    o[6] = _log_sigma(est.heading_sigma_rad)
    o[7] = _log_sigma(est.roll_sigma_rad)
    o[8] = _log_sigma(est.pitch_sigma_rad)
    o[9] = 1.0 if (est.extra or {}).get("phase") == "fine" else 0.0
    if est.v_n is not None:
        o[10] = float(np.hypot(est.v_n[0], est.v_n[1]))
    i = 11
    for a in AIDS:
        o[i] = 1.0 if a in present else 0.0
        i += 1
    for a in AIDS:
        v = _valid(aids.get(a))
        o[i] = float(v.mean()) if v is not None and v.size else 0.0
        i += 1
    g = aids.get("gnss")
    if g is not None and len(g.t_s):
        ok = np.flatnonzero(_valid(g))
        if ok.size:
            o[i] = float(np.hypot(*np.asarray(g.v_n)[ok[-1], :2]))
    od = aids.get("odometer")
    if od is not None and len(od.t_s):
        ok = np.flatnonzero(_valid(od))
        if ok.size:
            o[i + 1] = float(np.asarray(od.speed_mps)[ok[-1]])
    dv = aids.get("dvl")
    if dv is not None and len(dv.t_s):
        ok = np.flatnonzero(_valid(dv))
        if ok.size:
            o[i + 2] = float(np.hypot(*np.asarray(dv.v_b)[ok[-1], :2]))
    i += 3
    if imu is not None and len(imu.t_s) > 1:
        T = float(imu.t_s[-1] - imu.t_s[0]) * len(imu.t_s) / (len(imu.t_s) - 1)
        o[i:i + 3] = np.sum(imu.dv_b, axis=0) / T
        o[i + 3:i + 6] = np.degrees(np.sum(imu.dtheta_b, axis=0) / T)
    i += 6
    o[i] = cmd.speed_mps
    o[i + 1] = math.sin(math.radians(cmd.turn_deg))
    o[i + 2] = math.cos(math.radians(cmd.turn_deg))
    return np.clip(o, OBS_LOW, OBS_HIGH).astype(np.float32)


# --------------------------------------------------------------------------- scoring


class EpisodeScorer:
    """Reward terms of an episode, chunk by chunk (the env and ``alignlab search`` share it).

    Parameters
    ----------
    weights : RewardWeights
    budget_s : float, s -- the time budget (normalises the time term)
    heading_ref_deg : float, deg -- the heading the sensors allow
    aligned_sigma_deg : float, deg -- the INS is aligned once its heading sigma is below this
    """

    def __init__(self, weights: RewardWeights, budget_s: float, heading_ref_deg: float, aligned_sigma_deg: float):
        self.w = weights
        self.budget_s = float(budget_s)
        self.heading_ref_deg = float(heading_ref_deg)
        self.aligned_sigma_deg = float(aligned_sigma_deg)
        self.distance_m = 0.0
        self.effort = 0.0
        self.aligned_at_s: float | None = None     #: first time the INS was aligned
        self.aligned = False                       #: aligned at the end of the last chunk
        self.unaligned_s = 0.0                     #: time spent not aligned, s
        self._last_pos: NDArray | None = None
        self._t = 0.0

    def start(self, initial_pos_w: NDArray) -> None:
        self._last_pos = np.asarray(initial_pos_w, dtype=float)[:2].copy()

    def chunk_terms(self, truth, est, effort_units: float) -> dict[str, float]:
        """Time, distance and effort terms of one period ending with truth chunk ``truth``."""
        p = np.asarray(truth.pos_w)[:, :2]
        path = np.concatenate([self._last_pos[None], p]) if self._last_pos is not None else p
        d = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
        self._last_pos = p[-1].copy()
        dt = float(truth.t_s[-1]) - self._t
        self._t = float(truth.t_s[-1])
        self.distance_m += d
        self.effort += effort_units
        s = est.heading_sigma_rad
        self.aligned = bool(s is not None and np.isfinite(s) and math.degrees(s) <= self.aligned_sigma_deg)
        if self.aligned and self.aligned_at_s is None:
            self.aligned_at_s = self._t
        if not self.aligned:
            self.unaligned_s += dt
        return {
            "heading": 0.0,
            "time": 0.0 if self.aligned else -self.w.time * dt / self.budget_s,
            "distance": -self.w.distance * d / DISTANCE_SCALE_M,
            "effort": -self.w.effort * effort_units,
        }

    def heading_term(self, heading_error_deg: float | None) -> float:
        """The heading term of a final heading error (deg; None: the INS has no heading)."""
        e = NO_HEADING_ERROR_DEG if heading_error_deg is None else abs(float(heading_error_deg))
        return -self.w.heading * math.log10(1.0 + e / self.heading_ref_deg)

    def end(self, run: Run) -> float:
        """The heading term at the end of an episode: the final heading error of ``run``'s last chunk."""
        return self.heading_term((run.final or {}).get("heading_error_deg"))

    def summary(self) -> dict[str, Any]:
        return {"distance_m": self.distance_m, "effort_units": self.effort, "aligned_at_s": self.aligned_at_s,
                "unaligned_s": self.unaligned_s,
                "heading_ref_deg": self.heading_ref_deg, "aligned_sigma_deg": self.aligned_sigma_deg}


def zero_terms() -> dict[str, float]:
    """The reward terms of :data:`REWARD_TERMS`, all 0."""
    return dict.fromkeys(REWARD_TERMS, 0.0)


def play_plan(run: Run, scorer: EpisodeScorer, plan: list[Manoeuvre], end_when_aligned: bool = False) -> dict[str, float]:
    """Score a fixed plan as the environment scores an agent commanding the same manoeuvres.

    ``run`` (a run of a scenario whose plan is ``plan``) is stepped
    to its end, or until the INS is aligned with ``end_when_aligned``; each chunk adds its time and
    distance terms and the effort of each manoeuvre that starts in it (as the environment charges it
    when the manoeuvre is commanded); the heading term comes from the last chunk.

    Returns
    -------
    dict -- the episode's total of each term of :data:`REWARD_TERMS`
    """
    terms = zero_terms()
    started = -1
    v = 0.0
    while run.step():
        truth = run.last_truth
        mi = np.asarray(truth.extras.get("manoeuvre_index", [started]))
        effort = 0.0
        top = min(int(mi.max()) if mi.size else started, len(plan) - 1)
        while started < top:          # each manoeuvre's effort when it starts, as the env charges it
            started += 1
            e, v = effort_units(plan[started], v)
            effort += e
        for k, x in scorer.chunk_terms(truth, run.last_estimate, effort).items():
            terms[k] += x
        if end_when_aligned and scorer.aligned:
            break
    terms["heading"] = scorer.end(run)
    return terms
