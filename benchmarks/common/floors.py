"""Floors of a tracking id: what a head policy could reach with a perfect prediction.

Two privileged references run on the same seeded episodes as the policies. They read the
episode's plan (``env.unwrapped.plan``), which no policy sees, and steer the head with the
proportional controller of ``p_forward`` (:class:`~nao_observe_env.policies.tracking.
PController`), aimed at a known next position instead of a predicted one:

- ``oracle_next``: the ball's true position at the next step. What the controller and the
  head allow when nothing is mispredicted.
- ``oracle_curve``: the next position of the same episode without the presenter's noise (a
  twin env with ``noise_std=0`` on the same seed). A perfect model of the movement and its
  timing, blind to the noise. The presenter noise (:func:`nao_observe_env.geometry.
  primitives.sample_path`) is a fresh 3-D offset at each knot of the movement, and at the
  tracking ids' speed a knot comes every 1.3 steps, so what was seen of it says almost
  nothing about the offset behind the screen. A forward model can do better than this row
  only by predicting the presenter's noise.

They are floors of the task, not policies: neither can be shipped or trained, and neither
can run outside a benchmark.

On an id whose movements are held-out members of a movement family, in the smooth timing
(its default forward model records the family it was trained on), two more references ask
what the visible history allows, not what the plan says:

- ``family_gaussian``: the same controller aimed at the next position predicted by the
  linear-Gaussian model of the family (:mod:`benchmarks.common.family_gaussian`), its
  statistics taken from the recordings the id's default forward model was trained on (the
  same data: :func:`recorded_paths`, the closed movements among them).
- ``family_kinds``: the same with one Gaussian per kind of curve (the family members'
  recordings, grouped by :func:`~nao_observe_env.geometry.family.member_kind`), mixed by
  their posterior probabilities.

They see what a policy sees: the ball's (u, v) in the observation's seen colour layer and
the head's angles, from which the ball's 3-D position is the ray through (u, v) met with the
plane the presenter's curves lie in (:func:`~nao_observe_env.geometry.gaze.ray_plane_uv`, as
the forward-model wrapper's gaze frame does; the ball is off that plane by the presenter's
noise). They do not know where in its loop the movement is: each runs its components at
:data:`FAMILY_PHASE_OFFSETS` phase offsets and finds the offset from the history
(:class:`~benchmarks.common.family_gaussian.FamilyFilter`'s ``phase_offsets``). What they
are given (:data:`FAMILY_PRIVILEGES`) is the loop's duration (a forward model is trained at
the id's speed) and the presenter's ``noise_std`` as their observation noise. Neither is a
bound: a predictor that knew more of the family's make-up could do better still.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from benchmarks.common.episodes import metrics, run_episode
from benchmarks.common.family_gaussian import FamilyFilter, FamilyGaussian, FamilyMixture
from benchmarks.common.rl_stats import iqm_table
from hpcommon.encoding import decode
from nao_observe_env.envs.settings import EnvSettings
from nao_observe_env.geometry.family import member_kind
from nao_observe_env.geometry.gaze import camera_poses, project_uv, ray_plane_uv
from nao_observe_env.geometry.primitives import curve_parameter, get_primitive, is_closed
from nao_observe_env.policies.tracking import PController
from nao_observe_env.training.pretrain import record_training_data
from nao_observe_env.wrappers.pretrained import find_forward_model, read_metadata

__all__ = [
    "FAMILY_PHASE_OFFSETS",
    "FAMILY_PRIVILEGES",
    "FAMILY_REFERENCES",
    "FLOORS",
    "AimAt",
    "AimAtFilter",
    "family_movements",
    "floors",
    "noise_free_paths",
    "recorded_paths",
]

#: The privileged references (see the module's docstring).
FLOORS: tuple[str, ...] = ("oracle_next", "oracle_curve")
#: The history-only references of a family id (see the module's docstring).
FAMILY_REFERENCES: tuple[str, ...] = ("family_gaussian", "family_kinds")
#: What the family references are given that a policy's observation does not hold.
FAMILY_PRIVILEGES = "the loop's duration and the presenter's noise std"
#: Phase offsets each family reference runs its components at (it is not told where in its
#: loop the movement starts). With the offset known instead, the long id's development
#: episodes (seeds 20100-20139, priors from the noise-free curves) gave 2.61 / 2.32 deg
#: hidden, against 2.64 / 2.29 at 64 offsets and 2.65 (``family_gaussian``) at 32.
FAMILY_PHASE_OFFSETS = 64
#: Harmonics of :class:`~benchmarks.common.family_gaussian.FamilyGaussian`; 3 to 10 gave the
#: same fill-in within 2 % on the long id's development episodes (seeds 20100-20139).
FAMILY_HARMONICS = 6

#: How far (m, mean over the episode) the noise-free twin's ball may stray from the noisy
#: one's before the twin is taken for another episode: three times the mean length of a 3-D
#: offset of ``noise_std`` per axis (about 1.6 ``noise_std``).
_TWIN_TOLERANCE = 5.0


class _Aimed(gym.Wrapper):
    """A tracking env whose observation shows the ball, in the first colour layer, at a
    target the subclass gives for the next step (in the present camera); every other entry
    is zero. Subclasses give :meth:`_begin` (after each reset) and :meth:`_target`."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._k = len(env.unwrapped.colours)

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._begin()
        return self._aimed(obs, info), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._aimed(obs, info), reward, terminated, truncated, info

    def _begin(self) -> None:
        """A new episode has just been reset."""

    def _target(
        self, obs: np.ndarray, info: Mapping[str, Any], camera: tuple[np.ndarray, np.ndarray]
    ) -> np.ndarray:
        """The world position (3,) to aim at, for the step after ``info["step"]`` (``obs``:
        the env's observation at that step; ``camera``: its camera's rotation and position,
        :func:`~nao_observe_env.geometry.gaze.camera_poses`)."""
        raise NotImplementedError

    def _aimed(self, obs: np.ndarray, info: Mapping[str, Any]) -> np.ndarray:
        camera = camera_poses(np.asarray(info["head"], dtype=float), self.env.unwrapped.layout)
        target = self._target(obs, info, camera)
        rotation, position = camera
        out = np.zeros_like(obs)
        out[0:2] = project_uv(target, rotation, position)
        out[2 * self._k] = 1.0
        return out


