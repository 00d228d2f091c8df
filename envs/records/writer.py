"""MCAP recording of one run (DESIGN.md "Records (MCAP)").

One MCAP file per run, JSON messages described by JSON Schema, zstd chunks.
Log and publish times are nanoseconds since the Unix epoch: ``start_time_ns``
(the scenario's ``site.date`` at midnight UTC for a run, or ``run --start-time``;
0 when not given) plus the simulated time (``round(t_s * 1e9)``); every message
also carries its exact float ``t_s`` (or a Foxglove ``timestamp``, absolute).

Topics
------
=======================  ===========================  =========================================
topic                    schema                       content
=======================  ===========================  =========================================
/sensors/imu             alignlab.ImuIncrement        ``t_s``, ``dtheta_b_rad`` [3], ``dv_b_mps`` [3]
/sensors/gnss            foxglove.LocationFix         GNSS fix (deg, m), ENU covariance if known
/sensors/<name>/raw      alignlab.sensor.<name>       (gnss only) every field of the block
/sensors/<name>          alignlab.sensor.<name>       every other sensor: every field of the block
/truth/pose              foxglove.PoseInFrame         frame ``nwu``: position ``pos_w``, attitude ``C_nb``
/truth/transform         foxglove.FrameTransform      ``nwu`` -> ``base_link``
/truth/fix               foxglove.LocationFix         true geodetic position of the IMU site
/truth/state             alignlab.TruthState          lat/lon/h (rad, m), pos_w, v_n, roll/pitch/heading (deg)
/estimate/attitude       alignlab.AttitudeEstimate    roll/pitch/heading, 1 and 3 sigma (deg), errors (fixed schema)
/estimate/state          alignlab.EstimateState       every field of the estimate, unconverted (fixed schema)
/estimate/pose           foxglove.PoseInFrame         every strategy: estimated attitude at the estimated (else true)
                                                      position
/estimate/transform      foxglove.FrameTransform      ``nwu`` -> ``base_link_estimate`` (same)
/estimate/fix            foxglove.LocationFix         when the estimate has lat/lon/h; covariance from its sigma
/estimate/innovations/K  alignlab.Innovation          a filter's measurements of kind K (``gnss_position``, ``zupt``
                                                      ...): innovation, its predicted sigma, NIS, accepted
/frames                  foxglove.FrameTransform      static: ``world`` (ENU) -> ``nwu``, ``base_link`` -> ``imu``
                                                      and each sensor site (``gnss``, ``antenna1`` ...)
/events                  alignlab.Event               ``t_s``, ``kind``, ``text``, ``fields``
/score/result            alignlab.Result              the final run JSON object
=======================  ===========================  =========================================

Generic blocks (sensors, estimates): any object whose fields are arrays with a
first axis of length ``n`` (a dataclass, a mapping or a plain object) with a
``t_s`` field becomes ``n`` messages, one per row, each array's row a field
(nested lists for 2-D rows; a dict of arrays becomes a nested object).  Scalar
fields of a block (``t_s`` an array), and the array fields a dataclass block marks as one value
for the block (field metadata :data:`~alignlab.models.sensors.sampling.PER_BLOCK`: a lever arm),
go into the channel metadata (arrays as JSON lists).  Non-finite
floats are written as ``null`` (JSON has no NaN); the reader turns them back
into NaN.  A sensor block whose fields differ from the first one on that topic
gets a new channel (same topic, its own schema); the estimate topics have fixed
schemas (one per topic, whatever the strategy and its phase).

Metadata and attachments
------------------------
* metadata ``alignlab``: format, version, scenario name, seed, scenario sha256,
  IMU decimation, flush period;
* attachment ``scenario.toml`` (``application/toml``): the resolved scenario;
* metadata ``alignlab.result`` (``{"json": ...}``): the final result, written by
  :meth:`RunRecorder.result`;
* metadata ``alignlab.status``: ``finished`` or ``aborted`` (with the error),
  written when the recorder closes.

Nothing depends on the wall clock, so the same scenario and seed give a
byte-identical file.

Crash safety
------------
The file is written in place at ``path`` (no temporary name): a crash leaves a
readable partial file there.  The current chunk is ended and the stream
flushed to the OS once per ``flush_period_s`` of simulated time (the rule is in
:meth:`RunRecorder.end_block`), so a crash (even SIGKILL) loses only the
messages after the last flush: at most about one period when the runner calls
``end_block`` after each block.  No fsync is done (a power cut may lose more).
:mod:`alignlab.envs.records.reader` reads such a file with a linear scan and ``review --repair``
writes a complete copy.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from bisect import bisect_left
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from mcap.writer import CompressionType, IndexType, Writer
from numpy.typing import NDArray

from alignlab.envs.records.logtime import start_time_ns_of  # noqa: F401  (re-exported: the writer's API)
from alignlab.models.earth import radii
from alignlab.models.errors import ConfigError
from alignlab.models.rotations import dcm_to_euler, dcm_to_quat, euler_to_dcm
from alignlab.models.units import heading_deg_0_360

FORMAT = "alignlab-mcap-1"
SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"
WORLD_FRAME = "nwu"
BODY_FRAME = "base_link"
ESTIMATE_BODY_FRAME = "base_link_estimate"
META_RUN = "alignlab"
META_RESULT = "alignlab.result"
META_STATUS = "alignlab.status"
SCENARIO_ATTACHMENT = "scenario.toml"
SCENARIO_MEDIA_TYPE = "application/toml"

TOPIC_IMU = "/sensors/imu"
TOPIC_TRUTH_POSE = "/truth/pose"
TOPIC_TRUTH_TRANSFORM = "/truth/transform"
TOPIC_TRUTH_FIX = "/truth/fix"
TOPIC_TRUTH_STATE = "/truth/state"
TOPIC_ATTITUDE = "/estimate/attitude"
TOPIC_ESTIMATE_STATE = "/estimate/state"
TOPIC_ESTIMATE_POSE = "/estimate/pose"
TOPIC_ESTIMATE_TRANSFORM = "/estimate/transform"
TOPIC_ESTIMATE_FIX = "/estimate/fix"
TOPIC_EVENTS = "/events"
TOPIC_RESULT = "/score/result"
TOPIC_FRAMES = "/frames"
#: the root of the transform tree: East-North-Up (ROS REP 103, what Foxglove's 3D and map conventions assume);
#: ``nwu`` (the simulation's world) is its child, turned +90 deg about Up
ROOT_FRAME = "world"
IMU_FRAME = "imu"

_NS = 1_000_000_000


# --------------------------------------------------------------------------------------------
# Foxglove well-known schemas: transcribed from foxglove/schemas (MIT), schemas/jsonschema/*.json;
# tests/envs/test_record.py checks they equal the official copies in tests/data/foxglove/.


def _fg_time(description: str) -> dict:
    return {"type": "object", "title": "time",
            "properties": {"sec": {"type": "integer", "minimum": 0},
                           "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}},
            "description": description}


def _fg_vector3(description: str) -> dict:
    return {"title": "foxglove.Vector3", "description": description, "type": "object",
            "properties": {a: {"type": "number", "description": f"{a} coordinate length"} for a in "xyz"}}


def _fg_quaternion(description: str) -> dict:
    return {"title": "foxglove.Quaternion", "description": description, "type": "object",
            "properties": {a: {"type": "number", "description": f"{a} value"} for a in "xyzw"}}


_FG_COMMENT = "Generated by https://github.com/foxglove/schemas"

FOXGLOVE_SCHEMAS: dict[str, dict] = {
    "foxglove.LocationFix": {
        "title": "foxglove.LocationFix",
        "description": "A navigation satellite fix for any Global Navigation Satellite System",
        "$comment": _FG_COMMENT,
        "type": "object",
        "properties": {
            "timestamp": _fg_time("Timestamp of the message"),
            "frame_id": {"type": "string", "description": "Frame for the sensor. Latitude and longitude readings "
                                                          "are at the origin of the frame."},
            "latitude": {"type": "number", "description": "Latitude in degrees"},
            "longitude": {"type": "number", "description": "Longitude in degrees"},
            "altitude": {"type": "number", "description": "Altitude in meters"},
            "position_covariance": {
                "type": "array", "items": {"type": "number"}, "minItems": 9, "maxItems": 9,
                "description": "Position covariance (m^2) defined relative to a tangential plane through the "
                               "reported position. The components are East, North, and Up (ENU), in row-major "
                               "order."},
            "position_covariance_type": {
                "title": "foxglove.PositionCovarianceType",
                "description": "If `position_covariance` is available, `position_covariance_type` must be set "
                               "to indicate the type of covariance.",
                "oneOf": [{"title": "UNKNOWN", "const": 0}, {"title": "APPROXIMATED", "const": 1},
                          {"title": "DIAGONAL_KNOWN", "const": 2}, {"title": "KNOWN", "const": 3}]},
        },
    },
    "foxglove.PoseInFrame": {
        "title": "foxglove.PoseInFrame",
        "description": "A timestamped pose for an object or reference frame in 3D space",
        "$comment": _FG_COMMENT,
        "type": "object",
        "properties": {
            "timestamp": _fg_time("Timestamp of pose"),
            "frame_id": {"type": "string", "description": "Frame of reference for pose position and orientation"},
            "pose": {"title": "foxglove.Pose", "description": "Pose in 3D space", "type": "object",
                     "properties": {"position": _fg_vector3("Point denoting position in 3D space"),
                                    "orientation": _fg_quaternion("Quaternion denoting orientation in 3D space")}},
        },
    },
    "foxglove.FrameTransform": {
        "title": "foxglove.FrameTransform",
        "description": "A transform between two reference frames in 3D space",
        "$comment": _FG_COMMENT,
        "type": "object",
        "properties": {
            "timestamp": _fg_time("Timestamp of transform"),
            "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
            "child_frame_id": {"type": "string", "description": "Name of the child frame"},
            "translation": _fg_vector3("Translation component of the transform"),
            "rotation": _fg_quaternion("Rotation component of the transform"),
        },
    },
}

# the position_covariance_type values of foxglove.LocationFix
COVARIANCE_UNKNOWN, COVARIANCE_DIAGONAL_KNOWN, COVARIANCE_KNOWN = 0, 2, 3

_TS = '"timestamp":{"sec":%r,"nsec":%r}'
_TPL_FIX = ('{' + _TS + ',"frame_id":%s,"latitude":%r,"longitude":%r,"altitude":%r,'
            '"position_covariance":[%r,0,0,0,%r,0,0,0,%r],"position_covariance_type":%r}')
_TPL_POSE = ('{' + _TS + ',"frame_id":"' + WORLD_FRAME + '","pose":{"position":{"x":%r,"y":%r,"z":%r},'
             '"orientation":{"x":%r,"y":%r,"z":%r,"w":%r}}}')
_TPL_TRANSFORM = ('{' + _TS + ',"parent_frame_id":"' + WORLD_FRAME + '","child_frame_id":%s,'
                  '"translation":{"x":%r,"y":%r,"z":%r},"rotation":{"x":%r,"y":%r,"z":%r,"w":%r}}')

# --------------------------------------------------------------------------------------------
# The project's own fixed schemas (the generic ones are generated from the first block).

EVENT_SCHEMA: dict = {
    "title": "alignlab.Event", "type": "object",
    "description": "Something that happened at a simulated time: a manoeuvre segment starting, a sensor outage "
                   "starting or ending, a rejected measurement, ...",
    "properties": {"t_s": {"type": "number", "description": "simulated time, s"},
                   "kind": {"type": "string", "description": "machine-readable kind, e.g. manoeuvre, outage, reject"},
                   "text": {"type": "string", "description": "human-readable description"},
                   "fields": {"type": "object", "description": "kind-specific values, units in the key names"}},
    "required": ["t_s", "kind", "text", "fields"], "additionalProperties": False,
}
#: the prefix of the innovation topics: ``/estimate/innovations/<kind>``, the kind with ``_`` for ``-``
TOPIC_INNOVATIONS = "/estimate/innovations"
#: the unit of each measurement kind's innovation (the filter's SI units; estimator/nav/measurements.py)
INNOVATION_UNITS = {"gnss-position": "m", "gnss-velocity": "m/s", "zupt": "m/s", "zaru": "rad/s",
                    "still-vertical-rate": "rad/s", "odometer": "m/s", "nhc": "m/s", "dvl": "m/s",
                    "dual-antenna": "rad", "magnetometer": "rad"}
#: the components of each kind (the layout's plot paths ``z[0]`` ...); a kind not listed has one
INNOVATION_DIMS = {"gnss-position": 3, "gnss-velocity": 3, "zupt": 3, "zaru": 3, "dvl": 3, "nhc": 2}
_NUM_ARRAY = {"type": "array", "items": {"type": ["number", "null"]}}
INNOVATION_SCHEMA: dict = {
    "title": "alignlab.Innovation", "type": "object",
    "description": "One measurement as the filter saw it before its update: the innovation z = predicted minus "
                   "measured and its predicted one-sigma sqrt(diag(S)), S = H P H^T + R, per component, in `unit`",
    "properties": {
        "t_s": {"type": "number", "description": "simulated time of the update, s"},
        "kind": {"type": "string", "description": "the measurement kind (gnss-position, zupt, odometer ...)"},
        "unit": {"type": "string", "description": "unit of z and the sigmas (m, m/s, rad, rad/s)"},
        "z": {**_NUM_ARRAY, "description": "innovation, predicted minus measured, per component"},
        "sigma": {**_NUM_ARRAY, "description": "predicted one-sigma of z, sqrt(diag(H P H^T + R))"},
        "sigma3": {**_NUM_ARRAY, "description": "three times sigma (the plot's envelope)"},
        "normalized": {**_NUM_ARRAY, "description": "z / sigma per component (about N(0, 1) for a consistent filter)"},
        "nis": {"type": ["number", "null"], "description": "z^T S^-1 z (null when the update was not gated)"},
        "accepted": {"type": "boolean", "description": "applied (false: refused by the chi-square gate)"},
    },
    "required": ["t_s", "kind", "unit", "z", "sigma", "sigma3", "normalized", "nis", "accepted"],
    "additionalProperties": False,
}
_NUM = {"type": ["number", "null"]}


def _nums(*keys: str, unit_desc: dict[str, str] | None = None) -> dict:
    return {k: {**_NUM, **({"description": unit_desc[k]} if unit_desc and k in unit_desc else {})} for k in keys}


_FINAL_PROPS = {
    **_nums("t_s", "heading_deg", "roll_deg", "pitch_deg", "heading_error_deg", "roll_error_deg", "pitch_error_deg",
            "heading_sigma_deg", "roll_sigma_deg", "pitch_sigma_deg", "velocity_error_mps", "position_error_m",
            "horizontal_position_error_m"),
    **{k: {"type": ["array", "null"], "items": {"type": ["number", "null"]}, "minItems": 3, "maxItems": 3,
           "description": d} for k, d in (
        ("velocity_mps", "estimated velocity at the end, [north, west, up] m/s"),
        ("position_m", "estimated position at the end, [north, west, up] m from the origin"),
        ("truth_velocity_mps", "true velocity at the end, [north, west, up] m/s"),
        ("truth_position_m", "true position at the end, [north, west, up] m from the origin"))},
    "valid": {"type": "boolean", "description": "false when the strategy's own assumptions did not hold"},
    "warnings": {"type": "array", "items": {"type": "string"}},
}
RESULT_SCHEMA: dict = {
    "title": "alignlab.Result", "type": "object",
    "description": "The final result of the run: the object `alignlab run --json` prints (DESIGN.md). Angles in "
                   "degrees, errors estimate minus truth, navigation frame North-West-Up.",
    "properties": {
        "scenario": {"type": "string"}, "seed": {"type": "integer"}, "run": {"type": ["integer", "null"]},
        "method": {"type": "string", "description": "the strategy ([strategy] method)"},
        "final": {"type": "object", "properties": _FINAL_PROPS, "description": "the result at the end of the run"},
        "timeline": {"type": "object", "description": "1 Hz: t_s and per angle <angle>_error_deg, <angle>_sigma_deg",
                     "properties": {k: {"type": "array", "items": _NUM} for k in (
                         "t_s", "heading_error_deg", "heading_sigma_deg", "roll_error_deg", "roll_sigma_deg",
                         "pitch_error_deg", "pitch_sigma_deg")}},
        "sensors": {"type": "object", "description": "per sensor: its rate and what it produced"},
        "expect": {"type": "object", "description": "the [expect] checks: failures (sentences)",
                   "properties": {"failures": {"type": "array", "items": {"type": "string"}}}},
    },
}

#: ``/estimate/attitude``: one fixed schema (every strategy, every phase; null where not estimated)
ATTITUDE_FIELDS = ("t_s", "roll_deg", "pitch_deg", "heading_deg", "roll_sigma_deg", "pitch_sigma_deg",
                   "heading_sigma_deg", "roll_3sigma_deg", "pitch_3sigma_deg", "heading_3sigma_deg",
                   "heading_error_deg", "roll_error_deg", "pitch_error_deg", "velocity_error_mps", "position_error_m",
                   "horizontal_position_error_m")
ATTITUDE_SCHEMA: dict = {
    "title": "alignlab.AttitudeEstimate", "type": "object",
    "description": "estimated attitude and its one-sigma (and three-sigma) uncertainty, degrees; errors are estimate "
                   "minus truth, angles wrapped to (-180, 180]; null where not estimated (or no truth)",
    "properties": {k: dict(_NUM) for k in ATTITUDE_FIELDS},
    "required": list(ATTITUDE_FIELDS), "additionalProperties": False,
}
_V3 = {"type": ["array", "null"], "items": _NUM, "minItems": 3, "maxItems": 3}
#: ``/estimate/state``: the fields of :class:`alignlab.estimator.alignment.strategies.Estimate`, SI, one schema
ESTIMATE_STATE_SCHEMA: dict = {
    "title": "alignlab.EstimateState", "type": "object",
    "description": "every field of the estimate, in the estimator's (SI) units; null where not estimated; `extra` "
                   "holds the strategy's own values (phase, biases, update counts ...), units in the key names",
    "properties": {
        **_nums("t_s", "roll_rad", "pitch_rad", "heading_rad", "roll_sigma_rad", "pitch_sigma_rad",
                "heading_sigma_rad"),
        "C_nb": {"type": ["array", "null"], "items": {**_V3, "type": "array"}, "minItems": 3, "maxItems": 3,
                 "description": "body (FLU) to navigation (NWU) rotation matrix"},
        "v_n": {**_V3, "description": "velocity, [north, west, up] m/s"},
        **_nums("lat_rad", "lon_rad", "h_m", "velocity_sigma_mps", "position_sigma_m"),
        "valid": {"type": ["boolean", "null"]},
        "warnings": {"type": "array", "items": {"type": "string"}},
        "extra": {"type": "object"},
    },
    "required": ["t_s", "roll_rad", "pitch_rad", "heading_rad", "roll_sigma_rad", "pitch_sigma_rad",
                 "heading_sigma_rad", "C_nb", "v_n", "lat_rad", "lon_rad", "h_m", "velocity_sigma_mps",
                 "position_sigma_m", "valid", "warnings", "extra"],
    "additionalProperties": False,
}

_DESCRIPTIONS = {
    "t_s": "simulated time, s",
    "dtheta_b_rad": "gyro angle increment over the sample interval, body FLU, rad",
    "dv_b_mps": "accelerometer velocity increment over the sample interval, body FLU, m/s",
}


def canonical_json(obj: Any) -> str:
    """JSON text of ``obj`` with numpy values converted and non-finite floats as null.

    The form stored for results, so that a re-run can be compared exactly:
    ``canonical_json(new) == canonical_json(recorded)``.
    """
    return json.dumps(jsonable(obj), separators=(",", ":"), sort_keys=True, allow_nan=False)


def jsonable(obj: Any) -> Any:
    """``obj`` with numpy values as Python ones, tuples as lists, non-finite floats as None."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return jsonable(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if obj is None or isinstance(obj, (bool, int, str)):
        return obj
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return jsonable({f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)})
    return str(obj)


