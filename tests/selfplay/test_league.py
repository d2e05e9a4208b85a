"""League matchmaking (`schedule: league`): who each league agent meets, from a
constructed meta record, checked against PFSP computed by hand."""

from __future__ import annotations

import math

import pytest

from swarm_marl.selfplay.config import SelfPlayConfig
from swarm_marl.selfplay.league import current_main, league_agents, league_mixture
from swarm_marl.selfplay.meta_game import pool_names

ANCHORS = ["scripted:direct", "scripted:spread"]
META = {
    "commanders": ["commander/g000", "commander/g001-main", "commander/g001-main-exploiter"],
    "adversaries": [*ANCHORS, "adversary/g001-main", "adversary/g001-league-exploiter"],
    # commander returns; win probability sigmoid(return / 5)
    "payoff": [
        [5.0, -5.0, 0.0, 2.0],
        [10.0, 0.0, -5.0, 5.0],
        [0.0, 0.0, 5.0, -10.0],
    ],
}


def config(**changes) -> SelfPlayConfig:
    values = {"schedule": "league", "anchors": ["direct", "spread"], "anchor_weight": 0.2}
    return SelfPlayConfig(**{**values, **changes})


def sigmoid(x: float) -> float:
    return 1.0 / (1.0 + math.exp(-x))


def test_a_league_trains_three_agents_per_side_after_generation_zero():
    cfg = config(generations=3)
    assert cfg.agents(0) == [("commander", "")]
    assert cfg.agents(1) == league_agents(1) and len(cfg.agents(2)) == 6
    names = pool_names(cfg, 1)
    assert names["commander"] == [
        "commander/g000",
        "commander/g001-main",
        "commander/g001-main-exploiter",
        "commander/g001-league-exploiter",
    ]


def test_the_current_main_agents():
    assert current_main("commander", META) == "commander/g001-main"
    assert current_main("adversary", META) == "adversary/g001-main"
    first = {"commanders": ["commander/g000"], "adversaries": ANCHORS}
    assert current_main("commander", first) == "commander/g000"
    assert current_main("adversary", first) is None


def test_a_main_exploiter_meets_the_other_main_agent_only():
    cfg = config(anchor_weight=0.0)
    assert league_mixture("commander", "main_exploiter", META, ANCHORS, cfg) == {
        "g001-main.pt": 1.0
    }
    assert league_mixture("adversary", "main_exploiter", META, ANCHORS, cfg) == {
        "g001-main.pt": 1.0
    }


def test_the_main_adversary_meets_the_main_commander_and_pfsp_over_all_commanders():
    cfg = config(league_self_play=0.35)
    mixture = league_mixture("adversary", "main", META, ANCHORS, cfg)
    # PFSP "squared": f(x) = (1 - x)^2 of the adversary's win rates against each commander,
    # its learner being adversary/g001-main (column 2)
    wins = [1.0 - sigmoid(r / 5.0) for r in (0.0, -5.0, 5.0)]
    priority = [(1.0 - x) ** 2 for x in wins]
    pfsp = [p / sum(priority) for p in priority]
    assert mixture == pytest.approx(
        {
            "g000.pt": 0.65 * pfsp[0],
            "g001-main.pt": 0.65 * pfsp[1] + 0.35,
            "g001-main-exploiter.pt": 0.65 * pfsp[2],
        }
    )


def test_a_commander_league_exploiter_pfsp_plus_the_anchors_share():
    cfg = config(anchor_weight=0.2)
    mixture = league_mixture("commander", "league_exploiter", META, ANCHORS, cfg)
    # no league-exploiter commander yet: every adversary strategy weighs the same
    even = 0.8 / 4
    assert mixture == pytest.approx(
        {
            "scripted:direct": even + 0.1,
            "scripted:spread": even + 0.1,
            "g001-main.pt": even,
            "g001-league-exploiter.pt": even,
        }
    )
    assert sum(mixture.values()) == pytest.approx(1.0)
