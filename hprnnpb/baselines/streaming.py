"""A baseline predictor as a streaming forward model, like the online recogniser."""

from __future__ import annotations

import numpy as np
import torch

from hprnnpb.baselines.predictor import RecurrentPredictor
from hprnnpb.inference.hold import HoldHypothesis
from hprnnpb.inference.timing import DwellTiming, phase_tracker_for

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
    """

    def __init__(
        self,
        module: RecurrentPredictor,
        *,
        timing: DwellTiming | None = None,
        hold: float | None = None,
        memory: float | None = 400.0,
    ) -> None:
        self._phase = phase_tracker_for(timing)
        self.module = module
        self.timing = timing
        self.hold = None if hold is None else HoldHypothesis(hold, memory)
        self.reset()

    def reset(self) -> None:
        """Forget the history."""
        self._state: torch.Tensor | None = None
        self._next = np.zeros(self.module.config.n_io)
        self._waypoint = self._start = self._free = self._next
        self._seen = False
        self._stepped = False
        self._checked = False  # whether a prediction of the network has been checked
        if self._phase is not None:
            self._phase.reset()
        if self.hold is not None:
            self.hold.reset()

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
        current = self._free if row is None else row  # the network's own fill-in when hidden
        estimate = self._next if row is None else row
        if self.hold is not None and row is not None:
            self.hold.see(row)
        if j == 0:
            if row is not None and self._stepped:
                # the first prediction, made from one row, is not scored (as the recogniser's)
                if self.hold is not None and self._checked:
                    self.hold.check(row, self._waypoint)
                self._checked = True
            x = torch.as_tensor(current, dtype=torch.float32).view(1, 1, -1)
            out, self._state = self.module(x, self._state)
            self._waypoint, self._start = out[0, 0].double().numpy(), np.array(current)
            if self.hold is not None:  # its prediction of the next row: the last row seen
                self.hold.stepped()
            self._stepped = True
        if self.timing is None:
            self._free = self._waypoint
        else:  # along the move's profile towards the predicted waypoint
            self._free = self.timing.along(current, j, self._waypoint, self._start)
        self._next = self._free
        if self.hold is not None:  # weighed against holding still (hprnnpb.inference.hold)
            self._next = self.hold.hedge(self._free)
        self._seen = True
        return np.array(estimate, dtype=float), self._next.copy()
