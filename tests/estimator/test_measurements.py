"""The measurement builders (alignlab.estimator.nav.measurements): every registered builder
gives (z, H, R) of consistent shapes, and its H is the derivative of its z with respect to the
error state (a central finite difference through the filter's public correction, at a moving,
turned, tilted state with lever arms and every auxiliary state carried).  The filter itself
names no sensor."""

from __future__ import annotations

import copy
import inspect
import math
import re

import numpy as np
import pytest

from alignlab.estimator.nav import filter as filter_module
from alignlab.estimator.nav import measurements as meas
from alignlab.estimator.nav.filter import InsFilter, ProcessNoise
from alignlab.estimator.nav.strapdown import NavState
from alignlab.models.earth import OMEGA_IE
from alignlab.models.rotations import euler_to_dcm

LAT, LON, H0 = 0.75, 0.1, 120.0
V_N = np.array([6.0, -2.5, 0.3])
C_NB = euler_to_dcm(0.06, -0.04, 2.3)
LEVER_GNSS = np.array([1.2, -0.4, 0.9])
LEVER_ODO = np.array([-1.4, 0.3, -0.35])
OMEGA_IB_B = np.array([0.03, -0.02, 0.25])  # turning, rad/s

#: one example call per registered builder (measured values a little off the prediction)
CASES = {
    "gnss-position": lambda f: meas.gnss_position(f, f.t_s, LAT + 2e-7, LON - 3e-7, H0 + 0.4, 0.03, 0.05,
                                                  LEVER_GNSS, white_fraction=0.6),
    "gnss-velocity": lambda f: meas.gnss_velocity(f, f.t_s, V_N + [0.05, -0.03, 0.02], 0.02, LEVER_GNSS),
    "zupt": lambda f: meas.zero_velocity(f, 0.01),
    # the still updates: the gyros read the Earth rate (their premise, in whose terms the scale factor's H is
    # written: test_zero_rate_noise_does_not_walk_the_scale_factor) a little off
    "zaru": lambda f: meas.zero_rate(f, _still_rate() + [1e-9, -2e-9, 1e-9], np.array([1e-12, 2e-12, 3e-12])),
    "still-vertical-rate": lambda f: meas.vertical_rate(f, _still_rate(vertical=True) + [2e-9, -1e-9, 1e-9],
                                                        1e-12, C_NB.T @ [0.0, 0.0, 1.0], LAT),
    "odometer": lambda f: meas.odometer(f, 6.3, 0.02, LEVER_ODO),
    "nhc": lambda f: meas.nonholonomic(f, 0.05, LEVER_ODO, sigma_vertical_mps=0.1),
    "dvl": lambda f: meas.body_velocity(f, C_NB.T @ V_N + [0.02, 0.01, -0.01], 0.01, LEVER_ODO),
    "dual-antenna": lambda f: meas.baseline_heading(f, 2.31, 0.003, [0.2, 1.5, 0.05]),
    "magnetometer": lambda f: meas.magnetic_azimuth(f, C_NB.T @ [20000.0, 1500.0, -43000.0], 0.05, 0.01),
}

#: what H leaves out, elementwise ``|J - H| <= REL |J| + floor``: REL covers the first-order
#: products of the estimates (``(1 + ko)``, ``1 / (1 + sg)``, the mounting about a tilted Up:
#: 2e-3 here); the floor of a velocity at a lever arm covers the Earth and transport rate's
#: dependence on the attitude through ``omega_nb_b`` (``Omega |lever|``, 1e-4 m/s per rad); that of
#: a position fix its offset times the radius change, ``(lat - lat_fix) d(R + h)`` (2e-7 m per m)
REL = 3e-3
FLOOR = {"gnss-position": 1e-6, "gnss-velocity": OMEGA_IE * np.linalg.norm(LEVER_GNSS), "odometer": OMEGA_IE * np.linalg.norm(LEVER_ODO),
         "nhc": OMEGA_IE * np.linalg.norm(LEVER_ODO), "dvl": OMEGA_IE * np.linalg.norm(LEVER_ODO)}

