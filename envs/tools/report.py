"""``alignlab report INPUT... -o report.html``: one self-contained HTML page a person reads in a browser.

Inputs, recognised by their content:

* a run log (``alignlab run ... --log run.mcap``): scenario, method, verdict and warnings, the
  ``[expect]`` checks, heading / roll / pitch error with the +-3 sigma envelope against time, and the
  heading sigma against time with the paper's prediction for the case (``alignlab budget``, from the
  scenario the log holds);
* a run or Monte Carlo result (``alignlab run ... [--runs N] --json > mc.json``): for a Monte Carlo the
  statistics, histograms of the final errors, histograms of the normalised errors (error / sigma, with
  the standard normal density) and each draw's |error| against its 3 sigma;
* a suite result (``alignlab suite ... --json > suite.json``): the table of cases with pass / fail.

The plots are inline SVG drawn here (no script, no font, no network at view time): the page opens
offline, and any browser prints it.  Every plot is an ``<svg class="plot">``; the ``<body>`` says how
many (``data-plots``), which the browser test (tests/envs/test_report_browser.py) checks.
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from alignlab.models.errors import ConfigError

ANGLES = ("heading", "roll", "pitch")
_W, _H = 560, 260
_M = {"l": 62, "r": 14, "t": 28, "b": 40}
_BLUE, _RED, _GREEN, _GREY, _ORANGE = "#1f5fbf", "#c62828", "#2e7d32", "#777777", "#ef6c00"


# ------------------------------------------------------------------------------------------ plots


def _ticks(lo: float, hi: float, n: int = 5) -> list[float]:
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        return [lo]
    step = 10 ** math.floor(math.log10((hi - lo) / n))
    for m in (1, 2, 5, 10):
        if (hi - lo) / (step * m) <= n:
            step *= m
            break
    first = math.ceil(lo / step) * step
    return [first + k * step for k in range(int((hi - first) / step + 1e-9) + 1)]


def _fmt(v: float) -> str:
    if v == 0:
        return "0"
    a = abs(v)
    return f"{v:.0e}" if a < 1e-3 or a >= 1e5 else f"{v:.4g}"


class _Axes:
    """A plot frame: data-to-pixel mapping, axes, ticks, title and legend, as SVG text."""

    def __init__(self, x: Sequence[float], y: Sequence[float], title: str, xlabel: str, ylabel: str,
                 log_y: bool = False, kind: str = "lines"):
        xs = np.asarray([v for v in x if v is not None and math.isfinite(v)], dtype=float)
        ys = np.asarray([v for v in y if v is not None and math.isfinite(v) and (not log_y or v > 0)], dtype=float)
        self.log_y = log_y
        self.x0, self.x1 = (float(xs.min()), float(xs.max())) if len(xs) else (0.0, 1.0)
        if log_y:
            ys = np.log10(ys)
        self.y0, self.y1 = (float(ys.min()), float(ys.max())) if len(ys) else (0.0, 1.0)
        if self.x1 <= self.x0:
            self.x0, self.x1 = self.x0 - 0.5, self.x1 + 0.5
        if self.y1 <= self.y0:
            pad = abs(self.y0) * 0.1 or 0.5
            self.y0, self.y1 = self.y0 - pad, self.y1 + pad
        pad = 0.06 * (self.y1 - self.y0)
        self.y0, self.y1 = self.y0 - pad, self.y1 + pad
        self.parts: list[str] = []
        self.legend: list[tuple[str, str, str]] = []
        self.title, self.xlabel, self.ylabel, self.kind = title, xlabel, ylabel, kind

    def px(self, x: float) -> float:
        return _M["l"] + (x - self.x0) / (self.x1 - self.x0) * (_W - _M["l"] - _M["r"])

    def py(self, y: float) -> float:
        if self.log_y:
            y = math.log10(y) if y > 0 else self.y0
        return _H - _M["b"] - (y - self.y0) / (self.y1 - self.y0) * (_H - _M["t"] - _M["b"])

    def line(self, x: Sequence, y: Sequence, colour: str, label: str | None = None, dash: str = "",
             width: float = 1.6) -> None:
        runs, cur = [], []
        for a, b in zip(x, y, strict=True):
            ok = a is not None and b is not None and math.isfinite(a) and math.isfinite(b) and (not self.log_y or b > 0)
            if ok:
                cur.append(f"{self.px(a):.1f},{self.py(b):.1f}")
            elif cur:
                runs.append(cur)
                cur = []
        if cur:
            runs.append(cur)
        d = " ".join("M" + " L".join(r) for r in runs if r)
        if d:
            self.parts.append(f'<path d="{d}" fill="none" stroke="{colour}" stroke-width="{width}"'
                              + (f' stroke-dasharray="{dash}"' if dash else "") + ' class="series"/>')
        if label:
            self.legend.append((label, colour, dash))

    def band(self, x: Sequence, lo: Sequence, hi: Sequence, colour: str, label: str | None = None) -> None:
        pts = [(a, b, c) for a, b, c in zip(x, lo, hi, strict=True)
               if None not in (a, b, c) and all(math.isfinite(v) for v in (a, b, c))]
        if len(pts) < 2:
            return
        up = " L".join(f"{self.px(a):.1f},{self.py(c):.1f}" for a, _b, c in pts)
        down = " L".join(f"{self.px(a):.1f},{self.py(b):.1f}" for a, b, _c in reversed(pts))
        self.parts.append(f'<path d="M{up} L{down} Z" fill="{colour}" fill-opacity="0.18" stroke="none" '
                          'class="series"/>')
        if label:
            self.legend.append((label, colour, "band"))

    def bars(self, edges: Sequence[float], counts: Sequence[float], colour: str, label: str | None = None) -> None:
        for a, b, c in zip(edges[:-1], edges[1:], counts, strict=True):
            if c <= 0:
                continue
            x, y = self.px(a), self.py(c)
            w, h = max(self.px(b) - x - 1, 1), self.py(0 if not self.log_y else self.y0) - y
            self.parts.append(f'<rect x="{x:.1f}" y="{y:.1f}" width="{w:.1f}" height="{max(h, 0.5):.1f}" '
                              f'fill="{colour}" fill-opacity="0.75" class="series"/>')
        if label:
            self.legend.append((label, colour, ""))

    def points(self, x: Sequence, y: Sequence, colour: str, label: str | None = None) -> None:
        for a, b in zip(x, y, strict=True):
            if a is not None and b is not None and math.isfinite(a) and math.isfinite(b):
                self.parts.append(f'<circle cx="{self.px(a):.1f}" cy="{self.py(b):.1f}" r="3" fill="{colour}" '
                                  'class="series"/>')
        if label:
            self.legend.append((label, colour, ""))

    def svg(self) -> str:
        e = html.escape
        g = [f'<rect x="{_M["l"]}" y="{_M["t"]}" width="{_W - _M["l"] - _M["r"]}" '
             f'height="{_H - _M["t"] - _M["b"]}" fill="#ffffff" stroke="#999999"/>']
        for tx in _ticks(self.x0, self.x1):
            x = self.px(tx)
            g.append(f'<line x1="{x:.1f}" y1="{_H - _M["b"]}" x2="{x:.1f}" y2="{_M["t"]}" stroke="#eeeeee"/>'
                     f'<text x="{x:.1f}" y="{_H - _M["b"] + 14}" text-anchor="middle">{_fmt(tx)}</text>')
        if self.log_y:
            steps = (1, 2, 5) if self.y1 - self.y0 < 3 else (1,)
            yt = [m * 10.0**k for k in range(math.floor(self.y0), math.ceil(self.y1) + 1) for m in steps]
            if sum(self.y0 <= math.log10(v) <= self.y1 for v in yt) < 2:  # less than a decade: linear ticks
                yt = [v for v in _ticks(10.0**self.y0, 10.0**self.y1) if v > 0]
        else:
            yt = _ticks(self.y0, self.y1)
        for ty in yt:
            y = self.py(ty)
            if _M["t"] - 1 <= y <= _H - _M["b"] + 1:
                g.append(f'<line x1="{_M["l"]}" y1="{y:.1f}" x2="{_W - _M["r"]}" y2="{y:.1f}" stroke="#eeeeee"/>'
                         f'<text x="{_M["l"] - 5}" y="{y + 4:.1f}" text-anchor="end">{_fmt(ty)}</text>')
        g.append(f'<text x="{_W / 2}" y="16" text-anchor="middle" class="title">{e(self.title)}</text>')
        g.append(f'<text x="{(_W + _M["l"]) / 2}" y="{_H - 6}" text-anchor="middle">{e(self.xlabel)}</text>')
        g.append(f'<text x="14" y="{(_H - _M["b"] + _M["t"]) / 2}" text-anchor="middle" '
                 f'transform="rotate(-90 14 {(_H - _M["b"] + _M["t"]) / 2})">{e(self.ylabel)}</text>')
        for i, (label, colour, dash) in enumerate(self.legend):
            x, y = _W - _M["r"] - 150, _M["t"] + 14 + 15 * i
            mark = (f'<rect x="{x}" y="{y - 8}" width="18" height="9" fill="{colour}" fill-opacity="0.3"/>'
                    if dash == "band" else
                    f'<line x1="{x}" y1="{y - 4}" x2="{x + 18}" y2="{y - 4}" stroke="{colour}" stroke-width="2"'
                    + (f' stroke-dasharray="{dash}"' if dash else "") + "/>")
            g.append(mark + f'<text x="{x + 23}" y="{y}">{e(label)}</text>')
        return (f'<svg class="plot" data-kind="{self.kind}" width="{_W}" height="{_H}" viewBox="0 0 {_W} {_H}" '
                f'role="img" aria-label="{e(self.title)}">' + "".join(g) + "".join(self.parts) + "</svg>")


def error_plot(t: Sequence, err: Sequence, sig: Sequence, angle: str) -> str:
    """An angle's error against time with its +-3 sigma envelope (deg)."""
    three = [None if s is None else 3.0 * s for s in sig]
    lo = [None if s is None else -s for s in three]
    ys = [v for v in [*err, *three, *lo] if v is not None]
    ax = _Axes(t, ys or [0.0], f"{angle} error with \u00b13 sigma", "t (s)", "deg", kind="error")
    ax.band(t, lo, three, _RED, "\u00b13 sigma")
    ax.line(t, err, _BLUE, f"{angle} error")
    return ax.svg()


