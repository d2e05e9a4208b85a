"""Bradley–Terry fits recover known strengths from simulated matches; their Laplace
intervals match an independent Hessian and cover known strengths at the nominal rate."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_marl.selfplay.ratings import (
    DEFAULT_PRIOR_GAMES,
    bipartite_posterior,
    bradley_terry_from_win_rates,
    bradley_terry_posterior,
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


def _log_posterior_elo(ratings: np.ndarray, wins: np.ndarray, prior_games: float) -> float:
    """The Bradley–Terry log-posterior in rating points, written out independently:
    ``wins[i, j]`` games ``i`` won against ``j``; each player also has ``prior_games / 2``
    virtual wins and losses against a rating-0 player."""
    total = 0.0
    n = ratings.size
    for i in range(n):
        for j in range(n):
            if wins[i, j]:
                total += wins[i, j] * np.log(expected_score(ratings[i], ratings[j]))
        total += 0.5 * prior_games * np.log(expected_score(ratings[i], 0.0))
        total += 0.5 * prior_games * np.log(expected_score(0.0, ratings[i]))
    return float(total)


def _numerical_hessian(f, x: np.ndarray, step: float) -> np.ndarray:
    n = x.size
    hessian = np.zeros((n, n))
    unit = np.eye(n) * step
    for a in range(n):
        for b in range(n):
            hessian[a, b] = (
                f(x + unit[a] + unit[b])
                - f(x + unit[a] - unit[b])
                - f(x - unit[a] + unit[b])
                + f(x - unit[a] - unit[b])
            ) / (4.0 * step**2)
    return hessian


def test_laplace_covariance_is_the_inverse_hessian_of_an_independent_log_posterior() -> None:
    matches = [(0, 1, 14, 6), (1, 2, 9, 11), (0, 2, 17, 3), (2, 3, 12, 8), (1, 3, 10, 10)]
    wins = np.zeros((4, 4))
    for i, j, won_i, won_j in matches:
        wins[i, j] += won_i
        wins[j, i] += won_j
    posterior = bradley_terry_posterior(matches, 4)
    np.testing.assert_allclose(posterior.ratings, fit_bradley_terry(matches, 4), atol=1e-9)

    def f(x: np.ndarray) -> float:
        return _log_posterior_elo(x, wins, DEFAULT_PRIOR_GAMES)

    # The fit is mean-zero; the posterior's maximum is the fit shifted by a constant
    # (only the prior sees it): find it by bisection on the slope along that direction.
    def slope(shift: float) -> float:
        return f(posterior.ratings + shift + 1e-3) - f(posterior.ratings + shift - 1e-3)

    low, high = -500.0, 500.0
    for _ in range(80):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if slope(middle) > 0 else (low, middle)
    peak = posterior.ratings + 0.5 * (low + high)
    gradient = [(f(peak + 1e-3 * unit) - f(peak - 1e-3 * unit)) / 2e-3 for unit in np.eye(4)]
    np.testing.assert_allclose(gradient, 0.0, atol=1e-6)  # it is the maximum
    covariance = np.linalg.inv(-_numerical_hessian(f, peak, step=1.0))
    centring = np.eye(4) - 0.25
    np.testing.assert_allclose(
        posterior.covariance, centring @ covariance @ centring.T, rtol=1e-4, atol=1e-3
    )
    assert np.all(posterior.standard_errors > 25.0)  # twenty games a pair: wide


def test_laplace_intervals_cover_known_strengths_at_the_nominal_rate() -> None:
    rng = np.random.default_rng(2024)
    commanders = np.array([-120.0, 0.0, 60.0, 200.0])
    adversaries = np.array([-200.0, -50.0, 40.0, 100.0, 250.0])
    truth = np.concatenate([commanders, adversaries])
    truth -= truth.mean()
    games = 60
    counts = np.full((4, 5), games)
    hits = {0.95: 0, 0.68: 0}
    replications = 300
    estimates, errors = [], []
    for _ in range(replications):
        wins = simulate(commanders, adversaries, games, rng)
        posterior = bipartite_posterior(wins / games, counts)
        estimates.append(posterior.ratings)
        errors.append(posterior.standard_errors)
        for level in hits:
            low, high = posterior.intervals(level).T
            hits[level] += int(np.sum((low <= truth) & (truth <= high)))
    coverage = {level: hits[level] / (replications * truth.size) for level in hits}
    # The standard errors are the spread of the ratings over replications (pooled over
    # the players: each player's own spread is only known to about 4% from 300 fits).
    spread = np.std(estimates, axis=0)
    assert np.mean(spread) / np.mean(errors) == pytest.approx(1.0, abs=0.05)
    assert 0.93 <= coverage[0.95] <= 0.97, coverage
    assert 0.64 <= coverage[0.68] <= 0.72, coverage


def test_posterior_ratings_equal_the_fit_and_anchored_intervals_have_zero_width() -> None:
    rates = np.array([[0.7, 0.4, np.nan], [0.55, 0.2, 0.9]])
    counts = np.array([[20, 20, 0], [20, 20, 20]])
    posterior = bipartite_posterior(rates, counts)
    commander_ratings, adversary_ratings = fit_bipartite(rates, counts)
    np.testing.assert_allclose(
        posterior.ratings, np.concatenate([commander_ratings, adversary_ratings]), atol=1e-9
    )
    anchored = bipartite_posterior(rates, counts, anchor=4, anchor_rating=100.0)
    assert anchored.ratings[4] == pytest.approx(100.0)
    assert anchored.standard_errors[4] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(anchored.intervals()[4], [100.0, 100.0], atol=1e-6)
    # The anchored covariance is the same posterior in another gauge: differences agree.
    difference = np.array([1.0, -1.0, 0.0, 0.0, 0.0])
    assert difference @ anchored.covariance @ difference == pytest.approx(
        difference @ posterior.covariance @ difference
    )
    with pytest.raises(ValueError, match="level"):
        posterior.intervals(1.0)


def test_intervals_shrink_like_one_over_the_root_of_the_games() -> None:
    rates = np.array([[0.6, 0.45], [0.5, 0.3]])
    few = bipartite_posterior(rates, np.full((2, 2), 100)).standard_errors
    many = bipartite_posterior(rates, np.full((2, 2), 400)).standard_errors
    np.testing.assert_allclose(many / few, 0.5, rtol=0.02)
