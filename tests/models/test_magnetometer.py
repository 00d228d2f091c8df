"""Magnetometer: WMM2025 official test values, Eq. 41 (hard iron / bias), Eq. 42 (disturbances),
declination, the magnetometer strategy, independence of the random streams, bad input."""

from __future__ import annotations

import dataclasses
import datetime as dt
import math
from dataclasses import dataclass

import numpy as np
import pytest

from alignlab.estimator.alignment.strategies import AlignmentContext, ImuErrorModel, get_strategy
from alignlab.models.errors import ConfigError
from alignlab.models.rotations import euler_to_dcm
from alignlab.models.sensors.config import validate_section
from alignlab.models.sensors.magnetometer import MagneticModel, Magnetometer, check_magnetic_date, wmm2025
from alignlab.models.truth import Kinematics, TruthIntegrator
from alignlab.models.units import MG_TO_MPS2, UGPSQHZ_TO_MPSSS
from tests.conftest import shared_path

WMM_TABLE = shared_path("data", "wmm", "WMM2025_TEST_VALUE_TABLE_FOR_REPORT.txt")
LAT0, LON0, H0 = math.radians(45.0), math.radians(-4.5), 20.0
YEAR = 2026.4
HEADING = math.radians(30.0)


def _table():
    if not WMM_TABLE.exists():
        pytest.skip(f"official WMM2025 test values {WMM_TABLE} are absent (they live in ../shared)")
    rows = np.loadtxt(WMM_TABLE, comments="#")
    assert rows.shape == (12, 19)
    return rows


@pytest.mark.parametrize("row", list(range(12)))
def test_wmm2025_official_test_values(row):
    year, h_km, lat, lon, X, Y, Z, H, F, incl, decl = _table()[row][:11]
    p = wmm2025(lat, lon, h_km * 1000.0, year)
    # the table is rounded to 0.1 nT and 0.01 deg
    assert abs(p.x_nt - X) <= 0.05 + 1e-6
    assert abs(p.y_nt - Y) <= 0.05 + 1e-6
    assert abs(p.z_nt - Z) <= 0.05 + 1e-6
    assert abs(p.declination_deg - decl) <= 0.005 + 1e-9
    assert abs(p.inclination_deg - incl) <= 0.005 + 1e-9
    np.testing.assert_allclose(p.field_n_nt, [X, -Y, -Z], atol=0.05 + 1e-6)  # NWU


def test_magnetic_model_gradient_expansion():
    m = MagneticModel(LAT0, LON0, H0, YEAR)
    d = np.array([4000.0, -3000.0, 200.0])
    R_N, R_E = 6388838.3, 6388838.3  # approximate radii at 45 deg are enough to place the point
    lat = math.degrees(LAT0 + d[0] / R_N)
    lon = math.degrees(LON0 - d[1] / (R_E * math.cos(LAT0)))
    direct = wmm2025(lat, lon, H0 + d[2], YEAR).field_n_nt
    np.testing.assert_allclose(m.field_n(d), direct, atol=0.5)
    assert np.linalg.norm(direct - m.field_n_nt) > 5.0  # the gradient term matters
    assert m.horizontal_nt == pytest.approx(math.hypot(*m.field_n_nt[:2]))


def static_truth(duration_s=5.0, rate_hz=100.0, roll=0.0, pitch=0.0, heading=HEADING, extras=None):
    t = np.arange(1, int(duration_s * rate_hz) + 1) / rate_hz
    n = len(t)
    C = np.broadcast_to(euler_to_dcm(roll, pitch, heading), (n, 3, 3)).copy()
    z = np.zeros((n, 3))
    integ = TruthIntegrator(LAT0, LON0, H0, Kinematics(np.array([0.0]), z[:1], C[:1], z[:1]))
    return integ.process(Kinematics(t, z, C, z, extras or {}))


@dataclass(frozen=True)
class IdealImu:
    t_s: np.ndarray
    dtheta_b: np.ndarray
    dv_b: np.ndarray


def context(**options):
    err = ImuErrorModel(
        gyro_bias_rps=0.0,
        gyro_bias_instability_rps=0.0,
        gyro_arw_rpss=0.0,
        accel_bias_mps2=0.05 * MG_TO_MPS2,
        accel_bias_instability_mps2=0.0,
        accel_vrw_mpsps=20 * UGPSQHZ_TO_MPSSS,
    )
    return AlignmentContext(LAT0, LON0, H0, 100.0, err, options=options, sensors=frozenset({"magnetometer"}))


