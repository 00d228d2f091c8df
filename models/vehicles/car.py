"""The MuJoCo car (``car.xml``) and its closed-loop driver.

The car: 1500 kg, wheelbase 2.70 m, track 1.55 m, wheel radius 0.31 m, four
sprung wheels (body bounce ~1.3 Hz, anti-roll bars), Ackermann front steering
(position servos), rear drive (wheel torque motors), brakes that lock the
wheels (joint equality constraints, engaged by the driver).  See ``car.xml``.

The driver runs at ``control_hz`` and executes the manoeuvre plan in order:

* ``hold``: stop (speed ramp down at 2 m/s^2 if moving), then brakes on;
* ``accelerate`` / ``decelerate``: follow a linear speed ramp to
  ``to_speed_mps`` over ``over_s`` with a PI controller on wheel torque
  (feed-forward: ramp acceleration and slope);
* ``cruise``: hold the speed and the commanded heading;
* ``turn``: heading reference ramping at ``rate_dps`` by ``by_deg`` (positive =
  clockwise, heading grows); steering = bicycle-model feed-forward
  ``delta = -atan(L psi_dot / u)`` plus heading feedback;
* ``rotate``: from standstill, a slow tight U-turn at fixed steering lock whose
  speed is scheduled on the remaining arc length, ending stopped (brakes on)
  with the heading changed by ``by_deg`` (within ~0.5 deg);
* after the plan: stop and hold.

Parked car: with the engine off, once the braked car has converged to rest
(chassis speeds below ``REST_TOL`` = 1e-8 and no longer decaying), its state is frozen (held exactly constant,
physics not stepped) until it is asked to move; this removes the ~1e-10
numerical residual motion of MuJoCo's soft contacts.  With the engine idling
the physics keeps running; MuJoCo's no-slip solver is enabled while the brakes
are on so that the car does not creep on a slope.

Engine idling: a vertical force and a roll torque at the ``engine_mount``
site, ``A [sin(2 pi f t + phi) + h2 sin(2 (2 pi f t + phi) + 0.7)]``, with
``idle_amplitude_n`` (default 150 N), ``idle_torque_nm`` (default 800 N m, an
equivalent roll excitation of the body through the mounts) and ``h2`` =
``idle_harmonic2`` (default 0.3); ``phi`` is drawn from ``rng`` (0 without).
Measured at the IMU site with the defaults (parked, 25 Hz): specific-force
vibration 0.30 m/s^2 RMS (lateral 0.27, vertical 0.12, forward 0.007), roll
0.0015 deg RMS (pitch 0.0002 deg), angular rate 0.23 deg/s RMS about the
forward axis; spectrum peak at ``idle_freq_hz``.  Larger angles (0.01 deg at
25 Hz is 1.6 deg/s) need a larger ``idle_torque_nm`` and bring proportionally
larger lateral accelerations, since the body rolls about its centre of mass,
0.15 m above the IMU.

Disturbances (``disturbances`` preset, ``disturbance`` figures; :mod:`.disturbances`, docs/disturbances.md):
occupant and load events, doors, turbulent wind and the engine's rpm-tied orders as forces and torques on the
chassis through ``xfrc_applied`` (:func:`_car_forces`, with the road roughness when set); a disturbed car is
never frozen, and with the engine running its orders replace the idle tone above.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import NDArray

from alignlab.models import jit
from alignlab.models.errors import ConfigError, SimulationError
from alignlab.models.rotations import dcm_to_quat, euler_to_dcm
from alignlab.models.truth import Kinematics
from alignlab.models.vehicles import disturbances as dist
from alignlab.models.vehicles.base import (
    GuardLimits,
    MujocoVehicle,
    _hold_equalities,
    _mj_step,
    _step_controls,
    _store_state,
    quat_to_matrix_rows,
    register_forced_loop,
)
from alignlab.models.vehicles.driver import VehicleLimits, check_plan
from alignlab.models.vehicles.manoeuvres import Manoeuvre
from alignlab.models.vehicles.mount import ImuMount

G0 = 9.80665

#: ISO 8608:2016 road classes: displacement PSD G_d(n0) at n0 = 0.1 cycle/m (geometric mean of the
#: class), m^3; G_d(n) = G_d(n0) (n / n0)^-2 over 0.011-2.83 cycle/m (wavelengths 0.35-90 m).
ISO8608_GD_M3 = {"A": 16e-6, "B": 64e-6, "C": 256e-6, "D": 1024e-6, "E": 4096e-6}
ISO8608_BAND_CPM = (0.011, 2.83)
ROAD_DS_M = 0.05                # profile sampling, m
ROAD_SAMPLES = 1 << 15          # periodic profile of 1638.4 m per wheel track


#: lateral distance between the left and right wheel tracks (m): the model's track (car.xml)
ROAD_TRACK_M = 1.55
#: tyre contact length over which the tread envelops the profile (m): a passenger-car tyre's patch is
#: 0.12-0.18 m long at its rated load (Zegelaar 1998, ch. 5; Pacejka 2012, sec. 10.1); the "fixed
#: footprint" model averages the profile over it, a factor sinc(nu L) on the spectrum
TYRE_CONTACT_M = 0.15


def road_coherence(nu_cpm: NDArray, track_m: float = ROAD_TRACK_M) -> NDArray:
    """Amplitude coherence of the left and right wheel tracks of an isotropic road with the ISO 8608
    slope (displacement PSD ~ nu^-2) at wavenumbers ``nu_cpm`` (cycles/m), ``track_m`` apart:
    ``rho = x K1(x)``, ``x = 2 pi nu b`` (Kamash & Robson 1978, J. Sound Vib. 57(1); the squared
    coherence is ``rho^2``: 1 at long wavelengths, 0.39 at 10 m and 0.003 at 2 m for b = 1.55 m).

    Derivation: the isotropic 2-D spectrum ``S(k) = C |k|^-3`` gives the track PSD
    ``int S(nu, m) dm = 2 C nu^-2`` and the cross-spectrum at lateral distance b
    ``int S(nu, m) cos(2 pi m b) dm = 2 C (2 pi b / nu) K1(2 pi nu b)``; their ratio is ``x K1(x)``."""
    from scipy.special import k1  # only for rough roads (scipy.special costs ~0.2 s to import)

    x = 2.0 * math.pi * np.asarray(nu_cpm, float) * track_m
    out = np.ones_like(x)
    pos = x > 0
    out[pos] = x[pos] * k1(x[pos])
    return out


def road_profile(road_class: str, rng: np.random.Generator, n: int = ROAD_SAMPLES, ds: float = ROAD_DS_M,
                 track_m: float = ROAD_TRACK_M, contact_m: float = TYRE_CONTACT_M) -> NDArray:
    """The left and right wheel-track height profiles of an isotropic road, shape (2, n), m, sampled every
    ``ds`` (periodic), from the ISO 8608 displacement PSD of ``road_class`` with random phases: the right
    track is ``rho`` times the left one plus ``sqrt(1 - rho^2)`` times an independent track of the same PSD
    (:func:`road_coherence`, ``track_m`` apart), both as the tyre envelops them (``contact_m``)."""
    G0 = ISO8608_GD_M3[road_class]
    L = n * ds
    k = np.arange(n // 2 + 1)
    nu = k / L
    band = (nu >= ISO8608_BAND_CPM[0]) & (nu <= ISO8608_BAND_CPM[1])
    A = np.zeros(len(k))
    A[band] = np.sqrt(2.0 * G0 * (nu[band] / 0.1) ** -2 / L)
    A *= np.sinc(nu * contact_m)                    # np.sinc(x) = sin(pi x) / (pi x)
    c_left = 0.5 * n * A * np.exp(1j * rng.uniform(0.0, 2.0 * math.pi, len(k)))
    c_free = 0.5 * n * A * np.exp(1j * rng.uniform(0.0, 2.0 * math.pi, len(k)))
    rho = road_coherence(nu, track_m)
    c_right = rho * c_left + np.sqrt(np.maximum(1.0 - rho * rho, 0.0)) * c_free
    return np.stack([np.fft.irfft(c_left, n=n), np.fft.irfft(c_right, n=n)])


ROAD_P0 = 16                    # the profiles start here in the kernel's parameter vector


@jit.njit(nogil=True, cache=True)
def _road_forces(t, qpos, qvel, ctrl, P, W, x, xfrc):  # pragma: no cover - compiled
    """Road roughness: raise each wheel's contact surface by the profile height under it.

    MuJoCo's contact surface sits ``geom_margin`` above the geometric one (exactly: the
    equilibrium of a wheel shifts by the margin), so ``W`` here is ``mjModel.geom_margin``
    and each wheel geom gets ``z0 + z_road(s)``, the floor being lowered by ``z0``.  s = distance
    rolled = spin angle x radius; the front wheels run one wheelbase ahead on the same track.
    """
    ds, n, z0, r, L = P[0], P[1], P[2], P[11], P[12]
    for w in range(4):
        s = qpos[int(P[3 + w])] * r + (L if w < 2 else 0.0)
        base = ROAD_P0 + (0 if (w == 0 or w == 2) else int(n))   # fl, rl: left track; fr, rr: right
        u = s / ds
        i0 = math.floor(u)
        f = u - i0
        i = int(i0 % n)
        j = (i + 1) % int(n)
        W[int(P[7 + w])] = z0 + P[base + i] * (1.0 - f) + P[base + j] * f



@jit.njit(nogil=True, cache=True)
def _run_road(m_addr, d_addr, U, u, ctrl, eq_active, qpos, qvel, xfrc, out, t0, dt, P, W, X):  # pragma: no cover
    """:func:`~alignlab.models.vehicles.base._run_steps_forced` with :func:`_road_forces` (cached on disk)."""
    _hold_equalities(u, eq_active)
    for t in range(U.shape[0]):
        _step_controls(U, t, u, ctrl)
        _road_forces(t0 + t * dt, qpos, qvel, ctrl, P, W, X[t], xfrc)
        _mj_step(m_addr, d_addr)
        _store_state(out, t, qpos, qvel)


register_forced_loop(_road_forces, _run_road)


#: the disturbance parameters start at P[int(P[13])]; P[14] = 1 with road roughness
D_CHASSIS, D_QADR, D_VADR, D_SPIN_RL, D_SPIN_RR, D_RADIUS, D_IDLE_RPM, D_ENGINE_ON = range(8)
D_F2, D_T2, D_ENG, D_CP, D_QF, D_QS, D_PHASE, D_DT, D_EDIR = 8, 9, 10, 13, 16, 17, 18, 19, 20
D_SIZE = 23
#: per-step inputs: body force and torque at the CoM (occupants, doors, fidgeting), the wind (world N, W),
#: the engine's broadband floor (body force at the mount, at idle)
X_WIND, X_FLOOR, X_COLS = 6, 8, 11


@jit.njit(nogil=True, cache=True)
def _car_forces(t, qpos, qvel, ctrl, P, W, x, xfrc):  # pragma: no cover - compiled
    """The car's disturbances (:mod:`.disturbances`) as ``xfrc_applied`` on the chassis, and the road.

    Body-frame force and torque at the centre of mass: ``x[0:6]`` (precomputed), plus the aerodynamic
    force of the air relative to the chassis (``x[6:8]`` the wind, world N/W) through the drag areas at the
    centre of pressure, plus the engine's orders (crank phase integrated from the rpm: idle, or the rear
    wheels through the gearbox) and its floor ``x[8:11]``, at the engine mount; rotated to the world frame."""
    if P[14] != 0.0:
        _road_forces(t, qpos, qvel, ctrl, P, W, x, xfrc)
    D = int(P[13])
    b, qa, va = int(P[D + D_CHASSIS]), int(P[D + D_QADR]), int(P[D + D_VADR])
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = quat_to_matrix_rows(qpos[qa + 3], qpos[qa + 4], qpos[qa + 5],
                                                                      qpos[qa + 6])
    Fx, Fy, Fz, Mx, My, Mz = x[0], x[1], x[2], x[3], x[4], x[5]
    # air velocity relative to the chassis, world then body (v_b = R^T v_n)
    ax, ay, az = x[X_WIND] - qvel[va], x[X_WIND + 1] - qvel[va + 1], -qvel[va + 2]
    u = r00 * ax + r10 * ay + r20 * az
    v = r01 * ax + r11 * ay + r21 * az
    fa = P[D + D_QF] * abs(u) * u
    fs = P[D + D_QS] * abs(v) * v
    cx, cy, cz = P[D + D_CP], P[D + D_CP + 1], P[D + D_CP + 2]
    Fx += fa
    Fy += fs
    Mx += -cz * fs
    My += cz * fa
    Mz += cx * fs - cy * fa
    if P[D + D_ENGINE_ON] != 0.0:
        wheel = 0.5 * abs(qvel[int(P[D + D_SPIN_RL])] + qvel[int(P[D + D_SPIN_RR])])
        w = wheel * 3.9 * 60.0 / (2.0 * math.pi)           # FINAL_DRIVE; gears as disturbances.gear_rpm
        rpm = w * 3.6
        for g in (3.6, 2.1, 1.4, 1.0, 0.8):
            if w * g >= 1500.0:
                rpm = w * g
        idle = P[D + D_IDLE_RPM]
        if rpm < idle:
            rpm = idle
        ph = P[D + D_PHASE] + 2.0 * math.pi * rpm / 60.0 * P[D + D_DT]
        if ph > 4.0 * math.pi:
            ph -= 4.0 * math.pi
        P[D + D_PHASE] = ph
        sc = (rpm / idle) ** 2
        if sc > 4.0:
            sc = 4.0
        o = (0.05 * math.sin(0.5 * ph + 0.3) + 0.4 * math.sin(ph + 1.1) + math.sin(2.0 * ph)
             + 0.3 * math.sin(3.0 * ph + 2.0) + 0.25 * math.sin(4.0 * ph + 0.6))
        f2 = P[D + D_F2] * sc * o
        ex = P[D + D_EDIR] * (f2 + sc * x[X_FLOOR])
        ey = P[D + D_EDIR + 1] * (f2 + sc * x[X_FLOOR + 1])
        ez = P[D + D_EDIR + 2] * (f2 + sc * x[X_FLOOR + 2])
        px, py, pz = P[D + D_ENG], P[D + D_ENG + 1], P[D + D_ENG + 2]
        Fx += ex
        Fy += ey
        Fz += ez
        Mx += py * ez - pz * ey + P[D + D_T2] * sc * o
        My += pz * ex - px * ez
        Mz += px * ey - py * ex
    xfrc[b, 0] = r00 * Fx + r01 * Fy + r02 * Fz
    xfrc[b, 1] = r10 * Fx + r11 * Fy + r12 * Fz
    xfrc[b, 2] = r20 * Fx + r21 * Fy + r22 * Fz
    xfrc[b, 3] = r00 * Mx + r01 * My + r02 * Mz
    xfrc[b, 4] = r10 * Mx + r11 * My + r12 * Mz
    xfrc[b, 5] = r20 * Mx + r21 * My + r22 * Mz


@jit.njit(nogil=True, cache=True)
def _run_car(m_addr, d_addr, U, u, ctrl, eq_active, qpos, qvel, xfrc, out, t0, dt, P, W, X):  # pragma: no cover
    """:func:`~alignlab.models.vehicles.base._run_steps_forced` with :func:`_car_forces` (cached on disk)."""
    _hold_equalities(u, eq_active)
    for t in range(U.shape[0]):
        _step_controls(U, t, u, ctrl)
        _car_forces(t0 + t * dt, qpos, qvel, ctrl, P, W, X[t], xfrc)
        _mj_step(m_addr, d_addr)
        _store_state(out, t, qpos, qvel)


register_forced_loop(_car_forces, _run_car)

class Car(MujocoVehicle):
    """A car on a (possibly sloped) floor executing a manoeuvre plan.

    Parameters
    ----------
    manoeuvres : list of Manoeuvre -- the plan (validated here: ConfigError).
    heading_deg : float, deg -- initial heading (clockwise from North).
    engine_idle : bool -- engine idle vibration on (all the run).
    idle_freq_hz : float, Hz -- fundamental of the idle vibration.
    idle_amplitude_n : float, N -- vertical force amplitude at the engine mount.
    idle_torque_nm : float, N m -- roll torque amplitude at the engine mount.
    idle_harmonic2 : float -- relative amplitude of the second harmonic.
    slope_roll_deg, slope_pitch_deg : float, deg -- floor slope seen by the
        parked car (its roll and pitch, suspension deflection aside).
    road_class : ``none`` or an ISO 8608 class ``A``-``E`` -- road roughness: each wheel runs over
        its track's height profile (:func:`road_profile`): the wheel's contact surface is raised
        by the height under it (MuJoCo's soft contact is the tyre).  The wheel speeds in the truth extras are
        those of a real wheel of ``wheel_radius_m`` rolling over the profile (:meth:`_extras`).
    physics_hz, control_hz : float, Hz -- physics and controller rates.
    gravity_mps2 : float, m/s^2 -- normal gravity at the site.
    freeze_parked : bool -- hold a parked, engine-off, converged car exactly still.
    settle_s : float, s -- maximum settling time before t = 0.
    rng : numpy Generator or None -- draws the idle vibration phase (phase 0 if None); the disturbances
        spawn their own generators from its seed sequence (:func:`~.disturbances.named_rng`).
    disturbances : ``none`` | ``calm`` | ``typical`` | ``harsh`` -- the preset of the physical disturbances
        (:mod:`.disturbances`: occupant and load events, doors, wind, engine orders; docs/disturbances.md).
    disturbance : dict or None -- ``[vehicle.disturbance]``: figures overriding the preset's.
    solver : dict or None -- MuJoCo option overrides (``[simulation] mujoco``, see
        :func:`~alignlab.models.vehicles.base.apply_solver_options`); the driver still switches
        ``impratio`` / ``noslip_iterations`` while braking (an ``impratio`` override sets the braked value).
    """

    kind = "car"
    #: seats (front left/right, rear left/right) and boot, chassis frame (m): where occupant loads act
    LOAD_POINTS_M = ((1.40, 0.37, 0.35), (1.40, -0.37, 0.35), (0.45, 0.37, 0.35), (0.45, -0.37, 0.35),
                     (-0.65, 0.0, 0.30))
    DOOR_POINT_M = (1.45, 0.85, 0.45)          # front door, left (mirrored on the right), chassis frame
    site_names = ("imu", "gnss", "antenna1", "antenna2", "magnetometer", "odometer")

    wheelbase_m = 2.70
    track_m = 1.55
    wheel_radius_m = 0.31
    MAX_STEER_RAD = 0.60            # usable steering lock (actuator range 0.65)
    #: plan limits: 0.8 g of grip in a turn, 3.5 m/s^2 of rear-drive traction, 90 % of the steering lock
    #: physics guard (base.GuardLimits): rolled or pitched past 50 deg (slopes are at most 20 deg),
    #: the body 0.3 m off its rest height (the suspension travel is a few cm), sliding sideways at
    #: 2 m/s (a planned turn's CoM side speed is below 1 m/s)
    GUARD = GuardLimits(max_roll_deg=50.0, max_pitch_deg=50.0, max_rise_m=0.3, max_sideslip_mps=2.0)
    LIMITS = VehicleLimits(
        noun="a car", max_speed_mps=60.0, max_accel_mps2=3.5, max_decel_mps2=3.5, min_turn_speed_mps=0.5,
        max_lateral_accel_mps2=0.8 * G0, min_turn_radius_m=wheelbase_m / math.tan(0.9 * MAX_STEER_RAD),
        min_turn_speed_why="it steers by rolling", lateral_accel_why="0.8 g of tyre grip",
        turn_radius_why="90 % of the steering lock", rotate_how="as a tight U-turn at full lock")
    OPTION_RANGES = {**MujocoVehicle.OPTION_RANGES, "slope_roll_deg": (-20, 20), "slope_pitch_deg": (-20, 20),
                     "idle_amplitude_n": (0, 1e4), "idle_torque_nm": (0, 1e5), "idle_harmonic2": (0, 10)}
    MAX_WHEEL_TORQUE_NM = 1500.0
    STOP_DECEL_MPS2 = 2.0           # hold / end of plan while moving
    ROTATE_SPEED_MPS = 1.5
    ROTATE_STEER_RAD = 0.55
    ROTATE_ACCEL_MPS2 = 0.5
    ROTATE_DECEL_MPS2 = 0.25        # speed scheduled on the remaining arc: sqrt(2 a s), then ...
    ROTATE_GAIN = 0.5               # ... linear in the remaining arc (1/s) near the end, ...
    ROTATE_CRAWL_MPS = 0.15         # ... but never below a crawl, then the brakes within 0.2 deg of the target
    BRAKED_NOSLIP_ITERATIONS = 5
    #: N s/m: the locked tyre slides' damping while rolling (the lock's ~80 Hz give overdamped: the hub follows the
    #: knuckle, as on the rigid car)
    ROLLING_TYRE_DAMPING_NSPM = 1.0e5
    BRAKED_IMPRATIO = 100.0
    KP_SPEED, KI_SPEED = 1.5, 0.3   # 1/s, 1/s^2
    K_HEADING = 1.0                 # 1/s

    def __init__(self, manoeuvres: list[Manoeuvre], *, heading_deg: float = 0.0, engine_idle: bool = False,
                 idle_freq_hz: float = 25.0, idle_amplitude_n: float = 150.0, idle_torque_nm: float = 800.0,
                 idle_harmonic2: float = 0.3, slope_roll_deg: float = 0.0, slope_pitch_deg: float = 0.0,
                 physics_hz: float = 1000.0, control_hz: float = 100.0, gravity_mps2: float = G0,
                 freeze_parked: bool = True, settle_s: float = 60.0, road_class: str = "none",
                 rng: np.random.Generator | None = None, solver: dict | None = None,
                 disturbances: str = "none", disturbance: dict | None = None,
                 anti_squat_pct: float = 0.0, anti_dive_pct: float = 0.0, imu_mount_hz: float = 0.0,
                 imu_mount_damping: float = 0.1, tyre_compliance: bool = False):
        self._check_ranges(heading_deg=heading_deg, slope_roll_deg=slope_roll_deg, slope_pitch_deg=slope_pitch_deg,
                           idle_amplitude_n=idle_amplitude_n, idle_torque_nm=idle_torque_nm,
                           idle_harmonic2=idle_harmonic2, gravity_mps2=gravity_mps2)
        if not (isinstance(idle_freq_hz, (int, float)) and 0 < idle_freq_hz < physics_hz / 8):
            raise ConfigError(f"vehicle.idle_freq_hz must be in (0, physics_hz / 8 = {physics_hz / 8:g}), "
                              f"got {idle_freq_hz!r}", key="vehicle.idle_freq_hz")
        self.heading0_rad = math.radians(heading_deg)
        for key, pct in (("anti_squat_pct", anti_squat_pct), ("anti_dive_pct", anti_dive_pct)):
            if not (isinstance(pct, (int, float)) and 0.0 <= pct <= 150.0):
                raise ConfigError(f"vehicle.{key} must be in [0, 150] %, got {pct!r}", key=f"vehicle.{key}")
        self.anti_squat_pct, self.anti_dive_pct = float(anti_squat_pct), float(anti_dive_pct)
        self.tyre_compliance = bool(tyre_compliance)
        if not (isinstance(imu_mount_hz, (int, float)) and (imu_mount_hz == 0 or 5.0 <= imu_mount_hz <= physics_hz / 8)):
            raise ConfigError(f"vehicle.imu_mount_hz must be 0 (rigid) or in [5, physics_hz / 8 = {physics_hz / 8:g}] Hz, "
                              f"got {imu_mount_hz!r}", key="vehicle.imu_mount_hz")
        if not (isinstance(imu_mount_damping, (int, float)) and 0.01 <= imu_mount_damping <= 1.0):
            raise ConfigError(f"vehicle.imu_mount_damping must be in [0.01, 1], got {imu_mount_damping!r}",
                              key="vehicle.imu_mount_damping")
        #: the IMU's bracket modes (lateral, vertical; :mod:`.mount`), None for a rigid mount
        self.imu_mount = (ImuMount(float(imu_mount_hz), float(imu_mount_damping), 1.0 / physics_hz)
                          if imu_mount_hz else None)
        self.engine_idle = bool(engine_idle)
        self.engine_on = self.engine_idle
        self.idle_freq_hz = float(idle_freq_hz)
        self.idle_amplitude_n = float(idle_amplitude_n)
        self.idle_torque_nm = float(idle_torque_nm)
        self.idle_harmonic2 = float(idle_harmonic2)
        self.freeze_parked = bool(freeze_parked)
        self.disturbance_figures = dist.car_disturbance_figures(disturbances, disturbance)
        self.disturbances = disturbances
        fig = self.disturbance_figures
        self._disturbed = disturbances != "none" or any(v is not None for v in (disturbance or {}).values())
        self._idle_phase = float(rng.uniform(0.0, 2.0 * math.pi)) if rng is not None else 0.0
        if road_class != "none" and road_class not in ISO8608_GD_M3:
            raise ConfigError(f"vehicle.road_class must be 'none' or an ISO 8608 class "
                              f"{', '.join(ISO8608_GD_M3)}, got {road_class!r}", key="vehicle.road_class")
        self.road_class = road_class
        self._road_z0 = 0.0 if road_class == "none" else 10.0 * math.sqrt(0.9055 * ISO8608_GD_M3[road_class])
        self.limits = self.LIMITS
        check_plan(list(manoeuvres), self.limits)

        solver = dict(solver or {})
        self._braked_impratio = float(solver.pop("impratio", self.BRAKED_IMPRATIO))
        self._braked_noslip = int(solver.pop("noslip_iterations", self.BRAKED_NOSLIP_ITERATIONS))
        model = self._build(slope_roll_deg, slope_pitch_deg, gravity_mps2, solver)
        self._init_sim(model, manoeuvres, physics_hz, control_hz)
        m = model
        self.mass_kg = float(m.body_mass.sum())
        self._spin_q = [int(m.jnt_qposadr[m.joint(f"spin_{w}").id]) for w in ("fl", "fr", "rl", "rr")]
        self._spin_v = [m.nq + int(m.jnt_dofadr[m.joint(f"spin_{w}").id]) for w in ("fl", "fr", "rl", "rr")]
        self._a_steer = [m.actuator("steer_fl").id, m.actuator("steer_fr").id]
        self._a_drive = [m.actuator("drive_rl").id, m.actuator("drive_rr").id]
        self._a_idle = [m.actuator("idle_force").id, m.actuator("idle_torque").id]
        self._a_cols = (*self._a_steer, *self._a_drive)
        self._u_mv = memoryview(self._u)
        self._eq_brake = [m.equality(f"brake_{w}").id for w in ("fl", "fr", "rl", "rr")]
        self._eq_cols = [m.nu + i for i in self._eq_brake]
        # the tyre slides' locks (car.xml): released while braked, engaged while rolling (none without the slides)
        tyres = [(d, w) for d in ("lon", "lat") for w in ("fl", "fr", "rl", "rr")] if self.tyre_compliance else []
        self._lock_cols = [m.nu + m.equality(f"tyre_lock_{d}_{w}").id for d, w in tyres]
        self._tyre_dof = [int(m.jnt_dofadr[m.joint(f"tyre_{d}_{w}").id]) for d, w in tyres]
        self._tyre_c = m.dof_damping[self._tyre_dof].copy()
        # effective mass for the speed loop: chassis + wheels + wheel spin inertia
        spin_I = sum(float(m.dof_armature[j - m.nq] + m.body_inertia[m.body(f"wheel_{w}").id][1])
                     for j, w in zip(self._spin_v, ("fl", "fr", "rl", "rr"), strict=True))
        self._m_eff = self.mass_kg + spin_I / self.wheel_radius_m**2
        if road_class != "none":
            self._force_fn = _road_forces
            prof = road_profile(road_class, rng if rng is not None else np.random.default_rng(0))
            self.road_profile_m = prof
            P = np.zeros(ROAD_P0 + prof.size)
            P[0], P[1], P[2] = ROAD_DS_M, prof.shape[1], self._road_z0
            P[3:7] = self._spin_q
            P[7:11] = [m.geom(f"wheel_{w}").id for w in ("fl", "fr", "rl", "rr")]
            # the kernel reads the profile at s = spin x r (see _extras: the simulated wheel rolls on r + M / 2)
            P[11], P[12] = self.wheel_radius_m, self.wheelbase_m
            P[ROAD_P0:] = prof.ravel()
            self._P = P
            self._W = m.geom_margin                  # written by the kernel (a view into mjModel)
        if self._disturbed:
            self._init_disturbances(fig, rng)

        # driver state (the plan's own state is in self._schedule)
        self._braked = False
        self._integral = 0.0
        self._dtc = self._ctrl_every * self.physics_dt
        self._settle(settle_s)
        self._schedule.start(0)

    # ------------------------------------------------------------------ model
    def _build(self, roll_deg: float, pitch_deg: float, g: float, solver: dict | None = None) -> mujoco.MjModel:
        spec = self._load_spec(g, solver)
        if not self.tyre_compliance:
            self._remove_tyre_slides(spec)
        C_floor = euler_to_dcm(math.radians(roll_deg), math.radians(pitch_deg), self.heading0_rad)
        spec.geom("floor").quat = dcm_to_quat(C_floor)
        # road roughness: the floor is lowered by z0 and each wheel's contact raised by z0 + z_road
        spec.geom("floor").pos = C_floor @ np.array([0.0, 0.0, -self._road_z0])
        imu = np.array(spec.site("imu").pos, dtype=float)
        # rear axle above the floor point under the IMU, wheels touching the floor
        spec.body("chassis").pos = C_floor @ np.array([-imu[0], -imu[1], self.wheel_radius_m])
        spec.body("chassis").quat = dcm_to_quat(C_floor)
        self.support_normal = C_floor[:, 2].copy()          # the floor's normal (physics guard)
        model = spec.compile()
        self.cg_height_m = self._cg_height(model)
        if self.anti_squat_pct or self.anti_dive_pct:
            self._suspension_geometry(spec)
            model = spec.compile()
        return model

    @staticmethod
    def _remove_tyre_slides(spec) -> None:
        """The car without its tyres' carcass (``tyre_compliance = false``): the slides and their locks deleted
        and the brakes at MuJoCo's default softness, the model of before the carcass was modelled, bit for
        bit (its state has 16 fewer entries, its solver 8 fewer equality rows)."""
        for w in ("fl", "fr", "rl", "rr"):
            for d in ("lon", "lat"):
                spec.delete(spec.equality(f"tyre_lock_{d}_{w}"))
                spec.delete(spec.joint(f"tyre_{d}_{w}"))
            spec.equality(f"brake_{w}").solref = [0.02, 1.0]

    def _suspension_geometry(self, spec) -> None:
        """Anti-squat (rear) and anti-dive (front): each wheel's suspension slide tilted in side view so that
        the wheel moves along a line at ``theta`` from the vertical, ``tan(theta) = pct/100 h / L`` (h the
        car's CG height above the ground, L the wheelbase).  A longitudinal tyre force F then loads the spring
        by ``F sin(theta)`` less (the links carry ``F tan(theta)`` of the vertical load): the "percent anti" of
        Gillespie, *Fundamentals of Vehicle Dynamics* (SAE 1992), ch. 9 ("Anti-squat", "Anti-pitch"), for an
        outboard-reacted drive or brake, whose side-view line runs from the contact patch to the
        instantaneous centre (here at infinity, perpendicular to the slide).  Rear: the wheel moves rearward
        as it rises (a drive force pushes the body up); front: forward as it rises (a braking force lifts the
        nose).  The spring's preload (``springref``) is scaled by ``cos(theta)`` so that the parked car stands
        as with vertical slides.  0 % (the default) leaves the model as it is, bit for bit."""
        for axle, pct, sign in (("r", self.anti_squat_pct, -1.0), ("f", self.anti_dive_pct, 1.0)):
            if pct == 0.0:
                continue
            th = math.atan(pct / 100.0 * self.cg_height_m / self.wheelbase_m)
            for side in ("l", "r"):
                j = spec.joint(f"susp_{axle}{side}")
                j.axis = [sign * math.sin(th), 0.0, math.cos(th)]
                j.springref = float(j.springref) * math.cos(th)

    def _cg_height(self, m: mujoco.MjModel) -> float:
        """The whole car's CG height above the ground at rest (m): the chassis CoM and the unsprung masses at
        the wheel centres (the chassis origin, at the wheel radius above the ground)."""
        b = m.body("chassis").id
        m_s, z_s = float(m.body_mass[b]), float(m.body_ipos[b][2])
        return self.wheel_radius_m + m_s * z_s / float(m.body_mass.sum())

    def _settle(self, settle_s: float) -> None:
        """Brakes on, let the suspension come to rest; pre-roll the idle vibration."""
        m, d = self.model, self.data
        self._brake(True, np.zeros(4))
        d.ctrl[:] = self._u[:m.nu]
        d.eq_active[:] = self._u[m.nu:] != 0
        mujoco.mj_forward(m, d)
        block = int(round(self.physics_hz))
        blocks = max(1, int(settle_s))
        if self.road_class == "none":   # plain MuJoCo steps: the outcome is kept on disk (~0.25-1 s of start-up)
            resid = self._cached_pre_roll(self._settle_blocks, block, blocks, self.REST_TOL)
        else:
            resid = self._settle_blocks(block, blocks, self.REST_TOL)
        if resid >= self.REST_TOL and not self.engine_idle and not self._disturbed and self.freeze_parked:
            raise SimulationError(f"car: did not come to rest within settle_s = {settle_s:g} s "
                                  f"(max chassis |qvel| {resid:.3g})")
        self.settle_residual = resid    # chassis |qvel| max when frozen (m/s, rad/s)
        self._capture_state()
        if self._disturbed:             # start t = 0 with the mean wind and the engine in their steady state
            n = 3 * block
            S = np.empty((n, self._nstate))
            self._run(np.zeros((n, self._nctrl)), S, -n, self._force_inputs(-n, n), _car_forces)
            self._capture_state()
        elif self.engine_idle:          # start t = 0 in the vibration's steady state
            n = 3 * block
            S = np.empty((n, self._nstate))
            U = np.zeros((n, self._nctrl))
            self._disturbance(-n, U)
            self._run(U, S)
            self._capture_state()
        elif self.freeze_parked:
            self._freeze()
        S = self._state
        self._psi_u = self._schedule.psi_cmd = self._measure(S)[1]

    def _settle_blocks(self, block: int, blocks: int, rest_tol: float) -> float:
        """Step ``self.data`` in blocks of ``block`` physics steps, at most ``blocks`` of them, until the
        chassis has come to rest (``rest_tol``: :attr:`REST_TOL`); the chassis |qvel| max at the end (m/s, rad/s)."""
        m, d = self.model, self.data
        last = np.inf
        for _ in range(blocks):
            if self.road_class == "none":
                mujoco.mj_step(m, d, nstep=block)
            else:                       # the road forces under the parked wheels act while settling
                self._run(np.zeros((block, self._nctrl)), np.empty((block, self._nstate)), 0, fn=_road_forces)
            self._check_warnings()
            resid = float(np.abs(d.qvel[:6]).max())
            # at rest: the suspension has decayed to the solver floor (~1e-10 on a slope)
            if resid < 1e-11 or (resid < rest_tol and resid > 0.5 * last):
                break
            last = resid
        return resid

    def _brake(self, on: bool, spin_angles: NDArray) -> None:
        if on and not self._braked:
            self.model.eq_data[self._eq_brake, 0] = spin_angles - self.model.qpos0[self._spin_q]
        self._u[self._eq_cols] = 1.0 if on else 0.0
        # braked: stiff friction (impratio) and the no-slip solver keep a parked car from creeping;
        # rolling: plain soft friction, 5x fewer Newton iterations when the controls change
        self.model.opt.noslip_iterations = self._braked_noslip if on else 0
        self.model.opt.impratio = self._braked_impratio if on else 1.0
        # braked, the contact is rigid (no-slip solver, impratio 100) and the tyre's give is its carcass (the
        # slides, free); rolling, MuJoCo's soft friction contact is the rolling tyre's tangential compliance (its
        # slip) and the slides are locked, as the car was before the carcass was modelled
        self._u[self._lock_cols] = 0.0 if on else 1.0
        self.model.dof_damping[self._tyre_dof] = self._tyre_c if on else self.ROLLING_TYRE_DAMPING_NSPM
        self._braked = on
        self._rest_last = np.inf
        if not on:
            self._frozen = False

    # ------------------------------------------------------------ disturbances
    def _init_disturbances(self, fig: dict, rng: np.random.Generator | None) -> None:
        """Precompute the disturbances (:mod:`.disturbances`) and their kernel parameters."""
        m = self.model
        com = np.array(m.body_ipos[m.body("chassis").id], dtype=float)        # chassis CoM, chassis frame
        self._load_r = np.array(self.LOAD_POINTS_M) - com                     # (5, 3) from the CoM
        self._sway_z = float(com[2])                                          # the floor, below the CoM
        #: the occupant and load events (:class:`~.disturbances.EventSchedule`, positions LOAD_POINTS_M)
        self.load_events = dist.EventSchedule(fig, len(self._load_r), rng)
        self._door_r = np.array(self.DOOR_POINT_M) - com
        self._doors_t, self._doors_j = np.zeros(0), np.zeros(0)
        self._doors_until = 0.0
        self._doors_rng = rng
        psi_from = math.radians(float(fig["wind_from_deg"]))
        # the wind blows TOWARDS psi_from + 180 deg: unit vector in [n] (north, west)
        self._wind_dir = np.array([-math.cos(psi_from), math.sin(psi_from)])
        self._wind_U = float(fig["wind_mean_mps"])
        self._gusts = dist.gust_record(self._wind_U, float(fig["turbulence_intensity"]), str(fig["gust_spectrum"]),
                                       dist.named_rng(rng, "vehicle.wind"))
        r_f = dist.named_rng(rng, "vehicle.fidget")
        fid = float(fig["occupant_fidget_nm"])
        self._fidget = np.stack([dist.band_noise(dist.FIDGET_SAMPLES, dist.FIDGET_DT_S, *band, fid * a, r_f)
                                 for a, band in ((dist.FIDGET_AXES[0], dist.FIDGET_BAND_HZ),
                                                 (dist.FIDGET_AXES[1], dist.FIDGET_BAND_HZ),
                                                 (dist.FIDGET_AXES[2], dist.FIDGET_BAND_HZ),
                                                 (dist.FIDGET_HEAVE_N_PER_NM, dist.FIDGET_HEAVE_BAND_HZ),
                                                 (dist.FIDGET_SWAY_N_PER_NM, dist.FIDGET_BAND_HZ))])
        engine = self.engine_idle and (fig["engine_order_force_n"] > 0 or fig["engine_order_torque_nm"] > 0
                                       or fig["engine_floor_n"] > 0)
        r_e = dist.named_rng(rng, "vehicle.engine")
        hi = min(200.0, 0.4 * self.physics_hz)
        self._floor = np.stack([dist.band_noise(dist.FLOOR_SAMPLES, self.physics_dt, dist.ENGINE_FLOOR_LOW_HZ, hi,
                                                float(fig["engine_floor_n"]), r_e) for _ in range(3)])
        D = np.zeros(D_SIZE)
        D[D_CHASSIS] = m.body("chassis").id
        D[D_QADR] = self._qadr
        D[D_VADR] = self._vadr - m.nq
        D[D_SPIN_RL], D[D_SPIN_RR] = self._spin_v[2] - m.nq, self._spin_v[3] - m.nq
        D[D_RADIUS] = self.wheel_radius_m
        D[D_IDLE_RPM] = fig["engine_idle_rpm"]
        D[D_ENGINE_ON] = 1.0 if engine else 0.0
        D[D_F2], D[D_T2] = fig["engine_order_force_n"], fig["engine_order_torque_nm"]
        D[D_ENG:D_ENG + 3] = np.array(m.site("engine_mount").pos, dtype=float) - com
        D[D_CP:D_CP + 3] = (fig["pressure_centre_ahead_m"], 0.0, fig["pressure_centre_above_m"])
        D[D_QF] = 0.5 * dist.AIR_DENSITY_KGPM3 * fig["drag_area_front_m2"]
        D[D_QS] = 0.5 * dist.AIR_DENSITY_KGPM3 * fig["drag_area_side_m2"]
        D[D_PHASE] = self._idle_phase
        D[D_DT] = self.physics_dt
        D[D_EDIR:D_EDIR + 3] = dist.ENGINE_FORCE_DIR
        road = self.road_class != "none"
        base = self._P if road else np.zeros(ROAD_P0)
        P = np.concatenate([base, D])
        P[13] = len(base)
        P[14] = 1.0 if road else 0.0
        self._P = P
        self._force_fn = _car_forces

    def _force_inputs(self, k0: int, n: int) -> NDArray | None:
        if not self._disturbed:
            return None
        dt = self.physics_dt
        t = (k0 + np.arange(n)) * dt
        X = np.zeros((n, X_COLS))
        F = self.load_events.loads(t)                                          # (5, n), + up
        r = self._load_r
        X[:, 2] = np.asarray(dist.LOAD_NET_FRACTION[:len(r)]) @ F
        X[:, 3] = r[:, 1] @ F                                              # r x (0, 0, F): (y F, -x F, 0)
        X[:, 4] = -(r[:, 0] @ F)
        # the horizontal couple of a person's weight shift about the vertical axis (LOAD_YAW_SIGN)
        X[:, 5] = (self.disturbance_figures["occupant_yaw_arm_m"] * np.asarray(dist.LOAD_YAW_SIGN[:len(r)])) @ F
        # doors: triangle pulses of area J (N s) over DOOR_PULSE_S at the door, left or right
        t_hi = float(t[-1]) + 1.0
        if t_hi > self._doors_until:
            self._doors_until = max(2.0 * t_hi, 3600.0)
            self._doors_t, self._doors_j = dist.door_pulses(self.disturbance_figures, self._doors_rng,
                                                            self._doors_until)
        if len(self._doors_t):
            h = 0.5 * dist.DOOR_PULSE_S
            sel = (self._doors_t > t[0] - 2 * h) & (self._doors_t < t[-1] + 2 * h)
            for td, J in zip(self._doors_t[sel], self._doors_j[sel], strict=True):
                tri = np.maximum(0.0, 1.0 - np.abs(t - td - h) / h) * (J / h)
                # r x (0, F, 0) = (-z F, 0, x F): the side of the door does not enter
                X[:, 1] += tri
                X[:, 3] += -self._door_r[2] * tri
                X[:, 5] += self._door_r[0] * tri
        # fidgeting: roll and pitch torque
        tf = np.mod(t, dist.FIDGET_SAMPLES * dist.FIDGET_DT_S)
        grid = np.arange(dist.FIDGET_SAMPLES + 1) * dist.FIDGET_DT_S
        X[:, 3] += np.interp(tf, grid, np.append(self._fidget[0], self._fidget[0, 0]))
        # sway: a lateral force at the floor (the occupants' feet and the seat rails, at the chassis origin's
        # height, com_z below the CoM): r x F = (-r_z F_y, 0, r_x F_y) with r = (0, 0, -com_z)
        sway = np.interp(tf, grid, np.append(self._fidget[4], self._fidget[4, 0]))
        X[:, 1] += sway
        X[:, 3] += self._sway_z * sway
        X[:, 4] += np.interp(tf, grid, np.append(self._fidget[1], self._fidget[1, 0]))
        X[:, 5] += np.interp(tf, grid, np.append(self._fidget[2], self._fidget[2, 0]))
        X[:, 2] += np.interp(tf, grid, np.append(self._fidget[3], self._fidget[3, 0]))
        # wind: mean + gusts (longitudinal along the mean, lateral across), world [north, west]
        if self._wind_U > 0.0:
            tg = np.mod(t, dist.GUST_SAMPLES * dist.GUST_DT_S)
            gg = np.arange(dist.GUST_SAMPLES + 1) * dist.GUST_DT_S
            gu = np.interp(tg, gg, np.append(self._gusts[0], self._gusts[0, 0]))
            gv = np.interp(tg, gg, np.append(self._gusts[1], self._gusts[1, 0]))
            d = self._wind_dir
            X[:, X_WIND] = (self._wind_U + gu) * d[0] - gv * d[1]
            X[:, X_WIND + 1] = (self._wind_U + gu) * d[1] + gv * d[0]
        idx = np.mod(k0 + np.arange(n), dist.FLOOR_SAMPLES)
        X[:, X_FLOOR:X_FLOOR + 3] = self._floor[:, idx].T
        return X

    def step(self, n_steps: int) -> Kinematics:
        """:meth:`MujocoVehicle.step`; with ``imu_mount_hz`` the IMU's velocity and position are those on its
        bracket (:class:`~.mount.ImuMount`), the rotation the body's."""
        k = super().step(n_steps)
        if self.imu_mount is None:
            return k
        v, pos = self.imu_mount.apply(k.v_n, k.C_nb, k.pos_w)
        return Kinematics(k.t_s, pos, k.C_nb, v, k.extras)

    # ---------------------------------------------------------- measurement
    def _measure(self, S: NDArray) -> tuple[float, float, float, float]:
        """Forward speed (m/s), heading (rad, unwrapped), heading rate (rad/s), forward-axis up component."""
        R, (vx, vy, vz, _, _, _), psi, psidot = self._measure_body(S)
        u = R[0] * vx + R[3] * vy + R[6] * vz
        return u, psi, psidot, R[6]

    # --------------------------------------------------------------- driver
    def _update(self, k: int) -> int:
        S = self._state
        u, psi, psidot, fz = self._measure(S)
        e_every = self._ctrl_every
        sch = self._schedule
        sch.advance(k)
        kind, mv = sch.kind, sch.current
        tau = (k - sch.k0) * self.physics_dt
        v_ref, a_ref, psi_ref, psidot_ref = sch.v_cmd, 0.0, sch.psi_cmd, 0.0
        steer = None
        if kind == "hold":
            sch.v_cmd = 0.0
            if self._braked:
                return self._hold_segment(k, S)
            v_ref, a_ref = sch.stop_ref(tau, self.STOP_DECEL_MPS2)
            if v_ref == 0.0 and abs(u) < 0.03:
                self._brake(True, S[0, self._spin_q])
                self._set_drive(0.0, 0.0)
                return e_every
        elif kind == "accelerate" or kind == "decelerate":
            v_ref, a_ref = sch.ramp_ref(tau)
        elif kind == "turn":
            psi_ref, psidot_ref = sch.turn_ref(tau)
        elif kind == "rotate":
            phase = self._rotate(mv, u, psi, tau)
            if phase == "done":
                sch.finish()
                sch.start(k)
            if phase != "drive":
                return e_every
            v_ref, steer = self._rot_v, self._rot_steer
        if self._braked:
            self._brake(False, S[0, self._spin_q])
        # speed: PI on wheel torque with ramp and slope feed-forward
        err = v_ref - u
        self._integral = min(2.0, max(-2.0, self._integral + err * self._dtc))
        a_cmd = a_ref + self.KP_SPEED * err + self.KI_SPEED * self._integral + G0 * fz
        torque = 0.5 * a_cmd * self._m_eff * self.wheel_radius_m
        if steer is None:
            # heading: bicycle-model feed-forward + heading feedback
            rate = psidot_ref + self.K_HEADING * (psi_ref - psi)
            speed = max(abs(u), 1.0)
            lim = self.limits.max_lateral_accel_mps2 / speed
            rate = -lim if rate < -lim else (lim if rate > lim else rate)
            steer = -math.atan(self.wheelbase_m * rate / speed) if u >= 0 else 0.0
        self._set_drive(torque, steer)
        return e_every

    def _hold_segment(self, k: int, S: NDArray) -> int:
        """Braked: controls are constant; step until the manoeuvre ends (or the next rest check)."""
        e = self._ctrl_every
        left = self._schedule.steps_left(k)
        if self._frozen or self.engine_idle or self._disturbed or not self.freeze_parked:
            return left
        # freeze once the motion has decayed to the solver floor (as in the settling before t = 0)
        if self._came_to_rest(S):
            self._freeze()
            return left
        return min(10 * e, left)

    def _rotate(self, mv: Manoeuvre, u: float, psi: float, tau: float) -> str:
        """Rotate state machine: ``drive`` (steering locked, speed scheduled on the
        remaining arc), ``stop`` (brakes on, waiting for standstill), ``done``."""
        sch = self._schedule
        sgn = 1.0 if mv.by_deg > 0 else -1.0
        if sch.phase == "":
            sch.phase = "drive"
            sch.rot_target = sch.psi_cmd + math.radians(mv.by_deg)
            self._integral = 0.0
        rem = sgn * (sch.rot_target - psi)                     # heading still to turn, rad
        if sch.phase == "drive":
            R_turn = self.wheelbase_m / math.tan(self.ROTATE_STEER_RAD)
            s = rem * R_turn                                   # remaining arc, m (negative: overshoot)
            # a driver crawls the last degrees and brakes: a reference that falls with the arc asks the wheel
            # torque loop for centimetres per second, which it meets by stalling and lurching (a 180 deg rotate
            # crept 1.8 deg over 16 s at up to 2 cm/s and 0.3 deg/s, which the static detector passes as still:
            # population seed 31 member 158, a consumer IMU, pitch 7 sigma off after its zero-rate updates)
            v = min(self.ROTATE_SPEED_MPS, self.ROTATE_ACCEL_MPS2 * tau,
                    max(self.ROTATE_CRAWL_MPS, min(math.sqrt(2.0 * self.ROTATE_DECEL_MPS2 * abs(s)),
                                                   self.ROTATE_GAIN * abs(s))))
            self._rot_v = math.copysign(v, s)
            self._rot_steer = -sgn * self.ROTATE_STEER_RAD
            if abs(rem) < math.radians(0.2):
                sch.phase = "stop"
            else:
                return "drive"
        self._brake(True, self._state[0, self._spin_q])
        self._set_drive(0.0, self._rot_steer)
        if abs(u) < 1e-3:
            sch.v_cmd = 0.0                                    # ends still, at its target heading
            return "done"
        return "stop"

    def _set_drive(self, torque_per_wheel: float, steer: float) -> None:
        t = max(-self.MAX_WHEEL_TORQUE_NM, min(self.MAX_WHEEL_TORQUE_NM, torque_per_wheel))
        st = max(-self.MAX_STEER_RAD, min(self.MAX_STEER_RAD, steer))
        # Ackermann: inner wheel steers more; steer > 0 = left
        ts = math.tan(st)
        L, h = self.wheelbase_m, 0.5 * self.track_m
        u = self._u_mv                       # memoryview of self._u: fast scalar writes
        a = self._a_cols                     # steer_fl, steer_fr, drive_rl, drive_rr
        u[a[0]] = math.atan(L * ts / (L - h * ts))
        u[a[1]] = math.atan(L * ts / (L + h * ts))
        u[a[2]] = t
        u[a[3]] = t

    # ------------------------------------------------------ per-step signals
    def _disturbance(self, k0: int, out: NDArray) -> None:
        if not self.engine_idle or self._disturbed:     # disturbed: the engine's orders act in the kernel
            return
        w = self._tone_phase(k0, out.shape[0], self.idle_freq_hz, self._idle_phase)
        shape = np.sin(w) + self.idle_harmonic2 * np.sin(2.0 * w + 0.7)
        out[:, self._a_idle[0]] = self.idle_amplitude_n * shape
        out[:, self._a_idle[1]] = self.idle_torque_nm * shape

    def _extras(self, states: NDArray) -> dict[str, NDArray]:
        """The rear wheels' spin rates (rad/s) as a real wheel of radius ``wheel_radius_m`` turns.

        On a rough road the simulated wheel is a sphere whose contact surface is raised by the margin
        ``M = z0 + z_road(s)`` (:func:`_road_forces`); MuJoCo places the contact (and its friction) midway
        between the surfaces, so the simulated wheel rolls on the radius ``r + M / 2``: its hub moves at
        ``v = w_sim (r + M / 2)`` (20 % more than ``w_sim r`` on a class C road).  A real tyre of rolling
        radius r rolls along the profile: ``w r`` is the speed along the road surface,
        ``v sqrt(1 + z'^2)`` (Gillespie 1992, sec. 4: the wheel rolls over the profile's arc length), so the
        wheel spin reported is ``w = w_sim (r + M / 2) / r * sqrt(1 + z'^2)``, z' the slope per distance
        travelled.  Without a road, ``w_sim``.  (The kernel reads the profile at ``s = spin x r``, while the
        car moves ``spin x (r + M / 2)``: the road it feels is the profile stretched by ``(r + z0 / 2) / r``
        (12 % for class B, 25 % for C), so a little smoother than its class; left as is to keep the
        built-in rough-road scenarios' numbers.)"""
        S = np.atleast_2d(states)
        w_rl, w_rr = S[:, self._spin_v[2]].copy(), S[:, self._spin_v[3]].copy()
        if self.road_class == "none":
            return {"wheel_speed_rl_rps": w_rl, "wheel_speed_rr_rps": w_rr}
        prof, r, n = self.road_profile_m, self.wheel_radius_m, self.road_profile_m.shape[1]
        out = {}
        for key, w, q, track in (("wheel_speed_rl_rps", w_rl, self._spin_q[2], 0),
                                 ("wheel_speed_rr_rps", w_rr, self._spin_q[3], 1)):
            u = S[:, q] * self._P[11] / ROAD_DS_M              # the profile under the wheel, as the kernel reads it
            i0 = np.floor(u)
            f = u - i0
            i = (i0 % n).astype(np.int64)
            j = (i + 1) % n
            z = prof[track, i] * (1.0 - f) + prof[track, j] * f
            r_sim = r + 0.5 * (self._road_z0 + z)
            slope = (prof[track, j] - prof[track, i]) / ROAD_DS_M * (self._P[11] / r_sim)   # dz / d(distance)
            out[key] = w * r_sim / r * np.sqrt(1.0 + slope * slope)
        return out
