# Scenario suite: imperfect interception. The flank geometry with 60
# defenders, and each contact eliminates the attacker only with probability 0.4, so a
# commander has to bring several defenders onto each attacker (or re-engage misses).
# Tests: engagement.kill_probability < 1. Reward-1.
extends: flank
description: >-
  Imperfect kill - flank geometry, 60 defenders vs 50, kill probability 0.4 per contact.
engagement:
  kill_probability: 0.4  # chance that one contact eliminates the attacker
commander:
  spawn:
    # [x, y, theta, v, omega]
    - count: 60
      mean: [-1000.0, -1500.0, 0.0, 100.0, 0.0]
      std: [60.0, 60.0, 0.1, 5.0, 0.0]
