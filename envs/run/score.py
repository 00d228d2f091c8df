"""Scoring: an estimate against the truth, a run against its ``[expect]`` section, Monte Carlo statistics.

Everything that turns results into numbers to judge them by lives here:

* :func:`score_estimate` -- the contracted ``final`` object of one instant (errors are estimate minus
  truth, angles wrapped to (-180, 180] deg; sigmas in deg; None where a quantity is not estimated);
* :func:`time_to_sigma` -- the first time the heading sigma falls below each of
  :data:`SIGMA_LEVELS_DEG` (run and replay ``final``, ``review``'s ``time_to_accuracy``);
* :func:`stats` -- mean, std and RMS of each final error over Monte Carlo runs;
* :func:`check_expectations` (the single-run ``[expect]`` keys, :func:`budget_check` for
  ``budget_rel_tol``), :func:`monte_carlo_check` (``expect.runs``: the RMS over the draws against the
  budget) and :func:`expect_block` (both, as ``alignlab run`` reports them).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from alignlab.envs.run.budget import predicted_heading, scenario_budget
from alignlab.envs.scenario.schema import Scenario
from alignlab.models import earth
from alignlab.models.rotations import dcm_to_euler
from alignlab.models.truth import TruthChunk
from alignlab.models.units import RAD_TO_DEG, wrap_deg

#: the attitude angles, in the order every result lists them
ANGLES = ("heading", "roll", "pitch")
#: final errors whose Monte Carlo statistics are reported
ERROR_KEYS = ("heading_error_deg", "roll_error_deg", "pitch_error_deg", "velocity_error_mps", "position_error_m")
#: heading one-sigma levels (deg) whose first crossing is reported
SIGMA_LEVELS_DEG = (1.0, 0.1)


# --------------------------------------------------------------------------- one instant


def deg_or_none(x: float | None) -> float | None:
    """An angle in rad as degrees, or None when it is not estimated (None or not finite)."""
    return None if x is None or not np.isfinite(x) else float(x * RAD_TO_DEG)


def finite_or_none(x: Any) -> Any:
    """``x``, or None for a non-finite float (JSON has no NaN)."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def attitude_errors_deg(est: Any, C_true: np.ndarray) -> tuple[float | None, float | None, float | None]:
    """Heading, roll, pitch errors (estimate minus truth, deg, wrapped); None where not estimated.

    Parameters
    ----------
    est : Estimate -- ``heading_rad``, ``roll_rad``, ``pitch_rad`` (nan when not estimated)
    C_true : ndarray, shape (3, 3) -- the true ``C_nb``
    """
    r, p, h = dcm_to_euler(C_true)

    def err(e, t):
        if e is None or not np.isfinite(e):
            return None
        return float(wrap_deg((e - t) * RAD_TO_DEG))

    return err(est.heading_rad, h), err(est.roll_rad, r), err(est.pitch_rad, p)


def verdict_fields(est: Any) -> dict:
    """The ``final`` keys ``valid`` (bool) and ``warnings`` (list of str) of an estimate (DESIGN.md);
    an estimate without them is valid with no warnings."""
    return {"valid": bool(getattr(est, "valid", True)), "warnings": [str(w) for w in getattr(est, "warnings", ())]}


def verdict_lines(final: Mapping[str, Any], indent: str = "  ") -> list[str]:
    """The verdict of a ``final`` as text lines (the text summaries of ``run``, ``demo`` and ``replay``):
    ``valid`` or ``INVALID``, then one line per warning."""
    lines = [f"{indent}verdict  {'valid' if final.get('valid', True) else 'INVALID'}"]
    lines += [f"{indent}warning  {w}" for w in final.get("warnings") or ()]
    return lines


