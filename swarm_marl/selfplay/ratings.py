"""Batch Bradley–Terry ratings on an Elo-like scale.

Model: player ``i`` beats player ``j`` with probability
``1 / (1 + 10 ** ((r_j - r_i) / 400))``, the Elo expected score. All matches are fitted
at once (maximum a posteriori by Newton's method), so the result does not depend on the
order games were played in, unlike online Elo.

Prior: every player also plays ``prior_games`` virtual games against a virtual player of
rating 0, half won and half lost. This keeps undefeated and winless players finite and
makes the fit unique even when the match graph is not connected; with tens of real games
per player its pull is a few Elo points.

Commanders only ever play adversaries; :func:`fit_bipartite` rates both sides in one fit,
so a commander's and an adversary's ratings are directly comparable.

Intervals *(choice)*: :func:`bradley_terry_posterior` and :func:`bipartite_posterior` add
a Laplace approximation of the posterior: the covariance of the strengths is the inverse
of the negative Hessian of the log-posterior at its maximum (prior included), carried
through the gauge (mean-zero or anchored) to the ratings. A rating's interval is
``rating ± z * standard_error`` with ``z`` the normal quantile of the level (1.96 for
95%). It is the interval of the model: each game an independent win or loss at the
fitted odds. With a few games per player the posterior is skewed and the interval only
roughly right; with tens of games per pairing its coverage is close to nominal
(tests/selfplay/test_ratings.py checks it on simulated games of known strengths).
Mean-zero ratings are relative to the field, so their intervals are too; an anchored
player's rating is fixed and its interval has zero width.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np

ELO_SCALE = 400.0 / np.log(10.0)  # rating points per natural-log unit of strength
DEFAULT_PRIOR_GAMES = 2.0  # one virtual win and one virtual loss against rating 0

Match = tuple[int, int, float, float]  # (i, j, wins_i, wins_j); a draw counts 0.5 each


def expected_score(rating_i: np.ndarray | float, rating_j: np.ndarray | float) -> np.ndarray:
    """Probability that a player rated ``rating_i`` beats one rated ``rating_j``."""
    diff = (np.asarray(rating_i, dtype=np.float64) - np.asarray(rating_j, dtype=np.float64)) / 400.0
    return 1.0 / (1.0 + 10.0 ** (-diff))


def _log_sigmoid(z: np.ndarray) -> np.ndarray:
    return -np.logaddexp(0.0, -z)


def _sigmoid(z: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * z))


def _win_matrix(matches: Iterable[Match] | np.ndarray, n_players: int) -> np.ndarray:
    """``wins[i, j]``: games ``i`` won against ``j``, summed over all matches."""
    rows = np.asarray(list(matches) if not isinstance(matches, np.ndarray) else matches, float)
    wins = np.zeros((n_players, n_players))
    if rows.size == 0:
        return wins
    if rows.ndim != 2 or rows.shape[1] != 4:
        raise ValueError(f"matches must be rows (i, j, wins_i, wins_j), got shape {rows.shape}")
    i, j = rows[:, 0], rows[:, 1]
    if np.any(i != np.round(i)) or np.any(j != np.round(j)):
        raise ValueError("match player indices must be integers")
    i, j = i.astype(np.int64), j.astype(np.int64)
    if np.any((i < 0) | (i >= n_players) | (j < 0) | (j >= n_players)):
        raise ValueError(f"match player indices must lie in [0, {n_players}), got out-of-range")
    if np.any(i == j):
        raise ValueError("a player cannot play itself (i == j in a match)")
    won = rows[:, 2:]
    if not np.all(np.isfinite(won)) or np.any(won < 0.0):
        raise ValueError("wins must be finite and non-negative")
    np.add.at(wins, (i, j), won[:, 0])
    np.add.at(wins, (j, i), won[:, 1])
    return wins


def _log_posterior(theta: np.ndarray, wins: np.ndarray, prior_half: float) -> float:
    diff = theta[:, None] - theta[None, :]
    return float(
        np.sum(wins * _log_sigmoid(diff))
        + prior_half * np.sum(_log_sigmoid(theta) + _log_sigmoid(-theta))
    )


def _neg_hessian(theta: np.ndarray, games: np.ndarray, prior_games: float) -> np.ndarray:
    """Minus the Hessian of the log-posterior in ``theta``: a weighted graph Laplacian
    (``games[i, j] * p_ij * (1 - p_ij)``) plus the prior's positive diagonal."""
    p = _sigmoid(theta[:, None] - theta[None, :])  # p[i, j] = P(i beats j)
    s = _sigmoid(theta)  # against the virtual rating-0 player
    curvature = games * p * (1.0 - p)
    neg_hessian = -curvature
    np.fill_diagonal(neg_hessian, curvature.sum(axis=1) + prior_games * s * (1.0 - s))
    return neg_hessian