def sigma_plot(t: Sequence, sig: Sequence, predicted: float | None, log_y: bool = True) -> str:
    """The heading one-sigma against time (log scale) and the paper's prediction for the case."""
    ys = [s for s in sig if s is not None and s > 0] + ([predicted] if predicted else [])
    ax = _Axes(t, ys or [1.0], "heading sigma against time", "t (s)", "deg", log_y=log_y and bool(ys), kind="sigma")
    ax.line(t, sig, _BLUE, "heading sigma (strategy)")
    if predicted:
        ax.line([ax.x0, ax.x1], [predicted, predicted], _ORANGE, f"paper: {predicted:.3g} deg", dash="6 4")
    return ax.svg()


def histogram(values: Sequence[float], title: str, xlabel: str, normal: bool = False,
              marks: Sequence[tuple[float, str]] = ()) -> str:
    """A histogram of ``values``; ``normal``: densities, with the standard normal density over it."""
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if len(v) == 0:
        v = np.zeros(1)
    lo, hi = float(v.min()), float(v.max())
    for x, _label in marks:
        lo, hi = min(lo, x), max(hi, x)
    if normal:
        lo, hi = min(lo, -3.5), max(hi, 3.5)
    if hi <= lo:
        lo, hi = lo - 0.5, hi + 0.5
    nb = int(min(30, max(6, round(math.sqrt(len(v)) * 1.5))))
    counts, edges = np.histogram(v, bins=nb, range=(lo, hi))
    y = counts / (len(v) * (edges[1] - edges[0])) if normal else counts.astype(float)
    curve_x = np.linspace(lo, hi, 120)
    curve_y = np.exp(-0.5 * curve_x**2) / math.sqrt(2 * math.pi)
    ax = _Axes([lo, hi], [0.0, *y, *(curve_y if normal else [])], title, xlabel,
               "density" if normal else "draws", kind="histogram")
    ax.bars(edges.tolist(), y.tolist(), _BLUE, f"{len(v)} draws")
    if normal:
        ax.line(curve_x.tolist(), curve_y.tolist(), _RED, "N(0, 1)")
    for x, label in marks:
        top = max([*y, 1e-12])
        ax.line([x, x], [0.0, top], _ORANGE, label, dash="5 3")
    return ax.svg()


