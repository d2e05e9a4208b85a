"""α-Rank and projected replicator dynamics against OpenSpiel's implementations.

OpenSpiel (``open_spiel``, the dev extra) is the oracle: ``egt.alpharank.compute`` and
``sweep_pi_vs_alpha`` on the two-population game ``[M, -M]``, psro_v2's
``get_alpharank_marginals``, and ``algorithms.projected_replicator_dynamics``. The whole
module is skipped where OpenSpiel is not installed.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from swarm_marl.selfplay import solvers

pytest.importorskip("open_spiel")
from open_spiel.python.algorithms import projected_replicator_dynamics
from open_spiel.python.egt import alpharank

RPS = np.array([[0.0, -1.0, 1.0], [1.0, 0.0, -1.0], [-1.0, 1.0, 0.0]])
_RNG = np.random.default_rng(7)
GAMES = {
    "rock paper scissors": RPS,
    "biased rock paper scissors": np.array(
        [[0.0, -0.25, 0.5], [0.25, 0.0, -0.05], [-0.5, 0.05, 0.0]]
    ),
    "unequal pennies": np.array([[2.0, -1.0], [-1.0, 1.0]]),
    # Row 3 = row 0 - 1: dominated by row 0 only, so α-Rank keeps some mass on it (it
    # is an improving move from row 1 against column 2); OpenSpiel agrees.
    "dominated by one": np.vstack([RPS, RPS[0] - 1.0]),
    "worst everywhere": np.vstack([RPS, [-2.0, -2.0, -2.0]]),
    "normal 3x4": _RNG.normal(size=(3, 4)),
    "normal 5x2": _RNG.normal(size=(5, 2)),
    "integer 4x4 with ties": _RNG.integers(-2, 3, size=(4, 4)).astype(float),
}


def _openspiel_alpharank(payoff: np.ndarray, **options) -> np.ndarray:
    with warnings.catch_warnings():  # its fixation formula overflows to a harmless 0
        warnings.simplefilter("ignore", RuntimeWarning)
        return alpharank.compute([payoff, -payoff], **options)[2]


@pytest.mark.parametrize("game", GAMES, ids=list(GAMES))
def test_alpharank_matches_openspiel_at_fixed_alpha(game: str) -> None:
    from open_spiel.python.algorithms.psro_v2 import utils as psro_utils

    payoff = GAMES[game]
    for alpha in (0.5, 5.0, 50.0):
        for m in (10, 50):
            expected = _openspiel_alpharank(payoff, m=m, alpha=alpha)
            ranked = solvers.alpharank(payoff, alpha=alpha, population_size=m)
            # Measured: at most 2e-14 on these games.
            np.testing.assert_allclose(ranked.profiles.ravel(), expected, atol=1e-12)
            commander, adversary = psro_utils.get_alpharank_marginals([payoff, -payoff], expected)
            np.testing.assert_allclose(ranked.commander, commander, atol=1e-12)
            np.testing.assert_allclose(ranked.adversary, adversary, atol=1e-12)
    if game == "dominated by one":
        assert solvers.alpharank(payoff, alpha=50.0).commander[3] > 0.04


# Games of payoff span 1, where OpenSpiel's sweep (which starts at α = 1e-4 whatever
# the scale) and ours (1e-4 per unit of span) take the same steps; on "normal 3x4"
# OpenSpiel's eigen-solver stops early (reducible in its test), ours goes on.
SWEEP_GAMES = [g for g in GAMES if g != "normal 3x4"]


@pytest.mark.parametrize("game", SWEEP_GAMES, ids=SWEEP_GAMES)
def test_alpharank_auto_matches_openspiels_alpha_sweep(game: str) -> None:
    payoff = GAMES[game] / np.ptp(GAMES[game])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        expected, alpha = alpharank.sweep_pi_vs_alpha([payoff, -payoff], m=50, return_alpha=True)
    ranked = solvers.alpharank(payoff)
    assert ranked.alpha == pytest.approx(alpha, rel=1e-12)
    np.testing.assert_allclose(ranked.profiles.ravel(), expected, atol=1e-12)


PRD_CASES = {
    "defaults": {},
    "window": {"average_over_last_n_strategies": 300},
    "large steps": {"prd_dt": 1e-2, "prd_gamma": 1e-3},
    "no exploration": {"prd_gamma": 0.0, "average_over_last_n_strategies": 1},
}


@pytest.mark.parametrize("case", PRD_CASES, ids=list(PRD_CASES))
def test_prd_matches_openspiel(case: str) -> None:
    options = {"prd_iterations": 600, **PRD_CASES[case]}
    ours = {
        "iterations": options["prd_iterations"],
        "dt": options.get("prd_dt", solvers.PRD_DT),
        "gamma": options.get("prd_gamma", solvers.PRD_GAMMA),
        "average_last": options.get("average_over_last_n_strategies"),
    }
    for game in ("biased rock paper scissors", "dominated by one", "normal 3x4", "normal 5x2"):
        payoff = GAMES[game]
        expected = projected_replicator_dynamics.projected_replicator_dynamics(
            [payoff, -payoff], **options
        )
        p, q, _ = solvers.prd(payoff, **ours)
        # Measured: at most 6e-16 (the same arithmetic in another order).
        np.testing.assert_allclose(p, expected[0], atol=1e-12)
        np.testing.assert_allclose(q, expected[1], atol=1e-12)
