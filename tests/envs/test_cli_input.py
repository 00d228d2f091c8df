"""Bad input: exit status 2, one line naming the file and the key path, nothing written."""

from __future__ import annotations

import subprocess
import sys

import pytest

from alignlab.envs.cli.main import main
from tests.conftest import scenario_dict


def _run(capsys, argv):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


CASES = [
    ("unknown key", scenario_dict(vehicle={"kind": "car", "colour": "red"}), "vehicle.colour"),
    ("unknown top-level key", {**scenario_dict(), "weather": {"rain": True}}, "weather"),
    ("wrong type", scenario_dict(duration_s="long"), "duration_s"),
    ("negative noise", scenario_dict(imu={"grade": "navigation", "gyro": {"arw_dpsh": -0.1}}), "imu.gyro.arw_dpsh"),
    ("missing vehicle", scenario_dict(vehicle=None), "vehicle"),
    ("latitude 90 with a heading method", scenario_dict(site={"lat_deg": 90.0}), "site.lat_deg"),
    ("unknown strategy", scenario_dict(strategy={"method": "telepathy"}), "strategy.method"),
    ("bad manoeuvre", scenario_dict(manoeuvre=[{"hold_s": 5}, {"accelerate": {"to_speed_mps": 10, "over_s": -1}}]),
     "manoeuvre[1].accelerate.over_s"),
    ("unknown grade", scenario_dict(imu={"grade": "military"}), "imu.grade"),
    ("a seed beyond the integers", {**scenario_dict(), "seed": 1e30}, "seed must be an integer below 2^63, got 1e+30"),
    # beyond any real part: the filter's covariance overflowed inside the run (a singular-matrix traceback)
    ("absurd gyro noise", scenario_dict(imu={"grade": "navigation", "gyro": {"arw_dpsh": 1e20}}),
     "imu.gyro.arw_dpsh must be <= 1000"),
    ("absurd accelerometer noise", scenario_dict(imu={"grade": "navigation", "accel": {"vrw_ugpsqhz": 1e20}}),
     "imu.accel.vrw_ugpsqhz must be <= 100000"),
    ("absurd GNSS noise", scenario_dict(gnss={"rate_hz": 5, "horizontal_sigma_m": 1e20}),
     "gnss.horizontal_sigma_m must be <= 1000"),
    ("absurd scale factor", scenario_dict(imu={"grade": "navigation", "gyro": {"scale_factor_ppm": 1e20}}),
     "imu.gyro.scale_factor_ppm must be <= 1e+06"),
]


@pytest.mark.parametrize("label,data,key", CASES, ids=[c[0] for c in CASES])
def test_bad_scenario_exit_2_one_line(capsys, tmp_path, write_scenario, label, data, key):
    path = write_scenario(data)
    log = tmp_path / "out.mcap"
    code, out, err = _run(capsys, ["run", str(path), "--json", "--log", str(log)])
    assert code == 2, err
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert str(path) in lines[0] and key in lines[0], lines[0]
    assert "Traceback" not in err
    assert not log.exists()


def test_not_toml(capsys, tmp_path):
    p = tmp_path / "broken.toml"
    p.write_text("name = 'x'\n[vehicle\nkind = 'car'\n")
    code, out, err = _run(capsys, ["run", str(p), "--json"])
    assert code == 2 and out == ""
    assert str(p) in err and "TOML" in err and len(err.strip().splitlines()) == 1


def test_missing_file(capsys, tmp_path):
    code, _, err = _run(capsys, ["run", str(tmp_path / "nope.toml")])
    assert code == 2 and "nope.toml" in err and "not found" in err


def test_bad_set_override(capsys, write_scenario):
    p = write_scenario(scenario_dict())
    code, _, err = _run(capsys, ["run", str(p), "--set", "imu.gyro.arw_dpsh=-1"])
    assert code == 2 and "imu.gyro.arw_dpsh" in err
    code, _, err = _run(capsys, ["run", str(p), "--set", "novalue"])
    assert code == 2 and "KEY=VALUE" in err


