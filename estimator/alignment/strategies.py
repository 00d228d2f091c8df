"""Alignment strategy framework: the registry, the base class, the records they
exchange, and the ``free-inertial`` strategy.

A strategy is a class registered under a name (``[strategy] method`` in a
scenario).  The runner builds an :class:`AlignmentContext`, calls
``cls.check(ctx)`` before anything runs (a bad configuration raises
:class:`~alignlab.models.errors.ConfigError`), then ``cls(ctx)``, then feeds
consecutive blocks of IMU increments (about 1 s each) to ``process`` and reads
``estimate()`` whenever it wants (at least at the end of each block).

Each strategy declares its options (the ``[strategy]`` keys besides ``method``) as a
pydantic model, the class attribute ``Options`` (a :class:`StrategyOptions`); the context
carries a validated instance and the strategy reads it as :attr:`Strategy.options`.  The
scenario schema collects these models from the registry (:func:`options_models`,
:func:`options_fields`), so that validation, defaults and the JSON Schema
(:func:`options_json_schema`) come from the strategies themselves.

The IMU block is duck-typed: any object with ``t_s`` (m,) s, ``dtheta_b``
(m, 3) rad and ``dv_b`` (m, 3) m/s, the increments over ``(t[k-1], t[k]]``.
``aids`` maps a sensor section name (``"gnss"``, ``"magnetometer"``, ...) to
that sensor's measurements in the same time window (the sensor modules define
their record types).

Other developers add strategies in their own modules: decorate the class with
:func:`register` and append the module name to :data:`_MODULES`.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict
from pydantic.fields import FieldInfo

from alignlab.estimator.nav.strapdown import NavState, Strapdown
from alignlab.models.earth import HEADING_LAT_LIMIT_DEG, normal_gravity
from alignlab.models.errors import ConfigError
from alignlab.models.rotations import dcm_to_euler, rotvec_to_dcm

#: floors of the white noises in the static sigmas (coarse.py) and ``free-inertial``'s, the filter's
#: (estimator/nav/filter.py, GYRO_ARW_FLOOR_RPSS and ACCEL_VRW_FLOOR_MPSPS: a tenth of the catalog's best grade, so
#: no real IMU reaches them; repeated here so that a coarse strategy does not load the filter): what they stand for
#: is the truth's own discretisation and rounding.  A zero-noise model (grade ``ideal``) otherwise claims an exact answer, a zero sigma on an error
#: that is not zero (population seed 1 members 29 and 100, ``inertial-frame``: 3e-6 deg and 5e-8 deg at 0;
#: ``free-inertial``, members 475, 670, 1017, 1025, 1091, 1505, 1913: 5e-8 to 5e-7 deg at 0)
ARW_FLOOR_RPSS = 3e-5 * math.pi / 180.0 / 60.0  # 3e-5 deg/sqrt(h)
VRW_FLOOR_MPSPS = 0.5e-6 * 9.80665  # 0.5 ug/sqrt(Hz)

#: modules that define strategies; imported by :func:`get_strategy` / :func:`available`
_MODULES: tuple[str, ...] = ("alignlab.estimator.alignment.strategies", "alignlab.estimator.alignment.coarse", "alignlab.estimator.alignment.heading",
                             "alignlab.estimator.alignment.fine", "alignlab.estimator.alignment.at_sea")

#: registered strategies by name
STRATEGIES: dict[str, type[Strategy]] = {}


@dataclass(frozen=True)
class ImuErrorModel:
    """What the INS knows of its IMU (datasheet one-sigma values, SI), per axis.

    Attributes
    ----------
    gyro_bias_rps : rad/s -- turn-on bias repeatability
    gyro_bias_instability_rps : rad/s
    gyro_arw_rpss : rad/sqrt(s) -- angular random walk (= rad/s/sqrt(Hz))
    accel_bias_mps2 : m/s^2 -- turn-on bias repeatability
    accel_bias_instability_mps2 : m/s^2
    accel_vrw_mpsps : m/s/sqrt(s) -- velocity random walk (= m/s^2/sqrt(Hz))
    gyro_bias_gm_sigma_rps, accel_bias_gm_sigma_mps2 : one-sigma of the first-order
        Gauss-Markov in-run bias that the IMU model simulates for that instability
        (see ``alignlab.models.sensors.imu``); 0 when unknown
    gyro_bias_corr_time_s, accel_bias_corr_time_s : its correlation time (s); inf when unknown
    accel_misalignment_rad : rad -- one-sigma of each off-diagonal element of the accelerometer triad's
        misalignment matrix (axis misalignment and non-orthogonality, the datasheet's cross-axis figure);
        0 when unknown
    gyro_scale_factor, gyro_scale_factor_asymmetry : one-sigma of the gyro scale-factor error and the
        size of its asymmetry (K+ - K-)/K, dimensionless; 0 when unknown
    gyro_misalignment_rad : rad -- one-sigma of each off-diagonal element of the gyro triad's
        misalignment; 0 when unknown
    """

    gyro_bias_rps: float
    gyro_bias_instability_rps: float
    gyro_arw_rpss: float
    accel_bias_mps2: float
    accel_bias_instability_mps2: float
    accel_vrw_mpsps: float
    gyro_bias_gm_sigma_rps: float = 0.0
    gyro_bias_corr_time_s: float = math.inf
    accel_bias_gm_sigma_mps2: float = 0.0
    accel_bias_corr_time_s: float = math.inf
    accel_misalignment_rad: float = 0.0
    gyro_scale_factor: float = 0.0
    gyro_scale_factor_asymmetry: float = 0.0
    gyro_misalignment_rad: float = 0.0

    @property
    def gyro_bias_total_rps(self) -> float:
        """Repeatability and instability combined (rad/s, one sigma)."""
        return math.hypot(self.gyro_bias_rps, self.gyro_bias_instability_rps)

    @property
    def accel_bias_total_mps2(self) -> float:
        """Repeatability and instability combined (m/s^2, one sigma)."""
        return math.hypot(self.accel_bias_mps2, self.accel_bias_instability_mps2)


class StrategyOptions(BaseModel):
    """Base of every strategy's options model: unknown keys refused, values frozen.

    A strategy with options subclasses it with typed, documented fields (units in the names,
    defaults in the fields) and sets it as its ``Options``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)


