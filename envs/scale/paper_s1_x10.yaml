# Scale family: paper Scenario 1 with 10x the units, 1,000 defenders vs 500
# attackers. Every length of paper_s1 (map, margin, asset, spawn means and spreads, the
# spread strategy's front width and converge distance) is multiplied by sqrt(10), so unit
# densities (units per square metre) and the geometry stay those of paper_s1; speeds,
# turn rates, the impact distance and the 1 s decision step are unchanged, so the
# attackers need sqrt(10) times longer to arrive and max_cycles grows by the same factor
# (40 -> 127). The observation keeps its size (63 numbers), positions being normalised by
# the map: a commander trained on paper_s1 can be evaluated here unchanged.
# Tests: observation size independent of N; engine cost per unit. Reward-1.
# Kept in envs/scale/, out of the 30 shared checkers every top-level scenario runs
# through (19 s of CPU for paper_s1_x10); load it by path:
# `SwarmEngagement("envs/scale/paper_s1_x10.yaml")`, `--scenario envs/scale/paper_s1_x10.yaml`.
description: >-
  Scenario 1 at 10x - 1,000 concentrated defenders vs 500 attackers on a wide front,
  lengths scaled by sqrt(10).
map: {width: 15811.39, height: 15811.39, out_of_bounds_margin: 1581.14}
asset: {position: [-6324.56, 0.0], radius: 474.34}
commander:
  spawn:
    # [x, y, theta, v, omega]
    - count: 1000
      mean: [-3162.28, 0.0, 0.0, 100.0, 0.0]
      std: [189.74, 189.74, 0.1, 5.0, 0.0]
adversary:
  spawn:
    - count: 500
      mean: [3162.28, 0.0, 3.14159265, 150.0, 0.0]
      std: [316.23, 1897.37, 0.1, 10.0, 0.0]
  strategy:
    name: spread
    params: {speed: 150.0, front_width: 6324.56, converge_distance: 1897.37}
reward: {preset: reward_1}
max_cycles: 127
