"""Prediction mode: closed-loop generation from a given or recognised PB."""

from __future__ import annotations

import numpy as np
import torch

from hprnnpb.model import HPRNNPB
from hprnnpb.pb import PB
from hprnnpb.validation import is_int


@torch.no_grad()
def generate(model: HPRNNPB, pb: PB, prefix: np.ndarray | torch.Tensor, steps: int) -> np.ndarray:
    """Teacher-force ``prefix``, then feed each output back as the next input.

    Row 0 of the result predicts the element right after the prefix. The paper's prediction
    experiment is ``generate(model, pb, x[:1], len(x) - 1)`` compared with ``x[1:]``.

    Args:
        model: the network.
        pb: N PB rows (N = 1 for one sequence).
        prefix: (P, 2k), or (N, P, 2k) for a batch; P >= 1.
        steps: number of new rows to generate (>= 1).

    Returns:
        (steps, 2k), or (N, steps, 2k) for a batched prefix, as float64.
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
    outputs, state = model(x, pb)
    current = outputs[:, -1]
    rows = [current]
    for _ in range(steps - 1):
        current, state = model.step(current, pb, state)
        rows.append(current)
    out = torch.stack(rows, dim=1).double().cpu().numpy()
    return out[0] if unbatched else out
