"""Record the paper's data set from the simulated scene (one recording = one episode).

Each recording is one episode of :class:`~nao_observe_env.envs.env.NaoObserveEnv` with the
observer's head held still at its initial pose (zero actions): the observation of every step
is the vision pipeline's encoded input ``s^b(t)`` (one (u, v) layer per colour filter, zeros
where that filter saw nothing), including the observation at reset, so one "paper" loop at
dt 0.2 s gives 400 samples, as the analytic path does. Presenter noise and every other random
choice come from ``seed``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hpcommon.checks import check_int
from hpcommon.progress import progress_bar
from hprnnpb.data.dataset import SequenceDataset
from nao_observe_env.envs.env import NaoObserveEnv
from nao_observe_env.geometry.colours import get_colour
from nao_observe_env.geometry.primitives import get_primitive

__all__ = ["record_dataset", "record_episode"]


def record_episode(env: NaoObserveEnv, primitive: str, colour: str, seed: int) -> np.ndarray:
    """One recording: (T, 2k) float32 encoded observations with the head still.

    :param env: a vector-observation env (its colours fix the layer order).
    :param primitive: motion primitive of the presenter.
    :param colour: ball colour (one of ``env.colours``).
    :param seed: episode seed.
    """
    if env.obs_mode != "vector":
        raise ValueError(f"record_episode needs obs_mode='vector', got {env.obs_mode!r}")
    width = 2 * len(env.colours)
    obs, _ = env.reset(seed=seed, options={"primitive": primitive, "colour": colour})
    rows = [obs[:width]]
    still = np.zeros(2, dtype=np.float32)
    truncated = terminated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, _ = env.step(still)
        rows.append(obs[:width])
    return np.stack(rows).astype(np.float32)


def record_dataset(
    primitives: Sequence[str] = ("cosine", "square"),
    colours: Sequence[str] = ("yellow", "green"),
    per_class: int = 5,
    *,
    timing: str = "paper",
    dt: float = 0.2,
    loops: int = 1,
    vision: str = "render",
    resolution: tuple[int, int] = (160, 120),
    seed: int = 0,
    progress: bool = True,
    env_kwargs: dict | None = None,
) -> SequenceDataset:
    """Record ``per_class`` episodes of every primitive x colour (the paper: 5 x 2 x 2 = 20).

    :param primitives: motion primitives (labels' first part).
    :param colours: colour filters in layer order (the dataset's ``features``).
    :param per_class: recordings per (primitive, colour), >= 1.
    :param timing: presenter timing preset, "paper" or "smooth".
    :param dt: sampling period (s).
    :param loops: loops of the curve per recording.
    :param vision: "render" (TinyRenderer + HSV + moments) or "analytic" (projection).
    :param resolution: 4:3 camera image size.
    :param seed: seeds every recording (presenter noise).
    :param progress: show a progress bar (on a terminal only).
    :param env_kwargs: further :class:`~nao_observe_env.envs.env.NaoObserveEnv` keywords (e.g.
        ``speed``, ``noise_std``, ``layout``); the occlusion stays off.
    :return: a :class:`hprnnpb.data.dataset.SequenceDataset` with labels like "cosine,yellow".
    """
    per_class = check_int("per_class", per_class)
    primitives = tuple(get_primitive(p).name for p in primitives)
    colours = tuple(get_colour(c).name for c in colours)
    if not primitives or not colours:
        raise ValueError("primitives and colours must not be empty")
    env = NaoObserveEnv(
        **{
            **(env_kwargs or {}),
            "vision": vision,
            "resolution": resolution,
            "dt": dt,
            "timing": timing,
            "loops": loops,
            "primitives": primitives,
            "colours": colours,
            "occlusion": None,
            "violation": "none",
        }
    )
    seeds = np.random.default_rng(seed).integers(
        0, 2**31 - 1, size=len(primitives) * len(colours) * per_class
    )
    jobs = [(p, c) for p in primitives for c in colours for _ in range(per_class)]
    sequences, labels = [], []
    try:
        for (prim, colour), episode_seed in progress_bar(
            list(zip(jobs, seeds, strict=True)),
            desc="recording",
            unit="episode",
            enabled=progress,
        ):
            sequences.append(record_episode(env, prim, colour, int(episode_seed)))
            labels.append(f"{prim},{colour}")
    finally:
        env.close()
    return SequenceDataset(tuple(sequences), tuple(labels), colours, float(dt))
