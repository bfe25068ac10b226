"""Scenario loading, overrides, validation (one-line ConfigErrors naming the field), heightmaps and the CLI."""
from __future__ import annotations

import copy
import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import yaml

import acsla
from acsla import paths
from acsla.cli import main
from acsla.config import ConfigError, apply_overrides
from acsla.seabed import SeabedMap

PAPER_YAML = paths.SCENARIOS / "paper.yaml"


def paper_data() -> dict:
    return yaml.safe_load(PAPER_YAML.read_text(encoding="utf-8"))


def set_path(data: dict, dotted: str, value) -> None:
    node = data
    *parents, leaf = dotted.split(".")
    for part in parents:
        node = node.setdefault(part, {})
    node[leaf] = value


def write_scenario(folder: Path, changes: dict, name: str = "user.yaml") -> Path:
    """A copy of paper.yaml with `changes` ({"team.num_auvs": 3, ...}) applied, written to folder/name."""
    data = paper_data()
    for dotted, value in changes.items():
        set_path(data, dotted, value)
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def check_error(err: pytest.ExceptionInfo, field_name: str, fragment: str) -> None:
    """The error names `field_name` exactly, is one line, and states the rule (contains `fragment`)."""
    message = str(err.value)
    assert "\n" not in message and "\r" not in message, message
    assert err.value.field == field_name, message
    assert message.startswith(f"{field_name}: "), message
    assert fragment in err.value.rule, message


# ---------------------------------------------------------------------------------------------
# 1. Loading and overrides


def test_load_shipped_paper():
    s = acsla.load_scenario("paper")
    assert isinstance(s, acsla.Scenario)
    assert s.name == "paper"
    assert s.team.num_auvs == 4
    assert s.region.size == (25.0, 25.0) and s.region.cells == (25, 25)
    assert s.sonar.d_max == 15.0 and s.sonar.d_min == 4.0
    assert s.physics.decision_period == pytest.approx(1.0)
    assert Path(s.seabed.heightmap) == (paths.ASSETS / "seabed" / "slope_ridges.npy").resolve()
    seabed = SeabedMap.from_scenario(s)
    assert seabed.min_depth == pytest.approx(5.0) and seabed.max_depth == pytest.approx(15.0)


def test_load_user_yaml_file(tmp_path):
    path = write_scenario(tmp_path, {"team.num_auvs": 3}, name="three.yaml")
    s = acsla.load_scenario(path)
    assert s.name == "three"
    assert s.team.num_auvs == 3
    # Everything else is the paper's; the heightmap (not in tmp_path) falls back to assets/.
    paper = acsla.load_scenario("paper").to_dict()
    mine = s.to_dict()
    assert mine["team"].pop("num_auvs") == 3 and paper["team"].pop("num_auvs") == 4
    assert mine.pop("name") == "three" and paper.pop("name") == "paper"
    assert mine == paper
    # A str path works as well as a Path.
    assert acsla.load_scenario(str(path)).team.num_auvs == 3


def test_load_scenario_paper_under_non_utf8_locale(tmp_path):
    """paper.yaml holds a non-ASCII character; it must load whatever the locale's encoding."""
    env = {**os.environ, "LC_ALL": "C", "LANG": "C", "PYTHONUTF8": "0", "PYTHONCOERCECLOCALE": "0"}
    code = "import locale, acsla; s = acsla.load_scenario('paper'); print(locale.getpreferredencoding(False), s.team.num_auvs)"
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split()[-1] == "4"


@pytest.mark.parametrize(
    "kwargs, get, expected",
    [
        ({"num_auvs": 3}, lambda s: s.team.num_auvs, 3),
        ({"sonar__d_max": 20.0}, lambda s: s.sonar.d_max, 20.0),
        ({"overrides": {"sonar.d_max": 20.0}}, lambda s: s.sonar.d_max, 20.0),
        ({"team__start__spacing": 3.0}, lambda s: s.team.start.spacing, 3.0),
        ({"overrides": {"team.start.heading_deg": 0.0}}, lambda s: s.team.start.heading_deg, 0.0),
    ],
    ids=["leaf-name", "double-underscore", "dotted-dict", "deep-double-underscore", "deep-dotted"],
)
def test_override_forms(kwargs, get, expected):
    base = acsla.load_scenario("paper")
    assert get(base) != expected  # the override really changes something
    s = acsla.load_scenario("paper", **kwargs)
    assert get(s) == expected
    # Nothing else moved.
    assert s.region == base.region and s.physics == base.physics


