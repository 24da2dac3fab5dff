"""Every method of the object-permanence and violation-of-expectation benchmarks, behind one
interface: given the same stream of reference-frame rows (``None`` while nothing is seen),
each returns its estimate of the current row, its prediction of the next one and how
surprising the newest observation was.

========== ===================================================================================
name       method
========== ===================================================================================
hprnnpb    the HP-RNNPB forward model through :class:`hprnnpb.inference.online.OnlineRecognizer`
kalman_cv  ``cv2.KalmanFilter``, constant velocity in (u, v); surprise: Mahalanobis innovation
kalman_ca  ``cv2.KalmanFilter``, constant acceleration; surprise as above
hold_last  the last seen position, held
elman      an Elman RNN without PB (100 units), trained on the same data and budget
gru        a GRU of about the HP-RNNPB's parameter count (40 units), same data and budget
kalman_cv_ constant velocity on the waypoints in event time (:class:`EventTime` around a
event      ``kalman_cv``): it steps when the network steps and moves along the learned profile
           in between (the paper timing; on the smooth one it steps every step)
template   the nearest training recording, time-aligned to the visible history
           (:class:`TemplateTracker`), in event time on the paper timing
family_    a linear-Gaussian model of the training recordings' paths
gaussian   (:class:`FamilyGaussianTracker`): a Gaussian over their Fourier coefficients, the
           Kalman filter of that prior on the visible history, its phase found from it; in
           event time on the paper timing
========== ===================================================================================

The Kalman filters track the position of the colour layer last seen (a colour change alone
does not move the position, so it does not surprise them: their AUC on the colour violation
is measured, not assumed). Their noise is set on pretraining episodes, for the lowest fill-in
error (``kalman_cv``, ``kalman_ca``) and by maximum likelihood (``kalman_cv_ml``,
``kalman_ca_ml``); see :func:`tune_kalman`.
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from benchmarks.common.family_gaussian import FamilyGaussian
from hpcommon.encoding import decode
from hprnnpb.baselines.predictor import RecurrentPredictor
from hprnnpb.baselines.streaming import StreamingPredictor
from hprnnpb.inference.ensemble import EnsembleRecognizer, recognizer_of
from hprnnpb.inference.hold import HoldHypothesis
from hprnnpb.inference.online import OnlineRecognizer
from hprnnpb.inference.timing import DwellTiming, dwell_timing_of
from hprnnpb.inference.waypoints import WaypointStepper

__all__ = [
    "EVENT_METHODS",
    "EXTRA_METHODS",
    "HOLD_METHODS",
    "HOLD_TAUS",
    "METHODS",
    "EventTime",
    "FamilyGaussianTracker",
    "HoldLast",
    "KalmanTracker",
    "MeanTracker",
    "OnlineHPRNNPB",
    "RNNTracker",
    "Step",
    "TemplateTracker",
    "Tracker",
    "ensemble_trackers",
    "learned_trackers",
    "tune_event_kalman",
    "tune_kalman",
]

#: Method names, in report order (JSON keys).
METHODS: tuple[str, ...] = ("hprnnpb", "kalman_cv", "kalman_ca", "hold_last", "elman", "gru")
#: The Kalman filters again with their noise set by maximum likelihood (see tune_kalman).
EXTRA_METHODS: tuple[str, ...] = ("kalman_cv_ml", "kalman_ca_ml")
#: Methods that run in the forward model's event time where it has one.
EVENT_METHODS: tuple[str, ...] = ("kalman_cv_event", "template", "family_gaussian")
#: The learned baselines weighed against the hold hypothesis (``hprnnpb.inference.hold``),
#: as the HP-RNNPB is where its checkpoint records ``hold``.
#: So are the event-time methods (:class:`EventTime`'s ``hold``), as their methods with
#: ``_hold`` added.
HOLD_METHODS: tuple[str, ...] = (
    "elman_hold",
    "gru_hold",
    "kalman_cv_event_hold",
    "template_hold",
    "family_gaussian_hold",
)
#: Their tau, chosen on development episodes (``docs/results/design_notes.md``, "The hold
#: hypothesis"). The learned baselines': the best mean hidden error of the four paper-timing
#: baseline files on held-out development members, as it is for the HP-RNNPB models. The
#: event-time methods': each one's best mean hidden error of 1, 3 and 10 over both paper-timing
#: models' data, on held-out development members and on the paper's movements ("The hold
#: hypothesis for every baseline"); ``kalman_cv_event``'s, best at the grid's edge, from 10,
#: 30, 100, 300 and 1000 over those sets on both timings ("Beyond the grid's edge").
HOLD_TAUS: dict[str, float] = {
    "elman_hold": 1.0,
    "gru_hold": 1.0,
    "kalman_cv_event_hold": 100.0,
    "template_hold": 1.0,
    "family_gaussian_hold": 3.0,
}


@dataclass(frozen=True)
class Step:
    """One tracker step: estimate and next-row prediction (2k,), and the surprise."""

    estimate: np.ndarray
    next: np.ndarray
    surprise: float


class Tracker:
    """Interface: :meth:`reset`, then :meth:`step` once per time step."""

    name = "tracker"
    #: whether :meth:`step` takes the row's time, ``step(row, t=...)`` (:class:`EventTime`
    #: then gives it in cycles, one event row each)
    timed = False

    def reset(self) -> None:
        raise NotImplementedError

    def step(self, row: np.ndarray | None) -> Step:
        raise NotImplementedError


class OnlineHPRNNPB(Tracker):
    """The HP-RNNPB forward model (the recogniser the wrapper uses)."""

    name = "hprnnpb"

    def __init__(self, recognizer: OnlineRecognizer | EnsembleRecognizer) -> None:
        self.recognizer = recognizer

    def reset(self) -> None:
        self.recognizer.reset()

    def step(self, row: np.ndarray | None) -> Step:
        p = self.recognizer.step(row)
        return Step(p.estimate, p.next, p.surprise)


def _layer_of(row: np.ndarray) -> int:
    return int(decode(np.asarray(row)[None])[1][0])


class HoldLast(Tracker):
    """The last seen row, held while nothing is seen (surprise: squared error to it)."""

    name = "hold_last"

    def reset(self) -> None:
        self._last: np.ndarray | None = None

    def step(self, row: np.ndarray | None) -> Step:
        if row is None:
            held = np.zeros(0) if self._last is None else self._last
            held = held if held.size else np.zeros(4)
            return Step(held.copy(), held.copy(), 0.0)
        surprise = 0.0 if self._last is None else float(((row - self._last) ** 2).sum())
        self._last = np.array(row, dtype=float)
        return Step(self._last.copy(), self._last.copy(), surprise)


class KalmanTracker(Tracker):
    """``cv2.KalmanFilter`` on the (u, v) of the layer last seen, one step = one frame.

    :param order: 2 (constant velocity) or 3 (constant acceleration).
    :param q: process-noise std of the highest derivative (image units per step^order).
    :param r: measurement-noise std (image units).
    :param width: 2k, the row width.
    """

    def __init__(self, order: int, q: float, r: float, width: int = 4) -> None:
        if order not in (2, 3):
            raise ValueError(f"order must be 2 (CV) or 3 (CA), got {order}")
        self.order, self.q, self.r, self.width = order, float(q), float(r), width
        self.name = "kalman_cv" if order == 2 else "kalman_ca"
        self.reset()

    def _make(self) -> cv2.KalmanFilter:
        n = 2 * self.order
        kf = cv2.KalmanFilter(n, 2, 0, cv2.CV_64F)
        F = np.eye(n)
        for d in range(1, self.order):  # position <- velocity <- acceleration, dt = 1 step
            for i in range(2):
                for j in range(self.order - d):
                    F[2 * j + i, 2 * (j + d) + i] = 1.0 / np.prod(range(1, d + 1))
        kf.transitionMatrix = F
        H = np.zeros((2, n))
        H[0, 0] = H[1, 1] = 1.0
        kf.measurementMatrix = H
        # Discrete white-noise model of the highest derivative: Q = G G^T q^2.
        g = np.array([1.0 / np.prod(range(1, self.order - j + 1)) for j in range(self.order)])
        G = np.zeros((n, 2))
        for i in range(2):
            G[i::2, i] = g
        kf.processNoiseCov = G @ G.T * self.q**2
        kf.measurementNoiseCov = np.eye(2) * self.r**2
        kf.errorCovPost = np.eye(n) * 1.0
        return kf

    def reset(self) -> None:
        self._kf: cv2.KalmanFilter | None = None
        self._layer = 0

    def _row(self, uv: np.ndarray) -> np.ndarray:
        out = np.zeros(self.width)
        out[2 * self._layer : 2 * self._layer + 2] = uv
        return out

    def step(self, row: np.ndarray | None) -> Step:
        if row is None:
            if self._kf is None:
                return Step(np.zeros(self.width), np.zeros(self.width), 0.0)
            pred = self._kf.predict()[:2, 0]
            # no measurement: the prior becomes the posterior
            self._kf.statePost = self._kf.statePre.copy()
            self._kf.errorCovPost = self._kf.errorCovPre.copy()
            ahead = (self._kf.transitionMatrix @ self._kf.statePost)[:2, 0]
            return Step(self._row(pred), self._row(ahead), 0.0)
        layer = _layer_of(row)
        uv = np.asarray(row[2 * layer : 2 * layer + 2], dtype=float)
        if self._kf is None:
            self._kf = self._make()
            self._kf.statePost = np.zeros((2 * self.order, 1))
            self._kf.statePost[:2, 0] = uv
            self._layer = layer
            ahead = uv
            return Step(np.array(row, float), self._row(ahead), 0.0)
        self._layer = layer
        self._kf.predict()
        innovation = uv - (self._kf.measurementMatrix @ self._kf.statePre)[:, 0]
        S = (
            self._kf.measurementMatrix @ self._kf.errorCovPre @ self._kf.measurementMatrix.T
            + self._kf.measurementNoiseCov
        )
        surprise = float(innovation @ np.linalg.solve(S, innovation))  # Mahalanobis^2
        self.last_log_det = float(np.linalg.slogdet(S)[1])
        self._kf.correct(uv.reshape(2, 1))
        ahead = (self._kf.transitionMatrix @ self._kf.statePost)[:2, 0]
        return Step(np.array(row, float), self._row(ahead), surprise)


class RNNTracker(Tracker):
    """A learned baseline (:class:`hprnnpb.baselines.predictor.RecurrentPredictor`) with the
    metadata :func:`~hprnnpb.baselines.files.load_predictor` read beside it (its dwell timing, if
    any, gates it as it gates the HP-RNNPB).

    :param hold: weigh the network's predictions against the hold hypothesis, as the
        recogniser's ``hold`` does (:mod:`hprnnpb.inference.hold`); ``None``: off.
    """

    def __init__(
        self,
        module: RecurrentPredictor,
        metadata: dict[str, Any] | None,
        name: str,
        hold: float | None = None,
    ) -> None:
        self.stream = StreamingPredictor(module, timing=dwell_timing_of(metadata), hold=hold)
        self.name = name

    def reset(self) -> None:
        self.stream.reset()
        self._next: np.ndarray | None = None

    def step(self, row: np.ndarray | None) -> Step:
        surprise = 0.0
        if row is not None and self._next is not None:
            surprise = float(((np.asarray(row) - self._next) ** 2).sum())
        estimate, nxt = self.stream.step(row)
        self._next = nxt
        return Step(estimate, nxt, surprise)


def learned_trackers(models: dict[str, Any]) -> dict[str, Tracker]:
    """Fresh trackers of the learned methods: ``hprnnpb`` (the online recogniser with the
    settings its checkpoint records), ``elman``, ``gru`` and, weighed against the hold
    hypothesis at their :data:`HOLD_TAUS`, ``elman_hold`` and ``gru_hold``.

    :param models: ``{"hprnnpb": checkpoint, "elman": (module, metadata), "gru": (module,
        metadata)}``, as :func:`hprnnpb.load` and
        :func:`~hprnnpb.baselines.files.load_predictor` read them.
    """
    recognizer = OnlineRecognizer.from_checkpoint(models["hprnnpb"])
    return {"hprnnpb": OnlineHPRNNPB(recognizer)} | _baseline_trackers(models)


def _baseline_trackers(models: dict[str, Any]) -> dict[str, Tracker]:
    """The learned baselines' trackers of :func:`learned_trackers` (all but ``hprnnpb``)."""
    out: dict[str, Tracker] = {}
    for kind in ("elman", "gru"):
        out[kind] = RNNTracker(*models[kind], kind)
        out[f"{kind}_hold"] = RNNTracker(
            *models[kind], f"{kind}_hold", hold=HOLD_TAUS[f"{kind}_hold"]
        )
    return out


