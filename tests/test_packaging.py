"""A normal install (pip install ., a wheel) carries what the package reads at run time:
the hull and arena models, the heightmaps, the shipped scenarios and the training configs.
(.ci/run also installs the wheel in a fresh venv and flies a mission from it.)"""
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from acsla import paths
from acsla.scenario import load_scenario, shipped_scenarios

SOURCES = ("acsla", "models", "assets", "train", "pyproject.toml", "README.md")


def _in_package(path: Path) -> str:
    """A checkout file's name inside the installed package (models/x -> acsla/models/x)."""
    rel = Path(path).resolve().relative_to(paths.ROOT)
    return str(rel if rel.parts[0] == "acsla" else Path("acsla") / rel)


@pytest.mark.slow
def test_the_wheel_carries_models_heightmaps_scenarios_and_configs(tmp_path):
    source = tmp_path / "src"
    for name in SOURCES:
        (shutil.copytree if (paths.ROOT / name).is_dir() else shutil.copy)(paths.ROOT / name, source / name)
    shutil.rmtree(source / "acsla" / "__pycache__", ignore_errors=True)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", ".", "--no-deps", "--no-build-isolation", "-w", str(tmp_path / "w")], cwd=source, check=True, capture_output=True)
    (wheel,) = (tmp_path / "w").glob("acsla-*.whl")
    carried = set(zipfile.ZipFile(wheel).namelist())
    needed = {paths.AUV_XML, paths.ARENA_XML, *(paths.TRAIN.glob("*.yaml")), *(paths.TRAIN.glob("*.py"))}
    needed |= {Path(load_scenario(name).seabed.heightmap) for name in shipped_scenarios()}
    needed |= set(paths.SCENARIOS.glob("*.yaml"))
    missing = sorted(_in_package(p) for p in needed if _in_package(p) not in carried)
    assert not missing, missing
