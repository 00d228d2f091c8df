"""alignlab recommend on three contrasting scenarios: the order of the paper's Table 2, and --verify
confirming the top choice in simulation."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from alignlab.envs.cli.main import main
from alignlab.envs.scenario.schema import load_scenario
from alignlab.envs.tools.recommend import constraints_for, recommend
from alignlab.models.errors import ConfigError

DATA = Path(__file__).parents[1] / "data" / "recommend"
INERTIAL = {"gyrocompass", "inertial-frame", "static-fine"}


def _rank(capsys, argv) -> tuple[int, dict]:
    code = main(["recommend", *argv, "--json"])
    return code, json.loads(capsys.readouterr().out)


def _order(d) -> list[str]:
    return [c["method"] for c in sorted((c for c in d["candidates"] if c["rank"]), key=lambda c: c["rank"])]


def _status(d) -> dict:
    return {c["method"]: c["status"] for c in d["candidates"]}


@pytest.mark.slow
def test_navigation_grade_parked(capsys):
    """Table 2: a North-finding IMU parked finds North with its inertial sensors; the magnetometer is worse."""
    code, d = _rank(capsys, [str(DATA / "nav-parked.toml"), "--verify", "--verify-runs", "3"])
    order = _order(d)
    assert order[0] in INERTIAL and set(order[:3]) == INERTIAL and order.index("magnetometer") == 3
    st = _status(d)
    assert st["gnss-inmotion"] == st["gnss-odometer"] == st["multi-position"] == "not allowed"
    top, mag = d["candidates"][0], next(c for c in d["candidates"] if c["method"] == "magnetometer")
    # navigation grade: 0.01 deg/h -> 3.8093 * 0.01 / cos45 = 0.05387 deg (Eq. 16) dominates; ARW adds 0.0373
    assert top["predicted_heading_deg"] == pytest.approx(0.0656, rel=0.01)
    assert mag["predicted_heading_deg"] > 2.0 * top["predicted_heading_deg"]
    assert code == 0 and d["verify"]["confirmed"] and d["verify"]["alternative"] == "magnetometer"
    assert top["simulated"]["heading_error_rms_deg"] < mag["simulated"]["heading_error_rms_deg"]


@pytest.mark.slow
def test_mems_rtk_car_may_drive(capsys):
    """Table 2: a MEMS IMU cannot gyrocompass; with RTK GNSS and a car allowed to drive, the displacement
    methods (speed or acceleration measurement) beat the magnetometer."""
    code, d = _rank(capsys, [str(DATA / "mems-rtk-car.toml"), "--verify", "--verify-runs", "1"])
    order = _order(d)
    assert set(order[:2]) == {"gnss-inmotion", "gnss-odometer"} and order[2] == "magnetometer"
    st = _status(d)
    assert st["gyrocompass"] == st["inertial-frame"] == st["static-fine"] == "impossible"
    gc = next(c for c in d["candidates"] if c["method"] == "gyrocompass")
    assert "exceeds the horizontal Earth rate" in gc["reasons"][0]  # 180 deg/h vs 15.04 cos45 = 10.6 deg/h
    # the first candidate predicted >= 2x worse: the acceleration method (it stops improving on the
    # straight line, Eq. 45-46, while the speed method goes on, Eq. 49)
    assert code == 0 and d["verify"]["confirmed"] and d["verify"]["alternative"] == "gnss-inmotion"


def _quadrotor_args() -> list[str]:
    """The quadrotor once the validator accepts it; until then a car with the same sensors that may
    neither drive nor rotate."""
    p = str(DATA / "mems-quadrotor.toml")
    try:
        load_scenario(p)
        return [p]
    except ConfigError as e:
        if "vehicle.kind" not in str(e):
            raise
        return [p, "--set", 'vehicle.kind="car"', "--forbid", "drive", "--forbid", "rotate"]


@pytest.mark.slow
def test_mems_quadrotor_with_magnetometer(capsys):
    """Table 2: a small drone with a MEMS IMU and no long baseline: the magnetometer (gyrocompass impossible
    with MEMS gyros, no dual antenna, no driving)."""
    code, d = _rank(capsys, [*_quadrotor_args(), "--verify", "--verify-runs", "3"])
    assert _order(d)[0] == "magnetometer"
    st = _status(d)
    assert st["gyrocompass"] == st["inertial-frame"] == "impossible" and st["dual-antenna"] == "impossible"
    assert st["gnss-inmotion"] == st["gnss-odometer"] == "not allowed"
    assert code == 0 and d["verify"]["confirmed"]


def test_constraints_override_the_plan():
    sc = load_scenario(DATA / "mems-rtk-car.toml")
    c = constraints_for(sc)
    assert c.drive and c.accelerate and not c.rotate and c.time_s == 120.0
    c = constraints_for(sc, time_s=60.0, forbid=["drive"])
    assert not c.drive and not c.accelerate and c.time_s == 60.0
    ranked = [x.method for x in recommend(sc, c) if x.rank]
    assert ranked == ["magnetometer"]


def test_recommend_text_output(capsys):
    assert main(["recommend", str(DATA / "nav-parked.toml")]) == 0
    out = capsys.readouterr().out
    assert "best predicted heading" in out and "Table 2" in out and "not allowed" in out


def test_a_static_prediction_the_budget_cannot_complete_ranks_after_the_complete_ones(capsys):
    """A drifting workboat in sea state 3: the static methods' budgets have no rule for the boat's
    wave-induced motion in their window (a "not predicted" row), so their totals are lower bounds and
    rank after gnss-at-sea's complete prediction (the recommender once put gyrocompass first here on
    0.084 deg); each says what it cannot predict.  On a parked car nothing is missing."""
    code, d = _rank(capsys, ["marine/workboat-drifting-rtk"])
    assert code == 0
    order = _order(d)
    assert order[0] == "gnss-at-sea"
    by = {c["method"]: c for c in d["candidates"]}
    assert by["gnss-at-sea"]["not_predicted"] == []
    for m in ("gyrocompass", "inertial-frame", "static-fine"):
        assert by[m]["not_predicted"] == ["wave-induced motion (sea state 3)"]
        assert any("lower bound" in r for r in by[m]["reasons"])
        assert order.index(m) > 0
    code, d = _rank(capsys, ["parked-gyrocompass"])
    assert all(c["not_predicted"] == [] for c in d["candidates"] if c["status"] == "ok")


@pytest.mark.parametrize("scenario,sets", [
    # a 40 s ship: the at-sea budget asked for the heading within a second of its start, an empty timeline
    (str(Path("envs/scenario/builtin/marine/ship-dual-antenna-sps.toml")), ["duration_s=40"]),
    # error-free sensors: the best prediction is 0 deg, and the others were ranked by a ratio to it
    (str(Path("envs/scenario/builtin/paper/north-accel-bias-derivative.toml")), ["duration_s=40"]),
], ids=["short-ship", "ideal-imu"])
def test_recommend_off_the_examples_does_not_crash(capsys, scenario, sets):
    # found by mutating built-in scenarios (session 17): both exited 1 with a traceback
    root = Path(__file__).resolve().parents[2]
    argv = ["recommend", str(root / scenario), "--json"] + [a for s in sets for a in ("--set", s)]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out
