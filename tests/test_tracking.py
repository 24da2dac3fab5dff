"""Tracking policies, their envs, the training entry point and its resume."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from torch import no_grad as torch_no_grad

from nao_observe_env.envs.registration import TRACKING_LONG_MEMBERS
from nao_observe_env.geometry.family import parse_member
from nao_observe_env.policies.episodes import run_episode
from nao_observe_env.policies.tracking import (
    ENV_ID,
    FRAME_STACK,
    FRAME_STACKS,
    LEARNED,
    LONG_ENV_ID,
    POLICIES,
    PController,
    load_policy,
    make_tracking_env,
    policy_name,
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
        # the long id: the same (its family members need no allow_new_primitives)
        long = hyperparams(algo, True, env_id=LONG_ENV_ID)
        assert long.pop("env_wrapper") == "nao_observe_env.wrappers.ForwardModelObservation"
        assert long == plain == hyperparams(algo, False, env_id=LONG_ENV_ID)
    # the memory baselines: PPO's settings, with a stack or an LSTM
    ppo, stack, lstm = (hyperparams(n) for n in ("ppo", "ppo_stack", "recurrent_ppo"))
    assert stack.pop("frame_stack") == FRAME_STACK == FRAME_STACKS[ENV_ID] and stack == ppo
    # the long id: its own K (chosen on its development episodes), the rest the same
    long_stack = hyperparams("ppo_stack", env_id=LONG_ENV_ID)
    assert long_stack.pop("frame_stack") == FRAME_STACKS[LONG_ENV_ID] != FRAME_STACK
    assert long_stack == ppo
    assert lstm.pop("policy") == "MlpLstmPolicy" and lstm["batch_size"] == ppo["batch_size"]
    assert "lstm_hidden_size=64" in lstm.pop("policy_kwargs")
    changed = ("policy", "policy_kwargs")
    assert {k: v for k, v in ppo.items() if k not in changed} == lstm
    assert hyperparams("recurrent_ppo", env_id=LONG_ENV_ID) == hyperparams("recurrent_ppo")
    with pytest.raises(ValueError, match="no hyperparameters"):
        hyperparams("dqn")
    assert _policy_kwargs("dict(net_arch=[64, 64])") == {"net_arch": [64, 64]}
    with pytest.raises(ValueError, match="dict"):
        _policy_kwargs("[64]")


def _short_run(out: Path, **settings: Any) -> dict[str, Any]:
    """TrainConfig fields of a short, single-env PPO run into ``out``."""
    return dict(algo="ppo", n_envs=1, out=str(out), progress=False, **settings)


def test_train_tracker_writes_checkpoints_and_resumes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "run"
    scratch = tmp_path / "tmp"  # the system temporary folder, for the run
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    base = _short_run(out, forward_model=False, eval_freq=256, checkpoint_freq=256)
    train_tracker(TrainConfig(**base, timesteps=256), command="test")
    assert not list(scratch.glob("SB3-*")), "learn left an empty SB3 log folder behind"
    record = json.loads((out / "run.json").read_text())
    assert record["timesteps"] >= 256 and record["command"] == "test"
    curve = record["learning_curve"]  # tracking metrics on the development episodes
    assert curve["timesteps"] == list(range(256, record["timesteps"] + 1, 256))
    assert len(curve["hidden_deg"]) == len(curve["timesteps"]) == len(curve["mean_reward"])
    assert (out / "best_model.zip").exists()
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
    # kept across the resume, and the points past the checkpoint not repeated
    assert again["learning_curve"]["timesteps"] == list(range(256, again["timesteps"] + 1, 256))
    with pytest.raises(ValueError, match="no checkpoint"):
        train_tracker(TrainConfig(**{**base, "out": str(tmp_path / "empty")}, resume=True))


def test_every_shipped_policy_fits_the_env_made_for_it() -> None:
    """Each shipped zip, on each id, takes the observation make_tracking_env gives it and
    records how it was made (stack size included)."""
    from nao_observe_env.policies.tracking import TRACKING_IDS, policy_metadata

    shipped = [(n, i) for i in TRACKING_IDS for n in LEARNED if policy_path(n, i).exists()]
    assert ("recurrent_ppo", LONG_ENV_ID) in shipped and ("ppo_stack", LONG_ENV_ID) in shipped
    for name, env_id in shipped:
        record = policy_metadata(name, env_id)
        assert record["policy"] == name and record.get("env_id", "NaoObserveTracking-v0") == env_id
        env = make_tracking_env(name, env_id)
        policy = load_policy(name, env_id)
        assert policy.observation_space.shape == env.observation_space.shape, (name, env_id)
        obs, _ = env.reset(seed=0)
        action, _ = policy.predict(obs, deterministic=True)
        assert env.action_space.contains(np.asarray(action, dtype=np.float32))
        env.close()


def test_a_forward_policy_runs_with_the_model_it_was_trained_with(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The shipped ``*_forward`` records name their forward model and its weights; the env
    made for them uses that file, and a changed file is refused."""
    import nao_observe_env.policies.tracking as tracking
    from hprnnpb import load, save
    from hprnnpb.io.checkpoint import weights_digest
    from nao_observe_env.policies.tracking import forward_model_for, policy_metadata

    for env_id in tracking.TRACKING_IDS:
        record = policy_metadata("ppo_forward", env_id)
        path = forward_model_for("ppo_forward", env_id)
        assert path is not None and path.name == record["forward_model_file"]
        assert weights_digest(load(path).model) == record["forward_model_weights"]
        env = make_tracking_env("ppo_forward", env_id)
        assert weights_digest(env.model) == record["forward_model_weights"]  # type: ignore[attr-defined]
        env.close()
    assert forward_model_for("ppo") is None and forward_model_for("recurrent_ppo") is None
    # a training run's record, not the shipped policy's, names the model of that run's seed
    family = tracking.MODELS_DIR / "forward_family_tracking.pt"
    run = {
        "forward_model_file": family.name,
        "forward_model_weights": weights_digest(load(family).model),
    }
    assert forward_model_for("ppo_forward", tracking.ENV_ID, run) == family
    with pytest.raises(ValueError, match="the 'ppo_forward' run was trained with other weights"):
        forward_model_for(
            "ppo_forward", tracking.ENV_ID, {**run, "forward_model_weights": "0" * 64}
        )
    assert forward_model_for("ppo_forward", tracking.ENV_ID, {}) is None
    # the same file name holding other weights (a models folder with the record copied)
    env_id = tracking.ENV_ID
    record = policy_metadata("ppo_forward", env_id)
    path = forward_model_for("ppo_forward", env_id)
    (tmp_path / "ppo_forward.json").write_text(json.dumps(record))
    changed = tmp_path / record["forward_model_file"]
    checkpoint = load(path)
    with torch_no_grad():
        next(checkpoint.model.parameters()).add_(1e-3)
    save(changed, checkpoint.model, checkpoint.fit_result, metadata=checkpoint.metadata)
    monkeypatch.setattr(tracking, "MODELS_DIR", tmp_path)
    with pytest.raises(ValueError, match="other weights"):
        forward_model_for("ppo_forward", env_id)
    changed.unlink()
    with pytest.raises(ValueError, match="not in"):
        forward_model_for("ppo_forward", env_id)
    with pytest.raises(ValueError, match="forward_model is for"):
        make_tracking_env("ppo", forward_model=path)


