"""What one MuJoCo step of the rolling car costs, by model option, measured side by side in one process.

The car of ``alignlab bench --drive`` (``car-gnss-inmotion`` with the drive's plan, the ``fast`` profile: 500 Hz)
is built by the project's own vehicle code, driven 45 s into its plan (cruising at 12 m/s), and then each variant
of its compiled model is stepped with the controls held (``mj_step(m, d, nstep=N)``, MuJoCo's floor: no driver,
no data extraction) from a copy of that state.  The variants:

* ``as built`` -- the model of the drive (16 degrees of freedom, 4 wheel contacts, 12 constraint rows);
* ``eulerdamp off`` -- MuJoCo's implicit joint damping in Euler disabled (``mjDSBL_EULERDAMP``): one
  factorisation less per step, the damping explicit (stable here: ``h c / m`` at most 0.1);
* ``tyre carcass`` -- ``vehicle.tyre_compliance = true``: the tyre slides (24 degrees of freedom) with their
  locks engaged as while rolling (20 rows);
* ``contacts off`` -- ``mjDSBL_CONTACT``: no collision or contact rows (the car falls; an upper bound on what a
  car without MuJoCo's contacts could save in the solver, not a car).

The variants run in turns, ``--rounds`` times, and the fastest round of each is printed (the VM's speed drifts
by tens of percent from minute to minute: compare within a run).

    python benchmarks/car_step_cost.py [--steps N] [--rounds R] [--json]
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time

import mujoco
import numpy as np

from alignlab.envs.run.runner import make_vehicle, rng_for
from alignlab.envs.scenario.schema import load_scenario
from alignlab.envs.tools.bench import DRIVE_SCENARIO, DRIVE_SETS

DRIVE_S = 45.0


def _rolling(extra_sets: list[str]):
    sc = load_scenario(DRIVE_SCENARIO, sets=[*DRIVE_SETS, 'simulation.physics="fast"', *extra_sets])
    v = make_vehicle(sc, rng_for(sc.seed, "vehicle"))
    v.step(int(round(DRIVE_S * sc.physics_hz)))
    # a data of its own from the vehicle's current state and the controls of its last step, held
    return v.model, _data(v.model, v.data), sc.physics_hz


def variants() -> dict[str, tuple[mujoco.MjModel, mujoco.MjData]]:
    m, d, _ = _rolling([])
    out = {"as built": (m, d)}
    m2 = _copy(m)
    m2.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_EULERDAMP)
    out["eulerdamp off"] = (m2, _data(m2, d))
    mt, dt, _ = _rolling(["vehicle.tyre_compliance=true"])
    out["tyre carcass"] = (mt, dt)
    m3 = _copy(m)
    m3.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    out["contacts off"] = (m3, _data(m3, d))
    return out


def _copy(m: mujoco.MjModel) -> mujoco.MjModel:
    return copy.deepcopy(m)


def _data(m: mujoco.MjModel, src: mujoco.MjData) -> mujoco.MjData:
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.ctrl[:] = src.qpos, src.qvel, src.ctrl
    d.eq_active[:] = src.eq_active
    return d


def measure(steps: int, rounds: int) -> dict:
    vs = variants()
    states = {k: (d.qpos.copy(), d.qvel.copy()) for k, (_, d) in vs.items()}
    best = {k: np.inf for k in vs}
    for r in range(rounds):
        for k, (m, d) in vs.items():
            d.qpos[:], d.qvel[:] = states[k]
            d.time = 0.0
            t0 = time.perf_counter()
            mujoco.mj_step(m, d, nstep=steps)
            best[k] = min(best[k], (time.perf_counter() - t0) / steps)
        print(f"round {r + 1}/{rounds}", file=sys.stderr)
    return {k: {"us_per_step": best[k] * 1e6, "nv": int(vs[k][0].nv), "nefc": int(vs[k][1].nefc),
                "ratio_to_as_built": best[k] / best["as built"]} for k in vs}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000, help="steps per variant and round (default 5000: 10 s)")
    ap.add_argument("--rounds", type=int, default=8, help="rounds; the fastest of each variant is kept")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    res = measure(args.steps, args.rounds)
    if args.json:
        print(json.dumps(res, indent=2))
        return
    print(f"{'variant':16s} {'us/step':>8s} {'nv':>3s} {'rows':>4s} {'ratio':>6s}")
    for k, r in res.items():
        print(f"{k:16s} {r['us_per_step']:8.2f} {r['nv']:3d} {r['nefc']:4d} {r['ratio_to_as_built']:6.2f}")


if __name__ == "__main__":
    main()