def _fields_of(block: Any) -> dict[str, Any]:
    """The fields of a dataclass, a mapping or a plain object, in definition order."""
    if isinstance(block, Mapping):
        return dict(block)
    if dataclasses.is_dataclass(block) and not isinstance(block, type):
        return {f.name: getattr(block, f.name) for f in dataclasses.fields(block)}
    if hasattr(block, "__dict__"):
        return {k: v for k, v in vars(block).items() if not k.startswith("_")}
    raise TypeError(f"cannot record a block of type {type(block).__name__}: expected a dataclass or a mapping")


# --------------------------------------------------------------------------------------------
# Generic row layouts: one JSON object per row of a set of arrays, formatted with a precomputed
# %-template (floats with %r = repr, the shortest text that reads back to the same float).


class _Layout:
    """Template, schema and column extraction for a tree ``{name: array (n, ...) | dict}``."""

    def __init__(self, tree: dict, title: str, description: str):
        self.leaves: list[tuple[tuple[str, ...], str, tuple[int, ...]]] = []
        fast, slow, props, req = self._build(tree, ())
        self.template = "{" + fast + "}"
        self.slow_template = "{" + slow + "}"
        self.schema = {"title": title, "description": description, "type": "object", "properties": props,
                       "required": req, "additionalProperties": False}
        self.signature = tuple(self.leaves)

    @staticmethod
    def signature_of(tree: dict) -> tuple:
        out: list = []

        def walk(t: dict, path: tuple) -> None:
            for k, v in t.items():
                if isinstance(v, dict):
                    walk(v, path + (k,))
                else:
                    out.append((path + (k,), _kind(v), v.shape[1:]))

        walk(tree, ())
        return tuple(out)

    def _build(self, tree: dict, path: tuple) -> tuple[str, str, dict, list]:
        fast_parts, slow_parts, props = [], [], {}
        for name, v in tree.items():
            key = json.dumps(str(name)).replace("%", "%%") + ":"
            if isinstance(v, dict):
                f, s, p, r = self._build(v, path + (name,))
                fast_parts.append(key + "{" + f + "}")
                slow_parts.append(key + "{" + s + "}")
                props[name] = {"type": "object", "properties": p, "required": r, "additionalProperties": False}
                continue
            kind = _kind(v)
            tail = v.shape[1:]
            self.leaves.append((path + (name,), kind, tail))
            slot = "%r" if kind in "fi" else "%s"
            fast_parts.append(key + _nest(slot, tail))
            slow_parts.append(key + _nest("%s", tail))
            item = {"f": {"type": ["number", "null"]}, "i": {"type": "integer"}, "b": {"type": "boolean"},
                    "s": {"type": "string"}}[kind]
            for k in reversed(tail):
                item = {"type": "array", "items": item, "minItems": k, "maxItems": k}
            if name in _DESCRIPTIONS:
                item = {**item, "description": _DESCRIPTIONS[name]}
            props[name] = item
        return ",".join(fast_parts), ",".join(slow_parts), props, list(tree)

    def encode(self, tree: dict, n: int) -> list[bytes]:
        """One JSON message (bytes) per row."""
        cols: list[list] = []
        float_cols: list[int] = []
        bad = np.zeros(n, dtype=bool)
        for path, kind, _tail in self.leaves:
            a = tree
            for p in path:
                a = a[p]
            flat = a.reshape(n, -1)
            if kind == "f":
                finite = np.isfinite(flat)
                if not finite.all():
                    bad |= ~finite.all(axis=1)
                float_cols.extend(range(len(cols), len(cols) + flat.shape[1]))
                cols.extend(flat[:, j].tolist() for j in range(flat.shape[1]))
            elif kind == "i":
                cols.extend(flat[:, j].tolist() for j in range(flat.shape[1]))
            elif kind == "b":
                cols.extend(np.where(flat[:, j], "true", "false").tolist() for j in range(flat.shape[1]))
            else:
                cols.extend([json.dumps(str(x)) for x in flat[:, j].tolist()] for j in range(flat.shape[1]))
        tpl = self.template
        out = [(tpl % row).encode() for row in zip(*cols, strict=True)] if cols else [b"{}"] * n
        if bad.any():
            fset = set(float_cols)
            for i in np.flatnonzero(bad).tolist():
                vals = []
                for j, c in enumerate(cols):
                    x = c[i]
                    if j in fset:
                        vals.append(repr(x) if math.isfinite(x) else "null")
                    else:
                        vals.append(x if isinstance(x, str) else repr(x))
                out[i] = (self.slow_template % tuple(vals)).encode()
        return out


