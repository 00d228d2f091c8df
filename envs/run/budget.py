"""A scenario through the paper's rules, no simulation: the prediction runs are checked against.

:func:`budget_inputs` turns a validated :class:`~alignlab.envs.scenario.schema.Scenario`
into the plain SI :class:`~alignlab.estimator.budget.scenario.BudgetInputs` of the
budget: the IMU figures from its :class:`~alignlab.models.sensors.imu.ImuSpec`,
the aiding sensors from their validated configs, and a motion summary of the
manoeuvre plan (:func:`motion_summary`); :func:`scenario_budget` is the object
``alignlab budget --json`` prints.  The checks of a run against it
(``[expect] budget_rel_tol``, the Monte Carlo RMS) are in :mod:`alignlab.envs.run.score`.

The motion summary is the *planned* kinematics (the driver's commands: speed
ramps, turn rates, the car's stop deceleration and rotate speed), integrated on
a 0.05 s grid over ``[0, duration_s]``; the car follows its plan closely, but the
summary is a budget input, not a truth.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass
from importlib import resources

import numpy as np

from alignlab.envs.scenario.context import declared_drift_nw_mps, floats_free, imu_error_model
from alignlab.envs.scenario.schema import Scenario
from alignlab.estimator.alignment.at_sea import AtSeaOptions
from alignlab.estimator.alignment.fine import DEFAULT_BIAS_CORR_TIME_S
from alignlab.estimator.alignment.strategies import get_strategy
from alignlab.estimator.budget import equations as B
from alignlab.estimator.budget.at_sea import AtSeaInputs, wave_roll_rms_rad
from alignlab.estimator.budget.scenario import BudgetInputs, contributions
from alignlab.models.sensors.magnetometer import MagneticModel, magnetic_model
from alignlab.models.vehicles import hulls, waves
from alignlab.models.vehicles.boat import hull_sensor_sites

#: planned-kinematics grid step (s)
_DT_S = 0.05
#: driver figures of the car (models/vehicles/car.py): stop deceleration, rotate speed, steering lock, wheelbase
_STOP_DECEL_MPS2 = 2.0
_ROTATE_SPEED_MPS = 1.5
_ROTATE_RADIUS_M = 2.70 / math.tan(0.60)


@dataclass(frozen=True)
class MotionSummary:
    """The planned motion over the window ``[0, duration_s]``.

    Attributes
    ----------
    duration_s : s -- window length
    static_time_s : s -- rest before the vehicle first moves (``duration_s`` if it never does)
    speed_change_mps : m/s -- size of the first speed ramp (accelerate or decelerate), 0 if none
    speed_change_time_s : s -- duration of that ramp
    mean_speed_mps : m/s -- distance travelled / (duration_s - static_time_s), 0 if it never moves
    north_speed_mps : m/s -- signed mean North velocity over the whole window (North displacement / duration_s)
    horizontal_accel_mps2 : m/s^2 -- |v_n(end) - v_n(0)| / duration_s: the mean horizontal acceleration
        a static-assumption levelling takes for zero (Eq. 4)
    distance_m : m -- distance travelled
    max_speed_mps : m/s
    moves, accelerates, turns, rotates : what the plan does within the window
    speed_profile : ((t_s, speed_mps), ...) -- the planned forward speed, linear between knots (extension)
    """

    duration_s: float
    static_time_s: float
    speed_change_mps: float
    speed_change_time_s: float
    mean_speed_mps: float
    north_speed_mps: float
    horizontal_accel_mps2: float
    distance_m: float
    max_speed_mps: float
    moves: bool
    accelerates: bool
    turns: bool
    rotates: bool
    speed_profile: tuple = ()


def _segments(manoeuvres, heading_deg: float) -> list[tuple[float, float, float, float, float, float, str]]:
    """Planned (t0, t1, u0, u1, psi0, psi1, kind) pieces: speed and heading linear in each."""
    t, u, psi = 0.0, 0.0, heading_deg
    out = []

    def add(dt: float, u1: float, psi1: float, kind: str):
        nonlocal t, u, psi
        if dt > 0:
            out.append((t, t + dt, u, u1, psi, psi1, kind))
            t += dt
        u, psi = u1, psi1

    for m in manoeuvres:
        if m.kind == "hold":
            stop = u / _STOP_DECEL_MPS2
            add(stop, 0.0, psi, "stop")
            add(max(m.duration_s - stop, 0.0), 0.0, psi, "hold")
        elif m.kind in ("accelerate", "decelerate"):
            add(m.duration_s, m.to_speed_mps, psi, m.kind)
        elif m.kind == "cruise":
            add(m.duration_s, u, psi, "cruise")
        elif m.kind == "turn":
            add(abs(m.by_deg) / m.rate_dps, u, psi + m.by_deg, "turn")
        elif m.kind == "rotate":
            arc = _ROTATE_RADIUS_M * math.radians(abs(m.by_deg))
            # a slow tight U-turn: about arc / speed moving (as a triangle of speed), then a stop
            dt = 2.0 * arc / _ROTATE_SPEED_MPS
            add(0.5 * dt, _ROTATE_SPEED_MPS, psi + 0.5 * m.by_deg, "rotate")
            add(0.5 * dt, 0.0, psi + 0.5 * m.by_deg, "rotate")  # psi is already half-way round
    add(u / _STOP_DECEL_MPS2, 0.0, psi, "stop")
    return out


def motion_summary(manoeuvres, duration_s: float, heading_deg: float = 0.0) -> MotionSummary:
    """Summary of a manoeuvre plan over ``[0, duration_s]`` (see :class:`MotionSummary`).

    Parameters
    ----------
    manoeuvres : sequence of :class:`~alignlab.models.vehicles.manoeuvres.Manoeuvre`
    duration_s : s, > 0
    heading_deg : initial true heading, deg clockwise from North
    """
    T = float(duration_s)
    segs = [s for s in _segments(manoeuvres, heading_deg) if s[0] < T]
    n = max(int(math.ceil(T / _DT_S)), 1)
    t = np.linspace(0.0, T, n + 1)
    if segs:
        bt = np.array([s[0] for s in segs] + [segs[-1][1]])
        bu = np.array([s[2] for s in segs] + [segs[-1][3]])
        bp = np.array([s[4] for s in segs] + [segs[-1][5]])
        u = np.interp(t, bt, bu, right=0.0)
        psi = np.radians(np.interp(t, bt, bp))
    else:
        u, psi = np.zeros_like(t), np.full_like(t, math.radians(heading_deg))
    v_n = np.stack([u * np.cos(psi), u * np.sin(psi)], axis=1)  # North, East
    trap = lambda y: float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))  # noqa: E731
    dist = trap(u)
    moving = u > 1e-9
    t_static = min(next((sg[0] for sg in segs if max(sg[2], sg[3]) > 0), T), T)
    ramp = next((s for s in segs if s[6] in ("accelerate", "decelerate")), None)
    kinds = {s[6] for s in segs}
    return MotionSummary(
        duration_s=T, static_time_s=t_static,
        speed_change_mps=abs(ramp[3] - ramp[2]) if ramp else 0.0,
        speed_change_time_s=min(ramp[1], T) - ramp[0] if ramp else 0.0,
        mean_speed_mps=dist / (T - t_static) if T > t_static else 0.0,
        north_speed_mps=trap(v_n[:, 0]) / T,
        horizontal_accel_mps2=float(np.linalg.norm(v_n[-1] - v_n[0])) / T,
        distance_m=dist, max_speed_mps=float(u.max()), moves=bool(moving.any()),
        accelerates="accelerate" in kinds, turns="turn" in kinds, rotates="rotate" in kinds,
        speed_profile=tuple((round(float(tk), 9), round(float(uk), 9)) for tk, uk in
                            zip(np.append(0.0, [min(s[1], T) for s in segs]),
                                np.append(0.0, [np.interp(min(s[1], T), s[:2], s[2:4]) for s in segs]),
                                strict=True)) + (() if segs and segs[-1][1] >= T else ((T, 0.0),)),
    )


def static_periods(manoeuvres, duration_s: float, heading_deg: float = 0.0) -> tuple:
    """The planned still positions ``((duration_s, heading_rad), ...)`` of a multi-position plan;
    the last hold runs to the end of the window."""
    T = float(duration_s)
    segs = _segments(manoeuvres, heading_deg)
    out = []
    for i, (t0, t1, _u0, _u1, p0, _p1, kind) in enumerate(segs):
        if kind == "hold" and t0 < T:
            last = all(s[6] == "stop" for s in segs[i + 1:])
            out.append(((T if last else min(t1, T)) - t0, math.radians(p0)))
    return tuple(out)


def rotation_rad(manoeuvres, duration_s: float, heading_deg: float = 0.0) -> float:
    """Total |rotation| of the plan's in-place rotations within the window (rad)."""
    return sum(abs(math.radians(s[5] - s[4])) for s in _segments(manoeuvres, heading_deg)
               if s[6] == "rotate" and s[0] < duration_s)


