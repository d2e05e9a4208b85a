"""Scenario suite and scale family: API checkers, calibrated difficulty, scale.

The suite scenarios sit at the top of `envs/`, so the shared parametrised checkers
(`test_pettingzoo`, `test_torchrl`, `test_gymnasium`, `test_observation`, ...) already run
over them; here only that they are in that rotation. The scale files sit in `envs/scale/`
(the 30 shared tests took 19 s of CPU at 1,500 units and 122 s at 15,000, where the memory
guard also refuses one of them), so their checkers run here with few cycles.

Difficulty bands: random and heuristic commanders on a fixed seed set (8 episodes,
seed 2024, a seed set apart from the table's 12345). They fail when a scenario drifts back
to trivial (random eliminates too much) or stops separating the commanders.
"""

from __future__ import annotations

import math
import resource
from pathlib import Path

import pytest
import torch
from pettingzoo.test import parallel_api_test
from torchrl.envs.utils import check_env_specs

from swarm_marl import make_torchrl_env, swarm_engagement_v0
from swarm_marl.adversaries.base import make_strategy
from swarm_marl.config import load_scenario
from swarm_marl.engine import SwarmEngagement
from swarm_marl.evaluation import play_episodes
from swarm_marl.paths import available_names
from swarm_marl.sides.baselines import HeuristicCommander, RandomCommander

ROOT = Path(__file__).resolve().parents[2]
SCALE_DIR = ROOT / "envs" / "scale"
SCALE_FAMILIES = {"s1": "paper_s1", "s2": "paper_s2", "flank": "flank"}  # family: base
SCALED = {
    f"{base}_x{factor}": str(SCALE_DIR / f"{base}_x{factor}.yaml")
    for base in SCALE_FAMILIES.values()
    for factor in (10, 100)
}

# Calibrated on seed sets 2024, 1, 2, 3, 4 (8 episodes each, torch backend): random
# elimination at most `random_max`, heuristic at least `gap` above random. The comments
# give the range measured over those five sets, random / heuristic; the bands leave room
# for float-rounding drift between backends and for the random commander's own seed.
BANDS = {
    # name: (random_max, gap)
    "flank": (0.65, 0.25),  # 0.37-0.53 / 0.93-0.97
    "imperfect_kill": (0.45, 0.25),  # 0.25-0.35 / 0.78-0.86
    "expended": (0.40, 0.25),  # 0.18-0.28 / 0.67-0.74
    "shoot_back": (0.45, 0.25),  # 0.24-0.34 / 0.78-0.83
    "outnumbered": (0.45, 0.30),  # 0.24-0.31 / 0.78-0.80
    "forward_asset": (0.55, 0.25),  # 0.27-0.42 / 0.84-0.88
    "fast_evasive": (0.40, 0.08),  # 0.07-0.25 / 0.40-0.45
    "two_fronts": (0.50, 0.15),  # 0.26-0.37 / 0.69-0.80
    "three_fronts": (0.50, 0.25),  # 0.25-0.37 / 0.73-0.81
    "gauntlet": (0.25, 0.20),  # 0.09-0.14 / 0.41-0.50
}
SUITE = list(BANDS)
BAND_SEED, BAND_EPISODES = 2024, 8


def test_suite_is_in_the_shared_checker_rotation_and_the_scale_files_are_not():
    shipped = set(available_names("envs"))
    assert set(SUITE) <= shipped
    assert not set(SCALED) & shipped  # too slow for the shared checkers: run here instead
    assert all(Path(path).is_file() for path in SCALED.values())


