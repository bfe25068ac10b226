"""Layering: the policies package sits below the learning layer and does not import it."""
import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import acsla.policies
from acsla.policies import make_policy

LEARNING_LAYER = ("acsla.learning", "acsla.torchrl_env", "torch", "torchrl", "tensordict")


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_policies_never_import_the_learning_layer():
    folder = Path(acsla.policies.__file__).parent
    found = {f"{path.name}: {name}" for path in folder.glob("*.py") for name in _imports(path) if name.startswith(LEARNING_LAYER)}
    assert not found, found


def test_baselines_load_without_the_learning_layer():
    code = "import sys, numpy as np; from acsla.policies import BASELINES, make_policy; [make_policy(n, np.random.default_rng(0)) for n in BASELINES]; print(sorted(m for m in sys.modules if m.startswith(('acsla.learning', 'torch'))))"
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert loaded == "[]"


def test_a_checkpoint_name_is_not_a_baseline():
    with pytest.raises(ValueError, match="acsla.searchers"):
        make_policy("runs/dqn/checkpoint.pt", np.random.default_rng(0))


def test_the_world_layer_reads_no_planner_settings():
    """The physical layer (world, autopilot, simulation, sonar) flies missions; the planners'
    settings belong to the policies above it (a rule both need lives on the Scenario)."""
    folder = Path(acsla.policies.__file__).parent.parent
    found = []
    for name in ("world.py", "autopilot.py", "simulation.py", "sonar.py", "seabed.py"):
        for node in ast.walk(ast.parse((folder / name).read_text())):
            if isinstance(node, ast.Attribute) and node.attr == "planners":
                found.append(f"{name}:{node.lineno}")
            if isinstance(node, (ast.Import, ast.ImportFrom)) and any(n.startswith("acsla.policies") for n in ([node.module] if isinstance(node, ast.ImportFrom) and node.module else [a.name for a in getattr(node, "names", [])])):
                found.append(f"{name}:{node.lineno} imports policies")
    assert not found, found