#: finite-difference step per error block
STEPS = {"pos": 1e-3, "vel": 1e-4, "att": 1e-6, "bg": 1e-7, "ba": 1e-5, "sg": 1e-5, "sa": 1e-5,
         "ko": 1e-5, "mnt": 1e-6, "la": 1e-4, "mb": 1e-6, "gp": 1e-3, "vp": 1e-6, "ks": 1e-6, "vy": 1e-6}


def _still_rate(vertical: bool = False) -> np.ndarray:
    """What the gyros of :func:`_filter`'s state read when still (data: fixed, whatever error the Jacobian
    perturbs): ``bg + (1 + sg) C^T w_ie``, or with ``vertical`` only the Earth rate's vertical part, as the
    still-vertical-rate update assumes."""
    f = _filter()
    lat = f.sd.lat_rad
    if vertical:
        return f.bg + (1.0 + f.sg) * (f.sd.C_nb.T @ [0.0, 0.0, 1.0]) * OMEGA_IE * math.sin(lat)
    return f.bg + (1.0 + f.sg) * (f.sd.C_nb.T @ (OMEGA_IE * np.array([math.cos(lat), 0.0, math.sin(lat)])))


def _filter() -> InsFilter:
    layout = meas.state_layout({"sg", "sa", *meas.AUX_STATES})
    nav = NavState(10.0, LAT, LON, H0, V_N, C_NB)
    sig = {name: 1.0 for name in layout.blocks}
    f = InsFilter(nav, sig, ProcessNoise(0.0, 0.0), layout, 200.0, aux0={"la": LEVER_GNSS},
                  markov_tau_s={"gp": 100.0})
    f.bg[:] = [1e-6, -2e-6, 3e-6]
    f.sg[:] = [2e-4, -1e-4, 3e-4]
    for name, value in {"ko": 2e-3, "mnt": 0.01, "mb": 0.02, "gp": [0.1, -0.2, 0.05], "vp": [2e-3, 5e-3],
                        "ks": 4e-3, "vy": 3e-3}.items():
        f.aux[name][:] = value
    f.omega_ib_b[:] = OMEGA_IB_B
    f.f_b[:] = [1.8, -0.6, 9.7]  # accelerating: the vp and ks states' H scale with the forward specific force
    return f


def _jacobian(f: InsFilter, build) -> np.ndarray:
    z0 = build(f).z
    J = np.zeros((len(z0), f.n))
    for name, sl in f.layout.blocks.items():
        h = STEPS[name]
        for j in range(sl.start, sl.stop):
            zs = []
            for sign in (1.0, -1.0):
                g = copy.deepcopy(f)
                dx = np.zeros(f.n)
                dx[j] = -sign * h  # correct() removes an error: this adds +sign h to the estimate's error
                g.correct(dx)
                zs.append(build(g).z)
            J[:, j] = (zs[0] - zs[1]) / (2.0 * h)
    return J


def test_every_builder_has_a_case():
    assert set(CASES) == set(meas.MEASUREMENTS)


@pytest.mark.parametrize("kind", sorted(meas.MEASUREMENTS))
def test_builder_shapes_and_jacobian(kind):
    f = _filter()
    m = CASES[kind](f)
    assert m.kind == kind
    k = len(m.z)
    assert m.z.shape == (k,) and m.H.shape == (k, f.n) and m.R.shape == (k, k)
    np.testing.assert_array_equal(m.R, m.R.T)
    assert np.all(np.linalg.eigvalsh(m.R) > 0)
    J = _jacobian(f, CASES[kind])
    tol = REL * np.abs(J) + FLOOR.get(kind, 1e-9)
    for name, sl in f.layout.blocks.items():
        bad = np.abs(J[:, sl] - m.H[:, sl]) > tol[:, sl]
        assert not bad.any(), f"{kind}: H[{name}] = {m.H[:, sl][bad]} but dz/dx = {J[:, sl][bad]}"
    assert np.abs(J).max() > 0.5  # the measurement does depend on the state


