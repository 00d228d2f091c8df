"""A random population of valid scenarios, drawn from a seed (issue 14, item 7).

Member ``k`` of seed ``S`` is a scenario table in the DESIGN.md TOML format
(:func:`population_scenario`), drawn from its own generator
``SeedSequence(S, spawn_key=(crc32("population"), k))``: the same seed gives
the same members byte for byte, whatever the size of the population, and a
member can be drawn (and written to a file, :func:`write_population_scenario`)
alone.

What a member is made of, in the order it is drawn:

* vehicle: car, boat or quadrotor (uniform);
* strategy: every registered strategy that the vehicle can carry
  (:data:`STRATEGY_VEHICLES`; ``gnss-odometer`` needs wheels), uniform;
* duration: log-uniform over ``duration_range_s`` (default 30-300 s), whole seconds;
* site: latitude uniform over [-80, 80] deg (15 % of the members within 70-80 deg of
  either pole, where sec L is large), longitude anywhere, a height for the vehicle
  (sea level for the boat), a date within the magnetic model's validity;
* true heading: uniform over [0, 360) deg;
* motion (:data:`FAMILIES`): ``still`` (parked, drifting, hovering), ``accelerate``
  (hold, speed ramp, cruise, often a stop), ``turns`` (hold, ramp, one or two turns),
  ``rotation`` (holds separated by in-place rotations).  Static methods get ``still``
  in 75 % of the members and a moving plan otherwise, tagged ``static-method-moving``:
  the mis-specification a new user writes, where a confident wrong answer hides;
  ``multi-position`` always gets ``rotation``; the GNSS methods get motion in 85 %
  (``inmotion-still`` otherwise); ``auto`` and ``free-inertial`` any family;
* disturbances the vehicles model today: car engine idle, road roughness (ISO 8608),
  slopes; boat engine off (drifting), current, sea state, wave direction, wind;
  quadrotor on the ground or hovering, rotor vibration, wind and gusts;
* IMU: a catalog grade (:data:`GRADE_WEIGHTS`, ``ideal`` included: a user can ask for it)
  at 100, 200 or 400 Hz; 30 % of the members override the grade's figures (noise and
  bias scaled by up to 10^0.5 either way, sometimes fixed biases, sometimes no
  misalignment and scale factor), tagged ``explicit-figures``;
* aiding sensors: those the strategy needs, plus extras (GNSS, dual antenna,
  magnetometer; odometer on the car, DVL on the boat) with probability 0.2 each
  (0.45 for ``auto``, which uses them all);
* strategy options: a given start heading (an operator's heading, off by a draw of its
  own sigma) where a filter strategy has no other heading source (an IMU that cannot
  gyrocompass) and in 25 % of the others; a shorter coarse stage where the static hold
  is shorter than the default 30 s.  A North-seeking method on an IMU that cannot find
  North (``gyrocompass`` on a consumer IMU) is kept and tagged ``not-north-finding``.

Every draw is rounded to the figures a user would write, and every value stays within
what the vehicles can do (speed, acceleration and turn-rate limits taken from the
vehicle classes, with a margin), so that every member passes the project's loader: a
member the loader refuses is a finding about this sampler or the loader.
"""

from __future__ import annotations

import datetime as dt
import math
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from alignlab.models.sensors.catalog import CATALOG, NORTH_FINDING_REPEATABILITY_DPH
from alignlab.models.vehicles import vehicle_class

