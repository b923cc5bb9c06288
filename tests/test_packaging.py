"""`pip install .` must work: a wheel of the project ships the models folder
(installed as ``spacebot.models``) and plans a shipped task from outside the
source tree, with no checkout on the import path."""

import json
import os
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# What Drake's package ``spacebot`` must hold in the wheel.
SHIPPED_MODELS = [
    "spacebot/models/package.xml",
    "spacebot/models/space_manipulator.sdf",
    "spacebot/models/paper_system.yaml",
    "spacebot/models/sizing_mass_model.yaml",
] + [f"spacebot/models/tasks/{task.name}" for task in sorted((ROOT / "models" / "tasks")
                                                               .glob("*.yaml"))]

# Run from the installed copy only: import spacebot, load the default system and
# plan the shipped line task by its package:// URL through the CLI.
CHECK_INSTALLED = textwrap.dedent("""
    import json, os, subprocess, sys
    import spacebot
    from spacebot.system.model import MakeSpaceRobot
    from spacebot.config.files import MODELS_DIR
    robot = MakeSpaceRobot()
    plan = subprocess.run(
        [sys.executable, "-m", "spacebot", "plan", "package://spacebot/tasks/line.yaml",
         "--json"], capture_output=True, text=True, check=True)
    print(json.dumps({"spacebot": spacebot.__file__, "models": os.fspath(MODELS_DIR),
                      "jets": len(robot.jet_names), "plan": json.loads(plan.stdout)}))
""")


def _copy_sources(destination: Path) -> Path:
    """Copies what the wheel is built from, so no build/ or stale files are
    left in (or taken from) the checkout."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for folder in ("spacebot", "models"):
        shutil.copytree(ROOT / folder, destination / folder, ignore=ignore)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, destination / name)
    return destination


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """A wheel of the project, built offline (no build isolation)."""
    source = _copy_sources(tmp_path_factory.mktemp("source"))
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", os.fspath(source), "--no-deps",
         "--no-build-isolation", "--quiet", "-w", os.fspath(out)],
        check=True, capture_output=True, text=True)
    (built,) = out.glob("spacebot-*.whl")
    return built


def test_wheel_ships_the_models(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    missing = [name for name in SHIPPED_MODELS if name not in names]
    assert not missing, f"{wheel.name} lacks {missing}"
    assert "spacebot/models/tasks/line.yaml" in names


def test_wheel_ships_every_module(wheel):
    """Every module of the source tree is in the wheel (a subpackage left out
    of pyproject's list would import from the checkout in the test below,
    through the editable install, and be missing from a real install)."""
    names = set(zipfile.ZipFile(wheel).namelist())
    package = ROOT / "spacebot"
    modules = sorted(p.relative_to(ROOT).as_posix() for p in package.rglob("*.py"))
    missing = [m for m in modules if m not in names]
    assert not missing, f"{wheel.name} lacks {missing}"


def test_installed_wheel_plans_a_shipped_task(wheel, tmp_path):
    target = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "--quiet", "--target",
         os.fspath(target), os.fspath(wheel)],
        check=True, capture_output=True, text=True)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    # The installed copy comes first on the path; the editable install's finder
    # (a .pth hook) is only consulted after it, and MODELS_DIR must not be the
    # checkout's either.
    env = dict(os.environ, PYTHONPATH=os.fspath(target))
    out = subprocess.run(
        [sys.executable, "-c", CHECK_INSTALLED], cwd=elsewhere, env=env,
        capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert Path(result["spacebot"]).is_relative_to(target), result["spacebot"]
    assert Path(result["models"]) == target / "spacebot" / "models"
    assert result["jets"] > 0
    # Finite and positive: the value itself is tests/test_planning.py's business.
    assert 0 < result["plan"]["time_s"] < float("inf"), result["plan"]
