"""Fine alignment strategies on the real runner and the MuJoCo car (issue 4 acceptance).

The reference scenarios are the built-in ``car-static-fine``, ``car-multi-position``,
``car-gnss-inmotion`` (the paper's in-motion baseline) and ``car-gnss-odometer``, some
shortened here to keep the file fast.  Monte Carlo runs reuse one truth per scenario
(only the sensor errors change from run to run).  Run with ``-s`` to see the figures.
"""

from __future__ import annotations

import copy
import math
import tomllib

import numpy as np
import pytest

from alignlab.envs.cli.main import main
from alignlab.envs.run.montecarlo import stats
from alignlab.envs.run.runner import Run
from alignlab.envs.scenario.schema import builtin_scenarios, validate_scenario
from tests.conftest import TRUTH_GROUPS, truth_for

#: draws of each reference Monte Carlo in CI (``python benchmarks/honesty.py`` runs 100 of each); 30 instead of 50
#: cut 40 % of this file's cost.  The normalised RMS of N draws of an honest filter is sqrt(chi2_N / N): its 0.5 %
#: and 99.5 % quantiles are 0.748 / 1.261 at 50 draws and 0.678 / 1.338 at 30 (scipy.stats.chi2.ppf), so the bands
#: below are that 99 % interval of 30 draws; a sigma off by a factor 2 (normalised RMS 0.5 or 2) still fails.
N_MC = 30
COS_L = math.cos(math.radians(45.0))


def raw(name: str) -> dict:
    with open(builtin_scenarios()[name], "rb") as f:
        return tomllib.load(f)


def variant(name: str, **changes) -> dict:
    """A built-in scenario with sections merged (dicts) or replaced (other values)."""
    return variant_of(raw(name), **changes)


def variant_of(d: dict, **changes) -> dict:
    """A scenario dict with sections merged (dicts) or replaced (other values)."""
    d = copy.deepcopy(d)
    for k, v in changes.items():
        if isinstance(v, dict) and isinstance(d.get(k), dict):
            for kk, vv in v.items():
                if isinstance(vv, dict) and isinstance(d[k].get(kk), dict):
                    d[k][kk] = {**d[k][kk], **vv}
                else:
                    d[k][kk] = vv
        elif v is None:
            d.pop(k, None)
        else:
            d[k] = v
    return d


def run_once(d: dict, run_index: int = 0) -> dict:
    sc = validate_scenario(d)
    return Run(sc, run_index=run_index, truth=truth_for(sc)).run()


def monte_carlo(d: dict, n: int = N_MC) -> dict:
    sc = validate_scenario(d)
    finals = [Run(sc, run_index=i, truth=truth_for(sc)).run()["final"] for i in range(n)]
    out = stats(finals)
    out["finals"] = finals
    return out


def sig(res: dict, t: float) -> float:
    tl = res["timeline"]
    return tl["heading_sigma_deg"][int(np.searchsorted(tl["t_s"], t - 1e-6))]


# --------------------------------------------------------------------------- reference scenarios

STATIC = dict(duration_s=200, manoeuvre=[{"hold_s": 200}])
MULTI = dict(duration_s=240, manoeuvre=[{"hold_s": 100}, {"rotate": {"by_deg": 180}}, {"hold_s": 110}])
ODO = dict(duration_s=120)
REFERENCE = {
    "static-fine": ("car-static-fine", STATIC),
    "multi-position": ("car-multi-position", MULTI),
    "gnss-inmotion": ("car-gnss-inmotion", {}),
    "gnss-odometer": ("car-gnss-odometer", ODO),
    "auto": ("car-gnss-odometer", {**ODO, "strategy": {"method": "auto"}}),
}

_MC: dict = {}

#: the normalised-RMS band of each method here, over N_MC = 30 draws: the chi-square 99 % interval of 30 draws,
#: [0.68, 1.34], where 100 draws of its reference scenario (``python benchmarks/honesty.py``) hold all three angles
#: in [0.8, 1.25]; elsewhere the same lower bound and the upper 1.5 the other methods' model excess needs (the 30
#: draws measure, heading / roll / pitch: static-fine 0.95 / 1.05 / 1.14, multi-position 1.06 / 0.77 / 0.99,
#: gnss-inmotion 0.77 / 1.08 / 0.77, gnss-odometer and auto 0.90 / 1.09 / 1.03; at 50 draws, with [0.8, 1.25]:
#: 0.98 / 1.02 / 1.05, 1.14 / 0.78 / 0.93, 0.80 / 1.02 / 0.79, 0.89 / 1.03 / 1.10)
HONESTY_BAND = {"static-fine": (0.68, 1.34), "gnss-odometer": (0.68, 1.34), "auto": (0.68, 1.34)}
WIDE_BAND = (0.68, 1.5)


