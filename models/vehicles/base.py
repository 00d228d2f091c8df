"""MuJoCo vehicle base class: C-level multi-step simulation between control updates.

A vehicle is an MJCF model whose main body carries an ``imu`` site (FLU axes,
defining the body frame [b]) and is attached to the world by a free joint, plus
a closed-loop driver implemented by the subclass.  The MuJoCo world is the
navigation frame [n] (NWU) at the scenario origin.

What every driver shares lives in :mod:`.driver`: the plan checks against the
vehicle's :class:`~alignlab.models.vehicles.driver.VehicleLimits` (class attribute
``LIMITS``, or :meth:`MujocoVehicle.plan_limits` where options change them) and
the :class:`~alignlab.models.vehicles.driver.ManoeuvreScheduler` that runs the
plan; the subclass holds the physics and its control law.

Stepping
--------
Controllers run at ``control_hz``; their outputs are held between updates.
Between two updates the physics is advanced by a numba-compiled loop that
calls MuJoCo's C ``mj_step`` directly (by its C symbol, on the same
``mjModel``/``mjData``), writes each step's controls into ``mjData.ctrl`` /
``eq_active`` and copies ``qpos``/``qvel`` out after each step: one compiled
call per control period (or per long constant-control segment such as a
braked hold).  ``mujoco.rollout`` does the same but costs ~20 us per call
(about +10 % at 10 steps per call), which broke the speed budget.  The
sequence of ``mj_step`` calls is exactly that of ``mj_step(m, d, nstep=N)``,
so results are bit-identical to raw stepping with the same controls and do not
depend on how a run is split into chunks.  Per-step disturbance inputs (e.g.
engine vibration) are precomputed as per-step controls for the whole chunk
(vectorised).  No Python runs per physics step.

State-dependent external forces (buoyancy against the wave surface, hydrodynamic
damping, wind drag, an on-board flight controller) are computed inside the same
compiled loop: a subclass sets ``_force_fn`` to a numba function
``f(t, qpos, qvel, ctrl, P, W, x, xfrc)`` that writes ``mjData.xfrc_applied``
(world-frame force and torque at each body's centre of mass) before every
``mj_step``; ``P`` (1-D parameters and kernel state), ``W`` (2-D, e.g. wave
components) are the vehicle's arrays and ``x`` the step's row of per-step inputs
precomputed for the chunk by :meth:`MujocoVehicle._force_inputs` (vectorised,
e.g. gusts).  Each kernel and its loop (:func:`register_forced_loop`) are cached on disk (compiled once, ~2 s).

Kinematics of the IMU site are computed (vectorised) from the stored states:
the free-joint position/quaternion/velocity of the main body and the fixed
site offset.  This is exact for a rigid body and, unlike MJCF sensor values
recorded by a rollout (evaluated at the start of each step, before
integration), refers to the same instant as the state after each step.

Frozen state
------------
A subclass may declare the vehicle frozen (e.g. a parked car with the engine
off whose physics has converged to rest): the state is then held exactly
constant without stepping the physics, which removes the ~1e-12 numerical
residual motion of soft contacts.

Failures
--------
Any MuJoCo warning (bad qacc, bad control, contact buffer full, ...) or a
non-finite state raises :class:`~alignlab.models.errors.SimulationError`.

Physics guard
-------------
After every chunk (and the settling pre-roll) the main body's states are checked,
vectorised, against the vehicle's :class:`GuardLimits` (class attribute ``GUARD``;
dm_control's ``PhysicsError`` is the model): an exploding state (speed, rate), a
capsized or flipped vehicle (roll or pitch beyond the limit), a car airborne (its
body risen off the floor) or sliding sideways, a quadrotor crashed (on the floor at
impact speed).  The first offending state raises
:class:`~alignlab.models.errors.PhysicsGuardError` naming the time and the cause:
a truth no real vehicle would produce never reaches a strategy.
"""

from __future__ import annotations

import dataclasses
import math
import os
from importlib import resources
from typing import ClassVar

import mujoco
import numpy as np
from numpy.typing import NDArray

from alignlab.models import jit
from alignlab.models.cache import digest, load_floats, store_floats
from alignlab.models.errors import ConfigError, PhysicsGuardError, SimulationError
from alignlab.models.rotations import quat_to_dcm
from alignlab.models.truth import Kinematics
from alignlab.models.vehicles import COMMON_SITES
from alignlab.models.vehicles.driver import ManoeuvreScheduler, VehicleLimits, check_plan, wrap_angle_rad
from alignlab.models.vehicles.manoeuvres import Manoeuvre
from alignlab.models.vehicles.options import check_number

_WARNINGS = [str(k)[len("mjWARN_"):] for k in mujoco.mjtWarning.__members__ if k != "mjNWARNING"]


