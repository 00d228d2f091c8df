"""Scenario files: loading, ``--set`` overrides and validation (DESIGN.md "Scenario files").

A scenario is one TOML file.  :func:`load_scenario` parses it, applies the
overrides, validates every section and returns a :class:`Scenario`; any
problem raises :class:`~alignlab.models.errors.ConfigError` whose message
names the key path, the bad value and what is allowed.  Nothing runs before
the whole file has been validated.

Sections are validated by the module that owns them: the top level, ``site``,
``vehicle``, ``strategy``, ``expect`` and ``simulation`` here; ``manoeuvre`` by
:mod:`alignlab.models.vehicles.manoeuvres`; ``imu`` by
:mod:`alignlab.models.sensors.imu_config`; the aiding sensors by
:mod:`alignlab.models.sensors.config`.
"""

from __future__ import annotations

import copy
import datetime as _dt
import functools
import inspect
import math
import re
import tomllib
import types
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import tomli_w
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    create_model,
    field_validator,
    model_serializer,
)

from alignlab.envs.scenario.context import check_strategy
from alignlab.models.config import config_error_from_validation, format_value
from alignlab.models.errors import ConfigError
from alignlab.models.sensors import config as aiding_config
from alignlab.models.sensors.config import AIDING_SECTIONS
from alignlab.models.sensors.imu_config import imu_spec_from_dict
from alignlab.models.vehicles import check_plan, vehicle_class
from alignlab.models.vehicles.manoeuvres import parse_manoeuvres
from alignlab.models.vehicles.options import (
    PHYSICS_PROFILES,
    VEHICLE_KINDS,
    VEHICLE_OPTIONS,
    BoatOptions,
    CarOptions,
    MujocoOverrides,
    QuadrotorOptions,
)

#: sections a scenario may have
SECTIONS = (
    "name", "duration_s", "seed", "site", "vehicle", "manoeuvre", "imu", "gnss", "dual_antenna",
    "odometer", "dvl", "magnetometer", "strategy", "expect", "simulation", "description",
)

class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=False, frozen=True)


class SiteConfig(_Strict):
    lat_deg: float = Field(45.0, ge=-90.0, le=90.0, description="geodetic latitude of the world origin")
    lon_deg: float = Field(0.0, ge=-180.0, le=360.0)
    height_m: float = Field(0.0, ge=-500.0, le=20000.0)
    date: _dt.date = Field(_dt.date(2026, 6, 1), description="magnetic model epoch")

    @field_validator("date", mode="before")
    @classmethod
    def _date(cls, v: Any) -> Any:
        if isinstance(v, _dt.datetime):
            return v.date()
        return v

    @property
    def decimal_year(self) -> float:
        d = self.date
        start = _dt.date(d.year, 1, 1)
        n = (_dt.date(d.year + 1, 1, 1) - start).days
        return d.year + (d - start).days / n


# [vehicle]: the options model of each kind is alignlab.models.vehicles.options.VEHICLE_OPTIONS


@functools.cache
def strategy_config_model() -> type[BaseModel]:
    """The model of a ``[strategy]`` table: ``method`` and every option that a registered strategy
    declares (collected from the registry: ``alignlab.estimator.alignment.strategies.options_fields``),
    with its type, constraints and default.  ``Scenario.strategy`` is an instance; the strategy of
    ``method`` gets its own typed options (``Scenario.strategy_options``, :func:`strategy_options`)."""
    from alignlab.estimator.alignment.strategies import options_fields

    fields: dict[str, Any] = {k: (f.annotation, f) for k, f in options_fields().items()}
    return create_model("StrategyConfig", __base__=_Strict, method=(str, ...), **fields)


