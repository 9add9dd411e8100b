"""The package builds as a wheel that runs outside the checkout, and its requirements are ranges
whose lower bounds are the tested set in constraints.txt."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tomllib
import zipfile
from pathlib import Path

import pytest

from naf_bench import paths

REPO = Path(__file__).resolve().parents[1]


def _name(requirement: str) -> str:
    return re.split(r"[<>=!~ \[]", requirement, maxsplit=1)[0].lower().replace("_", "-")


def _constraints() -> dict[str, str]:
    pins = {}
    for line in (REPO / "constraints.txt").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, version = line.split("==")
            pins[name.lower().replace("_", "-")] = version
    return pins


def _requirements() -> list[str]:
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    extras = [r for group in project["optional-dependencies"].values() for r in group]
    return project["dependencies"] + extras


@pytest.mark.parametrize("requirement", _requirements(), ids=_name)
def test_requirement_is_a_range_whose_lower_bound_is_the_tested_pin(requirement):
    lower = re.search(r">=\s*([\w.]+)", requirement)
    upper = re.search(r"<\s*([\w.]+)", requirement)
    assert lower and upper, f"{requirement!r} should be a range >=tested,<next-breaking"
    pins = _constraints()
    assert pins.get(_name(requirement)) == lower.group(1), \
        f"constraints.txt pins {_name(requirement)}=={pins.get(_name(requirement))}, the range starts at {lower.group(1)}"


def test_data_root_prefers_the_variable_then_the_checkout(tmp_path, monkeypatch):
    monkeypatch.delenv(paths.DATA_DIR_VARIABLE, raising=False)
    assert paths.find_data_root() == REPO
    (tmp_path / "tasks").mkdir()
    (tmp_path / "experiments").mkdir()
    monkeypatch.setenv(paths.DATA_DIR_VARIABLE, str(tmp_path))
    assert paths.find_data_root() == tmp_path
    monkeypatch.setenv(paths.DATA_DIR_VARIABLE, str(tmp_path / "missing"))
    assert paths.find_data_root() == REPO


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    build = REPO / "build"
    had_build = build.exists()
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(out), str(REPO)],
                   check=True, capture_output=True, timeout=300)
    if not had_build:  # setuptools builds in the tree; leave it as it was
        shutil.rmtree(build, ignore_errors=True)
    (built,) = out.glob("naf_bench-*.whl")
    return built


def test_wheel_carries_the_tasks_demos_experiments_and_assets(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    share = [n.split("/data/share/naf-bench/", 1)[1] for n in names if "/data/share/naf-bench/" in n]
    for needed in ("tasks/monkey_in_context.toml", "tasks/demos/monkey_back.json", "experiments/paper.toml",
                   "assets/shadow_ur10e/robot.xml", "assets/shadow_ur10e/meshes/palm.stl",
                   "assets/objects/index.json", "assets/shadow_ur10e/ur10e.xml"):
        assert needed in share, f"{needed} missing from the wheel"
    assert any(n.startswith("naf_bench/cli.py") for n in names)


def test_installed_wheel_lists_and_renders_outside_the_checkout(wheel, tmp_path):
    """Install the wheel (without dependencies) into a bare venv whose only other path is this
    environment's site-packages, then run the CLI from a folder outside the repository."""
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--ignore-installed", "--prefix", str(venv), str(wheel)],
                   check=True, capture_output=True, timeout=300)
    python = venv / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          check=True, capture_output=True, text=True).stdout.strip()
    # A plain path line: the dependencies of this environment, without its editable naf_bench finder.
    Path(site, "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    env = {k: v for k, v in os.environ.items() if k not in (paths.DATA_DIR_VARIABLE, "PYTHONPATH")}
    env["MUJOCO_GL"] = "egl"
    where = tmp_path / "elsewhere"
    where.mkdir()
    run = subprocess.run([str(python), "-m", "naf_bench", "list"], cwd=where, env=env, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "monkey_in_context" in run.stdout
    found = subprocess.run([str(python), "-c", "import naf_bench.paths as p; print(p.PROJECT_ROOT)"], cwd=where, env=env,
                           capture_output=True, text=True, check=True).stdout.strip()
    assert Path(found) == venv / "share" / "naf-bench", f"data found in {found}, not in the installed copy"
    mine = subprocess.run([sys.executable, "-m", "pip", "show", "-q", "naf-bench"], capture_output=True)
    assert mine.returncode == 0, "installing the wheel elsewhere must leave this environment's naf-bench installed"
    render = subprocess.run([str(python), "-m", "naf_bench", "render", "--task", "primitives", "--seed", "0", "--out", "shots"],
                            cwd=where, env=env, capture_output=True, text=True, timeout=300)
    assert render.returncode == 0, render.stderr
    assert list((where / "shots").rglob("*.png")), "render wrote no pictures"