#: ``auto`` on the gnss-odometer car uses the GNSS, the odometer and the given heading, as ``gnss-odometer``
#: does: when its first draws equal that method's bit for bit, the 50 draws are that method's
SAME_FILTER = {"auto": "gnss-odometer"}
PROBE_DRAWS = 3


def reference_mc(method: str) -> dict:
    if method not in _MC:
        name, ch = REFERENCE[method]
        d = variant(name, **ch)
        base = SAME_FILTER.get(method)
        if base is not None:
            probe = [run_once(d, i)["final"] for i in range(PROBE_DRAWS)]
            if probe == reference_mc(base)["finals"][:PROBE_DRAWS]:
                _MC[method] = reference_mc(base)
                return _MC[method]
        _MC[method] = monte_carlo(d)
    return _MC[method]


#: the static-fine and multi-position Monte Carlos are read again by the two-position test: one xdist worker
#: (a split recomputed both, N_MC draws each)
TWO_POSITION_GROUP = "honesty-two-position"


#: the tests that read the full truth of the built-in car-gnss-inmotion (only its sensors or strategy changed) run on
#: the worker of the guard's full run of it (tests/models/test_guard.py): one simulation
INMOTION_TRUTH = pytest.mark.xdist_group(name=TRUTH_GROUPS["car-gnss-inmotion"])
#: the same for the full car-gnss-odometer (the Eq. 49 and lateral-channel tests)
ODOMETER_TRUTH = pytest.mark.xdist_group(name=TRUTH_GROUPS["car-gnss-odometer"])


def _honesty_params() -> list:
    """One case per method; a method and the one whose draws it may share run on the same xdist worker."""
    group = {m: f"honesty-{b}" for m, b in SAME_FILTER.items()} | {b: f"honesty-{b}" for b in SAME_FILTER.values()}
    group |= {"static-fine": TWO_POSITION_GROUP, "multi-position": TWO_POSITION_GROUP,
              "gnss-inmotion": TRUTH_GROUPS["car-gnss-inmotion"]}
    return [pytest.param(m, marks=pytest.mark.xdist_group(name=group[m])) if m in group else m for m in REFERENCE]


@pytest.mark.slow
@pytest.mark.parametrize("method", _honesty_params())
def test_honest_sigmas(method):
    st = reference_mc(method)
    fin = st["finals"]
    assert all(f["heading_sigma_deg"] is not None for f in fin)
    h, r, p = st["heading_normalized_rms"], st["roll_normalized_rms"], st["pitch_normalized_rms"]
    frac = st["heading_within_3sigma_fraction"]
    rms = st["heading_error_deg"]["rms"]
    s = float(np.mean([f["heading_sigma_deg"] for f in fin]))
    print(f"\n{method}: {N_MC} runs, normalised RMS heading {h:.2f} roll {r:.2f} pitch {p:.2f}, "
          f"|dH| < 3 sigma {frac:.0%}, heading RMS error {rms:.4f} deg, mean sigma {s:.4f} deg, "
          f"rejected {sum(f.get('rejected_measurements', 0) for f in fin)}")
    lo, hi = HONESTY_BAND.get(method, WIDE_BAND)
    for v in (h, r, p):
        assert lo <= v <= hi, (method, h, r, p)
    assert frac >= 0.9


@pytest.mark.slow
def test_static_fine_honest_and_on_budget_at_60_south():
    """The static fine alignment away from 45 deg, in the southern hemisphere (60 deg S, the reference
    static-fine scenario otherwise): over 30 draws the normalised RMS of heading, roll and pitch near 1,
    and the heading sigma and RMS error on Eq. 16 at that latitude, 3.80929 b_rep / cos(60 deg)
    = 0.3809 deg for b_rep = 0.05 deg/h (0.2694 deg at 45 deg: a cos L dropped or taken at 45 deg shows)."""
    st = monte_carlo(variant("car-static-fine", site={"lat_deg": -60.0}, **STATIC), n=30)
    fin = st["finals"]
    eq16 = 3.80929 * raw("car-static-fine")["imu"]["gyro"]["bias_repeatability_dph"] / math.cos(math.radians(60.0))
    s = float(np.mean([f["heading_sigma_deg"] for f in fin]))
    h, r, p = st["heading_normalized_rms"], st["roll_normalized_rms"], st["pitch_normalized_rms"]
    rms = st["heading_error_deg"]["rms"]
    print(f"\nstatic-fine at 60 S: 30 runs, normalised RMS heading {h:.2f} roll {r:.2f} pitch {p:.2f}, "
          f"heading RMS {rms:.4f} deg, mean sigma {s:.4f} deg (Eq. 16: {eq16:.4f})")
    assert s == pytest.approx(eq16, rel=0.05)
    for v in (h, r, p):
        assert 0.7 <= v <= 1.5
    assert 0.7 * eq16 < rms < 1.4 * eq16


