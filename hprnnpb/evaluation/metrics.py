"""Metrics used across the project (defined once, see docs/design.md "Metrics")."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = [
    "conditional_separation",
    "nearest_centroid",
    "pb_separation",
    "per_unit_mse",
    "separation_score",
]


def per_unit_mse(prediction: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Mean squared error per output unit over time: (T, 2k), (T, 2k) -> (2k,)."""
    prediction, truth = np.asarray(prediction, float), np.asarray(truth, float)
    if prediction.shape != truth.shape or prediction.ndim != 2:
        raise ValueError(f"shapes differ or are not 2-D: {prediction.shape} vs {truth.shape}")
    return ((prediction - truth) ** 2).mean(axis=0)


def separation_score(values: np.ndarray, groups: Sequence[str]) -> float:
    """``|mean_A - mean_B| / largest within-class std`` of one PB unit over two groups."""
    values = np.asarray(values, float)
    names = list(dict.fromkeys(groups))
    if len(names) != 2:
        raise ValueError(f"separation needs exactly two groups, got {names}")
    g = np.asarray(groups)
    a, b = values[g == names[0]], values[g == names[1]]
    spread = max(a.std(), b.std(), 1e-12)
    return float(abs(a.mean() - b.mean()) / spread)


def pb_separation(
    pb_values: np.ndarray, labels: Sequence[str], unit_names: Sequence[str] = ("pb_d", "pb_v")
) -> dict[str, dict[str, float | str]]:
    """Which PB unit separates each property best, and how well.

    :param pb_values: (N, units) PB activations.
    :param labels: "movement,colour" per row.
    :param unit_names: one name per column.

    :return: ``{"movement": {"unit": name, "score": s, "scores": {...}}, "colour": {...}}``.
    """
    pb_values = np.asarray(pb_values, float)
    if pb_values.ndim != 2 or pb_values.shape[1] != len(unit_names):
        raise ValueError(f"pb_values must be (N, {len(unit_names)}), got {pb_values.shape}")
    parts = [label.split(",") for label in labels]
    if any(len(p) != 2 for p in parts):
        raise ValueError("labels must read 'movement,colour'")
    out: dict[str, dict] = {}
    for prop, idx in (("movement", 0), ("colour", 1)):
        groups = [p[idx] for p in parts]
        scores = {
            name: separation_score(pb_values[:, j], groups) for j, name in enumerate(unit_names)
        }
        best = max(scores, key=scores.get)
        out[prop] = {"unit": best, "score": scores[best], "scores": scores}
    return out


def conditional_separation(
    pb_values: np.ndarray, labels: Sequence[str], unit_names: Sequence[str] = ("pb_d", "pb_v")
) -> dict[str, dict[str, float | str]]:
    """Like :func:`pb_separation`, but each property is scored within every value of the
    other one (movement within yellow, within green, ...): the worst subgroup's score, and
    0 unless the unit orders the two classes the same way in every subgroup.

    A unit can order the movements alike for both colours while colour shifts the whole
    cluster along it; the pooled score of :func:`pb_separation` is then low and this one high.

    :return: ``{"movement": {"unit": name, "score": s, "scores": {...}}, "colour": {...}}``.
    """
    pb_values = np.asarray(pb_values, float)
    parts = np.array([label.split(",") for label in labels])
    if parts.ndim != 2 or parts.shape[1] != 2 or pb_values.shape != (len(parts), len(unit_names)):
        raise ValueError("need labels 'movement,colour' and pb_values of shape (N, units)")
    out: dict[str, dict] = {}
    for prop, idx in (("movement", 0), ("colour", 1)):
        groups, context = parts[:, idx], parts[:, 1 - idx]
        first = sorted(set(groups))[0]
        scores = {}
        for j, name in enumerate(unit_names):
            within, order = [], set()
            for value in dict.fromkeys(context):
                v, g = pb_values[context == value, j], groups[context == value]
                within.append(separation_score(v, g))
                order.add(bool(v[g == first].mean() > v[g != first].mean()))
            scores[name] = min(within) if len(order) == 1 else 0.0
        best = max(scores, key=scores.get)
        out[prop] = {"unit": best, "score": scores[best], "scores": scores}
    return out


def nearest_centroid(
    train_values: np.ndarray, train_labels: Sequence[str], query: np.ndarray
) -> list[str]:
    """Label of the nearest class centroid (Euclidean, in PB-activation space) per query."""
    train_values, query = np.atleast_2d(train_values), np.atleast_2d(query)
    names = list(dict.fromkeys(train_labels))
    lab = np.asarray(train_labels)
    centroids = np.stack([train_values[lab == n].mean(axis=0) for n in names])
    d = ((query[:, None, :] - centroids[None]) ** 2).sum(-1)
    return [names[i] for i in d.argmin(axis=1)]
