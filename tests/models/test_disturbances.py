"""Physics of the car's disturbances (alignlab.models.vehicles.disturbances): wind force against the drag
formula, the gust spectra against their formulas, the engine orders at their frequencies for an rpm,
occupant loads against the roll stiffness, presets and determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal as sps

from alignlab.models.rotations import dcm_to_euler
from alignlab.models.vehicles import disturbances as dist
from alignlab.models.vehicles.car import Car
from alignlab.models.vehicles.manoeuvres import parse_manoeuvres

RHO = dist.AIR_DENSITY_KGPM3
#: the car's roll stiffness (car.xml): four springs 4 k (t/2)^2 = 52.9 kN m/rad and two anti-roll bars 2 k_bar t^2
#: = 96.1 kN m/rad (the MJCF comment's 26.4 counts the springs once per axle)
K_ROLL_NM_PER_RAD = 4 * 22000.0 * (1.55 / 2) ** 2 + 2 * 20000.0 * 1.55 ** 2
#: every model off: a table on top of the "none" preset switches on only what it sets
QUIET = {"occupant_cluster_rate_per_min": 0.0}


def _car(plan, **kw):
    return Car(parse_manoeuvres(plan), rng=np.random.default_rng(7), **kw)


def test_side_wind_force_is_the_drag_formula_and_rolls_the_car_away_from_the_wind():
    # wind from the East (90 deg), heading North: the air moves towards the West = the car's left (+y)
    U = 10.0
    c = _car([{"hold_s": 10}], disturbance={"wind_mean_mps": U, "wind_from_deg": 90.0})
    k = c.step(4000)
    F = c.data.xfrc_applied[c.model.body("chassis").id]
    q = 0.5 * RHO * dist.CAR_PRESETS["none"]["drag_area_side_m2"] * U ** 2          # 306 N
    assert F[1] == pytest.approx(q, rel=2e-3)
    assert abs(F[0]) < 1e-3 * q
    # the push to the left above the ground lowers the left side: roll (right side down +) negative,
    # F h_cp / K_roll = 306 N x 0.81 m / 149 kN m/rad = 0.095 deg (K_ROLL_NM_PER_RAD; the tyres add a little)
    roll = math.degrees(dcm_to_euler(k.C_nb[-1])[0])
    expected = q * (0.56 + dist.CAR_PRESETS["none"]["pressure_centre_above_m"]) / K_ROLL_NM_PER_RAD
    assert -1.15 * math.degrees(expected) < roll < -0.95 * math.degrees(expected)


def test_drag_at_steady_speed_is_half_rho_cd_a_u_squared():
    c = _car([{"accelerate": {"to_speed_mps": 20.0, "over_s": 8.0}}, {"cruise_s": 4.0}], disturbance=QUIET)
    k = c.step(11000)
    F = c.data.xfrc_applied[c.model.body("chassis").id]
    v = k.v_n[-1]
    u = float(np.linalg.norm(v))
    assert u == pytest.approx(20.0, abs=0.3)
    drag = 0.5 * RHO * dist.CAR_PRESETS["none"]["drag_area_front_m2"] * u ** 2      # ~170 N
    # against the motion, along it
    assert float(F[:3] @ v) / u == pytest.approx(-drag, rel=0.02)
    assert np.linalg.norm(F[:2] - (F[:2] @ v[:2]) / u ** 2 * v[:2]) < 0.05 * drag


@pytest.mark.parametrize("spectrum,fn", [("kaimal", dist.kaimal_psd), ("von-karman", dist.von_karman_psd)])
def test_gust_spectrum_matches_its_formula(spectrum, fn):
    U, I = 8.0, 0.2
    g = dist.gust_record(U, I, spectrum, np.random.default_rng(3))
    s_u, L_u, s_v, L_v = dist.gust_scales(U, I)
    fs = 1.0 / dist.GUST_DT_S
    f, P = sps.welch(g[0], fs=fs, nperseg=4096)
    f, Pv = sps.welch(g[1], fs=fs, nperseg=4096)
    for lo, hi in ((0.01, 0.05), (0.05, 0.3), (0.3, 1.0), (1.0, 3.0)):
        sel = (f >= lo) & (f < hi)
        assert P[sel].mean() == pytest.approx(fn(f[sel], s_u, L_u, U).mean(), rel=0.15), (lo, hi)
        assert Pv[sel].mean() == pytest.approx(fn(f[sel], s_v, L_v, U).mean(), rel=0.15), (lo, hi)
    # the variance: the formula's integral over the record's band (Kaimal: sigma^2 over 0..inf)
    ff = np.fft.rfftfreq(dist.GUST_SAMPLES, dist.GUST_DT_S)[1:]
    assert g[0].var() == pytest.approx(np.trapezoid(fn(ff, s_u, L_u, U), ff), rel=0.05)
    if spectrum == "kaimal":
        big = np.logspace(-6, 6, 20001)
        assert np.trapezoid(dist.kaimal_psd(big, 1.0, L_u, U), big) == pytest.approx(1.0, rel=0.01)


def test_engine_orders_at_their_frequencies_for_the_idle_rpm():
    rpm = 900.0                                     # crank 15 Hz: orders at 7.5, 15, 30, 45, 60 Hz
    c = _car([{"hold_s": 30}], engine_idle=True,
             disturbance={"engine_idle_rpm": rpm, "engine_order_force_n": 300.0, "engine_order_torque_nm": 30.0})
    k = c.step(16384)
    fs = c.physics_hz
    a = np.gradient(k.v_n[:, 0], 1.0 / fs)          # forward (North) acceleration, m/s^2
    f, P = sps.welch(a - a.mean(), fs=fs, nperseg=8192)
    peaks = [f[i] for i in sps.find_peaks(P, height=P.max() * 1e-3, distance=20)[0]]
    for order in (1.0, 2.0, 3.0, 4.0):
        fe = order * rpm / 60.0
        assert min(abs(p - fe) for p in peaks) < 0.3, (order, fe, peaks[:10])
    assert abs(f[np.argmax(P)] - 2 * rpm / 60.0) < 0.3            # the 2nd order dominates
    assert dist.gear_rpm(0.0, 0.31, rpm) == rpm


def test_rpm_follows_the_drive():
    # 10 m/s on 0.31 m wheels with a 3.9 final drive: 1201 rpm per unit ratio; 1.4 (3rd) keeps >= 1500
    assert dist.gear_rpm(10.0, 0.31, 850.0) == pytest.approx(10.0 / 0.31 * 3.9 * 60 / (2 * math.pi) * 1.4)
    assert dist.gear_rpm(0.5, 0.31, 850.0) == 850.0


def test_occupant_load_step_against_the_roll_stiffness():
    # +400 N (upwards) at the front-left seat (y = 0.37 m from the CoM): roll torque +148 N m, left side up,
    # roll (right side down +) positive: 148 / 149 kN m/rad = 0.057 deg, a little more with the tyres
    c = _car([{"hold_s": 20}], disturbance={"occupant_cluster_rate_per_min": 0.0})
    c.load_events.set_events([(1.0, 0, 400.0, 0.5)])
    k = c.step(6000)
    roll = np.degrees([dcm_to_euler(C)[0] for C in k.C_nb[[500, -1]]])
    assert abs(roll[0]) < 1e-4                      # before the event
    expected = math.degrees(0.37 * 400.0 / K_ROLL_NM_PER_RAD)
    assert expected * 1.0 < roll[1] < expected * 1.1


def test_none_preset_builds_no_disturbance_and_presets_grow():
    c = _car([{"hold_s": 5}])
    assert c.disturbance_figures == dist.CAR_PRESETS["none"]
    assert not hasattr(c, "load_events")
    for key in ("occupant_cluster_rate_per_min", "occupant_load_sigma_n", "wind_mean_mps", "engine_order_force_n"):
        vals = [dist.CAR_PRESETS[p][key] for p in ("none", "calm", "typical", "harsh")]
        assert vals == sorted(vals) and vals[-1] > 0, key
    assert dist.car_disturbance_figures("typical", {"wind_mean_mps": 7.0})["wind_mean_mps"] == 7.0


def test_event_schedule_is_a_clustered_poisson_process_independent_of_chunking():
    fig = dist.car_disturbance_figures("harsh", None)
    a = dist.EventSchedule(fig, 5, np.random.default_rng(1))
    b = dist.EventSchedule(fig, 5, np.random.default_rng(1))
    t = np.linspace(0.0, 7000.0, 70001)
    la = a.loads(t)
    lb = np.concatenate([b.loads(t[:20000]), b.loads(t[20000:])], axis=1)
    assert np.array_equal(la, lb)
    n = sum(1 for e in a.events if e[0] < 3 * dist.EVENT_BLOCK_S)
    # clusters at rate lambda, each 1 + Poisson(mu) events: lambda (1 + mu) T, within 4 sigma of the count
    mean = fig["occupant_cluster_rate_per_min"] / 60.0 * (1 + fig["occupant_events_per_cluster"]) * 3 * 3600
    assert abs(n - mean) < 4.0 * math.sqrt(mean * (1 + fig["occupant_events_per_cluster"]))
