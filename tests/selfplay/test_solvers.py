"""Meta-solvers against games solved by hand, closed forms and the PFSP formulas.

The comparisons with OpenSpiel's own implementations are in test_solvers_reference.py.
"""

from __future__ import annotations

import itertools
from decimal import Decimal, localcontext

import numpy as np
import pytest

from swarm_marl.selfplay import solvers
from swarm_marl.selfplay.solvers import (
    latest,
    mixture_with_anchors,
    nash,
    pfsp,
    solve,
    uniform,
    win_probabilities,
)

ROCK_PAPER_SCISSORS = np.array([[0.0, -1.0, 1.0], [1.0, 0.0, -1.0], [-1.0, 1.0, 0.0]])


def test_nash_rock_paper_scissors_is_uniform_with_value_zero() -> None:
    p, q, value = nash(ROCK_PAPER_SCISSORS)
    np.testing.assert_allclose(p, np.full(3, 1 / 3), atol=1e-9)
    np.testing.assert_allclose(q, np.full(3, 1 / 3), atol=1e-9)
    assert value == pytest.approx(0.0, abs=1e-12)


def test_nash_rectangular_game_solved_by_hand() -> None:
    # M = [[3, -1, 2], [-2, 4, 1]], commander p = (x, 1 - x). Columns pay 5x - 2,
    # 4 - 5x and 1 + x; the lower envelope peaks where 5x - 2 = 4 - 5x: x = 3/5, value 1,
    # and column 3 pays 1.6 > 1 there, so the adversary never plays it. Adversary
    # q = (y, 1 - y, 0) makes both rows pay 1: 4y - 1 = 4 - 6y, y = 1/2.
    payoff = np.array([[3.0, -1.0, 2.0], [-2.0, 4.0, 1.0]])
    p, q, value = nash(payoff)
    np.testing.assert_allclose(p, [0.6, 0.4], atol=1e-9)
    np.testing.assert_allclose(q, [0.5, 0.5, 0.0], atol=1e-9)
    assert q[2] == 0.0
    assert value == pytest.approx(1.0, abs=1e-9)


def test_nash_transposed_game_swaps_roles() -> None:
    payoff = np.array([[3.0, -1.0, 2.0], [-2.0, 4.0, 1.0]])
    p, q, value = nash(-payoff.T)
    np.testing.assert_allclose(p, [0.5, 0.5, 0.0], atol=1e-9)
    np.testing.assert_allclose(q, [0.6, 0.4], atol=1e-9)
    assert value == pytest.approx(-1.0, abs=1e-9)


def test_strictly_dominated_strategy_gets_zero_weight() -> None:
    # Row 3 is row 1 minus 1 everywhere: strictly dominated, never in an equilibrium.
    payoff = np.vstack([ROCK_PAPER_SCISSORS, ROCK_PAPER_SCISSORS[0] - 1.0])
    p, q, value = nash(payoff)
    assert p[3] == 0.0
    np.testing.assert_allclose(p[:3], np.full(3, 1 / 3), atol=1e-9)
    np.testing.assert_allclose(q, np.full(3, 1 / 3), atol=1e-9)
    assert value == pytest.approx(0.0, abs=1e-9)


def test_one_by_one_and_single_row_or_column() -> None:
    assert nash(np.array([[2.5]])) == (pytest.approx([1.0]), pytest.approx([1.0]), 2.5)
    p, q, value = nash(np.array([[1.0, -2.0, 0.5]]))
    np.testing.assert_allclose(q, [0.0, 1.0, 0.0])
    assert value == pytest.approx(-2.0)
    p, q, value = nash(np.array([[1.0], [3.0], [2.0]]))
    np.testing.assert_allclose(p, [0.0, 1.0, 0.0])
    assert value == pytest.approx(3.0)


def test_degenerate_games_break_ties_toward_uniform() -> None:
    constant = np.full((3, 4), 7.0)
    p, q, value = nash(constant)
    np.testing.assert_allclose(p, np.full(3, 1 / 3))
    np.testing.assert_allclose(q, np.full(4, 1 / 4))
    assert value == pytest.approx(7.0)
    # Duplicated policies share weight equally, whatever the LP vertex would pick.
    duplicated = np.array([[1.0, 2.0], [1.0, 2.0], [3.0, -1.0], [3.0, -1.0]])
    p, q, value = nash(duplicated)
    np.testing.assert_allclose(p, [0.4, 0.4, 0.1, 0.1], atol=1e-9)
    np.testing.assert_allclose(q, [0.6, 0.4], atol=1e-9)
    assert value == pytest.approx(1.4)


