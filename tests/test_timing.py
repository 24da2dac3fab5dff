"""Dwell timing: learning the move-then-hold timing, phase tracking, event-time stepping."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch

from hprnnpb import HPRNNPB, HPConfig
from hprnnpb.baselines.predictor import PredictorConfig, RecurrentPredictor
from hprnnpb.baselines.streaming import StreamingPredictor
from hprnnpb.inference.online import OnlineRecognizer
from hprnnpb.inference.timing import (
    METADATA_KEY,
    DwellTiming,
    PhaseTracker,
    dwell_timing_of,
    fit_dwell_timing,
    transition_speeds,
)

PERIOD, MOVE = 20, 5


def _min_jerk(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def _bursts(n_periods: int = 12, shift: int = 0, seed: int = 0, noise: float = 5e-4):
    """A ball that moves to each of 8 waypoints on a circle in 5 minimum-jerk steps, then
    holds 15 (the paper timing's shape), encoded in layer 0 of 2; ``shift`` drops the first
    steps, so moves then start at ``(-shift) % PERIOD``."""
    rng = np.random.default_rng(seed)
    angles = np.linspace(0, 2 * np.pi, 9)[:-1]
    wps = 0.5 + 0.2 * np.stack([np.cos(angles), np.sin(angles)], 1)
    rows = []
    for k in range(n_periods):
        a, b = wps[k % 8], wps[(k + 1) % 8]
        for j in range(PERIOD):
            rows.append(a + (b - a) * _min_jerk(np.array(j / MOVE)))
    uv = np.asarray(rows)[shift:] + rng.normal(0, noise, (n_periods * PERIOD - shift, 2))
    return np.concatenate([uv, np.zeros_like(uv)], axis=1)


def _timing() -> DwellTiming:
    timing = fit_dwell_timing([_bursts(seed=s) for s in range(3)])
    assert timing is not None
    return timing


def test_the_period_the_profile_and_phase_zero_are_learned() -> None:
    timing = _timing()
    assert timing.period == PERIOD
    want = _min_jerk(np.arange(PERIOD + 1) / MOVE)  # 0, .058, .317, .683, .942, 1, ...
    np.testing.assert_allclose(timing.profile, want, atol=0.01)
    assert np.argmax(timing.template) == 2  # the move's fastest transition, 2 -> 3


def test_a_shifted_stream_is_aligned_and_its_waypoints_are_its_event_rows() -> None:
    timing = _timing()
    rows = _bursts(shift=13, seed=5)
    assert timing.offset_of(rows) == 7  # (-13) % 20
    np.testing.assert_array_equal(timing.event_rows(rows), rows[7::PERIOD])
    np.testing.assert_array_equal(timing.event_rows(rows, offset=0), rows[::PERIOD])


def test_no_dwell_no_timing() -> None:
    t = np.arange(300) * 0.05
    uv = 0.5 + 0.2 * np.stack([np.cos(t), np.sin(t)], 1)
    assert fit_dwell_timing([np.concatenate([uv, np.zeros_like(uv)], 1)]) is None


def test_speeds_skip_unseen_rows_and_layer_changes() -> None:
    rows = np.array([[0.1, 0.1, 0, 0], [0.2, 0.1, 0, 0], [0, 0, 0, 0], [0, 0, 0.2, 0.1]])
    np.testing.assert_allclose(transition_speeds(rows), [0.1, np.nan, np.nan])
    rows[2] = [0.2, 0.2, 0, 0]
    assert np.isnan(transition_speeds(rows)[2])  # layer 0 -> layer 1: not a movement


def test_round_trip_and_clear_errors() -> None:
    timing = _timing()
    meta = {METADATA_KEY: timing.to_dict()}
    assert dwell_timing_of(meta) == timing and dwell_timing_of({}) is None
    with pytest.raises(ValueError, match="keys"):
        DwellTiming.from_dict({"period": 20})
    with pytest.raises(ValueError, match="profile must be 3"):
        DwellTiming(2, (0.0, 0.5), (0.1, 0.0))
    with pytest.raises(ValueError, match=r"from 0\.0 to 1\.0"):
        DwellTiming(2, (0.0, 0.5, 0.9), (0.1, 0.0))
    with pytest.raises(ValueError, match="period"):
        DwellTiming(1, (0.0, 1.0), (0.1,))
    with pytest.raises(ValueError, match="max_period"):
        fit_dwell_timing([_bursts()], max_period=1000)
    with pytest.raises(TypeError, match="DwellTiming"):
        PhaseTracker({"period": 20})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="memory must be at least"):
        PhaseTracker(timing, memory=0.01)
    with pytest.raises(ValueError, match="period must be an int"):
        DwellTiming.from_dict({**timing.to_dict(), "period": 20.7})
    with pytest.raises(ValueError, match="at least 7 rows"):
        fit_dwell_timing([_bursts()[:6]])
    with pytest.raises(ValueError, match="no visible transition"):
        fit_dwell_timing([np.zeros((60, 4))])
    with pytest.raises(ValueError, match=r"\(T, 2k\)"):
        transition_speeds(np.zeros((10, 3)))


@pytest.mark.parametrize("shift", [0, 13])
def test_the_phase_tracker_locks_on(shift: int) -> None:
    timing, rows = _timing(), _bursts(shift=shift, seed=9)
    tracker = PhaseTracker(timing, prior=0.0)  # no head start for offset 0
    offsets = _offsets(tracker, rows)
    want = (-shift) % PERIOD
    assert offsets[2 * PERIOD :] == [want] * (len(rows) - 2 * PERIOD)
    assert tracker.phase == (len(rows) - want) % PERIOD


def _offsets(tracker: PhaseTracker, rows) -> list[int]:
    out = []
    for row in rows:
        tracker.observe(row)
        out.append(tracker.offset)
        tracker.advance()
    return out


def test_the_phase_tracker_locks_on_through_gaps() -> None:
    timing, rows = _timing(), list(_bursts(shift=13, seed=9))
    for t in (*range(30, 45), *range(100, 118)):
        rows[t] = None  # hidden: no speed, the phase runs on
    offsets = _offsets(PhaseTracker(timing), rows)
    assert offsets[-len(rows) // 2 :] == [7] * (len(rows) - len(rows) // 2)


def test_the_offset_changes_with_hysteresis_only() -> None:
    """Near a tie (noisy speeds), the offset must not flip back and forth: each flip skips
    or repeats a move's start."""
    timing = _timing()
    flips = {}
    for switch in (0.0, 0.25):
        flips[switch] = 0
        for seed in range(10):
            o = _offsets(PhaseTracker(timing, switch=switch), _bursts(seed=100 + seed, noise=0.02))
            flips[switch] += sum(a != b for a, b in itertools.pairwise(o))
    assert flips[0.25] * 4 < flips[0.0], flips


def _model() -> HPRNNPB:
    torch.manual_seed(0)
    return HPRNNPB(HPConfig(n_features=2, n_dorsal=8, n_ventral=8), seed=0)


def _hidden_run(stepper, rows: np.ndarray, n_hidden: int) -> np.ndarray:
    for row in rows:
        stepper.step(row)
    out = []
    for _ in range(n_hidden):
        p = stepper.step(None)
        out.append(p[0] if isinstance(p, tuple) else p.estimate)
    return np.asarray(out)


def test_the_recogniser_steps_the_network_at_move_starts_only() -> None:
    """Hidden from a move's start: the fill-in follows the learned profile from the last
    seen waypoint to the network's prediction, holds, and the network steps again (closed
    loop, from its own waypoint) one period later."""
    timing, rows = _timing(), _bursts(seed=4)
    model = _model()
    rec = OnlineRecognizer(model, timing=timing, method="none")
    filled = _hidden_run(rec, rows[: 3 * PERIOD], 2 * PERIOD)  # hidden from t = 60, phase 0
    start = filled[0]  # the fill-in at phase 0: the last seen waypoint, moved on by ~0
    first = filled[PERIOD]  # the predicted waypoint, reached at the next phase 0
    for j in range(PERIOD + 1):
        np.testing.assert_allclose(
            filled[j], start + timing.profile[j] * (first - start), atol=1e-12
        )
    held = np.repeat(first[None], PERIOD - MOVE, 0)
    np.testing.assert_allclose(filled[MOVE:PERIOD], held, atol=5e-3)
    np.testing.assert_allclose(start, rows[3 * PERIOD - 1], atol=5e-3)
    assert not np.allclose(filled[PERIOD + 1], first)  # the next move
    # The same network without a timing changes its estimate at every hidden step.
    plain = _hidden_run(OnlineRecognizer(model, method="none"), rows[: 3 * PERIOD], PERIOD)
    assert not np.allclose(plain[MOVE + 1], plain[MOVE + 2])


def test_the_recogniser_with_a_timing_is_deterministic_and_predicts_ahead_consistently() -> None:
    timing, rows = _timing(), _bursts(seed=6)
    stream = [r if not 70 <= t < 110 else None for t, r in enumerate(rows)]
    runs = []
    for _ in range(2):
        rec = OnlineRecognizer(_model(), timing=timing, horizon=8)
        runs.append([rec.step(r) for r in stream])
    for a, b in zip(*runs, strict=True):
        np.testing.assert_array_equal(a.estimate, b.estimate)
        np.testing.assert_array_equal(a.ahead, b.ahead)
    hidden = runs[0][70:110]
    for i in range(len(hidden) - 8):  # hidden, the rows ahead are the fill-ins to come
        np.testing.assert_allclose(hidden[i].ahead[1:], [p.estimate for p in hidden[i + 2 : i + 9]])


def test_a_stream_first_seen_mid_cycle_feeds_every_hypothesis_the_seen_row() -> None:
    """Seen first in a hold (phase 5), hidden at the next move's start: the network has made
    no prediction yet, so every PB hypothesis starts from the last seen row, not from the
    all-zero "nothing seen" row."""
    timing, rows = _timing(), _bursts(seed=2)
    rec = OnlineRecognizer(_model(), timing=timing, method="none")
    stream = [None] * 5 + list(rows[5:PERIOD]) + [None]
    for row in stream:
        p = rec.step(row)
    np.testing.assert_allclose(p.estimate, rows[PERIOD - 1], atol=1e-12)
    h0 = np.zeros((len(rec._rho), rec._H))
    want = rec._step(np.broadcast_to(p.estimate, rec._y.shape), h0, rec._c)[1]
    np.testing.assert_allclose(rec._y, want, atol=1e-12)


def test_the_baselines_stream_in_event_time_too() -> None:
    timing, rows = _timing(), _bursts(seed=4)
    net = RecurrentPredictor(PredictorConfig("gru", 4, 6), seed=0)
    filled = _hidden_run(StreamingPredictor(net, timing=timing), rows[: 3 * PERIOD], PERIOD + 1)
    start, first = filled[0], filled[PERIOD]
    for j in range(PERIOD + 1):
        np.testing.assert_allclose(
            filled[j], start + timing.profile[j] * (first - start), atol=1e-6
        )
    with pytest.raises(TypeError, match="timing"):
        StreamingPredictor(net, timing={"period": 20})  # type: ignore[arg-type]
    stream = StreamingPredictor(net, timing=timing)
    with pytest.raises(ValueError, match=r"\(4,\) row"):
        stream.step(np.zeros(3))
    assert stream._stepper._phase.t == 0  # a refused row does not advance the phase
