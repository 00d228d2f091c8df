"""``alignlab report``: the page in a real browser (headless Chromium driven by Playwright).

Needs Debian's ``chromium`` (``.ci/run`` installs it in CI) and the ``playwright`` package (test extra);
without them the browser tests are skipped, except in CI (CI=true), where they fail.
"""

from __future__ import annotations

import io
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from alignlab.envs.cli.main import main

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync"]
SHORT = ["--set", "duration_s=20", "--set", "manoeuvre=[{hold_s=20}]"]
SUITE_CASE = """name = "{name}"
duration_s = 20
[site]
lat_deg = 45.0
[vehicle]
kind = "car"
heading_deg = 30.0
[[manoeuvre]]
hold_s = 20
[imu]
grade = "navigation"
[strategy]
method = "gyrocompass"
[expect]
heading_error_deg_max = {limit}
"""


def _need_browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        sync_playwright = None
    missing = ("the playwright package" if sync_playwright is None else
               None if Path(CHROMIUM).exists() else f"Chromium ({CHROMIUM}; apt-get install chromium)")
    if missing:
        if os.environ.get("CI") == "true":
            pytest.fail(f"the browser test needs {missing} in CI")
        pytest.skip(f"needs {missing}")
    return sync_playwright


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """A report on a run log, a 50-draw Monte Carlo and a suite (one case passes, one fails)."""
    d = tmp_path_factory.mktemp("report")
    log = d / "run.mcap"
    assert main(["run", "parked-gyrocompass", *SHORT, "--log", str(log)]) in (0, 1)
    mc = d / "mc.json"
    _stdout_to(mc, ["run", "parked-gyrocompass", *SHORT, "--runs", "50", "--json"])
    cases = d / "suite"
    cases.mkdir()
    (cases / "wide.toml").write_text(SUITE_CASE.format(name="wide", limit=45.0))
    (cases / "tight.toml").write_text(SUITE_CASE.format(name="tight", limit=1e-6))
    suite = d / "suite.json"
    _stdout_to(suite, ["suite", str(cases), "--json"])
    out = d / "report.html"
    assert main(["report", str(log), str(mc), str(suite), "-o", str(out)]) == 0
    return out


def _stdout_to(path: Path, argv: list[str]) -> None:
    mp = pytest.MonkeyPatch()
    buf = io.StringIO()
    try:
        mp.setattr("sys.stdout", buf)
        assert main(argv) in (0, 1)
    finally:
        mp.undo()
    path.write_text(buf.getvalue())


#: the plots the page must have: run log 3 errors + heading sigma; Monte Carlo 3 x (histogram + normalised)
#: + the heading scatter; the suite is a table
EXPECTED_PLOTS = 4 + 7


def test_the_page_is_self_contained(report):
    page = report.read_text()
    assert "<script" not in page and "<link" not in page and "http" not in page and "url(" not in page
    assert page.count('<svg class="plot"') == EXPECTED_PLOTS
    assert "gyrocompass" in page and "Suite: 2 cases, 1 passed, 1 failed" in page
    assert "normalised heading error" in page and "paper: " in page          # the paper's prediction line
    assert "<td>heading_error_deg &lt;= 45</td>" in page                      # a threshold as text, not JSON


def _png(data: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"), dtype=np.int16)


def test_the_page_in_chromium(report, tmp_path):
    sync_playwright = _need_browser()
    errors, requests = [], []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("request", lambda r: requests.append(r.url))
            page.goto(report.resolve().as_uri(), wait_until="load")
            assert not errors, errors
            assert requests == [report.resolve().as_uri()]                    # nothing fetched at view time
            plots = page.locator("svg.plot")
            assert plots.count() == EXPECTED_PLOTS == int(page.locator("body").get_attribute("data-plots"))
            for i in range(plots.count()):
                box = plots.nth(i).bounding_box()
                assert box and box["width"] > 300 and box["height"] > 150, i
                assert plots.nth(i).locator(".series").count() >= 1, i        # something is drawn in each
            shot = page.screenshot(full_page=True, path=str(tmp_path / "report.png"))
            img = _png(shot)
            assert img.shape[0] > 900 and img.shape[1] == 1280
            assert (img < 250).any(axis=2).mean() > 0.05                       # not blank
            # the first plot (heading error with +-3 sigma): blue error line and red band where it is drawn
            box = plots.nth(0).bounding_box()
            region = img[int(box["y"]):int(box["y"] + box["height"]), int(box["x"]):int(box["x"] + box["width"])]
            blue = (np.abs(region - np.array([31, 95, 191])) < 40).all(axis=2)
            band = (np.abs(region - np.array([244, 219, 219])) < 14).all(axis=2)
            assert blue.sum() > 100 and band.sum() > 500, (blue.sum(), band.sum())
            ys, xs = np.nonzero(blue)
            assert xs.max() - xs.min() > 0.6 * box["width"]                   # the line spans the time axis
            page.close()
        finally:
            browser.close()
    assert json.dumps(errors) == "[]"
