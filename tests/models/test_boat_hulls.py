"""The hulls (``[vehicle] hull``): hydrostatics and natural periods against their closed forms
(models/vehicles/hulls.py: Fossen 2011 4.3.2, the IMO 2008 IS Code rolling period), the righting
arm to the angles each class is built for, short-crested seas, and the helmsman of the big hulls."""

from __future__ import annotations

import math

import numpy as np
import pytest

from alignlab.models.errors import PhysicsGuardError
from alignlab.models.rotations import dcm_to_euler
from alignlab.models.vehicles import hulls, waves
from alignlab.models.vehicles.boat import Boat
from alignlab.models.vehicles.manoeuvres import parse_manoeuvres

HULLS = ("launch", "workboat", "ship")


def _plan(*items):
    return parse_manoeuvres(list(items) or [{"hold_s": 600}])


def _euler_deg(ks):
    """Roll, pitch, heading (unwrapped), deg."""
    r, p, h = dcm_to_euler(np.concatenate([k.C_nb for k in ks]))
    return np.degrees(np.array([r, p, np.unwrap(h)]))


def _zero_up(sig):
    return np.flatnonzero((sig[:-1] < 0) & (sig[1:] >= 0))


@pytest.mark.parametrize("hull", HULLS)
def test_documented_particulars(hull):
    """Archimedes, GM = KB + BM - KG on the strip grid, the IMO rolling period for the larger hulls."""
    p = hulls.particulars(hulls.HULLS[hull])
    h = hulls.HULLS[hull]
    assert p["volume_m3"] * hulls.RHO_WATER == pytest.approx(h.mass_kg)
    assert p["draft_m"] == pytest.approx(p["volume_m3"] / (h.c_wp * h.length_m * h.beam_m))
    assert p["gm_t_m"] == pytest.approx(p["kb_m"] + p["bm_t_m"] - p["kg_m"])
    # BM_T of the strip grid: the box waterplane's B^2 / (12 T), less the grid's (1 - 1/n_trans^2)
    assert p["bm_t_m"] == pytest.approx(h.beam_m**2 / (12 * p["draft_m"]) * (1 - 1 / h.n_trans**2))
    if hull != "launch":
        assert p["gm_t_m"] == pytest.approx(1.2)
        assert p["T_roll_s"] == pytest.approx(p["T_roll_imo_s"], rel=1e-9)
        assert 0.35 <= p["k_xx_m"] / h.beam_m <= 0.45        # ITTC 7.5-02-07-02.1 range for ships


@pytest.mark.parametrize("hull", HULLS)
def test_free_decay_periods_within_10_percent(hull):
    """Heave, roll and pitch free decay from a small offset: the damped period within 10 % of the
    documented undamped one (damping ratio 0.3 lengthens it by 5 %)."""
    p = hulls.particulars(hulls.HULLS[hull])
    for what, offset in (("heave", 0.05), ("roll", 3.0), ("pitch", 0.5)):
        b = Boat(_plan(), engine=False, settle_s=0.0, hull=hull)
        q = b.state
        z_eq = q[2]                                          # the calm-water equilibrium
        if what == "heave":
            q[2] += offset * p["draft_m"]
        else:
            a = math.radians(offset) / 2
            q[3:7] = [math.cos(a), math.sin(a), 0, 0] if what == "roll" else [math.cos(a), 0, math.sin(a), 0]
        b.set_state(q)
        T = p[f"T_{what}_s"]
        ks = [b.step(500) for _ in range(int(2 * (2.2 * T + 1)))]
        if what == "heave":
            sig = np.concatenate([k.pos_w[:, 2] for k in ks])
            sig = sig - (z_eq + b.imu_site_body_m[2])             # the IMU site at rest
        else:
            sig = _euler_deg(ks)[0 if what == "roll" else 1]
        up = _zero_up(sig)
        T_sim = float(np.diff(up[:2])[0]) * b.physics_dt
        print(f"{hull} {what}: free decay {T_sim:.3f} s, documented {T:.3f} s")
        assert T_sim == pytest.approx(T, rel=0.10)


@pytest.mark.parametrize(("hull", "range_deg"), [("launch", 80.0), ("workboat", 60.0), ("ship", 80.0)])
def test_righting_arm(hull, range_deg):
    """GZ = GM sin(phi) at small heel (the metacentric height); positive to the angles the class is built
    for (the launch no longer loses it at 51 deg: its topsides and cabin are buoyant); IMO 2008 IS Code
    A 2.2: GZ >= 0.2 m at 30 deg for the workboat and the ship."""
    b = Boat(_plan(), engine=False, settle_s=0.0, hull=hull)
    gm = b.particulars["gm_t_m"]
    gz = b.righting_arm_m([2.0, 30.0, range_deg, 110.0])
    assert gz[0] == pytest.approx(gm * math.sin(math.radians(2.0)), rel=0.02)
    assert gz[1] >= 0.2 and gz[2] > 0.0
    assert gz[3] < 0.0                                        # not a self-righting lifeboat


def _sea(hull, ss, seconds, wave_from_deg=90.0, **kw):
    b = Boat(_plan({"hold_s": seconds}), engine=False, hull=hull, sea_state=ss, heading_deg=0.0,
             wave_from_deg=wave_from_deg, rng=np.random.default_rng(1), **kw)
    return b, [b.step(1000) for _ in range(seconds)]


