"""A floating hull that holds is still through the water, not over ground: the in-motion fine strategies make no
still updates on a boat that is not moored, unless ``[strategy] zupt = true`` asks for them."""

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


def test_a_boat_that_stops_gets_no_zero_velocity_update_and_stays_honest():
    """With zero-velocity updates at sigma 0.01 m/s against a hull drifting at 0.13 m/s and heaving in the waves,
    the filter ended 8.1 sigma off in pitch (0.042 deg at 0.005 deg) and 13 sigma off in velocity, valid.  Without
    them it navigates free after the gyrocompass start: every angle within 3 sigma."""
    f, run = _run()
    assert f["valid"] is True, f["warnings"]
    assert not f.get("rejected_measurements"), f
    filt = run.strategy.filter
    assert not any(k in filt.updates for k in ("zupt", "zaru")), filt.updates
    for a in ("heading", "roll", "pitch"):
        assert abs(f[f"{a}_error_deg"]) < 3.0 * f[f"{a}_sigma_deg"], (a, f)


def test_zupt_true_still_applies_them():
    """The option decides when it is given: ``zupt = true`` on the same boat updates in the still windows."""
    f, run = _run({"strategy.zupt": True})
    filt = run.strategy.filter
    assert filt.updates.get("zupt", 0) + sum(1 for r in filt.rejections if r.kind == "zupt") > 0


@pytest.mark.parametrize(("vehicle", "free"), [({"kind": "boat"}, True), ({"kind": "boat", "moored": True}, False),
                                               ({"kind": "car"}, False), ({"kind": "quadrotor"}, False)])
def test_floats_free(vehicle, free):
    raw = copy.deepcopy(population_scenario(*MEMBER))
    raw["vehicle"] = {**vehicle, "heading_deg": 10.0}
    raw["manoeuvre"] = [{"hold_s": 10.0}]
    raw["duration_s"] = 10.0
    assert floats_free(validate_scenario(raw)) is free