# --------------------------------------------------------------------------- multi-position (Eq. 16, 17)


@pytest.mark.slow
@pytest.mark.xdist_group(name=TWO_POSITION_GROUP)
def test_two_position_removes_the_east_gyro_bias_repeatability():
    """Single position: heading error follows the East gyro bias repeatability (Eq. 16);
    0/180 deg: it follows the bias instability (Eq. 17, with the ARW averaging of Eq. 40)."""
    d = raw("car-multi-position")
    g = d["imu"]["gyro"]
    rep = g["bias_repeatability_dph"]
    instab = 0.002  # navigation grade catalog
    arw = 0.002
    eq16 = 4.0 * rep / COS_L
    T_static = 200.0
    eq17 = 4.0 * math.hypot(60.0 * arw / math.sqrt(T_static), instab) / COS_L
    single = reference_mc("static-fine")["heading_error_deg"]["rms"]
    multi = reference_mc("multi-position")["heading_error_deg"]["rms"]
    print(f"\nsingle position heading RMS {single:.4f} deg (Eq. 16: {eq16:.4f}); "
          f"0/180 deg {multi:.4f} deg (Eq. 17 + ARW, Eq. 40: {eq17:.4f})")
    # the RMS of N_MC = 30 draws scatters by 1 / sqrt(2 N) = 13 % of its value: 0.6 .. 1.4 is 3 of those
    assert 0.6 * eq16 < single < 1.4 * eq16
    assert multi < 1.6 * eq17
    assert multi < 0.3 * single


# --------------------------------------------------------------------------- the paper's in-motion findings


PAPER_RUN = "paper/inmotion-acceleration-run.toml"  # the paper's baseline, GNSS only (no ZUPT)


def paper_run(**changes) -> dict:
    from alignlab.envs.scenario.schema import builtin_dir
    with open(builtin_dir() / PAPER_RUN, "rb") as f:
        d = tomllib.load(f)
    return variant_of(d, **changes)


def paper_variant(arw: float = 0.1, vrw: float = 100.0, gnss_m: float = 0.03, **changes) -> dict:
    return paper_run(imu={"gyro": {"arw_dpsh": arw}, "accel": {"vrw_ugpsqhz": vrw}},
                     gnss={"horizontal_sigma_m": gnss_m, "vertical_sigma_m": gnss_m}, **changes)


def curve(res: dict) -> np.ndarray:
    return np.array([np.nan if x is None else x for x in res["timeline"]["heading_sigma_deg"]], dtype=float)


@pytest.mark.slow
def test_paper_i_heading_falls_during_acceleration_then_flat():
    res = run_once(paper_run())
    s_static, s_acc, s_acc_end, s_end = sig(res, 100), sig(res, 125), sig(res, 145), sig(res, 200)
    print(f"\n(i) heading sigma: end of static {s_static:.3f}, end of the acceleration {s_acc:.3f}, "
          f"20 s later {s_acc_end:.3f}, end {s_end:.3f} deg")
    assert s_static > 0.9 * 1.5          # nothing to observe while still (1 deg/h gyro biases: no gyrocompass)
    assert s_acc < 0.15 * s_static       # the acceleration makes it observable (Eq. 45-46)
    assert abs(s_end - s_acc_end) < 0.05 * s_acc_end  # straight line at constant speed: flat
    # and the estimate follows its sigma (a filter that never applied its attitude correction would keep the
    # start heading's error, drawn with the 1.5 deg prior, against a final sigma of about 0.1 deg)
    tl, fin = res["timeline"], res["final"]
    print(f"    final heading error {fin['heading_error_deg']:.4f} deg, sigma {fin['heading_sigma_deg']:.4f} deg")
    assert abs(fin["heading_error_deg"]) < 3.0 * fin["heading_sigma_deg"]
    e, sg = np.asarray(tl["heading_error_deg"], float), np.asarray(tl["heading_sigma_deg"], float)
    ok = np.isfinite(e) & np.isfinite(sg)
    assert ok.sum() > 100 and np.mean(np.abs(e[ok]) < 3.0 * sg[ok]) > 0.95