class AimAt(_Aimed):
    """Replaces a tracking env's observation with one in which the ball is seen, in the first
    colour layer, where a given path puts it at the next step (in the present camera); every
    other entry is zero.

    :param env: a plain tracking env (its observation: k (u, v) pairs, k seen flags, the head).
    :param path: ``path(env)`` -> (T, 3) world positions of the episode just reset, one per
        step; called after each ``reset``.
    """

    def __init__(self, env: gym.Env, path: Callable[[gym.Env], np.ndarray]) -> None:
        super().__init__(env)
        self._path_of = path
        self._path = np.zeros((1, 3))

    def _begin(self) -> None:
        self._path = np.asarray(self._path_of(self.env), dtype=float)

    def _target(
        self, obs: np.ndarray, info: Mapping[str, Any], camera: tuple[np.ndarray, np.ndarray]
    ) -> np.ndarray:
        return self._path[min(int(info["step"]) + 1, len(self._path) - 1)]


class AimAtFilter(_Aimed):
    """:class:`AimAt` with the target predicted online from the observation: at every step
    whose observation sees the ball (its first seen colour layer), ``gaussian`` takes in the
    point where the ray through the ball's (u, v) meets the presenter's curves' plane
    (:func:`~nao_observe_env.geometry.gaze.ray_plane_uv`, in the camera of the head's angles);
    the wrapper aims at its prediction for the next step. The phase it gives the filter is
    the curve parameter of the step's time since the episode began
    (:func:`~nao_observe_env.geometry.primitives.curve_parameter`); a filter with
    ``phase_offsets`` takes it as known up to a constant.

    :param env: a plain tracking env whose movements are closed, in the smooth timing.
    :param gaussian: the filter, reset with each episode.
    """

    def __init__(self, env: gym.Env, gaussian: FamilyFilter) -> None:
        super().__init__(env)
        self._filter = gaussian
        schedule = env.unwrapped.settings.schedule
        # the curve parameter of every step of an episode (the schedule fixes them)
        self._phases = curve_parameter(schedule.times(), schedule.loop_s)

    def _begin(self) -> None:
        self._filter.reset()

    def _target(
        self, obs: np.ndarray, info: Mapping[str, Any], camera: tuple[np.ndarray, np.ndarray]
    ) -> np.ndarray:
        k = int(info["step"])
        seen = np.flatnonzero(np.asarray(obs)[2 * self._k : 3 * self._k] > 0.5)
        if seen.size:
            layer = int(seen[0])
            uv = np.asarray(obs[2 * layer : 2 * layer + 2], dtype=float)
            world = ray_plane_uv(uv, *camera, self.env.unwrapped.layout)
            if np.isfinite(world).all():
                self._filter.update(float(self._phases[k]), world)
        return self._filter.predict(float(self._phases[min(k + 1, len(self._phases) - 1)]))


