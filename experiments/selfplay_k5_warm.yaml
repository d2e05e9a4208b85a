# Self-play from a scripted-only commander that already matches the heuristic: generation 0
# is the 5-component commander trained 64k frames against the six scripted attacks
# (runs/k5/seed0, docs/results/heuristic_gaps.md), loaded. Commander best
# responses start from its data (a clone of it, its transitions in replay and a cloning
# term towards it at alpha 0.5) and continue the previous commander best response
# (br_init: latest); everything else is selfplay_k5.yaml:
#   swarm-marl train s1_only --agent td3_prior --opponent pool:runs/pool6 \
#       --set total_frames=64000 --set seed=0 \
#       --set "curriculum.stages.0.overrides={paper_s1: [reward.exited=1.0, observation.n_components=5]}" \
#       --run-dir runs/k5/seed0
#   swarm-marl selfplay experiments/selfplay_k5_warm.yaml --run-dir runs/sp/k5warm
kind: selfplay
description: PSRO on paper_s1 (5 components) from a scripted-only commander, continued best responses.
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
    - agent.prior.bc_alpha=0.5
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
anchor_weight: 0.5
scenario: paper_s1
scenario_overrides:
  - reward.exited=1.0
  - observation.n_components=5
payoff_episodes: 32
eval_seed: 12345
seed: 0
exploitability_frames: 24000
