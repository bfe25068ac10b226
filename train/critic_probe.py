"""Is a DDPG critic one to follow? Two checks of critics against one actor, on the same episodes
(docs/learning.md, "A critic trained first"):

  * turns: each AUV's turn is the critic's argmax over `--candidates` turns evenly spaced within
    ±`--width` θ_max of the actor's own (clipped to ±θ_max), and the team's search time is paired
    with the actor's alone on the same seeds. A critic whose action-dependence is right near the
    actor's turns finds them faster; this is the direction the actor's gradient would follow.
  * values: over every AUV-step of the actor's own episodes, the Spearman correlation of Q(s, π(s))
    with the discounted return (the critic's γ) that AUV then collected. This scores the critic's
    state values, not its action-dependence.

    python train/critic_probe.py --actor RUN/best.pt --critics net-0.pt net-1500.pt --episodes 16 [--targets 3]

`--actor`: any DDPG checkpoint or exported policy; `--critics`: checkpoints that hold the training
state (`loss`: train/ddpg.py's checkpoint.pt, or a copy of its networks). The scenario is the one
the actor's checkpoint trained on (its env.overrides), with `--targets` targets; episode e uses seed
e, as in `acsla evaluate`.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch
from scipy.stats import spearmanr

from acsla.config import build
from acsla.learning.checkpoint import load_checkpoint
from acsla.learning.config import NetSettings
from acsla.learning.ddpg import make_actor_critic
from acsla.learning.networks import OBS_KEYS, Actor, Critic, InputShapes
from acsla.task import make_env

VALUE_PREFIX = "value_network_params.module."  # the critic's entries in DDPGLoss's state


def networks(path: str | Path) -> tuple[Actor, Critic | None, dict]:
    """The checkpoint's actor, its critic (None if it holds no training state) and its state."""
    state = load_checkpoint(path, algorithm="ddpg")
    if "team_size" in state:
        raise SystemExit(f"{path}: trained as independent learners (one actor and critic per AUV); the probe reads one shared actor and critic")
    actor, critic = make_actor_critic(InputShapes.from_dict(state), build(NetSettings, state["config"]["net"], "net"))
    actor.load_state_dict(state["actor"])
    if "loss" not in state:
        return actor.eval(), None, state
    critic.load_state_dict({k[len(VALUE_PREFIX):]: v for k, v in state["loss"].items() if k.startswith(VALUE_PREFIX)})
    return actor.eval(), critic.eval(), state


def observations(observation: dict) -> dict[str, torch.Tensor]:
    return {k: torch.from_numpy(np.asarray(observation[k])) for k in OBS_KEYS}


@torch.no_grad()
def critic_turns(actor: Actor, critic: Critic, obs: dict[str, torch.Tensor], offsets: torch.Tensor) -> torch.Tensor:
    """Each AUV's [-1, 1] action: the critic's best of the actor's action plus `offsets`."""
    own = actor(**obs)  # (N, 1)
    candidates = (own + offsets[None, :]).clamp(-1.0, 1.0)  # (N, K)
    n, k = candidates.shape
    repeated = {key: v.repeat_interleave(k, dim=0) for key, v in obs.items()}
    q = critic(**repeated, action=candidates.reshape(n * k, 1)).reshape(n, k)
    return candidates[torch.arange(n), q.argmax(dim=1)]


@torch.no_grad()
def episode(env, actor: Actor, max_turn: float, seed: int, critic: Critic | None = None, offsets: torch.Tensor | None = None) -> tuple[int, float, list, np.ndarray]:
    """One episode with the actor's turns, or the critic's pick near them: (search time, accuracy,
    the observations seen, the (steps, N) rewards)."""
    task = env.task
    task.reseed(seed)
    step = env.reset()
    seen, rewards = [], []
    while not step.last():
        obs = observations(step.observation)
        seen.append(obs)
        action = actor(**obs)[:, 0] if critic is None else critic_turns(actor, critic, obs, offsets)
        step = env.step(max_turn * action.numpy())
        rewards.append(np.asarray(step.reward, dtype=float))
    summary = task.episode_summary()
    return int(summary["search_time"]), float(summary["accuracy"]), seen, np.array(rewards)


def returns(rewards: np.ndarray, gamma: float) -> np.ndarray:
    """(steps, N) discounted returns from each step to the episode's end."""
    out, running = np.zeros_like(rewards), np.zeros(rewards.shape[1])
    for t in range(len(rewards) - 1, -1, -1):
        running = rewards[t] + gamma * running
        out[t] = running
    return out


@torch.no_grad()
def values(actor: Actor, critic: Critic, seen: list) -> np.ndarray:
    """(steps, N) Q(s, π(s)) over the states of one episode."""
    return np.stack([critic(**obs, action=actor(**obs))[:, 0].numpy() for obs in seen])


def se(x: np.ndarray) -> float:
    return float(x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else 0.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--actor", required=True)
    parser.add_argument("--critics", nargs="+", required=True)
    parser.add_argument("--episodes", type=int, default=16)
    parser.add_argument("--targets", type=int, default=3)
    parser.add_argument("--width", type=float, default=0.15, help="half-width of the candidate turns, a fraction of θ_max")
    parser.add_argument("--candidates", type=int, default=7)
    args = parser.parse_args()
    torch.set_num_threads(1)
    actor, _, state = networks(args.actor)
    max_turn = float(state["max_turn"])
    gamma = float(state["config"]["ddpg"]["gamma"])
    env = make_env(state["config"]["env"]["scenario"], **{**state["config"]["env"]["overrides"], "targets.count": args.targets})
    offsets = torch.linspace(-args.width, args.width, args.candidates)
    own = [episode(env, actor, max_turn, seed) for seed in range(args.episodes)]
    base = np.array([t for t, *_ in own], dtype=float)
    print(f"actor {args.actor}: {args.targets} targets, {args.episodes} episodes (seeds 0-{args.episodes - 1}), {args.candidates} turns within ±{args.width} θ_max; mean ± s.e.\n")
    print(f"actor alone: search time {base.mean():.1f} ± {se(base):.1f}, accuracy {100 * np.mean([a for _, a, *_ in own]):.1f}%\n")
    print("| critic (step) | search time, critic's pick | paired vs actor | accuracy | Spearman Q(s, π(s)) vs return |")
    print("|---|---|---|---|---|")
    for path in args.critics:
        _, critic, cstate = networks(path)
        if critic is None:
            raise SystemExit(f"{path}: no critic (an exported policy keeps the actor only)")
        picked = [episode(env, actor, max_turn, seed, critic, offsets) for seed in range(args.episodes)]
        times = np.array([t for t, *_ in picked], dtype=float)
        rho = spearmanr(np.concatenate([values(actor, critic, seen).ravel() for _, _, seen, _ in own]),
                        np.concatenate([returns(r, gamma).ravel() for *_, r in own])).statistic
        print(f"| {path} ({cstate['step']}) | {times.mean():.1f} ± {se(times):.1f} | {(times - base).mean():+.1f} ± {se(times - base):.1f} | "
              f"{100 * np.mean([a for _, a, *_ in picked]):.1f}% | {rho:.3f} |")


if __name__ == "__main__":
    main()