@dataclass(frozen=True)
class AlignmentContext:
    """Everything a strategy knows before the data arrive.

    Attributes
    ----------
    lat_rad, lon_rad, h_m : site position known to the INS (rad, rad, m)
    imu_rate_hz : IMU output rate (Hz)
    imu_errors : ImuErrorModel -- for honest sigmas
    options : the strategy's validated options (an instance of its ``Options``; the runner builds it
        from the scenario's ``[strategy]`` table); a plain mapping is validated by the strategy
    initial_state : the TRUE initial state; only ``free-inertial`` may use it
    sensors : aiding sensor sections present (``"gnss"``, ``"magnetometer"``, ...)
    manoeuvres : the planned manoeuvres (kinds), for strategies that need a rotation
    drift_velocity_nw_mps : (North, West) m/s -- a velocity over ground the operator declares and the IMU
        cannot see (a floating vehicle drifting with the current), or None; static methods count its
        effect (Eq. 18-21) in their sigmas
    floating : the vehicle floats free (a boat that is not moored): a window in which it holds is still through
        the water, not over ground (the current carries it, the waves and the wind move it)
    """

    lat_rad: float
    lon_rad: float
    h_m: float
    imu_rate_hz: float
    imu_errors: ImuErrorModel
    options: StrategyOptions | Mapping[str, Any] = field(default_factory=StrategyOptions)
    initial_state: NavState | None = None
    sensors: frozenset[str] = frozenset()
    manoeuvres: tuple = ()
    drift_velocity_nw_mps: tuple[float, float] | None = None
    floating: bool = False


