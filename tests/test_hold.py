"""The hold hypothesis: its weight against a literal reference, and the recogniser's and the
baselines' streaming predictor's use of it (hprnnpb.inference.hold)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hprnnpb import HPRNNPB, HPConfig
from hprnnpb.baselines.predictor import PredictorConfig, RecurrentPredictor
from hprnnpb.baselines.streaming import StreamingPredictor
from hprnnpb.inference.hold import HoldHypothesis
from hprnnpb.inference.online import OnlineRecognizer


def test_weight_matches_a_literal_reference() -> None:
    hold = HoldHypothesis(tau=2.0, memory=None)
    start = np.zeros(2)
    # the model misses by (0.2, 0) and (0, 0.1); holding still by (0.1, 0) and (0.1, 0.1)
    hold.check(np.array([0.1, 0.0]), np.array([0.3, 0.0]), start)
    hold.check(np.array([0.1, 0.1]), np.array([0.1, 0.0]), start)
    s_model, s_hold = 0.04 + 0.01, 0.01 + 0.02
    variance = min(s_model, s_hold) / 2.0  # the better one's, over 2 checked steps
    w_model = math.exp(-(s_model - s_hold) / (2 * 2.0 * variance))
    g = w_model / (w_model + 1.0)
    assert hold.weight() == pytest.approx(g, rel=1e-12)
    target = np.array([1.0, -1.0])
    np.testing.assert_allclose(hold.hedge(target, start + 0.5), 0.5 + g * (target - 0.5))
    # forgetting: with memory m each earlier check counts (1 - 1/m) times less
    forget = HoldHypothesis(tau=2.0, memory=4.0)
    forget.check(np.array([0.1, 0.0]), np.array([0.3, 0.0]), start)
    forget.check(np.array([0.1, 0.1]), np.array([0.1, 0.0]), start)
    scores = np.array([0.75 * 0.04 + 0.01, 0.75 * 0.01 + 0.02])
    variance = scores.min() / 1.75
    w = np.exp(-(scores - scores.min()) / (2 * 2.0 * variance))
    assert forget.weight() == pytest.approx(w[0] / w.sum(), rel=1e-12)


def test_weight_limits_and_reset() -> None:
    hold = HoldHypothesis(tau=1.0)
    assert hold.weight() == 1.0  # nothing checked yet: the model as it is
    target, start = np.array([0.7, 0.2]), np.array([0.5, 0.5])
    assert hold.hedge(target, start) is target
    for _ in range(5):  # a model that predicts every move, of an object that moves
        hold.check(np.array([0.6, 0.4]), np.array([0.6, 0.4]), start)
    assert hold.weight() == 1.0
    hold.reset()
    for _ in range(5):  # an object that holds still, a model that moves it
        hold.check(start, np.array([0.6, 0.4]), start)
    assert hold.weight() < 1e-12
    np.testing.assert_allclose(hold.hedge(target, start), start)
    hold.reset()
    assert hold.weight() == 1.0


@pytest.mark.parametrize("bad", [0.0, -1.0, math.inf, math.nan])
def test_bad_settings_are_refused(bad: float) -> None:
    with pytest.raises(ValueError, match="hold must be a positive, finite number"):
        HoldHypothesis(bad)
    model = HPRNNPB(HPConfig(n_dorsal=4, n_ventral=4), seed=0)
    with pytest.raises(ValueError, match="hold must be a positive, finite number"):
        OnlineRecognizer(model, hold=bad)
    with pytest.raises(TypeError, match="hold must be a number or None"):
        OnlineRecognizer(model, hold="1")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="memory must be a positive number"):
        HoldHypothesis(1.0, memory=bad)


def _rows(n: int = 10) -> list[np.ndarray]:
    t = 0.6 * np.arange(n)
    return [np.array([0.5 + 0.2 * np.cos(a), 0.5 + 0.2 * np.sin(a), 0.0, 0.0]) for a in t]


def test_recogniser_weighs_its_prediction_against_holding_still() -> None:
    """While the object is seen, the network runs on the observations either way, so the
    recogniser with ``hold`` predicts ``start + g (y - start)`` from the plain one's y, with g
    from a literal replay of both scores."""
    model = HPRNNPB(HPConfig(n_dorsal=6, n_ventral=6), seed=3)
    plain, held = OnlineRecognizer(model), OnlineRecognizer(model, hold=300.0)
    reference = HoldHypothesis(300.0, memory=400.0)
    previous = None
    for i, row in enumerate(_rows()):
        if i >= 2:  # the first step is unscored, the second checks a prediction held back (4.)
            reference.check(row, plain._y[0].copy(), previous)
        a, b = plain.step(row), held.step(row)
        previous = row
        g = reference.weight()
        np.testing.assert_allclose(b.next, row + g * (a.next - row), rtol=1e-12, atol=1e-15)
    assert 0.05 < g < 0.95  # a random network is a poor predictor of this circle
    # hidden: the network runs closed loop on its own fill-in, as without hold, and the
    # estimate is the weighted mean of that and the last row seen (g is fixed while hidden)
    last, filled = _rows()[-1], b.next
    for _ in range(4):
        a, b = plain.step(None), held.step(None)
        np.testing.assert_allclose(held._y[0], plain._y[0], rtol=1e-12)
        np.testing.assert_allclose(b.estimate, filled, rtol=1e-12)
        np.testing.assert_allclose(b.next, last + g * (a.next - last), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(b.ahead, last + g * (a.ahead - last), rtol=1e-12, atol=1e-15)
        filled = b.next
    assert not np.allclose(b.next, a.next)
    # the first check after the gap scores holding still by the last row seen, the
    # prediction it gave out, not by the network's fill-in it stepped from
    new = _rows(12)[-1]
    reference.check(new, plain._y[0].copy(), last)
    plain.step(new), held.step(new)
    assert held._hold is not None
    np.testing.assert_allclose(held._hold._scores, reference._scores, rtol=1e-12)
    held.reset()
    assert held._hold is not None and held._hold.weight() == 1.0
    assert "hold=300.0" in repr(held)


def test_streaming_predictor_weighs_its_prediction_against_holding_still() -> None:
    module = RecurrentPredictor(PredictorConfig("gru", 4, 8), seed=1)
    plain, held = StreamingPredictor(module), StreamingPredictor(module, hold=100.0)
    reference = HoldHypothesis(100.0)
    last_row = last_next = None
    for i, row in enumerate(_rows()):
        if i >= 2:  # this row checks the prediction made for it (the first is not scored)
            reference.check(row, last_next, last_row)
        (_, a), (_, b) = plain.step(row), held.step(row)
        g = reference.weight()
        np.testing.assert_allclose(b, row + g * (a - row), rtol=1e-6, atol=1e-12)
        last_row, last_next = row, a
    assert 0.05 < g < 0.95
    for _ in range(3):  # hidden: the weighted mean of the network's fill-in and the last row
        filled = held._stepper.next
        (_, a), (estimate, b) = plain.step(None), held.step(None)
        np.testing.assert_array_equal(estimate, filled)  # the prediction made for this step
        np.testing.assert_allclose(b, last_row + g * (a - last_row), rtol=1e-6, atol=1e-12)
    held.reset()
    assert held.hold is not None and held.hold.weight() == 1.0


def test_a_lesion_with_hold_needs_a_timing() -> None:
    model = HPRNNPB(HPConfig(n_dorsal=4, n_ventral=4), seed=0)
    with pytest.raises(ValueError, match="with hold needs a timing"):
        OnlineRecognizer(model, lesion="ventral", hold=1.0)


def test_the_network_runs_as_without_hold_in_event_time() -> None:
    """The shipped paper-timing model (a timing, the EKF, the bank's mixture) on a movement it
    never saw: with ``hold`` the network's state, PB, scores and own fill-in are those of the
    same recogniser without it, step for step, while what it gives out differs."""
    from hprnnpb import load
    from nao_observe_env.envs.env import NaoObserveEnv
    from nao_observe_env.wrappers.pretrained import MODELS_DIR

    checkpoint = load(MODELS_DIR / "forward_paper.pt")
    assert checkpoint.metadata["recognition"]["hold"] == 1.0
    held = OnlineRecognizer.from_checkpoint(checkpoint)
    plain = OnlineRecognizer.from_checkpoint(checkpoint, hold=None)
    assert held.timing is not None and held.mixture is not None and held.method == "ekf"
    env = NaoObserveEnv(vision="analytic", primitives=("circle",), occlusion="random", loops=1)
    k = len(env.colours)
    try:
        obs, _ = env.reset(seed=3)
        weights, differ = [], 0
        for _ in range(300):
            row = obs[: 2 * k].astype(float) if obs[2 * k : 3 * k].any() else None
            a, b = plain.step(row), held.step(row)
            for name in ("_h", "_y", "_rho", "_score", "_free", "_start", "_P"):
                np.testing.assert_array_equal(getattr(held, name), getattr(plain, name), name)
            differ += not np.allclose(a.next, b.next)
            assert held._hold is not None
            weights.append(held._hold.weight())
            obs, _, _, truncated, _ = env.step(np.zeros(2, np.float32))
            if truncated:
                break
    finally:
        env.close()
    assert min(weights) < 0.5 and differ > 10
