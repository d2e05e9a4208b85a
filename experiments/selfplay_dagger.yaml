# curricula/selfplay.yaml with DAgger-style cloning in the commander's best responses
# (agent.prior.label_online): the heuristic labels every state the commander's collector
# visits, against scripted and learned attackers alike, and the TD3+BC cloning term covers
# all rows of an update batch instead of the heuristic's own transitions only. Everything
# else is curricula/selfplay.yaml:
#   swarm-marl selfplay experiments/selfplay_dagger.yaml --run-dir runs/sp/dagger
kind: selfplay
description: PSRO on paper_s1 - curricula/selfplay.yaml with DAgger-style cloning of the heuristic on every state.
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
payoff_episodes: 32
eval_seed: 12345
seed: 0
exploitability_frames: 24000
