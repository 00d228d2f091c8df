"""IMU error model (models/sensors/imu.py), its config (imu_config.py) and the grade catalog.

Every test builds TruthChunk objects by hand (no MuJoCo): the IMU reads only
t_s, dtheta_b and dv_b.  Each checks a closed form.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from alignlab.models import units
from alignlab.models.earth import OMEGA_IE
from alignlab.models.errors import ConfigError
from alignlab.models.sensors import imu as imu_mod
from alignlab.models.sensors.catalog import CATALOG, GRADES, is_north_finding
from alignlab.models.sensors.imu import AxisErrors, ImuModel, ImuSpec
from alignlab.models.sensors.imu_config import imu_spec_from_dict
from alignlab.models.truth import TruthChunk

PHYS_HZ = 1000.0
IMU_HZ = 200.0


def make_truth(dtheta_b: np.ndarray, dv_b: np.ndarray, hz: float = PHYS_HZ, k0: int = 0) -> TruthChunk:
    """A TruthChunk holding given ideal increments (the other fields are cheap placeholders)."""
    n = len(dtheta_b)
    t = (np.arange(k0, k0 + n) + 1.0) / hz
    z = np.zeros(n)
    C = np.broadcast_to(np.eye(3), (n, 3, 3))
    p = np.zeros((n, 3))
    return TruthChunk(t, z, z, z, p, p, C, dtheta_b, dv_b)


def random_truth(n: int, seed: int = 0, hz: float = PHYS_HZ):
    rng = np.random.default_rng(seed)
    dth = rng.normal(0.0, 1e-3, (n, 3)) + np.array([7e-5, -2e-5, 5e-5]) / hz
    dv = rng.normal(0.0, 1e-3, (n, 3)) + np.array([0.1, -0.2, 9.8]) / hz
    return dth, dv


def run(spec: ImuSpec, dth, dv, chunks=1, seed=(1, 2), physics_hz=PHYS_HZ):
    m = ImuModel(spec, physics_hz, np.random.default_rng(seed[0]), np.random.default_rng(seed[1]))
    r = m.ratio
    n_int = len(dth) // r
    cuts = np.linspace(0, n_int, chunks + 1).round().astype(int) * r if np.isscalar(chunks) else chunks
    blocks = [m.process(make_truth(dth[a:b], dv[a:b], physics_hz, a)) for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
    return m, (
        np.concatenate([b.t_s for b in blocks]),
        np.concatenate([b.dtheta_b for b in blocks]),
        np.concatenate([b.dv_b for b in blocks]),
    )


def spec_of(gyro: AxisErrors | None = None, accel: AxisErrors | None = None, rate=IMU_HZ) -> ImuSpec:
    return ImuSpec(rate, gyro or AxisErrors(), accel or AxisErrors(), "custom")


FULL_GYRO = AxisErrors(
    bias_repeatability=5e-6,
    bias_instability=1e-6,
    bias_corr_time_s=3.0,
    white_noise=3e-5,
    scale_factor=1e-3,
    misalignment_rad=1e-3,
    bias_drift=np.array([1e-8, -2e-8, 3e-8]),
    quantization=2e-6,
)
FULL_ACCEL = AxisErrors(
    bias_repeatability=1e-3,
    bias_instability=5e-5,
    bias_corr_time_s=2.0,
    white_noise=1e-4,
    scale_factor=3e-4,
    misalignment_rad=5e-4,
    bias_fixed=np.array([1e-3, -2e-3, 5e-4]),
    quantization=1e-4,
)


# ---------------------------------------------------------------- the error model


def test_ideal_grade_returns_summed_truth_exactly():
    spec = imu_spec_from_dict({"grade": "ideal"})
    dth, dv = random_truth(2000)
    _, (t, g, a) = run(spec, dth, dv, chunks=3)
    r = 5
    ref_g = np.zeros((400, 3))
    ref_a = np.zeros((400, 3))
    for j in range(r):  # sequential sum of the 5 physics steps of each IMU interval
        ref_g = ref_g + dth[j::r]
        ref_a = ref_a + dv[j::r]
    np.testing.assert_array_equal(g, ref_g)
    np.testing.assert_array_equal(a, ref_a)
    np.testing.assert_allclose(t, (np.arange(400) + 1) / IMU_HZ, rtol=0, atol=1e-12)


@pytest.mark.parametrize("chunks", [1, 7])
def test_increments_belong_to_the_interval_ending_at_their_stamp(chunks):
    """Independent of the stamps' formula: a rate growing linearly, w(t) = c t, integrated exactly
    per physics step; each IMU increment must be the integral over (t_k - T, t_k] of its own stamp
    t_k, c (t_k^2 - (t_k - T)^2) / 2.  An increment stamped at the start of its interval (or one
    physics step late) is off by c T^2 (c T dt) per sample, 1e3 (2e2) times the tolerance."""
    c = np.array([0.4, -0.2, 0.1])  # rad/s^2
    n = 3000
    te = (np.arange(n) + 1.0) / PHYS_HZ
    dth = 0.5 * np.outer(te**2 - (te - 1.0 / PHYS_HZ) ** 2, c)
    _, (t, g, _) = run(imu_spec_from_dict({"grade": "ideal", "rate_hz": IMU_HZ}), dth, np.zeros_like(dth), chunks)
    T = 1.0 / IMU_HZ
    assert t[0] > T - 1e-12 and t[-1] == pytest.approx(te[-1], abs=1e-12)
    np.testing.assert_allclose(g, 0.5 * np.outer(t**2 - (t - T) ** 2, c), rtol=0, atol=1e-12)


def test_rate_must_divide_physics_rate():
    with pytest.raises(ConfigError, match=r"imu\.rate_hz must divide the physics rate 1000 Hz exactly, got 300") as e:
        ImuModel(spec_of(rate=300.0), PHYS_HZ, np.random.default_rng(0), np.random.default_rng(1))
    assert e.value.key == "imu.rate_hz"
    m = ImuModel(spec_of(), PHYS_HZ, np.random.default_rng(0), np.random.default_rng(1))
    dth, dv = random_truth(7)
    with pytest.raises(ValueError, match="whole number of IMU intervals"):
        m.process(make_truth(dth, dv))


def test_fixed_bias_mean_rate_closed_form():
    """Constant true rate and specific force: mean measured rate = true + bias (sign: the sensor reads high)."""
    w = np.array([3.1e-5, -1.2e-5, 5.2e-5])  # rad/s
    f = np.array([0.3, -0.1, 9.81])  # m/s^2
    n = 100_000  # 100 s at 1 kHz -> 20 000 IMU intervals
    dth = np.broadcast_to(w / PHYS_HZ, (n, 3)).copy()
    dv = np.broadcast_to(f / PHYS_HZ, (n, 3)).copy()
    bg = np.array([0.0, -0.05, 0.02]) * units.DPH_TO_RPS
    ba = np.array([0.1, 0.0, -0.2]) * units.MG_TO_MPS2
    # noise-free: exact to rounding
    _, (_, g, a) = run(spec_of(AxisErrors(bias_fixed=bg), AxisErrors(bias_fixed=ba)), dth, dv)
    np.testing.assert_allclose(g.mean(axis=0) * IMU_HZ, w + bg, rtol=1e-9, atol=1e-18)
    np.testing.assert_allclose(a.mean(axis=0) * IMU_HZ, f + ba, rtol=1e-12, atol=1e-15)
    # with white noise: the mean rate error has sigma N / sqrt(duration) -> within 4 sigma
    arw, vrw = 0.002 * units.DPSH_TO_RPSS, 10 * units.UGPSQHZ_TO_MPSSS
    spec = spec_of(AxisErrors(bias_fixed=bg, white_noise=arw), AxisErrors(bias_fixed=ba, white_noise=vrw))
    _, (_, g, a) = run(spec, dth, dv)
    D = n / PHYS_HZ
    assert np.all(np.abs(g.mean(axis=0) * IMU_HZ - (w + bg)) < 4 * arw / math.sqrt(D))
    assert np.all(np.abs(a.mean(axis=0) * IMU_HZ - (f + ba)) < 4 * vrw / math.sqrt(D))
    # the -0.05 deg/h bias is 4 sigma of the mean noise (0.012 deg/h after 100 s): resolved, with its sign
    assert np.abs(bg[1]) > 4 * arw / math.sqrt(D)
    assert g.mean(axis=0)[1] * IMU_HZ - w[1] < 0


def test_scale_factor_and_misalignment():
    """measured = (I + S + M) true, with S and M the run's drawn values; a positive s reads high."""
    dth, dv = random_truth(5000, seed=3)
    spec = spec_of(
        AxisErrors(scale_factor=1e-3, misalignment_rad=2e-3), AxisErrors(scale_factor=5e-4, misalignment_rad=1e-3)
    )
    m, (_, g, a) = run(spec, dth, dv, chunks=2)
    te = m.true_errors
    tg = dth.reshape(-1, 5, 3).sum(axis=1)
    ta = dv.reshape(-1, 5, 3).sum(axis=1)
    for p, meas, true in (("gyro", g, tg), ("accel", a, ta)):
        S, M = np.diag(te[f"{p}_scale_factor"]), te[f"{p}_misalignment"]
        assert np.all(np.diag(M) == 0.0) and np.count_nonzero(M) == 6
        A = np.eye(3) + S + M
        np.testing.assert_allclose(meas, true @ A.T, rtol=1e-13, atol=1e-18)
    # one axis by hand: a pure forward rotation leaks into L and U through M[1, 0], M[2, 0]
    x = np.zeros((1000, 3))
    x[:, 0] = 1e-4
    m2, (_, g1, _) = run(spec, x, x.copy())
    s, M = m2.true_errors["gyro_scale_factor"], m2.true_errors["gyro_misalignment"]
    np.testing.assert_allclose(g1[0], 5e-4 * np.array([1 + s[0], M[1, 0], M[2, 0]]), rtol=1e-12)
    # paper Eq. 1, m = (1 - dK) m~ - b with dK = s / (1 + s): recovers the truth on the diagonal
    dK = s[0] / (1 + s[0])
    np.testing.assert_allclose((1 - dK) * g1[:, 0], 5e-4, rtol=1e-12)


