"""Validated configuration of the aiding sensors: ``[gnss]``, ``[dual_antenna]``,
``[odometer]``, ``[dvl]``, ``[magnetometer]`` (issue 3).

One pydantic v2 model per section, ``extra="forbid"``, datasheet units in the
key names (``_m``, ``_mps``, ``_nt``, ``_deg``, ``_ppm``, ``_hz``, ``_s``).
:func:`validate_section` turns any validation failure into ONE-line
:class:`~alignlab.models.errors.ConfigError` naming the key path, e.g.
``dual_antenna.baseline_m must be > 0, got 0`` (through the one translator,
:func:`alignlab.models.config.config_error_from_validation`).  This module imports
no sensor model: :func:`alignlab.models.sensors.factory.build_sensor` makes the
sensor of a validated section.

Conventions shared by the sections
----------------------------------
* ``rate_hz``: output rate; samples are taken on the physics time grid, at the
  first physics instant at or after each multiple of ``1 / rate_hz``.
* ``outages_s = [[start, end], ...]``: half-open windows ``[start, end)`` in
  seconds of scenario time, sorted and non-overlapping.  During an outage the
  sensor still emits its samples, flagged invalid (``valid = False``, values nan).
* ``latency_s``: a sample valid at ``t_s`` is delivered at ``t_delivered_s = t_s + latency_s``.
* Every ``*_sigma_*`` / ``noise_*`` is a one-sigma value per axis, >= 0 (0 = ideal).
"""

from __future__ import annotations

import datetime as _dt
import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from alignlab.models.config import config_error_from_validation, format_value
from alignlab.models.errors import ConfigError

#: the aiding-sensor sections of a scenario, in the order they are validated and built
AIDING_SECTIONS = ("gnss", "dual_antenna", "odometer", "dvl", "magnetometer")

#: a vector on the body axes (FLU) / on the navigation axes (NWU)
Vec3b = Annotated[tuple[float, float, float], Field(description="F, L, U")]
Vec3n = Annotated[tuple[float, float, float], Field(description="N, W, U")]
Window = tuple[float, float]

#: GNSS presets; any explicit key overrides the preset's value.
#:
#: * ``sps``: stand-alone code solution (GPS SPS, single frequency). Typical
#:   receiver datasheets quote about 1.5 m RMS horizontal (e.g. NovAtel OEM7
#:   "single point L1 1.5 m RMS"; u-blox M8 "2.5 m CEP"), vertical about twice
#:   that, velocity 0.03-0.05 m/s.  Most of the error is the slowly wandering
#:   residual of ionosphere, troposphere, orbit and clock errors, usually
#:   simulated as first-order Gauss-Markov with a correlation time of a few
#:   minutes; here 90 % of the variance with tau = 200 s, 10 % white.
#: * ``rtk``: carrier-phase fixed solution, about 1 cm + 1 ppm horizontal and
#:   1.5-2 x that vertical (e.g. NovAtel OEM7, u-blox ZED-F9P datasheets);
#:   here 0.02 m / 0.03 m, half of it correlated over 60 s (multipath).
GNSS_PRESETS: dict[str, dict[str, float]] = {
    "sps": dict(
        horizontal_sigma_m=1.5,
        vertical_sigma_m=3.0,
        velocity_sigma_mps=0.05,
        correlation_time_s=200.0,
        correlated_fraction=0.9,
        fix_quality=1,
    ),
    "rtk": dict(
        horizontal_sigma_m=0.02,
        vertical_sigma_m=0.03,
        velocity_sigma_mps=0.02,
        correlation_time_s=60.0,
        correlated_fraction=0.5,
        fix_quality=4,
    ),
}