def _mj_step_symbol(numba):
    """numba's type of MuJoCo's C ``mj_step(const mjModel*, mjData*)``, called by symbol from the compiled
    loops (the addresses passed as 64-bit integers: the same C calling convention as pointers).  A symbol,
    not a ctypes function pointer (an address baked into the code), so that the loops are cached on disk
    (``cache=True``) and a warm process does not recompile them (~2 s each).  Made when the first kernel
    is loaded (:mod:`alignlab.models.jit`: importing numba and llvmlite costs ~0.3-1 s of start-up)."""
    import llvmlite.binding as llvm_binding  # with numba, at the first kernel (see above)

    llvm_binding.load_library_permanently(
        os.path.join(os.path.dirname(mujoco.__file__), f"libmujoco.so.{mujoco.__version__}"))
    t = numba.core.types
    return t.ExternalFunction("mj_step", t.void(t.intp, t.intp))


_mj_step = jit.Lazy(_mj_step_symbol)


@jit.njit(nogil=True, cache=True, inline="always")
def quat_to_matrix_rows(qw, qx, qy, qz):  # pragma: no cover - compiled
    """The rotation matrix of a unit quaternion (scalar first, MuJoCo's convention) as its nine
    entries row by row, ``(r00, r01, r02, r10, ..., r22)``: the body-to-world matrix of a free
    joint's ``qpos[3:7]``, for the compiled force kernels."""
    return (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy),
            2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx),
            2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy))


@jit.njit(nogil=True, cache=True, inline="always")
def _hold_equalities(u, eq_active):  # pragma: no cover - compiled
    """``eq_active`` from the held controls' equality columns (after the ``nu`` actuator columns)."""
    nu = u.shape[0] - eq_active.shape[0]
    for i in range(eq_active.shape[0]):
        eq_active[i] = u[nu + i] != 0.0


@jit.njit(nogil=True, cache=True, inline="always")
def _step_controls(U, t, u, ctrl):  # pragma: no cover - compiled
    """The actuator controls of step t: per-step disturbance ``U[t]`` plus the held ``u``."""
    for i in range(ctrl.shape[0]):
        ctrl[i] = U[t, i] + u[i]


@jit.njit(nogil=True, cache=True, inline="always")
def _store_state(out, t, qpos, qvel):  # pragma: no cover - compiled
    """Row t of ``out`` = [qpos, qvel]."""
    nq = qpos.shape[0]
    for i in range(nq):
        out[t, i] = qpos[i]
    for i in range(qvel.shape[0]):
        out[t, nq + i] = qvel[i]


@jit.njit(nogil=True, cache=True)
def _run_steps(m_addr, d_addr, U, u, ctrl, eq_active, qpos, qvel, out):  # pragma: no cover - compiled
    """``len(U)`` calls of ``mj_step``; the controls of step t are ``U[t] + u`` =
    [ctrl (nu), eq_active (neq)] (per-step disturbance + held controls);
    row t of out = [qpos, qvel] after step t."""
    _hold_equalities(u, eq_active)
    for t in range(U.shape[0]):
        _step_controls(U, t, u, ctrl)
        _mj_step(m_addr, d_addr)
        _store_state(out, t, qpos, qvel)


@jit.njit(nogil=True, cache=False)
def _run_steps_forced(m_addr, d_addr, U, u, ctrl, eq_active, qpos, qvel, xfrc, out, force_fn, t0, dt, P, W,
                      X):  # pragma: no cover - compiled
    """As :func:`_run_steps`, with state-dependent external forces: before each
    ``mj_step`` the compiled ``force_fn(t, qpos, qvel, ctrl, P, W, X[t], xfrc)``
    writes ``mjData.xfrc_applied`` (and may overwrite controls, e.g. an on-board
    flight controller).  ``t`` is the time of the state being stepped (s)."""
    _hold_equalities(u, eq_active)
    for t in range(U.shape[0]):
        _step_controls(U, t, u, ctrl)
        force_fn(t0 + t * dt, qpos, qvel, ctrl, P, W, X[t], xfrc)
        _mj_step(m_addr, d_addr)
        _store_state(out, t, qpos, qvel)


_LOOK_UP = object()      # MujocoVehicle._run: look the force kernel up

#: force kernel -> its own compiled loop (:func:`register_forced_loop`): a loop that takes the kernel as an
#: argument cannot be cached on disk (the kernel's type names its address), one that calls it directly can
_FORCED_LOOPS: dict = {}


def register_forced_loop(force_fn, loop) -> None:
    """Use ``loop`` (cached, ``loop(m, d, U, u, ctrl, eq_active, qpos, qvel, xfrc, out, t0, dt, P, W, X)``,
    the body of :func:`_run_steps_forced` calling ``force_fn`` directly) for the force kernel ``force_fn``."""
    _FORCED_LOOPS[jit.key(force_fn)] = loop