@dataclass
class Estimate:
    """A strategy's estimate at time ``t_s`` (s).  Angles in rad; heading in
    [0, 2 pi); a quantity not estimated is nan (angles) or None (the rest).
    Sigmas are one-sigma predictions of the error of the estimate.

    ``valid`` and ``warnings`` are the verdict: a strategy records its causes with
    :meth:`Strategy.warn` and :meth:`Strategy.verdict` copies them here (the feed of every run
    and replay calls it); a strategy may also set them directly.
    """

    t_s: float
    roll_rad: float
    pitch_rad: float
    heading_rad: float
    roll_sigma_rad: float
    pitch_sigma_rad: float
    heading_sigma_rad: float
    C_nb: np.ndarray | None = None
    v_n: np.ndarray | None = None
    lat_rad: float | None = None
    lon_rad: float | None = None
    h_m: float | None = None
    velocity_sigma_mps: float | None = None
    position_sigma_m: float | None = None
    extra: dict = field(default_factory=dict)
    #: False when the strategy's own assumptions did not hold on the data (DESIGN.md ``final.valid``)
    valid: bool = True
    #: short sentences naming each cause and its size (DESIGN.md ``final.warnings``)
    warnings: list[str] = field(default_factory=list)


class Strategy:
    """Base class of alignment strategies.

    Subclasses set :attr:`name` (the registry key), :attr:`requires` (aiding
    sensor sections needed), :attr:`uses_earth_rate` (heading from the
    Earth rate: refused beyond |latitude| 89 deg, Eq. 10) and :attr:`Options`
    (their options model), and implement ``__init__``, :meth:`process` and
    :meth:`estimate`.  ``self.options`` is the validated instance of ``Options``.
    """

    name: ClassVar[str]
    requires: ClassVar[tuple[str, ...]] = ()
    uses_earth_rate: ClassVar[bool] = False
    Options: ClassVar[type[StrategyOptions]] = StrategyOptions

    @classmethod
    def options_of(cls, ctx: AlignmentContext) -> StrategyOptions:
        """This strategy's options in ``ctx``: ``ctx.options`` when it is an instance of :attr:`Options`.

        Options of another strategy (e.g. a scenario's, when another method is evaluated on it)
        carry over the keys that were given and that this strategy declares.  A plain mapping
        is validated here (a script's or a test's; user input is validated by the scenario
        schema first, which names the file and the key).
        """
        o = ctx.options
        if isinstance(o, cls.Options):
            return o
        if isinstance(o, StrategyOptions):
            fields = cls.Options.model_fields
            return cls.Options.model_validate({k: getattr(o, k) for k in o.model_fields_set if k in fields})
        return cls.Options.model_validate(dict(o))

    @classmethod
    def check(cls, ctx: AlignmentContext) -> None:
        """Raise ConfigError if this strategy cannot run in ``ctx`` (before anything runs)."""
        missing = [s for s in cls.requires if s not in ctx.sensors]
        if missing:
            need = ", ".join(f"[{s}]" for s in missing)
            raise ConfigError(f"strategy.method = '{cls.name}' needs {need}", key="strategy.method")
        lat_deg = math.degrees(ctx.lat_rad)
        if cls.uses_earth_rate and abs(lat_deg) > HEADING_LAT_LIMIT_DEG:
            raise ConfigError(
                f"site.lat_deg = {lat_deg:g}: {cls.name} needs |latitude| <= {HEADING_LAT_LIMIT_DEG:g} deg "
                "(heading is undefined at the poles, Eq. 10)", key="site.lat_deg")
        if not ctx.imu_rate_hz > 0:
            raise ConfigError(f"imu.rate_hz must be > 0, got {ctx.imu_rate_hz}", key="imu.rate_hz")

    def __init__(self, ctx: AlignmentContext) -> None:
        self.ctx = ctx
        self.options = self.options_of(ctx)
        #: the recorded causes, by key: (message, invalidates the result)
        self.notes: dict[str, tuple[str, bool]] = {}

    def warn(self, cause: str, message: str, invalid: bool = False) -> None:
        """Record (or update) a warning under the key ``cause``.

        Parameters
        ----------
        cause : a short key (e.g. ``"motion"``, ``"lockout"``); a later call with the same key
            replaces the message (a condition re-evaluated on a growing window keeps one entry)
        message : the warning, naming the cause and its size ("vehicle moved: 5.1 m/s GNSS speed")
        invalid : True when the cause makes the result invalid (``final.valid`` false)
        """
        self.notes[cause] = (message, bool(invalid))

    def clear_warning(self, cause: str) -> None:
        """Drop the warning recorded under ``cause`` (the condition no longer holds); no-op if none."""
        self.notes.pop(cause, None)

    @property
    def valid(self) -> bool:
        """False when a recorded warning invalidates the result."""
        return not any(inv for _, inv in self.notes.values())

    def verdict(self, est: Estimate) -> Estimate:
        """``est`` with the recorded warnings appended to its ``warnings`` and ``valid`` cleared by any
        invalidating one (the same object, changed in place).  An estimate without roll or pitch
        (too little data for the method: a run or a replay window shorter than its levelling) is
        "I don't know", not a result: invalid, under ``no-level``."""
        if math.isfinite(est.roll_rad) and math.isfinite(est.pitch_rad):
            self.clear_warning("no-level")
        else:
            self.warn("no-level", f"no roll/pitch estimate at t={est.t_s:.3g} s: too little data for "
                      f"{self.name} to level", invalid=True)
        for msg, inv in self.notes.values():
            if msg not in est.warnings:
                est.warnings.append(msg)
            if inv:
                est.valid = False
        return est

    def process(self, imu: Any, aids: Mapping[str, Any]) -> None:
        """Consume one block of IMU increments (and the aiding data of the same window)."""
        raise NotImplementedError

    def estimate(self) -> Estimate:
        """The estimate at the end of the data processed so far."""
        raise NotImplementedError