@pytest.fixture(scope="module")
def model():
    return MagneticModel(LAT0, LON0, H0, YEAR)


def mag_heading(truth, model, seed=0, engine_on=False, arm=(0.0, 0.0, 0.0), **cfg):
    """Run the magnetometer strategy on an ideal IMU; returns (estimate, heading error rad)."""
    cfg.setdefault("noise_nt", 0.0)
    cfg.setdefault("declination_error_sigma_deg", 0.0)  # the INS's model is the truth unless a test says otherwise
    options = {k: cfg.pop(k) for k in list(cfg) if k == "declination_correction"}
    sensor = Magnetometer(
        validate_section("magnetometer", cfg),
        np.asarray(arm, float),
        np.random.default_rng(seed),
        model,
        engine_on=engine_on,
    )
    ctx = context(**options)
    s = get_strategy("magnetometer")(ctx)
    s.process(IdealImu(truth.t_s, truth.dtheta_b, truth.dv_b), {"magnetometer": sensor.process(truth)})
    est = s.estimate()
    return est, float(np.angle(np.exp(1j * (est.heading_rad - HEADING))))


def horizontal_perp_b(model, heading=HEADING):
    """Unit vector in body axes (level vehicle), horizontal, 90 deg to the left of the horizontal field."""
    B_b = euler_to_dcm(0.0, 0.0, heading).T @ model.field_n_nt
    h = np.array([B_b[0], B_b[1], 0.0]) / math.hypot(B_b[0], B_b[1])
    return np.array([-h[1], h[0], 0.0]), h


def test_clean_sensor_gives_true_heading_also_tilted(model):
    truth = static_truth(roll=math.radians(5.0), pitch=math.radians(-4.0))
    est, err = mag_heading(truth, model)
    assert abs(err) < 1e-6
    assert est.roll_rad == pytest.approx(math.radians(5.0), abs=1e-6)


def test_field_in_body_axes(model):
    # pointing at magnetic North, level: the field is ahead and down, nothing sideways
    truth = static_truth(duration_s=1.0, heading=model.declination_rad)
    cfg = validate_section("magnetometer", {"noise_nt": 0.0, "declination_error_sigma_deg": 0.0})
    s = Magnetometer(cfg, np.zeros(3), np.random.default_rng(0), model)
    m = s.process(truth).m_b_nt
    np.testing.assert_allclose(m[0], [model.horizontal_nt, 0.0, model.field_n_nt[2]], atol=1e-6)
    assert m[0, 2] < 0  # northern hemisphere: the field points down (-Up)


@pytest.mark.parametrize("b_nt", [200.0, -500.0])
def test_hard_iron_heading_error_is_eq41(model, b_nt):
    perp, along = horizontal_perp_b(model)
    est, err = mag_heading(static_truth(), model, hard_iron_nt=tuple(b_nt * perp))
    eq41_deg = 180 / math.pi * b_nt / model.horizontal_nt
    assert math.degrees(err) == pytest.approx(eq41_deg, rel=0.10)
    # a bias along the field changes the strength, not the heading
    _, err_along = mag_heading(static_truth(), model, bias_nt=tuple(abs(b_nt) * along))
    assert abs(math.degrees(err_along)) < 0.01 * abs(eq41_deg)


def test_disturbances_give_eq42(model):
    perp, _ = horizontal_perp_b(model)
    D = 300.0
    eq42_deg = 180 / math.pi * D / model.horizontal_nt
    # engine field, body fixed, on with the engine
    _, err_on = mag_heading(static_truth(), model, engine_on=True, engine_field_nt=tuple(D * perp))
    _, err_off = mag_heading(static_truth(), model, engine_on=False, engine_field_nt=tuple(D * perp))
    assert math.degrees(err_on) == pytest.approx(eq42_deg, rel=0.10)
    assert abs(err_off) < 1e-6
    ex = {"engine_on": np.ones(500, bool)}
    _, err_ex = mag_heading(static_truth(extras=ex), model, engine_field_nt=tuple(D * perp))
    assert err_ex == pytest.approx(err_on, rel=1e-9)
    # a world anomaly at the sensor, horizontal field at right angles to the Earth's (to its left)
    C = euler_to_dcm(0.0, 0.0, HEADING)
    f_n = tuple(D * (C @ perp))
    arm = (0.6, -0.4, 0.5)
    at = tuple(C @ np.array(arm))
    anom = [{"position_m": at, "field_nt": f_n, "extent_m": 3.0}]
    _, err_a = mag_heading(static_truth(), model, arm=arm, anomalies=anom)
    assert math.degrees(err_a) == pytest.approx(eq42_deg, rel=0.10)
    far = [{"position_m": (at[0] + 30.0, at[1], at[2]), "field_nt": f_n, "extent_m": 3.0}]
    _, err_far = mag_heading(static_truth(), model, arm=arm, anomalies=far)
    assert abs(err_far) < 1e-3 * abs(err_a)


