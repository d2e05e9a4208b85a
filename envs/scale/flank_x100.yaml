# Scale family: the `flank` suite scenario with 100x the units, 10,000 defenders
# vs 5,000 attackers. Every length of flank (map, margin, asset, spawn means and spreads,
# the spread strategy's front width and converge distance) is multiplied by 10, so unit
# densities and the geometry stay those of flank; speeds, turn rates, the impact
# distance and the 1 s decision step are unchanged, so times grow by 10 (max_cycles
# 40 -> 400). The S1 and S2 families get easier with size for every commander (an attacker
# crossing a defending swarm meets 10 times more defenders); flank keeps the
# defenders off the attack axis, so the zero-shot question (does a commander trained at
# 100 vs 50 still move its swarm onto the attack?) stays open at every size.
# Kept in envs/scale/, out of the 30 shared checkers every top-level scenario runs
# through (122 s of CPU for paper_s1_x100, one refused by the memory guard); load it
# by path: `SwarmEngagement("envs/scale/flank_x100.yaml")`.
description: >-
  Flank at 100x - 10,000 defenders stationed off the attack axis vs 5,000 attackers on a
  wide front, lengths scaled by 10.
map: {width: 50000.0, height: 50000.0, out_of_bounds_margin: 5000.0}
asset: {position: [-20000.0, 0.0], radius: 1500.0}
commander:
  spawn:
    # [x, y, theta, v, omega]
    - count: 10000
      mean: [-10000.0, -15000.0, 0.0, 100.0, 0.0]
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
