"""``alignlab search``: a reduced version of the report's search, the baselines' physics,
and the identity between a plan's search score and the environment's return.

The full figures (budget 120 s, 40 trials, 3 seeds) are in ``docs/gym.md``; here the budgets
are 40-60 s and a handful of trials.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("optuna", reason="alignlab search needs optuna (the search extra)")

from alignlab.envs.cli.main import main  # noqa: E402
from alignlab.envs.gym import task as T  # noqa: E402
from alignlab.envs.gym.env import CarAlignEnv  # noqa: E402
from alignlab.envs.scenario.schema import load_scenario  # noqa: E402
from alignlab.envs.tools.search import (  # noqa: E402
    SearchSetup,
    best_scenario_raw,
    evaluate_plan,
    merge_holds,
    plan_from_params,
    search,
    vehicle_limits,
)
from alignlab.models.errors import ConfigError  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
MEMS = EXAMPLES / "search-mems-gnss.toml"
NAV = EXAMPLES / "search-navgrade.toml"


@pytest.mark.slow
def test_mems_gnss_search_beats_holding_still_and_moves():
    """MEMS IMU + GNSS: holding still gives no heading at all; the best plan found accelerates.

    8 trials: with 4 the best plan (a 306 deg turn at 1.6 deg/s) ended 0.995 below the acceleration run's return,
    the bound's edge, and 1.12 below once the track start removed the still gyro bias (its heading error 1.58 ->
    1.98 deg); the 8-trial search finds a plan 0.01 below it (heading 0.10 deg off)."""
    out = search(MEMS, budget_s=40.0, trials=8, seed=0)
    best, base = out["best"], out["baselines"]
    hold = base["hold still"]
    assert hold["abs_heading_error_deg"] == 180.0 and hold["heading_sigma_deg"] is None
    assert best["return"] > hold["return"] + 1.0
    assert best["abs_heading_error_deg"] < 5.0
    assert any("accelerate" in m or "turn" in m for m in best["plan"])
    assert best["return"] >= max(r["return"] for r in base.values()) - 1.0
    lim = vehicle_limits(load_scenario(MEMS))
    for p in [best["plan"], *(b["plan"] for b in base.values())]:
        assert_in_envelope(p, lim)
    assert best_scenario_raw(out)["seed"] == out["seeds"][0] == 0


@pytest.mark.slow
def test_navgrade_unaided_staying_still_beats_moving():
    """Navigation-grade IMU, no aiding: moving spoils the gyrocompass (no heading), holding still
    gives the Eq. 16 level (0.05 deg seclat per 0.01 deg/h of East gyro bias)."""
    out = search(NAV, budget_s=60.0, trials=1, seed=0)
    base = out["baselines"]
    hold, cruise, run = base["hold still"], base["cruise straight"], base["acceleration run"]
    assert hold["abs_heading_error_deg"] < 0.5 and hold["heading_sigma_deg"] < 0.3
    assert cruise["abs_heading_error_deg"] == 180.0          # never still long enough to gyrocompass
    assert hold["return"] > cruise["return"] + 2.0
    assert hold["return"] > run["return"]                    # the drive after the gyrocompass costs distance


def test_search_score_equals_the_environment_return():
    """A plan of 1 s primitives commanded through CarAlign-v0 and the same plan scored by the
    search (one scenario, the same seed) give the same reward terms."""
    env = CarAlignEnv(budget_s=20.0)
    env.reset(seed=4, options={"heading_deg": 30.0})      # the scenario's heading (the env draws one by default)
    acts = [0] * 4 + [2] * 6 + [5] * 3 + [1] * 2 + [3] * 5
    total = {"heading": 0.0, "time": 0.0, "distance": 0.0, "effort": 0.0}
    for a in acts:
        *_, term, _, info = env.step(a)
        for k, v in info["reward_terms"].items():
            total[k] += v
    assert term
    summ = info["episode_summary"]
    plan = [{m.key: (m.duration_s if m.kind in ("hold", "cruise") else _table(m))} for m in env.plan]
    setup = SearchSetup(raw=env.scenario.raw, budget_s=20.0, weights=env.weights, heading_ref_deg=env.heading_ref_deg,
                        aligned_sigma_deg=env.aligned_sigma_deg, end_when_aligned=False,
                        seeds=(summ["scenario_seed"],))
    res = evaluate_plan(setup, plan)
    for k in total:
        assert res["terms"][k] == pytest.approx(total[k], rel=1e-6, abs=1e-9), k
    assert res["distance_m"] == pytest.approx(summ["distance_m"], rel=1e-6)


def _table(m):
    if m.kind in ("accelerate", "decelerate"):
        return {"to_speed_mps": m.to_speed_mps, "over_s": m.duration_s}
    if m.kind == "turn":
        return {"by_deg": m.by_deg, "rate_dps": m.rate_dps}
    return {"by_deg": m.by_deg}


@pytest.mark.slow
def test_cli_writes_a_runnable_scenario_and_the_comparison(tmp_path, capsys):
    out = tmp_path / "best.toml"
    rc = main(["search", str(MEMS), "--budget-s", "20", "--trials", "2", "--validate-seeds", "1", "--out", str(out),
               "--json"])
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    assert set(res["baselines"]) >= {"hold still", "cruise straight"}
    assert res["best_scenario_file"] == str(out)
    assert res["validated"] and res["seeds"] == [1000] and "search_return" in res["best"]
    sc = load_scenario(out)                              # a valid scenario that alignlab run takes
    assert sc.duration_s == 20.0 and len(sc.manoeuvres) == len(res["best"]["plan"])
    assert sc.strategy.method == "gnss-inmotion"


def test_cli_bad_input_exit_2(capsys):
    assert main(["search", str(MEMS), "--trials", "0"]) == 2
    assert "--trials must be an integer >= 1, got 0" in capsys.readouterr().err
    assert main(["search", str(MEMS), "--weight", "speed=1", "--trials", "1", "--budget-s", "10"]) == 2
    assert "reward_weights.speed: unknown term" in capsys.readouterr().err


@pytest.mark.parametrize("text,what", [("", "vehicle.kind"), ("x = [", "not valid TOML"),
                                       ("name = 'b'\nduration_s = 10\n[vehicle]\nkind = 'car'\n[imu]\ngrade = 'x'\n[strategy]\n", "imu.grade")])
def test_cli_bad_scenario_names_the_file(capsys, tmp_path, text, what):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    assert main(["search", str(p), "--trials", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"alignlab search: {p}: ") and what in err[0], err


def test_heading_reference_follows_the_sensors():
    mems = load_scenario(MEMS)
    nav = load_scenario(NAV)
    # GNSS SPS 1.5 m, a 10 m/s change, 60 s either side (budget 120 s): each side's velocity from two
    # fixes sqrt(2) 1.5 / 60 = 0.0354 m/s, both sides 0.05 m/s, / 10 m/s = 5 mrad = 0.2865 deg
    assert T.heading_reference_deg(mems) == pytest.approx(0.28648, abs=1e-5)
    # navigation grade: Eq. 17 with the gyro bias instability, at 45 deg
    from alignlab.estimator.budget.equations import eq17_heading_sigma_rad

    ref = float(eq17_heading_sigma_rad(nav.imu.gyro.bias_instability, nav.lat_rad)) * 57.29577951308232
    assert T.heading_reference_deg(nav) == pytest.approx(max(0.01, ref), rel=1e-9)
    with pytest.raises(ConfigError, match="vehicle.kind"):
        search({"vehicle": {"kind": "bike"}}, budget_s=10.0, trials=1)


def assert_in_envelope(plan: list[dict], lim) -> None:
    """Every manoeuvre of ``plan`` within the environment's envelope: speed, acceleration, lateral
    acceleration (the cap), the vehicle's own turn limits; no two consecutive holds."""
    v = 0.0
    env = lim.envelope
    for i, m in enumerate(plan):
        (k, x), = m.items()
        if k == "hold_s":
            assert i == 0 or "hold_s" not in plan[i - 1], plan
            v = 0.0
        elif k in ("accelerate", "decelerate"):
            assert x["to_speed_mps"] <= lim.max_speed_mps + 1e-9
            assert abs(x["to_speed_mps"] - v) / x["over_s"] <= lim.max_accel_mps2 + 1e-9, m
            v = x["to_speed_mps"]
        elif k == "turn":
            assert v * np.radians(x["rate_dps"]) <= env.lateral_mps2 + 1e-9, (m, v)
            assert x["rate_dps"] <= env.vehicle.max_turn_rate_dps(v)[0] + 1e-9


