"""A predictor of the next waypoint, run on a stream of rows (event time and the hold
hypothesis; pure NumPy).

A one-step predictor trained in event time (:mod:`hprnnpb.inference.timing`) predicts one
waypoint per cycle, where a stream has one row per time step. :class:`WaypointStepper` is the
bookkeeping between the two that the baselines share (the learned baselines'
:class:`~hprnnpb.baselines.streaming.StreamingPredictor` and the benchmarks' event-time
trackers):

- the stream's phase comes from a :class:`~hprnnpb.inference.timing.PhaseTracker`; at phase
  0 (a move's start) the predictor is asked for the next waypoint, from the row seen or,
  while the object is hidden, from its own fill-in (a stream first seen at another phase
  holds its row until then, as the recogniser does);
- in between, the rows move along the timing's profile from the row at the last phase 0
  towards that waypoint (:meth:`~hprnnpb.inference.timing.DwellTiming.along`); without a
  timing the predictor steps every row and its prediction is the next row;
- with ``hold=tau`` the prediction is weighed against the hold hypothesis
  (:mod:`hprnnpb.inference.hold`), scored on the checked steps, the predictor's
  predictions of the rows at phase 0, all but the first (made from one row, it is not
  scored, as the recogniser's is not). The predictor and the profile run on their own
  fill-in (:attr:`WaypointStepper.free`), so the weight cannot feed back into the scores.

The online recogniser (:class:`~hprnnpb.inference.online.OnlineRecognizer`) does the same
inside its own step, where the bank, the EKF and lesions take part in every stage.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from hprnnpb.inference.hold import HoldHypothesis
from hprnnpb.inference.timing import DwellTiming, phase_tracker_for

__all__ = ["Predict", "WaypointStepper"]

#: ``predict(row, current)``: the predictor's next waypoint, given the row seen (``None``
#: while hidden; the held row for a stream first seen mid-cycle and hidden at its first move
#: start, so the first prediction is made from a seen row) and ``current``, the row itself
#: or, while hidden, the stepper's own fill-in (a copy the predictor may keep).
Predict = Callable[[np.ndarray | None, np.ndarray], np.ndarray]


class WaypointStepper:
    """The stream-side state of a waypoint predictor: phase, last waypoint, the profile's
    start, the fill-in and the hold hypothesis (the module doc).

    Use: read :attr:`next` (the prediction made for this step's row, ``None`` before a row
    was seen), then :meth:`step` with the row and the predictor.

    :param timing: the dwell timing the predictor was trained in (``None``: it steps every
        row).
    :param hold: tau of the hold hypothesis (:class:`~hprnnpb.inference.hold.HoldHypothesis`);
        ``None``: off.
    :param memory: ``hold``'s forgetting, in checked steps (``None``: never forgets).

    Example (no timing: the predictor steps every row; it says "the same again"):
        >>> import numpy as np
        >>> stepper = WaypointStepper(None)
        >>> stepper.step(None, lambda row, current: current) is None  # nothing seen yet
        True
        >>> stepper.step(np.array([1.0, 2.0]), lambda row, current: current + 1).tolist()
        [2.0, 3.0]
        >>> stepper.step(None, lambda row, current: current + 1).tolist()  # from its fill-in
        [3.0, 4.0]
    """

    def __init__(
        self,
        timing: DwellTiming | None,
        *,
        hold: float | None = None,
        memory: float | None = 400.0,
    ) -> None:
        self.timing = timing
        self._phase = phase_tracker_for(timing)
        self.hold = None if hold is None else HoldHypothesis(hold, memory)
        self.reset()

    def reset(self) -> None:
        """Forget the stream."""
        if self._phase is not None:
            self._phase.reset()
        if self.hold is not None:
            self.hold.reset()
        #: The prediction of this step's row, made at the last step (``None``: none yet).
        self.next: np.ndarray | None = None
        #: :attr:`next` without the hold hypothesis: the predictor's own fill-in.
        self.free: np.ndarray | None = None
        self._waypoint: np.ndarray | None = None
        self._start: np.ndarray | None = None
        self._checked = False  # whether a prediction of the predictor has been checked

    def step(self, row: np.ndarray | None, predict: Predict) -> np.ndarray | None:
        """Consume one row (``None``: hidden) and return the prediction of the next one,
        or ``None`` while nothing has been seen (``predict`` is then not called)."""
        j = 0
        if self._phase is not None:
            self._phase.observe(row)
            j = self._phase.phase
            self._phase.advance()
        if row is None and self.next is None:
            return None
        if row is not None and self.hold is not None:
            self.hold.see(row)
        current = np.array(row if row is not None else self.free, dtype=np.float64)
        if j == 0:
            if self.hold is not None and row is not None and self._waypoint is not None:
                if self._checked:  # the first prediction is not scored
                    self.hold.check(row, self._waypoint)
                self._checked = True
            # the first prediction is made from a row seen, the held one if hidden now
            seen = row if row is not None or self._waypoint is not None else current
            self._waypoint = np.array(predict(seen, current.copy()), dtype=np.float64)
            self._start = current
            if self.hold is not None:  # its prediction of the next waypoint: the last row seen
                self.hold.stepped()
        if self._waypoint is None:  # seen first at another phase: held until a move starts
            self.free = current
        elif self.timing is None:
            self.free = self._waypoint
        else:  # along the move's profile towards the predicted waypoint
            self.free = self.timing.along(current, j, self._waypoint, self._start)
        self.next = self.free if self.hold is None else self.hold.hedge(self.free)
        return self.next
