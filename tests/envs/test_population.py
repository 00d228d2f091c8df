"""The random population of scenarios (alignlab.envs.tools.population, issue 14 item 7)."""

from __future__ import annotations

import json
import math
import os
import signal
import time

import pytest
import tomli_w

from alignlab.envs.run.runner import Run
from alignlab.envs.scenario.schema import load_scenario, load_toml, validate_scenario
from alignlab.envs.tools import population as pop
from alignlab.envs.tools.population_sampler import (
    FAMILIES,
    GRADE_WEIGHTS,
    STATIC_METHODS,
    STRATEGY_VEHICLES,
    VEHICLE_KINDS,
    population_member,
    population_scenario,
    turn_rate_limit_dps,
    write_population_scenario,
)
from alignlab.estimator.alignment.strategies import available
from alignlab.models.vehicles import check_plan, parse_manoeuvres, vehicle_class

SHORT = (5.0, 10.0)  # simulated seconds per member in the fast end-to-end tests
CI_RANGE = (10.0, 30.0)  # the 200-member CI population


def _members(n: int, seed: int = 1, dr=pop.DURATION_RANGE_S):
    return [population_member(seed, i, dr) for i in range(n)]


# --------------------------------------------------------------------------- the sampler


def test_same_seed_same_members_byte_for_byte_other_seed_other_members():
    a = [tomli_w.dumps(population_scenario(1, i)) for i in range(60)]
    b = [tomli_w.dumps(population_scenario(1, i)) for i in range(60)]
    c = [tomli_w.dumps(population_scenario(2, i)) for i in range(60)]
    assert a == b
    assert all(x != y for x, y in zip(a, c, strict=True))
    assert len(set(a)) == len(a)  # members differ from one another
    # a member does not depend on the members drawn before it
    assert tomli_w.dumps(population_scenario(1, 37)) == a[37]


def test_every_registered_strategy_is_known_to_the_sampler():
    # a new strategy must be added to STRATEGY_VEHICLES (and so to the population)
    assert set(available()) == set(STRATEGY_VEHICLES)


def test_a_200_member_sample_covers_the_space():
    ms = _members(200)
    sc = [m.scenario for m in ms]
    kinds = {s["vehicle"]["kind"] for s in sc}
    assert kinds == set(VEHICLE_KINDS)
    pairs = {(s["vehicle"]["kind"], s["strategy"]["method"]) for s in sc}
    expected = {(k, m) for m, ks in STRATEGY_VEHICLES.items() for k in ks}
    assert pairs == expected  # every strategy on every vehicle that can carry it, and nothing else
    lats = [s["site"]["lat_deg"] for s in sc]
    assert min(lats) < -75.0 and max(lats) > 75.0
    assert max(abs(x) for x in lats) <= 80.0
    assert sum(x < 0 for x in lats) > 60 and sum(x > 0 for x in lats) > 60
    lons = [s["site"]["lon_deg"] for s in sc]
    assert min(lons) < -150.0 and max(lons) > 150.0
    assert {s["imu"]["grade"] for s in sc} == set(GRADE_WEIGHTS)
    assert {m.family for m in ms} == set(FAMILIES)
    headings = [s["vehicle"]["heading_deg"] for s in sc]
    assert all(0.0 <= h < 360.0 for h in headings)
    assert sum(h >= 180.0 for h in headings) > 60 and sum(h < 180.0 for h in headings) > 60
    for sensor in ("gnss", "dual_antenna", "odometer", "dvl", "magnetometer"):
        assert any(sensor in s for s in sc), sensor
    tags = {t for m in ms for t in m.tags}
    assert {"static-method-moving", "not-north-finding", "explicit-figures", "given-heading", "drift"} <= tags
    veh = [s["vehicle"] for s in sc]
    assert any(v.get("engine_idle") for v in veh)
    assert any(v.get("road_class") for v in veh)
    assert any(v.get("slope_pitch_deg") for v in veh)
    assert any(v.get("sea_state", 0) >= 3 for v in veh)
    assert any(v.get("current_nw_mps") for v in veh)
    assert any(v.get("engine") is False for v in veh)
    assert any(v.get("rotor_vibration") for v in veh)
    assert any(v.get("wind_nw_mps") for v in veh if v["kind"] == "quadrotor")
    assert any(v.get("start") == "ground" for v in veh)
    for s in sc:
        assert pop.DURATION_RANGE_S[0] <= s["duration_s"] <= pop.DURATION_RANGE_S[1]


