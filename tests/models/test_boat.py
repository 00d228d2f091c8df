"""The MuJoCo boat: hydrostatics against closed forms, waves (WMO sea state), drifting with a
current (the paper's Eq. 18-21 through gyrocompassing), the sea state's sway, the helmsman,
refusals, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from alignlab.estimator.budget.equations import eq21_heading_error_from_north_speed_rad
from alignlab.models.errors import ConfigError
from alignlab.models.rotations import dcm_to_euler
from alignlab.models.vehicles import boat as boat_mod
from alignlab.models.vehicles import waves
from alignlab.models.vehicles.boat import Boat
from alignlab.models.vehicles.manoeuvres import parse_manoeuvres
from tests.conftest import make_scenario, truth_for

DT = 1e-3
LAT_DEG = 45.0


def _plan(*items):
    return parse_manoeuvres(list(items))


def _run(b, seconds):
    ks = [b.step(1000) for _ in range(int(seconds))]
    return {f: np.concatenate([getattr(k, f) for k in ks]) for f in ("t_s", "pos_w", "C_nb", "v_n")}


def _boat_scenario(duration_s, vehicle, manoeuvre=None, imu=None, strategy="gyrocompass", **kw):
    return make_scenario(
        duration_s=duration_s, site={"lat_deg": LAT_DEG, "lon_deg": -4.5, "height_m": 0.0},
        vehicle={"kind": "boat", "heading_deg": 30.0, **vehicle},
        manoeuvre=manoeuvre or [{"hold_s": duration_s}],
        imu=imu or {"grade": "ideal", "rate_hz": 200}, strategy={"method": strategy}, **kw)


# ------------------------------------------------------------------ waves
@pytest.mark.parametrize("code, lo, hi", [(3, 0.5, 1.25), (4, 1.25, 2.5), (6, 4.0, 6.0)])
def test_wmo_sea_state_table_and_discretised_sea(code, lo, hi):
    hs = waves.sea_state_hs_m(code)
    assert lo < hs < hi and hs == pytest.approx(0.5 * (lo + hi))
    tp = waves.peak_period_s(hs)
    assert tp == pytest.approx(4.998 * math.sqrt(hs), rel=1e-3)       # Pierson-Moskowitz, fully developed
    W = waves.irregular_sea(hs, tp, 90.0, np.random.default_rng(1))
    assert waves.significant_height_m(W) == pytest.approx(hs, rel=1e-12)
    # the elevation at a point over 2 hours has std Hs / 4, its spectrum peaks near omega_p
    t = np.arange(0.0, 7200.0, 0.25)
    eta = waves.elevation(W, np.zeros_like(t), np.zeros_like(t), t)
    assert eta.std() == pytest.approx(hs / 4.0, rel=0.08)
    assert np.allclose(W[:, 1], W[:, 2] ** 2 / waves.G0)                   # deep-water dispersion
    np.testing.assert_allclose(W[0, 3:5], [0.0, 1.0], atol=1e-12)           # (North, West) = (0, +1)
    with pytest.raises(ConfigError, match="vehicle.sea_state"):
        waves.sea_state_hs_m(10)


def test_jonswap_has_the_pm_energy_and_a_sharper_peak():
    hs, tp = 2.0, 7.0
    w = np.linspace(0.2, 6.0, 20000)
    m0_pm = np.trapezoid(waves.pierson_moskowitz(w, hs, tp), w)
    m0_j = np.trapezoid(waves.jonswap(w, hs, tp), w)
    assert 4 * math.sqrt(m0_pm) == pytest.approx(hs, rel=0.01)
    assert 4 * math.sqrt(m0_j) == pytest.approx(hs, rel=0.03)               # A_gamma normalisation
    wp = 2 * math.pi / tp
    assert waves.jonswap(wp, hs, tp) / waves.pierson_moskowitz(wp, hs, tp) == pytest.approx(
        (1 - 0.287 * math.log(3.3)) * 3.3)


# ----------------------------------------------------------- hydrostatics
@pytest.fixture(scope="module")
def calm():
    b = Boat(_plan({"hold_s": 30}), engine=False, heading_deg=30.0)
    return b, b.initial(), _run(b, 5)


def test_calm_water_equilibrium_is_archimedes(calm):
    b, k0, d = calm
    # draft = m / (rho A_wp): the keel sits that far below the surface and stays there
    assert b.draft_m == pytest.approx(b.mass_kg / (boat_mod.RHO_WATER * boat_mod.C_WP * 8.0 * 2.6))
    z_keel = b.state[2] - boat_mod.KG_M
    assert z_keel == pytest.approx(-b.draft_m, abs=1e-6)
    assert np.abs(d["v_n"]).max() < 1e-6
    r, p, h = dcm_to_euler(d["C_nb"][-1])
    assert abs(math.degrees(r)) < 1e-3 and abs(math.degrees(p)) < 1e-3
    assert math.degrees(h) == pytest.approx(30.0, abs=1e-3)


# (the free-decay periods of every hull against their closed forms: tests/models/test_boat_hulls.py)


# ------------------------------------------------------------------ drift
@pytest.mark.parametrize("v_north", [0.5, 2.0])
def test_drifting_boat_gyrocompass_heading_error_follows_eq21(v_north):
    """Engine off, drifting North with the current, calm water, ideal IMU: the gyrocompass reads
    the transport rate v_N/(R_N+h) as an East gyro bias, heading error = Eq. 21 (signed, budget.py)."""
    sc = _boat_scenario(60.0, {"engine": False, "current_nw_mps": [v_north, 0.0], "sea_state": 0})
    truth = truth_for(sc)
    from alignlab.envs.run.runner import run_scenario

    res = run_scenario(sc, truth=truth)
    v_n = np.concatenate([c.v_n for c in truth.chunks])
    h_m = float(np.mean(np.concatenate([c.h_m for c in truth.chunks])))
    vN = float(v_n[:, 0].mean())
    # the boat moves with the current (less the slip from still-air drag, < 4 %)
    assert vN == pytest.approx(v_north, rel=0.04)
    assert np.ptp(v_n[:, 0]) < 1e-5                      # steady drift: no acceleration
    pred = math.degrees(eq21_heading_error_from_north_speed_rad(vN, math.radians(LAT_DEG), h_m))
    err = res["final"]["heading_error_deg"]
    print(f"drift V_N = {vN:.4f} m/s: heading error {err:.4f} deg, Eq. 21 {pred:.4f} deg "
          f"(paper 0.13 x V_N seclat = {0.13 * vN / math.cos(math.radians(LAT_DEG)):.4f})")
    assert pred > 0
    assert err == pytest.approx(pred, rel=0.15)


# ------------------------------------------------------------- sea state
@pytest.mark.slow
def test_sea_state_sways_and_inertial_frame_within_2x_calm():
    """WMO sea state 3 (Hs 0.9 m) vs calm water, navigation IMU with its gyro bias set at the
    catalog repeatability: the boat rolls and pitches; inertial-frame's heading error at most 2x calm."""
    imu = {"grade": "navigation", "rate_hz": 200, "gyro": {"bias_dph": [0.0, 0.01, 0.0]}}
    out = {}
    from alignlab.envs.run.runner import run_scenario

    for ss in (0, 3):
        sc = _boat_scenario(300.0, {"engine": False, "sea_state": ss, "wave_from_deg": 90.0}, imu=imu,
                            strategy="inertial-frame")
        truth = truth_for(sc)
        res = run_scenario(sc, truth=truth)
        C = np.concatenate([c.C_nb for c in truth.chunks])
        r, p, _ = dcm_to_euler(C)
        out[ss] = (res["final"]["heading_error_deg"], np.degrees(r.std()), np.degrees(p.std()),
                   np.degrees(np.abs(r).max()), np.degrees(np.abs(p).max()))
    (e0, *_), (e3, r_sd, p_sd, r_mx, p_mx) = out[0], out[3]
    print(f"sea state 3: roll std {r_sd:.2f} deg (max {r_mx:.1f}), pitch std {p_sd:.2f} deg (max {p_mx:.1f}); "
          f"inertial-frame heading error {e3:.4f} deg vs calm {e0:.4f} deg")
    assert r_sd > 0.3 and p_sd > 0.3                      # it sways
    assert out[0][1] < 1e-3 and out[0][2] < 1e-3          # calm water: it does not
    assert abs(e3) <= 2.0 * abs(e0)


