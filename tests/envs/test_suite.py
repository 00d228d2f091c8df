"""alignlab suite: the built-in paper suite (Table 1 rows within 15 % of the budget, section IV in-motion
findings), the table, JUnit XML, exit codes, and bad input (empty folder, no [expect], Ray missing or
unreachable)."""

from __future__ import annotations

import copy
import json
import math
import os
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from alignlab.envs.cli.main import main
from tests.conftest import scenario_dict

TABLE1 = {"paper-east-gyro-bias-repeatability", "paper-north-speed", "paper-west-accel-bias",
          "paper-north-accel-bias-derivative", "paper-west-accel-bias-60s"}


def _props(tc) -> dict:
    return {p.get("name"): p.get("value") for p in tc.iter("property")}


#: the instability row's Monte Carlo in CI: 30 draws at 40 % instead of the built-in's 150 at 15 % (the
#: 150-draw row cost 3/4 of this test, about 225 CPU-s; 50 draws at 30 % until the CI time of issue 13: a 600 s
#: multi-position draw costs 1.15 CPU-s, so 20 draws fewer save 23 CPU-s; ``alignlab suite paper --junit`` runs
#: it as built).  The RMS of N draws has a relative sampling uncertainty of 1/sqrt(2N): 12.9 % at 30, so 40 % is
#: 3.1 sigma, and a sigma off by a factor 2 (RMS +100 % or -50 %) still fails; the first 30 draws measure 0.03324
#: deg against the budget's 0.03707 (-10.3 %; 50 draws: 0.03255, -12.2 %; 150 draws: 0.03533, -4.7 %).  An RMS
#: has no sign: the signed rows are Table 1's.
PAPER_MC_RUNS, PAPER_MC_TOL = 30, 0.40


def _paper_folder(tmp_path: Path) -> Path:
    """The built-in paper suite, copied, with the instability row at PAPER_MC_RUNS draws / PAPER_MC_TOL."""
    import tomllib

    import tomli_w

    from alignlab.envs.tools.suite import builtin_suites

    folder = tmp_path / "paper"
    folder.mkdir()
    for f in sorted(builtin_suites()["paper"].glob("*.toml")):
        d = tomllib.loads(f.read_text())
        if f.stem == "east-gyro-bias-instability":
            assert d["expect"]["runs"] == 150 and d["expect"]["budget_rel_tol"] == 0.15  # the built-in row
            d["expect"].update(runs=PAPER_MC_RUNS, budget_rel_tol=PAPER_MC_TOL)
        (folder / f.name).write_text(tomli_w.dumps(d))
    return folder


@pytest.mark.slow
def test_paper_suite_passes(tmp_path, capsys):
    junit = tmp_path / "paper.xml"
    code = main(["suite", str(_paper_folder(tmp_path)), "--jobs", "2", "--junit", str(junit)])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "0 failed" in out and "predicted" in out and "simulated" in out
    cases = {tc.get("name"): tc for tc in ET.parse(junit).getroot().iter("testcase")}
    assert TABLE1 | {"paper-east-gyro-bias-instability", "paper-inmotion-acceleration-run",
                     "paper-inmotion-speed-measurement"} <= set(cases)
    for name, tc in cases.items():
        assert tc.find("failure") is None and tc.find("error") is None and tc.find("skipped") is None, name
    # each Table 1 row: the signed simulated heading error within 15 % of the signed budget prediction
    for name in TABLE1:
        p = _props(cases[name])
        pred, sim = float(p["predicted_heading_deg"]), float(p["simulated_heading_error_deg"])
        assert abs(pred) > 0.1 and abs(sim - pred) <= 0.15 * abs(pred), (name, pred, sim)
    # Eq. 35: a West bias makes the heading read LOW; Eq. 21 / 30: North speed and North bias drift read HIGH
    assert float(_props(cases["paper-west-accel-bias"])["simulated_heading_error_deg"]) < 0
    # ... and HIGH at 60 deg S (tan L < 0): +0.99113 deg by Eq. 35 at g(60 deg, 20 m) = 9.81912 m/s^2
    p = _props(cases["paper-west-accel-bias-60s"])
    assert float(p["predicted_heading_deg"]) == pytest.approx(0.99113, abs=5e-4)
    assert float(p["simulated_heading_error_deg"]) == pytest.approx(0.99113, rel=0.02)
    assert float(_props(cases["paper-north-speed"])["simulated_heading_error_deg"]) > 0
    # multi-position removes the fixed 0.15 deg gyrocompass bias error: what is left is the instability row,
    # a one-sigma value: the heading RMS over the draws within PAPER_MC_TOL of the budget's total (Monte Carlo
    # expect; the built-in's 150 draws at 15 %: `alignlab suite paper`)
    p = _props(cases["paper-east-gyro-bias-instability"])
    assert set(p) == {"predicted_heading_deg", "simulated_heading_error_deg", "threshold"}  # JUnit format unchanged
    pred, rms = float(p["predicted_heading_deg"]), float(p["simulated_heading_error_deg"])
    assert 0.02 < pred < 0.04 and abs(rms - pred) <= PAPER_MC_TOL * pred, (pred, rms)
    assert (f"RMS/{PAPER_MC_RUNS} rel {PAPER_MC_TOL:.0%}" in p["threshold"]
            and f"Monte Carlo {PAPER_MC_RUNS} runs: heading RMS" in out)