def test_without_declination_correction_the_heading_is_off_by_the_declination():
    # Seattle, where the declination is about 15 deg East
    lat, lon = math.radians(47.6205), math.radians(-122.3493)
    m = MagneticModel(lat, lon, 0.0, 2025.25)
    assert math.degrees(m.declination_rad) == pytest.approx(15.07, abs=0.01)
    truth = static_truth()
    est_on, err_on = mag_heading(truth, m)
    est_off, err_off = mag_heading(truth, m, declination_correction=False)
    assert abs(err_on) < 1e-6
    assert err_off == pytest.approx(-m.declination_rad, abs=1e-6)
    assert est_off.heading_sigma_rad > m.declination_rad > est_on.heading_sigma_rad


def test_strategy_sigma_follows_eq41_and_matches_monte_carlo(model):
    truth = static_truth(duration_s=2.0)
    errs = []
    for seed in range(300):
        est, err = mag_heading(truth, model, seed=seed, bias_repeatability_nt=100.0, noise_nt=50.0)
        errs.append(err)
    n = est.extra["samples"]
    assert n == 20
    # the sensor part of the sigma is Eq. 41 with the declared error (+ noise / sqrt(N))
    s_tilt = est.roll_sigma_rad
    sensor_part = math.sqrt(
        est.heading_sigma_rad**2 - model.declination_sigma_rad**2 - (math.tan(model.inclination_rad) * s_tilt) ** 2
    )
    assert sensor_part == pytest.approx(math.hypot(100.0, 50.0 / math.sqrt(n)) / model.horizontal_nt, rel=1e-6)
    # and the simulated errors have that spread (no declination or tilt error is simulated here)
    assert np.std(errs) == pytest.approx(sensor_part, rel=0.10)


def test_default_field_draws_the_wmm_declination_error_and_the_sigma_covers_it(model):
    # by default the true declination differs from the INS's WMM by a per-run draw of the WMM sigma
    # (crustal field): the errors then scatter by the whole claimed sigma, sensor part and declination
    truth = static_truth(duration_s=2.0)
    errs, sig = [], []
    for seed in range(400):
        est, err = mag_heading(truth, model, seed=seed, bias_repeatability_nt=100.0, noise_nt=50.0,
                               declination_error_sigma_deg=None)
        errs.append(err)
        sig.append(est.heading_sigma_rad)
    errs, sig = np.asarray(errs), np.asarray(sig)
    sensor = math.hypot(100.0, 50.0 / math.sqrt(20)) / model.horizontal_nt
    assert model.declination_sigma_rad > 0.8 * sensor  # the declination part is not negligible here
    # normalised RMS 1 within the 400-draw scatter (about 0.035); without the draw it would be
    # sensor / sigma, about 0.6; with the draw applied with the wrong sign nothing changes (symmetric),
    # so the draw's sign is checked against a fixed error below
    assert np.sqrt(np.mean((errs / sig) ** 2)) == pytest.approx(1.0, abs=0.12)
    # the draw rotates the true field clockwise like model_declination_error_deg: heading error -d
    s = Magnetometer(validate_section("magnetometer", {"noise_nt": 0.0, "declination_error_sigma_deg": 2.0}),
                     np.zeros(3), np.random.default_rng(3), model)
    d = s.declination_error_deg
    assert abs(d) > 0.1 and s.summary()["declination_error_deg"] == d
    est, err = mag_heading(truth, model, model_declination_error_deg=d)
    assert math.degrees(err) == pytest.approx(-d, abs=1e-6)