def score_estimate(est: Any, truth: TruthChunk) -> dict:
    """The contracted ``final`` object for an estimate against the truth at the end of ``truth``.

    Keys: ``{heading,roll,pitch}_error_deg``, ``{heading,roll,pitch}_sigma_deg``, ``velocity_error_mps``
    (norm, m/s), ``position_error_m`` (norm, m; with ``horizontal_position_error_m``), and the
    estimated ``{heading,roll,pitch}_deg``; None where the estimate has no such quantity.  The verdict
    (``valid``, ``warnings``: :func:`verdict_fields`) is added to the run's ``final`` only, not to each row.
    """
    he, re, pe = attitude_errors_deg(est, truth.C_nb[-1])
    out = {
        "heading_error_deg": he, "roll_error_deg": re, "pitch_error_deg": pe,
        "heading_sigma_deg": deg_or_none(est.heading_sigma_rad), "roll_sigma_deg": deg_or_none(est.roll_sigma_rad),
        "pitch_sigma_deg": deg_or_none(est.pitch_sigma_rad),
        "velocity_error_mps": None, "position_error_m": None,
        "heading_deg": deg_or_none(est.heading_rad), "roll_deg": deg_or_none(est.roll_rad),
        "pitch_deg": deg_or_none(est.pitch_rad),
    }
    if est.v_n is not None:
        out["velocity_error_mps"] = float(np.linalg.norm(np.asarray(est.v_n) - truth.v_n[-1]))
    if est.lat_rad is not None and est.lon_rad is not None and est.h_m is not None:
        d = earth.local_offset_m(truth.lat_rad[-1], truth.lon_rad[-1], truth.h_m[-1], est.lat_rad, est.lon_rad, est.h_m)
        out["position_error_m"] = float(np.linalg.norm(d))
        out["horizontal_position_error_m"] = float(np.hypot(d[0], d[1]))
    return out


# --------------------------------------------------------------------------- time to accuracy


def time_to_sigma(t_s: Sequence[float], heading_sigma_deg: Sequence[float | None],
                  levels_deg: Sequence[float] = SIGMA_LEVELS_DEG) -> list[float | None]:
    """First time the heading sigma is below each level (None if never).

    Parameters
    ----------
    t_s : (n,) s -- times of the sigmas
    heading_sigma_deg : (n,) deg -- heading one-sigma; None or NaN where there is no heading
    levels_deg : the levels, deg

    Returns
    -------
    list, one entry per level: the first ``t_s`` with sigma < level, s, or None
    """
    out: list[float | None] = []
    for lv in levels_deg:
        out.append(next((float(ti) for ti, si in zip(t_s, heading_sigma_deg, strict=True)
                         if si is not None and si < lv), None))
    return out


def time_to_sigma_fields(timeline: Mapping[str, Sequence]) -> dict[str, float | None]:
    """The ``final`` keys ``time_to_heading_sigma_<level>_deg_s`` of a run's or a replay's timeline."""
    times = time_to_sigma(timeline["t_s"], timeline["heading_sigma_deg"])
    return {f"time_to_heading_sigma_{lv:g}_deg_s": t for lv, t in zip(SIGMA_LEVELS_DEG, times, strict=True)}


# --------------------------------------------------------------------------- Monte Carlo


def stats(finals: list[dict]) -> dict:
    """mean, std, rms of each final error, and the fraction of runs with |heading error| <= 3 sigma.

    ``std`` and ``rms`` are both population values over the ``n`` draws (divide by ``n``), so
    ``rms**2 == mean**2 + std**2`` exactly; ``std_sample`` is the sample standard deviation (divide by
    ``n - 1``, the unbiased variance estimate; 0 for one draw).  README "JSON extensions"."""
    out: dict = {"runs": len(finals)}
    for k in ERROR_KEYS:
        v = np.array([f[k] for f in finals if f.get(k) is not None], dtype=float)
        if len(v) == 0:
            out[k] = None
            continue
        out[k] = {"mean": float(np.mean(v)), "std": float(np.std(v)),
                  "std_sample": float(np.std(v, ddof=1)) if len(v) > 1 else 0.0,
                  "rms": float(np.sqrt(np.mean(v * v))), "n": int(len(v))}
    pairs = [(f["heading_error_deg"], f["heading_sigma_deg"]) for f in finals
             if f.get("heading_error_deg") is not None and f.get("heading_sigma_deg") is not None]
    out["heading_within_3sigma_fraction"] = (
        float(np.mean([abs(e) <= 3.0 * s for e, s in pairs])) if pairs else None)
    for k, sk in (("heading", "heading_sigma_deg"), ("roll", "roll_sigma_deg"), ("pitch", "pitch_sigma_deg")):
        z = [f[f"{k}_error_deg"] / f[sk] for f in finals
             if f.get(f"{k}_error_deg") is not None and f.get(sk) not in (None, 0.0)]
        out[f"{k}_normalized_rms"] = float(math.sqrt(np.mean(np.square(z)))) if z else None
    return out


