"""Bradley–Terry fits recover known strengths from simulated matches."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_marl.selfplay.ratings import (
    bradley_terry_from_win_rates,
    expected_score,
    fit_bipartite,
    fit_bradley_terry,
)


def simulate(
    ratings_i: np.ndarray, ratings_j: np.ndarray, games: int, rng: np.random.Generator
) -> np.ndarray:
    """Wins of each i over each j in ``games`` games per pair, ``(len(i), len(j))``."""
    probability = expected_score(ratings_i[:, None], ratings_j[None, :])
    return rng.binomial(games, probability)


def test_expected_score_is_elo() -> None:
    assert expected_score(400.0, 0.0) == pytest.approx(10 / 11)
    assert expected_score(0.0, 0.0) == pytest.approx(0.5)


def test_round_robin_recovers_ratings() -> None:
    rng = np.random.default_rng(7)
    truth = rng.normal(0.0, 200.0, size=16)
    truth -= truth.mean()
    games = 500
    wins = simulate(truth, truth, games, rng)
    matches = [
        (i, j, wins[i, j], games - wins[i, j])
        for i in range(truth.size)
        for j in range(i + 1, truth.size)
    ]
    ratings = fit_bradley_terry(matches, truth.size)
    assert ratings.mean() == pytest.approx(0.0, abs=1e-9)
    assert np.corrcoef(ratings, truth)[0, 1] > 0.98
    np.testing.assert_allclose(ratings, truth, atol=25.0)


def test_win_rate_matrix_matches_match_list() -> None:
    rng = np.random.default_rng(1)
    truth = np.array([-150.0, 0.0, 100.0, 300.0])
    games = 50
    wins = simulate(truth, truth, games, rng)
    counts = np.triu(np.full((4, 4), games), k=1)
    rates = np.where(counts > 0, wins / games, np.nan)
    from_rates = bradley_terry_from_win_rates(rates, counts)
    matches = [(i, j, wins[i, j], games - wins[i, j]) for i in range(4) for j in range(i + 1, 4)]
    np.testing.assert_allclose(from_rates, fit_bradley_terry(matches, 4), atol=1e-8)


def test_bipartite_rates_both_sides_in_one_fit() -> None:
    rng = np.random.default_rng(11)
    commanders = rng.normal(100.0, 150.0, size=10)
    adversaries = rng.normal(-50.0, 150.0, size=12)
    games = 1000
    wins = simulate(commanders, adversaries, games, rng)
    counts = np.full(wins.shape, games)
    commander_ratings, adversary_ratings = fit_bipartite(wins / games, counts)
    assert commander_ratings.shape == (10,) and adversary_ratings.shape == (12,)
    fitted = np.concatenate([commander_ratings, adversary_ratings])
    truth = np.concatenate([commanders, adversaries])
    truth -= truth.mean()
    assert fitted.mean() == pytest.approx(0.0, abs=1e-9)
    assert np.corrcoef(fitted, truth)[0, 1] > 0.98
    # The offset between the sides is identified too, not only order within a side.
    np.testing.assert_allclose(fitted, truth, atol=25.0)


def test_anchor_fixes_one_rating() -> None:
    matches = [(0, 1, 30, 10), (1, 2, 25, 25), (0, 2, 35, 5)]
    ratings = fit_bradley_terry(matches, 3, anchor=2, anchor_rating=1000.0)
    assert ratings[2] == pytest.approx(1000.0)
    centred = fit_bradley_terry(matches, 3)
    np.testing.assert_allclose(ratings - ratings.mean(), centred, atol=1e-9)


def test_prior_keeps_undefeated_and_unplayed_players_finite() -> None:
    # Player 0 wins every game; player 3 never plays.
    matches = [(0, 1, 20, 0), (0, 2, 20, 0), (1, 2, 10, 10)]
    ratings = fit_bradley_terry(matches, 4)
    assert np.all(np.isfinite(ratings))
    assert ratings[0] > ratings[1] + 300.0
    assert ratings[0] - ratings[1] < 1500.0
    assert ratings[1] == pytest.approx(ratings[2], abs=1e-6)
    with pytest.raises(ValueError, match="prior_games"):
        fit_bradley_terry(matches, 4, prior_games=0.0)


def test_fit_is_order_independent_and_accepts_draws() -> None:
    matches = [(0, 1, 3.5, 1.5), (1, 2, 2.0, 2.0), (2, 0, 1.0, 4.0)]
    forward = fit_bradley_terry(matches, 3)
    backward = fit_bradley_terry(matches[::-1], 3)
    np.testing.assert_allclose(forward, backward, atol=1e-9)
    swapped = fit_bradley_terry([(j, i, wj, wi) for i, j, wi, wj in matches], 3)
    np.testing.assert_allclose(forward, swapped, atol=1e-9)


@pytest.mark.parametrize(
    ("matches", "message"),
    [
        ([(0, 0, 1, 1)], "itself"),
        ([(0, 5, 1, 1)], "range"),
        ([(0, 1, -1, 1)], "non-negative"),
        ([(0, 1, 1)], "rows"),
    ],
    ids=["self-play", "out-of-range", "negative-wins", "short-row"],
)
def test_bad_matches_are_rejected(matches: list[tuple[float, ...]], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        fit_bradley_terry(matches, 3)  # type: ignore[arg-type]
