# Scenario suite: attacks from three directions at once. On an 8 km map, 50
# attackers in three groups (east, north-east, south-east) converge on the asset at the
# west edge; 100 defenders are stationed to the south-west, off every axis. The
# commander has to form three groups and time three interceptions.
# Tests: several adversary spawn groups, up to three simultaneous targets. Reward-1.
description: >-
  Three fronts - 17 + 17 + 16 attackers from the east, north-east and south-east at
  once, 100 defenders stationed to the south-west.
map: {width: 8000.0, height: 8000.0, out_of_bounds_margin: 500.0}
asset: {position: [-2500.0, 0.0], radius: 150.0}
commander:
  spawn:
    # [x, y, theta, v, omega]
    - count: 100
      mean: [-1500.0, -2500.0, 0.0, 100.0, 0.0]
      std: [80.0, 80.0, 0.1, 5.0, 0.0]
adversary:
  spawn:
    # each group heads at the asset; its spread lies across its direction of travel
    - count: 17  # east
      mean: [3000.0, 0.0, 3.1416, 150.0, 0.0]
      std: [100.0, 500.0, 0.1, 10.0, 0.0]
    - count: 17  # north-east
      mean: [1500.0, 3000.0, -2.4981, 150.0, 0.0]
      std: [340.0, 420.0, 0.1, 10.0, 0.0]
    - count: 16  # south-east
      mean: [1500.0, -3000.0, 2.4981, 150.0, 0.0]
      std: [340.0, 420.0, 0.1, 10.0, 0.0]
  strategy: {name: direct, params: {speed: 150.0}}
reward: {preset: reward_1}
max_cycles: 50