def test_overrides_of_existing_scenario_and_both_forms_together():
    base = acsla.load_scenario("paper", num_auvs=2)
    s = acsla.load_scenario(base, {"sonar.d_max": 20.0}, speed=0.6)
    assert (s.team.num_auvs, s.sonar.d_max, s.team.speed) == (2, 20.0, 0.6)
    assert base.sonar.d_max == 15.0  # the original is untouched


@pytest.mark.parametrize(
    "kwargs, field_name, fragment",
    [
        ({"foo": 1}, "foo", "unknown override"),
        ({"overrides": {"nosuch_field": 1}}, "nosuch_field", "unknown override"),
        ({"sonar__foo": 1}, "sonar.foo", "unknown key"),
        ({"overrides": {"sonar.foo": 1}}, "sonar.foo", "unknown key"),
        ({"overrides": {"nosuch.d_max": 1}}, "nosuch", "unknown key"),
        ({"overrides": {"team.num_auvs.x": 1}}, "team.num_auvs.x", "not a mapping"),
    ],
    ids=["leaf", "leaf-dict", "dunder", "dotted", "unknown-section", "into-a-number"],
)
def test_unknown_override(kwargs, field_name, fragment):
    with pytest.raises(ConfigError) as err:
        acsla.load_scenario("paper", **kwargs)
    check_error(err, field_name, fragment)


@dataclass
class _Left:
    gain: float = 1.0


@dataclass
class _Right:
    gain: float = 1.0
    other: int = 0


@dataclass
class _Tree:
    left: _Left = field(default_factory=_Left)
    right: _Right = field(default_factory=_Right)


def test_ambiguous_override():
    # No leaf name of Scenario is shared by two sections today, so the rule is exercised on a
    # small tree with the same machinery load_scenario uses.
    with pytest.raises(ConfigError) as err:
        apply_overrides({}, _Tree, {"gain": 2.0})
    check_error(err, "gain", "ambiguous")
    assert "left.gain" in err.value.rule and "right.gain" in err.value.rule
    # A path disambiguates; a unique leaf name still resolves.
    assert apply_overrides({}, _Tree, {"left.gain": 2.0, "other": 3}) == {"left": {"gain": 2.0}, "right": {"other": 3}}
    assert apply_overrides({}, _Tree, {"right__gain": 4.0}) == {"right": {"gain": 4.0}}


# ---------------------------------------------------------------------------------------------
# 2. Validation rules: each raises a one-line ConfigError naming the field


def test_unreadable_file_directory(tmp_path):
    folder = tmp_path / "scenario.yaml"
    folder.mkdir()
    with pytest.raises(ConfigError) as err:
        acsla.load_scenario(folder)
    check_error(err, "scenario", "cannot read")


def test_unreadable_file_invalid_utf8(tmp_path):
    path = tmp_path / "latin.yaml"
    path.write_bytes(b"name: caf\xe9\nseed: \xff\xfe\n")
    with pytest.raises(ConfigError) as err:
        acsla.load_scenario(path)
    check_error(err, "scenario", "cannot read")
    assert "UnicodeDecodeError" in err.value.rule


def test_missing_file_and_unknown_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError) as err:
        acsla.load_scenario(tmp_path / "absent.yaml")
    check_error(err, "scenario", "cannot read")
    with pytest.raises(ConfigError) as err:
        acsla.load_scenario("nosuch")
    check_error(err, "scenario", "no shipped scenario 'nosuch'")
    assert "paper" in err.value.rule  # lists the shipped ones


