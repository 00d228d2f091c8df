"""Validation errors of configuration sections, as one-line :class:`~alignlab.models.errors.ConfigError`.

Every section of a scenario (``[imu]`` in :mod:`alignlab.models.sensors.imu_config`, the aiding
sensors in :mod:`alignlab.models.sensors.config`, ``[vehicle]`` options in
:mod:`alignlab.models.vehicles.options`, the rest in ``alignlab.envs.scenario``) is a pydantic v2
model; :func:`config_error_from_validation` is the one translator of their validation errors.

Key paths
---------
One format everywhere: names joined by dots, list indices in brackets, e.g.
``manoeuvre[2].turn.by_deg``, ``imu.gyro.bias_dph[1]``, ``magnetometer.anomalies[0].extent_m``.

Messages
--------
The first error only, one line: the key path, what is wrong or allowed, the bad value::

    imu.gyro.arw_dpsh must be >= 0, got -0.1
    imu.accel.bias_mg must be a list of 3 numbers (F, L, U), got [1.0, 2.0]
    imu.grade: unknown grade 'x'; allowed: ideal, consumer, industrial, tactical, navigation, strategic
    vehicle.colour: unknown key; allowed: kind, heading_deg, ...
    gnss.horizontal_sigma_m: missing required key

What a value must be comes from the model's annotation at the key (a number, a table, a list of
3 numbers, ...), followed by the field's ``description`` in parentheses when it has one.  A
validator's ``ValueError`` says what is wrong without the value (``"must be > 0 when ..."``);
the translator appends ``, got VALUE``.
"""

from __future__ import annotations

import datetime as _dt
import types
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import annotated_types
from pydantic import BaseModel, ValidationError
from pydantic.fields import FieldInfo

from alignlab.models.errors import ConfigError

#: pydantic bound errors -> the comparison they state
_BOUNDS = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}
#: pydantic errors that say the value has the wrong type or shape
_TYPE_ERRORS = frozenset({
    "float_type", "float_parsing", "int_type", "int_parsing", "int_from_float", "bool_type", "bool_parsing",
    "string_type", "list_type", "tuple_type", "too_short", "too_long", "model_type", "model_attributes_type",
    "dict_type", "date_type", "date_parsing", "date_from_datetime_parsing", "date_from_datetime_inexact",
})
_MAX_VALUE_CHARS = 60


def key_path(prefix: str, loc: tuple) -> str:
    """The key path of a pydantic error location under ``prefix``.

    Parameters
    ----------
    prefix : the section's own path (``"imu"``, ``"vehicle"``, ``"manoeuvre[2]"``), or ``""``
    loc : pydantic ``loc``: field names (str) and list indices (int)

    Returns
    -------
    str, e.g. ``key_path("magnetometer", ("anomalies", 0, "extent_m"))`` ->
    ``"magnetometer.anomalies[0].extent_m"``
    """
    out = prefix
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


def format_value(value: Any) -> str:
    """``repr(value)``, cut to 60 characters (a bad value quoted in a one-line message)."""
    r = repr(value)
    return r if len(r) <= _MAX_VALUE_CHARS else r[:_MAX_VALUE_CHARS - 3] + "..."


# ----------------------------------------------------------------- annotations along a location
class _Node:
    """The annotation at one location of a model: the bare type, its constraints and description."""

    def __init__(self, tp: Any, metadata: list | None = None, description: str | None = None):
        self.tp = tp
        self.metadata = list(metadata or ())
        self.description = description
        while True:                                  # strip Annotated[...] and Optional[...]
            origin = get_origin(self.tp)
            if origin is Annotated:
                args = get_args(self.tp)
                self.tp = args[0]
                for m in args[1:]:
                    if isinstance(m, FieldInfo):
                        self.metadata.extend(m.metadata)
                        self.description = self.description or m.description
                    else:
                        self.metadata.append(m)
            elif origin in (Union, types.UnionType):
                rest = [a for a in get_args(self.tp) if a is not type(None)]
                if len(rest) != 1:
                    return
                self.tp = rest[0]
            else:
                return

    def child(self, part: str | int) -> _Node | None:
        """The node one step down (a field of a model, a value of a dict, an item of a list/tuple)."""
        tp, origin, args = self.tp, get_origin(self.tp), get_args(self.tp)
        if isinstance(part, str):
            if _is_model(tp) and part in tp.model_fields:
                f = tp.model_fields[part]
                return _Node(f.annotation, f.metadata, f.description)
            if origin is dict and len(args) == 2:
                return _Node(args[1])
            return None
        if origin is list and args:
            return _Node(args[0])
        if origin is tuple and args:
            if len(args) == 2 and args[1] is Ellipsis:
                return _Node(args[0])
            return _Node(args[part]) if 0 <= part < len(args) else None
        return None

    def length(self) -> int | None:
        """The exact number of items a list/tuple must have, or None."""
        args = get_args(self.tp)
        if get_origin(self.tp) is tuple and args and args[-1] is not Ellipsis:
            return len(args)
        lo = next((m.min_length for m in self.metadata if isinstance(m, annotated_types.MinLen)), None)
        hi = next((m.max_length for m in self.metadata if isinstance(m, annotated_types.MaxLen)), None)
        return lo if lo is not None and lo == hi else None

    def noun(self) -> tuple[str, str] | None:
        """(singular with its article, plural) of what a value here must be, or None if unknown."""
        tp, origin, args = self.tp, get_origin(self.tp), get_args(self.tp)
        if tp is bool:
            return "true or false", "booleans"
        simple = {float: "number", int: "whole number", str: "string", _dt.date: "date"}
        if tp in simple:
            return f"a {simple[tp]}", f"{simple[tp]}s"
        if _is_model(tp) or tp is dict or origin is dict:
            return "a table", "tables"
        if origin is Literal:
            allowed = ", ".join(str(a) for a in args)
            return f"one of {allowed}", f"values among {allowed}"
        if origin in (list, tuple) and args:
            item = self.child(0)
            inner = item.noun() if item is not None else None
            if inner is None:
                return None
            n = self.length()
            count = f"{n} " if n is not None else ""
            return f"a list of {count}{inner[1]}", f"lists of {count}{inner[1]}"
        return None


