"""The scenario's ``[imu]`` section (datasheet units) and its conversion to :class:`ImuSpec` (SI).

```toml
[imu]
grade = "navigation"   # catalog entry (alignlab.models.sensors.catalog); explicit keys override it
rate_hz = 200
gyro  = { bias_repeatability_dph = 0.01, bias_instability_dph = 0.002, arw_dpsh = 0.002 }
accel = { bias_repeatability_mg = 0.05, bias_instability_mg = 0.005, vrw_ugpsqhz = 10 }
# fixed values instead of random draws, body axes F, L, U:
# gyro.bias_dph = [0.0, -0.05, 0.0]; accel.bias_mg = [...]; accel.bias_drift_mgps = [...]
```

Keys (all 1-sigma per axis, all >= 0 except the fixed biases and drifts):

gyro: ``bias_repeatability_dph`` (deg/h), ``bias_instability_dph`` (deg/h, Allan floor / 0.664),
``bias_corr_time_s`` (s), ``arw_dpsh`` (deg/sqrt(h)), ``scale_factor_ppm``, ``misalignment_mrad``,
``bias_dph`` ([F, L, U] deg/h), ``bias_drift_dphps`` ([F, L, U] deg/h per s), ``quantization_urad``.

accel: ``bias_repeatability_mg`` (milli-g), ``bias_instability_mg``, ``bias_corr_time_s``,
``vrw_ugpsqhz`` (micro-g/sqrt(Hz)), ``scale_factor_ppm``, ``misalignment_mrad``, ``bias_mg``
([F, L, U] milli-g), ``bias_drift_mgps`` ([F, L, U] milli-g per s), ``quantization_mmps`` (mm/s).

Newer keys (docs/imu.md has the model, units and sources of each):

gyro: ``bias_model`` (``"flicker"`` | ``"gauss-markov"``), ``bias_instability_tau_s`` (s, the
datasheet's averaging time of B), ``rrw_dphpsh`` (deg/h/sqrt(h)), ``g_sensitivity_dphpg``
(deg/h/g), ``g2_sensitivity_dphpg2`` (deg/h/g^2), ``scale_factor_asymmetry_ppm``, ``range_dps``,
``warmup_dph``, ``warmup_time_s``, ``bias_tempco_dphpc`` (deg/h per C), ``scale_factor_tempco_ppmpc``.

accel: ``bias_model``, ``bias_instability_tau_s``, ``acrw_ugpsh`` (micro-g/sqrt(h)), ``vre_ugpg2``
(micro-g/g^2, second-order coefficient = vibration rectification along the axis),
``cross_coupling_ugpg2``, ``scale_factor_asymmetry_ppm``, ``range_g``, ``warmup_mg``,
``warmup_time_s``, ``bias_tempco_mgpc``, ``scale_factor_tempco_ppmpc``.

imu: ``bandwidth_hz`` (internal Butterworth anti-alias filter, 0 = none), ``filter_order``,
``sampling`` (``"integrate"`` | ``"sample"``), ``delay_ms``, ``mounting_misalignment_mrad``,
``lever_arm_mm``, ``size_effect_mm`` (one-sigma, drawn per run), and an optional
``[imu.temperature]`` table (``start_c``, ``end_c``, ``time_constant_s``, ``calibration_c``).
``grade`` is a class of :data:`~alignlab.models.sensors.catalog.GRADES` or a named unit of
:data:`~alignlab.models.sensors.catalog.UNITS` (``mpu9250``, ``mti1``, ``stim300``, ``kvh1750``, ``octans``, ``hg9900``).

Conversion factors come from :mod:`alignlab.models.units`, except the SI prefixes
milli and micro of the ``_mrad``, ``_urad`` and ``_mmps`` keys (units.py has no
constant for them).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, ValidationInfo, field_validator, model_validator

from alignlab.models import units
from alignlab.models.config import config_error_from_validation
from alignlab.models.sensors.catalog import GRADES, UNITS, entry
from alignlab.models.sensors.imu import BIAS_MODELS, AxisErrors, ImuSpec, Temperature
from alignlab.models.sensors.imu_front import SAMPLING_MODES

NonNeg = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
#: the white noises and scale factors have upper bounds far beyond any real part (the catalog's consumer MEMS,
#: BMI088: 0.84 deg/sqrt(h), 175 ug/sqrt(Hz), 1 %): 1000 deg/sqrt(h), 1e5 ug/sqrt(Hz) and 100 %.  Beyond them the
#: filter's covariance overflowed (arw_dpsh = 1e20: a singular matrix inside the run instead of a line naming the key)
GyroNoise = Annotated[float, Field(ge=0.0, le=1000.0, allow_inf_nan=False)]
AccelNoise = Annotated[float, Field(ge=0.0, le=1e5, allow_inf_nan=False)]
ScaleFactor = Annotated[float, Field(ge=0.0, le=1e6, allow_inf_nan=False)]
Vec3 = Annotated[list[Annotated[float, Field(allow_inf_nan=False)]], Field(min_length=3, max_length=3, description="F, L, U")]


#: keys a named unit may leave out (the required keys of a triad, zero)
_ZERO = {
    "gyro": {"bias_repeatability_dph": 0.0, "bias_instability_dph": 0.0, "bias_corr_time_s": 0.0, "arw_dpsh": 0.0,
             "scale_factor_ppm": 0.0, "misalignment_mrad": 0.0},
    "accel": {"bias_repeatability_mg": 0.0, "bias_instability_mg": 0.0, "bias_corr_time_s": 0.0, "vrw_ugpsqhz": 0.0,
              "scale_factor_ppm": 0.0, "misalignment_mrad": 0.0},
}


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


def _corr_time_check(v: float, info: ValidationInfo, instability_key: str) -> float:
    b = info.data.get(instability_key)
    if b is not None and b > 0.0 and not v > 0.0:
        raise ValueError(f"must be > 0 when {instability_key} > 0")
    return v


class GyroConfig(_Strict):
    """Gyro triad, datasheet units (see the module docstring)."""

    bias_repeatability_dph: NonNeg
    bias_instability_dph: NonNeg
    bias_corr_time_s: NonNeg
    arw_dpsh: GyroNoise
    scale_factor_ppm: ScaleFactor
    misalignment_mrad: NonNeg
    bias_dph: Vec3 | None = None
    bias_drift_dphps: Vec3 | None = None
    quantization_urad: NonNeg = 0.0
    bias_model: Literal[BIAS_MODELS] = "flicker"
    bias_instability_tau_s: NonNeg = 0.0
    rrw_dphpsh: NonNeg = 0.0
    g_sensitivity_dphpg: NonNeg = 0.0
    g2_sensitivity_dphpg2: NonNeg = 0.0
    scale_factor_asymmetry_ppm: NonNeg = 0.0
    range_dps: NonNeg = 0.0
    warmup_dph: NonNeg = 0.0
    warmup_time_s: NonNeg = 0.0
    bias_tempco_dphpc: Finite = 0.0
    scale_factor_tempco_ppmpc: Finite = 0.0

    @field_validator("bias_corr_time_s")
    @classmethod
    def _corr(cls, v: float, info: ValidationInfo) -> float:
        return _corr_time_check(v, info, "bias_instability_dph")

    def to_axis_errors(self) -> AxisErrors:
        k = units.DPH_TO_RPS
        return AxisErrors(
            bias_repeatability=self.bias_repeatability_dph * k,
            bias_instability=self.bias_instability_dph * k,
            bias_corr_time_s=self.bias_corr_time_s,
            white_noise=self.arw_dpsh * units.DPSH_TO_RPSS,
            scale_factor=self.scale_factor_ppm * units.PPM_TO_UNIT,
            misalignment_rad=self.misalignment_mrad * units.MRAD_TO_RAD,
            bias_fixed=None if self.bias_dph is None else np.asarray(self.bias_dph, float) * k,
            bias_drift=None if self.bias_drift_dphps is None else np.asarray(self.bias_drift_dphps, float) * k,
            quantization=self.quantization_urad * units.URAD_TO_RAD,
            bias_model=self.bias_model,
            bias_instability_tau_s=self.bias_instability_tau_s,
            rate_random_walk=self.rrw_dphpsh * units.DPHPSH_TO_RPSPSS,
            g_sensitivity=self.g_sensitivity_dphpg * units.DPHPG_TO_RPSPMPS2,
            g2_sensitivity=self.g2_sensitivity_dphpg2 * units.DPHPG2_TO_RPSPMPS22,
            scale_factor_asymmetry=self.scale_factor_asymmetry_ppm * units.PPM_TO_UNIT,
            range=self.range_dps * units.DPS_TO_RPS,
            warmup=self.warmup_dph * k,
            warmup_time_s=self.warmup_time_s,
            bias_tempco=self.bias_tempco_dphpc * k,
            scale_factor_tempco=self.scale_factor_tempco_ppmpc * units.PPM_TO_UNIT,
        )


class AccelConfig(_Strict):
    """Accelerometer triad, datasheet units (see the module docstring)."""

    bias_repeatability_mg: NonNeg
    bias_instability_mg: NonNeg
    bias_corr_time_s: NonNeg
    vrw_ugpsqhz: AccelNoise
    scale_factor_ppm: ScaleFactor
    misalignment_mrad: NonNeg
    bias_mg: Vec3 | None = None
    bias_drift_mgps: Vec3 | None = None
    quantization_mmps: NonNeg = 0.0
    bias_model: Literal[BIAS_MODELS] = "flicker"
    bias_instability_tau_s: NonNeg = 0.0
    acrw_ugpsh: NonNeg = 0.0
    vre_ugpg2: NonNeg = 0.0
    cross_coupling_ugpg2: NonNeg = 0.0
    scale_factor_asymmetry_ppm: NonNeg = 0.0
    range_g: NonNeg = 0.0
    warmup_mg: NonNeg = 0.0
    warmup_time_s: NonNeg = 0.0
    bias_tempco_mgpc: Finite = 0.0
    scale_factor_tempco_ppmpc: Finite = 0.0

    @field_validator("bias_corr_time_s")
    @classmethod
    def _corr(cls, v: float, info: ValidationInfo) -> float:
        return _corr_time_check(v, info, "bias_instability_mg")

    def to_axis_errors(self) -> AxisErrors:
        k = units.MG_TO_MPS2
        return AxisErrors(
            bias_repeatability=self.bias_repeatability_mg * k,
            bias_instability=self.bias_instability_mg * k,
            bias_corr_time_s=self.bias_corr_time_s,
            white_noise=self.vrw_ugpsqhz * units.UGPSQHZ_TO_MPSSS,
            scale_factor=self.scale_factor_ppm * units.PPM_TO_UNIT,
            misalignment_rad=self.misalignment_mrad * units.MRAD_TO_RAD,
            bias_fixed=None if self.bias_mg is None else np.asarray(self.bias_mg, float) * k,
            bias_drift=None
            if self.bias_drift_mgps is None
            else np.asarray(self.bias_drift_mgps, float) * units.MGPS_TO_MPS3,
            quantization=self.quantization_mmps * units.MMPS_TO_MPS,
            bias_model=self.bias_model,
            bias_instability_tau_s=self.bias_instability_tau_s,
            rate_random_walk=self.acrw_ugpsh * units.UGPSH_TO_MPS2PSS,
            nonlinearity_k2=self.vre_ugpg2 * units.UGPG2_TO_PMPS2,
            cross_coupling=self.cross_coupling_ugpg2 * units.UGPG2_TO_PMPS2,
            scale_factor_asymmetry=self.scale_factor_asymmetry_ppm * units.PPM_TO_UNIT,
            range=self.range_g * units.G_TO_MPS2,
            warmup=self.warmup_mg * k,
            warmup_time_s=self.warmup_time_s,
            bias_tempco=self.bias_tempco_mgpc * k,
            scale_factor_tempco=self.scale_factor_tempco_ppmpc * units.PPM_TO_UNIT,
        )


class TemperatureConfig(_Strict):
    """``[imu.temperature]``: ``theta(t) = end_c + (start_c - end_c) exp(-t / time_constant_s)``."""

    start_c: Finite = 25.0
    end_c: Finite = 25.0
    time_constant_s: Annotated[float, Field(gt=0.0, allow_inf_nan=False)] = 600.0
    calibration_c: Finite = 25.0


class ImuConfig(_Strict):
    """The ``[imu]`` section: a catalog grade, the output rate and the two triads.

    A ``mode="before"`` validator merges the grade's catalog entry under the user's
    keys, so every unspecified key comes from the catalog and explicit keys win.
    """

    grade: Literal[GRADES + tuple(UNITS)] = "navigation"
    rate_hz: Annotated[float, Field(gt=0.0, allow_inf_nan=False)] = 200.0
    gyro: GyroConfig
    accel: AccelConfig
    bandwidth_hz: NonNeg = 0.0
    filter_order: Annotated[int, Field(ge=1, le=8)] = 2
    sampling: Literal[SAMPLING_MODES] = "integrate"
    delay_ms: NonNeg = 0.0
    mounting_misalignment_mrad: NonNeg = 0.0
    lever_arm_mm: NonNeg = 0.0
    size_effect_mm: NonNeg = 0.0
    temperature: TemperatureConfig | None = None

    @model_validator(mode="before")
    @classmethod
    def _merge_catalog(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        grade = data.get("grade", "navigation")
        e = entry(grade) if isinstance(grade, str) else None
        if e is None:
            return data  # the grade field reports it
        out = {k: v for k, v in e.items() if k not in ("gyro", "accel")}
        out.update(data)
        for part in ("gyro", "accel"):
            user = data.get(part, {})
            if isinstance(user, dict):
                out[part] = {**_ZERO[part], **e[part], **user}
        return out

    def to_spec(self) -> ImuSpec:
        """Datasheet units -> :class:`ImuSpec` (SI)."""
        return ImuSpec(
            rate_hz=float(self.rate_hz),
            gyro=self.gyro.to_axis_errors(),
            accel=self.accel.to_axis_errors(),
            grade=self.grade,
            bandwidth_hz=float(self.bandwidth_hz),
            filter_order=int(self.filter_order),
            sampling=self.sampling,
            delay_s=self.delay_ms * units.MS_TO_S,
            mounting_misalignment_rad=self.mounting_misalignment_mrad * units.MRAD_TO_RAD,
            lever_arm_m=self.lever_arm_mm * units.MM_TO_M,
            size_effect_m=self.size_effect_mm * units.MM_TO_M,
            temperature=None if self.temperature is None else Temperature(**self.temperature.model_dump()),
        )


def imu_spec_from_dict(d: dict, key: str = "imu") -> ImuSpec:
    """Validate an ``[imu]`` section (a dict, datasheet units) and convert it to SI.

    Parameters
    ----------
    d : the section's contents (e.g. ``scenario["imu"]``)
    key : its key path, used in error messages

    Raises
    ------
    ConfigError
        One line naming the key path, the bad value and what is allowed, e.g.
        ``imu.gyro.arw_dpsh must be >= 0, got -0.1``.  ``ConfigError.key`` holds the path.
    """
    try:
        cfg = ImuConfig.model_validate(d)
    except ValidationError as exc:
        raise config_error_from_validation(exc, key, ImuConfig) from None
    return cfg.to_spec()