VEHICLE_KINDS = ("car", "boat", "quadrotor")
#: the strategies the sampler knows, and the vehicles that can carry each
STRATEGY_VEHICLES: dict[str, tuple[str, ...]] = {
    "level": VEHICLE_KINDS,
    "gyrocompass": VEHICLE_KINDS,
    "inertial-frame": VEHICLE_KINDS,
    "magnetometer": VEHICLE_KINDS,
    "dual-antenna": VEHICLE_KINDS,
    "static-fine": VEHICLE_KINDS,
    "multi-position": VEHICLE_KINDS,
    "gnss-inmotion": VEHICLE_KINDS,
    "gnss-odometer": ("car",),
    "gnss-at-sea": ("boat",),
    "free-inertial": VEHICLE_KINDS,
    "auto": VEHICLE_KINDS,
}
#: methods whose model is a vehicle at rest (or swaying about a fixed point)
STATIC_METHODS = ("level", "gyrocompass", "inertial-frame", "magnetometer", "dual-antenna", "static-fine")
#: methods that find North from the Earth rate (a gyro bias over Omega cos L)
NORTH_SEEKING = ("gyrocompass", "inertial-frame", "static-fine", "multi-position")
#: filter strategies (a start heading is needed: given, or from a heading source)
FILTER_METHODS = ("static-fine", "multi-position", "gnss-inmotion", "gnss-odometer", "auto")
FAMILIES = ("still", "accelerate", "turns", "rotation")
#: IMU grades and their weights in the population
GRADE_WEIGHTS: dict[str, float] = {"consumer": 0.15, "industrial": 0.2, "tactical": 0.25, "navigation": 0.25,
                                   "strategic": 0.1, "ideal": 0.05}
IMU_RATES_HZ = (100, 200, 200, 400)
#: simulated duration of a member (s): log-uniform over this range
DURATION_RANGE_S = (30.0, 300.0)
#: a site date inside WMM2025's validity (2025-01-01 .. 2030-01-01)
DATE_RANGE = (dt.date(2025, 2, 1), dt.date(2029, 11, 30))
#: aiding sensors each vehicle carries (DVL only on the boat: the only vehicle with a DVL site)
VEHICLE_SENSORS: dict[str, tuple[str, ...]] = {
    "car": ("gnss", "dual_antenna", "magnetometer", "odometer"),
    "boat": ("gnss", "dual_antenna", "magnetometer", "dvl"),
    "quadrotor": ("gnss", "dual_antenna", "magnetometer"),
}
#: sensors each strategy needs
STRATEGY_SENSORS: dict[str, tuple[str, ...]] = {
    "magnetometer": ("magnetometer",), "dual-antenna": ("dual_antenna",), "gnss-inmotion": ("gnss",),
    "gnss-odometer": ("gnss", "odometer"),
    "gnss-at-sea": ("gnss",),
}
#: a user's speeds (m/s) and speed-ramp accelerations (m/s^2) per vehicle
SPEEDS_MPS = {"car": (3.0, 20.0), "boat": (2.0, 6.0), "quadrotor": (2.0, 10.0)}
ACCELS_MPS2 = {"car": (0.8, 2.5), "boat": (0.2, 0.6), "quadrotor": (0.5, 2.5)}
TURN_RATES_DPS = (3.0, 5.0, 8.0, 10.0, 15.0, 20.0)
#: a turn uses at most this fraction of the vehicle's turn-rate limit at its speed
TURN_MARGIN = 0.7


@dataclass(frozen=True)
class PopulationMember:
    """One member of a population.

    Attributes
    ----------
    seed, index : the population seed and the member's index
    scenario : the scenario table (DESIGN.md TOML format, plain Python types)
    tags : what the member is meant to probe (``static-method-moving``, ``not-north-finding``, ...)
    family : the motion family (one of :data:`FAMILIES`)
    """

    seed: int
    index: int
    scenario: dict
    tags: tuple[str, ...]
    family: str


def member_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of member ``index`` of population ``seed`` (independent of the population size)."""
    ss = np.random.SeedSequence(entropy=int(seed), spawn_key=(zlib.crc32(b"population"), int(index)))
    return np.random.Generator(np.random.PCG64(ss))


def _r(x: float, nd: int = 1) -> float:
    """``x`` rounded to ``nd`` decimals, as a plain float (``-0.0`` written as ``0.0``)."""
    return float(round(float(x), nd)) + 0.0


def _sig(x: float, n: int = 3) -> float:
    """``x`` rounded to ``n`` significant figures."""
    if x == 0:
        return 0.0
    return float(f"{float(x):.{n}g}")


def _chance(rng: np.random.Generator, p: float) -> bool:
    return bool(rng.random() < p)


def _pick(rng: np.random.Generator, items, p=None):
    return items[int(rng.choice(len(items), p=p))]


def _uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


# --------------------------------------------------------------------------- vehicle limits


def turn_rate_limit_dps(kind: str, speed_mps: float) -> float:
    """The fastest turn (deg/s) the vehicle's plan check accepts at ``speed_mps`` (its ``LIMITS``)."""
    return vehicle_class(kind).LIMITS.max_turn_rate_dps(float(speed_mps))[0]


