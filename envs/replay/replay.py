"""``alignlab replay``: run a registered alignment strategy on recorded IMU data.

:func:`replay` takes a :class:`~alignlab.envs.replay.readers.Recording` (read by
:func:`~alignlab.envs.replay.readers.read_recording`: PSINS, CSV, alignlab MCAP), maps its body
axes to FLU, cuts the window and feeds the strategy exactly as :class:`alignlab.envs.run.runner.Run`
feeds it, through the same :class:`~alignlab.envs.run.feed.Feed`: consecutive blocks of about 1 s
of increments (``ImuBlock``) with the recorded aiding data of the same window, ``process`` then
``estimate()`` after each.  The output has the shape of ``run --json`` without truth errors
(DESIGN.md ``replay --json``).
"""

from __future__ import annotations

import hashlib
import math
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import tomli_w
from numpy.typing import NDArray

from alignlab.envs.records.writer import RunRecorder, jsonable
from alignlab.envs.replay.readers import Recording, axes_letters, axes_matrix
from alignlab.envs.run.feed import Feed, timeline_keys
from alignlab.envs.run.score import ANGLES, deg_or_none, time_to_sigma_fields, verdict_fields
from alignlab.envs.scenario.context import imu_error_model
from alignlab.envs.scenario.schema import strategy_options
from alignlab.estimator.alignment.strategies import AlignmentContext, get_strategy
from alignlab.models.errors import ConfigError
from alignlab.models.sensors.catalog import GRADES
from alignlab.models.sensors.imu import ImuBlock
from alignlab.models.sensors.imu_config import imu_spec_from_dict
from alignlab.models.units import heading_deg_0_360

#: default strategy for files that do not name one (psins, csv)
DEFAULT_STRATEGY = "inertial-frame"
#: default IMU grade (for the sigmas) of files that do not name one
DEFAULT_GRADE = "navigation"
#: strategies that run without a latitude (normal gravity at 45 deg is then used for their sigma)
_NO_SITE_NEEDED = frozenset({"level"})

# --------------------------------------------------------------------------------------------
# the replay


def _select_window(rec: Recording, window_s: tuple[float, float] | None) -> NDArray:
    """Indices of the samples whose interval lies in the window (s from the start of the recording)."""
    dur = rec.duration_s
    if window_s is None:
        return np.arange(len(rec.t_s))
    a, b = (float(x) for x in window_s)
    if not (math.isfinite(a) and math.isfinite(b)) or a < 0 or b <= a:
        raise ConfigError(f"--window-s {a:g} {b:g}: need 0 <= START < END", "--window-s")
    half = 0.5 / rec.rate_hz
    if b > dur + half:
        raise ConfigError(f"--window-s {a:g} {b:g} is outside the data: {rec.path} spans 0 to {dur:.3f} s",
                          "--window-s")
    mid = rec.t_s - rec.t_begin_s - half
    idx = np.flatnonzero((mid > a) & (mid < b))
    if len(idx) < 2:
        raise ConfigError(f"--window-s {a:g} {b:g} holds fewer than 2 samples", "--window-s")
    return idx


