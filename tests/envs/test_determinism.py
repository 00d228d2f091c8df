"""Reproducibility: the same scenario and seed give the same bytes; named generators are independent."""

from __future__ import annotations

import numpy as np
import pytest

from alignlab.envs.cli.main import main
from alignlab.envs.run.runner import Run, rng_for
from tests.conftest import make_scenario, scenario_dict, truth_for

NOISY_IMU = {"grade": "tactical", "rate_hz": 200}


def _json(capsys, path, *extra):
    assert main(["run", str(path), "--json", *extra]) == 0
    return capsys.readouterr().out


@pytest.mark.slow
def test_same_seed_same_bytes_other_seed_other_errors(capsys, write_scenario):
    p = write_scenario(scenario_dict(duration_s=8.0, manoeuvre=[{"hold_s": 8.0}], imu=NOISY_IMU))
    a = _json(capsys, p)
    b = _json(capsys, p)
    assert a == b and len(a) > 200
    c = _json(capsys, p, "--seed", "4")
    assert c != a
    import json

    fa, fc = json.loads(a)["final"], json.loads(c)["final"]
    assert fa["heading_error_deg"] != fc["heading_error_deg"]
    assert fa["roll_error_deg"] != fc["roll_error_deg"]


def test_imu_noise_unchanged_when_another_sensor_is_added():
    base = make_scenario(duration_s=5.0, manoeuvre=[{"hold_s": 5.0}], imu=NOISY_IMU)
    with_mag = make_scenario(duration_s=5.0, manoeuvre=[{"hold_s": 5.0}], imu=NOISY_IMU,
                             magnetometer={"rate_hz": 10}, gnss={"rate_hz": 5, "horizontal_sigma_m": 0.5})
    truth = truth_for(base)
    blocks = []
    for sc in (base, with_mag):
        run = Run(sc, truth=truth)
        assert set(run.sensors) == set(sc.aiding)
        imu = run.imu
        blocks.append(np.concatenate([imu.process(c).dtheta_b for c in truth.chunks]))
    assert np.array_equal(blocks[0], blocks[1])


def test_named_generators_are_distinct_and_stable():
    a = rng_for(7, "imu.gyro").standard_normal(4)
    assert np.array_equal(a, rng_for(7, "imu.gyro").standard_normal(4))
    assert not np.array_equal(a, rng_for(7, "imu.accel").standard_normal(4))
    assert not np.array_equal(a, rng_for(7, "imu.gyro", run_index=1).standard_normal(4))
    assert not np.array_equal(a, rng_for(8, "imu.gyro").standard_normal(4))


def test_monte_carlo_run_zero_is_the_single_run(capsys, write_scenario):
    import json

    p = write_scenario(scenario_dict(duration_s=5.0, manoeuvre=[{"hold_s": 5.0}], imu=NOISY_IMU))
    single = json.loads(_json(capsys, p))
    mc = json.loads(_json(capsys, p, "--runs", "3"))
    assert mc["final"] == single["final"]
    assert len(mc["runs"]) == 3 and mc["runs"][0] == single["final"]
    assert mc["stats"]["runs"] == 3
    assert len({r["heading_error_deg"] for r in mc["runs"]}) == 3
    # a worker pool gives the same statistics as one process
    mc2 = json.loads(_json(capsys, p, "--runs", "3", "--jobs", "2"))
    assert mc2["stats"] == mc["stats"] and mc2["runs"] == mc["runs"]