@pytest.mark.parametrize("name", SUITE)
def test_suite_scenarios_are_documented_and_use_their_feature(name):
    config = load_scenario(name)
    assert config.name == name and config.description
    lines = (ROOT / "envs" / f"{name}.yaml").read_text().splitlines()
    header = lines[: next(i for i, line in enumerate(lines) if not line.startswith("#"))]
    assert header[0].startswith("# Scenario suite: ") and len(header[0]) > 30  # what it is
    assert any(line.startswith("# Tests: ") for line in header)  # and what it tests
    feature = {
        "imperfect_kill": config.engagement.kill_probability < 1,
        "expended": config.engagement.expend_interceptors,
        "shoot_back": config.engagement.adversary_lethality > 0,
        "outnumbered": config.commander.num_units < config.adversary.num_units,
        "fast_evasive": config.adversary.strategy.name == "evasive",
        "two_fronts": len(config.adversary.spawn) == 2,
        "three_fronts": len(config.adversary.spawn) == 3,
    }
    assert feature.get(name, True)


def elimination(name: str, commander, overrides=()) -> float:
    engine = SwarmEngagement(name, num_envs=BAND_EPISODES, seed=BAND_SEED, overrides=overrides)
    with torch.no_grad():
        return play_episodes(engine, commander).summary()["elimination_rate"]


def band_failures(name: str, overrides=()) -> list[str]:
    """What is out of `name`'s band (empty: within it)."""
    random_max, gap = BANDS[name]
    random = elimination(name, RandomCommander(seed=BAND_SEED), overrides)
    heuristic = elimination(name, HeuristicCommander(seed=BAND_SEED), overrides)
    failures = []
    if random > random_max:
        failures.append(f"{name}: random eliminates {random:.0%} (> {random_max:.0%})")
    if heuristic < random + gap:
        failures.append(
            f"{name}: heuristic {heuristic:.0%} not {gap:.0%} above random {random:.0%}"
        )
    return failures


@pytest.mark.slow
@pytest.mark.parametrize("name", SUITE)
def test_random_and_heuristic_commanders_score_within_the_calibrated_bands(name):
    assert band_failures(name) == []


def test_the_bands_catch_a_scenario_drifting_back_to_trivial():
    # flank with its defenders moved back onto the attack axis is paper_s1 again
    on_axis = load_scenario("flank").commander.spawn[0].model_dump()
    on_axis["mean"][1] = 0.0
    failures = band_failures("flank", {"commander.spawn": [on_axis]})
    assert any("random eliminates" in failure for failure in failures)


def test_paper_s1_stays_the_easy_reference():
    # The reason for the suite: on S1 random play eliminates nearly everything.
    assert elimination("paper_s1", RandomCommander(seed=BAND_SEED)) >= 0.8


def strategy_params(config):
    """The scripted strategy's validated parameters, defaults filled in."""
    strategy = config.adversary.strategy
    return make_strategy(strategy.name, strategy.params, config, num_envs=1).params


def family_members(family: str) -> list[str]:
    """The base scenario, then its x10 and x100 files."""
    base = SCALE_FAMILIES[family]
    return [base, SCALED[f"{base}_x10"], SCALED[f"{base}_x100"]]


@pytest.mark.parametrize("family", sorted(SCALE_FAMILIES))
def test_observation_and_action_sizes_do_not_depend_on_the_unit_count(family):
    sizes = set()
    units = []
    for scenario in family_members(family):
        engine = SwarmEngagement(scenario, num_envs=1, seed=0)
        observations = engine.observe()
        env = swarm_engagement_v0.parallel_env(scenario=scenario)
        sizes.add(
            (
                engine.observation_size,
                tuple(observations["commander"].shape),
                env.observation_space("commander_0").shape,
                env.action_space("commander_0").shape,
            )
        )
        units.append(engine.num_commander_units + engine.num_adversary_units)
    assert len(sizes) == 1, sizes
    assert units[1] == 10 * units[0] and units[2] == 100 * units[0]


