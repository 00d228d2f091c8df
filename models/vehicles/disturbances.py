"""Physical disturbances of a parked (or driving) car: occupant and load events, doors, turbulent wind
and the engine's orders (``[vehicle] disturbances``, ``[vehicle.disturbance]``; docs/disturbances.md).

Every disturbance is a force or torque on the chassis, applied through ``mjData.xfrc_applied`` by the
car's compiled force kernel (:mod:`.car`).  What does not depend on the state is precomputed here as
arrays and sampled per physics step by vectorised interpolation (:meth:`CarDisturbances.inputs`):

* **occupants and loads**: a clustered (Neyman-Scott) Poisson process.  Cluster centres arrive at
  ``occupant_cluster_rate_per_min``; each holds 1 + Poisson(``occupant_events_per_cluster``) events spread
  exponentially (mean ``occupant_cluster_spread_s``) after it.  An event moves the load at one of five
  positions (four seats, the boot) to a new level drawn from N(0, ``occupant_load_sigma_n``) (a person
  shifting or leaning, a bag set down: the change about the settled load, random sign and size) along a
  ramp of 0.1 s to ``occupant_ramp_s``.  The load is a vertical force at that position: a roll torque
  ``y F`` and a pitch torque ``-x F`` about the centre of mass.  Continuous fidgeting (breathing, small
  movements) is band-limited noise (0.3-8 Hz) of roll, pitch and yaw torque, RMS ``occupant_fidget_nm`` times :data:`FIDGET_AXES`.
* **doors**: closings at ``door_rate_per_min`` (Poisson), each an inward lateral impulse
  ``door_impulse_ns`` (a 25 kg door at about 1.5 m/s is ~40 N s, of which the latch and seals pass on most)
  over 60 ms (a triangle) at the door's position on a random side.
* **wind**: mean ``wind_mean_mps`` from ``wind_from_deg`` (meteorological: where it blows from, clockwise
  from North) plus turbulence of intensity ``turbulence_intensity`` with the Kaimal or von Karman spectrum
  of IEC 61400-1 Ed. 3 (2005) Annex B/C: longitudinal S_u(f) = 4 s^2 (L/U) / (1 + 6 f L/U)^(5/3)
  (Kaimal) or 4 s^2 (L/U) / (1 + 70.8 (f L/U)^2)^(5/6) (von Karman), lateral with sigma 0.8 s and scale
  L_v = L_u / 3 (Kaimal: 2.7 / 8.1), L_u = 8.1 Lambda, Lambda = 0.7 z at height z = 1.5 m (the car).  The
  gusts are synthesised once (random phases, one inverse FFT, periodic over 6553.6 s at 10 Hz) and
  interpolated.  The kernel turns the air velocity relative to the chassis into forces through the drag
  areas (quadratic cross-flow model, Hucho, *Aerodynamics of Road Vehicles*, 4th ed., ch. 4: C_d A about
  0.7 m^2 forward, C_y A about 5 m^2 side-on for a saloon) at the centre of pressure, which gives the side
  force, the yaw moment (centre of pressure ahead of the centre of mass) and the roll moment (above it).
* **engine**: the kernel integrates the crank phase from the rpm (idle, or the rear wheels' speed through
  a five-speed gearbox when driving) and applies orders 0.5, 1, 2, 3 and 4 of the crank speed (an inline
  four: the 2nd order free force and the firing torque dominate, Heisler, *Advanced Engine Technology*,
  ch. 2) at the engine mount, their amplitude growing with (rpm / idle)^2 (inertial forces) up to 4x;
  plus a broadband floor (combustion, accessories, 10-200 Hz) of RMS ``engine_floor_n`` per axis
  (a periodic table of 131 s at the physics rate).

Randomness: each model has its own generator spawned by name from the vehicle's generator's seed
sequence (DESIGN.md "Randomness"); event schedules are drawn in blocks of one hour, each from its own
generator, so the schedule does not depend on how a run is split into chunks.
"""