def test_exit_status_from_real_process(tmp_path, write_scenario):
    """The installed entry point, as a user runs it: status 2 and no traceback."""
    p = write_scenario(scenario_dict(imu={"grade": "navigation", "gyro": {"arw_dpsh": -0.1}}))
    proc = subprocess.run([sys.executable, "-m", "alignlab.envs.cli.main", "run", str(p), "--json"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert "imu.gyro.arw_dpsh" in proc.stderr and "Traceback" not in proc.stderr


# --------------------------------------------------------------------------- issue 14, item 6


def _one_line(code, out, err, *names):
    assert code == 2, err
    assert out == "" and "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    for n in names:
        assert n in lines[0], lines[0]
    return lines[0]


def test_unreadable_scenario_file(capsys, tmp_path, write_scenario, monkeypatch):
    """Tests run as root: the file is made unreadable by making its read raise PermissionError."""
    import pathlib

    p = write_scenario(scenario_dict())
    real = pathlib.Path.read_text

    def denied(self, *a, **kw):
        if self == p:
            raise PermissionError(13, "Permission denied", str(self))
        return real(self, *a, **kw)

    monkeypatch.setattr(pathlib.Path, "read_text", denied)
    line = _one_line(*_run(capsys, ["run", str(p), "--json"]), str(p))
    assert "permission denied" in line


def test_directory_as_scenario(capsys, tmp_path):
    d = tmp_path / "adir.toml"
    d.mkdir()
    _one_line(*_run(capsys, ["run", str(d)]), str(d), "directory")


@pytest.mark.parametrize("where", ["dir", "missing-under-file", "proc"])
def test_log_path_that_cannot_be_written(capsys, tmp_path, write_scenario, where):
    p = write_scenario(scenario_dict(duration_s=2.0, manoeuvre=[{"hold_s": 2.0}]))
    log = {"dir": tmp_path, "missing-under-file": p / "sub" / "x.mcap", "proc": "/proc/alignlab/x.mcap"}[where]
    line = _one_line(*_run(capsys, ["run", str(p), "--log", str(log)]), "--log", str(log))
    assert ("directory" in line) if where == "dir" else ("cannot be written" in line)


def test_log_check_leaves_nothing_behind(capsys, tmp_path, write_scenario):
    """The --log check opens the file before the run; a run refused afterwards leaves no file."""
    p = write_scenario(scenario_dict(duration_s=2.0, manoeuvre=[{"hold_s": 2.0}]))
    log = tmp_path / "new" / "x.mcap"
    code, _, err = _run(capsys, ["run", str(p), "--log", str(log), "--jobs", "0"])
    assert code == 2 and not log.exists()


@pytest.mark.parametrize("jobs", ["0", "-3"])
def test_jobs_must_be_positive(capsys, write_scenario, jobs):
    p = write_scenario(scenario_dict(duration_s=2.0, manoeuvre=[{"hold_s": 2.0}]))
    _one_line(*_run(capsys, ["run", str(p), "--jobs", jobs]), "--jobs", jobs)


def test_imu_rate_beyond_the_physics_bound(capsys, write_scenario):
    p = write_scenario(scenario_dict())
    line = _one_line(*_run(capsys, ["run", str(p), "--set", "imu.rate_hz=1e6"]), str(p), "imu.rate_hz")
    assert "20000" in line


def test_imu_rate_that_misfits_the_vehicle_controller(capsys, write_scenario):
    p = write_scenario(scenario_dict())
    line = _one_line(*_run(capsys, ["run", str(p), "--set", "imu.rate_hz=333"]), str(p), "imu.rate_hz",
                     "vehicle.control_hz", "simulation.physics_hz")
    assert "1332" in line        # the car's default profile: the multiple of 333 Hz at or above 1 kHz


BOOL_CASES = [
    ("vehicle", {"vehicle": {"kind": "car", "engine_idle": "yes"}}, "vehicle.engine_idle"),
    ("vehicle int", {"vehicle": {"kind": "car", "engine_idle": 1}}, "vehicle.engine_idle"),
    ("boat", {"vehicle": {"kind": "boat", "moored": "no"}, "manoeuvre": [{"hold_s": 10.0}]}, "vehicle.moored"),
    ("strategy", {"strategy": {"method": "static-fine", "zupt": "true"}}, "strategy.zupt"),
    ("strategy heading", {"strategy": {"method": "magnetometer", "declination_correction": "on"},
                          "magnetometer": {"rate_hz": 10}}, "strategy.declination_correction"),
]


@pytest.mark.parametrize("label,sections,key", BOOL_CASES, ids=[c[0] for c in BOOL_CASES])
def test_booleans_are_strict(capsys, write_scenario, label, sections, key):
    p = write_scenario(scenario_dict(**sections))
    line = _one_line(*_run(capsys, ["run", str(p)]), str(p), key)
    assert "true or false" in line


NUMBER_CASES = [
    ("duration", {"duration_s": True}, "duration_s"),
    ("seed", {"seed": True}, "seed"),
    ("site", {"site": {"lat_deg": True}}, "site.lat_deg"),
    ("vehicle", {"vehicle": {"kind": "car", "heading_deg": False}}, "vehicle.heading_deg"),
    ("aiding", {"strategy": {"method": "gnss-inmotion"}, "gnss": {"rate_hz": True}}, "gnss.rate_hz"),
    ("list item", {"imu": {"grade": "consumer", "gyro": {"bias_dph": [True, 1.0, 2.0]}}}, "imu.gyro.bias_dph[0]"),
    ("simulation", {"simulation": {"chunk_s": True}}, "simulation.chunk_s"),
]


@pytest.mark.parametrize("label,sections,key", NUMBER_CASES, ids=[c[0] for c in NUMBER_CASES])
def test_a_boolean_is_not_a_number(capsys, write_scenario, label, sections, key):
    """pydantic's lax mode takes ``true`` for 1: ``duration_s = true`` would run for 1 s."""
    p = write_scenario(scenario_dict(**sections))
    line = _one_line(*_run(capsys, ["run", str(p)]), str(p), key)
    assert "number" in line and ("True" in line or "False" in line)


def test_an_imu_rate_below_one_sample_a_chunk(capsys, write_scenario):
    p = write_scenario(scenario_dict())
    line = _one_line(*_run(capsys, ["run", str(p), "--set", "imu.rate_hz=1e-300"]), str(p), "imu.rate_hz",
                     "simulation.chunk_s")
    assert "at least 1 Hz" in line


def test_true_booleans_still_accepted(write_scenario):
    from alignlab.envs.scenario.schema import load_scenario

    sc = load_scenario(write_scenario(scenario_dict(vehicle={"kind": "car", "engine_idle": True})))
    assert sc.vehicle.engine_idle is True


#: what the console script ``alignlab`` runs (``alignlab.envs.cli:main``)
ENTRY_POINT = "import sys; from alignlab.envs.cli import main; sys.exit(main())"


@pytest.mark.slow
def test_broken_pipe_is_a_quiet_exit(tmp_path):
    """``alignlab budget ... | head -1``: the reader goes away before the output is written."""
    for argv in (["budget", "parked-gyrocompass", "--json"], ["scenarios"]):
        proc = subprocess.Popen([sys.executable, "-c", ENTRY_POINT, *argv],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        proc.stdout.close()  # the reader is gone before the command prints
        err = proc.stderr.read().decode()
        proc.wait(timeout=120)
        assert "Traceback" not in err and "BrokenPipe" not in err, err
        assert err == "" and proc.returncode == 141, (argv, proc.returncode, err)


def test_other_output_paths_checked_before_work(capsys, tmp_path):
    """``suite --junit``, ``search --out`` and ``replay --log`` naming a directory or an unwritable path:
    refused before anything runs."""
    line = _one_line(*_run(capsys, ["suite", "paper", "--junit", str(tmp_path)]), "--junit", "directory")
    assert str(tmp_path) in line
    _one_line(*_run(capsys, ["search", "car-gnss-inmotion", "--out", "/proc/x.toml"]), "--out", "cannot be written")
    csv = tmp_path / "s.csv"
    csv.write_text("# lat_deg = 34.0\nt_s,dtheta_x_rad,dtheta_y_rad,dtheta_z_rad,dv_x_mps,dv_y_mps,dv_z_mps\n"
                   + "".join(f"{0.01 * k:.2f},0,0,0,0,0,0.098\n" for k in range(1, 300)))
    _one_line(*_run(capsys, ["replay", str(csv), "--strategy", "level", "--log", "/proc/x/y.mcap"]),
              "--log", "cannot be written")


@pytest.mark.parametrize("args", [["--population", "0"], ["--mc-runs", "-3"], ["--population", "5", "--jobs", "0"]])
def test_bench_counts_must_be_positive(capsys, args):
    """``bench --population 0`` used to run the default benchmark instead (0 read as "not given")."""
    assert main(["bench", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"alignlab bench: {args[-2]} must be >= 1")