def test_scale_factor_reads_high_at_rest_from_the_ppm_config():
    """A second, independent path: the ideal grade with only a scale factor (``scale_factor_ppm``),
    an IMU at rest (1 g along body Up, the Earth rate), the one-call Monte Carlo path: over each draw
    the mean Up accelerometer output is g (1 + s_U) and the mean gyro output (1 + s) w, with s the draw's
    own value (true_errors), its spread over 40 draws the configured 300 ppm (a sign error reads g (1 - s))."""
    n = 2000
    w = np.array([5e-5, -1e-5, 5e-5])
    dth = np.tile(w / PHYS_HZ, (n, 1))
    dv = np.tile(np.array([0.0, 0.0, 9.81]) / PHYS_HZ, (n, 1))
    spec = imu_spec_from_dict({"grade": "ideal", "rate_hz": IMU_HZ, "gyro": {"scale_factor_ppm": 300.0},
                               "accel": {"scale_factor_ppm": 300.0}})
    chunks = [make_truth(dth[a:a + 500], dv[a:a + 500], k0=a) for a in range(0, n, 500)]
    s_up = []
    for k in range(40):
        m = ImuModel(spec, PHYS_HZ, np.random.default_rng(100 + k), np.random.default_rng(200 + k))
        out = m.process_chunks(chunks)
        a_up = np.concatenate([b.dv_b[:, 2] for b in out]).sum() / (n / PHYS_HZ)
        g_mean = np.concatenate([b.dtheta_b for b in out]).sum(axis=0) / (n / PHYS_HZ)
        s_a, s_g = m.true_errors["accel_scale_factor"], m.true_errors["gyro_scale_factor"]
        assert a_up == pytest.approx(9.81 * (1.0 + s_a[2]), rel=1e-12)
        np.testing.assert_allclose(g_mean, w * (1.0 + s_g), rtol=1e-12)
        s_up.append(s_a[2])
    assert float(np.std(s_up)) == pytest.approx(300e-6, rel=0.35)