from __future__ import annotations

import math
import zlib

import numpy as np
from numpy.typing import NDArray

from alignlab.models.errors import ConfigError

AIR_DENSITY_KGPM3 = 1.225          # ISA sea level
GUST_DT_S = 0.1
GUST_SAMPLES = 1 << 16             # periodic gust record: 6553.6 s at 10 Hz
FIDGET_DT_S = 0.02
FIDGET_SAMPLES = 1 << 15           # 655 s at 50 Hz
FLOOR_SAMPLES = 1 << 17            # engine broadband floor: 131 s at 1 kHz
EVENT_BLOCK_S = 3600.0
DOOR_PULSE_S = 0.06
CAR_HEIGHT_M = 1.5                 # reference height of the turbulence (IEC 61400-1: Lambda = 0.7 z)
#: engine orders (of the crank speed) and their amplitude relative to the 2nd order
ENGINE_ORDERS = ((0.5, 0.05), (1.0, 0.4), (2.0, 1.0), (3.0, 0.3), (4.0, 0.25))
#: direction of the force the mounts pass to the body (F, L, U), scaling the orders and the floor: mostly
#: fore-aft, as calibrated on the laser-gyro recording (its 10-50 Hz gyro and accelerometer rows)
ENGINE_FORCE_DIR = (1.0, 0.106, 0.085)
#: where occupant and load events happen: front seats, rear seats, boot (a driver and a passenger in front,
#: the usual crew of a test car)
LOAD_POSITION_WEIGHTS = (0.46, 0.46, 0.03, 0.03, 0.02)
#: fidgeting: relative RMS of the roll, pitch and yaw torques (the occupants' internal forces on the body)
FIDGET_AXES = (1.0, 0.15, 3.0)
#: fidgeting: vertical force (N) per N m of ``occupant_fidget_nm`` (the occupants bouncing on the seats)
FIDGET_HEAVE_N_PER_NM = 6.0
FIDGET_HEAVE_BAND_HZ = (1.0, 8.0)
#: the net load change of an event at each position (the rest is a couple: a person shifting or leaning moves
#: weight across the seat without changing the car's load; a bag set in the boot adds its weight)
LOAD_NET_FRACTION = (0.2, 0.2, 0.2, 0.2, 1.0)
#: probability that an event returns its position to the settled load (a person leaning, then back)
RETURN_PROBABILITY = 0.5
FIDGET_BAND_HZ = (0.1, 8.0)
GEAR_RATIOS = (3.6, 2.1, 1.4, 1.0, 0.8)   # times a final drive of 3.9
FINAL_DRIVE = 3.9
MAX_ENGINE_SCALE = 4.0
#: Hz -- the engine's broadband floor: from here to 200 Hz (or 0.4 x the physics rate)
ENGINE_FLOOR_LOW_HZ = 10.0

#: the presets (``disturbances``): figures per model.  ``typical`` is calibrated against the laser-gyro
#: recording of a parked car with its engine running and people around (docs/disturbances.md, ``alignlab
#: realism``); ``calm`` is a quiet car park (few events, light air), ``harsh`` a busy one in a fresh wind.
CAR_PRESETS: dict[str, dict[str, float | str]] = {
    "none": {"occupant_cluster_rate_per_min": 0.0, "occupant_events_per_cluster": 0.0,
             "occupant_cluster_spread_s": 20.0, "occupant_load_sigma_n": 0.0, "occupant_ramp_s": 1.5,
             "occupant_fidget_nm": 0.0, "door_rate_per_min": 0.0, "door_impulse_ns": 0.0,
             "wind_mean_mps": 0.0, "wind_from_deg": 270.0, "turbulence_intensity": 0.0, "gust_spectrum": "kaimal",
             "drag_area_front_m2": 0.70, "drag_area_side_m2": 5.0, "pressure_centre_ahead_m": 0.3,
             "pressure_centre_above_m": 0.25, "engine_idle_rpm": 850.0, "engine_order_force_n": 0.0,
             "engine_order_torque_nm": 0.0, "engine_floor_n": 0.0},
}
CAR_PRESETS["calm"] = {**CAR_PRESETS["none"], "occupant_cluster_rate_per_min": 0.2, "occupant_events_per_cluster": 1.0,
                       "occupant_load_sigma_n": 150.0, "occupant_fidget_nm": 3.0, "door_rate_per_min": 0.02,
                       "door_impulse_ns": 20.0, "wind_mean_mps": 2.0, "turbulence_intensity": 0.2,
                       "engine_order_force_n": 120.0, "engine_order_torque_nm": 20.0, "engine_floor_n": 120.0}
