"""The physics guard (models/vehicles/base.py "Physics guard"): every vehicle stops with a
PhysicsGuardError naming the time and the cause when it leaves its envelope, a Monte Carlo lists
the draws that did, the CLI exits 1, and the built-in scenarios run clear of it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from alignlab.envs.cli.main import main
from alignlab.envs.run.montecarlo import McWorker, run_monte_carlo
from alignlab.envs.run.runner import simulate_truth
from alignlab.envs.scenario.schema import builtin_dir, load_scenario
from alignlab.models.errors import PhysicsGuardError
from alignlab.models.vehicles.boat import Boat
from alignlab.models.vehicles.car import Car
from alignlab.models.vehicles.manoeuvres import parse_manoeuvres
from alignlab.models.vehicles.quadrotor import Quadrotor
from tests.conftest import TRUTH_GROUPS, make_scenario, truth_for


def _plan(seconds=60.0):
    return parse_manoeuvres([{"hold_s": seconds}])


def _free_joint(v):
    """(qpos address, qvel address) of the main body's free joint in a state row."""
    m = v.model
    j = int(m.body(v.main_body).jntadr[0])
    return int(m.jnt_qposadr[j]), m.nq + int(m.jnt_dofadr[j])


def _perturbed(v, *, tilt_deg=0.0, dz_m=0.0, dv_body=(0.0, 0.0, 0.0)):
    """Continue ``v`` from its state rotated by ``tilt_deg`` about its own x axis (a roll), lifted by
    ``dz_m`` and with ``dv_body`` (m/s, world axes) added to its velocity."""
    row = v.state
    qa, va = _free_joint(v)
    qw, qx, qy, qz = row[qa + 3:qa + 7]
    c, s = math.cos(math.radians(tilt_deg) / 2), math.sin(math.radians(tilt_deg) / 2)
    # q * (c, s, 0, 0): a roll about the body x axis
    row[qa + 3:qa + 7] = [qw * c - qx * s, qx * c + qw * s, qy * c + qz * s, qz * c - qy * s]
    row[qa + 2] += dz_m
    row[va:va + 3] += dv_body
    v.set_state(row)


def _trip(v, seconds):
    with pytest.raises(PhysicsGuardError) as e:
        for _ in range(int(seconds * 10)):
            v.step(int(v.physics_hz / 10))
    return e.value


def test_boat_capsizes_in_a_breaking_beam_sea():
    """The 8 m launch in a 2 m, 3 s regular beam wave (steepness H / lambda = 0.14, the breaking limit
    1/7): rolled past 60 deg in its first seconds."""
    b = Boat(_plan(), engine=False, wave_height_m=2.0, regular_period_s=3.0, wave_from_deg=90.0, settle_s=0.0)
    e = _trip(b, 20)
    assert e.cause == "capsized" and e.kind == "boat"
    assert 0.3 < e.t_s < 10.0
    assert "roll" in e.detail and f"t = {e.t_s:.3f} s" in str(e)


def test_boat_in_calm_water_runs_clear():
    b = Boat(_plan(), engine=False, settle_s=0.0)
    for _ in range(5):
        b.step(1000)


def test_exploding_state():
    b = Boat(_plan(), engine=False, settle_s=0.0)
    _perturbed(b, dv_body=(400.0, 0.0, 0.0))
    e = _trip(b, 1)
    assert e.cause == "exploding" and "speed" in e.detail
    assert e.t_s == pytest.approx(1e-3)


@pytest.mark.parametrize(("how", "cause"), [({"tilt_deg": 120.0}, "flipped"), ({"dz_m": 1.0}, "airborne"),
                                            ({"dv_body": (0.0, 3.0, 0.0)}, "sliding")])
def test_car(how, cause):
    car = Car(_plan(), settle_s=60.0)
    _perturbed(car, **how)
    e = _trip(car, 1)
    assert (e.kind, e.cause) == ("car", cause)
    assert e.t_s == pytest.approx(1e-3)      # the first state after the perturbation