@pytest.mark.parametrize("scale", [1e-4, 1.0, 1e5], ids=["tiny", "unit", "huge"])
def test_nash_is_an_equilibrium_on_random_games(scale: float) -> None:
    rng = np.random.default_rng(3)
    for _ in range(40):
        n_rows, n_cols = rng.integers(1, 9, size=2)
        payoff = scale * rng.integers(-3, 4, size=(n_rows, n_cols)).astype(float)
        p, q, value = nash(payoff)
        assert p.sum() == pytest.approx(1.0) and q.sum() == pytest.approx(1.0)
        assert np.all(p >= 0.0) and np.all(q >= 0.0)
        # Neither side gains by deviating: best-response payoffs bracket the value.
        tolerance = 1e-8 * max(np.ptp(payoff), scale)
        assert (p @ payoff).min() >= value - tolerance
        assert (payoff @ q).max() <= value + tolerance


def test_nash_is_deterministic_and_rejects_missing_entries() -> None:
    payoff = np.random.default_rng(0).normal(size=(6, 5))
    first, second = nash(payoff), nash(payoff.copy())
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)
    payoff[2, 3] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        nash(payoff)
    with pytest.raises(ValueError, match="2-D"):
        nash(np.zeros(3))


def test_uniform_and_latest() -> None:
    np.testing.assert_allclose(uniform(4), [0.25] * 4)
    np.testing.assert_array_equal(latest(3), [0.0, 0.0, 1.0])
    np.testing.assert_array_equal(latest(1), [1.0])
    with pytest.raises(ValueError):
        uniform(0)


def test_pfsp_weights_follow_their_formulas() -> None:
    x = np.array([0.0, 0.25, 0.5, 0.9, 1.0])
    squared = (1 - x) ** 2
    variance = x * (1 - x)
    np.testing.assert_allclose(pfsp(x, "squared"), squared / squared.sum())
    np.testing.assert_allclose(pfsp(x, "variance"), variance / variance.sum())
    # All-zero weights (learner beats everyone; or all extremes for variance) -> uniform.
    np.testing.assert_allclose(pfsp(np.ones(3), "squared"), np.full(3, 1 / 3))
    np.testing.assert_allclose(pfsp(np.array([0.0, 1.0]), "variance"), [0.5, 0.5])
    with pytest.raises(ValueError, match="allowed"):
        pfsp(x, "cubic")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        pfsp(np.array([0.5, 1.5]))


def test_win_probabilities_logistic_and_sides() -> None:
    returns = np.array([-2.0, 0.0, 2.0])
    commander = win_probabilities(returns, scale=2.0)
    np.testing.assert_allclose(commander, 1.0 / (1.0 + np.exp(-returns / 2.0)))
    adversary = win_probabilities(returns, scale=2.0, learner="adversary")
    np.testing.assert_allclose(adversary, 1.0 - commander)
    assert win_probabilities(np.array([1.0]), 1.0, reference=1.0)[0] == pytest.approx(0.5)
    assert np.all(np.isfinite(win_probabilities(np.array([-1e6, 1e6]), 1e-3)))
    with pytest.raises(ValueError, match="scale"):
        win_probabilities(returns, scale=0.0)


def test_mixture_with_anchors_sums_to_one() -> None:
    mixed = mixture_with_anchors(np.array([0.2, 0.8]), anchor_weight=0.25, n_anchors=5)
    assert mixed.shape == (7,)
    assert mixed.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(mixed[:2], [0.15, 0.6])
    np.testing.assert_allclose(mixed[2:], np.full(5, 0.05))
    np.testing.assert_allclose(mixture_with_anchors(np.array([1.0]), 0.3, 0), [1.0])
    np.testing.assert_allclose(mixture_with_anchors(np.array([]), 0.3, 2), [0.5, 0.5])
    with pytest.raises(ValueError, match="anchor_weight"):
        mixture_with_anchors(np.array([1.0]), 1.5, 1)
    with pytest.raises(ValueError, match="probability"):
        mixture_with_anchors(np.array([0.5, 0.6]), 0.1, 1)


