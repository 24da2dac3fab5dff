"""The paper's elementwise equations, each written once for torch tensors and NumPy arrays.

Every function takes either and returns the same kind, so the autograd paths (torch), the
hand-written kernels and the online recogniser (NumPy) evaluate one definition.
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np
import torch

from hprnnpb import paper

__all__ = [
    "horizontal_product",
    "lecun_tanh",
    "lecun_tanh_derivative",
    "lecun_tanh_inverse",
    "tanh",
    "tanh_slope",
]

_A = TypeVar("_A", torch.Tensor, np.ndarray)


def tanh(x: _A) -> _A:
    """``tanh`` of a tensor or an array (the folded form of Eq. hidden, ``h = s / 1.7159``)."""
    return np.tanh(x) if isinstance(x, np.ndarray) else torch.tanh(x)


def tanh_slope(h: _A) -> _A:
    """``d tanh(a) / d a = 1 - h^2`` at ``h = tanh(a)``: the slope BPTT and RTRL carry
    through the folded Eq. hidden."""
    return 1.0 - h * h


def lecun_tanh(y: _A) -> _A:
    """Eqs. hidden and PB-trans: ``f(y) = 1.7159 tanh(2/3 y)``."""
    return paper.LECUN_A * tanh(paper.LECUN_B * y)


def lecun_tanh_derivative(y: _A) -> _A:
    """``f'(y) = 1.7159 * 2/3 * (1 - tanh(2/3 y)^2)`` of Eqs. hidden and PB-trans (the PB
    units' slope in recognition: d PB / d rho)."""
    t = tanh(paper.LECUN_B * y)
    return paper.LECUN_A * paper.LECUN_B * (1.0 - t * t)


def lecun_tanh_inverse(s: torch.Tensor) -> torch.Tensor:
    """Inverse of :func:`lecun_tanh` on (-1.7159, 1.7159): rho from PB (Eq. PB-trans)."""
    if torch.any(s.abs() >= paper.LECUN_A):
        raise ValueError(f"PB values must lie strictly inside (-{paper.LECUN_A}, {paper.LECUN_A})")
    return torch.atanh(s / paper.LECUN_A) / paper.LECUN_B


def horizontal_product(x_d: _A, x_v: _A) -> _A:
    """Eq. horizontal: ``s^o = x^d * x^v``, the dorsal and ventral outputs joined unit by unit."""
    return x_d * x_v
