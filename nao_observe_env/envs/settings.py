"""The env's settings as one frozen, validated value (pure numpy; no simulator import).

:class:`EnvSettings` holds every constructor keyword of
:class:`~nao_observe_env.envs.env.NaoObserveEnv`; the env exposes it as ``env.settings``. The
presenter's timing travels as one :class:`~nao_observe_env.geometry.primitives.Schedule`
(``settings.schedule``), and :meth:`EnvSettings.metadata` gives the plain-data record a
forward-model checkpoint stores (what :class:`~nao_observe_env.wrappers.ForwardModelObservation`
checks against the env it wraps).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from hpcommon.checks import check_choice, check_int, check_non_negative, check_positive
from hpcommon.settings import setting
from nao_observe_env.geometry.camera import check_resolution
from nao_observe_env.geometry.colours import COLOURS, get_colour
from nao_observe_env.geometry.episode import (
    DRAWN_OCCLUSIONS,
    VIOLATIONS,
    OcclusionWindow,
    plan_episode,
    resolve_occlusion,
)
from nao_observe_env.geometry.layout import DEFAULT_LAYOUT, SceneLayout
from nao_observe_env.geometry.primitives import PRIMITIVES, TIMINGS, Schedule, get_primitive

__all__ = ["OBS_MODES", "PRESENTERS", "VISIONS", "EnvSettings", "parse_resolution"]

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


def parse_resolution(text: str) -> tuple[int, int]:
    """``"160x120"`` -> (160, 120) (a command line's image size)."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"resolution must look like 160x120, got {text!r}") from None
    return width, height


def _names(name: str, value: object, lookup: Any) -> tuple[str, ...]:
    if not value or isinstance(value, str) or not isinstance(value, tuple | list):
        raise ValueError(f"{name} must be a non-empty tuple of names, got {value!r}")
    names = tuple(lookup(v).name for v in value)
    if len(set(names)) != len(names):
        raise ValueError(f"{name} must be distinct, got {value!r}")
    return names


@dataclass(frozen=True)
class EnvSettings:
    """Every setting of one :class:`~nao_observe_env.envs.env.NaoObserveEnv` (see its manual for
    what each does). Validated on construction; ``ValueError`` names the bad value."""

    vision: str = setting(
        "render",
        "'render' (the rendered camera and the paper's OpenCV colour thresholds) or "
        "'analytic' (the true projection, ray-tested for occlusion; 15-20 times faster)",
        VISIONS,
    )
    resolution: tuple[int, int] = setting(
        (160, 120),
        "4:3 camera image size (width, height)",
        parse=parse_resolution,
        show=lambda r: f"{r[0]}x{r[1]}",
        metavar="WxH",
    )
    dt: float = setting(0.2, "step = sampling period (s)")
    obs_mode: str = setting("vector", "the observation: 'vector', 'image' or 'dict'", OBS_MODES)
    presenter: str = setting(
        "kinematic",
        "'kinematic' (joint states set each step) or 'dynamic' (position control at 240 Hz: "
        "ceil(dt * 240) substeps; the ball is where the simulated hand really is)",
        PRESENTERS,
    )
    timing: str = setting("paper", "the presenter's timing preset", TIMINGS)
    render_mode: str | None = setting(None, "None or 'rgb_array'", RENDER_MODES, cli=False)
    render_view: str = setting(
        "observer",
        "'observer' (the camera image with the detection drawn) or 'scene' (a third-person "
        "view of both robots, the ball and the screen)",
        RENDER_VIEWS,
        cli=False,
    )
    primitives: tuple[str, ...] = setting(
        ("cosine", "square"),
        "motion primitives drawn at reset when the options name none",
        lambda: sorted(PRIMITIVES),
    )
    colours: tuple[str, ...] = setting(
        ("yellow", "green"),
        "colour filters in layer order (also the colours drawn at reset)",
        lambda: sorted(COLOURS),
    )
    occlusion: object = setting(
        None,
        "the default occlusion: None or 'none', 'random' (one 2-4 s window per started 40 s), "
        "'per_loop' (one window of 20-35 % of a loop in every loop), 'per_loop_long' (one 2-4 s "
        "window in every loop), or a list of (start_s, end_s) windows inside "
        "the episode; the screen must be able to hide the ball in each (checked)",
        cli=False,
    )
    violation: str | None = setting(
        "none",
        "the default violation, one of nao_observe_env.geometry.episode.VIOLATIONS (None: "
        "'none'); all but 'none' need an occlusion",
        VIOLATIONS,
        cli=False,
    )
    noise_std: float = setting(0.003, "presenter noise (m), in 3-D")
    loops: int = setting(1, "loops of the curve per episode")
    speed: float = setting(1.0, "presenter speed factor (divides its durations)")
    max_head_speed: float = setting(1.0, "head speed (rad/s) at action magnitude 1")
    layout: SceneLayout = setting(DEFAULT_LAYOUT, "the scene layout", cli=False)  # noqa: RUF009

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
            raise ValueError(f"dt / loops / speed: {err}") from None
        violation = "none" if self.violation is None else self.violation
        put(
            "violation",
            check_choice("violation", violation, VIOLATIONS),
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
        (``"none"``, one of :data:`DRAWN_OCCLUSIONS` or the windows).

        Checks what does not depend on the random draw (:func:`resolve_occlusion` with a
        fixed generator): windows fit the episode and each hides the ball at some step, a
        violation has two hidden steps in the first window, and the colour violation has a
        second colour.
        """
        windows, _ = resolve_occlusion(
            occlusion, violation, self.schedule, np.random.default_rng(0), len(self.colours)
        )
        if isinstance(occlusion, str) and occlusion in DRAWN_OCCLUSIONS:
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
