"""Tracking policies, their envs, the training entry point and its resume."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from nao_observe_env.policies.tracking import (
    LEARNED,
    POLICIES,
    PController,
    load_policy,
    make_tracking_env,
    policy_path,
    uses_forward_model,
)
from nao_observe_env.training.train_tracker import (
    TrainConfig,
    _policy_kwargs,
    hyperparams,
    train_tracker,
)


def test_the_p_controller_centres_a_still_ball_in_one_step() -> None:
    """Deadbeat gain: from any visible offset, one step turns the optical axis onto the ball."""
    from nao_observe_env.envs.env import NaoObserveEnv

    env = NaoObserveEnv(vision="analytic", timing="smooth", speed=0.01, noise_std=0.0)
    obs, info = env.reset(seed=0)
    before = np.hypot(*(info["ball_uv"] - 0.5))
    obs, _, _, _, info = env.step(PController("centroid").action(obs))
    after = np.hypot(*(info["ball_uv"] - 0.5))
    assert before > 0.05 and after < 0.2 * before  # parallax: the camera is off the axes
    env.close()


def test_controllers_hold_still_without_a_target() -> None:
    blind = np.zeros(8, dtype=np.float32)
    np.testing.assert_array_equal(PController("centroid").action(blind), np.zeros(2))
    assert PController("forward").predict(np.zeros((3, 24)))[0].shape == (3, 2)
    with pytest.raises(ValueError, match="source must be"):
        PController("oracle")


def test_names_envs_and_shipped_policies() -> None:
    assert set(LEARNED) < set(POLICIES)
    with pytest.raises(ValueError, match="policy must be one of"):
        load_policy("dqn")
    for name in ("p_centroid", "ppo", "p_forward", "ppo_forward"):
        env = make_tracking_env(name, vision="analytic")
        obs, _ = env.reset(seed=0)
        assert obs.shape == ((24,) if uses_forward_model(name) else (8,))
        if name in LEARNED and not policy_path(name).exists():
            env.close()
            continue
        action, _ = load_policy(name).predict(obs, deterministic=True)
        assert env.action_space.contains(np.asarray(action, dtype=np.float32))
        env.close()


def test_hyperparameter_files_follow_rl_zoo3() -> None:
    for algo in ("ppo", "sac"):
        plain, forward = hyperparams(algo, False), hyperparams(algo, True)
        assert "env_wrapper" not in plain
        assert forward.pop("env_wrapper") == "nao_observe_env.wrappers.ForwardModelObservation"
        assert plain == forward  # the same hyperparameters, only the observation differs
        assert plain["env_kwargs"] == {"vision": "analytic"} and "normalize" not in plain
    assert _policy_kwargs("dict(net_arch=[64, 64])") == {"net_arch": [64, 64]}
    with pytest.raises(ValueError, match="dict"):
        _policy_kwargs("[64]")


def test_train_tracker_writes_checkpoints_and_resumes(tmp_path: Path) -> None:
    out = tmp_path / "run"
    base = dict(
        algo="ppo",
        forward_model=False,
        n_envs=1,
        out=str(out),
        progress=False,
        eval_freq=256,
        checkpoint_freq=256,
    )
    train_tracker(TrainConfig(**base, timesteps=256), command="test")
    record = json.loads((out / "run.json").read_text())
    assert record["timesteps"] >= 256 and record["command"] == "test"
    assert (out / "final_model.zip").exists() and list((out / "checkpoints").glob("*.zip"))
    assert record["final_evaluation"]["episodes"] >= 1
    assert json.loads((out / "progress.json").read_text())["timesteps"] == record["timesteps"]
    # as if a run had got 44 steps beyond its last checkpoint when it was killed
    (out / "progress.json").write_text(json.dumps({"timesteps": record["timesteps"] + 44}))
    train_tracker(TrainConfig(**base, timesteps=512, resume=True), command="test")
    again = json.loads((out / "run.json").read_text())
    assert again["resumed_from_steps"] >= 256 and again["timesteps"] >= 512
    assert again["redone_steps"] == record["timesteps"] + 44 - again["resumed_from_steps"]
    assert again["train_minutes"] >= record["train_minutes"]
    with pytest.raises(ValueError, match="no checkpoint"):
        train_tracker(TrainConfig(**{**base, "out": str(tmp_path / "empty")}, resume=True))


@pytest.mark.slow
def test_rl_zoo3_trains_with_the_same_hyperparameters(tmp_path: Path) -> None:
    """A few hundred steps through rl-zoo3's own entry point, subprocess workers included."""
    import subprocess
    import sys

    pytest.importorskip("rl_zoo3")
    conf = Path(__file__).parents[1] / "nao_observe_env" / "hyperparams" / "ppo_forward.yml"
    cmd = [
        sys.executable,
        "-m",
        "rl_zoo3.train",
        "--algo",
        "ppo",
        "--env",
        "NaoObserveTracking-v0",
        "--gym-packages",
        "nao_observe_env",
        "--conf-file",
        str(conf),
        "-n",
        "512",
        "--vec-env",
        "subproc",
        "--log-folder",
        str(tmp_path),
        "--eval-freq",
        "-1",
        "--hyperparams",
        "n_steps:256",
        "batch_size:64",
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert list(tmp_path.rglob("NaoObserveTracking-v0.zip"))
