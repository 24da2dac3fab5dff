"""The observer NAO tracking the presenter's ball with its head: ``NaoObserve-v0`` and its
siblings (a Gymnasium env). The manual is :class:`NaoObserveEnv`'s docstring."""

from __future__ import annotations

import dataclasses
import inspect
import math
import operator
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hpcommon.checks import ArgumentTypeError, check_choice
from hpcommon.encoding import encode as encode_rows
from hpcommon.settings import describe
from nao_observe_env.envs.settings import OBS_MODES, PRESENTERS, VISIONS, EnvSettings
from nao_observe_env.geometry.colours import get_colour
from nao_observe_env.geometry.episode import VIOLATIONS, EpisodePlan, plan_episode
from nao_observe_env.geometry.nao_facts import BOTTOM_CAMERA
from nao_observe_env.geometry.primitives import get_primitive
from nao_observe_env.sim.scene import BallView, NaoScene
from nao_observe_env.vision.detector import Detection, detect, draw_detections, encode

__all__ = ["OBS_MODES", "PRESENTERS", "VISIONS", "EnvSettings", "NaoObserveEnv", "ResetNeeded"]


class ResetNeeded(gym.error.ResetNeeded, RuntimeError):
    """``step`` or ``render`` before ``reset``, or ``step`` after the episode ended."""


_RESET_OPTIONS = frozenset({"primitive", "colour", "occlusion", "violation"})
_TAN_H = math.tan(BOTTOM_CAMERA.hfov / 2)
_TAN_V = math.tan(BOTTOM_CAMERA.vfov / 2)


def _action_array(action: object) -> np.ndarray:
    """``action`` as a (2,) float64 array of finite reals, or ``ValueError`` saying why."""
    try:
        raw = np.asarray(action)
    except Exception:  # ragged sequences and other objects numpy cannot hold
        raise ValueError(f"action must be 2 finite numbers, got {action!r}") from None
    if raw.dtype.kind not in "biuf":
        raise ValueError(
            f"action must be 2 finite real numbers, got dtype {raw.dtype} ({action!r})"
        )
    if raw.shape != (2,):
        raise ValueError(f"action must have shape (2,), got {raw.shape}")
    return raw.astype(np.float64)


