# Paper Scenario 1: 100 controlled units concentrated in a small area; 50 attackers
# come from the right covering a wide front. Reward-1.
description: Scenario 1 - 100 concentrated defenders vs 50 attackers on a wide front.
map: {width: 5000.0, height: 5000.0, out_of_bounds_margin: 500.0}
asset: {position: [-2000.0, 0.0], radius: 150.0}
commander:
  spawn:
    # [x, y, theta, v, omega]
    - count: 100
      mean: [-1000.0, 0.0, 0.0, 100.0, 0.0]
      std: [60.0, 60.0, 0.1, 5.0, 0.0]
adversary:
  spawn:
    - count: 50
      mean: [1000.0, 0.0, 3.14159265, 150.0, 0.0]
      std: [100.0, 600.0, 0.1, 10.0, 0.0]
  strategy: {name: spread, params: {speed: 150.0, front_width: 2000.0}}
reward: {preset: reward_1}
max_cycles: 40