def _is_model(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def _node_at(model: type[BaseModel] | None, loc: tuple) -> _Node | None:
    node = _Node(model) if model is not None else None
    for part in loc:
        if node is None:
            return None
        node = node.child(part)
    return node


def _pydantic_words(msg: str) -> str:
    """pydantic's own message as the rest of ours: ``Input should be X`` -> ``must be X``."""
    for head in ("Value error, ", "Assertion failed, "):
        msg = msg.removeprefix(head)
    if msg.startswith("Input should be "):
        return "must be " + msg.removeprefix("Input should be ")
    return msg[:1].lower() + msg[1:]


# --------------------------------------------------------------------------------- the translator
def config_error_from_validation(exc: ValidationError, prefix: str,
                                 model: type[BaseModel] | None = None) -> ConfigError:
    """The one-line :class:`ConfigError` of a pydantic validation failure (its first error).

    Parameters
    ----------
    exc : the pydantic ``ValidationError`` of ``model.model_validate(...)``
    prefix : key path of the validated section (``"imu"``, ``"gnss"``, ``"vehicle"``; ``""`` for
        the top level of a scenario)
    model : the model that was validated; it names the allowed keys and what a value must be

    Returns
    -------
    ConfigError whose message starts with the key path (format of :func:`key_path`) and whose
    ``key`` is that path.
    """
    err = exc.errors()[0]
    loc = tuple(err.get("loc", ()))
    etype = err.get("type", "")
    value = err.get("input")
    ctx = err.get("ctx") or {}
    if etype == "missing" and loc and isinstance(loc[-1], int):
        etype, loc = "too_short", loc[:-1]          # a fixed-length tuple with too few items
    key = key_path(prefix, loc)
    got = f", got {format_value(value)}"

    if etype == "extra_forbidden":
        parent = _node_at(model, loc[:-1])
        names = list(parent.tp.model_fields) if parent is not None and _is_model(parent.tp) else []
        return ConfigError(f"{key}: unknown key" + (f"; allowed: {', '.join(names)}" if names else ""), key)
    if etype == "missing":
        return ConfigError(f"{key}: missing required key", key)
    if etype in _BOUNDS and ctx:
        bound = next(iter(ctx.values()))
        shown = f"{bound:g}" if isinstance(bound, (int, float)) and not isinstance(bound, bool) else str(bound)
        return ConfigError(f"{key} must be {_BOUNDS[etype]} {shown}{got}", key)
    if etype == "finite_number":
        return ConfigError(f"{key} must be a finite number{got}", key)
    if etype == "int_parsing_size":                  # a float beyond the integers pydantic reads (seed = 1e30)
        return ConfigError(f"{key} must be an integer below 2^63{got}", key)
    node = _node_at(model, loc)
    if etype == "literal_error":
        what = str(loc[-1]) if loc and isinstance(loc[-1], str) else "value"
        args = get_args(node.tp) if node is not None and get_origin(node.tp) is Literal else ()
        allowed = ", ".join(str(a) for a in args) if args else str(ctx.get("expected", "?"))
        return ConfigError(f"{key}: unknown {what} {format_value(value)}; allowed: {allowed}", key)
    if etype in _TYPE_ERRORS:
        noun = node.noun() if node is not None else None
        if noun is not None:
            about = f" ({node.description})" if node.description else ""
            return ConfigError(f"{key} must be {noun[0]}{about}{got}", key)
    return ConfigError(f"{key} {_pydantic_words(str(err.get('msg', 'is invalid')))}{got}".replace("\n", " "), key)
