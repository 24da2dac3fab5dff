"""The input encoding s^b(t) shared by the model and the env: one (u, v) pair per colour
layer, the other layers 0."""

from __future__ import annotations

import numpy as np

__all__ = ["encode"]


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
