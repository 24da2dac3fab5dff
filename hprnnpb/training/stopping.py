"""Stop rules of :func:`hprnnpb.fit`, in the manner of Stable-Baselines3's callbacks.

Each rule sees every epoch's cost through ``on_epoch(epoch, loss) -> bool`` (``True``: go
on) and keeps its own counters, which :meth:`StopRule.state_dict` exposes so a training
checkpoint can resume a run exactly. :class:`DivergenceGuard` is called *before* the epoch's
update, the others after it.
"""

from __future__ import annotations

import math
import time
from typing import Any

import torch

from hprnnpb.training.config import EarlyStop

__all__ = ["DivergenceGuard", "EarlyStopping", "StopRule", "TimeLimit"]


class StopRule:
    """Base class: a rule that can end training after an epoch."""

    def on_epoch(self, epoch: int, loss: float) -> bool:
        """Called with the epoch's cost C; return ``False`` to stop."""
        raise NotImplementedError

    def state_dict(self) -> dict[str, Any]:
        """The rule's counters (plain types), for training checkpoints."""
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore counters saved by :meth:`state_dict`."""
        del state


class EarlyStopping(StopRule):
    """Stop at a target cost, or after ``patience`` epochs without an improvement.

    :param rule: the settings (:class:`~hprnnpb.EarlyStop`).
    """

    def __init__(self, rule: EarlyStop) -> None:
        self.rule = rule
        self.best = math.inf
        self.since_best = 0

    def on_epoch(self, epoch: int, loss: float) -> bool:
        go_on = True
        if self.rule.target_loss is not None and loss <= self.rule.target_loss:
            go_on = False
        if loss < self.best - self.rule.min_delta:
            self.best, self.since_best = loss, 0
        else:
            self.since_best += 1
            if self.rule.patience is not None and self.since_best >= self.rule.patience:
                go_on = False
        return go_on

    def state_dict(self) -> dict[str, Any]:
        return {"best": self.best, "since_best": self.since_best}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.best, self.since_best = float(state["best"]), int(state["since_best"])


class TimeLimit(StopRule):
    """Stop once ``max_seconds`` of wall-clock time have passed since construction."""

    def __init__(self, max_seconds: float) -> None:
        self.max_seconds = max_seconds
        self.start = time.perf_counter()

    def on_epoch(self, epoch: int, loss: float) -> bool:
        return time.perf_counter() - self.start < self.max_seconds


class DivergenceGuard(StopRule):
    """Refuses an update with a non-finite cost (called before the update).

    With ``keep_lowest`` it remembers the parameters of the lowest-cost epoch and, on a
    non-finite cost, puts them back and stops; without it a non-finite cost raises
    ``FloatingPointError`` (the parameters then hold their last finite values).

    :param params: the tensors to snapshot (the model's and rho), by name.
    :param keep_lowest: see above.
    """

    def __init__(self, params: dict[str, torch.Tensor], keep_lowest: bool) -> None:
        self.params = params
        self.keep_lowest = keep_lowest
        self.lowest = math.inf
        self.snapshot: dict[str, torch.Tensor] | None = None
        self.diverged = False

    def on_epoch(self, epoch: int, loss: float) -> bool:
        if not math.isfinite(loss):
            if not self.keep_lowest:
                raise FloatingPointError(f"the cost became {loss} at epoch {epoch}; lower lr")
            self.diverged = True
            if self.snapshot is not None:
                with torch.no_grad():
                    for name, value in self.snapshot.items():
                        self.params[name].copy_(value)
            return False
        if self.keep_lowest and loss < self.lowest:  # the state this cost was computed at
            self.lowest = loss
            self.snapshot = {k: v.detach().clone() for k, v in self.params.items()}
        return True

    def state_dict(self) -> dict[str, Any]:
        return {"lowest": self.lowest, "snapshot": self.snapshot, "diverged": self.diverged}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.lowest = float(state["lowest"])
        self.snapshot = state["snapshot"]
        self.diverged = bool(state["diverged"])
