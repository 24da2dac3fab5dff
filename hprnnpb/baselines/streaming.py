"""A baseline predictor as a streaming forward model, like the online recogniser."""

from __future__ import annotations

import numpy as np
import torch

from hprnnpb.baselines.predictor import RecurrentPredictor
from hprnnpb.inference.timing import DwellTiming, phase_tracker_for

__all__ = ["StreamingPredictor"]


class StreamingPredictor:
    """One row at a time: teacher-forced on seen rows, closed loop on ``None``.

    :meth:`step` returns ``(estimate, next)``: the row itself (or its fill-in) and the
    prediction of the next row, both (2k,) float64; before anything was seen both are zeros.

    :param timing: as for :class:`~hprnnpb.inference.online.OnlineRecognizer`: a network trained in
        event time (on the waypoints) steps at the stream's phase 0, and the rows move along
        the timing's profile towards its prediction in between.
    """

    def __init__(self, module: RecurrentPredictor, *, timing: DwellTiming | None = None) -> None:
        self._phase = phase_tracker_for(timing)
        self.module = module
        self.timing = timing
        self.reset()

    def reset(self) -> None:
        """Forget the history."""
        self._state: torch.Tensor | None = None
        self._next = np.zeros(self.module.config.n_io)
        self._waypoint = self._start = self._next
        self._seen = False
        if self._phase is not None:
            self._phase.reset()

    @torch.no_grad()
    def step(self, observation: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """Consume a (2k,) row or ``None``."""
        row = None if observation is None else np.asarray(observation, float).reshape(-1)
        width = self.module.config.n_io
        if row is not None and row.shape != (width,):
            raise ValueError(
                f"observation must be a ({width},) row or None, got shape {np.shape(observation)}"
            )
        j = 0
        if self._phase is not None:
            self._phase.observe(row)
            j = self._phase.phase
            self._phase.advance()
        if row is None and not self._seen:
            zeros = np.zeros(self.module.config.n_io)
            return zeros, zeros
        estimate = self._next if row is None else row
        if j == 0:
            x = torch.as_tensor(estimate, dtype=torch.float32).view(1, 1, -1)
            out, self._state = self.module(x, self._state)
            self._waypoint, self._start = out[0, 0].double().numpy(), np.array(estimate)
        if self.timing is None:
            self._next = self._waypoint
        else:  # along the move's profile towards the predicted waypoint
            self._next = self.timing.along(estimate, j, self._waypoint, self._start)
        self._seen = True
        return np.array(estimate, dtype=float), self._next.copy()
