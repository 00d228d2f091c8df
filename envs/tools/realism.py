"""``alignlab realism``: compare a real IMU recording with a simulated scenario on the statistics that
decide alignment (docs/disturbances.md).

Both signals are IMU increments in the body axes FLU (the recording mapped with its reader's axes). The
statistics, each computed per gyro and accelerometer axis (rates: gyro in deg/h, accelerometer in mg):

* ``psd_rms``: the RMS of the signal (mean removed) in each band of :data:`BANDS` (Welch PSD of 100 s
  Hann segments, 50 % overlap, integrated over the band); a band above the Nyquist frequency of either
  signal is left out;
* ``allan_dev``: the overlapping Allan deviation at tau = 1, 10 and 100 s (IEEE Std 952-1997, C.1);
* ``mean_rate_scatter``: the standard deviation of the 30 s means of each gyro rate (what gyrocompassing
  averages);
* ``step_tilt_rate`` / ``step_tilt_size_median`` / ``step_tilt_size_max``: step tilts in roll and
  pitch (events per minute, deg), found on the gyro-integrated angle (:func:`step_tilts`).

One row per statistic: ``{"quantity", "axis", "band", "unit", "real", "sim", "ratio", "floor",
"resolved"}`` (DESIGN.md ``realism --json``); ``ratio`` = sim / real. A row is **resolved** when the real
value is at least :data:`RESOLVED_FACTOR` times its sensor noise floor: the same statistic of the sensor's
own noise alone, in closed form from the scenario's ``[imu]`` (the model of the recording's sensor): white
noise (ARW / VRW), bias instability (flicker, h_-1 = (0.664 B)^2 / (2 ln 2)) and increment quantisation
(an accumulating quantiser: the rate error is the difference of a uniform error of variance q^2 / 12).
For the step-tilt rows the floor is the detector's threshold against the angle noise; a count row is
resolved when the real data hold at least :data:`MIN_EVENTS` events, a size row likewise.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import signal as sps

from alignlab.envs.replay.readers import Recording, axes_matrix
from alignlab.envs.run.runner import rng_for, simulate_truth
from alignlab.envs.scenario.schema import Scenario
from alignlab.models.errors import ConfigError
from alignlab.models.sensors.imu import ImuModel

#: PSD bands (Hz): below 0.1, 0.1-1, 1-10, 10-50, above 50
BANDS: tuple[tuple[str, float, float], ...] = (
    ("<0.1 Hz", 0.0, 0.1), ("0.1-1 Hz", 0.1, 1.0), ("1-10 Hz", 1.0, 10.0), ("10-50 Hz", 10.0, 50.0),
    (">50 Hz", 50.0, math.inf))
ALLAN_TAUS_S = (1.0, 10.0, 100.0)
MEAN_RATE_BLOCK_S = 30.0
#: a row is resolved when the real value is at least this multiple of its sensor-noise floor: the motion
#: then holds at least 3/4 of the statistic's power
RESOLVED_FACTOR = 2.0
MIN_EVENTS = 3
#: step-tilt detector: 1 s means of the gyro-integrated angle; a step is the difference of the means of the
#: 3 s after and the 3 s before (1 s apart), beyond STEP_THRESHOLD_DEG, one per STEP_SEPARATION_S
STEP_THRESHOLD_DEG = 0.02
STEP_SEPARATION_S = 6.0
SEGMENT_S = 100.0
AXES = ("F", "L", "U")
RAD_TO_DPH = 180.0 / math.pi * 3600.0
MPS2_TO_MG = 1000.0 / 9.80665


@dataclass
class ImuSeries:
    """IMU increments, body FLU: ``dtheta`` (n, 3) rad, ``dv`` (n, 3) m/s at ``rate_hz``."""

    dtheta: NDArray
    dv: NDArray
    rate_hz: float

    @property
    def duration_s(self) -> float:
        return len(self.dtheta) / self.rate_hz


# ------------------------------------------------------------------------------------- statistics


def band_rms(x: NDArray, fs: float) -> dict[str, float | None]:
    """RMS of ``x`` (n,) (mean removed) in each band of :data:`BANDS` (None above Nyquist or below
    the resolution of the segments)."""
    nper = min(len(x), int(round(SEGMENT_S * fs)))
    f, P = sps.welch(x - x.mean(), fs=fs, window="hann", nperseg=nper, noverlap=nper // 2, detrend="constant")
    df = f[1] - f[0]
    out: dict[str, float | None] = {}
    for name, lo, hi in BANDS:
        if lo >= 0.5 * fs * 0.999:
            out[name] = None
            continue
        sel = (f > max(lo, 0.0)) & (f <= hi) if lo > 0 else (f > 0) & (f <= hi)
        out[name] = float(math.sqrt(P[sel].sum() * df)) if sel.any() else None
    return out


def allan_dev(x: NDArray, fs: float, taus_s=ALLAN_TAUS_S) -> dict[float, float | None]:
    """Overlapping Allan deviation of the rate ``x`` (n,) at each tau (s) (None when tau > T / 3)."""
    theta = np.concatenate([[0.0], np.cumsum(x) / fs])
    n = len(x)
    out: dict[float, float | None] = {}
    for tau in taus_s:
        m = int(round(tau * fs))
        if m < 1 or 3 * m > n:
            out[tau] = None
            continue
        d = theta[2 * m:] - 2.0 * theta[m:-m] + theta[:-2 * m]
        out[tau] = float(math.sqrt(np.mean(d * d) / (2.0 * tau * tau)))
    return out


def mean_rate_scatter(x: NDArray, fs: float, block_s: float = MEAN_RATE_BLOCK_S) -> float | None:
    """Standard deviation of the ``block_s`` means of the rate ``x`` (None with fewer than 3 blocks)."""
    m = int(round(block_s * fs))
    k = len(x) // m
    if k < 3:
        return None
    return float(x[:k * m].reshape(k, m).mean(axis=1).std(ddof=1))


def step_tilts(omega: NDArray, fs: float) -> NDArray:
    """Sizes (deg, signed) of the step tilts about one axis, from its rate ``omega`` (n,) rad/s.

    The mean rate of the window (Earth rate and bias) is removed, the angle integrated and averaged over
    1 s; at each second k the step is mean(angle[k+1 .. k+3]) - mean(angle[k-4 .. k-2]); steps beyond
    :data:`STEP_THRESHOLD_DEG` that are the largest within +-:data:`STEP_SEPARATION_S` / 2 count.
    """
    m = int(round(fs))
    k = len(omega) // m
    if k < 8:
        return np.zeros(0)
    ang = np.cumsum(omega[:k * m] - omega[:k * m].mean()) / fs * (180.0 / math.pi)
    a = ang.reshape(k, m).mean(axis=1)
    c = np.concatenate([[0.0], np.cumsum(a)])
    idx = np.arange(4, k - 3)
    after = (c[idx + 4] - c[idx + 1]) / 3.0
    before = (c[idx - 1] - c[idx - 4]) / 3.0
    d = after - before
    half = int(STEP_SEPARATION_S // 2)
    mag = np.abs(d)
    pad = np.concatenate([np.zeros(half), mag, np.zeros(half)])
    win = np.lib.stride_tricks.sliding_window_view(pad, 2 * half + 1).max(axis=1)
    peak = (mag >= STEP_THRESHOLD_DEG) & (mag >= win)
    # a flat top (two equal maxima) counts once
    peak[1:] &= ~(peak[:-1] & (mag[1:] == mag[:-1]))
    return d[peak]


# ------------------------------------------------------------------------------------- noise floors


def _noise_density2(white: float, bias_inst: float, q: float, fs: float, f: NDArray) -> NDArray:
    """One-sided PSD (unit^2/Hz) of a sensor's own noise at the frequencies ``f``: white of Allan
    coefficient ``white`` (unit/sqrt(Hz): N^2 / tau, one-sided level 2 N^2), flicker of bias instability ``bias_inst`` (unit), quantum ``q`` of the increments
    (unit * s)."""
    h = (0.664 * bias_inst) ** 2 / (2.0 * math.log(2.0))
    return 2.0 * white ** 2 + h / np.maximum(f, 1e-9) + 8.0 * (q * q / 12.0) * fs * np.sin(np.pi * f / fs) ** 2


def noise_floors(white: float, bias_inst: float, q: float, fs: float, T_s: float) -> dict:
    """The statistics of the sensor's own noise alone (closed form), keyed as :func:`statistics`' rows."""
    out: dict = {}
    f_lo = 1.0 / min(SEGMENT_S, T_s)
    for name, lo, hi in BANDS:
        hi2 = min(hi, 0.5 * fs)
        if max(lo, f_lo) >= hi2:
            out[("psd_rms", name)] = None
            continue
        f = np.linspace(max(lo, f_lo), hi2, 2001)
        out[("psd_rms", name)] = float(math.sqrt(np.trapezoid(_noise_density2(white, bias_inst, q, fs, f), f)))
    h = (0.664 * bias_inst) ** 2 / (2.0 * math.log(2.0))
    for tau in ALLAN_TAUS_S:
        # white: N^2 / tau; flicker: 2 ln2 h; quantisation: 3 q^2 / tau^2 (IEEE 952, with q^2/12 per sample)
        out[("allan_dev", f"tau={tau:g} s")] = math.sqrt(white ** 2 / tau + 2 * math.log(2) * h
                                                          + 3.0 * (q / math.sqrt(12.0)) ** 2 / tau ** 2)
    out[("mean_rate_scatter", f"{MEAN_RATE_BLOCK_S:g} s")] = math.sqrt(
        white ** 2 / MEAN_RATE_BLOCK_S + 2 * math.log(2) * h + 2 * q * q / 12.0 / MEAN_RATE_BLOCK_S ** 2)
    return out


# ------------------------------------------------------------------------------------- the table


def statistics(s: ImuSeries) -> dict:
    """{(quantity, axis, band): value} of a series: gyro rates in deg/h, accelerometers in mg, tilts in deg."""
    fs = s.rate_hz
    w = s.dtheta * fs * RAD_TO_DPH
    a = s.dv * fs * MPS2_TO_MG
    out: dict = {}
    for sensor, X in (("gyro", w), ("accel", a)):
        for i, ax in enumerate(AXES):
            name = f"{sensor}_{ax}"
            for band, v in band_rms(X[:, i], fs).items():
                out[("psd_rms", name, band)] = v
            for tau, v in allan_dev(X[:, i], fs).items():
                out[("allan_dev", name, f"tau={tau:g} s")] = v
            if sensor == "gyro":
                out[("mean_rate_scatter", name, f"{MEAN_RATE_BLOCK_S:g} s")] = mean_rate_scatter(X[:, i], fs)
    minutes = s.duration_s / 60.0
    for i, ax in ((0, "roll"), (1, "pitch")):
        steps = np.abs(step_tilts(s.dtheta[:, i] * fs, fs))
        out[("step_tilt_rate", ax, "per min")] = len(steps) / minutes
        out[("step_tilt_size_median", ax, "deg")] = float(np.median(steps)) if len(steps) else None
        out[("step_tilt_size_max", ax, "deg")] = float(steps.max()) if len(steps) else None
        out[("_step_count", ax, "")] = len(steps)
    return out


def _units(quantity: str, axis: str) -> str:
    if quantity.startswith("step_tilt_rate"):
        return "1/min"
    if quantity.startswith("step_tilt"):
        return "deg"
    return "deg/h" if axis.startswith("gyro") else "mg"


def compare(real: ImuSeries, sim: ImuSeries, imu_spec) -> list[dict]:
    """The realism table: one row per statistic, sim / real, and whether the real data resolve it.

    ``imu_spec``: the scenario's :class:`~alignlab.models.sensors.imu_config.ImuSpec` (SI), the model of
    the recording's sensor, for the noise floors."""
    R, S = statistics(real), statistics(sim)
    fs = min(real.rate_hz, sim.rate_hz)
    g, ac = imu_spec.gyro, imu_spec.accel
    floors = {"gyro": noise_floors(g.white_noise * RAD_TO_DPH, g.bias_instability * RAD_TO_DPH,
                                   g.quantization * RAD_TO_DPH, real.rate_hz, real.duration_s),
              "accel": noise_floors(ac.white_noise * MPS2_TO_MG, ac.bias_instability * MPS2_TO_MG,
                                    ac.quantization * MPS2_TO_MG, real.rate_hz, real.duration_s)}
    rows = []
    for key, rv in R.items():
        q, axis, band = key
        if q.startswith("_"):
            continue
        if q == "psd_rms" and dict((b[0], b[1]) for b in BANDS)[band] >= 0.5 * fs:
            continue                                  # above the Nyquist frequency of one of them
        sv = S.get(key)
        if q.startswith("step_tilt"):
            floor = STEP_THRESHOLD_DEG if q != "step_tilt_rate" else None
            resolved = R[("_step_count", axis, "")] >= MIN_EVENTS
        else:
            floor = floors[axis.split("_")[0]].get((q, band))
            resolved = rv is not None and floor is not None and rv >= RESOLVED_FACTOR * floor
        ratio = (sv / rv) if (rv and sv is not None) else None
        rows.append({"quantity": q, "axis": axis, "band": band, "unit": _units(q, axis), "real": rv, "sim": sv,
                     "ratio": ratio, "floor": floor, "resolved": bool(resolved)})
    return rows