#: names of aiding sensors and their measurements, which the filter must not contain
SENSOR_NAMES = ("gnss", "gps", "antenna", "baseline", "odometer", "dvl", "doppler", "magnet", "declination",
                "zupt", "zaru", "holonomic", "nhc", "lever", "track")


def test_the_filter_names_no_sensor():
    src = inspect.getsource(filter_module).lower()
    found = {n: len(re.findall(n, src)) for n in SENSOR_NAMES if n in src}
    assert not found, f"estimator/nav/filter.py names sensors: {found}"


# --------------------------------------------------------------------------- velocity at a lever arm, by hand
#
# The car drives North at 10 m/s on the equator (h = 0) with heading 30 deg, roll 10 deg, pitch 0 (so its
# nose points 30 deg East of North and the velocity is partly to its left), turning left (omega_nb_b
# (0.01, -0.02, 0.2) rad/s); the site (the rear axle) is r = (-1.0, -0.1, -0.1) m from the IMU.
#
#   body axes in [n] (NWU), the columns of C_nb = Rz(-30 deg) Rx(10 deg):
#     forward (cos 30, -sin 30, 0)                               = ( 0.866025404, -0.5,          0          )
#     left    cos 10 (sin 30, cos 30, 0) + sin 10 (0, 0, 1)      = ( 0.492403877,  0.852868532,  0.173648178)
#     up     -sin 10 (sin 30, cos 30, 0) + cos 10 (0, 0, 1)      = (-0.086824089, -0.150383733,  0.984807753)
#   C_bn v_n = 10 x (forward_N, left_N, up_N)                   = ( 8.660254038,  4.924038765, -0.868240888)
#   omega x r = (w_y r_z - w_z r_y, w_z r_x - w_x r_z, w_x r_y - w_y r_x)
#             = (0.002 + 0.02, -0.2 + 0.001, -0.001 - 0.02)     = ( 0.022,       -0.199,       -0.021      )
#   v at the site                                               = ( 8.682254038,  4.725038765, -0.889240888)
#   (with the lever-arm term's sign flipped it would be            ( 8.638254038,  5.123038765, -0.847240888))
#
# H with respect to the velocity error: the rows of C_bn (the body axes above).  With respect to psi (rad,
# [n]; C_nb_est = (I - [psi x]) C_nb, psi_U = +dH): dz/dpsi = -C_bn [v x], and v x psi = 10 (0, -psi_U, psi_W),
# so column North is 0, column West is -10 x the body axes' Up components and column Up is +10 x their West
# components: d(v . forward)/dH = -10 sin 30 = -5, d(v . left)/dH = 10 cos 30 cos 10 = 8.528685320,
# d(v . up)/dH = -10 cos 30 sin 10 = -1.503837332.

HAND_C_NB = np.array([[0.866025404, 0.492403877, -0.086824089],
                      [-0.5, 0.852868532, -0.150383733],
                      [0.0, 0.173648178, 0.984807753]])
HAND_V_N = np.array([10.0, 0.0, 0.0])
HAND_W_NB = np.array([0.01, -0.02, 0.2])
HAND_R = np.array([-1.0, -0.1, -0.1])
HAND_V_SITE = np.array([8.682254038, 4.725038765, -0.889240888])
#: dz/dpsi, rows forward, left, up at the site (the lever-arm term does not depend on psi but through the
#: Earth rate, Omega |r| = 7e-5 m/s per rad)
HAND_H_ATT = np.array([[0.0, -10.0 * 0.0, -5.0],
                       [0.0, -10.0 * 0.173648178, 10.0 * 0.852868532],
                       [0.0, -10.0 * 0.984807753, 10.0 * -0.150383733]])
#: the Earth's rate and the transport rate the filter removes from its gyro rate to get omega_nb_b:
#: at the equator omega_ie = Omega (1, 0, 0) and v_N / (R_N + h) about West, R_N = a (1 - e^2) = 6335439.327 m
HAND_W_IN = np.array([OMEGA_IE, 10.0 / 6335439.327, 0.0])


