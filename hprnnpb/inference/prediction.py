"""Prediction mode: closed-loop generation from a given or recognised PB."""

from __future__ import annotations

import numpy as np
import torch

from hpcommon.checks import is_int
from hprnnpb.nn.model import HPRNNPB
from hprnnpb.nn.pb import PB
from hprnnpb.nn.threads import with_model_threads

__all__ = ["generate"]


@with_model_threads
@torch.no_grad()
def generate(
    model: HPRNNPB,
    pb: PB,
    prefix: np.ndarray | torch.Tensor,
    steps: int,
    *,
    threads: int | None = None,
) -> np.ndarray:
    """Teacher-force ``prefix``, then feed each output back as the next input.

    Row 0 of the result predicts the element right after the prefix. The paper's prediction
    experiment is ``generate(model, pb, x[:1], len(x) - 1)`` compared with ``x[1:]``. The
    closed loop is one :meth:`HPRNNPB.rollout` (the fast NumPy kernel on the CPU).

    :param model: the network.
    :param pb: N PB rows (N = 1 for one sequence).
    :param prefix: (P, 2k), or (N, P, 2k) for a batch; P >= 1.
    :param steps: number of new rows to generate (>= 1).
    :param threads: torch threads (default: one for small networks, as :func:`hprnnpb.fit`).

    :return: (steps, 2k), or (N, steps, 2k) for a batched prefix, as float64.

    Example:
        >>> import numpy as np
        >>> from hprnnpb import HPRNNPB, PB, HPConfig, generate
        >>> model = HPRNNPB(HPConfig(), seed=0)
        >>> pb = PB.zeros(1, model.config)
        >>> generate(model, pb, np.array([[0.4, 0.5, 0.0, 0.0]]), steps=3).shape
        (3, 4)
    """
    if not is_int(steps) or steps < 1:
        raise ValueError(f"steps must be a positive int, got {steps!r}")
    steps = int(steps)
    x = torch.as_tensor(np.asarray(prefix) if not isinstance(prefix, torch.Tensor) else prefix)
    unbatched = x.ndim == 2
    if unbatched:
        x = x.unsqueeze(0)
    if x.ndim != 3 or x.shape[1] < 1:
        raise ValueError(f"prefix must be (P, 2k) or (N, P, 2k) with P >= 1, got {tuple(x.shape)}")
    if not bool(torch.isfinite(x).all()):
        raise ValueError("prefix contains NaN or inf")
    x = x.to(dtype=model.dtype, device=model.device)
    n, p, width = x.shape
    # One rollout: the prefix teacher-forced, then every step fed its own previous output.
    inputs = torch.cat([x, x.new_zeros(n, steps - 1, width)], dim=1)
    keep = torch.zeros(n, p + steps - 1, dtype=torch.bool)
    keep[:, :p] = True
    outputs, _ = model.rollout(inputs, pb, keep)
    rows = outputs[:, p - 1 :]
    out = rows.double().cpu().numpy()
    return out[0] if unbatched else out