# ------------------------------------------------------------------------------------- inputs


def recording_series(rec: Recording, window_s: tuple[float, float] | None = None) -> ImuSeries:
    """The recording's increments in FLU (its reader's axes), cut to ``window_s`` (s from its start)."""
    M = axes_matrix(rec.axes)
    t = rec.t_s - rec.t_begin_s
    if window_s is not None:
        a, b = (float(x) for x in window_s)
        if not (math.isfinite(a) and math.isfinite(b)) or a < 0 or b <= a:
            raise ConfigError(f"--window-s {a:g} {b:g}: need 0 <= START < END", "--window-s")
        if b > rec.duration_s + 0.5 / rec.rate_hz:
            raise ConfigError(f"--window-s {a:g} {b:g} is outside the data: {rec.path} spans 0 to "
                              f"{rec.duration_s:.3f} s", "--window-s")
        sel = (t > a) & (t <= b + 0.5 / rec.rate_hz)
    else:
        sel = np.ones(len(t), dtype=bool)
    if sel.sum() < 60 * rec.rate_hz:
        raise ConfigError(f"--window-s: {rec.path}: the window must hold at least 60 s of data", "--window-s")
    return ImuSeries(rec.dtheta[sel] @ M.T, rec.dv[sel] @ M.T, float(rec.rate_hz))


