# Scenario suite: attackers shoot back. The flank geometry with 60 defenders;
# each contact also destroys the defender involved with probability 0.5 (simultaneous
# with the kill), so the defending swarm is worn down as it engages, and the reward
# charges 0.2 per defender lost.
# Tests: engagement.adversary_lethality, reward.lost. Reward-1 plus a loss cost.
extends: flank
description: >-
  Shoot back - flank geometry, 60 defenders vs 50, each contact destroys the defender
  with probability 0.5.
engagement:
  adversary_lethality: 0.5  # chance that one contact destroys the defender involved
commander:
  spawn:
    # [x, y, theta, v, omega]
    - count: 60
      mean: [-1000.0, -1500.0, 0.0, 100.0, 0.0]
      std: [60.0, 60.0, 0.1, 5.0, 0.0]
reward: {preset: reward_1, lost: -0.2}
