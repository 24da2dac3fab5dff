"""New shapes and colours (not the paper's): does ``fit`` with its defaults keep closed-loop
generation bounded on data it was not tuned on?

Two movements of our own in the paper's coordinates (a figure eight and a triangle, both in
the paper's 16 x 8 cm band), three colour layers (red, blue, purple), the paper's timing
resampled to 1 s as in the reproduction, 3 recordings per class. For each model seed the
network (k = 3) is trained with ``fit(model, sequences, labels)`` and nothing else set;
closed-loop generation from the first step is scored on the training sequences (with their
learned PB) and on new recordings (with the recognised PB). Goal: median MSE <= 5e-3 and
worst <= 5e-2 on both, for every seed.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from hprnnpb import HPRNNPB, HPConfig, SequenceDataset, encode, fit, generate, recognize
from nao_observe_env.geometry.family import HELD_OUT_SHAPES, figure_eight, triangle

__all__ = [
    "NOVEL_COLOURS",
    "NOVEL_PRIMITIVES",
    "figure_eight",
    "novel_dataset",
    "novel_shapes",
    "triangle",
]

NOVEL_COLOURS: tuple[str, ...] = ("red", "blue", "purple")
MEDIAN_GOAL, WORST_GOAL = 5e-3, 5e-2


NOVEL_PRIMITIVES = HELD_OUT_SHAPES  # the figure eight and the triangle


def novel_dataset(per_class: int, seed: int) -> SequenceDataset:
    """Recordings of the new movements in the three new colour layers (1 s sampling)."""
    from benchmarks.paper.experiment import RESAMPLE, SAMPLE_OFFSET
    from nao_observe_env.geometry.analytic import observe_trajectory
    from nao_observe_env.geometry.primitives import PRIMITIVES, register_primitive

    added = [name for name in NOVEL_PRIMITIVES if name not in PRIMITIVES]
    for name in added:  # registered only while recording, so the registry stays as it was
        register_primitive(name, NOVEL_PRIMITIVES[name])
    rng = np.random.default_rng(seed)
    seqs, labels = [], []
    try:
        for prim in NOVEL_PRIMITIVES:
            for layer, colour in enumerate(NOVEL_COLOURS):
                for _ in range(per_class):
                    uv, in_view = observe_trajectory(prim, timing="paper", dt=0.2, rng=rng)
                    if not in_view.all():
                        raise RuntimeError(f"a {prim} trajectory leaves the observer's image")
                    rows = encode(uv, layer, len(NOVEL_COLOURS))[SAMPLE_OFFSET::RESAMPLE]
                    seqs.append(rows)
                    labels.append(f"{prim},{colour}")
    finally:
        for name in added:
            PRIMITIVES.pop(name, None)
    return SequenceDataset(tuple(seqs), tuple(labels), NOVEL_COLOURS, 0.2 * RESAMPLE)


def _mse(model: HPRNNPB, pb, seqs: Sequence[np.ndarray]) -> list[float]:
    return [
        float(np.mean((generate(model, pb[i], x[:1], len(x) - 1) - x[1:]) ** 2))
        for i, x in enumerate(seqs)
    ]


def novel_shapes(
    seeds: Sequence[int] = (0, 1, 2), epochs: int | None = None, **fit_overrides: Any
) -> dict[str, Any]:
    """Train with ``fit``'s defaults on the new data for each seed; closed-loop MSEs.

    :param seeds: model seeds; each is also the run's :attr:`~hprnnpb.FitConfig.seed`, which
        draws the restarts.
    :param epochs: ``fit``'s epochs (default: its default).
    :param fit_overrides: further :class:`~hprnnpb.FitConfig` fields (tests use small ones).
    """
    train, test = novel_dataset(3, seed=100), novel_dataset(1, seed=101)
    rows = []
    for seed in seeds:
        t0 = time.perf_counter()
        model = HPRNNPB(HPConfig(n_features=len(NOVEL_COLOURS)), seed=seed)
        # the seed of the restarts too: FitConfig.seed draws every restart after the first
        kwargs = {**fit_overrides, "seed": int(seed)}
        if epochs is not None:
            kwargs["epochs"] = epochs
        result = fit(model, list(train.sequences), list(train.labels), progress=False, **kwargs)
        trained = _mse(model, result.pb, train.sequences)
        recognised = recognize(model, list(test.sequences))
        new = _mse(model, recognised, test.sequences)
        rows.append(
            {
                "seed": int(seed),
                "train_median": float(np.median(trained)),
                "train_worst": float(np.max(trained)),
                "new_median": float(np.median(new)),
                "new_worst": float(np.max(new)),
                "seconds": time.perf_counter() - t0,
            }
        )
    met = all(
        r[f"{k}_median"] <= MEDIAN_GOAL and r[f"{k}_worst"] <= WORST_GOAL
        for r in rows
        for k in ("train", "new")
    )
    return {
        "primitives": list(NOVEL_PRIMITIVES),
        "colours": list(NOVEL_COLOURS),
        "train_sequences": len(train),
        "new_sequences": len(test),
        "seeds": rows,
        "goal": {"median_le": MEDIAN_GOAL, "worst_le": WORST_GOAL, "met": met},
    }
