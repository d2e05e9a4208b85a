# PSRO self-play on paper_s1: the commander and the attacker swarm take turns training
# TD3 best responses against the meta-game's Nash mixture of the other side's pool; the
# six scripted strategies stay in the attacker pool as fixed anchors. Hours on a CPU.
kind: selfplay
description: PSRO on paper_s1 - Nash meta-solver, scripted anchors, alternating best responses.
curriculum: s1_only
agent: td3_small
training_overrides:
  - eval_every_frames=20000
  - eval_episodes=16
  - checkpoint_every_frames=10000
br_budget_frames: 40000
br_init: scratch
initial_commander: train
generations: 9
schedule: alternate
meta_solver: nash
pfsp_weighting: squared
win_scale: 5.0
anchors: all
anchor_weight: 0.2
scenario: paper_s1
scenario_overrides: []
payoff_episodes: 32
eval_seed: 12345
seed: 0
exploitability_frames: 40000