def _site_vector_m(kind: str, a: str, b: str) -> np.ndarray | None:
    """Site ``b`` from site ``a`` of a vehicle model (m, body FLU), read from its XML."""
    try:
        text = resources.files("alignlab.models.vehicles").joinpath(f"{kind}.xml").read_text()
    except (FileNotFoundError, ModuleNotFoundError):
        return None
    pos = {s.get("name"): np.array([float(x) for x in s.get("pos", "0 0 0").split()])
           for s in ET.fromstring(text).iter("site")}
    if a not in pos or b not in pos:
        return None
    return pos[b] - pos[a]


def _option(sc: Scenario, name: str, cls) -> float:
    """A strategy option of the scenario when its method has it, else the option's default in ``cls``."""
    v = getattr(sc.strategy_options, name, None)
    return float(cls.model_fields[name].default if v is None else v)


def at_sea_inputs(sc: Scenario, speed_profile: tuple, duration_s: float) -> AtSeaInputs | None:
    """The covariance-analysis inputs of ``gnss-at-sea`` (a boat with ``[gnss]``), or None.

    The GNSS antenna's lever arm is the hull's mast (``boat.hull_sensor_sites``; the launch: ``boat.xml``),
    the wave-induced roll the linear roll response of the hull to the scenario's sea
    (:func:`~alignlab.estimator.budget.at_sea.wave_roll_rms_rad` at the plan's top speed), the IMU figures the
    strategy's own error model, the filter's bias correlation times and the strategy's stage lengths."""
    v = sc.vehicle
    if v.kind != "boat" or "gnss" not in sc.aiding:
        return None
    gn = sc.aiding["gnss"]
    h = hulls.HULLS[getattr(v, "hull", "launch")]
    part = hulls.particulars(h)
    if h.name == "launch":
        lever = _site_vector_m("boat", "imu", "gnss")
        lever = np.zeros(3) if lever is None else lever
    else:
        st = hull_sensor_sites(h, part)
        lever = np.asarray(st["gnss"], float) - np.asarray(st["imu"], float)
    roll = 0.0
    sea = int(getattr(v, "sea_state", 0) or 0)
    if sea > 0:
        hs = waves.sea_state_hs_m(sea)
        tp = float(v.wave_period_s or waves.peak_period_s(hs))
        spec = waves.jonswap if v.wave_spectrum == "jonswap" else waves.pierson_moskowitz
        u = max((p[1] for p in speed_profile), default=0.0) if getattr(v, "engine", True) else 0.0
        roll = wave_roll_rms_rad(lambda w: spec(w, hs, tp), math.radians(v.wave_from_deg - v.heading_deg), u,
                                 float(v.wave_spreading_s), part["T_roll_s"], h.zeta4, h.zeta4_q)
    e = imu_error_model(sc.imu)
    bct = getattr(sc.strategy_options, "bias_corr_time_s", None)

    def corr(tau: float) -> float:
        if bct is not None:
            return float(bct)
        return float(tau) if math.isfinite(tau) and tau > 0 else DEFAULT_BIAS_CORR_TIME_S

    da = None
    if "dual_antenna" in sc.aiding:
        d = sc.aiding["dual_antenna"]
        if d.baseline_m:
            base = float(d.baseline_m)
        elif h.name == "launch":
            base = _site_separation_m("boat", "antenna1", "antenna2") or 0.0
        else:
            st = hull_sensor_sites(h, part)
            base = float(np.linalg.norm(np.subtract(st["antenna1"], st["antenna2"])))
        da = math.hypot(float(B.eq44_heading_sigma_rad(float(d.relative_sigma_m), float(base))),
                        math.radians(float(getattr(d, "mounting_sigma_deg", 0.0) or 0.0)))
    return AtSeaInputs(
        lat_rad=sc.lat_rad, h_m=float(sc.site.height_m), duration_s=float(duration_s),
        heading_rad=math.radians(v.heading_deg), gyro_bias_rps=e.gyro_bias_total_rps,
        gyro_instability_rps=e.gyro_bias_instability_rps, gyro_arw_rpss=e.gyro_arw_rpss,
        gyro_corr_time_s=corr(e.gyro_bias_corr_time_s), accel_bias_mps2=e.accel_bias_total_mps2,
        accel_instability_mps2=e.accel_bias_instability_mps2, accel_vrw_mpsps=e.accel_vrw_mpsps,
        accel_corr_time_s=corr(e.accel_bias_corr_time_s), accel_misalignment_rad=e.accel_misalignment_rad,
        gnss_horizontal_sigma_m=float(gn.horizontal_sigma_m), gnss_vertical_sigma_m=float(gn.vertical_sigma_m),
        gnss_velocity_sigma_mps=float(gn.velocity_sigma_mps), gnss_rate_hz=float(gn.rate_hz),
        gnss_correlated_fraction=float(gn.correlated_fraction), gnss_correlation_time_s=float(gn.correlation_time_s),
        lever_arm_b=tuple(float(x) for x in lever), speed_profile=tuple(speed_profile),
        coarse_s=_option(sc, "at_sea_coarse_s", AtSeaOptions), level_s=_option(sc, "at_sea_level_s", AtSeaOptions),
        dual_antenna_sigma_rad=da,
        dual_antenna_rate_hz=float(sc.aiding["dual_antenna"].rate_hz) if da is not None else 1.0,
        roll_rms_rad=float(roll), roll_period_s=float(part["T_roll_s"]),
        reprocess=bool(getattr(sc.strategy_options, "at_sea_reprocess",
                               AtSeaOptions.model_fields["at_sea_reprocess"].default)))


