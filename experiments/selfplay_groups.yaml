# curricula/selfplay.yaml with `observation.groups` on: both sides also observe, per group
# of their last action, what the group's units do now (share, mean position, heading,
# speed, turn rate). Everything else is the default recipe:
#   swarm-marl selfplay experiments/selfplay_groups.yaml --run-dir runs/sp/groups
kind: selfplay
description: curricula/selfplay.yaml with the groups observation (observation.groups=true).
curriculum: s1_only
agent: td3_small
training_overrides:
  - eval_every_frames=20000
  - eval_episodes=16
  - checkpoint_every_frames=10000
role_overrides:
  commander:
    - agent.prior.source=heuristic
    - agent.prior.frames=16384
    - agent.prior.bc_alpha=0.5
    - agent.prior.label_online=true
    - agent.prior.pretrain_updates=2000
    - agent.collector.init_random_frames=0
    - agent.network.critic_layer_norm=true
br_budget_frames: 24000
br_init: latest
initial_commander: train
generations: 7
schedule: alternate
meta_solver: nash
pfsp_weighting: squared
win_scale: 5.0
anchors: all
anchor_weight: 0.5
scenario: paper_s1
scenario_overrides:
  - reward.exited=1.0
  - observation.groups=true
payoff_episodes: 32
eval_seed: 12345
seed: 0
exploitability_frames: 24000
