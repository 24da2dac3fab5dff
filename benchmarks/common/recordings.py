"""A forward model's pretraining recordings, recorded again, and the baselines built from them.

The occlusion and violation-of-expectation benchmarks give every method the data the
HP-RNNPB was trained on: the template baseline (the nearest recording, time-aligned), the
linear-Gaussian family baseline (a Gaussian over the recordings' Fourier coefficients) and,
in the occlusion benchmark, the Kalman filters' noise tuning all start from
:func:`pretraining_data`.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.common.trackers import FamilyGaussianTracker, TemplateTracker
from hprnnpb import read_metadata
from hprnnpb.inference.timing import dwell_timing_of
from nao_observe_env.envs.settings import EnvSettings
from nao_observe_env.training.pretrain import record_training_data

__all__ = [
    "TEMPLATE_HISTORY",
    "TUNING_EPISODES",
    "family_tracker",
    "pretraining_data",
    "recording_period",
    "template_tracker",
]

#: Rows of history the template baseline aligns (smooth: 8 s; paper: 6 waypoints, 24 s).
TEMPLATE_HISTORY = {"smooth": 40, "paper": 6}
#: The most pretraining episodes the Kalman filters are tuned on.
TUNING_EPISODES = 16

Recordings = tuple[np.ndarray, ...]
TuningStreams = tuple[tuple[np.ndarray, np.ndarray], ...]


@functools.cache
def _pretraining_data(timing: str, path: Path, quick: bool) -> tuple[Recordings, TuningStreams]:
    meta = read_metadata(path)
    settings = EnvSettings(vision="analytic", timing=timing)
    data = record_training_data(meta, settings, per_class=1 if quick else None)
    event = dwell_timing_of(meta)
    recordings = tuple(
        np.asarray(s if event is None else event.event_rows(s), float) for s in data.sequences
    )
    rng = np.random.default_rng(0)
    streams = []
    # at most TUNING_EPISODES of them, spread over the classes (every grid point runs on each)
    step = max(1, -(-len(data.sequences) // TUNING_EPISODES))
    for seq in data.sequences[::step]:
        hidden = np.zeros(len(seq), dtype=bool)
        t = 20
        for gap in rng.permutation([5, 10, 20, 40]):
            t += int(rng.integers(20, 60))
            if t + gap >= len(seq):
                break
            hidden[t : t + gap] = True
            t += gap
        streams.append((seq.astype(float), hidden))
    for array in (*recordings, *(a for pair in streams for a in pair)):
        array.setflags(write=False)  # shared by every caller in the process
    return recordings, tuple(streams)


def pretraining_data(
    timing: str, path: str | os.PathLike, quick: bool = False
) -> tuple[Recordings, TuningStreams]:
    """The pretraining episodes of the forward model at ``path``, recorded again with the
    seed, data settings and movement family its checkpoint records (analytic vision): as the
    template and family baselines' recordings (event rows in event time), and with simulated
    gaps of 5, 10, 20 and 40 steps, ``(rows, hidden)``, what the Kalman filters are tuned on
    (at most :data:`TUNING_EPISODES`, spread over the classes). Recorded once per model
    file, timing and mode in a process (a checkpoint rewritten at the same path keeps the
    first recordings); the arrays are read-only, since every caller shares them.

    :param quick: one episode per class instead of the checkpoint's ``per_class``.
    """
    return _pretraining_data(timing, Path(path).resolve(), bool(quick))


def recording_period(timing: str, meta: dict[str, Any]) -> int:
    """Rows after which the pretraining recordings repeat: two loops (an open curve, such as
    the cosine, sweeps back on every second loop); a loop is the schedule's steps, or its
    waypoints in event time."""
    event = dwell_timing_of(meta)
    loop = EnvSettings(timing=timing).schedule.loop_steps // (1 if event is None else event.period)
    return 2 * loop


def template_tracker(
    timing: str, meta: dict[str, Any], recordings: Sequence[np.ndarray]
) -> TemplateTracker:
    """The template baseline over the pretraining recordings."""
    return TemplateTracker(
        list(recordings), TEMPLATE_HISTORY[timing], recording_period(timing, meta)
    )


def family_tracker(
    timing: str, meta: dict[str, Any], recordings: Sequence[np.ndarray]
) -> FamilyGaussianTracker:
    """The linear-Gaussian baseline over the pretraining recordings."""
    return FamilyGaussianTracker(list(recordings), recording_period(timing, meta))
