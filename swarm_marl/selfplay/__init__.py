"""PSRO-style self-play: meta-solvers, Bradley–Terry ratings, payoff table, plots, loop.

The names re-exported here are pure and self-contained (no engine, no torch): the
meta-solver and training-target tables (`META_SOLVERS`, `TRAINING_TARGETS`), ratings and
the payoff table. The loop that composes them with the engine and TD3 training lives in
submodules imported on demand: `selfplay.config` (`SelfPlayConfig`), `selfplay.jobs`
(`Job`, `run_job`, the local executor), `selfplay.ray_jobs` (`RayJobMap`, jobs as Ray
tasks), `selfplay.loop` (`run_selfplay`, the PSRO iteration) and `selfplay.tournament`.
"""

from swarm_marl.selfplay.payoff import PayoffEntry, PayoffTable, PayoffTableError
from swarm_marl.selfplay.ratings import (
    bradley_terry_from_win_rates,
    expected_score,
    fit_bipartite,
    fit_bradley_terry,
)
from swarm_marl.selfplay.solvers import (
    META_SOLVERS,
    SOLVER_NAMES,
    TRAINING_TARGETS,
    MetaSolution,
    alpharank,
    expected_value,
    latest,
    mixture_with_anchors,
    nash,
    pfsp,
    prd,
    rectified,
    solve,
    uniform,
    win_probabilities,
)

__all__ = [
    "META_SOLVERS",
    "SOLVER_NAMES",
    "TRAINING_TARGETS",
    "MetaSolution",
    "PayoffEntry",
    "PayoffTable",
    "PayoffTableError",
    "alpharank",
    "bradley_terry_from_win_rates",
    "expected_score",
    "expected_value",
    "fit_bipartite",
    "fit_bradley_terry",
    "latest",
    "mixture_with_anchors",
    "nash",
    "pfsp",
    "prd",
    "rectified",
    "solve",
    "uniform",
    "win_probabilities",
]