class MeanTracker(Tracker):
    """The mean of several trackers of one method on the same stream: an ensemble of a
    learned baseline's networks, as :class:`~hprnnpb.inference.ensemble.EnsembleRecognizer`
    is one of HP-RNNPBs. Each member runs on its own fill-in; the estimate and the next-row
    prediction are the members' means, and the surprise is the squared error of a seen row
    against the mean prediction made for it (0 while hidden and at the first seen row).

    :raises ValueError: for no members, or a member that takes the row's time.
    """

    def __init__(self, members: Sequence[Tracker], name: str) -> None:
        self.members = list(members)
        if not self.members:
            raise ValueError(f"{name}: an ensemble needs at least one member")
        timed = [m.name for m in self.members if m.timed]
        if timed:
            raise ValueError(
                f"{name}: members that take the row's time cannot be averaged: {timed}"
            )
        self.name = name

    def reset(self) -> None:
        for member in self.members:
            member.reset()
        self._next: np.ndarray | None = None

    def step(self, row: np.ndarray | None) -> Step:
        steps = [member.step(row) for member in self.members]
        surprise = 0.0
        if row is not None and self._next is not None:
            surprise = float(((np.asarray(row) - self._next) ** 2).sum())
        self._next = np.mean([s.next for s in steps], axis=0)
        return Step(np.mean([s.estimate for s in steps], axis=0), self._next.copy(), surprise)


