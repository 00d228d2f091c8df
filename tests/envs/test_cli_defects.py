"""Small defects of issue 19: Monte Carlo std/rms, replay --json keys, message prefixes, summary columns."""

from __future__ import annotations

import json
import math
import re

import pytest

from alignlab.envs.cli.main import main, prefixed
from alignlab.envs.run.score import stats

SHORT = ["parked-gyrocompass", "--set", "duration_s=5", "--set", "manoeuvre=[{hold_s=5}]"]


def test_monte_carlo_std_and_rms_are_both_population_values():
    errors = [0.3, -0.1, 0.5, 0.2]                      # by hand: mean 0.225, sum of squares 0.39
    s = stats([{"heading_error_deg": e, "heading_sigma_deg": 1.0} for e in errors])["heading_error_deg"]
    mean = 0.225
    assert s["mean"] == pytest.approx(mean, abs=1e-15)
    assert s["rms"] == pytest.approx(math.sqrt(0.39 / 4), abs=1e-15)
    pop = math.sqrt(sum((e - mean) ** 2 for e in errors) / 4)
    assert s["std"] == pytest.approx(pop, abs=1e-15)                                   # divide by n, as rms
    assert s["std_sample"] == pytest.approx(math.sqrt(sum((e - mean) ** 2 for e in errors) / 3), abs=1e-15)
    assert s["rms"] ** 2 == pytest.approx(s["mean"] ** 2 + s["std"] ** 2, rel=1e-12)   # the identity that holds
    one = stats([{"heading_error_deg": 0.4}])["heading_error_deg"]
    assert one["std"] == 0.0 and one["std_sample"] == 0.0 and one["rms"] == pytest.approx(0.4)


def test_replay_json_has_the_run_keys(tmp_path, capsys):
    log = tmp_path / "run.mcap"
    assert main(["run", *SHORT, "--log", str(log), "--json"]) in (0, 1)
    run = json.loads(capsys.readouterr().out)
    assert main(["replay", str(log), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["run"] == 0 and run["run"] == 0
    assert {"scenario", "seed", "run", "method", "final", "timeline", "sensors"} <= set(rep)
    assert rep["imu"] == rep["sensors"]["imu"]                                          # the old key: an alias
    assert {k: rep["sensors"]["imu"][k] for k in run["sensors"]["imu"]} == run["sensors"]["imu"]
    assert set(rep["sensors"]) == set(run["sensors"])                                  # the same sensors


def test_messages_carry_their_prefix_once(capsys):
    assert main(["suite", "/no/such/folder"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("alignlab suite: /no/such/folder: ") and "suite: suite:" not in err
    assert prefixed("suite", "suite: x") == prefixed("suite", "alignlab suite: x") == "alignlab suite: x"
    assert prefixed("run", "runs: 3") == "alignlab run: runs: 3"                         # a word, not the prefix
    with pytest.raises(SystemExit):
        main(["run", "--no-such-option", "x"])
    assert capsys.readouterr().err.startswith("alignlab: unrecognized arguments")       # not "alignlab alignlab:"


def _columns(line: str) -> list[int]:
    """The end positions of the numbers of a summary line (where the decimal columns end)."""
    return [m.end() for m in re.finditer(r"[-+]?\d+\.\d+|n/a", line)]


def test_summary_columns_line_up(capsys):
    assert main(["run", *SHORT, "--runs", "3"]) in (0, 1)
    lines = capsys.readouterr().out.splitlines()
    angles = [ln for ln in lines if ln.split()[:1] in (["heading"], ["roll"], ["pitch"])]
    assert len(angles) == 3 and len({tuple(_columns(ln)) for ln in angles}) == 1, angles
    mc = [ln for ln in lines if "_error_deg" in ln and "mean" in ln]
    assert len(mc) == 3 and len({tuple(_columns(ln)) for ln in mc}) == 1, mc
    from alignlab.envs.cli.run import human_summary

    res = {"scenario": "x", "seed": 0, "method": "m", "sensors": {},
           "final": {"t_s": 1.0, "heading_deg": 359.9876, "heading_error_deg": -12.5, "heading_sigma_deg": 15.25,
                     "roll_deg": 0.001, "roll_error_deg": 0.001, "roll_sigma_deg": 0.0041,
                     "pitch_deg": None, "pitch_error_deg": None, "pitch_sigma_deg": None}}
    rows = [ln for ln in human_summary(res).splitlines()[1:4]]
    assert len({tuple(_columns(ln)) for ln in rows}) == 1, rows                         # any magnitude, n/a too
