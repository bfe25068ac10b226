# The reward ablation (#8; SPEC §6) redone with the learner of Table 1: the DDPG that sees its own
# lanes (train/ddpg_lawnmower_route_pass.yaml: lawnmower demonstrations, DAgger, exact-once
# sharing, the paper's 25 m slope with 4 AUVs), 4,000 RL steps with the full reward
# and with each of the paper's five terms switched off (r_t: beta1-3; r_d: beta4; r_da: beta5;
# r_c: beta6; r_s: beta7), and with the full reward trained by independent learners (one actor,
# critic and replay per AUV; sasf.learners) instead of SASF; from training seed 0. Each
# trained team flies the same 100 unseen episodes (seeds 1000-1099).
#
#   python train/ablate_rewards.py --grid train/ablation_route_grid.yaml --out runs/ablation_route --baselines greedy lawnmower --last 3
run: train
scenario: paper
axes:
  reward:              # named variants: the first is the full reward
    full: {}
    target: {reward.beta1: 0.0, reward.beta2: 0.0, reward.beta3: 0.0}
    dispersion: {reward.beta4: 0.0}
    collision: {reward.beta5: 0.0}
    time: {reward.beta6: 0.0}
    uncertainty: {reward.beta7: 0.0}
    independent: {train.sasf.learners: independent}   # the full reward, each AUV its own learner instead of SASF
  train.seed: [0]
train:
  algorithm: ddpg
  config: ddpg_lawnmower_route_pass.yaml   # train/ddpg_lawnmower_route_pass.yaml
  settings:            # 4,000 RL steps on one process per cell (the cells run two at a time)
    run.total_steps: 4000
    run.eval_every: 1000
    env.processes: 1
evaluate:
  episodes: 100
  seed: 1000
