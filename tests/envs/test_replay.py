"""``alignlab replay``: readers, body axes, the replay loop, the lasergyro recording, bad input.

The real recording ``../shared/data/psins-lasergyro/lasergyro.imu`` is read from the shared folder (nothing of
it is copied into the repository); those tests are skipped with a reason when it is absent.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from alignlab.envs.cli.main import main
from alignlab.envs.replay.readers import axes_matrix, psins_attitude_to_alignlab, read_psins, read_recording
from alignlab.envs.replay.replay import replay
from alignlab.estimator.alignment.strategies import available
from alignlab.models.earth import OMEGA_IE, earth_rate_n, normal_gravity
from alignlab.models.errors import ConfigError
from alignlab.models.rotations import euler_to_dcm
from alignlab.models.sensors.catalog import CATALOG
from alignlab.models.units import ARCSEC_TO_RAD, DEG_TO_RAD, DPH_TO_RPS, DPSH_TO_RPSS, UGPSQHZ_TO_MPSSS
from tests.conftest import make_scenario, shared_path

LASERGYRO = shared_path("data", "psins-lasergyro", "lasergyro.imu")
needs_lasergyro = pytest.mark.skipif(not LASERGYRO.is_file(),
                                     reason=f"real recording {LASERGYRO} is absent (it lives in ../shared)")


def _cli(capsys, argv):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


# --------------------------------------------------------------------------------------------- body axes


def test_axes_matrices():
    M = axes_matrix("RFU")  # file X right, Y forward, Z up
    np.testing.assert_array_equal(M @ [1, 0, 0], [0, -1, 0])  # right = -left
    np.testing.assert_array_equal(M @ [0, 1, 0], [1, 0, 0])
    np.testing.assert_array_equal(M @ [0, 0, 1], [0, 0, 1])
    np.testing.assert_array_equal(axes_matrix("FRD"), np.diag([1.0, -1.0, -1.0]))
    np.testing.assert_array_equal(axes_matrix("flu"), np.eye(3))
    np.testing.assert_array_equal(axes_matrix("ned"), axes_matrix("FRD"))
    np.testing.assert_array_equal(axes_matrix("enu"), axes_matrix("RFU"))
    np.testing.assert_array_equal(axes_matrix("psins"), axes_matrix("RFU"))
    for bad in ("FRU", "RFD", "FFU", "XYZ", "FL", "FLUD"):  # left-handed, repeated axis, not letters, length
        with pytest.raises(ConfigError, match="--axes"):
            axes_matrix(bad)


def test_psins_attitude_conversion():
    # PSINS yaw is counter-clockwise from North: yaw -90.6 is 90.6 deg clockwise (facing East-ish)
    r, p, h = psins_attitude_to_alignlab(0.0, 0.0, -90.6)
    assert h == pytest.approx(90.6, abs=1e-12) and r == pytest.approx(0.0, abs=1e-12)
    assert p == pytest.approx(0.0, abs=1e-12)
    # PSINS pitch (about X right, nose up) and roll (about Y forward, right side down) keep their sign
    r, p, h = psins_attitude_to_alignlab(5.0, 0.0, 30.0)
    assert (r, p, h) == pytest.approx((0.0, 5.0, 330.0), abs=1e-9)
    r, p, h = psins_attitude_to_alignlab(0.0, 3.0, 0.0)
    assert (r, p, h) == pytest.approx((3.0, 0.0, 0.0), abs=1e-9)


# --------------------------------------------------------------------------------------------- readers


LAT_DEG = 34.0


def _static_increments(roll_deg, pitch_deg, heading_deg, n, dt, lat_deg=LAT_DEG, h_m=100.0):
    """Exact increments (n, 3) of a static IMU in FLU: C_bn omega_ie_n dt and C_bn [0, 0, g] dt."""
    C_nb = euler_to_dcm(roll_deg * DEG_TO_RAD, pitch_deg * DEG_TO_RAD, heading_deg * DEG_TO_RAD)
    lat = lat_deg * DEG_TO_RAD
    w_b = C_nb.T @ earth_rate_n(lat)
    f_b = C_nb.T @ np.array([0.0, 0.0, float(normal_gravity(lat, h_m))])
    return np.tile(w_b * dt, (n, 1)), np.tile(f_b * dt, (n, 1))


def _counts(x, scale):
    """Integer counts of increments ``x`` (n, 3) carrying the rounding over (as an RLG pulse counter does)."""
    c = np.round(np.cumsum(x, axis=0) / scale)
    return np.diff(np.vstack([np.zeros(3), c]), axis=0).astype(np.int64)


def write_psins(path, roll_deg=1.0, pitch_deg=-2.0, heading_deg=120.0, n=6000, header=None, yaw0=-119.0):
    """A PSINS SIMU file of a static IMU (X right, Y forward, Z up), 100 Hz, 0.1 arcsec and 125 ug*s counts."""
    dt, g = 0.01, 9.780327
    dth, dv = _static_increments(roll_deg, pitch_deg, heading_deg, n, dt)
    M = axes_matrix("RFU")
    gyro = _counts(dth @ M, 0.1 * ARCSEC_TO_RAD)  # FLU -> RFU is M^T
    acc = _counts(dv @ M, 125e-6 * g)
    lines = ["% PSINS-format SIMU log file. (test)", "%   [pitch0, roll0, yaw0, VE0, VN0, VU0]", ""]
    lines += header or [f"0.0 0.0 {yaw0} 0 0 0", f"{LAT_DEG} 108.9 100.0 0.0 10.0 {g}",
                        "0.1 0.1 0.1 125.0 125.0 125.0"]
    body = "\n".join(" ".join(map(str, r)) for r in np.hstack([gyro, acc]))
    path.write_text("\n".join(lines) + "\n" + body + "\n")
    return path


def test_psins_reader_static_closed_form(tmp_path):
    """A synthetic static PSINS file (exact Earth rate and gravity, integer counts): the reader's scale
    factors, time base and RFU mapping give back the attitude it was made from."""
    p = write_psins(tmp_path / "static.imu")
    rec = read_psins(p)
    assert rec.rate_hz == pytest.approx(100.0) and rec.axes == "RFU" and len(rec.t_s) == 6000
    assert rec.t_s[0] == pytest.approx(0.01) and rec.t_s[-1] == pytest.approx(60.0)
    assert (rec.lat_deg, rec.lon_deg, rec.height_m) == (LAT_DEG, 108.9, 100.0)
    assert rec.header_attitude["heading_deg"] == pytest.approx(119.0)
    res = replay(rec, "gyrocompass", grade="ideal")
    f = res["final"]
    # counts of 0.1 arcsec over 60 s: Earth-rate direction to ~1e-4 rad; 125 ug*s counts: tilt to ~1e-6 rad
    assert f["heading_deg"] == pytest.approx(120.0, abs=0.02)
    assert f["roll_deg"] == pytest.approx(1.0, abs=1e-3) and f["pitch_deg"] == pytest.approx(-2.0, abs=1e-3)
    assert res["header_attitude"]["heading_minus_header_deg"] == pytest.approx(1.0, abs=0.02)
    # the same file read as FLU is a different (wrong) vehicle: the mapping matters
    wrong = replay(rec, "gyrocompass", grade="ideal", axes="FLU")
    assert abs(wrong["final"]["heading_deg"] - 120.0) > 45.0


def _sim_run(tmp_path, method="inertial-frame", sections=None):
    from alignlab.envs.records.writer import RunRecorder
    from alignlab.envs.run.runner import Run

    sc = make_scenario(strategy={"method": method},
                       vehicle={"kind": "car", "heading_deg": 30.0, "engine_idle": True}, **(sections or {}))
    path = tmp_path / "run.mcap"
    with RunRecorder(path, scenario_toml=sc.to_toml(), scenario_name=sc.name, seed=sc.seed, version="t") as rec:
        res = Run(sc, recorder=rec).run()
        rec.result(res)
    return sc, path, res


KEYS = ("heading_deg", "roll_deg", "pitch_deg", "heading_sigma_deg", "roll_sigma_deg", "pitch_sigma_deg")


@pytest.mark.parametrize("method,sections", [("inertial-frame", None), ("gyrocompass", None),
                                             ("magnetometer", {"magnetometer": {"rate_hz": 10}})])
def test_mcap_replay_equals_the_run(tmp_path, method, sections):
    """A simulated run recorded to MCAP and replayed through the same strategy gives the same estimate
    (the aiding sensors' messages are fed back too)."""
    _sc, path, res = _sim_run(tmp_path, method, sections)
    out = replay(read_recording(path))
    assert out["method"] == method and out["format"] == "mcap" and out["axes"] == "FLU"
    assert out["site"]["lat_deg"] == 45.0 and out["imu"]["samples"] == 2000
    for k in KEYS:
        assert out["final"][k] == pytest.approx(res["final"][k], abs=1e-9, rel=0), k
    assert out["timeline"]["t_s"] == res["timeline"]["t_s"]
    assert out["timeline"]["heading_sigma_deg"] == res["timeline"]["heading_sigma_deg"]
    assert out["recorded_final"]["heading_deg"] == res["final"]["heading_deg"]
    # and through another strategy: level gives the same roll and pitch as gyrocompass (both are Eq. 2-4)
    lv = replay(read_recording(path), "level")
    if method == "gyrocompass":
        assert lv["final"]["roll_deg"] == pytest.approx(res["final"]["roll_deg"], abs=1e-12)
    assert lv["final"]["heading_deg"] is None


def test_mcap_replay_of_a_gnss_run_equals_the_run(tmp_path):
    """A GNSS-aided run (gnss-inmotion, the car moving) replays to its recorded ``final``: the GNSS
    block from the log has no ``__len__`` (it crashed with a TypeError) and its lever arm, one value
    per block, is kept in the channel metadata (it was dropped)."""
    from alignlab.envs.records.writer import RunRecorder
    from alignlab.envs.run.runner import Run

    sc = make_scenario(strategy={"method": "gnss-inmotion", "initial_heading_deg": 31.0},
                       vehicle={"kind": "car", "heading_deg": 30.0, "engine_idle": True}, duration_s=30.0,
                       manoeuvre=[{"hold_s": 10.0}, {"accelerate": {"to_speed_mps": 5.0, "over_s": 5.0}},
                                  {"cruise_s": 15.0}],
                       gnss={"rate_hz": 5, "horizontal_sigma_m": 0.03, "vertical_sigma_m": 0.03})
    path = tmp_path / "gnss.mcap"
    with RunRecorder(path, scenario_toml=sc.to_toml(), scenario_name=sc.name, seed=sc.seed, version="t") as rec:
        res = Run(sc, recorder=rec).run()
        rec.result(res)
    recording = read_recording(path)
    lever = recording.aids["gnss"]["scalars"]["lever_arm_b"]
    assert np.linalg.norm(lever) > 0.1  # the car's roof antenna, not a default zero
    out = replay(recording)
    assert res["final"]["heading_sigma_deg"] < 1.0  # the filter ran on the GNSS fixes
    for k in KEYS:
        assert out["final"][k] == pytest.approx(res["final"][k], abs=1e-9, rel=0), k
    assert out["timeline"]["heading_sigma_deg"] == res["timeline"]["heading_sigma_deg"]


def _odometer_run(tmp_path, old_block: bool = False):
    """A 30 s gnss-odometer car run with a turn, recorded; ``old_block``: the odometer's blocks without
    their lever arm, as logs were written before issue 21."""
    import dataclasses

    from alignlab.envs.records.writer import RunRecorder
    from alignlab.envs.run.runner import Run
    from alignlab.models.sensors.odometer import OdometerBlock

    sc = make_scenario(strategy={"method": "gnss-odometer", "initial_heading_deg": 31.0}, duration_s=30.0,
                       manoeuvre=[{"hold_s": 5.0}, {"accelerate": {"to_speed_mps": 8.0, "over_s": 5.0}},
                                  {"turn": {"by_deg": 60.0, "rate_dps": 10.0}}, {"cruise_s": 14.0}],
                       gnss={"rate_hz": 5, "horizontal_sigma_m": 0.03, "vertical_sigma_m": 0.03},
                       odometer={"rate_hz": 10, "noise_mps": 0.02})
    path = tmp_path / "odo.mcap"
    with RunRecorder(path, scenario_toml=sc.to_toml(), scenario_name=sc.name, seed=sc.seed, version="t") as rec:
        run = Run(sc, recorder=rec)
        if old_block:
            Old = dataclasses.make_dataclass("OdometerBlock", [(f.name, f.type) for f in dataclasses.fields(
                OdometerBlock) if f.name != "lever_arm_b"], namespace={"__len__": lambda self: len(self.t_s)})
            odo = run.sensors["odometer"]
            process = odo.process
            odo.process = lambda truth: Old(**{k: v for k, v in dataclasses.asdict(process(truth)).items()
                                               if k != "lever_arm_b"})
        res = run.run()
        rec.result(res)
    return run, path, res


def test_mcap_replay_of_an_odometer_run_keeps_the_lever_arm(tmp_path):
    """The odometer block carries the rear axle's lever arm (the car's ``odometer`` site, (-1.0, -0.1, -0.1) m
    from the IMU): recorded once per channel, read back, and the replay equals the run."""
    run, path, res = _odometer_run(tmp_path)
    site = run.truth.vehicle.sensor_sites["odometer"]
    np.testing.assert_allclose(site, [-1.0, -0.1, -0.1], atol=1e-12)
    np.testing.assert_array_equal(run.last_aids["odometer"].lever_arm_b, site)
    recording = read_recording(path)
    np.testing.assert_array_equal(recording.aids["odometer"]["scalars"]["lever_arm_b"], site)
    assert not recording.warnings
    out = replay(recording)
    for k in KEYS:
        assert out["final"][k] == pytest.approx(res["final"][k], abs=1e-9, rel=0), k


def test_mcap_replay_of_an_older_odometer_log_warns(tmp_path):
    """A log whose odometer has no lever arm (written before it was recorded) still replays, as it ran (at
    the IMU, the strategy's default), with a warning that says so."""
    _run, path, res = _odometer_run(tmp_path, old_block=True)
    recording = read_recording(path)
    assert "lever_arm_b" not in recording.aids["odometer"]["scalars"]
    assert any("odometer has no lever arm" in w for w in recording.warnings), recording.warnings
    out = replay(recording)
    for k in KEYS:
        assert out["final"][k] == pytest.approx(res["final"][k], abs=1e-9, rel=0), k


def test_replay_log_replays_to_the_same(tmp_path):
    """``--log`` records the replay (IMU in FLU, estimates, result); replaying that log gives the same."""
    p = write_psins(tmp_path / "s.imu", n=2000)
    log = tmp_path / "replay.mcap"
    first = replay(read_psins(p), "inertial-frame", log_path=log)
    again = replay(read_recording(log))
    assert again["method"] == "inertial-frame" and again["site"]["lat_deg"] == LAT_DEG
    for k in KEYS:
        assert again["final"][k] == pytest.approx(first["final"][k], abs=1e-9, rel=0), k


def test_csv_rates_in_frd_equal_the_run(tmp_path, capsys):
    """The IMU of a simulated run written as a CSV of rates (deg/s, m/s^2) in FRD axes, with the site in
    its metadata lines, replays (``--axes`` from the file) to the run's estimate."""
    from alignlab.envs.records.reader import read_log

    _sc, path, res = _sim_run(tmp_path, "gyrocompass")
    imu = read_log(path).arrays("/sensors/imu")
    t, dth, dv = imu["t_s"], imu["dtheta_b_rad"], imu["dv_b_mps"]
    dt = np.diff(np.concatenate([[0.0], t]))[:, None]
    frd = axes_matrix("FRD")  # its own inverse
    w = dth @ frd.T / dt / DEG_TO_RAD
    f = dv @ frd.T / dt
    rows = "\n".join(",".join(repr(float(x)) for x in r) for r in np.column_stack([t * 1e3, w, f, np.zeros(len(t))]))
    csv = tmp_path / "imu.csv"
    csv.write_text("# alignlab IMU CSV\n# lat_deg = 45.0\n# lon_deg = -4.5\n# height_m = 20.0\n# axes = FRD\n"
                   "t_ms,omega_x_dps,omega_y_dps,omega_z_dps,f_x_mps2,f_y_mps2,f_z_mps2,temp_c\n" + rows + "\n")
    code, out, err = _cli(capsys, ["replay", str(csv), "--strategy", "gyrocompass", "--json"])
    assert code == 0, err
    o = json.loads(out)
    assert o["axes"] == "FRD" and o["ignored_columns"] == ["temp_c"] and o["imu"]["rate_hz"] == pytest.approx(200)
    for k in KEYS:
        assert o["final"][k] == pytest.approx(res["final"][k], abs=1e-9, rel=0), k


# --------------------------------------------------------------------------------------------- bad input


def _one_line_exit_2(capsys, argv, *needles):
    code, out, err = _cli(capsys, argv)
    assert code == 2, err
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for s in needles:
        assert s in lines[0], lines[0]
    return lines[0]


def test_bad_input_unknown_format(capsys, tmp_path):
    p = write_psins(tmp_path / "s.imu", n=200)
    _one_line_exit_2(capsys, ["replay", str(p), "--format", "rinex"], "--format", "rinex", "psins, csv, mcap")
    _one_line_exit_2(capsys, ["replay", str(tmp_path / "s.dat")], "--format")


def test_bad_input_header_does_not_parse(capsys, tmp_path):
    p = write_psins(tmp_path / "bad.imu", n=200, header=["0 0 -90 0 0 0", "34.2 108.9 lots 0 10 9.78",
                                                           "0.1 0.1 0.1 125 125 125"])
    _one_line_exit_2(capsys, ["replay", str(p)], str(p), "header line 2", "lat_deg")
    csv = tmp_path / "bad.csv"
    csv.write_text("time,gx,gy,gz\n0.01,1,2,3\n0.02,1,2,3\n")
    _one_line_exit_2(capsys, ["replay", str(csv), "--lat-deg", "45"], str(csv), "time column")
    _one_line_exit_2(capsys, ["replay", str(tmp_path / "missing.imu")], "no such file")


def test_bad_input_missing_latitude(capsys, tmp_path):
    csv = tmp_path / "nolat.csv"
    n = 400
    dth, dv = _static_increments(0.0, 0.0, 10.0, n, 0.01)
    t = 0.01 * np.arange(1, n + 1)
    csv.write_text("t_s,dtheta_x_rad,dtheta_y_rad,dtheta_z_rad,dv_x_mps,dv_y_mps,dv_z_mps\n"
                   + "\n".join(",".join(repr(float(x)) for x in r) for r in np.column_stack([t, dth, dv])) + "\n")
    for method in ("gyrocompass", "inertial-frame"):
        _one_line_exit_2(capsys, ["replay", str(csv), "--strategy", method], "--lat-deg", method)
    # level needs no latitude; with one, the heading methods run (the Earth rate at the given latitude)
    assert _cli(capsys, ["replay", str(csv), "--strategy", "level"])[0] == 0
    code, out, _ = _cli(capsys, ["replay", str(csv), "--strategy", "gyrocompass", "--lat-deg", str(LAT_DEG),
                                 "--grade", "ideal", "--json"])
    assert code == 0 and json.loads(out)["final"]["heading_deg"] == pytest.approx(10.0, abs=1e-6)


def test_bad_input_window_outside_the_data(capsys, tmp_path):
    p = write_psins(tmp_path / "s.imu", n=1000)  # 10 s
    _one_line_exit_2(capsys, ["replay", str(p), "--window-s", "5", "30"], "--window-s", "outside the data")
    _one_line_exit_2(capsys, ["replay", str(p), "--window-s", "8", "4"], "--window-s")
    _one_line_exit_2(capsys, ["replay", str(p), "--axes", "FRU"], "--axes", "left-handed")
    _one_line_exit_2(capsys, ["replay", str(p), "--strategy", "telepathy"], "--strategy", "telepathy")
    _one_line_exit_2(capsys, ["replay", str(p), "--grade", "military"], "--grade", "military")
    _one_line_exit_2(capsys, ["replay", str(p), "--strategy", "free-inertial"], "--strategy", "free-inertial")


# --------------------------------------------------------------------------------------------- lasergyro

WINDOWS = ((0.0, 300.0), (300.0, 600.0), (600.0, 900.0))


@pytest.fixture(scope="module")
def lasergyro():
    if not LASERGYRO.is_file():
        pytest.skip(f"real recording {LASERGYRO} is absent (it lives in ../shared)")
    return read_psins(LASERGYRO)


@pytest.fixture(scope="module")
def lasergyro_results(lasergyro):
    """{(window, method): final} for the methods that are registered."""
    methods = [m for m in ("inertial-frame", "gyrocompass", "static-fine") if m in available()]
    return {(w, m): replay(lasergyro, m, window_s=w)["final"] for w in WINDOWS for m in methods}


def _inertial_frame_sigma_deg(T_s: float, lat_deg: float, h_m: float) -> float:
    """Closed-form heading sigma of ``inertial-frame`` for the navigation grade (catalog values): gyro bias
    (Eq. 13/16), ARW through the fit (Eq. 38-40, K = 1.249), levelling coupling (Eq. 35), VRW through the
    fit (K = 4.718), accelerometer bias instability read as a drift over T (Eq. 30-31)."""
    gy, ac = CATALOG["navigation"]["gyro"], CATALOG["navigation"]["accel"]
    L = lat_deg * DEG_TO_RAD
    g = float(normal_gravity(L, h_m))
    wh = OMEGA_IE * math.cos(L)
    b_g = math.hypot(gy["bias_repeatability_dph"], gy["bias_instability_dph"]) * DPH_TO_RPS
    b_a = math.hypot(ac["bias_repeatability_mg"], ac["bias_instability_mg"]) * 1e-3 * 9.80665
    vrw = ac["vrw_ugpsqhz"] * UGPSQHZ_TO_MPSSS
    tilt = math.sqrt(b_a**2 + vrw**2 / T_s) / g
    terms = [b_g / wh, 1.249 * gy["arw_dpsh"] * DPSH_TO_RPSS / math.sqrt(T_s) / wh, math.tan(L) * tilt,
             4.718 * vrw / (wh * g * T_s**1.5), ac["bias_instability_mg"] * 1e-3 * 9.80665 / T_s / (wh * g)]
    return math.degrees(math.sqrt(sum(x * x for x in terms)))


@needs_lasergyro
def test_lasergyro_reader(lasergyro):
    rec = lasergyro
    assert len(rec.t_s) == 184_718 and rec.rate_hz == pytest.approx(100.0)
    assert rec.lat_deg == pytest.approx(34.246048) and rec.height_m == pytest.approx(380.0)
    assert rec.header_attitude["heading_deg"] == pytest.approx(90.6)  # PSINS yaw -90.6 (counter-clockwise)
    # physics of a parked vehicle: |mean specific force| is gravity at the site, |mean rate| the Earth rate
    f = rec.dv[:30000].sum(axis=0) / 300.0
    assert np.linalg.norm(f) == pytest.approx(float(normal_gravity(math.radians(rec.lat_deg), 380.0)), rel=2e-3)
    w = rec.dtheta[60000:90000].sum(axis=0) / 300.0  # the quiet 600-900 s window
    assert np.linalg.norm(w) == pytest.approx(OMEGA_IE, rel=0.02)


@pytest.mark.slow
@needs_lasergyro
def test_lasergyro_inertial_frame_first_300_s(lasergyro_results):
    f = lasergyro_results[(WINDOWS[0], "inertial-frame")]
    # the sigma is what the navigation grade allows (closed form from the catalog), and nothing more
    assert f["heading_sigma_deg"] == pytest.approx(_inertial_frame_sigma_deg(300.0, 34.246048, 380.0), rel=0.02)
    assert 0.04 < f["heading_sigma_deg"] < 0.1
    # the file header's heading (from the PSINS author's own alignment, "maybe inaccurate"): a sign or axes
    # error would be 90 or 180 degrees off
    assert f["heading_deg"] == pytest.approx(90.6, abs=3 * f["heading_sigma_deg"])


@pytest.mark.slow
@needs_lasergyro
def test_lasergyro_static_fine_agrees_with_inertial_frame(lasergyro_results):
    fi = lasergyro_results[(WINDOWS[0], "inertial-frame")]
    fs = lasergyro_results[(WINDOWS[0], "static-fine")]
    assert fs["heading_deg"] is not None, f"static-fine gave no heading on lasergyro 0-300 s: {fs}"
    s_i, s_s = fi["heading_sigma_deg"], fs["heading_sigma_deg"]
    assert abs(fs["heading_deg"] - fi["heading_deg"]) <= math.hypot(s_i, s_s)
    # no static alignment beats the gyro-bias floor of its grade (Eq. 13), nor should it claim far worse
    gy = CATALOG["navigation"]["gyro"]
    floor = math.degrees(math.hypot(gy["bias_repeatability_dph"], gy["bias_instability_dph"]) * DPH_TO_RPS
                         / (OMEGA_IE * math.cos(math.radians(34.246048))))
    assert 0.9 * floor <= s_s <= 3.0 * floor


@pytest.mark.slow
@needs_lasergyro
def test_lasergyro_gyrocompass_disagrees_because_the_vehicle_moves(lasergyro, lasergyro_results):
    """Gyrocompassing takes the mean angular rate for the Earth rate: the slow rotations of a parked vehicle
    with its engine running (settling, people, engine) bias its North (docs/replay.md).  Its disagreement
    with inertial-frame is far outside their sigmas in the first 300 s, and it follows the vehicle's motion
    measured by the gyros: small in the quiet 600-900 s window.  Its motion check sees the level move
    (issue 15: the tilt change over the window is a mean rate) and its sigma says so: the miss is within
    3 sigma, not 100 times its former 0.057 deg."""
    def disagreement(w):
        gc, fi = lasergyro_results[(w, "gyrocompass")], lasergyro_results[(w, "inertial-frame")]
        return abs(gc["heading_deg"] - fi["heading_deg"]), math.hypot(gc["heading_sigma_deg"], fi["heading_sigma_deg"])

    d0, s0 = disagreement(WINDOWS[0])
    d2, _ = disagreement(WINDOWS[2])
    assert d0 > 5.0  # degrees
    assert d0 < 3 * s0
    assert any("level moving" in w for w in lasergyro_results[(WINDOWS[0], "gyrocompass")]["warnings"])
    assert d2 < d0 / 10

    def motion_dph(w):  # scatter of the 30-s mean horizontal (F, L) body rates about the window mean
        i0, i1 = int(w[0] * 100), int(w[1] * 100)
        r = (lasergyro.dtheta[i0:i1] @ axes_matrix("RFU").T).reshape(-1, 3000, 3).sum(axis=1) / 30.0
        return float(np.std(r[:, :2], axis=0).max() / DPH_TO_RPS)

    assert motion_dph(WINDOWS[0]) > 10 * motion_dph(WINDOWS[2])


@pytest.mark.slow
@needs_lasergyro
@pytest.mark.parametrize("method", ["inertial-frame", "static-fine"])
def test_lasergyro_stable_across_windows(lasergyro_results, method):
    """Heading within a few hundredths of a degree over 0-300, 300-600, 600-900 s; roll and pitch move
    slowly (the vehicle settles): by less than 0.2 deg (inertial-frame: by more than its sigmas)."""
    res = [lasergyro_results[(w, method)] for w in WINDOWS]
    h = [r["heading_deg"] for r in res]
    assert None not in h, f"{method} gave no heading on lasergyro: {h}"
    assert max(h) - min(h) < 0.05, h
    for a in ("roll_deg", "pitch_deg"):
        v = [r[a] for r in res]
        assert max(v) - min(v) < 0.2, (a, v)
    if method == "inertial-frame":
        assert res[2]["pitch_deg"] - res[0]["pitch_deg"] > 3 * res[0]["pitch_sigma_deg"]


# --------------------------------------------------------------------------------------------- damaged input


CSV_HEAD = ("# lat_deg = 34.0\n# height_m = 100.0\n"
            "t_s,dtheta_x_rad,dtheta_y_rad,dtheta_z_rad,dv_x_mps,dv_y_mps,dv_z_mps\n")


def _static_csv(path, n=3000, dt=0.01, bad_rows=(), bad_value="nan", gap_after=None, gap_s=10.0):
    """A static IMU (heading 120 deg, level) as increments in FLU; rows ``bad_rows`` hold ``bad_value``."""
    dth, dv = _static_increments(0.0, 0.0, 120.0, n, dt)
    t = dt * np.arange(1, n + 1)
    if gap_after is not None:
        t[gap_after:] += gap_s
    rows = []
    for k in range(n):
        vals = [f"{t[k]:.6f}", *(repr(float(x)) for x in dth[k]), *(repr(float(x)) for x in dv[k])]
        if k in bad_rows:
            vals[2] = bad_value
        rows.append(",".join(vals))
    path.write_text(CSV_HEAD + "\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf"])