CAR_PRESETS["typical"] = {**CAR_PRESETS["none"], "occupant_cluster_rate_per_min": 1.4,
                          "occupant_events_per_cluster": 2.0, "occupant_load_sigma_n": 350.0,
                          "occupant_fidget_nm": 6.0, "door_rate_per_min": 0.1, "door_impulse_ns": 35.0,
                          "wind_mean_mps": 4.0, "turbulence_intensity": 0.25,
                          "engine_order_force_n": 376.0, "engine_order_torque_nm": 57.0, "engine_floor_n": 376.0}
CAR_PRESETS["harsh"] = {**CAR_PRESETS["typical"], "occupant_cluster_rate_per_min": 3.0,
                        "occupant_events_per_cluster": 3.0, "occupant_load_sigma_n": 600.0,
                        "occupant_fidget_nm": 20.0, "door_rate_per_min": 0.5, "door_impulse_ns": 60.0,
                        "wind_mean_mps": 10.0, "turbulence_intensity": 0.3,
                        "engine_order_force_n": 750.0, "engine_order_torque_nm": 110.0, "engine_floor_n": 750.0}


def car_disturbance_figures(preset: str, table: dict | None) -> dict:
    """The figures of a car's disturbances: the preset's, overridden by the ``[vehicle.disturbance]`` keys set."""
    if preset not in CAR_PRESETS:
        raise ConfigError(f"vehicle.disturbances must be one of {', '.join(CAR_PRESETS)}, got {preset!r}",
                          key="vehicle.disturbances")
    out = dict(CAR_PRESETS[preset])
    for k, v in (table or {}).items():
        if v is not None:
            out[k] = v
    return out


def named_rng(rng: np.random.Generator | None, name: str, *extra: int) -> np.random.Generator:
    """An independent generator for the disturbance ``name`` (and block ``extra``), spawned from the seed
    sequence of the vehicle's generator ``rng`` (``SeedSequence(0)`` without one): drawing from it does not
    move the vehicle's own stream."""
    ss = getattr(getattr(rng, "bit_generator", None), "seed_seq", None)
    entropy = ss.entropy if ss is not None else 0
    key = (tuple(ss.spawn_key) if ss is not None else ()) + (zlib.crc32(name.encode()), *extra)
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(entropy=entropy, spawn_key=key)))


# ------------------------------------------------------------------------------------------- spectra


def kaimal_psd(f: NDArray, sigma: float, L_m: float, U_mps: float) -> NDArray:
    """IEC 61400-1 Kaimal spectrum, one-sided, (m/s)^2/Hz: 4 s^2 (L/U) / (1 + 6 f L/U)^(5/3)."""
    return 4.0 * sigma ** 2 * (L_m / U_mps) / (1.0 + 6.0 * f * L_m / U_mps) ** (5.0 / 3.0)


def von_karman_psd(f: NDArray, sigma: float, L_m: float, U_mps: float) -> NDArray:
    """Von Karman longitudinal spectrum, one-sided, (m/s)^2/Hz: 4 s^2 (L/U) / (1 + 70.8 (f L/U)^2)^(5/6)."""
    return 4.0 * sigma ** 2 * (L_m / U_mps) / (1.0 + 70.8 * (f * L_m / U_mps) ** 2) ** (5.0 / 6.0)


