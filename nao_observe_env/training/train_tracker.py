"""Train a tracking-head policy with Stable-Baselines3 (``nao-observe train-tracker``).

Read top to bottom: the configuration (the rl-zoo3 YAML of the variant plus the command's
options), the set-up (vectorised envs, callbacks, the model or the checkpoint to resume),
the training, the saving. The hyperparameters live in ``nao_observe_env/hyperparams/`` in
rl-zoo3's format, so ``python -m rl_zoo3.train --conf-file ...`` trains with the same ones.

Variants (:data:`~nao_observe_env.policies.tracking.LEARNED`): ``--algo ppo|sac`` with or
without the forward model, ``--algo recurrent_ppo`` (sb3-contrib's LSTM PPO) and
``--algo ppo --frame-stack K`` (``ppo_stack``), on either tracking id (``--env-id``).

A run folder (``--out``) holds ``checkpoints/`` (policy, optimizer, timestep count; SAC's
replay buffer too), ``best_model.zip`` (best evaluation reward), ``learning_curve.json``
(every ``eval_freq`` env steps: reward and tracking metrics on the same
:data:`EVAL_EPISODES` development episodes, seeds from :data:`EVAL_SEED`),
``final_model.zip``, ``run.json`` (command, hyperparameters, minutes, learning curve) and,
when TensorBoard is installed, ``tb/``; a ``*_forward`` run also ``forward_model.json``,
written when it starts (the forward model's file, weights digest and recognition settings).
``--resume`` continues an interrupted run from its last checkpoint, with the forward model
it started with. SB3 zips are pickles: load them only from trusted sources.
"""

from __future__ import annotations

import json
import re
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
from hpcommon.options import command_line
from nao_observe_env.policies.episodes import metrics, run_episode
from nao_observe_env.policies.tracking import (
    ENV_ID,
    TRACKING_IDS,
    forward_model_for,
    make_tracking_env,
    policy_name,
    policy_path,
    uses_forward_model,
)
from nao_observe_env.wrappers.pretrained import MODELS_DIR

__all__ = [
    "ALGOS",
    "EVAL_EPISODES",
    "EVAL_SEED",
    "HYPERPARAMS_DIR",
    "TrainConfig",
    "hyperparams",
    "train_tracker",
]

HYPERPARAMS_DIR = Path(__file__).resolve().parents[1] / "hyperparams"
ALGOS: tuple[str, ...] = ("ppo", "sac", "recurrent_ppo")
#: Episodes of the evaluation at the end of training (``run.json["final_evaluation"]``).
FINAL_EPISODES = 10
#: The learning curve's development episodes: seeds ``EVAL_SEED + i``, i < ``EVAL_EPISODES``,
#: the same at every evaluation and for every run (never the benchmark's, from 30000).
EVAL_SEED, EVAL_EPISODES = 20_000, 5


def hyperparams(name: str, forward_model: bool | None = None, env_id: str = ENV_ID) -> dict:
    """The rl-zoo3 entry for ``env_id`` of one policy (a fresh dict).

    :param name: a learned policy's name (``ppo_stack``, ``recurrent_ppo``, ...), or an
        algorithm with ``forward_model`` given (``hyperparams("ppo", True)`` is
        ``ppo_forward``'s).
    """
    if forward_model is not None:
        check_choice("algo", name, ALGOS)
        name = policy_name(name, forward_model)
    path = HYPERPARAMS_DIR / f"{name}.yml"
    if not path.is_file():
        raise ValueError(f"no hyperparameters for {name!r} ({path})")
    with path.open() as f:
        data = yaml.safe_load(f)
    if env_id not in data:
        raise ValueError(f"{path} has no entry for {env_id}")
    return dict(data[env_id])


@dataclass(frozen=True)
class TrainConfig:
    """The command's options (``None``: the YAML's value)."""

    algo: str = "ppo"
    forward_model: bool = True
    #: with the forward model: the default's shipped ensemble instead of the default alone
    #: (:func:`~nao_observe_env.wrappers.pretrained.shipped_ensemble`)
    forward_ensemble: bool = False
    env_id: str = ENV_ID
    #: K observations for ``ppo_stack`` (``None``: no stacking; the YAML's K is
    #: ``frame_stack`` of ``ppo_stack.yml``, which ``--frame-stack`` overrides).
    frame_stack: int | None = None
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
        check_choice("env_id", self.env_id, TRACKING_IDS)
        if self.frame_stack is not None:
            check_int("frame_stack", self.frame_stack, 2)
        policy = policy_name(self.algo, self.forward_model, self.frame_stack)  # a known variant
        if self.forward_ensemble and not uses_forward_model(policy):
            raise ValueError(f"forward_ensemble is for the *_forward policies, not {policy!r}")
        for name in ("timesteps", "n_envs"):
            if getattr(self, name) is not None:
                check_int(name, getattr(self, name), 1)
        check_int("seed", self.seed, 0)
        check_int("eval_freq", self.eval_freq, 1)
        check_int("checkpoint_freq", self.checkpoint_freq, 1)

    @property
    def name(self) -> str:
        """The policy name (``ppo``, ``ppo_forward``, ``ppo_stack``, ...)."""
        return policy_name(self.algo, self.forward_model, self.frame_stack)


