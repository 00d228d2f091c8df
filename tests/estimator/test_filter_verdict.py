"""The fine filter's own consistency makes the verdict (issue 14): inconsistent means invalid.

Population seed 1 member 240 (``gnss-odometer``, industrial car at 72 N, accelerating): the NIS
monitor warned that the non-holonomic constraint's innovations were over their bound, yet the
result was valid with the pitch 7.9 sigma off (0.144 deg at 0.018 deg).  12 of the 36 valid results
beyond 6 sigma of the first 300 members carried such a warning.
"""

from __future__ import annotations

import pytest

from alignlab.envs.run.runner import Run, simulate_truth
from alignlab.envs.scenario.schema import validate_scenario
from alignlab.envs.tools.population_sampler import population_scenario


@pytest.mark.slow
def test_inconsistent_filter_is_invalid_with_the_cause():
    # the cause of member 240's inconsistency, the body's pitch relative to the road under the forward specific
    # force, is modelled now (tests/estimator/test_vehicle_frame.py); without that model the filter is
    # inconsistent again, and says so
    raw = population_scenario(1, 240)
    raw["strategy"]["estimate_vehicle_pitch"] = False
    r = Run(validate_scenario(raw))
    f = r.run()["final"]
    print(f"\nmember 240: pitch {f['pitch_error_deg']:.3g} at {f['pitch_sigma_deg']:.3g} deg; {f['warnings']}")
    assert any("inconsistent at t=" in w for w in f["warnings"])
    assert f["valid"] is False
    assert any(w.startswith("filter inconsistent (NIS over its bound: nhc") for w in f["warnings"])


@pytest.mark.slow
def test_member_240_with_the_road_frame_is_consistent_and_honest():
    f = Run(validate_scenario(population_scenario(1, 240))).run()["final"]
    assert f["valid"] is True and not f["warnings"]
    assert abs(f["pitch_error_deg"] / f["pitch_sigma_deg"]) < 3.0   # 7.9 sigma before the vp states


@pytest.mark.slow
def test_filter_that_never_started_on_a_moving_vehicle_is_invalid():
    # population seed 1 member 116: auto, navigation-grade car, no aid, a 5 s hold (coarse_s 4 s: the
    # gyrocompass is not within 2 deg yet), then it drives and turns; the level was re-estimated in the
    # steady turn and the roll ended 2.6 deg off at a 0.003 deg sigma, valid
    r = Run(validate_scenario(population_scenario(1, 116)))
    f = r.run()["final"]
    print(f"\nmember 116: roll {f['roll_error_deg']:.3g} at {f['roll_sigma_deg']:.3g} deg; {f['warnings']}")
    assert r.last_estimate.extra["phase"] == "coarse"
    assert f["valid"] is False
    assert any(w.startswith("filter never started: the vehicle moved") for w in f["warnings"])


@pytest.mark.slow
def test_filter_started_from_the_track_after_moving_stays_valid():
    # the no-filter verdict of the blocks before a track start is dropped once the filter runs
    # (population seed 1 member 92: gnss-odometer, 1.8 sigma at most, was flagged invalid by it)
    r = Run(validate_scenario(population_scenario(1, 92)))
    f = r.run()["final"]
    assert r.last_estimate.extra["phase"] == "fine"
    assert not any(w.startswith("filter never started") for w in f["warnings"])


@pytest.mark.slow
def test_a_given_heading_is_not_reported_after_the_vehicle_moved_unaligned():
    # population seed 41 member 80: gnss-inmotion on a consumer quadrotor with a given heading (0.52 deg);
    # in draw 2 its gusty hover never levelled, then it turned by -45 deg: the result gave the start's heading
    # as the end's, 11.4 deg off at the given 0.52 deg sigma (invalid, but a figure no one can use)
    sc = validate_scenario(population_scenario(41, 80))
    r = Run(sc, run_index=2, truth=simulate_truth(sc, 0))       # the Monte Carlo's draw 2 (truth of run 0)
    f = r.run()["final"]
    assert r.last_estimate.extra["phase"] == "coarse" and f["valid"] is False
    assert f["heading_error_deg"] is None and f["heading_sigma_deg"] is None
