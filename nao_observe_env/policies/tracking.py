"""Tracking-head policies for the tracking ids and the envs they expect.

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
``recurrent_ppo``         sb3-contrib ``RecurrentPPO`` (``MlpLstmPolicy``): memory   plain
                          in an LSTM
``ppo_stack``             PPO on the last K plain observations                       stacked
                          (``FrameStackObservation``, K from :data:`FRAME_STACKS`)
========================  =========================================================  ==========

Tracking ids (:data:`TRACKING_IDS`): ``NaoObserveTracking-v0`` (occlusions of 20-35 % of a
loop, the forward model's trained movements) and ``NaoObserveTrackingLong-v0`` (2-4 s once a
loop, on held-out members of the movement family, served by the family forward model).

Four lines run any of them, recurrent or not::

    env = make_tracking_env("recurrent_ppo", env_id=ENV_ID)
    policy = load_policy("recurrent_ppo", env_id=ENV_ID)
    obs, state = env.reset(seed=0)[0], None
    action, state = policy.predict(obs, state=state, episode_start=[True], deterministic=True)

The learned policies are SB3 zips shipped in ``nao_observe_env/models/`` (those of
``NaoObserveTracking-v0`` at the top, those of another id in a folder named by it), made by
``nao-observe train-tracker``; each has a ``.json`` beside it with the command, the
hyperparameters, the seed and the training time. **SB3 zips are pickles: load them only
from trusted sources** (these are made by the project's own command).
"""

from __future__ import annotations

import json
import math
import os
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hpcommon.checks import one_line
from hpcommon.encoding import decode
from nao_observe_env.geometry.nao_facts import BOTTOM_CAMERA
from nao_observe_env.wrappers.pretrained import MODELS_DIR

__all__ = [
    "ENV_ID",
    "FRAME_STACK",
    "FRAME_STACKS",
    "LEARNED",
    "LONG_ENV_ID",
    "POLICIES",
    "TRACKING_IDS",
    "PController",
    "forward_model_for",
    "forward_recognition_for",
    "frame_stack_of",
    "load_policy",
    "make_tracking_env",
    "policy_metadata",
    "policy_name",
    "policy_path",
    "train_flags",
    "uses_forward_model",
]

ENV_ID = "NaoObserveTracking-v0"
LONG_ENV_ID = "NaoObserveTrackingLong-v0"
#: The tracking ids every policy serves.
TRACKING_IDS: tuple[str, ...] = (ENV_ID, LONG_ENV_ID)
#: The learned policies (SB3 zips), each made by ``train-tracker --algo A [--frame-stack K]
#: [--no-forward-model]`` (see :func:`policy_name`).
LEARNED: tuple[str, ...] = (
    "ppo",
    "ppo_forward",
    "ppo_stack",
    "recurrent_ppo",
    "sac",
    "sac_forward",
)
#: Every policy name (the keys of ``tracking.json``): the two controllers, then the learned.
POLICIES: tuple[str, ...] = ("p_centroid", "p_forward", *LEARNED)
#: K, the observations ``ppo_stack`` sees (the newest last) on ``NaoObserveTracking-v0``,
#: unless its record says another.
FRAME_STACK = 16
#: K for each tracking id: the development choice of ``ppo_stack.yml`` (16 or 8, on each id's
#: development episodes; ``docs/results/design_notes.md``, "ppo_stack's K").
FRAME_STACKS: dict[str, int] = {ENV_ID: FRAME_STACK, LONG_ENV_ID: 8}
_TAN_H = math.tan(BOTTOM_CAMERA.hfov / 2)
_TAN_V = math.tan(BOTTOM_CAMERA.vfov / 2)


def _check_name(name: str) -> str:
    if not isinstance(name, str) or name not in POLICIES:
        raise ValueError(f"policy must be one of {POLICIES}, got {name!r}")
    return name


def _check_env_id(env_id: str) -> str:
    if not isinstance(env_id, str) or env_id not in TRACKING_IDS:
        raise ValueError(f"env_id must be one of {TRACKING_IDS}, got {env_id!r}")
    return env_id


def policy_name(algo: str, forward_model: bool, frame_stack: int | None = None) -> str:
    """The name of what ``train-tracker --algo ALGO [--frame-stack K]`` trains.

    :raises ValueError: for a combination that is not one of :data:`LEARNED`.
    """
    name = algo + ("_forward" if forward_model else "") + ("_stack" if frame_stack else "")
    if name not in LEARNED:
        raise ValueError(
            f"--algo {algo} with{'' if forward_model else 'out'} the forward model"
            f"{f' and --frame-stack {frame_stack}' if frame_stack else ''} is no policy of "
            f"{LEARNED} (ppo_stack: --algo ppo --frame-stack K --no-forward-model; "
            "recurrent_ppo: --algo recurrent_ppo --no-forward-model)"
        )
    return name