def _nest(slot: str, tail: tuple[int, ...]) -> str:
    s = slot
    for k in reversed(tail):
        s = "[" + ",".join([s] * k) + "]"
    return s


def _kind(a: NDArray) -> str:
    k = a.dtype.kind
    if k == "f":
        return "f"
    if k in "iu":
        return "i"
    if k == "b":
        return "b"
    if k in "USO":
        return "s"
    raise TypeError(f"cannot record an array of dtype {a.dtype}")


def _stamp_cols(ns: NDArray) -> tuple[list, list]:
    return (ns // _NS).tolist(), (ns % _NS).tolist()


# --------------------------------------------------------------------------------------------


class RunRecorder:
    """Writes one run to an MCAP file; a context manager that always finishes the file.

    Parameters
    ----------
    path : str or Path -- the ``.mcap`` file, written in place (parent folders are created)
    scenario_toml : the resolved scenario (after ``--set`` overrides, with the seed), TOML text
    scenario_name, seed, version : stored in the ``alignlab`` metadata record
    imu_decimation : write one IMU message per ``imu_decimation`` samples, the increments summed
        over the group (a first-order sum: the coning and sculling terms of the longer interval
        are not added).  The message time is that of the group's last sample.  A last group
        with fewer samples when the recorder closes is not written.
    flush_period_s : simulated time between flushes (end of chunk + flush to the OS), s
    chunk_size : bytes of uncompressed messages after which a chunk is ended anyway
    origin : (lat_rad, lon_rad, h_m) of the world origin, used to place an estimate that has
        a geodetic position but no ``pos_w`` in the ``nwu`` frame (flat local approximation);
        without it, ``/estimate/pose`` is written only for estimates with ``pos_w``.
    run_metadata : extra ``alignlab.run`` metadata entries (strings), e.g. the Monte Carlo draw of a
        ``run --run K`` log (``run_index``, ``truth_reuse``), which ``rerun`` reads back

    The file is written through the mcap library's public ``Writer`` API only (``add_message``,
    ``flush``: mcap >= 1.6).

    Use::

        with RunRecorder(path, scenario_toml=text, scenario_name=name, seed=seed, version=v) as rec:
            rec.imu(block); rec.truth(chunk); rec.estimate(est, errors); rec.result(result)

    On leaving the ``with`` block the file is finished (summary and index written) even if an
    exception was raised; ``alignlab.status`` then says ``aborted`` with the error.
    """

    def __init__(self, path: str | Path, *, scenario_toml: str, scenario_name: str, seed: int, version: str,
                 imu_decimation: int = 1, flush_period_s: float = 1.0, chunk_size: int = 1024 * 1024,
                 origin: tuple[float, float, float] | None = None, run_metadata: dict[str, str] | None = None,
                 start_time_ns: int = 0):
        if isinstance(imu_decimation, bool) or not isinstance(imu_decimation, (int, np.integer)) \
                or imu_decimation < 1:
            raise ConfigError(f"imu_decimation must be an integer >= 1, got {imu_decimation!r}", "imu_decimation")
        if not (isinstance(flush_period_s, (int, float)) and math.isfinite(flush_period_s) and flush_period_s > 0):
            raise ConfigError(f"flush_period_s must be a number > 0, got {flush_period_s!r}", "flush_period_s")
        self.path = Path(path)
        self.imu_decimation = int(imu_decimation)
        self.flush_period_s = float(flush_period_s)
        self._period_ns = max(1, round(self.flush_period_s * _NS))
        if isinstance(start_time_ns, bool) or not isinstance(start_time_ns, (int, np.integer)) \
                or not 0 <= start_time_ns < 2**63 - 10**18:
            raise ConfigError(f"start_time_ns must be an integer >= 0 (ns since the Unix epoch), got {start_time_ns!r}",
                              "start_time_ns")
        #: log time (ns since the Unix epoch) of simulated time 0
        self.start_time_ns = int(start_time_ns)
        self._next_flush_ns = self.start_time_ns + self._period_ns
        self._origin = origin
        self._closed = False
        self._layouts: dict[tuple[str, tuple], int] = {}
        self._fixed: dict[str, int] = {}
        self._schema_ids: dict[str, int] = {}
        self._seq: dict[int, int] = {}
        self._last_ns = self.start_time_ns
        self._truth_pos: NDArray | None = None
        self._imu_pending: tuple[NDArray, NDArray, NDArray] | None = None
        self._truth_next: dict[float, int] = {}
        self.message_count = 0
        self.flush_count = 0
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._stream = open(self.path, "wb")  # noqa: SIM115 -- closed in close()
        try:
            # no message indexes: 16 uncompressed bytes per message (a sixth of the file) that readers,
            # Foxglove included, do without by reading whole chunks; the chunk index stays
            self._writer = Writer(self._stream, chunk_size=int(chunk_size), compression=CompressionType.ZSTD,
                                  index_types=IndexType.CHUNK | IndexType.ATTACHMENT | IndexType.METADATA,
                                  enable_data_crcs=True)
            self._writer.start(profile="", library=f"alignlab/{version}")
            sha = hashlib.sha256(scenario_toml.encode()).hexdigest()
            self._writer.add_metadata(META_RUN, {
                "format": FORMAT, "version": str(version), "scenario_name": str(scenario_name),
                "seed": str(int(seed)), "scenario_sha256": sha, "imu_decimation": str(self.imu_decimation),
                "flush_period_s": repr(self.flush_period_s),
                "time": "log and publish times are ns since the Unix epoch: start_time_ns + simulated time; "
                        "t_s fields are simulated time since the start of the run",
                "start_time_ns": str(self.start_time_ns),
                "frames": f"{ROOT_FRAME} (East-North-Up, root) -> {WORLD_FRAME} (x North, y West, z Up: the "
                          f"simulation's world) -> {BODY_FRAME} (body FLU at the IMU site, truth) -> {IMU_FRAME} and "
                          f"the sensor sites; {WORLD_FRAME} -> {ESTIMATE_BODY_FRAME} (the estimate)",
                **{str(k): str(v) for k, v in (run_metadata or {}).items()},
            })
            self._writer.add_attachment(0, 0, SCENARIO_ATTACHMENT, SCENARIO_MEDIA_TYPE, scenario_toml.encode())
            self._stream.flush()
        except BaseException:
            self._stream.close()
            raise

    # ---- context manager -------------------------------------------------------------------
    def __enter__(self) -> RunRecorder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(exc)

    def close(self, exc: BaseException | None = None) -> None:
        """Finish the file (idempotent): status metadata, last chunk, summary, footer."""
        if self._closed:
            return
        self._closed = True
        try:
            status = {"status": "finished"} if exc is None else {
                "status": "aborted", "error": f"{type(exc).__name__}: {exc}".splitlines()[0][:500]}
            status["messages"] = str(self.message_count)
            status["end_time_ns"] = str(self._last_ns)
            self._writer.add_metadata(META_STATUS, status)
            self._writer.finish()
        finally:
            self._stream.close()

    # ---- low level -------------------------------------------------------------------------
    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"the recorder for {self.path} is closed")

    def _schema(self, name: str, schema: dict) -> int:
        key = name + "\0" + json.dumps(schema, sort_keys=True)
        sid = self._schema_ids.get(key)
        if sid is None:
            sid = self._writer.register_schema(name, SCHEMA_ENCODING, json.dumps(schema).encode())
            self._schema_ids[key] = sid
        return sid

    def _channel(self, topic: str, schema_name: str, schema: dict, metadata: dict | None = None) -> int:
        cid = self._writer.register_channel(topic, MESSAGE_ENCODING, self._schema(schema_name, schema),
                                            metadata or {})
        self._seq[cid] = 0
        return cid

    def _fixed_channel(self, topic: str, schema_name: str, schema: dict) -> int:
        cid = self._fixed.get(topic)
        if cid is None:
            cid = self._fixed[topic] = self._channel(topic, schema_name, schema)
        return cid

    def _write(self, cid: int, ns: list[int], payloads: list[bytes]) -> None:
        """Add messages (times non-decreasing), flushing by the rule in :meth:`end_block`."""
        n = len(ns)
        if n == 0:
            return
        P = self._period_ns
        if ns[0] > self._next_flush_ns:  # this stream starts a new period: flush the last one
            self._flush_at(ns[0])
        i0 = 0
        while i0 < n:
            limit = self._next_flush_ns + P  # a block longer than a period is split
            i1 = n if ns[-1] < limit else bisect_left(ns, limit, i0)
            self._add(cid, ns, payloads, i0, i1)
            if i1 < n:
                self._flush_at(ns[i1])
            i0 = i1
        self.message_count += n
        if ns[-1] > self._last_ns:
            self._last_ns = ns[-1]

    def _flush_at(self, t_ns: int) -> None:
        self.flush()
        t0 = self.start_time_ns
        self._next_flush_ns = ((t_ns - t0) // self._period_ns + 1) * self._period_ns + t0

    def end_block(self, t_s: float) -> None:
        """Say that every stream has been written up to ``t_s``: flush if a period is complete.

        Flushing rule: the chunk in progress is ended and flushed to the OS (1) here, when
        ``t_s`` has reached the next multiple of ``flush_period_s``; (2) before writing a call
        whose first message is past that multiple (the streams have moved on to a new
        period); (3) inside a call, before a message one whole period past it (long blocks).
        A runner that writes each stream in blocks of one period and calls ``end_block`` after
        each block therefore never has more than one period unflushed: a crash loses at most
        ``flush_period_s`` of simulated time (plus the block being simulated, not yet written).
        """
        self._check_open()
        t_ns = round(float(t_s) * _NS) + self.start_time_ns
        if t_ns >= self._next_flush_ns:
            self._flush_at(t_ns)

    def _add(self, cid: int, ns: list[int], payloads: list[bytes], i0: int, i1: int) -> None:
        seq = self._seq[cid]
        add = self._writer.add_message
        for k in range(i0, i1):
            add(cid, ns[k], payloads[k], ns[k], seq + k - i0)
        self._seq[cid] = seq + i1 - i0

    def flush(self) -> None:
        """End the chunk in progress and flush everything to the OS (no fsync)."""
        self._check_open()
        self._writer.flush()
        self.flush_count += 1

    def _layout_channel(self, topic: str, tree: dict, title: str, description: str,
                        metadata: dict | None = None) -> tuple[int, _Layout]:
        sig = _Layout.signature_of(tree)
        key = (topic, sig)
        entry = self._layouts.get(key)
        if entry is None:
            layout = _Layout(tree, title, description)
            cid = self._channel(topic, title, layout.schema, metadata)
            entry = self._layouts[key] = (cid, layout)  # type: ignore[assignment]
        return entry  # type: ignore[return-value]

    def _write_tree(self, topic: str, tree: dict, t_s: NDArray, title: str, description: str,
                    metadata: dict | None = None) -> None:
        n = len(t_s)
        if n == 0:
            return
        cid, layout = self._layout_channel(topic, tree, title, description, metadata)
        self._write(cid, self._ns(t_s), layout.encode(tree, n))

    def _ns(self, t_s: NDArray) -> list[int]:
        """Log times (ns since the epoch) of simulated times ``t_s`` (s)."""
        t0 = self.start_time_ns
        return [x + t0 for x in _ns(t_s)] if t0 else _ns(t_s)

    # ---- IMU ---------------------------------------------------------------------------------
    def imu(self, block: Any) -> None:
        """Record IMU increments: ``block.t_s`` (m,), ``dtheta_b`` (m, 3) rad, ``dv_b`` (m, 3) m/s."""
        self._check_open()
        t = np.asarray(block.t_s, dtype=float).reshape(-1)
        dth = np.asarray(block.dtheta_b, dtype=float).reshape(-1, 3)
        dv = np.asarray(block.dv_b, dtype=float).reshape(-1, 3)
        if not (len(t) == len(dth) == len(dv)):
            raise ValueError(f"IMU block: t_s, dtheta_b, dv_b lengths differ ({len(t)}, {len(dth)}, {len(dv)})")
        D = self.imu_decimation
        if D > 1:
            if self._imu_pending is not None:
                pt, pth, pv = self._imu_pending
                t, dth, dv = np.concatenate([pt, t]), np.concatenate([pth, dth]), np.concatenate([pv, dv])
            k = len(t) // D
            m = k * D
            self._imu_pending = (t[m:], dth[m:], dv[m:])
            t = t[D - 1:m:D]
            dth = dth[:m].reshape(k, D, 3).sum(axis=1)
            dv = dv[:m].reshape(k, D, 3).sum(axis=1)
        self._write_tree(TOPIC_IMU, {"t_s": t, "dtheta_b_rad": dth, "dv_b_mps": dv}, t, "alignlab.ImuIncrement",
                         "IMU output: integrated increments over the interval ending at t_s"
                         + (f" (sum of {D} samples)" if D > 1 else ""))

    # ---- truth -------------------------------------------------------------------------------
    def truth(self, chunk: Any, every_s: float = 0.1) -> None:
        """Record the truth every ``every_s`` (the first sample at or after each multiple).

        ``chunk`` is a :class:`alignlab.models.truth.TruthChunk` (or has its fields: ``t_s``,
        ``lat_rad``, ``lon_rad``, ``h_m``, ``pos_w``, ``v_n``, ``C_nb``).
        """
        self._check_open()
        t = np.asarray(chunk.t_s, dtype=float).reshape(-1)
        if len(t) == 0:
            return
        key = np.floor(t / every_s + 1e-9).astype(np.int64)
        last = self._truth_next.get(every_s, np.iinfo(np.int64).min)
        prev = np.concatenate([[last], key[:-1]])
        idx = np.flatnonzero(key > prev)
        if len(idx) == 0:
            return
        self._truth_next[every_s] = int(key[-1])
        t = t[idx]
        lat = np.asarray(chunk.lat_rad, dtype=float).reshape(-1)[idx]
        lon = np.asarray(chunk.lon_rad, dtype=float).reshape(-1)[idx]
        h = np.asarray(chunk.h_m, dtype=float).reshape(-1)[idx]
        pos = np.asarray(chunk.pos_w, dtype=float).reshape(-1, 3)[idx]
        v = np.asarray(chunk.v_n, dtype=float).reshape(-1, 3)[idx]
        C = np.asarray(chunk.C_nb, dtype=float).reshape(-1, 3, 3)[idx]
        ns = np.asarray(self._ns(t), dtype=np.int64)
        self._truth_pos = pos[-1].copy()
        q = dcm_to_quat(C)
        self._write_pose(TOPIC_TRUTH_POSE, TOPIC_TRUTH_TRANSFORM, BODY_FRAME, ns, pos, q)
        self._write_fix(TOPIC_TRUTH_FIX, BODY_FRAME, ns, lat, lon, h, None, None, COVARIANCE_KNOWN)
        roll, pitch, heading = dcm_to_euler(C)
        tree = {"t_s": t, "lat_rad": lat, "lon_rad": lon, "h_m": h, "pos_w_m": pos, "v_n_mps": v,
                "roll_deg": np.degrees(roll), "pitch_deg": np.degrees(pitch),
                "heading_deg": heading_deg_0_360(np.degrees(heading))}
        self._write_tree(TOPIC_TRUTH_STATE, tree, t, "alignlab.TruthState",
                         "true position (geodetic and in the nwu world), velocity in [n] and attitude of the "
                         "IMU site")

    def _write_pose(self, topic_pose: str, topic_tf: str, child: str, ns: NDArray, pos: NDArray,
                    q_wxyz: NDArray) -> None:
        ok = np.isfinite(pos).all(axis=1) & np.isfinite(q_wxyz).all(axis=1)
        if not ok.all():
            ns, pos, q_wxyz = ns[ok], pos[ok], q_wxyz[ok]
        if len(ns) == 0:
            return
        sec, nsec = _stamp_cols(ns)
        cols = [sec, nsec] + [pos[:, j].tolist() for j in range(3)] + [q_wxyz[:, j].tolist() for j in (1, 2, 3, 0)]
        nsl = ns.tolist()
        cid = self._fixed_channel(topic_pose, "foxglove.PoseInFrame", FOXGLOVE_SCHEMAS["foxglove.PoseInFrame"])
        self._write(cid, nsl, [(_TPL_POSE % r).encode() for r in zip(*cols, strict=True)])
        cid = self._fixed_channel(topic_tf, "foxglove.FrameTransform", FOXGLOVE_SCHEMAS["foxglove.FrameTransform"])
        cols.insert(2, [json.dumps(child)] * len(nsl))
        self._write(cid, nsl, [(_TPL_TRANSFORM % r).encode() for r in zip(*cols, strict=True)])

    def _write_fix(self, topic: str, frame: str, ns: NDArray, lat_rad: NDArray, lon_rad: NDArray, h_m: NDArray,
                   hsig_m: NDArray | None, vsig_m: NDArray | None, cov_type: int,
                   valid: NDArray | None = None, sigma_optional: bool = False) -> None:
        """``sigma_optional``: a row whose sigma is not finite is written with a zero covariance of type
        UNKNOWN (an estimate not yet positioned to a known accuracy), not left out."""
        n = len(ns)
        ok = np.isfinite(lat_rad) & np.isfinite(lon_rad) & np.isfinite(h_m)
        if valid is not None:
            ok &= valid
        types = np.full(n, cov_type, dtype=np.int64)
        if hsig_m is None or vsig_m is None:
            e2 = u2 = np.zeros(n)
        else:
            e2 = np.broadcast_to(np.asarray(hsig_m, dtype=float) ** 2, (n,))
            u2 = np.broadcast_to(np.asarray(vsig_m, dtype=float) ** 2, (n,))
            known = np.isfinite(e2) & np.isfinite(u2)
            if sigma_optional:
                e2, u2 = np.where(known, e2, 0.0), np.where(known, u2, 0.0)
                types = np.where(known, types, COVARIANCE_UNKNOWN)
            else:
                ok &= known
        if not ok.all():
            ns, lat_rad, lon_rad, h_m, e2, u2, types = (ns[ok], lat_rad[ok], lon_rad[ok], h_m[ok], e2[ok], u2[ok],
                                                        types[ok])
        if len(ns) == 0:
            return
        sec, nsec = _stamp_cols(ns)
        m = len(ns)
        cols = [sec, nsec, [json.dumps(frame)] * m, np.degrees(lat_rad).tolist(), np.degrees(lon_rad).tolist(),
                h_m.tolist(), e2.tolist(), e2.tolist(), u2.tolist(), types.tolist()]
        cid = self._fixed_channel(topic, "foxglove.LocationFix", FOXGLOVE_SCHEMAS["foxglove.LocationFix"])
        self._write(cid, ns.tolist(), [(_TPL_FIX % r).encode() for r in zip(*cols, strict=True)])

    # ---- sensors -----------------------------------------------------------------------------
    def sensor(self, name: str, block: Any) -> None:
        """Record an aiding sensor's block: one message per sample, every array field a field.

        ``name`` ``gnss`` also writes ``/sensors/gnss`` as ``foxglove.LocationFix`` when the block
        has ``lat_rad``, ``lon_rad``, ``h_m`` (rows with non-finite values, or ``valid`` False,
        are left out of it), with an ENU diagonal covariance when it has ``horizontal_sigma_m``
        and ``vertical_sigma_m``; every field then goes to ``/sensors/gnss/raw``.
        """
        self._check_open()
        if not name or "/" in name:
            raise ValueError(f"sensor name must be a non-empty word without '/', got {name!r}")
        tree, t, meta = _block_tree(block)
        if len(t) == 0:
            return
        title = "alignlab.sensor." + name
        desc = f"{name} measurements, one per sample; units in the field names"
        if name == "gnss" and all(k in tree for k in ("lat_rad", "lon_rad", "h_m")):
            valid = tree.get("valid")
            self._write_fix("/sensors/gnss", "gnss", np.asarray(self._ns(t), dtype=np.int64),
                            tree["lat_rad"].astype(float), tree["lon_rad"].astype(float), tree["h_m"].astype(float),
                            _field(block, "horizontal_sigma_m", len(t)), _field(block, "vertical_sigma_m", len(t)),
                            COVARIANCE_DIAGONAL_KNOWN if _field(block, "horizontal_sigma_m", len(t)) is not None
                            and _field(block, "vertical_sigma_m", len(t)) is not None else COVARIANCE_UNKNOWN,
                            valid.astype(bool) if valid is not None and valid.ndim == 1 else None)
            self._write_tree("/sensors/gnss/raw", tree, t, title, desc, meta)
        else:
            self._write_tree(f"/sensors/{name}", tree, t, title, desc, meta)

    # ---- estimates ---------------------------------------------------------------------------
    def estimate(self, est: Any, errors: Mapping[str, Any] | None = None) -> None:
        """Record an estimate (one instant, or a block with ``t_s`` of shape (n,)).

        One schema per topic, whatever the strategy or its phase (null where not estimated):
        ``/estimate/attitude`` (:data:`ATTITUDE_SCHEMA`) gets roll, pitch, heading [0, 360), their one- and
        three-sigma in degrees (from ``roll_rad``, ``pitch_rad``, ``heading_rad``, ``*_sigma_rad``, or from
        ``C_nb``) and the errors of ``errors`` (``heading_error_deg`` ...); ``/estimate/state``
        (:data:`ESTIMATE_STATE_SCHEMA`) every field of ``est`` unconverted (the strategy's own under
        ``extra``); ``/estimate/fix`` when it has lat/lon/h (with its ``position_sigma_m`` as covariance);
        ``/estimate/pose`` and ``/estimate/transform`` always: the estimated attitude (heading 0 when the
        strategy gives none, e.g. ``level``) at the estimated position, else at the latest true position
        (static strategies estimate no position), else at the origin.
        """
        self._check_open()
        tree, t, _meta = _block_tree(est, scalars_as_rows=True)
        n = len(t)
        if n == 0:
            return
        nan = np.full(n, np.nan)
        C = tree.get("C_nb")
        if C is not None and C.shape[1:] != (3, 3):
            C = None
        angles = {a: tree.get(f"{a}_rad") for a in ("roll", "pitch", "heading")}
        if any(v is None for v in angles.values()) and C is not None:
            from_C = dict(zip(("roll", "pitch", "heading"), dcm_to_euler(C.astype(float)), strict=True))
            angles = {a: from_C[a] if v is None else v for a, v in angles.items()}
        rad = {a: nan if v is None else np.asarray(v, dtype=float).reshape(n) for a, v in angles.items()}
        att: dict[str, NDArray] = {"t_s": t}
        for a in ("roll", "pitch", "heading"):
            d = np.degrees(rad[a])
            att[f"{a}_deg"] = heading_deg_0_360(d) if a == "heading" else d
            sig = tree.get(f"{a}_sigma_rad")
            sd = nan if sig is None else np.degrees(np.asarray(sig, dtype=float).reshape(n))
            att[f"{a}_sigma_deg"], att[f"{a}_3sigma_deg"] = sd, 3.0 * sd
        for k in ATTITUDE_FIELDS:
            if k in att:
                continue
            v = (errors or {}).get(k)
            att[k] = nan if v is None else _rows(np.asarray(v, dtype=float), n, f"errors[{k!r}]").astype(float)
        att = {k: np.asarray(att[k], dtype=float) for k in ATTITUDE_FIELDS}
        layout = self._fixed_layout(TOPIC_ATTITUDE, att, ATTITUDE_SCHEMA)
        cid = self._fixed_channel(TOPIC_ATTITUDE, "alignlab.AttitudeEstimate", ATTITUDE_SCHEMA)
        ns_list = self._ns(t)
        self._write(cid, ns_list, layout.encode(att, n))
        cid = self._fixed_channel(TOPIC_ESTIMATE_STATE, "alignlab.EstimateState", ESTIMATE_STATE_SCHEMA)
        self._write(cid, ns_list, [json.dumps(jsonable(_state_row(tree, C, i)), separators=(",", ":"),
                                              allow_nan=False).encode() for i in range(n)])
        ns = np.asarray(ns_list, dtype=np.int64)
        lat, lon, h = tree.get("lat_rad"), tree.get("lon_rad"), tree.get("h_m")
        geo = lat is not None and lon is not None and h is not None and lat.ndim == lon.ndim == h.ndim == 1
        if geo:
            psig = tree.get("position_sigma_m")
            psig = None if psig is None else np.asarray(psig, dtype=float).reshape(n)
            self._write_fix(TOPIC_ESTIMATE_FIX, ESTIMATE_BODY_FRAME, ns, lat.astype(float), lon.astype(float),
                            h.astype(float), psig, psig, COVARIANCE_DIAGONAL_KNOWN, sigma_optional=True)
        if C is None:
            C = euler_to_dcm(rad["roll"], rad["pitch"], np.where(np.isfinite(rad["heading"]), rad["heading"], 0.0))
        pos = tree.get("pos_w")
        if (pos is None or pos.shape[1:] != (3,)) and geo and self._origin is not None:
            pos = _geodetic_to_nwu(lat.astype(float), lon.astype(float), h.astype(float), self._origin)
        if pos is None or pos.shape[1:] != (3,):
            pos = np.tile(self._truth_pos if self._truth_pos is not None else np.zeros(3), (n, 1))
        pos = pos.astype(float)
        if not np.isfinite(pos).all() and self._truth_pos is not None:  # a filter not yet positioned
            pos = np.where(np.isfinite(pos), pos, self._truth_pos[None, :])
        self._write_pose(TOPIC_ESTIMATE_POSE, TOPIC_ESTIMATE_TRANSFORM, ESTIMATE_BODY_FRAME, ns, pos,
                         dcm_to_quat(C.astype(float)))

    def innovations(self, items: Any) -> None:
        """Record filter innovations (:class:`~alignlab.estimator.nav.filter.Innovation`-like rows: ``t_s``,
        ``kind``, ``z``, ``sigma``, ``nis``, ``accepted``) on ``/estimate/innovations/<kind>`` (one topic per
        aid, ``-`` written ``_``; :data:`INNOVATION_SCHEMA`), each kind in time order."""
        self._check_open()
        by_kind: dict[str, list] = {}
        for it in items:
            by_kind.setdefault(str(it.kind), []).append(it)
        for kind, rows in by_kind.items():
            rows.sort(key=lambda r: float(r.t_s))
            topic = f"{TOPIC_INNOVATIONS}/{kind.replace('-', '_')}"
            cid = self._fixed_channel(topic, "alignlab.Innovation", INNOVATION_SCHEMA)
            payloads = []
            for r in rows:
                z = np.asarray(r.z, dtype=float).reshape(-1)
                sg = np.asarray(r.sigma, dtype=float).reshape(-1)
                with np.errstate(divide="ignore", invalid="ignore"):
                    zn = np.where(sg > 0, z / sg, np.nan)
                nis = float(r.nis)
                payloads.append(json.dumps({
                    "t_s": float(r.t_s), "kind": kind, "unit": INNOVATION_UNITS.get(kind, ""),
                    "z": _finite_list(z), "sigma": _finite_list(sg), "sigma3": _finite_list(3.0 * sg),
                    "normalized": _finite_list(zn), "nis": nis if math.isfinite(nis) else None,
                    "accepted": bool(r.accepted)}, separators=(",", ":"), allow_nan=False).encode())
            self._write(cid, self._ns(np.array([float(r.t_s) for r in rows])), payloads)

    def _fixed_layout(self, topic: str, tree: dict, schema: dict) -> _Layout:
        entry = self._layouts.get((topic, "fixed"))
        if entry is None:
            entry = self._layouts[(topic, "fixed")] = (0, _Layout(tree, schema["title"], schema["description"]))
        return entry[1]

    # ---- frames ------------------------------------------------------------------------------
    def frames(self, sites: Mapping[str, Any] | None = None, t_s: float = 0.0) -> None:
        """Write the static part of the transform tree on ``/frames`` (``foxglove.FrameTransform``, at ``t_s``):
        ``world`` (ENU, the root) -> ``nwu`` (+90 deg about Up), ``base_link`` -> ``imu`` (the IMU site itself),
        and ``base_link`` -> each sensor site of ``sites`` (name -> lever arm from the IMU, body FLU, m; the
        GNSS fixes' frame ``gnss`` among them).  The moving part is ``/truth/transform`` (``nwu`` ->
        ``base_link``) and ``/estimate/transform`` (``nwu`` -> ``base_link_estimate``)."""
        self._check_open()
        c = math.sqrt(0.5)
        rows = [(ROOT_FRAME, WORLD_FRAME, (0.0, 0.0, 0.0), (0.0, 0.0, c, c)),
                (BODY_FRAME, IMU_FRAME, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))]
        for name, arm in (sites or {}).items():
            if name in (IMU_FRAME, BODY_FRAME, WORLD_FRAME, ROOT_FRAME):
                continue
            a = np.asarray(arm, dtype=float).reshape(3)
            rows.append((BODY_FRAME, str(name), tuple(a.tolist()), (0.0, 0.0, 0.0, 1.0)))
        t_ns = self._ns(np.array([float(t_s)]))[0]
        sec, nsec = divmod(t_ns, _NS)
        cid = self._fixed_channel(TOPIC_FRAMES, "foxglove.FrameTransform", FOXGLOVE_SCHEMAS["foxglove.FrameTransform"])
        msgs = [json.dumps({"timestamp": {"sec": sec, "nsec": nsec}, "parent_frame_id": parent,
                            "child_frame_id": child, "translation": dict(zip("xyz", tr, strict=True)),
                            "rotation": dict(zip("xyzw", q, strict=True))}, separators=(",", ":")).encode()
                for parent, child, tr, q in rows]
        self._write(cid, [t_ns] * len(msgs), msgs)

    # ---- events and result ---------------------------------------------------------------------
    def event(self, t_s: float, kind: str, text: str, **fields: Any) -> None:
        """Record an event at simulated time ``t_s`` (s); ``fields`` must be JSON-able (numpy is fine)."""
        self._check_open()
        t = float(t_s)
        msg = json.dumps({"t_s": t, "kind": str(kind), "text": str(text), "fields": jsonable(fields)},
                         separators=(",", ":"), allow_nan=False)
        cid = self._fixed_channel(TOPIC_EVENTS, "alignlab.Event", EVENT_SCHEMA)
        self._write(cid, self._ns(np.array([t])), [msg.encode()])

    def result(self, result: Mapping[str, Any]) -> None:
        """Record the final run JSON: ``/score/result`` and metadata ``alignlab.result``."""
        self._check_open()
        text = canonical_json(result)
        cid = self._fixed_channel(TOPIC_RESULT, "alignlab.Result", RESULT_SCHEMA)
        self._write(cid, [self._last_ns], [text.encode()])
        self._writer.add_metadata(META_RESULT, {"json": text})


