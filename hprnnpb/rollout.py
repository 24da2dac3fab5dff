"""One rollout for every mode: teacher-forced, closed loop, or a mix, with a hand-written BPTT.

At each step the input is either the data or the network's own previous output (the
prediction mode of the paper feeds ``s^o(t-1)`` back as ``s^b(t)``):

    u(t) = keep(t) s^b(t) + (1 - keep(t)) s^o(t-1)
    h(t) = tanh(W u(t) + c + A h(t-1))                         (Eqs. input, hidden)
    s^o(t) = (U^d h^d(t) + c^d) * (U^v h^v(t) + c^v)           (Eqs. hiddenoutputbetween,
                                                                horizontal)

with the 2/3 and 1.7159 of Eq. hidden folded into ``W = 2/3 [W^d; W^v]``, ``c = 2/3 (Wbar PB
+ b)``, ``A = 2/3 * 1.7159 diag(V^d, V^v)`` and ``U = 1.7159 U`` (``h = s / 1.7159``), as in
:mod:`hprnnpb.recurrence`. ``keep`` is 1 where the data is fed (teacher forcing) and 0 where
the output is fed back. With ``keep`` all ones this is the teacher-forced pass of
:meth:`HPRNNPB.forward`, which is faster for that case (one big input product); this kernel
serves closed-loop training (:attr:`FitConfig.closed_loop`), generation and streaming.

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

__all__ = ["MixedRollout", "mixed_rollout"]


def _is_numpy_ok(*tensors: torch.Tensor) -> bool:
    return all(
        t.device.type == "cpu" and t.dtype in (torch.float32, torch.float64) for t in tensors
    )


def _tanh(x: Any) -> Any:
    return np.tanh(x) if isinstance(x, np.ndarray) else torch.tanh(x)


def _empty(like: Any, shape: tuple[int, ...]) -> Any:
    if isinstance(like, np.ndarray):
        return np.empty(shape, dtype=like.dtype)
    return torch.empty(shape, dtype=like.dtype, device=like.device)


def _forward_loop(
    x: Any, keep: Any, W: Any, c: Any, A: Any, Ud: Any, Uv: Any, cd: Any, cv: Any, h0: Any, y0: Any
) -> tuple[Any, Any, Any, Any, Any]:
    """The time loop on NumPy arrays or torch tensors (same operators for both)."""
    T, N, _ = x.shape
    H, O = A.shape[0], Ud.shape[0]
    nd = Ud.shape[1]
    u_all, h_all = _empty(x, x.shape), _empty(x, (T, N, H))
    xd_all, xv_all, y_all = _empty(x, (T, N, O)), _empty(x, (T, N, O)), _empty(x, (T, N, O))
    # Contiguous transposes: BLAS runs a product with a transposed view several times slower.
    if isinstance(x, np.ndarray):
        W_t, A_t, Ud_t, Uv_t = (np.ascontiguousarray(m.T) for m in (W, A, Ud, Uv))
    else:
        W_t, A_t, Ud_t, Uv_t = (m.T.contiguous() for m in (W, A, Ud, Uv))
    if isinstance(x, np.ndarray) and bool((keep == 1).all()):
        # Teacher forced throughout (the streaming window while the ball is seen): the input
        # and output products need no step-by-step loop, only the recurrence does; about
        # three times less per-row overhead.
        drive = x @ W_t + c
        h = h0
        for t in range(T):
            h = np.tanh(drive[t] + h @ A_t)
            h_all[t] = h
        xd_all[...] = h_all[..., :nd] @ Ud_t + cd
        xv_all[...] = h_all[..., nd:] @ Uv_t + cv
        np.multiply(xd_all, xv_all, out=y_all)
        u_all[...] = x
        return u_all, h_all, xd_all, xv_all, y_all
    h, y = h0, y0
    for t in range(T):
        k = keep[t][:, None]
        u = k * x[t] + (1.0 - k) * y
        h = _tanh(u @ W_t + c + h @ A_t)
        xd = h[:, :nd] @ Ud_t + cd
        xv = h[:, nd:] @ Uv_t + cv
        y = xd * xv
        u_all[t], h_all[t], xd_all[t], xv_all[t], y_all[t] = u, h, xd, xv, y
    return u_all, h_all, xd_all, xv_all, y_all


def _backward_loop(
    gY: Any, gH: Any, keep: Any, h: Any, xd: Any, xv: Any, W: Any, A: Any, Ud: Any, Uv: Any
) -> tuple[Any, Any, Any, Any, Any, Any]:
    """BPTT through the recurrence and the fed-back outputs.

    Returns dL/da (T, N, H) for the pre-activations, dL/dx^d and dL/dx^v (T, N, O), dL/dx for
    the data inputs (T, N, I), and the gradients of h(0) and of the output fed at step 1.
    """
    T, N, _ = h.shape
    ga_all = _empty(h, h.shape)
    gxd_all, gxv_all = _empty(xd, xd.shape), _empty(xd, xd.shape)
    gx_all = _empty(h, (T, N, W.shape[1]))
    carry_h = 0.0 * h[0]
    carry_y = 0.0 * xd[0]
    for t in range(T - 1, -1, -1):
        gy = gY[t] + carry_y
        gxd = gy * xv[t]
        gxv = gy * xd[t]
        gh = carry_h if gH is None else carry_h + gH[t]
        if isinstance(gh, np.ndarray):
            gh = np.concatenate([gxd @ Ud, gxv @ Uv], axis=1) + gh
        else:
            gh = torch.cat([gxd @ Ud, gxv @ Uv], dim=1) + gh
        ga = gh * (1.0 - h[t] * h[t])
        carry_h = ga @ A
        gu = ga @ W
        k = keep[t][:, None]
        carry_y = (1.0 - k) * gu
        ga_all[t], gxd_all[t], gxv_all[t], gx_all[t] = ga, gxd, gxv, k * gu
    return ga_all, gxd_all, gxv_all, gx_all, carry_h, carry_y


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
        if _is_numpy_ok(*tensors):
            arrays = [t.numpy() for t in tensors]
            out = _forward_loop(*arrays)
            return tuple(torch.from_numpy(np.ascontiguousarray(a)) for a in out)
        return _forward_loop(*tensors)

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
        if _is_numpy_ok(*present):
            np_args = [None if a is None else a.detach().contiguous().numpy() for a in args]
            out = _backward_loop(*np_args)
            ga, gxd, gxv, gx, gh0, gy0 = (torch.from_numpy(np.asarray(a)) for a in out)
        else:
            ga, gxd, gxv, gx, gh0, gy0 = _backward_loop(*args)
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