def _site_separation_m(kind: str, a: str, b: str) -> float | None:
    """Distance between two MJCF sites of a vehicle model (m), read from its XML."""
    try:
        text = resources.files("alignlab.models.vehicles").joinpath(f"{kind}.xml").read_text()
    except (FileNotFoundError, ModuleNotFoundError):
        return None
    pos = {s.get("name"): np.array([float(x) for x in s.get("pos", "0 0 0").split()])
           for s in ET.fromstring(text).iter("site")}
    if a not in pos or b not in pos:
        return None
    return float(np.linalg.norm(pos[a] - pos[b]))


def _magnetometer_inputs(sc: Scenario, cfg) -> tuple[float, float, float, MagneticModel]:
    """(bias magnitude, disturbance magnitude, horizontal field) in nT for the budget, and the MagneticModel."""
    mm = magnetic_model(sc.lat_rad, sc.lon_rad, float(sc.site.height_m), float(sc.site.decimal_year))
    # Eq. 42: fixed anomalies in the world, their horizontal field at the start point
    dist = 0.0
    for a in cfg.anomalies:
        d2 = float(np.sum(np.square(np.asarray(a.position_m, float))))
        f = np.asarray(a.field_nt, float)[:2] * math.exp(-d2 / (2.0 * a.extent_m**2))
        dist += float(np.sum(f * f))
    return cfg.declared_error_sigma_nt(), math.sqrt(dist), mm.horizontal_nt, mm


