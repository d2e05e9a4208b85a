# PSRO self-play on paper_s1: the commander and the attacker swarm take turns training
# TD3 best responses against the meta-game's Nash mixture of the other side's pool; the
# six scripted strategies stay in the attacker pool as fixed anchors.
# Attackers driven off the map count as repelled (reward.exited=1.0): under the paper's
# reward an exit is worth nothing, and fleeing off the map was the learned attackers'
# best answer. Commander best responses start from the heuristic commander's data
# (behaviour-cloning warm start, prior data in replay, TD3+BC at alpha 0.5: the td3_prior
# recipe). These are the settings of the README's run (about 35 minutes on 2 cores).
kind: selfplay
description: PSRO on paper_s1 - Nash meta-solver, scripted anchors, alternating best responses.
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
br_budget_frames: 24000
br_init: scratch
initial_commander: train
generations: 5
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
