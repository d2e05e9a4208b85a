# Self-play from the paper curriculum's n-step commander (docs/results/robustness.md).
# Generation 0 is that commander, loaded; commander best
# responses start from its data (a clone of it, its transitions in replay and a cloning
# term towards it at alpha 0.2), use layer-normalised critics and 2-step returns, and
# continue the previous commander best response (br_init: latest), so g004 has trained
# 48,000 frames against the pools on top of the clone. Make the commander first:
#   swarm-marl train paper --agent td3_small_ln_n2 --set seed=0 --run-dir runs/nstep2/seed0
#   swarm-marl selfplay experiments/selfplay_strong.yaml --run-dir runs/sp/strong2
# (19.5 minutes on a 2-core CPU shared with other jobs).
kind: selfplay
description: PSRO on paper_s1 from the n-step paper commander, continued best responses.
curriculum: s1_only
agent: td3_small
training_overrides:
  - eval_every_frames=20000
  - eval_episodes=16
  - checkpoint_every_frames=10000
role_overrides:
  commander:
    - agent.network.critic_layer_norm=true
    - agent.loss.n_step=2
    - agent.prior.source=policy:runs/nstep2/seed0
    - agent.prior.frames=16384
    - agent.prior.bc_alpha=0.2
    - agent.prior.pretrain_updates=2000
    - agent.collector.init_random_frames=0
br_budget_frames: 24000
br_init: latest
initial_commander: runs/nstep2/seed0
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