def ensemble_trackers(members: Sequence[dict[str, Any]]) -> dict[str, Tracker]:
    """:func:`learned_trackers` of an ensemble: ``hprnnpb`` through one
    :class:`~hprnnpb.inference.ensemble.EnsembleRecognizer` of every member's checkpoint (as
    the env wrapper runs several forward models; one member is its own recogniser), each
    baseline as the :class:`MeanTracker` of its members' networks.

    :param members: one ``models`` dict of :func:`learned_trackers` per member.
    """
    if not members:
        raise ValueError("an ensemble needs at least one member")
    recognizers = [OnlineRecognizer.from_checkpoint(models["hprnnpb"]) for models in members]
    each = [_baseline_trackers(models) for models in members]
    out: dict[str, Tracker] = {"hprnnpb": OnlineHPRNNPB(recognizer_of(recognizers))}
    for name in each[0]:
        out[name] = MeanTracker([t[name] for t in each], name)
    return out


class EventTime(Tracker):
    """Run ``inner`` in event time: it sees one row a cycle, at the stream's phase 0 (a move's
    start, found by a :class:`~hprnnpb.inference.timing.PhaseTracker`), and its prediction of
    the next such row is the next waypoint; the rows in between move along the timing's
    profile towards it, as :class:`~hprnnpb.baselines.streaming.StreamingPredictor` moves a
    network's. While the ball is hidden, ``inner`` is given ``None`` (it extrapolates) and the
    estimate follows the profile. ``timing=None``: ``inner`` steps every step.

    :param hold: weigh ``inner``'s predictions against the hold hypothesis as the
        recogniser's ``hold`` and the learned baselines' do (:mod:`hprnnpb.inference.hold`:
        scored on the checked steps, all but the first; the estimate while hidden is the
        weighed one, and ``inner`` and the profile run on their own fill-in); ``None``: off.
    :param surprise: the squared error of each seen row against the prediction made for it
        (``inner``'s own surprise where it steps every step without ``hold``).
    """

    def __init__(
        self, inner: Tracker, timing: DwellTiming | None, name: str, hold: float | None = None
    ) -> None:
        self.inner, self.timing, self.name = inner, timing, name
        self._stepper = WaypointStepper(timing, hold=hold)

    @property
    def hold(self) -> HoldHypothesis | None:
        """The hold hypothesis's scores and weight (``None`` where ``hold`` is off)."""
        return self._stepper.hold

    def reset(self) -> None:
        self.inner.reset()
        self._stepper.reset()
        self._steps = 0

    def _inner_step(self, row: np.ndarray | None) -> Step:
        """``inner.step(row)``, with the stream's time in cycles for a tracker that takes it
        (:attr:`Tracker.timed`): one event row a cycle, wherever the phase lock is."""
        if self.inner.timed:
            return self.inner.step(row, t=self._cycles)  # type: ignore[call-arg]
        return self.inner.step(row)

    def step(self, row: np.ndarray | None) -> Step:
        if self.timing is None and self.hold is None:
            return self.inner.step(row)
        period = 1.0 if self.timing is None else self.timing.period
        self._cycles = self._steps / period  # this step's time, in cycles
        self._steps += 1
        before = self._stepper.next
        nxt = self._stepper.step(row, lambda seen, current: self._inner_step(seen).next)
        if nxt is None:  # nothing seen yet: the inner tracker's own answer
            return self._inner_step(None)
        surprise = 0.0
        if row is not None and before is not None:
            surprise = float(((np.asarray(row, float) - before) ** 2).sum())
        estimate = np.array(before if row is None else row, dtype=float)
        return Step(estimate, nxt.copy(), surprise)