@pytest.mark.parametrize("dr", [pop.DURATION_RANGE_S, SHORT])
def test_every_sampled_member_passes_the_loader(dr):
    for m in _members(200, seed=3, dr=dr):
        validate_scenario(m.scenario, source=f"member {m.index}")  # raises ConfigError if refused


def test_static_methods_are_still_unless_tagged_moving_and_plans_fit_the_vehicle():
    for m in _members(300, seed=5):
        s = m.scenario
        kinds = {next(iter(x)) for x in s["manoeuvre"]}
        if s["strategy"]["method"] in STATIC_METHODS:
            assert (kinds == {"hold_s"}) == ("static-method-moving" not in m.tags), m.index
        if s["strategy"]["method"] == "multi-position":
            assert "rotate" in kinds
        if s["vehicle"]["kind"] == "boat" and kinds - {"hold_s", "cruise_s"}:
            assert s["vehicle"]["engine"] is True
        # the same plan checked by the vehicle alone (what the loader does), from the vehicle's own rules
        check_plan(s["vehicle"]["kind"], parse_manoeuvres(s["manoeuvre"]), {})


def test_turn_rate_limit_follows_the_vehicle_rules():
    # car at 10 m/s: lateral 0.8 g / v = 0.785 rad/s; steering tan(0.54) * 10 / 2.7 = 2.22 rad/s
    assert turn_rate_limit_dps("car", 10.0) == pytest.approx(math.degrees(0.8 * 9.80665 / 10.0), rel=1e-9)
    # car at 3 m/s: the steering lock binds, tan(0.9 * 0.6) * 3 / 2.7 rad/s
    assert turn_rate_limit_dps("car", 3.0) == pytest.approx(math.degrees(math.tan(0.54) * 3.0 / vehicle_class("car").wheelbase_m))
    # boat at 2 m/s: two boat lengths (8 m) of turning circle, v / 16 rad/s
    assert turn_rate_limit_dps("boat", 2.0) == pytest.approx(math.degrees(2.0 / 16.0))
    lim = turn_rate_limit_dps("car", 10.0)
    check_plan("car", parse_manoeuvres([{"accelerate": {"to_speed_mps": 10.0, "over_s": 5.0}},
                                        {"turn": {"by_deg": 90.0, "rate_dps": 0.99 * lim}}]), {})
    from alignlab.models.errors import ConfigError

    with pytest.raises(ConfigError):
        check_plan("car", parse_manoeuvres([{"accelerate": {"to_speed_mps": 10.0, "over_s": 5.0}},
                                            {"turn": {"by_deg": 90.0, "rate_dps": 1.01 * lim}}]), {})


def test_a_member_written_to_toml_loads_as_the_same_scenario(tmp_path):
    p = write_population_scenario(1, 11, tmp_path / "m11.toml")
    assert load_toml(p) == population_scenario(1, 11)
    sc = load_scenario(p)
    assert sc.name == population_scenario(1, 11)["name"]
    # the module's command line writes the same text
    out = tmp_path / "m11b.toml"
    assert pop.main(["--member", "11", "--seed", "1", "--out", str(out)]) == 0
    assert out.read_text() == p.read_text()


# --------------------------------------------------------------------------- classification


def test_normalised_errors_and_lockout_rule():
    z = pop.normalised_errors({"heading_error_deg": 0.3, "heading_sigma_deg": 0.1, "roll_error_deg": -0.2,
                               "roll_sigma_deg": 0.0, "pitch_error_deg": 0.1, "pitch_sigma_deg": None})
    assert z["heading"] == pytest.approx(3.0) and z["roll"] == -math.inf and z["pitch"] is None
    assert pop.normalised_errors({"heading_error_deg": 0.0, "heading_sigma_deg": 0.0})["heading"] == 0.0
    # the tactical lock-out: 1.9 km and 39 m/s off with metre-level sigmas, 940 GNSS fixes refused
    bad = {"position_error_m": 1900.0, "velocity_error_mps": 39.0}
    r = pop.lockout_reason(bad, 0.05, 0.5, {"gnss-position": 60}, {"gnss-position": 940})
    assert "position error" in r and "velocity error" in r and "940 gnss-position" in r
    # a free-inertial drift that its own sigma covers is no lock-out
    assert pop.lockout_reason({"position_error_m": 5000.0, "velocity_error_mps": 40.0}, 20.0, 3000.0) is None
    # beyond 10 sigma but under 100 m: no lock-out; refused zero-velocity updates are the filter's own
    assert pop.lockout_reason({"position_error_m": 90.0}, None, 1.0) is None
    assert pop.lockout_reason({}, None, None, {"zupt": 3}, {"zupt": 500}) is None
    assert pop.lockout_reason({}, None, None, {"odometer": 10}, {"odometer": 49}) is None
    assert pop.lockout_reason({}, None, None, {"odometer": 10}, {"odometer": 50}) is not None


