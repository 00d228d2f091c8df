"""``alignlab replay FILE``: run a registered alignment strategy on recorded IMU data (PSINS, CSV, alignlab MCAP)."""

from __future__ import annotations

import argparse
import sys

from alignlab.envs.cli.output import EXIT_OK, dumps, output_file
from alignlab.envs.replay.readers import AXES_ALIASES, FORMATS, axes_matrix, read_recording
from alignlab.envs.replay.replay import DEFAULT_GRADE, DEFAULT_STRATEGY, replay
from alignlab.envs.run.score import verdict_lines
from alignlab.envs.scenario.schema import parse_value
from alignlab.models.errors import ConfigError


def configure(r: argparse.ArgumentParser) -> None:
    """The options of ``alignlab replay`` and its handler."""
    r.add_argument("file", help="the recording")
    r.add_argument("--format", default=None, help="psins | csv | mcap (default: from the extension)")
    r.add_argument("--strategy", default=None, metavar="NAME",
                   help=f"registered strategy (default: the recorded one, else {DEFAULT_STRATEGY})")
    r.add_argument("--lat-deg", type=float, default=None, help="site latitude (overrides the file's)")
    r.add_argument("--lon-deg", type=float, default=None, help="site longitude")
    r.add_argument("--height-m", type=float, default=None, help="site height above the ellipsoid")
    r.add_argument("--window-s", type=float, nargs=2, default=None, metavar=("START", "END"),
                   help="process this window, s from the start of the recording")
    r.add_argument("--axes", default=None,
                   help="the file's body axes X, Y, Z as three letters of F/B/L/R/U/D (e.g. RFU) or a name: "
                        + ", ".join(sorted(AXES_ALIASES)) + " (default: the reader's; psins RFU)")
    r.add_argument("--grade", default=None, help=f"IMU grade for the sigmas (default: the file's, else {DEFAULT_GRADE})")
    r.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                   help="a strategy option (TOML value); repeatable")
    r.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    r.add_argument("--log", default=None, metavar="OUT.mcap", help="record the replay to an MCAP file")
    r.add_argument("--frame", choices=("nwu", "ned", "enu"), default="nwu",
                   help="navigation convention of the printed angles and vectors (as alignlab run --frame)")
    r.set_defaults(func=cmd_replay)


def _options(items: list[str]) -> dict | None:
    if not items:
        return None
    out = {}
    for it in items:
        if "=" not in it:
            raise ConfigError(f"--option {it!r}: expected KEY=VALUE", "--option")
        k, v = it.split("=", 1)
        out[k.strip()] = parse_value(v.strip())
    return out


def human_summary(res: dict) -> str:
    """A replay result as text (``alignlab replay`` without ``--json``)."""
    f = res["final"]
    s = res["site"]
    imu = res["sensors"]["imu"]
    lines = [f"replay {res['source']} ({res['format']}, axes {res['axes']})  method {res['method']}  "
             f"window {imu['window_s'][0]:.2f}-{imu['window_s'][1]:.2f} s  "
             f"grade {imu['grade']}  lat {s['lat_deg']:.6f} deg ({s['source']})"]
    for k in ("heading", "roll", "pitch"):   # right-aligned columns, as alignlab run's summary
        v, sg = f[k + "_deg"], f[k + "_sigma_deg"]
        lines.append(f"  {k:8s} {'n/a' if v is None else f'{v:.4f}':>9} deg   sigma "
                     f"{'n/a' if sg is None else f'{sg:.4f}':>8} deg")
    lines += verdict_lines(f)
    h = res.get("header_attitude")
    if h is not None:
        lines.append(f"  file header (maybe inaccurate): heading {h['heading_deg']:.4f} deg, roll "
                     f"{h['roll_deg']:.4f} deg, pitch {h['pitch_deg']:.4f} deg")
    return "\n".join(lines)


def cmd_replay(args: argparse.Namespace) -> int:
    """``alignlab replay``: the result on stdout (bad input raises ConfigError: exit 2)."""
    if args.format is not None and args.format not in FORMATS:
        raise ConfigError(f"--format: unknown {args.format!r}; allowed: {', '.join(FORMATS)}", "--format")
    if args.axes is not None:
        axes_matrix(args.axes)
    rec = read_recording(args.file, args.format)
    if args.log:
        output_file(args.log, "--log")
    res = replay(rec, args.strategy, lat_deg=args.lat_deg, lon_deg=args.lon_deg, height_m=args.height_m,
                 window_s=tuple(args.window_s) if args.window_s else None, axes=args.axes, grade=args.grade,
                 options=_options(args.option), log_path=args.log)
    for w in res.get("warnings", ()):
        print(f"alignlab replay: warning: {w}", file=sys.stderr)
    from alignlab.envs.run.frames import convert_result

    res = convert_result(res, args.frame)
    print(dumps(res) if args.json else human_summary(res))
    return EXIT_OK
