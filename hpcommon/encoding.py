"""The input encoding s^b(t) shared by the model and the env: one (u, v) pair per colour
layer, the other layers 0."""

from __future__ import annotations

import numpy as np

__all__ = ["decode", "encode"]


def encode(uv: np.ndarray, layer: int, n_features: int) -> np.ndarray:
    """Put (u, v) coordinates into input layer ``layer`` of ``n_features``; others stay 0.

    :param uv: (T, 2) coordinates in [0, 1].
    :param layer: index of the colour filter that saw the object.
    :param n_features: k.

    :return: (T, 2k) float32.
    """
    uv = np.asarray(uv, dtype=np.float32)
    if uv.ndim != 2 or uv.shape[1] != 2:
        raise ValueError(f"uv must have shape (T, 2), got {uv.shape}")
    if not 0 <= layer < n_features:
        raise ValueError(f"layer must be in [0, {n_features}), got {layer}")
    out = np.zeros((uv.shape[0], 2 * n_features), dtype=np.float32)
    out[:, 2 * layer : 2 * layer + 2] = uv
    return out


def decode(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of :func:`encode` for rows that each show one layer: the (u, v) and the
    layer of every row.

    :param rows: (T, 2k) encoded rows; each row's layer is the pair with the largest
        absolute sum (the one non-zero pair of an encoded row).
    :return: (T, 2) coordinates and (T,) layer indices.

    >>> uv, layer = decode(encode(np.array([[0.25, 0.5]]), 1, 3))
    >>> uv.tolist(), layer.tolist()
    ([[0.25, 0.5]], [1])
    """
    rows = np.asarray(rows, dtype=float)
    if rows.ndim != 2 or rows.shape[1] % 2 or rows.shape[1] == 0:
        raise ValueError(f"rows must have shape (T, 2k), got {rows.shape}")
    pairs = rows.reshape(len(rows), -1, 2)
    layer = np.abs(pairs).sum(axis=2).argmax(axis=1)
    return pairs[np.arange(len(pairs)), layer], layer