def test_solve_dispatches_by_name() -> None:
    payoff = np.array([[3.0, -1.0, 2.0], [-2.0, 4.0, 1.0]])
    result = solve("nash", payoff)
    np.testing.assert_allclose(result.commander, [0.6, 0.4], atol=1e-9)
    assert result.value == pytest.approx(1.0)
    np.testing.assert_allclose(solve("uniform", payoff).adversary, np.full(3, 1 / 3))
    newest = solve("latest", payoff)
    assert newest.value == pytest.approx(payoff[-1, -1])

    weighted = solve("pfsp", payoff, win_scale=2.0)
    commander_wins = win_probabilities(payoff[-1], 2.0)  # newest commander vs adversaries
    adversary_wins = win_probabilities(payoff[:, -1], 2.0, learner="adversary")
    np.testing.assert_allclose(weighted.adversary, pfsp(commander_wins))
    np.testing.assert_allclose(weighted.commander, pfsp(adversary_wins))

    with pytest.raises(ValueError) as unknown:
        solve("alphazero", payoff)
    assert str(unknown.value) == (
        "unknown meta-solver 'alphazero'; allowed: "
        "['nash', 'uniform', 'latest', 'pfsp', 'alpharank', 'prd', 'rectified']"
    )


def test_uniform_and_latest_tolerate_missing_entries() -> None:
    payoff = np.array([[np.nan, 1.0], [2.0, 3.0]])
    assert solve("latest", payoff).value == pytest.approx(3.0)
    assert np.isnan(solve("uniform", payoff).value)
    with pytest.raises(ValueError, match="non-finite"):
        solve("pfsp", np.array([[1.0, np.nan]]))
    assert solvers.SOLVER_NAMES == (
        "nash",
        "uniform",
        "latest",
        "pfsp",
        "alpharank",
        "prd",
        "rectified",
    )
    assert tuple(solvers.META_SOLVERS) == solvers.SOLVER_NAMES


# ---------------------------------------------------------------- ties
NEAR_TIE = np.array([[3.129e-7], [3.278e-7]])  # two commanders 1.5e-8 apart: a tie
BIASED_RPS = np.array([[0.0, -0.25, 0.5], [0.25, 0.0, -0.05], [-0.5, 0.05, 0.0]])
BIASED_RPS_NASH = np.array([1.0, 10.0, 5.0]) / 16.0  # both players (antisymmetric game)


def test_tie_snapped_joins_entries_by_single_linkage() -> None:
    column = np.array([[5.0], [0.0], [1.2e-6], [0.5e-6], [5.0], [-3.0]])
    snapped = solvers.tie_snapped(column, 1e-6, within="column")
    # 0, 0.5e-6 and 1.2e-6 are linked by gaps <= 1e-6 (though 1.2e-6 apart): one group.
    assert np.unique(snapped[[1, 2, 3], 0]).size == 1
    assert snapped[1, 0] == pytest.approx(1.7e-6 / 3, rel=1e-15)
    np.testing.assert_array_equal(snapped[[0, 4, 5], 0], [5.0, 5.0, -3.0])  # unchanged
    np.testing.assert_array_equal(solvers.tie_snapped(column, 0.0, within="column"), column)
    np.testing.assert_array_equal(solvers.tie_snapped(column, 1e-7, within="column"), column)
    # The adversary's view compares the entries of a row; columns are then untouched.
    np.testing.assert_array_equal(solvers.tie_snapped(column, 1e-6, within="row"), column)
    row = solvers.tie_snapped(column.T, 1e-6, within="row")
    np.testing.assert_array_equal(row, snapped.T)


def test_default_tie_tolerance_is_relative_above_unit_returns() -> None:
    assert solvers.tie_tolerance_for(np.array([[0.5, -0.1]])) == 1e-6
    assert solvers.tie_tolerance_for(np.array([[-300.0, 2.0]])) == pytest.approx(3e-4)
    assert solvers.tie_tolerance_for(np.array([[np.nan, 40.0]])) == pytest.approx(4e-5)
    assert solvers.tie_tolerance_for(np.array([[1.0]]), 0.25) == 0.25
    with pytest.raises(ValueError, match="tie_tolerance"):
        solvers.tie_tolerance_for(np.array([[1.0]]), -1.0)