@pytest.mark.slow
@ODOMETER_TRUTH
def test_filter_matches_the_lateral_channel_covariance():
    """The 15-state filter's final heading sigma against the 6-state lateral-channel covariance
    of the budget (estimator/budget_motion.py, itself held to least squares in
    tests/test_budget_motion.py) on the paper's profiles: white-noise-only IMUs over the gyro
    noise, the GNSS accuracy and with or without zero-velocity updates; then with the tactical
    gyro biases, and the speed method (odometer).  Within 5 %."""
    from alignlab.envs.run.budget import scenario_budget
    white = {"bias_repeatability_dph": 0.0, "bias_instability_dph": 0.0}
    white_a = {"bias_repeatability_mg": 0.0, "bias_instability_mg": 0.0}
    cases = {}
    for arw, gnss_m, zupt in ((1.0, 0.03, False), (0.1, 0.03, False), (0.01, 0.03, False),
                              (0.1, 0.3, False), (0.1, 3.0, False), (0.1, 3.0, True)):
        d = paper_variant(arw=arw, gnss_m=gnss_m, strategy={"zupt": zupt})
        d["imu"]["gyro"].update(white)
        d["imu"]["accel"].update(white_a)
        cases[f"white ARW {arw} GNSS {gnss_m} m{' ZUPT' if zupt else ''}"] = d
    cases["tactical biases ARW 0.01"] = paper_variant(arw=0.01)
    cases["tactical biases ARW 0.1"] = paper_variant(arw=0.1)
    cases["odometer, car-gnss-odometer"] = raw("car-gnss-odometer")
    out = {}
    for label, d in cases.items():
        sc = validate_scenario(d)
        s = Run(sc, truth=truth_for(sc)).run()["final"]["heading_sigma_deg"]
        out[label] = (s, scenario_budget(sc)["total"]["heading_deg"])
    print("\nfilter / lateral-channel budget heading sigma (deg): "
          + "; ".join(f"{k}: {a:.4f}/{b:.4f}" for k, (a, b) in out.items()))
    for a, b in out.values():
        assert a == pytest.approx(b, rel=0.05)


@pytest.mark.slow
def test_track_start_keeps_the_still_periods_vertical_gyro_rate():
    """A MEMS car (industrial IMU, 0.05 deg/s turn-on gyro bias) with RTK GNSS and no initial
    heading: the filter starts from the GNSS track once moving, and takes the still period's
    mean vertical rate (bias + Omega sin L, heading-free) as a prior on the vertical gyro bias.
    Without it the heading walks at the bias, 180 deg/h, and the 25 s ramp cannot hold it (the
    filter reached 2.1 deg); with it the heading ends near the budget's lateral channel."""
    from pathlib import Path

    from alignlab.envs.run.budget import scenario_budget
    path = Path(__file__).parents[1] / "data" / "recommend" / "mems-rtk-car.toml"
    with open(path, "rb") as f:
        d = tomllib.load(f)
    sc = validate_scenario(d)
    res = Run(sc, truth=truth_for(sc)).run()
    fin = res["final"]
    pred = scenario_budget(sc)["total"]["heading_deg"]
    print(f"\nMEMS car, track start: heading error {fin['heading_error_deg']:.4f} deg, sigma "
          f"{fin['heading_sigma_deg']:.4f} deg, budget {pred:.4f} deg")
    assert fin["heading_sigma_deg"] < 0.2
    assert abs(fin["heading_error_deg"]) < 3.0 * fin["heading_sigma_deg"]
    assert 0.5 * pred < fin["heading_sigma_deg"] < 2.0 * pred


