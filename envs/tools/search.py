"""``alignlab search``: heuristic search over parametrised manoeuvre plans.

A plan is a short list of manoeuvres (an initial hold; then either in-place rotations
between holds, or an acceleration, a turn, a cruise and an optional stop, repeated up to
twice) whose timings, speeds and angles are the search parameters.  Each candidate is run
as a scenario through the one runner (:class:`~alignlab.envs.run.runner.Run`) and scored with
the gymnasium environment's reward (:class:`~alignlab.envs.gym.task.EpisodeScorer`): the
score of a plan is the return an agent commanding the same manoeuvres would get.  Every
candidate and every baseline is run with the same scenario seeds (common random numbers).

Optimizer: optuna's TPE sampler (``alignlab[search]``), seeded, so that a search is
reproducible; ``--backend ray`` evaluates batches of candidates on a Ray cluster
(``alignlab[ray]``), ``--jobs N`` in local processes.

Output: the best plan as a scenario file (``--out``), and the comparison with the
baselines (hold still, cruise straight, an acceleration run, a 180 deg rotation) on
stdout (``--json``: one JSON object).
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from alignlab.envs.gym import task as T
from alignlab.envs.gym.env import env_scenario_raw
from alignlab.envs.run.montecarlo import import_ray, ray_session
from alignlab.envs.run.runner import Run
from alignlab.envs.scenario.schema import Scenario, load_toml, resolve_scenario_path, validate_scenario
from alignlab.models.errors import ConfigError
from alignlab.models.vehicles import check_plan, vehicle_class
from alignlab.models.vehicles.manoeuvres import parse_manoeuvres

OPTUNA_INSTALL = 'pip install "alignlab[search]"'


def import_optuna():
    """The ``optuna`` module (an optional extra, ``alignlab[search]``), or ConfigError naming the install command."""
    try:
        import optuna
    except ImportError:
        raise ConfigError(f"alignlab search needs optuna; install it with: {OPTUNA_INSTALL}", "--trials") from None
    return optuna


# --------------------------------------------------------------------------- plans


@dataclass(frozen=True)
class Limits:
    """What the plan space allows for a vehicle: the gymnasium environment's envelope
    (:func:`~alignlab.envs.gym.task.action_limits`: the vehicle's own limits, the jerk limit, the
    lateral-acceleration cap), so that a searched plan is one an agent could command."""

    kind: str
    max_speed_mps: float
    max_accel_mps2: float
    vehicle_options: dict
    envelope: T.ActionLimits | None = None

    def max_turn_rate_dps(self, speed_mps: float) -> float:
        """The fastest turn from straight driving at ``speed_mps``, deg/s: the envelope's turn rate
        (vehicle limit, lateral cap) and, as the environment allows from straight, the turn-rate step
        and the lateral jerk over one second."""
        e = self.envelope
        top, _ = e.turn_rate_dps(speed_mps)
        if speed_mps > 0:
            top = min(top, e.yaw_step_dps, math.degrees(e.jerk_mps3 * 1.0 / speed_mps))
        return top


def vehicle_limits(sc: Scenario, max_lateral_accel_mps2: float | None = None) -> Limits:
    """The plan space of the scenario's vehicle: the environment's envelope with its default
    primitive sizes (top speed car 15, boat 6, quadrotor 8 m/s), ``max_lateral_accel_mps2`` (None:
    the environment's default cap) bounding the turns."""
    opts = {**sc.vehicle.model_dump(exclude={"kind"}), "physics_hz": sc.physics_hz}
    vlim = vehicle_class(sc.vehicle.kind).plan_limits(**opts)
    d = T.PRIMITIVE_DEFAULTS[sc.vehicle.kind]
    env_lim, sizes, _ = T.action_limits(sc.vehicle.kind, vlim, T.PrimitiveSizes(
        vlim.max_accel_mps2, d["turn_rate_dps"], d["max_speed_mps"]), 1.0, lateral_mps2=max_lateral_accel_mps2)
    return Limits(sc.vehicle.kind, sizes.max_speed_mps, sizes.accel_mps2, opts, env_lim)


def _feasible(lim: Limits, tables: list[dict]) -> bool:
    try:
        check_plan(lim.kind, parse_manoeuvres(tables), lim.vehicle_options)
    except ConfigError:
        return False
    return True


def max_turn_rate_dps(lim: Limits, speed_mps: float) -> float:
    """The largest turn rate of the envelope at ``speed_mps`` (:meth:`Limits.max_turn_rate_dps`), deg/s."""
    return lim.max_turn_rate_dps(speed_mps)


def merge_holds(plan: list[dict]) -> list[dict]:
    """``plan`` with consecutive holds (and consecutive cruises) merged into one."""
    out: list[dict] = []
    for m in plan:
        k = next(iter(m))
        if out and k in ("hold_s", "cruise_s") and k in out[-1]:
            out[-1] = {k: _r(out[-1][k] + m[k])}
        else:
            out.append(dict(m))
    return out


def _r(x: float, nd: int = 2) -> float:
    return float(round(x, nd))


def plan_from_params(p: Mapping[str, Any], lim: Limits, budget_s: float) -> list[dict]:
    """The manoeuvre tables of a parameter set (see :func:`suggest`); the last item fills the budget."""
    plan: list[dict] = []
    t = 0.0
    if p["hold0_s"] >= 1.0:
        plan.append({"hold_s": _r(p["hold0_s"])})
        t += p["hold0_s"]
    moving = False
    if p["mode"] == "static":
        n = int(p["rotations"])
        gap = max(1.0, (budget_s - t) / (n + 1) - 15.0)
        for i in range(n):
            plan.append({"rotate": {"by_deg": float(p["rotate_deg"]) * (1 if i % 2 == 0 else -1)}})
            plan.append({"hold_s": _r(gap)})
    else:
        v = float(p["speed_mps"])
        for c in range(int(p["cycles"])):
            t_acc = max(float(p["accel_s"]), v / (0.95 * lim.max_accel_mps2))
            if not moving:
                plan.append({"accelerate": {"to_speed_mps": _r(v), "over_s": _r(t_acc)}})
                t += t_acc
                moving = True
            top = math.floor(max_turn_rate_dps(lim, v) * 1000) / 1000      # rounded down: inside the envelope
            if abs(p["turn_deg"]) >= 5.0 and p["turn_rate_frac"] > 0 and top > 0:
                rate = _r(min(top, max(0.5, p["turn_rate_frac"] * top)), 3)
                plan.append({"turn": {"by_deg": _r(p["turn_deg"] * (1 if c % 2 == 0 else -1), 1),
                                      "rate_dps": rate}})
                t += abs(p["turn_deg"]) / rate
            if p["cruise_s"] >= 1.0:
                plan.append({"cruise_s": _r(p["cruise_s"])})
                t += p["cruise_s"]
            if p["stop"]:
                t_dec = max(float(p["accel_s"]), v / (0.95 * lim.max_accel_mps2))
                plan.append({"decelerate": {"to_speed_mps": 0.0, "over_s": _r(t_dec)}})
                plan.append({"hold_s": _r(max(1.0, p["hold1_s"]))})
                t += t_dec + max(1.0, p["hold1_s"])
                moving = False
            if t >= budget_s:
                break
    rest = max(1.0, budget_s - t)
    plan.append({"cruise_s": _r(rest)} if moving else {"hold_s": _r(rest)})
    return merge_holds(plan)


def suggest(trial, lim: Limits, budget_s: float) -> dict:
    """Sample one parameter set with an optuna trial (the search space)."""
    p: dict[str, Any] = {"hold0_s": trial.suggest_float("hold0_s", 0.0, 0.5 * budget_s)}
    p["mode"] = trial.suggest_categorical("mode", ["static", "move"])
    if p["mode"] == "static":
        p["rotations"] = trial.suggest_int("rotations", 0, 2)
        p["rotate_deg"] = trial.suggest_categorical("rotate_deg", [90.0, 180.0, -180.0, 270.0])
    else:
        p["speed_mps"] = trial.suggest_float("speed_mps", 1.0, lim.max_speed_mps)
        p["accel_s"] = trial.suggest_float("accel_s", 1.0, 30.0)
        p["turn_deg"] = trial.suggest_float("turn_deg", -360.0, 360.0)
        p["turn_rate_frac"] = trial.suggest_float("turn_rate_frac", 0.1, 1.0)
        p["cruise_s"] = trial.suggest_float("cruise_s", 0.0, 40.0)
        p["stop"] = trial.suggest_categorical("stop", [False, True])
        p["hold1_s"] = trial.suggest_float("hold1_s", 1.0, 40.0)
        p["cycles"] = trial.suggest_int("cycles", 1, 2)
    return p


def baseline_plans(lim: Limits, budget_s: float) -> dict[str, list[dict]]:
    """The plans the search is compared with."""
    v = min(10.0, lim.max_speed_mps)
    t_acc = _r(max(5.0, v / (0.9 * lim.max_accel_mps2)))
    third = _r(budget_s / 3)
    out = {
        "hold still": [{"hold_s": float(budget_s)}],
        "cruise straight": [{"accelerate": {"to_speed_mps": v, "over_s": t_acc}},
                            {"cruise_s": _r(max(1.0, budget_s - t_acc))}],
        "acceleration run": [{"hold_s": third}, {"accelerate": {"to_speed_mps": v, "over_s": t_acc}},
                             {"cruise_s": _r(max(1.0, budget_s - third - t_acc))}],
        "rotate 180": [{"hold_s": _r(budget_s / 2 - 10)}, {"rotate": {"by_deg": 180.0}},
                       {"hold_s": _r(budget_s / 2)}],
    }
    return {k: p for k, p in out.items() if _feasible(lim, p)}


# --------------------------------------------------------------------------- evaluation


@dataclass(frozen=True)
class SearchSetup:
    """Everything needed to score a plan (picklable, for worker processes)."""

    raw: dict                 #: the scenario table (plan and duration replaced per candidate)
    budget_s: float
    weights: T.RewardWeights
    heading_ref_deg: float
    aligned_sigma_deg: float
    end_when_aligned: bool
    seeds: tuple[int, ...]


def evaluate_plan(setup: SearchSetup, plan: list[dict]) -> dict:
    """Run ``plan`` once per seed through the runner and score it as the environment would.

    Returns
    -------
    dict -- ``return`` (mean over seeds), mean ``terms``, mean ``abs_heading_error_deg``,
    ``heading_sigma_deg``, ``distance_m``, ``aligned_at_s`` (None if any seed never aligned), per-seed results.
    """
    runs = []
    for seed in setup.seeds:
        raw = copy.deepcopy(setup.raw)
        raw["manoeuvre"] = plan
        raw["duration_s"] = float(setup.budget_s)
        raw["seed"] = int(seed)
        run = Run(validate_scenario(raw))
        scorer = T.EpisodeScorer(setup.weights, setup.budget_s, setup.heading_ref_deg, setup.aligned_sigma_deg)
        terms = T.play_plan(run, scorer, parse_manoeuvres(plan), setup.end_when_aligned)
        f = run.result()["final"]
        runs.append({"seed": int(seed), "return": float(sum(terms.values())), "terms": terms,
                     "heading_error_deg": f["heading_error_deg"], "heading_sigma_deg": f["heading_sigma_deg"],
                     **scorer.summary()})
    n = len(runs)

    def mean(key):
        return float(np.mean([r[key] for r in runs]))

    he = [abs(r["heading_error_deg"]) if r["heading_error_deg"] is not None else T.NO_HEADING_ERROR_DEG for r in runs]
    sig = [r["heading_sigma_deg"] for r in runs]
    al = [r["aligned_at_s"] for r in runs]
    return {
        "return": mean("return"),
        "terms": {k: float(np.mean([r["terms"][k] for r in runs])) for k in runs[0]["terms"]},
        "abs_heading_error_deg": float(np.mean(he)),
        "heading_sigma_deg": None if any(s is None for s in sig) else float(np.mean(sig)),
        "distance_m": mean("distance_m"),
        "aligned_at_s": None if any(a is None for a in al) else float(np.mean(al)),
        "seeds": n,
        "runs": runs,
    }


def _evaluate_worker(args):
    setup, plan = args
    try:
        return evaluate_plan(setup, plan)
    except ConfigError as e:        # an infeasible candidate (the vehicle refuses it)
        return {"error": str(e)}


# --------------------------------------------------------------------------- the search


def search(scenario: str | Path | Mapping, *, budget_s: float = 120.0, trials: int = 40, seed: int = 0,
           n_seeds: int = 1, sets: Sequence[str] = (), weights: Mapping[str, float] | None = None,
           heading_ref_deg: float | None = None, aligned_sigma_deg: float | None = None,
           end_when_aligned: bool = False, backend: str = "local", jobs: int = 1, address: str | None = None,
           validate_seeds: int = 0, top_k: int = 5, max_lateral_accel_mps2: float | None = None,
           progress: Callable[[int, float], None] | None = None) -> dict:
    """Search manoeuvre plans for ``scenario``; returns the best plan, its score and the baselines'.

    The scenario's site, vehicle options, sensors and strategy are kept; its plan is replaced.
    ``seed`` seeds the sampler and the scenario seeds (``seed``, ``seed + 1``, ... ``n_seeds`` of them).
    ``validate_seeds`` > 0: the ``top_k`` plans and the baselines are run again on that many fresh
    seeds (``seed + 1000 + i``) and the best is chosen by that held-out score (a search over few
    seeds otherwise picks plans that were lucky with the sensor noise); the scores reported are
    then the held-out ones, the search-seed score is kept as ``search_return``.
    """
    optuna = import_optuna()
    for name, v, lo in (("--trials", trials, 1), ("--seeds", n_seeds, 1), ("--jobs", jobs, 1),
                        ("--validate-seeds", validate_seeds, 0)):
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise ConfigError(f"{name} must be an integer >= {lo}, got {v!r}", name)
    if not (isinstance(budget_s, (int, float)) and math.isfinite(budget_s) and 10.0 <= budget_s <= 86400.0):
        raise ConfigError(f"--budget-s must be a number in [10, 86400], got {budget_s!r}", "--budget-s")
    if backend not in ("local", "ray"):
        raise ConfigError(f"--backend must be local or ray, got {backend!r}", "--backend")
    src = None if isinstance(scenario, Mapping) else str(scenario)
    try:
        user_raw = copy.deepcopy(dict(scenario)) if src is None else load_toml(resolve_scenario_path(scenario))
        kind = (user_raw.get("vehicle") or {}).get("kind") if isinstance(user_raw.get("vehicle"), dict) else None
        if kind not in T.PRIMITIVE_DEFAULTS:
            raise ConfigError(f"vehicle.kind must be one of {', '.join(T.PRIMITIVE_DEFAULTS)}, got {kind!r}",
                              "vehicle.kind")
        raw = env_scenario_raw(kind, user_raw, sets, budget_s, 1.0)
        raw.pop("expect", None)
        sc = validate_scenario(copy.deepcopy(raw))
    except ConfigError as e:                      # the message names the file, as `alignlab run`'s does
        if src is None or str(e).startswith(f"{src}: "):
            raise
        raise ConfigError(f"{src}: {e}", e.key) from None
    ref = T.heading_reference_deg(sc) if heading_ref_deg is None else float(heading_ref_deg)
    setup = SearchSetup(raw=raw, budget_s=float(budget_s), weights=T.RewardWeights.from_any(weights),
                        heading_ref_deg=ref, aligned_sigma_deg=2.0 * ref if aligned_sigma_deg is None
                        else float(aligned_sigma_deg), end_when_aligned=bool(end_when_aligned),
                        seeds=tuple(int(seed) + i for i in range(n_seeds)))
    if max_lateral_accel_mps2 is not None and not (isinstance(max_lateral_accel_mps2, (int, float))
                                                   and 0 < max_lateral_accel_mps2 <= 100):
        raise ConfigError(f"--max-lateral-accel must be a number in (0, 100] m/s^2, got {max_lateral_accel_mps2!r}",
                          "--max-lateral-accel")
    lim = vehicle_limits(sc, max_lateral_accel_mps2)
    evaluate = _make_evaluator(backend, jobs, address)
    try:
        base = baseline_plans(lim, budget_s)
        base_res = dict(zip(base, evaluate([(setup, p) for p in base.values()]), strict=True))

        optuna.logging.set_verbosity(optuna.logging.WARNING)
        study = optuna.create_study(direction="maximize", sampler=optuna.samplers.TPESampler(seed=int(seed)))
        best: tuple[float, list[dict], dict] | None = None
        ranked: list[tuple[float, list[dict]]] = []
        batch = 1 if backend == "local" and jobs == 1 else max(2, jobs)
        done = 0
        while done < trials:
            k = min(batch, trials - done)
            ts = [study.ask() for _ in range(k)]
            plans = [plan_from_params(suggest(t, lim, budget_s), lim, budget_s) for t in ts]
            for t, plan, res in zip(ts, plans, evaluate([(setup, p) for p in plans]), strict=True):
                if "error" in res:
                    study.tell(t, state=optuna.trial.TrialState.FAIL)
                    continue
                study.tell(t, res["return"])
                ranked.append((res["return"], plan))
                if best is None or res["return"] > best[0]:
                    best = (res["return"], plan, res)
            done += k
            if progress is not None:
                progress(done, best[0] if best else float("nan"))
        if best is None:
            raise ConfigError("no candidate plan could be run (every one was refused by the vehicle)", "--trials")
        if validate_seeds > 0:
            held = SearchSetup(**{**vars(setup), "seeds": tuple(int(seed) + 1000 + i for i in range(validate_seeds))})
            top = [p for _, p in sorted(ranked, key=lambda x: -x[0])[:max(1, top_k)]]
            search_ret = {json_key(p): r for r, p in ranked}
            vals = evaluate([(held, p) for p in [*top, *base.values()]])
            cand = sorted(zip(top, vals[:len(top)], strict=True), key=lambda x: -x[1]["return"])
            best = (cand[0][1]["return"], cand[0][0], {**cand[0][1], "search_return": search_ret[json_key(cand[0][0])]})
            base_res = {k: {**v, "search_return": base_res[k]["return"]} for k, v in
                        zip(base, vals[len(top):], strict=True)}
            setup = held
    finally:
        evaluate.close()
    return {"scenario": sc.name, "vehicle": kind, "method": sc.strategy.method, "budget_s": float(budget_s),
            "trials": trials, "seeds": list(setup.seeds), "validated": validate_seeds > 0, "heading_ref_deg": setup.heading_ref_deg,
            "aligned_sigma_deg": setup.aligned_sigma_deg, "weights": vars(setup.weights),
            "best": {"plan": best[1], **_brief(best[2])}, "baselines": {k: {"plan": base[k], **_brief(r)}
                                                                         for k, r in base_res.items()},
            "user_raw": user_raw}


def json_key(plan: list[dict]) -> str:
    """A plan as a canonical JSON string (a dictionary key)."""
    return json.dumps(plan, sort_keys=True)


def _brief(res: dict) -> dict:
    return {k: v for k, v in res.items() if k != "runs"}


class _Evaluator:
    def __init__(self, fn, close=lambda: None):
        self._fn, self._close = fn, close

    def __call__(self, items):
        return self._fn(items)

    def close(self):
        self._close()


def _make_evaluator(backend: str, jobs: int, address: str | None) -> _Evaluator:
    if backend == "ray":
        ray = import_ray()
        started = ray_session(address)
        remote = ray.remote(_evaluate_worker)
        return _Evaluator(lambda items: ray.get([remote.remote(it) for it in items]),
                          (lambda: ray.shutdown()) if started else (lambda: None))
    if jobs > 1:
        pool = ProcessPoolExecutor(max_workers=jobs)
        return _Evaluator(lambda items: list(pool.map(_evaluate_worker, items)), lambda: pool.shutdown())
    return _Evaluator(lambda items: [_evaluate_worker(it) for it in items])


# --------------------------------------------------------------------------- output


def best_scenario_raw(out: dict) -> dict:
    """The best plan as a scenario table (the user's scenario with the plan and the budget)."""
    raw = copy.deepcopy(out["user_raw"])
    raw["name"] = f"{out['scenario']}-searched"
    b = out["best"]
    raw["description"] = (f"Best of {out['trials']} plans found by alignlab search (budget {out['budget_s']:g} s, "
                          f"return {b['return']:.4f}, |heading error| {b['abs_heading_error_deg']:.4g} deg)")
    raw["duration_s"] = out["budget_s"]
    raw["seed"] = int(out["seeds"][0])         # the seed the search ran (its first), not the user's
    raw["manoeuvre"] = b["plan"]
    raw.pop("expect", None)
    return raw


def format_comparison(out: dict) -> str:
    rows = [("best found", out["best"])] + list(out["baselines"].items())
    held = " (held-out seeds: the 5 best plans re-run)" if out.get("validated") else ""
    lines = [f"search {out['scenario']} ({out['vehicle']}, {out['method']}): {out['trials']} trials, budget "
             f"{out['budget_s']:g} s, seeds {out['seeds']}{held}, heading reference {out['heading_ref_deg']:.4g} deg",
             f"  {'plan':18s} {'return':>8s} {'|dH| deg':>9s} {'sigma deg':>9s} {'dist m':>8s} {'aligned s':>9s}"
             f"  terms (heading time distance effort)"]
    for name, r in rows:
        t = r["terms"]
        sig = "n/a" if r["heading_sigma_deg"] is None else f"{r['heading_sigma_deg']:.4f}"
        al = "never" if r["aligned_at_s"] is None else f"{r['aligned_at_s']:.0f}"
        lines.append(f"  {name:18s} {r['return']:8.4f} {r['abs_heading_error_deg']:9.4f} {sig:>9s} "
                     f"{r['distance_m']:8.1f} {al:>9s}  {t['heading']:+.3f} {t['time']:+.3f} "
                     f"{t['distance']:+.3f} {t['effort']:+.3f}")
    lines.append("  best plan: " + "; ".join(m.describe() for m in parse_manoeuvres(out["best"]["plan"])))
    return "\n".join(lines)
