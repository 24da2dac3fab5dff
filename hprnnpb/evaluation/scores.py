"""Scores of a trained network on its training data, shared by :func:`hprnnpb.fit`'s
restarts and the benchmarks: PB assignment, closed loop, recognition."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, cast

import numpy as np
import torch

from hprnnpb.data.dataset import Batch
from hprnnpb.nn.model import HPRNNPB
from hprnnpb.nn.pb import PB

__all__ = [
    "RECOGNITION_CHECK",
    "assignment_rank",
    "assignment_score",
    "block_scores",
    "closed_loop_worst",
    "recognised_worst",
    "unpadded",
    "where_what",
]


def where_what(labels: Sequence[str] | None, *, required: bool = False) -> list[list[str]] | None:
    """The labels split as ``"where,what"`` with two values of each, else ``None``.

    :raises ValueError: with ``required``, for labels that are missing or do not read so.
    """
    parts = None if labels is None else [str(label).split(",") for label in labels]
    if parts is not None and not (
        all(len(p) == 2 for p in parts) and all(len({p[i] for p in parts}) == 2 for i in (0, 1))
    ):
        parts = None
    if parts is None and required:
        if labels is None:
            raise ValueError("restart_criterion='assignment' needs labels ('where,what')")
        raise ValueError(
            "restart_criterion='assignment' needs labels 'where,what' with two values of "
            f"each, got {sorted(set(labels))[:6]}"
        )
    return parts


def unpadded(batch: Batch) -> list[torch.Tensor]:
    """The sequences of ``batch`` as they were given (first input, then the targets)."""
    return [
        torch.cat([batch.inputs[i, :1], batch.targets[i, : length - 1]]).detach().cpu()
        for i, length in enumerate(batch.lengths.tolist())
    ]


def closed_loop_worst(model: HPRNNPB, pb: PB, batch: Batch) -> float:
    """The largest per-unit MSE of generating each sequence of ``batch`` from its own PB
    row and first step (the paper's prediction experiment, on the training data)."""
    from hprnnpb.evaluation.metrics import per_unit_mse
    from hprnnpb.inference.prediction import generate

    worst = 0.0
    for i, x in enumerate(unpadded(batch)):
        out = generate(model, pb[i], x[:1], len(x) - 1)
        worst = max(worst, float(per_unit_mse(out, x[1:].double().numpy()).max()))
    return worst if math.isfinite(worst) else math.inf


#: How :func:`recognised_worst` recognises: the paper experiment's recognition (Adam from
#: rho = 0, every iteration run), so that the criterion sees what a new recording meets.
RECOGNITION_CHECK: dict[str, Any] = {"method": "adam", "iterations": 300, "lr": 0.05, "tol": None}


def recognised_worst(
    model: HPRNNPB, pb: PB, batch: Batch, labels: Sequence[str] | None = None
) -> tuple[int, float]:
    """Recognise every sequence of ``batch`` afresh and generate it from what was
    recognised: the paper's recognition and prediction experiments, on the training data.

    Each sequence's PB is found from rho = 0 (Eq. PB_recognition, :data:`RECOGNITION_CHECK`)
    as for a new recording; the network then generates the sequence in closed loop from that
    PB and its first step.

    :param model: the trained network.
    :param pb: the trained PB (one row per sequence): the class centroids.
    :param batch: the training sequences.
    :param labels: their labels (``None``: no recognition errors are counted).

    :return: (how many sequences' recognised PB lie nearest another label's centroid of the
        trained PB, the largest per-unit closed-loop MSE from the recognised PB).
    """
    from hprnnpb.evaluation.metrics import nearest_centroid
    from hprnnpb.inference.recognition import recognize

    sequences = unpadded(batch)
    found = cast(PB, recognize(model, sequences, **RECOGNITION_CHECK))
    errors = 0
    if labels is not None:
        nearest = nearest_centroid(pb.numpy(), list(labels), found.numpy())
        errors = sum(a != b for a, b in zip(nearest, labels, strict=True))
    return errors, closed_loop_worst(model, found, batch)


def block_scores(
    pb_values: np.ndarray, labels: Sequence[str] | None, n_dorsal: int | None
) -> dict[tuple[str, str], float]:
    """The separation score (:func:`hprnnpb.evaluation.metrics.separation_score`) of "where" and
    "what" on the best unit of PB^d ("d") and of PB^v ("v"): ``{("what", "d"): s, ...}``.

    :param n_dorsal: how many columns are PB^d (default: half of them).
    :raises ValueError: for labels that do not read "where,what" with two values each.
    """
    from hprnnpb.evaluation.metrics import separation_score

    parts = where_what(labels, required=True)
    pb_values = np.asarray(pb_values, dtype=float)
    n_d = pb_values.shape[1] // 2 if n_dorsal is None else n_dorsal
    blocks = {"d": pb_values[:, :n_d], "v": pb_values[:, n_d:]}
    return {
        (prop, block): max(separation_score(u, [p[i] for p in parts]) for u in units.T)
        for i, prop in enumerate(("where", "what"))
        for block, units in blocks.items()
    }


def assignment_rank(pb_values: np.ndarray, labels: Sequence[str] | None, n_dorsal: int) -> int:
    """0: "what" separates better on PB^d than on PB^v and "where" on PB^v, both with a
    score above 1; 1: that assignment with a score at or below 1; 2: another assignment."""
    s = block_scores(pb_values, labels, n_dorsal)
    what_d, where_v = s["what", "d"], s["where", "v"]
    if not (what_d > s["what", "v"] and where_v > s["where", "d"]):
        return 2
    return 0 if min(what_d, where_v) > 1 else 1


#: Cap of each separation score in :func:`assignment_score` (every measured run used 10).
_ASSIGNMENT_CAP = 10.0


def assignment_score(
    pb_values: np.ndarray, labels: Sequence[str] | None, *, n_dorsal: int | None = None
) -> float:
    """How well a PB table puts each property on the unit the architecture meant for it.

    Labels read ``"where,what"`` (e.g. ``"cosine,yellow"``: movement, colour). PB^d feeds
    the ventral ("what") layer and PB^v the dorsal ("where") layer, so the score is
    ``s(what | PB^d) - s(what | PB^v) + s(where | PB^v) - s(where | PB^d)``, each ``s`` the
    pooled separation score (:func:`hprnnpb.evaluation.metrics.separation_score`) of the best unit
    of that PB block, capped at 10 so that a large colour score cannot hide a missing movement
    one.

    :param pb_values: the PB activations, PB^d columns first.
    :param n_dorsal: how many columns are PB^d (default: half of them).
    :raises ValueError: without labels, or with labels that do not have two parts each with
        two values.
    """
    s = {k: min(_ASSIGNMENT_CAP, v) for k, v in block_scores(pb_values, labels, n_dorsal).items()}
    return s["what", "d"] - s["what", "v"] + s["where", "v"] - s["where", "d"]
