"""Eq. energy, the cost of learning and recognition, and the priors ``fit`` may add to it."""

from __future__ import annotations

import torch

__all__ = ["energy", "pb_cross_covariance"]


def energy(outputs: torch.Tensor, targets: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """``C = 1/2 sum_t sum_k (s^b_k(t+1) - s^o_k(t))^2`` summed over sequences (Eq. energy).

    :param outputs: s^o, (N, T, 2k).
    :param targets: s^b shifted by one step, (N, T, 2k).
    :param mask: (N, T), 1 where a target exists (padding and steps outside a recognition
        window are 0).
    """
    diff = (outputs - targets) * mask.unsqueeze(-1)
    return 0.5 * (diff * diff).sum()


def pb_cross_covariance(pb_d: torch.Tensor, pb_v: torch.Tensor) -> torch.Tensor:
    """Sum over unit pairs of the squared covariance, across the sequences, of PB^d and
    PB^v: ``sum_ij (1/N sum_n (p^d_ni - mean_i)(p^v_nj - mean_j))^2`` (not in the paper).

    A disentangling prior: when every combination of "what" and "where" is trained equally
    often, a PB^v that carries "where" alone does not covary with a PB^d that carries
    "what", so the penalty pushes the part of one property that leaks onto the other
    stream's unit out of it. Covariance rather than correlation: the correlation is scale
    free, so its gradient grows without bound while the PB still sit near their common start
    and a step of Adam's fixed size overshoots to a correlation of +-1, where that gradient
    vanishes (measured: every weight from 0.1 to 10 ended at |r| = 1 on a toy set).

    :param pb_d: PB^d values, (N, n_1), N >= 2 sequences.
    :param pb_v: PB^v values, (N, n_2).
    """
    if pb_d.shape[0] != pb_v.shape[0] or pb_d.shape[0] < 2:
        raise ValueError(
            f"need the same number (>= 2) of sequences for PB^d and PB^v, "
            f"got {pb_d.shape[0]} and {pb_v.shape[0]}"
        )
    d = pb_d - pb_d.mean(dim=0)
    v = pb_v - pb_v.mean(dim=0)
    cov = d.T @ v / pb_d.shape[0]  # (n_1, n_2)
    return (cov * cov).sum()
