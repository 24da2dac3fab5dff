"""Train a tracking-head policy with Stable-Baselines3 (``nao-observe train-tracker``).

Read top to bottom: the configuration (the rl-zoo3 YAML of the variant plus the command's
options), the set-up (vectorised envs, callbacks, the model or the checkpoint to resume),
the training, the saving. The hyperparameters live in ``nao_observe_env/hyperparams/`` in
rl-zoo3's format, so ``python -m rl_zoo3.train --conf-file ...`` trains with the same ones.

A run folder (``--out``) holds ``checkpoints/`` (policy, optimizer, timestep count; SAC's
replay buffer too), ``best_model.zip`` and ``evaluations.npz`` from the evaluation callback,
``final_model.zip``, ``run.json`` (command, hyperparameters, minutes) and, when TensorBoard
is installed, ``tb/``. ``--resume`` continues an interrupted run from its last checkpoint.
SB3 zips are pickles: load them only from trusted sources.
"""

from __future__ import annotations

import json
import re
import shlex
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hpcommon.checks import check_choice, check_int
from hpcommon.files import atomic_write_bytes
from nao_observe_env.policies.tracking import ENV_ID
from nao_observe_env.wrappers.pretrained import MODELS_DIR

__all__ = ["HYPERPARAMS_DIR", "TrainConfig", "hyperparams", "train_tracker"]

HYPERPARAMS_DIR = Path(__file__).resolve().parents[1] / "hyperparams"
ALGOS: tuple[str, ...] = ("ppo", "sac")
#: Episodes of the evaluation at the end of training (``run.json["final_evaluation"]``).
FINAL_EPISODES = 10


def hyperparams(algo: str, forward_model: bool) -> dict[str, Any]:
    """The rl-zoo3 entry for ``NaoObserveTracking-v0`` of one variant (a fresh dict)."""
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    path = HYPERPARAMS_DIR / f"{algo}{'_forward' if forward_model else ''}.yml"
    with path.open() as f:
        data = yaml.safe_load(f)
    if ENV_ID not in data:
        raise ValueError(f"{path} has no entry for {ENV_ID}")
    return dict(data[ENV_ID])


@dataclass(frozen=True)
class TrainConfig:
    """The command's options (``None``: the YAML's value)."""

    algo: str = "ppo"
    forward_model: bool = True
    timesteps: int | None = None
    seed: int = 0
    n_envs: int | None = None
    out: str = "runs/tracker"
    resume: bool = False
    eval_freq: int = 10_000
    checkpoint_freq: int = 25_000
    progress: bool = True
    ship: bool = False

    def __post_init__(self) -> None:
        check_choice("algo", self.algo, ALGOS)
        for name in ("timesteps", "n_envs"):
            if getattr(self, name) is not None:
                check_int(name, getattr(self, name), 1)
        check_int("seed", self.seed, 0)
        check_int("eval_freq", self.eval_freq, 1)
        check_int("checkpoint_freq", self.checkpoint_freq, 1)

    @property
    def name(self) -> str:
        """The policy name (``ppo``, ``ppo_forward``, ...)."""
        return self.algo + ("_forward" if self.forward_model else "")


def _env_factory(forward_model: bool, env_kwargs: dict[str, Any], seed: int):
    def make() -> Any:
        import torch

        torch.set_num_threads(1)  # workers: tiny networks, many processes
        from nao_observe_env.policies.tracking import make_tracking_env

        return make_tracking_env("ppo_forward" if forward_model else "ppo", **env_kwargs)

    return make


def _latest_checkpoint(folder: Path) -> tuple[Path, int] | None:
    found = []
    for path in folder.glob("checkpoint_*_steps.zip"):
        match = re.search(r"_(\d+)_steps\.zip$", path.name)
        if match:
            found.append((int(match.group(1)), path))
    if not found:
        return None
    steps, path = max(found)
    return path, steps


