"""The learning layer: SASF acting, tiny DQN runs, checkpoints and resume, trained policies in use."""
import copy
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from acsla import paths
from acsla.cli import main
from acsla.learning.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from acsla.learning.common import load_policy
from acsla.learning.config import DQNConfig
from acsla.learning.networks import DuelingQNet, InputShapes, NetConfig
from acsla.learning.nstep import NStepWindow
from acsla.learning.sasf import SASFActors
from tiny_training import NET, REPLAY, build_config, killed_at, train

TINY = {
    "seed": 3,
    "env": {"num_envs": 2, "overrides": {"episode.k_max": 20}},
    "net": NET,
    "dqn": {"warmup": 20, "batch": 16, "lr": 3e-3, "target_update": 10000, "epsilon_steps": 50, "buffer": REPLAY},
    "run": {"log_every": 10, "eval_every": 100000, "checkpoint_every": 20, "eval_episodes": 1},
    "sasf": {"sync_every": 15},
}


def config(out, **changes) -> DQNConfig:
    return build_config("dqn", TINY, out, **changes)


@pytest.fixture(scope="module")
def twenty_steps(tmp_path_factory) -> Path:
    """One tiny run of 20 steps (its checkpoint at 20), for the tests that read it or resume a copy."""
    out = tmp_path_factory.mktemp("twenty")
    train(config(out, **{"run.total_steps": 20}))
    return out


def test_frozen_copy_changes_only_at_sync_points():
    live = DuelingQNet(InputShapes((25, 25), (16, 16), (3, 9, 9)), 7, NetConfig((4,), (4,), 16, ego_channels=(4,)))
    actors = SASFActors(live, learner=1)
    before = copy.deepcopy(actors.frozen.state_dict())
    with torch.no_grad():
        for p in live.parameters():
            p.add_(0.1)
    assert all(torch.equal(before[k], v) for k, v in actors.frozen.state_dict().items())
    obs = {"belief": torch.rand(2, 3, 25, 25), "position": torch.rand(2, 3, 25, 25), "cooperation": torch.rand(2, 3, 16, 16), "heading": torch.rand(2, 3, 2), "ego": torch.rand(2, 3, 3, 9, 9)}
    q = actors.q_values(obs)
    assert torch.allclose(q[:, 1], live(**{k: v[:, 1] for k, v in obs.items()}), atol=1e-6)  # the learner uses the live net (float32: batches of 2 and 1 may take other kernels)
    assert torch.allclose(q[:, 0], actors.frozen(**{k: v[:, 0] for k, v in obs.items()}), atol=1e-6)
    actors.sync()
    assert all(torch.equal(live.state_dict()[k], v) for k, v in actors.frozen.state_dict().items())


def test_tiny_dqn_run_completes_and_lowers_its_loss(tmp_path):
    cfg = config(tmp_path, **{"run.total_steps": 80, "run.keep_policies": True})
    checkpoint = train(cfg)
    state = load_checkpoint(checkpoint, algorithm="dqn")
    assert state["step"] == 80 and state["updates"] == 80 - 20 // 2 + 1  # warm-up: 20 transitions, 2 per step
    kept = load_checkpoint(tmp_path / "policies" / "step_80.pt", algorithm="dqn")  # run.keep_policies, at every checkpoint
    assert sorted(p.name for p in (tmp_path / "policies").iterdir()) == [f"step_{k}.pt" for k in (20, 40, 60, 80)]
    assert "replay" not in kept and all(torch.equal(kept["qnet"][k], state["qnet"][k]) for k in state["qnet"])
    assert state["syncs"] == 80 // 15  # the others' copy was refreshed at the sync points only
    # Training lowered the loss: on one fixed batch of the run's own replay, against the run's
    # target network, the trained network's TD loss is below the initial network's.
    from torchrl.data import LazyTensorStorage, ReplayBuffer

    from acsla.learning.dqn import make_loss, make_qnet

    torch.manual_seed(cfg.seed)  # train/dqn.py draws the initial weights right after this
    qnet = make_qnet(InputShapes((25, 25), (16, 16), (3, 25, 25)), 7, cfg.net)
    initial = copy.deepcopy(qnet.state_dict())
    loss, _ = make_loss(qnet, 7, cfg.dqn)
    loss.load_state_dict(state["loss"])
    replay = ReplayBuffer(storage=LazyTensorStorage(cfg.dqn.buffer), batch_size=64, generator=torch.Generator().manual_seed(0))
    replay.load_state_dict(state["replay"])
    batch = replay.sample()
    with torch.no_grad():
        trained = float(loss(batch.clone())["loss"])
        qnet.load_state_dict(initial)
        untrained = float(loss(batch.clone())["loss"])
    assert trained < 0.9 * untrained, (trained, untrained)  # measured 0.77 of it (seed 3) with AVX2 kernels, with ATEN_CPU_CAPABILITY=default and on 2 threads alike
    for name in ("declare", "dispersion", "collision", "uncertainty"):
        assert (tmp_path / "dqn" / "scalars" / "reward" / f"{name}.csv").exists()


TEACHER = {"teacher.policy": "greedy", "teacher.steps": 6, "teacher.pretrain_updates": 5, "teacher.batch": 4, "teacher.dagger": True,
           "teacher.weight_end": 0.25, "teacher.weight_steps": 30}


@pytest.mark.parametrize("extra, split_extra", [({}, {}), ({"dqn.n_step": 3, "sasf.train_on": "team", "net.ego_channels": [4], **TEACHER}, {"env.processes": 2})])
def test_resume_continues_identically(tmp_path, request, extra, split_extra):
    """A run killed after a checkpoint and resumed ends as the uninterrupted one, to the bit; with
    the teacher, the split run's halves step their scenarios (and the teacher's planners) on 2
    worker processes and still match the whole run in one process."""
    whole = train(config(tmp_path / "whole", **{"run.total_steps": 40, **extra}))
    if extra or split_extra:
        train(config(tmp_path / "split", **{"run.total_steps": 20, **extra, **split_extra}))  # "killed" after its checkpoint at 20
    else:  # that first half is the module's 20-step run
        shutil.copytree(request.getfixturevalue("twenty_steps"), tmp_path / "split")
    split = train(config(tmp_path / "split", **{"run.total_steps": 40, **extra, **split_extra}), resume=True)
    a, b = load_checkpoint(whole), load_checkpoint(split)
    assert a["step"] == b["step"] == 40
    for key in a["qnet"]:
        assert torch.equal(a["qnet"][key], b["qnet"][key]), key
    if "teacher.weight_end" in extra:  # the annealed imitation weight, logged as it falls
        weights = np.loadtxt(tmp_path / "whole" / "dqn" / "scalars" / "teacher" / "weight.csv", delimiter=",", ndmin=2)[:, 1]
        assert weights[0] > 0.5 and weights[-1] == pytest.approx(0.25) and (np.diff(weights) <= 0).all(), weights