def test_policy_names_ids_and_their_envs() -> None:
    assert policy_name("ppo", False, 8) == "ppo_stack"
    assert policy_name("recurrent_ppo", False) == "recurrent_ppo"
    with pytest.raises(ValueError, match="no policy of"):
        policy_name("recurrent_ppo", True)
    with pytest.raises(ValueError, match="no policy of"):
        policy_name("sac", False, 4)
    with pytest.raises(ValueError, match="env_id must be one of"):
        make_tracking_env("ppo", "NaoObserve-v0")
    with pytest.raises(ValueError, match="frame_stack is for ppo_stack"):
        make_tracking_env("ppo", frame_stack=4)
    assert policy_path("ppo", LONG_ENV_ID).parent.name == LONG_ENV_ID
    assert policy_path("ppo").parent == policy_path("ppo", LONG_ENV_ID).parent.parent
    env = make_tracking_env("ppo_stack", frame_stack=3)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (3 * 8,)
    np.testing.assert_array_equal(obs[:16], 0.0)  # zero-padded, the newest last
    first = obs[16:]
    obs, *_ = env.step(np.zeros(2, dtype=np.float32))
    np.testing.assert_array_equal(obs[8:16], first)
    env.close()
    # the long id: held-out family members, 2-4 s windows, served by the family model
    env = make_tracking_env("p_forward", LONG_ENV_ID)
    settings = env.unwrapped.settings
    assert settings.primitives == TRACKING_LONG_MEMBERS and len(set(settings.primitives)) == 100
    assert all(parse_member(p) == ("mixed", 2000 + i) for i, p in enumerate(settings.primitives))
    assert settings.occlusion == "per_loop_long"
    assert env.get_wrapper_attr("model_metadata")["env"]["family"] == "mixed"
    env.close()


