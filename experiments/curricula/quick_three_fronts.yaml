# Training on three_fronts: the `quick` curriculum (easy stage, then one
# scenario, 64,000 frames) with `three_fronts` in place of paper_s1. Train with
#   swarm-marl train experiments/curricula/quick_three_fronts.yaml --agent td3_prior --set total_frames=128000 --seeds 3
# (NUMBA_NUM_THREADS=1 on a 2-core machine, see docs/scenarios.md).
description: Quick curriculum, easy stage then three_fronts (docs/scenarios.md).
total_frames: 64000
eval_every_frames: 8000
eval_episodes: 16
stages:
  - name: easy
    scenarios: {paper_easy: 1.0}
    promotion: {metric: elimination_rate, threshold: 0.95, hold: 1, frames: 8000}
  - name: three_fronts
    scenarios: {three_fronts: 1.0}
    promotion: {frames: 64000}