def _hand_filter(layout_names=("ko",)) -> InsFilter:
    layout = meas.state_layout(set(layout_names))
    nav = NavState(0.0, 0.0, 0.3, 0.0, HAND_V_N, euler_to_dcm(np.radians(10.0), 0.0, np.radians(30.0)))
    f = InsFilter(nav, {name: 1.0 for name in layout.blocks}, ProcessNoise(0.0, 0.0), layout, 200.0)
    f.omega_ib_b[:] = HAND_W_NB + nav.C_nb.T @ HAND_W_IN  # what the gyros measure
    return f


def test_hand_rotation_is_the_scenario_convention():
    f = _hand_filter()
    np.testing.assert_allclose(f.sd.C_nb, HAND_C_NB, atol=1e-9)
    np.testing.assert_allclose(meas.omega_nb_b(f), HAND_W_NB, atol=1e-12)


def test_odometer_speed_at_the_rear_axle_by_hand():
    """Forward speed at the site, times (1 + ko) with ko = 2e-3: 1.002 x 8.682254038 = 8.699618546 m/s."""
    f = _hand_filter()
    f.aux["ko"][:] = 2e-3
    m = meas.odometer(f, 8.70, 0.02, HAND_R)
    assert m.z[0] == pytest.approx(8.699618546 - 8.70, abs=1e-8)   # sign flip of omega x r: -0.044 m/s
    f.aux["ko"][:] = 0.0
    m = meas.odometer(f, 8.70, 0.02, HAND_R)
    assert m.z[0] == pytest.approx(HAND_V_SITE[0] - 8.70, abs=1e-8)
    L = f.layout
    np.testing.assert_allclose(m.H[0, L["vel"]], HAND_C_NB[:, 0], atol=1e-9)
    np.testing.assert_allclose(m.H[0, L["att"]], HAND_H_ATT[0], atol=1e-8)
    assert m.H[0, L["ko"]] == pytest.approx(HAND_V_SITE[0], abs=1e-8)
    assert m.R[0, 0] == pytest.approx(0.02**2)


def test_nonholonomic_constraint_at_the_rear_axle_by_hand():
    """Lateral and vertical speed at the site: 4.725038765, -0.889240888 m/s (at the IMU 4.924, -0.868)."""
    f = _hand_filter()
    m = meas.nonholonomic(f, 0.05, HAND_R, sigma_vertical_mps=0.1)
    np.testing.assert_allclose(m.z, HAND_V_SITE[1:], atol=1e-8)   # sign flip: 5.123, -0.847 (0.4 m/s off)
    L = f.layout
    np.testing.assert_allclose(m.H[:, L["vel"]], HAND_C_NB[:, 1:].T, atol=1e-9)
    np.testing.assert_allclose(m.H[:, L["att"]], HAND_H_ATT[1:], atol=1e-8)
    np.testing.assert_allclose(np.diag(m.R), [0.05**2, 0.1**2])


def test_dvl_at_its_site_by_hand():
    """The three body components at the site minus the measured ones."""
    f = _hand_filter()
    y = np.array([8.7, 4.7, -0.9])
    m = meas.body_velocity(f, y, 0.01, HAND_R)
    np.testing.assert_allclose(m.z, HAND_V_SITE - y, atol=1e-8)
    L = f.layout
    np.testing.assert_allclose(m.H[:, L["vel"]], HAND_C_NB.T, atol=1e-9)
    np.testing.assert_allclose(m.H[:, L["att"]], HAND_H_ATT, atol=1e-8)


def _site_velocity_truth(f: InsFilter, r: np.ndarray) -> np.ndarray:
    """An independent model of the velocity at a site, body axes: ``C_bn v_n + omega_nb_b x r`` with the
    true rotation rate relative to [n], from the gyro rate and the Earth and transport rates at the
    filter's state (the hand formulas of the equator above, not the builders' code)."""
    sd = f.sd
    w_in = np.array([OMEGA_IE * np.cos(sd.lat_rad), sd.v_n[0] / 6335439.327, OMEGA_IE * np.sin(sd.lat_rad)])
    w_in[0] += -sd.v_n[1] / 6378137.0
    w = f.omega_ib_b - sd.C_nb.T @ w_in
    return sd.C_nb.T @ sd.v_n + np.cross(w, r)


