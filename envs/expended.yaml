# Scenario suite: interceptors are expended. The flank geometry with 60
# defenders vs 50 attackers; every kill consumes the defender that made it, so a
# defender wasted on an empty patch of sky or doubled up on one attacker is a kill lost.
# With only 10 spare defenders, allocation matters.
# Tests: engagement.expend_interceptors. Reward-1.
extends: flank
description: >-
  Expended - flank geometry, 60 defenders vs 50, every kill consumes its interceptor.
engagement:
  expend_interceptors: true  # a defender that makes a kill is consumed by it
commander:
  spawn:
    # [x, y, theta, v, omega]
    - count: 60
      mean: [-1000.0, -1500.0, 0.0, 100.0, 0.0]
      std: [60.0, 60.0, 0.1, 5.0, 0.0]
