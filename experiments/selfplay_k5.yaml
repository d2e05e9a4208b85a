# curricula/selfplay.yaml with five mixture components per swarm in the observation
# (observation.n_components=5 instead of 3), so that with five or fewer attackers left
# each can have a component of its own; everything else is curricula/selfplay.yaml:
#   swarm-marl selfplay experiments/selfplay_k5.yaml --run-dir runs/sp/k5
kind: selfplay
description: PSRO on paper_s1 with 5-component observations - curricula/selfplay.yaml otherwise.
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
  - observation.n_components=5
payoff_episodes: 32
eval_seed: 12345
seed: 0
exploitability_frames: 24000
