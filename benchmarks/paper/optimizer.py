"""The paper optimizer's study (``python -m benchmarks.paper_optimizer``): the rule as printed
and with one change each, on the reproduction's analytic training data."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from benchmarks.paper.experiment import Settings, experiment_data
from hprnnpb import HPRNNPB, HPConfig, fit
from hprnnpb.evaluation.metrics import pb_separation

__all__ = ["VARIANTS", "run_variant"]

VARIANTS: tuple[str, ...] = ("literal", "bounded_gamma", "clipped_weights")


def run_variant(name: str, epochs: int, gamma_max: float, seed: int = 2) -> dict[str, Any]:
    """One paper-optimizer run of ``name`` on the reproduction's training data."""
    data = experiment_data("analytic", Settings(), quiet=True).train
    change = {"bounded_gamma": {"pb_gamma_max": gamma_max}, "clipped_weights": {"grad_clip": 1.0}}
    config = (
        Settings(model_seed=seed)
        .fit_config("paper")
        .replace(epochs=epochs, max_seconds=None, **change.get(name, {}))
    )
    model = HPRNNPB(HPConfig(n_features=data.n_features), seed=seed)
    t0 = time.perf_counter()
    result = fit(model, list(data.sequences), list(data.labels), config, progress=False)
    history = np.array(result.loss_history)
    sep = pb_separation(result.pb.numpy(), data.labels)
    return {
        "config": {
            k: v
            for k, v in config.to_dict().items()
            if k in ("optimizer", "pb_gamma_max", "grad_clip", "input_noise", "seed")
        },
        "epochs": result.epochs,
        "diverged": result.diverged,
        "lowest_cost": float(history.min()) if history.size else float("nan"),
        "lowest_at": int(history.argmin()) if history.size else -1,
        "final_cost": result.final_loss,
        "colour": {"unit": sep["colour"]["unit"], "score": sep["colour"]["score"]},
        "movement": {"unit": sep["movement"]["unit"], "score": sep["movement"]["score"]},
        "seconds": time.perf_counter() - t0,
        "cost_every_100": history[::100].tolist(),
    }