def _context(rec: Recording, method: str, lat_deg, lon_deg, height_m, grade: str | None, options: dict,
             prefix: str = "strategy"):
    """(strategy class, its checked AlignmentContext, the site used, the IMU grade used) of a replay."""
    try:
        cls = get_strategy(method)
    except ConfigError as e:
        raise ConfigError(f"--strategy: unknown {method!r}; allowed: {str(e).rsplit('allowed: ', 1)[-1]}",
                          "--strategy") from None
    options = strategy_options(method, dict(options or {}), prefix)
    if getattr(cls, "name", method) == "free-inertial":
        raise ConfigError("--strategy: 'free-inertial' starts from the true initial state, which a recording "
                          "does not have", "--strategy")
    lat = rec.lat_deg if lat_deg is None else lat_deg
    lon = rec.lon_deg if lon_deg is None else lon_deg
    h = rec.height_m if height_m is None else height_m
    site_source = "file" if lat_deg is None else "command line"
    if lat is None:
        if method not in _NO_SITE_NEEDED:
            raise ConfigError(f"--lat-deg: strategy {method!r} needs the latitude and {rec.path} gives none; "
                              f"pass --lat-deg", "--lat-deg")
        lat, site_source = 45.0, "none (level: normal gravity at 45 deg for the sigma)"
    if not -90.0 <= float(lat) <= 90.0:
        raise ConfigError(f"--lat-deg must be in [-90, 90], got {lat!r}", "--lat-deg")
    if grade is not None:
        if grade not in GRADES:
            raise ConfigError(f"--grade: unknown {grade!r}; allowed: {', '.join(GRADES)}", "--grade")
        table = {"grade": grade, "rate_hz": rec.rate_hz}
    elif rec.imu_table is not None:
        table = rec.imu_table
    else:
        table = {"grade": rec.grade or DEFAULT_GRADE, "rate_hz": rec.rate_hz}
    spec = imu_spec_from_dict(table, key="imu")
    ctx = AlignmentContext(
        lat_rad=math.radians(float(lat)), lon_rad=math.radians(float(lon or 0.0)), h_m=float(h or 0.0),
        imu_rate_hz=rec.rate_hz, imu_errors=imu_error_model(spec), options=options,
        initial_state=None, sensors=frozenset(rec.aids), manoeuvres=rec.manoeuvres)
    try:
        cls.check(ctx)
    except ConfigError as e:
        key = {"site.lat_deg": "--lat-deg"}.get(e.key or "", "--strategy")
        raise ConfigError(f"{key}: {e}", key) from None
    site = {"lat_deg": float(lat), "lon_deg": None if lon is None else float(lon),
            "height_m": None if h is None else float(h), "source": site_source}
    return cls, ctx, site, spec.grade


def _aid_block(aid: dict, lo: float, hi: float) -> Any:
    f = aid["fields"]
    t = f["t_s"]
    sel = (t > lo) & (t <= hi)
    return SimpleNamespace(**aid["scalars"], **{k: v[sel] for k, v in f.items()})


def _samples_in(aid: dict, lo: float, hi: float) -> int:
    """The samples of a recorded aid in the processed window ``(lo, hi]`` (s)."""
    t = np.asarray(aid["fields"]["t_s"], dtype=float)
    return int(np.count_nonzero((t > lo) & (t <= hi)))


def _angles(est: Any) -> dict[str, float | None]:
    """A replay's row: each angle (heading in [0, 360)) and its sigma, deg; None where not estimated."""
    row: dict[str, float | None] = {}
    for k in ANGLES:
        v = deg_or_none(getattr(est, f"{k}_rad"))
        row[f"{k}_deg"] = heading_deg_0_360(v) if k == "heading" and v is not None else v
        row[f"{k}_sigma_deg"] = deg_or_none(getattr(est, f"{k}_sigma_rad"))
    return row