# -------------------------------------------------------------- helmsman
@pytest.fixture(scope="module")
def voyage():
    b = Boat(_plan({"hold_s": 5}, {"accelerate": {"to_speed_mps": 5, "over_s": 10}}, {"cruise_s": 10},
                   {"turn": {"by_deg": 90, "rate_dps": 5}}, {"cruise_s": 10},
                   {"decelerate": {"to_speed_mps": 0, "over_s": 10}}, {"hold_s": 5}, {"rotate": {"by_deg": 180}},
                   {"hold_s": 5}),
             heading_deg=0.0, current_nw_mps=(0.3, 0.0))
    return b, _run(b, 150)


def test_boat_speed_turn_and_rotate(voyage):
    b, d = voyage
    t = d["t_s"]
    u_w = np.einsum("ki,ki->k", d["v_n"] - [0.3, 0.0, 0.0], d["C_nb"][:, :, 0])   # speed through the water
    ramp = (t > 9) & (t < 15)
    assert np.abs(u_w[ramp] - (t[ramp] - 5.0) * 0.5).max() < 0.3
    cruise = (t > 18) & (t < 25)
    assert np.abs(u_w[cruise] - 5.0).max() < 0.1
    h = np.degrees(np.unwrap(dcm_to_euler(d["C_nb"])[2]))
    h -= 360.0 * np.round(h[0] / 360.0)                                   # heading 0 may start as 359.99...
    end_turn = np.searchsorted(t, 25.0 + 18.0 + 8.0)
    assert h[end_turn] == pytest.approx(90.0, abs=1.5)                    # turned to starboard (East)
    assert d["pos_w"][end_turn, 1] < -10.0                                # went East (world y = West)
    assert b.finished or b.manoeuvre_name in ("hold", "finished")
    assert h[-1] == pytest.approx(270.0, abs=1.0)                         # rotate 180 with the bow thruster
    assert abs(u_w[-1]) < 0.05