def family_movements(env: gym.Env) -> list[str] | None:
    """The closed movements that ``env``'s default forward model was trained on, or ``None``
    where the family references do not apply: ``env``'s movements are not all family members
    or its timing is not ``"smooth"`` (the references need the position to be a function of
    the loop phase), no shipped forward model fits ``env``, or that model was not trained on
    a movement family (``metadata["data"]["family"]``)."""
    found = _family_model(env)
    if found is None:
        return None
    return [p for p in found[1]["env"]["primitives"] if is_closed(get_primitive(p))]


def _family_model(env: gym.Env) -> tuple[str, dict[str, Any]] | None:
    """The path and metadata of ``env``'s default forward model where the family references
    apply (see :func:`family_movements`), else ``None``."""
    settings = env.unwrapped.settings
    if settings.timing != "smooth" or any(member_kind(p) is None for p in settings.primitives):
        return None
    try:
        path = find_forward_model(settings)
    except ValueError:  # no shipped model fits these settings: no family to take
        return None
    metadata = read_metadata(path)
    if not metadata.get("data", {}).get("family"):
        return None
    return str(path), metadata


@functools.lru_cache(maxsize=4)
def recorded_paths(
    path: str, settings: EnvSettings
) -> tuple[tuple[str, np.ndarray, np.ndarray], ...]:
    """``(movement, phases, world points)`` of every recording of a closed movement in the
    training data of the forward model at ``path`` (recorded again with its seed, analytic
    vision, in ``settings``' scene): the points where each row's ray through its (u, v), in
    the head-still reference camera, meets the curves' plane, at the curve parameter of the
    row's time (every recording starts at the start of a loop)."""
    metadata = read_metadata(path)
    own = tuple(p for p in metadata["env"]["primitives"] if member_kind(p) is None)
    data = record_training_data(
        metadata, settings.replace(primitives=own, vision="analytic", occlusion="none")
    )
    layout = settings.layout
    rotation, position = camera_poses(
        np.array([layout.initial_head_yaw, layout.initial_head_pitch]), layout
    )
    out = []
    for rows, label in zip(data.sequences, data.labels, strict=True):
        movement = label.split(",")[0]
        if not is_closed(get_primitive(movement)):
            continue
        world = ray_plane_uv(decode(rows)[0], rotation, position, layout)
        phases = curve_parameter(np.arange(len(rows)) * data.dt, settings.schedule.loop_s)
        keep = np.isfinite(world).all(axis=1)
        out.append((movement, phases[keep], world[keep]))
    return tuple(out)


def _family_filters(env: gym.Env) -> dict[str, FamilyFilter]:
    """The filters of :data:`FAMILY_REFERENCES` for ``env`` (none for an id without a family):
    their priors from the recordings the forward model was trained on."""
    found = _family_model(env)
    if found is None:
        return {}
    settings = env.unwrapped.settings
    sigma = max(float(env.unwrapped.noise_std), 1e-4)
    paths = recorded_paths(found[0], settings)
    gaussian = FamilyGaussian.from_paths([(p, w) for _, p, w in paths], harmonics=FAMILY_HARMONICS)
    groups: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for movement, p, w in paths:
        kind = member_kind(movement)
        if kind is not None:
            groups.setdefault(kind, []).append((p, w))
    kinds = FamilyMixture.from_paths(groups, harmonics=FAMILY_HARMONICS)
    return {
        name: prior.filter(sigma, phase_offsets=FAMILY_PHASE_OFFSETS)
        for name, prior in (("family_gaussian", gaussian), ("family_kinds", kinds))
    }


