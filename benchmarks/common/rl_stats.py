"""Aggregate RL results over seeds the way the field reports them: the interquartile mean
(IQM) and stratified bootstrap confidence intervals (Agarwal et al. 2021, "Deep RL at the
edge of the statistical precipice", the method of their library rliable).

A score matrix has one row per training seed (rliable's "runs") and one column per
evaluation episode (its "tasks": the same seeded episodes for every policy). The IQM is the
mean of the middle 50 % of all its entries. The interval is rliable's: for each episode the
seeds are resampled with replacement (a stratified bootstrap), the IQM is taken of each
resampled matrix, and the 2.5 and 97.5 percentiles of those IQMs bound it; so it shows how
much the result depends on the training seed. A policy with one row (a controller, or one
trained seed) gets an interval of zero width: it has no seed-to-seed variation to show.
Entries that are not finite (an episode with no reappearance has no ``anticipation``) are
left out.

Written here rather than imported: rliable 1.2.0 requires ``arch<8``, and arch 7 does not
import beside pandas 3 (``deprecate_kwarg`` changed), while arch 8 and newer break
rliable's bootstrap (``random_state`` must be an array); the method is a dozen lines.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["BOOTSTRAP_REPS", "iqm", "iqm_ci", "iqm_table", "trim_mean"]

#: Bootstrap resamples of :func:`iqm_ci`.
BOOTSTRAP_REPS = 2000


def trim_mean(values: np.ndarray, cut: float = 0.25, axis: int = -1) -> np.ndarray:
    """The mean along ``axis`` after cutting ``int(cut * n)`` entries from each end of the
    sorted values (``scipy.stats.trim_mean``'s definition)."""
    values = np.sort(np.asarray(values, dtype=float), axis=axis)
    n = values.shape[axis]
    k = int(cut * n)
    return np.take(values, np.arange(k, n - k), axis=axis).mean(axis=axis)


def iqm(scores: np.ndarray) -> float:
    """The interquartile mean of the finite entries (25 % cut from each end)."""
    values = np.asarray(scores, dtype=float).ravel()
    values = values[np.isfinite(values)]
    return float(trim_mean(values, 0.25)) if values.size else float("nan")


def iqm_ci(
    scores: np.ndarray, *, reps: int = BOOTSTRAP_REPS, seed: int = 0
) -> tuple[float, tuple[float, float]]:
    """The IQM of a (seeds, episodes) score matrix and its 95 % stratified bootstrap interval.

    :param scores: one row per training seed, one column per evaluation episode.
    :param reps: bootstrap resamples.
    :param seed: the bootstrap's random seed (the result is deterministic).
    :raises ValueError: for a matrix that is not 2-D or has no entries.
    """
    matrix = np.asarray(scores, dtype=float)
    if matrix.ndim != 2 or matrix.size == 0:
        raise ValueError(f"scores must be a non-empty (seeds, episodes) matrix, got {matrix.shape}")
    runs, tasks = matrix.shape
    rng = np.random.default_rng(seed)
    rows = rng.integers(0, runs, size=(reps, runs, tasks))  # seeds drawn per episode
    resampled = matrix[rows, np.arange(tasks)].reshape(reps, -1)
    if np.isfinite(matrix).all():
        stats = trim_mean(resampled, 0.25, axis=1)
    else:
        stats = np.array([iqm(m) for m in resampled])
    stats = stats[np.isfinite(stats)]
    lo, hi = np.percentile(stats, [2.5, 97.5]) if stats.size else (np.nan, np.nan)
    return iqm(matrix), (float(lo), float(hi))


def iqm_table(
    scores: Mapping[str, np.ndarray],
) -> tuple[dict[str, float], dict[str, list[float]]]:
    """:func:`iqm_ci` of each metric's (seeds, episodes) matrix: ``({metric: IQM},
    {metric: [lo, hi]})``, as a result row of the tracking report holds them."""
    points, intervals = {}, {}
    for key, matrix in scores.items():
        points[key], (lo, hi) = iqm_ci(matrix)
        intervals[key] = [lo, hi]
    return points, intervals
