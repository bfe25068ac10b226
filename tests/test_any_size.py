"""Trained policies on other region and team sizes: pooled networks, the identity on the training
shapes (the shipped weights give the same outputs), the one-line refusal, and version-1 files."""
import numpy as np
import pytest
import torch
from torch import nn

from acsla import paths
from acsla.cli import main
from acsla.learning.checkpoint import VERSION, CheckpointError, export_policy, load_checkpoint, save_checkpoint
from acsla.learning.common import load_policy
from acsla.learning.networks import OBS_KEYS, Actor, DuelingQNet, FixedSize, InputShapes, NetConfig, ShapeError
from acsla.task import make_env

SHIPPED = {name: paths.ROOT / "docs" / "models" / f"{name}.pt" for name in ("acsla_ddpg_teacher", "acsla_dqn_dagger")}
TRAINED = InputShapes((25, 25), (16, 16), (4, 25, 25))


def observations(lead: tuple[int, ...], map_shape, coop_shape, ego_size: int, seed: int = 0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return {
        "belief": torch.rand(*lead, *map_shape, generator=g), "position": torch.rand(*lead, *map_shape, generator=g),
        "cooperation": torch.rand(*lead, *coop_shape, generator=g), "heading": torch.rand(*lead, 2, generator=g),
        "ego": torch.rand(*lead, 4, ego_size, ego_size, generator=g),
    }


def flown(policy, **overrides):
    """The paper scenario (with `overrides`) after 8 steps of the policy: a map with decided cells
    and teammates on the cooperation map, not just the prior. Returns the env and the last step."""
    env = make_env("paper", seed=1, **{"fusion.mode": "exact_once", **overrides})
    step = env.reset()
    policy.reset(env.task)
    for _ in range(8):
        step = env.step(policy.act(env.task.view(step.observation)))
    return env, step


def tensors(observation) -> dict[str, torch.Tensor]:
    return {k: torch.from_numpy(np.asarray(observation[k])) for k in OBS_KEYS}


def test_a_network_built_on_one_region_acts_on_others():
    cfg = NetConfig((4, 8, 8), (4,), 16, ego_channels=(4, 8))
    qnet, actor = DuelingQNet(TRAINED, 7, cfg), Actor(TRAINED, cfg)
    for map_shape, coop, ego in (((25, 25), (16, 16), 25), ((60, 60), (16, 16), 25), ((12, 40), (10, 10), 9), ((3, 3), (2, 2), 1)):
        obs = observations((2, 5), map_shape, coop, ego)
        q, a = qnet(**obs), actor(**obs)
        assert q.shape == (2, 5, 7) and a.shape == (2, 5, 1) and torch.isfinite(q).all() and torch.isfinite(a).all()
    with pytest.raises(ShapeError, match="4-channel egocentric view, the scenario gives 3 channels"):
        qnet.encoder.check(InputShapes((40, 40), (16, 16), (3, 25, 25)))
    fixed = DuelingQNet(TRAINED, 7, NetConfig((4, 8), (4,), 16, pool="none"))
    fixed(**observations((3,), (25, 25), (16, 16), 25))
    with pytest.raises(ShapeError, match=r"built for a 25 x 25-cell map .* gives a 30 x 30-cell map$"):
        fixed(**observations((3,), (30, 30), (16, 16), 25))


def test_pooled_features_keep_their_meaning():
    """Average pooling of a map at twice the training resolution gives the features' 2 x 2 means;
    max pooling their maxima; on the training size both pass the tensor through."""
    x = torch.rand(2, 3, 14, 14)
    assert torch.allclose(FixedSize((7, 7), "average")(x), x.reshape(2, 3, 7, 2, 7, 2).mean(dim=(3, 5)))
    assert torch.equal(FixedSize((7, 7), "max")(x), x.reshape(2, 3, 7, 2, 7, 2).amax(dim=(3, 5)))
    y = torch.rand(2, 3, 7, 7)
    assert FixedSize((7, 7), "average")(y) is y and FixedSize((7, 7), "max")(y) is y


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_policies_are_unchanged_on_the_training_shapes(name):
    """The pre-pooling network (conv stacks flattened straight into the linear layer) and the
    pooled one give the same bits with the shipped weights; so does average pooling forced to run."""
    policy = load_policy(SHIPPED[name])
    net = policy.qnet if hasattr(policy, "qnet") else policy.actor
    obs = tensors(flown(policy)[1].observation)
    enc = net.encoder
    assert enc.shapes == TRAINED and obs["belief"].shape[-2:] == (25, 25)

    def unpooled(branch: nn.Sequential, x: torch.Tensor) -> torch.Tensor:
        assert isinstance(branch[-2], FixedSize)
        return branch[:-2](x).flatten(1)

    def forced(branch: nn.Sequential, x: torch.Tensor) -> torch.Tensor:
        conv = branch[:-2](x)
        return nn.functional.adaptive_avg_pool2d(conv, conv.shape[-2:]).flatten(1)

    with torch.no_grad():
        maps = torch.stack([obs["belief"], obs["position"]], dim=-1).permute(0, 3, 1, 2)
        ego = obs["ego"].contiguous(memory_format=torch.channels_last)
        for features in (unpooled, forced):
            parts = [features(enc.map_branch, maps), features(enc.coop_branch, obs["cooperation"][:, None]), obs["heading"], features(enc.ego_branch, ego)]
            reference = enc.fuse(torch.cat(parts, dim=-1))
            assert torch.equal(enc(**obs), reference), features.__name__


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_policies_fly_another_region_and_team_size(name):
    policy = load_policy(SHIPPED[name])
    env, step = flown(policy, **{"region.size": [40.0, 40.0], "region.cells": [40, 40], "num_auvs": 7, "team.start.centre": [8.0, 8.0]})
    assert step.observation["belief"].shape == (7, 40, 40)
    turns = policy.act(env.task.view(step.observation))
    assert turns.shape == (7,) and np.all(np.abs(turns) <= np.radians(30.0) + 1e-6)


def test_a_policy_that_cannot_apply_is_refused_in_one_line(tmp_path, capsys):
    state = load_checkpoint(SHIPPED["acsla_dqn_dagger"])
    state["config"]["net"]["pool"] = "none"
    fixed = tmp_path / "fixed.pt"
    save_checkpoint(fixed, {k: v for k, v in state.items() if k not in ("format", "version")})
    cases = [
        (fixed, ["--set", "region.size=[30, 30]", "--set", "region.cells=[30, 30]"], ["built for a 25 x 25-cell map", "gives a 30 x 30-cell map"]),
        (fixed, ["--set", "region.cells=[25, 25]", "--set", "communication_radius=6"], ["built for a 16 x 16-cell cooperation map", "gives a 12 x 12-cell cooperation map"]),
        (SHIPPED["acsla_dqn_dagger"], ["--set", "team.max_turn_deg=20", "--set", "team.boundary_margin=3.5"], ["30.0°", "20.0°"]),
        (SHIPPED["acsla_ddpg_teacher"], ["--set", "team.max_turn_deg=20", "--set", "team.boundary_margin=3.5"], ["30.0°", "20.0°"]),
    ]
    for checkpoint, options, named in cases:
        for command in (["evaluate", "--out", str(tmp_path / "ev")], ["render", "--out", str(tmp_path / "v.mp4")]):
            assert main([*command, "--policy", str(checkpoint), *options, "--no-progress"]) == 2
            err = capsys.readouterr().err.strip()
            assert "\n" not in err and err.startswith("acsla: error: --policy: ") and str(checkpoint) in err, err
            assert all(n in err for n in named), err
    assert not (tmp_path / "ev").exists() and not (tmp_path / "v.mp4").exists()
    # with pooling (the shipped file) the 30 x 30 region passes the policy check: the command
    # stops at the next one (--episodes 0), before any episode runs
    assert main(["evaluate", "--policy", str(SHIPPED["acsla_dqn_dagger"]), *cases[0][1], "--episodes", "0", "--out", str(tmp_path / "ev")]) == 2
    assert capsys.readouterr().err.strip() == "acsla: error: --episodes: must be >= 1"


def test_version_1_checkpoints_load_as_pooled_networks(tmp_path):
    """A file written before pooling (version 1, no net.pool) loads with `pool: average` and the
    same weights; exporting it writes the current version; an unknown version is refused."""
    shipped = load_checkpoint(SHIPPED["acsla_ddpg_teacher"])
    assert shipped["version"] == VERSION == 2 and shipped["config"]["net"]["pool"] == "average"
    old = {**shipped, "version": 1, "config": {**shipped["config"], "net": {k: v for k, v in shipped["config"]["net"].items() if k != "pool"}}}
    torch.save(old, tmp_path / "v1.pt")
    upgraded = load_checkpoint(tmp_path / "v1.pt")
    assert upgraded["version"] == 2 and upgraded["config"]["net"]["pool"] == "average"
    policy, reference = load_policy(tmp_path / "v1.pt"), load_policy(SHIPPED["acsla_ddpg_teacher"])
    obs = observations((3,), (30, 30), (16, 16), 25)
    with torch.no_grad():
        assert torch.equal(policy.actor(**obs), reference.actor(**obs))
    export_policy(tmp_path / "v1.pt", tmp_path / "v2.pt")
    assert torch.load(tmp_path / "v2.pt", weights_only=True)["version"] == 2
    torch.save({**old, "version": 3}, tmp_path / "v3.pt")
    with pytest.raises(CheckpointError, match="format version 3, this acsla reads 1, 2"):
        load_checkpoint(tmp_path / "v3.pt")
    bad = {**shipped, "config": {**shipped["config"], "net": {**shipped["config"]["net"], "pool": "median"}}}
    save_checkpoint(tmp_path / "bad.pt", {k: v for k, v in bad.items() if k not in ("format", "version")})
    with pytest.raises(CheckpointError, match=r"net.pool: must be one of average, max, none, got 'median'"):
        load_policy(tmp_path / "bad.pt")
    assert main(["train", "dqn", "net.pool=median", f"run.out={tmp_path / 'run'}", "--no-progress"]) == 2



def test_a_padded_map_reads_as_the_corner_of_a_trained_region():
    """net.smaller_map pad: a smaller map gives exactly the outputs of the same weights on the map
    zero-filled to the trained shape (belief 0 = known empty, position 0 = no AUV); on the trained
    and on larger shapes the padded network is the stretched one, bit for bit."""
    torch.manual_seed(0)
    stretch = Actor(TRAINED, NetConfig((4, 8, 8), (4,), 16, ego_channels=(4, 8)))
    pad = Actor(TRAINED, NetConfig((4, 8, 8), (4,), 16, ego_channels=(4, 8), smaller_map="pad"))
    pad.load_state_dict(stretch.state_dict())
    with torch.no_grad():
        for shape in ((25, 25), (40, 40), (25, 60)):
            obs = observations((3,), shape, (16, 16), 25)
            assert torch.equal(pad(**obs), stretch(**obs)), shape
        for shape in ((20, 20), (12, 25), (20, 40)):  # (20, 40): padded rows, pooled columns
            obs = observations((2, 3), shape, (16, 16), 25)
            h, w = max(shape[0], 25), max(shape[1], 25)
            filled = {**obs, **{k: torch.zeros(2, 3, h, w) for k in ("belief", "position")}}
            for k in ("belief", "position"):
                filled[k][..., : shape[0], : shape[1]] = obs[k]
            assert torch.equal(pad(**obs), stretch(**filled)), shape
            assert not torch.equal(pad(**obs), stretch(**obs)), shape


def test_export_sets_how_a_policy_reads_smaller_regions(tmp_path, capsys):
    """`acsla export --smaller-map pad` keeps the weights and the 25 m outputs, changes the 20 m
    ones to the padded reading; a bad value or pad on a fixed-shape network is refused in one line."""
    source = SHIPPED["acsla_ddpg_teacher"]
    assert main(["export", str(source), str(tmp_path / "pad.pt"), "--smaller-map", "pad"]) == 0
    assert "reading smaller regions by pad" in capsys.readouterr().out
    state, original = load_checkpoint(tmp_path / "pad.pt"), load_checkpoint(source)
    assert state["config"]["net"]["smaller_map"] == "pad" and "smaller_map" not in original["config"]["net"]
    assert all(torch.equal(state["actor"][k], v) for k, v in original["actor"].items())
    padded, stretched = load_policy(tmp_path / "pad.pt"), load_policy(source)
    assert padded.actor.encoder.pad and not stretched.actor.encoder.pad
    with torch.no_grad():
        trained = observations((3,), (25, 25), (16, 16), 25)
        assert torch.equal(padded.actor(**trained), stretched.actor(**trained))
        small = observations((3,), (20, 20), (16, 16), 25)
        assert not torch.equal(padded.actor(**small), stretched.actor(**small))
    with pytest.raises(SystemExit) as exit_:
        main(["export", str(source), str(tmp_path / "x.pt"), "--smaller-map", "crop"])
    assert exit_.value.code == 2 and "invalid choice: 'crop'" in capsys.readouterr().err
    fixed = {**original, "config": {**original["config"], "net": {**original["config"]["net"], "pool": "none"}}}
    save_checkpoint(tmp_path / "fixed.pt", {k: v for k, v in fixed.items() if k not in ("format", "version")})
    assert main(["export", str(tmp_path / "fixed.pt"), str(tmp_path / "y.pt"), "--smaller-map", "pad"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "net.smaller_map: pad needs a pooling network" in err, err
    assert not (tmp_path / "x.pt").exists() and not (tmp_path / "y.pt").exists()
    assert main(["train", "dqn", "net.smaller_map=crop", f"run.out={tmp_path / 'run'}", "--no-progress"]) == 2
    assert "net.smaller_map: must be one of stretch, pad, got 'crop'" in capsys.readouterr().err
