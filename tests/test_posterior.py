"""The bank's posterior mean while hidden: weights against a literal reference, the
recogniser's use of them, and the recognition settings a checkpoint records."""

from __future__ import annotations

import math
import shlex
from pathlib import Path

import numpy as np
import pytest
import torch

from hprnnpb import HPRNNPB, HPConfig, load, save
from hprnnpb.inference.online import OnlineRecognizer
from hprnnpb.inference.posterior import (
    RECOGNITION_DEFAULTS,
    bank_weights,
    check_mixture,
    recognition_of,
)


def test_bank_weights_match_a_literal_reference() -> None:
    # S = (1, 2, 4) over n_eff = 2 steps: sigma^2 = 1 / 2; tau = 1: exp(-(0, 1, 3))
    w = bank_weights(np.array([1.0, 2.0, 4.0]), 2.0, 1.0)
    ref = np.array([1.0, math.exp(-1.0), math.exp(-3.0)])
    np.testing.assert_allclose(w, ref / ref.sum(), rtol=1e-12)
    # tau = 4 flattens it: exp(-(0, 1, 3) / 4)
    w4 = bank_weights(np.array([1.0, 2.0, 4.0]), 2.0, 4.0)
    ref4 = np.exp(-np.array([0.0, 1.0, 3.0]) / 4.0)
    np.testing.assert_allclose(w4, ref4 / ref4.sum(), rtol=1e-12)


