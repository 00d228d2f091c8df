"""A static level is the mean attitude of its window; the truth is the attitude at its end (issue #14).

Closed forms on synthetic error-free increments of a body that rolls about its forward axis while it stands
still (no Earth rate: an ideal IMU's mean rate is removed by the monitor anyway):

* a slow rocking ``phi(t) = A sin(w t)`` (a drifting hull): the level at the end is anywhere in ``+-A``; the
  sway the gyros measure is its RMS, ``A / sqrt(2)``;
* a vibration locked to the 1 s blocks (an engine at 25 Hz): every block ends at the same phase, so the mean
  level is off the end's by ``A sin(phase)`` in every window, a steady error the block-end sway cannot see;
  :attr:`Motion.end_phase_rad` is that offset;
* the same roll with a heave in phase, ``a_up = C sin(w t)``: the body's lateral axis reads
  ``g sin(phi) + a_up sin(phi)``, whose mean ``A C / 2`` is no tilt (sculling); what a levelling that turns its
  mean vertical to the end's attitude is left with, :attr:`Motion.sculling_rad`, is ``A C / (2 g)``.

Population seed 1: members 396, 741 (a drifting boat, navigation grade: roll 0.03-0.09 deg off at 0.004 deg),
1496 (an ideal IMU in an idling car: 0.00185 deg at 3e-6 deg) and 1010 (1.6e-5 deg at 5e-10 deg).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from alignlab.estimator.alignment.coarse import Level
from alignlab.estimator.alignment.motion import LEVEL_RESOLUTION_RAD, MotionMonitor
from alignlab.estimator.alignment.strategies import AlignmentContext, ImuErrorModel

RATE = 200.0
G = 9.80665
SUB = 40  # substeps per IMU interval for the specific-force integral


def _blocks(duration_s: float, A: float, freq_hz: float, phase: float = 0.0, heave: float = 0.0,
            arw: float = 0.0, seed: int = 0):
    """1 s blocks of increments of ``phi(t) = A sin(2 pi f t + phase)`` about body x, with an upward
    acceleration ``heave sin(2 pi f t + phase)``; white gyro noise ``arw`` (rad/sqrt(s)) if given."""
    w = 2.0 * math.pi * freq_hz
    n = int(round(duration_s * RATE))
    t = np.arange(1, n + 1) / RATE
    h = 1.0 / (RATE * SUB)
    ts = (np.arange(n * SUB) + 0.5) * h
    phi = A * np.sin(w * ts + phase)
    up = G + heave * np.sin(w * ts + phase)
    f = np.stack([np.zeros_like(ts), up * np.sin(phi), up * np.cos(phi)], axis=1)
    dv = f.reshape(n, SUB, 3).sum(axis=1) * h
    ph = A * np.sin(w * np.concatenate(([0.0], t)) + phase)
    dth = np.zeros((n, 3))
    dth[:, 0] = np.diff(ph)
    if arw:
        dth += np.random.default_rng(seed).normal(0.0, arw / math.sqrt(RATE), (n, 3))
    k = int(RATE)
    return [SimpleNamespace(t_s=t[i:i + k], dtheta_b=dth[i:i + k], dv_b=dv[i:i + k]) for i in range(0, n, k)], \
        A * math.sin(w * duration_s + phase)


def _ctx(arw: float = 0.0) -> AlignmentContext:
    return AlignmentContext(math.radians(45.0), 0.0, 0.0, RATE, ImuErrorModel(0, 0, arw, 0, 0, 0))


def _motion(blocks, ctx=None):
    m = MotionMonitor(ctx or _ctx())
    for b in blocks:
        m.add(b, {})
    return m.motion()


def test_a_rocking_body_s_sway_is_its_rms():
    A = math.radians(0.2)
    mo = _motion(_blocks(60.0, A, 0.23)[0])
    assert mo.sway_rad[0] == pytest.approx(A / math.sqrt(2.0), rel=0.1)
    assert mo.sway_rad[1] < 1e-3 * A


def test_gyro_noise_alone_is_no_sway():
    arw = math.radians(0.1) / 60.0  # 0.1 deg/sqrt(h), an industrial gyro
    for seed in range(4):
        mo = _motion(_blocks(60.0, 0.0, 1.0, arw=arw, seed=seed)[0], _ctx(arw))
        assert mo.sway_rad == (0.0, 0.0), seed


def test_a_vibration_locked_to_the_blocks_leaves_the_end_phase_in_the_level():
    """25 Hz, 1e-4 rad, phase 1 rad: the level strategy's roll is off by A sin(1) = 8.4e-5 rad, and its sigma
    says so (without the end-phase term the sigma is the resolution floor, 5e-7 rad: 160 sigma)."""
    A = 1e-4
    blocks, phi_end = _blocks(40.0, A, 25.0, phase=1.0)
    mo = _motion(blocks)
    assert max(mo.sway_rad) < 1e-9 * A  # every block ends at the same phase
    assert mo.end_phase_rad[0] == pytest.approx(A * math.sin(1.0), rel=0.02)
    assert mo.end_phase_rad[1] < 1e-3 * A
    s = Level(_ctx())
    for b in blocks:
        s.process(b, {})
    est = s.estimate()
    err = est.roll_rad - phi_end
    assert err == pytest.approx(-A * math.sin(1.0), rel=0.02)  # the mean level, 0, against the end's
    assert 0.9 < abs(err) / est.roll_sigma_rad <= 1.0 + 1e-9
    assert est.pitch_sigma_rad == pytest.approx(LEVEL_RESOLUTION_RAD, rel=0.05)  # with the VRW floor
    assert "vibration" in s.notes


def test_roll_with_heave_in_phase_is_sculling():
    """phi = A sin(w t), a_up = C sin(w t), phase 0 (every block ends level): the end-phase is the sculling
    alone, A C / (2 g), and the correlation part holds all of it.  Sampled 8 times a cycle, the increments see
    it through the sample's mean of the heave, ``sinc(w dt / 2)``, and the angle at a sample's middle taken as
    the mean of its ends, ``cos(w dt / 2)``: 0.900 of it at 25 Hz and 200 Hz."""
    A, C = 2e-4, 3.0
    x = 2.0 * math.pi * 25.0 / RATE / 2.0
    expected = A * C / (2.0 * G) * math.cos(x) * math.sin(x) / x
    mo = _motion(_blocks(30.0, A, 25.0, heave=C)[0])
    assert mo.sculling_rad[0] == pytest.approx(expected, rel=0.01)
    assert mo.end_phase_rad[0] == pytest.approx(expected, rel=0.01)
    assert mo.sculling_rad[1] < 1e-3 * expected


def _profile_blocks(duration_s: float, phi, acc):
    """1 s blocks of a body rolling by ``phi(t)`` (rad) about body x while it accelerates forward by ``acc(t)``
    (m/s^2, along body x, which the roll leaves horizontal)."""
    n = int(round(duration_s * RATE))
    t = np.arange(1, n + 1) / RATE
    h = 1.0 / (RATE * SUB)
    ts = (np.arange(n * SUB) + 0.5) * h
    p = phi(ts)
    f = np.stack([acc(ts), G * np.sin(p), G * np.cos(p)], axis=1)
    dv = f.reshape(n, SUB, 3).sum(axis=1) * h
    dth = np.zeros((n, 3))
    dth[:, 0] = np.diff(phi(np.concatenate(([0.0], t))))
    k = int(RATE)
    return [SimpleNamespace(t_s=t[i:i + k], dtheta_b=dth[i:i + k], dv_b=dv[i:i + k]) for i in range(0, n, k)]


def test_a_vehicle_that_drives_off_and_stops_is_not_static():
    """0.5 m/s^2 for 4 s, 2 m/s for 30 s, -0.5 m/s^2 for 4 s, within a 60 s window and no aid: the
    accelerometers integrate 2 m/s, and a gyrocompass says the vehicle moved (population seed 1 members 415 and
    1524: a boat and a car that drove off and stopped, heading 20 deg and 4.6 deg off, valid)."""
    from alignlab.estimator.alignment.coarse import Gyrocompass

    def acc(t):
        return np.where((t > 10) & (t < 14), 0.5, 0.0) + np.where((t > 44) & (t < 48), -0.5, 0.0)

    blocks = _profile_blocks(60.0, lambda t: 0.0 * t, acc)
    mo = _motion(blocks)
    assert mo.inertial_speed_mps == pytest.approx(2.0, rel=0.05)
    for b in blocks:  # a horizontal Earth rate for the gyrocompass to find North by (the monitor removes it)
        b.dtheta_b = b.dtheta_b + np.array([0.0, 5e-5, -5e-5]) / RATE
    s = Gyrocompass(_ctx())
    for b in blocks:
        s.process(b, {})
    s.estimate()
    assert not s.valid and "speed" in s.notes and "accelerometers" in s.notes["speed"][0]


def test_a_slow_tilt_is_no_speed():
    """A body that settles by 1 deg over 60 s reads g sin(phi) on its lateral axis, which integrates to 2-3 m/s
    over the window unless the gyros' tilt is taken out (``-r x f``): what is left is under 1 cm/s (a sign
    error would double it)."""
    blocks = _profile_blocks(60.0, lambda t: math.radians(1.0) * t / 60.0, lambda t: 0.0 * t)
    assert _motion(blocks).inertial_speed_mps < 0.01


def test_a_slow_rocking_is_no_speed():
    """2 deg at 0.05 Hz: g A / w = 1.1 m/s of apparent speed in the lateral specific force unless the gyros'
    tilt is taken out; with it, 0.1 m/s (the part of three periods that the window's linear trend takes for the
    Earth rate is not taken out), a fifth of the speed that invalidates; the tilt added instead of taken out,
    6.7 m/s."""
    A, w = math.radians(2.0), 2.0 * math.pi * 0.05
    blocks = _profile_blocks(60.0, lambda t: A * np.sin(w * t), lambda t: 0.0 * t)
    assert _motion(blocks).inertial_speed_mps < 0.15


def test_a_yawing_body_s_magnetometer_heading_is_the_end_s():
    """A body yawing 3 deg at 0.1 Hz, level, in a field of 50 uT dipping 70 deg: the mean field in body axes is
    that of the mean heading; turned to the end's attitude by the gyros (their chord rate for the Earth rate),
    half the yaw's change over the window is left, and the heading sigma says so (taken as it is, the whole
    offset: population seed 1 member 1788, 6 deg at a sigma of 0.9 deg)."""
    from alignlab.estimator.alignment.heading import MagnetometerHeading
    from alignlab.models.earth import earth_rate_n
    from alignlab.models.rotations import euler_to_dcm

    amp, w, T = math.radians(3.0), 2.0 * math.pi * 0.1, 42.5
    n = int(round(T * RATE))
    t = np.arange(n + 1) / RATE
    psi = math.radians(30.0) + amp * np.sin(w * t)
    c, sn = np.cos(psi), np.sin(psi)
    C = np.zeros((n + 1, 3, 3))      # C_nb of heading psi (clockwise from North, NWU): euler_to_dcm(0, 0, psi)
    C[:, 0, 0], C[:, 0, 1], C[:, 1, 0], C[:, 1, 1], C[:, 2, 2] = c, sn, -sn, c, 1.0
    assert np.allclose(C[7], euler_to_dcm(0.0, 0.0, float(psi[7])))
    w_ie = earth_rate_n(math.radians(45.0))
    dth = np.zeros((n, 3))
    dth[:, 2] = -np.diff(psi)                                    # the yaw (heading clockwise, body z up)
    dth += np.einsum("kji,j->ki", C[:-1], w_ie) / RATE           # and the Earth rate an ideal gyro reads
    dv = np.tile([0.0, 0.0, G / RATE], (n, 1))
    inc = math.radians(70.0)
    m_n = 50000.0 * np.array([math.cos(inc), 0.0, -math.sin(inc)])   # North and down (NWU)
    s = MagnetometerHeading(_ctx())
    k = int(RATE)
    for i in range(0, n, k):
        j = min(i + k, n)
        mag = SimpleNamespace(t_s=t[i + 1:j + 1], m_b_nt=np.einsum("kji,j->ki", C[i + 1:j + 1], m_n),
                              declination_rad=0.0, declination_sigma_rad=0.0, inclination_rad=inc,
                              field_horizontal_nt=50000.0 * math.cos(inc), error_sigma_nt=0.0, noise_nt=0.0)
        s.process(SimpleNamespace(t_s=t[i + 1:j + 1], dtheta_b=dth[i:j], dv_b=dv[i:j]), {"magnetometer": mag})
    est = s.estimate()
    err = (est.heading_rad - psi[-1] + math.pi) % (2.0 * math.pi) - math.pi
    off = psi[-1] - math.radians(30.0)
    assert abs(off) > math.radians(2.5)  # the window ends far from the mean heading
    # the turn with the gyros' chord rate leaves half the yaw's change over the window (it starts at the mean)
    assert err == pytest.approx(-0.5 * off, abs=math.radians(0.05))
    # and the sigma counts it: the yaw's RMS (3 / sqrt(2) deg) over sqrt(2)
    assert est.heading_sigma_rad == pytest.approx(0.5 * amp, rel=0.05)
    assert abs(err) < 2.0 * est.heading_sigma_rad
