# Scenario suite: the base of the "flank" family. Paper S1's attack (50
# attackers on a wide front, spread strategy) and asset, but the 100 defenders are
# stationed 1,500 m south of the attack axis instead of on it. A commander must move its
# swarm onto the attackers' path; random group actions, which do well on S1 because the
# dispersing swarm forms a net across the path, no longer find it.
# Tests: interception from out of position (pursuit geometry, timing). Reward-1.
description: >-
  Flank - S1's attack, 100 defenders stationed 1.5 km south of the attack axis.
map: {width: 5000.0, height: 5000.0, out_of_bounds_margin: 500.0}
asset: {position: [-2000.0, 0.0], radius: 150.0}
commander:
  spawn:
    # [x, y, theta, v, omega]
    - count: 100
      mean: [-1000.0, -1500.0, 0.0, 100.0, 0.0]
      std: [60.0, 60.0, 0.1, 5.0, 0.0]
adversary:
  spawn:
    - count: 50
      mean: [1000.0, 0.0, 3.14159265, 150.0, 0.0]
      std: [100.0, 600.0, 0.1, 10.0, 0.0]
  strategy: {name: spread, params: {speed: 150.0, front_width: 2000.0}}
reward: {preset: reward_1}
max_cycles: 40