# --------------------------------------------------------------------------- [expect]


def check_expectations(sc: Scenario, final: dict) -> list[str]:
    """Failed ``[expect]`` checks of one run, as sentences (empty: all hold or none given)."""
    if sc.expect is None:
        return []
    fails = verdict_check(sc.expect.valid, final)
    for key, limit in sc.expect.model_dump(exclude_none=True).items():
        if key == "valid":
            continue
        if key == "budget_rel_tol":
            fails += budget_check(sc, final, limit)
            continue
        name = key.removesuffix("_max")
        value = final.get(name)
        if value is None:
            fails.append(f"{name} is not available from method {sc.strategy.method!r} (expect.{key} = {limit:g})")
        elif abs(value) > limit:
            fails.append(f"|{name}| = {abs(value):.4g} > expect.{key} = {limit:g}")
    return fails


def verdict_check(expected: bool | None, final: dict) -> list[str]:
    """``[expect] valid``: the verdict of one run (``final.valid``; a final without it counts as valid).

    ``expected`` None or True: an invalid result fails, naming its warnings; False: a valid result fails
    (the scenario demonstrates a case the strategy must flag).
    """
    valid = bool(final.get("valid", True))
    want = True if expected is None else bool(expected)
    if valid == want:
        return []
    if not valid:
        why = "; ".join(final.get("warnings") or ()) or "no warning given"
        return [f"the result is invalid ({why}); set expect.valid = false if that is the point of the scenario"]
    return ["the result is valid, but expect.valid = false: the strategy did not flag the case"]


def budget_check(sc: Scenario, final: dict, rel_tol: float) -> list[str]:
    """``[expect] budget_rel_tol``: |simulated - predicted| <= rel_tol * |predicted| on the heading.

    The prediction is the signed sum of the fixed (deterministic) heading rows of the
    budget, compared with the signed simulated heading error, so that a sign error
    fails.  The scenario must be built so that those rows dominate (its random rows
    below a third of them); otherwise a single run cannot be compared with a
    one-sigma value and the check reports that.
    """
    b = scenario_budget(sc)
    _, fixed, rand = predicted_heading(b)
    sim = final.get("heading_error_deg")
    if sim is None:
        return [f"heading_error_deg is not available from method {sc.strategy.method!r} (expect.budget_rel_tol)"]
    if not abs(fixed) > 3.0 * rand:
        return [f"expect.budget_rel_tol: the heading budget is not dominated by fixed rows (fixed {fixed:.4g} deg, "
                f"random RSS {rand:.4g} deg); a single run cannot be compared with a one-sigma prediction"]
    if abs(sim - fixed) > rel_tol * abs(fixed):
        return [f"heading error {sim:+.4g} deg vs budget {fixed:+.4g} deg: off by "
                f"{100 * abs(sim - fixed) / abs(fixed):.1f}% > expect.budget_rel_tol = {100 * rel_tol:g}%"]
    return []


