"""The paper's optimizer ("Learning mode") and its PB update rules.

* Weights: gradient descent with one adaptive rate per weight (Kleesiek et al. 2013):
  ``Delta w_ij = -eta_ij dC/dw_ij``; eta_ij is multiplied by xi+ (capped at eta_max) when
  the gradients of two consecutive epochs agree in sign (sigma_ij > 0), by xi- (floored at
  eta_min) when they disagree (sigma_ij < 0), and kept otherwise.
* PB in learning mode, Eq. PB-error: ``rho_i(e+1) = rho_i(e) + gamma_i sum_t delta^PB_i(t)``
  with ``gamma_i = M_gamma |1/T sum_t delta^PB_i(t)|`` and ``delta^PB = -dC/drho``.
* PB in recognition mode, Eq. PB_recognition: the same sum over the last ``a`` steps with a
  constant rate gamma (plain gradient descent on rho).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import torch

from hprnnpb import paper

__all__ = ["AdaptiveRateGD", "pb_learning_step"]


class AdaptiveRateGD(torch.optim.Optimizer):
    """Per-weight adaptive learning rates of the paper (equations of "Learning mode").

    :param params: parameters or parameter groups; a group's ``lr`` is the initial eta of its
        weights (the paper: 1e-3 dorsal, 1e-5 ventral).
    :param xi_plus, xi_minus: rate multipliers (> 1 and < 1).
    :param eta_min, eta_max: bounds of every rate.
    """

    def __init__(
        self,
        params: Iterable[torch.Tensor] | Iterable[dict],
        lr: float = paper.ETA_DORSAL,
        xi_plus: float = paper.XI_PLUS,
        xi_minus: float = paper.XI_MINUS,
        eta_min: float = paper.ETA_MIN,
        eta_max: float = paper.ETA_MAX,
    ) -> None:
        if not xi_plus > 1.0 or not 0.0 < xi_minus < 1.0:
            raise ValueError(f"need xi_plus > 1 and 0 < xi_minus < 1, got {xi_plus}, {xi_minus}")
        if not 0.0 < eta_min <= eta_max:
            raise ValueError(f"need 0 < eta_min <= eta_max, got {eta_min}, {eta_max}")
        defaults = {
            "lr": lr,
            "xi_plus": xi_plus,
            "xi_minus": xi_minus,
            "eta_min": eta_min,
            "eta_max": eta_max,
        }
        super().__init__(params, defaults)

    def load_state_dict(self, state_dict: dict) -> None:
        """As torch's, but the rates stay float64 (torch casts state to the weights' dtype,
        which would round them and break an exact resume)."""
        super().load_state_dict(state_dict)
        params = [p for group in self.param_groups for p in group["params"]]
        for index, saved in state_dict["state"].items():
            if "eta" in saved:
                p = params[int(index)]
                self.state[p]["eta"] = saved["eta"].to(dtype=torch.float64, device=p.device)

    @torch.no_grad()
    def step(self, closure: Callable[[], torch.Tensor] | None = None) -> torch.Tensor | None:
        """One full-batch epoch update."""
        loss = None
        if closure is not None:
            with torch.enable_grad():
                loss = closure()
        for group in self.param_groups:
            for p in group["params"]:
                if p.grad is None:
                    continue
                grad = p.grad
                state = self.state[p]
                if not state:
                    # float64: the factors 1 +- 1e-6 vanish in float32 rounding
                    state["eta"] = torch.full_like(p, group["lr"], dtype=torch.float64)
                    state["prev_grad"] = torch.zeros_like(p)
                eta, prev = state["eta"], state["prev_grad"]
                sigma = prev * grad
                grown = torch.clamp(eta * group["xi_plus"], max=group["eta_max"])
                shrunk = torch.clamp(eta * group["xi_minus"], min=group["eta_min"])
                eta.copy_(torch.where(sigma > 0, grown, torch.where(sigma < 0, shrunk, eta)))
                p.add_(-(eta * grad).to(p.dtype))
                prev.copy_(grad)
        return loss


@torch.no_grad()
def pb_learning_step(
    rho: torch.Tensor,
    grad: torch.Tensor,
    lengths: torch.Tensor,
    m_gamma: float = paper.M_GAMMA,
    gamma_max: float | None = None,
) -> None:
    """Eq. PB-error, in place, for the PB rows of N sequences.

    As printed, the step ``gamma * sum delta = M_gamma |mean delta| sum delta`` is QUADRATIC
    in the back-propagated error: once a sequence's error grows, its PB step grows with the
    square and can throw rho far out, which makes the error larger still (measured: the
    paper-optimizer run diverges after ~13.6k epochs). ``gamma_max`` bounds gamma (not in
    the paper), which makes the step at most linear in the error.

    :param rho: internal values (N, n_pb).
    :param grad: dC/drho (N, n_pb); since rho is constant over a sequence this is
        ``-sum_t delta^PB(t)``.
    :param lengths: T of each sequence (N,); the sum over time has T - 1 targets, and gamma's
        mean over time divides by that count.
    :param m_gamma: the proportionality constant M_gamma.
    :param gamma_max: upper bound of gamma (``None``: the rule as printed).
    """
    delta_sum = -grad
    gamma = m_gamma * delta_sum.abs() / (lengths - 1).clamp(min=1).to(rho.dtype).unsqueeze(1)
    if gamma_max is not None:
        gamma = gamma.clamp(max=gamma_max)
    rho.add_(gamma * delta_sum)