def test_a_forward_policy_runs_with_the_recognition_it_was_trained_with(tmp_path: Path) -> None:
    """A ``*_forward`` record names the recogniser settings it was trained with (a record
    from before they were recorded: the defaults, which is what it saw); the env made for
    the policy uses them, whatever the checkpoint now chooses for new users."""
    import nao_observe_env.policies.tracking as tracking
    from hprnnpb import load, save
    from hprnnpb.inference.posterior import recognition_of
    from nao_observe_env.policies.tracking import forward_recognition_for
    from nao_observe_env.training.train_tracker import _forward_record

    env_id = tracking.ENV_ID
    assert forward_recognition_for("p_forward") is None and forward_recognition_for("ppo") is None
    assert forward_recognition_for("ppo_forward", env_id, {}) is None
    old = {"forward_model_file": "forward_tracking.pt"}
    defaults = {"mixture": None, "hold": None, "ekf_noise": 0.01, "ekf_drift": 0.002}
    assert forward_recognition_for("ppo_forward", env_id, old) == defaults
    new = {**old, "forward_model_recognition": {"mixture": 4.0}}
    # a setting added after the record was written: what the policy saw, the default
    assert forward_recognition_for("ppo_forward", env_id, new) == {**defaults, "mixture": 4.0}
    for env_id in tracking.TRACKING_IDS:
        want = forward_recognition_for("ppo_forward", env_id)
        assert want is not None
        env = make_tracking_env("ppo_forward", env_id)
        assert env.get_wrapper_attr("recognizer").mixture == want["mixture"]
        env.close()
    env = make_tracking_env("sac_forward", env_id, recognition={"mixture": 2.0})
    assert env.get_wrapper_attr("recognizer").mixture == 2.0
    env.close()
    with pytest.raises(ValueError, match=r"recognition is for the \*_forward policies"):
        make_tracking_env("ppo", recognition={})
    # what a new run records: every setting the wrapper takes from its checkpoint
    checkpoint = load(tracking.MODELS_DIR / "forward_tracking.pt")
    meta = {**checkpoint.metadata, "recognition": {"mixture": 6.0}}
    path = tmp_path / "forward_tracking.pt"
    save(path, checkpoint.model, checkpoint.fit_result, metadata=meta)
    record = _forward_record([path])
    assert record["forward_model_recognition"] == {**defaults, "mixture": 6.0}
    assert _forward_record([tracking.MODELS_DIR / "forward_tracking.pt"])[
        "forward_model_recognition"
    ] == recognition_of(checkpoint.metadata, complete=True)


