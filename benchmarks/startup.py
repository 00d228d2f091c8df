"""Start-up of the command line against ``python -c "import numpy, mujoco"`` (issue 18), measured in one run.

Usage::

    python benchmarks/startup.py [--repeats 9] [--duration-s 5] [--scenario parked-level]

Each round runs, one after the other, ``python -c "import numpy, mujoco"`` (the reference),
``alignlab --help`` and ``alignlab run SCENARIO --set duration_s=D --json``, each in a fresh process,
timed from start to exit (wall clock).  The caches are warm: one untimed round first fills Python's
bytecode cache (``PYTHONDONTWRITEBYTECODE`` is cleared for the children: a user's install has
``.pyc`` files), numba's and alignlab's (``ALIGNLAB_CACHE_DIR``: the settled vehicle states, the fits).
Printed: the median of each command and two ratios to the reference, the ratio of the medians and
the median of the per-round ratios (robust when the load of the machine changes during the run).

Targets (issue 18): ``--help`` at most 0.5x, the 5 s run at most 2x.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path


def _alignlab() -> list[str]:
    """The installed console script next to this interpreter, else the module."""
    script = Path(sys.executable).with_name("alignlab")
    return [str(script)] if script.exists() else [sys.executable, "-m", "alignlab.envs.cli.main"]


def _time(cmd: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    p = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, check=False)
    dt = time.perf_counter() - t0
    if p.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(cmd)}: exit {p.returncode}\n{p.stderr.decode()[-2000:]}")
    return dt


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=9, help="timed rounds (default 9)")
    ap.add_argument("--duration-s", type=float, default=5.0, help="simulated seconds of the run (default 5)")
    ap.add_argument("--scenario", default="parked-level", help="the scenario run (default parked-level)")
    args = ap.parse_args(argv)

    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    cli = _alignlab()
    commands = {
        "import numpy, mujoco": [sys.executable, "-c", "import numpy, mujoco"],
        "alignlab --help": [*cli, "--help"],
        f"alignlab run {args.scenario} ({args.duration_s:g} s)":
            [*cli, "run", args.scenario, "--set", f"duration_s={args.duration_s:g}", "--json"],
    }
    for cmd in commands.values():  # warm-up: bytecode, numba and alignlab caches
        _time(cmd, env)
    times: dict[str, list[float]] = {k: [] for k in commands}
    for _ in range(args.repeats):
        for name, cmd in commands.items():
            times[name].append(_time(cmd, env))

    ref_name = next(iter(commands))
    ref = times[ref_name]
    try:
        load = " ".join(f"{x:.1f}" for x in os.getloadavg())
    except OSError:
        load = "n/a"
    print(f"machine: {platform.node()} {platform.machine()}, {os.cpu_count()} cores, Python "
          f"{platform.python_version()}; load average at the end {load}; {args.repeats} rounds, warm caches")
    print(f"{'command':<34} {'median s':>9} {'min s':>7} {'ratio of medians':>17} {'median ratio':>13}")
    for name, ts in times.items():
        ratio = statistics.median(ts) / statistics.median(ref)
        per_round = statistics.median(t / r for t, r in zip(ts, ref, strict=True))
        print(f"{name:<34} {statistics.median(ts):9.3f} {min(ts):7.3f} {ratio:17.2f} {per_round:13.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
