# The main job: a short curriculum (easy, then S1) for the small network, a few minutes
# of training on a 2-core CPU (`make train` runs it with the td3_prior agent).
description: Quick demo - easy stage, then paper_s1; small budget.
total_frames: 128000
eval_every_frames: 8000
eval_episodes: 16
stages:
  - name: easy
    scenarios: {paper_easy: 1.0}
    promotion: {metric: elimination_rate, threshold: 0.95, hold: 1, frames: 8000}
  - name: s1
    scenarios: {paper_s1: 1.0}
    promotion: {frames: 128000}
