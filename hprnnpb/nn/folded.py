"""The network's weights with the constants of Eq. hidden folded in, for the fast kernels.

Writing ``h = s / 1.7159`` for the hidden states, Eqs. input, hidden, hiddenoutputbetween and
horizontal become

    h(t) = tanh(W u(t) + c + A h(t-1)),      c = B [PB^d; PB^v] + b,
    s^o(t) = (U^d h^d(t) + c^d) * (U^v h^v(t) + c^v),

with ``W = 2/3 [W^d; W^v]``, ``A = 2/3 * 1.7159 diag(V^d, V^v)``, ``B = 2/3 [[0, Wbar^d],
[Wbar^v, 0]]`` (the cross-wiring: PB^v feeds the dorsal rows, PB^d the ventral ones),
``b = 2/3 [b^d; b^v]`` and ``U = 1.7159 U``. :class:`FoldedWeights` holds them once, as torch
tensors (differentiable, for the autograd paths) or as float64 NumPy arrays (for the
streaming kernels); :mod:`hprnnpb.nn.kernels` runs the step on either.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from hprnnpb import paper

if TYPE_CHECKING:
    from hprnnpb.nn.model import HPRNNPB

__all__ = ["FoldedWeights", "cross_wired"]


def cross_wired(wbar_d: Any, wbar_v: Any) -> Any:
    """The PB weights of Eq. input as one matrix over ``[PB^d; PB^v]``: ``[[0, Wbar^d],
    [Wbar^v, 0]]``, shape (n_d + n_v, n_1 + n_2). The dorsal rows read PB^v through Wbar^d,
    the ventral rows PB^d through Wbar^v (tensors or arrays)."""
    (nd, n2), (nv, n1) = wbar_d.shape, wbar_v.shape
    if isinstance(wbar_d, np.ndarray):
        out = np.zeros((nd + nv, n1 + n2), dtype=wbar_d.dtype)
        out[:nd, n1:] = wbar_d
        out[nd:, :n1] = wbar_v
        return out
    zeros = wbar_d.new_zeros
    top = torch.cat([zeros(nd, n1), wbar_d], dim=1)
    bottom = torch.cat([wbar_v, zeros(nv, n2)], dim=1)
    return torch.cat([top, bottom], dim=0)


@dataclass(frozen=True)
class FoldedWeights:
    """The folded weights of the module docstring (torch tensors, or NumPy arrays).

    :ivar W: (H, 2k) input weights. :ivar A: (H, H) context weights (block-diagonal).
    :ivar B: (H, n_1 + n_2) PB weights (:func:`cross_wired`). :ivar b: (H,) hidden biases.
    :ivar U_d: (2k, n_d), :ivar U_v: (2k, n_v) readouts. :ivar c_d, c_v: (2k,) output
    biases. :ivar n_dorsal: n_d, the dorsal rows come first.
    The ``*_t`` attributes are contiguous transposes for the per-step products (BLAS runs a
    product with a transposed view several times slower here).
    """

    W: Any
    A: Any
    B: Any
    b: Any
    U_d: Any
    U_v: Any
    c_d: Any
    c_v: Any
    n_dorsal: int

    @classmethod
    def from_model(cls, model: HPRNNPB) -> FoldedWeights:
        """Torch tensors in the model's dtype, differentiable in its parameters."""
        two_thirds, scale = paper.LECUN_B, paper.LECUN_A
        c = model.config
        zeros_h = model.W_d.new_zeros(c.n_dorsal + c.n_ventral)
        zeros_o = model.W_d.new_zeros(c.n_io)
        bias = torch.cat([model.b_d, model.b_v]) if c.bias else zeros_h
        u_d, u_v, c_d, c_v = model.readouts()
        return cls(
            W=two_thirds * torch.cat(model.input_weights(), dim=0),
            A=(two_thirds * scale) * torch.block_diag(model.V_d, model.V_v),
            B=two_thirds * cross_wired(model.Wbar_d, model.Wbar_v),
            b=two_thirds * bias,
            U_d=scale * u_d,
            U_v=scale * u_v,
            c_d=zeros_o if c_d is None else c_d,
            c_v=zeros_o if c_v is None else c_v,
            n_dorsal=c.n_dorsal,
        )

    @classmethod
    def arrays(cls, model: HPRNNPB) -> FoldedWeights:
        """Float64 NumPy copies for the streaming kernels (no gradient). W, A, U and the
        biases are folded in the model's dtype, as the fast path uses them; the PB weights B
        are folded from float64 copies of Wbar, since the recogniser scores many PB rows
        through them."""
        with torch.no_grad():
            t = cls.from_model(model)
            wbar_d, wbar_v = (
                w.detach().cpu().double().numpy() for w in (model.Wbar_d, model.Wbar_v)
            )

        def f64(x: torch.Tensor) -> np.ndarray:
            return x.detach().cpu().double().numpy()

        return cls(
            W=f64(t.W),
            A=f64(t.A),
            B=paper.LECUN_B * cross_wired(wbar_d, wbar_v),
            b=f64(t.b),
            U_d=f64(t.U_d),
            U_v=f64(t.U_v),
            c_d=f64(t.c_d),
            c_v=f64(t.c_v),
            n_dorsal=t.n_dorsal,
        )

    W_t = property(lambda self: self._transposed("W"), doc="W transposed (contiguous)")
    A_t = property(lambda self: self._transposed("A"), doc="A transposed (contiguous)")
    B_t = property(lambda self: self._transposed("B"), doc="B transposed (contiguous)")
    U_d_t = property(lambda self: self._transposed("U_d"), doc="U_d transposed (contiguous)")
    U_v_t = property(lambda self: self._transposed("U_v"), doc="U_v transposed (contiguous)")

    def _transposed(self, name: str) -> Any:
        """``name`` transposed and contiguous, made once per instance."""
        cache = self.__dict__.setdefault("_transposes", {})
        if name not in cache:
            m = getattr(self, name)
            cache[name] = (
                np.ascontiguousarray(m.T) if isinstance(m, np.ndarray) else m.T.contiguous()
            )
        return cache[name]

    def constant(self, pb_values: Any) -> Any:
        """Eq. input's per-sequence constant, folded: ``c = [PB^d, PB^v] B^T + b``, shape (K,
        H) for PB activations (K, n_1 + n_2) (PB^d first)."""
        return pb_values @ self.B_t + self.b
