"""Lesions of one stream: its output held at its mean over the training data.

The horizontal product joins the streams as ``s^o = x^d * x^v`` (Eq. horizontal). A lesion
of the dorsal ("where") stream replaces ``x^d(t)`` with its mean over the training data,
``mean_t x^d``, and a lesion of the ventral ("what") stream ``x^v(t)`` with ``mean_t x^v``,
while the other stream runs as trained (its input, context and PB unchanged).

What is clamped, and why: the stream's **output term** x, which is all the stream passes
on. Clamping it at its average removes every stimulus-dependent signal the stream sends to
the product and keeps the product's scale (clamping at 0 would erase the whole output,
both streams with it). The readout is linear (x = U s + c), so this equals clamping the
stream's hidden state at its mean; clamping the stream's PB instead would leave the
stream seeing the input, a lesion of its PB units rather than of the pathway. In the
folded weights (:mod:`hprnnpb.nn.folded`) the lesion is ``U = 0, c = mean``, so every
kernel (the step, the window BPTT, the EKF's sensitivities) runs it unchanged.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch

from hpcommon.checks import check_choice
from hprnnpb.data.dataset import pad
from hprnnpb.nn.folded import FoldedWeights
from hprnnpb.nn.kernels import hidden_loop, readout
from hprnnpb.nn.model import HPRNNPB
from hprnnpb.nn.pb import PB

__all__ = ["LESIONS", "lesioned", "stream_means"]

#: The streams a lesion can remove.
LESIONS: tuple[str, ...] = ("dorsal", "ventral")


@torch.no_grad()
def stream_means(
    model: HPRNNPB, sequences: Sequence[np.ndarray | torch.Tensor], pb: PB
) -> dict[str, list[float]]:
    """The mean of each stream's output over every teacher-forced step of ``sequences``
    (the steps that predict a next row, as in training), each with its own PB row:
    ``{"x_d": (2k,), "x_v": (2k,)}`` as lists (the form a checkpoint's metadata stores, key
    ``"stream_means"``).

    :param pb: one row per sequence (e.g. the PB ``fit`` learned for them).
    """
    if len(pb) != len(sequences):
        raise ValueError(f"pb has {len(pb)} rows for {len(sequences)} sequences")
    batch = pad(sequences, dtype=model.dtype, device=model.device, width=model.config.n_io)
    w = model.folded()
    pb_d, pb_v = pb.to(dtype=model.dtype, device=model.device).values
    c = w.constant(torch.cat([pb_d, pb_v], dim=1))  # (N, H)
    drive = batch.inputs.transpose(0, 1) @ w.W_t + c  # (T, N, H), time-major
    h = hidden_loop(drive, torch.zeros_like(c), w.A_t)
    x_d, x_v = readout(h, w)  # (T, N, 2k) each
    live = batch.mask.transpose(0, 1).to(h.dtype)[..., None]  # the steps that train (no padding)
    count = live.sum()
    return {
        "x_d": ((x_d * live).sum((0, 1)) / count).double().cpu().tolist(),
        "x_v": ((x_v * live).sum((0, 1)) / count).double().cpu().tolist(),
    }


def lesioned(
    weights: FoldedWeights, lesion: str | None, means: Mapping[str, Any] | None
) -> FoldedWeights:
    """``weights`` with one stream's output held at its mean (``U = 0, c = mean``); ``None``
    is no lesion.

    :raises ValueError: for an unknown stream, or means missing or of the wrong size.
    """
    if lesion is None:
        return weights
    check_choice("lesion", lesion, LESIONS)
    key = "x_d" if lesion == "dorsal" else "x_v"
    if not means or key not in means:
        raise ValueError(
            f"lesion={lesion!r} needs the stream means over the training data "
            "(stream_means={'x_d': ..., 'x_v': ...}: hprnnpb.inference.lesion.stream_means, "
            "or a checkpoint whose metadata has 'stream_means')"
        )
    mean = np.asarray(means[key], dtype=np.float64)
    width = weights.U_d.shape[0]
    if mean.shape != (width,):
        raise ValueError(f"stream_means[{key!r}] must have {width} values, got {mean.shape}")
    if lesion == "dorsal":
        return dataclasses.replace(weights, U_d=np.zeros_like(weights.U_d), c_d=mean)
    return dataclasses.replace(weights, U_v=np.zeros_like(weights.U_v), c_v=mean)
