"""docs/python.md runs as written, and the API reference builds with pdoc (issue 19 item 5)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "python.md"
#: the modules the reference is built from (docs/python.md "API reference")
API_PACKAGES = ("alignlab.models", "alignlab.estimator", "alignlab.envs")


def _snippets() -> list[str]:
    return re.findall(r"```python\n(.*?)```", PAGE.read_text(encoding="utf-8"), flags=re.S)


def test_the_python_page_runs(tmp_path, monkeypatch, capsys):
    blocks = _snippets()
    assert len(blocks) >= 5
    text = "".join(blocks)
    for name in ("load_scenario", "Run(", "replay(", "run_monte_carlo", "read_log"):
        assert name in text, name
    monkeypatch.chdir(tmp_path)
    ns: dict = {"__name__": "__docs__"}
    for i, code in enumerate(blocks):          # one namespace, in order, as a reader runs them
        exec(compile(code, f"{PAGE.name}[block {i}]", "exec"), ns)   # the page's own code
    out = capsys.readouterr().out
    assert "refused: site.lat_deg" in out and "replayed heading" in out and "gyrocompass" in out


@pytest.mark.slow
def test_the_api_reference_builds(tmp_path):
    """pdoc imports every module (an import error fails the build) and renders the docstrings."""
    out = tmp_path / "api"
    env = {**os.environ, "PDOC_ALLOW_EXEC": "1"}
    p = subprocess.run([sys.executable, "-m", "pdoc", "--docformat", "numpy", "-o", str(out), *API_PACKAGES],
                       capture_output=True, text=True, timeout=900, env=env, cwd=tmp_path)
    assert p.returncode == 0, p.stderr[-3000:]
    # pdoc's warnings: none but the annotations of NamedTuple fields it cannot resolve (a pdoc limitation
    # with postponed annotations), never an import error
    warns = [ln for ln in p.stderr.splitlines() if ln.startswith(("Warn", "Error", "Traceback", "RuntimeError"))]
    bad = [w for w in warns if "Error parsing type annotation" not in w]
    assert not bad, bad
    assert "Error importing" not in p.stderr
    pages = {f.relative_to(out).as_posix() for f in out.rglob("*.html")}
    for page, names in {
        "alignlab/envs/scenario/schema.html": ("load_scenario", "apply_overrides"),
        "alignlab/envs/run/runner.html": ("Run", "run_scenario"),
        "alignlab/envs/replay/replay.html": ("replay",),
        "alignlab/envs/run/montecarlo.html": ("run_monte_carlo",),
        "alignlab/envs/records/writer.html": ("RunRecorder", "INNOVATION_SCHEMA"),
        "alignlab/estimator/nav/filter.html": ("InsFilter", "InsFilter.update_stack", "Innovation", "InsFilter.innovations_since"),
        "alignlab/envs/records/reader.html": ("read_log", "LogContents.arrays"),
    }.items():
        assert page in pages, page
        html = (out / page).read_text(encoding="utf-8")
        for n in names:
            assert f'id="{n}"' in html, (page, n)
    assert len(pages) > 60                         # every module of the three packages
    assert (out / "index.html").is_file() and (out / "search.js").is_file()