def test_paper_is_a_builtin_suite():
    """`alignlab suite paper` resolves to the built-in folder (the full suite is the slow test above)."""
    from alignlab.envs.tools.suite import builtin_suites, collect

    files = collect(["paper"])
    assert {p.parent for p, _ in files} == {builtin_suites()["paper"]} and len(files) >= 8


def _short(name: str, **kw) -> dict:
    return scenario_dict(name=name, **kw)


def test_suite_table_junit_and_exit_codes(tmp_path, write_scenario, capsys):
    folder = tmp_path / "s"
    folder.mkdir()
    import tomli_w

    (folder / "a_pass.toml").write_text(tomli_w.dumps(_short("a-pass", expect={"heading_error_deg_max": 1.0})))
    (folder / "b_unchecked.toml").write_text(tomli_w.dumps(_short("b-unchecked")))
    junit = tmp_path / "out" / "j.xml"
    assert main(["suite", str(folder), "--junit", str(junit)]) == 0
    out, err = capsys.readouterr()
    assert "no [expect] section" in err and "NOT CHECKED" in out and "1 not checked" in out
    root = ET.parse(junit).getroot()
    tcs = {tc.get("name"): tc for tc in root.iter("testcase")}
    assert tcs["b-unchecked"].find("skipped") is not None and tcs["a-pass"].find("skipped") is None
    # a failing expectation: exit 1, <failure> in the JUnit file
    (folder / "c_fail.toml").write_text(tomli_w.dumps(_short("c-fail", expect={"heading_error_deg_max": 1e-6})))
    assert main(["suite", str(folder), "--junit", str(junit)]) == 1
    out = capsys.readouterr().out
    assert "FAIL" in out and "1 failed" in out
    fail = {tc.get("name"): tc for tc in ET.parse(junit).getroot().iter("testcase")}["c-fail"].find("failure")
    assert fail is not None and "heading_error_deg" in fail.get("message")


def test_suite_bad_input(tmp_path, write_scenario, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["suite", str(empty)]) == 2
    assert "no scenario files" in capsys.readouterr().err
    assert main(["suite", "no-such-suite"]) == 2
    assert "built-in suites: marine, paper" in capsys.readouterr().err
    bad = write_scenario(scenario_dict(imu={"grade": "navigation", "gyro": {"arw_dpsh": -1}}), "bad.toml")
    good = write_scenario(_short("good", expect={"heading_error_deg_max": 1.0}), "good.toml")
    t0 = time.perf_counter()
    assert main(["suite", str(good), str(bad)]) == 2
    err = capsys.readouterr().err
    assert "imu.gyro.arw_dpsh" in err and "nothing was run" in err and time.perf_counter() - t0 < 5.0


