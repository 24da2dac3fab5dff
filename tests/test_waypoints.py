"""The waypoint stepper the baselines share (hprnnpb.inference.waypoints): when the predictor
is asked, from which row, and the rows in between against a literal profile replay."""

from __future__ import annotations

import numpy as np

from hprnnpb.inference.hold import HoldHypothesis
from hprnnpb.inference.timing import DwellTiming
from hprnnpb.inference.waypoints import WaypointStepper

PERIOD = 4
PROFILE = (0.0, 0.25, 1.0, 1.0, 1.0)
TIMING = DwellTiming(PERIOD, PROFILE, (1.0, 1.0, 0.0, 0.0))


class _Recorder:
    """A predictor that records what it was asked and moves the row by a fixed step."""

    def __init__(self, move: np.ndarray) -> None:
        self.move = move
        self.calls: list[tuple[np.ndarray | None, np.ndarray]] = []

    def __call__(self, row: np.ndarray | None, current: np.ndarray) -> np.ndarray:
        self.calls.append((None if row is None else row.copy(), current.copy()))
        return current + self.move


def test_without_a_timing_it_steps_every_row_and_runs_on_its_own_fill_in() -> None:
    predict = _Recorder(np.array([0.1, 0.0]))
    stepper = WaypointStepper(None)
    assert stepper.step(None, predict) is None  # nothing seen: nothing to fill in
    assert predict.calls == [] and stepper.next is None
    row = np.array([0.5, 0.5])
    np.testing.assert_allclose(stepper.step(row, predict), [0.6, 0.5])
    np.testing.assert_allclose(stepper.step(None, predict), [0.7, 0.5])  # from [0.6, 0.5]
    assert predict.calls[1][0] is None
    np.testing.assert_allclose(predict.calls[1][1], [0.6, 0.5])


def test_with_a_timing_it_steps_at_move_starts_and_follows_the_profile() -> None:
    move = np.array([0.2, -0.1])
    predict = _Recorder(move)
    stepper = WaypointStepper(TIMING)
    start = np.array([0.3, 0.6])
    got = [stepper.step(start, predict)]  # phase 0: a prediction
    got += [stepper.step(None, predict) for _ in range(2 * PERIOD - 1)]
    assert len(predict.calls) == 2  # at phase 0 of both cycles only
    # the literal profile: row after phase j is start + profile[j + 1] * move
    for j in range(PERIOD):
        np.testing.assert_allclose(got[j], start + PROFILE[j + 1] * move, atol=1e-12)
    second = start + move  # the fill-in at the second move's start, fed back
    np.testing.assert_allclose(predict.calls[1][1], second, atol=1e-12)
    for j in range(PERIOD):
        np.testing.assert_allclose(got[PERIOD + j], second + PROFILE[j + 1] * move, atol=1e-12)


def test_a_stream_first_seen_mid_cycle_holds_its_row_until_a_move_starts() -> None:
    """As the recogniser: no prediction is made from a row seen in a hold, so a predictor
    trained on one row a cycle steps once a cycle."""
    predict = _Recorder(np.array([0.1, 0.1]))
    stepper = WaypointStepper(TIMING)
    assert stepper.step(None, predict) is None and stepper.step(None, predict) is None
    row = np.array([0.4, 0.4])
    np.testing.assert_array_equal(stepper.step(row, predict), row)  # phase 2: held
    np.testing.assert_array_equal(stepper.step(None, predict), row)  # phase 3: held
    assert predict.calls == []
    np.testing.assert_allclose(stepper.step(None, predict), row + 0.25 * 0.1)  # phase 0
    assert len(predict.calls) == 1
    seen, current = predict.calls[0]  # hidden now: asked from the held row, as if seen
    np.testing.assert_array_equal(seen, row)
    np.testing.assert_array_equal(current, row)


def test_event_time_first_seen_mid_cycle_fills_in_from_the_row_it_saw() -> None:
    """An event-time tracker first seen in a hold and hidden at the next move's start makes
    its first prediction from that row: a constant-velocity filter that saw one row predicts
    it again, not the all-zero row of a filter that saw nothing."""
    from benchmarks.common.trackers import EventTime, KalmanTracker

    tracker = EventTime(KalmanTracker(2, 1e-3, 1e-2, 2), TIMING, "kalman_cv_event")
    tracker.reset()
    row = np.array([0.4, 0.6])
    for _ in range(2):
        tracker.step(None)
    tracker.step(row)  # phase 2
    for _ in range(2 * PERIOD):
        step = tracker.step(None)
        np.testing.assert_allclose(step.estimate, row, atol=1e-9)
        np.testing.assert_allclose(step.next, row, atol=1e-9)


def test_hold_hedges_the_prediction_and_leaves_the_predictors_fill_in_alone() -> None:
    """The hold hypothesis weighs the prediction against the last row seen, scored on the
    checked rows (all but the first), while the predictor runs on its own fill-in."""
    rows = [np.array([0.5 + 0.05 * k, 0.5]) for k in range(6)]
    plain = WaypointStepper(None)
    held = WaypointStepper(None, hold=1.0)
    reference = HoldHypothesis(1.0)

    def predict(row: np.ndarray | None, current: np.ndarray) -> np.ndarray:
        return current + np.array([0.12, 0.0])  # over-shoots: 0.12 where the ball moves 0.05

    last = last_pred = None
    for i, row in enumerate(rows):
        if i >= 2:
            reference.check(row, last_pred, last)
        a, b = plain.step(row, predict), held.step(row, predict)
        g = reference.weight()
        np.testing.assert_allclose(b, row + g * (a - row), atol=1e-12)
        last, last_pred = row, a
    assert 0.0 < g < 1.0
    for _ in range(3):
        a, b = plain.step(None, predict), held.step(None, predict)
        np.testing.assert_allclose(held.free, a, atol=1e-12)
        np.testing.assert_allclose(b, last + g * (a - last), atol=1e-12)
    held.reset()
    assert held.next is None and held.hold is not None and held.hold.weight() == 1.0
