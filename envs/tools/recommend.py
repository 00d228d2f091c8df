"""``alignlab recommend``: rank the registered strategies for a scenario's sensors and constraints.

For each registered alignment strategy (``free-inertial`` and ``auto`` aside) the
recommender decides whether it is *allowed* (the motion it needs: drive,
accelerate, rotate, against the constraints), *possible* (the strategy's own
``check``: sensors present, latitude, a North-finding IMU; for the Earth-rate
methods a gyro bias below the horizontal Earth rate), and what the paper's
rules predict for it (:func:`alignlab.estimator.budget.scenario.contributions`)
over the time available, on the motion plan that method would use: parked for
the static methods, the scenario's own plan when it has the motion the method
needs, else a default plan (the paper's acceleration run: still, 0 -> 10 m/s
in 25 s, straight; a 180 deg rotation half-way for multi-position).

Ranking: by predicted heading one-sigma; candidates within 25 % of each other
are equivalent and ordered by the time they need to reach their final
accuracy (within 25 % of it).  Each candidate carries the reasons for its place
(the dominant budget row, the comparison with the best, the paper's Table 2
pros and cons).  ``--verify`` runs the top candidate and the first clearly worse
alternative (predicted >= 2x) in simulation and prints predicted against simulated.

Constraints come from the scenario: the time available is ``duration_s``, and the
vehicle may drive / accelerate / rotate if its manoeuvre plan does; ``--time-s``,
``--forbid`` and ``--allow`` override them.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field, replace

from alignlab.envs.run.budget import budget_inputs, motion_summary, not_predicted_rows
from alignlab.envs.run.montecarlo import run_monte_carlo
from alignlab.envs.scenario.context import alignment_context
from alignlab.envs.scenario.schema import Scenario, validate_scenario
from alignlab.estimator.alignment.strategies import available, get_strategy
from alignlab.estimator.budget.scenario import METHODS, contributions
from alignlab.models.earth import OMEGA_IE
from alignlab.models.errors import ConfigError
from alignlab.models.units import RPS_TO_DPH
from alignlab.models.vehicles.manoeuvres import Manoeuvre, parse_manoeuvre

STATIC_METHODS = ("level", "gyrocompass", "inertial-frame", "static-fine", "magnetometer", "dual-antenna")
EARTH_RATE_METHODS = ("gyrocompass", "inertial-frame", "static-fine", "multi-position")
MOTIONS = ("drive", "accelerate", "rotate")
#: predicted heading ratio within which two candidates are equivalent
EQUIVALENT_RATIO = 1.25
#: a verified alternative must be predicted at least this much worse than the top
CLEARLY_WORSE_RATIO = 2.0
#: the paper's linearisation limit (0.1 rad)
LINEAR_LIMIT_DEG = 6.0

#: the paper's Table 2, per method (pros; cons)
TABLE2 = {
    "gyrocompass": "inertial sensors only: works anywhere, accurate; needs North-finding gyros (FOG/RLG)",
    "inertial-frame": "inertial sensors only (acceleration derivative, tolerant of vibration); needs North-finding gyros",
    "static-fine": "inertial sensors only, filtered; needs North-finding gyros",
    "multi-position": "inertial sensors only, the bias repeatability is estimated; needs rotations and good gyros",
    "magnetometer": "small and low cost; bad accuracy, unreliable: depends on the magnetic environment",
    "dual-antenna": "price/performance, fast; needs good GNSS reception and a long, harmonised baseline",
    "gnss-inmotion": "acceleration measurement, cost efficient; needs a speed change and accurate GNSS",
    "gnss-odometer": "speed measurement, cost efficient; needs motion, accurate GNSS and a speed sensor",
    "level": "roll and pitch only (no heading)",
    "gnss-at-sea": "a vessel underway or drifting, no still period (velocity-aided coarse, then the filter); needs "
                   "GNSS and North-finding gyros; the wave-induced mast swing and RTK make it faster",
}


@dataclass(frozen=True)
class Constraints:
    """What the alignment may use: time (s) and the motions allowed."""

    time_s: float
    drive: bool
    accelerate: bool
    rotate: bool

    def describe(self) -> str:
        ok = [m for m in MOTIONS if getattr(self, m)]
        return f"{self.time_s:g} s; may {', '.join(ok)}" if ok else f"{self.time_s:g} s; must stay still"


@dataclass
class Candidate:
    """One strategy's place in the ranking."""

    method: str
    status: str = "ok"  # ok | not allowed | impossible | no heading
    heading_deg: float | None = None
    roll_deg: float | None = None
    time_s: float | None = None
    plan: list = field(default_factory=list)
    reasons: list[str] = field(default_factory=list)
    rank: int | None = None
    simulated: dict | None = None
    #: gnss-at-sea: the budget's predicted times to 1 deg / 0.1 deg / 0.1 deg sec L heading sigma (s)
    time_to_sigma: dict | None = None
    #: sources of error the budget cannot predict for this method here (e.g. a boat's wave-induced motion
    #: in a static window): its prediction is a lower bound, so it ranks after every complete one
    not_predicted: list[str] = field(default_factory=list)