def _env_factory(
    name: str,
    env_id: str,
    frame_stack: int | None,
    env_kwargs: dict[str, Any],
    forward_model: Path | list[Path] | None = None,
    recognition: dict[str, Any] | None = None,
):
    def make() -> Any:
        import torch

        torch.set_num_threads(1)  # workers: tiny networks, many processes
        extra: dict[str, Any] = {}
        if forward_model is not None:  # the run's forward model and recognition settings
            extra = {"forward_model": forward_model, "recognition": recognition}
        return make_tracking_env(name, env_id, frame_stack=frame_stack, **extra, **env_kwargs)

    return make


def _forward_record(paths: list[Path]) -> dict[str, Any]:
    """What a run records of its forward model (one file, or an ensemble's, the first one
    first): see :func:`~nao_observe_env.policies.tracking.forward_model_for`."""
    from hprnnpb.inference.posterior import recognition_of
    from hprnnpb.io.checkpoint import load, weights_digest
    from nao_observe_env.wrappers.pretrained import MODELS_DIR, model_weights

    checkpoint = load(paths[0])
    record: dict[str, Any] = {
        "forward_model_file": paths[0].name,
        "forward_model_weights": weights_digest(checkpoint.model),
        # the recogniser settings the wrapper takes from the checkpoint, all of them
        "forward_model_recognition": recognition_of(checkpoint.metadata, complete=True),
    }
    if len(paths) > 1:
        record["forward_model_ensemble"] = [
            {"file": path.relative_to(MODELS_DIR).as_posix(), "weights": model_weights(path)}
            for path in paths[1:]
        ]
    return record


def _forward_model_file(env_id: str, env_kwargs: dict[str, Any]) -> Path:
    """The forward model a fresh ``*_forward`` run trains with: the wrapper's default for the
    env (recorded in the run's record with its weights digest, so the shipped policy runs
    with the same network however the defaults change)."""
    from nao_observe_env.training.pretrain import env_settings
    from nao_observe_env.wrappers.pretrained import find_forward_model

    settings = env_settings(env_id, {"vision": "analytic", **env_kwargs})
    return find_forward_model(settings)


#: A ``*_forward`` run's forward model, written into its folder when it starts.
FORWARD_RECORD = "forward_model.json"


def _run_forward_model(
    name: str, env_id: str, env_kwargs: dict[str, Any], out: Path, resume: bool, ensemble: bool
) -> tuple[Path | list[Path] | None, dict[str, Any]]:
    """The forward model a run trains with and its record (``None, {}`` for a policy
    without one). A fresh run takes the wrapper's default (with ``ensemble``, its shipped
    ensemble, :func:`~nao_observe_env.wrappers.pretrained.shipped_ensemble`) and writes the
    file, weights digest and recognition settings to ``out/forward_model.json``; a resumed run
    reads them back, so it continues with what it started with however the defaults changed
    meanwhile (checked: each file must still hold the same weights). A run started before the
    file existed gets today's default.

    :raises ValueError: when a recorded file is missing or holds other weights, or the
        default has no shipped ensemble.
    """
    if not uses_forward_model(name):
        return None, {}
    path = out / FORWARD_RECORD
    if resume and path.is_file():
        record = _read_json(path)
        found = forward_model_for(name, env_id, record)  # the same files, the same weights
        if found is not None:
            return found, record
    model = _forward_model_file(env_id, env_kwargs)
    if ensemble:
        from nao_observe_env.wrappers.pretrained import shipped_ensemble

        files = shipped_ensemble(model.name)
    else:
        files = [model]
    record = _forward_record(files)
    atomic_write_bytes(path, json.dumps(record, indent=2).encode())
    return files, record  # one file is a one-item list: the wrapper's single model


