# Self-play smoke test: two generations at tiny budgets (a couple of minutes on a
# 2-core CPU). It checks the machinery end to end, not learning.
kind: selfplay
description: PSRO smoke run - 2 generations, tiny best responses, small swarms.
curriculum: s1_only
agent: td3_small
training_overrides:
  - eval_every_frames=512
  - eval_episodes=2
  - checkpoint_every_frames=256
  - agent.collector.num_envs=8
  - agent.collector.frames_per_batch=64
  - agent.collector.init_random_frames=128
  - agent.collector.updates_per_batch=4
  - agent.network.features=32
  - agent.network.hidden=[32]
  - agent.replay.size=4096
br_budget_frames: 512
br_init: scratch
initial_commander: train
generations: 2
schedule: both
meta_solver: nash
anchors: [direct, spread]
anchor_weight: 0.3
scenario: paper_s1
# reward.exited=1.0: an attacker driven off the map counts as repelled (under the paper's
# reward fleeing is free, and learned attackers find it first).
scenario_overrides: [commander.spawn.0.count=20, adversary.spawn.0.count=10, reward.exited=1.0]
payoff_episodes: 4
eval_seed: 12345
seed: 0
exploitability_frames: 256