# --------------------------------------------------------------------------- running


class CrashingRun(Run):
    """The runner with a crash planted in member 1 of seed 1 (inherited by forked workers)."""

    def run(self, progress=None):
        if self.sc.name.startswith("pop-1-1-"):
            raise ZeroDivisionError("planted crash")
        return super().run(progress)


PARENT_PID = os.getpid()


def dying_worker(index: int, cfg: pop.PopulationConfig) -> dict:
    """A member function for the tests: member 2 kills its worker process."""
    if index == 2 and os.getpid() != PARENT_PID:
        os._exit(3)
    return pop.run_member(index, cfg)


def sleeper(index: int, cfg: pop.PopulationConfig) -> dict:
    """A member function for the tests: member 0 overruns its limit deaf to the alarm, the others finish."""
    if index == 0:
        signal.signal(signal.SIGALRM, signal.SIG_IGN)
        time.sleep(60.0)
    return pop.run_member(index, cfg)


def raising(index: int, cfg: pop.PopulationConfig) -> dict:
    """A member function that itself raises for member 0."""
    if index == 0:
        raise KeyError("member function bug")
    return pop.run_member(index, cfg)


@pytest.mark.slow
def test_a_crash_in_one_member_is_counted_and_the_others_run(monkeypatch):
    monkeypatch.setattr(pop, "Run", CrashingRun)
    rep = pop.run_population(3, 1, 1, duration_range_s=SHORT, progress=False)
    recs = rep["members"]
    assert [r["index"] for r in recs] == [0, 1, 2]
    err = recs[1]["error"]
    assert recs[1]["status"] == "crash" and err["type"] == "ZeroDivisionError" and err["stage"] == "run"
    assert err["message"] == "planted crash" and "test_population.py" in err["where"]
    assert [c["index"] for c in rep["crashes"]] == [1]
    assert all(recs[i]["status"] in ("valid", "invalid") for i in (0, 2))
    assert rep["total"]["crash"] == 1 and rep["total"]["members"] == 3
    assert rep["strategies"][recs[1]["strategy"]]["crash"] == 1
    # a member function that raises is counted too
    monkeypatch.undo()
    rep = pop.run_population(2, 1, 1, duration_range_s=SHORT, progress=False, member_fn=raising)
    assert rep["members"][0]["status"] == "crash" and rep["members"][0]["error"]["type"] == "KeyError"
    assert rep["members"][1]["status"] in ("valid", "invalid")


@pytest.mark.slow
def test_worker_processes_survive_a_crash_a_dead_worker_and_a_hung_run(monkeypatch):
    monkeypatch.setattr(pop, "Run", CrashingRun)
    rep = pop.run_population(5, 1, 2, duration_range_s=SHORT, progress=False, member_fn=dying_worker)
    st = {r["index"]: r["status"] for r in rep["members"]}
    assert st[1] == "crash" and rep["members"][1]["error"]["type"] == "ZeroDivisionError"
    assert st[2] == "crash" and rep["members"][2]["error"]["type"] == "WorkerDied"
    assert "exit code 3" in rep["members"][2]["error"]["message"]
    assert all(st[i] in ("valid", "invalid") for i in (0, 3, 4))
    # same member, same result, whether run in this process or on a worker
    alone = pop.run_population(1, 1, 1, duration_range_s=SHORT, progress=False)["members"][0]
    assert alone["final"] == rep["members"][0]["final"]
    monkeypatch.undo()
    monkeypatch.setattr(pop, "HARD_LIMIT_GRACE_S", 1.0)
    t0 = time.monotonic()
    rep = pop.run_population(2, 1, 2, duration_range_s=SHORT, time_limit_s=1.0, progress=False, member_fn=sleeper)
    assert time.monotonic() - t0 < 50.0
    r0 = rep["members"][0]
    assert r0["status"] == "timeout" and "worker killed" in r0["error"]["message"]
    assert rep["members"][1]["status"] in ("valid", "invalid")


def test_the_time_limit_stops_a_run_in_process():
    rec = pop.run_member(0, pop.PopulationConfig(1, (200.0, 200.0), 0.3))
    assert rec["status"] == "timeout" and rec["wall_s"] < 5.0