def scatter_3sigma(err: Sequence, sig: Sequence, angle: str) -> str:
    """Each draw's |error| against its 3 sigma; the diagonal |error| = 3 sigma."""
    pairs = [(3 * s, abs(e)) for e, s in zip(err, sig, strict=True) if e is not None and s is not None]
    xs, ys = [p[0] for p in pairs] or [0.0, 1.0], [p[1] for p in pairs] or [0.0, 1.0]
    top = max(xs + ys)
    ax = _Axes([0.0, top], [0.0, top], f"|{angle} error| against 3 sigma, per draw", "3 sigma (deg)",
               "|error| (deg)", kind="scatter")
    ax.line([0.0, top], [0.0, top], _GREY, "|error| = 3 sigma", dash="4 3")
    ax.points([p[0] for p in pairs], [p[1] for p in pairs], _BLUE, "draws")
    return ax.svg()


# ------------------------------------------------------------------------------------------ inputs


def _predicted_heading(scenario_toml: str | None) -> tuple[float | None, str | None]:
    """The paper's combined heading prediction for the scenario (deg) and the equations used, or None."""
    if not scenario_toml:
        return None, None
    try:
        import tomllib

        from alignlab.envs.run.budget import predicted_heading, scenario_budget
        from alignlab.envs.scenario.schema import validate_scenario

        b = scenario_budget(validate_scenario(tomllib.loads(scenario_toml)))
        total = predicted_heading(b)[0]
        eqs = sorted({str(r.get("equation")) for r in b["contributions"] if r.get("heading_deg") is not None
                      and r.get("equation")})
        return total, ", ".join(eqs) or None
    except Exception:  # noqa: BLE001 -- a log of an older format: the page goes without the prediction
        return None, None


