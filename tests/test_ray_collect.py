"""Training with the scenarios on Ray workers (collector.backend ray, issue #6 item 2): the same
run as a local one, bit for bit, and one-line errors for bad settings."""
import pytest
import torch
from tiny_training import NET, REPLAY, build_config, killed_at, train

from acsla import paths
from acsla.config import ConfigError
from acsla.learning.checkpoint import load_checkpoint
from acsla.learning.config import DQNConfig

TINY = {
    "seed": 5,
    "env": {"num_envs": 3, "overrides": {"episode.k_max": 12}},
    "net": NET,
    "run": {"log_every": 5, "eval_every": 100000, "checkpoint_every": 8, "eval_episodes": 1, "total_steps": 16},
    "sasf": {"sync_every": 6},
}
LEARNER = {"dqn": {"warmup": 12, "batch": 8, "epsilon_steps": 10, "buffer": REPLAY}, "ddpg": {"warmup": 12, "batch": 8, "noise_steps": 10, "buffer": REPLAY}}
TEACHER = {"policy": "greedy", "steps": 4, "pretrain_updates": 2, "batch": 4, "dagger": True}


def run(algorithm, out, resume=False, keep=False, **sections):
    cfg = build_config(algorithm, {**TINY, algorithm: LEARNER[algorithm]}, out, **sections)
    return load_checkpoint(train(cfg, resume, keep))


@pytest.mark.parametrize("algorithm", ["dqn", "ddpg"])
def test_ray_collection_trains_exactly_as_the_local_env(tmp_path, ray_session, algorithm):
    """Two Ray workers over three scenarios, the teacher labelling on them (DAgger), and a resume
    across backends: the networks end bit for bit where a local run's do."""
    local = run(algorithm, tmp_path / "local", teacher=TEACHER)
    states = [run(algorithm, tmp_path / "ray", keep=True, teacher=TEACHER, collector={"backend": "ray", "num_workers": 2})]
    if algorithm == "dqn":  # resumed across backends (the resume itself is the algorithms' shared code)
        mixed = killed_at(tmp_path / "ray", 8, tmp_path / "mixed")  # the Ray run as a kill after its checkpoint at 8 leaves it
        states.append(run(algorithm, mixed, resume=True, teacher=TEACHER))  # on the local env
    net = "qnet" if algorithm == "dqn" else "actor"
    for state in states:
        assert state["step"] == 16 and state["updates"] == local["updates"] > 0
        for key, value in local[net].items():
            assert torch.equal(value, state[net][key]), key


@pytest.mark.parametrize("changes, message", [
    ({"collector.backend": "spark"}, "collector.backend: must be one of local, ray, got 'spark'"),
    ({"collector.num_workers": 2}, "collector.num_workers: only with collector.backend ray"),
    ({"collector.address": "auto"}, "collector.address: only with collector.backend ray"),
    ({"collector.backend": "ray", "collector.num_workers": 0}, "collector.num_workers: must be > 0"),
    ({"collector.backend": "ray", "collector.num_workers": 5, "env.num_envs": 4}, "collector.num_workers: must be at most env.num_envs (4)"),
    ({"collector.backend": "ray", "collector.num_workers": 2, "env.processes": 2}, "env.processes: must be 1 with collector.backend ray"),
])
def test_bad_collector_settings_give_one_line(changes, message):
    from acsla.learning.config import load_config

    with pytest.raises(ConfigError) as err:
        load_config(DQNConfig, paths.TRAIN / "dqn.yaml", changes)
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


def test_an_unreachable_cluster_is_a_one_line_error_and_nothing_is_trained(tmp_path):
    """In a process of its own: this session's Ray instance (ray_session) would serve the run."""
    import subprocess
    import sys

    pytest.importorskip("ray")
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "acsla.cli", "train", "dqn", "--no-progress", f"run.out={out}", "collector.backend=ray", "collector.address=127.0.0.1:9", "env.num_envs=2"],
                          capture_output=True, text=True, timeout=120)
    err = done.stderr.strip().splitlines()
    assert done.returncode == 2 and err[-1].startswith("acsla: error: collector.address: no Ray cluster answers at 127.0.0.1:9"), done.stderr
    assert not (out / "checkpoint.pt").exists()