# ---------------------------------------------------------------- refusals
@pytest.mark.parametrize("kw, items, message", [
    ({"engine": False}, [{"accelerate": {"to_speed_mps": 3, "over_s": 10}}],
     "manoeuvre[0].accelerate: the boat's engine is off"),
    ({}, [{"accelerate": {"to_speed_mps": 10, "over_s": 30}}], "manoeuvre[0].accelerate.to_speed_mps must be <= 7"),
    ({}, [{"accelerate": {"to_speed_mps": 5, "over_s": 2}}], "manoeuvre[0].accelerate.over_s = 2 s needs 2.5 m/s^2"),
    ({}, [{"turn": {"by_deg": 90, "rate_dps": 5}}], "manoeuvre[0].turn: the boat cannot turn below 1 m/s"),
    ({}, [{"accelerate": {"to_speed_mps": 3, "over_s": 10}}, {"turn": {"by_deg": 90, "rate_dps": 14}}],
     "manoeuvre[1].turn.rate_dps = 14 at 3 m/s needs a turning radius of 12.3 m"),
    ({}, [{"accelerate": {"to_speed_mps": 3, "over_s": 10}}, {"rotate": {"by_deg": 90}}],
     "manoeuvre[1].rotate: the boat rotates in place, with the bow thruster, and must be stopped first"),
])
def test_boat_refuses_what_it_cannot_do(kw, items, message):
    with pytest.raises(ConfigError) as e:
        Boat.check_plan(parse_manoeuvres(items), **kw)
    assert message in str(e.value)