def test_bias_drift_closed_form():
    """bias(t) = b + d t from switch-on: the summed increment over D is b D + d D^2 / 2 (exact integral)."""
    n = 60_000  # 60 s
    z = np.zeros((n, 3))
    b = np.array([1e-6, 0.0, -2e-6])
    d = np.array([2e-8, -1e-8, 0.0])
    ba, da = np.array([1e-3, 0, 0]), np.array([0.0, 1e-5, -2e-5]) * units.MGPS_TO_MPS3
    _, (_, g, a) = run(
        spec_of(AxisErrors(bias_fixed=b, bias_drift=d), AxisErrors(bias_fixed=ba, bias_drift=da)), z, z, 7
    )
    D = n / PHYS_HZ
    np.testing.assert_allclose(g.sum(axis=0), b * D + d * D**2 / 2, rtol=1e-9, atol=1e-18)
    np.testing.assert_allclose(a.sum(axis=0), ba * D + da * D**2 / 2, rtol=1e-9, atol=1e-15)
    # the rate at the last interval's mid-time
    np.testing.assert_allclose(g[-1] * IMU_HZ, b + d * (D - 0.5 / IMU_HZ), rtol=1e-9, atol=1e-18)


def test_white_noise_std_equals_arw_vrw():
    """std(increment) / sqrt(T) = ARW, VRW: 40 000 intervals x 3 axes (std error of a std 0.35 %) -> 3 %."""
    arw = 0.1 * units.DPSH_TO_RPSS
    vrw = 60.0 * units.UGPSQHZ_TO_MPSSS
    n = 200_000  # 200 s at 1 kHz
    z = np.zeros((n, 3))
    _, (_, g, a) = run(spec_of(AxisErrors(white_noise=arw), AxisErrors(white_noise=vrw)), z, z, 4)
    T = 1.0 / IMU_HZ
    assert g.shape == (40_000, 3)
    np.testing.assert_allclose(g.std(axis=0) / math.sqrt(T), arw, rtol=0.03)
    np.testing.assert_allclose(a.std(axis=0) / math.sqrt(T), vrw, rtol=0.03)
    # zero mean: within 4 sigma of the mean
    assert np.all(np.abs(g.mean(axis=0)) < 4 * arw * math.sqrt(T) / math.sqrt(len(g)))