@pytest.mark.parametrize("name", solvers.SOLVER_NAMES)
def test_every_solver_shares_weight_between_near_tied_strategies(name: str) -> None:
    commander = solve(name, NEAR_TIE).commander
    adversary = solve(name, NEAR_TIE.T).adversary
    if name == "latest":
        # All weight on the newest policy by definition, ties or not: nothing to change.
        np.testing.assert_array_equal(commander, [0.0, 1.0])
        np.testing.assert_array_equal(adversary, [0.0, 1.0])
        return
    np.testing.assert_array_equal(commander, [0.5, 0.5])
    np.testing.assert_array_equal(adversary, [0.5, 0.5])


def test_without_a_tolerance_the_near_tie_is_a_strict_preference() -> None:
    np.testing.assert_array_equal(nash(NEAR_TIE, tie_tolerance=0.0)[0], [0.0, 1.0])
    np.testing.assert_array_equal(nash(NEAR_TIE.T, tie_tolerance=0.0)[1], [1.0, 0.0])
    np.testing.assert_array_equal(solve("nash", NEAR_TIE, tie_tolerance=0.0).commander, [0, 1])
    assert solvers.alpharank(NEAR_TIE, alpha=1e9, tie_tolerance=0.0).commander[1] > 0.99


@pytest.mark.parametrize("name", ["nash", "alpharank", "prd", "pfsp", "rectified"])
def test_near_duplicate_policies_share_weight(name: str) -> None:
    # The game of test_degenerate_games_break_ties_toward_uniform, duplicates off by 1e-9.
    duplicated = np.array([[1.0, 2.0], [1.0, 2.0], [3.0, -1.0], [3.0, -1.0]])
    near = duplicated + np.array([[0.0, 0.0], [1e-9, -1e-9], [0.0, 0.0], [-1e-9, 2e-9]])
    options = {"prd_iterations": 2000, "alpharank_alpha": 10.0}
    exact, perturbed = solve(name, duplicated, **options), solve(name, near, **options)
    np.testing.assert_allclose(perturbed.commander, exact.commander, atol=1e-12)
    # Equal up to round-off (α-Rank's elimination does not treat the pair symmetrically).
    assert perturbed.commander[0] == pytest.approx(perturbed.commander[1], abs=1e-12)
    assert perturbed.commander[2] == pytest.approx(perturbed.commander[3], abs=1e-12)
    np.testing.assert_allclose(perturbed.adversary, exact.adversary, atol=1e-12)
    # The value is that of the matrix as given.
    expected = perturbed.commander @ near @ perturbed.adversary
    assert perturbed.value == pytest.approx(expected, abs=1e-15)
    if name == "nash":
        np.testing.assert_allclose(perturbed.commander, [0.4, 0.4, 0.1, 0.1], atol=1e-9)


# ---------------------------------------------------------------- α-Rank
def _tree_theorem_2x2(payoff: np.ndarray, alpha: float, m: int) -> np.ndarray:
    """α-Rank profile distribution of a 2x2 game by the Markov chain tree theorem, in
    50-digit decimals: pi_s is proportional to the sum, over spanning trees directed
    towards s, of the product of their transition probabilities."""
    with localcontext() as context:
        context.prec = 50
        return _tree_theorem_weights(payoff, alpha, m)


def _tree_theorem_weights(payoff: np.ndarray, alpha: float, m: int) -> np.ndarray:
    one = Decimal(1)

    def rho(gain: float) -> Decimal:  # fixation probability, the textbook formula
        u = Decimal(alpha) * Decimal(gain)
        if u == 0:
            return one / m
        return (one - (-u).exp()) / (one - (-m * u).exp())

    profiles = [(0, 0), (0, 1), (1, 0), (1, 1)]
    rate = {}
    for i, j in profiles:  # eta = 1 / ((2 - 1) + (2 - 1))
        rate[(i, j), (1 - i, j)] = rho(payoff[1 - i, j] - payoff[i, j]) / 2
        rate[(i, j), (i, 1 - j)] = rho(payoff[i, j] - payoff[i, 1 - j]) / 2
    weights = []
    for root in profiles:
        others = [s for s in profiles if s != root]
        total = Decimal(0)
        for choice in itertools.product((0, 1), repeat=3):
            parent = {
                s: ((1 - s[0], s[1]) if c == 0 else (s[0], 1 - s[1]))
                for s, c in zip(others, choice, strict=True)
            }
            if not all(_reaches(s, root, parent) for s in others):
                continue
            product = one
            for s in others:
                product *= rate[s, parent[s]]
            total += product
        weights.append(total)
    norm = sum(weights)
    return np.array([float(w / norm) for w in weights]).reshape(2, 2)