def test_not_yaml(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("a: [1, 2", encoding="utf-8")
    with pytest.raises(ConfigError) as err:
        acsla.load_scenario(path)
    check_error(err, "scenario", "is not valid YAML")


def test_yaml_list_not_mapping(tmp_path):
    path = tmp_path / "list.yaml"
    path.write_text("- 1\n- 2\n", encoding="utf-8")
    with pytest.raises(ConfigError) as err:
        acsla.load_scenario(path)
    check_error(err, "scenario", "must hold a YAML mapping, not a list")


# Rules expressible as changes to the paper scenario: (changes, field, fragment of the rule).
RULES = {
    "unknown-top-level-key": ({"colour": "red"}, "colour", "unknown"),  # "unknown key" / "unknown override"
    "unknown-nested-key": ({"sonar.foo": 1.0}, "sonar.foo", "unknown key"),
    "num_auvs-string": ({"team.num_auvs": "four"}, "team.num_auvs", "expected an integer"),
    "num_auvs-float": ({"team.num_auvs": 3.5}, "team.num_auvs", "expected an integer"),
    "speed-bool": ({"team.speed": True}, "team.speed", "expected a number"),
    "speed-string": ({"team.speed": "fast"}, "team.speed", "expected a number"),
    "region-size-3-values": ({"region.size": [25.0, 25.0, 25.0]}, "region.size", "expected a list of 2 values, got 3"),
    "region-size-1-value": ({"region.size": [25.0]}, "region.size", "expected a list of 2 values, got 1"),
    "region-size-scalar": ({"region.size": 25.0}, "region.size", "expected a list"),
    **{
        f"{name}={value}": ({f"team.{name}": value}, f"team.{name}", "must be > 0")
        for name in ("sensing_radius", "communication_radius", "avoidance_radius")
        for value in (0.0, -1.0)
    },
    "speed=0": ({"team.speed": 0.0}, "team.speed", "must be > 0"),
    "speed<0": ({"team.speed": -0.5}, "team.speed", "must be > 0"),
    "timestep=0": ({"physics.timestep": 0.0}, "physics.timestep", "must be > 0"),
    "timestep<0": ({"physics.timestep": -0.01}, "physics.timestep", "must be > 0"),
    "num_auvs=0": ({"team.num_auvs": 0}, "team.num_auvs", "between 1 and 32"),
    "num_auvs=33": ({"team.num_auvs": 33}, "team.num_auvs", "between 1 and 32"),
    "targets>cells": ({"region.cells": [2, 2], "targets.count": 5}, "targets.count", "more targets (5) than cells (4)"),
    "depth-hits-seabed": ({"team.depth": 4.5}, "team.depth", "must stay above the seabed everywhere"),
    "depth-touches-seabed": ({"team.depth": 4.0}, "team.depth", "must stay above the seabed everywhere"),
    "start-outside-x": ({"team.num_auvs": 2, "team.start.positions": [[5.0, 5.0], [25.5, 5.0]]}, "team.start", "outside the region"),
    "start-outside-neg-y": ({"team.num_auvs": 2, "team.start.positions": [[5.0, -0.1], [10.0, 5.0]]}, "team.start", "outside the region"),
    "start-row-outside": ({"team.start.centre": [1.0, 1.0]}, "team.start", "outside the region"),
    "start-too-close": ({"team.num_auvs": 2, "team.start.positions": [[5.0, 5.0], [6.0, 5.5]]}, "team.start", "closer than avoidance_radius"),
    "start-row-too-close": ({"team.avoidance_radius": 3.0}, "team.start", "closer than avoidance_radius"),
    "start-positions-too-few": ({"team.start.positions": [[5.0, 5.0], [10.0, 5.0]]}, "team.start.positions", "needs one [x, y] per AUV (4), got 2"),
    "start-positions-too-many": ({"team.num_auvs": 1, "team.start.positions": [[5.0, 5.0], [10.0, 5.0]]}, "team.start.positions", "needs one [x, y] per AUV (1), got 2"),
    "start-inside-margin": ({"team.num_auvs": 2, "team.start.positions": [[2.0, 10.0], [5.0, 10.0]]}, "team.start", "inside the boundary margin"),
    "start-jitter-into-margin": ({"team.start.spacing": 5.0, "team.start.jitter": 1.0}, "team.start", "inside the boundary margin"),
    "start-jitter-too-close": ({"team.start.centre": [12.0, 12.0], "team.start.jitter": 0.5}, "team.start", "closer than avoidance_radius"),
    "start-beyond-communication": ({"team.num_auvs": 2, "team.start.positions": [[5.0, 5.0], [14.0, 5.0]]}, "team.start", "beyond communication_radius"),
    "turn-faster-than-hull": ({"team.max_turn_deg": 40.0, "team.boundary_margin": 4.0}, "team.max_turn_deg", "faster than the hull can turn"),
    "margin-too-small": ({"team.boundary_margin": 2.0}, "team.boundary_margin", "turning circle"),
    "target-larger-than-cell": ({"targets.half_size": [0.5, 0.3, 0.15]}, "targets.half_size", "must fit inside its cell"),
    "clearance-below-hull-draft": ({"seabed.clearance": 0.1}, "seabed.clearance", "hull's draft"),
    "targets>free-cells": (
        {"region.cells": [2, 2], "targets.count": 4, "obstacles": [{"x": 6.25, "y": 6.25, "radius": 1.0, "height": 1.0}]},
        "targets.count",
        "cells clear of rocks (3)",
    ),
    "dropout-unknown-auv": ({"fusion.dropouts": [{"auv": 4, "step": 10}]}, "fusion.dropouts[0].auv", "must name one of the 4 AUVs"),
    "fusion-mode": ({"fusion.mode": "gossip"}, "fusion.mode", "consensus or exact_once"),
    "link-loss=1": ({"fusion.link_loss": 1.0}, "fusion.link_loss", "[0, 1)"),
    "p_plus-too-low": ({"belief.p_plus": 0.4}, "belief.p_plus", "(0.5, 1)"),
    "l_max-below-thresholds": ({"belief.l_max": 2.0}, "belief.l_max", "nothing can be declared"),
    "k_max=0": ({"episode.k_max": 0}, "episode.k_max", ">= 1"),
    "k1>=k2": ({"reward.k1": 400}, "reward.k1", "0 < k1 < k2"),
    "negative-weight": ({"reward.beta5": -1.0}, "reward.beta5", "must be >= 0"),
    "collision-floor-zero": ({"reward.collision_floor": 0.0}, "reward.collision_floor", "must be > 0"),
    "unknown-credit": ({"reward.credit": "mine"}, "reward.credit", "must be one of team, own"),
    "ego-cells-zero": ({"observation.ego_cells": 0}, "observation.ego_cells", "must be > 0"),
    "ego-resolution-negative": ({"observation.ego_resolution": -1.0}, "observation.ego_resolution", "must be > 0"),
    "route-length-zero": ({"observation.route_length": 0.0}, "observation.route_length", "must be > 0"),
    "route-width-negative": ({"observation.route_width": -1.0}, "observation.route_width", "must be > 0"),
    "route-fade-one": ({"observation.route_fade": 1.0}, "observation.route_fade", "[0, 1)"),
    "route-not-bool": ({"observation.route": "yes"}, "observation.route", "expected true/false"),
    "route-switch-unknown": ({"observation.route_switch": "near"}, "observation.route_switch", "must be one of reach, pass"),
    "lawnmower-switch-unknown": ({"planners.lawnmower_switch": "near"}, "planners.lawnmower_switch", "must be one of reach, pass"),
    "lane-split-unknown": ({"planners.lane_split": "columns"}, "planners.lane_split", "must be one of none, rows"),
    "lane-split-not-text": ({"planners.lane_split": 2}, "planners.lane_split", "expected a string"),
    "d_max=d_min": ({"sonar.d_max": 4.0}, "sonar.d_max", "must be > d_min"),
    "d_max<d_min": ({"sonar.d_max": 3.0}, "sonar.d_max", "must be > d_min"),
    "control_every-not-dividing": ({"physics.control_every": 30}, "physics.control_every", "must divide substeps (50)"),
    "control_every-not-dividing-substeps": ({"physics.substeps": 53}, "physics.control_every", "must divide substeps (53)"),
}


@pytest.mark.parametrize("via", ["yaml", "overrides"])
@pytest.mark.parametrize("changes, field_name, fragment", list(RULES.values()), ids=list(RULES))
def test_validation_rule(tmp_path, via, changes, field_name, fragment):
    with pytest.raises(ConfigError) as err:
        if via == "yaml":
            acsla.load_scenario(write_scenario(tmp_path, changes))
        else:
            acsla.load_scenario("paper", overrides=copy.deepcopy(changes))
    check_error(err, field_name, fragment)


# The other side of each boundary: values just inside the rules load.
ACCEPTED = {
    "targets=cells": ({"region.cells": [2, 2], "targets.count": 4}, lambda s: s.targets.count == 4),
    "depth-just-above": ({"team.depth": 3.9}, lambda s: s.team.depth == 3.9),
    "num_auvs=1": ({"team.num_auvs": 1}, lambda s: s.team.num_auvs == 1),
    "lane-split-rows": ({"planners.lane_split": "rows"}, lambda s: s.planners.lane_split == "rows"),
    "start-at-avoidance-radius-on-margin": (
        {"team.num_auvs": 2, "team.start.positions": [[3.0, 22.0], [5.0, 22.0]]},
        lambda s: s.team.start.positions == [(3.0, 22.0), (5.0, 22.0)],
    ),
    "start-spread-at-communication-radius": (
        {"team.num_auvs": 2, "team.start.positions": [[5.0, 5.0], [13.0, 5.0]]},
        lambda s: s.team.start.positions[1] == (13.0, 5.0),
    ),
    "start-spread-allowed-when-asked": (
        {"team.num_auvs": 2, "team.start.positions": [[5.0, 5.0], [20.0, 5.0]], "team.start.within_communication": False},
        lambda s: not s.team.start.within_communication,
    ),
    "eight-auvs-default-cluster": ({"team.num_auvs": 8}, lambda s: s.team.num_auvs == 8),
    "d_max-just-above": ({"sonar.d_max": 4.001}, lambda s: s.sonar.d_max == 4.001),
    "control_every-divides": ({"physics.control_every": 25}, lambda s: s.physics.control_every == 25),
    "speed-int": ({"team.speed": 1, "team.boundary_margin": 5.0, "team.start.centre": [8.0, 8.0]}, lambda s: s.team.speed == 1.0 and isinstance(s.team.speed, float)),
}


@pytest.mark.parametrize("changes, ok", list(ACCEPTED.values()), ids=list(ACCEPTED))
def test_boundary_values_accepted(changes, ok):
    assert ok(acsla.load_scenario("paper", overrides=copy.deepcopy(changes)))


def _write_bytes(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def _write_npy(path: Path, array) -> Path:
    np.save(path, np.asarray(array))
    return path


def _write_npz_as_npy(path: Path) -> Path:
    with open(path, "wb") as f:
        np.savez(f, depths=np.full((4, 4), 8.0))
    return path


HEIGHTMAP_RULES = {
    "missing": (lambda d: d / "nosuch.npy", "file not found"),
    "garbage-bytes": (lambda d: _write_bytes(d / "garbage.npy", b"this is not a numpy file\x00\x01\x02" * 4), "cannot read"),
    "bad-npy-header": (lambda d: _write_bytes(d / "header.npy", b"\x93NUMPY\x01\x00\x10\x00{garbage}\n" + b"x" * 20), "cannot read"),
    "npz-under-npy-name": (lambda d: _write_npz_as_npy(d / "archive.npy"), "cannot read"),
    "garbage-png": (lambda d: _write_bytes(d / "garbage.png", b"not a png at all"), "cannot read"),
    "1-d": (lambda d: _write_npy(d / "flat.npy", np.linspace(5.0, 15.0, 10)), "must be a 2-D grid"),
    "shape-1x10": (lambda d: _write_npy(d / "row.npy", np.linspace(5.0, 15.0, 10)[None, :]), "must be a 2-D grid"),
    "3-d": (lambda d: _write_npy(d / "cube.npy", np.full((3, 3, 3), 8.0)), "must be a 2-D grid"),
    "nan": (lambda d: _write_npy(d / "nan.npy", np.where(np.eye(4, dtype=bool), np.nan, 8.0)), "NaN"),
    "inf": (lambda d: _write_npy(d / "inf.npy", np.where(np.eye(4, dtype=bool), np.inf, 8.0)), "NaN or infinite"),
    "strings": (lambda d: _write_npy(d / "text.npy", np.full((3, 3), "deep")), "must hold numbers"),
}


@pytest.mark.parametrize("depth_range", [None, [5.0, 15.0]], ids=["as-given", "rescaled"])
@pytest.mark.parametrize("make, fragment", list(HEIGHTMAP_RULES.values()), ids=list(HEIGHTMAP_RULES))
def test_bad_heightmap(tmp_path, make, fragment, depth_range):
    path = make(tmp_path)
    with pytest.raises(ConfigError) as err:
        acsla.load_scenario("paper", heightmap=str(path), depth_range=depth_range)
    check_error(err, "seabed.heightmap", fragment)
    assert str(path) in err.value.rule or fragment in ("must be a 2-D grid", "NaN", "NaN or infinite", "must hold numbers")


def test_heightmap_depths_must_be_positive_when_not_rescaled(tmp_path):
    path = _write_npy(tmp_path / "above.npy", np.array([[-1.0, 8.0], [8.0, 8.0]]))
    with pytest.raises(ConfigError) as err:
        acsla.load_scenario("paper", heightmap=str(path), depth_range=None)
    check_error(err, "seabed.heightmap", "depths must be > 0 m")


def test_image_heightmap_needs_depth_range(tmp_path):
    from PIL import Image

    path = tmp_path / "map.png"
    Image.fromarray(np.full((4, 4), 128, dtype=np.uint8)).save(path)
    with pytest.raises(ConfigError) as err:
        acsla.load_scenario("paper", heightmap=str(path), depth_range=None)
    check_error(err, "seabed.depth_range", "needs a depth range")


# ---------------------------------------------------------------------------------------------
# 3. A user's heightmap through the scenario


def test_npy_heightmap_in_metres(tmp_path):
    # 3 rows (y) by 4 columns (x); row 0 is y = 0 for arrays.
    depths = np.full((3, 4), 9.0)
    depths[0, 0] = 6.5  # south-west corner, shallowest
    depths[2, 3] = 12.0  # north-east corner, deepest
    path = _write_npy(tmp_path / "metres.npy", depths)
    s = acsla.load_scenario("paper", heightmap=str(path), depth_range=None)
    assert s.seabed.depth_range is None
    seabed = SeabedMap.from_scenario(s)
    assert seabed.shape == (3, 4)
    assert seabed.min_depth == 6.5 and seabed.max_depth == 12.0
    sx, sy = s.region.size
    corners = seabed.depth_at(np.array([0.0, sx, 0.0, sx]), np.array([0.0, 0.0, sy, sy]))
    np.testing.assert_allclose(corners, [6.5, 9.0, 9.0, 12.0])


def test_png_heightmap_orientation_and_range(tmp_path):
    from PIL import Image

    # 4 rows by 6 columns: black (deep) everywhere except a white (shallow) top-left pixel, and
    # a mid-grey pixel at the bottom-right.
    pixels = np.zeros((4, 6), dtype=np.uint8)
    pixels[0, 0] = 255
    pixels[3, 5] = 127
    path = tmp_path / "map.png"
    Image.fromarray(pixels).save(path)
    with Image.open(path) as img:
        assert img.mode == "L" and img.size == (6, 4)
    s = acsla.load_scenario("paper", heightmap=str(path), depth_range=[4.0, 10.0])
    seabed = SeabedMap.from_scenario(s)
    assert seabed.shape == (4, 6)  # rows along y, columns along x: not transposed
    assert seabed.min_depth == pytest.approx(4.0) and seabed.max_depth == pytest.approx(10.0)
    sx, sy = s.region.size
    # Top image row = north (y = max), left column = west (x = 0); bright = shallow.
    nw, ne, sw, se = seabed.depth_at(np.array([0.0, sx, 0.0, sx]), np.array([sy, sy, 0.0, 0.0]))
    assert nw == pytest.approx(4.0)
    assert ne == pytest.approx(10.0) and sw == pytest.approx(10.0)
    assert se == pytest.approx(10.0 - 6.0 * 127 / 255)  # grey: linearly between deep and shallow
    assert seabed.depths[-1, 0] == pytest.approx(4.0) and seabed.depths[0, -1] == pytest.approx(se)


def test_relative_heightmap_resolves_from_scenario_folder(tmp_path, monkeypatch):
    folder = tmp_path / "project"
    depths = np.array([[7.0, 8.0], [9.0, 11.0]])
    (folder / "maps").mkdir(parents=True)
    map_path = _write_npy(folder / "maps" / "bottom.npy", depths)
    path = write_scenario(folder, {"seabed.heightmap": "maps/bottom.npy", "seabed.depth_range": None})
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # not the scenario's folder
    s = acsla.load_scenario(path)
    assert Path(s.seabed.heightmap) == map_path.resolve()
    seabed = SeabedMap.from_scenario(s)
    assert seabed.min_depth == 7.0 and seabed.max_depth == 11.0


def test_scenario_folder_takes_precedence_over_assets(tmp_path):
    # The same relative name as the shipped heightmap: the file beside the scenario wins.
    folder = tmp_path / "project"
    (folder / "seabed").mkdir(parents=True)
    mine = _write_npy(folder / "seabed" / "slope_ridges.npy", np.full((3, 3), 20.0) + np.eye(3))
    s = acsla.load_scenario(write_scenario(folder, {"seabed.depth_range": None}))
    assert Path(s.seabed.heightmap) == mine.resolve()
    seabed = SeabedMap.from_scenario(s)
    assert seabed.min_depth == 20.0 and seabed.max_depth == 21.0


# ---------------------------------------------------------------------------------------------
# 4. The command line: one line on stderr, exit status 2


BAD_FILES = {
    "not-yaml": ("broken.yaml", b"a: [1, 2"),
    "list": ("list.yaml", b"- 1\n- 2\n"),
    "unknown-key": ("unknown.yaml", b"sonar:\n  foo: 1\n"),
    "bad-value": ("bad.yaml", b"team:\n  num_auvs: 33\n"),
    "invalid-utf8": ("latin.yaml", b"name: caf\xe9\n"),
}


def assert_one_line_error(capsys) -> str:
    out, err = capsys.readouterr()
    assert out == ""
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert err.endswith("\n")
    assert lines[0].startswith("acsla: error: ")
    return lines[0]


@pytest.mark.parametrize("command", [["render"], ["bench", "world"]], ids=["render", "bench-world"])
@pytest.mark.parametrize("name, content", list(BAD_FILES.values()), ids=list(BAD_FILES))
def test_cli_bad_scenario_file(tmp_path, capsys, command, name, content):
    bad = tmp_path / name
    bad.write_bytes(content)
    assert main([*command, "--scenario", str(bad)]) == 2
    line = assert_one_line_error(capsys)
    assert str(bad) in line or "sonar.foo" in line or "team.num_auvs" in line


@pytest.mark.parametrize("command", [["render"], ["bench", "world"]], ids=["render", "bench-world"])
def test_cli_bad_override(capsys, command):
    assert main([*command, "--set", "num_auvs=33"]) == 2
    line = assert_one_line_error(capsys)
    assert line.startswith("acsla: error: team.num_auvs: must be between 1 and 32")


@pytest.mark.parametrize(
    "assignment, field_name",
    [("nosuch=1", "nosuch"), ("sonar.d_max=2", "sonar.d_max"), ("num_auvs", "num_auvs")],
    ids=["unknown", "rule", "no-equals"],
)
def test_cli_other_bad_overrides(capsys, assignment, field_name):
    assert main(["render", "--set", assignment]) == 2
    assert assert_one_line_error(capsys).startswith(f"acsla: error: {field_name}: ")


def test_cli_subprocess_missing_scenario(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "acsla.cli", "render", "--scenario", "nosuch"],
        cwd=tmp_path, capture_output=True, text=True, timeout=60,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("acsla: error: scenario: no shipped scenario 'nosuch'")
    assert proc.stdout == ""
    assert not (tmp_path / "mission.mp4").exists()


def test_a_recorded_scenario_reads_with_the_behaviour_it_ran():
    """Folders written before a field existed resume with that field's older behaviour."""
    from acsla.scenario import as_recorded

    rock = {"x": 5.0, "y": 5.0, "radius": 1.0, "height": 1.0}
    old = as_recorded({"obstacles": [rock], "belief": {"prior": 0.5}, "physics": {"timestep": 0.01}, "planners": {}})
    assert old["belief"]["rock_cells"] == "prior" and old["physics"]["preset"] == "reference"
    assert old["planners"]["lawnmower_reacquire"] is False
    assert "rock_cells" not in as_recorded({"obstacles": [], "belief": {"prior": 0.5}})["belief"]  # no rocks: nothing to keep
    assert as_recorded({"obstacles": [rock], "belief": {"rock_cells": "empty"}})["belief"]["rock_cells"] == "empty"
    first_lookahead = as_recorded({"planners": {"lawnmower_reacquire": True, "lookahead_horizon": 4}})["planners"]
    assert first_lookahead["lookahead_courier"] is False
    assert "lookahead_courier" not in as_recorded({"planners": {"lawnmower_reacquire": True}})["planners"]  # no lookahead ran there


def test_a_folder_written_before_a_new_field_still_resumes():
    """A field added since a results folder was written takes its default there (unless
    as_recorded maps it to older behaviour), so the folder resumes; a changed value still refuses."""
    from acsla.evaluate import same_setup
    from acsla.scenario import load_scenario

    current = load_scenario("paper").to_dict()
    old = {k: dict(v) if isinstance(v, dict) else v for k, v in current.items()}
    del old["planners"]["lookahead_horizon"], old["belief"]["rock_cells"]
    assert same_setup(old, current)
    assert not same_setup(old, load_scenario("paper", {"planners.lookahead_horizon": 5}).to_dict())


def test_a_planners_own_fields_matter_only_where_it_ran():
    """A folder without lookahead rows resumes after a lookahead field changed (and then records
    the new value); a folder with them refuses. Every planner field but the shared separation
    belongs to exactly one planner."""
    from dataclasses import fields

    from acsla.evaluate import same_setup
    from acsla.policies import OWN_FIELDS
    from acsla.scenario import Planners, load_scenario

    old = load_scenario("paper").to_dict()
    new = load_scenario("paper", {"planners.lookahead_courier": False, "planners.lookahead_horizon": 5}).to_dict()
    assert same_setup(old, new, {"greedy", "lawnmower", "ckpt.pt"})
    assert not same_setup(old, new, {"greedy", "lookahead"})
    assert not same_setup(old, new)  # the rows unknown: every field counts
    assert not same_setup(old, load_scenario("paper", {"planners.separation_gain": 1.0}).to_dict(), {"greedy"})
    owned = [name for own in OWN_FIELDS.values() for name in own]
    assert len(owned) == len(set(owned))
    assert sorted({f.name for f in fields(Planners)} - set(owned)) == ["separation_gain", "separation_radius"]


def test_config_error_survives_pickling():
    """A worker process's ConfigError (env workers, the evaluate pool, Ray) is pickled to the
    driver: it used to fail to unpickle (its __init__ takes field and rule), so the driver got
    another error than the one line the CLI prints for bad input."""
    import pickle

    from acsla.env_workers import _error

    err = pickle.loads(pickle.dumps(ConfigError("sonar.d_max", "must be > 0, got -1")))
    assert isinstance(err, ConfigError) and (err.field, err.rule, str(err)) == ("sonar.d_max", "must be > 0, got -1", "sonar.d_max: must be > 0, got -1")
    try:
        raise ConfigError("team.num_auvs", "must be between 1 and 32, got 40")
    except ConfigError as raised:
        assert type(_error(raised)[1]) is ConfigError
