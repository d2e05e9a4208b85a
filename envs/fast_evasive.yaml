# Scenario suite: fast evasive attackers. The flank geometry (written out, as
# `extends: flank` would merge the spread strategy's parameters into these) with 100
# defenders; the 50 attackers cruise at 280 m/s (defenders reach 300) and turn away from
# any defender within 900 m while they advance. They rarely reach the asset against a
# commander that closes in, but they are hard to catch: elimination measures pursuit,
# leaks measure screening.
# Tests: the evasive strategy at high speed. Reward-1.
description: >-
  Fast evasive - flank geometry, 100 defenders vs 50 attackers at 280 m/s that dodge
  defenders within 900 m.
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
      mean: [1000.0, 0.0, 3.14159265, 250.0, 0.0]
      std: [100.0, 600.0, 0.1, 10.0, 0.0]
  strategy: {name: evasive, params: {speed: 280.0, avoid_radius: 900.0, avoid_gain: 3.0}}
reward: {preset: reward_1}
max_cycles: 40
