# Scale family: the `flank` suite scenario with 10x the units, 1,000 defenders
# vs 500 attackers. Every length of flank (map, margin, asset, spawn means and spreads,
# the spread strategy's front width and converge distance) is multiplied by sqrt(10), so unit
# densities and the geometry stay those of flank; speeds, turn rates, the impact
# distance and the 1 s decision step are unchanged, so times grow by sqrt(10) (max_cycles
# 40 -> 127). The S1 and S2 families get easier with size for every commander (an attacker
# crossing a defending swarm meets sqrt(10) times more defenders); flank keeps the
# defenders off the attack axis, so the zero-shot question (does a commander trained at
# 100 vs 50 still move its swarm onto the attack?) stays open at every size.
# Kept in envs/scale/, out of the 30 shared checkers every top-level scenario runs
# through; load it by path: `SwarmEngagement("envs/scale/flank_x10.yaml")`.
description: >-
  Flank at 10x - 1,000 defenders stationed off the attack axis vs 500 attackers on a
  wide front, lengths scaled by sqrt(10).
map: {width: 15811.39, height: 15811.39, out_of_bounds_margin: 1581.14}
asset: {position: [-6324.56, 0.0], radius: 474.34}
commander:
  spawn:
    # [x, y, theta, v, omega]
    - count: 1000
      mean: [-3162.28, -4743.42, 0.0, 100.0, 0.0]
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