@pytest.mark.parametrize("kind,rows", [("odometer", [0]), ("nhc", [1, 2]), ("dvl", [0, 1, 2])])
def test_site_velocity_builders_against_an_independent_model(kind, rows):
    """z of each builder equals the independent model at the hand state and at states perturbed by
    errors in velocity and attitude; H equals the central difference of that model (a sign error of the
    lever-arm term moves z by 0.04-0.4 m/s here, H's Earth-rate neglect is Omega |r| = 7e-5 m/s/rad)."""
    build = {"odometer": lambda f: meas.odometer(f, 0.0, 0.02, HAND_R),
             "nhc": lambda f: meas.nonholonomic(f, 0.05, HAND_R),
             "dvl": lambda f: meas.body_velocity(f, np.zeros(3), 0.01, HAND_R)}[kind]
    f = _hand_filter(())
    np.testing.assert_allclose(build(f).z, HAND_V_SITE[rows], atol=1e-8)
    H = build(f).H
    L = f.layout
    for name, h in (("vel", 1e-4), ("att", 1e-6)):
        for j in range(L[name].start, L[name].stop):
            zs = []
            for sign in (1.0, -1.0):
                g = copy.deepcopy(f)
                dx = np.zeros(f.n)
                dx[j] = -sign * h
                g.correct(dx)
                zs.append(_site_velocity_truth(g, HAND_R)[rows])
                np.testing.assert_allclose(build(g).z, zs[-1], atol=1e-8)
            fd = (zs[0] - zs[1]) / (2.0 * h)
            np.testing.assert_allclose(H[:, j], fd, atol=1e-4 if name == "att" else 1e-7, rtol=1e-6,
                                       err_msg=f"{kind} H[{name}]")


def test_zero_rate_noise_does_not_walk_the_scale_factor():
    """A still IMU's zero-rate windows carry noise far above the Earth rate (a consumer gyro's 0.5 s mean: ~100 deg/h
    against 15 deg/h).  The scale factor's H is the true rate, which the update's premise says is the Earth rate:
    with the measured rate there, the noise is in H as in z and every update moves the scale factor by about
    ``P_sg noise^2 / S`` the same way (population seed 23 member 287: 1.7 -> 2.9 % in 100 s, 4 sigma of heading).
    2000 windows with no process noise: the scale factors stay within 3 sigma of their start (their own update's
    sigma); with the measured rate in H they walked to 14-16 %, 16 sigma."""
    rng = np.random.default_rng(5)
    layout = meas.state_layout({"sg"})
    nav = NavState(0.0, 0.9, 0.2, 50.0, np.zeros(3), euler_to_dcm(0.01, -0.02, 2.0))
    sig = {"pos": 1.0, "vel": 0.1, "att": [0.01, 0.01, 0.05], "bg": math.radians(1.0), "ba": 0.2, "sg": 0.01}
    f = InsFilter(nav, sig, ProcessNoise(0.0, 0.0), layout, 200.0)
    b_true = np.radians([0.8, -0.5, 0.3])
    s_true = np.array([0.004, -0.006, 0.002])
    w_true = f.sd.C_nb.T @ (OMEGA_IE * np.array([math.cos(0.9), 0.0, math.sin(0.9)]))
    noise = math.radians(100.0 / 3600.0)
    for _ in range(2000):
        w = b_true + (1.0 + s_true) * w_true + noise * rng.standard_normal(3)
        f.update_stack([meas.zero_rate(f, w, np.full(3, noise**2))])
    s_sg = np.sqrt(np.diag(f.P[layout["sg"], layout["sg"]]))
    print(f"\nscale factor estimate {f.sg} (true {s_true}), sigma {s_sg}")
    assert np.all(np.abs(f.sg) < 3.0 * 0.01)          # no walk beyond the prior
    assert np.all(np.abs(f.sg - s_true) < 3.0 * s_sg)  # within its own sigma of the truth (nearly the prior)
    np.testing.assert_allclose(f.bg, b_true, atol=4.0 * noise / math.sqrt(2000))
