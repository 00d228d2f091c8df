"""Magnetometer (``[magnetometer]``) and the WMM2025 Earth field, paper section IV Eq. 41-42.

Earth field
-----------
:func:`wmm2025` evaluates the World Magnetic Model 2025 (NOAA NCEI / BGS) with
the ``pygeomag`` package, which ships the official ``WMM_2025.COF``
coefficients (valid 2025.0-2030.0; it reproduces the twelve official test
values, see ``tests/test_magnetometer.py``).  WMM gives X (north), Y (east),
Z (down) in nT; in [n] = NWU the field is ``[X, -Y, -Z]``.

:class:`MagneticModel` evaluates WMM once per run at the site (plus three
points 1 km away for the spatial gradient) and gives the field anywhere near
the site as a first-order Taylor expansion in the local offset: cheap,
vectorised, independent of chunking, and good to well under 1 nT over tens of
km (the field's gradient is a few nT/km).  The secular variation over a run
is neglected.

Sensor
------
``m_b = S (C_bn (B_true_n + A_n)) + hard_iron + engine + bias + noise`` (nT), where
``B_true_n`` is the WMM field rotated clockwise (seen from above) by
``model_declination_error_deg`` plus a per-run draw of one-sigma
``declination_error_sigma_deg`` (by default the WMM error model's declination
sigma at the site: the true declination differs from the model's by the crustal
and external fields WMM does not carry, which is exactly what the INS's
``declination_sigma_rad`` claims; 0 makes the INS's model the truth),
``A_n`` the world anomalies at the sensor's position, ``S`` the soft-iron
matrix.  The engine field is on where the truth extras say ``engine_on``
(per physics step), else when the vehicle's engine runs (constructor flag).

An uncompensated horizontal error ``b`` perpendicular to the horizontal
field ``H`` turns the magnetic heading by ``atan(b / H)``, i.e. Eq. 41
(sensor bias) and Eq. 42 (disturbances) for ``b << H``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from alignlab.models import earth
from alignlab.models.rotations import rot_z
from alignlab.models.sensors.config import MagnetometerConfig, check_magnetic_date
from alignlab.models.sensors.sampling import PER_BLOCK, SampleClock, SiteKinematics


@functools.lru_cache(maxsize=1)
def _geomag():
    from pygeomag import GeoMag

    g = GeoMag(coefficients_file="wmm/WMM_2025.COF")
    return g


@dataclass(frozen=True)
class WmmPoint:
    """WMM2025 at one point: components in nT (X north, Y east, Z down), angles in deg."""

    x_nt: float
    y_nt: float
    z_nt: float
    h_nt: float
    f_nt: float
    declination_deg: float
    inclination_deg: float
    declination_sigma_deg: float

    @property
    def field_n_nt(self) -> NDArray:
        """The field in [n] = NWU (nT), shape (3,)."""
        return np.array([self.x_nt, -self.y_nt, -self.z_nt])


def wmm2025(lat_deg: float, lon_deg: float, h_m: float, year: float) -> WmmPoint:
    """WMM2025 field at a geodetic position (height above the WGS84 ellipsoid, m)
    and decimal year; ConfigError outside 2025.0-2030.0."""
    check_magnetic_date(float(year))
    lon = (float(lon_deg) + 180.0) % 360.0 - 180.0
    r = _geomag().calculate(glat=float(lat_deg), glon=lon, alt=float(h_m) / 1000.0, time=float(year))
    u = r.calculate_uncertainty()
    return WmmPoint(r.x, r.y, r.z, r.h, r.f, r.d, r.i, u.d)


class MagneticModel:
    """The Earth field near a site, what the INS's own model says (WMM2025).

    Parameters
    ----------
    lat_rad, lon_rad, h_m : the site (origin of [n])
    year : decimal year of the run

    Attributes
    ----------
    field_n_nt : (3,) nT -- field at the site, NWU
    gradient_n : (3, 3) nT/m -- ``d field_n / d offset_n``
    declination_rad, inclination_rad, declination_sigma_rad : at the site
        (declination east positive; inclination down positive; sigma from the WMM error model)
    horizontal_nt, total_nt : field strengths at the site
    """

    STEP_M = 1000.0

    def __init__(self, lat_rad: float, lon_rad: float, h_m: float, year: float):
        self.year = check_magnetic_date(float(year))
        self.lat_rad, self.lon_rad, self.h_m = float(lat_rad), float(lon_rad), float(h_m)
        p0 = self._at(np.zeros(3))
        self.point = p0
        self.field_n_nt = p0.field_n_nt
        cols = []
        for axis in range(3):
            d = np.zeros(3)
            d[axis] = self.STEP_M
            cols.append((self._at(d).field_n_nt - self._at(-d).field_n_nt) / (2.0 * self.STEP_M))
        self.gradient_n = np.stack(cols, axis=-1)
        self.declination_rad = math.radians(p0.declination_deg)
        self.inclination_rad = math.radians(p0.inclination_deg)
        self.declination_sigma_rad = math.radians(p0.declination_sigma_deg)
        self.horizontal_nt = float(p0.h_nt)
        self.total_nt = float(p0.f_nt)

    def _at(self, d_n: NDArray) -> WmmPoint:
        R_N, R_E = earth.radii(self.lat_rad)
        lat = self.lat_rad + d_n[0] / (R_N + self.h_m)
        lon = self.lon_rad - d_n[1] / ((R_E + self.h_m) * math.cos(self.lat_rad))
        return wmm2025(math.degrees(lat), math.degrees(lon), self.h_m + d_n[2], self.year)

    def field_n(self, offset_n_m: ArrayLike) -> NDArray:
        """Field (nT, NWU) at offsets (m, NWU) from the site, shape (..., 3)."""
        return self.field_n_nt + np.asarray(offset_n_m, float) @ self.gradient_n.T


@functools.lru_cache(maxsize=8)
def magnetic_model(lat_rad: float, lon_rad: float, h_m: float, year: float) -> MagneticModel:
    """The :class:`MagneticModel` of a site, cached (Monte Carlo runs share it; it is read-only)."""
    return MagneticModel(lat_rad, lon_rad, h_m, year)


@dataclass(frozen=True)
class MagnetometerBlock:
    """Magnetometer samples of one chunk (m of them), plus what the INS's magnetic model says.

    Attributes
    ----------
    t_s, t_delivered_s : (m,) s
    m_b_nt : (m, 3) nT -- measured field, body axes (FLU)
    declination_rad : float -- WMM2025 declination at the site/date (east positive)
    declination_sigma_rad : float -- its one-sigma (WMM error model)
    inclination_rad : float -- WMM2025 inclination (down positive)
    field_horizontal_nt : float -- WMM2025 horizontal strength at the site
    field_n_nt : (3,) nT -- WMM2025 field at the site, NWU
    error_sigma_nt : float -- the residual per-axis field error the INS assumes (Eq. 41-42)
    noise_nt : float -- white noise one-sigma per sample
    """

    t_s: NDArray
    t_delivered_s: NDArray
    m_b_nt: NDArray
    declination_rad: float
    declination_sigma_rad: float
    inclination_rad: float
    field_horizontal_nt: float
    field_n_nt: NDArray = field(metadata=PER_BLOCK)
    error_sigma_nt: float
    noise_nt: float

    def __len__(self) -> int:
        return len(self.t_s)


class Magnetometer:
    """``[magnetometer]`` at its site.

    Parameters
    ----------
    cfg : validated :class:`MagnetometerConfig`
    lever_arm_b : (3,) m -- sensor site in the IMU body frame (FLU)
    rng : this sensor's generator (the bias draw, the declination error draw, then the noise)
    model : the site's :class:`MagneticModel`
    engine_on : engine state when the truth has no ``engine_on`` extra
    """

    def __init__(
        self,
        cfg: MagnetometerConfig,
        lever_arm_b: ArrayLike,
        rng: np.random.Generator,
        model: MagneticModel,
        engine_on: bool = False,
    ):
        self.cfg = cfg
        self.rng = rng
        self.model = model
        self.site = SiteKinematics(lever_arm_b)
        self.clock = SampleClock(cfg.rate_hz)
        self.engine_on = bool(engine_on)
        self.bias_nt = np.asarray(cfg.bias_nt, float) + cfg.bias_repeatability_nt * rng.standard_normal(3)
        self.soft_iron = np.asarray(cfg.soft_iron, float)
        self.hard_iron_nt = np.asarray(cfg.hard_iron_nt, float)
        self.engine_field_nt = np.asarray(cfg.engine_field_nt, float)
        sig = cfg.declination_error_sigma_deg
        sig_deg = math.degrees(model.declination_sigma_rad) if sig is None else float(sig)
        # drawn only when its sigma is positive: a zero sigma leaves the noise stream as it was
        self.declination_error_deg = cfg.model_declination_error_deg + (
            sig_deg * float(rng.standard_normal()) if sig_deg > 0.0 else 0.0
        )
        self._R_true = rot_z(-math.radians(self.declination_error_deg))
        self._anom_p = np.array([a.position_m for a in cfg.anomalies], float).reshape(-1, 3)
        self._anom_f = np.array([a.field_nt for a in cfg.anomalies], float).reshape(-1, 3)
        self._anom_s = np.array([a.extent_m for a in cfg.anomalies], float)
        self._samples = 0

    def anomaly_n(self, p_n: NDArray) -> NDArray:
        """Field of the world anomalies (nT, NWU) at world positions ``p_n`` (m,3)."""
        if len(self._anom_s) == 0:
            return np.zeros_like(p_n)
        d2 = np.sum((p_n[:, None, :] - self._anom_p[None]) ** 2, axis=-1)
        g = np.exp(-0.5 * d2 / self._anom_s**2)
        return g @ self._anom_f

    def process(self, truth) -> MagnetometerBlock:
        cfg = self.cfg
        idx = self.clock.select(truth.t_s)
        m = len(idx)
        ts = truth.t_s[idx]
        p = truth.pos_w[idx] + self.site.offset_n(truth, idx)
        B_n = self.model.field_n(p) @ self._R_true.T + self.anomaly_n(p)
        B_b = np.einsum("kji,kj->ki", truth.C_nb[idx], B_n)
        meas = B_b @ self.soft_iron.T + self.hard_iron_nt + self.bias_nt
        on = truth.extras.get("engine_on")
        on = np.asarray(on, bool)[idx] if on is not None else np.full(m, self.engine_on)
        meas = meas + on[:, None] * self.engine_field_nt
        meas = meas + cfg.noise_nt * self.rng.standard_normal((m, 3))
        self._samples += m
        mm = self.model
        return MagnetometerBlock(
            ts,
            ts + cfg.latency_s,
            meas,
            mm.declination_rad,
            mm.declination_sigma_rad,
            mm.inclination_rad,
            mm.horizontal_nt,
            mm.field_n_nt.copy(),
            cfg.declared_error_sigma_nt(),
            cfg.noise_nt,
        )

    def summary(self) -> dict:
        c, mm = self.cfg, self.model
        return {
            "rate_hz": c.rate_hz,
            "samples": self._samples,
            "outage_s": 0.0,
            "noise_nt": c.noise_nt,
            "bias_nt": [float(x) for x in self.bias_nt],
            "hard_iron_nt": list(c.hard_iron_nt),
            "error_sigma_nt": c.declared_error_sigma_nt(),
            "declination_deg": math.degrees(mm.declination_rad),
            "declination_error_deg": self.declination_error_deg,
            "inclination_deg": math.degrees(mm.inclination_rad),
            "field_horizontal_nt": mm.horizontal_nt,
            "wmm_year": mm.year,
            "latency_s": c.latency_s,
        }
