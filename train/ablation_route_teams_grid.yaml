# The reward ablation (#16 goal 3; SPEC §6) redone with the learner of
# train/ddpg_lawnmower_route_teams_early.yaml (the route DDPG trained on 2, 4, 6, 10 and 12 AUVs at
# once, taught by the lawnmower with holes early and meet_owners; it made
# acsla_ddpg_route_teams_early), 4,000 RL steps with the full reward and with each of the paper's
# five terms switched off (r_t: beta1-3; r_d: beta4; r_da: beta5; r_c: beta6; r_s: beta7).
# SASF against independent learners: independent learners fly one team size only (one actor per
# AUV), so that pair trains on the first variant alone (4 AUVs from the paper's start), with the
# six variants' 1,800 env steps of demonstrations; `one_team` is SASF on that same footing.
# Every trained team flies the same 100 unseen episodes (seeds 1000-1099, 4 AUVs, the paper's start).
#
#   python train/ablate_rewards.py --grid train/ablation_route_teams_grid.yaml --out runs/ablation_route_teams --baselines greedy lawnmower --last 3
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
    one_team: {train.env.variants: [], train.teacher.steps: 1800}   # SASF, the full reward, 4 AUVs only
    independent: {train.env.variants: [], train.teacher.steps: 1800, train.sasf.learners: independent}   # the same, each AUV its own learner
  train.seed: [0]
train:
  algorithm: ddpg
  config: ddpg_lawnmower_route_teams_early.yaml   # train/ddpg_lawnmower_route_teams_early.yaml
  settings:            # 4,000 RL steps on one process per cell (the cells run two at a time)
    run.total_steps: 4000
    run.eval_every: 1000
    env.processes: 1
evaluate:
  episodes: 100
  seed: 1000
