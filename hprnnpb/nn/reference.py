"""A literal, step-by-step reference of the teacher-forced pass.

It loops :meth:`HPRNNPB.step` (the paper's equations as printed) over time, batched over
sequences, with autograd doing BPTT. The fast path :meth:`HPRNNPB.forward` is tested against
it in float64; the speed benchmark uses it as the baseline.
"""

from __future__ import annotations

import torch

from hprnnpb.nn.model import HPRNNPB, State
from hprnnpb.nn.pb import PB

__all__ = ["reference_forward"]


def reference_forward(
    model: HPRNNPB, inputs: torch.Tensor, pb: PB, state: State | None = None
) -> tuple[torch.Tensor, State]:
    """Same contract as ``model(inputs, pb, state)`` for batched (N, T, 2k) inputs."""
    if inputs.ndim != 3:
        raise ValueError(f"inputs must be (N, T, 2k), got {tuple(inputs.shape)}")
    inputs = inputs.to(dtype=model.dtype, device=model.device)
    state = model.initial_state(inputs.shape[0]) if state is None else state
    outputs = []
    for t in range(inputs.shape[1]):
        s_o, state = model.step(inputs[:, t], pb, state)
        outputs.append(s_o)
    return torch.stack(outputs, dim=1), state