def register(cls: type[Strategy]) -> type[Strategy]:
    """Class decorator: add ``cls`` to :data:`STRATEGIES` under ``cls.name``."""
    name = getattr(cls, "name", None)
    if not isinstance(name, str) or not name:
        raise TypeError(f"{cls.__qualname__} has no strategy name")
    old = STRATEGIES.get(name)
    if old is not None and (old.__module__, old.__qualname__) != (cls.__module__, cls.__qualname__):
        raise TypeError(f"strategy name '{name}' already registered by {old.__module__}.{old.__qualname__}")
    STRATEGIES[name] = cls
    return cls


def _import_all() -> None:
    for mod in _MODULES:
        importlib.import_module(mod)


def available() -> list[str]:
    """Names of all registered strategies, sorted."""
    _import_all()
    return sorted(STRATEGIES)


def get_strategy(name: str) -> type[Strategy]:
    """The strategy class registered as ``name``; ConfigError if unknown.

    The strategy modules are imported in order until ``name`` is registered, so a run of a
    coarse strategy does not import the filtered ones (and their filter library)."""
    for mod in _MODULES:
        if name in STRATEGIES:
            break
        importlib.import_module(mod)
    try:
        return STRATEGIES[name]
    except KeyError:
        _import_all()
        raise ConfigError(f"strategy.method: unknown '{name}'; allowed: {', '.join(sorted(STRATEGIES))}",
                          key="strategy.method") from None


def options_models() -> dict[str, type[StrategyOptions]]:
    """The options model of each registered strategy, by name (sorted)."""
    _import_all()
    return {name: STRATEGIES[name].Options for name in sorted(STRATEGIES)}


def _same_field(a: FieldInfo, b: FieldInfo) -> bool:
    return (a.annotation, a.default, a.default_factory, a.metadata, a.description) == \
        (b.annotation, b.default, b.default_factory, b.metadata, b.description)


def options_fields() -> dict[str, FieldInfo]:
    """Every option key of the registered strategies and its field (type, default, constraints).

    A key that several strategies declare must be the same field in each (share it through a
    common options class); a ``TypeError`` names the first that is not.
    """
    out: dict[str, FieldInfo] = {}
    owner: dict[str, str] = {}
    for name, model in options_models().items():
        for key, f in model.model_fields.items():
            if key in out and not _same_field(out[key], f):
                raise TypeError(f"strategy option {key!r} differs between {owner[key]!r} and {name!r}: "
                                f"{out[key]!r} vs {f!r}")
            out.setdefault(key, f)
            owner.setdefault(key, name)
    return out


