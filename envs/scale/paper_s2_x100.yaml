# Scale family: paper Scenario 2 with 100x the units, 5,000 defenders vs 5,000
# attackers in two waves. Every length of paper_s2 (map, margin, asset, spawn means and
# spreads) is multiplied by 10, so unit densities and the geometry stay those of
# paper_s2; speeds, turn rates, the impact distance and the 1 s decision step are
# unchanged, so times grow by 10: the waves' start interval (3 s -> 30 s) and max_cycles
# (50 -> 500). The observation keeps its size (63 numbers).
# Cost (docs/scenarios.md): about 10 ms per decision step with the numba backend; with
# torch, whose contact search has a dense (Na, Nc) stage (2.5e7 pairs here), about 0.26 s
# while the swarms are engaged.
# Tests: observation size independent of N; engine cost and memory at 10,000 units.
# Kept in envs/scale/, out of the 30 shared checkers every top-level scenario runs
# through (122 s of CPU for paper_s1_x100, one refused by the memory guard); load it
# by path: `SwarmEngagement("envs/scale/paper_s2_x100.yaml")`, `--scenario envs/scale/paper_s2_x100.yaml`.
description: >-
  Scenario 2 at 100x - 5,000 defenders vs 5,000 attackers in two consecutive waves,
  lengths scaled by 10.
map: {width: 50000.0, height: 50000.0, out_of_bounds_margin: 5000.0}
asset: {position: [-20000.0, 0.0], radius: 1500.0}
commander:
  spawn:
    # [x, y, theta, v, omega]
    - count: 5000
      mean: [-10000.0, 0.0, 0.0, 100.0, 0.0]
      std: [1000.0, 2500.0, 0.1, 5.0, 0.0]
adversary:
  spawn:
    - count: 2500  # first wave
      mean: [7000.0, 1500.0, 3.14159265, 150.0, 0.0]
      std: [800.0, 1500.0, 0.05, 5.0, 0.0]
    - count: 2500  # second wave
      mean: [16000.0, -1500.0, 3.14159265, 150.0, 0.0]
      std: [800.0, 1500.0, 0.05, 5.0, 0.0]
  strategy: {name: waves, params: {speed: 150.0, num_waves: 2, interval: 30.0}}
reward: {preset: reward_1}
max_cycles: 500