def train_flags(name: str, env_id: str = ENV_ID) -> list[str]:
    """The ``nao-observe train-tracker`` options that train the learned policy ``name`` for
    ``env_id`` (the inverse of :func:`policy_name`; ``ppo_stack`` gets that id's K of
    :data:`FRAME_STACKS`)."""
    if name not in LEARNED:
        raise ValueError(f"policy must be one of {LEARNED}, got {name!r}")
    if name == "ppo_stack":
        k = FRAME_STACKS[_check_env_id(env_id)]
        return ["--algo", "ppo", "--no-forward-model", "--frame-stack", str(k)]
    if name == "recurrent_ppo":
        return ["--algo", "recurrent_ppo", "--no-forward-model"]
    forward = "--forward-model" if name.endswith("_forward") else "--no-forward-model"
    return ["--algo", name.split("_")[0], forward]


def uses_forward_model(name: str) -> bool:
    """Whether the policy ``name`` observes through the forward-model wrapper."""
    return _check_name(name) in ("p_forward", "ppo_forward", "sac_forward")


def frame_stack_of(name: str, env_id: str = ENV_ID) -> int | None:
    """K for a frame-stacking policy (its shipped record's ``frame_stack``, else the id's
    :data:`FRAME_STACKS`); ``None`` for the others."""
    if _check_name(name) != "ppo_stack":
        return None
    default = FRAME_STACKS[_check_env_id(env_id)]
    return int(policy_metadata(name, env_id).get("frame_stack") or default)


def forward_model_for(
    name: str, env_id: str = ENV_ID, record: Mapping[str, Any] | None = None
) -> Path | list[Path] | None:
    """The forward model the shipped policy ``name`` was trained with: the file its record
    names (``forward_model_file``, in the package's models folder), checked against the
    weights digest it records (``forward_model_weights``, :func:`hprnnpb.io.checkpoint.
    weights_digest`). A policy trained with an ensemble (``nao-observe train-tracker
    --forward-ensemble``) also records its other members (``forward_model_ensemble``: each
    one's ``file``, relative to the models folder, and ``weights``): then the list of all of
    them, that file first, each checked the same way. ``None`` for a policy without a forward
    model, or one whose record names none (the wrapper's default then serves it).

    :param record: a training run's record (its ``run.json``) to read instead of the shipped
        policy's, for a policy file that is not the shipped one.
    :raises ValueError: when a named file is missing or holds other weights.
    """
    if not uses_forward_model(name):
        return None
    what = f"the shipped policy {name!r} ({env_id})" if record is None else f"the {name!r} run"
    record = policy_metadata(name, env_id) if record is None else record
    file = record.get("forward_model_file")
    if not file:
        return None
    retrain = f"nao-observe train-tracker {' '.join(train_flags(name, env_id))}"
    if record.get("forward_model_ensemble"):
        retrain += " --forward-ensemble"
    first = _recorded_model(what, file, record.get("forward_model_weights"), retrain, env_id)
    members = record.get("forward_model_ensemble") or []
    if not members:
        return first
    return [first] + [
        _recorded_model(what, m.get("file"), m.get("weights"), retrain, env_id) for m in members
    ]


def _recorded_model(what: str, file: Any, want: Any, retrain: str, env_id: str) -> Path:
    """A forward model a policy's record names, checked (see :func:`forward_model_for`)."""
    from nao_observe_env.wrappers.pretrained import model_weights

    path = MODELS_DIR / str(file)
    if not file or not path.is_file():
        raise ValueError(
            f"{what} was trained with the forward model {file}, which is not in {MODELS_DIR}"
        )
    if want and model_weights(path) != want:
        raise ValueError(
            f"{what} was trained with other weights than {path.name} holds now (digest "
            f"{str(want)[:12]}...): retrain it with `{retrain} --env-id {env_id} --ship`"
        )
    return path


def forward_recognition_for(
    name: str, env_id: str = ENV_ID, record: Mapping[str, Any] | None = None
) -> dict[str, Any] | None:
    """The recogniser settings the learned policy ``name`` was trained with: its record's
    ``forward_model_recognition``; for a record from before they were recorded, and for a
    setting added after the record was written, the recogniser's defaults
    (:func:`~nao_observe_env.wrappers.pretrained.recognition_defaults`), which is what it
    saw. ``None`` for ``p_forward``, for a policy without a forward model and where no record
    exists: the checkpoint's own settings then serve.

    :param record: a training run's record to read instead of the shipped policy's.
    """
    if name not in LEARNED or not uses_forward_model(name):
        return None
    from nao_observe_env.wrappers.pretrained import recognition_defaults

    record = policy_metadata(name, env_id) if record is None else record
    if not record:
        return None
    found = record.get("forward_model_recognition")
    return recognition_defaults(found)


