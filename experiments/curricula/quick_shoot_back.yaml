# Training on shoot_back: the `quick` curriculum (easy stage, then one
# scenario, 64,000 frames) with `shoot_back` in place of paper_s1. Train with
#   swarm-marl train experiments/curricula/quick_shoot_back.yaml --agent td3_prior --set total_frames=128000 --seeds 3
# (NUMBA_NUM_THREADS=1 on a 2-core machine, see docs/scenarios.md).
description: Quick curriculum, easy stage then shoot_back (docs/scenarios.md).
total_frames: 64000
eval_every_frames: 8000
eval_episodes: 16
stages:
  - name: easy
    scenarios: {paper_easy: 1.0}
    promotion: {metric: elimination_rate, threshold: 0.95, hold: 1, frames: 8000}
  - name: shoot_back
    scenarios: {shoot_back: 1.0}
    promotion: {frames: 64000}