#: vehicles with wheels (an odometer needs them)
WHEELED_VEHICLES = ("car",)


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _check_windows(windows: list[Window]) -> list[Window]:
    out = []
    for i, (s, e) in enumerate(windows):
        if not (math.isfinite(s) and math.isfinite(e)) or s < 0:
            raise ValueError(f"window {i} [{s:g}, {e:g}] must have finite times >= 0")
        if not e > s:
            raise ValueError(f"window {i} [{s:g}, {e:g}] is reversed: end must be > start")
        if out and s < out[-1][1]:
            raise ValueError(
                f"window {i} [{s:g}, {e:g}] overlaps or precedes window {i - 1} "
                f"[{out[-1][0]:g}, {out[-1][1]:g}]: windows must be sorted and disjoint"
            )
        out.append((float(s), float(e)))
    return out


class _Timed(_Section):
    """Base of the sections with a latency and outage windows."""

    latency_s: float = Field(0.0, ge=0.0, le=10.0)
    outages_s: list[Window] = Field(default_factory=lambda: [])  # not `list`: pydantic reads the signature of a builtin from its text (~5-10 ms each)

    @field_validator("outages_s")
    @classmethod
    def _outages(cls, v: list[Window]) -> list[Window]:
        return _check_windows(v)


class GnssConfig(_Timed):
    """``[gnss]``: position/velocity receiver.

    Position error per axis = white + first-order Gauss-Markov, with total
    (stationary) one-sigma ``horizontal_sigma_m`` on each of North and West and
    ``vertical_sigma_m`` on Up (a datasheet 2-D RMS figure is sqrt(2) times
    the per-axis one); ``correlated_fraction`` of the variance is the GM part,
    with correlation time ``correlation_time_s`` (0 = all white).  Velocity
    error is white, ``velocity_sigma_mps`` per axis.
    """

    preset: Literal["sps", "rtk"] = "sps"
    rate_hz: float = Field(5.0, gt=0.0, le=100.0)
    # at most 1 km: far beyond any fix's error (SPS ~2-5 m), and a fix drawn 1e20 m off put the filter's start
    # at latitude -4e14 deg
    horizontal_sigma_m: float = Field(ge=0.0, le=1000.0)
    vertical_sigma_m: float = Field(ge=0.0, le=1000.0)
    velocity_sigma_mps: float = Field(ge=0.0)
    correlation_time_s: float = Field(ge=0.0)
    correlated_fraction: float = Field(ge=0.0, le=1.0)
    fix_quality: int = Field(
        ge=1, le=8, description="NMEA GGA quality of a valid fix: 1 SPS, 2 DGPS, 4 RTK fixed, 5 RTK float"
    )

    @model_validator(mode="before")
    @classmethod
    def _apply_preset(cls, data: Any) -> Any:
        if isinstance(data, dict):
            preset = data.get("preset", "sps")
            if preset in GNSS_PRESETS:
                data = {**GNSS_PRESETS[preset], **data}
        return data


class DualAntennaConfig(_Timed):
    """``[dual_antenna]``: heading and baseline pitch from two antennas.

    ``relative_sigma_m`` is the one-sigma error per axis (N, W, U) of the
    relative position of the antennas, so that the heading sigma is
    ``relative_sigma_m / horizontal baseline`` (Eq. 44).  ``baseline_m``
    (optional) sets the antenna separation along the direction of the
    ``antenna1`` -> ``antenna2`` sites; by default the sites' separation.
    ``mounting_deg`` is the harmonization error of the baseline about the body
    Up axis, positive clockwise seen from above (the measured heading is then
    high by it), plus a per-run draw of one-sigma ``mounting_sigma_deg``.
    """

    rate_hz: float = Field(5.0, gt=0.0, le=100.0)
    baseline_m: float | None = Field(None, gt=0.0, le=1000.0)
    relative_sigma_m: float = Field(0.005, ge=0.0)
    correlation_time_s: float = Field(0.0, ge=0.0)
    mounting_deg: float = Field(0.0, ge=-180.0, le=180.0)
    mounting_sigma_deg: float = Field(0.0, ge=0.0)
    time_to_first_fix_s: float = Field(0.0, ge=0.0)