def test_teacher_weight_anneals_linearly_from_the_first_rl_step_and_then_holds():
    from acsla.learning.config import TeacherSettings

    fixed = TeacherSettings(policy="greedy", steps=1, weight=2.5)
    annealed = TeacherSettings(policy="greedy", steps=1, weight=2.5, weight_end=0.5, weight_steps=1000)
    assert [fixed.weight_at(s) for s in (0, 500, 5000)] == [2.5, 2.5, 2.5]
    assert [annealed.weight_at(s) for s in (0, 250, 1000, 5000)] == pytest.approx([2.5, 2.0, 0.5, 0.5])


def test_margin_loss_is_zero_once_the_teachers_action_leads_by_the_margin():
    from acsla.learning.teacher import margin_loss

    q = torch.tensor([[1.0, 2.0, 0.5], [1.0, 2.0, 0.5]])
    assert float(margin_loss(q[:1], torch.tensor([1]), 0.8)) == pytest.approx(0.0)  # max(1.8, 2.0, 1.3) - 2.0
    assert float(margin_loss(q[:1], torch.tensor([0]), 0.8)) == pytest.approx(1.8)  # max(1.0, 2.8, 1.3) - 1.0
    assert float(margin_loss(q, torch.tensor([1, 0]), 0.8)) == pytest.approx(0.9)  # the batch mean


def test_cross_entropy_imitation_is_the_teachers_log_probability_under_softmax_q():
    from acsla.learning.teacher import imitation_loss

    q = torch.tensor([[0.0, np.log(3.0)]])  # softmax: 1/4, 3/4
    assert float(imitation_loss("cross_entropy", q, torch.tensor([1]), 0.8)) == pytest.approx(-np.log(0.75))
    assert float(imitation_loss("cross_entropy", q, torch.tensor([0]), 0.8)) == pytest.approx(-np.log(0.25))
    assert float(imitation_loss("margin", q, torch.tensor([0]), 0.8)) == pytest.approx(np.log(3.0) + 0.8)


def test_demonstrations_are_the_planners_turns_snapped_to_the_discrete_actions():
    from acsla.learning.teacher import SEED_OFFSET, Teacher, demonstrate
    from acsla.policies import make_policy
    from acsla.torchrl_env import make_torchrl_env

    env = make_torchrl_env("small", num_envs=2, num_actions=5)
    shown, _ = demonstrate(env, Teacher("greedy", env, 0), steps=4, n_step=2, gamma=0.9, seed=7)
    assert shown.batch_size == (4 * 2 * env.num_auvs,)  # every AUV of every scenario, every step
    # The first step's actions: a greedy planner on the same first layouts, its turns snapped.
    twin = make_torchrl_env("small", num_envs=2, num_actions=5)
    twin.set_seed(7 + SEED_OFFSET)
    twin.reset()
    for b, task in enumerate(twin.tasks):
        planner = make_policy("greedy", np.random.default_rng(b))
        planner.reset(task)
        turns = planner.act(task.view())
        expected = np.abs(turns[:, None] - twin.turns[None]).argmin(axis=1)
        rows = shown.get("action")[b * env.num_auvs:(b + 1) * env.num_auvs]  # step 0, scenario b
        assert np.array_equal(rows.numpy(), expected)
    assert shown.get("steps_to_next_obs").max() <= 2


def test_dagger_labels_are_what_the_teacher_flies_from_the_same_states():
    """Labeller (teacher.dagger): flown by its own labels, the env gives the demonstrations'
    transitions, labels included; flown by someone else, the labels still name the teacher's turns."""
    from acsla.learning.sasf import agent_transitions
    from acsla.learning.teacher import SEED_OFFSET, Labeller, Teacher, demonstrate
    from acsla.torchrl_env import make_torchrl_env

    env = make_torchrl_env("small", num_envs=2, num_actions=5)
    shown, _ = demonstrate(env, Teacher("greedy", env, 3 + SEED_OFFSET), steps=3, n_step=1, gamma=0.9, seed=7)
    twin = make_torchrl_env("small", num_envs=2, num_actions=5)
    labeller = Labeller("greedy", twin)
    twin.set_seed(7 + SEED_OFFSET)
    td = twin.reset()
    labeller.restart(3)
    labelled = []
    for _ in range(3):
        td.set(("agents", "action"), labeller.label(td))
        stepped, td = twin.step_and_maybe_reset(td)
        labeller.stepped(stepped)
        labelled.append(agent_transitions(stepped, list(range(twin.num_auvs))))
    labelled = torch.cat(labelled)
    assert torch.equal(labelled.get("expert"), shown.get("expert"))
    assert torch.equal(shown.get("expert"), shown.get("action"))  # demonstrations: flown = labelled
    assert torch.allclose(labelled.get(("next", "observation", "belief")), shown.get(("next", "observation", "belief")))
    # A different pilot (always the first turn): the labels stay the teacher's choice from there.
    twin.set_seed(7 + SEED_OFFSET)
    td = twin.reset()
    labeller.restart(3)
    td.set(("agents", "action"), torch.zeros_like(labeller.label(td)))
    first = agent_transitions(twin.step(td), list(range(twin.num_auvs)))
    assert torch.equal(first.get("expert"), shown.get("expert")[: first.batch_size[0]])
    assert not torch.equal(first.get("expert"), first.get("action"))


