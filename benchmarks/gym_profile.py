"""Where a gymnasium ``CarAlign-v0`` step spends its time: cProfile of one episode after a warm-up.

Usage::

    python benchmarks/gym_profile.py [--budget-s 60] [--top 25]

The warm-up episode loads the compiled kernels; the timed episode runs the same action cycle as
``alignlab.envs.gym.env.benchmark`` (holds, accelerations, turns, braking).  Printed: steps/s under the
profiler (slower than ``benchmark``) and the functions with the most time of their own; the shares
quoted in docs/figures.md group them (compiled physics loop, driver, fine filter, IMU model, truth).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
import time

from alignlab.envs.gym.env import CarAlignEnv

ACTIONS = [0] * 10 + [2] * 10 + [5] * 10 + [1] * 10 + [3] * 10 + [0] * 10


def episode(env: CarAlignEnv, seed: int) -> int:
    """One episode of the action cycle; the number of steps."""
    env.reset(seed=seed)
    done, k = False, 0
    while not done:
        *_, term, trunc, _ = env.step(ACTIONS[k % len(ACTIONS)])
        done, k = term or trunc, k + 1
    return k


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget-s", type=float, default=60.0, help="episode length, simulated s (default 60)")
    ap.add_argument("--top", type=int, default=25, help="functions printed (default 25)")
    args = ap.parse_args(argv)
    env = CarAlignEnv(budget_s=args.budget_s)
    episode(env, 1000)                                   # warm-up: the kernels
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    n = episode(env, 0)
    prof.disable()
    dt = time.perf_counter() - t0
    print(f"{n} steps in {dt:.2f} s: {n / dt:.1f} steps/s under cProfile")
    pstats.Stats(prof).sort_stats("tottime").print_stats(args.top)
    return 0


if __name__ == "__main__":
    sys.exit(main())
