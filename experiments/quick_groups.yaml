# curricula/quick.yaml (the main job's curriculum) with `observation.groups` on in both
# stages: the commander also observes, per group of its last action, what the group's
# units do now (share, mean position, heading, speed, turn rate).
#   swarm-marl train experiments/quick_groups.yaml --agent td3_prior
description: Quick demo with the groups observation - easy stage, then paper_s1.
total_frames: 128000
eval_every_frames: 8000
eval_episodes: 16
stages:
  - name: easy
    scenarios: {paper_easy: 1.0}
    overrides: {paper_easy: [observation.groups=true]}
    promotion: {metric: elimination_rate, threshold: 0.95, hold: 1, frames: 8000}
  - name: s1
    scenarios: {paper_s1: 1.0}
    overrides: {paper_s1: [observation.groups=true]}
    promotion: {frames: 128000}
