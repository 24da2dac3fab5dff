"""Restarts: initialisations screened on the training data, the best trained to the end as
finalists, one kept; in worker processes, and resumable in every phase.

A run with ``restarts`` > 1 (and more ``epochs`` than ``restart_epochs``) is a set of
independent training runs, one per restart, each deterministic from its seed:

1. **Screening**: every restart trains ``restart_epochs`` epochs and is scored on the
   training data (:func:`screen_score`). With ``restart_halving``, in two rounds: every
   restart trains half of them and is scored, and the better half (at least
   ``restart_finalists``) trains the rest and is scored again; the others keep the
   half-way score.
2. **Finalists**: the ``restart_finalists`` best go on to ``epochs``; with more than one,
   each finished finalist is scored by ``finalist_criterion`` (:func:`finalist_scores`) and
   the lowest (rank, errors, closed loop) is kept.

:class:`Restarts` runs the jobs of each phase in this process or in ``workers`` processes
(one torch thread each; the results are bitwise the same either way). Its training
checkpoint is the file ``fit`` was given (:data:`BUNDLE_VERSION` of the training format:
the screening scores of both rounds, the scored finalists and restart 0's starting
weights) and one
training checkpoint per restart beside it (``run.resume.pt`` -> ``run.resume.r3.pt``), which
whoever trains that restart writes every ``checkpoint_every`` epochs before it goes on. A
run killed at any point, in any phase, loses at most ``checkpoint_every`` epochs of each
restart in flight, and its resume ends bitwise equal to an uninterrupted run.
"""

from __future__ import annotations

import hashlib
import math
import multiprocessing
import os
import queue
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path
from typing import Any

import torch

from hpcommon.files import atomic_write
from hpcommon.progress import progress_bar
from hprnnpb.data.dataset import Batch
from hprnnpb.data.errors import CheckpointError
from hprnnpb.data.files import check_format, load_torch_file
from hprnnpb.evaluation.scores import (
    assignment_rank,
    assignment_score,
    closed_loop_worst,
    recognised_worst,
    where_what,
)
from hprnnpb.nn.config import HPConfig
from hprnnpb.nn.model import HPRNNPB
from hprnnpb.nn.pb import PB
from hprnnpb.training.config import FitConfig
from hprnnpb.training.run import Run
from hprnnpb.training.schedules import check_schedules
from hprnnpb.training.state import FORMAT, TrainingState, check_matches, load_training_state

__all__ = [
    "BUNDLE_VERSION",
    "Restarts",
    "best_restarts",
    "default_workers",
    "finalist_scores",
    "half_epochs",
    "make_run",
    "restart_criterion_of",
    "restart_seed",
    "run_path",
    "screen_epochs",
    "screen_score",
    "survivor_count",
]

#: The training-checkpoint version of a run with restarts (a single run's is 1).
BUNDLE_VERSION = 2
_WHAT = "hprnnpb training checkpoint"
FinalistHook = Callable[[int, HPRNNPB, PB, dict[str, Any]], None]


def restart_criterion_of(config: FitConfig, labels: Sequence[str] | None) -> str:
    """The restart criterion in use: ``"auto"`` is assignment for 'where,what' labels."""
    if config.restart_criterion != "auto":
        return config.restart_criterion
    return "assignment" if where_what(labels) is not None else "cost"


def restart_seed(seed: int, restart: int) -> int:
    """Seed of restart ``restart`` (restart 0 keeps the run's own seed)."""
    return seed if restart == 0 else seed + 1_000_003 * restart


def default_workers(config: FitConfig) -> int:
    """The worker processes ``fit`` uses by default: the usable cores, capped by the
    restarts (1 for a single run, and inside a daemonic process, which may not start
    any)."""
    if config.restarts < 2 or config.epochs <= config.restart_epochs:
        return 1
    if multiprocessing.current_process().daemon:
        return 1
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - platforms without affinity
        cores = os.cpu_count() or 1
    return max(1, min(cores, config.restarts))


