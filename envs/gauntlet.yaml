# Scenario suite: everything at once, the hardest row. two_fronts with 30 + 30
# attackers from the east and north-east, the 80 defenders stationed off both axes, kills
# that succeed with probability 0.6 and consume the interceptor, and contacts that destroy
# the defender with probability 0.3. Even a perfect allocation cannot clear it every time
# (80 interceptors, 60 attackers, 60% per contact), which leaves room above the heuristic.
# Tests: all engagement options together. Reward-1 plus a loss cost.
extends: two_fronts
description: >-
  Gauntlet - two fronts, 80 defenders vs 60, kill probability 0.6, expended interceptors,
  attacker lethality 0.3.
engagement:
  kill_probability: 0.6
  expend_interceptors: true
  adversary_lethality: 0.3
adversary:
  spawn:
    - count: 30  # east
      mean: [2500.0, 0.0, 3.1416, 150.0, 0.0]
      std: [100.0, 500.0, 0.1, 10.0, 0.0]
    - count: 30  # north-east
      mean: [1000.0, 3000.0, -2.433, 150.0, 0.0]
      std: [360.0, 404.0, 0.1, 10.0, 0.0]
reward: {preset: reward_1, lost: -0.2}