class TemplateTracker(Tracker):
    """The nearest training recording, time-aligned to the visible history.

    At each seen step every window of ``history`` consecutive rows of every recording is
    compared with the last ``history`` steps of the stream (the seen ones only; squared
    error); the best (recording, time) is the alignment. The estimate and the next row are that
    recording's rows from there on, one row a step (a hidden stretch advances the alignment,
    wrapping back ``period`` rows at a recording's end).

    :param recordings: the training recordings, (T_i, 2k) rows each (event rows in event
        time).
    :param history: rows compared (including hidden steps, which count for nothing).
    :param period: rows after which the recordings repeat (two loops, where an open curve
        sweeps back on every second loop).
    """

    name = "template"

    def __init__(self, recordings: Sequence[np.ndarray], history: int, period: int) -> None:
        self.history, self.period = int(history), int(period)
        self._recordings = [np.asarray(r, float) for r in recordings]
        windows, where = [], []
        for i, rec in enumerate(self._recordings):
            if len(rec) < self.history + 1:
                continue
            view = np.lib.stride_tricks.sliding_window_view(rec, self.history, axis=0)
            windows.append(view.transpose(0, 2, 1))  # (n, history, 2k): window ending at t
            where += [(i, t) for t in range(self.history - 1, len(rec))]
        if not windows:
            raise ValueError(f"no recording is longer than history={history} rows")
        self._windows = np.concatenate(windows)
        self._where = where
        self.width = self._windows.shape[-1]
        self.reset()

    def reset(self) -> None:
        self._seen: deque[np.ndarray | None] = deque(maxlen=self.history)
        self._at: tuple[int, int] | None = None

    def _row(self, k: int) -> np.ndarray:
        i, t = self._at  # type: ignore[misc]
        rec = self._recordings[i]
        t += k
        while t >= len(rec):
            t -= self.period
        return rec[max(t, 0)]

    def _align(self) -> None:
        rows = list(self._seen)
        n = len(rows)
        mask = np.array([r is not None for r in rows], dtype=float)
        hist = np.stack([np.zeros(self.width) if r is None else r for r in rows])
        diff = self._windows[:, self.history - n :, :] - hist
        cost = np.einsum("wtk,t->w", diff**2, mask)
        self._at = self._where[int(np.argmin(cost))]
        self._k = 0

    def step(self, row: np.ndarray | None) -> Step:
        self._seen.append(None if row is None else np.asarray(row, float))
        if row is not None:
            surprise = (
                0.0 if self._at is None else float(((row - self._row(self._k + 1)) ** 2).sum())
            )
            self._align()
            return Step(np.asarray(row, float), self._row(1), surprise)
        if self._at is None:
            return Step(np.zeros(self.width), np.zeros(self.width), 0.0)
        self._k += 1
        return Step(self._row(self._k), self._row(self._k + 1), 0.0)