def test_head_seas_roll_and_yaw_short_crested_only():
    """Waves from dead ahead: long-crested, no roll and no yaw (by symmetry); with cos-2s spreading, both."""
    _, ks = _sea("launch", 3, 40, wave_from_deg=0.0, wave_spreading_s=0.0)
    e0 = _euler_deg(ks)
    _, ks = _sea("launch", 3, 40, wave_from_deg=0.0, wave_spreading_s=10.0)
    e1 = _euler_deg(ks)
    assert np.abs(e0[0]).max() < 1e-6 and np.ptp(e0[2]) < 1e-6
    assert e1[0].std() > 0.2 and np.ptp(e1[2]) > 0.05
    assert e1[1].std() > 0.2


def test_sea_state_1_moves_the_launch():
    """Hs 5 cm, Tp 1.1 s: its components down to 2 m wavelength are kept (the strips resolve them)."""
    b, ks = _sea("launch", 1, 20)
    assert len(b.wave_components) >= 3
    z = np.concatenate([k.pos_w[:, 2] for k in ks])
    roll = _euler_deg(ks)[0]
    print(f"launch SS1 beam: heave std {1e3 * z.std():.2f} mm, roll std {roll.std():.3f} deg")
    assert z.std() > 1e-4 and roll.std() > 0.05


def test_spreading_distribution_is_cos_2s():
    """The drawn directions have the cos-2s circular spread: E[cos(theta)] = s / (s + 1)."""
    s = 10.0
    W = waves.irregular_sea(2.0, 7.0, 0.0, np.random.default_rng(3), n_components=4000, spreading_s=s)
    travel = np.degrees(np.arctan2(-W[:, 4], W[:, 3]))            # direction of travel, clockwise from North
    dev = np.radians(travel - 180.0)
    assert np.mean(np.cos(dev)) == pytest.approx(s / (s + 1), abs=0.01)


def test_launch_in_sea_state_4_beam_seas_survives_or_trips_the_guard():
    """The launch in a moderate sea beam on: its roll stays within the guard's 60 deg, or the guard says so."""
    try:
        _, ks = _sea("launch", 4, 60)
    except PhysicsGuardError as e:
        assert e.cause == "capsized"
    else:
        assert np.abs(_euler_deg(ks)[0]).max() < 60.0


@pytest.mark.slow
def test_ship_survives_sea_state_7_beam_seas():
    """The 100 m ship in a high sea (Hs 7.5 m, Tp 13.7 s) beam on for 10 minutes: no capsize (guard at 50 deg)."""
    _, ks = _sea("ship", 7, 600)
    e = _euler_deg(ks)
    print(f"ship SS7 beam: roll std {e[0].std():.2f} deg, max {np.abs(e[0]).max():.1f} deg")
    assert np.abs(e[0]).max() < 50.0


@pytest.mark.parametrize("hull", ("workboat", "ship"))
def test_big_hull_helmsman_speed_and_turn(hull):
    """The helmsman of the larger hulls: 5 m/s (about 10 kn) through the water, then a turn at its limit rate."""
    lim = Boat.plan_limits(hull=hull)
    t_acc = math.ceil(5.0 / lim.max_accel_mps2)
    rate = round(0.8 * math.degrees(5.0 / lim.min_turn_radius_m), 2)
    b = Boat(_plan({"accelerate": {"to_speed_mps": 5.0, "over_s": t_acc}}, {"cruise_s": 30},
                   {"turn": {"by_deg": 30, "rate_dps": rate}}, {"cruise_s": 60}), hull=hull, heading_deg=0.0)
    ks = [b.step(1000) for _ in range(t_acc + 30 + int(30 / rate) + 60)]
    v = np.concatenate([k.v_n for k in ks])
    C = np.concatenate([k.C_nb for k in ks])
    u = np.einsum("ki,ki->k", v, C[:, :, 0])
    h = np.degrees(np.unwrap(dcm_to_euler(C)[2]))
    i_cruise = 1000 * (t_acc + 25)
    assert u[i_cruise] == pytest.approx(5.0, abs=0.15)
    assert h[-1] - h[0] == pytest.approx(30.0, abs=1.5)


@pytest.mark.slow
@pytest.mark.parametrize(("hull", "ss", "lo", "hi"), [("workboat", 3, 1.0, 5.0), ("workboat", 4, 2.0, 6.0),
                                                    ("ship", 3, 0.1, 2.0), ("ship", 5, 1.0, 5.0)])
def test_roll_std_per_sea_state_in_the_class_range(hull, ss, lo, hi):
    """Beam seas, heading held (engine on, speed 0): roll standard deviation in the range vessels of
    20-150 m that carry an INS show in sea states 3-5, 1-5 deg (issue #16; NORDFORSK 1987 sets 6 deg
    roll RMS as the operability limit of merchant ships), the ship below it in a slight sea."""
    b = Boat(_plan({"hold_s": 300}), hull=hull, sea_state=ss, heading_deg=0.0, wave_from_deg=90.0,
             rng=np.random.default_rng(1))
    ks = [b.step(1000) for _ in range(300)]
    r = _euler_deg(ks)[0]
    print(f"{hull} SS{ss} beam: roll std {r.std():.2f} deg, max {np.abs(r).max():.1f} deg, period "
          f"{b.particulars['T_roll_s']:.1f} s")
    assert lo <= r.std() <= hi
