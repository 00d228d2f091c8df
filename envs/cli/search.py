"""``alignlab search SCENARIO``: search manoeuvre plans (heuristic optimizer) against the baselines.

Writes the best plan as a scenario file (``--out``) and prints the comparison with the baselines.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import tomli_w

from alignlab.envs.cli.output import EXIT_OK, dumps, output_file
from alignlab.envs.tools.search import best_scenario_raw, format_comparison, search
from alignlab.models.errors import ConfigError


def configure(s: argparse.ArgumentParser) -> None:
    """The options of ``alignlab search`` and its handler."""
    s.add_argument("scenario", help="scenario TOML file, or a built-in scenario name (its plan is replaced)")
    s.add_argument("--budget-s", type=float, default=120.0, help="alignment time budget, s (default 120)")
    s.add_argument("--trials", type=int, default=40, help="candidate plans to run (default 40)")
    s.add_argument("--seed", type=int, default=0, help="sampler seed and first scenario seed")
    s.add_argument("--seeds", type=int, default=1, help="scenario seeds each plan is run with (default 1)")
    s.add_argument("--validate-seeds", type=int, default=0, metavar="N",
                   help="re-run the 5 best plans and the baselines on N fresh seeds and choose on those")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scenario key")
    s.add_argument("--weight", action="append", default=[], metavar="TERM=W",
                   help="reward weight (heading, time, distance, effort); repeatable")
    s.add_argument("--max-lateral-accel", type=float, default=None, metavar="MPS2",
                   help="cap the lateral acceleration of the turns, m/s^2 (default: the environment's cap, "
                        "car 3, quadrotor 3; never above the vehicle's own limit)")
    s.add_argument("--end-when-aligned", action="store_true",
                   help="end each run once the INS heading sigma is below the aligned threshold")
    s.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="where candidates run: local, or a Ray cluster (alignlab[ray])")
    s.add_argument("--jobs", type=int, default=1, help="local worker processes (candidates per batch)")
    s.add_argument("--address", default=None, help="Ray cluster address (default: RAY_ADDRESS, else local)")
    s.add_argument("--out", default=None, metavar="PATH.toml", help="best plan as a scenario file "
                   "(default NAME-searched.toml)")
    s.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    s.set_defaults(func=cmd_search)


def _weights(items: list[str]) -> dict[str, float]:
    weights = {}
    for item in items:
        k, _, v = item.partition("=")
        try:
            weights[k.strip()] = float(v)
        except ValueError:
            raise ConfigError(f"--weight {item!r}: expected TERM=NUMBER, e.g. distance=0.2", "--weight") from None
    return weights


def cmd_search(args: argparse.Namespace) -> int:
    """Run the search (progress on stderr), write the best plan's scenario, print the comparison."""
    weights = _weights(args.weight)
    if args.out:
        output_file(args.out, "--out")  # refused now, not after the search has run

    def progress(n, best):
        print(f"alignlab search: {n}/{args.trials} trials, best return {best:.4f}", file=sys.stderr)

    out = search(args.scenario, budget_s=args.budget_s, trials=args.trials, seed=args.seed, n_seeds=args.seeds,
                 sets=args.set, weights=weights or None, backend=args.backend, jobs=args.jobs,
                 address=args.address, end_when_aligned=args.end_when_aligned, validate_seeds=args.validate_seeds,
                 max_lateral_accel_mps2=args.max_lateral_accel, progress=progress)
    path = Path(args.out) if args.out else Path(f"{out['scenario']}-searched.toml")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(tomli_w.dumps(best_scenario_raw(out)), encoding="utf-8")
    out["best_scenario_file"] = str(path)
    out.pop("user_raw")
    if args.json:
        print(dumps(out))
    else:
        print(format_comparison(out))
        print(f"  written: {path}")
    return EXIT_OK
