# Paper Scenario 2: 50 vs 50; the attackers move left in two groups, one behind the
# other (waves). Reward-1.
description: Scenario 2 - 50 defenders vs 50 attackers in two consecutive waves.
map: {width: 5000.0, height: 5000.0, out_of_bounds_margin: 500.0}
asset: {position: [-2000.0, 0.0], radius: 150.0}
commander:
  spawn:
    # [x, y, theta, v, omega]
    - count: 50
      mean: [-1000.0, 0.0, 0.0, 100.0, 0.0]
      std: [100.0, 250.0, 0.1, 5.0, 0.0]
adversary:
  spawn:
    - count: 25  # first wave
      mean: [700.0, 150.0, 3.14159265, 150.0, 0.0]
      std: [80.0, 150.0, 0.05, 5.0, 0.0]
    - count: 25  # second wave
      mean: [1600.0, -150.0, 3.14159265, 150.0, 0.0]
      std: [80.0, 150.0, 0.05, 5.0, 0.0]
  strategy: {name: waves, params: {speed: 150.0, num_waves: 2, interval: 3.0}}
reward: {preset: reward_1}
max_cycles: 50
