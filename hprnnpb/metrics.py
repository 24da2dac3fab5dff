"""Metrics used across the project (defined once, see DESIGN.md "Metrics")."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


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

    Args:
        pb_values: (N, units) PB activations.
        labels: "movement,colour" per row.
        unit_names: one name per column.

    Returns:
        ``{"movement": {"unit": name, "score": s, "scores": {...}}, "colour": {...}}``.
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
