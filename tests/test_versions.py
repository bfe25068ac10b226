"""The simulation and learning stack is pinned to tested ranges: every one has an upper bound in
pyproject, and the versions this suite runs on lie inside them (a newer release must be tested,
and its range widened, before an install may resolve it)."""
import tomllib
from importlib.metadata import version

from packaging.requirements import Requirement
from packaging.specifiers import SpecifierSet

from acsla import paths

BOUNDED = ("mujoco", "dm-control", "torch", "torchrl", "tensordict", "numba")


def _requirements() -> dict[str, Requirement]:
    project = tomllib.loads((paths.ROOT / "pyproject.toml").read_text())["project"]
    return {r.name: r for r in map(Requirement, project["dependencies"])}


def test_the_stack_has_tested_ranges_that_hold_the_installed_versions():
    requirements = _requirements()
    for name in BOUNDED:
        spec = requirements[name].specifier
        assert any(s.operator == "<" for s in spec), f"{name}: no upper bound ({spec})"
        assert spec.contains(version(name), prereleases=True), f"{name} {version(name)} is outside the tested range {spec}"


def test_the_readme_names_the_versions_of_the_figures_and_of_the_suite():
    """README "Versions": one row per package, with the version the suite runs on now and the
    range pyproject accepts."""
    readme = (paths.ROOT / "README.md").read_text()
    rows = {cells[0]: cells for cells in ([c.strip() for c in line.strip("|").split("|")] for line in readme[readme.index("## Versions"):].splitlines() if line.startswith("| "))}
    requirements = _requirements()
    for name in BOUNDED:
        figures, suite, accepted = rows[name][1:4]
        assert suite == version(name).split("+")[0], (name, suite)
        assert SpecifierSet(accepted) == requirements[name].specifier, (name, accepted)
        assert SpecifierSet(accepted).contains(figures), (name, figures)
