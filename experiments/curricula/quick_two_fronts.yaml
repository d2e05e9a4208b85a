# Headroom check: the `quick` curriculum (easy stage, then one
# scenario, 64,000 frames) with `two_fronts` in place of paper_s1. Train with
#   swarm-marl train experiments/curricula/quick_two_fronts.yaml --agent td3_small
# (NUMBA_NUM_THREADS=1 on a 2-core machine, see docs/scenarios.md).
description: Quick curriculum, easy stage then two_fronts (docs/scenarios.md).
total_frames: 64000
eval_every_frames: 8000
eval_episodes: 16
stages:
  - name: easy
    scenarios: {paper_easy: 1.0}
    promotion: {metric: elimination_rate, threshold: 0.95, hold: 1, frames: 8000}
  - name: two_fronts
    scenarios: {two_fronts: 1.0}
    promotion: {frames: 64000}
