# Headroom check: the `quick` curriculum (easy stage, then one
# scenario, 64,000 frames) with `fast_evasive` in place of paper_s1. Train with
#   swarm-marl train experiments/curricula/quick_fast_evasive.yaml --agent td3_small
# (NUMBA_NUM_THREADS=1 on a 2-core machine, see docs/scenarios.md).
description: Quick curriculum, easy stage then fast_evasive (docs/scenarios.md).
total_frames: 64000
eval_every_frames: 8000
eval_episodes: 16
stages:
  - name: easy
    scenarios: {paper_easy: 1.0}
    promotion: {metric: elimination_rate, threshold: 0.95, hold: 1, frames: 8000}
  - name: fast_evasive
    scenarios: {fast_evasive: 1.0}
    promotion: {frames: 64000}
