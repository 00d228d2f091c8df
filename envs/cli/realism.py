"""``alignlab realism RECORDING SCENARIO``: a real IMU recording against a simulated scenario, row by row
(:mod:`alignlab.envs.tools.realism`, docs/disturbances.md)."""

from __future__ import annotations

import argparse
import math
import sys

from alignlab.envs.cli.output import EXIT_OK, dumps, output_file
from alignlab.envs.replay.readers import FORMATS, read_recording
from alignlab.envs.scenario.schema import load_scenario
from alignlab.envs.tools.realism import realism
from alignlab.models.errors import ConfigError


def configure(r: argparse.ArgumentParser) -> None:
    """The options of ``alignlab realism`` and its handler."""
    r.add_argument("recording", help="a real IMU recording (any format replay reads: psins, csv, mcap)")
    r.add_argument("scenario", help="a scenario file or a built-in scenario name")
    r.add_argument("--format", default=None, help="psins | csv | mcap (default: from the extension)")
    r.add_argument("--window-s", type=float, nargs=2, default=None, metavar=("START", "END"),
                   help="compare this window of the recording, s from its start (default: all of it)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario key")
    r.add_argument("--seed", type=int, default=None, help="the scenario seed")
    r.add_argument("--no-match-length", action="store_true",
                   help="simulate the scenario's own duration_s (default: as long as the recording's window)")
    r.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    r.add_argument("--plot", default=None, metavar="OUT.png", help="plot sim / real per row")
    r.set_defaults(func=cmd_realism)


def _f(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.4g}"


def table(res: dict) -> str:
    """The realism table as text."""
    lines = [f"realism {res['recording']} ({res['real_duration_s']:.0f} s) vs {res['scenario']} "
             f"({res['sim_duration_s']:.0f} s simulated)",
             f"{'quantity':24s} {'axis':8s} {'band':10s} {'unit':6s} {'real':>9s} {'sim':>9s} {'sim/real':>8s} "
             f"{'floor':>9s}  resolved"]
    for r in res["rows"]:
        flag = "yes" if r["resolved"] else "no"
        if r["resolved"] and r["ratio"] is not None and not 0.5 <= r["ratio"] <= 2.0:
            flag += "  (beyond 2x)"
        lines.append(f"{r['quantity']:24s} {r['axis']:8s} {r['band']:10s} {r['unit']:6s} {_f(r['real']):>9s} "
                     f"{_f(r['sim']):>9s} {_f(r['ratio']):>8s} {_f(r['floor']):>9s}  {flag}")
    s = res["summary"]
    lines.append(f"{s['within_factor_2']} of {s['resolved']} resolved rows within a factor of 2")
    return "\n".join(lines)


def plot(res: dict, path: str) -> None:
    """log10(sim / real) per row, resolved rows dark, the factor-2 band shaded."""
    # matplotlib only for the plot (its import costs about 1 s)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = [r for r in res["rows"] if r["ratio"] is not None and r["ratio"] > 0]
    fig = Figure(figsize=(8, max(4.0, 0.18 * len(rows))))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(111)
    y = list(range(len(rows)))
    ax.barh(y, [math.log10(r["ratio"]) for r in rows],
            color=["tab:blue" if r["resolved"] else "lightgray" for r in rows])
    ax.axvspan(-math.log10(2), math.log10(2), color="tab:green", alpha=0.15)
    ax.set_yticks(y)
    ax.set_yticklabels([f"{r['quantity']} {r['axis']} {r['band']}" for r in rows], fontsize=6)
    ax.invert_yaxis()
    ax.set_xlabel("log10(sim / real)  (green: within a factor of 2; gray: not resolved by the real data)")
    ax.set_title(f"{res['scenario']} vs {res['recording']}", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def cmd_realism(args: argparse.Namespace) -> int:
    """``alignlab realism``: the table (or JSON) on stdout; bad input raises ConfigError (exit 2)."""
    if args.format is not None and args.format not in FORMATS:
        raise ConfigError(f"--format: unknown {args.format!r}; allowed: {', '.join(FORMATS)}", "--format")
    if args.plot:
        output_file(args.plot, "--plot")
    rec = read_recording(args.recording, args.format)
    sc = load_scenario(args.scenario, args.set, args.seed)
    print(f"alignlab realism: simulating {sc.name} ...", file=sys.stderr)
    res = realism(rec, sc, tuple(args.window_s) if args.window_s else None,
                  match_length=not args.no_match_length)
    if args.plot:
        plot(res, args.plot)
    print(dumps(res) if args.json else table(res))
    return EXIT_OK