class NaoObserveEnv(gym.Env[Any, np.ndarray]):
    """The simulated NAO observer watching the presenter NAO move a coloured ball.

    ## Description

    Two NAO-like robots face each other in the paper's 61.5 cm box. The presenter moves a
    3.8 cm yellow or green ball along a motion primitive (the paper's cosine, square or
    circle); the observer sees it through its bottom camera and turns its head. One step is
    one sampling period of the paper's observer (``dt`` = 0.2 s): the presenter's arm moves
    on, the head turns by the action, the camera sees (or does not see) the ball. A sliding
    screen can hide the ball (``occlusion``), and the ball can change colour or jump while it
    is hidden (``violation``).

    ## Registered ids

    - ``NaoObserve-v0``: the paper's timing, no screen.
    - ``NaoObserveOccluded-v0``: the same, one 2-4 s window per started 40 s.
    - ``NaoObserveTracking-v0``: predictive tracking: smooth timing at speed 3, 4 loops, the
      screen hides the ball for 20-35 % of every loop (cosine and square).
    - ``NaoObserveTrackingLong-v0``: the same, but hidden for 2-4 s once in every 5.4 s loop
      (``occlusion="per_loop_long"``), on held-out members of the movement family (one per
      episode, of 100) that no forward model was trained on.

    ## Action space

    ``Box(-1, 1, (2,), float32)``: (HeadYaw, HeadPitch) velocity as a fraction of
    ``max_head_speed`` (1 rad/s: at most 0.2 rad a step); positive yaw looks left, positive
    pitch looks down; the angles are clipped at NAO's joint limits. Actions outside [-1, 1]
    are clipped; NaN, inf, wrong shapes or non-numbers raise ``ValueError``.

    ## Observation space

    ``obs_mode="vector"`` (default): float32, size 3k + 2 for k colours (8 for yellow, green):

    ==========  ============  =========================================================
    index       range         meaning
    ==========  ============  =========================================================
    0, 1        [0, 1]        u = x / W, v = y / H of the ball seen in colour layer 0
    ...         [0, 1]        the same for layers 1 .. k-1 (zeros where not seen)
    2k .. 3k-1  {0, 1}        seen flag of each colour layer
    3k          [-1, 1]       head yaw, its joint range mapped onto [-1, 1]
    3k + 1      [-1, 1]       head pitch, likewise
    ==========  ============  =========================================================

    This is the paper's input encoding (one (u, v) layer per colour filter, zeros elsewhere:
    0 only ever means "absent"). ``"image"``: the uint8 (H, W, 3) camera image; ``"dict"``:
    ``{"vector": ..., "image": ...}``. ``vision="render"`` renders with PyBullet's
    TinyRenderer and runs the paper's HSV threshold + image moments (OpenCV);
    ``"analytic"`` projects the true ball centre and ray-tests its line of sight (the two
    agree within 0.6 px at 160x120; analytic is 15-20 times faster).

    ## Rewards

    With ``e = (2u - 1, 2v - 1)`` of the TRUE projected ball centre (the image border at
    |e| = 1; computed from the camera-frame direction, so it is defined while the ball is
    hidden): ``r = -min(|e|, 2)``, minus 1 more while the centre is outside the image or
    behind the camera.

    ## Starting state

    The head at the layout's initial pose (yaw 0, pitch -0.45 rad: the curves in view); the
    primitive and colour drawn from ``primitives`` and ``colours`` with the env's generator
    unless ``options`` name them; presenter noise, random windows and jump directions drawn
    from the same generator, so a seeded episode is reproducible.

    ## Episode end

    ``truncated`` when the presenter has finished its ``loops`` loops: 399 steps after reset
    for one "paper" loop (400 observations, 80 s), 79 for one "smooth" loop; ``dt``,
    ``loops`` and ``speed`` change that. ``terminated`` is never set. The registered ids'
    ``max_episode_steps`` (100000) is only a backstop.

    ## Info

    The same keys from ``reset`` and ``step``:

    ====================  ==================================================================
    key                   value
    ====================  ==================================================================
    ``ball_uv``           (2,) TRUE projection of the ball centre, image units; outside
                          [0, 1] when the ball is outside the image, NaN behind the camera
    ``ball_px``           (2,) the same in pixels
    ``visible``           the centre is in the image and not occluded
    ``occluded``          the line of sight to the centre is blocked (e.g. by the screen)
    ``fully_visible``     the whole ball is in the image and unblocked
    ``primitive``         the episode's motion primitive
    ``colour``            the ball's colour now (changes with ``violation="colour"``)
    ``violation``         the episode's violation kind
    ``violation_active``  the violation has happened
    ``occluder_in``       the screen is out of its parking place
    ``t``                 time since reset (s)
    ``step``              steps since reset
    ``head``              (2,) head (yaw, pitch) in radians
    ``ball_world``        (3,) ball centre in the world (m)
    ====================  ==================================================================

    ## Arguments

    Keyword-only, one per field of :class:`~nao_observe_env.envs.settings.EnvSettings`
    (defaults, types and help text live there; ``env.settings`` holds them as one value, and
    each is also a read-only attribute of the env):

    {arguments}

    ``reset(seed=..., options=...)`` takes ``primitive``, ``colour``, ``occlusion`` and
    ``violation``; a missing key or ``None`` is the default, ``occlusion="none"`` turns the
    screen off for one episode. A failed ``reset`` or ``step`` (bad options or action)
    leaves the env as it was. ``env.settings`` holds every setting as one
    :class:`~nao_observe_env.envs.settings.EnvSettings`.

    ## Example

    >>> import gymnasium as gym
    >>> import nao_observe_env
    >>> env = gym.make("NaoObserveOccluded-v0", vision="analytic")
    >>> obs, info = env.reset(seed=0, options={"primitive": "square", "colour": "green"})
    >>> obs.shape, info["colour"], info["visible"]
    ((8,), 'green', True)
    >>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    >>> env.close()

    ## Version history

    - v0: the first version (ids ``NaoObserve-v0``, ``NaoObserveOccluded-v0``,
      ``NaoObserveTracking-v0``; ``NaoObserveTrackingLong-v0`` added later, a new id rather
      than a change to an existing one). ``NaoObserveTrackingLong-v0`` first drew the paper's
      circle as a stand-in for held-out movements; since the movement family shipped it
      draws held-out family members, as its issue specified (results on it from before then
      are on the circle).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(self, **settings: Any) -> None:
        super().__init__()
        self._closed = False
        unknown = sorted(set(settings) - _SETTINGS)
        if unknown:
            raise ArgumentTypeError(
                f"NaoObserveEnv got unknown keywords {unknown}; its settings are "
                f"{sorted(_SETTINGS)} (nao_observe_env.envs.settings.EnvSettings)"
            )
        for name in ("primitives", "colours"):  # JSON and YAML give lists
            if isinstance(settings.get(name), list):
                settings[name] = tuple(settings[name])
        self.settings = EnvSettings(**settings)
        st = self.settings
        self.render_mode = st.render_mode
        self.metadata = {**type(self).metadata, "render_fps": 1.0 / st.dt}
        self._filters = [get_colour(c) for c in st.colours]
        self._times = st.schedule.times()

        k = len(self.colours)
        width, height = self.resolution
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        low = np.concatenate([np.zeros(3 * k), [-1.0, -1.0]]).astype(np.float32)
        high = np.ones(3 * k + 2, dtype=np.float32)
        vector_space = spaces.Box(low, high, dtype=np.float32)
        self._vector_low = low
        image_space = spaces.Box(0, 255, (height, width, 3), np.uint8)
        self.observation_space = {
            "vector": vector_space,
            "image": image_space,
            "dict": spaces.Dict({"vector": vector_space, "image": image_space}),
        }[self.obs_mode]

        self._scene = NaoScene(self.resolution, self.layout)
        self._head_low, self._head_high = NaoScene.head_limits()
        self._substeps = max(1, math.ceil(self.dt * 240.0 - 1e-9))
        self._scene.client.set_time_step(self.dt / self._substeps)
        self._plan: EpisodePlan | None = None
        self._k = 0
        self._ball = np.zeros(3)
        self._view: BallView | None = None
        self._image: np.ndarray | None = None
        self._dets: list[Detection] = []
        self._vector = np.zeros(3 * k + 2, dtype=np.float32)
        self._occluder_at: np.ndarray | None = None

    # -- Gymnasium API ---------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Start an episode.

        :param seed: seeds the episode (noise, drawn primitive / colour, random windows).
        :param options: ``primitive``, ``colour``, ``occlusion``, ``violation``; a missing
            key or ``None`` is the default (primitive / colour drawn from the constructor's
            tuples, occlusion / violation the constructor's); ``occlusion="none"`` turns the
            occlusion off for this episode.
        :raises ValueError: naming an unknown key, a bad value, or a window that cannot hide
            the ball.
        """
        self._check_open()
        saved_rng = (self._np_random, self._np_random_seed)
        try:
            return self._reset(seed, options)
        except BaseException:
            # a failed reset changes nothing: not even the generator's state
            self._np_random, self._np_random_seed = saved_rng
            raise

    def _reset(
        self, seed: int | None, options: dict[str, Any] | None
    ) -> tuple[Any, dict[str, Any]]:
        if options is not None and not isinstance(options, dict):
            raise ArgumentTypeError(
                f"options must be a dict or None, got {type(options).__name__}: {options!r}"
            )
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer)):
            raise ArgumentTypeError(f"seed must be an int or None, got {seed!r}")
        if seed is not None and seed < 0:
            raise ValueError(f"seed must be >= 0, got {seed}")
        super().reset(seed=None if seed is None else int(seed))
        given = dict(options or {})
        unknown = sorted(str(k) for k in set(given) - _RESET_OPTIONS)
        if unknown:
            raise ValueError(f"unknown reset options {unknown}; known: {sorted(_RESET_OPTIONS)}")
        options = {k: v for k, v in given.items() if v is not None}
        rng = self.np_random
        primitive = options.get("primitive")
        if primitive is None:
            primitive = self.primitives[int(rng.integers(len(self.primitives)))]
        else:
            try:
                primitive = get_primitive(primitive).name
            except ValueError as err:
                raise ValueError(f"options['primitive']: {err}") from None
        colour = options.get("colour")
        if colour is None:
            colour = self.colours[int(rng.integers(len(self.colours)))]
        else:
            check_choice("options['colour']", colour, self.colours)
        violation = check_choice(
            "options['violation']", options.get("violation", self.violation), VIOLATIONS
        )
        occlusion = options.get("occlusion", self.occlusion)
        from_options = "occlusion" in options or "violation" in options
        try:
            if from_options:
                occlusion = self.settings.check_occlusion(occlusion, violation)
            self._plan = plan_episode(
                primitive,
                self.colours.index(colour),
                n_colours=len(self.colours),
                rng=rng,
                layout=self.layout,
                schedule=self.settings.schedule,
                noise_std=self.noise_std,
                occlusion=occlusion,
                violation=violation,
            )
        except ValueError as err:
            if not from_options:
                raise
            raise ValueError(f"bad reset options {given!r}: {err}") from None
        self._scene.restore()
        self._scene.client.set_time_step(self.dt / self._substeps)
        self._occluder_at = None
        self._k = 0
        self._scene.presenter.set_arm(self._plan.arm_q[0])
        self._sense()
        return self._get_obs(), self._get_info()

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Turn the head by ``action`` (velocity fraction), advance the presenter by ``dt``."""
        self._check_open()
        if self._plan is None:
            raise ResetNeeded("call reset() before step()")
        act = _action_array(action)
        if not np.isfinite(act).all():
            raise ValueError(f"action must be finite, got {action!r}")
        act = np.clip(act, -1.0, 1.0)
        if self._k >= self._plan.n_steps - 1:
            raise ResetNeeded("episode is over (truncated); call reset()")
        head = np.clip(
            np.array(self._scene.head) + act * self.max_head_speed * self.dt,
            self._head_low,
            self._head_high,
        )
        self._scene.set_head(head[0], head[1], sync=False)
        prev = self._k
        self._k += 1
        if self.presenter == "dynamic":
            self._drive_presenter(prev, self._k)
        else:
            self._scene.presenter.set_arm(self._plan.arm_q[self._k])
        self._sense()
        truncated = self._k >= self._plan.n_steps - 1
        return self._get_obs(), self._reward(), False, truncated, self._get_info()

    def render(self) -> np.ndarray | None:
        """``render_view="observer"``: the observer's image with the detections (or the true
        projection) drawn; ``"scene"``: a third-person view of both robots, the ball and the
        screen (for figures), at 4 x the camera's resolution."""
        if self.render_mode is None:
            gym.logger.warn(
                "You are calling render method without specifying any render mode. You can "
                'specify the render_mode at initialization, e.g. gym.make("NaoObserve-v0", '
                'render_mode="rgb_array")'
            )
            return None
        self._check_open()
        if self._plan is None:
            raise ResetNeeded("call reset() before render()")
        if self.settings.render_view == "scene":
            width, height = self.resolution
            return self._scene.render_scene(4 * width, 4 * height)
        image = self._image if self._image is not None else self._scene.render()
        if self.vision == "render":
            dets = self._dets
        else:
            assert self._view is not None
            found = self._view.visible
            dets = [
                Detection(found and i == self._colour_index, *self._view.px, 0)
                for i in range(len(self.colours))
            ]
        return draw_detections(image, dets, self._filters)

    def close(self) -> None:
        """Disconnect the simulator (idempotent); the env cannot be used afterwards."""
        self._closed = True
        scene = getattr(self, "_scene", None)
        if scene is not None:
            scene.close()
        super().close()

    # -- internals -------------------------------------------------------------------------
    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("this NaoObserveEnv is closed; make a new one")

    @property
    def plan(self) -> EpisodePlan | None:
        """The current episode's plan (every step's arm joints, ball, colour, occluder and
        the windows; ``None`` before the first ``reset``)."""
        return self._plan

    @property
    def _colour_index(self) -> int:
        assert self._plan is not None
        return int(self._plan.colour_index[self._k])

    def _drive_presenter(self, prev: int, cur: int) -> None:
        """Position control towards the interpolated joint targets for one env step."""
        assert self._plan is not None
        q0, q1 = self._plan.arm_q[prev], self._plan.arm_q[cur]
        for i in range(1, self._substeps + 1):
            self._scene.presenter.drive_arm(q0 + (q1 - q0) * (i / self._substeps))
            self._scene.client.step()

    def _sense(self) -> None:
        """Place ball and occluder for the current step and run the vision."""
        plan, scene, k = self._plan, self._scene, self._k
        assert plan is not None
        if self.presenter == "dynamic":
            self._ball = scene.presenter.ball_position()
        else:
            self._ball = plan.ball[k]
        scene.set_ball(self._ball)
        scene.set_ball_colour(self.colours[self._colour_index])
        occ = plan.occluder[k]
        if self._occluder_at is None or not np.array_equal(occ, self._occluder_at):
            scene.set_occluder(occ)
            self._occluder_at = occ
        self._view = scene.view_ball(self._ball)
        need_image = self.vision == "render" or self.obs_mode != "vector"
        self._image = scene.render() if need_image else None
        n = len(self.colours)
        vec = self._vector = np.zeros(3 * n + 2, dtype=np.float32)
        if self.vision == "render":
            assert self._image is not None
            self._dets = detect(self._image, self._filters)
            vec[: 2 * n] = encode(self._dets, *self.resolution)
            vec[2 * n : 3 * n] = [d.found for d in self._dets]
        elif self._view.visible:
            c = self._colour_index
            vec[: 2 * n] = encode_rows(self._view.uv[None], c, n)[0]
            vec[2 * n + c] = 1.0
        yaw, pitch = scene.head
        vec[3 * n :] = (
            2 * (np.array([yaw, pitch]) - self._head_low) / (self._head_high - self._head_low) - 1
        )
        np.clip(vec, self._vector_low, 1.0, out=vec)

    def _get_obs(self) -> Any:
        if self.obs_mode == "vector":
            return self._vector.copy()
        assert self._image is not None
        if self.obs_mode == "image":
            return self._image.copy()
        return {"vector": self._vector.copy(), "image": self._image.copy()}

    def _normalised_error(self) -> float | None:
        """|e| of the true ball centre (None behind the camera)."""
        assert self._view is not None
        pc = self._view.camera_point
        if pc[0] <= 1e-9:
            return None
        return math.hypot(pc[1] / pc[0] / _TAN_H, pc[2] / pc[0] / _TAN_V)

    def _reward(self) -> float:
        assert self._view is not None
        err = self._normalised_error()
        dist = 2.0 if err is None else min(err, 2.0)
        return float(-dist - (0.0 if self._view.in_image else 1.0))

    def _get_info(self) -> dict[str, Any]:
        plan, view = self._plan, self._view
        assert plan is not None and view is not None
        return {
            "ball_uv": view.uv.copy(),
            "ball_px": view.px.copy(),
            "visible": bool(view.visible),
            "occluded": bool(view.occluded),
            "fully_visible": bool(view.fully_visible),
            "primitive": plan.primitive,
            "colour": self.colours[self._colour_index],
            "violation": plan.violation,
            "violation_active": bool(0 <= plan.violation_step <= self._k),
            "occluder_in": not bool(plan.occluder_out[self._k]),
            "t": float(plan.times[self._k]),
            "step": self._k,
            "head": np.array(self._scene.head),
            "ball_world": np.array(self._ball, dtype=float),
        }


def _derive_from_settings() -> None:
    """The constructor's signature, the manual's argument list and the read-only attributes,
    all from :class:`EnvSettings` (``render_mode`` stays the plain attribute Gymnasium
    expects)."""
    params = [
        inspect.Parameter(
            f.name, inspect.Parameter.KEYWORD_ONLY, default=f.default, annotation=f.type
        )
        for f in dataclasses.fields(EnvSettings)
    ]
    init = NaoObserveEnv.__init__
    init.__signature__ = inspect.Signature(  # type: ignore[attr-defined]
        [inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD), *params],
        return_annotation=None,
    )
    NaoObserveEnv.__doc__ = (NaoObserveEnv.__doc__ or "").replace(
        "    {arguments}", describe(EnvSettings, indent="    ")
    )
    for f in dataclasses.fields(EnvSettings):
        if f.name == "render_mode":
            continue
        prop = property(operator.attrgetter(f"settings.{f.name}"), doc=f.metadata["help"])
        setattr(NaoObserveEnv, f.name, prop)


_SETTINGS = frozenset(f.name for f in dataclasses.fields(EnvSettings))
_derive_from_settings()
