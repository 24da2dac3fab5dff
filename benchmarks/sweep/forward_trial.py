"""One sweep trial of the forward-model pretraining: ``nao-observe pretrain``'s recipe with
some :class:`~hprnnpb.FitConfig` fields changed, scored by its fill-in behind the screen.

The trial records the env's pretraining data (analytic vision, head still), trains with the
env timing's recipe (:data:`nao_observe_env.training.pretrain.RECIPES`) changed by the trial's
fields, and runs the online recogniser over development episodes: seeds from 20000 (the
occlusion benchmark evaluates on 10000 + i, so a sweep never tunes on those), every
primitive x colour. An env without occlusion of its own (``NaoObserve-v0``) gets episodes of
about 80 s with the occlusion benchmark's four windows of 1, 2, 4 and 8 s; an env with one
(``NaoObserveTracking-v0``: the screen hides the ball once per loop) keeps its own episodes.
Hold-last-seen runs on the same episodes as the reference a model must beat.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import time
from pathlib import Path
from typing import Any

from benchmarks.common.fill_in import Scores, draw_episode, rmse, score
from benchmarks.common.streams import record_stream
from benchmarks.common.trackers import HoldLast, OnlineHPRNNPB
from hprnnpb import FitConfig
from hprnnpb.inference.online import OnlineRecognizer
from nao_observe_env.envs.env import NaoObserveEnv
from nao_observe_env.training.pretrain import RECIPES, env_settings, pretrain

__all__ = ["DEFAULTS", "DEV_FIRST_SEED", "EPISODE_S", "forward_trial"]

#: The development episodes' first seed (the occlusion benchmark's start at 10000).
DEV_FIRST_SEED = 20_000
#: Shortest development episode (s): room for the four windows after 8 s visible each.
EPISODE_S = 80.0
#: The data and evaluation sizes a trial's config may change: pretraining recordings per
#: primitive x colour and their loops (``nao-observe pretrain``'s), development seeds.
DEFAULTS: dict[str, int] = {"per_class": 3, "loops": 3, "episodes": 2}


def forward_trial(config: dict[str, Any]) -> dict[str, Any]:
    """Pretrain a forward model with ``config`` and score its fill-in.

    :param config: ``env_id`` (``"NaoObserve-v0"``), ``seed`` (the model seed and the
        run's generator), any :class:`~hprnnpb.FitConfig` fields (the rest keep the env
        timing's recipe), and optionally the sizes in :data:`DEFAULTS`.
    :return: ``{"config", "goals": {"hidden_below_hold_last": bool}, "rmse_hidden_px",
        "rmse_visible_px", "hold_last_hidden_px", "final_loss", "epochs", "seconds"}``
        (plain data; pixels at 160 x 120 in the reference frame).
    """
    t0 = time.perf_counter()
    config = dict(config)
    sizes = {k: int(config.get(k, v)) for k, v in DEFAULTS.items()}
    env_id = str(config.get("env_id", "NaoObserve-v0"))
    settings = env_settings(env_id).replace(vision="analytic")
    recipe = RECIPES[settings.timing][0]
    fields = {k: v for k, v in config.items() if k in FitConfig.defaults()}
    fit_config = recipe.replace(**fields)
    with tempfile.TemporaryDirectory() as tmp:
        done = pretrain(
            env_id,
            out=Path(tmp) / "forward.pt",
            per_class=sizes["per_class"],
            loops=sizes["loops"],
            config=fit_config,
            progress=False,
            command="benchmarks.sweep --task forward",
        )
    own = settings.occlusion not in (None, "none")  # e.g. NaoObserveTracking-v0's "per_loop"
    kwargs = {f.name: getattr(settings, f.name) for f in dataclasses.fields(settings)} | {
        "violation": "none"
    }
    if not own:
        per_loop = settings.replace(loops=1, occlusion=None).schedule.duration_s
        kwargs |= {"occlusion": None, "loops": math.ceil(EPISODE_S / per_loop)}
    env = NaoObserveEnv(**kwargs)
    model = OnlineHPRNNPB(
        OnlineRecognizer.with_table(done.model, done.fit_result.pb, timing=done.timing)
    )
    ours, hold = Scores.empty(), Scores.empty()
    try:
        for i in range(sizes["episodes"]):
            seed = DEV_FIRST_SEED + i
            for prim in env.primitives:
                for colour in env.colours:
                    if own:
                        options = {"primitive": prim, "colour": colour}
                    else:
                        options = draw_episode(env, seed, prim, colour)
                    stream = record_stream(env, seed, options)
                    score(model, stream, env.dt, ours)
                    score(HoldLast(), stream, env.dt, hold)
    finally:
        env.close()
    hidden, reference = rmse(ours.hidden), rmse(hold.hidden)
    return {
        "config": config,
        "goals": {"hidden_below_hold_last": bool(hidden < reference)},
        "rmse_hidden_px": hidden,
        "rmse_visible_px": rmse(ours.visible),
        "hold_last_hidden_px": reference,
        "final_loss": float(done.fit_result.loss_history[-1]),
        "epochs": int(done.fit_result.epochs),
        "seconds": time.perf_counter() - t0,
    }
