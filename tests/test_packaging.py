"""The wheel a user installs (``pip install .``, not editable) holds the whole package and works.

Built from the checkout as it is (CI: a clean clone of main), installed into a folder with
``pip install --no-deps --target``, and run by a Python that sees that folder and the test
environment's dependencies but not the editable install of this checkout.
"""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOPS = {"models": "alignlab/models", "estimator": "alignlab/estimator", "envs": "alignlab/envs"}


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                        "-w", str(out), str(ROOT)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    (whl,) = out.glob("alignlab-*.whl")
    return whl


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory) -> Path:
    target = tmp_path_factory.mktemp("site")
    r = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target),
                        str(wheel)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return target


def _expected_files() -> set[str]:
    want = set()
    for folder, dest in TOPS.items():
        for p in (ROOT / folder).rglob("*"):
            if "__pycache__" in p.parts or not p.is_file():
                continue
            if p.suffix in (".py", ".xml", ".toml"):
                want.add(f"{dest}/{p.relative_to(ROOT / folder).as_posix()}")
    return want


def test_wheel_holds_every_subpackage_the_models_and_the_scenarios(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    missing = sorted(_expected_files() - names)
    assert missing == []
    assert any(n.endswith("scenario/builtin/paper/north-speed.toml") for n in names)
    assert "alignlab-gym-autoload.pth" in names


def _run_installed(target: Path, code: str, tmp_path: Path) -> subprocess.CompletedProcess:
    """Run ``code`` with the installed wheel first on the path and no editable finder (python -S)."""
    deps = sysconfig.get_paths()["purelib"]
    boot = f"import sys, site; sys.path[:0] = [{str(target)!r}]; site.addsitedir({str(target)!r}); sys.path.append({deps!r})\n"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run([sys.executable, "-S", "-c", boot + code], capture_output=True, text=True,
                          cwd=tmp_path, env=env, timeout=600)


@pytest.mark.slow
def test_demo_and_gymnasium_make_from_the_wheel(installed, tmp_path):
    code = (
        "import alignlab.envs, gymnasium\n"
        f"assert alignlab.envs.__file__.startswith({str(installed)!r}), alignlab.envs.__file__\n"
        "env = gymnasium.make('alignlab/CarAlign-v0')\n"
        "obs, info = env.reset(seed=0)\n"
        "assert env.observation_space.contains(obs)\n"
        "env.close()\n"
        "from alignlab.envs.cli import main\n"
        "raise SystemExit(main(['demo']))\n")
    r = _run_installed(installed, code, tmp_path)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-4000:]
    assert "heading" in r.stdout.lower()