#: the MuJoCo options a scenario may override (``[simulation] mujoco``), and their enumerations
SOLVER_OPTION_ENUMS: dict[str, dict[str, int]] = {
    "solver": {"pgs": int(mujoco.mjtSolver.mjSOL_PGS), "cg": int(mujoco.mjtSolver.mjSOL_CG),
               "newton": int(mujoco.mjtSolver.mjSOL_NEWTON)},
    "cone": {"pyramidal": int(mujoco.mjtCone.mjCONE_PYRAMIDAL), "elliptic": int(mujoco.mjtCone.mjCONE_ELLIPTIC)},
    "integrator": {"euler": int(mujoco.mjtIntegrator.mjINT_EULER), "rk4": int(mujoco.mjtIntegrator.mjINT_RK4),
                   "implicit": int(mujoco.mjtIntegrator.mjINT_IMPLICIT),
                   "implicitfast": int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST)},
}
SOLVER_OPTION_NUMBERS = ("iterations", "ls_iterations", "tolerance", "ls_tolerance", "noslip_iterations",
                         "noslip_tolerance", "impratio")


def apply_solver_options(opt, solver: dict | None) -> None:
    """Write MuJoCo option overrides into ``opt`` (an ``MjSpec.option`` or ``MjModel.opt``):
    ``solver`` / ``cone`` / ``integrator`` by name (lower case, as in MJCF), the numbers of
    :data:`SOLVER_OPTION_NUMBERS` as they are; ConfigError naming ``simulation.mujoco.KEY``."""
    for key, value in (solver or {}).items():
        if value is None:
            continue
        if key in SOLVER_OPTION_ENUMS:
            names = SOLVER_OPTION_ENUMS[key]
            if value not in names:
                raise ConfigError(f"simulation.mujoco.{key} must be one of {', '.join(names)}, got {value!r}",
                                  key=f"simulation.mujoco.{key}")
            setattr(opt, key, names[value])
        elif key in SOLVER_OPTION_NUMBERS:
            setattr(opt, key, value)
        else:
            raise ConfigError(f"simulation.mujoco.{key}: unknown key; allowed: "
                              f"{', '.join([*SOLVER_OPTION_ENUMS, *SOLVER_OPTION_NUMBERS])}",
                              key=f"simulation.mujoco.{key}")


@dataclasses.dataclass(frozen=True)
class GuardLimits:
    """The envelope a vehicle's physics and driver are built for (:meth:`MujocoVehicle.guard`).

    Angles of the main body's axes against the world vertical (roll ``atan2(R21, R22)``,
    pitch ``-asin(R20)``, ``R`` body to world), so a car on a 20 deg slope reads 20 deg.
    None: not checked.

    Attributes
    ----------
    max_roll_deg, max_pitch_deg : float or None, deg -- beyond: ``capsized`` (boat) / ``flipped``
    tilt_cause : str -- the name of that cause for this kind
    max_speed_mps, max_rate_dps : float -- beyond: ``exploding`` (no vehicle here comes near)
    max_rise_m : float or None, m -- the main body risen this far off its rest height along the
        support normal: ``airborne``
    max_sideslip_mps : float or None, m/s -- the main body's velocity along its own y axis: ``sliding``
    floor_z_m, max_impact_mps : float or None -- the main body below ``floor_z_m`` (m, world z of
        its centre of mass when touching the floor) descending faster than ``max_impact_mps``: ``crashed``
    """

    max_roll_deg: float | None = None
    max_pitch_deg: float | None = None
    tilt_cause: str = "flipped"
    max_speed_mps: float = 150.0
    max_rate_dps: float = 3600.0
    max_rise_m: float | None = None
    max_sideslip_mps: float | None = None
    floor_z_m: float | None = None
    max_impact_mps: float | None = None