def load_input(path: str | Path) -> dict:
    """One input as ``{"kind": "run" | "montecarlo" | "suite", "path", ...}``.

    Raises
    ------
    ConfigError
        naming the file: missing, not MCAP nor JSON, or JSON of no known shape.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{path}: no such file", key="INPUT")
    head = p.read_bytes()[:8]
    if head.startswith(b"\x89MCAP"):
        from alignlab.envs.records import writer as rec
        from alignlab.envs.records.reader import ReviewError, read_log

        try:
            c = read_log(p)
        except ReviewError as e:
            raise ConfigError(f"{path}: {e}", key="INPUT") from None
        res = c.result or {}
        att = c.arrays(rec.TOPIC_ATTITUDE) if rec.TOPIC_ATTITUDE in c.by_topic() else {}
        tl = {k: [None if not math.isfinite(v) else float(v) for v in np.asarray(a, dtype=float)]
              for k, a in att.items() if np.asarray(a).dtype.kind == "f" and np.asarray(a).ndim == 1}
        if not tl:
            tl = res.get("timeline") or {}
        pred, eqs = _predicted_heading(c.scenario_toml)
        return {"kind": "run", "path": str(p), "result": res, "timeline": tl, "predicted_heading_deg": pred,
                "equations": eqs, "damaged": bool(c.recovery and c.recovery.damaged)}
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise ConfigError(f"{path}: neither an MCAP log nor a JSON result (alignlab run/suite --json)",
                          key="INPUT") from None
    if isinstance(doc, dict) and isinstance(doc.get("cases"), list):
        return {"kind": "suite", "path": str(p), "cases": doc["cases"]}
    if isinstance(doc, dict) and isinstance(doc.get("runs"), list) and isinstance(doc.get("stats"), dict):
        return {"kind": "montecarlo", "path": str(p), "result": doc}
    if isinstance(doc, dict) and isinstance(doc.get("final"), dict):
        return {"kind": "run", "path": str(p), "result": doc, "timeline": doc.get("timeline") or {},
                "predicted_heading_deg": None, "equations": None, "damaged": False}
    raise ConfigError(f"{path}: JSON of no known shape (expected alignlab run --json, run --runs N --json or "
                      "suite --json)", key="INPUT")


# ------------------------------------------------------------------------------------------ page


def _text(v: Any) -> str:
    """A table cell's text: a string as it is (no JSON quotes), anything else as JSON, None empty."""
    return "" if v is None else v if isinstance(v, str) else json.dumps(v)


def _num(v: Any, nd: int = 4) -> str:
    return "n/a" if v is None else (f"{v:.{nd}g}" if isinstance(v, float) else html.escape(str(v)))


def _verdict(final: dict, failures: list[str]) -> str:
    valid = final.get("valid", True)
    cls, word = ("pass", "valid") if valid else ("fail", "invalid")
    out = [f'<p>Verdict: <span class="badge {cls}">{word}</span>']
    out.append(' &nbsp; [expect]: ' + ('<span class="badge fail">failed</span>' if failures
                                         else '<span class="badge pass">passed or none</span>') + "</p>")
    items = [f"<li class='warning'>warning: {html.escape(w)}</li>" for w in final.get("warnings") or ()]
    items += [f"<li class='failure'>expectation failed: {html.escape(f)}</li>" for f in failures]
    if items:
        out.append("<ul>" + "".join(items) + "</ul>")
    return "".join(out)