@pytest.mark.slow
@INMOTION_TRUTH
def test_correlated_gnss_error_states_keep_the_sigmas_honest():
    """SPS GNSS (1.5 m, 90 % of the variance Gauss-Markov over 200 s) on the in-motion car: the
    filter carries the correlated part as states (gp) and stays honest over 25 runs; taking it for
    white noise (estimate_gnss_error = false) averages it as if independent fix to fix and is
    over-confident over 10 runs (the check that this test can fail).

    Draws (40 and 16 before): the normalised RMS of 25 honest draws has its chi-square 99 % interval at
    [0.65, 1.37] (sqrt(chi2_25 / 25)), hence the band [0.65, 1.5] (the upper bound as test_honest_sigmas');
    measured 0.94 / 1.17 / 1.11 (40 draws: 0.87 / 1.03 / 1.04).  An honest filter's 10 draws exceed 1.6 with
    0.4 % probability (chi2_10 99.5 % quantile: 1.59); the white-noise filter's measure 2.94 (heading) and 2.53
    (pitch; 16 draws: 2.45, 2.71)."""
    out = {}
    for est, n in ((True, 25), (False, 10)):
        d = variant("car-gnss-inmotion", gnss={"preset": "sps", "rate_hz": 5.0}, strategy={"estimate_gnss_error": est})
        for k in ("horizontal_sigma_m", "vertical_sigma_m", "velocity_sigma_mps", "correlation_time_s",
                  "correlated_fraction"):
            d["gnss"].pop(k, None)
        d["gnss"]["preset"] = "sps"
        out[est] = monte_carlo(d, n)
    h, r, p = (out[True][f"{a}_normalized_rms"] for a in ("heading", "roll", "pitch"))
    hw, pw = out[False]["heading_normalized_rms"], out[False]["pitch_normalized_rms"]
    print(f"\nSPS GNSS, Gauss-Markov states: normalised RMS heading {h:.2f} roll {r:.2f} pitch {p:.2f}, "
          f"|dH| < 3 sigma {out[True]['heading_within_3sigma_fraction']:.0%}; taken as white: heading {hw:.2f} "
          f"pitch {pw:.2f}")
    for v in (h, r, p):
        assert 0.65 <= v <= 1.5
    assert out[True]["heading_within_3sigma_fraction"] >= 0.9
    assert max(hw, pw) > 1.6


@pytest.mark.slow
def test_paper_ii_gyro_noise():
    """Fig. 20: 1 deg/sqrt(h) is clearly worse; 0.1 and 0.01 draw nearly the same curve.

    As curves on the figure's scale (from 1.5 deg), 0.1 and 0.01 stay within 0.1 deg of each
    other at every instant while 1 deg/sqrt(h) is 0.5 deg away.  As final values they are
    not "the same": 0.108 against 0.044 deg (2.4x), because the roll walk of the gyro noise
    over the ramp, g ARW sqrt(T), is a lateral acceleration just as a dH is, and the
    paper's explanation ("the gyro noise is not the main source of error in the position")
    does not hold at 0.1 deg/sqrt(h) (docs/paper_discrepancies.md); the budget's covariance
    gives the same ratio (test_filter_matches_the_lateral_channel_covariance).
    """
    res = {a: run_once(paper_variant(arw=a)) for a in (1.0, 0.1, 0.01)}
    c = {a: curve(r) for a, r in res.items()}
    s = {a: r["final"]["heading_sigma_deg"] for a, r in res.items()}
    d_low, d_high = np.nanmax(np.abs(c[0.1] - c[0.01])), np.nanmax(np.abs(c[1.0] - c[0.1]))
    print(f"\n(ii) final heading sigma vs gyro ARW: {s}; largest gap between the curves: "
          f"0.1 vs 0.01 {d_low:.3f} deg, 1 vs 0.1 {d_high:.3f} deg")
    assert s[1.0] > 4.0 * s[0.1]
    assert d_low < 0.1 < 0.4 < d_high
    assert s[0.01] < s[0.1] < 3.0 * s[0.01]


@pytest.mark.slow
def test_paper_iii_accelerometer_noise():
    res = {v: run_once(paper_variant(vrw=v)) for v in (100.0, 10.0)}
    s = {v: r["final"]["heading_sigma_deg"] for v, r in res.items()}
    gap = np.nanmax(np.abs(curve(res[100.0]) - curve(res[10.0])))
    print(f"\n(iii) final heading sigma vs accel VRW: {s}; largest gap between the curves {gap:.4f} deg")
    assert 0.85 < s[10.0] / s[100.0] <= 1.0
    assert gap < 0.03


@pytest.mark.slow
def test_paper_iv_gnss_accuracy():
    """Fig. 22: GNSS accuracy changes both the convergence time and the final value strongly."""
    out = {}
    for m in (0.03, 0.3, 3.0):
        res = run_once(paper_variant(gnss_m=m))
        tl = res["timeline"]
        t_03 = next(t for t, x in zip(tl["t_s"], tl["heading_sigma_deg"], strict=False) if x is not None and x < 0.5)
        out[m] = (res["final"]["heading_sigma_deg"], res["final"]["time_to_heading_sigma_1_deg_s"] - 100.0,
                  t_03 - 100.0)
    print(f"\n(iv) (final heading sigma, time to 1 deg, time to 0.5 deg after the start) vs GNSS sigma: {out}")
    assert out[0.03][0] < out[0.3][0] < out[3.0][0]
    assert out[3.0][0] > 2.5 * out[0.03][0]
    assert out[0.03][1] < out[0.3][1] < out[3.0][1]
    assert out[3.0][1] > 3.0 * out[0.03][1] and out[3.0][2] > 3.0 * out[0.03][2]