def strategy_options(method: str, table: dict, prefix: str = "strategy") -> Any:
    """The validated options of strategy ``method`` from its ``[strategy]`` keys (``method`` left out).

    Raises
    ------
    ConfigError
        naming ``prefix.key``: a key of another strategy, an unknown key, a bad value, or an
        unknown method (``prefix.method``).
    """
    from alignlab.estimator.alignment.strategies import get_strategy

    cls = get_strategy(method)
    model = cls.Options
    for k in table:
        if k not in model.model_fields:
            if k not in strategy_config_model().model_fields:
                break  # unknown to every strategy: the model says so, with what is allowed
            allowed = ", ".join(sorted(model.model_fields)) or "none"
            raise ConfigError(f"{prefix}.{k}: not an option of method '{method}'; its options: {allowed}",
                              f"{prefix}.{k}")
    options = _validate(model, table, prefix)
    strict_bools(options, table, prefix)
    return options


class ExpectConfig(_Strict):
    """``[expect]``: limits on one run, and optionally a Monte Carlo expectation.

    Single-run keys: ``*_max`` (absolute final errors of run 0), ``budget_rel_tol``
    (the signed heading error against the fixed rows of the budget, alignlab.envs.run.score.budget_check)
    and ``valid`` (the verdict ``final.valid`` of run 0: an invalid result fails unless ``valid = false``).

    Monte Carlo (``runs = N``, N >= 2, an integer): ``alignlab suite`` runs N sensor-error draws
    on one vehicle truth (run indices 0 .. N-1, as ``alignlab run --runs N``) and requires, for each
    angle of ``rms_angles`` (default heading only), the RMS final error over the draws within
    ``budget_rel_tol`` of the budget's combined one-sigma total (alignlab.envs.run.score.monte_carlo_check);
    ``budget_rel_tol`` is then required and means that.  A random error cannot be checked on
    one draw, so the single-run view (``model_dump``, what ``check_expectations`` iterates) leaves
    out ``runs``, ``rms_angles`` and that ``budget_rel_tol``; the ``*_max`` keys still apply to run 0.
    """

    heading_error_deg_max: float | None = Field(None, gt=0.0)
    roll_error_deg_max: float | None = Field(None, gt=0.0)
    pitch_error_deg_max: float | None = Field(None, gt=0.0)
    heading_sigma_deg_max: float | None = Field(None, gt=0.0)
    velocity_error_mps_max: float | None = Field(None, gt=0.0)
    position_error_m_max: float | None = Field(None, gt=0.0)
    #: |simulated - predicted| <= budget_rel_tol * |predicted| on the heading (alignlab.envs.run.score.budget_check);
    #: with ``runs``: |RMS over the draws - budget total| <= budget_rel_tol * budget total
    budget_rel_tol: float | None = Field(None, gt=0.0, le=1.0)
    #: Monte Carlo draws (sensor errors, one vehicle truth) for the RMS check; None = single run
    runs: int | None = Field(None, description="Monte Carlo draws, an integer >= 2")
    #: angles whose RMS over the draws is checked against the budget (with ``runs``)
    rms_angles: tuple[Literal["heading", "roll", "pitch"], ...] | None = None
    #: the verdict run 0 must have (``final.valid``); unset: the result must be valid (an invalid
    #: result fails the expectation), false: the scenario demonstrates a case the strategy must flag
    valid: bool | None = Field(None, description=(
        "final.valid that run 0 must have; unset: valid (an invalid result fails), false: must be flagged invalid"))

    @field_validator("runs", mode="before")
    @classmethod
    def _runs(cls, v: Any) -> Any:
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 2):
            raise ValueError("must be an integer >= 2 (Monte Carlo draws)")
        return v

    @field_validator("runs")
    @classmethod
    def _runs_tol(cls, v: Any, info: ValidationInfo) -> Any:
        if v is not None and info.data.get("budget_rel_tol") is None:
            raise ValueError("needs budget_rel_tol (the relative tolerance of the RMS against the budget)")
        return v

    @field_validator("rms_angles")
    @classmethod
    def _angles(cls, v: Any, info: ValidationInfo) -> Any:
        if v is not None and (not v or len(set(v)) != len(v)):
            raise ValueError("must list distinct angles among heading, roll, pitch")
        if v is not None and info.data.get("runs") is None:
            raise ValueError("needs runs (the Monte Carlo draws)")
        return v

    @model_serializer(mode="wrap")
    def _single_run_view(self, handler) -> dict:
        d = handler(self)
        d.pop("runs", None)
        d.pop("rms_angles", None)
        if self.runs is not None:
            d.pop("budget_rel_tol", None)
        return d

    @property
    def monte_carlo_angles(self) -> tuple[str, ...]:
        """The angles of the Monte Carlo RMS check (empty without ``runs``)."""
        if self.runs is None:
            return ()
        return tuple(self.rms_angles or ("heading",))


