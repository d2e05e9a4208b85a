# Scenario suite: defenders outnumbered. The flank geometry, 40 defenders vs
# 60 attackers on a wide front: one group cannot cover the front, so the swarm has to
# split and each group sweep its share.
# Tests: Nc < Na, group allocation. Reward-1.
extends: flank
description: >-
  Outnumbered - flank geometry, 40 defenders vs 60 attackers on a 2 km front.
commander:
  spawn:
    # [x, y, theta, v, omega]
    - count: 40
      mean: [-1000.0, -1500.0, 0.0, 100.0, 0.0]
      std: [60.0, 60.0, 0.1, 5.0, 0.0]
adversary:
  spawn:
    - count: 60
      mean: [1000.0, 0.0, 3.14159265, 150.0, 0.0]
      std: [100.0, 600.0, 0.1, 10.0, 0.0]