def gust_scales(U_mps: float, intensity: float, z_m: float = CAR_HEIGHT_M) -> tuple[float, float, float, float]:
    """(sigma_u, L_u, sigma_v, L_v): IEC 61400-1 Ed. 3 Annex B: Lambda = 0.7 z (z < 60 m), L_u = 8.1 Lambda,
    L_v = 2.7 Lambda, sigma_v = 0.8 sigma_u."""
    lam = 0.7 * z_m
    s_u = intensity * U_mps
    return s_u, 8.1 * lam, 0.8 * s_u, 2.7 * lam


def synthesise(psd: NDArray, df: float, n: int, rng: np.random.Generator) -> NDArray:
    """A periodic record of ``n`` samples whose one-sided PSD is ``psd`` (at k df, k = 0 .. n/2), random
    phases: x = sum_k sqrt(2 S_k df) cos(2 pi k df t + phi_k) (one inverse FFT)."""
    a = np.sqrt(2.0 * np.maximum(psd, 0.0) * df)
    a[0] = 0.0
    c = 0.5 * n * a * np.exp(1j * rng.uniform(0.0, 2.0 * math.pi, len(a)))
    return np.fft.irfft(c, n=n)


def band_noise(n: int, dt: float, lo_hz: float, hi_hz: float, rms: float, rng: np.random.Generator) -> NDArray:
    """A periodic record of flat-spectrum noise between ``lo_hz`` and ``hi_hz`` of RMS ``rms``."""
    f = np.fft.rfftfreq(n, dt)
    band = (f >= lo_hz) & (f <= hi_hz)
    psd = np.where(band, rms ** 2 / max(hi_hz - lo_hz, 1e-12), 0.0)
    return synthesise(psd, f[1] - f[0], n, rng)


def gust_record(U_mps: float, intensity: float, spectrum: str, rng: np.random.Generator,
                n: int = GUST_SAMPLES, dt: float = GUST_DT_S) -> NDArray:
    """Longitudinal and lateral gusts (m/s), shape (2, n), periodic, sampled every ``dt``."""
    out = np.zeros((2, n))
    if U_mps <= 0.0 or intensity <= 0.0:
        return out
    s_u, L_u, s_v, L_v = gust_scales(U_mps, intensity)
    f = np.fft.rfftfreq(n, dt)
    fn = kaimal_psd if spectrum == "kaimal" else von_karman_psd
    out[0] = synthesise(fn(f, s_u, L_u, U_mps), f[1] - f[0], n, rng)
    out[1] = synthesise(fn(f, s_v, L_v, U_mps), f[1] - f[0], n, rng)
    return out


# ------------------------------------------------------------------------------------------- events