def make_tracking_env(
    name: str,
    env_id: str = ENV_ID,
    *,
    frame_stack: int | None = None,
    forward_model: str | os.PathLike | Sequence[str | os.PathLike] | None = None,
    recognition: Mapping[str, Any] | None = None,
    **env_kwargs: Any,
) -> gym.Env:
    """The tracking env that policy ``name`` expects on ``env_id``: wrapped with the shipped
    forward model (``*_forward``, ``p_forward``), stacked over K observations and flattened
    (``ppo_stack``), or plain.

    :param name: a policy of :data:`POLICIES`.
    :param env_id: one of :data:`TRACKING_IDS`. On ``NaoObserveTrackingLong-v0`` the default
        forward model is the family model (``forward_family_tracking.pt``), made for movements
        it never saw.
    :param frame_stack: K for ``ppo_stack`` (default :func:`frame_stack_of`); refused for
        the others.
    :param forward_model: the forward model's checkpoint for a ``*_forward`` policy
        (default: the one the shipped policy was trained with, :func:`forward_model_for`,
        else the wrapper's default), or a list of them: an ensemble (the wrapper's
        ``model=[...]``).
    :param recognition: the recogniser keywords for a ``*_forward`` policy (default: those the
        shipped policy was trained with, :func:`forward_recognition_for`; ``{}``: the
        checkpoint's own, :func:`hprnnpb.inference.posterior.recognition_of`).
    :param env_kwargs: go to ``gym.make``; ``vision`` defaults to ``"analytic"``, what the
        learned policies were trained on (``vision="render"``: the rendered camera and the
        OpenCV pipeline, as ``benchmarks.tracking`` evaluates them).
    """
    _check_name(name)
    _check_env_id(env_id)
    if frame_stack is not None and name != "ppo_stack":
        raise ValueError(f"frame_stack is for ppo_stack, not {name!r}")
    for key, value in (("forward_model", forward_model), ("recognition", recognition)):
        if value is not None and not uses_forward_model(name):
            raise ValueError(f"{key} is for the *_forward policies, not {name!r}")
    env_kwargs.setdefault("vision", "analytic")
    env = gym.make(f"nao_observe_env:{env_id}", **env_kwargs)
    if uses_forward_model(name):
        from nao_observe_env.wrappers.forward_model import ForwardModelObservation

        model = forward_model_for(name, env_id) if forward_model is None else forward_model
        settings = forward_recognition_for(name, env_id) if recognition is None else recognition
        env = ForwardModelObservation(env, model=model, **dict(settings or {}))
    if name == "ppo_stack":
        k = frame_stack_of(name, env_id) if frame_stack is None else frame_stack
        if not isinstance(k, int) or isinstance(k, bool) or k < 2:
            raise ValueError(f"frame_stack must be an int >= 2, got {k!r}")
        env = gym.wrappers.FlattenObservation(
            gym.wrappers.FrameStackObservation(env, k, padding_type="zero")
        )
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
        row = obs[None, start : start + 2 * k]
        if not np.abs(row).sum() > 0:
            return None
        return decode(row)[0][0]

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


def policy_path(name: str, env_id: str = ENV_ID) -> Path:
    """The shipped zip of a learned policy for ``env_id`` (``models/NAME.zip`` for
    ``NaoObserveTracking-v0``, ``models/ENV_ID/NAME.zip`` for another id)."""
    _check_name(name)
    folder = MODELS_DIR if _check_env_id(env_id) == ENV_ID else MODELS_DIR / env_id
    return folder / f"{name}.zip"


def policy_metadata(name: str, env_id: str = ENV_ID) -> dict[str, Any]:
    """How a shipped learned policy was made (the ``.json`` beside its zip; ``{}`` if none)."""
    path = policy_path(name, env_id).with_suffix(".json")
    return json.loads(path.read_text()) if path.exists() else {}


def load_policy(name: str | os.PathLike, env_id: str = ENV_ID, device: str = "cpu") -> Any:
    """A tracking policy: an object with SB3's ``predict(obs, state=None, episode_start=None,
    deterministic=True) -> (action, state)`` (the SB3 model itself for the learned ones;
    ``recurrent_ppo`` returns its LSTM state, the others ``None``).

    :param name: a policy name (:data:`POLICIES`: the controllers, or a shipped learned
        policy), or the path of an SB3 zip of your own, e.g. ``runs/ppo_forward/final_model.zip``
        from ``nao-observe train-tracker`` (its algorithm is read from the ``run.json``
        beside it, else from the zip).
    :param env_id: the tracking id whose shipped policy to load (:data:`TRACKING_IDS`).
    :param device: torch device of a learned policy.

    SB3 zips are pickles: only load them from trusted sources.

    :raises ValueError: for an unknown name or id, a learned policy that was not shipped,
        or a file that is not an SB3 zip of PPO, SAC or RecurrentPPO.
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
    path = policy_path(name, env_id)
    if not path.exists():
        raise ValueError(
            f"no shipped policy {name!r} for {env_id} ({path}); train one with `nao-observe "
            f"train-tracker {' '.join(train_flags(name, env_id))} --env-id {env_id}`"
        )
    return _sb3_class(path).load(path, device=device)


def _sb3_class(path: Path) -> Any:
    """PPO, SAC or RecurrentPPO for an SB3 zip: the ``algo`` of the ``run.json`` (or
    ``.json``) beside it, else the module of the policy class recorded in the zip's
    ``data``."""
    from sb3_contrib import RecurrentPPO
    from stable_baselines3 import PPO, SAC

    classes = {"ppo": PPO, "sac": SAC, "recurrent_ppo": RecurrentPPO}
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
    if "sb3_contrib" in module:
        return RecurrentPPO
    return SAC if ".sac." in module else PPO