def replay(rec: Recording, strategy: str | None = None, *, lat_deg: float | None = None,
           lon_deg: float | None = None, height_m: float | None = None, window_s: tuple[float, float] | None = None,
           axes: str | None = None, grade: str | None = None, options: dict | None = None,
           log_path: str | Path | None = None) -> dict:
    """Run a registered strategy on a recording, fed as the runner feeds it.

    Parameters
    ----------
    rec : the recording (file axes)
    strategy : registered strategy name; default the recorded one (mcap) or :data:`DEFAULT_STRATEGY`
    lat_deg, lon_deg, height_m : site, overriding the file's
    window_s : (start, end) s from the start of the recording; default all of it
    axes : the file's body axes (``axes_matrix``); default the reader's
    grade : IMU catalog grade for the sigmas; default the file's, else :data:`DEFAULT_GRADE`
    options : the strategy's options (``[strategy]`` keys); default the recorded ones when the
        strategy is the recorded one
    log_path : record the replay to this MCAP file

    Returns
    -------
    dict : ``{"scenario", "seed", "method", "source", "format", "axes", "site", "imu", "final",
        "timeline", ...}`` (DESIGN.md ``replay --json``); angles in degrees.
    """
    method = strategy or rec.method or DEFAULT_STRATEGY
    # an error in the options names where they came from: the command line, or the log's [strategy]
    prefix = "--option" if options is not None else "strategy"
    if options is None:
        options = dict(rec.options) if method == rec.method else {}
    letters = axes_letters(axes if axes is not None else rec.axes)
    M = axes_matrix(letters)
    idx = _select_window(rec, window_s)
    cls, ctx, site, grade_used = _context(rec, method, lat_deg, lon_deg, height_m, grade, options, prefix)
    t = rec.t_s[idx]
    ident = np.array_equal(M, np.eye(3))
    dth = rec.dtheta[idx] if ident else rec.dtheta[idx] @ M.T
    dv = rec.dv[idx] if ident else rec.dv[idx] @ M.T
    strat = cls(ctx)
    n_blk = max(1, int(round(rec.block_s * rec.rate_hz)))
    recorder = _open_log(log_path, rec, method, options, site, grade_used, letters, t, window_s) if log_path else None
    feed = Feed(strat, timeline_keys("_deg"), recorder)
    t_prev = float(rec.t_s[idx[0] - 1]) if idx[0] > 0 else rec.t_begin_s
    try:
        for i0 in range(0, len(t), n_blk):
            block = ImuBlock(t[i0:i0 + n_blk], dth[i0:i0 + n_blk], dv[i0:i0 + n_blk])
            t_end = float(block.t_s[-1])
            aids = {name: _aid_block(a, t_prev, t_end) for name, a in rec.aids.items()}
            try:
                feed.step(block, aids, t_end, _angles)
            except AttributeError as e:
                if not aids:
                    raise
                raise ConfigError(f"{rec.path}: the recorded {', '.join(aids)} data lack a field that {method!r} "
                                  f"needs ({e})", "--strategy") from None
            t_prev = t_end
        tl = feed.timeline
        final = dict(feed.row)
        final["t_s"] = float(t[-1])
        final.update(time_to_sigma_fields(tl))
        final.update(verdict_fields(feed.estimate))
        imu = {"rate_hz": rec.rate_hz, "samples": int(len(t)), "grade": grade_used,
               "window_s": [float(t[0] - 1.0 / rec.rate_hz - rec.t_begin_s), float(t[-1] - rec.t_begin_s)]}
        lo = float(rec.t_s[idx[0] - 1]) if idx[0] > 0 else rec.t_begin_s
        sensors = {"imu": imu, **{name: {"samples": _samples_in(a, lo, float(t[-1]))} for name, a in rec.aids.items()}}
        # the keys of a run's JSON: ``run`` (a replay is one run, index 0) and ``sensors``; ``imu`` is kept as an
        # alias of ``sensors.imu`` (the same object: older readers of replay --json used it; README "replay --json")
        res = {
            "scenario": rec.scenario_name or Path(rec.path).stem, "seed": rec.seed, "run": 0, "method": method,
            "source": rec.path, "format": rec.format, "axes": letters, "site": site,
            "sensors": sensors, "imu": imu, "final": final, "timeline": tl,
        }
        if rec.header_attitude is not None:
            h = dict(rec.header_attitude)
            if final["heading_deg"] is not None:
                h["heading_minus_header_deg"] = float((final["heading_deg"] - h["heading_deg"] + 180.0) % 360.0 - 180.0)
            res["header_attitude"] = h
        if rec.recorded_final is not None:
            res["recorded_final"] = rec.recorded_final
        if rec.ignored_columns:
            res["ignored_columns"] = rec.ignored_columns
        if rec.warnings:
            res["warnings"] = list(rec.warnings)
        if recorder is not None:
            recorder.result(res)
    except BaseException as e:
        if recorder is not None:
            recorder.close(e)
        raise
    if recorder is not None:
        recorder.close()
    return res


def _open_log(path, rec: Recording, method, options, site, grade, axes, t, window_s):
    """A RunRecorder whose scenario attachment describes the replay ([site], [imu], [strategy], [replay])."""
    try:
        ver = version("alignlab")
    except PackageNotFoundError:  # not installed (source tree on PYTHONPATH)
        ver = "unknown"
    src = Path(rec.path)
    sha = hashlib.sha256(src.read_bytes()).hexdigest() if src.is_file() else ""
    doc = {
        "name": f"replay-{src.stem}",
        "description": f"alignlab replay of {src.name} ({rec.format}) through {method}",
        "duration_s": float(t[-1] - t[0]) + 1.0 / rec.rate_hz, "seed": 0,
        "site": {k: v for k, v in site.items() if k != "source" and v is not None},
        "imu": {"grade": grade, "rate_hz": rec.rate_hz},
        "strategy": {"method": method, **jsonable(options)},
        "replay": {"source": str(src), "sha256": sha, "format": rec.format, "axes": axes,
                   **({"window_s": [float(x) for x in window_s]} if window_s else {})},
    }
    return RunRecorder(path, scenario_toml=tomli_w.dumps(doc), scenario_name=doc["name"], seed=0, version=ver)