def train_tracker(config: TrainConfig, command: str | None = None) -> Path:
    """Train (or resume) one variant; returns the final model's path."""
    # -- configuration -----------------------------------------------------------------
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if config.ship:
        check_ship_target()
    hp = hyperparams(config.algo, config.forward_model)
    env_kwargs = dict(hp.pop("env_kwargs", {}))
    yaml_envs, yaml_steps = hp.pop("n_envs", 1), hp.pop("n_timesteps")
    n_envs = int(yaml_envs if config.n_envs is None else config.n_envs)
    total = int(yaml_steps if config.timesteps is None else config.timesteps)
    hp.pop("env_wrapper", None)  # the env factory applies the wrapper
    if isinstance(hp.get("policy_kwargs"), str):
        hp["policy_kwargs"] = _policy_kwargs(hp["policy_kwargs"])
    out = Path(config.out)
    checkpoints = out / "checkpoints"
    checkpoints.mkdir(parents=True, exist_ok=True)
    cls = PPO if config.algo == "ppo" else SAC

    # -- set-up ------------------------------------------------------------------------
    vec_cls = SubprocVecEnv if n_envs > 1 else DummyVecEnv
    env = make_vec_env(
        _env_factory(config.forward_model, env_kwargs, config.seed),
        n_envs=n_envs,
        seed=config.seed,
        vec_env_cls=vec_cls,
    )
    eval_env = make_vec_env(
        _env_factory(config.forward_model, env_kwargs, config.seed + 1000),
        n_envs=1,
        seed=config.seed + 1000,
    )
    tensorboard = str(out / "tb") if _has_tensorboard() else None
    callbacks = [
        EvalCallback(
            eval_env,
            best_model_save_path=str(out),
            log_path=str(out),
            eval_freq=max(1, config.eval_freq // n_envs),
            n_eval_episodes=5,
            deterministic=True,
            verbose=0,
        ),
        CheckpointCallback(
            save_freq=max(1, config.checkpoint_freq // n_envs),
            save_path=str(checkpoints),
            name_prefix="checkpoint",
            save_replay_buffer=config.algo == "sac",
        ),
    ]
    latest = _latest_checkpoint(checkpoints) if config.resume else None
    if config.resume and latest is None:
        raise ValueError(f"--resume: no checkpoint in {checkpoints} to continue from")
    reached = int(_read_json(out / "progress.json").get("timesteps", 0)) if latest else 0
    callbacks.append(_progress_callback(out / "progress.json"))
    if latest is not None:
        path, done = latest
        model = cls.load(path, env=env, device="cpu", tensorboard_log=tensorboard)
        buffer = checkpoints / f"checkpoint_replay_buffer_{done}_steps.pkl"
        if config.algo == "sac" and buffer.exists():
            model.load_replay_buffer(buffer)
    else:
        model = cls(env=env, seed=config.seed, device="cpu", tensorboard_log=tensorboard, **hp)
        done = 0

    # -- training ----------------------------------------------------------------------
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():  # the eval env is a DummyVecEnv by design
            warnings.filterwarnings("ignore", "Training and eval env are not of the same type")
            model.learn(
                total_timesteps=max(0, total - model.num_timesteps),
                callback=callbacks,
                reset_num_timesteps=latest is None,
                progress_bar=config.progress and sys.stderr.isatty(),
            )
        minutes = (time.perf_counter() - t0) / 60
        rewards, lengths = evaluate_policy(
            model,
            eval_env,
            n_eval_episodes=FINAL_EPISODES,
            deterministic=True,
            return_episode_rewards=True,
        )
    finally:
        env.close()
        eval_env.close()

    # -- saving ------------------------------------------------------------------------
    final = out / "final_model.zip"
    model.save(final)
    previous = _read_json(out / "run.json")
    record = {
        "policy": config.name,
        "env_id": ENV_ID,
        "env_kwargs": env_kwargs,
        "algo": config.algo,
        "forward_model": config.forward_model,
        "timesteps": int(model.num_timesteps),
        "n_envs": n_envs,
        "seed": config.seed,
        "hyperparams": {k: v for k, v in hyperparams(config.algo, config.forward_model).items()},
        "train_minutes": previous.get("train_minutes", 0.0) + minutes,
        "resumed_from_steps": done,
        # what the interrupted run had reached beyond its last checkpoint, trained again
        "redone_steps": max(0, reached - done),
        "final_evaluation": {
            "episodes": FINAL_EPISODES,
            "mean_reward": float(np.mean(rewards)),
            "std_reward": float(np.std(rewards)),
            "mean_length": float(np.mean(lengths)),
        },
        "command": command or " ".join(shlex.quote(a) for a in sys.argv),
    }
    evaluations = out / "evaluations.npz"
    if evaluations.exists():
        with np.load(evaluations, allow_pickle=False) as ev:
            record["learning_curve"] = {
                "timesteps": ev["timesteps"].tolist(),
                "mean_reward": ev["results"].mean(axis=1).tolist(),
            }
    text = json.dumps(record, indent=2, default=str)
    atomic_write_bytes(out / "run.json", text.encode())
    if config.ship:  # the package's copy: what load_policy() and the benchmarks use
        shipped = MODELS_DIR / f"{config.name}.zip"
        atomic_write_bytes(shipped, final.read_bytes())
        atomic_write_bytes(shipped.with_suffix(".json"), text.encode())
    return final


def _progress_callback(path: Path) -> Any:
    """An SB3 callback that records the env steps reached (``{"timesteps": n}``) at most
    every 5 s and at the end, so a resume can say how much it trained again."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Progress(BaseCallback):
        def _write(self) -> None:
            text = json.dumps({"timesteps": int(self.num_timesteps)})
            atomic_write_bytes(path, text.encode())

        def _on_step(self) -> bool:
            now = time.monotonic()
            if now - getattr(self, "_last", 0.0) >= 5.0:
                self._last = now
                self._write()
            return True

        def _on_training_end(self) -> None:
            self._write()

    return Progress()


def check_ship_target() -> None:
    """``--ship`` writes into the package's models folder, which belongs to a source checkout
    (``pyproject.toml`` and ``.git`` beside the package), never to an installed package.

    :raises ValueError: when the package is not a source checkout.
    """
    root = MODELS_DIR.parents[1]
    if not ((root / "pyproject.toml").is_file() and (root / ".git").exists()):
        raise ValueError(
            f"--ship writes into the package's models folder ({MODELS_DIR}), which only a "
            "source checkout may change; this package is installed. Load your policy with "
            "nao_observe_env.tracking.load_policy('RUN/final_model.zip') instead"
        )


def _policy_kwargs(text: str) -> dict[str, Any]:
    """``"dict(net_arch=[64, 64])"`` (rl-zoo3's string form) without ``eval``."""
    match = re.fullmatch(r"\s*dict\((.*)\)\s*", text)
    if not match:
        raise ValueError(f"policy_kwargs must read dict(...), got {text!r}")
    out: dict[str, Any] = {}
    for part in re.split(r",\s*(?=\w+=)", match.group(1)):
        if part.strip():
            key, value = part.split("=", 1)
            out[key.strip()] = yaml.safe_load(value)
    return out


def _has_tensorboard() -> bool:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        return False
    return True


def _read_json(path: Path) -> dict[str, Any]:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
