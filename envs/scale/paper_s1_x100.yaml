# Scale family: paper Scenario 1 with 100x the units, 10,000 defenders vs
# 5,000 attackers. Every length of paper_s1 (map, margin, asset, spawn means and spreads,
# the spread strategy's front width and converge distance) is multiplied by 10, so unit
# densities and the geometry stay those of paper_s1; speeds, turn rates, the impact
# distance and the 1 s decision step are unchanged, so the attackers need 10 times longer
# to arrive and max_cycles grows by the same factor (40 -> 400). The observation keeps
# its size (63 numbers).
# Cost (docs/scenarios.md): about 10 ms per decision step with the numba backend (the
# default on a CPU); with torch, whose contact search has a dense (Na, Nc) stage (5e7
# pairs here), about 0.5 s while the swarms are engaged. The engine's memory guard,
# which models the torch backend, allows only a few environments at once on a CPU.
# Tests: observation size independent of N; engine cost and memory at 15,000 units.
# Kept in envs/scale/, out of the 30 shared checkers every top-level scenario runs
# through (122 s of CPU for paper_s1_x100, one refused by the memory guard); load it
# by path: `SwarmEngagement("envs/scale/paper_s1_x100.yaml")`, `--scenario envs/scale/paper_s1_x100.yaml`.
description: >-
  Scenario 1 at 100x - 10,000 concentrated defenders vs 5,000 attackers on a wide front,
  lengths scaled by 10.
map: {width: 50000.0, height: 50000.0, out_of_bounds_margin: 5000.0}
asset: {position: [-20000.0, 0.0], radius: 1500.0}
commander:
  spawn:
    # [x, y, theta, v, omega]
    - count: 10000
      mean: [-10000.0, 0.0, 0.0, 100.0, 0.0]
      std: [600.0, 600.0, 0.1, 5.0, 0.0]
adversary:
  spawn:
    - count: 5000
      mean: [10000.0, 0.0, 3.14159265, 150.0, 0.0]
      std: [1000.0, 6000.0, 0.1, 10.0, 0.0]
  strategy:
    name: spread
    params: {speed: 150.0, front_width: 20000.0, converge_distance: 6000.0}
reward: {preset: reward_1}
max_cycles: 400
