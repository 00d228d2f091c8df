"""The alignlab RL benchmark: regenerates ``docs/benchmark.md``.

For each environment and difficulty level: a uniformly random policy, every scripted baseline,
the best plan of ``alignlab search`` and PPO (SAC as well in continuous mode, car only) over
several training seeds, all evaluated on the same fixed held-out evaluation seeds (reset seeds
``EVAL_SEED0 + i``, never used in training or search).  Reported: mean return with a 95 %
t-interval (over evaluation episodes; for trained agents, over the training seeds' mean
returns), mean |final heading error|, mean distance, the training steps and the wall time.
Then the throughput of 2 asynchronous environments against one (the ratio is printed).

Usage (the defaults are the published table; the machine was 2 shared cores)::

    python benchmarks/rl_benchmark.py                    # writes docs/benchmark.md
    python benchmarks/rl_benchmark.py --quick --out /tmp/b.md   # a smoke run

Needs the ``rl`` and ``search`` extras (stable-baselines3, torch, optuna).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

from alignlab.envs.gym import task as T
from alignlab.envs.gym.env import ENV_CLASSES, ENV_IDS
from alignlab.envs.tools.search import SearchSetup, evaluate_plan, search

A = {name: i for i, name in enumerate(T.ACTIONS)}
EVAL_SEED0 = 10_000
#: two-sided 95 % Student t quantiles by degrees of freedom
T95 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228,
       15: 2.131, 20: 2.086, 30: 2.042}


def t95(n: int) -> float:
    if n < 2:
        return math.nan
    df = n - 1
    return T95.get(df, T95[max(k for k in T95 if k <= df)])


def mean_ci(x) -> tuple[float, float]:
    x = np.asarray(x, dtype=float)
    if len(x) < 2:
        return float(x.mean()), math.nan
    return float(x.mean()), float(t95(len(x)) * x.std(ddof=1) / math.sqrt(len(x)))


# --------------------------------------------------------------------------- scripted baselines
def scripted(kind: str, budget_s: float) -> dict:
    """Scripted discrete policies: step index -> action (the environment's 1 s primitives)."""
    n = int(budget_s)
    v_steps = {"car": 10, "boat": 12, "quadrotor": 8}[kind]      # primitive steps to about 10 / 5 / 8 m/s
    third = n // 3

    def cruise_straight(i):
        return A["accelerate"] if i < v_steps else A["cruise"]

    def acceleration_run(i):
        return A["hold"] if i < third else cruise_straight(i - third)

    def accelerate_and_turn(i):
        if i < v_steps:
            return A["accelerate"]
        return A["turn_right"] if i < v_steps + 9 else A["cruise"]

    def rotate_and_hold(i):
        return A["rotate"] if i == third else A["hold"]

    return {"hold still": lambda i: A["hold"], "cruise straight": cruise_straight,
            "acceleration run": acceleration_run, "accelerate + 90 deg turn": accelerate_and_turn,
            "rotate 180 + hold": rotate_and_hold}


def rollout(env, seed: int, policy) -> dict:
    """One evaluation episode; ``policy(obs, i)`` -> action."""
    obs, _ = env.reset(seed=seed)
    ret, i = 0.0, 0
    while True:
        obs, r, term, trunc, info = env.step(policy(obs, i))
        ret += r
        i += 1
        if term or trunc:
            break
    he = info["heading_error_deg"]
    return {"return": ret, "abs_heading_error_deg": T.NO_HEADING_ERROR_DEG if he is None else abs(he),
            "distance_m": info["distance_m"]}


def summarise(rows: list[dict]) -> dict:
    m, ci = mean_ci([r["return"] for r in rows])
    return {"return": m, "ci95": ci, "abs_heading_error_deg": float(np.mean([r["abs_heading_error_deg"] for r in rows])),
            "distance_m": float(np.mean([r["distance_m"] for r in rows])), "episodes": len(rows)}


# --------------------------------------------------------------------------- search plan on the eval episodes
def search_row(kind: str, difficulty: str, budget_s: float, seeds: list[int], trials: int) -> tuple[dict, list]:
    """Search on the environment's scenario (its search seeds are 0..), then score the best plan on the
    held-out episodes: each episode's scenario (drawn heading, seed, difficulty draws) with the plan."""
    env = ENV_CLASSES[kind](budget_s=budget_s, difficulty=difficulty)
    out = search(env.scenario.raw, budget_s=budget_s, trials=trials, seed=0, n_seeds=1)
    plan = out["best"]["plan"]
    rows = []
    for s in seeds:
        env.reset(seed=s)
        sc = env.run_scenario
        setup = SearchSetup(raw=sc.raw, budget_s=budget_s, weights=env.weights,
                            heading_ref_deg=env.episode_heading_ref_deg, aligned_sigma_deg=env.episode_aligned_sigma_deg,
                            end_when_aligned=False, seeds=(sc.seed,))
        r = evaluate_plan(setup, plan)
        rows.append({"return": r["return"], "abs_heading_error_deg": r["abs_heading_error_deg"],
                     "distance_m": r["distance_m"]})
    return summarise(rows), plan


# --------------------------------------------------------------------------- training
def train_eval(algo: str, kind: str, difficulty: str, mode: str, budget_s: float, timesteps: int, seed: int,
               eval_seeds: list[int]) -> tuple[dict, float]:
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.utils import set_random_seed

    torch.set_num_threads(1)
    set_random_seed(seed)
    env = ENV_CLASSES[kind](budget_s=budget_s, difficulty=difficulty, action_mode=mode)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    t0 = time.perf_counter()
    if algo == "PPO":
        model = PPO("MlpPolicy", env, n_steps=256, batch_size=64, n_epochs=4, gamma=0.99, learning_rate=3e-4,
                    ent_coef=0.01, seed=seed, device="cpu", verbose=0)
    else:
        model = SAC("MlpPolicy", env, learning_starts=200, batch_size=64, gamma=0.99, seed=seed, device="cpu",
                    verbose=0)
    model.learn(total_timesteps=int(timesteps))
    wall = time.perf_counter() - t0
    ev = ENV_CLASSES[kind](budget_s=budget_s, difficulty=difficulty, action_mode=mode)
    rows = [rollout(ev, s, lambda o, i: model.predict(o, deterministic=True)[0] if mode == "continuous"
                    else int(model.predict(o, deterministic=True)[0])) for s in eval_seeds]
    return summarise(rows), wall


# --------------------------------------------------------------------------- throughput
def throughput(n_steps: int = 120, budget_s: float = 30.0) -> dict:
    """Steps per second of one car environment and of 2 asynchronous ones, driving the same cycle of
    accelerations, turns, cruising and braking; each after a warm-up episode (kernel compilation)."""
    cycle = [A["accelerate"]] * 8 + [A["turn_right"]] * 5 + [A["cruise"]] * 8 + [A["brake"]] * 8 + [A["hold"]]

    def drive(step, reset, n):
        for k in range(n):
            step(cycle[k % len(cycle)])

    env = ENV_CLASSES["car"](budget_s=budget_s)

    def step1(a):
        *_, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    env.reset(seed=0)
    drive(step1, None, int(budget_s))
    t0 = time.perf_counter()
    drive(step1, None, n_steps)
    one = n_steps / (time.perf_counter() - t0)
    venv = gym.vector.AsyncVectorEnv([lambda: ENV_CLASSES["car"](budget_s=budget_s) for _ in range(2)])
    venv.reset(seed=[0, 1])
    drive(lambda a: venv.step(np.array([a, a])), None, int(budget_s))
    t0 = time.perf_counter()
    drive(lambda a: venv.step(np.array([a, a])), None, n_steps)
    two = 2 * n_steps / (time.perf_counter() - t0)
    venv.close()
    return {"one_env_steps_per_s": one, "two_async_steps_per_s": two, "ratio": two / one}


# --------------------------------------------------------------------------- the table
def fmt(r: dict) -> str:
    ci = "" if math.isnan(r["ci95"]) else f" ± {r['ci95']:.3f}"
    return f"{r['return']:.3f}{ci} | {r['abs_heading_error_deg']:.3g} | {r['distance_m']:.0f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="car:default,car:hard,boat:default,quadrotor:default",
                    help="KIND:DIFFICULTY,... (default %(default)s)")
    ap.add_argument("--budget-s", type=float, default=30.0)
    ap.add_argument("--eval-seeds", type=int, default=5)
    ap.add_argument("--train-seeds", type=int, default=3)
    ap.add_argument("--timesteps", type=int, default=3000)
    ap.add_argument("--sac", default="car:default", help="cases that also train SAC (continuous); '' for none")
    ap.add_argument("--search-trials", type=int, default=8)
    ap.add_argument("--throughput-steps", type=int, default=120)
    ap.add_argument("--quick", action="store_true", help="a smoke run: 2 eval seeds, 1 training seed, 256 steps")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "docs" / "benchmark.md"))
    a = ap.parse_args(argv)
    if a.quick:
        a.eval_seeds, a.train_seeds, a.timesteps, a.search_trials, a.throughput_steps = 2, 1, 256, 2, 20
        a.budget_s = 12.0
    eval_seeds = [EVAL_SEED0 + i for i in range(a.eval_seeds)]
    cases = [tuple(c.split(":")) for c in a.cases.split(",") if c]
    sac_cases = {tuple(c.split(":")) for c in a.sac.split(",") if c}
    t_start = time.perf_counter()
    results: dict = {}
    lines_done: list[str] = []

    def write(partial: bool) -> None:
        Path(a.out).write_text(render(results, a, eval_seeds, partial, time.perf_counter() - t_start,
                                      results.get("_throughput")), encoding="utf-8")

    for kind, diff in cases:
        key = f"{ENV_IDS[kind]} ({diff})"
        res: dict = {}
        results[key] = res
        env = ENV_CLASSES[kind](budget_s=a.budget_s, difficulty=diff)
        rng = np.random.default_rng(0)
        res["random (discrete)"] = summarise([rollout(env, s, lambda o, i, g=rng: int(g.integers(0, len(T.ACTIONS))))
                                              for s in eval_seeds])
        for name, pol in scripted(kind, a.budget_s).items():
            res[name] = summarise([rollout(env, s, lambda o, i, p=pol: p(i)) for s in eval_seeds])
        t0 = time.perf_counter()
        res["best search plan"], plan = search_row(kind, diff, a.budget_s, eval_seeds, a.search_trials)
        res["best search plan"]["note"] = f"{a.search_trials} trials, {time.perf_counter() - t0:.0f} s; " + \
            "; ".join(json.dumps(m) for m in plan)
        write(True)
        algos = [("PPO", "discrete")] + ([("SAC", "continuous")] if (kind, diff) in sac_cases else [])
        for algo, mode in algos:
            per_seed, walls = [], []
            for ts in range(a.train_seeds):
                r, wall = train_eval(algo, kind, diff, mode, a.budget_s, a.timesteps, ts, eval_seeds)
                per_seed.append(r)
                walls.append(wall)
                print(f"{key} {algo} seed {ts}: {r['return']:.3f} ({wall:.0f} s)", file=sys.stderr)
            m, ci = mean_ci([r["return"] for r in per_seed])
            res[f"{algo} ({mode}, {a.timesteps} steps x {a.train_seeds} seeds)"] = {
                "return": m, "ci95": ci,
                "abs_heading_error_deg": float(np.mean([r["abs_heading_error_deg"] for r in per_seed])),
                "distance_m": float(np.mean([r["distance_m"] for r in per_seed])),
                "note": f"training wall time {sum(walls):.0f} s in all; per seed "
                        + ", ".join(f"{r['return']:.3f}" for r in per_seed)}
            write(True)
        lines_done.append(key)
    tp = throughput(a.throughput_steps)
    results["_throughput"] = tp
    print(f"throughput: 1 env {tp['one_env_steps_per_s']:.1f} steps/s, 2 async envs {tp['two_async_steps_per_s']:.1f} "
          f"steps/s, ratio {tp['ratio']:.2f}")
    write(False)
    print(f"written {a.out} ({time.perf_counter() - t_start:.0f} s)")
    return 0