@pytest.mark.slow
def test_paper_v_speed_change():
    out = {}
    for v in (2.5, 5.0, 10.0):
        man = [{"hold_s": 30}, {"accelerate": {"to_speed_mps": v, "over_s": 25.0}}, {"cruise_s": 20}]
        out[v] = run_once(variant("car-gnss-inmotion", duration_s=75, manoeuvre=man))["final"]["heading_sigma_deg"]
    print(f"\n(v) final heading sigma vs speed change: {out}")
    assert out[2.5] > 1.5 * out[5.0] > 1.5 * 1.5 * out[10.0]
    prod = [v * out[v] for v in out]  # Eq. 45: the lateral velocity error is dH times the speed change
    assert max(prod) < 1.25 * min(prod)


@pytest.mark.slow
@ODOMETER_TRUTH
def test_paper_vi_odometer_keeps_improving_on_the_straight_line():
    res = run_once(raw("car-gnss-odometer"))
    t0 = 30.0  # end of the acceleration
    ts = [40.0, 60.0, 100.0, 160.0]
    s = [sig(res, t) for t in ts]
    eq49 = [0.18 / (t - t0) for t in ts]  # Eq. 49: 3 cm GNSS at 10 m/s
    print(f"\n(vi) heading sigma on the straight line at {ts} s: {[round(x, 4) for x in s]} deg; "
          f"Eq. 49: {[round(x, 4) for x in eq49]} deg")
    assert all(b < a for a, b in zip(s, s[1:], strict=False))  # keeps improving on the straight line
    assert s[-1] < 0.95 * s[0]
    assert s[0] < eq49[0]                              # at least the Eq. 49 rate at first (3 cm, one fix) ...
    assert s[-1] > 3.0 * eq49[-1]                      # ... then the gyros limit it


# --------------------------------------------------------------------------- outage, unknown heading


@pytest.mark.slow
def test_gnss_outage_sigmas_grow_errors_bounded_then_recovery():
    d = variant("car-gnss-inmotion", duration_s=180, gnss={"outages_s": [[135.0, 165.0]]},
                manoeuvre=[{"hold_s": 100}, {"accelerate": {"to_speed_mps": 10.0, "over_s": 25.0}},
                           {"cruise_s": 55}])
    sc = validate_scenario(d)
    rows = []
    for i in range(3):
        r = Run(sc, run_index=i, truth=truth_for(sc))
        while r.step():
            e = r.last_estimate
            pe = r.final.get("horizontal_position_error_m")
            rows.append((i, e.t_s, e.position_sigma_m, pe, r.timeline["heading_error_deg"][-1],
                         r.timeline["heading_sigma_deg"][-1], e.velocity_sigma_mps))
    a = np.array([x for x in rows if x[4] is not None and x[3] is not None], dtype=float)

    def at(i, t):
        return a[(a[:, 0] == i) & (np.abs(a[:, 1] - t) < 0.5)][0]

    for i in range(3):
        before, end, after = at(i, 135.0), at(i, 165.0), at(i, 180.0)
        print(f"\noutage run {i}: position sigma {before[2]:.3f} -> {end[2]:.3f} -> {after[2]:.3f} m, "
              f"velocity sigma {before[6]:.4f} -> {end[6]:.4f} -> {after[6]:.4f} m/s, "
              f"heading sigma {before[5]:.4f} -> {end[5]:.4f} -> {after[5]:.4f} deg")
        assert end[2] > 2.0 * before[2] and end[6] > 2.0 * before[6]   # the outage: sigmas grow
        assert end[5] > 0.9 * before[5]   # heading: nothing new to learn on the straight line
        assert after[2] < 1.5 * before[2] and after[6] < 1.5 * before[6]  # recovered
        w = a[(a[:, 0] == i) & (a[:, 1] >= 135.0)]
        assert np.all(np.abs(w[:, 4]) < 3.0 * w[:, 5])
        assert np.all(w[:, 3] < 3.0 * w[:, 2])


@pytest.mark.slow
def test_start_from_an_unknown_heading():
    d = variant("car-gnss-inmotion", vehicle={"heading_deg": 137.0})
    del d["strategy"]["initial_heading_deg"]
    del d["strategy"]["initial_heading_sigma_deg"]
    for i in range(3):
        sc = validate_scenario(d)
        r = Run(sc, run_index=i, truth=truth_for(sc))
        res = r.run()
        f = res["final"]
        print(f"\nunknown heading run {i}: heading {f['heading_deg']:.3f} deg, error {f['heading_error_deg']:.4f}, "
              f"sigma {f['heading_sigma_deg']:.4f}, source {r.last_estimate.extra['heading_source']}")
        assert r.last_estimate.extra["heading_source"] == "track"
        assert abs(f["heading_error_deg"]) < 3.0 * f["heading_sigma_deg"]
        assert f["heading_sigma_deg"] < 0.5


