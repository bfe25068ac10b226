"""The TorchRL multi-agent env: specs, batched scenarios, partial resets, action mapping, seeds."""
import gc
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from acsla.config import ConfigError
from acsla.torchrl_env import make_torchrl_env

SHORT = {"episode.k_max": 5}


@pytest.mark.parametrize("actions", ["discrete", "continuous"])
def test_check_env_specs(actions):
    env = make_torchrl_env("paper", num_envs=2, seed=0, actions=actions, **SHORT)
    check_env_specs(env)
    td = env.rollout(12, break_when_any_done=False)
    assert td.batch_size == torch.Size([2, 12])
    assert td["next", "agents", "reward"].shape == (2, 12, 4, 1)
    assert td["next", "agents", "observation", "belief"].shape == (2, 12, 4, 25, 25)
    # k_max = 5: each scenario is truncated at steps 5 and 10 and auto-reset in between
    truncated = td["next", "truncated"][..., 0]
    assert truncated.sum().item() == 4 and truncated[:, [4, 9]].all()
    assert not td["next", "terminated"].any()
    # every reward term is logged, and they add up to the reward
    terms = sum(td["next", "agents", "info", k] for k in td["next", "agents", "info"].keys())
    assert torch.allclose(terms, td["next", "agents", "reward"], atol=1e-5)


def test_discrete_and_continuous_actions_map_to_heading_changes():
    env = make_torchrl_env("paper", num_envs=1, actions="discrete", num_actions=5)
    theta = env.scenario.team.max_turn
    assert np.allclose(env.heading_changes(torch.tensor([[0, 1, 2, 4]])), [[-theta, -theta / 2, 0, theta]])
    env = make_torchrl_env("paper", num_envs=1, actions="continuous")
    assert np.allclose(env.heading_changes(torch.tensor([[[-1.0], [0.5], [2.0], [0.0]]])), [[-theta, theta / 2, theta, 0]])


def test_batched_scenarios_are_independent_and_seeded():
    a = make_torchrl_env("paper", num_envs=2, seed=3, **SHORT)
    b = make_torchrl_env("paper", num_envs=2, seed=3, **SHORT)
    torch.manual_seed(0)  # rollout() draws random actions from torch's generator
    ta = a.rollout(4)
    torch.manual_seed(0)
    tb = b.rollout(4)
    assert torch.equal(ta["next", "agents", "observation", "belief"], tb["next", "agents", "observation", "belief"])
    # the two scenarios of one env have different target layouts
    assert not np.array_equal(a.tasks[0].world.target_cells, a.tasks[1].world.target_cells)


def test_partial_reset_resets_only_the_masked_scenario():
    env = make_torchrl_env("paper", num_envs=2, seed=0, **SHORT)
    env.reset()
    action = TensorDict({"agents": TensorDict({"action": torch.full((2, 4), 3)}, batch_size=(2, 4))}, batch_size=(2,))
    for _ in range(3):
        env.step(action)
    before = [t.step for t in env.tasks]
    env.reset(TensorDict({"_reset": torch.tensor([[True], [False]])}, batch_size=(2,)))
    assert before == [3, 3] and [t.step for t in env.tasks] == [0, 3]


def test_bad_arguments():
    with pytest.raises(ConfigError, match="actions"):
        make_torchrl_env("paper", actions="hybrid")
    with pytest.raises(ConfigError, match="num_envs"):
        make_torchrl_env("paper", num_envs=0)


def _trajectory(env, actions: str) -> list:
    """30 steps of seeded random actions with every kind of restart: automatic at k_max
    (step_and_maybe_reset), partial resets by mask at different steps (so that the scenarios'
    episodes fall out of step), and a reseed; then the greedy planners' turns (discrete only).
    Everything the env gave, in order."""
    generator = torch.Generator().manual_seed(1)
    B, N = env.batch_size[0], env.num_auvs
    mask = lambda *flags: TensorDict({"_reset": torch.tensor([[f] for f in flags])}, batch_size=(B,))  # noqa: E731
    seen = [env.reset()]
    td = seen[0]
    for k in range(30):
        if actions == "discrete":
            td.set(("agents", "action"), torch.randint(0, env.num_actions, (B, N), generator=generator))
        else:
            td.set(("agents", "action"), torch.rand((B, N, 1), generator=generator) * 2.4 - 1.2)  # beyond [-1, 1] too: clipped
        stepped, td = env.step_and_maybe_reset(td)
        seen += [stepped, env.team_entropies()]
        if k in (8, 19):
            env.set_seed(100 + k)
            td = env.reset(mask(True, False, k == 8))
            seen.append(td)
    if actions == "discrete":
        env.start_planners("greedy", 5)
        env.restart_planners()
        for _ in range(3):
            turns = env.planner_turns()
            td.set(("agents", "action"), torch.from_numpy(np.abs(turns[..., None] - env.turns).argmin(axis=-1)))
            stepped, td = env.step_and_maybe_reset(td)
            seen += [turns, stepped]
        env.restart_planners(np.array([False, True, False]))
        seen.append(env.planner_turns())
    return seen


