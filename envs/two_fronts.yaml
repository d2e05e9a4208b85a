# Scenario suite: attacks from two directions at once. On an 8 km map, 25
# attackers come from the east and 25 from the north-east, straight at the asset on the
# west edge; 80 defenders wait 1.5 km south of the eastern axis. One swarm cannot meet
# both axes: the commander has to split and send each part to its own front.
# Tests: several adversary spawn groups, splitting. Reward-1.
description: >-
  Two fronts - 25 attackers from the east and 25 from the north-east at once, 80
  defenders stationed south of the eastern axis.
map: {width: 8000.0, height: 8000.0, out_of_bounds_margin: 500.0}
asset: {position: [-2500.0, 0.0], radius: 150.0}
commander:
  spawn:
    # [x, y, theta, v, omega]
    - count: 80
      mean: [-500.0, -1500.0, 0.0, 100.0, 0.0]
      std: [80.0, 80.0, 0.1, 5.0, 0.0]
adversary:
  spawn:
    # each group heads at the asset; its spread lies across its direction of travel
    - count: 25  # east
      mean: [2500.0, 0.0, 3.1416, 150.0, 0.0]
      std: [100.0, 500.0, 0.1, 10.0, 0.0]
    - count: 25  # north-east
      mean: [1000.0, 3000.0, -2.433, 150.0, 0.0]
      std: [360.0, 404.0, 0.1, 10.0, 0.0]
  strategy: {name: direct, params: {speed: 150.0}}
reward: {preset: reward_1}
max_cycles: 50