#: the highest physics rate (Hz): ``simulation.physics_hz``, and the one derived from ``imu.rate_hz``
MAX_PHYSICS_HZ = 20000.0


class SimulationConfig(_Strict):
    """``[simulation]``: ``physics`` names a physics profile (docs/physics.md; ``default`` = the MJCF
    settings at ~1 kHz, ``fast`` = the car at ~500 Hz), ``physics_hz`` overrides its rate and ``mujoco`` its MuJoCo options."""

    physics: Literal["default", "fast", "converged"] = "default"
    physics_hz: float | None = Field(None, ge=100.0, le=MAX_PHYSICS_HZ)
    chunk_s: float = Field(1.0, gt=0.0, le=10.0)
    mujoco: MujocoOverrides | None = None

    def solver_options(self, kind: str) -> dict:
        """The MuJoCo option overrides of the vehicle ``kind``: the profile's, then ``mujoco``'s."""
        out = dict(PHYSICS_PROFILES[self.physics].solver.get(kind, {}))
        if self.mujoco is not None:
            out.update(self.mujoco.model_dump(exclude_none=True))
        return out


class TopLevel(_Strict):
    name: str = Field(min_length=1)
    description: str = ""
    duration_s: float = Field(gt=0.0, le=86400.0)
    seed: int = Field(0, ge=0, lt=2**63)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.  ``raw`` is the resolved TOML table (after overrides)."""

    name: str
    duration_s: float
    seed: int
    site: SiteConfig
    vehicle: CarOptions | BoatOptions | QuadrotorOptions
    manoeuvres: tuple
    imu: Any  # ImuSpec
    aiding: dict[str, Any]
    strategy: Any  # strategy_config_model(): every registered option, with its default
    expect: ExpectConfig | None
    simulation: SimulationConfig
    physics_hz: float
    raw: dict = field(repr=False, default_factory=dict)
    source: str = "<scenario>"
    #: the typed options of ``strategy.method`` (its ``Options`` instance)
    strategy_options: Any = None

    @property
    def lat_rad(self) -> float:
        return math.radians(self.site.lat_deg)

    @property
    def lon_rad(self) -> float:
        return math.radians(self.site.lon_deg)

    def to_toml(self) -> str:
        """The resolved scenario (overrides applied, seed included) as TOML text."""
        return tomli_w.dumps(_toml_ready(self.raw))

    def with_overrides(self, sets: list[str] | None = None, seed: int | None = None) -> Scenario:
        raw = apply_overrides(copy.deepcopy(self.raw), sets or [])
        if seed is not None:
            raw["seed"] = seed
        return validate_scenario(raw, source=self.source)


def _toml_ready(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _toml_ready(x) for k, x in v.items() if x is not None}
    if isinstance(v, list | tuple):
        return [_toml_ready(x) for x in v]
    return v


def parse_value(text: str) -> Any:
    """A ``--set`` value: any TOML value; a bare word that is not TOML is taken as a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if text and all(c.isalnum() or c in "-_." for c in text) and not text[0].isdigit():
            return text
        raise ConfigError(f"--set: {text!r} is not a TOML value (strings need quotes)") from None


