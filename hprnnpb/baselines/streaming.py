"""A baseline predictor as a streaming forward model, like the online recogniser."""

from __future__ import annotations

import numpy as np
import torch

from hprnnpb.baselines.predictor import RecurrentPredictor
from hprnnpb.inference.hold import HoldHypothesis
from hprnnpb.inference.timing import DwellTiming
from hprnnpb.inference.waypoints import WaypointStepper

__all__ = ["StreamingPredictor"]


class StreamingPredictor:
    """One row at a time: teacher-forced on seen rows, closed loop on ``None``.

    :meth:`step` returns ``(estimate, next)``: the row itself (or its fill-in) and the
    prediction of the next row, both (2k,) float64; before anything was seen both are zeros.

    :param timing: as for :class:`~hprnnpb.inference.online.OnlineRecognizer`: a network trained in
        event time (on the waypoints) steps at the stream's phase 0, and the rows move along
        the timing's profile towards its prediction in between.
    :param hold: as for the recogniser: ``None`` (default) moves the rows towards the
        network's prediction; a number tau weighs it against the hold hypothesis
        (:mod:`hprnnpb.inference.hold`), scored on the checked steps (all but the first).
    :param memory: ``hold``'s forgetting, in checked steps (``None``: never forgets).

    The phase, the profile and the hold hypothesis are
    :class:`~hprnnpb.inference.waypoints.WaypointStepper`'s; this class adds the network.
    """

    def __init__(
        self,
        module: RecurrentPredictor,
        *,
        timing: DwellTiming | None = None,
        hold: float | None = None,
        memory: float | None = 400.0,
    ) -> None:
        self.module = module
        self.timing = timing
        self._stepper = WaypointStepper(timing, hold=hold, memory=memory)
        self.reset()

    @property
    def hold(self) -> HoldHypothesis | None:
        """The hold hypothesis's scores and weight (``None`` where ``hold`` is off)."""
        return self._stepper.hold

    def reset(self) -> None:
        """Forget the history."""
        self._state: torch.Tensor | None = None
        self._stepper.reset()

    def _network(self, row: np.ndarray | None, current: np.ndarray) -> np.ndarray:
        """One network step, teacher-forced on ``current`` (the row, or its fill-in)."""
        x = torch.as_tensor(current, dtype=torch.float32).view(1, 1, -1)
        out, self._state = self.module(x, self._state)
        return out[0, 0].double().numpy()

    @torch.no_grad()
    def step(self, observation: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """Consume a (2k,) row or ``None``."""
        row = None if observation is None else np.asarray(observation, float).reshape(-1)
        width = self.module.config.n_io
        if row is not None and row.shape != (width,):
            raise ValueError(
                f"observation must be a ({width},) row or None, got shape {np.shape(observation)}"
            )
        before = self._stepper.next
        nxt = self._stepper.step(row, self._network)
        if nxt is None:  # nothing seen yet
            zeros = np.zeros(width)
            return zeros, zeros
        estimate = before if row is None else row
        return np.array(estimate, dtype=float), nxt.copy()