def _reaches(state, root, parent) -> bool:
    for _ in range(len(parent) + 1):
        if state == root:
            return True
        state = parent[state]
    return False


TWO_BY_TWO = {
    "matching pennies": np.array([[1.0, -1.0], [-1.0, 1.0]]),
    "unequal pennies": np.array([[2.0, -1.0], [-1.0, 1.0]]),
    "saddle point": np.array([[3.0, 1.0], [2.0, 0.0]]),
    "random": np.random.default_rng(11).normal(size=(2, 2)),
    "one tie": np.array([[1.0, 1.0], [-0.5, 2.0]]),
}


@pytest.mark.parametrize("game", TWO_BY_TWO, ids=list(TWO_BY_TWO))
@pytest.mark.parametrize(("alpha", "m"), [(0.3, 50), (2.0, 5), (20.0, 50)])
def test_alpharank_two_by_two_matches_the_markov_chain_tree_theorem(
    game: str, alpha: float, m: int
) -> None:
    payoff = TWO_BY_TWO[game]
    expected = _tree_theorem_2x2(payoff, alpha, m)
    ranked = solvers.alpharank(payoff, alpha=alpha, population_size=m)
    np.testing.assert_allclose(ranked.profiles, expected, rtol=1e-9, atol=1e-300)
    np.testing.assert_allclose(ranked.commander, expected.sum(axis=1), atol=1e-12)
    np.testing.assert_allclose(ranked.adversary, expected.sum(axis=0), atol=1e-12)
    assert ranked.alpha == alpha
    if game == "matching pennies":  # the cycle is symmetric: every profile alike
        np.testing.assert_allclose(ranked.profiles, np.full((2, 2), 0.25), atol=1e-12)


@pytest.mark.parametrize("alpha", [0.1, 10.0, "auto"])
def test_alpharank_rock_paper_scissors_is_uniform(alpha: float | str) -> None:
    ranked = solvers.alpharank(ROCK_PAPER_SCISSORS, alpha=alpha)
    np.testing.assert_allclose(ranked.commander, np.full(3, 1 / 3), atol=1e-12)
    np.testing.assert_allclose(ranked.adversary, np.full(3, 1 / 3), atol=1e-12)
    # Relabelling R -> P -> S for both players maps the game to itself, so pi too.
    shifted = np.roll(np.roll(ranked.profiles, 1, axis=0), 1, axis=1)
    np.testing.assert_allclose(shifted, ranked.profiles, atol=1e-12)
    assert ranked.profiles.sum() == pytest.approx(1.0)


def test_alpharank_strategy_worse_than_every_other_loses_its_mass() -> None:
    # A commander worse than each other one against every adversary is only entered by
    # a downhill mutation, whose fixation probability dies exponentially in alpha.
    payoff = np.vstack([ROCK_PAPER_SCISSORS, [-2.0, -2.0, -2.0]])
    mass = [solvers.alpharank(payoff, alpha=a).commander[3] for a in (0.1, 1.0, 10.0)]
    assert 1e-4 < mass[0] < 1e-3
    assert mass[1] < 1e-20
    assert mass[2] < 1e-200
    ranked = solvers.alpharank(payoff)
    assert ranked.commander[3] < 1e-12
    np.testing.assert_allclose(ranked.commander[:3], np.full(3, 1 / 3), atol=1e-12)
    np.testing.assert_allclose(ranked.adversary, np.full(3, 1 / 3), atol=1e-12)


