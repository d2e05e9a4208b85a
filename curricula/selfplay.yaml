# PSRO self-play on paper_s1: the commander and the attacker swarm take turns training
# TD3 best responses against the meta-game's Nash mixture of the other side's pool; the
# six scripted strategies stay in the attacker pool as fixed anchors (half of a commander
# best response's opponents).
# Attackers driven off the map count as repelled (reward.exited=1.0): under the paper's
# reward an exit is worth nothing, and fleeing off the map was the learned attackers'
# best answer. Commander best responses use the main job's recipe (heuristic prior data:
# behaviour-cloning warm start, prior data in replay, TD3+BC at alpha 0.5; layer-normalised
# critics) with DAgger-style labels (agent.prior.label_online): the heuristic labels every
# state the best response's collector visits, against the learned attackers too, and the
# cloning term covers every row of an update batch. Every best response continues its
# role's previous one (br_init: latest), so the final commander g006 has trained
# 4 x 24,000 frames. Three seeds of this recipe (docs/selfplay.md; 52-89 minutes each on
# one thread of a 2-vCPU VM): the strongest of six fresh attackers held g006 to 38.1,
# 37.3 and 29.0 (the main job's commander: 26.2); against the scripted attacks it is about
# 2 below the heuristic on five of the six.
kind: selfplay
description: PSRO on paper_s1 - Nash meta-solver, scripted anchors, alternating best responses, DAgger labels.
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
