"""The HP-RNNPB step on folded weights, and the time loops built from it (NumPy or torch).

One step (the folded Eqs. input, hidden, hiddenoutputbetween and horizontal; see
:mod:`hprnnpb.nn.folded`):

    h(t) = tanh(W u(t) + c + A h(t-1))                             (:func:`hidden_step`)
    s^o(t) = (U^d h^d(t) + c^d) * (U^v h^v(t) + c^v)                (:func:`readout`)

Every function works on NumPy arrays and on torch tensors with the same operators, so the
autograd functions of :mod:`hprnnpb.nn.recurrence` and :mod:`hprnnpb.nn.rollout` (NumPy on
the CPU, where its per-call overhead on these small arrays is several times lower than
torch's, torch elsewhere) and the online recogniser run one definition. The backward loops
are BPTT of Eq. energy through the same step.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from hprnnpb.nn.folded import FoldedWeights
from hprnnpb.nn.functional import horizontal_product, tanh, tanh_slope

__all__ = [
    "hidden_loop",
    "hidden_loop_backward",
    "hidden_step",
    "numpy_ok",
    "readout",
    "rollout_backward",
    "rollout_forward",
    "step",
]


def numpy_ok(*tensors: torch.Tensor) -> bool:
    """Whether the loops may run on NumPy views of these tensors (CPU, float32 / 64)."""
    return all(
        t.device.type == "cpu" and t.dtype in (torch.float32, torch.float64) for t in tensors
    )


def _empty(like: Any, shape: tuple[int, ...]) -> Any:
    if isinstance(like, np.ndarray):
        return np.empty(shape, dtype=like.dtype)
    return torch.empty(shape, dtype=like.dtype, device=like.device)


def _cat(parts: list[Any]) -> Any:
    if isinstance(parts[0], np.ndarray):
        return np.concatenate(parts, axis=-1)
    return torch.cat(parts, dim=-1)


def hidden_step(drive: Any, h: Any, A_t: Any) -> Any:
    """Eqs. input and hidden, folded: ``h(t) = tanh(drive(t) + A h(t-1))``, where ``drive
    = W u(t) + c`` is the step's input and PB term; ``A_t`` is A transposed, rows are
    sequences."""
    return tanh(drive + h @ A_t)


def readout(h: Any, w: FoldedWeights) -> tuple[Any, Any]:
    """Eq. hiddenoutputbetween, folded: ``(x^d, x^v) = (U^d h^d + c^d, U^v h^v + c^v)``."""
    nd = w.n_dorsal
    return h[..., :nd] @ w.U_d_t + w.c_d, h[..., nd:] @ w.U_v_t + w.c_v


def step(u: Any, h: Any, c: Any, w: FoldedWeights) -> tuple[Any, Any]:
    """One step for a batch: inputs ``u`` (K, 2k), states ``h`` (K, H), PB constants ``c``
    (K, H) -> the new states and the outputs s^o (K, 2k) (Eq. horizontal)."""
    h = hidden_step(u @ w.W_t + c, h, w.A_t)
    return h, horizontal_product(*readout(h, w))


def hidden_loop(drive: Any, h0: Any, A_t: Any) -> Any:
    """:func:`hidden_step` over time: ``drive`` (T, N, H), ``h0`` (N, H) -> h (T, N, H)."""
    h = _empty(drive, drive.shape)
    prev = h0
    for t in range(drive.shape[0]):
        h[t] = prev = hidden_step(drive[t], prev, A_t)
    return h


def hidden_loop_backward(grad: Any, h: Any, A: Any) -> tuple[Any, Any]:
    """BPTT of :func:`hidden_loop`: ``dz(t) = (dL/dh(t) + dz(t+1) A) * (1 - h(t)^2)``.

    :return: (dL/d drive, dL/d h0).
    """
    grad_z = _empty(grad, grad.shape)
    carry = 0.0 * grad[0]
    for t in range(grad.shape[0] - 1, -1, -1):
        grad_z[t] = dz = (grad[t] + carry) * tanh_slope(h[t])
        carry = dz @ A
    return grad_z, carry


def rollout_forward(
    x: Any, keep: Any, w: FoldedWeights, c: Any, h0: Any, y0: Any
) -> tuple[Any, Any, Any, Any, Any]:
    """The step over time, each step's input the data where ``keep`` is 1 and the previous
    output where it is 0: ``u(t) = keep(t) s^b(t) + (1 - keep(t)) s^o(t-1)``.

    :param x: (T, N, 2k) data. :param keep: (T, N) 0/1. :param c: (N, H) PB constants.
    :param h0: (N, H) the state before step 1. :param y0: (N, 2k) the output fed back at
        step 1 where ``keep`` is 0 there.
    :return: (u, h, x^d, x^v, s^o), time-major.
    """
    T, N, _ = x.shape
    H, O = w.A.shape[0], w.U_d.shape[0]
    if isinstance(x, np.ndarray) and bool((keep == 1).all()):
        # Teacher forced throughout (the streaming window while the ball is seen): the input
        # and output products need no step-by-step loop, only the recurrence does; about
        # three times less per-row overhead.
        h_all = hidden_loop(x @ w.W_t + c, h0, w.A_t)
        xd_all, xv_all = readout(h_all, w)
        return x.copy(), h_all, xd_all, xv_all, horizontal_product(xd_all, xv_all)
    u_all, h_all = _empty(x, x.shape), _empty(x, (T, N, H))
    xd_all, xv_all, y_all = _empty(x, (T, N, O)), _empty(x, (T, N, O)), _empty(x, (T, N, O))
    h, y = h0, y0
    for t in range(T):
        k = keep[t][:, None]
        u = k * x[t] + (1.0 - k) * y
        h = hidden_step(u @ w.W_t + c, h, w.A_t)
        xd, xv = readout(h, w)
        y = horizontal_product(xd, xv)
        u_all[t], h_all[t], xd_all[t], xv_all[t], y_all[t] = u, h, xd, xv, y
    return u_all, h_all, xd_all, xv_all, y_all


def rollout_backward(
    gY: Any, gH: Any, keep: Any, h: Any, xd: Any, xv: Any, w: FoldedWeights
) -> tuple[Any, Any, Any, Any, Any, Any]:
    """BPTT of :func:`rollout_forward` through the recurrence and the fed-back outputs.

    :return: dL/da (T, N, H) for the pre-activations, dL/dx^d and dL/dx^v (T, N, 2k), dL/dx
        for the data inputs (T, N, 2k), and the gradients of h(0) and of the output fed at
        step 1.
    """
    T, N, _ = h.shape
    ga_all = _empty(h, h.shape)
    gxd_all, gxv_all = _empty(xd, xd.shape), _empty(xd, xd.shape)
    gx_all = _empty(h, (T, N, w.W.shape[1]))
    carry_h = 0.0 * h[0]
    carry_y = 0.0 * xd[0]
    for t in range(T - 1, -1, -1):
        gy = gY[t] + carry_y
        gxd = gy * xv[t]  # Eq. horizontal's two factors
        gxv = gy * xd[t]
        gh = carry_h if gH is None else carry_h + gH[t]
        gh = _cat([gxd @ w.U_d, gxv @ w.U_v]) + gh
        ga = gh * tanh_slope(h[t])
        carry_h = ga @ w.A
        gu = ga @ w.W
        k = keep[t][:, None]
        carry_y = (1.0 - k) * gu
        ga_all[t], gxd_all[t], gxv_all[t], gx_all[t] = ga, gxd, gxv, k * gu
    return ga_all, gxd_all, gxv_all, gx_all, carry_h, carry_y