_KEY_PART = re.compile(r"^([A-Za-z0-9_-]+)((?:\[\d+\])*)$")


def _key_parts(key: str, item: str) -> list[str | int]:
    """``manoeuvre[2].turn.by_deg`` -> ``["manoeuvre", 2, "turn", "by_deg"]``."""
    out: list[str | int] = []
    for part in key.split("."):
        m = _KEY_PART.match(part)
        if not part or m is None:
            raise ConfigError(f"--set {item!r}: bad key {key!r} (dotted names, list items as name[i], e.g. "
                              "manoeuvre[1].turn.by_deg)")
        out.append(m.group(1))
        out += [int(i) for i in re.findall(r"\[(\d+)\]", m.group(2))]
    return out


def _key_text(parts: list[str | int]) -> str:
    return "".join(f"[{p}]" if isinstance(p, int) else (f".{p}" if i else p) for i, p in enumerate(parts))


def apply_overrides(raw: dict, sets: list[str]) -> dict:
    """Apply ``KEY=VALUE`` overrides (dotted key path, TOML value) to a scenario table.

    A list item is named by its index: ``manoeuvre[2].turn.by_deg=45`` changes one manoeuvre (the
    item must exist); ``manoeuvre=[...]`` replaces the whole list.
    """
    for item in sets:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected KEY=VALUE, e.g. site.lat_deg=60")
        key, text = item.split("=", 1)
        key = key.strip()
        if not key or any(not p for p in key.split(".")):
            raise ConfigError(f"--set {item!r}: empty key in {key!r}")
        path = _key_parts(key, item)
        node: Any = raw
        for i, p in enumerate(path[:-1]):
            here = _key_text(path[:i + 1])
            if isinstance(p, int):
                if not isinstance(node, list) or p >= len(node):
                    n = len(node) if isinstance(node, list) else 0
                    raise ConfigError(f"--set {key}: {here} does not exist ({_key_text(path[:i])} has {n} items)",
                                      here)
                node = node[p]
                continue
            if not isinstance(node, dict):
                raise ConfigError(f"--set {key}: {_key_text(path[:i])} is not a table", here)
            nxt = node.get(p)
            if nxt is None:
                nxt = node[p] = [] if isinstance(path[i + 1], int) else {}
            if isinstance(path[i + 1], int):
                if not isinstance(nxt, list):
                    raise ConfigError(f"--set {key}: {here} is not a list", here)
            elif not isinstance(nxt, dict):
                raise ConfigError(f"--set {key}: {here} is not a table")
            node = nxt
        last = path[-1]
        if isinstance(last, int):
            if not isinstance(node, list) or last >= len(node):
                raise ConfigError(f"--set {key}: {key} does not exist", key)
        elif not isinstance(node, dict):
            raise ConfigError(f"--set {key}: {_key_text(path[:-1])} is not a table")
        node[last] = parse_value(text.strip())
    return raw