def constraints_for(sc: Scenario, time_s: float | None = None, forbid=(), allow=()) -> Constraints:
    """Constraints from the scenario's plan and duration, with overrides."""
    ms = motion_summary(sc.manoeuvres, sc.duration_s, sc.vehicle.heading_deg)
    c = {"drive": ms.moves and (ms.accelerates or ms.turns), "accelerate": ms.accelerates, "rotate": ms.rotates}
    for m in allow:
        c[m] = True
    for m in forbid:
        c[m] = False
    if not c["drive"]:
        c["accelerate"] = False
    t = float(time_s if time_s is not None else sc.duration_s)
    if not t > 0:
        raise ConfigError(f"--time-s must be > 0, got {time_s}", key="--time-s")
    return Constraints(t, c["drive"], c["accelerate"], c["rotate"])


def _man(kind: str, **kw) -> Manoeuvre:
    return parse_manoeuvre(_toml_item(kind, kw), 0)


def _toml_item(kind: str, kw: dict) -> dict:
    if kind in ("hold", "cruise"):
        return {f"{kind}_s": kw["duration_s"]}
    return {kind: kw}


def _plan_tables(plan) -> list[dict]:
    out = []
    for m in plan:
        if m.kind in ("hold", "cruise"):
            out.append({f"{m.kind}_s": m.duration_s})
        elif m.kind in ("accelerate", "decelerate"):
            out.append({m.kind: {"to_speed_mps": m.to_speed_mps, "over_s": m.duration_s}})
        elif m.kind == "turn":
            out.append({"turn": {"by_deg": m.by_deg, "rate_dps": m.rate_dps}})
        else:
            out.append({"rotate": {"by_deg": m.by_deg}})
    return out


def plan_for(method: str, sc: Scenario, c: Constraints) -> tuple[list[Manoeuvre] | None, str]:
    """The manoeuvre plan a method would use within the constraints, or None if not allowed (with why)."""
    kinds = {m.kind for m in sc.manoeuvres}
    T = c.time_s
    if method in STATIC_METHODS:
        return [_man("hold", duration_s=T)], ""
    if method == "multi-position":
        if not c.rotate:
            return None, "needs a rotation between static periods (rotate not allowed)"
        if "rotate" in kinds:
            return list(sc.manoeuvres), ""
        return [_man("hold", duration_s=0.45 * T), _man("rotate", by_deg=180.0), _man("hold", duration_s=0.55 * T)], ""
    if method == "gnss-inmotion":
        if not c.accelerate:
            return None, "needs a speed change (the vehicle may not drive/accelerate)"
        if "accelerate" in kinds:
            return list(sc.manoeuvres), ""
        still = min(100.0, T / 3.0)
        return [_man("hold", duration_s=still), _man("accelerate", to_speed_mps=10.0, over_s=25.0),
                _man("cruise", duration_s=max(T - still - 25.0, 1.0))], ""
    if method == "gnss-odometer":
        if not c.drive:
            return None, "needs the vehicle to drive (not allowed)"
        if "accelerate" in kinds:
            return list(sc.manoeuvres), ""
        return [_man("hold", duration_s=5.0), _man("accelerate", to_speed_mps=10.0, over_s=5.0),
                _man("cruise", duration_s=max(T - 10.0, 1.0))], ""
    if method == "gnss-at-sea":
        if sc.vehicle.kind != "boat":
            return None, "a vessel's method (a boat with [gnss], underway or drifting)"
        return list(sc.manoeuvres), ""
    return None, "not an alignment method the recommender ranks"