@pytest.mark.slow
def test_repeatability_draws_have_the_configured_sigma():
    """Over 2000 switch-ons (6000 axis draws, std error 0.9 %): std of bias, scale, misalignment within 5 %."""
    spec = imu_spec_from_dict({"grade": "tactical"})
    draws = {k: [] for k in ("gyro_bias", "gyro_scale_factor", "gyro_misalignment", "accel_bias")}
    for seed in range(2000):
        te = ImuModel(spec, PHYS_HZ, np.random.default_rng(seed), np.random.default_rng(10_000 + seed)).true_errors
        for k in draws:
            v = te[k]
            draws[k].append(v[~np.eye(3, dtype=bool)] if v.ndim == 2 else v)
    np.testing.assert_allclose(np.std(draws["gyro_bias"]), 1.0 * units.DPH_TO_RPS, rtol=0.05)
    np.testing.assert_allclose(np.std(draws["gyro_scale_factor"]), 150e-6, rtol=0.05)
    np.testing.assert_allclose(np.std(draws["gyro_misalignment"]), 0.5e-3, rtol=0.05)
    np.testing.assert_allclose(np.std(draws["accel_bias"]), 1.0 * units.MG_TO_MPS2, rtol=0.05)
    assert abs(np.mean(draws["gyro_bias"])) < 4 * units.DPH_TO_RPS / math.sqrt(6000)