def test_pretraining_on_demonstrations_makes_the_teachers_action_the_greedy_one(tmp_path):
    """DQfD (learning/teacher.py): after pretraining on the greedy planner's demonstrations with
    the margin loss (the default), the network's argmax is the planner's action in most demonstrated states;
    untrained, it agrees in about one state in five (5 actions). Measured (seed 3): 0.19 before,
    0.60 after with AVX2 kernels, 0.62 with ATEN_CPU_CAPABILITY=default: the bounds leave 0.1 or
    more either way, not the 0.6 one run once set (which seed 3 met only to the third digit)."""
    from acsla import paths
    from acsla.learning.config import load_config

    cfg = load_config(DQNConfig, paths.ROOT / "train" / "small.yaml", {
        "run.out": str(tmp_path), "run.total_steps": 1, "teacher.policy": "greedy", "teacher.steps": 60, "teacher.pretrain_updates": 300, "dqn.epsilon_start": 0.1,
        "run.eval_baselines": [], "dqn.buffer": REPLAY})
    train(cfg)

    def scalar(name):
        return np.loadtxt(tmp_path / "dqn" / "scalars" / "teacher" / f"{name}.csv", delimiter=",", ndmin=2)[0, 1]

    before, after = scalar("agreement_before"), scalar("agreement")
    assert before < 0.45 and after > 0.5 and after > before + 0.25, (before, after)
    assert (tmp_path / "dqn" / "scalars" / "eval" / "learned" / "search_time.csv").exists()  # evaluated right after pretraining


def _steps(rewards, ends):
    """One batched step per entry: M = 2 rows, observations numbered by time."""
    out = []
    for t, (r, d) in enumerate(zip(rewards, ends)):
        done = torch.tensor(d)[:, None]
        out.append(TensorDict({"observation": torch.full((2, 1), float(t)), "action": torch.zeros(2, dtype=torch.long),
                               "next": TensorDict({"observation": torch.full((2, 1), float(t + 1)), "reward": torch.tensor(r)[:, None],
                                                   "done": done, "terminated": done.clone()}, batch_size=(2,))}, batch_size=(2,)))
    return out


def test_n_step_window_sums_rewards_up_to_the_episode_end():
    window = NStepWindow(3, gamma=0.5)
    steps = _steps([[1.0, 1.0], [2.0, 2.0], [4.0, 4.0]], [[False, False], [False, True], [False, False]])
    assert window.push(steps[0]) is None and window.push(steps[1]) is None
    out = window.push(steps[2])  # the transitions from t = 0
    assert out["next", "reward"].flatten().tolist() == [1 + 0.5 * 2 + 0.25 * 4, 1 + 0.5 * 2]  # row 1 ended at t = 1
    assert out["steps_to_next_obs"].flatten().tolist() == [3, 2]
    assert out["next", "observation"].flatten().tolist() == [3.0, 2.0]
    assert out["next", "terminated"].flatten().tolist() == [False, True]
    assert out["observation"].flatten().tolist() == [0.0, 0.0]
    # the two pending windows (from t = 1 and t = 2) come out cut at the window's end
    rest = window.flush()
    assert rest["observation"].flatten().tolist() == [1.0, 1.0, 2.0, 2.0]
    assert rest["next", "reward"].flatten().tolist() == [2 + 0.5 * 4, 2.0, 4.0, 4.0]
    assert rest["steps_to_next_obs"].flatten().tolist() == [2, 1, 1, 1]
    assert window.flush() is None
    one = NStepWindow(1, gamma=0.5).push(steps[1])  # n = 1: the step itself
    assert one["next", "reward"].flatten().tolist() == [2.0, 2.0] and one["steps_to_next_obs"].flatten().tolist() == [1, 1]


def test_bad_checkpoints_give_one_line(tmp_path):
    truncated = tmp_path / "t.pt"
    save_checkpoint(truncated, {"algorithm": "dqn"})
    truncated.write_bytes(truncated.read_bytes()[:40])
    foreign = tmp_path / "f.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    garbage = tmp_path / "g.pt"
    garbage.write_bytes(b"not a checkpoint at all")
    for path, fragment in ((truncated, "unreadable"), (foreign, "not an acsla checkpoint"), (garbage, "unreadable"), (tmp_path / "none.pt", "no such file")):
        with pytest.raises(CheckpointError) as err:
            load_checkpoint(path)
        assert fragment in str(err.value) and "\n" not in str(err.value)
    assert main(["evaluate", "--policy", str(foreign), "--out", str(tmp_path / "ev")]) == 2
    assert main(["train", "dqn", f"run.out={tmp_path / 'nothing'}", "--resume", "--no-progress"]) == 2


def test_trained_policy_evaluates_and_renders_like_a_baseline(tmp_path, twenty_steps):
    checkpoint = twenty_steps / "checkpoint.pt"
    policy = load_policy(checkpoint)
    assert policy.turns.shape == (7,)
    out = tmp_path / "ev"
    assert main(["evaluate", "--policy", str(checkpoint), "greedy", "--targets", "2", "--episodes", "1", "--out", str(out), "--set", "episode.k_max=15", "--workers", "1", "--no-progress"]) == 0
    assert (out / "table1.md").read_text().count("|") > 8
    video = tmp_path / "v.mp4"
    assert main(["render", "--policy", str(checkpoint), "--steps", "2", "--width", "64", "--height", "48", "--out", str(video), "--no-progress"]) == 0
    assert video.stat().st_size > 0
    # the exported policy alone: smaller, and it acts exactly as the training checkpoint does
    small = tmp_path / "policy.pt"
    assert main(["export", str(checkpoint), str(small)]) == 0
    assert small.stat().st_size < checkpoint.stat().st_size / 5
    view = type("View", (), {"observation": {k: np.random.default_rng(0).random((4, *v), dtype=np.float32) for k, v in
                                             {"belief": (25, 25), "position": (25, 25), "cooperation": (16, 16), "heading": (2,), "ego": (4, 25, 25)}.items()}})()
    assert np.array_equal(load_policy(small).act(view), policy.act(view))
    assert main(["export", str(tmp_path / "none.pt"), str(tmp_path / "x.pt")]) == 2


DDPG_TINY = {
    "seed": 4,
    "env": {"num_envs": 2, "overrides": {"episode.k_max": 20}},
    "net": NET,
    "ddpg": {"warmup": 20, "batch": 16, "actor_lr": 1e-3, "critic_lr": 1e-3, "noise_steps": 50, "saturation_penalty": 0.01, "n_step": 2, "buffer": REPLAY},
    "run": {"log_every": 10, "eval_every": 100000, "checkpoint_every": 20, "eval_episodes": 1},
    "sasf": {"sync_every": 15},
}