def monte_carlo_check(sc: Scenario, finals: list[dict], total: dict | None) -> tuple[dict, list[str]]:
    """The ``expect.runs`` check: per angle of ``expect.rms_angles``, the RMS final error over the
    draws against the budget's combined one-sigma total (``budget --json`` ``total``).

    ``|RMS - total| <= budget_rel_tol * total``.  The total is ``sqrt((sum of fixed)^2 + sum of
    sigma^2)`` (budget_scenario), the RMS a Monte Carlo estimates, E[(d + n)^2] = d^2 + sigma^2.
    The RMS of N draws of a zero-mean Gaussian error has a relative sampling standard deviation
    of about ``1 / sqrt(2 N)`` (chi distribution with N degrees of freedom), reported as
    ``rms_sigma_deg``.

    Parameters
    ----------
    sc : the validated scenario (its ``expect.runs`` set)
    finals : the ``final`` objects of runs 0 .. N-1, in run order
    total : the budget's ``total`` (deg per angle, None where the budget is silent), or None

    Returns
    -------
    (summary, failures) : summary ``{"runs", "rel_tol", "angles": {angle: {"predicted_deg",
        "rms_deg", "rms_sigma_deg", "mean_deg", "diff_rel"}}}``; failures as sentences
    """
    e = sc.expect
    n = len(finals)
    out: dict = {"runs": n, "rel_tol": e.budget_rel_tol, "angles": {}}
    fails: list[str] = []
    for ang in e.monte_carlo_angles:
        key = f"{ang}_error_deg"
        vals = [f.get(key) for f in finals]
        pred = None if total is None else total.get(f"{ang}_deg")
        if any(v is None for v in vals):
            fails.append(f"{key} is not available from method {sc.strategy.method!r} in every run "
                         f"(expect.runs = {e.runs})")
            continue
        v = np.asarray(vals, dtype=float)
        rms = float(np.sqrt(np.mean(v * v)))
        row = {"predicted_deg": pred, "rms_deg": rms, "rms_sigma_deg": rms / math.sqrt(2.0 * n),
               "mean_deg": float(np.mean(v)), "diff_rel": None}
        out["angles"][ang] = row
        if pred is None or not pred > 0:
            fails.append(f"the budget predicts no {ang} for method {sc.strategy.method!r}: the {ang} RMS of {n} runs "
                         f"({rms:.4g} deg) has nothing to be compared with (expect.rms_angles)")
            continue
        row["diff_rel"] = (rms - pred) / pred
        if abs(rms - pred) > e.budget_rel_tol * pred:
            fails.append(f"{ang} RMS over {n} runs {rms:.4g} deg (+- {row['rms_sigma_deg']:.2g}) vs budget "
                         f"{pred:.4g} deg: off by {100 * row['diff_rel']:+.1f}% > expect.budget_rel_tol = "
                         f"{100 * e.budget_rel_tol:g}%")
    return out, fails


def expect_block(sc: Scenario, res: dict) -> dict:
    """The ``"expect"`` entry of a run result: ``[expect]`` on run 0; with ``expect.runs`` and a Monte
    Carlo (``res["runs"]`` of 2 draws or more, ``alignlab run --runs N``), also the RMS over the draws
    against the budget (the check ``alignlab suite`` makes).

    Returns
    -------
    ``{}`` without ``[expect]``, else ``{"expect": {"passed", "failures"[, "monte_carlo"]}}``
    """
    if sc.expect is None:
        return {}
    fails = check_expectations(sc, res["final"])
    out: dict = {"passed": not fails, "failures": fails}
    if sc.expect.runs is not None and len(res.get("runs") or ()) >= 2:
        summary, mc_fails = monte_carlo_check(sc, res["runs"], scenario_budget(sc)["total"])
        if summary["runs"] != sc.expect.runs:
            summary["note"] = f"{summary['runs']} runs given by --runs; the scenario asks for {sc.expect.runs}"
        fails += mc_fails
        out.update(passed=not fails, failures=fails, monte_carlo=summary)
    return {"expect": out}