def test_alpharank_auto_stops_where_the_distribution_stops_changing() -> None:
    rng = np.random.default_rng(4)
    for payoff in (BIASED_RPS, rng.normal(size=(3, 4)), rng.normal(size=(4, 2))):
        ranked = solvers.alpharank(payoff)
        half = solvers.alpharank(payoff, alpha=ranked.alpha / 2).profiles
        quarter = solvers.alpharank(payoff, alpha=ranked.alpha / 4).profiles
        assert np.allclose(ranked.profiles, half, rtol=1e-5, atol=1e-8)
        assert not np.allclose(half, quarter, rtol=1e-5, atol=1e-8)
        # The sweep starts at 1e-4 per unit of payoff span: the same ranking at any scale.
        scaled = solvers.alpharank(1000.0 * payoff)
        assert scaled.alpha == pytest.approx(ranked.alpha / 1000.0, rel=1e-12)
        np.testing.assert_allclose(scaled.profiles, ranked.profiles, atol=1e-12)


def test_alpharank_one_profile_and_bad_options() -> None:
    single = solvers.alpharank(np.array([[4.0]]))
    assert single.profiles.tolist() == [[1.0]] and single.commander.tolist() == [1.0]
    row = solvers.alpharank(np.array([[1.0, -1.0, 0.0]]), alpha=50.0)
    assert row.adversary.argmax() == 1 and row.adversary[1] > 0.99
    for alpha in (0.0, -1.0, float("inf"), "big"):
        with pytest.raises(ValueError, match="alpha"):
            solvers.alpharank(ROCK_PAPER_SCISSORS, alpha=alpha)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="population_size"):
        solvers.alpharank(ROCK_PAPER_SCISSORS, population_size=1)


def test_stationary_distribution_and_undetermined_chains() -> None:
    rng = np.random.default_rng(2)
    rates = rng.random((6, 6)) / 6
    np.fill_diagonal(rates, 0.0)
    chain = rates + np.diag(1.0 - rates.sum(axis=1))
    values, vectors = np.linalg.eig(chain.T)
    expected = np.real(vectors[:, np.argmin(np.abs(values - 1.0))])
    np.testing.assert_allclose(solvers._stationary(rates), expected / expected.sum(), atol=1e-12)
    # Transient states get no mass; two closed classes leave the distribution open.
    absorbing = np.zeros((3, 3))
    absorbing[0, 1] = absorbing[2, 1] = 0.5
    np.testing.assert_array_equal(solvers._stationary(absorbing), [0.0, 1.0, 0.0])
    absorbing[1, 1] = 0.0
    absorbing[2, 1] = 0.0
    absorbing[0, 2] = 0.5
    assert solvers._stationary(absorbing) is None
    # Rates 1e-250 apart keep their relative accuracy (GTH): pi = (1, 1e-250) / norm.
    tiny = np.array([[0.0, 1e-250], [1.0, 0.0]])
    assert solvers._stationary(tiny)[1] == pytest.approx(1e-250, rel=1e-12)


# ---------------------------------------------------------------- projected replicator dynamics
UNEQUAL_PENNIES = np.array([[2.0, -1.0], [-1.0, 1.0]])  # Nash p = q = (2/5, 3/5), value 1/5


def test_prd_approaches_known_equilibria() -> None:
    p, q, value = solvers.prd(ROCK_PAPER_SCISSORS)  # uniform start is the equilibrium
    np.testing.assert_allclose(p, np.full(3, 1 / 3), atol=1e-12)
    np.testing.assert_allclose(q, np.full(3, 1 / 3), atol=1e-12)
    # Time averages of replicator orbits close in on the equilibrium (slowly, and only
    # while dt is small: dt = 1e-2 leaves a bias of ~7e-3 in the pennies game).
    p, q, value = solvers.prd(BIASED_RPS, iterations=5_000_000)
    np.testing.assert_allclose(p, BIASED_RPS_NASH, atol=1e-3)
    np.testing.assert_allclose(q, BIASED_RPS_NASH, atol=1e-3)
    assert value == pytest.approx(0.0, abs=1e-12)  # antisymmetric game, p = q
    p, q, value = solvers.prd(UNEQUAL_PENNIES, iterations=1_000_000)
    np.testing.assert_allclose(p, [0.4, 0.6], atol=1e-3)
    np.testing.assert_allclose(q, [0.4, 0.6], atol=1e-3)
    assert value == pytest.approx(0.2, abs=1e-4)
    # The default horizon (1e5 steps of 1e-3) is only on the way there.
    p, _, _ = solvers.prd(BIASED_RPS)
    assert 2e-3 < np.abs(p - BIASED_RPS_NASH).max() < 2e-2


