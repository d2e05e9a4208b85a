# Curriculum stage 0 (paper §IV.B): the attackers start at the map centre, the
# controlled swarm starts close by with a similar spread and three times the units.
description: Easy stage - adversary at the map centre, 150 controlled vs 50 attackers.
map: {width: 5000.0, height: 5000.0, out_of_bounds_margin: 500.0}
asset: {position: [-2000.0, 0.0], radius: 150.0}
commander:
  spawn:
    # [x, y, theta, v, omega]
    - count: 150
      mean: [-700.0, 0.0, 0.0, 100.0, 0.0]
      std: [250.0, 250.0, 0.2, 10.0, 0.0]
adversary:
  spawn:
    - count: 50
      mean: [0.0, 0.0, 3.14159265, 100.0, 0.0]
      std: [250.0, 250.0, 0.2, 10.0, 0.0]
  strategy: {name: direct, params: {speed: 100.0}}
reward: {preset: reward_1}
max_cycles: 40