def ddpg_run(out, total, resume=False, keep=False, **sections):
    return train(build_config("ddpg", DDPG_TINY, out, **{"run.total_steps": total, **sections}), resume, keep)


DDPG_TEACHER = {"policy": "greedy", "steps": 6, "pretrain_updates": 5, "batch": 4, "dagger": True, "weight_end": 0.25, "weight_steps": 30}


@pytest.mark.parametrize("algorithm", ["dqn", "ddpg"])
def test_updates_run_on_run_torch_threads_and_the_caller_keeps_its_count(tmp_path, monkeypatch, algorithm):
    """run.torch_threads is the thread count of every gradient update (each an optimizer step);
    the process that called the run has its own count back afterwards."""
    seen = []
    real = torch.optim.Adam.step

    def step(self, *args, **kwargs):
        seen.append(torch.get_num_threads())
        return real(self, *args, **kwargs)

    monkeypatch.setattr(torch.optim.Adam, "step", step)
    before = torch.get_num_threads()
    changes = {"run.total_steps": 24, "run.torch_threads": before + 1}
    train(config(tmp_path, **changes) if algorithm == "dqn" else build_config("ddpg", DDPG_TINY, tmp_path, **changes))
    assert len(seen) > 4 and set(seen) == {before + 1}
    assert torch.get_num_threads() == before


@pytest.mark.parametrize("teacher", [{}, DDPG_TEACHER])
def test_tiny_ddpg_run_completes_and_resumes_identically(tmp_path, teacher):
    whole = ddpg_run(tmp_path / "whole", 40, keep=True, teacher=teacher)
    state = load_checkpoint(whole, algorithm="ddpg")
    assert state["step"] == 40 and state["syncs"] == 40 // 15
    critic = np.loadtxt(tmp_path / "whole" / "ddpg" / "scalars" / "loss_value.csv", delimiter=",")[:, 1]
    assert np.isfinite(critic).all()
    env = {"num_envs": 2, "overrides": {"episode.k_max": 20}, "processes": 2 if teacher else 1}  # the teacher's split run on 2 worker processes
    if teacher:
        ddpg_run(tmp_path / "split", 20, teacher=teacher, env=env)
    else:  # the whole run as a kill after its checkpoint at 20 leaves it
        killed_at(tmp_path / "whole", 20, tmp_path / "split")
    split = ddpg_run(tmp_path / "split", 40, resume=True, teacher=teacher, env=env)
    b = load_checkpoint(split)
    for key in state["actor"]:
        assert torch.equal(state["actor"][key], b["actor"][key]), key
    policy = load_policy(whole)
    view = type("View", (), {"observation": {"belief": np.random.rand(4, 25, 25).astype(np.float32), "position": np.zeros((4, 25, 25), np.float32), "cooperation": np.zeros((4, 16, 16), np.float32), "heading": np.zeros((4, 2), np.float32), "ego": np.zeros((4, 4, 25, 25), np.float32)}})()
    turns = policy.act(view)
    assert turns.shape == (4,) and np.abs(turns).max() <= policy.max_turn


def test_independent_learners_train_one_actor_per_auv_and_resume_identically(tmp_path, capsys):
    """sasf.learners: independent (the ablation's alternative to SASF): one actor, critic and
    replay per AUV, each pretrained on its own AUV's demonstrations and holding its own AUV's
    transitions alone (an env step adds one per scenario to each); a run killed at its checkpoint
    resumes to the same actors; the policy flies AUV i with actor i and refuses another team size
    in one line."""
    from acsla.learning.networks import ShapeError, TeamActor
    from acsla.scenario import load_scenario
    from acsla.task import make_env

    changes = {"teacher": DDPG_TEACHER, "sasf.learners": "independent"}
    whole = ddpg_run(tmp_path / "whole", 40, keep=True, **changes)
    state = load_checkpoint(whole, algorithm="ddpg")
    assert state["team_size"] == 4 and len(state["learners"]) == 4 and "syncs" not in state
    # 40 env steps x 2 scenarios of its own AUV's transitions; 6 demonstration steps x 2 scenarios
    assert [(part["replay"]["_storage"]["_len"], part["demonstrations"]["_storage"]["_len"]) for part in state["learners"]] == [(80, 12)] * 4
    first = [k for k in state["actor"] if k.startswith("actors.0.")][0].removeprefix("actors.0.")
    weights = [state["actor"][f"actors.{i}.{first}"] for i in range(4)]
    assert all(not torch.equal(weights[0], w) for w in weights[1:])  # four networks, not one
    split = ddpg_run(killed_at(tmp_path / "whole", 20, tmp_path / "split"), 40, resume=True, **changes)
    b = load_checkpoint(split)
    for key in state["actor"]:
        assert torch.equal(state["actor"][key], b["actor"][key]), key
    policy = load_policy(whole)
    assert isinstance(policy.actor, TeamActor)
    rng = np.random.default_rng(0)
    obs = {k: rng.random((4, *v), dtype=np.float32) for k, v in {"belief": (25, 25), "position": (25, 25), "cooperation": (16, 16), "heading": (2,), "ego": (4, 25, 25)}.items()}
    turns = policy.act(type("View", (), {"observation": obs})())
    with torch.no_grad():
        each = [float(policy.actor.actors[i](**{k: torch.from_numpy(v[i]) for k, v in obs.items()})) for i in range(4)]
    assert np.allclose(turns, policy.max_turn * np.array(each), atol=1e-6)
    from acsla.config import ConfigError

    with pytest.raises(ConfigError, match=r"^ddpg.warmup: must be at most each independent learner's share of ddpg.buffer \(60 // 4 AUVs = 15\), got 20$"):
        ddpg_run(tmp_path / "small_buffer", 5, **{**changes, "ddpg.buffer": 60})
    policy.reset(make_env(load_scenario("paper", **{"episode.k_max": 20})).task)
    with pytest.raises(ShapeError, match=r"^ACSLA-DDPG: trained as independent learners, one actor per AUV of a team of 4; the scenario has 3 AUVs$"):
        policy.reset(make_env(load_scenario("paper", **{"team.num_auvs": 3, "episode.k_max": 20})).task)
    capsys.readouterr()
    assert main(["evaluate", "--policy", str(whole), "--num-auvs", "4", "3", "--episodes", "1", "--out", str(tmp_path / "eval")]) == 2
    assert capsys.readouterr().err.strip().endswith("trained as independent learners, one actor per AUV of a team of 4; the scenario has 3 AUVs")
    assert not (tmp_path / "eval").exists()