# --------------------------------------------------------------------------------------------


def _ns(t_s: NDArray) -> list[int]:
    t = np.asarray(t_s, dtype=float)
    if len(t) > 1 and np.any(np.diff(t) < 0):
        raise ValueError("message times must be non-decreasing within a block")
    if len(t) and (t[0] < 0 or not np.isfinite(t).all()):
        raise ValueError(f"message times must be finite and >= 0 s, got {t[0]!r}...")
    return np.round(t * 1e9).astype(np.int64).tolist()


def _finite_list(a: NDArray) -> list:
    """``a`` as a JSON list, non-finite values as None (JSON has no NaN)."""
    return [float(x) if math.isfinite(x) else None for x in a.tolist()]


def _state_row(tree: dict, C: NDArray | None, i: int) -> dict:
    """Row ``i`` of an estimate's tree as the ``/estimate/state`` object (:data:`ESTIMATE_STATE_SCHEMA`)."""
    def val(a: Any) -> Any:
        return a[i].tolist() if isinstance(a, np.ndarray) else {k: val(v) for k, v in a.items()}

    row: dict[str, Any] = {}
    for k in ESTIMATE_STATE_SCHEMA["required"]:
        v = tree.get(k)
        if k == "C_nb":
            row[k] = None if C is None else C[i].tolist()
        elif k == "warnings":
            row[k] = [] if v is None else [str(x) for x in np.atleast_1d(v[i]).tolist()]
        elif k == "extra":
            row[k] = {} if not isinstance(v, dict) else val(v)
        elif k == "v_n":
            row[k] = None if v is None or v.shape[1:] != (3,) else v[i].tolist()
        elif k == "valid":
            row[k] = None if v is None else bool(v[i])
        else:
            row[k] = None if v is None else float(v[i])
    return row