@pytest.mark.parametrize("actions, processes", [("discrete", 3), ("continuous", 2)])
def test_worker_processes_give_the_in_process_trajectories_bit_for_bit(actions, processes):
    """env.processes: 3 scenarios split over this process and 2 workers (1 + 1 + 1), or 1 worker
    (2 + 1), see exactly what one process sees."""
    runs = []
    for processes in (1, processes):
        with make_torchrl_env("paper", num_envs=3, seed=5, actions=actions, processes=processes, **{"episode.k_max": 7}) as env:
            runs.append(_trajectory(env, actions))
            pids = env.worker_pids
        assert _gone(pids, timeout=0.0)  # the context manager closed the env
    local, remote = runs
    assert len(local) == len(remote)
    for a, b in zip(local, remote):
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and np.array_equal(a, b)
        else:
            assert set(a.keys(True, True)) == set(b.keys(True, True)) and (a == b).all()
    truncated = torch.stack([t["next", "truncated"] for t in local if isinstance(t, TensorDict) and "next" in t.keys()])
    assert truncated.any() and not truncated.all(dim=1).all()  # some episodes ended, not always together


def _alive(pid: int) -> bool:
    """Whether process `pid` still runs (a zombie, dead but not yet reaped, does not)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (FileNotFoundError, ProcessLookupError):
        return False


def _gone(pids, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    return not any(_alive(p) for p in pids)


def test_worker_processes_end_with_the_env_and_report_their_errors():
    from acsla.env_workers import EnvWorkerError

    env = make_torchrl_env("paper", num_envs=2, processes=2, **SHORT)
    pids = env.worker_pids
    assert len(pids) == 1 and _alive(pids[0])
    with pytest.raises(RuntimeError, match="env.tasks: the scenarios are split over 2 processes"):
        env.tasks
    env.start_planners("random", 0)
    with pytest.raises(IndexError) as err:  # the worker's slice of a mask that covers scenario 0 only: raised there, it reaches the driver as itself
        env.restart_planners(np.array([True]))
    assert "raised in env worker 1 (scenarios 1-1)" in "".join(err.value.__notes__)
    td = env.reset()
    os.kill(pids[0], signal.SIGKILL)
    td.set(("agents", "action"), torch.zeros((2, 4), dtype=torch.int64))
    with pytest.raises(EnvWorkerError, match=r"env worker 1 \(pid \d+, scenarios 1-1\) died"):
        env.step(td)
    with pytest.raises(EnvWorkerError, match="died"):  # and stays so
        env.reset()
    env.close()
    env = make_torchrl_env("paper", num_envs=2, processes=2, **SHORT)
    pids = env.worker_pids
    env.close()
    assert _gone(pids, timeout=0.0)  # close() waits for the workers
    env = make_torchrl_env("paper", num_envs=2, processes=2, **SHORT)
    pids = env.worker_pids
    del env  # an env nobody closed ends its workers when it is collected
    gc.collect()
    assert _gone(pids)


def test_workers_of_a_killed_driver_exit():
    """A training run killed outright (SIGKILL: no atexit, no finalizers) leaves no workers behind."""
    code = "import time, acsla; from acsla.env_workers import SplitBatch; b = SplitBatch(acsla.load_scenario('paper'), 3, 0, 3); print(*b.pids, flush=True); time.sleep(60)"
    driver = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        pids = [int(p) for p in driver.stdout.readline().split()]
        assert len(pids) == 2 and all(_alive(p) for p in pids)
    finally:
        driver.kill()
        driver.wait()
    assert _gone(pids)


def test_bad_process_counts():
    for processes in (0, 3):
        with pytest.raises(ConfigError, match=r"^processes: must be between 1 and num_envs \(2\)"):
            make_torchrl_env("paper", num_envs=2, processes=processes)
