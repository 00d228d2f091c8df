"""The level at an instant, not the stretch's mean (``LevelTurn``): closed forms for a rocking body.

A body rocking ``theta_x(t) = A sin(w t + phi)`` about its x axis, with a gyro bias ``b`` that the trend must take
out (it is no rotation), averages to its mean level over a stretch; the level at ``t*`` is off that mean by
``A sin(w t* + phi)`` about x.  Population seed 1 member 141 (a boat in sea state 1, strategic IMU) started its GNSS
track start's strapdown from the mean level of a 0.5 s stretch, 0.46 deg off in roll at a 0.05 deg sigma.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from alignlab.estimator.alignment.motion import LevelTurn

RATE = 100.0


def _feed(lt: LevelTurn, theta, T: float, window_s: float = 0.5, block_s: float = 1.0, keep=lambda t0, t1: True):
    t = np.arange(1, int(round(T * RATE)) + 1) / RATE
    th = np.stack([theta(x) for x in np.concatenate([[0.0], t])])
    dth = np.diff(th, axis=0)
    nb = int(round(block_s * RATE))
    nw = int(round(window_s * RATE))
    w0 = 0.0
    for k in range(0, len(t), nb):
        lt.add_block(t[k:k + nb], dth[k:k + nb])
        while w0 + window_s <= t[min(k + nb, len(t)) - 1] + 1e-9:
            lt.take(w0, w0 + window_s, keep(w0, w0 + window_s))
            w0 += window_s
    return t, th, nw


@pytest.mark.parametrize("phase", [0.3, 1.9, 4.0])
def test_a_rocking_body_is_turned_to_its_attitude_at_the_instant(phase):
    A, w, b = math.radians(0.7), 2 * math.pi / 3.1, np.array([2e-5, -1e-5, 3e-5])
    lt = LevelTurn(beta_max_rps=5e-5)

    def theta(t):
        return np.array([A * math.sin(w * t + phase), 0.0, 0.0]) + b * t

    _feed(lt, theta, 12.0)
    delta, s = lt.turn(lt.theta, 12.0)
    # the rocking's deviation from its mean over the stretch (the bias's trend taken out)
    tt = np.arange(1, 1201) / RATE
    expect = A * math.sin(w * 12.0 + phase) - A * np.mean(np.sin(w * tt + phase))
    # within what the sigma says is left (the fitted trend takes up to beta_max - |b| of the rocking's own slope
    # over the 6 s to the stretch's middle), and far closer than a sign error (2 A off) or no turn (A off)
    print(f"\nphase {phase}: turn {delta[0]:.3e}, expected {expect:.3e}, sigma {s:.2e} rad")
    assert abs(delta[0] - expect) < max(2.0 * s, 1e-6)
    assert 0.0 < s < 0.1 * A
    assert abs(delta[1]) < 1e-3 * A and abs(delta[2]) < 1e-3 * A
    # at the last block's start, 1 s earlier
    d0, s0 = lt.turn(lt.theta_before, 11.0)
    expect0 = A * math.sin(w * 11.0 + phase) - A * np.mean(np.sin(w * tt + phase))
    assert abs(d0[0] - expect0) < max(2.0 * s0, 1e-6)


def test_a_still_body_with_a_gyro_bias_has_no_turn():
    """The Earth rate and the bias are a trend, not a rotation: nothing to turn (within the ARW-free arithmetic)."""
    b = np.array([5e-5, -3e-5, 7e-5])
    lt = LevelTurn(beta_max_rps=3e-4)
    _feed(lt, lambda t: b * t, 10.0)
    delta, s = lt.turn(lt.theta, 10.0)
    assert np.abs(delta).max() < 1e-12
    assert s < 1e-12


def test_only_the_kept_windows_make_the_mean():
    """Windows not kept (the vehicle moved) are consumed but not averaged: the mean is that of the kept ones."""
    A, w = math.radians(1.0), 2 * math.pi / 4.0
    lt = LevelTurn(beta_max_rps=0.0)   # no trend allowed: the turn is theta(t*) - mean(theta)

    def theta(t):
        return np.array([0.0, A * math.sin(w * t), 0.0])

    _feed(lt, theta, 8.0, keep=lambda t0, t1: t1 <= 2.0 + 1e-9)   # only the first 2 s
    delta, _ = lt.turn(lt.theta, 8.0)
    tt = np.arange(1, 201) / RATE
    assert delta[1] == pytest.approx(A * math.sin(w * 8.0) - A * np.mean(np.sin(w * tt)), rel=1e-9)
