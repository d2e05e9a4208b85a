# Scale family: paper Scenario 2 with 10x the units, 500 defenders vs 500
# attackers in two waves. Every length of paper_s2 (map, margin, asset, spawn means and
# spreads) is multiplied by sqrt(10), so unit densities and the geometry stay those of
# paper_s2; speeds, turn rates, the impact distance and the 1 s decision step are
# unchanged, so times grow by sqrt(10): the waves' start interval (3 s -> 9.49 s) and
# max_cycles (50 -> 159). The observation keeps its size (63 numbers).
# Tests: observation size independent of N; engine cost per unit. Reward-1.
# Kept in envs/scale/, out of the 30 shared checkers every top-level scenario runs
# through (19 s of CPU for paper_s1_x10); load it by path:
# `SwarmEngagement("envs/scale/paper_s2_x10.yaml")`, `--scenario envs/scale/paper_s2_x10.yaml`.
description: >-
  Scenario 2 at 10x - 500 defenders vs 500 attackers in two consecutive waves, lengths
  scaled by sqrt(10).
map: {width: 15811.39, height: 15811.39, out_of_bounds_margin: 1581.14}
asset: {position: [-6324.56, 0.0], radius: 474.34}
commander:
  spawn:
    # [x, y, theta, v, omega]
    - count: 500
      mean: [-3162.28, 0.0, 0.0, 100.0, 0.0]
      std: [316.23, 790.57, 0.1, 5.0, 0.0]
adversary:
  spawn:
    - count: 250  # first wave
      mean: [2213.59, 474.34, 3.14159265, 150.0, 0.0]
      std: [252.98, 474.34, 0.05, 5.0, 0.0]
    - count: 250  # second wave
      mean: [5059.64, -474.34, 3.14159265, 150.0, 0.0]
      std: [252.98, 474.34, 0.05, 5.0, 0.0]
  strategy: {name: waves, params: {speed: 150.0, num_waves: 2, interval: 9.49}}
reward: {preset: reward_1}
max_cycles: 159