def _quiet_logger(verbose: int) -> Any:
    """SB3's logger without a log folder: stdout where ``verbose`` asks for it, else nothing.

    Left to itself, ``learn`` without TensorBoard configures a logger whose folder is a fresh
    ``SB3-<date>`` directory under the system's temporary folder, made on every call and left
    there empty; the run folder already holds what the run records.
    """
    from stable_baselines3.common.logger import HumanOutputFormat, Logger

    return Logger(folder=None, output_formats=[HumanOutputFormat(sys.stdout)] if verbose else [])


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
    from sb3_contrib import RecurrentPPO
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import CheckpointCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if config.ship:
        check_ship_target()
    name = config.name
    hp = hyperparams(name, env_id=config.env_id)
    yaml_stack = hp.pop("frame_stack", None)
    stack = config.frame_stack or (int(yaml_stack) if yaml_stack else None)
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
    cls = {"ppo": PPO, "sac": SAC, "recurrent_ppo": RecurrentPPO}[config.algo]

    # -- set-up ------------------------------------------------------------------------
    vec_cls = SubprocVecEnv if n_envs > 1 else DummyVecEnv
    forward_file, forward = _run_forward_model(
        name, config.env_id, env_kwargs, out, config.resume, config.forward_ensemble
    )
    recognition = forward.get("forward_model_recognition")
    if recognition is not None:  # a setting added after the record was written: what it saw
        from nao_observe_env.wrappers.pretrained import recognition_defaults

        recognition = recognition_defaults(recognition)
    factory = _env_factory(name, config.env_id, stack, env_kwargs, forward_file, recognition)
    env = make_vec_env(factory, n_envs=n_envs, seed=config.seed, vec_env_cls=vec_cls)
    eval_env = make_vec_env(factory, n_envs=1, seed=config.seed + 1000)
    tensorboard = str(out / "tb") if _has_tensorboard() else None
    curve_env = factory()
    callbacks = [
        _curve_callback(out, curve_env, max(1, config.eval_freq // n_envs)),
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
    if tensorboard is None:
        model.set_logger(_quiet_logger(model.verbose))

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
        curve_env.close()

    # -- saving ------------------------------------------------------------------------
    final = out / "final_model.zip"
    model.save(final)
    previous = _read_json(out / "run.json")
    record = {
        "policy": name,
        "env_id": config.env_id,
        "env_kwargs": env_kwargs,
        "algo": config.algo,
        "forward_model": config.forward_model,
        **forward,
        "frame_stack": stack,
        "timesteps": int(model.num_timesteps),
        "n_envs": n_envs,
        "seed": config.seed,
        "hyperparams": hyperparams(name, env_id=config.env_id),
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
        "command": command or command_line(),
    }
    curve = _read_json(out / "learning_curve.json")
    if curve:
        record["learning_curve"] = curve
    text = json.dumps(record, indent=2, default=str)
    atomic_write_bytes(out / "run.json", text.encode())
    if config.ship:  # the package's copy: what load_policy() and the benchmarks use
        ship_run(out)
    return final


def ship_run(run: str | Path) -> Path:
    """Copy a finished run's ``final_model.zip`` and ``run.json`` into the package's models
    folder, where :func:`~nao_observe_env.policies.tracking.load_policy` finds them (the
    policy name and id come from the run's record); returns the shipped zip's path.

    :raises ValueError: outside a source checkout, or for a run folder without a finished
        run.
    """
    check_ship_target()
    run = Path(run)
    record = _read_json(run / "run.json")
    final = run / "final_model.zip"
    if not record.get("policy") or not final.is_file():
        raise ValueError(f"{run}: no finished run (final_model.zip and run.json) to ship")
    shipped = policy_path(record["policy"], record.get("env_id", ENV_ID))
    shipped.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(shipped, final.read_bytes())
    atomic_write_bytes(shipped.with_suffix(".json"), (run / "run.json").read_bytes())
    return shipped


#: The tracking metrics in the learning curve (besides ``mean_reward``).
CURVE_METRICS: tuple[str, ...] = ("visible_px", "hidden_deg", "anticipation")


def _curve_callback(out: Path, env: Any, every: int) -> Any:
    """An SB3 callback that, every ``every`` calls (``eval_freq`` env steps), runs the
    policy on the :data:`EVAL_EPISODES` development episodes and appends the mean reward and
    :data:`CURVE_METRICS` to ``learning_curve.json`` (kept across a resume), saving
    ``best_model.zip`` at the best mean reward."""
    from stable_baselines3.common.callbacks import BaseCallback

    path = out / "learning_curve.json"

    class Curve(BaseCallback):
        def _on_training_start(self) -> None:
            self.curve = _read_json(path) or {k: [] for k in ("timesteps", "mean_reward")}
            for key in CURVE_METRICS:
                self.curve.setdefault(key, [])
            # a resumed run re-trains from its checkpoint: drop the points past it
            keep = sum(t <= self.num_timesteps for t in self.curve["timesteps"])
            self.curve = {k: v[:keep] for k, v in self.curve.items()}

        def _on_step(self) -> bool:
            if self.n_calls % every:
                return True
            episodes = [run_episode(self.model, env, EVAL_SEED + i) for i in range(EVAL_EPISODES)]
            reward = float(np.mean([float(ep["reward"]) for ep in episodes]))
            found = metrics(episodes)
            best = max(self.curve["mean_reward"], default=-np.inf)
            self.curve["timesteps"].append(int(self.num_timesteps))
            self.curve["mean_reward"].append(reward)
            for key in CURVE_METRICS:
                self.curve[key].append(found[key])
            atomic_write_bytes(path, json.dumps(self.curve).encode())
            if reward > best:
                self.model.save(out / "best_model.zip")
            return True

    return Curve()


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