def test_soft_iron_scales_the_field(model):
    truth = static_truth(duration_s=1.0)
    S = ((1.05, 0.02, 0.0), (0.02, 0.95, 0.0), (0.0, 0.0, 1.0))
    s = Magnetometer(
        validate_section("magnetometer", {"noise_nt": 0.0, "declination_error_sigma_deg": 0.0, "soft_iron": S}),
        np.zeros(3),
        np.random.default_rng(0),
        model,
    )
    m = s.process(truth).m_b_nt[0]
    B_b = euler_to_dcm(0.0, 0.0, HEADING).T @ model.field_n_nt
    np.testing.assert_allclose(m, np.asarray(S) @ B_b, atol=1e-6)


def test_switching_the_magnetometer_on_leaves_gnss_and_imu_bit_identical(model):
    from alignlab.envs.run.runner import rng_for
    from alignlab.models.sensors.gnss import GnssReceiver
    from alignlab.models.sensors.imu import ImuModel
    from alignlab.models.sensors.imu_config import imu_spec_from_dict

    truth = static_truth(duration_s=3.0, rate_hz=1000.0)
    spec = imu_spec_from_dict({"grade": "tactical", "rate_hz": 100})

    def chain(with_mag: bool):
        imu = ImuModel(spec, 1000.0, rng_for(7, "imu.gyro"), rng_for(7, "imu.accel"))
        gnss = GnssReceiver(
            validate_section("gnss", {"preset": "sps"}), np.array([0.7, 0.1, 1.4]), rng_for(7, "sensor.gnss")
        )
        mag = (
            Magnetometer(
                validate_section("magnetometer", {"bias_repeatability_nt": 50.0}),
                np.zeros(3),
                rng_for(7, "sensor.magnetometer"),
                model,
            )
            if with_mag
            else None
        )
        out = []
        for a in range(0, 3000, 1000):
            sl = slice(a, a + 1000)
            chunk = dataclasses.replace(
                truth, **{f.name: getattr(truth, f.name)[sl] for f in dataclasses.fields(truth) if f.name != "extras"}
            )
            i = imu.process(chunk)
            if mag is not None:
                mag.process(chunk)
            g = gnss.process(chunk)
            out.append((i.dtheta_b.copy(), i.dv_b.copy(), g.lat_rad.copy(), g.h_m.copy(), g.v_n.copy()))
        return out

    off, on = chain(False), chain(True)
    for a, b in zip(off, on, strict=True):
        for x, y in zip(a, b, strict=True):
            assert np.array_equal(x, y, equal_nan=True)


def test_dates_outside_wmm2025_are_refused():
    from alignlab.envs.scenario.schema import SiteConfig

    def Site(d):
        return SiteConfig(date=d)

    for d in (dt.date(2024, 12, 31), dt.date(2030, 6, 1)):
        with pytest.raises(ConfigError) as ei:
            validate_section("magnetometer", {}, site=Site(d))
        assert ei.value.key == "site.date" and d.isoformat() in str(ei.value) and "\n" not in str(ei.value)
    assert check_magnetic_date(Site(dt.date(2026, 6, 1))) == pytest.approx(2026.414, abs=1e-3)
    with pytest.raises(ConfigError, match="site.date"):
        MagneticModel(LAT0, LON0, H0, 2031.0)


@pytest.mark.parametrize(
    "data,key",
    [
        ({"noise_nt": -1.0}, "magnetometer.noise_nt"),
        ({"bias_repeatability_nt": -5.0}, "magnetometer.bias_repeatability_nt"),
        ({"bias_nt": [1.0, 2.0]}, "magnetometer.bias_nt"),
        ({"soft_iron": [[1, 0, 0], [0, 1, 0], [0, 0, 0]]}, "magnetometer.soft_iron"),
        (
            {"anomalies": [{"position_m": [0, 0, 0], "field_nt": [1, 0, 0], "extent_m": 0}]},
            "magnetometer.anomalies[0].extent_m",
        ),
        ({"hard_iron": [1, 2, 3]}, "magnetometer.hard_iron"),
    ],
)
def test_bad_input_names_the_key(data, key):
    with pytest.raises(ConfigError) as ei:
        validate_section("magnetometer", data)
    assert str(ei.value).startswith(key) and "\n" not in str(ei.value)


def test_bad_date_exits_2_from_the_command_line(capsys, write_scenario):
    from alignlab.envs.cli.main import main
    from tests.conftest import scenario_dict

    path = write_scenario(scenario_dict(site={"date": dt.date(2031, 1, 1)}, magnetometer={"noise_nt": 50.0}))
    code = main(["run", str(path), "--json"])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "site.date" in lines[0] and "WMM2025" in lines[0]