def test_gauss_markov_in_run_bias_sigma_and_correlation():
    """Stationary std = 1.076 B (GM Allan peak = flicker floor 0.664 B) and lag-1 correlation exp(-T / tau_c)."""
    B, tc = 1e-5, 0.5
    n_int = 400_000  # 2000 s at 200 Hz = 4000 correlation times
    z = np.zeros((n_int, 3))
    m, (_, g, _) = run(spec_of(AxisErrors(bias_instability=B, bias_corr_time_s=tc, bias_model="gauss-markov")), z, z, 3,
                         physics_hz=IMU_HZ)
    rate = g * IMU_HZ
    sigma = imu_mod.GM_SIGMA_PER_BIAS_INSTABILITY * B
    assert abs(imu_mod.GM_SIGMA_PER_BIAS_INSTABILITY - 1.0760) < 1e-4
    # 4000 correlation times: std error of the std ~ sqrt(tau_c / D) ~ 1.6 %
    np.testing.assert_allclose(rate.std(axis=0), sigma, rtol=0.06)
    rho = np.sum(rate[1:] * rate[:-1], axis=0) / np.sum(rate * rate, axis=0)
    np.testing.assert_allclose(rho, math.exp(-1.0 / (IMU_HZ * tc)), atol=2e-3)
    np.testing.assert_allclose(m.true_errors["gyro_inrun_bias"], rate[-1], rtol=1e-12)  # last interval's bias


def test_quantization_carries_the_residual():
    q = 1e-6
    dth, dv = random_truth(10_000, seed=5)
    dth = dth * 1e-2  # increments of a few quanta
    g_err = AxisErrors(white_noise=1e-5, quantization=q)
    _, (_, g, _) = run(spec_of(g_err), dth, dv, chunks=4)
    _, (_, g0, _) = run(spec_of(AxisErrors(white_noise=1e-5)), dth, dv, chunks=4)
    k = g / q
    np.testing.assert_allclose(k, np.round(k), atol=1e-6)  # whole quanta
    # the running sum never departs from the unquantized one by more than half a quantum: no bias
    assert np.max(np.abs(np.cumsum(g, axis=0) - np.cumsum(g0, axis=0))) <= 0.5 * q * (1 + 1e-6)
    assert np.max(np.abs(g - g0)) > 0.3 * q  # and it does quantize


def test_chunk_size_does_not_change_the_output():
    dth, dv = random_truth(20_000, seed=7)
    spec = spec_of(FULL_GYRO, FULL_ACCEL)
    _, one = run(spec, dth, dv, chunks=1)
    _, ten = run(spec, dth, dv, chunks=10)
    _, uneven = run(spec, dth, dv, chunks=np.array([0, 5, 1005, 1010, 12_000, 20_000]))
    for x, y, z in zip(one, ten, uneven, strict=True):
        np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(x, z)


def test_same_seed_is_bit_identical_and_other_seed_differs():
    dth, dv = random_truth(5000, seed=8)
    spec = spec_of(FULL_GYRO, FULL_ACCEL)
    _, a = run(spec, dth, dv, seed=(3, 4))
    _, b = run(spec, dth, dv, seed=(3, 4))
    _, c = run(spec, dth, dv, seed=(5, 4))
    np.testing.assert_array_equal(a[1], b[1])
    assert np.max(np.abs(a[1] - c[1])) > 0
    np.testing.assert_array_equal(a[2], c[2])  # accel has its own generator