class FamilyGaussianTracker(Tracker):
    """A linear-Gaussian model of the training recordings' paths in the reference image
    (:mod:`benchmarks.common.family_gaussian`, the same data the learned methods get).

    Each recording's (u, v), in whichever colour layer saw the ball, is written as a Fourier
    series of its phase ``2 pi t / period`` (row ``t``; every recording starts at the start
    of a loop). The coefficients' mean and covariance over the recordings are the prior, and
    the scatter of the recordings about their own series is the observation noise. Online,
    the tracker runs the Kalman filter of that prior (:class:`~benchmarks.common.
    family_gaussian.FamilyFilter`) on the seen rows at the phase of its own step count, at
    ``phase_offsets`` offsets: where in its loop the stream started is found from the
    history, not given. The estimate while hidden and the next row are its posterior mean,
    in the colour layer last seen; the surprise is the squared error of each seen row
    against the prediction made for it.

    :param recordings: the training recordings, (T_i, 2k) rows each (event rows in event
        time), the ball seen at every row.
    :param period: rows after which the paths repeat (two loops: an open curve, such as the
        cosine, sweeps back on every second loop).
    :param harmonics: of the series over ``period``. 6 over two loops was the best of 4, 6,
        8, 10, 12, 16 and 20 on both timings, on development members (``mixed-1000`` to
        ``mixed-1002``, seeds 10000-10001, head still; smooth 1.88 px hidden against 2.11 for
        8 and 2.13 for 12, paper 10.3 against 10.5 and 11.5). The paths' fine shape is
        below what a few noisy looks can fix.
    :param phase_offsets: see :class:`~benchmarks.common.family_gaussian.FamilyFilter`.
    :raises ValueError: for fewer than two recordings, or one too short for its series.
    """

    name = "family_gaussian"
    timed = True

    def __init__(
        self,
        recordings: Sequence[np.ndarray],
        period: int,
        *,
        harmonics: int = 6,
        phase_offsets: int = 64,
    ) -> None:
        self.period = int(period)
        if self.period < 2:
            raise ValueError(f"period must be at least 2 rows, got {period}")
        paths = [(self._phase(np.arange(len(rec))), decode(rec)[0]) for rec in recordings]
        prior = FamilyGaussian.from_paths(paths, harmonics=harmonics)
        self.sigma = max(prior.scatter, 1e-4)
        self.width = int(np.asarray(recordings[0]).shape[1])
        self._filter = prior.filter(self.sigma, phase_offsets=phase_offsets)
        self.reset()

    def _phase(self, t: np.ndarray | int) -> np.ndarray:
        return -math.pi + 2 * math.pi * np.asarray(t, dtype=float) / self.period

    def reset(self) -> None:
        self._filter.reset()
        self._t: float = 0
        self._layer: int | None = None
        self._next: np.ndarray | None = None

    def _row(self, uv: np.ndarray) -> np.ndarray:
        out = np.zeros(self.width)
        if self._layer is not None:
            out[2 * self._layer : 2 * self._layer + 2] = uv
        return out

    def step(self, row: np.ndarray | None, t: float | None = None) -> Step:
        """One row; ``t``: its time in rows since the stream began (default: one row a
        call), which :class:`EventTime` gives in cycles, one event row each."""
        if t is None:
            t = self._t
        self._t = t + 1
        surprise = 0.0
        if row is not None:
            row = np.asarray(row, dtype=float)
            if self._next is not None:
                surprise = float(((row - self._next) ** 2).sum())
            uv, layer = decode(row[None])
            self._layer = int(layer[0])
            self._filter.update(float(self._phase(t)), uv[0])
        if self._layer is None:
            return Step(np.zeros(self.width), np.zeros(self.width), 0.0)
        estimate = (
            row if row is not None else self._row(self._filter.predict(float(self._phase(t))))
        )
        self._next = self._row(self._filter.predict(float(self._phase(t + 1))))
        return Step(np.array(estimate, dtype=float), self._next.copy(), surprise)