def test_prd_average_approaches_the_lp_nash_on_random_games() -> None:
    rng = np.random.default_rng(5)
    for _ in range(6):
        payoff = rng.normal(size=tuple(rng.integers(2, 6, size=2)))
        p_lp, q_lp, value_lp = nash(payoff)
        gaps = []
        for iterations in (100_000, 1_000_000):
            p, q, value = solvers.prd(payoff, iterations=iterations)
            gaps.append((payoff @ q).max() - (p @ payoff).min())  # exploitability
        assert gaps[1] < 5e-3 and gaps[1] < gaps[0] / 3
        assert value == pytest.approx(value_lp, abs=5e-3)
        # Strategies outside the LP support fade out.
        assert p[p_lp == 0.0].max(initial=0.0) < 2e-2
        assert q[q_lp == 0.0].max(initial=0.0) < 2e-2


def test_prd_dominated_strategy_sinks_to_the_exploration_floor() -> None:
    payoff = np.vstack([ROCK_PAPER_SCISSORS, ROCK_PAPER_SCISSORS[0] - 1.0])
    p, _, _ = solvers.prd(payoff)
    assert 1e-3 < p[3] < 5e-3  # the average still holds the early trajectory
    p_long, _, _ = solvers.prd(payoff, iterations=1_000_000)
    assert p_long[3] < p[3] / 5
    p_end, _, _ = solvers.prd(payoff, average_last=100)
    assert p_end[3] == pytest.approx(solvers.PRD_GAMMA, rel=1e-9)
    p_end, _, _ = solvers.prd(payoff, average_last=100, gamma=0.0)
    assert p_end[3] < 1e-15  # e^-100 by now, but for round-off in the projection


def test_prd_options() -> None:
    p, q, _ = solvers.prd(BIASED_RPS, iterations=0)
    np.testing.assert_array_equal(p, np.full(3, 1 / 3))
    np.testing.assert_array_equal(q, np.full(3, 1 / 3))
    whole = solvers.prd(BIASED_RPS, iterations=500)[0]
    last = solvers.prd(BIASED_RPS, iterations=500, average_last=501)[0]
    np.testing.assert_allclose(last, whole, atol=1e-15)
    assert not np.allclose(solvers.prd(BIASED_RPS, iterations=500, average_last=10)[0], whole)
    for bad in ({"dt": 0.0}, {"gamma": 0.5}, {"iterations": -1}, {"average_last": 0}):
        with pytest.raises(ValueError, match="prd"):
            solvers.prd(BIASED_RPS, **bad)  # type: ignore[arg-type]


# ---------------------------------------------------------------- rectified Nash
def test_rectified_biased_rock_paper_scissors_by_hand() -> None:
    # Nash (1, 10, 5)/16 both. Column j is beaten or tied (M >= 0) by rows {0, 1}, {1, 2},
    # {0, 2}: p-mass 11/16, 15/16, 6/16, so w = q * (11, 15, 6) = (11, 150, 30) / 191.
    # By antisymmetry the commander mixture is the same.
    p, q, value = solvers.rectified(BIASED_RPS)
    np.testing.assert_allclose(q, np.array([11.0, 150.0, 30.0]) / 191.0, atol=1e-12)
    np.testing.assert_allclose(p, np.array([11.0, 150.0, 30.0]) / 191.0, atol=1e-12)
    assert value == pytest.approx(p @ BIASED_RPS @ q)
    p, q, _ = solvers.rectified(ROCK_PAPER_SCISSORS)  # each column: a tie and a win
    np.testing.assert_allclose(p, np.full(3, 1 / 3), atol=1e-12)