# --------------------------------------------------------------------------- lock-out


@INMOTION_TRUTH
def test_over_confident_start_heading_is_recovered_not_locked_out():
    """An operator's heading 10 deg off with a 0.5 deg sigma: once the car accelerates, the filter's
    covariance cannot explain the GNSS fixes and the gate refused them all to the end (388 refused,
    95 m position error, heading 8.5 deg off at a 0.46 deg sigma).  Now 25 refusals in a row
    re-initialise it from the GNSS track: the event is a warning, the run ends honest."""
    d = variant("car-gnss-inmotion", strategy={"initial_heading_deg": 40.0, "initial_heading_sigma_deg": 0.5})
    sc = validate_scenario(d)
    r = Run(sc, run_index=0, truth=truth_for(sc))
    f = r.run()["final"]
    w = r.last_estimate.warnings
    print(f"\nlock-out case: heading error {f['heading_error_deg']:.3f} deg, sigma {f['heading_sigma_deg']:.3f}, "
          f"position error {f['position_error_m']:.3f} m, refused {f['rejected_measurements']}; {w}")
    assert any(x.startswith("filter re-initialised at t=") and "GNSS updates refused" in x for x in w)
    assert f["rejected_measurements"] < 60
    assert f["position_error_m"] < 0.5
    for k in ("heading", "roll", "pitch"):
        assert abs(f[f"{k}_error_deg"]) < 3.0 * f[f"{k}_sigma_deg"]


# --------------------------------------------------------------------------- zero-noise models


@pytest.mark.slow
@pytest.mark.parametrize("method", ["static-fine", "multi-position"])
def test_zero_noise_imu_keeps_the_filter_well_posed(method):
    """An ideal IMU (no noise, no bias): the filter's process noise and the zero-rate variance were
    exactly 0 and the covariance lost positive definiteness (static-fine: pitch 2.8 deg off with a
    0.001 deg sigma); with the floors (filter.GYRO_ARW_FLOOR_RPSS, measurements.ZARU_SIGMA_FLOOR_RPS,
    ...) every angle is within 3 sigma, the sigmas finite and positive, and the errors tiny."""
    name, ch = ("car-static-fine", dict(duration_s=100, manoeuvre=[{"hold_s": 100}])) if method == "static-fine" \
        else REFERENCE["multi-position"]
    d = variant(name, **ch, imu={"grade": "ideal", "rate_hz": 200})
    d["imu"] = {"grade": "ideal", "rate_hz": 200}
    f = run_once(d)["final"]
    for k in ("heading", "roll", "pitch"):
        e, s = f[f"{k}_error_deg"], f[f"{k}_sigma_deg"]
        print(f"\n{method} ideal IMU: {k} error {e:.3g} deg, sigma {s:.3g} deg")
        assert s is not None and math.isfinite(s) and 0.0 < s < 0.01
        assert abs(e) < 3.0 * s
        assert abs(e) < 1e-3


# --------------------------------------------------------------------------- bad input


BAD = [
    ("gnss-inmotion without gnss", "car-gnss-inmotion", {"gnss": None}, "[gnss]"),
    ("gnss-odometer without odometer", "car-gnss-odometer", {"odometer": None}, "[odometer]"),
    ("multi-position without rotate", "car-multi-position", {"manoeuvre": [{"hold_s": 300}]}, "rotate"),
    ("static-fine with a non North-finding IMU", "car-static-fine", {"imu": {"grade": "industrial", "rate_hz": 200}},
     "North-finding"),
]


@pytest.mark.parametrize("label,name,changes,needle", BAD, ids=[b[0] for b in BAD])
def test_missing_sensor_refused_before_anything_runs(capsys, write_scenario, label, name, changes, needle):
    path = write_scenario(variant(name, **changes))
    code = main(["run", str(path), "--json"])
    out, err = capsys.readouterr()
    assert code == 2
    assert out == ""
    assert needle in err and "strategy.method" in err or needle in err and "manoeuvre" in err


# --------------------------------------------------------------------------- the IMU's bias correlation times