class OdometerConfig(_Timed):
    """``[odometer]``: forward speed and distance from the rear wheels' rotation.

    The scale factor error is that of the effective wheel radius the INS
    assumes: measured = (1 + scale factor) x true (``scale_factor_ppm`` fixed
    plus a per-run draw of one-sigma ``scale_factor_sigma_ppm``).  Distance
    comes from wheel ticks (``ticks_per_rev`` per revolution, 0 = no
    quantization); speed from the wheel rate with white noise ``noise_mps``.
    """

    rate_hz: float = Field(10.0, gt=0.0, le=1000.0)
    scale_factor_ppm: float = Field(0.0, ge=-2e5, le=2e5)
    scale_factor_sigma_ppm: float = Field(0.0, ge=0.0)
    noise_mps: float = Field(0.02, ge=0.0)
    ticks_per_rev: int = Field(48, ge=0)


class DvlConfig(_Timed):
    """``[dvl]``: three-axis body velocity over ground (bottom track) at the DVL site."""

    rate_hz: float = Field(5.0, gt=0.0, le=100.0)
    noise_mps: float = Field(0.01, ge=0.0)
    scale_factor_ppm: float = Field(0.0, ge=-2e5, le=2e5)
    scale_factor_sigma_ppm: float = Field(0.0, ge=0.0)


class AnomalyConfig(_Section):
    """A fixed magnetic anomaly in the world: a field ``field_nt`` (NWU, nT) at
    ``position_m`` (world NWU, m) fading as ``exp(-d^2 / (2 extent_m^2))``."""

    position_m: Vec3n
    field_nt: Vec3n
    extent_m: float = Field(gt=0.0)


class MagnetometerConfig(_Section):
    """``[magnetometer]``: three-axis magnetometer at its site, body axes (FLU), nT.

    ``m_b = S (C_bn (B_earth + anomalies)) + hard_iron + engine + bias + noise``
    with ``S = soft_iron`` (3x3), ``hard_iron_nt`` the vehicle's permanent
    field, ``engine_field_nt`` added while the engine runs, ``bias_nt`` a fixed
    sensor bias plus a per-run draw of one-sigma ``bias_repeatability_nt``,
    ``noise_nt`` white per sample.  The true field is the WMM2025 field the INS
    knows rotated clockwise by ``model_declination_error_deg`` plus a per-run draw
    of one-sigma ``declination_error_sigma_deg`` (default: the WMM error model's
    declination sigma at the site, the crustal and external fields the model does
    not carry; 0 makes the INS's model the truth).
    ``error_sigma_nt`` is the residual per-axis field error the INS assumes
    (Eq. 41-42 numerator); by default the RMS size of the configured biases.
    """

    rate_hz: float = Field(10.0, gt=0.0, le=1000.0)
    noise_nt: float = Field(100.0, ge=0.0)
    bias_nt: Vec3b = (0.0, 0.0, 0.0)
    bias_repeatability_nt: float = Field(0.0, ge=0.0)
    hard_iron_nt: Vec3b = (0.0, 0.0, 0.0)
    soft_iron: tuple[Vec3b, Vec3b, Vec3b] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    engine_field_nt: Vec3b = (0.0, 0.0, 0.0)
    anomalies: list[AnomalyConfig] = Field(default_factory=lambda: [])  # not `list`: pydantic reads the signature of a builtin from its text (~5-10 ms each)
    model_declination_error_deg: float = Field(0.0, ge=-180.0, le=180.0)
    declination_error_sigma_deg: float | None = Field(None, ge=0.0, le=30.0)
    error_sigma_nt: float | None = Field(None, ge=0.0)
    latency_s: float = Field(0.0, ge=0.0, le=10.0)

    @field_validator("soft_iron")
    @classmethod
    def _soft_iron(cls, v):
        a, b, c = v
        det = (
            a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])
        )
        if not det > 1e-6:
            raise ValueError(f"must be a 3x3 matrix with a positive determinant (det = {det:g})")
        return v

    def declared_error_sigma_nt(self) -> float:
        """The per-axis residual error the INS assumes (nT): ``error_sigma_nt`` or the
        RMS of bias repeatability, fixed bias, hard iron and engine field."""
        if self.error_sigma_nt is not None:
            return float(self.error_sigma_nt)
        ms = self.bias_repeatability_nt**2
        for v in (self.bias_nt, self.hard_iron_nt, self.engine_field_nt):
            ms += sum(x * x for x in v) / 3.0
        return math.sqrt(ms)


