"""Shared fixtures: tiny, fast problems for the model's modes."""

from __future__ import annotations

import numpy as np
import pytest
import torch


@pytest.fixture(autouse=True)
def _one_thread() -> None:
    """Tiny matrices: one thread is fastest and keeps timings stable on 2 cores."""
    torch.set_num_threads(1)


def toy_sequences(n_per_class: int = 2, length: int = 12, seed: int = 0):
    """Two colours x two movements of short (u, v) curves in the paper's encoding."""
    rng = np.random.default_rng(seed)
    seqs, labels = [], []
    t = np.linspace(0, 2 * np.pi, length)
    for movement in ("line", "wave"):
        for layer, colour in enumerate(("yellow", "green")):
            for _ in range(n_per_class):
                u = 0.3 + 0.4 * t / t[-1] + rng.normal(0, 0.005, length)
                v = 0.5 + (0.15 * np.sin(t) if movement == "wave" else 0.0 * t)
                x = np.zeros((length, 4), dtype=np.float32)
                x[:, 2 * layer] = u
                x[:, 2 * layer + 1] = v
                seqs.append(x)
                labels.append(f"{movement},{colour}")
    return seqs, labels


@pytest.fixture
def toy():
    return toy_sequences()


@pytest.fixture
def toy_dataset():
    """:func:`toy_sequences` as a :class:`hprnnpb.SequenceDataset`."""
    from hprnnpb import SequenceDataset

    seqs, labels = toy_sequences()
    return SequenceDataset(tuple(seqs), tuple(labels), ("yellow", "green"), 0.2)


@pytest.fixture(scope="session")
def trained():
    """A small model fitted to :func:`toy_sequences`: (model, fit result, sequences)."""
    from hprnnpb import HPRNNPB, HPConfig, fit

    torch.set_num_threads(1)
    seqs, labels = toy_sequences()
    model = HPRNNPB(HPConfig(n_dorsal=8, n_ventral=8), seed=0)
    result = fit(model, seqs, labels, epochs=400, seed=0, progress=False, pb_lr=0.05)
    return model, result, seqs
