"""Tracking-head policies for ``NaoObserveTracking-v0`` and the envs they expect.

========================  =========================================================  ==========
name                      policy                                                     env
========================  =========================================================  ==========
``p_centroid``            proportional controller on the detected centroid (holds    plain
                          still when the ball is lost)
``p_forward``             the same controller on the forward model's next-step       wrapped
                          prediction (no learning: what the prediction alone gives)
``ppo`` / ``sac``         Stable-Baselines3 on the plain observation                 plain
``ppo_forward`` /         the same on the observation of                             wrapped
``sac_forward``           :class:`~nao_observe_env.wrappers.ForwardModelObservation`
========================  =========================================================  ==========

Three lines run any of them::

    env = make_tracking_env("ppo_forward")
    policy = load_policy("ppo_forward")
    action, _ = policy.predict(env.reset(seed=0)[0], deterministic=True)

The learned policies are SB3 zips shipped in ``nao_observe_env/models/`` (made by
``nao-observe train-tracker``; each has a ``.json`` beside it with the command, the
hyperparameters and the training time). **SB3 zips are pickles: load them only from trusted
sources** (these are made by the project's own command).
"""

from __future__ import annotations

import json
import math
import os
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hpcommon.checks import one_line
from nao_observe_env.geometry.nao_facts import BOTTOM_CAMERA
from nao_observe_env.wrappers.pretrained import MODELS_DIR

__all__ = [
    "ENV_ID",
    "LEARNED",
    "POLICIES",
    "PController",
    "load_policy",
    "make_tracking_env",
    "policy_metadata",
    "uses_forward_model",
]

ENV_ID = "NaoObserveTracking-v0"
#: Every policy name (the keys of ``tracking.json``).
POLICIES: tuple[str, ...] = ("p_centroid", "p_forward", "ppo", "ppo_forward", "sac", "sac_forward")
#: The learned ones (SB3 zips).
LEARNED: tuple[str, ...] = ("ppo", "ppo_forward", "sac", "sac_forward")
_TAN_H = math.tan(BOTTOM_CAMERA.hfov / 2)
_TAN_V = math.tan(BOTTOM_CAMERA.vfov / 2)


def _check_name(name: str) -> str:
    if not isinstance(name, str) or name not in POLICIES:
        raise ValueError(f"policy must be one of {POLICIES}, got {name!r}")
    return name


def uses_forward_model(name: str) -> bool:
    """Whether the policy ``name`` observes through the forward-model wrapper."""
    return _check_name(name) in ("p_forward", "ppo_forward", "sac_forward")


def make_tracking_env(name: str, **env_kwargs: Any) -> gym.Env:
    """The ``NaoObserveTracking-v0`` env that policy ``name`` expects (wrapped with the
    shipped forward model or not). ``env_kwargs`` go to ``gym.make``; ``vision`` defaults to
    ``"analytic"``, what the learned policies were trained on (``vision="render"``: the
    rendered camera and the OpenCV pipeline, as ``benchmarks.tracking`` evaluates them)."""
    env_kwargs.setdefault("vision", "analytic")
    env = gym.make(f"nao_observe_env:{ENV_ID}", **env_kwargs)
    if uses_forward_model(name):
        from nao_observe_env.wrappers.forward_model import ForwardModelObservation

        env = ForwardModelObservation(env)
    return env


