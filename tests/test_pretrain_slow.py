"""A short re-run of the forward-model pretraining predicts comparably to the shipped model
(slow: the shipped artefacts are reproducible with the project's own command)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from benchmarks.common.fill_in import Scores, score
from benchmarks.common.streams import record_stream
from benchmarks.common.trackers import OnlineHPRNNPB
from hprnnpb import load
from hprnnpb.inference.online import OnlineRecognizer
from nao_observe_env.envs.env import NaoObserveEnv
from nao_observe_env.training.pretrain import RECIPES, pretrain
from nao_observe_env.wrappers.pretrained import find_forward_model


def _hidden_rmse(checkpoint, streams) -> float:
    tracker = OnlineHPRNNPB(OnlineRecognizer.from_checkpoint(checkpoint))  # event time if any
    scores = Scores.empty()
    for stream in streams:  # record_stream keeps the windows asked for
        score(tracker, stream, 0.2, scores)
    return float(np.sqrt(np.mean(scores.hidden)))


@pytest.mark.slow
@pytest.mark.parametrize("timing", ["smooth", "paper"])
def test_a_short_pretraining_predicts_like_the_shipped_model(tmp_path: Path, timing: str) -> None:
    torch.set_num_threads(1)
    config = RECIPES[timing][0]  # the shipped recipe, on two thirds of its data
    out = tmp_path / f"forward_{timing}.pt"
    pretrain(
        "NaoObserve-v0",
        {"timing": timing, "vision": "analytic"},
        out=out,
        per_class=2,
        loops=3,
        config=config,
        progress=False,
        command="test",
    )
    assert (load(out).metadata["dwell_timing"] is None) == (timing == "smooth")
    env = NaoObserveEnv(vision="analytic", timing=timing, loops={"smooth": 3, "paper": 1}[timing])
    windows = [(12.0, 14.0), (26.0, 30.0), (38.0, 42.0)]
    streams = []
    for seed in range(40_000, 40_004):
        options = {"primitive": ("cosine", "square")[seed % 2], "occlusion": windows}
        streams.append(record_stream(env, seed, options))
    env.close()
    fresh = _hidden_rmse(load(out), streams)
    shipped = _hidden_rmse(load(find_forward_model(env.settings)), streams)
    assert fresh <= 1.5 * shipped + 1.0, (fresh, shipped)
