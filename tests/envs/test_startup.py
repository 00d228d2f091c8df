"""Start-up: ``alignlab --help`` and ``alignlab run`` import only what they need (issue 18).

Not a timed test: a fresh interpreter runs the command and reports which heavy modules ended up
in ``sys.modules``.  scipy.signal (~3 s), scipy.stats and the filter library (~2-4 s), the MCAP
writer, optuna and Ray are not on the path of ``--help`` or of a coarse ``run`` without ``--log``;
nor is numba (~0.3 s to import, ~0.5 s more to load its registries and scipy.linalg at the first
kernel, even from its disk cache: ``alignlab.models.jit``), llvmlite, scipy at all, tqdm (a bar shows
after 3 s only) or multiprocessing (``--jobs``).  The timed figure is ``benchmarks/startup.py``
(docs/figures.md).
"""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("scipy", "filterpy", "optuna", "ray", "mcap", "numba", "llvmlite", "tqdm", "multiprocessing")

_PROBE = """
import contextlib, io, json, sys
from alignlab.envs.cli.main import main
argv = json.loads(sys.argv[1])
with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
heavy = json.loads(sys.argv[2])
print(json.dumps({"code": code, "loaded": sorted(m for m in sys.modules if m.split(".")[0] in heavy or
                                                 any(m == h or m.startswith(h + ".") for h in heavy))}))
"""


def _loaded(argv: list[str], tmp_path) -> dict:
    env_cache = {"ALIGNLAB_CACHE_DIR": str(tmp_path / "cache")}
    import os

    out = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(argv), json.dumps(list(HEAVY))],
                         capture_output=True, text=True, check=True, env={**os.environ, **env_cache})
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_help_imports_no_heavy_module(tmp_path):
    r = _loaded(["--help"], tmp_path)
    assert r["code"] == 0
    assert r["loaded"] == []


def test_run_of_a_coarse_strategy_imports_no_heavy_module(tmp_path):
    # a warm cache (written by a first run: the flicker fit, the settled car) keeps scipy.optimize and the
    # settling physics off the path as well; the 5 s parked run is the timed one of issue 18
    _loaded(["run", "parked-level", "--set", "duration_s=5", "--json"], tmp_path)
    assert list((tmp_path / "cache").glob("pre_roll_car_*.bin")), "the settled car was not cached"
    r = _loaded(["run", "parked-level", "--set", "duration_s=5", "--json"], tmp_path)
    assert r["code"] in (0, 1)
    assert [m for m in r["loaded"] if not m.startswith("scipy")] == []
    assert r["loaded"] == [], "the flicker fit cache was not used"


def test_run_of_a_fine_strategy_imports_neither_scipy_stats_nor_the_filter_library(tmp_path):
    """The filter's chi-square quantiles come from scipy.special (scipy.stats is ~1.1 s more at the start of
    every in-motion run, 2026-12-18) and its update is compiled (not filterpy's)."""
    r = _loaded(["run", "car-gnss-inmotion", "--set", "duration_s=3", "--json"], tmp_path)
    assert r["code"] in (0, 1)
    assert "alignlab.estimator.nav.filter" not in r["loaded"]          # (the probe lists heavy modules only)
    assert "scipy.special" in r["loaded"], "the probe did not reach the filter"
    assert not [m for m in r["loaded"] if m.startswith(("scipy.stats", "filterpy"))]