def test_generators_are_independent():
    """Changing gyro settings leaves the accel output unchanged and vice versa."""
    dth, dv = random_truth(5000, seed=9)
    _, ref = run(spec_of(FULL_GYRO, FULL_ACCEL), dth, dv)
    for g in (
        AxisErrors(),
        AxisErrors(white_noise=1e-4),
        AxisErrors(bias_fixed=np.ones(3) * 1e-6),
        AxisErrors(bias_instability=1e-5, bias_corr_time_s=1.0),
    ):
        _, out = run(spec_of(g, FULL_ACCEL), dth, dv)
        np.testing.assert_array_equal(out[2], ref[2])
    _, out = run(spec_of(FULL_GYRO, AxisErrors(white_noise=1e-3)), dth, dv)
    np.testing.assert_array_equal(out[1], ref[1])
    # a fixed bias does not shift the other draws: same scale factors and noise, only the bias differs
    fixed = AxisErrors(**{**FULL_GYRO.__dict__, "bias_fixed": np.zeros(3)})
    m1, o1 = run(spec_of(FULL_GYRO, FULL_ACCEL), dth, dv)
    m2, o2 = run(spec_of(fixed, FULL_ACCEL), dth, dv)
    np.testing.assert_array_equal(m1.true_errors["gyro_scale_factor"], m2.true_errors["gyro_scale_factor"])
    assert np.max(np.abs(o1[1] - o2[1])) > 0


# ---------------------------------------------------------------- configuration


def test_units_against_hand_numbers():
    assert units.DPH_TO_RPS == pytest.approx(4.8481e-6, rel=1e-4)  # 1 deg/h
    assert units.DPSH_TO_RPSS == pytest.approx(2.9089e-4, rel=1e-4)  # 1 deg/sqrt(h) = (pi/180)/60 rad/sqrt(s)
    spec = imu_spec_from_dict(
        {
            "grade": "ideal",
            "gyro": {
                "bias_repeatability_dph": 1.0,
                "arw_dpsh": 0.002,
                "scale_factor_ppm": 100,
                "misalignment_mrad": 2,
                "bias_dph": [0.0, -0.05, 1.0],
                "bias_drift_dphps": [0, 0, 3.6],
                "quantization_urad": 1.0,
            },
            "accel": {
                "bias_repeatability_mg": 1.0,
                "vrw_ugpsqhz": 10,
                "bias_mg": [1, 0, -2],
                "bias_drift_mgps": [0, 0.5, 0],
                "quantization_mmps": 0.1,
            },
        }
    )
    g, a = spec.gyro, spec.accel
    assert g.bias_repeatability == pytest.approx(4.8481e-6, rel=1e-4)
    assert g.white_noise == pytest.approx(0.002 * 2.9089e-4, rel=1e-4)
    assert g.scale_factor == pytest.approx(1e-4)
    assert g.misalignment_rad == pytest.approx(2e-3)
    np.testing.assert_allclose(g.bias_fixed, [0.0, -0.05 * 4.8481e-6, 4.8481e-6], rtol=1e-4)
    np.testing.assert_allclose(g.bias_drift, [0, 0, 3.6 * 4.8481e-6], rtol=1e-4)
    assert g.quantization == pytest.approx(1e-6)
    assert a.bias_repeatability == pytest.approx(9.80665e-3)
    # paper's numerical application: 10 ug/sqrt(Hz) "translates to a VRW = 1e-4 m/s/sqrt(Hz)"
    assert a.white_noise == pytest.approx(9.80665e-5, rel=1e-9)
    np.testing.assert_allclose(a.bias_fixed, [9.80665e-3, 0, -2 * 9.80665e-3])
    np.testing.assert_allclose(a.bias_drift, [0, 0.5 * 9.80665e-3, 0])
    assert a.quantization == pytest.approx(1e-4)


def test_catalog_merge_and_overrides():
    nav = imu_spec_from_dict({})  # default grade navigation, rate 200
    assert nav.grade == "navigation" and nav.rate_hz == 200.0
    c = CATALOG["navigation"]
    assert nav.gyro.white_noise == pytest.approx(c["gyro"]["arw_dpsh"] * units.DPSH_TO_RPSS)
    assert nav.accel.white_noise == pytest.approx(c["accel"]["vrw_ugpsqhz"] * units.UGPSQHZ_TO_MPSSS)
    over = imu_spec_from_dict({"grade": "tactical", "rate_hz": 100, "gyro": {"arw_dpsh": 0.3}})
    t = CATALOG["tactical"]
    assert over.rate_hz == 100.0
    assert over.gyro.white_noise == pytest.approx(0.3 * units.DPSH_TO_RPSS)  # the user's key wins
    assert over.gyro.bias_repeatability == pytest.approx(t["gyro"]["bias_repeatability_dph"] * units.DPH_TO_RPS)
    assert over.accel.bias_repeatability == pytest.approx(t["accel"]["bias_repeatability_mg"] * units.MG_TO_MPS2)
    assert over.gyro.bias_fixed is None
    ideal = imu_spec_from_dict({"grade": "ideal"})
    for ax in (ideal.gyro, ideal.accel):
        assert all(
            getattr(ax, f) == 0.0
            for f in (
                "bias_repeatability",
                "bias_instability",
                "white_noise",
                "scale_factor",
                "misalignment_rad",
                "quantization",
            )
        )