def test_demonstration_rows_are_scenario_major_so_every_nth_is_one_auvs():
    """pretrain gives independent learner i the rows i::N of the team's demonstrations: an env
    step's transitions (and so an n-step window's) list each scenario's AUVs in order."""
    from acsla.learning.sasf import agent_transitions

    b, n = 3, 4
    agent = torch.arange(n, dtype=torch.float32).expand(b, n)
    obs = {"belief": agent[..., None, None].expand(b, n, 2, 2), "position": torch.zeros(b, n, 2, 2), "cooperation": torch.zeros(b, n, 2, 2), "heading": torch.zeros(b, n, 2), "ego": torch.zeros(b, n, 1, 2, 2)}
    td = TensorDict({("agents", "observation", k): v for k, v in obs.items()} | {("next", "agents", "observation", k): v for k, v in obs.items()}
                    | {("agents", "action"): torch.zeros(b, n, 1), ("next", "agents", "reward"): torch.zeros(b, n, 1), ("next", "done"): torch.zeros(b, 1, dtype=torch.bool),
                       ("next", "terminated"): torch.zeros(b, 1, dtype=torch.bool)}, batch_size=(b,))
    window, parts = NStepWindow(2, 0.9), []
    for _ in range(3):  # as demonstrate() collects them: the n-step window's output, then its flush
        ready = window.push(agent_transitions(td, list(range(n))))
        if ready is not None:
            parts.append(ready)
    parts.append(window.flush())
    rows = torch.cat(parts)
    assert len(rows) == 3 * b * n
    for i in range(n):
        assert (rows[i::n].get(("observation", "belief"))[:, 0, 0] == i).all()


def test_delayed_actor_holds_the_pretrained_weights_then_learns_and_resumes_identically(tmp_path):
    """ddpg.actor_delay: through RL step 20 only the critic learns (its updates start at the
    warmup, about step 11), the actor and its optimiser stay as pretraining left them; from step
    21 the actor moves; a run killed at step 20 resumes to the same actor. actor_every: the actor
    learns on every k-th update only. run.keep_policies: each checkpoint's policy is kept."""
    teacher = {**DDPG_TEACHER, "weight_end": None, "weight_steps": 0}
    run = {"run.checkpoint_every": 10, "ddpg.actor_delay": 21, "run.keep_policies": True}
    whole = ddpg_run(tmp_path / "whole", 30, keep=True, teacher=teacher, **run)
    at = {step: load_checkpoint(whole.with_name(f"checkpoint-{step}.pt")) for step in (0, 10, 20, 30)}
    kept = sorted(p.name for p in (tmp_path / "whole" / "policies").iterdir())
    assert kept == [f"step_{step}.pt" for step in (0, 10, 20, 30)], kept
    for step in (0, 30):  # the policy of that checkpoint, and nothing to resume from
        policy = load_checkpoint(tmp_path / "whole" / "policies" / f"step_{step}.pt", algorithm="ddpg")
        assert policy["step"] == step and "replay" not in policy and "actor_optimizer" not in policy
        assert all(torch.equal(policy["actor"][k], at[step]["actor"][k]) for k in at[step]["actor"])
    assert isinstance(load_policy(tmp_path / "whole" / "policies" / "step_0.pt"), type(load_policy(whole)))
    assert at[20]["updates"] > at[10]["updates"]  # the critic updates during the delay
    critic = [k for k in at[0]["loss"] if k.startswith("value_network_params")]
    assert any(not torch.equal(at[0]["loss"][k], at[20]["loss"][k]) for k in critic)
    for step in (10, 20):
        for key in at[0]["actor"]:
            assert torch.equal(at[0]["actor"][key], at[step]["actor"][key]), (step, key)
        assert at[step]["actor_optimizer"]["state"].keys() == at[0]["actor_optimizer"]["state"].keys()
        assert all(torch.equal(a["exp_avg"], b["exp_avg"]) for a, b in zip(at[0]["actor_optimizer"]["state"].values(), at[step]["actor_optimizer"]["state"].values()))
    assert any(not torch.equal(at[20]["actor"][k], at[30]["actor"][k]) for k in at[20]["actor"])
    split = ddpg_run(killed_at(tmp_path / "whole", 20, tmp_path / "split"), 30, resume=True, teacher=teacher, **run)
    b = load_checkpoint(split)
    for key in at[30]["actor"]:
        assert torch.equal(at[30]["actor"][key], b["actor"][key]), key
    from acsla.learning.config import DDPGSettings

    every = DDPGSettings(actor_delay=5, actor_every=3)
    assert [every.actor_learns(step, u) for step, u in [(4, 0), (5, 0), (5, 1), (5, 2), (6, 3)]] == [False, True, False, False, True]


def test_critic_probe_picks_the_critics_best_turn_near_the_actors(tmp_path):
    """train/critic_probe.py on a tiny run's checkpoint: the critic loads from the training state,
    its pick is within the candidates' width of the actor's turn and scores at least every
    candidate (the actor's own turn among them), an episode flies with it, and returns discount to the end."""
    import runpy

    from acsla import paths
    from acsla.task import make_env

    probe = runpy.run_path(str(paths.TRAIN / "critic_probe.py"))
    actor, critic, state = probe["networks"](ddpg_run(tmp_path, 20))
    env = make_env("paper", **{"episode.k_max": 20})
    env.task.reseed(0)
    obs = probe["observations"](env.reset().observation)
    offsets = torch.linspace(-0.15, 0.15, 7)
    picked = probe["critic_turns"](actor, critic, obs, offsets)
    with torch.no_grad():
        own = actor(**obs)[:, 0]
        assert ((picked - own).abs() <= 0.15 + 1e-6).all()
        best = critic(**obs, action=picked[:, None])
        for offset in offsets:  # the actor's own turn among them
            assert (best >= critic(**obs, action=(own + offset).clamp(-1, 1)[:, None]) - 1e-6).all()
    steps, accuracy, seen, rewards = probe["episode"](env, actor, float(state["max_turn"]), 0, critic, offsets)
    assert steps <= 20 and len(seen) == len(rewards) and rewards.shape[1] == 4
    assert np.allclose(probe["returns"](np.ones((3, 2)), 0.5), [[1.75, 1.75], [1.5, 1.5], [1.0, 1.0]])


