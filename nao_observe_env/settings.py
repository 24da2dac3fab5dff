"""The env's settings as one frozen, validated value (pure numpy; no simulator import).

:class:`EnvSettings` holds every constructor keyword of
:class:`~nao_observe_env.env.NaoObserveEnv`; the env exposes it as ``env.settings``. The
presenter's timing travels as one :class:`~nao_observe_env.primitives.Schedule`
(``settings.schedule``), and :meth:`EnvSettings.metadata` gives the plain-data record a
forward-model checkpoint stores (what :class:`~nao_observe_env.wrappers.ForwardModelObservation`
checks against the env it wraps).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from nao_observe_env.camera import check_resolution
from nao_observe_env.checks import check_choice, check_int, check_non_negative, check_positive
from nao_observe_env.episode import OcclusionWindow, plan_episode, resolve_occlusion
from nao_observe_env.layout import DEFAULT_LAYOUT, SceneLayout
from nao_observe_env.primitives import TIMINGS, Schedule, get_primitive
from nao_observe_env.vision import get_colour

__all__ = ["OBS_MODES", "PRESENTERS", "VISIONS", "EnvSettings"]

#: Vision paths: the rendered camera + OpenCV pipeline, or the analytic projection.
VISIONS: tuple[str, ...] = ("render", "analytic")
#: Observation modes.
OBS_MODES: tuple[str, ...] = ("vector", "image", "dict")
#: Presenter control: joint states set each step, or position control at 240 Hz.
PRESENTERS: tuple[str, ...] = ("kinematic", "dynamic")
#: Render modes.
RENDER_MODES: tuple[str, ...] = ("rgb_array",)
#: ``render_view`` values: the observer's camera, or a third-person view of the scene.
RENDER_VIEWS: tuple[str, ...] = ("observer", "scene")


def _names(name: str, value: object, lookup: Any) -> tuple[str, ...]:
    if not value or isinstance(value, str) or not isinstance(value, tuple | list):
        raise ValueError(f"{name} must be a non-empty tuple of names, got {value!r}")
    names = tuple(lookup(v).name for v in value)
    if len(set(names)) != len(names):
        raise ValueError(f"{name} must be distinct, got {value!r}")
    return names


@dataclass(frozen=True)
class EnvSettings:
    """Every setting of one :class:`~nao_observe_env.env.NaoObserveEnv` (see its manual for
    what each does). Validated on construction; ``ValueError`` names the bad value."""

    vision: str = "render"
    resolution: tuple[int, int] = (160, 120)
    dt: float = 0.2
    obs_mode: str = "vector"
    presenter: str = "kinematic"
    timing: str = "paper"
    render_mode: str | None = None
    render_view: str = "observer"
    primitives: tuple[str, ...] = ("cosine", "square")
    colours: tuple[str, ...] = ("yellow", "green")
    occlusion: object = None
    violation: str | None = "none"
    noise_std: float = 0.003
    loops: int = 1
    speed: float = 1.0
    max_head_speed: float = 1.0
    layout: SceneLayout = field(default=DEFAULT_LAYOUT)

    def __post_init__(self) -> None:
        def put(name: str, value: object) -> None:
            object.__setattr__(self, name, value)

        check_choice("vision", self.vision, VISIONS)
        check_choice("obs_mode", self.obs_mode, OBS_MODES)
        check_choice("presenter", self.presenter, PRESENTERS)
        check_choice("timing", self.timing, TIMINGS)
        if self.render_mode is not None:
            check_choice("render_mode", self.render_mode, RENDER_MODES)
        check_choice("render_view", self.render_view, RENDER_VIEWS)
        put("resolution", check_resolution(self.resolution))
        put("dt", check_positive("dt", self.dt))
        put("primitives", _names("primitives", self.primitives, get_primitive))
        put("colours", _names("colours", self.colours, get_colour))
        put("noise_std", check_non_negative("noise_std", self.noise_std))
        put("loops", check_int("loops", self.loops))
        put("speed", check_positive("speed", self.speed))
        put("max_head_speed", check_positive("max_head_speed", self.max_head_speed))
        if not isinstance(self.layout, SceneLayout):
            raise ValueError(f"layout must be a SceneLayout, got {self.layout!r}")
        try:
            self.schedule  # noqa: B018 - validates dt / loops / speed together
        except ValueError as err:
            raise ValueError(f"dt / loops / speed give no episode: {err}") from None
        violation = "none" if self.violation is None else self.violation
        put(
            "violation",
            check_choice("violation", violation, ("none", "colour", "jump_curve", "jump_off")),
        )
        put("occlusion", self.check_occlusion(self.occlusion, self.violation))
        if isinstance(self.occlusion, tuple):
            # Given windows: check now that the screen can hide every (noise-free) curve.
            for prim in self.primitives:
                plan_episode(
                    prim,
                    0,
                    n_colours=len(self.colours),
                    rng=np.random.default_rng(0),
                    layout=self.layout,
                    schedule=self.schedule,
                    noise_std=0.0,
                    occlusion=self.occlusion,
                    violation=self.violation,
                )

    @property
    def schedule(self) -> Schedule:
        """The presenter's timing (preset, dt, loops, speed) as one value."""
        return Schedule(self.timing, self.dt, self.loops, self.speed)

    def check_occlusion(
        self, occlusion: object, violation: str
    ) -> str | tuple[OcclusionWindow, ...]:
        """Validate an occlusion setting against these episodes; returns it normalised
        (``"none"``, ``"random"``, ``"per_loop"`` or the windows).

        Checks what does not depend on the random draw (:func:`resolve_occlusion` with a
        fixed generator): windows fit the episode and each hides the ball at some step, a
        violation has two hidden steps in the first window, and the colour violation has a
        second colour.
        """
        windows, _ = resolve_occlusion(
            occlusion, violation, self.schedule, np.random.default_rng(0), len(self.colours)
        )
        if isinstance(occlusion, str) and occlusion in ("random", "per_loop"):
            return occlusion
        return tuple(windows) if windows else "none"

    def replace(self, **changes: Any) -> EnvSettings:
        """A copy with some settings changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def metadata(self) -> dict[str, Any]:
        """Plain data describing these episodes, for a forward model's checkpoint."""
        occ = self.occlusion
        return {
            "timing": self.timing,
            "dt": self.dt,
            "loops": self.loops,
            "speed": self.speed,
            "colours": list(self.colours),
            "primitives": list(self.primitives),
            "resolution": list(self.resolution),
            "vision": self.vision,
            "noise_std": self.noise_std,
            "occlusion": occ if isinstance(occ, str) else [[w.start_s, w.end_s] for w in occ],
            "layout": {
                f.name: getattr(self.layout, f.name) for f in dataclasses.fields(SceneLayout)
            },
        }
