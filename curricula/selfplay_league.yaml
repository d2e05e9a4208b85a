# A league on paper_s1 (AlphaStar-style; see swarm_marl/selfplay/league.py): per side a
# main agent, a main exploiter and a league exploiter, every generation after the first.
# The same recipe and total training frames as curricula/selfplay.yaml: there, 7 best
# responses of 24,000 frames; here the generation-0 commander (24,000 frames) and 2
# generations x 6 agents x 12,000 frames = 168,000 frames either way. The same
# exploitability check (fresh best responses of 24,000 frames against the final mixture).
kind: selfplay
description: League on paper_s1 - main agents, main and league exploiters, PFSP, scripted anchors.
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
br_budget_frames: 12000
initial_commander_frames: 24000
br_init: latest  # PSRO generation 0 only; league agents continue by their rule
initial_commander: train
generations: 3
schedule: league
league_self_play: 0.35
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