def _earth_rate_gyro_bias_rps(method: str, sc) -> float:
    g = sc.imu.gyro
    if method == "multi-position":
        return g.bias_instability
    if g.bias_fixed is not None:
        return float(max(abs(x) for x in g.bias_fixed[:2]))
    return g.bias_repeatability


def _evaluate(method: str, sc, c: Constraints) -> Candidate:
    cand = Candidate(method)
    plan, why = plan_for(method, sc, c)
    if plan is None:
        cand.status, cand.reasons = "not allowed", [why]
        return cand
    cand.plan = plan
    ctx = replace(alignment_context(sc, None), manoeuvres=tuple(m.kind for m in plan))
    try:
        get_strategy(method).check(ctx)
    except ConfigError as e:
        cand.status, cand.reasons = "impossible", [str(e)]
        return cand
    if method in EARTH_RATE_METHODS:
        b, w = _earth_rate_gyro_bias_rps(method, sc), OMEGA_IE * math.cos(sc.lat_rad)
        if b >= w:
            cand.status = "impossible"
            cand.reasons = [f"gyro bias {b * RPS_TO_DPH:.3g} deg/h exceeds the horizontal Earth rate "
                            f"{w * RPS_TO_DPH:.3g} deg/h: this IMU cannot find North (Eq. 12; Table 2: FOG/RLG needed)"]
            return cand
    try:
        inp, _ = budget_inputs(sc, method=method, duration_s=c.time_s, manoeuvres=plan)
        b = contributions(inp)
    except ConfigError as e:
        cand.status, cand.reasons = "impossible", [f"budget: {e}"]
        return cand
    cand.heading_deg, cand.roll_deg = b["total"]["heading_deg"], b["total"]["roll_deg"]
    if cand.heading_deg is None:
        cand.status, cand.reasons = "no heading", [TABLE2.get(method, "")]
        return cand
    tt = b.get("time_to_heading_sigma_s")
    if tt:
        cand.time_to_sigma = {k: v for k, v in tt.items() if k != "timeline"}
        f = lambda x: "not within the time" if x is None else f"{x:.0f} s"  # noqa: E731
        cand.reasons.append(f"predicted time to a heading sigma of 1 deg: {f(tt['1_deg'])}, 0.1 deg: "
                            f"{f(tt['0.1_deg'])}, 0.1 deg sec L: {f(tt['0.1_deg_sec_lat'])} (covariance analysis)")
    rows = [r for r in b["contributions"] if r["heading_deg"]]
    if rows:
        top = max(rows, key=lambda r: abs(r["heading_deg"]))
        cand.reasons.append(f"dominant row: {top['source']} ({top['equation']}) {abs(top['heading_deg']):.3g} deg")
    if cand.heading_deg > LINEAR_LIMIT_DEG:
        cand.status = "impossible"
        cand.reasons.insert(0, f"predicted {cand.heading_deg:.3g} deg: beyond the paper's 6 deg (0.1 rad) linear limit")
        return cand
    cand.time_s = _time_to_final(method, sc, c, plan, cand.heading_deg)
    rows, _ = not_predicted_rows(sc, method)
    cand.not_predicted = [r["source"] for r in rows]
    if cand.not_predicted:
        cand.reasons.append(f"not predicted: {', '.join(cand.not_predicted)}: the prediction is a lower bound "
                            "(ranked after the complete predictions; --verify simulates it)")
    return cand


