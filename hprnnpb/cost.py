"""Eq. energy: the cost of learning and recognition."""

from __future__ import annotations

import torch

__all__ = ["energy"]


def energy(outputs: torch.Tensor, targets: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """``C = 1/2 sum_t sum_k (s^b_k(t+1) - s^o_k(t))^2`` summed over sequences (Eq. energy).

    :param outputs: s^o, (N, T, 2k).
    :param targets: s^b shifted by one step, (N, T, 2k).
    :param mask: (N, T), 1 where a target exists (padding and steps outside a recognition
        window are 0).
    """
    diff = (outputs - targets) * mask.unsqueeze(-1)
    return 0.5 * (diff * diff).sum()