def screen_score(run: Run, criterion: str, labels: Sequence[str] | None) -> float:
    """A screened restart's score on the training data (higher is better): minus the last
    cost, or the PB assignment (:func:`hprnnpb.evaluation.scores.assignment_score`)."""
    if criterion == "cost":
        score = -run.history[-1] if run.history else -math.inf
    else:
        pb = PB(run.rho_d, run.rho_v).numpy()
        score = assignment_score(pb, labels, n_dorsal=run.model.config.n_pb_dorsal)
    return float(score) if math.isfinite(score) else -math.inf


def screen_epochs(config: FitConfig) -> int:
    """Epochs of the whole screening."""
    return min(config.restart_epochs, config.epochs)


def survivor_count(config: FitConfig) -> int:
    """How many restarts the second screening round trains, with ``restart_halving``: the
    better half, at least ``restart_finalists``."""
    n = config.restarts
    return min(n, max(config.restart_finalists, (n + 1) // 2))


def half_epochs(config: FitConfig) -> int:
    """The first screening round's epochs with ``restart_halving`` (0: one round, where
    halving is off or would keep every restart)."""
    if not config.restart_halving or screen_epochs(config) < 2:
        return 0
    return screen_epochs(config) // 2 if survivor_count(config) < config.restarts else 0


def best_restarts(scores: dict[int, float], among: Sequence[int] | range, n: int) -> list[int]:
    """The ``n`` restarts of ``among`` with the highest scores, best first (ties keep
    their order)."""
    return sorted(among, key=lambda r: -scores[r])[:n]


def finalist_scores(
    run: Run, config: FitConfig, criterion: str, labels: Sequence[str] | None
) -> dict[str, Any]:
    """What the choice among finished finalists compares, lowest first: ``rank`` (the PB
    assignment, with that criterion), ``errors`` and ``closed_loop`` (by
    ``finalist_criterion``), with the run's ``loss_history``, ``seconds`` and ``diverged``."""
    pb = PB(run.rho_d, run.rho_v).detach()
    rank = 0
    if criterion == "assignment":
        rank = assignment_rank(pb.numpy(), labels, run.model.config.n_pb_dorsal)
    if config.finalist_criterion == "recognition":
        errors, closed_loop = recognised_worst(run.model, pb, run.batch, labels)
    else:
        errors, closed_loop = 0, closed_loop_worst(run.model, pb, run.batch)
    return {
        "rank": int(rank),
        "errors": int(errors),
        "closed_loop": float(closed_loop),
        "loss_history": list(run.history),
        "seconds": run.seconds_before + run.seconds,
        "diverged": bool(run.guard.diverged),
    }


# ---------------------------------------------------------------------------------- a job
def make_run(
    hp_config: HPConfig,
    initial: dict[str, torch.Tensor],
    batch: Batch,
    config: FitConfig,
    fingerprint: str,
    restart: int,
    state: TrainingState | None,
) -> Run:
    """Restart ``restart``'s run: restart 0 starts from the model as given, the others
    from weights re-drawn with :func:`restart_seed`; then ``state`` (its latest) is put in."""
    first = next(iter(initial.values()))
    model = HPRNNPB(hp_config, seed=0).to(dtype=first.dtype, device=first.device)
    model.load_state_dict(initial)
    if restart > 0:
        model.reset_parameters(restart_seed(config.seed, restart))
    run = Run(model, batch, config, fingerprint, seed=restart_seed(config.seed, restart))
    if state is not None:
        state.restore(model, run.rho_d, run.rho_v, run.opt, run.generator, run.guard, run.rules)
        run.history, run.done, run.seconds_before = state.history, state.epoch, state.seconds
    return run


def _run_job(
    job: dict[str, Any], callback: Callable[[int, float], None] | None, progress: bool
) -> dict[str, Any]:
    """Train one restart to its target (writing its training checkpoint, if any, every
    ``checkpoint_every`` epochs) and score it; returns its final state and scores. A job
    with ``until`` below its target is a chunk: it trains to ``until`` and returns the
    state alone (``final`` false), unless a stop rule ended the run."""
    r = job["restart"]
    path = job["run_path"]
    run = make_run(
        job["hp_config"],
        job["initial"],
        job["batch"],
        job["config"],
        job["fingerprint"],
        r,
        job["state"],
    )
    run.restarts = {"restart": r, "initial": job["initial_id"]}  # whose run this file holds
    phase = "finalist" if job["finalist"] else "restart"
    run.train(
        job.get("until", job["target"]),
        progress=progress,
        callback=callback,
        checkpoint=path,
        checkpoint_every=job["checkpoint_every"] if path is not None else None,
        desc=f"{phase} {r}",
    )
    out: dict[str, Any] = {"restart": r, "state": run.capture(), "half": job["half"]}
    out["final"] = run.stopped or run.done >= job["target"]  # else a chunk, more to come
    out["stopped"] = run.stopped
    if not out["final"]:
        return out
    if job["finalist"] and job["evaluate"]:
        out["scores"] = finalist_scores(run, job["config"], job["criterion"], job["labels"])
    else:
        out["screen"] = screen_score(run, job["criterion"], job["labels"])
    return out


_QUEUE: Any = None  # a worker process's channel to the parent (set by its initializer)


def _context() -> Any:
    """How workers start: forked where the platform can (a worker then needs nothing from
    the caller's ``__main__``, so a script without an ``if __name__ == "__main__":`` guard,
    or a notebook, works), else spawned. A worker runs torch with one thread, so it never
    touches the intra-op thread pool a fork does not copy."""
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else "spawn")


def _worker_init(channel: Any) -> None:
    global _QUEUE
    _QUEUE = channel
    torch.set_num_threads(1)


def _worker_job(job: dict[str, Any]) -> dict[str, Any]:
    """:func:`_run_job` in a worker: finalists' epochs go to the parent; the worker stops if
    the parent is gone (killed)."""
    r, parent = job["restart"], job["parent"]

    def on_epoch(epoch: int, loss: float) -> None:
        if os.getppid() != parent:  # orphaned: the run that wanted this is gone
            os._exit(1)
        if job["finalist"]:
            _QUEUE.put(("epoch", r, epoch, loss))

    return _run_job(job, on_epoch, False)


def _state_id(state: dict[str, torch.Tensor]) -> str:
    """A short fingerprint of a state dict (restart 0's starting weights)."""
    h = hashlib.sha256()
    for name, tensor in state.items():
        h.update(name.encode())
        h.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()[:16]


def run_path(checkpoint: str | os.PathLike, restart: int) -> Path:
    """The training checkpoint of one restart beside ``checkpoint``: ``run.resume.pt`` ->
    ``run.resume.r3.pt``."""
    checkpoint = Path(checkpoint)
    return checkpoint.with_name(f"{checkpoint.stem}.r{restart}{checkpoint.suffix or '.pt'}")


# ------------------------------------------------------------------------------ the runs
class Restarts:
    """Every restart of one ``fit`` call: the jobs of each phase, their latest states and
    scores, and the training checkpoint that holds them (see the module docstring).

    :param model: the network as given (restart 0's start; left unchanged).
    :param workers: processes for the jobs (1: this process).
    :param checkpoint: the training checkpoint to write (``None``: none).
    :param callback: ``callback(epoch, loss)`` after every epoch of a finalist (with
        workers, finalists' epochs arrive interleaved).
    :param on_finalist: called as ``on_finalist(restart, model, pb, scores)`` when a
        finalist has been scored (with more than one finalist).
    """

    def __init__(
        self,
        model: HPRNNPB,
        batch: Batch,
        config: FitConfig,
        fingerprint: str,
        labels: Sequence[str] | None,
        criterion: str,
        *,
        workers: int = 1,
        checkpoint: str | os.PathLike | None = None,
        checkpoint_every: int | None = None,
        progress: bool = False,
        callback: Callable[[int, float], None] | None = None,
        on_finalist: FinalistHook | None = None,
    ) -> None:
        self.hp_config, self.batch, self.config = model.config, batch, config
        self.fingerprint, self.labels, self.criterion = fingerprint, labels, criterion
        self.initial = {k: v.detach().clone() for k, v in model.state_dict().items()}
        self.workers = max(1, int(workers))
        self.checkpoint = None if checkpoint is None else Path(checkpoint)
        self.checkpoint_every = checkpoint_every
        self.progress, self.callback, self.on_finalist = progress, callback, on_finalist
        self.states: dict[int, TrainingState] = {}  # each started restart's latest state
        self.half: dict[int, float] = {}  # restarts' half-way scores (restart_halving)
        self.scores: dict[int, float] = {}  # screened restarts' scores
        self.finals: dict[int, dict[str, Any]] = {}  # scored finalists (more than one)
        self._announce: dict[int, dict[str, Any]] = {}  # finalists scored in this call
        self._announced: set[int] = set()

    # -- the phases ----------------------------------------------------------------------
    @property
    def survivors(self) -> list[int]:
        """The restarts that train the whole screening (all, without halving)."""
        if not half_epochs(self.config):
            return list(range(self.config.restarts))
        n = survivor_count(self.config)
        return sorted(best_restarts(self.half, range(self.config.restarts), n))

    @property
    def finalists(self) -> list[int]:
        """The screened restarts that go on, best first (ties keep their order)."""
        return best_restarts(self.scores, self.survivors, self.config.restart_finalists)

    def run(self) -> tuple[Run, tuple[float, ...], int]:
        """Train every phase's remaining jobs; returns the kept run, the screening scores
        (a restart halving stopped: its half-way score) and the kept restart."""
        self.save()  # from now on a kill leaves something to resume
        if half_epochs(self.config):
            first = [r for r in range(self.config.restarts) if r not in self.half]
            self._train(first, half_epochs(self.config), finalist=False, half=True)
        screening = [r for r in self.survivors if r not in self.scores]
        self._train(screening, screen_epochs(self.config), finalist=False)
        finalists = self.finalists
        evaluate = len(finalists) > 1
        todo = [r for r in finalists if not (evaluate and r in self.finals)]
        self._train(todo, self.config.epochs, finalist=True, evaluate=evaluate)
        keep = finalists[0]
        if evaluate:
            keys = {r: (f["rank"], f["errors"], f["closed_loop"]) for r, f in self.finals.items()}
            keep = min(finalists, key=lambda r: keys[r])  # the first of equals
        run = self._restored(keep)
        run.stopped = run.done < self.config.epochs or run.guard.diverged
        # the result counts the training time of every restart
        run.seconds_before = sum(s.seconds for s in self.states.values())
        run.seconds = 0.0
        scores = tuple(self.scores.get(r, self.half.get(r)) for r in range(self.config.restarts))
        return run, scores, keep

    def _epoch(self, r: int) -> int:
        """Restart ``r``'s epochs trained so far."""
        state = self.states.get(r)
        return 0 if state is None else state.epoch

    def _restored(self, r: int) -> Run:
        return make_run(
            self.hp_config,
            self.initial,
            self.batch,
            self.config,
            self.fingerprint,
            r,
            self.states.get(r),
        )

    def _job(
        self, r: int, target: int, finalist: bool, evaluate: bool, half: bool
    ) -> dict[str, Any]:
        return {
            "restart": r,
            "target": target,
            "finalist": finalist,
            "evaluate": evaluate,
            "half": half,
            "hp_config": self.hp_config,
            "initial": self.initial,
            "batch": self.batch,
            "config": self.config,
            "fingerprint": self.fingerprint,
            "labels": None if self.labels is None else list(self.labels),
            "criterion": self.criterion,
            "state": self.states.get(r),
            "run_path": None if self.checkpoint is None else run_path(self.checkpoint, r),
            "checkpoint_every": self.checkpoint_every,
            "initial_id": _state_id(self.initial),
            "parent": os.getpid(),
        }

    def _train(
        self,
        restarts: list[int],
        target: int,
        *,
        finalist: bool,
        evaluate: bool = False,
        half: bool = False,
    ) -> None:
        jobs = [self._job(r, target, finalist, evaluate, half) for r in restarts]
        if not jobs:
            return
        if self.workers == 1 or len(jobs) == 1:  # a lone job: a process start buys nothing
            for job in jobs:
                self._finished(_run_job(job, self.callback if finalist else None, self.progress))
            return
        self._train_in_workers(jobs, finalist)

    def _train_in_workers(self, jobs: list[dict[str, Any]], finalist: bool) -> None:
        """The jobs in worker processes. With more jobs than workers and not a multiple of
        them (3 finalists on 2 workers), each job trains in as many chunks as there are
        workers, the one with the most epochs left first, so the workers finish together
        (a chunk goes on from the state the one before ended in: bitwise the same)."""
        n = min(self.workers, len(jobs))
        ctx = _context()
        channel = ctx.Queue()
        pool = ProcessPoolExecutor(
            max_workers=n, mp_context=ctx, initializer=_worker_init, initargs=(channel,)
        )
        by_restart = {job["restart"]: job for job in jobs}
        pieces = n if len(jobs) % n else 1
        chunk = {r: -(-(job["target"] - self._epoch(r)) // pieces) for r, job in by_restart.items()}
        ready = list(by_restart)  # restarts whose next chunk can start
        running: dict[Future, int] = {}

        def submit() -> None:
            while ready and len(running) < n:
                r = max(ready, key=lambda r: by_restart[r]["target"] - self._epoch(r))
                ready.remove(r)
                until = min(by_restart[r]["target"], self._epoch(r) + max(1, chunk[r]))
                job = {**by_restart[r], "until": until, "state": self.states.get(r)}
                running[pool.submit(_worker_job, job)] = r

        bar = progress_bar(
            range(len(jobs)),
            enabled=self.progress,
            desc="finalists" if finalist else "screening",
            unit="runs",
        )
        try:
            submit()
            while running:
                self._drain(channel, finalist, wait=0.2)
                for future in [f for f in running if f.done()]:
                    r = running.pop(future)
                    self._drain(channel, finalist, wait=0.0)
                    done = future.result()
                    if done["final"]:
                        self._finished(done)
                        bar.update()
                    else:
                        self.states[r] = done["state"]
                        ready.append(r)
                submit()
            self._drain(channel, finalist, wait=0.0)
        except BaseException:
            for process in list(getattr(pool, "_processes", {}).values()):
                process.terminate()
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        finally:
            bar.close()
        pool.shutdown(wait=True)

    def _drain(self, channel: Any, finalist: bool, wait: float) -> None:
        """Pass on the finalists' epochs the workers sent (to ``callback``)."""
        while True:
            try:
                message = channel.get(timeout=wait) if wait else channel.get_nowait()
            except queue.Empty:
                break
            wait = 0.0
            if message[0] == "epoch" and finalist and self.callback is not None:
                self.callback(message[2], message[3])

    def _finished(self, done: dict[str, Any]) -> None:
        r = done["restart"]
        self.states[r] = done["state"]
        if "screen" in done:
            (self.half if done["half"] else self.scores).setdefault(r, done["screen"])
            if done["half"] and done["stopped"]:  # a stop rule ended it: screened
                self.scores.setdefault(r, done["screen"])
        if "scores" in done:
            self.finals[r] = {k: done["scores"][k] for k in ("rank", "errors", "closed_loop")}
            self._announce[r] = dict(done["scores"])
            self._announce_in_order()
        self.save()

    def _announce_in_order(self) -> None:
        """``on_finalist`` for the scored finalists, in the finalists' order (workers finish
        them in any order)."""
        for r in self.finalists:
            if r in self._announced:
                continue
            if r not in self._announce:
                if r not in self.finals:
                    return  # an earlier finalist is still training
                continue  # scored before a resume: it was announced then
            self._announced.add(r)
            if self.on_finalist is not None:
                run = self._restored(r)
                pb = PB(run.rho_d, run.rho_v).detach()
                self.on_finalist(r, run.model, pb, self._announce[r])

    # -- the training checkpoint ---------------------------------------------------------
    def save(self) -> Path | None:
        """Write the screening scores, the scored finalists and restart 0's starting weights
        (atomically); each restart's state is its own file (:func:`run_path`)."""
        if self.checkpoint is None:
            return None
        payload = {
            "format": FORMAT,
            "version": BUNDLE_VERSION,
            "kind": "restarts",
            "hp_config": self.hp_config.to_dict(),
            "fit_config": _plain_config(self.config),
            "fingerprint": self.fingerprint,
            "initial": self.initial,
            "half": {str(r): s for r, s in sorted(self.half.items())},
            "scores": {str(r): s for r, s in sorted(self.scores.items())},
            "finals": {str(r): f for r, f in sorted(self.finals.items())},
        }
        return atomic_write(self.checkpoint, lambda f: torch.save(payload, f))

    def load(self, path: str | os.PathLike) -> None:
        """Continue from a training checkpoint of :meth:`save` and the restarts' files
        beside it (the same model config, fit settings but ``epochs`` and data).

        :raises CheckpointError: naming what differs, or what is wrong with a file.
        :raises ValueError: when finished finalists were trained to other ``epochs``, or
            the schedules that depend on ``epochs`` would differ.
        """
        payload = load_torch_file(path, _WHAT)
        if isinstance(payload, dict) and payload.get("version") == 1 and payload.get("restarts"):
            raise CheckpointError(
                f"{path} is a training checkpoint of a run with restarts written before every "
                "phase was checkpointed; it cannot be continued: start the run again"
            )
        check_format(payload, path, FORMAT, BUNDLE_VERSION)
        check_matches(payload, path, self.hp_config, self.config, self.fingerprint)
        try:
            initial = dict(payload["initial"])
            half = {int(r): float(s) for r, s in payload.get("half", {}).items()}
            scores = {int(r): float(s) for r, s in payload["scores"].items()}
            finals = {int(r): dict(f) for r, f in payload["finals"].items()}
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise CheckpointError(f"{path} is a damaged {_WHAT}: {exc}") from None
        stored = FitConfig.from_dict(payload["fit_config"])
        if finals and stored.epochs != self.config.epochs:
            raise ValueError(
                f"this training checkpoint holds {len(finals)} finished restart finalist(s) "
                f"trained to {stored.epochs} epochs; resume it with epochs={stored.epochs}, "
                f"not {self.config.epochs}"
            )
        states = {}
        for r in range(self.config.restarts):
            file = run_path(path, r)
            if not file.exists():
                continue
            state = load_training_state(file, self.hp_config, stored, self.fingerprint)
            if (
                state.restarts.get("initial") != _state_id(initial)
                or state.restarts.get("restart") != r
            ):
                raise CheckpointError(
                    f"{file} belongs to another run than {path} (other starting weights or "
                    "restart); remove both to start again"
                )
            check_schedules(stored, self.config, state.epoch)
            states[r] = state
        self.initial, self.scores, self.finals, self.states = initial, scores, finals, states
        self.half = half


def _plain_config(config: FitConfig) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in config.to_dict().items()}
