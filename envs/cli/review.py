"""``alignlab review LOG.mcap...``: summarise, compare, plot or repair MCAP logs.

Exit status: 0 done (a damaged log is still reviewed, with a warning on stderr), 2 bad input
(missing path, not MCAP, nothing to plot): one line on stderr, nothing else done.
"""

from __future__ import annotations

import argparse
import json
import sys

from alignlab.envs.cli.output import EXIT_BAD_INPUT, EXIT_OK
from alignlab.envs.records.reader import ReviewError
from alignlab.envs.records.review import (
    damage_warnings,
    format_summary,
    normalized_errors,
    plot,
    plot_innovations,
    repair,
    repaired_path,
    summarize,
    write_csv,
)
from alignlab.envs.records.writer import jsonable


def configure(v: argparse.ArgumentParser) -> None:
    """The options of ``alignlab review`` and its handler."""
    v.add_argument("logs", nargs="+", metavar="LOG.mcap", help="alignlab MCAP logs (damaged ones too)")
    v.add_argument("--plot", default=None, metavar="PATH.png",
                   help="heading, roll and pitch errors with +/-3 sigma envelopes, logs overlaid")
    v.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    v.add_argument("--normalized", action="store_true",
                   help="with --plot: error / sigma with the +-3 lines instead of the error (logs of any scale compare)")
    v.add_argument("--log-scale", action="store_true",
                   help="with --plot: |error| and 3 sigma on a log axis (a small log beside a large one stays visible)")
    v.add_argument("--csv", default=None, metavar="PATH.csv",
                   help="write the attitude timeline of every log (angles, errors, sigmas, deg) as CSV")
    v.add_argument("--frame", choices=("nwu", "ned", "enu"), default="nwu",
                   help="navigation convention of the angles in --json and --csv (as alignlab run --frame)")
    v.add_argument("--innovations", default=None, metavar="PATH.png",
                   help="plot the filter's innovations with +-3 predicted sigma, one panel per aid (first log)")
    v.add_argument("--repair", action="store_true", help="write LOG.repaired.mcap with every recovered message")
    v.add_argument("--foxglove-layout", default=None, metavar="OUT.json",
                   help="write a Foxglove layout (3D, map, error +-3 sigma and sigma plots, events, result) naming "
                        "only the topics every given log has; import it in Foxglove, see docs/foxglove.md")
    v.set_defaults(func=cmd_review)

def cmd_review(args: argparse.Namespace) -> int:
    """Print the summary (text or JSON) to stdout; ``--repair`` writes ``<stem>.repaired.mcap`` next
    to each log, ``--plot`` the convergence plot."""
    paths: list[str] = args.logs
    try:
        summary = summarize(paths)
        for w in damage_warnings(summary):
            print(f"alignlab review: warning: {w}", file=sys.stderr)
        repaired = [repair(p, repaired_path(p)) for p in paths] if args.repair else []
        drawn = plot(paths, args.plot, normalized=args.normalized, log_scale=args.log_scale) \
            if args.plot is not None else None
        inn_plot = plot_innovations(paths[0], args.innovations) if args.innovations is not None else None
        table = write_csv(paths, args.csv, frame=args.frame) if args.csv is not None else None
        layout_path = None
        if args.foxglove_layout is not None:
            layout_path = _write_layout(summary, args.foxglove_layout)
    except ReviewError as e:
        print(f"alignlab review: error: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if repaired:
        summary["repaired"] = repaired
    if drawn:
        summary["plot"] = drawn["path"]
    if layout_path:
        summary["foxglove_layout"] = layout_path
    if table:
        summary["csv"] = table["path"]
    if inn_plot:
        summary["innovations_plot"] = inn_plot["path"]
    if args.frame != "nwu" or args.json:
        from alignlab.envs.run.frames import convert_record, frame_block

        for entry in summary["logs"]:
            if isinstance(entry.get("final"), dict):
                entry["final"] = convert_record(entry["final"], args.frame)
                entry["normalized_error"] = normalized_errors(entry["final"])
        summary["frame"] = frame_block(args.frame)
    if args.json:
        print(json.dumps(jsonable(summary), allow_nan=False))
    else:
        print(format_summary(summary))
        for r in repaired:
            print(f"repaired: wrote {r['out']} with {r['messages']} messages")
        if drawn:
            print(f"plot: wrote {drawn['path']}")
        if layout_path:
            print(f"foxglove layout: wrote {layout_path}")
        if table:
            print(f"csv: wrote {table['path']} ({table['rows']} rows)")
        if inn_plot:
            print(f"innovations plot: wrote {inn_plot['path']}")
    return EXIT_OK


def _write_layout(summary: dict, out: str) -> str:
    """Write the Foxglove layout for the topics every reviewed log has; the path written."""
    from alignlab.envs.cli.output import output_file
    from alignlab.envs.records.foxglove_layout import layout_for

    logs = summary.get("logs") or [summary]
    common = None
    for entry in logs:
        topics = set(entry.get("topics") or {})
        common = topics if common is None else common & topics
    p = output_file(out, "--foxglove-layout")
    p.write_text(json.dumps(layout_for(sorted(common or ())), indent=2) + "\n", encoding="utf-8")
    return str(p)