@pytest.mark.slow
def test_ray_not_installed_exit_2(tmp_path, write_scenario):
    """With Ray not importable, --backend ray exits 2 and names the install command."""
    block = tmp_path / "block" / "ray"
    block.mkdir(parents=True)
    (block / "__init__.py").write_text("raise ImportError('ray is not installed (test)')\n")
    p = write_scenario(_short("x", expect={"heading_error_deg_max": 1.0}))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(block.parent), os.environ.get("PYTHONPATH", "")])}
    for argv in (["run", str(p), "--runs", "2", "--backend", "ray"], ["suite", str(p), "--backend", "ray"]):
        proc = subprocess.run([sys.executable, "-m", "alignlab.envs.cli.main", *argv], capture_output=True, text=True,
                              env=env, timeout=120)
        assert proc.returncode == 2, proc.stderr
        assert 'pip install "alignlab[ray]"' in proc.stderr and proc.stdout == ""


def test_unreachable_ray_address_bounded(write_scenario, capsys):
    pytest.importorskip("ray")
    import ray

    if ray.is_initialized():
        pytest.skip("a Ray session is already running in this process")
    p = write_scenario(_short("x"))
    t0 = time.perf_counter()
    assert main(["run", str(p), "--runs", "2", "--backend", "ray", "--address", "127.0.0.1:1"]) == 2
    err = capsys.readouterr().err
    assert time.perf_counter() - t0 < 15.0
    assert "127.0.0.1:1" in err and "cannot reach a Ray cluster" in err
    assert not Path("127.0.0.1:1").exists()


# --------------------------------------------------------------------------- Monte Carlo [expect]


def _mc(name: str = "mc-gyrocompass", **expect) -> dict:
    """A parked car gyrocompassing 10 s (navigation grade): the budget's heading is random rows only
    (Eq. 16 repeatability, Eq. 40 ARW: 0.2114 deg one sigma)."""
    return _short(name, expect={"runs": 200, "budget_rel_tol": 0.15, **expect})


def _suite_json(argv: list[str], capsys) -> tuple[int, dict]:
    code = main(["suite", *argv, "--json"])
    out = capsys.readouterr().out
    return code, json.loads(out)


@pytest.mark.slow
def test_monte_carlo_expect_passes_and_fails_when_the_budget_is_off(write_scenario, capsys, monkeypatch, tmp_path):
    from alignlab.envs.tools import suite

    # the five suite calls below check one set of 200 draws (the same truth and sensor seeds: "expect" and the
    # name draw nothing); the draws are simulated by the first call and handed to the others
    draws: dict = {}
    simulate = suite.run_monte_carlo

    def run_once(sc, runs, **kw):
        key = json.dumps([{k: v for k, v in sc.raw.items() if k not in ("expect", "name")}, runs],
                         sort_keys=True, default=str)
        if key not in draws:
            draws[key] = simulate(sc, runs, **kw)
        return copy.deepcopy(draws[key])

    monkeypatch.setattr(suite, "run_monte_carlo", run_once)
    p = write_scenario(_mc(), "mc.toml")
    code, d = _suite_json([str(p)], capsys)
    c = d["cases"][0]
    assert code == 0 and c["status"] == "pass", c
    h = c["monte_carlo"]["angles"]["heading"]
    assert c["monte_carlo"]["runs"] == 200 and abs(h["predicted_deg"] - 0.21143) < 1e-4
    assert abs(h["rms_deg"] - h["predicted_deg"]) <= 0.15 * h["predicted_deg"]
    assert h["rms_sigma_deg"] == pytest.approx(h["rms_deg"] / math.sqrt(400.0))
    assert c["simulated_heading_error_deg"] == h["rms_deg"]
    # the table: RMS marked r, the sampling uncertainty on its own line; JUnit keeps its three properties
    junit = tmp_path / "mc.xml"
    assert main(["suite", str(p), "--junit", str(junit)]) == 0
    out = capsys.readouterr().out
    assert f"r{h['rms_deg']:.4f}" in out and "Monte Carlo 200 runs: heading RMS" in out and "1/sqrt(2N)" in out
    props = _props(next(ET.parse(junit).getroot().iter("testcase")))
    assert set(props) == {"predicted_heading_deg", "simulated_heading_error_deg", "threshold"}
    assert float(props["simulated_heading_error_deg"]) == pytest.approx(h["rms_deg"])
    # a budget 30 % too high or too low fails (the simulated RMS is within 3 % of the true budget)
    orig = suite.scenario_budget
    for k in (1.3, 0.7):
        def off(sc, method=None, k=k):
            b = orig(sc, method)
            b["total"] = {a: None if v is None else k * v for a, v in b["total"].items()}
            return b

        monkeypatch.setattr(suite, "scenario_budget", off)        # the prediction the suite checks against
        code, d = _suite_json([str(p)], capsys)
        c = d["cases"][0]
        assert code == 1 and c["status"] == "fail", (k, c)
        assert "heading RMS over 200 runs" in c["failures"][0] and "expect.budget_rel_tol = 15%" in c["failures"][0]
    monkeypatch.setattr(suite, "scenario_budget", orig)
    # roll and pitch are checked when asked for: the level rows carry the accelerometer misalignment (its
    # 0.05 mrad reads g as a bias: sqrt(0.0029^2 + 0.0029^2) = 0.0041 deg, row 22 of the discrepancies);
    # Eq. 3 alone (0.0029 deg) would leave the navigation-grade roll RMS 1.3 times above and fail at 15 %
    q = write_scenario(_mc("mc-angles", rms_angles=["heading", "roll"]), "mca.toml")
    code, d = _suite_json([str(q)], capsys)
    c = d["cases"][0]
    assert code == 0 and set(c["monte_carlo"]["angles"]) == {"heading", "roll"}, c
    r = c["monte_carlo"]["angles"]["roll"]
    assert r["predicted_deg"] == pytest.approx(math.degrees(math.hypot(0.05e-3 * 9.80665 / 9.806198, 0.05e-3)),
                                               rel=0.02)
    assert abs(r["diff_rel"]) <= 0.15
    assert len(draws) == 1  # the five calls shared one Monte Carlo


