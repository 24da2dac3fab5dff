"""Surprise: how far an observation is from the prediction made for it, whole and split
into "what" (which colour layer carries the object) and "where" (its position).

An observation row holds one (u, v) pair per colour layer and zeros elsewhere (the paper's
encoding), so the layers say *what* was seen and the pair in the carrying layer *where*.
A prediction row has the same layout, with the network's output spread over the layers.
"""

from __future__ import annotations

import numpy as np

__all__ = ["layer_shares", "split_surprise", "surprise"]


def surprise(observation: np.ndarray, predicted: np.ndarray) -> float:
    """The whole surprise: the squared error summed over all 2k features."""
    return float(((np.asarray(observation) - np.asarray(predicted)) ** 2).sum())


def layer_shares(row: np.ndarray) -> np.ndarray:
    """Each colour layer's share of a row's magnitude, ``|(u, v)_l| / sum_m |(u, v)_m|``
    (k,); uniform for an all-zero row."""
    norms = np.hypot(*np.asarray(row, dtype=float).reshape(-1, 2).T)
    total = norms.sum()
    return norms / total if total > 0 else np.full(norms.shape, 1.0 / norms.size)


def split_surprise(observation: np.ndarray, predicted: np.ndarray) -> tuple[float, float]:
    """``(surprise_what, surprise_where)`` of an observation against its prediction.

    - what: the squared difference of the layer shares (:func:`layer_shares`), in [0, 2]:
      0 when the predicted colour is the seen one, 2 when the prediction put all of the
      object in another layer; position within the layers does not enter;
    - where: the squared distance between the seen (u, v) (in the layer that carries it)
      and the predicted (u, v) of the prediction's own carrying layer: the position error
      whatever the colour.
    """
    x, p = np.asarray(observation, dtype=float), np.asarray(predicted, dtype=float)
    what = float(((layer_shares(x) - layer_shares(p)) ** 2).sum())
    pairs_x, pairs_p = x.reshape(-1, 2), p.reshape(-1, 2)
    seen = pairs_x[int(np.argmax(np.hypot(*pairs_x.T)))]
    guess = pairs_p[int(np.argmax(np.hypot(*pairs_p.T)))]
    return what, float(((seen - guess) ** 2).sum())
