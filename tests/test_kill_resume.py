"""A run with restarts killed (SIGKILL, the whole process group) at points across every
phase, then resumed: it ends bitwise equal to an uninterrupted run, and no restart redoes
more than ``checkpoint_every`` epochs. With one worker (in process) and with two."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import torch

from hprnnpb import HPRNNPB, HPConfig, fit
from hprnnpb.io.checkpoint import load_torch_file
from hprnnpb.training.restarts import restart_seed, run_path

from .conftest import toy_sequences

SMALL = HPConfig(n_dorsal=8, n_ventral=8)
EVERY = 2
RECIPE = dict(
    epochs=14,
    restarts=3,
    restart_epochs=6,
    restart_finalists=2,
    seed=4,
    input_noise=0.05,
    lr_anneal=0.5,
    finalist_criterion="closed_loop",
)
# screening with halving: 3 restarts x 3 epochs, the better 2 x 3 more; then 2 finalists x
# 8 more: 31 epochs in all

SCRIPT = textwrap.dedent(
    """
    import sys, time
    sys.path.insert(0, {tests!r})
    from conftest import toy_sequences
    from hprnnpb import HPRNNPB, HPConfig, fit
    from hprnnpb.training import run as run_module

    log = open({log!r}, "a", buffering=1)
    epoch = run_module.Run.epoch

    def slow_epoch(self, e):  # every epoch logged (which run, which epoch), and slow
        value = epoch(self, e)
        log.write(f"{{self.seed}} {{e}}\\n")
        time.sleep(0.03)
        return value

    run_module.Run.epoch = slow_epoch
    seqs, labels = toy_sequences()
    fit(HPRNNPB(HPConfig(n_dorsal=8, n_ventral=8), seed=0), seqs, labels, progress=False,
        checkpoint={ck!r}, checkpoint_every={every}, workers={workers}, **{recipe!r})
    """
)


def _same_weights(a: HPRNNPB, b: HPRNNPB) -> bool:
    pairs = zip(a.state_dict().values(), b.state_dict().values(), strict=True)
    return all(torch.equal(x, y) for x, y in pairs)


def _epochs_done(log: Path) -> dict[int, int]:
    done: dict[int, int] = {}
    for line in log.read_text().splitlines():
        seed, epoch = (int(v) for v in line.split())
        done[seed] = max(done.get(seed, 0), epoch + 1)
    return done


@pytest.fixture(scope="module")
def uninterrupted():
    seqs, labels = toy_sequences()
    model = HPRNNPB(SMALL, seed=0)
    result = fit(model, seqs, labels, progress=False, workers=1, **RECIPE)
    return model, result


@pytest.mark.parametrize("workers", [1, 2])
# in the first screening round, at its end, in the second, in a finalist, in the last epochs
@pytest.mark.parametrize("after", [3, 8, 12, 20, 30])
def test_a_kill_at_any_point_resumes_bitwise(tmp_path: Path, uninterrupted, workers, after):
    ck, log = tmp_path / "run.resume.pt", tmp_path / "epochs.log"
    log.touch()
    code = SCRIPT.format(
        tests=str(Path(__file__).parent),
        log=str(log),
        ck=str(ck),
        every=EVERY,
        workers=workers,
        recipe=RECIPE,
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code], start_new_session=True, env={**os.environ, "CI": "1"}
    )
    deadline = time.monotonic() + 120
    while sum(_epochs_done(log).values()) < after and proc.poll() is None:
        assert time.monotonic() < deadline, "the run did not get that far"
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGKILL)  # every process of the run at once, as a crash
    proc.wait()
    done = _epochs_done(log)
    seqs, labels = toy_sequences()
    if ck.exists():  # at most checkpoint_every epochs of each restart are lost
        kept = {
            r: int(load_torch_file(run_path(ck, r), "training checkpoint")["epoch"])
            for r in range(RECIPE["restarts"])
            if run_path(ck, r).exists()
        }
        for r in range(RECIPE["restarts"]):
            lost = done.get(restart_seed(RECIPE["seed"], r), 0) - kept.get(r, 0)
            assert 0 <= lost <= EVERY, (r, done, kept)
        resume = ck
    else:  # killed before the run began: nothing was done
        assert not done
        resume = None
    model = HPRNNPB(SMALL, seed=7)  # the weights come from the checkpoint
    result = fit(model, seqs, labels, progress=False, resume=resume, workers=1, **RECIPE)
    if resume is None:  # a fresh run from the same model
        model = HPRNNPB(SMALL, seed=0)
        result = fit(model, seqs, labels, progress=False, workers=1, **RECIPE)
    m1, r1 = uninterrupted
    assert result.loss_history == r1.loss_history
    assert result.restart_scores == r1.restart_scores
    assert result.restart_chosen == r1.restart_chosen
    assert _same_weights(m1, model)
    assert torch.equal(result.pb.rho_d, r1.pb.rho_d)


def test_workers_give_bitwise_the_same_result(uninterrupted, tmp_path: Path) -> None:
    seqs, labels = toy_sequences()
    model = HPRNNPB(SMALL, seed=0)
    calls: list[int] = []
    result = fit(
        model,
        seqs,
        labels,
        progress=False,
        workers=2,
        checkpoint=tmp_path / "ck.pt",
        checkpoint_every=3,
        callback=lambda epoch, loss: calls.append(epoch),
        **RECIPE,
    )
    m1, r1 = uninterrupted
    assert result.loss_history == r1.loss_history and result.restart_chosen == r1.restart_chosen
    assert _same_weights(m1, model)
    assert sorted(calls) == sorted(list(range(6, 14)) * 2)  # both finalists' epochs, interleaved


def test_a_single_run_checkpoint_is_not_a_restarts_one(tmp_path: Path) -> None:
    from hprnnpb import CheckpointError

    seqs, labels = toy_sequences()
    ck = tmp_path / "single.pt"
    fit(
        HPRNNPB(SMALL, seed=0),
        seqs,
        labels,
        progress=False,
        epochs=4,
        checkpoint=ck,
        checkpoint_every=2,
        lr_anneal=0.0,
    )
    with pytest.raises(CheckpointError, match="version 1"):
        fit(HPRNNPB(SMALL, seed=0), seqs, labels, progress=False, resume=ck, workers=1, **RECIPE)


def test_halving_keeps_the_result_where_it_keeps_the_finalists(uninterrupted) -> None:
    seqs, labels = toy_sequences()
    model = HPRNNPB(SMALL, seed=0)
    result = fit(model, seqs, labels, progress=False, workers=1, restart_halving=False, **RECIPE)
    m1, r1 = uninterrupted  # with halving
    dropped = [r for r in range(3) if r1.restart_scores[r] != result.restart_scores[r]]
    assert len(dropped) == 1  # halving stopped one restart half-way ...
    finalists = sorted(range(3), key=lambda r: -result.restart_scores[r])[:2]
    assert dropped[0] not in finalists  # ... one the full screening would not have kept
    assert result.loss_history == r1.loss_history and result.restart_chosen == r1.restart_chosen
    assert _same_weights(m1, model)
    # the stopped restart's score is its score after half the screening epochs
    half = fit(
        HPRNNPB(SMALL, seed=0),
        seqs,
        labels,
        progress=False,
        workers=1,
        **{**RECIPE, "restart_epochs": 3, "restart_halving": False},
    )
    assert r1.restart_scores[dropped[0]] == half.restart_scores[dropped[0]]


def test_more_jobs_than_workers_train_in_chunks_bitwise(tmp_path: Path, monkeypatch) -> None:
    # 3 restarts screened and 3 finalists on 2 workers: each job trains in 2 chunks
    from concurrent.futures import ProcessPoolExecutor

    chunks: list[tuple[int, int]] = []
    submit = ProcessPoolExecutor.submit

    def recording(self, fn, job):
        chunks.append((job["restart"], job["until"]))
        return submit(self, fn, job)

    monkeypatch.setattr(ProcessPoolExecutor, "submit", recording)
    seqs, labels = toy_sequences()
    recipe = {**RECIPE, "restart_finalists": 3}
    one, two = HPRNNPB(SMALL, seed=0), HPRNNPB(SMALL, seed=0)
    r1 = fit(one, seqs, labels, progress=False, workers=1, **recipe)
    calls: list[int] = []
    r2 = fit(
        two,
        seqs,
        labels,
        progress=False,
        workers=2,
        checkpoint=tmp_path / "ck.pt",
        checkpoint_every=5,
        callback=lambda epoch, loss: calls.append(epoch),
        **recipe,
    )
    assert r2.loss_history == r1.loss_history and r2.restart_scores == r1.restart_scores
    assert r2.restart_chosen == r1.restart_chosen
    assert _same_weights(one, two)
    assert sorted(calls) == sorted(list(range(6, 14)) * 3)  # every finalist epoch, once
    assert sorted(chunks) == sorted([(r, e) for r in range(3) for e in (3, 6, 10, 14)])
    for r in range(3):  # each restart's file holds its last epoch
        assert int(load_torch_file(run_path(tmp_path / "ck.pt", r), "x")["epoch"]) == 14