@pytest.mark.parametrize(
    ("section", "message"),
    [
        ({"gyro": {"arw_dpsh": -0.1}}, "imu.gyro.arw_dpsh must be >= 0, got -0.1"),
        ({"gyro": {"arw_dpsh": "abc"}}, "imu.gyro.arw_dpsh must be a number, got 'abc'"),
        ({"accel": {"vrw_ugpsqhz": True}}, "imu.accel.vrw_ugpsqhz must be a number, got True"),
        ({"gyro": {"foo": 1}}, "imu.gyro.foo: unknown key; allowed: bias_repeatability_dph, bias_instability_dph,"),
        ({"colour": "red"}, "imu.colour: unknown key; allowed: grade, rate_hz, gyro, accel"),
        (
            {"grade": "x"},
            "imu.grade: unknown grade 'x'; allowed: ideal, consumer, industrial, tactical, navigation, strategic",
        ),
        ({"rate_hz": 0}, "imu.rate_hz must be > 0, got 0"),
        ({"accel": {"bias_mg": [1.0, 2.0]}}, "imu.accel.bias_mg must be a list of 3 numbers (F, L, U), got [1.0, 2.0]"),
        ({"gyro": {"bias_dph": [0, "a", 0]}}, "imu.gyro.bias_dph[1] must be a number, got 'a'"),
        ({"gyro": "fast"}, "imu.gyro must be a table, got 'fast'"),
        (
            {"gyro": {"bias_corr_time_s": 0}},
            "imu.gyro.bias_corr_time_s must be > 0 when bias_instability_dph > 0, got 0",
        ),
    ],
)
def test_bad_values_give_one_line_with_the_key_path(section, message):
    with pytest.raises(ConfigError) as e:
        imu_spec_from_dict(section)
    text = str(e.value)
    assert text.startswith(message), text
    assert "\n" not in text
    assert e.value.key is not None and e.value.key.startswith("imu")


def test_key_prefix_is_used():
    with pytest.raises(ConfigError, match=r"^vehicles\[1\]\.imu\.gyro\.arw_dpsh must be >= 0"):
        imu_spec_from_dict({"gyro": {"arw_dpsh": -1}}, key="vehicles[1].imu")


def test_catalog_follows_the_papers_rules():
    assert GRADES == ("ideal", "consumer", "industrial", "tactical", "navigation", "strategic")
    real = GRADES[1:]
    for prev, nxt in zip(real[:-1], real[1:], strict=True):  # each grade better than the one before
        for part, keys in (
            ("gyro", ("bias_repeatability_dph", "bias_instability_dph", "arw_dpsh")),
            ("accel", ("bias_repeatability_mg", "bias_instability_mg")),
        ):
            for k in keys:
                assert CATALOG[nxt][part][k] < CATALOG[prev][part][k], (nxt, part, k)
    for gname in real:
        for part, unit in (("gyro", "dph"), ("accel", "mg")):
            e = CATALOG[gname][part]
            # instability about an order of magnitude (or more) below repeatability
            assert e[f"bias_instability_{unit}"] <= 0.5 * e[f"bias_repeatability_{unit}"]
            assert e["bias_corr_time_s"] > 0
        imu_spec_from_dict({"grade": gname})  # every entry validates
    # North finding: repeatability 0.1 deg/h or lower -> navigation and strategic only
    nf = [g for g in real if is_north_finding(CATALOG[g]["gyro"]["bias_repeatability_dph"])]
    assert nf == ["navigation", "strategic"]
    assert CATALOG["navigation"]["accel"]["vrw_ugpsqhz"] == 10.0  # iXal A5, paper Ref1