@pytest.mark.parametrize("family", sorted(SCALE_FAMILIES))
def test_scale_family_keeps_the_geometry_and_densities(family):
    base, *scaled = (load_scenario(s) for s in family_members(family))
    for factor, config in zip((10, 100), scaled, strict=True):
        length = math.sqrt(factor)
        assert config.map.width == pytest.approx(base.map.width * length, rel=1e-4)
        assert config.asset.position[0] == pytest.approx(base.asset.position[0] * length, rel=1e-4)
        assert config.commander.num_units == factor * base.commander.num_units
        assert config.adversary.num_units == factor * base.adversary.num_units
        for side in ("commander", "adversary"):
            for group, base_group in zip(
                getattr(config, side).spawn, getattr(base, side).spawn, strict=True
            ):
                for i in (0, 1):  # positions and spreads scale with length: same density
                    assert group.mean[i] == pytest.approx(base_group.mean[i] * length, rel=1e-4)
                    assert group.std[i] == pytest.approx(base_group.std[i] * length, rel=1e-4)
                assert group.mean[2:] == base_group.mean[2:]  # headings, speeds unchanged
        assert config.max_cycles == math.ceil(base.max_cycles * length)
        assert config.engagement == base.engagement and config.dynamics == base.dynamics
        # strategy lengths (fronts) and times (wave intervals) scale too; speeds do not
        params, base_params = strategy_params(config), strategy_params(base)
        assert params.speed == base_params.speed
        for key in ("front_width", "converge_distance", "interval"):
            if hasattr(base_params, key):
                expected = getattr(base_params, key) * length
                assert getattr(params, key) == pytest.approx(expected, rel=1e-3), key


@pytest.mark.parametrize("name", sorted(SCALED))
def test_scale_files_pass_the_parallel_api_checker(name):
    # Few cycles: the swarms are still apart, so each step costs tens of milliseconds.
    parallel_api_test(swarm_engagement_v0.parallel_env(scenario=SCALED[name]), num_cycles=4)


@pytest.mark.parametrize("name", sorted(SCALED))
def test_scale_files_pass_torchrl_check_env_specs(name):
    check_env_specs(make_torchrl_env(scenario=SCALED[name], num_envs=1), seed=0)


EPISODE_MEMORY_BOUND_MIB = 2048
"""Growth of the peak resident set allowed for the 10,000 vs 5,000 episode. Measured
(docs/scenarios.md): about 60 MiB over the interpreter's baseline with the numba backend
and about 410 MiB with torch (its dense contact stage). The engine's own guard estimate
for this size is 5.9 GB (a model of the torch backend)."""


@pytest.mark.slow
def test_a_10000_vs_5000_episode_runs_to_its_end_finite_and_within_memory():
    """The whole paper_s1_x100 episode under the heuristic commander.

    Cost with the default backend (numba on a CPU): about 170 decision steps, 19-30 s of
    CPU time (106 s wall when the shared 2-core machine was loaded). With `backend=torch`
    the dense (5,000 x 10,000) contact stage makes it several minutes.
    The memory check uses the process's peak resident set: it can only catch growth
    beyond what earlier tests in the same process already reached.
    """
    engine = SwarmEngagement(SCALED["paper_s1_x100"], num_envs=1, seed=0)
    commander = HeuristicCommander(seed=0)
    cfg = engine.config
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    attackers = engine.num_adversary_units
    done = False
    steps = 0
    while not done:
        out = engine.step(commander(engine))
        steps += 1
        assert torch.isfinite(out.observations["commander"]).all()
        assert torch.isfinite(out.reward).all()
        alive = engine.commander_alive
        assert torch.isfinite(engine.commander_state[alive]).all()
        assert torch.isfinite(engine.adversary_state[engine.adversary_alive]).all()
        done = bool((out.terminated | out.truncated).all())
    totals = engine.episode_totals
    gone = totals["eliminated"] + totals["leaked"] + totals["adversary_exited"]
    assert int(gone[0]) + int(engine.adversary_alive.sum()) == attackers
    assert steps <= cfg.max_cycles
    assert int(totals["eliminated"][0]) > attackers // 2  # it engaged, not just timed out
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    assert peak - before < EPISODE_MEMORY_BOUND_MIB, f"peak grew {peak - before:.0f} MiB"
