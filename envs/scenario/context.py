"""What a scenario tells the estimator: the alignment context, and the check of the strategy against it.

:func:`alignment_context` turns a validated scenario into the
:class:`~alignlab.estimator.alignment.strategies.AlignmentContext` a strategy is built with (the
site, the IMU figures the INS knows, the ``[strategy]`` options, the aiding sensors present, the
planned manoeuvres); :func:`check_strategy` asks the scenario's strategy whether it can work with
that context, before anything runs.  The schema calls :func:`check_strategy` while it validates
a scenario, and the runner builds its strategy from :func:`alignment_context`: one context, one
check, whoever asks.

This module sits under :mod:`alignlab.envs.scenario.schema` (which imports it), so it reads the
scenario through :class:`ScenarioLike` rather than importing the schema's ``Scenario``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np

from alignlab.estimator.alignment.strategies import AlignmentContext, ImuErrorModel, get_strategy
from alignlab.estimator.nav.strapdown import NavState
from alignlab.models.errors import ConfigError
from alignlab.models.sensors.imu import AxisErrors, ImuSpec
from alignlab.models.truth import TruthState


class ScenarioLike(Protocol):
    """What this module reads of a validated :class:`~alignlab.envs.scenario.schema.Scenario`."""

    @property
    def lat_rad(self) -> float: ...

    @property
    def lon_rad(self) -> float: ...

    @property
    def site(self) -> Any: ...          # SiteConfig: ``height_m``

    @property
    def imu(self) -> ImuSpec: ...

    @property
    def strategy(self) -> Any: ...      # StrategyConfig: ``method`` and the options

    @property
    def strategy_options(self) -> Any: ...   # the chosen method's validated options model

    @property
    def aiding(self) -> Mapping[str, Any]: ...

    @property
    def manoeuvres(self) -> tuple: ...  # Manoeuvre objects (``kind``)


def imu_error_model(spec: ImuSpec) -> ImuErrorModel:
    """What the INS knows of its IMU (datasheet figures, SI), for honest sigmas.

    Parameters
    ----------
    spec : the IMU of the scenario (or of a recording), SI figures per triad

    Returns
    -------
    ImuErrorModel -- turn-on bias sigmas (the repeatability, or the size of a fixed bias),
    bias instabilities, white noises (rad/sqrt(s), m/s/sqrt(s)), Gauss-Markov figures and the accelerometer
    misalignment
    """
    g, a = spec.gyro, spec.accel
    return ImuErrorModel(
        gyro_bias_rps=_bias_sigma(g), gyro_bias_instability_rps=g.bias_instability, gyro_arw_rpss=g.white_noise,
        accel_bias_mps2=_bias_sigma(a), accel_bias_instability_mps2=a.bias_instability,
        accel_vrw_mpsps=a.white_noise,
        gyro_bias_gm_sigma_rps=g.gm_sigma, gyro_bias_corr_time_s=g.bias_corr_time_s,
        accel_bias_gm_sigma_mps2=a.gm_sigma, accel_bias_corr_time_s=a.bias_corr_time_s,
        accel_misalignment_rad=a.misalignment_rad, gyro_scale_factor=g.scale_factor,
        gyro_scale_factor_asymmetry=g.scale_factor_asymmetry, gyro_misalignment_rad=g.misalignment_rad,
    )


def _bias_sigma(axis: AxisErrors) -> float:
    """The 1-sigma turn-on bias the INS assumes: the datasheet repeatability, or the size of a fixed bias."""
    if axis.bias_fixed is not None:
        return max(float(np.sqrt(np.mean(np.square(axis.bias_fixed)))), axis.bias_repeatability)
    return axis.bias_repeatability


def alignment_context(sc: ScenarioLike, initial: TruthState | None = None) -> AlignmentContext:
    """The context the scenario's strategy is built with.

    Parameters
    ----------
    sc : the validated scenario
    initial : the TRUE initial state (only ``free-inertial`` uses it), or None before the truth exists

    Returns
    -------
    AlignmentContext -- site (rad, rad, m), IMU rate (Hz) and error model, the ``[strategy]`` options
    (without ``method``, unset ones left out), the aiding sections present, the manoeuvre kinds
    """
    nav0 = None
    if initial is not None:
        nav0 = NavState(t_s=initial.t_s, lat_rad=initial.lat_rad, lon_rad=initial.lon_rad, h_m=initial.h_m,
                        v_n=np.array(initial.v_n), C_nb=np.array(initial.C_nb))
    return AlignmentContext(
        lat_rad=sc.lat_rad, lon_rad=sc.lon_rad, h_m=sc.site.height_m, imu_rate_hz=sc.imu.rate_hz,
        imu_errors=imu_error_model(sc.imu), options=sc.strategy_options, initial_state=nav0,
        sensors=frozenset(sc.aiding), manoeuvres=tuple(m.kind for m in sc.manoeuvres),
        drift_velocity_nw_mps=declared_drift_nw_mps(sc), floating=floats_free(sc),
    )


def floats_free(sc: ScenarioLike) -> bool:
    """True for a vehicle that floats and is not moored (a boat adrift or under way): when it holds it is still
    through the water, never over ground."""
    return sc.vehicle.kind == "boat" and not getattr(sc.vehicle, "moored", False)


def declared_drift_nw_mps(sc: ScenarioLike) -> tuple[float, float] | None:
    """The velocity over ground (North, West; m/s) an operator knows the vehicle has and its IMU cannot
    see: a boat with the engine off, or under power with a plan of holds and rotations only (not moored),
    drifts with ``vehicle.current_nw_mps``; None otherwise (a vehicle on the ground, a boat under way, or a
    boat in still water)."""
    v = sc.vehicle
    cur = getattr(v, "current_nw_mps", None)
    if v.kind != "boat" or cur is None:
        return None
    # a boat under power whose plan only holds and rotates keeps zero speed through the water (the helmsman's
    # ``hold`` and ``rotate``, models/vehicles/boat.py): it drifts with the current too, unless moored
    # (population seed 1 member 1021: a boat holding in a 1.5 m/s current, static-fine 330 m off at 17 m)
    if getattr(v, "engine", True) and (getattr(v, "moored", False)
                                       or any(m.kind not in ("hold", "rotate") for m in sc.manoeuvres)):
        return None
    n, w = (float(x) for x in cur)
    return (n, w) if (n or w) else None


def check_strategy(sc: ScenarioLike) -> None:
    """Refuse, before anything runs, a strategy the scenario cannot support.

    Raises
    ------
    ConfigError
        an unknown ``strategy.method`` (key ``strategy.method``), or the strategy's own ``check``
        (a sensor missing, a latitude too high, ...).
    """
    try:
        cls = get_strategy(sc.strategy.method)
    except ConfigError as e:
        raise ConfigError(str(e), "strategy.method") from None
    cls.check(alignment_context(sc, None))