def _time_to_final(method, sc, c: Constraints, plan, final_deg: float) -> float:
    """First time (s, on a grid) at which the predicted heading is within 25 % of its final value."""
    for t in sorted({round(c.time_s * f, 1) for f in (0.02, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)}):
        if t <= 0:
            continue
        try:
            inp, _ = budget_inputs(sc, method=method, duration_s=t, manoeuvres=plan)
            h = contributions(inp)["total"]["heading_deg"]
        except ConfigError:
            continue
        if h is not None and h <= EQUIVALENT_RATIO * final_deg:
            return t
    return c.time_s


def recommend(sc: Scenario, constraints: Constraints) -> list[Candidate]:
    """All candidates, ranked ones first (``rank`` 1, 2, ...), then the rest with their reasons."""
    names = [m for m in available() if m in METHODS and m not in ("free-inertial", "auto")]
    cands = [_evaluate(m, sc, constraints) for m in names]
    ok = []
    for complete in (True, False):  # a prediction with rows it cannot predict is a lower bound: after the rest
        part = sorted((x for x in cands if x.status == "ok" and (not x.not_predicted) == complete),
                      key=lambda x: (x.heading_deg, x.time_s, x.method))
        # equivalent predictions (within 25 %): the faster first
        changed = True
        while changed:
            changed = False
            for i in range(len(part) - 1):
                a, b = part[i], part[i + 1]
                if b.heading_deg <= EQUIVALENT_RATIO * a.heading_deg and b.time_s < a.time_s:
                    part[i], part[i + 1], changed = b, a, True
        ok += part
    if ok:
        best = ok[0]
    for i, x in enumerate(ok):
        x.rank = i + 1
        if x.not_predicted and best.not_predicted != x.not_predicted and not best.not_predicted:
            x.reasons.insert(0, f"predicted {x.heading_deg:.3g} deg, but not all of it: "
                                f"{', '.join(x.not_predicted)} (after every complete prediction)")
        elif i == 0:
            x.reasons.insert(0, f"best predicted heading: {x.heading_deg:.3g} deg (1 sigma) after "
                                f"{constraints.time_s:g} s, within 25 % of it after {x.time_s:g} s")
        elif x.heading_deg <= EQUIVALENT_RATIO * best.heading_deg:
            how = "same time, smaller or equal prediction first" if x.time_s == best.time_s else \
                f"placed on time: {x.time_s:g} s vs {best.time_s:g} s"
            x.reasons.insert(0, f"equivalent to {best.method} (within 25 %: {x.heading_deg:.3g} deg); {how}")
        elif best.heading_deg > 0:
            x.reasons.insert(0, f"{x.heading_deg / best.heading_deg:.3g} x the heading error of {best.method} "
                                f"({x.heading_deg:.3g} deg)")
        else:                    # the best predicts no error at all (error-free sensors): no ratio to give
            x.reasons.insert(0, f"{x.heading_deg:.3g} deg against {best.method}'s 0 deg")
        x.reasons.append("Table 2: " + TABLE2.get(x.method, ""))
    order = {"no heading": 0, "not allowed": 1, "impossible": 2}
    rest = sorted((x for x in cands if x.status != "ok"), key=lambda x: (order[x.status], x.method))
    return ok + rest


