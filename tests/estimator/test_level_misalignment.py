"""The fine strategies' level counts the accelerometer triad's misalignment (Eq. 2-4 plus the term the
paper leaves out): an off-diagonal element ``m`` reads ``m g`` of gravity on a horizontal axis, a tilt of
``m`` rad, as the coarse level's sigma has it (``coarse._tilt_sigma``).

Found on population seed 23 member 206 (session 17): a consumer IMU's 10 mrad (0.57 deg) was missing from the
fine strategies' level sigma.  A parked car waiting for motion under ``gnss-inmotion`` (consumer IMU whose
accelerometer bias is 0.5 mg) reported its level at 0.03 deg, valid, while it was 0.6 deg off: roll / pitch
normalised RMS 17 / 20 over 24 draws.
"""

from __future__ import annotations

import math

import numpy as np

from alignlab.envs.run.runner import Run, TruthSource, cached_truth
from alignlab.envs.scenario.schema import validate_scenario
from tests.conftest import scenario_dict

DRAWS = 24


def _parked(accel: dict) -> dict:
    return scenario_dict(duration_s=10.0, seed=3, site={"lat_deg": 45.0},
                         vehicle={"kind": "car", "heading_deg": 30.0, "engine_idle": False},
                         manoeuvre=[{"hold_s": 10.0}], imu={"grade": "consumer", "rate_hz": 100, "accel": accel},
                         gnss={"rate_hz": 5}, strategy={"method": "gnss-inmotion"})


def _draws(raw: dict) -> np.ndarray:
    sc = validate_scenario(raw)
    truth = cached_truth(sc)                        # the truth of run 0, reused by every draw (a Monte Carlo's)
    z = []
    for i in range(DRAWS):
        f = Run(sc, i, truth=TruthSource(truth.initial, truth.chunks, truth.vehicle)).run()["final"]
        assert f["heading_error_deg"] is None          # waiting for motion: a level, no heading
        z.append([f["roll_error_deg"] / f["roll_sigma_deg"], f["pitch_error_deg"] / f["pitch_sigma_deg"],
                  f["roll_sigma_deg"]])
    return np.array(z)


def test_the_level_of_a_waiting_filter_counts_the_accelerometer_misalignment():
    z = _draws(_parked({"bias_repeatability_mg": 0.5}))
    nrms = np.sqrt(np.mean(z[:, :2] ** 2, axis=0))
    print(f"\nroll / pitch NRMS {nrms[0]:.2f} / {nrms[1]:.2f}, roll sigma {z[0, 2]:.3f} deg")
    # the sigma: hypot(0.5 mg / g, 10 mrad), the misalignment's 0.57 deg dominating
    assert math.isclose(z[0, 2], math.degrees(math.hypot(0.5e-3, 10e-3)), rel_tol=0.02)
    # the statistic (24 draws: NRMS within about +-30 % of 1); the sigma without the misalignment gave 17 and 20
    assert np.all((nrms > 0.6) & (nrms < 1.5)), nrms


def test_without_misalignment_the_level_is_the_bias_alone():
    z = _draws(_parked({"bias_repeatability_mg": 0.5, "misalignment_mrad": 0.0}))
    assert math.isclose(z[0, 2], math.degrees(0.5e-3), rel_tol=0.05)
