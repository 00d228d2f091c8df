"""Summarising, plotting, repairing and comparing alignlab MCAP logs (``alignlab review``, ``alignlab rerun``).

Every function takes paths or :class:`~alignlab.envs.records.reader.LogContents` and returns
results (dicts, text, written files); bad input raises
:class:`~alignlab.envs.records.reader.ReviewError` (one line for the user).  A damaged log is
still summarised (its ``recovery`` says how far it reads); another tool's MCAP is
summarised (topics, counts, duration) and marked ``"alignlab": false``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
from mcap.writer import CompressionType, Writer
from numpy.typing import NDArray

from alignlab.envs.records import writer as rec
from alignlab.envs.records.reader import LogContents, ReviewError, read_log
from alignlab.envs.run.score import SIGMA_LEVELS_DEG, time_to_sigma

_NS = 1e9

# summary


def summarize_contents(c: LogContents) -> dict:
    """The review --json entry of one log read by :func:`read_log`."""
    start, end = c.start_ns, c.end_ns
    out: dict[str, Any] = {
        "path": str(c.path),
        "alignlab": c.is_alignlab,
        "size_bytes": c.size_bytes,
        "library": c.library,
        "topics": c.topics(),
        "message_count": len(c.records),
        "start_s": start / _NS if start is not None else None,
        "end_s": end / _NS if end is not None else None,
        "duration_s": c.duration_s,
        "bytes_per_sim_s": c.size_bytes / c.duration_s if c.duration_s > 0 else None,
        "recovery": c.recovery.as_dict() if c.recovery else None,
    }
    if not c.is_alignlab:
        return out
    meta = c.metadata[rec.META_RUN]
    status = c.metadata.get(rec.META_STATUS, {})
    out["alignlab_version"] = meta.get("version")
    out["scenario"] = {"name": meta.get("scenario_name"), "seed": _int_or_none(meta.get("seed")),
                       "modified": c.scenario_modified}
    out["imu_decimation"] = _int_or_none(meta.get("imu_decimation"))
    out["status"] = status.get("status", "incomplete")
    if "error" in status:
        out["error"] = status["error"]
    att = _attitude(c)
    result = c.result
    if result is not None and isinstance(result.get("final"), dict):
        out["final"] = result["final"]
        out["final_source"] = "result"
    elif att is not None and len(att["t_s"]):
        out["final"] = {k: _num(v[-1]) for k, v in att.items()
                        if k != "t_s" and (k.endswith("_error_deg") or k.endswith("_sigma_deg")
                                           or k.endswith("_error_mps") or k.endswith("_error_m"))}
        out["final_source"] = "last estimate"
    else:
        out["final"] = None
        out["final_source"] = None
    out["time_to_accuracy"] = _time_to_accuracy(att)
    res = result if isinstance(result, dict) else {}
    f = out["final"] or {}
    out["method"] = res.get("method")
    out["verdict"] = {"valid": f.get("valid"), "warnings": list(f.get("warnings") or [])} if "valid" in f else None
    out["expect_failures"] = list((res.get("expect") or {}).get("failures") or [])
    out["normalized_error"] = normalized_errors(f)
    out["beyond_3sigma"] = [a for a, z in out["normalized_error"].items() if z is not None and abs(z) > 3.0]
    out["innovations"] = innovation_summary(c)
    return out


def innovation_summary(c: LogContents) -> dict[str, dict]:
    """Per aid (``/estimate/innovations/<kind>``) the filter's innovations: ``count``, ``accepted``, ``unit``,
    ``normalized_rms`` (per component, RMS of z / sigma over the accepted ones: about 1 for a consistent
    filter), ``beyond_3sigma_fraction`` (accepted components with |z| > 3 sigma), ``nis_mean`` and ``dof`` (the
    mean NIS of the gated ones and its expectation, the number of components)."""
    out: dict[str, dict] = {}
    for topic in sorted(t for t in c.by_topic() if t.startswith(rec.TOPIC_INNOVATIONS + "/")):
        msgs = c.messages(topic)
        if not msgs:
            continue
        kind = str(msgs[0].get("kind", topic.rsplit("/", 1)[1]))
        acc = [m for m in msgs if m.get("accepted")]
        zn = np.array([[np.nan if v is None else v for v in m["normalized"]] for m in acc], dtype=float) \
            if acc else np.zeros((0, len(msgs[0]["normalized"])))
        nis = np.array([m["nis"] for m in msgs if m.get("nis") is not None], dtype=float)
        with np.errstate(invalid="ignore"):
            rms = [_num(np.sqrt(np.nanmean(zn[:, i] ** 2))) if len(zn) else None for i in range(zn.shape[1])]
        finite = zn[np.isfinite(zn)]
        out[kind] = {"topic": topic, "unit": msgs[0].get("unit", ""), "count": len(msgs), "accepted": len(acc),
                     "normalized_rms": rms, "dof": int(zn.shape[1]),
                     "beyond_3sigma_fraction": float(np.mean(np.abs(finite) > 3.0)) if finite.size else None,
                     "nis_mean": float(np.mean(nis)) if nis.size else None}
    return out


def normalized_errors(final: dict) -> dict[str, float | None]:
    """Per angle the final error over its one-sigma (None without either): beyond +-3 the strategy's sigma
    does not cover its error."""
    out: dict[str, float | None] = {}
    for a in ("heading", "roll", "pitch"):
        e, s = final.get(f"{a}_error_deg"), final.get(f"{a}_sigma_deg")
        out[a] = None if e is None or not s else float(e) / float(s)
    return out


def _int_or_none(s: str | None) -> int | None:
    try:
        return int(s) if s is not None else None
    except ValueError:
        return None


def _num(x: Any) -> float | None:
    x = float(x)
    return x if np.isfinite(x) else None


def _attitude(c: LogContents) -> dict[str, NDArray] | None:
    if not c.by_topic().get(rec.TOPIC_ATTITUDE):
        return None
    return c.arrays(rec.TOPIC_ATTITUDE)


def _time_to_accuracy(att: dict[str, NDArray] | None) -> dict[str, float | None] | None:
    """The summary's ``time_to_accuracy``: :func:`~alignlab.envs.run.score.time_to_sigma` of the recorded
    heading sigmas, keys ``heading_sigma_below_1deg_s``, ``heading_sigma_below_0p1deg_s``; None without sigmas."""
    if att is None or "heading_sigma_deg" not in att:
        return None
    # a column of nulls only (a method without heading) comes back as objects
    s = np.array([np.nan if v is None else v for v in att["heading_sigma_deg"]], dtype=float)
    times = time_to_sigma(att["t_s"], s)
    return {f"heading_sigma_below_{lv:g}deg_s".replace(".", "p"): t for lv, t in zip(SIGMA_LEVELS_DEG, times, strict=True)}


def summarize(paths: list[str | Path]) -> dict:
    """The review --json object: ``{"logs": [one entry per path]}`` (raises ReviewError)."""
    return {"logs": [summarize_contents(read_log(p)) for p in paths]}


def damage_warnings(summary: dict) -> list[str]:
    """One sentence per damaged log of a :func:`summarize` object (what was recovered, up to when)."""
    out = []
    for s in summary["logs"]:
        r = s["recovery"]
        if r["damaged"]:
            out.append(f"{s['path']} is damaged ({r['reason']}); recovered {r['messages']} "
                       f"messages up to t = {_fmt_t(r['last_t_s'])} s")
    return out


def format_summary(summary: dict) -> str:
    """The human text of a :func:`summarize` object."""
    lines: list[str] = []
    for s in summary["logs"]:
        head = s["path"]
        if s["alignlab"]:
            sc = s["scenario"]
            head += (f"  (alignlab {s['alignlab_version']}, scenario {sc['name']!r} seed {sc['seed']}, "
                     f"{s['status']})")
        else:
            head += f"  (not an alignlab log: no alignlab metadata; written by {s['library'] or 'unknown'})"
        lines.append(head)
        rate = f", {s['bytes_per_sim_s'] / 1000:.1f} kB per simulated second" if s["bytes_per_sim_s"] else ""
        lines.append(f"  duration {s['duration_s']:.3f} s ({_fmt_t(s['start_s'])} to {_fmt_t(s['end_s'])} s), "
                     f"{s['message_count']} messages, {s['size_bytes'] / 1e6:.2f} MB{rate}")
        if s.get("error"):
            lines.append(f"  the run was aborted: {s['error']}")
        if s["alignlab"] and s["scenario"].get("modified"):
            lines.append("  WARNING: the stored scenario does not match its recorded hash (edited after the run)")
        lines.append("  topics:")
        w = max((len(t) for t in s["topics"]), default=0)
        for t, info in s["topics"].items():
            lines.append(f"    {t:<{w}}  {info['count']:>8}  {info['schema']}")
        if s["alignlab"]:
            f = s["final"]
            v = s.get("verdict")
            if s.get("method") or v:
                verdict = "" if v is None else ("  verdict valid" if v["valid"] else "  verdict INVALID")
                lines.append(f"  method {s.get('method') or 'n/a'}{verdict}")
                for w in (v or {}).get("warnings", []):
                    lines.append(f"    warning: {w}")
            for fail in s.get("expect_failures") or []:
                lines.append(f"    EXPECTATION FAILED: {fail}")
            if f:
                lines.append(f"  final ({s['final_source']}):")
                z = s.get("normalized_error") or {}
                for a in ("heading", "roll", "pitch"):
                    e, sg = f.get(f"{a}_error_deg"), f.get(f"{a}_sigma_deg")
                    if e is not None or sg is not None:
                        flag = ""
                        if z.get(a) is not None:
                            flag = f"   error/sigma {z[a]:+.2f}" + ("   BEYOND 3 SIGMA" if abs(z[a]) > 3 else "")
                        lines.append(f"    {a:<8} error {_fmt(e, '+.4f')} deg   sigma {_fmt(sg, '.4f')} deg{flag}")
                for k, unit in (("velocity_error_mps", "m/s"), ("position_error_m", "m")):
                    if f.get(k) is not None:
                        lines.append(f"    {k.rsplit('_', 1)[0].replace('_', ' ')} {_fmt(f[k], '.4f')} {unit}")
            else:
                lines.append("  final: no result recorded")
            inn = s.get("innovations") or {}
            if inn:
                lines.append("  innovations (accepted; z / predicted sigma, about 1 when the filter is consistent):")
                kw = max(len(k) for k in inn)
                for k, v in inn.items():
                    rms = " ".join(_fmt(x, "5.2f") for x in v["normalized_rms"])
                    lines.append(f"    {k:<{kw}}  {v['accepted']:>6} of {v['count']:<6} normalised RMS {rms}   "
                                 f"NIS mean {_fmt(v['nis_mean'], '.2f')} (expected {v['dof']})   "
                                 f"beyond 3 sigma {_fmt(None if v['beyond_3sigma_fraction'] is None else 100 * v['beyond_3sigma_fraction'], '.1f')}%")
            tta = s["time_to_accuracy"]
            lines.append("  time to accuracy: " + ("n/a (no heading sigma recorded)" if tta is None else ", ".join(
                f"heading sigma < {thr:g} deg " + (f"at {v:.2f} s" if v is not None else "never")
                for thr, v in zip(SIGMA_LEVELS_DEG, tta.values(), strict=True))))
        r = s["recovery"]
        if r and r["damaged"]:
            lines.append(f"  DAMAGED: {r['reason']}")
            lines.append(f"    recovered {r['messages']} messages from the first {r['bytes_read']} of "
                         f"{r['bytes_total']} bytes ({100 * r['fraction']:.1f}%), up to t = {_fmt_t(r['last_t_s'])} s;"
                         f" `alignlab review --repair` writes a clean copy")
    return "\n".join(lines)


def _fmt(x: float | None, spec: str) -> str:
    return "n/a" if x is None else format(x, spec)


def _fmt_t(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.3f}"


# --------------------------------------------------------------------------------------------
# plot


def plot(paths: list[str | Path], out_png: str | Path, normalized: bool = False, log_scale: bool = False) -> dict:
    """Heading, roll and pitch errors with +/-3 sigma envelopes against time, logs overlaid.

    ``normalized``: error / sigma instead, with the +-3 lines (logs of any scale compare);
    ``log_scale``: |error| and 3 sigma on a log axis (a small log beside a large one stays visible).

    Returns what was drawn: ``{"path", "axes": [{"title", "xlabel", "ylabel", "lines": [labels]}]}``.
    Raises ReviewError when a log has no attitude errors (no truth, or not an alignlab log).
    """
    logs = []
    for p in paths:
        c = read_log(p)
        att = _attitude(c)
        if att is None or not any(f"{a}_error_deg" in att for a in ("heading", "roll", "pitch")):
            raise ReviewError(f"{p}: no attitude errors to plot (no {rec.TOPIC_ATTITUDE} with *_error_deg fields)")
        logs.append((_label(Path(p), paths), att))

    # matplotlib only for the plot: its import costs about 1 s (python -X importtime), which no other review needs
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 9), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 1, sharex=True)
    colours = [f"C{i}" for i in range(10)]
    drawn = []
    for ax, a in zip(axes, ("heading", "roll", "pitch"), strict=True):
        lim = 0.0
        for i, (label, att) in enumerate(logs):
            t, e = att["t_s"], att.get(f"{a}_error_deg")
            s = att.get(f"{a}_sigma_deg")
            col = colours[i % len(colours)]
            tail = t >= t[0] + 0.1 * (t[-1] - t[0]) if len(t) else np.zeros(0, bool)
            if normalized:
                if e is not None and s is not None:
                    with np.errstate(divide="ignore", invalid="ignore"):
                        z = np.where(s > 0, e / s, np.nan)
                    ax.plot(t, z, color=col, lw=1.3, label=f"{label}: error / sigma")
                    lim = max(lim, _finite_max(np.abs(z[tail])))
                continue
            if e is not None:
                ax.plot(t, np.abs(e) if log_scale else e, color=col, lw=1.3,
                        label=f"{label}: |error|" if log_scale else f"{label}: error")
                lim = max(lim, _finite_max(np.abs(e[tail])))
            if s is not None:
                ax.plot(t, 3 * s, color=col, lw=1.0, ls="--", label=f"{label}: 3σ" if log_scale else f"{label}: ±3σ")
                if not log_scale:
                    ax.plot(t, -3 * s, color=col, lw=1.0, ls="--", label="_nolegend_")
                lim = max(lim, _finite_max(3 * s[tail]))
        if normalized:
            for y in (-3.0, 3.0):
                ax.axhline(y, color="C3", lw=1.0, ls="--", label="±3" if y > 0 else "_nolegend_")
            lim = max(lim, 3.0)
        if log_scale and not normalized:
            ax.set_yscale("log")
        elif lim > 0:
            ax.set_ylim(-1.15 * lim, 1.15 * lim)
        if not (log_scale and not normalized):
            ax.axhline(0.0, color="0.6", lw=0.6)
        if normalized:
            ax.set_title(f"{a.capitalize()} normalised error (error / sigma) and ±3")
            ax.set_ylabel(f"{a} error / sigma")
        else:
            ax.set_title(f"{a.capitalize()} error (estimate minus truth) and ±3σ envelope"
                         + (", log scale" if log_scale else ""))
            ax.set_ylabel(f"|{a} error| [deg]" if log_scale else f"{a} error [deg]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small", ncols=min(2, len(logs)))
        drawn.append({"title": ax.get_title(), "ylabel": ax.get_ylabel(),
                      "lines": [ln.get_label() for ln in ax.get_lines() if not ln.get_label().startswith("_")]})
    axes[-1].set_xlabel("time [s]")
    for d in drawn:
        d["xlabel"] = axes[-1].get_xlabel()
    fig.suptitle("Alignment convergence: " + ", ".join(lbl for lbl, _ in logs))
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    return {"path": str(out), "axes": drawn}


def plot_innovations(path: str | Path, out_png: str | Path) -> dict:
    """The filter's innovations of one log, one panel per aid: each component ``z[i]`` with its +-3 predicted
    sigma (``/estimate/innovations/<kind>``), refused ones marked with a cross.

    Returns ``{"path", "axes": [{"title", "ylabel", "lines"}]}``; raises ReviewError when the log has none
    (a static strategy, or a log written before innovations were recorded)."""
    c = read_log(path)
    inn = innovation_summary(c)
    if not inn:
        raise ReviewError(f"{path}: no filter innovations to plot (no {rec.TOPIC_INNOVATIONS}/<kind> topics; "
                          "the static strategies have no filter)")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 2.6 * len(inn) + 0.8), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(len(inn), 1, sharex=True))
    drawn = []
    for ax, (kind, info) in zip(axes, inn.items(), strict=True):
        a = c.arrays(info["topic"])
        t, z, sg, ok = a["t_s"], np.atleast_2d(a["z"].T).T, np.atleast_2d(a["sigma"].T).T, a["accepted"].astype(bool)
        for i in range(z.shape[1]):
            col = f"C{i}"
            ax.plot(t, z[:, i], color=col, lw=1.0, marker=".", ms=3, label=f"z[{i}]")
            ax.plot(t, 3 * sg[:, i], color=col, lw=0.9, ls="--", label=f"±3σ[{i}]")
            ax.plot(t, -3 * sg[:, i], color=col, lw=0.9, ls="--", label="_nolegend_")
            if (~ok).any():
                ax.plot(t[~ok], z[~ok, i], "x", color="C3", ms=6, label="refused" if i == 0 else "_nolegend_")
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_title(f"{kind} innovation (predicted minus measured) and ±3 predicted sigma")
        ax.set_ylabel(f"{kind} [{info['unit']}]" if info["unit"] else kind)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize="small", ncols=3)
        drawn.append({"title": ax.get_title(), "ylabel": ax.get_ylabel(),
                      "lines": [ln.get_label() for ln in ax.get_lines() if not ln.get_label().startswith("_")]})
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"Filter innovations: {Path(path).stem}")
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    return {"path": str(out), "axes": drawn}


def _finite_max(x: NDArray) -> float:
    x = x[np.isfinite(x)]
    return float(x.max()) if len(x) else 0.0


def _label(p: Path, paths: list) -> str:
    stems = [Path(q).stem for q in paths]
    return p.stem if stems.count(p.stem) == 1 else str(p)


# --------------------------------------------------------------------------------------------
# repair, rerun support


def write_contents(c: LogContents, out_path: str | Path, *, extra_metadata: dict[str, dict[str, str]] | None = None,
                   scenario_toml: str | None = None) -> int:
    """Write the records of ``c`` as a complete MCAP (atomically: temp file, then rename).

    ``scenario_toml`` replaces the stored scenario (the hash in ``alignlab`` is kept, so the
    copy is recognisably edited).  Returns the number of messages written.
    """
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    with open(tmp, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start(profile=c.profile, library=c.library or "alignlab review")
        for name in ([rec.META_RUN] if rec.META_RUN in c.metadata else []):
            w.add_metadata(name, c.metadata[name])
        for name, (mt, data) in c.attachments.items():
            if name == rec.SCENARIO_ATTACHMENT and scenario_toml is not None:
                data = scenario_toml.encode()
            w.add_attachment(0, 0, name, mt, data)
        sid_map = {0: 0}
        for sid, (name, enc, data) in c.schemas.items():
            sid_map[sid] = w.register_schema(name, enc, data)
        cid_map = {}
        for cid, (topic, sid, enc, meta) in c.channels.items():
            cid_map[cid] = w.register_channel(topic, enc, sid_map.get(sid, 0), meta)
        for m in c.records:
            w.add_message(cid_map[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)
        for name, md in c.metadata.items():
            if name != rec.META_RUN:
                w.add_metadata(name, md)
        for name, md in (extra_metadata or {}).items():
            w.add_metadata(name, md)
        w.finish()
    os.replace(tmp, out)
    return len(c.records)


def repair(path: str | Path, out_path: str | Path) -> dict:
    """Write a valid MCAP with every recovered message, metadata record and attachment."""
    if Path(out_path).resolve() == Path(path).resolve():
        raise ReviewError(f"{path}: --repair will not overwrite the log it reads; give another output path")
    c = read_log(path)
    r = c.recovery
    extra = {"alignlab.repair": {"source": Path(path).name, "reason": str(r.reason), "bytes_read": str(r.bytes_read),
                                 "bytes_total": str(r.bytes_total), "messages": str(r.messages)}}
    n = write_contents(c, out_path, extra_metadata=extra)
    check = read_log(out_path)
    if check.recovery.damaged or len(check.records) != n:
        raise ReviewError(f"{out_path}: the repaired copy does not read back ({check.recovery.reason})")
    return {"path": str(path), "out": str(out_path), "messages": n, "damaged": r.damaged, "reason": r.reason,
            "bytes_read": r.bytes_read, "bytes_total": r.bytes_total}


def repaired_path(path: str | Path) -> Path:
    p = Path(path)
    return p.with_name(p.stem + ".repaired" + (p.suffix or ".mcap"))


def scenario_from_log(path: str | Path) -> tuple[str, int, dict | None]:
    """(resolved scenario TOML, seed, recorded result or None) of an alignlab log.

    Raises ReviewError for a missing path, a non-MCAP file, another tool's MCAP, or a log
    without its scenario.
    """
    c = read_log(path)
    if not c.is_alignlab:
        raise ReviewError(f"{path}: not an alignlab log (no '{rec.META_RUN}' metadata record)")
    text = c.scenario_toml
    if text is None:
        raise ReviewError(f"{path}: the log holds no {rec.SCENARIO_ATTACHMENT} attachment")
    seed = _int_or_none(c.metadata[rec.META_RUN].get("seed"))
    if seed is None:
        raise ReviewError(f"{path}: the alignlab metadata has no valid seed")
    return text, seed, c.result


def compare_results(recorded: Any, new: Any, _path: str = "") -> list[str]:
    """Differences between a recorded result and a new one, after the canonical JSON form.

    Empty list = reproduced exactly.  Each entry: ``"final.heading_error_deg: 0.1 != 0.2"``.
    """
    a = json.loads(rec.canonical_json(recorded))
    b = json.loads(rec.canonical_json(new))
    return _diff(a, b, _path)


def _diff(a: Any, b: Any, path: str) -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in list(a) + [k for k in b if k not in a]:
            p = f"{path}.{k}" if path else k
            if k not in a:
                out.append(f"{p}: absent in the log, {_short(b[k])} now")
            elif k not in b:
                out.append(f"{p}: {_short(a[k])} in the log, absent now")
            else:
                out.extend(_diff(a[k], b[k], p))
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: {len(a)} items in the log, {len(b)} now"]
        out = []
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            out.extend(_diff(x, y, f"{path}[{i}]"))
        return out
    return [] if a == b and type(a) is type(b) else [f"{path}: {_short(a)} in the log, {_short(b)} now"]


def _short(x: Any) -> str:
    s = json.dumps(x)
    return s if len(s) <= 60 else s[:57] + "..."


def write_csv(paths: list[str | Path], out_csv: str | Path, frame: str = "nwu") -> dict:
    """The attitude timeline of each log as CSV (``log, t_s, <angle>_deg, <angle>_error_deg, <angle>_sigma_deg``
    ...; empty where a log has no such value; angles in ``frame``, ``alignlab.envs.run.frames``); ``{"path", "rows"}``.  Raises ReviewError when a log has no
    ``/estimate/attitude``."""
    import csv

    cols = ["t_s"] + [f"{a}{k}" for a in ("heading", "roll", "pitch") for k in ("_deg", "_error_deg", "_sigma_deg")]
    out = Path(out_csv)
    out.parent.mkdir(parents=True, exist_ok=True)
    n = 0
    with open(out, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["log", *cols])
        for p in paths:
            att = _attitude(read_log(p))
            if att is None:
                raise ReviewError(f"{p}: no {rec.TOPIC_ATTITUDE} to export")
            label = _label(Path(p), paths)
            if frame != "nwu":
                from alignlab.envs.run.frames import convert_record

                att = {k: np.asarray(v, dtype=float) for k, v in convert_record(
                    {k: [None if x is None else float(x) for x in v] for k, v in att.items()
                     if k in cols}, frame).items()}
            for i in range(len(att["t_s"])):
                row = [label]
                for c in cols:
                    v = att.get(c)
                    x = None if v is None else v[i]
                    row.append("" if x is None or not np.isfinite(float(x)) else repr(float(x)))
                w.writerow(row)
                n += 1
    return {"path": str(out), "rows": n}