MODELS: dict[str, type[_Section]] = {
    "gnss": GnssConfig,
    "dual_antenna": DualAntennaConfig,
    "odometer": OdometerConfig,
    "dvl": DvlConfig,
    "magnetometer": MagnetometerConfig,
}

# ------------------------------------------------------------------- magnetic model epoch
#: validity of WMM2025 (decimal years)
WMM_VALID_FROM = 2025.0
WMM_VALID_TO = 2030.0


def decimal_year(date: _dt.date) -> float:
    """Decimal year of a date (start of the day), as WMM uses it."""
    start = _dt.date(date.year, 1, 1)
    return date.year + (date - start).days / (_dt.date(date.year + 1, 1, 1) - start).days


def check_magnetic_date(site: Any, key: str = "site.date") -> float:
    """The decimal year of ``site`` (an object with ``decimal_year`` or ``date``, a
    date, or a decimal year); ConfigError naming ``key`` outside WMM2025's validity."""
    if isinstance(site, (int, float)):
        y, shown = float(site), f"{site:g}"
    elif isinstance(site, _dt.date):
        y, shown = decimal_year(site), site.isoformat()
    else:
        d = getattr(site, "date", None)
        y = float(site.decimal_year) if hasattr(site, "decimal_year") else decimal_year(d)
        shown = d.isoformat() if isinstance(d, _dt.date) else f"{y:g}"
    if not WMM_VALID_FROM <= y <= WMM_VALID_TO:
        raise ConfigError(
            f"{key} = {shown} is outside the validity of the magnetic model WMM2025 (2025-01-01 to 2030-01-01)", key
        )
    return y


# ------------------------------------------------------------------------- validation
def check_odometer_vehicle(kind: str) -> None:
    """ConfigError if vehicle ``kind`` has no wheels for an odometer."""
    if kind not in WHEELED_VEHICLES:
        hint = "; use [dvl]" if kind == "boat" else ""
        raise ConfigError(f"odometer: the {kind} has no wheels{hint}", "odometer")


def validate_section(name: str, data: Any, *, vehicle_kind: str = "car", site: Any = None) -> _Section:
    """Validate one aiding section.

    Parameters
    ----------
    name : section name, one of :data:`AIDING_SECTIONS`
    data : the TOML table
    vehicle_kind : ``car`` | ``boat`` | ``quadrotor`` (an odometer needs wheels)
    site : the validated ``[site]`` (``date`` / ``decimal_year``), for the
        magnetic model's validity; None skips that check

    Raises
    ------
    ConfigError : one line naming the key path
    """
    if name not in MODELS:
        raise ConfigError(f"{name}: unknown sensor section; allowed: {', '.join(AIDING_SECTIONS)}", name)
    if not isinstance(data, dict):
        raise ConfigError(f"{name} must be a table, got {format_value(data)}", name)
    if name == "odometer":
        check_odometer_vehicle(vehicle_kind)
    model = MODELS[name]
    try:
        cfg = model.model_validate(data)
    except ValidationError as e:
        raise config_error_from_validation(e, name, model) from None
    if name == "magnetometer" and site is not None:
        check_magnetic_date(site)
    return cfg
