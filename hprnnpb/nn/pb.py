"""Parametric-bias values: internal values rho and their activations PB = f(rho)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from hprnnpb.nn.config import HPConfig
from hprnnpb.nn.functional import lecun_tanh, lecun_tanh_inverse

__all__ = ["PB"]

ArrayLike = torch.Tensor | np.ndarray | list | tuple


def _as_matrix(name: str, value: ArrayLike) -> torch.Tensor:
    t = value if isinstance(value, torch.Tensor) else torch.as_tensor(np.asarray(value))
    if not t.is_floating_point():
        t = t.to(torch.get_default_dtype())
    if t.ndim == 1:
        t = t.unsqueeze(0)
    if t.ndim != 2:
        raise ValueError(f"PB.{name} must have shape (N, n_pb), got {tuple(t.shape)}")
    if not bool(torch.isfinite(t).all()):
        raise ValueError(f"PB.{name} contains NaN or inf")
    return t


@dataclass(frozen=True, repr=False)
class PB:
    """Parametric bias of N sequences.

    :ivar rho_d: internal values rho^d, shape (N, n_pb_dorsal). PB^d = f(rho^d) feeds the
        ventral hidden layer through Wbar^v (Eq. input).
    :ivar rho_v: internal values rho^v, shape (N, n_pb_ventral). PB^v = f(rho^v) feeds the
        dorsal hidden layer through Wbar^d.

    One-dimensional inputs are read as N = 1. Tensors are kept as given (so autograd can
    flow through them); arrays and lists are converted.
    """

    rho_d: torch.Tensor
    rho_v: torch.Tensor

    def __post_init__(self) -> None:
        rho_d = _as_matrix("rho_d", self.rho_d)
        rho_v = _as_matrix("rho_v", self.rho_v)
        if rho_d.shape[0] != rho_v.shape[0]:
            raise ValueError(
                f"PB.rho_d and PB.rho_v disagree on N: {rho_d.shape[0]} vs {rho_v.shape[0]}"
            )
        object.__setattr__(self, "rho_d", rho_d)
        object.__setattr__(self, "rho_v", rho_v)

    @classmethod
    def zeros(cls, n: int, config: HPConfig, dtype: torch.dtype | None = None) -> PB:
        """Initial PB of the paper: rho = 0 for N sequences."""
        dtype = dtype or torch.get_default_dtype()
        return cls(
            torch.zeros(n, config.n_pb_dorsal, dtype=dtype),
            torch.zeros(n, config.n_pb_ventral, dtype=dtype),
        )

    @classmethod
    def from_values(cls, pb_d: ArrayLike, pb_v: ArrayLike) -> PB:
        """Build from activations (PB^d, PB^v) by inverting Eq. PB-trans."""
        return cls(
            lecun_tanh_inverse(_as_matrix("pb_d", pb_d)),
            lecun_tanh_inverse(_as_matrix("pb_v", pb_v)),
        )

    @property
    def values(self) -> tuple[torch.Tensor, torch.Tensor]:
        """(PB^d, PB^v) = f(rho) (Eq. PB-trans)."""
        return lecun_tanh(self.rho_d), lecun_tanh(self.rho_v)

    def __len__(self) -> int:
        return int(self.rho_d.shape[0])

    def __repr__(self) -> str:
        """Both the internal values rho and the activations PB = f(rho) (Eq. PB-trans):
        the CLI and the reports show f(rho)."""
        pb_d, pb_v = (v.detach().cpu().double().numpy() for v in self.values)
        rho_d = self.rho_d.detach().cpu().double().numpy()
        rho_v = self.rho_v.detach().cpu().double().numpy()
        head = f"PB(N={len(self)}; rows: rho_d, rho_v -> PB^d = f(rho_d), PB^v = f(rho_v)"
        rows = [
            f"  [{', '.join(f'{x:.4g}' for x in a)}], [{', '.join(f'{x:.4g}' for x in b)}]"
            f" -> [{', '.join(f'{x:.4g}' for x in c)}], [{', '.join(f'{x:.4g}' for x in d)}]"
            for a, b, c, d in list(zip(rho_d, rho_v, pb_d, pb_v, strict=True))[:6]
        ]
        more = [f"  ... {len(self) - 6} more"] if len(self) > 6 else []
        return "\n".join([head, *rows, *more]) + ")"

    def __getitem__(self, index: int | slice | list[int] | np.ndarray) -> PB:
        """Select sequences; an int keeps the N axis (N = 1)."""
        if isinstance(index, int | np.integer):
            i = int(index)
            if not -len(self) <= i < len(self):
                raise IndexError(f"PB index {i} is out of range for {len(self)} sequences")
            i %= len(self)
            index = slice(i, i + 1)
        return PB(self.rho_d[index], self.rho_v[index])

    def detach(self) -> PB:
        """A copy cut from the autograd graph, on the CPU."""
        return PB(self.rho_d.detach().cpu().clone(), self.rho_v.detach().cpu().clone())

    def to(self, *args, **kwargs) -> PB:
        """``Tensor.to`` on both fields."""
        return PB(self.rho_d.to(*args, **kwargs), self.rho_v.to(*args, **kwargs))

    def numpy(self) -> np.ndarray:
        """Activations as one array (N, n_pb_dorsal + n_pb_ventral): [PB^d, PB^v]."""
        pb_d, pb_v = self.values
        return torch.cat([pb_d, pb_v], dim=1).detach().cpu().double().numpy()

    @staticmethod
    def cat(items: list[PB]) -> PB:
        """Concatenate along N."""
        if not items:
            raise ValueError("PB.cat needs at least one PB")
        return PB(torch.cat([p.rho_d for p in items]), torch.cat([p.rho_v for p in items]))
