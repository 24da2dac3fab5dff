"""The fused tanh recurrence behind the fast, teacher-forced path.

With PB held constant over a sequence, both hidden layers of Eq. input are plain Elman
recurrences with a per-sequence constant bias. Folding the 2/3 and 1.7159 of Eq. hidden
into the weights, the two streams become one recurrence of ``h = s / 1.7159``:

    h(t) = tanh(z(t) + A h(t-1)),   z(t) = 2/3 (W s^b(t) + Wbar PB),  A = 2/3 * 1.7159 V,

with A block-diagonal (dorsal, ventral). :class:`TanhRecurrence` runs it with a hand-written
backward pass (BPTT of Eq. energy restricted to the recurrence): per step there is one
matrix product each way, and the gradient of A is one large product over all steps.

The time loops are :func:`~hprnnpb.nn.kernels.hidden_loop` and its backward: on the CPU
on NumPy arrays, whose per-call overhead on these small arrays is several times lower than
torch's (about 1.5 us against 8 us for a 20 x 100 tanh here); on other devices on torch
tensors.
"""

from __future__ import annotations

import torch
from torch.autograd.function import once_differentiable

from hprnnpb.nn.kernels import hidden_loop, hidden_loop_backward, numpy_ok

__all__ = ["TanhRecurrence", "tanh_recurrence"]


class TanhRecurrence(torch.autograd.Function):
    """``h(t) = tanh(z(t) + h(t-1) A^T)`` for t = 1..T, batched over sequences.

    Time-major shapes: ``z`` (T, N, H), ``h0`` (N, H), ``A`` (H, H); returns ``h`` (T, N, H).
    ``blocks`` (sizes summing to H, or ``None``) declares A block-diagonal: the gradient of
    A is then computed on the diagonal blocks only (the rest is zero), which halves its cost
    for the two streams. First-order gradients only (checked against autograd and
    ``gradcheck`` in the tests).
    """

    @staticmethod
    def forward(
        z: torch.Tensor,
        h0: torch.Tensor,
        A: torch.Tensor,
        blocks: tuple[int, ...] | None = None,
    ) -> torch.Tensor:
        z = z.detach().contiguous()
        h0, a_t = h0.detach().to(z.dtype).contiguous(), A.detach().t().contiguous()
        if numpy_ok(z, h0, a_t):
            return torch.from_numpy(hidden_loop(z.numpy(), h0.numpy(), a_t.numpy()))
        return hidden_loop(z, h0, a_t)

    @staticmethod
    def setup_context(ctx, inputs, output) -> None:
        _, h0, A, blocks = inputs
        ctx.blocks = blocks
        ctx.save_for_backward(h0, A, output)

    @staticmethod
    @once_differentiable
    def backward(ctx, grad_h: torch.Tensor):
        h0, A, h = ctx.saved_tensors
        hidden = h.shape[-1]
        grad_t = grad_h.contiguous()
        a = A.detach().contiguous()
        if numpy_ok(grad_t, h, a):
            gz, carry = hidden_loop_backward(grad_t.numpy(), h.numpy(), a.numpy())
            grad_z, carry = torch.from_numpy(gz), torch.from_numpy(carry)
        else:
            grad_z, carry = hidden_loop_backward(grad_t, h, a)
        grad_a = None
        if ctx.needs_input_grad[2]:
            previous = torch.cat([h0.to(h.dtype).unsqueeze(0), h[:-1]], dim=0)
            gz, prev = grad_z.reshape(-1, hidden), previous.reshape(-1, hidden)
            if ctx.blocks is None:
                grad_a = gz.t() @ prev
            else:
                grad_a = torch.zeros_like(a)
                start = 0
                for size in ctx.blocks:
                    sl = slice(start, start + size)
                    grad_a[sl, sl] = gz[:, sl].t() @ prev[:, sl]
                    start += size
        grad_h0 = carry.to(h0.dtype) if ctx.needs_input_grad[1] else None
        return grad_z, grad_h0, grad_a, None


def tanh_recurrence(
    z: torch.Tensor,
    h0: torch.Tensor,
    A: torch.Tensor,
    blocks: tuple[int, ...] | None = None,
) -> torch.Tensor:
    """Functional form of :class:`TanhRecurrence`."""
    if blocks is not None and sum(blocks) != A.shape[0]:
        raise ValueError(f"blocks {blocks} do not sum to the size of A {tuple(A.shape)}")
    return TanhRecurrence.apply(z, h0, A, blocks)