def test_a_resumed_forward_run_keeps_the_forward_model_it_started_with(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A ``*_forward`` run writes its forward model (file, weights, recognition) when it
    starts; a resume builds its envs with that record, not with the defaults of the day,
    and refuses a file that now holds other weights."""
    import nao_observe_env.training.train_tracker as tt
    from hprnnpb import read_metadata
    from hprnnpb.inference.posterior import recognition_of

    out = tmp_path / "fwd"
    base = _short_run(out, forward_model=True, eval_freq=10**6, checkpoint_freq=128)
    train_tracker(TrainConfig(**base, timesteps=128), command="test")
    start = json.loads((out / tt.FORWARD_RECORD).read_text())
    record = json.loads((out / "run.json").read_text())
    assert {key: record[key] for key in start} == start
    meta = read_metadata(tt.MODELS_DIR / start["forward_model_file"])
    assert start["forward_model_recognition"] == recognition_of(meta, complete=True)
    # the run started with other recognition settings than the checkpoint's of today
    changed = {**start, "forward_model_recognition": {"mixture": 4.0}}
    (out / tt.FORWARD_RECORD).write_text(json.dumps(changed))
    seen: list[Any] = []

    def spy(*args: Any, **kwargs: Any) -> Any:
        seen.append(kwargs.get("recognition"))
        return make_tracking_env(*args, **kwargs)

    monkeypatch.setattr(tt, "make_tracking_env", spy)
    train_tracker(TrainConfig(**base, timesteps=256, resume=True), command="test")
    # its envs get what the run started with, and the default of a setting added since
    defaults = {"mixture": None, "hold": None, "ekf_noise": 0.01, "ekf_drift": 0.002}
    assert seen and all(r == {**defaults, "mixture": 4.0} for r in seen)
    again = json.loads((out / "run.json").read_text())
    assert again["forward_model_recognition"] == {"mixture": 4.0}
    assert again["resumed_from_steps"] >= 128
    (out / tt.FORWARD_RECORD).write_text(json.dumps({**start, "forward_model_weights": "0" * 64}))
    with pytest.raises(ValueError, match="trained with other weights"):
        train_tracker(TrainConfig(**base, timesteps=384, resume=True), command="test")


def test_a_forward_run_with_an_ensemble_records_and_checks_every_member(
    tmp_path: Path,
) -> None:
    """``forward_ensemble``: the run trains through the default's shipped ensemble, records
    each member's file and weights, and its envs, resumed or rebuilt from the record, run
    that ensemble; a member that changed is refused, naming the option to retrain with."""
    import nao_observe_env.training.train_tracker as tt
    from hprnnpb.inference.ensemble import EnsembleRecognizer
    from nao_observe_env.policies.tracking import LONG_ENV_ID, forward_model_for
    from nao_observe_env.wrappers.pretrained import model_weights, shipped_ensemble

    out = tmp_path / "ens"
    base = _short_run(
        out,
        forward_model=True,
        forward_ensemble=True,
        env_id=LONG_ENV_ID,
        eval_freq=10**6,
        checkpoint_freq=128,
    )
    train_tracker(TrainConfig(**base, timesteps=128), command="test")
    record = json.loads((out / "run.json").read_text())
    files = shipped_ensemble()
    assert record["forward_model_file"] == files[0].name
    assert record["forward_model_ensemble"] == [
        {"file": f"ensemble/{p.name}", "weights": model_weights(p)} for p in files[1:]
    ]
    assert forward_model_for("ppo_forward", LONG_ENV_ID, record) == files
    env = make_tracking_env("ppo_forward", LONG_ENV_ID, forward_model=files, recognition={})
    recognizer = env.get_wrapper_attr("recognizer")
    assert isinstance(recognizer, EnsembleRecognizer) and len(recognizer.members) == 3
    env.close()
    train_tracker(TrainConfig(**base, timesteps=256, resume=True), command="test")
    assert (
        json.loads((out / "run.json").read_text())["forward_model_ensemble"]
        == (record["forward_model_ensemble"])
    )
    member = {**record["forward_model_ensemble"][1], "weights": "0" * 64}
    changed = {**record, "forward_model_ensemble": [record["forward_model_ensemble"][0], member]}
    with pytest.raises(ValueError, match=r"other weights .* --forward-ensemble --env-id"):
        forward_model_for("ppo_forward", LONG_ENV_ID, changed)
    gone = {**record, "forward_model_ensemble": [{"file": "ensemble/gone.pt", "weights": "x"}]}
    with pytest.raises(ValueError, match=r"ensemble/gone\.pt, which is not in"):
        forward_model_for("ppo_forward", LONG_ENV_ID, gone)
    with pytest.raises(ValueError, match="forward_ensemble is for the"):
        TrainConfig(algo="ppo", forward_model=False, forward_ensemble=True)
    short = _short_run(tmp_path / "short", forward_model=True, forward_ensemble=True)
    with pytest.raises(ValueError, match=r"forward_tracking\.pt has no shipped ensemble"):
        train_tracker(TrainConfig(**short, timesteps=128), command="test")
    assert not (tmp_path / "short" / tt.FORWARD_RECORD).exists()  # refused before it started


def test_a_recurrent_policy_keeps_its_state_through_an_episode(tmp_path: Path) -> None:
    """run_episode hands the LSTM state back each step: the same episode with the state
    reset every step acts differently."""
    out = tmp_path / "lstm"
    config = TrainConfig(
        algo="recurrent_ppo",
        forward_model=False,
        n_envs=1,
        timesteps=128,
        out=str(out),
        progress=False,
        eval_freq=10**6,
    )
    policy = load_policy(train_tracker(config, command="test"))
    assert type(policy).__name__ == "RecurrentPPO"
    record = json.loads((out / "run.json").read_text())
    assert record["policy"] == "recurrent_ppo" and record["algo"] == "recurrent_ppo"
    env = make_tracking_env("recurrent_ppo")
    kept = run_episode(policy, env, 5)

    class Forgetful:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return policy.predict(obs, state=None, episode_start=[True], deterministic=True)

    forgot = run_episode(Forgetful(), env, 5)
    env.close()
    assert kept["gaze"].shape == forgot["gaze"].shape
    assert not np.allclose(kept["gaze"], forgot["gaze"])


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
