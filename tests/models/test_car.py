"""The MuJoCo car and its driver: manoeuvre parsing, parked stillness, slopes,
closed-loop manoeuvres, engine idle vibration, determinism, failures, speed."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from alignlab.models.errors import ConfigError, SimulationError
from alignlab.models.rotations import dcm_to_euler, dcm_to_rotvec
from alignlab.models.vehicles.car import Car
from alignlab.models.vehicles.manoeuvres import Manoeuvre, parse_manoeuvres

DT = 1e-3


def _plan(*items):
    return parse_manoeuvres(list(items))


def _heading_deg(C):
    return np.degrees(dcm_to_euler(C)[2])


def _run(car, seconds):
    chunks = [car.step(1000) for _ in range(int(seconds))]
    cat = {f: np.concatenate([getattr(c, f) for c in chunks]) for f in ("t_s", "pos_w", "C_nb", "v_n")}
    cat["mi"] = np.concatenate([c.extras["manoeuvre_index"] for c in chunks])
    cat["w_rl"] = np.concatenate([c.extras["wheel_speed_rl_rps"] for c in chunks])
    return cat


# ------------------------------------------------------------------ parsing
def test_parse_manoeuvres_good():
    ms = parse_manoeuvres([{"hold_s": 100}, {"accelerate": {"to_speed_mps": 10, "over_s": 25}}, {"cruise_s": 175},
                           {"turn": {"by_deg": -90, "rate_dps": 10}}, {"rotate": {"by_deg": 180}},
                           {"decelerate": {"to_speed_mps": 0, "over_s": 10.5}}])
    assert ms[0] == Manoeuvre("hold", 100.0, index=0)
    assert ms[1] == Manoeuvre("accelerate", 25.0, to_speed_mps=10.0, index=1)
    assert ms[2].kind == "cruise" and ms[2].duration_s == 175.0
    assert ms[3] == Manoeuvre("turn", None, by_deg=-90.0, rate_dps=10.0, index=3)
    assert ms[4] == Manoeuvre("rotate", None, by_deg=180.0, index=4)
    assert ms[5].kind == "decelerate" and ms[5].to_speed_mps == 0.0 and ms[5].duration_s == 10.5
    assert [m.key for m in ms] == ["hold_s", "accelerate", "cruise_s", "turn", "rotate", "decelerate"]


@pytest.mark.parametrize("items, message", [
    ([{"hold_s": 1}, {"hold_s": 1}, {"accelerate": {"to_speed_mps": 10, "over_s": -1}}],
     "manoeuvre[2].accelerate.over_s must be > 0, got -1"),
    ([{"jump": 3}], "manoeuvre[0]: unknown manoeuvre 'jump'; allowed: hold_s, accelerate"),
    ([{"hold_s": 1, "cruise_s": 2}], "manoeuvre[0] must hold exactly one of"),
    ([{}], "manoeuvre[0] must hold exactly one of"),
    ([{"hold_s": "ten"}], "manoeuvre[0].hold_s must be a number, got 'ten'"),
    ([{"hold_s": True}], "manoeuvre[0].hold_s must be a number"),
    ([{"turn": {"by_deg": 90}}], "manoeuvre[0].turn.rate_dps is missing"),
    ([{"turn": {"by_deg": 0, "rate_dps": 3}}], "manoeuvre[0].turn.by_deg must be non-zero"),
    ([{"rotate": {"by_deg": 90, "speed": 1}}], "manoeuvre[0].rotate: unknown key 'speed'"),
    ([{"decelerate": {"to_speed_mps": -1, "over_s": 3}}], "manoeuvre[0].decelerate.to_speed_mps must be >= 0"),
    ([{"rotate": 180}], "manoeuvre[0].rotate must be a table"),
    ({"hold_s": 1}, "manoeuvre must be a list"),
])
def test_parse_manoeuvres_bad(items, message):
    with pytest.raises(ConfigError) as e:
        parse_manoeuvres(items)
    assert message in str(e.value)


@pytest.mark.parametrize("items, message", [
    ([{"turn": {"by_deg": 90, "rate_dps": 5}}], "manoeuvre[0].turn: a car cannot turn below 0.5 m/s"),
    ([{"accelerate": {"to_speed_mps": 20, "over_s": 10}}, {"turn": {"by_deg": 90, "rate_dps": 30}}],
     "manoeuvre[1].turn.rate_dps = 30 at 20 m/s needs a lateral acceleration of 10.5 m/s^2"),
    ([{"accelerate": {"to_speed_mps": 70, "over_s": 30}}], "manoeuvre[0].accelerate.to_speed_mps must be <= 60"),
    ([{"accelerate": {"to_speed_mps": 30, "over_s": 2}}], "manoeuvre[0].accelerate.over_s = 2 s needs 15 m/s^2"),
    ([{"accelerate": {"to_speed_mps": 5, "over_s": 5}}, {"rotate": {"by_deg": 90}}],
     "manoeuvre[1].rotate: a car rotates as a tight U-turn at full lock and must be stopped first"),
    ([{"accelerate": {"to_speed_mps": 2, "over_s": 5}}, {"turn": {"by_deg": 90, "rate_dps": 40}}],
     "manoeuvre[1].turn.rate_dps = 40 at 2 m/s needs a turning radius of 2.86 m"),
    ([{"decelerate": {"to_speed_mps": 0, "over_s": 5}}], "manoeuvre[0].decelerate.to_speed_mps must be <"),
])
def test_infeasible_plan_raises_config_error(items, message):
    with pytest.raises(ConfigError) as e:
        Car(parse_manoeuvres(items))
    assert message in str(e.value)


def test_bad_options_raise_config_error():
    with pytest.raises(ConfigError, match="vehicle.idle_amplitude_n"):
        Car(_plan({"hold_s": 1}), engine_idle=True, idle_amplitude_n=float("nan"))
    with pytest.raises(ConfigError, match="vehicle.control_hz must divide"):
        Car(_plan({"hold_s": 1}), control_hz=300.0)
    with pytest.raises(ConfigError, match="vehicle.slope_roll_deg"):
        Car(_plan({"hold_s": 1}), slope_roll_deg=45.0)


# ------------------------------------------------------------------ parked
@pytest.fixture(scope="module")
def parked():
    car = Car(_plan({"hold_s": 3}), heading_deg=30.0)
    return car, car.initial(), car.step(3000)


def test_parked_car_is_still(parked):
    car, k0, k = parked
    C = np.concatenate([k0.C_nb, k.C_nb])
    v = np.concatenate([k0.v_n, k.v_n])
    omega = dcm_to_rotvec(np.swapaxes(C[:-1], 1, 2) @ C[1:]) / DT
    acc = np.diff(v, axis=0) / DT
    assert np.abs(omega).max() < 1e-11
    assert np.abs(acc).max() < 1e-8
    assert np.abs(k.pos_w - k0.pos_w).max() < 1e-9
    # level floor: the car stands level (preloaded springs), heading as asked
    r, p, h = dcm_to_euler(k0.C_nb[0])
    assert abs(math.degrees(r)) < 0.02 and abs(math.degrees(p)) < 0.02
    assert abs(math.degrees(h) - 30.0) < 0.01
    assert np.all(k.extras["manoeuvre_index"] == 0)
    assert np.all(k.extras["wheel_speed_rl_rps"] == 0.0)


def test_sensor_sites_are_lever_arms_in_imu_frame(parked):
    car = parked[0]
    np.testing.assert_allclose(car.sensor_sites["imu"], 0.0)
    np.testing.assert_allclose(car.sensor_sites["gnss"], [-0.3, 0.0, 1.4], atol=1e-12)
    base = car.sensor_sites["antenna1"] - car.sensor_sites["antenna2"]
    np.testing.assert_allclose(base, [1.5, 0.0, 0.0], atol=1e-12)
    # odometer = rear axle centre: wheel centres sit at its height, 2.7 m behind the front axle
    assert car.sensor_sites["odometer"][0] == pytest.approx(-1.0)
    # the IMU is not at the chassis centre of mass
    com = car.model.body_ipos[car.model.body("chassis").id]
    assert np.linalg.norm(com - car.imu_site_body_m) > 0.1


@pytest.mark.parametrize("roll_deg, pitch_deg", [(4.0, -3.0), (-2.0, 5.0)])
def test_slope_appears_in_attitude(roll_deg, pitch_deg):
    car = Car(_plan({"hold_s": 1}), heading_deg=120.0, slope_roll_deg=roll_deg, slope_pitch_deg=pitch_deg)
    k = car.step(500)
    r, p, h = (np.degrees(x[-1]) for x in dcm_to_euler(k.C_nb))
    # the sprung body leans further downhill on its suspension (closed form): the slope component
    # of the sprung weight at the CoM height over the roll / pitch stiffness documented in car.xml
    m_s, g, h_cg = 1360.0, 9.80665, 0.56
    k_roll = 2 * 22000 * 0.775**2 + 2 * 20000 * 1.55**2
    k_pitch = 2 * 22000 * (1.4**2 + 1.3**2)
    d_roll = math.degrees(m_s * g * math.sin(math.radians(roll_deg)) * h_cg / k_roll)
    d_pitch = math.degrees(m_s * g * math.sin(math.radians(pitch_deg)) * h_cg / k_pitch)
    assert r == pytest.approx(roll_deg + d_roll, abs=0.1)
    assert p == pytest.approx(pitch_deg + d_pitch, abs=0.1)
    assert h == pytest.approx(120.0, abs=0.05)
    assert np.abs(np.diff(k.v_n, axis=0)).max() == 0.0        # frozen: exactly still


# ----------------------------------------------------------------- driving
@pytest.fixture(scope="module")
def drive():
    car = Car(_plan({"hold_s": 1}, {"accelerate": {"to_speed_mps": 10, "over_s": 5}}, {"cruise_s": 3},
                    {"turn": {"by_deg": 90, "rate_dps": 15}}, {"cruise_s": 4}),
              heading_deg=0.0)
    return car, car.initial(), _run(car, 20)


def test_accelerate_follows_the_ramp(drive):
    car, k0, d = drive
    u = np.einsum("ki,ki->k", d["v_n"], d["C_nb"][:, :, 0])
    t = d["t_s"]
    ramp = np.clip((t - 1.0) / 5.0, 0.0, 1.0) * 10.0
    sel = (t > 1.5) & (t < 6.0)
    assert np.abs(u[sel] - ramp[sel]).max() < 0.3
    cruise = (t > 7.5) & (t < 9.0)
    assert np.abs(u[cruise] - 10.0).max() < 0.1
    # rear wheel spin matches the forward speed (rolling, radius 0.31 m) while cruising
    assert np.abs(d["w_rl"][cruise] * car.wheel_radius_m - u[cruise]).max() < 0.05
    assert list(np.unique(d["mi"])) == [0, 1, 2, 3, 4, 5]          # 5: plan finished (19 s)
    assert car.finished


def test_turn_right_by_90(drive):
    car, k0, d = drive
    h = _heading_deg(d["C_nb"])
    assert np.abs((h[d["t_s"] < 9.0] + 180.0) % 360.0 - 180.0).max() < 0.5     # North (either side of 0)
    assert h[-1] == pytest.approx(90.0, abs=1.0)               # now heading East
    assert d["pos_w"][-1, 1] < -20.0                           # world y (West) negative: went East
    # during the turn the heading rate is the commanded +15 deg/s (clockwise)
    sel = (d["mi"] == 3) & (d["t_s"] > d["t_s"][d["mi"] == 3][0] + 1.5)
    rate = np.gradient(np.unwrap(np.radians(h)), DT)[sel]
    assert np.degrees(rate[:-1500]).mean() == pytest.approx(15.0, abs=0.5)


def test_rotate_180_ends_still():
    car = Car(_plan({"hold_s": 1}, {"rotate": {"by_deg": 180}}), heading_deg=45.0)
    h0 = _heading_deg(car.initial().C_nb[0])
    d = _run(car, 35)
    assert car.finished
    dh = (_heading_deg(d["C_nb"][-1]) - h0) % 360.0
    assert dh == pytest.approx(180.0, abs=2.0)
    assert np.abs(d["v_n"][-1000:]).max() < 1e-6
    assert car.manoeuvre_name == "finished"


@pytest.mark.parametrize("by_deg", [180.0, -90.0])
def test_rotate_ends_without_a_creeping_tail(by_deg):
    """A driver crawls the last degrees and brakes; the rotate does not stall and lurch towards its target at
    centimetres per second (a 180 deg rotate once crept its last 1.8 deg over 16 s at up to 2 cm/s and 0.3
    deg/s, which the static detector passes as still: population seed 31 member 158).  From 3 s after the heading
    is within 2 deg of the target the car moves at under 1 cm/s (its suspension settling after the brakes), and it
    ends within 0.3 deg of the target."""
    car = Car(_plan({"hold_s": 1}, {"rotate": {"by_deg": by_deg}}, {"hold_s": 30}), heading_deg=150.7)
    h0 = _heading_deg(car.initial().C_nb[0])
    d = _run(car, 30)
    rem = np.abs(((_heading_deg(d["C_nb"]) - h0 - by_deg) + 180.0) % 360.0 - 180.0)
    speed = np.linalg.norm(d["v_n"], axis=1)
    near = int(np.argmax(rem < 2.0))
    after = near + 3000                                          # 3 s at the 1 kHz steps of _run
    print(f"\nrotate {by_deg:+g}: within 2 deg at t={d['t_s'][near]:.1f} s, then at most "
          f"{speed[after:].max() * 100:.2f} cm/s from 3 s later; {rem[-1]:.2f} deg off")
    assert rem[near] < 2.0
    assert speed[after:].max() < 0.01
    assert rem[-1] < 0.3


def test_append_manoeuvres_after_plan_ran_out(parked):
    car = Car(_plan({"hold_s": 1}))
    car.step(2000)
    assert car.finished
    car.append_manoeuvres(parse_manoeuvres([{"accelerate": {"to_speed_mps": 3, "over_s": 2}}], start_index=1))
    d = _run(car, 5)
    u = np.einsum("ki,ki->k", d["v_n"], d["C_nb"][:, :, 0])
    assert u[1999] == pytest.approx(3.0, abs=0.1)              # end of the appended ramp
    assert abs(u[-1]) < 0.01 and car.finished                  # plan exhausted again: stops (2 m/s^2) and holds
    with pytest.raises(ConfigError, match="manoeuvre\\[2\\].rotate: a car rotates .* must be stopped first"):
        car.append_manoeuvres(parse_manoeuvres([{"rotate": {"by_deg": 90}}], start_index=2))


# ------------------------------------------------------------ engine idle
def test_engine_idle_vibration_peak_at_idle_frequency():
    car = Car(_plan({"hold_s": 5}), engine_idle=True, idle_freq_hz=30.0, rng=np.random.default_rng(3))
    k = car.step(4000)
    a_n = np.diff(k.v_n, axis=0) / DT
    a_b = np.einsum("kji,kj->ki", k.C_nb[1:], a_n)
    spec = np.abs(np.fft.rfft(a_b - a_b.mean(0), axis=0)).sum(axis=1)
    f = np.fft.rfftfreq(len(a_b), DT)
    assert f[np.argmax(spec)] == pytest.approx(30.0, abs=0.5)
    rms = np.sqrt((a_b.std(0) ** 2).sum())
    assert 0.05 < rms < 0.6
    roll_deg = np.degrees(dcm_to_euler(k.C_nb)[0])
    assert 5e-4 < roll_deg.std() < 0.05
    # the braked car does not creep while it vibrates
    assert np.linalg.norm(k.pos_w[-1] - k.pos_w[0]) < 1e-4


# ----------------------------------------------------------- determinism
def test_determinism_and_chunking():
    def make():
        return Car(_plan({"hold_s": 0.5}, {"accelerate": {"to_speed_mps": 4, "over_s": 2}},
                         {"turn": {"by_deg": -30, "rate_dps": 20}}),
                   engine_idle=True, rng=np.random.default_rng(7), heading_deg=10.0)
    a, b = make(), make()
    ka = [a.step(1500), a.step(1500)]
    kb = [b.step(700), b.step(1300), b.step(1000)]
    for f in ("t_s", "pos_w", "C_nb", "v_n"):
        xa = np.concatenate([getattr(k, f) for k in ka])
        xb = np.concatenate([getattr(k, f) for k in kb])
        assert np.array_equal(xa, xb), f
    assert np.array_equal(np.concatenate([k.extras["wheel_speed_rr_rps"] for k in ka]),
                          np.concatenate([k.extras["wheel_speed_rr_rps"] for k in kb]))


def test_settled_state_from_the_disk_cache_continues_bit_for_bit(tmp_path, monkeypatch):
    """The settling pre-roll is kept on disk (models/cache.py): a car restored from the cache (MuJoCo's
    integration state, warm-start included) drives exactly as one that settled in this process."""
    monkeypatch.setenv("ALIGNLAB_CACHE_DIR", str(tmp_path))

    def make():
        return Car(_plan({"hold_s": 0.5}, {"accelerate": {"to_speed_mps": 3, "over_s": 1}}), engine_idle=True,
                   rng=np.random.default_rng(7), heading_deg=20.0, slope_pitch_deg=2.0)
    a = make()                                   # settles, writes the entry
    entries = list(tmp_path.glob("pre_roll_car_*.bin"))
    assert len(entries) == 1
    b = make()                                   # restores it
    assert a.settle_residual == b.settle_residual
    assert a.state.tobytes() == b.state.tobytes()
    ka, kb = a.step(1500), b.step(1500)
    for f in ("t_s", "pos_w", "C_nb", "v_n"):
        assert getattr(ka, f).tobytes() == getattr(kb, f).tobytes(), f
    # another slope is another model: another entry, not the cached state
    c = Car(_plan({"hold_s": 1}), heading_deg=20.0, slope_pitch_deg=-2.0)
    assert len(list(tmp_path.glob("pre_roll_car_*.bin"))) == 2
    assert not np.array_equal(c.state, a.state)


# --------------------------------------------------------------- failures
def test_divergence_raises_simulation_error(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)                                # MuJoCo writes MUJOCO_LOG.TXT to the cwd
    car = Car(_plan({"accelerate": {"to_speed_mps": 5, "over_s": 5}}))
    car.step(100)
    car.data.qvel[0] = np.nan                                  # a blow-up inside MuJoCo
    with pytest.raises(SimulationError, match="car: MuJoCo warning|non-finite state"):
        car.step(100)


def test_nan_forcing_raises_simulation_error():
    car = Car(_plan({"hold_s": 5}), engine_idle=True)
    car.step(10)
    car.idle_amplitude_n = float("nan")
    with pytest.raises(SimulationError, match="non-finite"):
        car.step(10)


# ------------------------------------------------------------------ speed
def test_step_cost_close_to_raw_mujoco():
    plan = _plan({"accelerate": {"to_speed_mps": 10, "over_s": 5}}, {"turn": {"by_deg": 90, "rate_dps": 5}},
                 {"cruise_s": 1000})
    car, ref = Car(plan), Car(plan)
    car.step(6000)
    ref.step(6000)
    ratios = []
    for _ in range(3):
        t0 = time.perf_counter()
        ref.raw_step(3000)
        t_raw = time.perf_counter() - t0
        t0 = time.perf_counter()
        for _ in range(3):
            car.step(1000)
        ratios.append((time.perf_counter() - t0) / t_raw)
    print(f"car step / raw mj_step time ratio: {min(ratios):.3f} (runs {np.round(ratios, 3)})")
    assert min(ratios) < 1.6      # lenient for shared CI machines; the benchmark reports ~1.25


def test_parked_truth_gives_ideal_imu_at_rest(parked):
    """Through the truth integrator, the parked car's ideal IMU reads Earth rate and gravity."""
    from alignlab.models import earth
    from alignlab.models.truth import TruthIntegrator

    car, k0, k = parked
    lat, h0 = math.radians(45.0), 20.0
    h = h0 + k0.pos_w[0, 2]                                    # the IMU site is ~0.41 m above the origin
    car_g = Car(_plan({"hold_s": 2}), heading_deg=30.0, gravity_mps2=float(earth.normal_gravity(lat, h)))
    tr = TruthIntegrator(lat, 0.1, h0, car_g.initial())
    chunk = tr.process(car_g.step(1000))
    C_bn = np.swapaxes(chunk.C_nb, 1, 2)
    w_expected = C_bn @ earth.earth_rate_n(lat)
    f_expected = C_bn @ np.array([0.0, 0.0, float(earth.normal_gravity(lat, h))])
    assert np.abs(chunk.dtheta_b / DT - w_expected).max() < 1e-9
    assert np.abs(chunk.dv_b / DT - f_expected).max() < 1e-6
