# Tuning aid: paper_s1 alone with a frame budget (not part of the paper curriculum).
description: paper_s1 only, for quick tuning runs.
total_frames: 16000
eval_every_frames: 4000
eval_episodes: 16
stages:
  - name: s1
    scenarios: {paper_s1: 1.0}
    promotion: {frames: 16000}