def test_run_with_runs_applies_the_monte_carlo_expect(write_scenario, capsys):
    """``alignlab run --runs N`` makes the same RMS check as the suite, on its N draws (noted when N
    is not the scenario's), and fails (exit 1) when the tolerance is tighter than the draws allow."""
    p = write_scenario(_mc(runs=200, budget_rel_tol=0.5), "mc.toml")
    assert main(["run", str(p), "--runs", "40", "--jobs", "2", "--json"]) == 0
    e = json.loads(capsys.readouterr().out)["expect"]
    assert e["passed"] and e["monte_carlo"]["runs"] == 40 and "the scenario asks for 200" in e["monte_carlo"]["note"]
    h = e["monte_carlo"]["angles"]["heading"]
    assert abs(h["rms_deg"] - h["predicted_deg"]) <= 0.5 * h["predicted_deg"]
    q = write_scenario(_mc(runs=40, budget_rel_tol=abs(h["diff_rel"]) / 2 + 1e-6), "tight.toml")
    assert main(["run", str(q), "--runs", "40", "--jobs", "2", "--json"]) == 1
    e = json.loads(capsys.readouterr().out)["expect"]
    assert not e["passed"] and "heading RMS over 40 runs" in e["failures"][0]


def test_monte_carlo_expect_is_deterministic(write_scenario, capsys):
    """Same seeds, same bytes: one process or two, and twice over."""
    p = write_scenario(_mc(runs=40, budget_rel_tol=0.5), "mc.toml")
    outs = []
    for jobs in ("1", "2", "2"):
        code, d = _suite_json([str(p), "--jobs", jobs], capsys)
        assert code == 0
        for c in d["cases"]:
            c.pop("wall_s")
        outs.append(json.dumps(d, sort_keys=True))
    assert outs[0] == outs[1] == outs[2]