@pytest.mark.parametrize("example", [MEMS, NAV])
def test_plans_stay_in_the_envelope(example):
    # the whole parameter space, sampled (no simulation): turns at most 3 m/s^2 sideways (the car's
    # cap, well inside its 0.8 g), ramps at most 1.25 m/s^2, at most 15 m/s, holds merged
    lim = vehicle_limits(load_scenario(example))
    assert lim.max_speed_mps == 15.0 and lim.max_accel_mps2 == pytest.approx(1.25)
    rng = np.random.default_rng(0)
    for _ in range(300):
        p = {"hold0_s": rng.uniform(0, 60), "mode": rng.choice(["static", "move"]), "rotations": int(rng.integers(0, 3)),
             "rotate_deg": float(rng.choice([90.0, 180.0, -180.0, 270.0])), "speed_mps": rng.uniform(1, 15),
             "accel_s": rng.uniform(1, 30), "turn_deg": rng.uniform(-360, 360), "turn_rate_frac": rng.uniform(0.1, 1),
             "cruise_s": rng.uniform(0, 40), "stop": bool(rng.integers(0, 2)), "hold1_s": rng.uniform(1, 40),
             "cycles": int(rng.integers(1, 3))}
        assert_in_envelope(plan_from_params(p, lim, 120.0), lim)
    tight = vehicle_limits(load_scenario(example), max_lateral_accel_mps2=1.0)
    assert tight.max_turn_rate_dps(14.8) == pytest.approx(np.degrees(1.0 / 14.8))      # 3.9 deg/s at 14.8 m/s


def test_consecutive_holds_are_merged():
    assert merge_holds([{"hold_s": 10.0}, {"hold_s": 5.5}, {"cruise_s": 1.0}, {"cruise_s": 2.0}, {"hold_s": 1.0}]) == \
        [{"hold_s": 15.5}, {"cruise_s": 3.0}, {"hold_s": 1.0}]
    lim = vehicle_limits(load_scenario(MEMS))
    p = {"hold0_s": 30.0, "mode": "static", "rotations": 0, "rotate_deg": 90.0}
    assert plan_from_params(p, lim, 120.0) == [{"hold_s": 120.0}]          # was hold 30 s, hold 90 s