def test_demo_main_job_trains_evaluates_and_renders(tmp_path, capsys):
    """The README's main job end to end, shrunk: 60-step episodes (the demo's other scenario
    changes kept), 30 training steps and a replay of 500 (the demo's 40,000 make a 1.3 GB checkpoint)."""
    import json

    from acsla import paths
    from acsla.config import read_yaml

    scenario = {**read_yaml(paths.ROOT / "train" / "demo.yaml", what="config")["env"]["overrides"], "episode.k_max": 60}
    out = tmp_path / "demo"
    code = main(["demo", "--out", str(out), "--episodes", "1", "--video-steps", "2", "--workers", "1", "--no-progress", f"env.overrides={json.dumps(scenario)}",
                 "run.total_steps=30", "dqn.warmup=64", "dqn.buffer=500", "run.eval_every=1000", "run.checkpoint_every=30", "teacher.steps=4", "teacher.pretrain_updates=4", "run.eval_episodes=1"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "| targets | ACSLA-DQN | random | lawnmower | coverage | greedy |" in printed
    for name in ("train/checkpoint.pt", "eval/table1.md", "eval/entropy.png", "eval/final_map.png", "trained_team.mp4"):
        assert (out / name).stat().st_size > 0


@pytest.mark.parametrize("option, value, message", [
    ("--workers", "0", "--workers: must be >= 1, got 0"),
    ("--episodes", "0", "--episodes: must be >= 1, got 0"),
    ("--targets", "3 3", "--targets: listed more than once: 3"),
    ("--targets", "700", "targets.count: more targets (700) than cells (625)"),
])
def test_demo_refuses_bad_evaluation_options_before_it_trains(tmp_path, capsys, option, value, message):
    """The evaluation's options were first used after the training (minutes in), as a traceback
    from the process pool (--workers 0) or a ConfigError then."""
    out = tmp_path / "demo"
    tiny = ["run.total_steps=2", "dqn.warmup=64", "dqn.buffer=500", "run.eval_every=1000", "teacher.steps=1", "teacher.pretrain_updates=1", "env.num_envs=1", "env.processes=1",
            'env.overrides={"episode.k_max": 3}', "--video-steps", "1", "--no-progress"]
    assert main(["demo", "--out", str(out), *tiny, option, *value.split()]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"acsla: error: {message}") and "\n" not in err
    assert not (out / "train").exists()


def test_ddpg_pretraining_clones_the_teachers_turns(tmp_path):
    """DDPG from demonstrations: pretraining on the greedy planner's turns (small scenario)
    narrows the actor's mean gap to them by 15% at least. Measured: 16.2° before, 11.8° after
    150 updates (8.6° after 400); seed 3: 17.3° before, 12.0° after (0.69 of it) with AVX2 kernels
    and with ATEN_CPU_CAPABILITY=default."""
    ddpg_run(tmp_path, 1, env={"scenario": "small", "overrides": {}}, teacher={"policy": "greedy", "steps": 40, "pretrain_updates": 150, "lr": 3e-3})

    def scalar(name):
        return np.loadtxt(tmp_path / "ddpg" / "scalars" / "teacher" / f"{name}.csv", delimiter=",", ndmin=2)[0, 1]

    before, after = scalar("cloning_error_before"), scalar("cloning_error")
    assert after < 0.85 * before, (before, after)


def test_train_cli_takes_overrides_after_options(tmp_path, capsys):
    from acsla import paths

    code = main(["train", "dqn", "--config", str(paths.ROOT / "train" / "dqn.yaml"), f"run.out={tmp_path}", "run.total_steps=2",
                 "--no-progress", "dqn.warmup=40", "env.num_envs=1", "net.hidden=16", "net.map_channels=[4]", "net.coop_channels=[4]", f"dqn.buffer={REPLAY}"])
    assert code == 0 and (tmp_path / "checkpoint.pt").exists()
    assert main(["train", "dqn", "notanassignment", "--no-progress"]) == 2
    with pytest.raises(SystemExit):  # argparse's own usage error
        main(["train", "dqn", "--no-progress", "--bogus"])
    assert main(["train", "dqn", f"run.out={tmp_path}", "dqn.lr=-1", "--no-progress"]) == 2
    assert "dqn.lr: must be > 0" in capsys.readouterr().err


@pytest.mark.parametrize("changes, message", [
    ({"sasf.train_on": "all"}, "sasf.train_on: must be one of learner, team"),
    ({"net.ego_channels": [8, 0]}, "net.ego_channels: conv widths must be positive"),
    ({"dqn.n_step": 0}, "dqn.n_step: must be > 0"),
    ({"run.torch_threads": 0}, "run.torch_threads: must be > 0"),
    ({"env.processes": 0}, "env.processes: must be between 1 and num_envs (4)"),
    ({"env.processes": 5}, "env.processes: must be between 1 and num_envs (4)"),
    ({"teacher.policy": "expert"}, "teacher.policy: must be empty or one of random, lawnmower, coverage, greedy"),
    ({"teacher.policy": "greedy"}, "teacher.steps: must be >= 1 when a teacher policy is set"),
    ({"teacher.margin": -1.0}, "teacher.margin: must be >= 0"),
    ({"teacher.loss": "hinge"}, "teacher.loss: must be one of margin, cross_entropy"),
    ({"teacher.lr": 0.0}, "teacher.lr: must be > 0"),
    ({"teacher.dagger": True}, "teacher.dagger: needs a teacher policy (teacher.policy)"),
    ({"teacher.weight_end": -0.5, "teacher.weight_steps": 10}, "teacher.weight_end: must be >= 0"),
    ({"teacher.weight_end": 0.5}, "teacher.weight_steps: must be >= 1 when weight_end is set"),
    ({"env.threads": 2}, "env.threads: no longer a setting: use env.processes"),
    ({"threads": 2}, "env.threads: no longer a setting: use env.processes"),  # by its name alone, as key=value takes any unique field
    ({"nosuch": 2}, "nosuch: unknown override (not a field of the config)"),
    ({"sasf.learners": "each"}, "sasf.learners: must be one of shared, independent"),
    ({"sasf.learners": "independent"}, "sasf.learners: independent learners are implemented for DDPG"),
])
def test_bad_training_config_gives_one_line(changes, message):
    from acsla import paths
    from acsla.config import ConfigError
    from acsla.learning.config import load_config

    with pytest.raises(ConfigError) as err:
        load_config(DQNConfig, paths.ROOT / "train" / "dqn.yaml", changes)
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


def test_bad_ddpg_settings_give_one_line():
    from acsla import paths
    from acsla.config import ConfigError
    from acsla.learning.config import DDPGConfig, load_config

    with pytest.raises(ConfigError, match=r"^ddpg.saturation_penalty: must be >= 0"):
        load_config(DDPGConfig, paths.ROOT / "train" / "ddpg.yaml", {"ddpg.saturation_penalty": -0.1})
    with pytest.raises(ConfigError, match=r"^ddpg.actor_delay: must be >= 0"):
        load_config(DDPGConfig, paths.ROOT / "train" / "ddpg.yaml", {"ddpg.actor_delay": -1})
    with pytest.raises(ConfigError, match=r"^ddpg.actor_every: must be > 0"):
        load_config(DDPGConfig, paths.ROOT / "train" / "ddpg.yaml", {"ddpg.actor_every": 0})


def small_search(policy, scenario, steps: int) -> dict[str, float]:
    """Team-map entropy after 50 steps, its mean over the `steps`-step episodes (an episode that
    ends early holds its last value) and at their end, and accuracy, each the mean over 8 unseen
    episodes."""
    from acsla.evaluate import play
    from acsla.task import make_env

    env = make_env(scenario, **{"episode.k_max": steps})
    rows, entropy, mean = [], [], []
    for seed in range(500, 508):
        rows.append(play(env, policy(seed), seed))
        curve = env.task.metrics.entropy
        entropy.append(curve[min(50, len(curve) - 1)])
        mean.append(np.mean(list(curve) + [curve[-1]] * (steps + 1 - len(curve))))
    return {"entropy_50": float(np.mean(entropy)), "mean_entropy": float(np.mean(mean)), **{k: float(np.mean([r[k] for r in rows])) for k in ("final_entropy", "accuracy")}}


# Short training that must search better than random (train/small.yaml): 50 steps x 2 scenarios of
# the greedy planner's demonstrations, 300 pretraining updates, then 100 RL steps (a replay of 500:
# the 400 transitions train the networks small.yaml's 5,000 trained, to the bit, in a smaller checkpoint).
BEATS_RANDOM = {"run.total_steps": 100, "run.checkpoint_every": 100, "run.eval_baselines": [], "dqn.epsilon_start": 0.1, "dqn.epsilon_end": 0.05, "dqn.epsilon_steps": 50,
                "teacher.policy": "greedy", "teacher.steps": 50, "teacher.pretrain_updates": 300, "teacher.loss": "cross_entropy", "teacher.batch": 16, "dqn.buffer": REPLAY}


def test_short_seeded_training_beats_random_search(tmp_path):
    """Half a minute of DQN from demonstrations (BEATS_RANDOM) searches better than random search
    on the same 8 unseen 100-step episodes. Seeded training is not bit-identical across CPUs (and
    kernels, and thread counts), so the bounds come from the spread over seeds and kernels,
    measured as ratios to random's 17.98 / 26.19 / 5.30 nats (entropy after 50 steps / mean over
    the episode / at the end): seeds 0, 1, 2 with AVX2 kernels 0.57 / 0.69 / 0.70, 0.44 / 0.59 /
    0.33, 0.50 / 0.64 / 0.43; seed 0 with ATEN_CPU_CAPABILITY=default 0.51 / 0.64 / 0.65, on 2
    threads 0.48 / 0.69 / 0.80; accuracy 1.0 throughout (reference physics). With the fast physics
    and ATEN_CPU_CAPABILITY=default: 0.44 after 50 steps, 0.33 at the end, accuracy 0.958 (one wrong cell in the 8
    episodes). The first two bounds are 4+ standard deviations above the mean ratio; the final
    entropy, the noisiest, must only beat random's; accuracy may be one declaration (of 24) worse.
    RL from scratch is not tested this way: 600 steps of it (what this test ran before, ~90 s)
    ended 0.7 to 8.8 nats from seed to seed and CPU to CPU, from far better than random to worse."""
    from acsla import paths
    from acsla.learning.config import load_config
    from acsla.policies import make_policy

    cfg = load_config(DQNConfig, paths.ROOT / "train" / "small.yaml", {"run.out": str(tmp_path), **BEATS_RANDOM})
    policy = load_policy(train(cfg))
    learned = small_search(lambda seed: policy, cfg.env.scenario, 100)
    random = small_search(lambda seed: make_policy("random", np.random.default_rng(seed)), cfg.env.scenario, 100)
    figures = {"learned": learned, "random": random}
    assert learned["entropy_50"] <= 0.75 * random["entropy_50"], figures
    assert learned["mean_entropy"] <= 0.8 * random["mean_entropy"], figures
    assert learned["final_entropy"] <= random["final_entropy"], figures
    assert learned["accuracy"] >= random["accuracy"] - 1 / 24 - 1e-9, figures


def test_best_policy_keeps_the_fastest_accurate_evaluation(tmp_path, twenty_steps):
    from acsla.learning.common import BestPolicy
    from acsla.learning.config import RunSettings

    state = load_checkpoint(twenty_steps / "checkpoint.pt")  # a real policy to keep
    policy = {k: state[k] for k in ("algorithm", "config", "updates", "qnet", "turns", "map_shape", "coop_shape", "ego_shape")}
    best = BestPolicy(RunSettings(out=str(tmp_path / "b"), best_min_accuracy=0.99))
    offers = [(200.0, 1.0, True), (150.0, 0.9, False), (180.0, 1.0, True), (190.0, 1.0, False), (180.0, 1.0, False)]
    for step, (time, accuracy, kept) in enumerate(offers, start=1):
        assert best.offer({"learned/search_time": time, "learned/accuracy": accuracy}, {**policy, "step": step}) is kept
    assert (best.search_time, best.step) == (180.0, 3)
    kept = load_checkpoint(tmp_path / "b" / "best.pt")
    assert kept["step"] == 3 and kept["eval_search_time"] == 180.0 and "optimizer" not in kept and "replay" not in kept
    assert load_policy(tmp_path / "b" / "best.pt").name == "ACSLA-DQN"
    again = BestPolicy(RunSettings(out=str(tmp_path / "b")))
    again.load_state_dict(best.state_dict())  # a resumed run remembers what it must beat
    assert not again.offer({"learned/search_time": 185.0, "learned/accuracy": 1.0}, {**policy, "step": 9})
    with pytest.raises(ValueError, match="run.best_min_accuracy"):
        config(tmp_path, **{"run.best_min_accuracy": 1.5})


def test_periodic_evaluation_measures_the_baselines_once(tmp_path, monkeypatch):
    """The run's evaluations write best.pt, log the comparison, and run the baselines only once."""
    import acsla.policies

    calls = []
    real = acsla.policies.make_policy
    monkeypatch.setattr(acsla.policies, "make_policy", lambda name, rng: calls.append(name) or real(name, rng))
    cfg = config(tmp_path, **{"run.total_steps": 40, "run.eval_every": 20, "run.eval_baselines": ["lawnmower"], "run.best_min_accuracy": 0.0, "env.overrides": {"episode.k_max": 8}})
    state = load_checkpoint(train(cfg))
    assert calls == ["lawnmower"]  # one episode (eval_episodes 1) at the first evaluation, none at the second
    assert 0 < state["best_step"] <= 40 and (tmp_path / "best.pt").exists()
    logged = (tmp_path / "dqn" / "scalars" / "eval" / "lawnmower" / "search_time.csv").read_text().splitlines()
    assert len(logged) == 2 and logged[0].split(",")[1] == logged[1].split(",")[1]


def test_target_network_resets_every_c_updates():
    """dqn.target_update = C: the target equals the live network right after updates C, 2C, ...
    and only then (on every torchrl version: the schedule is acsla's own)."""
    from acsla.learning.config import DQNSettings
    from acsla.learning.dqn import make_loss

    qnet = DuelingQNet(InputShapes((25, 25), (16, 16), (3, 9, 9)), 7, NetConfig((4,), (4,), 16))
    loss, target = make_loss(qnet, 7, DQNSettings(target_update=3))

    def same() -> bool:
        live, held = loss.value_network_params.flatten_keys(), loss.target_value_network_params.flatten_keys()
        return all(torch.equal(live[k], held[k]) for k in live.keys())

    assert same()  # the target starts as a copy
    copies = []
    for _ in range(7):
        with torch.no_grad():
            for p in qnet.parameters():
                p.add_(0.01)
        target.step()
        copies.append(same())
    assert copies == [False, False, True, False, False, True, False]


def test_training_curves_draw_a_run_with_best_search_time_beside_the_baselines(tmp_path):
    """A run's eval/ folder holds best_search_time.csv next to the policies' folders; the plot
    draws the learned curve and one level per baseline from it."""
    from acsla.plots import training_curves

    scalars = tmp_path / "dqn" / "scalars"
    for name, rows in {"eval/learned/search_time": "0,200\n1000,180\n", "eval/lawnmower/search_time": "0,140\n", "eval/best_search_time": "0,200\n1000,180\n",
                       "team_entropy": "50,300\n100,250\n", "reward/uncertainty": "50,0.1\n100,0.05\n"}.items():
        (scalars / name).parent.mkdir(parents=True, exist_ok=True)
        (scalars / f"{name}.csv").write_text(rows)
    out = tmp_path / "curves.png"
    training_curves({"run": scalars}, out)
    assert out.stat().st_size > 10_000


def test_resuming_a_run_without_demonstrations_under_a_teacher_config_gives_one_line(tmp_path, twenty_steps):
    shutil.copytree(twenty_steps, tmp_path, dirs_exist_ok=True)
    with pytest.raises(CheckpointError, match=r"^checkpoint \S+: trained under another config \(teacher\.batch, teacher\.dagger, teacher\.policy, teacher\.pretrain_updates and 3 more differ\)"):
        train(config(tmp_path, **{"run.total_steps": 40, **TEACHER}), resume=True)


@pytest.mark.parametrize("changes, differ", [
    ({"net.hidden": 16}, "net.hidden"),  # was a tensordict traceback: the saved weights do not fit
    ({"env.overrides": {"episode.k_max": 20, "fusion.mode": "exact_once"}}, "env.overrides.fusion.mode"),  # was silently continued on another scenario
    ({"seed": 4, "dqn.lr": 1e-3}, "dqn.lr, seed"),
])
def test_resuming_under_a_config_that_trains_otherwise_gives_one_line(tmp_path, twenty_steps, changes, differ):
    """--resume continues the run on file or nothing: a config that trains otherwise is refused,
    naming its fields (what a run may change when it resumes, run.*, collector.* and env.processes,
    is exercised by the resume tests above and across backends)."""
    shutil.copytree(twenty_steps, tmp_path, dirs_exist_ok=True)
    with pytest.raises(CheckpointError, match=rf"^checkpoint \S+: trained under another config \({re.escape(differ)} differ\); resume with the run's own config"):
        train(config(tmp_path, **{"run.total_steps": 40, **changes}), resume=True)


@pytest.mark.parametrize("name", sorted(p.name for p in paths.TRAIN.glob("d*.yaml")))
def test_every_shipped_training_config_and_its_scenarios_load(name):
    """Each train/dqn*.yaml and ddpg*.yaml is a valid config, and its scenario with its overrides
    and each of its variants (env.variants) is a valid scenario: a broken shipped recipe fails here,
    not after its demonstrations."""
    from acsla.learning.config import DDPGConfig, DQNConfig, load_config
    from acsla.scenario import load_scenario

    cfg = load_config(DDPGConfig if name.startswith("ddpg") else DQNConfig, paths.TRAIN / name)
    for extra in cfg.env.variants or [{}]:
        load_scenario(cfg.env.scenario, {**cfg.env.overrides, **extra})