def _max_accel_mps2(kind: str) -> float:
    lim = vehicle_class(kind).LIMITS
    return min(lim.max_accel_mps2, lim.max_decel_mps2)


# --------------------------------------------------------------------------- plans


def _ramp(rng: np.random.Generator, kind: str, dv: float) -> float:
    """A ramp duration (whole s) for a speed change ``dv`` at a user's acceleration."""
    lo, hi = ACCELS_MPS2[kind]
    a = min(_uniform(rng, lo, hi), 0.9 * _max_accel_mps2(kind))
    return float(max(1, math.ceil(abs(dv) / a)))


def _turn(rng: np.random.Generator, kind: str, v: float) -> dict:
    lim = TURN_MARGIN * turn_rate_limit_dps(kind, v)
    rate = min(float(_pick(rng, TURN_RATES_DPS)), math.floor(lim * 2.0) / 2.0)
    rate = max(rate, 0.5)
    by = float(_pick(rng, tuple(range(30, 181, 15)))) * (1.0 if _chance(rng, 0.5) else -1.0)
    return {"turn": {"by_deg": by, "rate_dps": rate}}


def sample_plan(rng: np.random.Generator, kind: str, family: str, T: float) -> list[dict]:
    """The ``[[manoeuvre]]`` list of one member: ``family`` (see :data:`FAMILIES`) over about ``T`` s.

    Durations are whole seconds; the plan's time adds up to about ``T`` (turn and rotation
    times are estimated), and the run stops at ``duration_s`` wherever the list is.
    """
    if family == "still":
        return [{"hold_s": float(T)}]
    if family == "rotation":
        n_rot = 2 if _chance(rng, 0.3) else 1
        hold = max(5.0, float(round(_uniform(rng, 0.8, 1.0) * T / (n_rot + 1))))
        plan: list[dict] = []
        for _ in range(n_rot):
            by = float(_pick(rng, (90, 180, 180, 270))) * (1.0 if _chance(rng, 0.5) else -1.0)
            plan += [{"hold_s": hold}, {"rotate": {"by_deg": by}}]
        return plan + [{"hold_s": max(5.0, float(T) - n_rot * hold)}]
    lo, hi = SPEEDS_MPS[kind]
    v = _r(_uniform(rng, lo, hi) * 2.0, 0) / 2.0
    hold = max(3.0, float(round(_uniform(rng, 0.1, 0.3) * T)))
    ramp = _ramp(rng, kind, v)
    plan = [{"hold_s": hold}, {"accelerate": {"to_speed_mps": v, "over_s": ramp}}]
    used = hold + ramp
    if family == "turns":
        cruise = max(2.0, float(round(_uniform(rng, 0.05, 0.2) * T)))
        plan.append({"cruise_s": cruise})
        n_turns = 2 if _chance(rng, 0.4) else 1
        for _ in range(n_turns):
            tr = _turn(rng, kind, v)
            plan.append(tr)
            used += abs(tr["turn"]["by_deg"]) / tr["turn"]["rate_dps"]
        used += cruise
        plan.append({"cruise_s": max(5.0, float(round(T - used)))})
        return plan
    # accelerate: cruise, and often a stop
    cruise = max(3.0, float(round(_uniform(rng, 0.2, 0.5) * T)))
    plan.append({"cruise_s": cruise})
    used += cruise
    if _chance(rng, 0.6):
        stop = _ramp(rng, kind, v)
        plan += [{"decelerate": {"to_speed_mps": 0.0, "over_s": stop}},
                 {"hold_s": max(5.0, float(round(T - used - stop)))}]
    else:
        plan.append({"cruise_s": max(5.0, float(round(T - used)))})
    return plan