def _drift_north_mps(sc: Scenario) -> float:
    """North velocity (m/s) of the drift a boat with the engine off has with the current (the plan's
    holds are still water; Eq. 18-21 needs the speed over ground), 0 otherwise."""
    d = declared_drift_nw_mps(sc)
    return 0.0 if d is None else d[0]


#: static methods whose window the wave-induced motion of a boat disturbs beyond what the budget models
_WAVE_SENSITIVE = ("level", "gyrocompass", "inertial-frame", "magnetometer", "dual-antenna", "static-fine",
                   "multi-position")


def not_predicted_rows(sc: Scenario, method: str) -> tuple[list[dict], list[str]]:
    """Rows the budget cannot predict (all angles null, ``kind`` ``"not predicted"``) and their notes."""
    sea = int(getattr(sc.vehicle, "sea_state", 0) or 0)
    if sc.vehicle.kind != "boat" or sea <= 0 or method not in _WAVE_SENSITIVE:
        return [], []
    row = {"source": f"wave-induced motion (sea state {sea})", "equation": "Eq. 18-21", "kind": "not predicted",
           "heading_deg": None, "roll_deg": None, "pitch_deg": None}
    note = (f"not predicted: the wave-induced sway, heave and yaw of the boat (sea state {sea}) disturb the "
            f"static window ({method}); the budget has no rule for them, the simulation measures them")
    return [row], [note]


