"""The built wheel carries everything the package reads at run time, and an installed (not editable) copy
runs the shipped scenario from a folder outside the checkout."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

CHECKOUT = Path(__file__).resolve().parents[2]
PACKAGE = CHECKOUT / "vlinbt"


def _data_files() -> list[str]:
    """Every file of the package that is not Python source: what the code reads at run time (scenarios,
    bindings, domains, lexicon, catalogue, sim assets, the shipped checkpoint and its JSON, the test split)."""
    return sorted(
        p.relative_to(CHECKOUT).as_posix()
        for p in PACKAGE.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts and p.suffix not in (".py", ".pyc")
    )


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """A wheel built from a copy of the sources (so the build leaves nothing in the checkout)."""
    src = tmp_path_factory.mktemp("src")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(CHECKOUT / name, src / name)
    shutil.copytree(PACKAGE, src / "vlinbt", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    out = tmp_path_factory.mktemp("wheel")
    cmd = [
        sys.executable,
        "-m",
        "pip",
        "wheel",
        "--no-deps",
        "--no-build-isolation",
        "-q",
        "-w",
        str(out),
        ".",
    ]
    done = subprocess.run(cmd, cwd=src, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    (path,) = out.glob("vlinbt-*.whl")
    return path


def test_the_wheel_holds_every_data_file_the_package_reads(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    data = _data_files()
    for expected in (
        "vlinbt/scenarios/find_mouse.yaml",
        "vlinbt/scenarios/bindings/office.yaml",
        "vlinbt/domains/office.pddl",
        "vlinbt/policy/checkpoints/reach_actor.pt",
        "vlinbt/policy/checkpoints/reach_actor.json",
    ):
        assert expected in data
    missing = [f for f in data if f not in names]
    assert not missing, f"data files left out of the wheel: {missing}"
    sources = [
        p.relative_to(CHECKOUT).as_posix() for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts
    ]
    assert not [f for f in sources if f not in names]


@pytest.mark.slow
def test_an_installed_wheel_runs_find_mouse_outside_the_checkout(wheel, tmp_path):
    target = tmp_path / "site"
    install = [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target), str(wheel)]
    done = subprocess.run(install, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    # The dev environment's site-packages supply the dependencies; the installed copy shadows the checkout.
    env = {**os.environ, "PYTHONPATH": str(target), "OMP_NUM_THREADS": "1"}
    where = subprocess.run(
        [sys.executable, "-c", "import vlinbt; print(vlinbt.__file__)"],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert Path(where.stdout.strip()).is_relative_to(target), where.stdout + where.stderr
    report = tmp_path / "report.json"
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "vlinbt.run",
            "--scenario",
            "find_mouse",
            "--no-telemetry",
            "--report",
            str(report),
        ],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert json.loads(report.read_text())["success"] is True