@pytest.mark.slow
def test_a_small_population_runs_end_to_end():
    rep = pop.run_population(12, 1, 1, duration_range_s=SHORT, progress=False)
    recs = rep["members"]
    assert len(recs) == 12
    assert {r["status"] for r in recs} <= {"valid", "invalid"}  # nothing refused, crashed or hung
    rows = rep["strategies"]
    assert sum(r["members"] for r in rows.values()) == 12
    for name, r in rows.items():
        assert r["refused"] + r["crash"] + r["timeout"] + r["invalid"] + r["valid"] == r["members"]
        z = [m["z"]["heading"] for m in recs if m["strategy"] == name and m["status"] == "valid"
             and m["z"]["heading"] is not None]
        if z and all(math.isfinite(x) for x in z):
            assert r["heading_nrms"] == pytest.approx(math.sqrt(sum(x * x for x in z) / len(z)))
            assert r["heading_within_3sigma"] == pytest.approx(sum(abs(x) <= 3 for x in z) / len(z))
    # the worst list is sorted, and each entry is that member's largest |error| / sigma
    w = [x["z"] for x in rep["worst_valid"]]
    assert w == sorted(w, reverse=True)
    # strict JSON and a text table with one row per strategy
    back = json.loads(pop.report_json(rep))
    assert back["total"]["members"] == 12
    text = pop.text_table(rep)
    for name in rows:
        assert any(line.startswith(name) for line in text.splitlines())


def test_main_population_prints_json_and_refuses_bad_input(capsys):
    assert pop.main_population(2, 4, 1, True, duration_range_s=(5.0, 8.0)) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["population"]["n"] == 2 and out["population"]["seed"] == 4
    assert pop.main_population(0, 1, 1, False) == 2
    assert "--n must be >= 1" in capsys.readouterr().err
    assert pop.main_population(3, 1, 0, False) == 2


# --------------------------------------------------------------------------- the CI population


@pytest.fixture(scope="module")
def ci_population():
    t0 = time.monotonic()
    rep = pop.run_population(200, 1, 2, duration_range_s=CI_RANGE, progress=False)
    return rep, time.monotonic() - t0


@pytest.mark.slow
def test_a_200_member_population_runs(ci_population):
    rep, wall = ci_population
    assert len(rep["members"]) == 200
    assert rep["total"]["refused"] == 0  # the sampler draws only scenarios the loader accepts
    assert rep["total"]["timeout"] == 0
    assert wall < 600.0


@pytest.mark.slow
def test_population_acceptance(ci_population):
    """The issue's acceptance on the CI population: no crash, no undetected lock-out, and among valid
    results per strategy a normalised RMS within [0.7, 1.5], >= 95 % within 3 sigma, none beyond 6.
    (Until the track start removed the still gyro bias, gnss-inmotion failed it: member 194, a consumer
    quadrotor rolled 8.6 deg by a crosswind, started its filter 12.4 deg off and ended 4.1 sigma off in roll.)"""
    rep, _ = ci_population
    for name, r in rep["strategies"].items():
        print(f"\n{name}: valid {r['valid']}, NRMS " + " / ".join(
            "-" if r[f"{a}_nrms"] is None else f"{r[f'{a}_nrms']:.2f}" for a in ("heading", "roll", "pitch")),
            end="")
    assert rep["total"]["crash"] == 0
    assert rep["total"]["lockouts"] == 0 and rep["total"]["lockouts_detected"] == 0
    for name, r in rep["strategies"].items():
        for a in ("heading", "roll", "pitch"):
            if r[f"{a}_n"] >= 5:
                assert 0.7 <= r[f"{a}_nrms"] <= 1.5, (name, a, r[f"{a}_nrms"])
                assert r[f"{a}_within_3sigma"] >= 0.95, (name, a)
        assert r["beyond_6sigma"] == 0, name


def test_an_invalid_run_that_names_its_lock_out_has_detected_it():
    """Member 1591 (multi-position on a drifting boat, no aid to restart from): invalid, its warnings name the
    lock-out; a valid run's NIS warning does not."""
    named = ["last 41 static windows refused in a row (zero-velocity and zero-rate updates): the filter and the "
             "still-vehicle model disagree (a lock-out), its sigma is not its error's",
             "filter speed up to 15 m/s over 20 s of IMU-still windows from t=13 s: the vehicle travelled (a static "
             "method needs it still) or the filter diverged; no zero-velocity update there"]
    assert all(pop.LOCKOUT_PATTERN.search(w) for w in named)
    assert not pop.LOCKOUT_PATTERN.search("zaru inconsistent at t=116 s: NIS 885 over the last 50 updates, "
                                          "expected 150 (bound 300)")