def _run_section(item: dict) -> tuple[str, int]:
    res, tl = item["result"], item["timeline"]
    final = res.get("final") or {}
    fails = (res.get("expect") or {}).get("failures") or []
    rows = "".join(f"<tr><td>{a}</td><td>{_num(final.get(a + '_deg'))}</td><td>{_num(final.get(a + '_error_deg'))}"
                   f"</td><td>{_num(final.get(a + '_sigma_deg'))}</td></tr>" for a in ANGLES)
    parts = [f"<h2>Run: {html.escape(str(res.get('scenario', '?')))}</h2>",
             f"<p class='src'>{html.escape(item['path'])}</p>",
             f"<p>Method <b>{html.escape(str(res.get('method', '?')))}</b>, seed {_num(res.get('seed'))}, "
             f"t = {_num(final.get('t_s'))} s" + (" &mdash; <b>damaged log</b>: what was recovered" if item["damaged"]
                                                  else "") + "</p>",
             _verdict(final, fails),
             "<table><tr><th>angle</th><th>estimate (deg)</th><th>error (deg)</th><th>sigma (deg)</th></tr>"
             + rows + "</table>"]
    n = 0
    t = tl.get("t_s") or []
    if t:
        plots = [error_plot(t, tl.get(f"{a}_error_deg") or [None] * len(t), tl.get(f"{a}_sigma_deg") or [None] * len(t),
                            a) for a in ANGLES if any(v is not None for v in tl.get(f"{a}_error_deg") or [])]
        sig = tl.get("heading_sigma_deg") or []
        if any(v is not None for v in sig):
            plots.append(sigma_plot(t, sig, item["predicted_heading_deg"]))
        parts.append('<div class="grid">' + "".join(f"<figure>{p}</figure>" for p in plots) + "</div>")
        n += len(plots)
        if item["predicted_heading_deg"]:
            parts.append(f"<p class='note'>Paper's prediction for this case: heading {item['predicted_heading_deg']:.4g} "
                         f"deg (one sigma, {html.escape(item['equations'] or 'alignlab budget')}).</p>")
    return "".join(parts), n


def _mc_section(item: dict) -> tuple[str, int]:
    res = item["result"]
    st, runs = res["stats"], res["runs"]
    finals = [r.get("final", r) if isinstance(r, dict) else {} for r in runs]
    rows = ""
    for a in ANGLES:
        s = st.get(f"{a}_error_deg") or {}
        rows += (f"<tr><td>{a}</td><td>{_num(s.get('mean'))}</td><td>{_num(s.get('std'))}</td>"
                 f"<td>{_num(s.get('rms'))}</td><td>{_num(st.get(f'{a}_normalized_rms'))}</td></tr>")
    frac = st.get("heading_within_3sigma_fraction")
    failed = (res.get("monte_carlo") or {}).get("failed_draws") or []
    parts = [f"<h2>Monte Carlo: {html.escape(str(res.get('scenario', '?')))}, {st.get('runs', len(runs))} draws</h2>",
             f"<p class='src'>{html.escape(item['path'])}</p>",
             f"<p>Method <b>{html.escape(str(res.get('method', '?')))}</b>; |heading error| within 3 sigma in "
             f"<b>{'n/a' if frac is None else f'{100 * frac:.0f} %'}</b> of the draws; "
             f"{len(failed)} draws failed [expect] or are invalid.</p>",
             "<table><tr><th>angle</th><th>mean error (deg)</th><th>std (deg)</th><th>rms (deg)</th>"
             "<th>normalised rms</th></tr>" + rows + "</table>"]
    plots = []
    for a in ANGLES:
        err = [f.get(f"{a}_error_deg") for f in finals]
        if not any(e is not None for e in err):
            continue
        sig = [f.get(f"{a}_sigma_deg") for f in finals]
        s_ok = [s for s in sig if s is not None]
        marks = [(3 * float(np.mean(s_ok)), "+3 mean sigma"), (-3 * float(np.mean(s_ok)), "-3 mean sigma")] \
            if s_ok else []
        plots.append(histogram(err, f"final {a} error", "deg", marks=marks))
        z = [e / s for e, s in zip(err, sig, strict=True) if e is not None and s not in (None, 0.0)]
        if z:
            plots.append(histogram(z, f"normalised {a} error (error / sigma)", "error / sigma", normal=True))
    h_err = [f.get("heading_error_deg") for f in finals]
    h_sig = [f.get("heading_sigma_deg") for f in finals]
    if any(e is not None and s is not None for e, s in zip(h_err, h_sig, strict=True)):
        plots.append(scatter_3sigma(h_err, h_sig, "heading"))
    parts.append('<div class="grid">' + "".join(f"<figure>{p}</figure>" for p in plots) + "</div>")
    return "".join(parts), len(plots)