def test_csv_rows_with_nan_or_inf_are_dropped_and_counted(capsys, tmp_path, bad):
    p = _static_csv(tmp_path / "bad.csv", bad_rows=(10, 11, 500), bad_value=bad)
    with np.errstate(all="raise"):  # a numpy warning would be an error here
        code, out, err = _cli(capsys, ["replay", str(p), "--strategy", "gyrocompass", "--grade", "ideal", "--json"])
    assert code == 0, err
    res = json.loads(out)
    assert res["imu"]["samples"] == 2997
    assert any("dropped 3 of 3000 rows" in w for w in res["warnings"]), res.get("warnings")
    assert "dropped 3 of 3000 rows" in err and len(err.strip().splitlines()) == len(res["warnings"])
    assert "RuntimeWarning" not in err
    # three lost increments of 0.01 s each barely move a 30 s static gyrocompass
    assert res["final"]["heading_deg"] == pytest.approx(120.0, abs=0.5)


def test_csv_all_rows_bad_is_refused(capsys, tmp_path):
    p = _static_csv(tmp_path / "allbad.csv", n=3, bad_rows=(0, 1, 2))
    _one_line_exit_2(capsys, ["replay", str(p), "--strategy", "level"], str(p), "finite")


def test_gap_in_time_is_flagged(capsys, tmp_path):
    p = _static_csv(tmp_path / "gap.csv", gap_after=1500, gap_s=10.0)
    code, out, err = _cli(capsys, ["replay", str(p), "--strategy", "level", "--json"])
    assert code == 0, err
    w = json.loads(out)["warnings"]
    assert len(w) == 1 and "gap" in w[0] and "10.010 s after t = 15.000 s" in w[0], w
    assert "gap" in err
    # no gap, no warning and no "warnings" key (the JSON of a clean file is unchanged)
    clean = _static_csv(tmp_path / "clean.csv")
    code, out, err = _cli(capsys, ["replay", str(clean), "--strategy", "level", "--json"])
    assert code == 0 and "warnings" not in json.loads(out) and err == ""


def test_truncated_mcap_replays_with_a_damaged_warning(capsys, tmp_path):
    _, path, _ = _sim_run(tmp_path)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.7)])
    code, out, err = _cli(capsys, ["replay", str(cut), "--json"])
    assert code == 0, err
    w = json.loads(out)["warnings"]
    assert any(x.startswith("damaged log") for x in w), w
    assert "damaged log" in err
    code, out, err = _cli(capsys, ["replay", str(path), "--json"])
    assert code == 0 and "warnings" not in json.loads(out)


def test_unknown_option_is_refused(capsys, tmp_path):
    p = _static_csv(tmp_path / "s.csv", n=500)
    _one_line_exit_2(capsys, ["replay", str(p), "--strategy", "static-fine", "--option", "zuptt=false"],
                     "--option", "zuptt")
    # an option of another strategy is refused too, naming the method
    _one_line_exit_2(capsys, ["replay", str(p), "--strategy", "gyrocompass", "--option", "zupt=false"],
                     "--option", "zupt", "gyrocompass")
