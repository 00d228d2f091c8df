"""Honest tilt from a magnetometer-aided still vehicle (issue 14, population seed 1 member 13).

Member 13 is ``auto`` on a consumer-grade quadrotor with only a magnetometer: 68 s of hover, then 160 s
unaided.  On main at 1a32882 its roll ended 6.4 deg off at a 0.86 deg sigma, called valid.  Already in
the hover the filter took its tilt sigma to 0.55 deg, below what the accelerometer bias allows a still
vehicle (Eq. 3: a tilt and a horizontal bias read the same, ``delta_tilt = b_a / g``, ~1.2 deg for
the grade's 20 mg), and drove the forward bias state to 4.6 times its grade.  Two causes, each measured
alone on this hover (``tests`` below reproduce it in 40 s):

* the magnetometer azimuth updates took their tilt coupling (``tan I``, Eq. 41-42) as information, with
  no independent heading to tell the two apart; they are now Schmidt (consider) updates for the tilt
  and the accelerometer errors (:data:`~alignlab.estimator.alignment.fine.MAG_CONSIDER_BLOCKS`);
* the zero-velocity updates of the still stretch were linearised along the filter's own moving estimate,
  whose tilt change showed the horizontal bias to the vertical channel; the sensor error couplings and the
  specific force now keep the attitude of the stretch's first still window
  (:meth:`~alignlab.estimator.nav.filter.InsFilter.hold_linearization`).

Over 12 sensor draws of the hover the tilt's normalised RMS is within [0.6, 1.5] (roll 1.0, pitch 0.88).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from alignlab.envs.run.runner import Run
from alignlab.envs.scenario.schema import validate_scenario
from alignlab.estimator.nav.filter import _joseph_update, _schmidt_update
from tests.conftest import truth_for

#: member 13 of population seed 1 (``population_toml(1, 13)``) with its plan cut to the hover
HOVER = {
    "name": "pop-1-13-hover", "duration_s": 40.0, "seed": 935922210,
    "manoeuvre": [{"hold_s": 40.0}],
    "site": {"lat_deg": 14.311, "lon_deg": -151.834, "height_m": 1210.0, "date": "2026-01-07"},
    "vehicle": {"kind": "quadrotor", "heading_deg": 201.5, "start": "hover", "altitude_m": 35.0},
    "imu": {"grade": "consumer", "rate_hz": 200},
    "magnetometer": {"rate_hz": 10, "noise_nt": 77.0},
    "strategy": {"method": "auto"},
}
#: the consumer grade's accelerometer turn-on bias (mg, models/sensors/catalog.py: BMI088 zero-g offset)
CONSUMER_ACCEL_BIAS_MG = 20.0


#: sensor draws over the hover's one truth
HOVER_DRAWS = 12


@pytest.mark.slow
def test_still_magnetometer_aided_tilt_is_honest_about_the_accelerometer_bias():
    sc = validate_scenario(HOVER)
    truth = truth_for(sc)
    floor = math.degrees(CONSUMER_ACCEL_BIAS_MG * 9.80665e-3 / 9.78)  # Eq. 3: 1.17 deg
    z = {"roll": [], "pitch": []}
    for k in range(HOVER_DRAWS):
        r = Run(sc, run_index=k, truth=truth)
        f = r.run()["final"]
        assert f["heading_source"] == "magnetometer"
        for a in z:
            z[a].append(f[f"{a}_error_deg"] / f[f"{a}_sigma_deg"])
            # a hovering quadrotor rocks in its gusts, which shows a little of the bias; not much (Eq. 3)
            assert f[f"{a}_sigma_deg"] > 0.5 * floor
        # the forward and lateral bias states stay within 3 sigma of the grade (before: 32 mg at 40 s, 92 mg later)
        ba_mg = np.asarray(r.last_estimate.extra["accel_bias_mg"])
        assert np.all(np.abs(ba_mg[:2]) < 3.0 * CONSUMER_ACCEL_BIAS_MG)
    nrms = {a: float(np.sqrt(np.mean(np.square(v)))) for a, v in z.items()}
    print(f"\nhover 40 s, {HOVER_DRAWS} draws: roll NRMS {nrms['roll']:.2f}, pitch NRMS {nrms['pitch']:.2f} "
          f"(floor {floor:.2f} deg)")
    # before both fixes: pitch sigma 0.59 deg, roll 0.73 deg at 40 s (0.55 / 0.66 at the end of the 68 s hover),
    # 1.6 deg off; 12 draws scatter the NRMS by ~1/sqrt(24) = 20 %
    for a in z:
        assert 0.6 <= nrms[a] <= 1.5, a


def test_schmidt_update_is_the_covariance_of_its_error_and_leaves_the_considered_states():
    # Monte Carlo of z = H x + v with x ~ N(0, P0), the second state considered: the error covariance of
    # x - K z (K with its considered row zero) is the Joseph-form P; the considered block is unchanged
    rng = np.random.default_rng(1)
    P0 = np.array([[4.0, 1.0, 0.5], [1.0, 9.0, -2.0], [0.5, -2.0, 3.0]])
    H = np.array([[1.0, 2.0, -1.0]])
    R = np.array([[0.5]])
    keep = np.array([1.0, 0.0, 1.0])
    P = P0.copy()
    _schmidt_update(P, np.array([0.0]), H, R, np.zeros(3), np.diag(keep))
    assert P[1, 1] == pytest.approx(P0[1, 1])
    n = 200_000
    x = rng.standard_normal((n, 3)) @ np.linalg.cholesky(P0).T
    z = x @ H[0] + math.sqrt(R[0, 0]) * rng.standard_normal(n)
    K = (P0 @ H[0]) / float(H[0] @ P0 @ H[0] + R[0, 0]) * keep
    err = x - z[:, None] * K[None, :]
    np.testing.assert_allclose(np.cov(err.T), P, atol=0.05)
    # nothing considered: the Kalman update itself
    P1, P2 = P0.copy(), P0.copy()
    _schmidt_update(P1, np.array([0.3]), H, R, np.zeros(3), np.eye(3))
    _joseph_update(P2, np.array([0.3]), H, R, np.zeros(3))
    np.testing.assert_allclose(P1, P2, rtol=1e-12)


@pytest.mark.slow
def test_member_13_ends_within_3_sigma_or_invalid():
    # the whole member (231 s: the hover, an acceleration, a 150 deg turn, 160 s unaided): on main at
    # 1a32882 roll 6.39 deg at 0.86 deg (7.4 sigma), pitch 5.26 at 0.89, heading -1.19 at 0.37, called valid
    from alignlab.envs.tools.population_sampler import population_scenario

    f = Run(validate_scenario(population_scenario(1, 13))).run()["final"]
    print("\nmember 13: " + ", ".join(f"{a} {f[f'{a}_error_deg']:+.2f}/{f[f'{a}_sigma_deg']:.2f}"
                                        for a in ("roll", "pitch", "heading")), f["valid"], f["warnings"])
    if f["valid"]:
        for a in ("roll", "pitch", "heading"):
            assert abs(f[f"{a}_error_deg"]) < 3.0 * f[f"{a}_sigma_deg"], a