def test_bad_boat_options():
    with pytest.raises(ConfigError, match="vehicle.current_nw_mps"):
        Boat(_plan({"hold_s": 1}), current_nw_mps=(9.0, 0.0))
    with pytest.raises(ConfigError, match="vehicle.sea_state"):
        Boat(_plan({"hold_s": 1}), sea_state=12)


# ------------------------------------------------------------ determinism
def test_boat_in_waves_is_deterministic_and_chunk_independent():
    def make():
        return Boat(_plan({"hold_s": 2}, {"accelerate": {"to_speed_mps": 2, "over_s": 5}}), sea_state=4,
                    rng=np.random.default_rng(5), settle_s=2.0, wind_nw_mps=(3.0, -2.0))
    a, b = make(), make()
    ka = [a.step(1500), a.step(1500)]
    kb = [b.step(700), b.step(1300), b.step(1000)]
    for f in ("pos_w", "C_nb", "v_n"):
        assert np.array_equal(np.concatenate([getattr(k, f) for k in ka]), np.concatenate([getattr(k, f) for k in kb]))


def test_moored_boat_stays_at_its_mooring():
    b = Boat(_plan({"hold_s": 60}), engine=False, moored=True, current_nw_mps=(1.0, 0.0), sea_state=3,
             rng=np.random.default_rng(2))
    d = _run(b, 60)
    # the bow stays at the anchor (current drag ~0.3 kN on the 2 kN/m spring: ~0.15 m, plus sway) ...
    bow = d["pos_w"] + d["C_nb"] @ (np.array([boat_mod.X_BOW_M, 0.0, 0.0]) - b.imu_site_body_m)
    assert np.abs(bow[:, :2] - bow[0, :2]).max() < 1.0
    # ... and the boat weathervanes: from heading North (downstream) it swings to face the current
    h = np.degrees(dcm_to_euler(d["C_nb"])[2])
    print(f"moored: heading {h[0]:.1f} -> {h[-1]:.1f} deg, bow excursion "
          f"{np.abs(bow[:, :2] - bow[0, :2]).max():.2f} m")
    assert abs(((h[-1] - 180.0) + 180.0) % 360.0 - 180.0) < 30.0


@pytest.mark.parametrize("engine", [True, False])
def test_a_boat_starts_in_the_steady_state_of_its_hold(engine):
    """Under power the helmsman holds zero speed through the water; adrift the boat moves with the current and the
    wind.  Either way t = 0 is that steady state: no transient for a levelling to read as tilt (population seed 29
    member 196 started from the engine-off drift under power and slowed by 0.5 m/s over 5 s: 0.62 deg of pitch at
    a 0.05 deg sigma, 10.7 sigma in roll after its turn).  Under power: the leeway that balances the wind's side
    force and the thrust that balances its surge force (``Boat._held_velocity``), the thrust preset in the speed
    loop's integral."""
    cur, wind = (0.22, 0.21), (3.58, -4.37)
    b = Boat(_plan({"hold_s": 10}), heading_deg=64.6, engine=engine, current_nw_mps=cur, wind_nw_mps=wind)
    d = _run(b, 6)
    v = d["v_n"][:, :2]
    acc = np.linalg.norm(v[-1] - v[0]) / (d["t_s"][-1] - d["t_s"][0])
    assert acc < 2e-3, acc                                       # m/s^2 (was 0.1 under power)
    u_w = np.einsum("ki,ki->k", v - np.array(cur), d["C_nb"][:, :2, 0])  # speed through the water, along the hull
    if engine:
        assert np.abs(u_w).max() < 0.01, np.abs(u_w).max()     # held at zero through the water
    else:
        assert np.abs(u_w).max() > 0.05                          # adrift: the wind pushes it through the water