def noise_free_paths(twin: gym.Env) -> Callable[[gym.Env], np.ndarray]:
    """``path(env)`` for :class:`AimAt`: the ball of ``env``'s episode without presenter noise,
    from ``twin``, the same env made with ``noise_std=0`` (reset here on the same seed).

    :raises ValueError: (from ``path``) when the twin's episode is not the same movement and
        colour, or strays from it by more than the noise allows.
    """

    def path(env: gym.Env) -> np.ndarray:
        plan = env.unwrapped.plan
        seed = env.unwrapped.np_random_seed
        twin.reset(seed=seed)
        clean = twin.unwrapped.plan
        noise = float(env.unwrapped.noise_std)
        stray = float(np.linalg.norm(plan.ball - clean.ball, axis=1).mean())
        if (
            clean.primitive != plan.primitive
            or not np.array_equal(clean.colour_index, plan.colour_index)
            or stray > _TWIN_TOLERANCE * max(noise, 1e-6)
        ):
            raise ValueError(
                f"the noise-free twin of episode seed {seed} is another episode ({clean.primitive} "
                f"against {plan.primitive}, {1000 * stray:.1f} mm apart): the env's plan no longer "
                "draws the movement before the noise"
            )
        return clean.ball

    return path


def floors(env_id: str, n: int, first_seed: int, **env_kwargs: Any) -> dict[str, dict[str, Any]]:
    """Both references of :data:`FLOORS`, and those of :data:`FAMILY_REFERENCES` where
    :func:`family_movements` finds a family, on ``n`` seeded episodes of ``env_id`` (from
    ``first_seed``): ``{name: {metric: mean over the episodes, "iqm": {...}, "ci95": {...}}}``
    with the metrics of :func:`benchmarks.common.episodes.metrics`, and their IQM and 95 %
    bootstrap interval over the episodes (:func:`benchmarks.common.rl_stats.iqm_ci`).

    :param env_kwargs: go to ``gym.make`` (``vision`` defaults to ``"analytic"``: the
        references do not look at the image).
    """
    env_kwargs.setdefault("vision", "analytic")
    env = gym.make(f"nao_observe_env:{env_id}", **env_kwargs)
    twin = gym.make(f"nao_observe_env:{env_id}", **{**env_kwargs, "noise_std": 0.0})
    controller = PController("centroid")
    try:
        # every reference wraps the same env: each episode is reset on its own seed
        aimed: dict[str, _Aimed] = {
            "oracle_next": AimAt(env, lambda e: e.unwrapped.plan.ball),
            "oracle_curve": AimAt(env, noise_free_paths(twin)),
        }
        aimed |= {name: AimAtFilter(env, f) for name, f in _family_filters(env).items()}
        return {
            name: _row([run_episode(controller, wrapper, first_seed + i) for i in range(n)])
            for name, wrapper in aimed.items()
        }
    finally:
        env.close()
        twin.close()


def _row(episodes: list[dict[str, np.ndarray]]) -> dict[str, Any]:
    """The metrics over ``episodes``, with each one's IQM and 95 % interval over them."""
    row: dict[str, Any] = dict(metrics(episodes))
    per_episode = [metrics([ep]) for ep in episodes]
    scores = {key: np.array([m[key] for m in per_episode], dtype=float) for key in row}
    # the episodes resampled (no seeds to stratify over: each is one "run")
    iqm, ci95 = iqm_table(
        {k: v[np.isfinite(v)][:, None] for k, v in scores.items() if np.isfinite(v).any()}
    )
    return {**row, "iqm": iqm, "ci95": ci95}
