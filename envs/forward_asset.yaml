# Scenario suite: the asset closer to the front. The flank geometry with 60
# defenders, but the asset sits at x = -1200 m instead of -2000 m: the attackers have
# 800 m less to fly (about 5 s less), so a late interception is a leak.
# Tests: reaction time. Reward-1.
extends: flank
description: >-
  Forward asset - flank geometry, 60 defenders vs 50, asset 800 m closer to the attackers.
asset: {position: [-1200.0, 0.0], radius: 150.0}
commander:
  spawn:
    # [x, y, theta, v, omega]
    - count: 60
      mean: [-1000.0, -1500.0, 0.0, 100.0, 0.0]
      std: [60.0, 60.0, 0.1, 5.0, 0.0]
