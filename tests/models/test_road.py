"""Road roughness (issue 15): the left and right wheel tracks of an isotropic ISO 8608 road, enveloped by
the tyre. The coherence is checked against the isotropic model's integrals done here numerically, the
generated tracks against both the coherence and the ISO 8608 PSD."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, signal

from alignlab.models.vehicles.car import (
    ISO8608_GD_M3,
    ROAD_DS_M,
    ROAD_TRACK_M,
    TYRE_CONTACT_M,
    Car,
    road_coherence,
    road_profile,
)
from alignlab.models.vehicles.manoeuvres import parse_manoeuvres


@pytest.mark.parametrize("nu", [0.02, 0.1, 0.3, 1.0])
def test_coherence_is_the_isotropic_cross_spectrum_over_the_track_spectrum(nu):
    """rho(nu) = int S(nu, m) cos(2 pi m b) dm / int S(nu, m) dm with S(k) ~ |k|^-3 (the isotropic surface
    whose tracks have the ISO slope nu^-2), integrated by quadrature."""
    b = ROAD_TRACK_M
    den = integrate.quad(lambda m: (nu * nu + m * m) ** -1.5, -np.inf, np.inf)[0]
    num = 2.0 * integrate.quad(lambda m: (nu * nu + m * m) ** -1.5, 0.0, np.inf, weight="cos", wvar=2 * math.pi * b)[0]
    assert den == pytest.approx(2.0 / nu**2, rel=1e-9)                      # the track PSD's nu^-2 slope
    assert road_coherence(np.array([nu]))[0] == pytest.approx(num / den, rel=1e-6)


def test_the_track_is_the_models():
    car = Car(parse_manoeuvres([{"hold_s": 1}]))
    d, m = car.data, car.model
    C = d.xmat[m.body("chassis").id].reshape(3, 3)
    lateral = C.T @ (d.xpos[m.body("wheel_fl").id] - d.xpos[m.body("wheel_fr").id])
    assert lateral[1] == pytest.approx(ROAD_TRACK_M, abs=1e-9)


def test_generated_tracks_have_the_iso_psd_and_the_isotropic_coherence():
    """Eight independent class-C roads: Welch PSD of each track against G0 (nu / 0.1)^-2 sinc^2(nu L_c)
    within 15 %, and the estimated squared coherence against rho^2 within 0.08 at wavelengths of 50, 10,
    5 and 2 m (independent tracks, as before issue 15, give ~0.4 less at 10 m; identical tracks give 1)."""
    rng = np.random.default_rng(7)
    fs = 1.0 / ROAD_DS_M
    nper = 1 << 12                                   # 204.8 m segments: 0.0049 cycles/m resolution
    pl, pr, cross = 0.0, 0.0, 0.0
    for _ in range(8):
        left, right = road_profile("C", rng)
        f, p_l = signal.welch(left, fs=fs, nperseg=nper)
        _, p_r = signal.welch(right, fs=fs, nperseg=nper)
        _, p_lr = signal.csd(left, right, fs=fs, nperseg=nper)
        pl, pr, cross = pl + p_l, pr + p_r, cross + p_lr
    coh = np.abs(cross) ** 2 / (pl * pr)
    f_pos = np.where(f > 0, f, np.inf)
    iso = ISO8608_GD_M3["C"] * (f_pos / 0.1) ** -2.0 * np.sinc(f * TYRE_CONTACT_M) ** 2
    for wavelength in (50.0, 10.0, 5.0, 2.0):
        sel = np.abs(f - 1.0 / wavelength) <= 0.1 / wavelength     # a +-10 % band of wavenumbers
        ratio = float(np.mean(pl[sel] / 8.0) / np.mean(iso[sel]))
        assert ratio == pytest.approx(1.0, abs=0.15), (wavelength, ratio)
        expected = float(np.mean(road_coherence(f[sel]) ** 2))
        assert float(np.mean(coh[sel])) == pytest.approx(expected, abs=0.08), (wavelength, expected)
    assert float(np.mean(road_coherence(np.array([0.1])) ** 2)) == pytest.approx(0.376, abs=0.005)