def budget_inputs(sc: Scenario, method: str | None = None, duration_s: float | None = None,
                  manoeuvres=None) -> tuple[BudgetInputs, MotionSummary]:
    """The :class:`BudgetInputs` of a scenario.

    Parameters
    ----------
    sc : a validated Scenario
    method : override of ``strategy.method`` (the recommender evaluates several)
    duration_s : override of the window (s)
    manoeuvres : override of the manoeuvre plan (a sequence of Manoeuvre)

    Returns
    -------
    (BudgetInputs, MotionSummary) -- the budget's SI inputs and the planned motion they came from
    """
    T = float(duration_s if duration_s is not None else sc.duration_s)
    ms = motion_summary(sc.manoeuvres if manoeuvres is None else manoeuvres, T, sc.vehicle.heading_deg)
    g, a = sc.imu.gyro, sc.imu.accel
    kw: dict = dict(
        method=method or sc.strategy.method, lat_rad=sc.lat_rad, h_m=float(sc.site.height_m), duration_s=T,
        heading_rad=math.radians(sc.vehicle.heading_deg),
        gyro_bias_repeatability_rps=g.bias_repeatability, gyro_bias_instability_rps=g.bias_instability,
        gyro_arw_rpss=g.white_noise, accel_bias_repeatability_mps2=a.bias_repeatability,
        accel_bias_instability_mps2=a.bias_instability, accel_vrw_mpsps=a.white_noise,
        accel_bias_drift_mps3=np.zeros(3) if a.bias_drift is None else np.asarray(a.bias_drift, float),
        gyro_bias_fixed_rps=g.bias_fixed, accel_bias_fixed_mps2=a.bias_fixed,
        north_speed_mps=ms.north_speed_mps + _drift_north_mps(sc), horizontal_accel_mps2=ms.horizontal_accel_mps2,
        static_time_s=ms.static_time_s, speed_change_mps=ms.speed_change_mps,
        speed_change_time_s=ms.speed_change_time_s, mean_speed_mps=ms.mean_speed_mps,
    )
    aid = sc.aiding
    st = sc.strategy
    plan = sc.manoeuvres if manoeuvres is None else manoeuvres
    kw.update(static_periods=static_periods(plan, T, sc.vehicle.heading_deg),
              rotation_rad=rotation_rad(plan, T, sc.vehicle.heading_deg),
              gyro_scale_factor=float(g.scale_factor), gyro_misalignment_rad=float(g.misalignment_rad),
              accel_misalignment_rad=float(a.misalignment_rad),
              accel_instability_derivative=a.bias_model == "flicker")
    # the fine strategies' still updates: the option, else on but on a floating vehicle that is not moored (fine.py)
    still = getattr(get_strategy(kw["method"]), "still_updates", None)
    zupt, zaru = still(st.zupt, floats_free(sc)) if still is not None else (bool(st.zupt), bool(st.zupt))
    kw.update(speed_profile=ms.speed_profile,
              initial_heading_sigma_rad=math.radians(st.initial_heading_sigma_deg or 2.0),
              zupt_sigma_mps=st.zupt_sigma_mps if zupt else None, zupt_rate_hz=1.0 / st.static_window_s,
              # the zero-rate updates of the still windows, or a filter started from the GNSS track takes the
              # still period's vertical rate as a prior (fine.py)
              still_vertical_rate=bool(zaru or st.initial_heading_deg is None),
              nhc_sigma_mps=st.nhc_sigma_mps)
    if "gnss" in aid:
        gn = aid["gnss"]
        kw["gnss_horizontal_sigma_m"] = float(gn.horizontal_sigma_m)
        kw["gnss_rate_hz"] = float(gn.rate_hz)
        if st.use_gnss_velocity:
            kw["gnss_velocity_sigma_mps"] = float(gn.velocity_sigma_mps)
    if "dual_antenna" in aid:
        da = aid["dual_antenna"]
        kw["dual_antenna_baseline_m"] = da.baseline_m or _site_separation_m(sc.vehicle.kind, "antenna1", "antenna2")
        kw["dual_antenna_relative_sigma_m"] = float(da.relative_sigma_m)
    kw["at_sea"] = at_sea_inputs(sc, ms.speed_profile, T)
    if "odometer" in aid:
        kw["odometer_noise_mps"] = float(aid["odometer"].noise_mps)
        kw["nhc_rate_hz"] = float(aid["odometer"].rate_hz)
    if "magnetometer" in aid:
        kw["magnetometer_bias_nt"], kw["magnetic_disturbance_nt"], kw["horizontal_field_nt"], mm = \
            _magnetometer_inputs(sc, aid["magnetometer"])
        draw = aid["magnetometer"].declination_error_sigma_deg
        kw["declination_draw_sigma_rad"] = mm.declination_sigma_rad if draw is None else math.radians(draw)
        kw.update(inclination_rad=mm.inclination_rad, declination_sigma_rad=mm.declination_sigma_rad,
                  declination_error_rad=math.radians(aid["magnetometer"].model_declination_error_deg)
                  if st.declination_correction else -mm.declination_rad)
    return BudgetInputs(**kw), ms


def scenario_budget(sc: Scenario, method: str | None = None) -> dict:
    """The ``budget --json`` object of a scenario (DESIGN.md), with ``scenario`` and ``motion`` added."""
    inp, ms = budget_inputs(sc, method)
    out = contributions(inp)
    rows, notes = not_predicted_rows(sc, out.get("selected_method") or inp.method)
    if rows:
        out["contributions"] = out["contributions"] + rows
        out["notes"] = list(out.get("notes", [])) + notes
    return {"scenario": sc.name, **out, "motion": asdict(ms)}


def predicted_heading(b: dict) -> tuple[float | None, float, float]:
    """(total heading, signed sum of the fixed heading rows, RSS of the random ones), deg."""
    rows = [r for r in b["contributions"] if r["heading_deg"] is not None]
    fixed = sum(r["heading_deg"] for r in rows if r["kind"] == "fixed")
    rand = math.sqrt(sum(r["heading_deg"] ** 2 for r in rows if r["kind"] != "fixed"))
    return b["total"]["heading_deg"], fixed, rand


__all__ = ["MotionSummary", "motion_summary", "at_sea_inputs", "static_periods", "rotation_rad", "budget_inputs", "scenario_budget",
           "predicted_heading"]