def _family(rng: np.random.Generator, strategy: str) -> tuple[str, list[str]]:
    if strategy == "multi-position":
        return "rotation", []
    if strategy in STATIC_METHODS:
        if _chance(rng, 0.75):
            return "still", []
        return _pick(rng, ("accelerate", "turns", "rotation")), ["static-method-moving"]
    if strategy in ("gnss-inmotion", "gnss-odometer"):
        if _chance(rng, 0.15):
            return "still", ["inmotion-still"]
        return _pick(rng, ("accelerate", "turns")), []
    return _pick(rng, FAMILIES), []


# --------------------------------------------------------------------------- sections


def _site(rng: np.random.Generator, kind: str) -> dict:
    if _chance(rng, 0.15):
        lat = _uniform(rng, 70.0, 80.0) * (1.0 if _chance(rng, 0.5) else -1.0)
    else:
        lat = _uniform(rng, -80.0, 80.0)
    lon = _uniform(rng, -180.0, 180.0)
    height = {"car": _uniform(rng, 0.0, 2500.0), "boat": 0.0, "quadrotor": _uniform(rng, 0.0, 1500.0)}[kind]
    d0, d1 = DATE_RANGE
    date = d0 + dt.timedelta(days=int(rng.integers(0, (d1 - d0).days + 1)))
    return {"lat_deg": _r(lat, 3), "lon_deg": _r(lon, 3), "height_m": _r(height, 0), "date": date}


def _nw(rng: np.random.Generator, speed: float) -> list[float]:
    a = _uniform(rng, 0.0, 2.0 * math.pi)
    return [_r(speed * math.cos(a), 2), _r(speed * math.sin(a), 2)]


def _vehicle(rng: np.random.Generator, kind: str, family: str, tags: list[str]) -> dict:
    v: dict[str, Any] = {"kind": kind, "heading_deg": _r(_uniform(rng, 0.0, 360.0), 1) % 360.0}
    if kind == "car":
        if _chance(rng, 0.5):
            v["engine_idle"] = True
        if _chance(rng, 0.4):
            v["slope_roll_deg"] = _r(_uniform(rng, -5.0, 5.0), 1)
            v["slope_pitch_deg"] = _r(_uniform(rng, -5.0, 5.0), 1)
        if _chance(rng, 0.3):
            v["road_class"] = _pick(rng, ("A", "B", "C"))
    elif kind == "boat":
        moving = family != "still"
        v["engine"] = True if moving else _chance(rng, 0.5)
        if _chance(rng, 0.6):
            v["current_nw_mps"] = _nw(rng, _uniform(rng, 0.05, 1.5))
            if not v["engine"]:
                tags.append("drift")
        v["sea_state"] = int(_pick(rng, (0, 1, 2, 3, 4, 5), p=(0.2, 0.2, 0.2, 0.2, 0.12, 0.08)))
        if v["sea_state"] > 0:
            v["wave_from_deg"] = _r(_uniform(rng, 0.0, 360.0), 0)
        if _chance(rng, 0.4):
            v["wind_nw_mps"] = _nw(rng, _uniform(rng, 1.0, 12.0))
    else:
        v["start"] = "ground" if _chance(rng, 0.2) else "hover"
        v["altitude_m"] = _r(_uniform(rng, 5.0, 50.0), 0)
        if _chance(rng, 0.6):
            v["rotor_vibration"] = True
            v["blade_pass_hz"] = _r(_uniform(rng, 100.0, 240.0), 0)
            v["vibration_mps2"] = _r(_uniform(rng, 0.5, 3.0), 1)
        if _chance(rng, 0.5):
            v["wind_nw_mps"] = _nw(rng, _uniform(rng, 0.5, 8.0))
        if _chance(rng, 0.5):
            v["gust_sigma_mps"] = _r(_uniform(rng, 0.1, 1.5), 2)
    return v


