"""One rollout for every mode: teacher-forced, closed loop, or a mix, with a hand-written BPTT.

At each step the input is either the data or the network's own previous output (the
prediction mode of the paper feeds ``s^o(t-1)`` back as ``s^b(t)``):

    u(t) = keep(t) s^b(t) + (1 - keep(t)) s^o(t-1)
    h(t) = tanh(W u(t) + c + A h(t-1))                         (Eqs. input, hidden)
    s^o(t) = (U^d h^d(t) + c^d) * (U^v h^v(t) + c^v)           (Eqs. hiddenoutputbetween,
                                                                horizontal)

with the 2/3 and 1.7159 of Eq. hidden folded into the weights (:mod:`hprnnpb.nn.folded`); the
loops are :func:`~hprnnpb.nn.kernels.rollout_forward` and its backward. ``keep`` is 1 where the data
is fed (teacher forcing) and 0 where the output is fed back. With ``keep`` all ones this is the
teacher-forced pass of :meth:`HPRNNPB.forward`, which is faster for that case (one big input
product); this kernel serves closed-loop training (:attr:`FitConfig.closed_loop`), generation and
streaming.

:class:`MixedRollout` runs the time loops in NumPy on the CPU (several times less overhead per
call than torch on these small arrays) and in torch elsewhere; the gradient is BPTT of Eq.
energy through both paths (the recurrence and the fed-back outputs). The tests hold it to
autograd through the literal :meth:`HPRNNPB.step` loop in float64 and run ``gradcheck``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch.autograd.function import once_differentiable

from hprnnpb.nn.folded import FoldedWeights
from hprnnpb.nn.kernels import numpy_ok, rollout_backward, rollout_forward

__all__ = ["MixedRollout", "mixed_rollout"]


def _weights(W: Any, A: Any, Ud: Any, Uv: Any, cd: Any = None, cv: Any = None) -> FoldedWeights:
    """The step's weights as the kernels take them (no PB weights: ``c`` is given)."""
    return FoldedWeights(W, A, None, None, Ud, Uv, cd, cv, n_dorsal=Ud.shape[1])