def render(results: dict, a, eval_seeds: list[int], partial: bool, wall_s: float, tp: dict | None) -> str:
    out = ["# RL benchmark (generated by `python benchmarks/rl_benchmark.py`)", ""]
    if partial:
        out += ["**PARTIAL TABLE**: the run had not finished when this file was written; the cases below are "
                "those completed.", ""]
    out += [
        "Protocol: each environment at its defaults (true heading drawn per episode, MEMS industrial IMU +",
        "GNSS SPS, gnss-inmotion) and the named difficulty level; budget "
        f"{a.budget_s:g} s (1 s decision periods); every policy is evaluated on the same held-out reset seeds "
        f"{eval_seeds[0]}..{eval_seeds[-1]} ({len(eval_seeds)} episodes, never used in training or search).",
        "Return: mean with a 95 % Student-t interval over the evaluation episodes; for trained agents the mean "
        f"over {a.train_seeds} training seeds (0..{a.train_seeds - 1}) of each seed's mean evaluation return, the "
        "interval over those seeds. |dH|: mean absolute final heading error (180 deg when the INS has no heading). "
        "Reward weights are the defaults; the heading reference is fixed (120 s span, docs/gym.md) so returns at "
        "other budgets compare.",
        f"Training: {a.timesteps} environment steps per seed (a small budget: the machine is 2 shared cores), "
        "PPO MlpPolicy n_steps 256, batch 64, 4 epochs, gamma 0.99; SAC MlpPolicy defaults, 200 warm-up steps. "
        "Search: optuna TPE, scenario seed 0 (its own), then the best plan scored on the evaluation episodes. "
        f"Machine: {platform.machine()}, Python {platform.python_version()}; total wall time {wall_s:.0f} s.",
        ""]
    for key, res in results.items():
        if key.startswith("_"):
            continue
        out += [f"## {key}", "", "| policy | return (95 % CI) | \\|dH\\| deg | distance m |", "|---|---|---|---|"]
        for name, r in res.items():
            out.append(f"| {name} | {fmt(r)} |")
        notes = [f"- {n}: {r['note']}" for n, r in res.items() if r.get("note")]
        out += ["", *notes, ""]
        scripted_best = max((r["return"], n) for n, r in res.items()
                            if not n.startswith(("PPO", "SAC", "random", "best search")))
        for n, r in res.items():
            if n.startswith("PPO"):
                verdict = "beats" if r["return"] > scripted_best[0] else "does NOT beat"
                out += [f"PPO {verdict} the best scripted baseline ({scripted_best[1]}, {scripted_best[0]:.3f}) "
                        f"on these held-out seeds ({r['return']:.3f}).", ""]
    if tp:
        out += ["## Throughput", "",
                f"CarAlign-v0, a fixed cycle of accelerate, turn, cruise, brake, hold: one environment {tp['one_env_steps_per_s']:.1f} steps/s; "
                f"2 `AsyncVectorEnv` environments {tp['two_async_steps_per_s']:.1f} steps/s: ratio "
                f"**{tp['ratio']:.2f}** (on a 2-core machine shared with other jobs; the acceptance target is 1.6).", ""]
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    sys.exit(main())