def _still_blocks(lat: float, heading: float, rate_hz: float, seconds: int):
    """Ideal increments of a level IMU at rest (gravity and the Earth rate), in 1 s blocks."""
    from types import SimpleNamespace

    from alignlab.models.earth import earth_rate_n, normal_gravity
    from alignlab.models.rotations import euler_to_dcm

    C_bn = euler_to_dcm(0.0, 0.0, heading).T
    dt = 1.0 / rate_hz
    w_b = C_bn @ earth_rate_n(lat)
    f_b = C_bn @ np.array([0.0, 0.0, float(normal_gravity(lat, 0.0))])
    n = int(round(rate_hz))
    for s in range(seconds):
        t = s + dt * np.arange(1, n + 1)
        yield SimpleNamespace(t_s=t, dtheta_b=np.tile(w_b * dt, (n, 1)), dv_b=np.tile(f_b * dt, (n, 1)))


@pytest.mark.parametrize("option_tau", [None, 50.0])
def test_bias_random_walk_uses_the_imus_correlation_times(option_tau):
    """The filter's in-run biases are random walks of intensity ``2 sigma_GM^2 / tau`` with
    ``sigma_GM = 1.076 B`` (filter.py): tau is the IMU's own (gyro 100 s, accelerometer 300 s here,
    ``imu.gyro/accel.bias_corr_time_s``), not the 1000 s default, unless ``[strategy] bias_corr_time_s``
    gives one for both.  With no update (zupt off) the bias variance grows by exactly that over 10 s."""
    from alignlab.estimator.alignment.fine import StaticFine
    from alignlab.estimator.alignment.strategies import AlignmentContext, ImuErrorModel

    lat = math.radians(45.0)
    B_g, B_a = math.radians(0.5) / 3600.0, 2e-4
    e = ImuErrorModel(1e-5, B_g, 1e-6, 1e-3, B_a, 1e-4, gyro_bias_gm_sigma_rps=1.076 * B_g, gyro_bias_corr_time_s=100.0,
                      accel_bias_gm_sigma_mps2=1.076 * B_a, accel_bias_corr_time_s=300.0)
    opts = {"initial_heading_deg": 30.0, "zupt": False}
    if option_tau is not None:
        opts["bias_corr_time_s"] = option_tau
    s = StaticFine(AlignmentContext(lat, 0.0, 0.0, 100.0, e, options=opts))
    blocks = _still_blocks(lat, math.radians(30.0), 100.0, 16)
    for b in blocks:
        s.process(b, {})
        if s.filter is not None:
            break
    f = s.filter
    assert f is not None
    tau_g, tau_a = (100.0, 300.0) if option_tau is None else (option_tau, option_tau)
    f.flush()
    Pg0, Pa0 = float(f.P[9, 9]), float(f.P[12, 12])
    t0 = f.t_s
    for _ in range(10):
        s.process(next(blocks), {})
    f.flush()
    T = f.t_s - t0
    assert T == pytest.approx(10.0)
    assert float(f.P[9, 9]) - Pg0 == pytest.approx(2.0 * (1.076 * B_g) ** 2 / tau_g * T, rel=1e-3)
    assert float(f.P[12, 12]) - Pa0 == pytest.approx(2.0 * (1.076 * B_a) ** 2 / tau_a * T, rel=1e-3)


@pytest.mark.parametrize("carry", [True, False])
def test_filter_carries_the_imus_accelerometer_misalignment(carry):
    """A tactical IMU's 0.5 mrad accelerometer misalignment reaches the filter as six ``ma`` states with
    that prior (imu.accel.misalignment_mrad -> ImuErrorModel.accel_misalignment_rad); under acceleration
    it reads as a tilt (the tactical acceleration run's pitch normalised RMS was 2.05 without them,
    benchmarks/tactical_acceleration.toml).  ``estimate_accel_misalignment = false`` leaves them out."""
    from dataclasses import replace

    from alignlab.envs.scenario.context import alignment_context
    from alignlab.estimator.alignment.fine import FineOptions, StaticFine
    from tests.conftest import make_scenario

    sc = make_scenario(imu={"grade": "tactical", "rate_hz": 100},
                       strategy={"method": "static-fine", "initial_heading_deg": 30.0})
    ctx = alignment_context(sc)
    assert ctx.imu_errors.accel_misalignment_rad == pytest.approx(0.5e-3)
    ctx = replace(ctx, options=FineOptions(initial_heading_deg=30.0, estimate_accel_misalignment=carry))
    s = StaticFine(ctx)
    lat = ctx.lat_rad
    for b in _still_blocks(lat, math.radians(30.0), 100.0, 8):
        s.process(b, {})
    assert s.filter is not None
    assert ("ma" in s.filter.layout) is carry
    if carry:
        np.testing.assert_allclose(s.filter.sigma("ma")[[0, 2, 4, 5]], 0.5e-3, rtol=1e-9)  # unobserved at rest
