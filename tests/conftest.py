"""Shared test helpers (small scenarios written to temporary files) and the suite's CI policy.

CI policy (``CI=true``, as ``.ci/run`` is run): the real data in ``../shared`` must be there, and a
test that skips fails instead, unless its reason is a fact of the machine listed in
:data:`MACHINE_SKIPS` (no OpenGL/EGL for rendering). Locally, tests that need ``../shared`` skip with
the reason. Each test session compiles the numba kernels into a fresh cache folder (set before any
kernel module is imported), so a stale cache can never hide a changed kernel.
"""

from __future__ import annotations

import ast
import copy
import functools
import os
import tempfile
from pathlib import Path

import pytest
import tomli_w

SHARED = Path(__file__).resolve().parents[2] / "shared"
IN_CI = os.environ.get("CI", "").lower() == "true"
#: skip reasons that are facts of the machine, allowed under CI as well
MACHINE_SKIPS = ("no EGL", "a Ray session is already running")

# one fresh numba cache per session; xdist workers inherit it from the controller's environment
os.environ.setdefault("NUMBA_CACHE_DIR", tempfile.mkdtemp(prefix="alignlab-numba-"))
# and one fresh alignlab cache (models.cache.cache_dir: the flicker NNLS weights, the settled car states)
os.environ.setdefault("ALIGNLAB_CACHE_DIR", tempfile.mkdtemp(prefix="alignlab-cache-"))


def pytest_sessionstart(session):
    if IN_CI and not SHARED.is_dir():
        raise pytest.UsageError(f"CI=true but {SHARED} is absent: the tests on real data cannot run")


@functools.cache
def _shared_fixtures(path: Path) -> frozenset[str]:
    """Names of the module- and session-scoped fixtures defined in the test file ``path`` (from its AST)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.FunctionDef):
            for dec in node.decorator_list:
                if isinstance(dec, ast.Call) and any(
                        kw.arg == "scope" and isinstance(kw.value, ast.Constant) and kw.value.value in ("module", "session")
                        for kw in dec.keywords):
                    names.add(node.name)
    return frozenset(names)


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Under xdist (``--dist loadgroup``, pyproject's addopts) the tests that share a module-scoped fixture
    run on one worker: a fixture is built once per worker, and the 200-member population, the logs of the
    Foxglove and review tests or the frames' three runs were built twice when their tests were split."""
    for item in items:
        shared = _shared_fixtures(Path(item.path)) & set(item.fixturenames)
        if shared and item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(name=f"{Path(item.path).stem}:{min(shared)}"))


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    if IN_CI and rep.skipped and not hasattr(rep, "wasxfail"):
        reason = str(rep.longrepr[2]) if isinstance(rep.longrepr, tuple) else str(rep.longrepr)
        if not any(m in reason for m in MACHINE_SKIPS):
            rep.outcome = "failed"
            rep.longrepr = f"skipped under CI=true (skips fail in CI): {reason}"

BASE = {
    "name": "test-parked",
    "duration_s": 10.0,
    "seed": 3,
    "site": {"lat_deg": 45.0, "lon_deg": -4.5, "height_m": 20.0},
    "vehicle": {"kind": "car", "heading_deg": 30.0},
    "manoeuvre": [{"hold_s": 10.0}],
    "imu": {"grade": "navigation", "rate_hz": 200},
    "strategy": {"method": "gyrocompass"},
}


def scenario_dict(**overrides) -> dict:
    """A copy of the base scenario with top-level sections replaced or merged."""
    d = copy.deepcopy(BASE)
    for k, v in overrides.items():
        if v is None:
            d.pop(k, None)
        elif isinstance(v, dict) and isinstance(d.get(k), dict):
            d[k] = {**d[k], **v}
        else:
            d[k] = v
    return d


@pytest.fixture
def write_scenario(tmp_path):
    def _write(d: dict, name: str = "scenario.toml") -> Path:
        p = tmp_path / name
        p.write_text(tomli_w.dumps(d))
        return p

    return _write


def shared_path(*parts: str) -> Path:
    return SHARED.joinpath(*parts)


_TRUTH_CACHE: dict = {}


def make_scenario(**sections):
    """A validated scenario from the base dict with sections replaced/merged."""
    from alignlab.envs.scenario.schema import validate_scenario

    return validate_scenario(scenario_dict(**sections))


#: built-in scenarios whose full truth two test files read through :func:`truth_for`, and the xdist group that
#: puts those tests on one worker (the truth is simulated once): the guard's full run (tests/models/test_guard.py)
#: and the closed loop's drive (tests/estimator/test_closed_loop.py), boat-sea-state's expect
#: (tests/estimator/test_honest_static.py), the in-motion car's honesty, correlated-GNSS and lock-out tests, the
#: odometer car's Eq. 49 and lateral-channel tests (tests/estimator/test_fine.py) or the turning odometer car's
#: lever-arm tests (tests/estimator/test_fine_lever_arm.py)
TRUTH_GROUPS = {name: f"truth:{name}" for name in (
    "car-drive-free-inertial", "boat-sea-state", "car-gnss-inmotion", "car-gnss-odometer", "car-gnss-odometer-turning")}


def truth_for(sc):
    """Physics-rate truth of a scenario, simulated once per test session and reused.

    The truth depends only on the site, the vehicle, the manoeuvres, the duration
    and the physics rate, not on the sensors or the strategy.
    """
    import json

    from alignlab.envs.run.runner import TruthSource, cached_truth

    key = json.dumps([sc.raw.get(k) for k in ("site", "vehicle", "manoeuvre", "duration_s", "simulation")]
                     + [sc.physics_hz, sc.seed], sort_keys=True, default=str)
    if key not in _TRUTH_CACHE:
        _TRUTH_CACHE[key] = cached_truth(sc)
    t = _TRUTH_CACHE[key]
    return TruthSource(t.initial, t.chunks, t.vehicle, t.timers)
