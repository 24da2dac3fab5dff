"""Exact resume of training: in-process, after a real SIGKILL, and refusals of foreign
training checkpoints."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from hprnnpb import HPRNNPB, CheckpointError, HPConfig, fit
from hprnnpb.cli.main import main as cli_main

from .conftest import toy_sequences

SMALL = HPConfig(n_dorsal=8, n_ventral=8)
RECIPE = dict(  # extended on resume (15 -> 40 epochs): no schedule that depends on epochs
    epochs=40,
    lr_anneal=0.0,
    seed=3,
    input_noise=0.05,
    closed_loop=0.3,
    closed_loop_span=(2, 4),
    patience=100,
    stop_on_divergence=True,
)


def _same(m1: HPRNNPB, r1, m2: HPRNNPB, r2) -> None:
    assert r1.loss_history == r2.loss_history and r1.epochs == r2.epochs
    for (k, a), b in zip(m1.state_dict().items(), m2.state_dict().values(), strict=True):
        assert torch.equal(a, b), k
    assert torch.equal(r1.pb.rho_d, r2.pb.rho_d) and torch.equal(r1.pb.rho_v, r2.pb.rho_v)


@pytest.mark.parametrize("optimizer", ["adam", "paper"])
def test_resume_is_bitwise_equal_to_an_uninterrupted_run(tmp_path: Path, optimizer: str) -> None:
    seqs, labels = toy_sequences()
    kw = {**RECIPE, "optimizer": optimizer}
    m1 = HPRNNPB(SMALL, seed=0)
    r1 = fit(m1, seqs, labels, progress=False, **kw)
    ck = tmp_path / "run.resume.pt"
    part = HPRNNPB(SMALL, seed=0)
    fit(
        part,
        seqs,
        labels,
        progress=False,
        checkpoint=ck,
        checkpoint_every=7,
        **{**kw, "epochs": 15},
    )
    m2 = HPRNNPB(SMALL, seed=5)  # the weights come from the checkpoint
    r2 = fit(m2, seqs, labels, progress=False, resume=ck, **kw)
    _same(m1, r1, m2, r2)


def test_a_foreign_training_checkpoint_is_refused_naming_what_differs(tmp_path: Path) -> None:
    seqs, labels = toy_sequences()
    ck = tmp_path / "ck.pt"
    fit(
        HPRNNPB(SMALL, seed=0),
        seqs,
        labels,
        progress=False,
        checkpoint=ck,
        checkpoint_every=2,
        epochs=4,
        lr_anneal=0.0,  # extended to 6 epochs below
    )
    with pytest.raises(
        CheckpointError, match=r"another model config.*n_dorsal: checkpoint 8, now 9"
    ):
        fit(
            HPRNNPB(HPConfig(n_dorsal=9, n_ventral=8)),
            seqs,
            labels,
            progress=False,
            resume=ck,
            epochs=6,
        )
    with pytest.raises(
        CheckpointError, match=r"other fit settings.*lr: checkpoint 0\.003, now 0\.01"
    ):
        fit(
            HPRNNPB(SMALL),
            seqs,
            labels,
            progress=False,
            resume=ck,
            epochs=6,
            lr_anneal=0.0,
            lr=0.01,
        )
    other = [s + 0.01 for s in seqs]
    with pytest.raises(CheckpointError, match="another dataset"):
        fit(HPRNNPB(SMALL), other, labels, progress=False, resume=ck, epochs=6, lr_anneal=0.0)
    fit(
        HPRNNPB(SMALL), seqs, labels, progress=False, resume=ck, epochs=6, lr_anneal=0.0
    )  # epochs may change
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match="not a checkpoint: not a torch file"):
        fit(HPRNNPB(SMALL), seqs, labels, progress=False, resume=junk)


SCRIPT = textwrap.dedent(
    """
    import sys, time, torch
    sys.path.insert(0, {tests!r})
    from conftest import toy_sequences
    from hprnnpb import HPRNNPB, HPConfig, fit
    torch.set_num_threads(1)
    seqs, labels = toy_sequences()
    kw = {recipe!r}
    slow = lambda epoch, loss: time.sleep(0.01)  # a long run, so the kill lands mid-way
    fit(HPRNNPB(HPConfig(n_dorsal=8, n_ventral=8), seed=0), seqs, labels, progress=False,
        checkpoint={ck!r}, checkpoint_every=1, resume={resume}, callback=slow, **kw)
    """
)


@pytest.mark.parametrize("delay", [0.25, 0.45])
def test_sigkill_then_resume_ends_like_an_uninterrupted_run(tmp_path: Path, delay: float) -> None:
    """A real process killed with SIGKILL (mid-epoch or mid-write), then resumed."""
    seqs, labels = toy_sequences()
    m1 = HPRNNPB(SMALL, seed=0)
    r1 = fit(m1, seqs, labels, progress=False, **RECIPE)
    ck = tmp_path / "killed.resume.pt"
    tests = str(Path(__file__).parent)
    code = SCRIPT.format(tests=tests, recipe=RECIPE, ck=str(ck), resume="None")
    proc = subprocess.Popen([sys.executable, "-c", code], env={**os.environ, "CI": "1"})
    deadline = time.monotonic() + 60
    while not ck.exists() and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(delay)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert ck.exists()
    m2 = HPRNNPB(SMALL, seed=0)
    r2 = fit(m2, seqs, labels, progress=False, resume=ck, **RECIPE)
    _same(m1, r1, m2, r2)


def test_cli_train_checkpoints_and_resumes(tmp_path: Path, toy_dataset) -> None:
    data = tmp_path / "d.npz"
    toy_dataset.save(data)
    base = [
        "train",
        str(data),
        "--n-dorsal",
        "4",
        "--n-ventral",
        "4",
        "--quiet",
        "--input-noise",
        "0.02",
        "--lr-anneal",
        "0",  # extended on resume (5 -> 12 epochs)
    ]
    assert cli_main([*base, "--out", str(tmp_path / "full.pt"), "--epochs", "12"]) == 0
    out = tmp_path / "part.pt"
    assert cli_main([*base, "--out", str(out), "--epochs", "5", "--checkpoint-every", "2"]) == 0
    assert (tmp_path / "part.resume.pt").exists()
    assert (
        cli_main(
            [*base, "--out", str(out), "--epochs", "12", "--resume", "--checkpoint-every", "2"]
        )
        == 0
    )
    from hprnnpb import load

    (a, ra), (b, rb) = load(tmp_path / "full.pt"), load(out)
    assert ra.loss_history == rb.loss_history
    pairs = zip(a.state_dict().values(), b.state_dict().values(), strict=True)
    assert all(torch.equal(x, y) for x, y in pairs)
    assert cli_main([*base, "--out", str(tmp_path / "none.pt"), "--resume"]) == 2


def test_checkpoint_every_needs_a_path(toy) -> None:
    seqs, _ = toy
    with pytest.raises(ValueError, match="checkpoint_every needs checkpoint"):
        fit(HPRNNPB(SMALL), seqs, progress=False, checkpoint_every=3)
    with pytest.raises(TypeError, match="checkpoint_every must be an int"):
        fit(HPRNNPB(SMALL), seqs, progress=False, checkpoint="x.pt", checkpoint_every=1.5)
    assert np.isfinite(fit(HPRNNPB(SMALL), seqs, progress=False, epochs=1).final_loss)