def simulated_series(sc: Scenario, run_index: int = 0) -> ImuSeries:
    """The scenario's IMU increments (its truth through its IMU model; no strategy runs)."""
    src = simulate_truth(sc, run_index)
    imu = ImuModel(sc.imu, sc.physics_hz, rng_for(sc.seed, "imu.gyro", run_index),
                   rng_for(sc.seed, "imu.accel", run_index))
    th, dv = [], []
    for chunk in src.chunks:
        b = imu.process(chunk)
        th.append(b.dtheta_b)
        dv.append(b.dv_b)
    return ImuSeries(np.concatenate(th), np.concatenate(dv), float(sc.imu.rate_hz))


def realism(rec: Recording, sc: Scenario, window_s: tuple[float, float] | None = None,
            match_length: bool = True) -> dict:
    """``realism --json``: ``{"recording", "scenario", "window_s", "rows", "summary"}``.

    ``match_length``: simulate the scenario for as long as the recording's window (its plan holds its last
    state to the end), so that both sides of a row average over the same time (random events make short
    windows differ by factors)."""
    real = recording_series(rec, window_s)
    if match_length:
        sc = dataclasses.replace(sc, duration_s=float(math.floor(real.duration_s)))
    sim = simulated_series(sc)
    rows = compare(real, sim, sc.imu)
    res = [r for r in rows if r["resolved"] and r["ratio"] is not None]
    worst = max(res, key=lambda r: abs(math.log(r["ratio"])) if r["ratio"] > 0 else math.inf, default=None)
    return {"recording": rec.path, "scenario": sc.name, "window_s": list(window_s) if window_s else None,
            "real_duration_s": real.duration_s, "sim_duration_s": sim.duration_s, "rows": rows,
            "summary": {"resolved": len(res), "within_factor_2": sum(0.5 <= r["ratio"] <= 2.0 for r in res),
                        "worst": None if worst is None else {k: worst[k] for k in ("quantity", "axis", "band",
                                                                                    "ratio")}}}