def _rows(arr: NDArray, n: int, what: str) -> NDArray:
    """``arr`` as per-row values: shape (n, ...) as is, a scalar repeated, one value for n = 1."""
    if arr.ndim == 0:
        return np.full(n, arr.item())
    if arr.shape[0] == n:
        return arr
    if n == 1:
        return arr[None, ...]
    raise ValueError(f"{what}: expected {n} rows, got shape {arr.shape}")


def _field(block: Any, name: str, n: int) -> NDArray | None:
    v = _fields_of(block).get(name)
    if v is None:
        return None
    a = np.asarray(v, dtype=float)
    return np.broadcast_to(a, (n,)) if a.ndim == 0 else a.reshape(n)


def _block_tree(block: Any, scalars_as_rows: bool = False) -> tuple[dict, NDArray, dict]:
    """(tree of per-row arrays, t_s (n,), channel metadata of the scalar fields)."""
    fields = _fields_of(block)
    if "t_s" not in fields:
        raise ValueError(f"cannot record a {type(block).__name__} without a t_s field")
    t_raw = np.asarray(fields["t_s"], dtype=float)
    single = t_raw.ndim == 0
    t = t_raw.reshape(-1)
    n = len(t)
    tree: dict = {}
    meta: dict[str, str] = {}
    per_block = set()
    if dataclasses.is_dataclass(block) and not isinstance(block, type):
        per_block = {f.name for f in dataclasses.fields(block) if f.metadata.get("per_block")}

    def convert(d: Mapping, out: dict) -> None:
        for k, v in d.items():
            if v is None:
                continue
            if k in per_block and not scalars_as_rows:
                # one value for the whole block (a lever arm): JSON in the channel metadata
                meta[str(k)] = json.dumps(np.asarray(v, dtype=float).tolist())
                continue
            if isinstance(v, Mapping):
                sub: dict = {}
                convert(v, sub)
                if sub:
                    out[k] = sub
                continue
            a = np.asarray(v)
            if a.dtype.kind not in "fiubUSO" or (a.dtype.kind == "O" and a.ndim and not isinstance(a.flat[0], str)):
                continue
            if single:
                out[k] = a[None, ...]
            elif a.ndim >= 1 and a.shape[0] == n:
                out[k] = a
            elif a.ndim == 0 and not scalars_as_rows:
                meta[str(k)] = str(a.item())
            elif a.ndim == 0:
                out[k] = np.full(n, a.item()) if a.dtype.kind != "U" else np.array([a.item()] * n)

    convert(fields, tree)
    tree["t_s"] = t
    tree = {"t_s": t, **{k: v for k, v in tree.items() if k != "t_s"}}
    return tree, t, meta


def _geodetic_to_nwu(lat: NDArray, lon: NDArray, h: NDArray, origin: tuple[float, float, float]) -> NDArray:
    lat0, lon0, h0 = origin
    R_N, R_E = radii(lat0)
    return np.stack([(lat - lat0) * (R_N + h0), -(lon - lon0) * (R_E + h0) * np.cos(lat0), h - h0], axis=-1)