def _imu(rng: np.random.Generator, tags: list[str]) -> tuple[dict, str]:
    grades = tuple(GRADE_WEIGHTS)
    grade = _pick(rng, grades, p=np.array([GRADE_WEIGHTS[g] for g in grades]))
    imu: dict[str, Any] = {"grade": grade, "rate_hz": int(_pick(rng, IMU_RATES_HZ))}
    if grade != "ideal" and _chance(rng, 0.3):
        tags.append("explicit-figures")
        cat = CATALOG[grade]
        gyro = {k: _sig(cat["gyro"][k] * 10.0 ** _uniform(rng, -0.5, 0.5))
                for k in ("arw_dpsh", "bias_repeatability_dph", "bias_instability_dph")}
        accel = {k: _sig(cat["accel"][k] * 10.0 ** _uniform(rng, -0.5, 0.5))
                 for k in ("vrw_ugpsqhz", "bias_repeatability_mg", "bias_instability_mg")}
        if _chance(rng, 0.3):
            for part in (gyro, accel):
                part["misalignment_mrad"] = 0.0
                part["scale_factor_ppm"] = 0.0
        if _chance(rng, 0.3):
            tags.append("fixed-bias")
            gyro["bias_dph"] = [_sig(x) for x in rng.normal(0.0, gyro["bias_repeatability_dph"], 3)]
            accel["bias_mg"] = [_sig(x) for x in rng.normal(0.0, accel["bias_repeatability_mg"], 3)]
        imu["gyro"], imu["accel"] = gyro, accel
    return imu, grade


def north_finding(imu: dict) -> bool:
    """Whether the ``[imu]`` table's gyro bias repeatability is within the paper's North-finding rule."""
    rep = imu.get("gyro", {}).get("bias_repeatability_dph", CATALOG[imu["grade"]]["gyro"]["bias_repeatability_dph"])
    return rep <= NORTH_FINDING_REPEATABILITY_DPH


def _sensor(rng: np.random.Generator, name: str, T: float) -> dict:
    if name == "gnss":
        s: dict[str, Any] = {"preset": _pick(rng, ("sps", "rtk")), "rate_hz": int(_pick(rng, (1, 5, 10)))}
        if _chance(rng, 0.1) and T >= 40:
            start = float(round(_uniform(rng, 0.3, 0.6) * T))
            s["outages_s"] = [[start, start + float(round(_uniform(rng, 5.0, 0.3 * T)))]]
        return s
    if name == "dual_antenna":
        s = {"rate_hz": int(_pick(rng, (1, 5, 10))), "relative_sigma_m": _r(_uniform(rng, 0.002, 0.01), 4)}
        if _chance(rng, 0.3):
            s["mounting_sigma_deg"] = _r(_uniform(rng, 0.05, 0.3), 2)
        return s
    if name == "odometer":
        s = {"rate_hz": int(_pick(rng, (10, 20))), "noise_mps": _r(_uniform(rng, 0.01, 0.05), 3)}
        if _chance(rng, 0.5):
            s["scale_factor_sigma_ppm"] = _r(_uniform(rng, 100.0, 2000.0), 0)
        return s
    if name == "dvl":
        return {"rate_hz": 5, "noise_mps": _r(_uniform(rng, 0.005, 0.02), 3)}
    s = {"rate_hz": int(_pick(rng, (10, 20))), "noise_nt": _r(_uniform(rng, 50.0, 200.0), 0)}
    if _chance(rng, 0.3):
        s["hard_iron_nt"] = [_r(x, 0) for x in rng.uniform(-300.0, 300.0, 3)]
    if _chance(rng, 0.2):
        s["bias_repeatability_nt"] = _r(_uniform(rng, 50.0, 300.0), 0)
    return s


def _strategy(rng: np.random.Generator, method: str, imu: dict, sensors: list[str], plan: list[dict],
              heading_deg: float, tags: list[str]) -> dict:
    st: dict[str, Any] = {"method": method}
    nf = north_finding(imu)
    if method in NORTH_SEEKING and not nf:
        tags.append("not-north-finding")
    if method in FILTER_METHODS:
        if method == "auto":
            has_source = nf or any(s in sensors for s in ("gnss", "dual_antenna", "magnetometer"))
        else:
            has_source = nf or method.startswith("gnss-")
        if not has_source or _chance(rng, 0.25):
            sigma = _r(_uniform(rng, 0.5, 2.0), 2)
            st["initial_heading_deg"] = _r((heading_deg + rng.normal(0.0, sigma)) % 360.0, 2) % 360.0
            st["initial_heading_sigma_deg"] = sigma
            tags.append("given-heading")
        first_hold = plan[0].get("hold_s", 0.0)
        if method in ("static-fine", "multi-position", "auto") and first_hold < 37.5:
            st["coarse_s"] = max(2.0, float(math.floor(0.8 * first_hold)))
    if method == "magnetometer" and _chance(rng, 0.1):
        st["declination_correction"] = False
        tags.append("no-declination")
    return st


