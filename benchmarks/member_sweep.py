"""Per-member Monte Carlos of a population: a scenario that is miscalibrated hides among a population's honest
ones (one draw each), so this runs one valid member per (vehicle, strategy), the shortest, as a Monte Carlo of
its own (its truth reused, only the sensor errors drawn: ``alignlab run MEMBER.toml --runs N``) and prints each
member's normalised RMS of heading, roll and pitch, ``sqrt(mean((error / sigma)^2))``, with its share of
headings within 3 sigma.  With N draws an honest member scatters it by about ``1 / sqrt(2 N)`` (0.2 at 12); a
member whose error is one disturbance realisation (a gust, a wave) needs ``--vary-disturbances`` to be judged.

    alignlab bench --population 300 --seed 41 --jobs 2 --json > pop41.json
    python benchmarks/member_sweep.py pop41.json [--runs 12] [--jobs 2] [--vary-disturbances] [--json]

Progress on stderr; the table (or ``--json``, one object) on stdout.  The members' TOML is
``alignlab.envs.tools.population_sampler.population_toml(seed, index)``.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

from alignlab.envs.tools.population_sampler import population_toml

ANGLES = ("heading", "roll", "pitch")


def members(pop: dict) -> list[dict]:
    """The shortest valid member of each (vehicle, strategy) of a population result, sorted by the pair."""
    best: dict[tuple[str, str], dict] = {}
    for m in pop["members"]:
        if m.get("status") != "valid":
            continue
        k = (m["vehicle"], m["strategy"])
        if k not in best or m["duration_s"] < best[k]["duration_s"]:
            best[k] = m
    return [best[k] for k in sorted(best)]


def sweep_member(seed: int, m: dict, runs: int, jobs: int, vary: bool, folder: Path) -> dict:
    path = folder / f"pop-{seed}-{m['index']}.toml"
    path.write_text(population_toml(seed, m["index"]), encoding="utf-8")
    cmd = [sys.executable, "-c", "import sys; from alignlab.envs.cli import main; sys.exit(main())", "run", str(path), "--runs", str(runs), "--jobs", str(jobs),
           "--json"] + (["--vary-disturbances"] if vary else [])
    r = subprocess.run(cmd, capture_output=True, text=True)
    row = {"index": m["index"], "vehicle": m["vehicle"], "strategy": m["strategy"], "grade": m["grade"],
           "duration_s": m["duration_s"], "lat_deg": m["lat_deg"]}
    try:
        st = json.loads(r.stdout)["stats"]
    except (json.JSONDecodeError, KeyError):
        row["error"] = (r.stderr.strip().splitlines() or ["no output"])[-1]
        return row
    for a in ANGLES:
        row[f"{a}_nrms"] = st.get(f"{a}_normalized_rms")
    row["heading_within_3sigma"] = st.get("heading_within_3sigma_fraction")
    return row


def _fmt(x) -> str:
    return "    -" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:5.2f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("population", help="the --json output of alignlab bench --population")
    ap.add_argument("--runs", type=int, default=12)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--vary-disturbances", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    pop = json.loads(Path(args.population).read_text(encoding="utf-8"))
    seed = int(pop["population"]["seed"])
    todo = members(pop)
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for i, m in enumerate(todo):
            print(f"member_sweep: {i + 1}/{len(todo)} member {m['index']} ({m['vehicle']}, {m['strategy']})",
                  file=sys.stderr)
            rows.append(sweep_member(seed, m, args.runs, args.jobs, args.vary_disturbances, Path(d)))
    if args.json:
        print(json.dumps({"seed": seed, "runs": args.runs, "vary_disturbances": args.vary_disturbances,
                          "members": rows}))
        return 0
    print(f"population seed {seed}, {args.runs} draws per member"
          + (" (disturbances varied)" if args.vary_disturbances else " (truth reused)"))
    print("member  vehicle    strategy        grade       duration  lat     NRMS heading  roll  pitch  in 3 sigma")
    for r in rows:
        if "error" in r:
            print(f"{r['index']:6d}  {r['vehicle']:9s}  {r['strategy']:14s}  failed: {r['error']}")
            continue
        print(f"{r['index']:6d}  {r['vehicle']:9s}  {r['strategy']:14s}  {r['grade']:10s}  {r['duration_s']:6.0f} s "
              f"{r['lat_deg']:6.1f}       {_fmt(r['heading_nrms'])} {_fmt(r['roll_nrms'])} {_fmt(r['pitch_nrms'])}"
              f"      {_fmt(r['heading_within_3sigma'])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
