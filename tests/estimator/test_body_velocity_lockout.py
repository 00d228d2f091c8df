"""No lock-out on a body-velocity aid (issue 14): a boat carried by a current with a DVL.

Population seed 1 member 1 (``auto`` on a boat, industrial IMU, magnetometer and DVL, a 0.74 m/s
current): the levelling hold looks still to the IMU, the filter started at rest and its zero-velocity
updates held it there, and every DVL update after was refused (197 of 197, 0.9 m/s velocity error)
without a warning that names a restart.  Now the filter starts from the DVL's velocity over ground,
a window the DVL shows moving gets no zero-velocity update, and 25 DVL (or odometer) updates refused
in a row re-initialise the velocity from that sensor, recorded in the warnings.
"""

from __future__ import annotations

import copy

import pytest

from alignlab.envs.run.runner import Run
from alignlab.envs.scenario.schema import validate_scenario
from alignlab.envs.tools.population import lockout_reason
from alignlab.estimator.alignment.fine import REINIT_REFUSALS

CURRENT_NW_MPS = (0.71, -0.23)  # 0.75 m/s, member 1's current
BOAT = {
    "name": "boat-dvl-current", "duration_s": 30.0, "seed": 7,
    "site": {"lat_deg": -13.5, "lon_deg": 146.5, "height_m": 0.0},
    "vehicle": {"kind": "boat", "heading_deg": 128.0, "engine": True, "current_nw_mps": list(CURRENT_NW_MPS),
                "sea_state": 0},
    "manoeuvre": [{"hold_s": 12.0}, {"accelerate": {"to_speed_mps": 3.0, "over_s": 8.0}}, {"cruise_s": 10.0}],
    "imu": {"grade": "industrial", "rate_hz": 100},
    "magnetometer": {"rate_hz": 10, "noise_nt": 80.0},
    "dvl": {"rate_hz": 5, "noise_mps": 0.015},
    "strategy": {"method": "auto", "coarse_s": 8.0},
}


def _run(strategy: dict | None = None, **dvl):
    d = copy.deepcopy(BOAT)
    d["dvl"].update(dvl)
    d["strategy"].update(strategy or {})
    r = Run(validate_scenario(d))
    f = r.run()["final"]
    e = r.last_estimate
    return f, e, lockout_reason(f, e.velocity_sigma_mps, e.position_sigma_m, e.extra["updates"],
                                e.extra["rejected_by_kind"])


def _honest(f, e):
    assert f["velocity_error_mps"] < 3.0 * e.velocity_sigma_mps + 0.02
    for a in ("heading", "roll", "pitch"):
        assert abs(f[f"{a}_error_deg"]) < 3.0 * f[f"{a}_sigma_deg"], a


@pytest.mark.slow
def test_filter_starts_from_the_dvl_velocity_of_a_boat_in_a_current():
    f, e, lock = _run()
    print(f"\nDVL start: velocity error {f['velocity_error_mps']:.3f} m/s, refused {e.extra['rejected_by_kind']}")
    assert lock is None
    assert e.extra["rejected_by_kind"].get("dvl", 0) == 0  # was every DVL update
    assert not any("re-initialised" in w for w in f["warnings"])
    _honest(f, e)


@pytest.mark.slow
def test_refused_dvl_updates_reinitialise_the_velocity():
    # bottom lock lost over the hold: the filter starts at rest while the current carries the boat (the
    # zero-velocity updates, asked for: a floating hull gets none by default, hold it at 0), so the first DVL
    # updates are refused: 25 in a row restart it
    f, e, lock = _run({"zupt": True}, outages_s=[[0.0, 14.0]])
    w = [x for x in f["warnings"] if "re-initialised" in x]
    print(f"\nDVL restart: {w}; velocity error {f['velocity_error_mps']:.3f} m/s, refused {e.extra['rejected_by_kind']}")
    assert len(w) == 1 and f"{REINIT_REFUSALS} DVL updates refused" in w[0]
    assert "velocity 0.7" in w[0] or "velocity 0.8" in w[0]  # the current's 0.75 m/s, named
    assert lock is None
    assert e.extra["rejected_by_kind"]["dvl"] == REINIT_REFUSALS  # accepted from the restart on
    assert e.extra["updates"]["dvl"] > 40
    _honest(f, e)


@pytest.mark.slow
def test_without_still_updates_afloat_the_dvl_is_not_refused_after_an_outage():
    """The same outage with the default: no zero-velocity update holds the drifting hull at 0 (AlignmentContext
    .floating), so the DVL's first updates after it are accepted and nothing needs a restart."""
    f, e, lock = _run(outages_s=[[0.0, 14.0]])
    assert not any("re-initialised" in x for x in f["warnings"]), f["warnings"]
    assert e.extra["rejected_by_kind"].get("dvl", 0) == 0 and e.extra["updates"]["dvl"] > 40
    assert lock is None
    _honest(f, e)
