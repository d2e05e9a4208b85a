# The README's main job: a short curriculum (easy, then S1) that shows learning in
# minutes on a 2-core CPU with the small network.
description: Quick demo - easy stage, then paper_s1; small budget.
total_frames: 24000
eval_every_frames: 4000
eval_episodes: 16
gif_every_evals: 0
stages:
  - name: easy
    scenarios: {paper_easy: 1.0}
    promotion: {metric: elimination_rate, threshold: 0.95, hold: 1, frames: 8000}
  - name: s1
    scenarios: {paper_s1: 1.0}
    promotion: {frames: 24000}