def _suite_section(item: dict) -> tuple[str, int]:
    cases = item["cases"]
    n = {s: sum(c.get("status") == s for c in cases) for s in ("pass", "fail", "error")}
    rows = ""
    for c in cases:
        status = str(c.get("status"))
        cls = "pass" if status == "pass" else ("fail" if status in ("fail", "error") else "skip")
        why = "; ".join(c.get("failures") or []) or (c.get("reason") or "")
        rows += (f"<tr><td>{html.escape(str(c.get('scenario')))}</td><td><span class='badge {cls}'>"
                 f"{html.escape(status)}</span></td><td>{_num(c.get('predicted_heading_deg'))}</td>"
                 f"<td>{_num(c.get('simulated_heading_error_deg'))}</td>"
                 f"<td>{html.escape(_text(c.get('threshold')))}</td>"
                 f"<td>{_num(c.get('wall_s'), 3)}</td><td>{html.escape(why)}</td></tr>")
    return (f"<h2>Suite: {len(cases)} cases, {n['pass']} passed, {n['fail']} failed, {n['error']} errors</h2>"
            f"<p class='src'>{html.escape(item['path'])}</p>"
            "<table class='suite'><tr><th>scenario</th><th>status</th><th>predicted heading (deg)</th>"
            "<th>simulated heading error (deg)</th><th>threshold</th><th>wall (s)</th><th>why</th></tr>"
            + rows + "</table>"), 0


_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:24px;color:#222;max-width:1240px}
h1{font-size:22px}h2{font-size:18px;margin-top:32px;border-bottom:1px solid #ccc;padding-bottom:4px}
table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ccc;padding:3px 8px;font-size:13px;text-align:left}
th{background:#f3f3f3}.badge{padding:1px 7px;border-radius:8px;color:#fff;font-size:12px}
.pass{background:#2e7d32}.fail{background:#c62828}.skip{background:#777}li.warning{color:#8a5a00}li.failure{color:#c62828}
.grid{display:flex;flex-wrap:wrap;gap:8px}figure{margin:0}.src,.note{color:#666;font-size:12px}
svg.plot{background:#fafafa;border:1px solid #ddd}svg.plot text{font-size:11px;fill:#333}
svg.plot text.title{font-size:13px;font-weight:600}
"""


def package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("alignlab")
    except PackageNotFoundError:
        return "unknown"


def _in_frame(item: dict, frame: str) -> dict:
    """An input with its angles and vectors in ``frame`` (:mod:`alignlab.envs.run.frames`)."""
    from alignlab.envs.run.frames import convert_record, convert_result

    if frame == "nwu" or item["kind"] == "suite":
        return item
    out = dict(item, result=convert_result(item["result"], frame))
    if "timeline" in item:
        out["timeline"] = convert_record(item["timeline"], frame)
    return out


def build_report(inputs: Sequence[str | Path], title: str = "alignlab report", frame: str = "nwu") -> str:
    """The HTML page of ``inputs`` (paths of run logs and JSON results); angles and vectors in ``frame``
    (``nwu`` the default, ``ned``, ``enu``: :mod:`alignlab.envs.run.frames`)."""
    from alignlab.envs.run.frames import FRAMES

    items = [_in_frame(load_input(p), frame) for p in inputs]
    sections, n_plots = [], 0
    for it in items:
        fn = {"run": _run_section, "montecarlo": _mc_section, "suite": _suite_section}[it["kind"]]
        text, n = fn(it)
        sections.append(f'<section class="{it["kind"]}">{text}</section>')
        n_plots += n
    return ("<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
            f"<meta name='viewport' content='width=device-width, initial-scale=1'><title>{html.escape(title)}</title>"
            f"<style>{_CSS}</style></head><body data-plots='{n_plots}'>"
            f"<h1>{html.escape(title)}</h1><p class='note'>alignlab {html.escape(package_version())}; angles in degrees, "
            f"errors estimate minus truth; frame {html.escape(frame)}: {html.escape(FRAMES[frame]['navigation'])}, body "
            f"{html.escape(FRAMES[frame]['body'])} ({html.escape(FRAMES[frame]['angles'])}); the shaded band is "
            "\u00b13 sigma.</p>"
            + "".join(sections) + "</body></html>\n")