def _fit_strengths(wins: np.ndarray, prior_games: float, max_iter: int, tol: float) -> np.ndarray:
    """Natural-log strengths ``theta`` maximising the posterior, by damped Newton."""
    n = wins.shape[0]
    games = wins + wins.T
    prior_half = 0.5 * prior_games
    theta = np.zeros(n)
    objective = _log_posterior(theta, wins, prior_half)
    for _ in range(max_iter):
        p = _sigmoid(theta[:, None] - theta[None, :])  # p[i, j] = P(i beats j)
        s = _sigmoid(theta)  # against the virtual rating-0 player
        gradient = (wins - games * p).sum(axis=1) + prior_half * (1.0 - 2.0 * s)
        step = np.linalg.solve(_neg_hessian(theta, games, prior_games), gradient)
        scale = 1.0
        while True:  # backtracking keeps every step an ascent step
            candidate = theta + scale * step
            value = _log_posterior(candidate, wins, prior_half)
            if value >= objective - 1e-12 * abs(objective) or scale < 1e-8:
                break
            scale *= 0.5
        theta, objective = candidate, value
        if np.max(np.abs(scale * step)) < tol:
            return theta
    warnings.warn(
        f"Bradley–Terry fit did not converge in {max_iter} Newton steps",
        RuntimeWarning,
        stacklevel=3,
    )
    return theta


def _gauge_matrix(n: int, anchor: int | None) -> np.ndarray:
    """``G`` with ``gauged = G @ ratings + const``: centring, or subtracting the anchor's."""
    if anchor is None:
        return np.eye(n) - np.full((n, n), 1.0 / n)
    if not 0 <= anchor < n:
        raise ValueError(f"anchor must index a player in [0, {n}), got {anchor}")
    gauge = np.eye(n)
    gauge[:, anchor] -= 1.0
    return gauge


def _gauge(ratings: np.ndarray, anchor: int | None, anchor_rating: float) -> np.ndarray:
    if anchor is None:
        return ratings - ratings.mean()
    if not 0 <= anchor < ratings.size:
        raise ValueError(f"anchor must index a player in [0, {ratings.size}), got {anchor}")
    return ratings - ratings[anchor] + anchor_rating


def _check_fit_arguments(n_players: int, prior_games: float) -> None:
    if int(n_players) != n_players or n_players < 1:
        raise ValueError(f"n_players must be a positive integer, got {n_players!r}")
    if not np.isfinite(prior_games) or prior_games <= 0.0:
        raise ValueError(
            f"prior_games must be positive (it keeps undefeated players finite), "
            f"got {prior_games!r}"
        )


def fit_bradley_terry(
    matches: Iterable[Match] | np.ndarray,
    n_players: int,
    *,
    prior_games: float = DEFAULT_PRIOR_GAMES,
    anchor: int | None = None,
    anchor_rating: float = 0.0,
    max_iter: int = 100,
    tol: float = 1e-9,
) -> np.ndarray:
    """Ratings ``(n_players,)`` from match outcomes ``(i, j, wins_i, wins_j)``.

    Ratings are mean-zero, or shifted so that player ``anchor`` has ``anchor_rating``
    (e.g. a scripted opponent fixed at 0 across generations). ``prior_games > 0`` is the
    number of virtual games (half won) each player has against a rating-0 player.
    Fractional wins are allowed (draws as 0.5 each).
    """
    posterior = bradley_terry_posterior(
        matches,
        n_players,
        prior_games=prior_games,
        anchor=anchor,
        anchor_rating=anchor_rating,
        max_iter=max_iter,
        tol=tol,
    )
    return posterior.ratings


@dataclass(frozen=True)
class RatingPosterior:
    """Ratings (the posterior maximum) and their Laplace-approximation covariance."""

    ratings: np.ndarray
    """``(n,)`` ratings, gauged as asked (mean-zero or anchored)."""
    covariance: np.ndarray
    """``(n, n)`` covariance of the gauged ratings, in rating points squared."""

    @property
    def standard_errors(self) -> np.ndarray:
        return np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))

    def intervals(self, level: float = 0.95) -> np.ndarray:
        """``(n, 2)`` central intervals ``rating ± z * standard_error`` at ``level``."""
        if not 0.0 < level < 1.0:
            raise ValueError(f"level must lie in (0, 1), got {level!r}")
        half = NormalDist().inv_cdf(0.5 + 0.5 * level) * self.standard_errors
        return np.column_stack([self.ratings - half, self.ratings + half])