def test_monte_carlo_expect_bad_input(write_scenario, capsys):
    """runs < 2, not an integer, or without budget_rel_tol: exit 2, one line naming the file and the key."""
    good = write_scenario(_short("good", expect={"heading_error_deg_max": 1.0}), "good.toml")
    for i, (expect, key) in enumerate([({"runs": 1, "budget_rel_tol": 0.15}, "expect.runs"),
                                       ({"runs": 2.5, "budget_rel_tol": 0.15}, "expect.runs"),
                                       ({"runs": 100.0, "budget_rel_tol": 0.15}, "expect.runs"),
                                       ({"runs": "100", "budget_rel_tol": 0.15}, "expect.runs"),
                                       ({"runs": True, "budget_rel_tol": 0.15}, "expect.runs"),
                                       ({"runs": 100}, "expect.runs"),
                                       ({"rms_angles": ["roll"]}, "expect.rms_angles"),
                                       ({"runs": 10, "budget_rel_tol": 0.5, "rms_angles": ["yaw"]},
                                        "expect.rms_angles")]):
        bad = write_scenario(_short(f"bad{i}", expect=expect), f"bad{i}.toml")
        t0 = time.perf_counter()
        assert main(["suite", str(good), str(bad)]) == 2, expect
        err = capsys.readouterr().err
        lines = err.strip().splitlines()
        assert len(lines) == 1 and str(bad) in lines[0] and key in lines[0] and "nothing was run" in lines[0], err
        assert time.perf_counter() - t0 < 5.0
    err_runs = main(["suite", str(write_scenario(_short("b", expect={"runs": 1, "budget_rel_tol": 0.1}), "b.toml"))])
    assert err_runs == 2 and "must be an integer >= 2" in capsys.readouterr().err


@pytest.mark.slow
def test_monte_carlo_keys_are_not_single_run_checks(write_scenario, capsys):
    """``alignlab run`` (one draw) checks the ``*_max`` keys only; the RMS check is the suite's."""
    p = write_scenario(_mc(heading_error_deg_max=5.0), "mc.toml")
    assert main(["run", str(p), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["expect"] == {"passed": True, "failures": []}
    q = write_scenario(_mc(heading_error_deg_max=1e-6), "tight.toml")
    assert main(["run", str(q)]) == 1
    assert "expect.heading_error_deg_max" in capsys.readouterr().out
    code, d = _suite_json([str(q)], capsys)  # run 0's limit still fails the suite case, next to the RMS check
    assert code == 1 and any("heading_error_deg_max" in f for f in d["cases"][0]["failures"])


def test_monte_carlo_check_by_hand():
    from alignlab.envs.run.score import monte_carlo_check
    from alignlab.envs.scenario.schema import validate_scenario

    sc = validate_scenario(_mc(runs=4, budget_rel_tol=0.1, rms_angles=["heading", "pitch"]))
    finals = [{"heading_error_deg": h, "pitch_error_deg": 0.5 * h} for h in (0.3, -0.1, 0.1, -0.3)]
    # RMS = sqrt((0.09 + 0.01 + 0.01 + 0.09) / 4) = sqrt(0.05) = 0.2236068; pitch 0.1118034
    out, fails = monte_carlo_check(sc, finals, {"heading_deg": 0.21, "pitch_deg": 0.1, "roll_deg": None})
    assert abs(out["angles"]["heading"]["rms_deg"] - 0.2236068) < 1e-7
    assert abs(out["angles"]["heading"]["rms_sigma_deg"] - 0.2236068 / math.sqrt(8.0)) < 1e-7
    assert abs(out["angles"]["heading"]["diff_rel"] - (0.2236068 / 0.21 - 1.0)) < 1e-6  # +6.5 %: passes
    assert abs(out["angles"]["pitch"]["mean_deg"]) < 1e-12
    assert len(fails) == 1 and fails[0].startswith("pitch RMS over 4 runs 0.1118") and "+11.8%" in fails[0]
    _, fails = monte_carlo_check(sc, finals, {"heading_deg": 0.2236068 / 1.1 - 1e-6, "pitch_deg": 0.1118034})
    assert len(fails) == 1 and "heading RMS" in fails[0]  # just over 10 %
    _, fails = monte_carlo_check(sc, finals[:3] + [{"heading_error_deg": None, "pitch_error_deg": 0.0}],
                                 {"heading_deg": 0.2, "pitch_deg": None})
    assert "not available" in fails[0] and "predicts no pitch" in fails[1]