def load_toml(path: str | Path) -> dict:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("file not found") from None
    except IsADirectoryError:
        raise ConfigError("is a directory, not a scenario file") from None
    except PermissionError:
        raise ConfigError("cannot be read: permission denied") from None
    except UnicodeDecodeError:
        raise ConfigError("not a text (UTF-8) file") from None
    except OSError as e:
        raise ConfigError(f"cannot be read: {e.strerror or type(e).__name__}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"not valid TOML: {e}") from None


def _validate_strategy(data: Any) -> tuple[Any, Any]:
    """``[strategy]``: the collected model (every option, with its default) and the typed options
    of its method (validated first, so that an error names what that method allows)."""
    if not isinstance(data, dict):
        raise ConfigError(f"strategy must be a table, got {format_value(data)}", "strategy")
    options = None
    if isinstance(data.get("method"), str):
        options = strategy_options(data["method"], {k: v for k, v in data.items() if k != "method"})
    return _validate(strategy_config_model(), data, "strategy"), options


def _validate(model: type[BaseModel], data: Any, prefix: str) -> Any:
    if data is not None and not isinstance(data, dict):
        raise ConfigError(f"{prefix} must be a table, got {format_value(data)}", prefix)
    try:
        return model.model_validate(data or {})
    except ValidationError as e:
        raise config_error_from_validation(e, prefix, model) from None


def _is_bool_field(annotation: Any) -> bool:
    return annotation is bool or (bool in get_args(annotation) and not {int, float, str} & set(get_args(annotation)))


def _number_kind(annotation: Any) -> str | None:
    """``"number"`` / ``"whole number"`` for a float / int field (``X | None`` and ``Annotated``
    included), ``"numbers"`` for a list or tuple of them, else None."""
    while get_origin(annotation) is Annotated:
        annotation = get_args(annotation)[0]
    args = [a for a in get_args(annotation) if a is not type(None)]
    if get_origin(annotation) in (Union, types.UnionType) and len(args) == 1:
        return _number_kind(args[0])
    if annotation in (int, float):
        return "whole number" if annotation is int else "number"
    if get_origin(annotation) in (list, tuple) and args and all(_number_kind(a) in ("number", "whole number")
                                                                for a in args if a is not Ellipsis):
        return "numbers"
    return None


def strict_bools(model: Any, data: Any, prefix: str) -> None:
    """Refuse a boolean key given as anything but ``true`` / ``false`` (pydantic's lax mode would take
    ``"yes"``, ``"off"``, ``1`` ...): every bool field of the validated ``model`` (a pydantic model,
    its nested models and lists of models) against its value in the TOML table ``data``; and the
    reverse, ``true`` / ``false`` given for a number (lax mode would take ``duration_s = true`` for 1 s).

    Raises
    ------
    ConfigError
        naming ``prefix.key`` and the value given.
    """
    if not isinstance(model, BaseModel) or not isinstance(data, dict):
        return
    for name, info in type(model).model_fields.items():
        key = info.alias or name
        if key not in data:
            continue
        given, path = data[key], f"{prefix}.{key}" if prefix else key
        if _is_bool_field(info.annotation):
            if given is not None and not isinstance(given, bool):
                raise ConfigError(f"{path} must be true or false, got {format_value(given)}", path)
            continue
        kind = _number_kind(info.annotation)
        if kind is not None and (isinstance(given, bool) or (
                kind == "numbers" and isinstance(given, list) and any(isinstance(g, bool) for g in given))):
            what = f"a {kind}" if kind != "numbers" else "a list of numbers"
            raise ConfigError(f"{path} must be {what}, got {format_value(given)}", path)
        value = getattr(model, name, None)
        if isinstance(value, BaseModel):
            strict_bools(value, given, path)
        elif isinstance(value, list | tuple) and isinstance(given, list):
            for i, (v, g) in enumerate(zip(value, given, strict=False)):
                strict_bools(v, g, f"{path}[{i}]")


def check_control_rate(kind: str, physics_hz: float, derived_from_imu_hz: float | None = None) -> None:
    """The vehicle's controller rate (its class's ``control_hz``) must divide the physics rate.

    Checked here, before anything is built, so that the message names the scenario key to change:
    ``imu.rate_hz`` when the physics rate was derived from it (``derived_from_imu_hz``), else
    ``simulation.physics_hz``.

    Raises
    ------
    ConfigError
        naming that key, the physics rate (Hz) and the vehicle's ``control_hz`` (Hz).
    """
    param = inspect.signature(vehicle_class(kind)).parameters.get("control_hz")
    if param is None or not isinstance(param.default, int | float):
        return
    control_hz = float(param.default)
    ratio = physics_hz / control_hz
    if abs(ratio - round(ratio)) <= 1e-9 and ratio >= 1:
        return
    if derived_from_imu_hz is not None:
        raise ConfigError(f"imu.rate_hz = {derived_from_imu_hz:g} gives a physics rate of {physics_hz:g} Hz (the "
                          f"multiple of it nearest at or above the physics profile's rate), which the {kind}'s controller (vehicle.control_hz = "
                          f"{control_hz:g} Hz) does not divide; choose an imu.rate_hz such as 100, 200, 250, 500 or "
                          "1000, or set simulation.physics_hz to a common multiple", "imu.rate_hz")
    raise ConfigError(f"simulation.physics_hz = {physics_hz:g} must be a whole multiple of the {kind}'s controller "
                      f"rate (vehicle.control_hz = {control_hz:g} Hz)", "simulation.physics_hz")


def default_physics_hz(imu_rate_hz: float, target_hz: float = 1000.0) -> float:
    """The integer multiple of the IMU rate nearest at or above ``target_hz`` (the profile's rate)."""
    return float(imu_rate_hz * math.ceil(target_hz / imu_rate_hz - 1e-9))


def validate_scenario(raw: dict, source: str = "<scenario>") -> Scenario:
    """Validate a scenario table; raises ConfigError naming the key path."""
    unknown = [k for k in raw if k not in SECTIONS]
    if unknown:
        raise ConfigError(f"{unknown[0]}: unknown key; allowed: {', '.join(SECTIONS)}", unknown[0])
    for sec in ("vehicle", "imu", "strategy"):
        if sec not in raw:
            raise ConfigError(f"[{sec}]: missing required section", sec)
    top_raw = {k: raw[k] for k in ("name", "duration_s", "seed", "description") if k in raw}
    top = _validate(TopLevel, top_raw, "")
    strict_bools(top, top_raw, "")
    site = _validate(SiteConfig, raw.get("site"), "site")
    strict_bools(site, raw.get("site"), "site")

    veh = raw["vehicle"]
    if not isinstance(veh, dict):
        raise ConfigError("vehicle must be a table", "vehicle")
    kind = veh.get("kind")
    if kind not in VEHICLE_KINDS:
        raise ConfigError(f"vehicle.kind must be one of {', '.join(VEHICLE_KINDS)}, got {format_value(kind)}",
                          "vehicle.kind")
    vehicle = _validate(VEHICLE_OPTIONS[kind], veh, "vehicle")
    strict_bools(vehicle, veh, "vehicle")

    man_raw = raw.get("manoeuvre", [])
    if not isinstance(man_raw, list):
        raise ConfigError("manoeuvre must be an array of tables ([[manoeuvre]])", "manoeuvre")
    manoeuvres = tuple(parse_manoeuvres(man_raw, key="manoeuvre"))

    imu = imu_spec_from_dict(raw["imu"], key="imu")

    aiding: dict[str, Any] = {}
    present = [s for s in AIDING_SECTIONS if s in raw]
    if present:
        for s in present:
            aiding[s] = aiding_config.validate_section(s, raw[s], vehicle_kind=kind, site=site)

    strategy, options = _validate_strategy(raw["strategy"])
    expect = _validate(ExpectConfig, raw["expect"], "expect") if "expect" in raw else None
    sim = _validate(SimulationConfig, raw.get("simulation"), "simulation")
    strict_bools(sim, raw.get("simulation"), "simulation")
    strict_bools(imu, raw["imu"], "imu")
    for s in present:
        strict_bools(aiding[s], raw[s], s)
    strict_bools(strategy, raw["strategy"], "strategy")
    if expect is not None:
        strict_bools(expect, raw["expect"], "expect")

    if imu.rate_hz > MAX_PHYSICS_HZ:
        raise ConfigError(f"imu.rate_hz = {imu.rate_hz:g} is above the highest physics rate, {MAX_PHYSICS_HZ:g} Hz "
                          "(the physics runs at a whole multiple of the IMU rate)", "imu.rate_hz")
    physics_hz = sim.physics_hz or default_physics_hz(imu.rate_hz, PHYSICS_PROFILES[sim.physics].rate_hz[kind])
    ratio = physics_hz / imu.rate_hz
    if abs(ratio - round(ratio)) > 1e-9:
        raise ConfigError(f"imu.rate_hz = {imu.rate_hz:g} must divide the physics rate {physics_hz:g} Hz", "imu.rate_hz")
    steps_per_chunk = physics_hz * sim.chunk_s
    imu_per_chunk = imu.rate_hz * sim.chunk_s
    if abs(steps_per_chunk - round(steps_per_chunk)) > 1e-6 or abs(imu_per_chunk - round(imu_per_chunk)) > 1e-6:
        raise ConfigError(f"simulation.chunk_s = {sim.chunk_s:g} must hold whole physics steps and IMU samples",
                          "simulation.chunk_s")
    if round(imu_per_chunk) < 1:
        raise ConfigError(f"imu.rate_hz = {imu.rate_hz:g} gives no sample in a chunk of simulation.chunk_s = "
                          f"{sim.chunk_s:g} s: it must be at least {1 / sim.chunk_s:g} Hz", "imu.rate_hz")

    # the vehicle can do the plan (and its options fit the physics rate): before anything is built
    check_control_rate(kind, physics_hz, derived_from_imu_hz=None if sim.physics_hz else imu.rate_hz)
    check_plan(kind, list(manoeuvres), {**vehicle.model_dump(exclude={"kind"}), "physics_hz": physics_hz})

    sc = Scenario(
        name=top.name, duration_s=top.duration_s, seed=top.seed, site=site, vehicle=vehicle,
        manoeuvres=manoeuvres, imu=imu, aiding=aiding, strategy=strategy, expect=expect, simulation=sim,
        physics_hz=physics_hz, raw=raw, source=source, strategy_options=options,
    )
    check_strategy(sc)
    return sc


def load_scenario(path: str | Path, sets: list[str] | None = None, seed: int | None = None) -> Scenario:
    """Load, override and validate a scenario file or a built-in scenario name.

    Raises
    ------
    ConfigError
        with the file name prefixed to the message.
    """
    src = str(path)
    try:
        p = resolve_scenario_path(path)
        raw = load_toml(p)
        raw = apply_overrides(raw, sets or [])
        if seed is not None:
            raw["seed"] = seed
        return validate_scenario(raw, source=str(p))
    except ConfigError as e:
        raise ConfigError(f"{src}: {e}", e.key) from None


def builtin_dir() -> Path:
    return Path(str(resources.files("alignlab.envs.scenario.builtin")))


def builtin_scenarios() -> dict[str, Path]:
    return {p.stem: p for p in sorted(builtin_dir().glob("*.toml"))}


def all_builtin_scenarios() -> dict[str, Path]:
    """Every built-in scenario, those of the sub-folders (suites) too, by name: ``parked-level``,
    ``paper/north-speed`` (``alignlab run`` takes either name)."""
    root = builtin_dir()
    return {p.relative_to(root).with_suffix("").as_posix(): p
            for p in sorted(root.rglob("*.toml"), key=lambda q: (len(q.relative_to(root).parts), str(q)))}


def resolve_scenario_path(path: str | Path) -> Path:
    """A path, or the name of a built-in scenario (``alignlab run parked-level``)."""
    p = Path(path)
    if p.exists() or p.suffix == ".toml":
        return p
    if "/" in str(path):  # a built-in of a sub-folder (``paper/north-speed``), else the path as given
        cand = builtin_dir() / f"{path}.toml"
        return cand if cand.is_file() and ".." not in Path(str(path)).parts else p
    b = builtin_scenarios()
    if str(path) in b:
        return b[str(path)]
    raise ConfigError(f"no such file, and no built-in scenario of that name; built-in: {', '.join(b)}")