def test_quadrotor_crashed():
    """From 2 m at 10 m/s down: no thrust stops it (10 m/s over 2 m needs 25 m/s^2): crashed at the floor,
    about 0.2 s later."""
    q = Quadrotor(_plan(), altitude_m=2.0)
    _perturbed(q, dv_body=(0.0, 0.0, -10.0))
    e = _trip(q, 2)
    assert (e.kind, e.cause) == ("quadrotor", "crashed")
    assert 0.1 < e.t_s < 0.4
    assert "descent speed" in e.detail


def test_quadrotor_flipped():
    q = Quadrotor(_plan(), altitude_m=20.0)
    _perturbed(q, tilt_deg=100.0)
    e = _trip(q, 1)
    assert (e.kind, e.cause) == ("quadrotor", "flipped")


def _capsizing_scenario(duration_s=10.0):
    return make_scenario(duration_s=duration_s, vehicle={"kind": "boat", "engine": False, "wave_height_m": 2.0,
                                                         "heading_deg": 0.0,
                                                         "regular_period_s": 3.0, "wave_from_deg": 90.0},
                         manoeuvre=[{"hold_s": duration_s}], imu={"grade": "navigation", "rate_hz": 100},
                         strategy={"method": "inertial-frame"})


def test_monte_carlo_lists_the_tripped_draws_and_raises_when_all_trip():
    sc = _capsizing_scenario()
    i, res = McWorker(None, sc.source, sc=sc).run(3)
    assert i == 3 and res["guard"]["run"] == 3 and res["guard"]["cause"] == "capsized"
    assert res["guard"]["t_s"] < 0.0              # in the settling pre-roll (the sea is on before t = 0)
    with pytest.raises(PhysicsGuardError):       # the truth is shared: every draw trips
        run_monte_carlo(sc, 2)


def test_cli_exits_1_naming_the_time_and_the_cause(tmp_path, capsys):
    sc = _capsizing_scenario()
    path = tmp_path / "capsize.toml"
    path.write_text(sc.to_toml())
    assert main(["run", str(path), "--json"]) == 1
    err = capsys.readouterr().err
    assert "physics guard at t = " in err and "capsized" in err


def test_guard_limits_are_per_vehicle():
    assert Boat.GUARD.tilt_cause == "capsized" and Car.GUARD.max_rise_m is not None
    assert Quadrotor.GUARD.max_impact_mps is not None and np.isfinite(Car.GUARD.max_speed_mps)


# ------------------------------------------------------------ the built-in scenarios run clear of it
def _builtin_files():
    return sorted(builtin_dir().rglob("*.toml"))


def _truth_through(path, duration_s=None):
    """Simulate the truth of a built-in scenario (to ``duration_s``, default its own): the guard is
    evaluated on the truth, so the sensors and the strategy need not run.  A full truth another test
    reads too (:data:`tests.conftest.TRUTH_GROUPS`) is simulated through the session's truth cache."""
    sets = [] if duration_s is None else [f"duration_s={duration_s}"]
    sc = load_scenario(str(path), sets, None)
    if duration_s is None and path.stem in TRUTH_GROUPS:
        truth_for(sc)
        return
    for _ in simulate_truth(sc).chunks:
        pass


def _full_runs() -> list:
    """Every built-in scenario; those whose full truth another test reads run on that test's xdist worker."""
    return [pytest.param(p, id=p.stem, marks=pytest.mark.xdist_group(name=TRUTH_GROUPS[p.stem]))
            if p.stem in TRUTH_GROUPS else pytest.param(p, id=p.stem) for p in _builtin_files()]


@pytest.mark.parametrize("path", _builtin_files(), ids=lambda p: p.stem)
def test_builtin_scenarios_start_clear_of_the_guard(path):
    """Cheap: the settling and the first 5 s of every built-in scenario (the full runs: the slow test)."""
    _truth_through(path, 5.0)


@pytest.mark.slow
@pytest.mark.parametrize("path", _full_runs())
def test_builtin_scenarios_run_clear_of_the_guard(path):
    """Each built-in scenario's truth, once, to its end (boat-sea-state capsized at 398 s before the hulls)."""
    _truth_through(path)