def test_named_units_validate_and_keep_their_datasheet_figures():
    """Each named unit validates, fills its class's place (MEMS consumer, industrial and tactical, FOG tactical and
    navigation, RLG navigation) and keeps its figures."""
    from alignlab.models.sensors.catalog import UNITS

    assert {"mpu9250", "mti1", "stim300", "kvh1750", "octans", "hg9900"} <= set(UNITS)
    mpu = imu_spec_from_dict({"grade": "mpu9250"})
    assert mpu.gyro.white_noise == pytest.approx(0.01 * math.radians(1.0))  # 0.01 deg/s/sqrt(Hz) in rad/sqrt(s)
    assert mpu.accel.white_noise == pytest.approx(300e-6 * units.G0_MPS2)  # 300 ug/sqrt(Hz)
    assert mpu.accel.range == pytest.approx(16.0 * units.G0_MPS2) and mpu.sampling == "sample"
    mti = imu_spec_from_dict({"grade": "mti1"})
    assert mti.gyro.bias_instability == pytest.approx(10.0 * units.DPH_TO_RPS)
    assert mti.gyro.white_noise == pytest.approx(0.007 * math.radians(1.0), rel=0.01)  # 0.42 deg/sqrt(h)
    assert mti.accel.white_noise == pytest.approx(120e-6 * units.G0_MPS2) and mti.bandwidth_hz == 255.0
    # Octans: Eq. 16 turns the sheet's 0.1 deg secant latitude into the East bias eps = 0.1 deg x Omega_ie
    octans = imu_spec_from_dict({"grade": "octans"})
    eps = math.radians(0.1) * OMEGA_IE
    assert octans.gyro.bias_repeatability == pytest.approx(eps, rel=0.01)
    assert is_north_finding(UNITS["octans"]["gyro"]["bias_repeatability_dph"])
    assert not is_north_finding(UNITS["mti1"]["gyro"]["bias_repeatability_dph"])
    stim = imu_spec_from_dict({"grade": "stim300"})
    assert stim.gyro.bias_instability == pytest.approx(0.5 * units.DPH_TO_RPS)  # STIM300 0.5 deg/h
    assert stim.gyro.white_noise == pytest.approx(0.15 * units.DPSH_TO_RPSS)
    assert stim.gyro.g_sensitivity == pytest.approx(1.0 * units.DPH_TO_RPS / units.G0_MPS2)
    assert stim.gyro.range == pytest.approx(math.radians(400.0)) and stim.bandwidth_hz == 66.0
    hg = imu_spec_from_dict({"grade": "hg9900", "rate_hz": 100})
    assert hg.gyro.white_noise == pytest.approx(0.002 * units.DPSH_TO_RPSS) and hg.rate_hz == 100.0
    assert hg.accel.bias_repeatability == pytest.approx(25e-6 * units.G0_MPS2)
    assert is_north_finding(UNITS["hg9900"]["gyro"]["bias_repeatability_dph"])
    assert not is_north_finding(UNITS["stim300"]["gyro"]["bias_repeatability_dph"])
    for name in UNITS:
        imu_spec_from_dict({"grade": name})


def test_a_range_that_is_not_reached_gives_the_summed_bits():
    """A front end with only a range (not reached) returns exactly the summed increments (no rate round trip)."""
    dth, dv = random_truth(4000, seed=11)
    _, a = run(spec_of(), dth, dv, chunks=3)
    clip = spec_of(AxisErrors(range=100.0), AxisErrors(range=1000.0))
    assert ImuModel(clip, PHYS_HZ, np.random.default_rng(0), np.random.default_rng(1)).needs_physics_rate
    _, b = run(clip, dth, dv, chunks=3)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
