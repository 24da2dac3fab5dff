"""Dwell timing: when a presenter that moves, then holds still, moves next (pure NumPy).

Some presenters move in bursts: the paper's robot moves to a waypoint, then "sleeps" 4 s
before the next (its ``"paper"`` timing: a 1 s move, then a 3 s hold, sampled every 0.2 s).
A network trained teacher-forced on such data learns where the next move goes but not when
it starts: the first sample of a minimum-jerk move differs from the hold by ~6 % of the
move, less than the input noise, so the loss barely rewards counting the hold, and in closed
loop (behind an occluder) the network holds still forever (the numbers:
``docs/results/design_notes.md``, "Event time").

This module learns the timing from the training data instead, and the network runs in
*event time*, one step per move, as the paper's own data are one point per waypoint:

- :func:`fit_dwell_timing` finds the period of the movement speed (autocorrelation), aligns
  every sequence to a common speed template, puts phase 0 on the first moving transition
  after the hold, and measures the move's *profile*: the share of the way from one waypoint
  to the next that the object has covered ``j`` steps after phase 0 (the minimum-jerk
  0, 0.06, 0.32, 0.68, 0.94, 1, ... for the paper's timing). It returns ``None`` where the
  data have no dwell (e.g. the ``"smooth"`` timing, which moves all the time).
- :meth:`DwellTiming.event_rows` keeps the rows at phase 0 (the waypoints), so the network
  learns the waypoint sequence.
- :class:`PhaseTracker` estimates a stream's phase online from the speeds it sees (a matched
  filter with the learned speed template). :class:`~hprnnpb.inference.online.OnlineRecognizer` (and
  the baselines' :class:`~hprnnpb.baselines.streaming.StreamingPredictor`) step the network at phase
  0 and move the estimate along the profile towards its prediction in between.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hpcommon.checks import ArgumentTypeError, check_non_negative, check_positive, is_int
from hpcommon.encoding import decode

__all__ = [
    "METADATA_KEY",
    "DwellTiming",
    "PhaseTracker",
    "dwell_timing_of",
    "fit_dwell_timing",
    "phase_tracker_for",
    "transition_speeds",
]

#: The checkpoint metadata key of a model trained in event time (:meth:`DwellTiming.to_dict`).
METADATA_KEY = "dwell_timing"
#: An active phase's mean speed exceeds this multiple of the hold's (the noise floor).
ACTIVE_FACTOR = 1.5
#: A dwell is the median phase's mean speed below this share of the fastest phase's.
DWELL_SHARE = 0.2


def transition_speeds(rows: np.ndarray) -> np.ndarray:
    """Speeds of the transitions ``t -> t+1`` of a (T, 2k) encoded sequence: the norm of
    the row difference, NaN where either row shows nothing (all zeros) or the visible colour
    layer changes. Returns (T - 1,)."""
    x = np.asarray(rows, dtype=np.float64)
    if x.ndim != 2 or len(x) < 2 or x.shape[1] % 2 or x.shape[1] == 0:
        raise ValueError(f"rows must be a (T, 2k) array with T >= 2, got shape {x.shape}")
    seen = np.abs(x).sum(axis=1) > 0
    layer = decode(x)[1]
    speed = np.linalg.norm(np.diff(x, axis=0), axis=1)
    ok = seen[1:] & seen[:-1] & (layer[1:] == layer[:-1])
    return np.where(ok, speed, np.nan)


@dataclass(frozen=True)
class DwellTiming:
    """A periodic move-then-hold timing learned from data.

    :param period: steps per cycle, P (e.g. 20 = 4 s at 0.2 s).
    :param profile: (P + 1,) the share of the way to the next waypoint covered ``j`` steps
        after a move starts (phase 0): ``profile[0] = 0``, ``profile[P] = 1``.
    :param template: (P,) the mean speed of each phase's transition ``p -> p + 1`` (image
        units), what a stream's phase is found by.
    """

    period: int
    profile: tuple[float, ...]
    template: tuple[float, ...]

    def __post_init__(self) -> None:
        if not is_int(self.period) or self.period < 2:
            raise ValueError(f"period must be an int >= 2, got {self.period!r}")
        profile = tuple(float(v) for v in self.profile)
        if (
            len(profile) != self.period + 1
            or not all(np.isfinite(profile))
            or profile[0] != 0.0
            or profile[-1] != 1.0
        ):
            raise ValueError(
                f"profile must be {self.period + 1} finite shares from 0.0 to 1.0, got "
                f"{self.profile!r}"
            )
        template = tuple(float(v) for v in self.template)
        if len(template) != self.period or not all(np.isfinite(template)):
            raise ValueError(f"template must be {self.period} finite speeds, got {self.template!r}")
        object.__setattr__(self, "period", int(self.period))
        object.__setattr__(self, "profile", profile)
        object.__setattr__(self, "template", template)

    def phase(self, t: int, offset: int = 0) -> int:
        """The phase of step ``t`` in a stream whose moves start at ``offset + n * period``."""
        return (t - offset) % self.period

    def offset_of(self, rows: np.ndarray) -> int:
        """The offset that best aligns a sequence's speeds with the template."""
        return _best_offset(transition_speeds(rows), np.asarray(self.template))

    def event_rows(self, rows: np.ndarray, offset: int | None = None) -> np.ndarray:
        """The rows of a sequence at phase 0 (where each move starts: the waypoints).

        :param offset: the sequence's phase offset (default: :meth:`offset_of`).
        """
        x = np.asarray(rows)
        off = self.offset_of(x) if offset is None else int(offset)
        return x[off % self.period :: self.period]

    def along(
        self, row: np.ndarray, phase: int, waypoint: np.ndarray, start: np.ndarray
    ) -> np.ndarray:
        """The row after ``row`` (at ``phase``): moved on by this step's share of the way from
        ``start`` (the row at the move's start) to the predicted ``waypoint``."""
        return row + (self.profile[phase + 1] - self.profile[phase]) * (waypoint - start)

    def to_dict(self) -> dict[str, Any]:
        """Plain types (for checkpoint metadata)."""
        return {
            "period": self.period,
            "profile": list(self.profile),
            "template": list(self.template),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> DwellTiming:
        """The inverse of :meth:`to_dict`; a clear error for anything else."""
        keys = {"period", "profile", "template"}
        if not isinstance(data, Mapping) or set(data) != keys:
            raise ValueError(
                f"a dwell timing needs exactly the keys {sorted(keys)}, got "
                f"{sorted(data) if isinstance(data, Mapping) else type(data).__name__}"
            )
        return cls(data["period"], tuple(data["profile"]), tuple(data["template"]))


def dwell_timing_of(metadata: Mapping[str, Any] | None) -> DwellTiming | None:
    """The dwell timing a checkpoint's metadata records (``None``: the model runs at every
    step, as every checkpoint made before event time did)."""
    data = (metadata or {}).get(METADATA_KEY)
    return None if data is None else DwellTiming.from_dict(data)


def _best_offset(speeds: np.ndarray, template: np.ndarray) -> int:
    """argmax over offsets o of sum_t s_t (m - mean m)[(t - o) mod P] (NaNs ignored)."""
    period = len(template)
    s = np.nan_to_num(speeds, nan=0.0)
    m = template - template.mean()
    phases = np.arange(len(s))
    scores = [float(s @ m[(phases - o) % period]) for o in range(period)]
    return int(np.argmax(scores))


def _fold(speeds: np.ndarray, period: int, offset: int) -> np.ndarray:
    """Per-phase sums and counts of a speed series."""
    ok = np.isfinite(speeds)
    phase = (np.arange(len(speeds)) - offset) % period
    sums = np.bincount(phase[ok], speeds[ok], minlength=period)
    counts = np.bincount(phase[ok], minlength=period)
    return np.stack([sums, counts])


def _period(series: Sequence[np.ndarray], max_period: int) -> int:
    """The smallest lag whose mean autocorrelation is within 90 % of the largest."""
    lags = np.arange(2, max_period + 1)
    acf = np.zeros(len(lags))
    for s in series:
        z = np.nan_to_num(s - np.nanmean(s), nan=0.0)
        denom = float(z @ z) or 1.0
        acf += [float(z[:-lag] @ z[lag:]) / denom for lag in lags]
    return int(lags[np.argmax(acf >= 0.9 * acf.max())])


def _profile(seqs: Sequence[np.ndarray], offsets: Sequence[int], period: int) -> np.ndarray:
    """Median over every whole cycle of the share of its move covered after j steps (the
    displacement projected on the cycle's start-to-end vector)."""
    shares = []
    for x, off in zip(seqs, offsets, strict=True):
        seen = np.abs(x).sum(axis=1) > 0
        for t0 in range(off % period, len(x) - period, period):
            cycle = x[t0 : t0 + period + 1]
            move = cycle[-1] - cycle[0]
            norm = float(move @ move)
            if seen[t0 : t0 + period + 1].all() and norm > 0:
                shares.append((cycle - cycle[0]) @ move / norm)
    if not shares:
        raise ValueError("no whole cycle with the object in view to measure the move profile")
    profile = np.clip(np.median(shares, axis=0), 0.0, 1.0)
    profile[0], profile[-1] = 0.0, 1.0
    return profile


def fit_dwell_timing(
    sequences: Sequence[np.ndarray], *, max_period: int | None = None
) -> DwellTiming | None:
    """Learn a move-then-hold timing from training sequences, or ``None`` if they have none.

    The period is the speed's autocorrelation peak; each sequence is aligned to a common
    speed template (two passes). There is a dwell when the median phase's mean speed is
    below :data:`DWELL_SHARE` of the fastest phase's; phases faster than
    :data:`ACTIVE_FACTOR` times the median are moving, and phase 0 is the first moving one
    after the longest run of slow ones. The profile is measured on every whole cycle.

    :param sequences: (T_i, 2k) encoded rows, each covering at least three periods.
    :param max_period: the longest period considered (default: a third of the shortest
        sequence's transitions).
    :raises ValueError: for no sequences, sequences shorter than 7 rows, data without a
        single visible transition, or a bad ``max_period``.
    """
    seqs = [np.asarray(s, dtype=np.float64) for s in sequences]
    if not seqs:
        raise ValueError("fit_dwell_timing needs at least one sequence")
    speeds = [transition_speeds(s) for s in seqs]
    longest = min(len(s) for s in speeds) // 3
    if longest < 2:
        raise ValueError(
            "fit_dwell_timing needs sequences of at least 7 rows (three periods of 2 or more), "
            f"got one of {min(len(s) for s in seqs)}"
        )
    if not any(np.isfinite(s).any() for s in speeds):
        raise ValueError(
            "the sequences have no visible transition (consecutive rows that both show the "
            "object in the same colour layer): nothing to learn a timing from"
        )
    if max_period is None:
        max_period = longest
    if not is_int(max_period) or not 2 <= max_period <= longest:
        raise ValueError(
            f"max_period must be an int in [2, {longest}] (a third of the shortest "
            f"sequence), got {max_period!r}"
        )
    period = _period(speeds, int(max_period))
    folded = _fold(speeds[0], period, 0)
    template = folded[0] / np.maximum(folded[1], 1)
    for _ in range(2):
        total = sum(_fold(s, period, _best_offset(s, template)) for s in speeds)
        template = total[0] / np.maximum(total[1], 1)
    floor = float(np.median(template))
    if floor >= DWELL_SHARE * float(template.max()):
        return None
    moving = template > ACTIVE_FACTOR * floor
    # Phase 0: the first moving phase after the longest run of slow ones (the hold).
    slow_run, best_len, best_end = 0, -1, 0
    for i in range(2 * period):
        slow_run = 0 if moving[i % period] else slow_run + 1
        if slow_run > best_len:
            best_len, best_end = slow_run, i % period
    template = np.roll(template, -((best_end + 1) % period))
    offsets = [_best_offset(s, template) for s in speeds]
    profile = _profile(seqs, offsets, period)
    return DwellTiming(period, tuple(profile), tuple(float(v) for v in template))


def phase_tracker_for(timing: DwellTiming | None) -> PhaseTracker | None:
    """A :class:`PhaseTracker` for ``timing`` (``None`` for none): what a recogniser given a
    ``timing=`` keyword runs.

    :raises TypeError: for anything but a :class:`DwellTiming` or ``None``.
    """
    if timing is None:
        return None
    if not isinstance(timing, DwellTiming):
        raise ArgumentTypeError(
            f"timing must be a DwellTiming or None, got {type(timing).__name__}"
        )
    return PhaseTracker(timing)


class PhaseTracker:
    """A stream's phase, estimated online from the speeds it shows (matched filter).

    Each observed transition's speed adds ``s * (m - mean m)[phase]`` to the score of every
    candidate offset (forgetting over ``memory`` periods). A stream is taken to start at a
    move: offset 0 starts with ``prior`` periods' worth of evidence (the score one period of
    the template itself earns), so a few noisy speeds do not move it and a stream that
    starts elsewhere moves it within about a period. The offset changes only to one whose
    score leads the current one's by ``switch`` periods' worth (hysteresis), so noise near
    a tie does not make the phase jump back and forth (which would skip or repeat a move's
    start).

    Use: :meth:`observe` the current step's row, read :attr:`phase`, then :meth:`advance`.
    """

    def __init__(
        self,
        timing: DwellTiming,
        *,
        memory: float = 10.0,
        prior: float = 0.5,
        switch: float = 0.25,
    ) -> None:
        if not isinstance(timing, DwellTiming):
            raise ArgumentTypeError(f"timing must be a DwellTiming, got {type(timing).__name__}")
        self.timing = timing
        if check_positive("memory", memory) * timing.period < 1:
            raise ValueError(
                f"memory must be at least 1 / period = {1 / timing.period}, got {memory}"
            )
        self._decay = 1.0 - 1.0 / (memory * timing.period)
        m = np.asarray(timing.template)
        self._centred = m - m.mean()
        energy = float(m @ self._centred)  # what one period of the template scores
        self._prior = check_non_negative("prior", prior) * energy
        self._switch = check_non_negative("switch", switch) * energy
        self.reset()

    def reset(self) -> None:
        """Back to step 0, offset 0, no evidence."""
        self.t = 0
        self._scores = np.zeros(self.timing.period)
        self._scores[0] = self._prior
        self._offset = 0
        self._last: np.ndarray | None = None

    @property
    def offset(self) -> int:
        """The current phase offset estimate."""
        return self._offset

    @property
    def phase(self) -> int:
        """The current step's phase."""
        return self.timing.phase(self.t, self.offset)

    def phase_ahead(self, steps: int) -> int:
        """The phase ``steps`` steps from now (with the current offset)."""
        return self.timing.phase(self.t + steps, self.offset)

    def observe(self, row: np.ndarray | None) -> None:
        """Take the current step's row (``None``: nothing seen)."""
        if row is not None and self._last is not None:
            speed = transition_speeds(np.stack([self._last, row]))[0]
            if np.isfinite(speed):
                period = self.timing.period
                phase_of_prev = (self.t - 1 - np.arange(period)) % period
                self._scores = self._decay * self._scores + speed * self._centred[phase_of_prev]
                best = int(np.argmax(self._scores))
                if self._scores[best] > self._scores[self._offset] + self._switch:
                    self._offset = best
        self._last = None if row is None else np.asarray(row, dtype=np.float64)

    def advance(self) -> None:
        """Move on to the next step."""
        self.t += 1