class EventSchedule:
    """Load levels at ``positions`` (body-frame points, m from the centre of mass) from a clustered Poisson
    process, drawn in blocks of :data:`EVENT_BLOCK_S` (deterministic per block).

    :meth:`loads` gives the vertical force at each position at the times asked (vectorised ``np.interp``)."""

    def __init__(self, fig: dict, n_positions: int, rng: np.random.Generator | None):
        self.fig = fig
        self.n = n_positions
        self.rng = rng
        self.blocks = 0
        self.events: list[tuple[float, int, float, float]] = []   # (t, position, level, ramp)
        self.bp_t: list[NDArray] = []
        self.bp_f: list[NDArray] = []
        self._build()

    def _draw_block(self, b: int) -> None:
        fig = self.fig
        lam = fig["occupant_cluster_rate_per_min"] / 60.0
        if lam <= 0.0 or fig["occupant_load_sigma_n"] <= 0.0:
            return
        r = named_rng(self.rng, "vehicle.occupants", b)
        t0 = b * EVENT_BLOCK_S
        k = r.poisson(lam * EVENT_BLOCK_S)
        centres = np.sort(t0 + r.uniform(0.0, EVENT_BLOCK_S, k))
        for c in centres:
            m = 1 + r.poisson(fig["occupant_events_per_cluster"])
            times = c + np.concatenate([[0.0], r.exponential(fig["occupant_cluster_spread_s"], m - 1)])
            pos = r.choice(self.n, size=m, p=np.array(LOAD_POSITION_WEIGHTS[:self.n]) /
                           sum(LOAD_POSITION_WEIGHTS[:self.n]))
            lev = r.normal(0.0, fig["occupant_load_sigma_n"], m) * (r.random(m) >= RETURN_PROBABILITY)
            ramp = r.uniform(0.1, max(0.1, fig["occupant_ramp_s"]), m)
            self.events.extend(zip(times.tolist(), pos.tolist(), lev.tolist(), ramp.tolist(), strict=True))

    def _build(self) -> None:
        ev = sorted(self.events)
        self.bp_t, self.bp_f = [], []
        for p in range(self.n):
            ts = [-1e9]
            fs = [0.0]
            mine = [e for e in ev if e[1] == p]
            for i, (t, _, lev, ramp) in enumerate(mine):
                nxt = mine[i + 1][0] if i + 1 < len(mine) else math.inf
                ramp = min(ramp, 0.5 * (nxt - t))
                if t <= ts[-1]:
                    continue
                ts += [t, t + ramp]
                fs += [fs[-1], lev]
            self.bp_t.append(np.array(ts))
            self.bp_f.append(np.array(fs))

    def set_events(self, events: list[tuple[float, int, float, float]]) -> None:
        """Replace the schedule by ``events`` (time s, position index, new level N, ramp s), no random draws
        (a controlled test)."""
        self.events = list(events)
        self.blocks = 10 ** 9
        self._build()

    def ensure(self, t_max: float) -> None:
        """Draw the blocks up to ``t_max`` plus one (a cluster spills over a block's end)."""
        need = int(t_max // EVENT_BLOCK_S) + 2
        if need > self.blocks:
            for b in range(self.blocks, need):
                self._draw_block(b)
            self.blocks = need
            self._build()

    def loads(self, t: NDArray) -> NDArray:
        """Vertical load change (N, + up) at each position, shape (n_positions, len(t))."""
        self.ensure(float(t[-1]))
        return np.stack([np.interp(t, self.bp_t[p], self.bp_f[p]) for p in range(self.n)])


def door_pulses(fig: dict, rng: np.random.Generator | None, t_end: float) -> tuple[NDArray, NDArray]:
    """Door closings up to ``t_end``: times (s) and signed lateral impulses (N s, + = towards the left)."""
    lam = fig["door_rate_per_min"] / 60.0
    if lam <= 0.0 or fig["door_impulse_ns"] <= 0.0:
        return np.zeros(0), np.zeros(0)
    r = named_rng(rng, "vehicle.doors")
    k = r.poisson(lam * t_end)
    t = np.sort(r.uniform(0.0, t_end, k))
    # a door on the left closes towards the right (-y) and vice versa
    sign = np.where(r.random(k) < 0.5, -1.0, 1.0)
    return t, sign * fig["door_impulse_ns"] * r.uniform(0.6, 1.4, k)


def gear_rpm(speed_mps: float, wheel_radius_m: float, idle_rpm: float) -> float:
    """Engine rpm for a road speed: the highest gear of :data:`GEAR_RATIOS` that keeps at least 1500 rpm,
    first gear below that, never below idle (pure Python; the kernel has its own copy)."""
    w = abs(speed_mps) / wheel_radius_m * FINAL_DRIVE * 60.0 / (2.0 * math.pi)
    rpm = w * GEAR_RATIOS[0]
    for g in GEAR_RATIOS:
        if w * g >= 1500.0:
            rpm = w * g
    return max(idle_rpm, rpm)
