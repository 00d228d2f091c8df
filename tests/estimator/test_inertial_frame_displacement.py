"""inertial-frame: a displacement of the vehicle that the fit reads as Earth rotation enters the heading sigma
(issue #14).

The fit ``P_b0 = A P_n0 + u t`` takes the heading from the West column, whose regressor is the East drift of
gravity, ``-Omega cos L g t^3 / 6``: a displacement of the vehicle with a part of that shape is read as Earth
rotation.  A North displacement ``a t^3`` turns the West column by ``-6 a / (Omega cos L g)``: a heading error of
``+atan(6 a / (Omega cos L g))`` (the sign of Eq. 30's accelerometer drift, ``bdot_N = 6 a``), 1 deg for every 2.8 mm of
such a displacement over 12 s at 37.5 deg latitude.  The fit's own residual cannot see it (the displacement lies
in the fit's span).  What shows it is the motion the fit leaves: when its residual is a sizeable share of the
displacement of the heading's shape over the window (``RESIDUAL_SIGNAL_MAX``: a hovering quadrotor in 12 s, a
quadrotor flying off and stopping in 22 s), the part the fit absorbed may be as large: invalid.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from alignlab.envs.run.runner import Run
from alignlab.envs.scenario.schema import validate_scenario
from alignlab.envs.tools.population_sampler import population_member
from alignlab.estimator.alignment.coarse import InertialFrame
from alignlab.estimator.alignment.strategies import AlignmentContext, ImuErrorModel
from alignlab.models.earth import OMEGA_IE, earth_rate_n, normal_gravity
from alignlab.models.rotations import euler_to_dcm

LAT = math.radians(-37.5)
PSI = math.radians(217.0)


def _displaced(x_north_m: np.ndarray, rate: float) -> tuple[float, float, InertialFrame]:
    """Heading error and sigma (rad) of inertial-frame on an error-free IMU at rest but for a North displacement
    ``x_north_m`` (samples at ``k / rate``, k = 0 .. n + 1, starting at rest at its origin), fed in 1 s blocks.
    The displacement enters the velocity increments as its second difference (the Earth-rate coupling of a few
    centimetres is of second order)."""
    C = euler_to_dcm(0.0, 0.0, PSI)  # C_nb
    s = InertialFrame(AlignmentContext(LAT, 0.0, 0.0, rate, ImuErrorModel(0, 0, 0, 0, 0, 0)))
    x = np.asarray(x_north_m, float)
    n, dt = len(x) - 2, 1.0 / rate
    d2 = (x[2:] - 2.0 * x[1:-1] + x[:-2]) / dt
    f_b = C.T @ np.array([0.0, 0.0, float(normal_gravity(LAT, 0.0))])
    dv = np.tile(f_b * dt, (n, 1)) + np.outer(d2, C.T @ np.array([1.0, 0.0, 0.0]))
    da = np.tile(C.T @ earth_rate_n(LAT) * dt, (n, 1))
    t = np.arange(1, n + 1) * dt
    m = int(rate)
    for i in range(0, n, m):
        s.process(SimpleNamespace(t_s=t[i:i + m], dtheta_b=da[i:i + m], dv_b=dv[i:i + m]), {})
    e = s.estimate()
    return (e.heading_rad - PSI + math.pi) % (2.0 * math.pi) - math.pi, e.heading_sigma_rad, s


def test_cubic_displacement_is_read_as_heading():
    """The mechanism, in closed form: 12 s at 37.5S, a North displacement a t^3 (5.7 cm at the end, no rotation):
    the heading error is atan(6 a / (Omega cos L g)) = 18.6 deg (the West column turned by 6 a / (Omega cos L g);
    fails with the wrong sign or scale).  A displacement of exactly the fit's heading shape is invisible to the
    IMU (neither a residual nor a rotation shows it): the verdict can only come from the motion the fit leaves
    (below), never from this shape alone."""
    rate, T = 50.0, 12.0
    g = float(normal_gravity(LAT, 0.0))
    a = math.radians(20.0) * OMEGA_IE * math.cos(LAT) * g / 6.0
    t = (np.arange(int(T * rate) + 2) - 1) / rate
    err, _, _ = _displaced(a * np.clip(t, 0.0, None) ** 3, rate)
    assert err == pytest.approx(math.atan(6.0 * a / (OMEGA_IE * math.cos(LAT) * g)), rel=0.01)


def _hovering(rng: np.random.Generator, T: float, rate: float, x_rms_m: float) -> tuple[float, float, InertialFrame]:
    """Heading error and sigma (rad) of inertial-frame on an error-free IMU of a quadrotor holding its hover
    against gusts: a North wander ``x(t)`` of four random sinusoids (periods 2-8 s, RMS ``x_rms_m``), flown as a
    quadrotor flies it, by tilting its thrust (body z) towards North by ``atan(x'' / g)`` about West: the gyros see
    the tilt, the specific force stays along the body's z axis.  Fed in 1 s blocks."""
    g = float(normal_gravity(LAT, 0.0))
    n, dt = int(round(T * rate)), 1.0 / rate
    t = np.arange(n + 1) * dt
    w = 2.0 * math.pi / rng.uniform(2.0, 8.0, 4)
    amp = x_rms_m * math.sqrt(2.0 / 4.0) * rng.rayleigh(1.0, 4) / math.sqrt(2.0)
    ph = rng.uniform(0.0, 2.0 * math.pi, 4)
    acc = -(amp * w * w * np.sin(np.outer(t, w) + ph)).sum(axis=1)  # x''
    beta = np.arctan2(acc, g)
    C_psi = euler_to_dcm(0.0, 0.0, PSI)
    cb, sb = np.cos(beta), np.sin(beta)
    R = np.zeros((n + 1, 3, 3))  # about West (NWU y) by beta: z -> [sin beta, 0, cos beta]
    R[:, 0, 0], R[:, 0, 2], R[:, 1, 1], R[:, 2, 0], R[:, 2, 2] = cb, sb, 1.0, -sb, cb
    C_nb = R @ C_psi
    mid = 0.5 * (C_nb[1:] + C_nb[:-1])  # attitude at mid-sample (first order: the rates are ~0.1 deg/s)
    rate_n = np.outer(np.diff(beta) / dt, [0.0, 1.0, 0.0]) + earth_rate_n(LAT)
    da = np.einsum("kji,kj->ki", mid, rate_n) * dt
    fmag = np.hypot(g, 0.5 * (acc[1:] + acc[:-1]))
    dv = np.outer(fmag * dt, [0.0, 0.0, 1.0])
    s = InertialFrame(AlignmentContext(LAT, 0.0, 0.0, rate, ImuErrorModel(0, 0, 0, 0, 0, 0)))
    m = int(rate)
    for i in range(0, n, m):
        s.process(SimpleNamespace(t_s=t[1 + i:1 + i + m], dtheta_b=da[i:i + m], dv_b=dv[i:i + m]), {})
    e = s.verdict(s.estimate())
    return (e.heading_rad - PSI + math.pi) % (2.0 * math.pi) - math.pi, e.heading_sigma_rad, s


