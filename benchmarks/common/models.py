"""The model files a forward-model benchmark compares: the HP-RNNPB and the learned baselines
trained on its data, shipped or from a folder."""

from __future__ import annotations

import os
from pathlib import Path

from nao_observe_env.envs.settings import EnvSettings
from nao_observe_env.wrappers.pretrained import MODELS_DIR, baseline_path, find_forward_model

__all__ = ["model_paths"]


def model_paths(
    timing: str, folder: str | os.PathLike | None = None, *, family: bool = False
) -> dict[str, Path]:
    """The forward model and the learned baselines for ``timing``: the shipped ones that fit
    the paper's movements (``folder=None``), the shipped family models and the baselines
    trained on their data (``family=True``: ``forward_family_<timing>.pt``,
    ``elman_family_<timing>.pt``, ``gru_family_<timing>.pt``), or ``forward_<timing>.pt``,
    ``elman_<timing>.pt`` and ``gru_<timing>.pt`` in ``folder`` (what ``nao-observe
    pretrain --baselines`` writes)."""
    if folder is None and not family:
        settings = EnvSettings(vision="analytic", timing=timing)
        return {
            "hprnnpb": find_forward_model(settings),
            "elman": baseline_path("elman", timing),
            "gru": baseline_path("gru", timing),
        }
    infix = "_family" if family else ""
    root = Path(MODELS_DIR if family or folder is None else folder)
    paths = {
        kind: root / f"{stem}{infix}_{timing}.pt"
        for kind, stem in (("hprnnpb", "forward"), ("elman", "elman"), ("gru", "gru"))
    }
    for path in paths.values():
        if not path.exists():
            raise ValueError(
                f"{path} does not exist (make it with nao-observe pretrain --baselines)"
            )
    return paths
