"""What :func:`hprnnpb.fit` returns besides the weights."""

from __future__ import annotations

from dataclasses import dataclass, field

from hprnnpb.nn.pb import PB
from hprnnpb.training.config import FitConfig

__all__ = ["FitResult"]


@dataclass(frozen=True)
class FitResult:
    """What :func:`fit` learned besides the weights.

    :ivar pb: the learned PB, one row per training sequence.
    :ivar labels: the training labels (or ``None``).
    :ivar loss_history: Eq. energy C over the training set, per epoch (before its update).
    :ivar epochs: epochs run by the network returned (with restarts: the winner's screening
        epochs included, the other restarts' not).
    :ivar stopped_early: whether early stopping, ``max_seconds`` or a divergence ended training.
    :ivar optimizer: ``"adam"`` or ``"paper"``.
    :ivar seconds: wall-clock training time, every restart's screening included (summed
        over resumed parts).
    :ivar diverged: whether the cost became non-finite (with ``stop_on_divergence``); the
        weights and PB are then those of the lowest-cost epoch.
    :ivar config: the settings of the run (``None`` for results loaded from checkpoints
        written before configs were saved).
    :ivar restart_scores: with ``restarts`` > 1, the training-data score of each restart
        after its screening epochs; ``restart_chosen`` the one that went on.
    """

    pb: PB
    labels: list[str] | None
    loss_history: list[float] = field(repr=False)
    epochs: int
    stopped_early: bool
    optimizer: str
    seconds: float
    diverged: bool = False
    config: FitConfig | None = None
    restart_scores: tuple[float, ...] = ()
    restart_chosen: int | None = None

    @property
    def final_loss(self) -> float:
        """The cost C of the last epoch (NaN when no epoch ran)."""
        return self.loss_history[-1] if self.loss_history else float("nan")
