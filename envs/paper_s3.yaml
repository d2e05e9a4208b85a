# Paper Scenario 3: exactly Scenario 2 with Reward-2 (bonus for eliminations made
# while two or more controlled units are in contact: quantitative superiority).
extends: paper_s2
description: Scenario 3 - Scenario 2 with Reward-2 (quantitative superiority bonus).
reward: {preset: reward_2}