def options_json_schema(name: str | None = None) -> dict:
    """JSON Schema of the options of strategy ``name`` (ConfigError if unknown), or ``{name: schema}``
    of every registered strategy when ``name`` is None."""
    if name is not None:
        return get_strategy(name).Options.model_json_schema()
    return {n: m.model_json_schema() for n, m in options_models().items()}


@register
class FreeInertial(Strategy):
    """``free-inertial``: start from the TRUE initial state and navigate with no
    aiding (the consistency check of the whole chain).

    Sigmas: a crude, honest open-loop bound from the IMU error model, per axis,
    that ignores the Schuler feedback (so it is conservative beyond a few
    minutes, when the true tilt error is bounded by the Schuler oscillation):

    * attitude: ``sqrt((b_g t)^2 + ARW^2 t)``, the white noises at least :data:`ARW_FLOOR_RPSS` and
      :data:`VRW_FLOOR_MPSPS` (an error-free IMU still leaves the strapdown's own discretisation);
    * velocity: ``sqrt((b_a t)^2 + (g b_g t^2 / 2)^2 + VRW^2 t)``;
    * position: ``sqrt((b_a t^2 / 2)^2 + (g b_g t^3 / 6)^2 + VRW^2 t^3 / 3)``;

    with ``b`` the repeatability and instability combined; and the attitude error that the gyro
    scale factor ``s``, its asymmetry ``a`` and the misalignment ``m`` turn a rotation into:
    about body axis ``j`` (roll: forward, pitch: left, heading: up) ``sqrt((s^2 + (a/2)^2) Theta_j^2
    + m^2 sum_{i != j} Theta_i^2)``, ``Theta_i`` the angle turned about body axis ``i`` (summed over
    the blocks of about 1 s, so that the noise does not add up); their norm in the tilt's velocity
    and position terms.  Without it a navigation-grade car that turned 180 deg ended
    0.0013 deg off at a 3.5e-5 deg sigma (population seed 1 member 206, 36 sigma).
    """

    name = "free-inertial"

    def __init__(self, ctx: AlignmentContext) -> None:
        super().__init__(ctx)
        if ctx.initial_state is None:  # a caller's bug, not user input: the runner always passes it
            raise ValueError("free-inertial needs AlignmentContext.initial_state (the true initial state)")
        self._t0 = ctx.initial_state.t_s
        self._sd = Strapdown(ctx.initial_state)
        self._g = float(normal_gravity(ctx.initial_state.lat_rad, ctx.initial_state.h_m))
        #: angle turned about each body axis (rad): the sum over the blocks of |their net rotation|
        self._turned_b = np.zeros(3)
        #: the attitude error's sensitivity to the gyro matrix error E (scale factor on the diagonal,
        #: misalignment off it): ``A[:, i, j] = sum_k C_nb,k[:, i] dtheta_k[j]`` (the error of increment k is
        #: ``E dtheta_k``, carried into [n] by the attitude then: ``psi_n = sum_ij E_ij A[:, i, j]``); and to the
        #: scale-factor asymmetry (the error ``(a_i / 2) |dtheta_k[i]|``): ``B[:, i] = sum_k C_nb,k[:, i]
        #: |dtheta_k[i]|``
        self._A = np.zeros((3, 3, 3))
        self._B = np.zeros((3, 3))

    def process(self, imu: Any, aids: Mapping[str, Any]) -> None:
        tr = self._sd.process(imu.t_s, imu.dtheta_b, imu.dv_b)
        if len(imu.t_s):
            a = np.asarray(imu.dtheta_b, float)
            self._turned_b += np.abs(a.sum(axis=0))
            self._A += np.einsum("kri,kj->rij", tr.C_nb, a)
            self._B += np.einsum("kri,ki->ri", tr.C_nb, np.abs(a))

    def rotation_attitude_cov_n(self) -> np.ndarray:
        """(3, 3) rad^2 -- covariance of the navigation-frame attitude error that the gyro scale factor ``s``,
        its asymmetry ``a`` and the misalignment ``m`` (independent per element) left from the rotations so far:
        ``sum_i s^2 A_ii A_ii^T + sum_{i != j} m^2 A_ij A_ij^T + sum_i (a / 2)^2 B_i B_i^T``.  A rotation carried
        by the attitude integrates to its chord, not its length: a full turn about the vertical leaves no
        misalignment tilt, a hull's rocking none that grows (the sum of |rotations| counted both)."""
        e = self.ctx.imu_errors
        w = np.full((3, 3), e.gyro_misalignment_rad**2)
        np.fill_diagonal(w, e.gyro_scale_factor**2)
        P = np.einsum("ij,rij,qij->rq", w, self._A, self._A)
        return P + (0.5 * e.gyro_scale_factor_asymmetry) ** 2 * (self._B @ self._B.T)

    def rotation_attitude_sigma(self) -> float:
        """One-sigma attitude error (rad) that the gyro scale factor, its asymmetry and the misalignment
        left from the rotations so far (see the class docstring)."""
        e = self.ctx.imu_errors
        k = math.sqrt(e.gyro_scale_factor**2 + (0.5 * e.gyro_scale_factor_asymmetry) ** 2
                      + 2.0 * e.gyro_misalignment_rad**2)
        return k * float(np.linalg.norm(self._turned_b))

    def rotation_attitude_sigmas_b(self) -> np.ndarray:
        """The same per body axis (3,) rad, FLU: about axis ``j`` the scale factor's ``s Theta_j`` and the
        misalignment's ``m Theta_i`` of the rotations about the two other axes (a turn about the vertical
        leaves ``s Theta`` in heading but only ``m Theta`` in roll and pitch)."""
        e = self.ctx.imu_errors
        ks2 = e.gyro_scale_factor**2 + (0.5 * e.gyro_scale_factor_asymmetry) ** 2
        th2 = self._turned_b**2
        return np.sqrt(ks2 * th2 + e.gyro_misalignment_rad**2 * (th2.sum() - th2))

    def estimate(self) -> Estimate:
        s = self._sd.state
        e = self.ctx.imu_errors
        t = s.t_s - self._t0
        bg, ba = e.gyro_bias_total_rps, e.accel_bias_total_mps2
        rot = self.rotation_attitude_sigma()
        arw, vrw = max(e.gyro_arw_rpss, ARW_FLOOR_RPSS), max(e.accel_vrw_mpsps, VRW_FLOOR_MPSPS)
        att0 = (bg * t) ** 2 + arw**2 * t
        # the rotation term in roll, pitch and heading: the navigation-frame covariance through the Euler angles'
        # Jacobian at the end (numerical: a small rotation of [n] about each axis)
        eps = 1e-7
        eul = dcm_to_euler(s.C_nb)
        J = np.empty((3, 3))
        for k in range(3):
            d = np.zeros(3)
            d[k] = eps
            de = np.asarray(dcm_to_euler(rotvec_to_dcm(d) @ s.C_nb)) - eul
            J[:, k] = (de + math.pi) % (2.0 * math.pi) - math.pi
        J /= eps
        var_rot = np.diag(J @ self.rotation_attitude_cov_n() @ J.T)
        s_r, s_p, s_h = (math.sqrt(att0 + float(x)) for x in var_rot)
        vel = math.sqrt((ba * t) ** 2 + (self._g * bg * t * t / 2) ** 2 + vrw**2 * t
                        + (self._g * rot * t) ** 2)
        pos = math.sqrt((ba * t * t / 2) ** 2 + (self._g * bg * t**3 / 6) ** 2 + vrw**2 * t**3 / 3
                        + (self._g * rot * t * t / 2) ** 2)
        roll, pitch, heading = (float(x) for x in dcm_to_euler(s.C_nb))
        return Estimate(s.t_s, roll, pitch, heading, s_r, s_p, s_h, C_nb=s.C_nb, v_n=s.v_n, lat_rad=s.lat_rad,
                        lon_rad=s.lon_rad, h_m=s.h_m, velocity_sigma_mps=vel, position_sigma_m=pos)
