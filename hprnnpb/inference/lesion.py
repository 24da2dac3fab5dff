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

The held row, in event time. A recogniser with a move-then-hold timing
(:mod:`hprnnpb.inference.timing`) does not predict a row from the network alone: between
waypoints its prediction is the row it last saw (or filled in) moved on by the network's
predicted displacement (:meth:`~hprnnpb.inference.timing.DwellTiming.along`). That held row
is a sensory trace outside both streams, and it carries both what (the lit layer) and where
(its (u, v)). Left intact it keeps the colour through a ventral lesion, because the held
row is still in the old colour when the ball comes back (measured on development pairs,
``docs/results/design_notes.md``). So a lesion also removes its factor from the held row. The row is
written as what x where (layer shares x one (u, v) pair, the input encoding's own
factorisation), and the lesioned factor is held at its mean over the training rows:
:func:`lesioned_row`, with ``stream_means["what"]`` and ``["where"]``. Without a timing the
network predicts every row itself and nothing else is held.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch

from hpcommon.checks import check_choice
from hprnnpb.data.dataset import pad
from hprnnpb.inference.surprise import row_factors
from hprnnpb.nn.folded import FoldedWeights
from hprnnpb.nn.kernels import hidden_loop, readout
from hprnnpb.nn.model import HPRNNPB
from hprnnpb.nn.pb import PB

__all__ = ["LESIONS", "lesioned", "lesioned_row", "stream_means"]

#: The streams a lesion can remove.
LESIONS: tuple[str, ...] = ("dorsal", "ventral")


@torch.no_grad()
def stream_means(
    model: HPRNNPB, sequences: Sequence[np.ndarray | torch.Tensor], pb: PB
) -> dict[str, list[float]]:
    """The mean of each stream's output over every teacher-forced step of ``sequences``
    (the steps that predict a next row, as in training), each with its own PB row:
    ``{"x_d": (2k,), "x_v": (2k,)}`` as lists (the form a checkpoint's metadata stores, key
    ``"stream_means"``). Also the rows' own factors, for the held row of event time
    (:func:`lesioned_row`): ``"what"``, the mean layer shares (k,), and ``"where"``, the
    mean (u, v) (2,), over every row that shows the object
    (:func:`hprnnpb.inference.surprise.row_factors`).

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
    rows = np.concatenate([np.asarray(s, dtype=np.float64) for s in sequences])
    rows = rows[np.abs(rows).sum(axis=1) > 0]  # the rows that show the object
    factors = [row_factors(r) for r in rows]
    return {
        "x_d": ((x_d * live).sum((0, 1)) / count).double().cpu().tolist(),
        "x_v": ((x_v * live).sum((0, 1)) / count).double().cpu().tolist(),
        "what": np.mean([f[0] for f in factors], axis=0).tolist(),
        "where": np.mean([f[1] for f in factors], axis=0).tolist(),
    }


def lesioned_row(row: np.ndarray, lesion: str | None, means: Mapping[str, Any]) -> np.ndarray:
    """``row`` with the lesioned stream's factor held at its training mean (the held row of
    event time, see the module docstring): a ventral lesion keeps where and puts the object
    in the layers as ``means["what"]`` does; a dorsal lesion keeps what and puts it at
    ``means["where"]``. ``None`` is no lesion."""
    if lesion is None:
        return np.asarray(row, dtype=np.float64)
    what, where = row_factors(row)
    if not np.abs(where).sum():
        return np.asarray(row, dtype=np.float64)  # nothing shown: nothing to hold
    if lesion == "ventral":
        what = np.asarray(means["what"], dtype=np.float64)
    else:
        where = np.asarray(means["where"], dtype=np.float64)
    return np.kron(what, where)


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