def test_bank_weights_limits_and_scale_invariance() -> None:
    s = np.array([3.0, 1.0, 2.0, 1.5])
    assert bank_weights(s, 10.0, 1e-6).argmax() == 1
    np.testing.assert_allclose(bank_weights(s, 10.0, 1e-6), [0, 1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(bank_weights(s, 10.0, 1e9), np.full(4, 0.25), atol=1e-8)
    # the variance is estimated from the scores: errors in other units give the same weights
    np.testing.assert_allclose(bank_weights(100.0 * s, 10.0, 3.0), bank_weights(s, 10.0, 3.0))
    # a perfect hypothesis (score 0) takes all the weight, without dividing by zero
    w = bank_weights(np.array([0.0, 1e-3, 1.0]), 5.0, 10.0)
    assert np.isfinite(w).all() and w[0] == pytest.approx(1.0)


def test_recognition_settings_are_read_and_checked() -> None:
    assert recognition_of(None) == {} and recognition_of({"other": 1}) == {}
    assert recognition_of({}, complete=True) == RECOGNITION_DEFAULTS
    assert RECOGNITION_DEFAULTS == {
        "mixture": None,
        "hold": None,
        "ekf_noise": 0.01,
        "ekf_drift": 0.002,
    }
    # the recogniser's own defaults are these
    rec = OnlineRecognizer(HPRNNPB(HPConfig(n_dorsal=4, n_ventral=4), seed=0))
    assert {k: getattr(rec, k) for k in RECOGNITION_DEFAULTS} == RECOGNITION_DEFAULTS
    assert recognition_of({"recognition": {"ekf_drift": 0}}) == {"ekf_drift": 0.0}
    with pytest.raises(ValueError, match="ekf_noise must be positive and finite, got 0"):
        recognition_of({"recognition": {"ekf_noise": 0}})
    with pytest.raises(ValueError, match="ekf_drift must be a finite number >= 0, got -1"):
        recognition_of({"recognition": {"ekf_drift": -1}})
    with pytest.raises(TypeError, match="ekf_noise must be a number"):
        recognition_of({"recognition": {"ekf_noise": "0.1"}})
    assert recognition_of({"recognition": {"hold": 1}}) == {"hold": 1.0}
    assert recognition_of({"recognition": {"mixture": 3}}) == {"mixture": 3.0}
    with pytest.raises(ValueError, match=r"unknown keys \['window'\]"):
        recognition_of({"recognition": {"window": 3}})
    with pytest.raises(TypeError, match="must be a mapping"):
        recognition_of({"recognition": [3]})
    for bad, kind in ((-1.0, ValueError), (0, ValueError), (math.inf, ValueError)):
        with pytest.raises(kind, match="positive, finite"):
            check_mixture(bad)
    for bad in (True, "3"):
        with pytest.raises(TypeError, match="number or None"):
            check_mixture(bad)
    with pytest.raises(ValueError, match="positive, finite"):
        OnlineRecognizer(HPRNNPB(HPConfig(n_dorsal=4, n_ventral=4), seed=0), mixture=-2.0)


def _rows(n: int = 12) -> list[np.ndarray]:
    t = np.arange(n)
    return [np.array([0.5 + 0.2 * np.cos(0.5 * i), 0.5 + 0.2 * np.sin(0.5 * i), 0, 0]) for i in t]


def test_hidden_prediction_is_the_posterior_mean_of_the_bank() -> None:
    model = HPRNNPB(HPConfig(n_dorsal=6, n_ventral=6), seed=3)
    plain, mixed = OnlineRecognizer(model), OnlineRecognizer(model, mixture=4.0)
    decay = 1.0 - 1.0 / 400.0
    for i, row in enumerate(_rows()):
        a, b = plain.step(row), mixed.step(row)
        np.testing.assert_array_equal(a.next, b.next)  # seen: the working row's, either way
        # the weights' step count is the scores' forgetting sum (the first step is unscored)
        assert mixed._n_eff == pytest.approx((1 - decay**i) / (1 - decay))
    for _ in range(3):
        a, b = plain.step(None), mixed.step(None)
        np.testing.assert_allclose(a.next, plain._y[0])
        w = bank_weights(mixed._score, mixed._n_eff, 4.0)
        np.testing.assert_allclose(b.next, w @ mixed._y, rtol=1e-12)
        assert not np.allclose(b.next, mixed._y[0])  # the bank disagrees on this random model
        assert w.argmax() == mixed._score.argmin()
    # the estimate of a hidden step is the prediction made for it
    np.testing.assert_array_equal(mixed.step(None).estimate, b.next)


def test_set_recognition_writes_the_choice_and_the_wrapper_takes_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import gymnasium as gym

    import nao_observe_env  # noqa: F401  (registers the ids)
    from nao_observe_env.cli.main import main
    from nao_observe_env.training.pretrain import RECIPES, pretrain, set_recognition
    from nao_observe_env.wrappers.forward_model import ForwardModelObservation

    torch.set_num_threads(1)
    out = tmp_path / "forward_smooth.pt"
    settings = {"vision": "analytic", "timing": "smooth"}
    config = RECIPES["smooth"][0].replace(epochs=5)
    pretrain(
        "NaoObserve-v0",
        settings,
        out=out,
        per_class=1,
        loops=1,
        config=config,
        network={"n_dorsal": 4, "n_ventral": 4},
        progress=False,
        command="test",
    )
    digest = out.read_bytes()
    pristine = tmp_path / "pristine.pt"
    pristine.write_bytes(digest)
    assert main(["set-recognition", str(out), "--mixture", "7.5"]) == 0
    assert "recognition {'mixture': 7.5}" in capsys.readouterr().out
    checkpoint = load(out)
    assert checkpoint.metadata["recognition"] == {"mixture": 7.5}
    assert checkpoint.metadata["recognition_command"].startswith("nao-observe set-recognition")
    rec = OnlineRecognizer.from_checkpoint(checkpoint)
    assert rec.mixture == 7.5 and "mixture=7.5" in repr(rec)
    assert OnlineRecognizer.from_checkpoint(checkpoint, mixture=None).mixture is None
    env = ForwardModelObservation(gym.make("NaoObserve-v0", **settings), model=out)
    assert env.recognizer.mixture == 7.5
    env.close()
    env = ForwardModelObservation(gym.make("NaoObserve-v0", **settings), model=out, mixture=2.0)
    assert env.recognizer.mixture == 2.0
    env.close()
    # a bad value is refused before anything is written; "none" turns it off
    assert main(["set-recognition", str(out), "--mixture", "-1"]) == 2
    assert "must be a finite number > 0, got '-1'" in capsys.readouterr().err
    assert load(out).metadata["recognition"] == {"mixture": 7.5}
    assert main(["set-recognition", str(out), "--mixture", "none"]) == 0
    assert load(out).metadata["recognition"] == {"mixture": None}
    assert out.read_bytes() != digest
    # --hold is recorded beside it, and each setting not given stays as recorded
    assert main(["set-recognition", str(out), "--mixture", "3"]) == 0
    assert main(["set-recognition", str(out), "--hold", "1"]) == 0
    assert "recognition {'mixture': 3.0, 'hold': 1.0}" in capsys.readouterr().out
    assert load(out).metadata["recognition"] == {"mixture": 3.0, "hold": 1.0}
    assert OnlineRecognizer.from_checkpoint(load(out)).hold == 1.0
    assert main(["set-recognition", str(out), "--hold", "none"]) == 0
    assert load(out).metadata["recognition"] == {"mixture": 3.0, "hold": None}
    # the EKF's settings too
    args = ["--ekf-noise", "0.02", "--ekf-drift", "0"]
    assert main(["set-recognition", str(out), *args]) == 0
    recorded = {"mixture": 3.0, "hold": None, "ekf_noise": 0.02, "ekf_drift": 0.0}
    assert load(out).metadata["recognition"] == recorded
    rec = OnlineRecognizer.from_checkpoint(load(out))
    assert (rec.ekf_noise, rec.ekf_drift, rec.mixture) == (0.02, 0.0, 3.0)
    for bad in (["--ekf-noise", "0"], ["--ekf-drift", "-0.1"], ["--ekf-noise", "nan"]):
        assert main(["set-recognition", str(out), *bad]) == 2
        assert "must be a finite number" in capsys.readouterr().err
    assert load(out).metadata["recognition"] == recorded
    assert main(["set-recognition", str(out), "--ekf-noise", "0.01", "--ekf-drift", "0.002"]) == 0
    before = out.read_bytes()
    assert main(["set-recognition", str(out)]) == 2
    assert "needs at least one of --mixture, --hold, --ekf-noise" in capsys.readouterr().err
    assert main(["set-recognition", str(out), "--hold", "0"]) == 2
    with pytest.raises(ValueError, match="at least one setting"):
        set_recognition(out)
    assert out.read_bytes() == before
    # a checkpoint pretrain did not make is refused, and left as it was
    other = tmp_path / "other.pt"
    save(other, checkpoint.model, checkpoint.fit_result, metadata={"kind": "something"})
    before = other.read_bytes()
    assert main(["set-recognition", str(other), "--mixture", "3"]) != 0
    assert "was not made by nao-observe pretrain" in capsys.readouterr().err
    assert other.read_bytes() == before
    # every command that set the recognition is kept, oldest first (the refused ones not),
    # and they make the recorded settings again from the pretrained file
    history = load(out).metadata["recognition_commands"]
    assert len(history) == 7 and history[-1] == load(out).metadata["recognition_command"]
    assert all(c.startswith("nao-observe set-recognition ") for c in history)
    for command in history:
        words = shlex.split(command)[1:]
        assert main([w if w != str(out) else str(pristine) for w in words]) == 0
    assert load(pristine).metadata["recognition"] == load(out).metadata["recognition"]
    # a command that a version without the history recorded joins it; a history that is not
    # a list of commands starts again from the last command
    checkpoint = load(out)
    older = "nao-observe set-recognition forward_smooth.pt --mixture 2"
    meta = {**checkpoint.metadata, "recognition_command": older}
    save(out, checkpoint.model, checkpoint.fit_result, metadata=meta)
    assert main(["set-recognition", str(out), "--hold", "1"]) == 0
    now = load(out).metadata
    assert now["recognition_commands"] == [*history, older, now["recognition_command"]]
    meta = {**now, "recognition_commands": "not a list"}
    save(out, checkpoint.model, checkpoint.fit_result, metadata=meta)
    assert main(["set-recognition", str(out), "--hold", "3"]) == 0
    latest = load(out).metadata
    assert latest["recognition_commands"] == [
        now["recognition_command"],
        latest["recognition_command"],
    ]
