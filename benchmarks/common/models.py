"""The model files a forward-model benchmark compares: the HP-RNNPB and the learned baselines
trained on its data, shipped or from a folder; and the recipe a shipped checkpoint records,
to train it again from another seed."""

from __future__ import annotations

import dataclasses
import os
import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from hprnnpb import FitConfig
from hprnnpb.inference.posterior import recognition_of
from nao_observe_env.envs.settings import EnvSettings
from nao_observe_env.training.pretrain import (
    FamilySpec,
    PretrainResult,
    data_path,
    pretrain,
    set_recognition,
)
from nao_observe_env.wrappers.pretrained import MODELS_DIR, baseline_path, find_forward_model

__all__ = ["QUICK_EPOCHS", "Recipe", "model_paths"]

#: A quick run's epochs (:meth:`Recipe.quick`).
QUICK_EPOCHS = 20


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


@dataclasses.dataclass(frozen=True)
class Recipe:
    """What a checkpoint of ``nao-observe pretrain`` records of how it was made: its env, data,
    network, fit settings and recognition, to train the same network again from another seed
    (:meth:`train`) on the same recordings."""

    env_id: str
    env_kwargs: dict[str, Any]
    data: dict[str, Any]
    config: FitConfig
    network: dict[str, Any]
    family: FamilySpec | None
    recognition: dict[str, Any]
    command: str | None

    @classmethod
    def of(cls, metadata: Mapping[str, Any]) -> Recipe:
        """The recipe a checkpoint's metadata records (:func:`hprnnpb.read_metadata`)."""
        spec = (metadata.get("data") or {}).get("family")
        return cls(
            env_id=metadata["env_id"],
            env_kwargs=dict(metadata["env_kwargs"]),
            data=dict(metadata["data"]),
            config=FitConfig.from_dict(metadata["fit"]),
            network={k: v for k, v in metadata["network"].items() if k != "n_features"},
            family=FamilySpec(**spec) if spec else None,
            recognition=recognition_of(metadata),
            command=metadata.get("command"),
        )

    def quick(self, movements: int | None = None) -> Recipe:
        """The same with :data:`QUICK_EPOCHS` epochs, one recording per class and the exact
        projection instead of the rendered camera (for the fast tests); with ``movements``,
        at most that many of a family's training members."""
        family = self.family
        if family is not None and movements is not None:
            family = dataclasses.replace(family, movements=min(family.movements, movements))
        return dataclasses.replace(
            self,
            family=family,
            config=self.config.replace(epochs=QUICK_EPOCHS),
            data={**self.data, "per_class": 1},
            env_kwargs={**self.env_kwargs, "vision": "analytic"},
        )

    def train(
        self,
        out: Path,
        seed: int,
        *,
        recordings: Path | None = None,
        baselines: bool = False,
        command: str,
    ) -> PretrainResult:
        """Train the recipe's network from ``seed`` into ``out`` (with ``baselines``, the
        learned baselines beside it) and give it the recipe's recognition.

        :param recordings: a data file of an earlier :meth:`train` (``data_path(out)`` of
            it): the same recordings are read back instead of recorded again.
        :param command: recorded in the checkpoint, before `` --seed SEED``.
        """
        out.parent.mkdir(parents=True, exist_ok=True)
        if recordings is not None:
            for suffix in (".npz", ".json"):
                shutil.copy(recordings.with_suffix(suffix), data_path(out).with_suffix(suffix))
        result = pretrain(
            self.env_id,
            self.env_kwargs,
            out=out,
            per_class=self.data["per_class"],
            loops=self.data["loops"],
            data_seed=self.data["seed"],
            config=self.config.replace(seed=seed),
            network=self.network,
            family=self.family,
            baselines=baselines,
            checkpoint_every=self.config.epochs,  # keeps the recordings for the next seed
            progress=False,
            command=f"{command}: {self.command} --seed {seed}",
        )
        if self.recognition:
            set_recognition(out, **self.recognition, command=command)
        return result