class PController:
    """A proportional head controller with SB3's ``predict`` interface.

    The target is the ball's (u, v) in the current image: the detected centroid
    (``source="centroid"``), the forward model's next-step prediction (``source="forward"``)
    or its estimate of the present position, the fill-in while hidden (``"estimate"``). The
    gain turns the head by the whole angle to the target in one step (``gain`` = 1), clipped
    at full speed; with no target it holds still.

    :param source: ``"centroid"``, ``"forward"`` or ``"estimate"`` (the last two need the
        observation of :class:`~nao_observe_env.wrappers.ForwardModelObservation`).
    :param n_colours: k, the colour layers of the observation.
    :param dt, max_head_speed: the env's step and head speed (rad/s at action 1).
    :param gain: fraction of the angle corrected per step.
    """

    def __init__(
        self,
        source: str = "centroid",
        *,
        n_colours: int = 2,
        dt: float = 0.2,
        max_head_speed: float = 1.0,
        gain: float = 1.0,
    ) -> None:
        if source not in ("centroid", "forward", "estimate"):
            raise ValueError(f"source must be 'centroid', 'forward' or 'estimate', got {source!r}")
        self.source, self.k = source, int(n_colours)
        self.scale = 1.0 / (dt * max_head_speed)
        self.gain = float(gain)

    def _target(self, obs: np.ndarray) -> np.ndarray | None:
        k = self.k
        if self.source == "centroid":
            seen = obs[2 * k : 3 * k] > 0.5
            if not seen.any():
                return None
            layer = int(np.argmax(seen))
            return obs[2 * layer : 2 * layer + 2]
        # the wrapper's estimate, then its next-step prediction (see its table)
        start = 3 * k + 2 + (2 * k if self.source == "forward" else 0)
        pairs = obs[start : start + 2 * k].reshape(k, 2)
        if not np.abs(pairs).sum() > 0:
            return None
        return pairs[int(np.argmax(np.abs(pairs).sum(axis=1)))]

    def action(self, obs: np.ndarray) -> np.ndarray:
        """The head-velocity action for one observation."""
        target = self._target(np.asarray(obs, dtype=float))
        if target is None:
            return np.zeros(2, dtype=np.float32)
        yaw = -math.atan((target[0] - 0.5) * 2 * _TAN_H)  # ball right of centre: turn right
        pitch = math.atan((target[1] - 0.5) * 2 * _TAN_V)  # ball below centre: nose down
        return np.clip(self.gain * self.scale * np.array([yaw, pitch]), -1, 1).astype(np.float32)

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """SB3's interface: one observation (or a batch) -> (action(s), state)."""
        obs = np.asarray(observation, dtype=float)
        if obs.ndim == 2:
            return np.stack([self.action(o) for o in obs]), state
        return self.action(obs), state


def policy_path(name: str) -> Path:
    """The shipped zip of a learned policy."""
    return MODELS_DIR / f"{_check_name(name)}.zip"


def policy_metadata(name: str) -> dict[str, Any]:
    """How a shipped learned policy was made (the ``.json`` beside its zip)."""
    path = policy_path(name).with_suffix(".json")
    return json.loads(path.read_text()) if path.exists() else {}


def load_policy(name: str | os.PathLike, device: str = "cpu") -> Any:
    """A tracking policy: an object with SB3's ``predict(obs, deterministic=True) ->
    (action, state)`` (the SB3 model itself for the learned ones).

    :param name: a policy name (:data:`POLICIES`: the controllers, or a shipped learned
        policy), or the path of an SB3 zip of your own, e.g. ``runs/ppo_forward/final_model.zip``
        from ``nao-observe train-tracker`` (its algorithm is read from the ``run.json``
        beside it, else from the zip).
    :param device: torch device of a learned policy.

    SB3 zips are pickles: only load them from trusted sources.

    :raises ValueError: for an unknown name, a learned policy that was not shipped, or a
        file that is not an SB3 zip of PPO or SAC.
    """
    if isinstance(name, os.PathLike) or (isinstance(name, str) and name.endswith(".zip")):
        path = Path(name)
        if not path.is_file():
            raise ValueError(f"{path}: no such policy file (an SB3 .zip was expected)")
        return _sb3_class(path).load(path, device=device)
    _check_name(name)
    if name == "p_centroid":
        return PController("centroid")
    if name == "p_forward":
        return PController("forward")
    path = policy_path(name)
    if not path.exists():
        flag = "" if uses_forward_model(name) else " --no-forward-model"
        raise ValueError(
            f"no shipped policy {name!r} ({path}); train one with `nao-observe train-tracker "
            f"--algo {name.split('_')[0]}{flag}`"
        )
    return _sb3_class(path).load(path, device=device)


def _sb3_class(path: Path) -> Any:
    """PPO or SAC for an SB3 zip: the ``algo`` of the ``run.json`` (or ``.json``) beside it,
    else the module of the policy class recorded in the zip's ``data``."""
    from stable_baselines3 import PPO, SAC

    classes = {"ppo": PPO, "sac": SAC}
    for record in (path.with_suffix(".json"), path.parent / "run.json"):
        try:
            algo = json.loads(record.read_text()).get("algo")
        except (OSError, ValueError, AttributeError):
            continue
        if algo in classes:
            return classes[algo]
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile) as err:
        raise ValueError(f"{path} is not an SB3 policy zip ({one_line(err)})") from None
    module = str(data.get("policy_class", {}).get("__module__", ""))
    return SAC if ".sac." in module else PPO