# --------------------------------------------------------------------------- members


def _duration(rng: np.random.Generator, duration_range_s: tuple[float, float]) -> float:
    lo, hi = (float(x) for x in duration_range_s)
    if not 0 < lo <= hi:
        raise ValueError(f"duration_range_s must be 0 < low <= high, got {duration_range_s!r}")
    return float(max(1, round(math.exp(_uniform(rng, math.log(lo), math.log(hi))))))


def population_member(seed: int, index: int, duration_range_s: tuple[float, float] = DURATION_RANGE_S) -> PopulationMember:
    """Member ``index`` of the population of ``seed`` (see the module docstring).

    Parameters
    ----------
    seed : int, >= 0 -- the population seed
    index : int, >= 0 -- the member's index
    duration_range_s : (low, high), s -- range of the simulated duration (log-uniform)
    """
    rng = member_rng(seed, index)
    tags: list[str] = []
    kind = _pick(rng, VEHICLE_KINDS)
    method = _pick(rng, tuple(m for m, kinds in STRATEGY_VEHICLES.items() if kind in kinds))
    T = _duration(rng, duration_range_s)
    site = _site(rng, kind)
    family, more = _family(rng, method)
    tags += more
    vehicle = _vehicle(rng, kind, family, tags)
    plan = sample_plan(rng, kind, family, T)
    imu, grade = _imu(rng, tags)
    p_extra = 0.45 if method == "auto" else 0.2
    sensors = [s for s in VEHICLE_SENSORS[kind] if s in STRATEGY_SENSORS.get(method, ()) or _chance(rng, p_extra)]
    strategy = _strategy(rng, method, imu, sensors, plan, vehicle["heading_deg"], tags)
    sc: dict[str, Any] = {
        "name": f"pop-{seed}-{index}-{kind}-{method}",
        "description": (f"population seed {seed} member {index}: {kind}, {method}, {grade} IMU, {family}"
                        + (f" ({', '.join(tags)})" if tags else "")),
        "duration_s": T,
        "seed": int(rng.integers(0, 2**31)),
        "site": site,
        "vehicle": vehicle,
        "manoeuvre": plan,
        "imu": imu,
    }
    for s in sensors:
        sc[s] = _sensor(rng, s, T)
    sc["strategy"] = strategy
    return PopulationMember(int(seed), int(index), sc, tuple(tags), family)


def population_scenario(seed: int, index: int, duration_range_s: tuple[float, float] = DURATION_RANGE_S) -> dict:
    """The scenario table of member ``index`` of population ``seed`` (DESIGN.md TOML format).

    ``alignlab.envs.scenario.schema.validate_scenario(population_scenario(S, k))`` loads it;
    :func:`write_population_scenario` writes it to a file for ``alignlab run``.
    """
    return population_member(seed, index, duration_range_s).scenario


def population_toml(seed: int, index: int, duration_range_s: tuple[float, float] = DURATION_RANGE_S) -> str:
    """Member ``index`` of population ``seed`` as TOML text (a comment line, then the table)."""
    head = f"# alignlab population seed {seed} member {index} (duration range {duration_range_s[0]:g}-" \
           f"{duration_range_s[1]:g} s)\n"
    return head + tomli_w.dumps(population_scenario(seed, index, duration_range_s))


def write_population_scenario(seed: int, index: int, path: str | Path,
                              duration_range_s: tuple[float, float] = DURATION_RANGE_S) -> Path:
    """Write member ``index`` of population ``seed`` to the TOML file ``path``; returns the path."""
    p = Path(path)
    p.write_text(population_toml(seed, index, duration_range_s), encoding="utf-8")
    return p
