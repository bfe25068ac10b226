import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from acsla.cluster import fork_safe_grpc  # noqa: E402

fork_safe_grpc()  # before anything loads Ray: the tests fork local pools beside ray_session's Ray
from acsla.scenario import load_scenario  # noqa: E402
from acsla.simulation import World  # noqa: E402


def single_auv_world(**overrides) -> World:
    """One AUV in the middle of the paper's region, heading along +x."""
    overrides = {"num_auvs": 1, "team.start.positions": [[12.5, 12.5]], "team.start.heading_deg": 0.0, **overrides}
    return World(load_scenario("paper", overrides))


@pytest.fixture(params=["fast", "reference"])
def preset(request) -> str:
    """Physics tests run in both settings: the fast default and the reference it replaced."""
    return request.param


@pytest.fixture
def ray_session():
    """A local Ray instance of 2 CPUs shared by the worker's Ray tests (tests/test_cluster.py,
    tests/test_sweep.py; the CLI uses it instead of starting its own), started by the first of
    them and shut down after the last (pytest_runtest_teardown). Without ray installed its tests
    are skipped."""
    ray = pytest.importorskip("ray")
    if not ray.is_initialized():
        ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR")
    return ray


RAY_MODULES = {"test_cluster.py", "test_sweep.py", "test_ray_collect.py"}
# Short runs that reach the compiled kernels (numba, cached in acsla/__pycache__): both fusion
# modes, the route view, a team past exact_once's dense limit.
WARM_UP = [{"fusion.mode": "consensus"}, {"fusion.mode": "exact_once", "observation.route": True},
           {"team.num_auvs": 16, "fusion.mode": "exact_once", "team.start.centre": [8, 8], "team.start.within_communication": False}]


def pytest_configure(config: pytest.Config) -> None:
    """Fill numba's cache once, before pytest-xdist starts its workers: from an empty cache (a fresh
    clone, CI) each new process (the two workers, Ray's, local pools, env workers) would otherwise
    compile every kernel itself, ~20 s each on a loaded machine, many at once."""
    if hasattr(config, "workerinput"):  # a worker: the controller has filled it
        return
    from acsla.task import make_env

    for overrides in WARM_UP:
        scenario = load_scenario("paper", overrides)
        env = make_env(scenario, seed=0)
        env.reset()
        for _ in range(3):
            env.step(np.zeros(scenario.team.num_auvs))


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Under pytest-xdist (`-n 2 --dist loadgroup`, the default options), every test that uses Ray
    runs on one worker: they share that worker's one local Ray instance (ray_session) and the
    clusters their subprocesses start, instead of two instances racing for ports and CPUs."""
    for item in items:
        if _uses_ray(item):
            item.add_marker(pytest.mark.xdist_group("ray"))


def _uses_ray(item: pytest.Item | None) -> bool:
    return item is not None and (item.path.name in RAY_MODULES or "ray_session" in getattr(item, "fixturenames", ()))


@pytest.hookimpl(trylast=True)  # after the test's own fixtures (a monkeypatched sys.modules) are undone
def pytest_runtest_teardown(item: pytest.Item, nextitem: pytest.Item | None) -> None:
    """Ray goes down after the worker's last Ray test: a process connected to Ray must not fork
    (acsla.evaluate.local_pool spawns instead, slower), and the tests after the group fork freely
    (local pools, tests/test_folder_lock.py)."""
    if _uses_ray(item) and not _uses_ray(nextitem):
        ray = sys.modules.get("ray")
        if ray is not None and ray.is_initialized():
            ray.shutdown()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)

try:  # one thread per process: on 2 shared cores, torch's own threads only slow the suite down
    import torch

    torch.set_num_threads(1)
except ImportError:
    pass