def verify(sc: Scenario, cands: list[Candidate], constraints: Constraints, runs: int = 5) -> dict:
    """Simulate the top candidate and the first clearly worse one; ``confirmed`` if the top's
    simulated |heading error| (RMS over ``runs``) is the smaller, and within 3 sigma of the
    larger of its budget and its strategy's own sigma."""
    ranked = [x for x in cands if x.rank is not None]
    if not ranked:
        raise ConfigError("recommend --verify: no strategy is possible for this scenario")
    top = ranked[0]
    alt = next((x for x in ranked[1:] if x.heading_deg >= CLEARLY_WORSE_RATIO * top.heading_deg), None)
    for x in [top] + ([alt] if alt else []):
        raw = copy.deepcopy(sc.raw)
        raw["duration_s"] = constraints.time_s
        raw["manoeuvre"] = _plan_tables(x.plan)
        raw.setdefault("strategy", {})["method"] = x.method
        raw.pop("expect", None)
        vsc = validate_scenario(raw, source=f"{sc.source} [{x.method}]")
        res = run_monte_carlo(vsc, runs)
        st = res["stats"]["heading_error_deg"]
        x.simulated = {"heading_error_rms_deg": st["rms"] if st else None,
                       "heading_sigma_deg": res["final"].get("heading_sigma_deg"), "runs": runs}
    e_top = top.simulated["heading_error_rms_deg"]
    bound = 3.0 * max(top.heading_deg, top.simulated["heading_sigma_deg"] or 0.0)
    consistent = e_top is not None and e_top <= bound
    better = alt is None or (e_top is not None and alt.simulated["heading_error_rms_deg"] is not None
                             and e_top < alt.simulated["heading_error_rms_deg"])
    return {"top": top.method, "alternative": alt.method if alt else None, "consistent": consistent,
            "better_than_alternative": better, "confirmed": bool(consistent and better)}


def candidate_json(x: Candidate) -> dict:
    """One candidate as ``recommend --json`` lists it."""
    return {"method": x.method, "rank": x.rank, "status": x.status, "predicted_heading_deg": x.heading_deg,
            "predicted_roll_deg": x.roll_deg, "time_to_final_s": x.time_s, "reasons": x.reasons,
            "plan": _plan_tables(x.plan), "simulated": x.simulated,
            "time_to_heading_sigma_s": x.time_to_sigma, "not_predicted": x.not_predicted}


def recommendation_json(sc: Scenario, c: Constraints, cands: list[Candidate], ver: dict | None = None) -> dict:
    """The ``recommend --json`` object: scenario, constraints, every candidate, the verification (or None)."""
    return {"scenario": sc.name, "constraints": c.__dict__, "candidates": [candidate_json(x) for x in cands],
            "verify": ver}


def format_recommendation(sc: Scenario, c: Constraints, cands: list[Candidate], ver: dict | None = None) -> str:
    """The ranking as text (the ``recommend`` output without ``--json``)."""
    lines = [f"recommend: {sc.name}  ({sc.imu.grade} IMU; sensors: {', '.join(sc.aiding) or 'none'}; "
             f"{c.describe()})",
             f"{'#':>2} {'method':<15} {'status':<12} {'heading 1s':>11} {'time':>7}  why"]
    for x in cands:
        h = "-" if x.heading_deg is None else f"{x.heading_deg:.4g}"
        t = "-" if x.time_s is None else f"{x.time_s:g}s"
        lines.append(f"{x.rank or '':>2} {x.method:<15} {x.status:<12} {h:>11} {t:>7}  {x.reasons[0] if x.reasons else ''}")
        for r in x.reasons[1:]:
            lines.append(f"{'':>49}  {r}")
    if ver:
        lines.append("verify (simulation):")
        for x in cands:
            if x.simulated:
                s = x.simulated
                lines.append(f"   {x.method:<15} predicted {x.heading_deg:.4g} deg   simulated |error| "
                             f"{s['heading_error_rms_deg']:.4g} deg (rms of {s['runs']})   strategy sigma "
                             f"{s['heading_sigma_deg'] if s['heading_sigma_deg'] is None else round(s['heading_sigma_deg'], 4)} deg")
        lines.append(f"   top choice {ver['top']} {'CONFIRMED' if ver['confirmed'] else 'NOT confirmed'} "
                     f"(consistent with its prediction: {ver['consistent']}; better than "
                     f"{ver['alternative'] or 'no clearly worse alternative'}: {ver['better_than_alternative']})")
    return "\n".join(lines)


__all__ = ["Constraints", "Candidate", "constraints_for", "plan_for", "recommend", "verify", "candidate_json",
           "recommendation_json", "format_recommendation"]
