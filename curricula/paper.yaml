# The paper's curriculum (§IV.B): easy stage, then S1, S2 and S3 added cumulatively,
# the controlled swarm of the easy scenario shrinking toward the attacker count.
description: easy -> +S1 -> +S2 -> +S3, cumulative, controlled count reduced.
total_frames: 400000
eval_every_frames: 20000
eval_episodes: 16
stages:
  - name: easy
    scenarios: {paper_easy: 1.0}
    promotion: {metric: elimination_rate, threshold: 0.95, hold: 2, frames: 60000}
  - name: easy+s1
    scenarios: {paper_easy: 0.3, paper_s1: 0.7}
    overrides: {paper_easy: ["commander.spawn.0.count=120"]}
    promotion: {metric: elimination_rate, threshold: 0.9, hold: 2, frames: 160000}
  - name: easy+s1+s2
    scenarios: {paper_easy: 0.15, paper_s1: 0.35, paper_s2: 0.5}
    overrides: {paper_easy: ["commander.spawn.0.count=90"]}
    promotion: {metric: elimination_rate, threshold: 0.85, hold: 2, frames: 280000}
  - name: all
    scenarios: {paper_easy: 0.1, paper_s1: 0.3, paper_s2: 0.3, paper_s3: 0.3}
    overrides: {paper_easy: ["commander.spawn.0.count=60"]}
    promotion: {frames: 400000}