class MujocoVehicle:
    """Base class of the MuJoCo vehicles (car, boat, quadrotor).

    Subclasses check their plan against their limits, build the model (:meth:`_load_spec`),
    call :meth:`_init_sim`, settle the model and implement :meth:`_update` (the control law)
    and optionally :meth:`_disturbance` and :meth:`_extras`.

    Attributes
    ----------
    kind : str -- ``car`` | ``boat`` | ``quadrotor``
    limits : VehicleLimits -- what this vehicle's driver can do (with its options)
    physics_hz, physics_dt : float -- physics rate (Hz) and step (s)
    control_hz : float -- controller rate (Hz)
    model, data : mujoco.MjModel, mujoco.MjData
    sensor_sites : dict of ndarray, shape (3,), m -- lever arm of each sensor
        site from the IMU site, in the IMU frame [b] (FLU).
    imu_site_body_m : ndarray, shape (3,), m -- the IMU site in the main body's frame
    wheel_radius_m : float or None, m -- rolling radius of the wheels an odometer reads (None: no wheels)
    engine_on : bool -- the engine runs (its magnetic field, its vibration)
    """

    kind: ClassVar[str] = ""
    #: what the driver can do (subclasses; :meth:`plan_limits` may adapt it to the options)
    LIMITS: ClassVar[VehicleLimits]
    #: compiled per-step external forces (numba function, see :func:`_run_steps_forced`), or None
    _force_fn: ClassVar = None
    #: name of the body that carries the IMU site and the free joint
    main_body: ClassVar[str] = "chassis"
    #: sites whose lever arms go into ``sensor_sites``
    site_names: ClassVar[tuple[str, ...]] = COMMON_SITES
    #: rolling radius of the wheels an odometer reads, m (None: no wheels)
    wheel_radius_m: ClassVar[float | None] = None
    #: chassis |qvel| (m/s, rad/s) below which a resting vehicle may be frozen
    REST_TOL: ClassVar[float] = 1e-8
    #: numeric constructor options and their ranges [lo, hi], checked when a vehicle is built from
    #: Python (a scenario's ``[vehicle]`` is validated by :mod:`.options` first)
    OPTION_RANGES: ClassVar[dict[str, tuple[float, float]]] = {"heading_deg": (-720, 720), "gravity_mps2": (1, 20)}
    #: the physics guard's envelope (:class:`GuardLimits`; subclasses set their own)
    GUARD: ClassVar[GuardLimits] = GuardLimits()
    #: the support surface's unit normal in the world (the floor of a car on a slope), for ``max_rise_m``
    support_normal: NDArray = np.array([0.0, 0.0, 1.0])
    engine_on: bool = False
    limits: VehicleLimits

    # ------------------------------------------------------------- plan checks
    @classmethod
    def plan_limits(cls, **options: object) -> VehicleLimits:
        """The limits of this vehicle kind with these ``[vehicle]`` options (default: ``LIMITS``)."""
        return cls.LIMITS

    @classmethod
    def check_options(cls, **options: object) -> None:
        """ConfigError for options the physics cannot support (no model is built); default: none."""

    @classmethod
    def check_plan(cls, manoeuvres: list[Manoeuvre], **options: object) -> float:
        """ConfigError, naming the manoeuvre's key path, if this vehicle with these ``[vehicle]``
        options (and ``physics_hz``) cannot do the plan; no model is built (scenario validation).

        Returns
        -------
        float : the planned forward speed at the end of the plan, m/s
        """
        cls.check_options(**options)
        return check_plan(list(manoeuvres), cls.plan_limits(**options))

    @classmethod
    def _check_ranges(cls, **values: object) -> None:
        """ConfigError naming ``vehicle.NAME`` unless each value is a number in ``OPTION_RANGES[NAME]``."""
        for name, value in values.items():
            lo, hi = cls.OPTION_RANGES[name]
            check_number(f"vehicle.{name}", value, lo, hi)

    @classmethod
    def _load_spec(cls, gravity_mps2: float, solver: dict | None = None) -> mujoco.MjSpec:
        """This kind's MJCF model (``KIND.xml``, package data) with the site's gravity and the
        MuJoCo option overrides ``solver`` (:func:`apply_solver_options`)."""
        path = resources.files("alignlab.models.vehicles").joinpath(f"{cls.kind}.xml")
        with resources.as_file(path) as p:
            spec = mujoco.MjSpec.from_file(str(p))
        spec.option.gravity = [0.0, 0.0, -float(gravity_mps2)]
        apply_solver_options(spec.option, solver)
        return spec

    # ------------------------------------------------------------------ set-up
    def _init_sim(self, model: mujoco.MjModel, manoeuvres: list[Manoeuvre], physics_hz: float,
                  control_hz: float) -> None:
        """Common set-up once the subclass has compiled its model."""
        if not (np.isfinite(physics_hz) and physics_hz > 0):
            raise ConfigError(f"vehicle.physics_hz must be > 0, got {physics_hz!r}", key="vehicle.physics_hz")
        if not (np.isfinite(control_hz) and 0 < control_hz <= physics_hz):
            raise ConfigError(f"vehicle.control_hz must be in (0, physics_hz={physics_hz:g}], got {control_hz!r}",
                              key="vehicle.control_hz")
        ratio = physics_hz / control_hz
        if abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise ConfigError(f"vehicle.control_hz must divide physics_hz={physics_hz:g}, got {control_hz!r}",
                              key="vehicle.control_hz")
        self.physics_hz = float(physics_hz)
        self.physics_dt = 1.0 / self.physics_hz
        self.control_hz = float(control_hz)
        self._ctrl_every = int(round(ratio))
        self.model = model
        model.opt.timestep = self.physics_dt
        # a diverging step must leave NaN in the state (detected), not silently reset the model
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        self.data = mujoco.MjData(model)
        # fixed addresses / views into mjModel and mjData (their buffers never move)
        self._m_addr, self._d_addr = int(model._address), int(self.data._address)
        self._d_views = (self.data.ctrl, self.data.eq_active, self.data.qpos, self.data.qvel)
        self._schedule = ManoeuvreScheduler(manoeuvres, self._ctrl_every, self.physics_dt, self.heading0_rad)

        body = model.body(self.main_body)
        jnt = body.jntadr[0]
        if body.jntnum[0] < 1 or model.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError(f"body {self.main_body!r} must have a free joint")
        self._qadr = 1 + int(model.jnt_qposadr[jnt])               # offsets into the FULLPHYSICS state
        self._vadr = 1 + model.nq + int(model.jnt_dofadr[jnt])
        imu = model.site("imu")
        if imu.bodyid[0] != body.id:
            raise ValueError("the imu site must be on the main body")
        self.imu_site_body_m = np.array(imu.pos, dtype=float)      # IMU site position in the body frame, m
        self._C_body_imu = quat_to_dcm(np.array(imu.quat, dtype=float))
        self.sensor_sites: dict[str, NDArray] = {}
        for name in self.site_names:
            s = model.site(name)
            if s.bodyid[0] != body.id:
                raise ValueError(f"site {name!r} must be on the main body")
            self.sensor_sites[name] = self._C_body_imu.T @ (np.array(s.pos, dtype=float) - self.imu_site_body_m)

        self._nstate = model.nq + model.nv                         # state row: [qpos, qvel]
        self._qadr = int(model.jnt_qposadr[jnt])                   # chassis pose in a state row
        self._vadr = model.nq + int(model.jnt_dofadr[jnt])         # chassis velocity in a state row
        self._nctrl = model.nu + model.neq                         # control row: [ctrl, eq_active]
        self._state = np.zeros((1, self._nstate))
        self._u = np.zeros(self._nctrl)                            # held controls (0 in disturbance columns)
        self._k = 0                                                # physics steps since t = 0
        self._valid_until = 0                                      # step index of the next control update
        self._frozen = False
        self._rest_last = np.inf                                   # last chassis |qvel| of a rest check
        self._psi_u = self.heading0_rad                            # unwrapped measured heading, rad
        self._R9 = np.zeros(9)                                     # scratch: main-body rotation matrix
        self._raw_data: mujoco.MjData | None = None
        self._bufs: tuple | None = None
        # external-force kernel parameters (subclasses with a _force_fn fill them)
        self._P = np.zeros(1)                                      # parameters / kernel state
        self._W = np.zeros((1, 1))                                 # e.g. wave components

    def _capture_state(self) -> None:
        """Take the current ``self.data`` state (after settling) as the state at t = 0."""
        self._state = np.concatenate([self.data.qpos, self.data.qvel])[None]
        self._check_warnings()
        self._check(self._state, "settling")
        if not hasattr(self, "_rest_pos"):        # the first capture: the rest position (max_rise_m)
            self._rest_pos = self._state[0, self._qadr:self._qadr + 3].copy()
        self.guard(self._state, np.zeros(1))

    def _run(self, U: NDArray, out: NDArray, k: int | None = None, X: NDArray | None = None,
             fn=_LOOK_UP) -> None:
        """Step the physics ``len(U)`` times from ``self.data`` (the state at physics step ``k``)
        with the held controls ``self._u`` plus the per-step disturbance controls ``U`` and,
        for a vehicle with a force kernel, the per-step external inputs ``X`` (shape (n, nx)).
        ``fn``: the force kernel if the caller has it already (:meth:`_force_kernel`, None for none)."""
        if fn is _LOOK_UP:
            fn = self._force_kernel()
        if fn is None:
            _run_steps(self._m_addr, self._d_addr, U, self._u, *self._d_views, out)
            return
        if X is None:
            X = np.zeros((len(U), 1))
        k = self._k if k is None else k
        loop = _FORCED_LOOPS.get(jit.key(fn))
        if loop is not None:
            loop(self._m_addr, self._d_addr, U, self._u, *self._d_views, self.data.xfrc_applied, out,
                 k * self.physics_dt, self.physics_dt, self._P, self._W, X)
            return
        _run_steps_forced(self._m_addr, self._d_addr, U, self._u, *self._d_views, self.data.xfrc_applied, out,
                          jit.compiled(fn), k * self.physics_dt, self.physics_dt, self._P, self._W, X)

    def _cached_pre_roll(self, fn, *args) -> float:
        """``fn(*args)``, a deterministic pre-roll of ``self.data`` by plain ``mj_step`` calls (settling)
        that returns a float, or its outcome from the on-disk cache (:mod:`alignlab.models.cache`).

        The entry is keyed by MuJoCo's version, the compiled model (its MJB bytes: options, gravity,
        equality data...), the integration state before, ``args`` and the code of ``fn``; it holds the
        float and MuJoCo's integration state after (``mjSTATE_INTEGRATION``, with which ``mj_step``
        continues bit for bit as if the pre-roll had run in this process).  ``fn`` must step
        ``self.data`` with MuJoCo only (no Python state of its own, no force kernel).
        """
        m, d = self.model, self.data
        sig = int(mujoco.mjtState.mjSTATE_INTEGRATION)
        state = np.empty(mujoco.mj_stateSize(m, sig))
        mujoco.mj_getState(m, d, state, sig)
        mjb = np.empty(mujoco.mj_sizeModel(m), dtype=np.uint8)
        mujoco.mj_saveModel(m, None, mjb)
        code = getattr(fn, "__func__", fn).__code__
        key = digest("pre-roll-v1", mujoco.__version__, self.kind, code.co_code, repr(code.co_consts),
                     repr(code.co_names), repr(args), mjb.tobytes(), state.tobytes())
        name = f"pre_roll_{self.kind}_{key}.bin"
        got = load_floats(name, state.size + 1)
        if got is not None:
            mujoco.mj_setState(m, d, np.ascontiguousarray(got[1:]), sig)
            return float(got[0])
        out = float(fn(*args))
        mujoco.mj_getState(m, d, state, sig)
        store_floats(name, np.concatenate([[out], state]))
        return out

    def _force_kernel(self):
        """The force kernel of this vehicle (instance attribute, else class attribute), or None."""
        return vars(self).get("_force_fn") or type(self).__dict__.get("_force_fn") or \
            next((c.__dict__["_force_fn"] for c in type(self).__mro__ if c.__dict__.get("_force_fn")), None)

    def _load_state(self, row: NDArray) -> None:
        """Write a state row [qpos, qvel] into ``self.data`` (e.g. when leaving a frozen state)."""
        nq = self.model.nq
        self.data.qpos[:] = row[:nq]
        self.data.qvel[:] = row[nq:]

    @property
    def state(self) -> NDArray:
        """The current physics state row ``[qpos, qvel]`` (a copy), shape (nq + nv,)."""
        return self._state[0].copy()

    def set_state(self, row: NDArray) -> None:
        """Continue from the physics state row ``[qpos, qvel]`` (shape (nq + nv,)), e.g. a perturbed
        equilibrium for a free-decay test; the driver and the plan carry on as they were."""
        row = np.asarray(row, dtype=float).reshape(self._nstate)
        self._state = row[None].copy()
        self._load_state(row)

    def _freeze(self) -> None:
        """Hold the current state exactly, at zero velocity, without stepping the physics."""
        self._rest_last = np.inf
        self._state = self._state.copy()
        self._state[0, self.model.nq:] = 0.0
        self._frozen = True

    def _came_to_rest(self, S: NDArray) -> bool:
        """Rest check of a vehicle standing still (braked, parked): True once the chassis motion of
        state row ``S[0]`` has decayed to the solver floor (below 1e-11, or below ``REST_TOL`` and
        no longer decaying since the last check)."""
        resid = float(np.abs(S[0, self._vadr:self._vadr + 6]).max())
        last, self._rest_last = self._rest_last, resid
        return resid < 1e-11 or (resid < self.REST_TOL and resid > 0.8 * last)

    def _measure_body(self, S: NDArray) -> tuple[list[float], list[float], float, float]:
        """The main body at state row ``S[0]``, for a control update: its rotation matrix (body to
        world, 9 floats row by row), its velocity ``[vx, vy, vz]`` (world, m/s) and rate
        ``[wx, wy, wz]`` (body, rad/s) as 6 floats, the unwrapped heading (rad) and the heading rate
        (rad/s, clockwise positive).

        Runs at every control update, so it uses MuJoCo's own C quaternion conversion
        (``mju_quat2Mat``, same convention as :func:`~alignlab.models.rotations.quat_to_dcm`)
        on scalars rather than the vectorised numpy routine (~30 us per call).
        """
        qa, va = self._qadr, self._vadr
        mujoco.mju_quat2Mat(self._R9, S[0, qa + 3:qa + 7])
        R = self._R9.tolist()
        w6 = S[0, va:va + 6].tolist()
        psi = math.atan2(-R[3], R[0])
        self._psi_u += wrap_angle_rad(psi - self._psi_u)
        psidot = -(R[6] * w6[3] + R[7] * w6[4] + R[8] * w6[5])
        return R, w6, self._psi_u, psidot

    # ------------------------------------------------------------ plan access
    @property
    def manoeuvres(self) -> list[Manoeuvre]:
        """The plan (a copy)."""
        return list(self._schedule.plan)

    @property
    def manoeuvre_index(self) -> int:
        """Index of the manoeuvre being executed (``len(plan)`` once finished)."""
        return self._schedule.index

    @property
    def manoeuvre_name(self) -> str:
        """Kind of the current manoeuvre, or ``"finished"``."""
        s = self._schedule
        return "finished" if s.finished else s.plan[s.index].kind

    @property
    def finished(self) -> bool:
        """True once the plan is exhausted (the vehicle then holds its last state)."""
        return self._schedule.finished

    @property
    def t_s(self) -> float:
        """Simulated time since t = 0, s."""
        return self._k * self.physics_dt

    def append_manoeuvres(self, ms: list[Manoeuvre]) -> None:
        """Append manoeuvres to the plan: ConfigError if this vehicle cannot do the whole plan."""
        ms = list(ms)
        check_plan(self._schedule.plan + ms, self.limits)
        # re-plan at the next control tick (a long hold segment may be pending)
        e = self._ctrl_every
        self._valid_until = min(self._valid_until, -(-self._k // e) * e)
        self._schedule.extend(ms)

    # --------------------------------------------------------- subclass hooks
    def _update(self, k: int) -> int:
        """Control update at physics step ``k``: set ``self._u`` / ``self._frozen``
        and return how many steps these controls hold (>= 1)."""
        raise NotImplementedError

    def _disturbance(self, k0: int, out: NDArray) -> None:
        """Write per-step disturbance controls for steps ``k0+1 .. k0+n`` into
        ``out`` (shape (n, nctrl)); columns not disturbed must stay zero."""

    def _step_times(self, k0: int, n: int) -> NDArray:
        """Times (s) of the physics steps ``k0 .. k0+n-1``, shape (n,)."""
        return (k0 + np.arange(n)) * self.physics_dt

    def _tone_phase(self, k0: int, n: int, freq_hz: float, phase_rad: float) -> NDArray:
        """Phase (rad) ``2 pi f t + phase`` of a periodic disturbance (engine, rotors) at the physics
        steps ``k0 .. k0+n-1``, shape (n,)."""
        return 2.0 * math.pi * freq_hz * self._step_times(k0, n) + phase_rad

    def _force_inputs(self, k0: int, n: int) -> NDArray | None:
        """Per-step inputs of the force kernel for steps ``k0 .. k0+n-1`` (e.g. the
        wind with its gusts), shape (n, nx), vectorised; None if the kernel needs none."""
        return None

    def _extras(self, states: NDArray) -> dict[str, NDArray]:
        """Vehicle-specific per-step signals from the states, shape (n, nstate)."""
        return {}

    # ---------------------------------------------------------------- stepping
    def initial(self) -> Kinematics:
        """IMU-site kinematics at t = 0 (length 1), after settling."""
        kin = self._kinematics(self._state, np.zeros(1))
        ex = self._extras(self._state)
        ex["manoeuvre_index"] = np.array([self._schedule.index])
        return Kinematics(kin[0], kin[1], kin[2], kin[3], ex)

    def _buffers(self, n: int) -> tuple[NDArray, NDArray, NDArray]:
        if self._bufs is None or self._bufs[0].shape[0] != n:
            self._bufs = (np.empty((n, self._nstate)), np.empty((n, self._nctrl)), np.empty(n, dtype=np.int64))
        return self._bufs

    def step(self, n_steps: int) -> Kinematics:
        """Advance ``n_steps`` physics steps executing the plan.

        Returns
        -------
        Kinematics of length ``n_steps`` -- the IMU site after each step, with
        extras (``manoeuvre_index`` and the vehicle's own signals).
        """
        n = int(n_steps)
        if n < 1:
            raise ValueError(f"n_steps must be >= 1, got {n_steps!r}")
        S, U, MI = self._buffers(n)
        U.fill(0.0)
        self._disturbance(self._k, U)
        fn = self._force_kernel()                                    # once per chunk, not per control period
        X = self._force_inputs(self._k, n) if fn is not None else None
        if not np.isfinite(U).all() or (X is not None and not np.isfinite(X).all()):
            raise SimulationError(f"{self.kind}: non-finite disturbance input after t = {self.t_s:.3f} s")
        prev = self._state
        i = 0
        while i < n:
            if self._k + i >= self._valid_until:
                self._state = prev
                was_frozen = self._frozen
                hold = self._update(self._k + i)
                prev = self._state                                   # the driver may freeze (replace) it
                if was_frozen and not self._frozen:
                    self._load_state(prev[0])
                self._valid_until = self._k + i + max(1, int(hold))
            j = min(n, self._valid_until - self._k)
            MI[i:j] = self._schedule.index
            if self._frozen:
                S[i:j] = prev[0]
            else:
                self._run(U[i:j], S[i:j], self._k + i, None if X is None else X[i:j], fn)
            prev = S[j - 1:j]
            i = j
        # MuJoCo's warning counters accumulate over the chunk (bad controls included) and its
        # auto-reset is disabled, so that a divergence leaves NaN in the state
        self._check_warnings()
        self._check(S, "stepping")
        t = self._step_times(self._k + 1, n)
        self.guard(S, t)
        self._state = S[n - 1:n].copy()
        self._k += n
        pos, C, v = self._kinematics(S, t)[1:]
        ex = self._extras(S)
        ex["manoeuvre_index"] = MI.copy()
        return Kinematics(t, pos, C, v, ex)

    def raw_step(self, n_steps: int) -> None:
        """Raw ``mj_step(m, d, nstep=n)`` of the same model from the current state with the
        current controls held constant (no driver, no data extraction): the speed reference."""
        if self._raw_data is None:
            d = self._raw_data = mujoco.MjData(self.model)
            d.qpos[:] = self._state[0, :self.model.nq]
            d.qvel[:] = self._state[0, self.model.nq:]
            d.ctrl[:] = self._u[:self.model.nu]
            d.eq_active[:] = self._u[self.model.nu:] != 0
        mujoco.mj_step(self.model, self._raw_data, nstep=int(n_steps))

    # ------------------------------------------------------------- internals
    def _kinematics(self, S: NDArray, t: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        S = np.atleast_2d(S)
        q = S[:, self._qadr:self._qadr + 7]
        w = S[:, self._vadr:self._vadr + 6]
        R = quat_to_dcm(q[:, 3:7])
        pos = q[:, :3] + R @ self.imu_site_body_m
        v = w[:, :3] + np.einsum("kij,kj->ki", R, np.cross(w[:, 3:6], self.imu_site_body_m))
        C = R @ self._C_body_imu
        return t, pos, C, v

    def _check_warnings(self) -> None:
        w = self.data.warning
        for i, name in enumerate(_WARNINGS):
            if w[i].number:
                raise SimulationError(
                    f"{self.kind}: MuJoCo warning {name} (index {w[i].lastinfo}) before t = {self.t_s:.3f} s + "
                    f"this chunk (physics step {self.physics_dt:g} s): the simulation diverged or an input is invalid")

    def guard(self, S: NDArray, t: NDArray) -> None:
        """The physics guard (module docstring): :class:`~alignlab.models.errors.PhysicsGuardError` at
        the first state row of ``S`` (shape (n, nstate), times ``t`` s) outside :attr:`GUARD`."""
        g = self.GUARD
        S = np.atleast_2d(S)
        q = S[:, self._qadr + 3:self._qadr + 7]
        w = S[:, self._vadr:self._vadr + 6]
        qw, qx, qy, qz = q.T
        r20, r21 = 2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx)
        r22 = 1 - 2 * (qx * qx + qy * qy)
        checks = [("exploding", "speed", np.linalg.norm(w[:, :3], axis=1), g.max_speed_mps, "m/s"),
                  ("exploding", "angular rate", np.degrees(np.linalg.norm(w[:, 3:], axis=1)), g.max_rate_dps,
                   "deg/s")]
        if g.max_roll_deg is not None:
            checks.append((g.tilt_cause, "roll", np.degrees(np.abs(np.arctan2(r21, r22))), g.max_roll_deg, "deg"))
        if g.max_pitch_deg is not None:
            checks.append((g.tilt_cause, "pitch", np.degrees(np.abs(np.arcsin(np.clip(r20, -1, 1)))),
                           g.max_pitch_deg, "deg"))
        if g.max_rise_m is not None:
            rise = (S[:, self._qadr:self._qadr + 3] - self._rest_pos) @ self.support_normal
            checks.append(("airborne", "body risen off its rest height", rise, g.max_rise_m, "m"))
        if g.max_sideslip_mps is not None:
            r01, r11 = 2 * (qx * qy - qw * qz), 1 - 2 * (qx * qx + qz * qz)
            slip = np.abs(r01 * w[:, 0] + r11 * w[:, 1] + r21 * w[:, 2])
            checks.append(("sliding", "sideways speed", slip, g.max_sideslip_mps, "m/s"))
        if g.floor_z_m is not None and g.max_impact_mps is not None:
            impact = np.where(S[:, self._qadr + 2] < g.floor_z_m, -w[:, 2], 0.0)
            checks.append(("crashed", "descent speed at the floor", impact, g.max_impact_mps, "m/s"))
        first = None
        for cause, what, x, lim, unit in checks:
            bad = np.flatnonzero(x > lim)
            if bad.size and (first is None or bad[0] < first[0]):
                first = (int(bad[0]), cause, f"{what} {x[bad[0]]:.4g} {unit} beyond the {self.kind}'s limit "
                                             f"{lim:g} {unit}")
        if first is not None:
            i, cause, detail = first
            raise PhysicsGuardError(self.kind, float(np.broadcast_to(t, len(S))[i]), cause, detail)

    def _check(self, S: NDArray, what: str) -> None:
        if not np.isfinite(S).all():
            bad = int(np.argmin(np.isfinite(S).all(axis=-1))) if S.ndim > 1 else 0
            raise SimulationError(f"{self.kind}: non-finite state while {what} (row {bad}); the simulation diverged")