def test_rectified_rectangular_game_and_reference_by_hand() -> None:
    # Nash p = (0.6, 0.4), q = (0.5, 0.5, 0) (test_nash_rectangular_game_solved_by_hand).
    payoff = np.array([[3.0, -1.0, 2.0], [-2.0, 4.0, 1.0]])
    p, q, _ = solvers.rectified(payoff)
    # Column 0 is beaten by commander 0 (mass 0.6), column 1 by commander 1 (0.4).
    np.testing.assert_allclose(q, [0.6, 0.4, 0.0], atol=1e-12)
    # Commander 0 loses to adversary 1 (q 0.5), commander 1 to adversary 0 (0.5).
    np.testing.assert_allclose(p, [0.6, 0.4], atol=1e-12)
    # Reference -1.5: column 1 is beaten by both commanders (mass 1), column 0 by
    # commander 0: q ~ (0.5 * 0.6, 0.5 * 1) = (0.375, 0.625). The adversaries keep a
    # return <= -1.5 only against commander 1 (column 0): p = (0, 1).
    p, q, _ = solvers.rectified(payoff, win_reference=-1.5)
    np.testing.assert_allclose(q, [0.375, 0.625, 0.0], atol=1e-12)
    np.testing.assert_allclose(p, [0.0, 1.0], atol=1e-12)
    # The same through solve, whose win_scale does not matter (win probability >= 0.5).
    solved = solve("rectified", payoff, win_reference=-1.5, win_scale=0.01)
    np.testing.assert_allclose(solved.adversary, [0.375, 0.625, 0.0], atol=1e-12)


def test_rectified_falls_back_to_nash_when_nothing_is_beaten() -> None:
    payoff = np.array([[-1.0, -2.0], [-3.0, -1.0]])  # the commanders never reach 0
    p_nash, q_nash, _ = nash(payoff)
    p, q, _ = solvers.rectified(payoff)
    np.testing.assert_allclose(q, q_nash, atol=1e-12)  # fallback: nothing beaten
    np.testing.assert_allclose(p, p_nash, atol=1e-12)  # the adversaries beat everyone
    p, q, _ = solvers.rectified(payoff, win_reference=-10.0)  # now nobody loses for them
    np.testing.assert_allclose(p, p_nash, atol=1e-12)


def test_rectified_counts_a_return_within_tolerance_of_the_reference_as_a_tie() -> None:
    # Nash p ~ (1/2, 1/2), q ~ (3/4, 1/4). Column 0 = (-1e-9, 1): commander 0 ties
    # (within 1e-6), so column 0 keeps mass 1 and column 1 (2, -1) keeps 1/2:
    # q ~ (0.75, 0.125) / 0.875 = (6/7, 1/7). Without the tolerance commander 0 loses
    # column 0: q ~ (0.375, 0.125) / 0.5 = (3/4, 1/4).
    payoff = np.array([[-1e-9, 2.0], [1.0, -1.0]])
    np.testing.assert_allclose(solvers.rectified(payoff)[1], [6 / 7, 1 / 7], atol=1e-8)
    np.testing.assert_allclose(
        solvers.rectified(payoff, tie_tolerance=0.0)[1], [0.75, 0.25], atol=1e-8
    )


# ---------------------------------------------------------------- solve() options
def test_solve_passes_each_solver_its_options() -> None:
    payoff = np.random.default_rng(8).normal(size=(3, 4))
    ranked = solvers.alpharank(payoff, alpha=3.0, population_size=10)
    solved = solve("alpharank", payoff, alpharank_alpha=3.0, alpharank_population=10)
    np.testing.assert_array_equal(solved.commander, ranked.commander)
    np.testing.assert_array_equal(solved.adversary, ranked.adversary)
    assert solved.value == pytest.approx(ranked.commander @ payoff @ ranked.adversary)
    assert not np.allclose(solve("alpharank", payoff).commander, ranked.commander)

    options = {"iterations": 1000, "dt": 1e-2, "gamma": 1e-4, "average_last": 10}
    p, q, value = solvers.prd(payoff, **options)
    solved = solve("prd", payoff, **{f"prd_{k}": v for k, v in options.items()})
    np.testing.assert_array_equal(solved.commander, p)
    np.testing.assert_array_equal(solved.adversary, q)
    assert solved.value == value
    p, q, value = solvers.rectified(payoff, win_reference=0.3)
    solved = solve("rectified", payoff, win_reference=0.3)
    np.testing.assert_array_equal(solved.adversary, q)
    assert solve("nash", payoff, tie_tolerance=0.0).value == pytest.approx(nash(payoff)[2])
