"""Meta-solvers against games solved by hand and the PFSP formulas."""

from __future__ import annotations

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

    with pytest.raises(ValueError, match=r"allowed: \['nash', 'uniform', 'latest', 'pfsp'\]"):
        solve("alpharank", payoff)


def test_uniform_and_latest_tolerate_missing_entries() -> None:
    payoff = np.array([[np.nan, 1.0], [2.0, 3.0]])
    assert solve("latest", payoff).value == pytest.approx(3.0)
    assert np.isnan(solve("uniform", payoff).value)
    with pytest.raises(ValueError, match="non-finite"):
        solve("pfsp", np.array([[1.0, np.nan]]))
    assert set(solvers.SOLVER_NAMES) == {"nash", "uniform", "latest", "pfsp"}
