"""``ForwardModelObservation``: a trained HP-RNNPB in the env's loop as a forward model.

The only module that joins the two packages' run-time pieces: the env's observations go, in
the gaze-invariant frame (:mod:`nao_observe_env.geometry.gaze`), into an
:class:`hprnnpb.inference.online.OnlineRecognizer`, whose estimate (the ball kept "alive" behind the
screen), predictions and surprise come back, in the current image, as extra observation
features and in ``info["forward_model"]``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any, SupportsFloat

import cv2
import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hpcommon.checks import ArgumentTypeError
from hprnnpb import HPRNNPB, paper
from hprnnpb.inference.ensemble import EnsembleRecognizer, recognizer_of
from hprnnpb.inference.online import OnlineRecognizer, Prediction, checkpoint_defaults
from nao_observe_env.envs.env import NaoObserveEnv
from nao_observe_env.geometry.gaze import ReferenceFrame
from nao_observe_env.wrappers.pretrained import load_forward_model

__all__ = ["PREDICTION_BOUNDS", "SURPRISE_SCALE", "ForwardModelObservation"]

#: Bounds of the predicted coordinates in the observation: predictions may leave the image
#: (u, v outside [0, 1]), and clipping them to 0 would read as "absent" in the encoding.
PREDICTION_BOUNDS: tuple[float, float] = (-1.0, 2.0)
#: The surprise s enters the observation as ``s / (s + SURPRISE_SCALE)`` in [0, 1): half way
#: at an error of 0.1 image widths (16 px at 160x120) summed over the features.
SURPRISE_SCALE: float = 0.01


class ForwardModelObservation(
    gym.Wrapper[Any, np.ndarray, Any, np.ndarray], gym.utils.RecordConstructorArgs
):
    """Adds a forward model's estimate, predictions, PB and surprise to the observation.

    The model works in the image of the reference head pose (the pose its training data
    were recorded with); observations are mapped into that frame and predictions back into
    the CURRENT image, so a moving head is not mistaken for a moving ball.

    Observation (vector env, k colours, P PB units; a dict env gets this as the extra key
    ``"forward_model"``):

    ==========================  =======  =================================================
    slice                       size     content
    ==========================  =======  =================================================
    ``[0, 3k + 2)``             3k + 2   the env's vector (u, v per layer, seen flags, head)
    ``[3k + 2, 5k + 2)``        2k       estimate: the seen ball, or its fill-in when hidden
    ``[5k + 2, 7k + 2)``        2k       next-step prediction
    ``[7k + 2, 9k + 2)``        2k       ``horizon``-step-ahead prediction (head held)
    ``[9k + 2, 9k + 2 + P)``    P        PB activations (PB^d then PB^v), in (-1.72, 1.72)
    ``9k + 2 + P``              1        surprise, scaled: s / (s + 0.01), in [0, 1)
    ``9k + 3 + P``              1        1 while nothing is seen (the estimate is a fill-in)
    ==========================  =======  =================================================

    The three predictions are in the current image, in the colour layer of the most recent
    detection (zeros elsewhere), clipped to :data:`PREDICTION_BOUNDS` = [-1, 2].

    ``info["forward_model"]``: ``estimate_uv``, ``next_uv``, ``ahead_uv`` ((2,) in the current
    image, for the layer of the most recent detection; ``ahead_uv`` is the ``horizon``-th row),
    ``estimate_uv_ref`` (the same in the reference image), ``pb`` (activations, PB^d then
    PB^v), ``hidden`` and, as :class:`hprnnpb.inference.online.Prediction` gives them:

    ==================  ===================================================================
    key                 value
    ==================  ===================================================================
    ``surprise``        squared error of the newest observation against its prediction,
                        unscaled (0 while hidden)
    ``surprise_what``   its "what" part: how differently observation and prediction spread
                        over the colour layers, in [0, 2]
    ``surprise_where``  its "where" part: squared distance of the seen and predicted (u, v)
                        (reference image), each summed over the colour layers
    ``pb_shift_d``      how far PB^d (it feeds the ventral, "what" layer) moved this step
    ``pb_shift_v``      how far PB^v (it feeds the dorsal, "where" layer) moved this step
    ==================  ===================================================================

    :param env: a :class:`~nao_observe_env.envs.env.NaoObserveEnv` with ``obs_mode`` "vector" or
        "dict", possibly inside ``gym.make``'s wrappers.
    :param model: an :class:`hprnnpb.HPRNNPB`, a checkpoint path, or ``None`` for the shipped
        checkpoint that fits the env's settings (checked: timing, dt, speed, colours,
        layout, primitives; a model pretrained on a movement family, ``nao-observe pretrain
        --family``, serves any primitive). A list of them is an ensemble
        (:class:`~hprnnpb.inference.ensemble.EnsembleRecognizer`): each is checked and
        recognised on its own, with its own checkpoint's recognition, and the estimate and the
        predictions are their means; the PB in the observation and ``info`` is the first
        one's, and every member must have the same PB sizes.
    :param allow_new_primitives: serve an env whose primitives the model was not trained on
        (the other settings are still checked); the recogniser then finds the PB values
        that explain the new movement best. ``NaoObserveTrackingLong-v0`` needs it with a
        model that was not pretrained on a family.
    :param horizon: steps of the ahead prediction.
    :param window: the recogniser's window (:class:`~hprnnpb.inference.online.OnlineRecognizer`).
    :param updates_per_step: the recogniser's refinement updates per observed step.
    :param lr: the recogniser's step size (``"gd"``, ``"adam"``).
    :param method: the recogniser's refinement, ``"ekf"`` (default), ``"gd"``, ``"adam"`` or
        ``"none"``.
    :param lesion: ``None``, ``"dorsal"`` or ``"ventral"``: the recogniser runs with that
        stream's output held at its mean over the training data, and in event time that
        stream's factor of the held row too (:mod:`hprnnpb.inference.lesion`); the
        checkpoint's metadata must hold its ``stream_means`` (the shipped models do).
    :param recognizer_kwargs: further recogniser keywords (``memory``, ``ekf_noise``,
        ``mixture``, ...). Those the checkpoint records for its model
        (``metadata["recognition"]``, :func:`hprnnpb.inference.posterior.recognition_of`) are
        the defaults.

    Example:
        >>> import gymnasium as gym
        >>> import nao_observe_env
        >>> from nao_observe_env.wrappers.forward_model import ForwardModelObservation
        >>> env = ForwardModelObservation(gym.make("NaoObserveOccluded-v0", vision="analytic"))
        >>> obs, info = env.reset(seed=0)
        >>> obs.shape, sorted(info["forward_model"])[:3]
        ((26,), ['ahead_uv', 'estimate_uv', 'estimate_uv_ref'])
        >>> env.close()

    Change log: v0 (this version).
    """

    def __init__(
        self,
        env: gym.Env,
        model: HPRNNPB | str | os.PathLike | Sequence[HPRNNPB | str | os.PathLike] | None = None,
        *,
        horizon: int = 5,
        window: int = 20,
        updates_per_step: int = 1,
        lr: float = 0.05,
        method: str = "ekf",
        lesion: str | None = None,
        allow_new_primitives: bool = False,
        **recognizer_kwargs: Any,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(
            self,
            model=model,
            allow_new_primitives=allow_new_primitives,
            horizon=horizon,
            window=window,
            updates_per_step=updates_per_step,
            lr=lr,
            method=method,
            lesion=lesion,
            **recognizer_kwargs,
        )
        gym.Wrapper.__init__(self, env)
        base = env.unwrapped
        if not isinstance(base, NaoObserveEnv):
            raise ArgumentTypeError(
                f"ForwardModelObservation wraps a NaoObserveEnv, got {type(base).__name__}"
            )
        if base.obs_mode not in ("vector", "dict"):
            raise ValueError(
                f"ForwardModelObservation needs obs_mode 'vector' or 'dict', got {base.obs_mode!r}"
            )
        self._base = base
        settings = base.settings
        members = list(model) if isinstance(model, (list, tuple)) else [model]
        if not members:
            raise ValueError(
                "model is an empty list: give a network or checkpoint, or a list of them "
                "for an ensemble"
            )
        new = bool(allow_new_primitives)
        loaded = [load_forward_model(m, settings, allow_new_primitives=new) for m in members]
        self.model, _, self.model_metadata = loaded[0]
        sizes = [(net.config.n_pb_dorsal, net.config.n_pb_ventral) for net, _, _ in loaded]
        for i, size in enumerate(sizes[1:], start=1):
            if size != sizes[0]:
                raise ValueError(
                    f"ensemble member {i} has PB sizes (dorsal, ventral) {size}, member 0 "
                    f"{sizes[0]}: the observation holds one PB, so every member must have the "
                    "same PB sizes"
                )
        #: every network that serves the env (one, or an ensemble's members)
        self.models: tuple[HPRNNPB, ...] = tuple(net for net, _, _ in loaded)
        # each member's bank: a grid over PB space plus the PB learned for every training
        # sequence; its checkpoint sets the rest: a model trained in event time steps at the
        # moves' starts (hprnnpb.inference.timing), and the recognition chosen for the model
        recognizers = [
            OnlineRecognizer.with_table(
                net,
                fit_result.pb if fit_result is not None else None,
                window=window,
                updates_per_step=updates_per_step,
                lr=lr,
                horizon=horizon,
                method=method,
                **{**checkpoint_defaults(metadata), **recognizer_kwargs, "lesion": lesion},
            )
            for net, fit_result, metadata in loaded
        ]
        self.recognizer: OnlineRecognizer | EnsembleRecognizer = recognizer_of(recognizers)
        self.horizon = int(horizon)
        self._k = len(settings.colours)
        self._n_pb = self.model.config.n_pb_dorsal + self.model.config.n_pb_ventral
        self.frame = ReferenceFrame(settings.layout)
        self._layer = 0
        self._last: Prediction | None = None
        self._fm_info: dict[str, Any] = {}
        k2 = 2 * self._k
        lo, hi = PREDICTION_BOUNDS
        extra_low = np.concatenate(
            [np.full(3 * k2, lo), np.full(self._n_pb, -paper.LECUN_A), [0.0, 0.0]]
        ).astype(np.float32)
        extra_high = np.concatenate(
            [np.full(3 * k2, hi), np.full(self._n_pb, paper.LECUN_A), [1.0, 1.0]]
        ).astype(np.float32)
        self._extra_low, self._extra_high = extra_low, extra_high
        extra = spaces.Box(extra_low, extra_high, dtype=np.float32)
        if base.obs_mode == "vector":
            inner = env.observation_space
            assert isinstance(inner, spaces.Box)
            self.observation_space = spaces.Box(
                np.concatenate([inner.low, extra_low]).astype(np.float32),
                np.concatenate([inner.high, extra_high]).astype(np.float32),
                dtype=np.float32,
            )
        else:
            inner = env.observation_space
            assert isinstance(inner, spaces.Dict)
            self.observation_space = spaces.Dict({**inner.spaces, "forward_model": extra})

    # -- Gymnasium API ---------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset the env and the recogniser, then take in the first observation."""
        obs, info = self.env.reset(seed=seed, options=options)
        self.recognizer.reset()
        self._layer = 0
        return self._observe(obs, info)

    def step(self, action: np.ndarray) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        obs, info = self._observe(obs, info)
        return obs, reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The env's image with the estimate drawn: a circle on the seen ball, a tilted cross
        (magenta) on the fill-in while it is hidden."""
        frame = self.env.render()
        if frame is None or self._last is None or self._base.settings.render_view != "observer":
            return frame
        out = np.ascontiguousarray(frame).copy()
        h, w = out.shape[:2]
        uv = self._fm_info["estimate_uv"]
        if not np.all(np.isfinite(uv)):
            return out
        centre = (round(uv[0] * w - 0.5), round(uv[1] * h - 0.5))
        size = max(6, w // 14)
        if self._last.hidden:
            cv2.drawMarker(out, centre, (255, 0, 255), cv2.MARKER_TILTED_CROSS, size, 2)
        else:
            cv2.circle(out, centre, size // 2, (0, 200, 255), 1)
        return out

    # -- internals -------------------------------------------------------------------------
    def _observe(self, obs: Any, info: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
        vector = obs["vector"] if isinstance(obs, dict) else obs
        k, k2 = self._k, 2 * self._k
        head = np.asarray(info["head"], dtype=float)
        seen = vector[k2 : 3 * k] > 0.5
        row = None
        if seen.any():
            layer = int(np.argmax(seen))
            uv = np.asarray(vector[2 * layer : 2 * layer + 2], dtype=float)
            uv_ref = self.frame.to_reference(uv, head)
            if np.all(np.isfinite(uv_ref)):
                self._layer = layer
                row = np.zeros(k2)
                row[2 * layer : 2 * layer + 2] = uv_ref
        p = self.recognizer.step(row)
        self._last = p
        if row is None and not p.hidden:  # pragma: no cover - defensive
            raise RuntimeError("recogniser state out of step")
        if row is None and np.abs(p.estimate).sum() > 0:
            pairs = np.abs(p.estimate).reshape(k, 2).sum(1)
            self._layer = int(np.argmax(pairs)) if not seen.any() else self._layer
        l2 = slice(2 * self._layer, 2 * self._layer + 2)
        ref = np.stack([p.estimate[l2], p.next[l2], p.ahead[-1, l2]])
        current = self.frame.from_reference(ref, head)
        lo, hi = PREDICTION_BOUNDS
        current_obs = np.clip(np.nan_to_num(current, nan=lo), lo, hi)
        extra = np.zeros(3 * k2 + self._n_pb + 2, dtype=np.float32)
        for i in range(3):
            extra[i * k2 + l2.start : i * k2 + l2.stop] = current_obs[i]
        pb_values = p.pb_values
        extra[3 * k2 : 3 * k2 + self._n_pb] = pb_values
        extra[-2] = p.surprise / (p.surprise + SURPRISE_SCALE)
        extra[-1] = float(p.hidden)
        np.clip(extra, self._extra_low, self._extra_high, out=extra)
        self._fm_info = {
            "estimate_uv": current[0].copy(),
            "next_uv": current[1].copy(),
            "ahead_uv": current[2].copy(),
            "estimate_uv_ref": ref[0].copy(),
            "pb": pb_values,
            "surprise": float(p.surprise),
            "surprise_what": float(p.surprise_what),
            "surprise_where": float(p.surprise_where),
            "pb_shift_d": float(p.pb_shift_d),
            "pb_shift_v": float(p.pb_shift_v),
            "hidden": bool(p.hidden),
        }
        info = {**info, "forward_model": dict(self._fm_info)}
        if isinstance(obs, dict):
            return {**obs, "forward_model": extra}, info
        return np.concatenate([np.asarray(obs, dtype=np.float32), extra]), info
