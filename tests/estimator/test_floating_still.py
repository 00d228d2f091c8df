"""A floating hull that holds is still through the water, not over ground: the in-motion fine strategies make no
zero-velocity update on a boat that is not moored (the zero-rate update stays), unless ``[strategy] zupt = true``
asks for both."""

from __future__ import annotations

import copy

import pytest

from alignlab.envs.run.runner import Run
from alignlab.envs.scenario.context import floats_free
from alignlab.envs.scenario.schema import validate_scenario
from alignlab.envs.tools.population_sampler import population_scenario

#: population seed 23 member 265: a boat under power, 13 s holding, a run to 4 m/s, cruise, a stop and 27 s holding
#: in sea state 1 with a 0.13 m/s current; auto on a navigation IMU, no aiding (97 s)
MEMBER = (23, 265)


def _run(update: dict | None = None) -> tuple[dict, Run]:
    raw = copy.deepcopy(population_scenario(*MEMBER))
    for key, value in (update or {}).items():
        section, name = key.split(".")
        raw.setdefault(section, {})[name] = value
    run = Run(validate_scenario(raw))
    return run.run()["final"], run


def _zupts(run: Run) -> int:
    filt = run.strategy.filter
    return filt.updates.get("zupt", 0) + sum(1 for r in filt.rejections if r.kind == "zupt")


def test_a_boat_that_stops_gets_no_zero_velocity_update_and_stays_honest():
    """With zero-velocity updates at sigma 0.01 m/s against a hull drifting at 0.13 m/s and heaving in the waves,
    the filter ended 8.1 sigma off in pitch (0.042 deg at 0.005 deg) and 13 sigma off in velocity, valid.  Without
    them it navigates free after the gyrocompass start (with the zero-rate updates of its holds): every angle within
    3 sigma, the velocity within 3 sigma."""
    f, run = _run()
    assert f["valid"] is True, f["warnings"]
    assert _zupts(run) == 0
    assert run.strategy.filter.updates.get("zaru", 0) > 0          # the zero-rate updates stay
    for a in ("heading", "roll", "pitch"):
        assert abs(f[f"{a}_error_deg"]) < 3.0 * f[f"{a}_sigma_deg"], (a, f)
    assert f["velocity_error_mps"] < 3.0 * run.last_estimate.velocity_sigma_mps


def test_a_consumer_imu_keeps_the_zero_rate_updates_of_a_calm_hold():
    """Population seed 23 member 226: a consumer IMU (3600 deg/h of gyro bias) on a boat holding 14 s in calm
    water, then a run, a 75 deg turn and a cruise with a DVL, a given heading.  Without the zero-rate updates of
    the hold the gyro bias was left to the turn: 37.5 deg of heading off at 4.4 deg (-8.5 sigma)."""
    run = Run(validate_scenario(copy.deepcopy(population_scenario(23, 226))))
    f = run.run()["final"]
    assert f["valid"] is True, f["warnings"]
    assert _zupts(run) == 0 and run.strategy.filter.updates.get("zaru", 0) > 10
    for a in ("heading", "roll", "pitch"):
        assert abs(f[f"{a}_error_deg"]) < 3.0 * f[f"{a}_sigma_deg"], (a, f)


def test_zupt_true_still_applies_them():
    """The option decides when it is given: ``zupt = true`` on the same boat updates in the still windows."""
    f, run = _run({"strategy.zupt": True})
    assert _zupts(run) > 0
    _, run = _run({"strategy.zupt": False})
    assert _zupts(run) == 0 and "zaru" not in run.strategy.filter.updates


@pytest.mark.parametrize(("vehicle", "free"), [({"kind": "boat"}, True), ({"kind": "boat", "moored": True}, False),
                                               ({"kind": "car"}, False), ({"kind": "quadrotor"}, False)])
def test_floats_free(vehicle, free):
    raw = copy.deepcopy(population_scenario(*MEMBER))
    raw["vehicle"] = {**vehicle, "heading_deg": 10.0}
    raw["manoeuvre"] = [{"hold_s": 10.0}]
    raw["duration_s"] = 10.0
    assert floats_free(validate_scenario(raw)) is free
