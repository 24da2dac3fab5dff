"""Surprise: how far an observation is from the prediction made for it, whole and split
into "what" (which colour layer carries the object) and "where" (its position).

An observation row holds one (u, v) pair per colour layer and zeros elsewhere (the paper's
encoding), so the layers say *what* was seen and the pair in the carrying layer *where*.
A prediction row has the same layout, with the network's output spread over the layers.
Both are split by the encoding's own factorisation, what x where (:func:`row_factors`), the
one a lesion's held row uses too (:mod:`hprnnpb.inference.lesion`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["colour_free", "layer_shares", "row_factors", "split_surprise", "surprise"]


def surprise(observation: np.ndarray, predicted: np.ndarray) -> float:
    """The whole surprise: the squared error summed over all 2k features."""
    return float(((np.asarray(observation) - np.asarray(predicted)) ** 2).sum())


def layer_shares(row: np.ndarray) -> np.ndarray:
    """Each colour layer's share of a row's magnitude, ``|(u, v)_l| / sum_m |(u, v)_m|``
    (k,); uniform for an all-zero row."""
    norms = np.hypot(*np.asarray(row, dtype=float).reshape(-1, 2).T)
    total = norms.sum()
    return norms / total if total > 0 else np.full(norms.shape, 1.0 / norms.size)


def row_factors(row: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A row as what x where: ``(layer_shares(row), sum_l (u_l, v_l))``. For a row that
    shows the object in one layer that is (one-hot, its (u, v)); a row with one (u, v) spread
    over the layers with weights summing to 1 gives (the weights, that (u, v)). Then
    ``np.kron(what, where)`` rebuilds the row."""
    pairs = np.asarray(row, dtype=np.float64).reshape(-1, 2)
    return layer_shares(pairs.reshape(-1)), pairs.sum(axis=0)


def split_surprise(observation: np.ndarray, predicted: np.ndarray) -> tuple[float, float]:
    """``(surprise_what, surprise_where)`` of an observation against its prediction, each
    the squared difference of one factor of :func:`row_factors`:

    - what: of the layer shares, in [0, 2]: 0 when the predicted colour is the seen one, 2
      when the prediction put all of the object in another layer; position does not enter;
    - where: of the (u, v) summed over the layers: the position error whatever the colour,
      and however the prediction spreads the object over the layers (a prediction of the
      right place, half in each layer, has no "where" error).
    """
    what_x, where_x = row_factors(observation)
    what_p, where_p = row_factors(predicted)
    return float(((what_x - what_p) ** 2).sum()), float(((where_x - where_p) ** 2).sum())


def colour_free(predicted: np.ndarray) -> np.ndarray:
    """``predicted`` with its colour taken out and its position kept: the (u, v) of
    :func:`row_factors` spread evenly over the layers: what a lesion that removed the colour
    and nothing else would predict (a ceiling for a real lesion, which may lose more)."""
    what, where = row_factors(predicted)
    return np.kron(np.full(what.shape, 1.0 / what.size), where)