def bradley_terry_posterior(
    matches: Iterable[Match] | np.ndarray,
    n_players: int,
    *,
    prior_games: float = DEFAULT_PRIOR_GAMES,
    anchor: int | None = None,
    anchor_rating: float = 0.0,
    max_iter: int = 100,
    tol: float = 1e-9,
) -> RatingPosterior:
    """:func:`fit_bradley_terry` with the covariance of its ratings (Laplace approximation:
    the inverse negative Hessian of the log-posterior at the fit, through the gauge)."""
    _check_fit_arguments(n_players, prior_games)
    wins = _win_matrix(matches, int(n_players))
    theta = _fit_strengths(wins, float(prior_games), max_iter, tol)
    theta_covariance = np.linalg.inv(_neg_hessian(theta, wins + wins.T, float(prior_games)))
    gauge = _gauge_matrix(int(n_players), anchor)
    covariance = ELO_SCALE**2 * gauge @ theta_covariance @ gauge.T
    ratings = _gauge(ELO_SCALE * theta, anchor, anchor_rating)
    return RatingPosterior(ratings, 0.5 * (covariance + covariance.T))


def _matches_from_rates(
    win_rates: np.ndarray, counts: np.ndarray, row_offset: int, col_offset: int
) -> np.ndarray:
    rates = np.asarray(win_rates, dtype=np.float64)
    games = np.asarray(counts, dtype=np.float64)
    if rates.ndim != 2 or rates.shape != games.shape:
        raise ValueError(
            f"win_rates and counts must be 2-D of one shape, got {rates.shape} and {games.shape}"
        )
    played = games > 0
    if np.any(~np.isfinite(rates[played])) or np.any((rates[played] < 0.0) | (rates[played] > 1.0)):
        raise ValueError("win_rates must lie in [0, 1] wherever counts > 0")
    i, j = np.nonzero(played)
    won = rates[i, j] * games[i, j]
    return np.column_stack([i + row_offset, j + col_offset, won, games[i, j] - won])


def bradley_terry_from_win_rates(
    win_rates: np.ndarray,
    counts: np.ndarray,
    *,
    prior_games: float = DEFAULT_PRIOR_GAMES,
    anchor: int | None = None,
    anchor_rating: float = 0.0,
) -> np.ndarray:
    """Ratings from a square matrix: ``win_rates[i, j]`` of ``counts[i, j]`` games ``i`` won.

    Each off-diagonal cell is its own set of games: give each pairing once (e.g. the
    upper triangle) or its games count twice. Cells with ``counts == 0`` (and the
    diagonal) are ignored; NaN is allowed there. Keywords as in :func:`fit_bradley_terry`.
    """
    rates = np.asarray(win_rates, dtype=np.float64)
    if rates.ndim != 2 or rates.shape[0] != rates.shape[1]:
        raise ValueError(f"win_rates must be square, got shape {rates.shape}")
    games = np.array(counts, dtype=np.float64)
    np.fill_diagonal(games, 0.0)
    matches = _matches_from_rates(rates, games, 0, 0)
    return fit_bradley_terry(
        matches, rates.shape[0], prior_games=prior_games, anchor=anchor, anchor_rating=anchor_rating
    )


def fit_bipartite(
    win_rates: np.ndarray,
    counts: np.ndarray,
    *,
    prior_games: float = DEFAULT_PRIOR_GAMES,
    anchor: int | None = None,
    anchor_rating: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Commander and adversary ratings from one fit of commander-vs-adversary games.

    ``win_rates[c, a]`` is the fraction of ``counts[c, a]`` episodes commander ``c`` won
    against adversary ``a``; cells with ``counts == 0`` are ignored. Returns
    ``(commander_ratings (n_c,), adversary_ratings (n_a,))``, mean-zero over all players
    together unless ``anchor`` is given: it indexes the joint list, commanders first then
    adversaries (adversary ``k`` is ``n_c + k``). Keywords as in :func:`fit_bradley_terry`.
    """
    rates = np.asarray(win_rates, dtype=np.float64)
    if rates.ndim != 2:
        raise ValueError(f"win_rates must be 2-D (commanders, adversaries), got {rates.shape}")
    n_commanders, n_adversaries = rates.shape
    matches = _matches_from_rates(rates, counts, 0, n_commanders)
    ratings = fit_bradley_terry(
        matches,
        n_commanders + n_adversaries,
        prior_games=prior_games,
        anchor=anchor,
        anchor_rating=anchor_rating,
    )
    return ratings[:n_commanders], ratings[n_commanders:]


def bipartite_posterior(
    win_rates: np.ndarray,
    counts: np.ndarray,
    *,
    prior_games: float = DEFAULT_PRIOR_GAMES,
    anchor: int | None = None,
    anchor_rating: float = 0.0,
) -> RatingPosterior:
    """:func:`fit_bipartite` with covariance: one posterior over the joint list, commanders
    first then adversaries (the same ratings as :func:`fit_bipartite`)."""
    rates = np.asarray(win_rates, dtype=np.float64)
    if rates.ndim != 2:
        raise ValueError(f"win_rates must be 2-D (commanders, adversaries), got {rates.shape}")
    n_commanders, n_adversaries = rates.shape
    matches = _matches_from_rates(rates, counts, 0, n_commanders)
    return bradley_terry_posterior(
        matches,
        n_commanders + n_adversaries,
        prior_games=prior_games,
        anchor=anchor,
        anchor_rating=anchor_rating,
    )