def test_hover_in_a_short_window_is_invalid_or_honest():
    """A quadrotor holding its hover against gusts for 12 s (a 5 cm RMS wander of 2-8 s periods, tilts of about 0.5 deg: population seed
    1's CI member 41, a navigation-grade IMU there, 67 deg off at 3.5 deg, valid), 16 draws on an error-free IMU:
    heading errors of 45-85 deg, which the residual's sandwich term put at 0.06-21 deg (it sees only the motion
    the fit's t, t^2 and t^3 shapes leave: 5 of the 16 draws were valid 3.5-15 sigma off before).  Each draw is invalid, its
    warning naming the residual's share of the heading's signal, or within 3 sigma; draw 0 tilts within the
    rotation allowance (0.51 deg), where the residual was not even computed (45 deg off at 0.06 deg)."""
    rng = np.random.default_rng(5)
    errs, invalid = [], 0
    for _ in range(16):
        err, sig, s = _hovering(rng, 12.0, 50.0, 0.05)
        errs.append(abs(math.degrees(err)))
        if s.valid:
            assert abs(err) < 3.0 * sig, (math.degrees(err), math.degrees(sig), s.notes)
        else:
            invalid += 1
            assert any("heading shape moves" in m for m, _ in s.notes.values()), s.notes
    assert max(errs) > 10.0, errs  # the case is the one of member 41: the hover spoils the heading
    assert invalid >= 15, (invalid, errs)


@pytest.mark.slow
@pytest.mark.parametrize("k", [41, 81])
def test_ci_population_quadrotor_is_invalid(k):
    """The CI population (seed 1, runs of 10-30 s): member 41, a quadrotor hovering against gusts for 12 s,
    navigation IMU, 67 deg off at 3.5 deg; member 81, a quadrotor flying off at 3.5 m/s and stopping in 22 s,
    tactical IMU, 125 deg off at 8.5 deg; both valid before.  Their residuals are 0.2 and 0.5 of the heading's
    signal: invalid, the warning says so."""
    f = Run(validate_scenario(population_member(1, k, (10.0, 30.0)).scenario)).run()["final"]
    assert f["valid"] is False, f
    assert any("heading shape moves" in w for w in f["warnings"]), f["warnings"]