def fill_in_rmse(
    tracker: Tracker,
    streams: Sequence[tuple[np.ndarray, np.ndarray]],
    scale: np.ndarray,
) -> float:
    """RMSE (px) of a tracker's estimates on the hidden steps of (rows, hidden) streams."""
    errors = []
    for rows, hidden in streams:
        tracker.reset()
        for row, h in zip(rows, hidden, strict=True):
            s = tracker.step(None if h else row)
            if h:
                layer = _layer_of(row)
                sl = slice(2 * layer, 2 * layer + 2)
                errors.append(float((((s.estimate[sl] - row[sl]) * scale) ** 2).sum()))
    return float(np.sqrt(np.mean(errors))) if errors else float("nan")


def innovation_nll(tracker: KalmanTracker, streams: Sequence[np.ndarray]) -> float:
    """Mean negative log-likelihood of a Kalman filter's innovations over fully seen streams
    (per step, up to constants): ``0.5 (e^T S^-1 e + log det S)``."""
    total, count = 0.0, 0
    for rows in streams:
        tracker.reset()
        for t, row in enumerate(rows):
            s = tracker.step(row)
            if t > 0:
                total += 0.5 * (s.surprise + tracker.last_log_det)
                count += 1
    return total / max(count, 1)


def tune_kalman(
    streams: Sequence[tuple[np.ndarray, np.ndarray]],
    scale: np.ndarray,
    width: int,
    qs: Sequence[float] = (1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 3e-2),
    rs: Sequence[float] = (1e-3, 3e-3, 1e-2, 3e-2, 1e-1),
) -> dict[str, dict[str, float]]:
    """Set each Kalman filter's noise (q, r) on the pretraining episodes (never on the
    evaluation ones), two ways, over one grid:

    - ``kalman_cv`` / ``kalman_ca``: the lowest fill-in RMSE on the gaps cut into the
      pretraining episodes (the benchmark's own objective: the most care for the baseline);
    - ``kalman_cv_ml`` / ``kalman_ca_ml``: the textbook way, the highest likelihood of the
      innovations while the ball is seen.

    On the smooth timing the fill-in objective picks a filter so sluggish (tiny q) that it
    hardly follows the ball even while it is seen; the likelihood one follows it and
    extrapolates its velocity through the gaps. Both are reported.
    """
    best: dict[str, dict[str, float]] = {}
    full = [rows for rows, _ in streams]
    for order, name in ((2, "kalman_cv"), (3, "kalman_ca")):
        fill, lik = [], []
        for q, r in itertools.product(qs, rs):
            tracker = KalmanTracker(order, q, r, width)
            fill.append((fill_in_rmse(tracker, streams, scale), q, r))
            lik.append((innovation_nll(tracker, full), q, r))
        rmse, q, r = min(fill)
        best[name] = {"q": q, "r": r, "tuning": "fill-in", "fill_in_rmse_px": rmse}
        nll, q, r = min(lik)
        best[f"{name}_ml"] = {
            "q": q,
            "r": r,
            "tuning": "likelihood",
            "nll": nll,
            "fill_in_rmse_px": fill_in_rmse(KalmanTracker(order, q, r, width), streams, scale),
        }
    return best


def tune_event_kalman(
    streams: Sequence[tuple[np.ndarray, np.ndarray]],
    scale: np.ndarray,
    width: int,
    timing: DwellTiming | None,
    qs: Sequence[float] = (1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 3e-2),
    rs: Sequence[float] = (1e-3, 3e-3, 1e-2, 3e-2, 1e-1),
) -> dict[str, dict[str, float]]:
    """``kalman_cv_event``'s noise: the lowest fill-in RMSE on the gaps cut into the
    pretraining episodes, with the filter stepping on the waypoints (:class:`EventTime`;
    every step where ``timing`` is ``None``, where it is ``kalman_cv`` again)."""
    fill = []
    for q, r in itertools.product(qs, rs):
        tracker = EventTime(KalmanTracker(2, q, r, width), timing, "kalman_cv_event")
        fill.append((fill_in_rmse(tracker, streams, scale), q, r))
    rmse, q, r = min(fill)
    return {"kalman_cv_event": {"q": q, "r": r, "tuning": "fill-in", "fill_in_rmse_px": rmse}}