class MixedRollout(torch.autograd.Function):
    """The rollout of the module docstring, batched over N sequences, time-major.

    Inputs: ``x`` (T, N, I) data, ``keep`` (T, N) 0/1 (no gradient), ``W`` (H, I), ``c`` (N,
    H), ``A`` (H, H), ``Ud`` (O, n_d), ``Uv`` (O, n_v), ``cd``, ``cv`` (O,), ``h0`` (N, H),
    ``y0`` (N, O) the output fed back at step 1 where ``keep`` is 0 there. Outputs: ``y`` (T,
    N, O) and ``h`` (T, N, H). First-order gradients only.
    """

    @staticmethod
    def forward(x, keep, W, c, A, Ud, Uv, cd, cv, h0, y0):  # type: ignore[override]
        tensors = [t.detach().contiguous() for t in (x, keep, W, c, A, Ud, Uv, cd, cv, h0, y0)]
        dtype = tensors[0].dtype
        tensors = [t.to(dtype) for t in tensors]
        if numpy_ok(*tensors):
            tensors = [t.numpy() for t in tensors]
        x, keep, W, c, A, Ud, Uv, cd, cv, h0, y0 = tensors
        out = rollout_forward(x, keep, _weights(W, A, Ud, Uv, cd, cv), c, h0, y0)
        if isinstance(x, np.ndarray):
            return tuple(torch.from_numpy(np.ascontiguousarray(a)) for a in out)
        return out

    @staticmethod
    def setup_context(ctx, inputs, output) -> None:
        _, keep, W, _, A, Ud, Uv, _, _, h0, _ = inputs
        u, h, xd, xv, _ = output
        ctx.save_for_backward(keep, W, A, Ud, Uv, h0, u, h, xd, xv)
        ctx.mark_non_differentiable(u, xd, xv)

    @staticmethod
    @once_differentiable
    def backward(ctx, g_u, g_h, g_xd, g_xv, g_y):  # type: ignore[override]
        keep, W, A, Ud, Uv, h0, u, h, xd, xv = ctx.saved_tensors
        dtype = h.dtype
        gY = torch.zeros_like(xd) if g_y is None else g_y.to(dtype).contiguous()
        gH = None if g_h is None else g_h.to(dtype).contiguous()
        args = [gY, gH, keep.to(dtype), h, xd, xv, W.to(dtype), A.to(dtype)]
        args += [Ud.to(dtype), Uv.to(dtype)]
        present = [a for a in args if a is not None]
        numpy = numpy_ok(*present)
        if numpy:
            args = [None if a is None else a.detach().contiguous().numpy() for a in args]
        gY, gH, keep_, h_, xd_, xv_, W_, A_, Ud_, Uv_ = args
        out = rollout_backward(gY, gH, keep_, h_, xd_, xv_, _weights(W_, A_, Ud_, Uv_))
        if numpy:
            ga, gxd, gxv, gx, gh0, gy0 = (torch.from_numpy(np.asarray(a)) for a in out)
        else:
            ga, gxd, gxv, gx, gh0, gy0 = out
        T, N, H = h.shape
        nd = Ud.shape[1]
        needs = ctx.needs_input_grad
        flat_ga = ga.reshape(T * N, H)
        grads: list[torch.Tensor | None] = [None] * 11
        if needs[0]:
            grads[0] = gx
        if needs[2]:
            grads[2] = flat_ga.t() @ u.reshape(T * N, -1)
        if needs[3]:
            grads[3] = ga.sum(dim=0)
        if needs[4]:
            previous = torch.cat([h0.to(dtype).unsqueeze(0), h[:-1]], dim=0).reshape(T * N, H)
            grad_a = torch.zeros_like(A, dtype=dtype)
            for sl in (slice(0, nd), slice(nd, H)):  # A is block-diagonal (the two streams)
                grad_a[sl, sl] = flat_ga[:, sl].t() @ previous[:, sl]
            grads[4] = grad_a
        flat_gxd, flat_gxv = gxd.reshape(T * N, -1), gxv.reshape(T * N, -1)
        if needs[5]:
            grads[5] = flat_gxd.t() @ h[..., :nd].reshape(T * N, nd)
        if needs[6]:
            grads[6] = flat_gxv.t() @ h[..., nd:].reshape(T * N, H - nd)
        if needs[7]:
            grads[7] = flat_gxd.sum(dim=0)
        if needs[8]:
            grads[8] = flat_gxv.sum(dim=0)
        if needs[9]:
            grads[9] = gh0
        if needs[10]:
            grads[10] = gy0
        return tuple(grads)


def mixed_rollout(
    x: torch.Tensor,
    keep: torch.Tensor,
    W: torch.Tensor,
    c: torch.Tensor,
    A: torch.Tensor,
    Ud: torch.Tensor,
    Uv: torch.Tensor,
    cd: torch.Tensor,
    cv: torch.Tensor,
    h0: torch.Tensor,
    y0: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Functional form of :class:`MixedRollout`; returns ``(y, h)``, both time-major.

    The off-diagonal blocks of ``A`` get a zero gradient: the two streams do not connect.
    """
    T, N, I = x.shape
    if keep.shape != (T, N):
        raise ValueError(f"keep must have shape {(T, N)}, got {tuple(keep.shape)}")
    if W.shape[1] != I or c.shape != (N, A.shape[0]) or h0.shape != (N, A.shape[0]):
        raise ValueError(
            f"shapes do not fit: x {tuple(x.shape)}, W {tuple(W.shape)}, c {tuple(c.shape)}, "
            f"h0 {tuple(h0.shape)}"
        )
    if y0.shape != (N, Ud.shape[0]) or Ud.shape[0] != I:
        raise ValueError(f"y0 must have shape {(N, I)}, got {tuple(y0.shape)}")
    _, h, _, _, y = MixedRollout.apply(x, keep, W, c, A, Ud, Uv, cd, cv, h0, y0)
    return y, h
