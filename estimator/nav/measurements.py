"""Measurement models of the aids: one builder per aid, each returning a
:class:`~alignlab.estimator.nav.filter.Measurement` ``(kind, z, H, R)`` from the
filter's nominal state and estimates (the pattern of pyins ``measurements.py``).

The filter (:class:`~alignlab.estimator.nav.filter.InsFilter`) knows no sensor:
a strategy turns each sensor record into a builder call and hands the result to
``InsFilter.update`` / ``update_stack`` (the one gated Joseph update).  Adding an
aid is one builder here (registered in :data:`MEASUREMENTS`; ``tests/estimator/
test_measurements.py`` checks its shapes and its ``H`` against a finite difference
of ``z``) and one sensor model in ``alignlab.models.sensors``.

Every builder forms ``z = h(x_est) - y_measured``, so that ``z = H dx + noise`` with
``dx`` the error state (estimate minus truth, :mod:`alignlab.estimator.nav.filter`).

Auxiliary states
----------------
Some aids carry states of their own, appended to the filter's error state in the
order of :data:`AUX_STATES` (build the layout with :func:`state_layout`):

========  ====  =================================================================
name      size  meaning
========  ====  =================================================================
``ko``    1     odometer scale factor error
``mnt``   1     dual-antenna mounting (harmonization) error about body Up, rad
``la``    3     GNSS antenna lever arm error, body FLU, m
``mb``    1     magnetic azimuth error (sensor bias / disturbance / declination), rad
``gp``    3     GNSS position error's Gauss-Markov part, NWU, m (with its correlation time)
``vp``    2     car body-to-road pitch: offset at zero forward specific force (rad) and
                pitch gradient (rad per m/s^2 of forward specific force), see :func:`nonholonomic`
``ks``    1     driven-wheel slip per m/s^2 of forward specific force (1 / (m/s^2)),
                see :func:`odometer`
``vy``    1     rear-axle slip angle per m/s^2 of lateral specific force (rad / (m/s^2)),
                see :func:`nonholonomic`
========  ====  =================================================================
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from alignlab.estimator.nav.filter import IMU_OPTIONAL, InsFilter, Measurement, StateLayout
from alignlab.estimator.nav.kernels import radii_s
from alignlab.estimator.nav.strapdown import skew
from alignlab.models.earth import OMEGA_IE

#: auxiliary states of the aids: name -> size, in their fixed order in the error state
AUX_STATES: dict[str, int] = {"ko": 1, "mnt": 1, "la": 3, "mb": 1, "gp": 3, "vp": 2, "ks": 1, "vy": 1}

#: floor of the zero-velocity update's one-sigma (m/s): a parked vehicle on its tyres and suspension is
#: not still to better than 0.1 mm/s, and a smaller sigma only feeds rounding (a zero-noise IMU model)
ZUPT_SIGMA_FLOOR_MPS = 1e-4
#: floor of the zero-rate update's one-sigma per axis (rad/s, 2e-4 deg/h): the mean rate of a window of
#: exact (zero-noise) data scatters by ~1e-18 rad/s, a variance that collapses the attitude and gyro bias
#: covariance below double precision (through ``Omega``); a navigation-grade window (0.5 s) has 8e-7 rad/s
ZARU_SIGMA_FLOOR_RPS = 1e-9

#: the measurement builders by kind: ``builder(f, ...) -> Measurement``
MEASUREMENTS: dict[str, Callable[..., Measurement]] = {}


def state_layout(names: Iterable[str]) -> StateLayout:
    """The filter's layout with the IMU's optional blocks (``sg``, ``sa``) and the auxiliary
    states (:data:`AUX_STATES`) named in ``names``, each in its fixed order."""
    names = set(names)
    unknown = names - {n for n, _ in IMU_OPTIONAL} - set(AUX_STATES)
    if unknown:
        raise ValueError(f"unknown optional states {sorted(unknown)}")
    return StateLayout(tuple(n for n, _ in IMU_OPTIONAL if n in names),
                       tuple((n, s) for n, s in AUX_STATES.items() if n in names))


def _measurement(kind: str) -> Callable[[Callable[..., Measurement]], Callable[..., Measurement]]:
    def deco(fn: Callable[..., Measurement]) -> Callable[..., Measurement]:
        if kind in MEASUREMENTS:
            raise TypeError(f"measurement kind {kind!r} registered twice")
        MEASUREMENTS[kind] = fn
        return fn
    return deco


def _cross(a: NDArray, b: NDArray) -> NDArray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _aux_scalar(f: InsFilter, name: str) -> float:
    """The estimate of a one-state auxiliary block, 0 when the layout does not carry it."""
    return float(f.aux[name][0]) if name in f.layout else 0.0


def _lever_arm(f: InsFilter, lever_arm_b: ArrayLike | None) -> NDArray:
    """The GNSS antenna lever arm (3,) m: the ``la`` estimate when the filter carries it, else the one given."""
    if "la" in f.layout:
        return f.aux["la"]
    return np.zeros(3) if lever_arm_b is None else np.asarray(lever_arm_b, float)


def omega_nb_b(f: InsFilter, now: bool = False) -> NDArray:
    """Body rate relative to [n] (3,) rad/s: the filter's mean ``omega_ib_b`` over the last
    covariance interval (``now``: its ``omega_ib_b_now``, the rate at the filter time) minus the nominal
    ``C_bn (omega_ie_n + omega_en_n)``."""
    sd = f.sd
    lat, h, v = sd.lat_rad, sd.h_m, sd.v_n
    R_N, R_E = radii_s(lat)
    w_in = OMEGA_IE * np.array([math.cos(lat), 0.0, math.sin(lat)]) + np.array(
        [-v[1] / (R_E + h), v[0] / (R_N + h), -v[1] * math.tan(lat) / (R_E + h)])
    return (f.omega_ib_b_now if now else f.omega_ib_b) - sd.C_nb.T @ w_in


def _body_velocity(f: InsFilter, lever_arm_b: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
    """Predicted velocity at a body site, body axes (3,) m/s, and its Jacobians wrt vel and att."""
    C = f.sd.C_nb
    v = f.sd.v_n
    vb = C.T @ v + _cross(omega_nb_b(f), lever_arm_b)
    return vb, C.T, -C.T @ skew(v)


def _azimuth(d_n: NDArray) -> tuple[float, NDArray]:
    """Azimuth of a vector (clockwise from North, rad) and its gradient (3,)."""
    rho2 = d_n[0] ** 2 + d_n[1] ** 2
    return math.atan2(-d_n[1], d_n[0]), np.array([d_n[1] / rho2, -d_n[0] / rho2, 0.0])


# --------------------------------------------------------------------------- the builders


@_measurement("gnss-position")
def gnss_position(f: InsFilter, t_s: float, lat_rad: float, lon_rad: float, h_m: float, sigma_h_m: float,
                  sigma_v_m: float, lever_arm_b: ArrayLike | None = None, white_fraction: float = 1.0) -> Measurement:
    """GNSS antenna position fix.

    ``z = [d_N, d_W, d_U] + C_nb la + v_n (t_s - t_filter) (+ gp)``: the nominal position minus the
    fix (m, NWU), the antenna lever arm ``la`` (3,) m (the ``la`` estimate when carried), and the
    time from the filter's epoch to the fix.  ``sigma_h_m``, ``sigma_v_m``: one-sigma per axis (m).
    With the ``gp`` states the predicted fix includes the estimated Gauss-Markov error (carried to
    ``t_s``) and only ``white_fraction`` of the variance is white measurement noise.
    """
    L = f.layout
    sd = f.sd
    lat, lon, h, C = sd.lat_rad, sd.lon_rad, sd.h_m, sd.C_nb
    la = _lever_arm(f, lever_arm_b)
    R_N, R_E = radii_s(lat)
    dt = t_s - f.t_s
    Cl = C @ la
    d = np.array([(lat - lat_rad) * (R_N + h), -(lon - lon_rad) * (R_E + h) * math.cos(lat), h - h_m])
    z = d + Cl + sd.v_n * dt
    H = np.zeros((3, f.n))
    H[:, L["pos"]] = np.eye(3)
    if "gp" in L:
        z = z + f.markov_mean("gp", t_s)
        H[:, L["gp"]] = np.eye(3)
    H[:, L["att"]] = skew(Cl)
    if "la" in L:
        H[:, L["la"]] = C
    R = np.diag([max(sigma_h_m, 1e-4) ** 2] * 2 + [max(sigma_v_m, 1e-4) ** 2]) \
        * (max(white_fraction, 0.01) if "gp" in L else 1.0)
    return Measurement("gnss-position", z, H, R)


@_measurement("gnss-velocity")
def gnss_velocity(f: InsFilter, t_s: float, v_n: ArrayLike, sigma_mps: float,
                  lever_arm_b: ArrayLike | None = None, rate_now: bool = False) -> Measurement:
    """GNSS antenna velocity (3,) m/s NWU, one-sigma ``sigma_mps`` per axis:
    ``z = v_n + C_nb (omega_nb_b x la) - v_measured``.

    ``rate_now``: the body rate at the fix (the filter's ``omega_ib_b_now``) rather than the mean over the
    last covariance interval, which lags by half of it.  On a rolling hull the lag's error
    ``-(d omega / dt) x la dt / 2`` goes with the pitch and roll accelerations; where pitch and roll are
    coherent (oblique seas) its fore-aft part correlates with the mast's athwartships swing, the filter's
    heading information, and reads as a heading bias of the side the waves come from (the workboat, SS3,
    waves 60 deg on the bow, 100 Hz, RTK: +0.020 deg over 20 draws at a 0.027 deg sigma; +0.005 deg at 200 Hz)."""
    L = f.layout
    C = f.sd.C_nb
    la = _lever_arm(f, lever_arm_b)
    w = omega_nb_b(f, now=rate_now)
    u = C @ _cross(w, la)
    z = f.sd.v_n + u - np.asarray(v_n, float)
    H = np.zeros((3, f.n))
    H[:, L["vel"]] = np.eye(3)
    H[:, L["att"]] = skew(u)
    if "la" in L:
        H[:, L["la"]] = C @ skew(w)
    return Measurement("gnss-velocity", z, H, np.eye(3) * max(sigma_mps, 1e-4) ** 2)


@_measurement("zupt")
def zero_velocity(f: InsFilter, sigma_mps: float, v_ref_n: ArrayLike | None = None) -> Measurement:
    """Zero-velocity update (the vehicle is static): ``z = v_n - v_ref_n``, one-sigma ``sigma_mps`` per axis
    (at least :data:`ZUPT_SIGMA_FLOOR_MPS`).

    ``v_ref_n`` (3,) m/s NWU: the velocity over ground of a vehicle still *relative to a medium that moves*
    (a floating vehicle drifting with a declared current), default zero."""
    H = np.zeros((3, f.n))
    H[:, f.layout["vel"]] = np.eye(3)
    z = f.sd.v_n.copy() if v_ref_n is None else f.sd.v_n - np.asarray(v_ref_n, float)
    return Measurement("zupt", z, H, np.eye(3) * max(sigma_mps, ZUPT_SIGMA_FLOOR_MPS) ** 2)


def transport_rate_n(lat_rad: float, h_m: float, v_n: ArrayLike) -> NDArray:
    """Transport rate ``omega_en_n`` (3,) rad/s of a velocity ``v_n`` (3,) m/s NWU at latitude ``lat_rad``
    and height ``h_m`` (DESIGN.md): ``[-v_W / (R_E + h), v_N / (R_N + h), -v_W tan L / (R_E + h)]``."""
    v = np.asarray(v_n, float)
    R_N, R_E = radii_s(lat_rad)
    return np.array([-v[1] / (R_E + h_m), v[0] / (R_N + h_m), -v[1] * math.tan(lat_rad) / (R_E + h_m)])


@_measurement("zaru")
def zero_rate(f: InsFilter, omega_ib_b: ArrayLike, var: ArrayLike, v_ref_n: ArrayLike | None = None) -> Measurement:
    """Zero angular rate (relative to the Earth) update from the mean raw gyro rate ``omega_ib_b``
    (3,) rad/s of a static window.

    ``z = (w_meas - bg)/(1 + sg) - C^T w_in = -dbg + C^T [w_in x] psi - diag(C^T w_in) dsg + noise``, variance
    ``var`` (3,) (rad/s)^2, at least :data:`ZARU_SIGMA_FLOOR_RPS` squared; ``w_in = w_ie`` for a vehicle still on the
    Earth, ``w_ie + w_en(v_ref_n)`` for one carried at ``v_ref_n`` (3,) m/s NWU (a declared drift): its
    navigation frame turns at the transport rate, which a zero-rate update about the Earth rate alone reads
    as a gyro bias, the heading error of Eq. 18-21 (``v_N / (R Omega cos L)``).
    """
    L = f.layout
    C = f.sd.C_nb
    lat = f.sd.lat_rad
    w_in = OMEGA_IE * np.array([math.cos(lat), 0.0, math.sin(lat)])
    if v_ref_n is not None:
        w_in = w_in + transport_rate_n(lat, f.sd.h_m, v_ref_n)
    w = (np.asarray(omega_ib_b, float) - f.bg) / (1.0 + f.sg)
    w_ref = C.T @ w_in
    z = w - w_ref
    H = np.zeros((3, f.n))
    H[:, L["bg"]] = -np.eye(3)
    H[:, L["att"]] = C.T @ skew(w_in)
    if "sg" in L:
        # a scale-factor error scales the true rate, which the update's premise says is w_ref: the measured w
        # would put the window's noise in H as well as in z, and the product's mean, noise^2 / S, walks the scale
        # factor one way at every still window (population seed 23 member 287: a consumer gyro's z scale
        # factor from 1.7 to 2.9 % in 100 s of standing still, its heading dragged 1.7 deg by the correlation
        # its 270 deg rotation had built, 4 sigma off)
        H[:, L["sg"]] = -np.diag(w_ref)
    return Measurement("zaru", z, H, np.diag(np.maximum(np.asarray(var, float), ZARU_SIGMA_FLOOR_RPS**2)))


@_measurement("still-vertical-rate")
def vertical_rate(f: InsFilter, omega_ib_b: ArrayLike, var: float, up_b: ArrayLike, lat_rad: float) -> Measurement:
    """The heading-free part of a zero-rate update: the mean raw gyro rate ``omega_ib_b`` (3,) rad/s
    of a still period along its vertical ``up_b`` (3,) (unit, body axes) is the vertical gyro bias
    plus ``Omega sin L`` at latitude ``lat_rad``, whatever the heading.  Variance ``var`` (rad/s)^2
    (at least :data:`ZARU_SIGMA_FLOOR_RPS` squared).

    ``z = up_b . (w_meas - bg)/(1 + sg) - Omega sin L = -up_b . dbg (- up_b . diag(Omega sin L up_b) dsg)``.
    """
    L = f.layout
    u = np.asarray(up_b, float)
    w = (np.asarray(omega_ib_b, float) - f.bg) / (1.0 + f.sg)
    z = float(u @ w) - OMEGA_IE * math.sin(lat_rad)
    H = np.zeros((1, f.n))
    H[0, L["bg"]] = -u
    if "sg" in L:
        # the true rate's known part, not the measured w (whose noise would bias the update: :func:`zero_rate`)
        H[0, L["sg"]] = -u * (OMEGA_IE * math.sin(lat_rad) * u)
    return Measurement("still-vertical-rate", np.array([z]), H, np.array([[max(var, ZARU_SIGMA_FLOOR_RPS**2)]]))


@_measurement("odometer")
def odometer(f: InsFilter, speed_mps: float, sigma_mps: float, lever_arm_b: ArrayLike) -> Measurement:
    """Odometer forward speed (m/s, one-sigma ``sigma_mps``): ``(1 + ko) (1 + ks f_F) v_F`` at the odometer
    site ``lever_arm_b`` (3,) m.

    With the ``ks`` state, the driven wheels' longitudinal slip: a tyre transmits a longitudinal force
    only by slipping, ``kappa = F_x / C_kappa`` at small slip (Pacejka, *Tyre and Vehicle Dynamics*, 2nd
    ed. 2006, sec. 1.2-1.3: the longitudinal slip stiffness ``C_kappa``), and the force the driven axle
    transmits is the car's mass times its forward specific force ``f_F`` (the accelerometer's: the road's
    grade and the acceleration alike), so the wheel reads ``(1 + ks f_F)`` times the ground speed
    (``f_F``: the filter's compensated mean specific force of the last covariance interval, body
    forward).  On the simulated car (``tests/estimator/test_vehicle_frame.py``) the rear wheels read
    0.29 % fast at 2.5 m/s^2 against 0.10 % at 0.4 m/s^2."""
    L = f.layout
    vb, Hv, Ha = _body_velocity(f, lever_arm_b)
    ko = _aux_scalar(f, "ko")
    slip = 1.0
    if "ks" in L:
        fx = float(f.f_b[0])
        slip = 1.0 + float(f.aux["ks"][0]) * fx
    z = (1.0 + ko) * slip * vb[0] - speed_mps
    H = np.zeros((1, f.n))
    H[0, L["vel"]] = slip * Hv[0]   # (1 + ko) left out (REL of tests/estimator/test_measurements.py)
    H[0, L["att"]] = slip * Ha[0]
    if "ko" in L:
        H[0, L["ko"]] = slip * vb[0]
    if "ks" in L:
        H[0, L["ks"]] = (1.0 + ko) * vb[0] * fx
    return Measurement("odometer", np.array([z]), H, np.array([[sigma_mps**2]]))


@_measurement("nhc")
def nonholonomic(f: InsFilter, sigma_mps: float, lever_arm_b: ArrayLike,
                 sigma_vertical_mps: float | None = None) -> Measurement:
    """Car non-holonomic constraint: no lateral (one-sigma ``sigma_mps``) or vertical
    (``sigma_vertical_mps``, default ``max(sigma_mps, 0.05)``: suspension motion) velocity at
    the site ``lever_arm_b`` (3,) m (the rear axle), in the road's frame.

    Without the ``vp`` states the road's frame is the body's.  With them, the body is pitched nose-up
    by ``eps = vp0 + vp1 f_F`` relative to the road (``f_F`` the forward specific force, as in
    :func:`odometer`), so the road-frame vertical velocity is ``v_U + v_F eps`` (body components):
    the IMU's mounting and the chassis rake (``vp0``), and the suspension's pitch under the
    longitudinal load transfer ``m f_F h / L`` (Gillespie, *Fundamentals of Vehicle Dynamics*, SAE 1992,
    ch. 2 "Load transfer" and ch. 9 "Anti-pitch": a linear pitch gradient, ``vp1``; climbing a grade
    and accelerating alike load the rear axle).  The simulated car pitches 2.7 deg per g of ``f_F``
    (``tests/estimator/test_vehicle_frame.py``): 0.14 deg on a 3 deg grade, 0.8 deg accelerating at 0.3 g,
    which a body-frame constraint reads as a pitch error.

    With the ``vy`` state, the lateral row likewise: the axle's tyres carry the cornering force by a slip
    angle ``alpha = vy f_L`` (``f_L`` the lateral specific force; the axle's cornering compliance, Gillespie
    1992, ch. 6), so the axle slides outward at ``v_L = -v_F alpha`` and the road-frame prediction is
    ``v_L + v_F vy f_L``.  The simulated car's rear axle slides 20 mm/s outward in a 15 deg/s turn at 9.5 m/s
    (0.12 deg at 2.5 m/s^2: population seed 1 member 229, whose ideal IMU read it as a 0.039 deg heading
    error at a 0.0099 deg sigma)."""
    L = f.layout
    vb, Hv, Ha = _body_velocity(f, lever_arm_b)
    H = np.zeros((2, f.n))
    H[:, L["vel"]] = Hv[1:]
    H[:, L["att"]] = Ha[1:]
    z = vb[1:].copy()
    if "vp" in L:
        fx = float(f.f_b[0])
        vp = f.aux["vp"]
        eps = float(vp[0]) + float(vp[1]) * fx
        z[1] += vb[0] * eps
        H[1, L["vel"]] += eps * Hv[0]
        H[1, L["att"]] += eps * Ha[0]
        H[1, L["vp"]] = [vb[0], vb[0] * fx]
    if "vy" in L:
        fl = float(f.f_b[1])
        alpha = float(f.aux["vy"][0]) * fl
        z[0] += vb[0] * alpha
        H[0, L["vel"]] += alpha * Hv[0]
        H[0, L["att"]] += alpha * Ha[0]
        H[0, L["vy"]] = vb[0] * fl
    sv = max(sigma_mps, 0.05) if sigma_vertical_mps is None else sigma_vertical_mps
    return Measurement("nhc", z, H, np.diag([sigma_mps**2, sv**2]))


@_measurement("dvl")
def body_velocity(f: InsFilter, v_b: ArrayLike, sigma_mps: float, lever_arm_b: ArrayLike) -> Measurement:
    """Three-axis velocity over ground at a body site ``lever_arm_b`` (3,) m, body axes (3,) m/s
    (a DVL), one-sigma ``sigma_mps`` per axis."""
    L = f.layout
    vb, Hv, Ha = _body_velocity(f, lever_arm_b)
    H = np.zeros((3, f.n))
    H[:, L["vel"]] = Hv
    H[:, L["att"]] = Ha
    return Measurement("dvl", vb - np.asarray(v_b, float), H, np.eye(3) * sigma_mps**2)


@_measurement("dual-antenna")
def baseline_heading(f: InsFilter, heading_rad: float, sigma_rad: float, baseline_b: ArrayLike) -> Measurement:
    """Dual-antenna baseline heading (Eq. 43-44), rad clockwise from North, one-sigma ``sigma_rad``:
    ``z = az(C_nb Rz(-mnt) b_b) - heading`` with the baseline ``b_b`` (3,) m, body axes."""
    L = f.layout
    C = f.sd.C_nb
    mnt = _aux_scalar(f, "mnt")
    c, s = math.cos(mnt), math.sin(mnt)
    Rm = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # Rz(-mnt)
    d = C @ Rm @ np.asarray(baseline_b, float)
    az, J = _azimuth(d)
    z = (az - heading_rad + math.pi) % (2.0 * math.pi) - math.pi
    H = np.zeros((1, f.n))
    H[0, L["att"]] = J @ skew(d)
    if "mnt" in L:
        H[0, L["mnt"]] = 1.0
    return Measurement("dual-antenna", np.array([z]), H, np.array([[sigma_rad**2]]))


@_measurement("magnetometer")
def magnetic_azimuth(f: InsFilter, m_b: ArrayLike, declination_rad: float, sigma_rad: float) -> Measurement:
    """Magnetometer: azimuth of the measured field ``m_b`` (3,) (any unit, body axes) in the
    estimated [n] minus the model declination (rad).

    ``z = az(C_nb m_b) - D - mb``; ``mb`` (a state) carries the sensor bias, disturbances and
    declination error the INS assumes (Eq. 41-42); ``sigma_rad`` is the white part (rad).
    """
    L = f.layout
    u = f.sd.C_nb @ np.asarray(m_b, float)
    az, J = _azimuth(u)
    z = (az - declination_rad - _aux_scalar(f, "mb") + math.pi) % (2.0 * math.pi) - math.pi
    H = np.zeros((1, f.n))
    H[0, L["att"]] = J @ skew(u)
    if "mb" in L:
        H[0, L["mb"]] = -1.0
    return Measurement("magnetometer", np.array([z]), H, np.array([[sigma_rad**2]]))
