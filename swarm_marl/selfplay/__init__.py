"""PSRO-style self-play pieces: meta-solvers, Bradley–Terry ratings, payoff table, plots.

Pure and self-contained (no engine, no torch): the self-play loop composes them.
"""

from swarm_marl.selfplay.payoff import PayoffEntry, PayoffTable, PayoffTableError
from swarm_marl.selfplay.ratings import (
    bradley_terry_from_win_rates,
    expected_score,
    fit_bipartite,
    fit_bradley_terry,
)
from swarm_marl.selfplay.solvers import (
    SOLVER_NAMES,
    MetaSolution,
    expected_value,
    latest,
    mixture_with_anchors,
    nash,
    pfsp,
    solve,
    uniform,
    win_probabilities,
)

__all__ = [
    "SOLVER_NAMES",
    "MetaSolution",
    "PayoffEntry",
    "PayoffTable",
    "PayoffTableError",
    "bradley_terry_from_win_rates",
    "expected_score",
    "expected_value",
    "fit_bipartite",
    "fit_bradley_terry",
    "latest",
    "mixture_with_anchors",
    "nash",
    "pfsp",
    "solve",
    "uniform",
    "win_probabilities",
]
