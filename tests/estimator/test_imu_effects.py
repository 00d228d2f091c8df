"""The IMU's newer error terms seen through alignment (Monte Carlo on one reused vehicle truth).

* Warm-up: a random accelerometer turn-on transient per run; the inertial-frame
  heading error of each draw follows the paper's Eq. 30-31 for that draw's North
  bias derivative.
* Multi-position with the navigation grade (functions for benchmarks/imu_alignment.py;
  CI checks the paper row through the paper suite, 150 draws).
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from alignlab.envs.run.runner import Run
from alignlab.envs.scenario.schema import builtin_dir, validate_scenario
from alignlab.estimator.budget import equations as B
from alignlab.models import units
from tests.conftest import truth_for
from tests.estimator.test_fine import variant_of

TAU_W = 3000.0  # s: warm-up time constant, 10 x the window
WARMUP_DRAWS = 15


def paper(name: str) -> dict:
    """A scenario of the built-in paper suite, as a dict."""
    with open(builtin_dir() / "paper" / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


def _draws(d: dict, n: int):
    sc = validate_scenario(d)
    out = []
    for i in range(n):
        r = Run(sc, run_index=i, truth=truth_for(sc))
        res = r.run()
        out.append((res["final"], r.imu.true_errors))
    return sc, out


@pytest.mark.slow
def test_warmup_inertial_frame_heading_follows_eq30_31():
    """Per draw: heading error = bdot_N / (Omega cos L g) (Eq. 30), bdot_N the drawn warm-up's mean North
    derivative over the 300 s window, within 20 %; WARMUP_DRAWS draws of a 1.5 mg / 3000 s transient (0.5 ug/s).

    Each draw is held to its own prediction (not a sampling statistic): 15 draws (30 before; half the cost)
    still hold predictions of both signs above 0.1 deg, so a sign error (every big draw off by 200 %) or a
    factor 2 in Eq. 30 (50 % or 100 % off) fails the 20 % per-draw check."""
    d = variant_of(paper("north-accel-bias-derivative"),
                   imu={"accel": {"warmup_mg": 1.5, "warmup_time_s": TAU_W}})
    d["imu"]["accel"].pop("bias_drift_mgps")
    sc, draws = _draws(d, WARMUP_DRAWS)
    T = float(sc.duration_s)
    lat = sc.lat_rad
    psi = math.radians(sc.vehicle.heading_deg)
    err, pred = [], []
    for fin, te in draws:
        slope_b = te["accel_warmup"] * (-math.expm1(-T / TAU_W)) / T  # mean derivative over the window, m/s^3
        n_comp, _ = B.project_body_to_nw(slope_b[:2], psi)
        pred.append(math.degrees(B.eq30_heading_error_from_accel_bias_drift_rad(n_comp, lat, sc.site.height_m)))
        err.append(fin["heading_error_deg"])
    err, pred = np.array(err), np.array(pred)
    print(f"\nwarm-up, {WARMUP_DRAWS} draws: heading RMS {_rms(err):.4f} deg, Eq. 30 on the drawn derivatives {_rms(pred):.4f} deg, "
          f"slope {float(err @ pred / (pred @ pred)):.3f}, worst |err / pred - 1| "
          f"{np.max(np.abs(err[np.abs(pred) > 0.1] / pred[np.abs(pred) > 0.1] - 1)):.3f}")
    # the transient is a real random draw: sizeable predictions, of both signs (each sign above 0.1 deg)
    assert np.sqrt(np.mean(pred**2)) > 0.2 and pred.min() < -0.1 and pred.max() > 0.1
    big = np.abs(pred) > 0.1
    np.testing.assert_allclose(err[big], pred[big], rtol=0.20)
    # over the draws: RMS and least-squares slope within 20 %
    assert np.sqrt(np.mean(err**2)) == pytest.approx(np.sqrt(np.mean(pred**2)), rel=0.20)
    assert float(err @ pred / (pred @ pred)) == pytest.approx(1.0, abs=0.20)
    # the paper's rounded constant: 8.5e4 deg seclat per m/s^3, 1 ug/s -> 0.85 deg
    assert B.paper_eq31_heading_seclat_deg(units.UG_TO_MPS2) == pytest.approx(0.85, rel=0.03)


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def multi_position_navigation_grade(n: int) -> dict:
    """The paper's two-position row (navigation grade, fixed 0.03/0.05 deg/h bias): heading RMS over ``n`` draws
    and the budget: Eq. 17 with B plus the ARW row (Eq. 39 by position), the scale factor over the rotation, and
    the accelerometer floor's in-window derivative (Eq. 31 on 1.69 B / T: the flat floor makes it as large as the
    Eq. 17 row).  Measured 0.0334 deg against 0.0371 (-10 %) over 100 draws; without the derivative row the budget
    says 0.0292 (+14 %).  CI checks the same row through the paper suite's ``[expect]`` (150 draws, 15 %:
    tests/envs/test_suite.py); ``python benchmarks/imu_alignment.py`` prints this breakdown."""
    import dataclasses

    from alignlab.envs.run.budget import budget_inputs
    from alignlab.estimator.budget.scenario import contributions

    sc, draws = _draws(paper("east-gyro-bias-instability"), n)
    inp, _ = budget_inputs(sc)
    full = contributions(dataclasses.replace(inp, accel_instability_derivative=True))
    rows = {r["equation"]: r["heading_deg"] for r in full["contributions"]}
    eq17 = math.degrees(B.eq17_heading_sigma_rad(sc.imu.gyro.bias_instability, sc.lat_rad))
    assert rows["Eq. 17"] == pytest.approx(eq17)
    return {"draws": n, "heading_rms_deg": _rms([f["heading_error_deg"] for f, _ in draws]),
            "budget_deg": full["total"]["heading_deg"], "rows_deg": rows,
            "budget_without_derivative_deg": contributions(inp)["total"]["heading_deg"]}


def multi_position_b_dominated(n: int) -> dict:
    """A B-dominated two-position variant (ARW 0.00002 deg/sqrt(h), accelerometer and random-walk terms off,
    100 s, rotation, 90 s): the share of B the in-run bias leaves in the heading over ``n`` draws, and the
    closed form: half the difference of the two position means of a flat floor (0.52 B here: more than the
    adjacent 0.47 B because of the 30 s rotation).  Measured 0.65 B over 100 draws (0.75 B over 40): the filter's
    heading is not exactly the difference of the means, and with one Gauss-Markov process instead of the floor
    the filter left 0.62 B (30 draws) where the half-difference is 0.14 B, so this figure does not separate the
    two bias models: the floor's window difference is checked where it can fail, on the IMU itself
    (tests/models/test_imu_noise.py, closed form against simulation).  A benchmark figure only:
    ``python benchmarks/imu_alignment.py``."""
    from alignlab.envs.run.budget import scenario_budget
    from alignlab.models.sensors import imu as imu_mod
    from alignlab.models.sensors.imu_noise import window_difference_sigma

    d = variant_of(paper("east-gyro-bias-instability"), duration_s=220,
                   manoeuvre=[{"hold_s": 100}, {"rotate": {"by_deg": 180}}, {"hold_s": 100}],
                   imu={"gyro": {"arw_dpsh": 0.00002, "rrw_dphpsh": 0.0},
                        "accel": {"bias_instability_mg": 0.0, "acrw_ugpsh": 0.0}})
    d.pop("expect")
    sc, draws = _draws(d, n)
    err = np.array([f["heading_error_deg"] for f, _ in draws])
    g = sc.imu.gyro
    eq17 = math.degrees(B.eq17_heading_sigma_rad(g.bias_instability, sc.lat_rad))
    bud = scenario_budget(sc)
    others = math.sqrt(max(bud["total"]["heading_deg"] ** 2 - eq17**2, 0.0))  # the scale factor over the rotation
    share = math.sqrt(max(_rms(err) ** 2 - others**2, 0.0)) / eq17
    # the rotation ends at 129.6 s (the truth's heading); the floor's band at 200 Hz
    lo = max(imu_mod.FLICKER_LO_INTERVALS / sc.imu.rate_hz, imu_mod.FLICKER_LO_S)
    half = 0.5 * window_difference_sigma(1.0, (0.0, 100.0), (129.6, 220.0), lo, imu_mod.FLICKER_HI_PER_TAU * g.flicker_tau_s)
    return {"draws": n, "heading_rms_deg": _rms(err), "eq17_deg": eq17, "other_rows_deg": others,
            "share_of_b": share, "closed_form_share_of_b": half}


def test_budget_warmup_rows():
    """The warm-up rows: Eq. 31 on the mean derivative, Eq. 16 on the mean value; absent when no transient."""
    from alignlab.estimator.budget.scenario import BudgetInputs, contributions, warmup_mean_rate, warmup_mean_value

    L = math.radians(45.0)
    base = dict(method="inertial-frame", lat_rad=L, duration_s=300.0, gyro_bias_repeatability_rps=1e-8)
    rows0 = contributions(BudgetInputs(**base))["contributions"]
    assert not any("warm-up" in r["source"] for r in rows0)
    a = 1.5 * units.MG_TO_MPS2
    inp = BudgetInputs(**base, accel_warmup_mps2=a, accel_warmup_time_s=TAU_W,
                       gyro_warmup_rps=0.01 * units.DPH_TO_RPS, gyro_warmup_time_s=600.0)
    rows = {r["source"]: r for r in contributions(inp)["contributions"]}
    slope = a * -math.expm1(-300.0 / TAU_W) / 300.0
    assert warmup_mean_rate(a, TAU_W, 300.0) == pytest.approx(slope)
    assert slope == pytest.approx(a / TAU_W * (1 - 300.0 / (2 * TAU_W)), rel=2e-3)  # + x^2 / 6 = 0.0017
    r = rows["North accelerometer warm-up (mean derivative)"]
    assert r["heading_deg"] == pytest.approx(math.degrees(slope / (7.292115e-5 * math.cos(L) * 9.8062)), rel=2e-3)
    # the gyro: mean of 1 - exp(-t / 600) over 300 s = 1 - 2 (1 - e^-0.5) = 0.2131
    assert warmup_mean_value(1.0, 600.0, 300.0) == pytest.approx(1 - 2 * (1 - math.exp(-0.5)), rel=1e-12)
    g = rows["East gyro warm-up (mean over the window)"]["heading_deg"]
    assert g == pytest.approx(math.degrees(B.eq16_heading_sigma_rad(0.2131 * 0.01 * units.DPH_TO_RPS, L)), rel=1e-3)


def test_flicker_slope_constant_and_the_derivative_row():
    """1.69 B / T: the least-squares slope over T of the IMU model's flat-floor bank (scale-free inside its band),
    and the opt-in budget row: Eq. 30 on it, averaged over the positions of a multi-position plan."""
    from alignlab.estimator.budget.scenario import BudgetInputs, contributions
    from alignlab.models.sensors.imu_noise import flicker_components

    tc, sg = flicker_components(1.0, 3.6e5)
    for T in (60.0, 290.0, 900.0):
        n = 800
        t = (np.arange(n) + 0.5) * T / n
        w = (t - T / 2) * 12.0 / T**3 * (T / n)  # least-squares slope weights
        D = np.abs(t[:, None] - t[None, :])
        var = sum(s * s * (w @ np.exp(-D / c) @ w) for c, s in zip(tc, sg, strict=True))
        assert math.sqrt(var) * T == pytest.approx(B.FLICKER_SLOPE_PER_B, rel=0.02)
    L = math.radians(45.0)
    ba = 0.005 * units.MG_TO_MPS2
    base = dict(method="multi-position", lat_rad=L, duration_s=600.0, accel_bias_instability_mps2=ba,
                static_periods=((280.0, 0.0), (303.0, math.pi)))
    off = {r["source"] for r in contributions(BudgetInputs(**base))["contributions"]}
    rows = {r["source"]: r for r in contributions(BudgetInputs(**base, accel_instability_derivative=True))[
        "contributions"]}
    key = "North accelerometer bias instability, in-window derivative"
    assert key not in off and key in rows
    d = math.hypot(1.69 * ba / 280.0, 1.69 * ba / 303.0) / 2.0
    assert rows[key]["heading_deg"] == pytest.approx(
        math.degrees(B.eq30_heading_error_from_accel_bias_drift_rad(d, L, 0.0)), rel=1e-9)
    assert rows[key]["heading_deg"] == pytest.approx(0.0228, abs=5e-4)  # the paper scenario's row
