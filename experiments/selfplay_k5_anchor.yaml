# selfplay_k5_warm.yaml with more weight on the scripted anchors (0.8 of each commander
# best response's opponents instead of 0.5) and a stronger cloning term towards
# generation 0 (TD3+BC alpha 0.2 instead of 0.5), to keep what generation 0 does against
# the scripted attacks. Generation 0 is runs/k5/seed0 (see selfplay_k5_warm.yaml):
#   swarm-marl selfplay experiments/selfplay_k5_anchor.yaml --run-dir runs/sp/k5anchor
kind: selfplay
description: PSRO on paper_s1 (5 components) from a scripted-only commander, more anchor weight, stronger cloning.
curriculum: s1_only
agent: td3_small
training_overrides:
  - eval_every_frames=20000
  - eval_episodes=16
  - checkpoint_every_frames=10000
role_overrides:
  commander:
    - agent.network.critic_layer_norm=true
    - agent.prior.source=policy:runs/k5/seed0
    - agent.prior.frames=16384
    - agent.prior.bc_alpha=0.2
    - agent.prior.pretrain_updates=2000
    - agent.collector.init_random_frames=0
br_budget_frames: 24000
br_init: latest
initial_commander: runs/k5/seed0
generations: 7
schedule: alternate
meta_solver: nash
pfsp_weighting: squared
win_scale: 5.0
anchors: all
anchor_weight: 0.8
scenario: paper_s1
scenario_overrides:
  - reward.exited=1.0
  - observation.n_components=5
payoff_episodes: 32
eval_seed: 12345
seed: 0
exploitability_frames: 24000
