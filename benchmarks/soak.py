"""Soak: memory and file descriptors over long runs, so nothing leaks in a million-step RL job.

    python -m benchmarks.soak [--quick] [--out reports/]

Phases (``--quick`` runs a tenth of each):

1. ``analytic_wrapped``: 100,000 steps of ``NaoObserveOccluded-v0`` (analytic vision) under
   :class:`~nao_observe_env.wrappers.ForwardModelObservation`, random actions, reset at
   episode ends;
2. ``render_wrapped``: 10,000 rendered steps, also wrapped;
3. ``make_close``: 200 cycles of ``gym.make`` + ``reset`` + ``close``;
4. ``subproc``: a ``SubprocVecEnv`` of 2 workers (wrapped analytic envs) for 20,000 steps; the
   workers' memory is measured too (the sum over the processes).

Resident memory (``/proc/<pid>/status`` VmRSS) and open file descriptors (``/proc/<pid>/fd``)
are sampled through each phase; the first 10 % is warm-up, and the growth is the last sample
minus the first one after warm-up. Goal: <= 20 MB and 0 descriptors per phase, 0 errors.
Writes ``soak.json`` (``{"rss_growth_mb": {phase: x}, "fd_growth": {phase: n}, "steps":
{phase: n}, "errors": n}``), ``soak.md`` and ``soak_memory.png`` (Linux only: /proc).
"""

from __future__ import annotations

import gc
import os
import time
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

import nao_observe_env  # noqa: F401  (registers the ids)
from benchmarks.common.report import COUNTS, Report, machine_meta, md_table, plt
from hpcommon.options import command_parser

__all__ = ["PHASES", "fd_count", "figures", "main", "markdown", "rss_mb", "run"]

ENV_ID = "NaoObserveOccluded-v0"
#: Phase -> steps (or cycles) of the full run.
PHASES: dict[str, int] = {
    "analytic_wrapped": 100_000,
    "render_wrapped": 10_000,
    "make_close": 200,
    "subproc": 20_000,
}
SAMPLES = 50
WARMUP = 0.1


def rss_mb(pid: int | None = None) -> float:
    """Resident memory of a process in MB (VmRSS)."""
    text = Path(f"/proc/{pid or os.getpid()}/status").read_text()
    for line in text.splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/<pid>/status")


def fd_count(pid: int | None = None) -> int:
    """Open file descriptors of a process."""
    return len(os.listdir(f"/proc/{pid or os.getpid()}/fd"))


def _wrapped(vision: str) -> gym.Env:
    from nao_observe_env.wrappers.forward_model import ForwardModelObservation

    return ForwardModelObservation(gym.make(ENV_ID, vision=vision))


class Meter:
    """Samples memory and descriptors of this process (and of given worker pids)."""

    def __init__(self, total: int, pids: Callable[[], list[int]] = list) -> None:
        self.every = max(1, total // SAMPLES)
        self.pids = pids
        self.steps: list[int] = []
        self.rss: list[float] = []
        self.fds: list[int] = []

    def sample(self, step: int, force: bool = False) -> None:
        if step % self.every and not force:
            return
        procs = [os.getpid(), *self.pids()]
        self.steps.append(step)
        self.rss.append(sum(rss_mb(p) for p in procs))
        self.fds.append(sum(fd_count(p) for p in procs))

    def growth(self) -> tuple[float, int]:
        start = int(np.searchsorted(self.steps, WARMUP * self.steps[-1]))
        start = min(start, len(self.steps) - 1)
        return self.rss[-1] - self.rss[start], self.fds[-1] - self.fds[start]


def _steps(env: gym.Env, n: int, meter: Meter, errors: list[str]) -> None:
    env.reset(seed=0)
    env.action_space.seed(0)
    for step in range(n):
        try:
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()
        except Exception:
            errors.append(traceback.format_exc(limit=2))
            env.reset()
        meter.sample(step)
    meter.sample(n, force=True)


def phase_wrapped(vision: str, n: int, errors: list[str]) -> Meter:
    meter = Meter(n)
    env = _wrapped(vision)
    try:
        _steps(env, n, meter, errors)
    finally:
        env.close()
    return meter


def phase_make_close(n: int, errors: list[str]) -> Meter:
    meter = Meter(n)
    for cycle in range(n):
        try:
            env = gym.make(ENV_ID, vision="analytic")
            env.reset(seed=cycle)
            env.step(env.action_space.sample())
            env.close()
            del env
        except Exception:
            errors.append(traceback.format_exc(limit=2))
        if cycle % meter.every == 0:
            gc.collect()
        meter.sample(cycle)
    gc.collect()
    meter.sample(n, force=True)
    return meter


def _worker_env() -> gym.Env:
    torch.set_num_threads(1)
    return _wrapped("analytic")


def phase_subproc(n: int, errors: list[str]) -> Meter:
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = SubprocVecEnv([_worker_env, _worker_env])
    workers = [p.pid for p in venv.processes if p.pid is not None]
    meter = Meter(n, pids=lambda: workers)
    try:
        venv.seed(0)
        venv.reset()
        rng = np.random.default_rng(0)
        for step in range(0, n, venv.num_envs):
            try:
                venv.step(rng.uniform(-1, 1, (venv.num_envs, 2)).astype(np.float32))
            except Exception:
                errors.append(traceback.format_exc(limit=2))
            meter.sample(step)
        meter.sample(n, force=True)
    finally:
        venv.close()
    return meter


def run(phases: Sequence[str], scale: float, quick: bool = False) -> dict[str, Any]:
    """Run each phase and measure its growth: the payload of soak.json.

    Prints one line per phase as it ends (a phase of the full run takes minutes).

    :param phases: names of :data:`PHASES`, in the order to run them.
    :param scale: share of each phase's steps (at least 10 run).
    :param quick: recorded as the run's mode.
    """
    errors: list[str] = []
    meters: dict[str, Meter] = {}
    seconds: dict[str, float] = {}
    for name in phases:
        n = max(10, int(PHASES[name] * scale))
        t0 = time.perf_counter()
        if name == "analytic_wrapped":
            meters[name] = phase_wrapped("analytic", n, errors)
        elif name == "render_wrapped":
            meters[name] = phase_wrapped("render", n, errors)
        elif name == "make_close":
            meters[name] = phase_make_close(n, errors)
        else:
            meters[name] = phase_subproc(n, errors)
        seconds[name] = time.perf_counter() - t0
        growth = meters[name].growth()
        print(
            f"{name}: {n} steps in {seconds[name]:.0f} s; rss growth {growth[0]:+.1f} MB, "
            f"fd growth {growth[1]:+d}"
        )
    rss = {k: m.growth()[0] for k, m in meters.items()}
    fds = {k: m.growth()[1] for k, m in meters.items()}
    steps = {k: m.steps[-1] for k, m in meters.items()}
    goals = {
        "rss_growth_le_20mb": all(v <= 20 for v in rss.values()),
        "fd_growth_0": all(v <= 0 for v in fds.values()),
        "errors_0": not errors,
    }
    return {
        "rss_growth_mb": rss,
        "fd_growth": fds,
        "steps": steps,
        "errors": len(errors),
        "goals": goals,
        "seconds": seconds,
        "samples": {
            k: {"steps": m.steps, "rss_mb": m.rss, "fds": m.fds} for k, m in meters.items()
        },
        "error_messages": errors[:5],
        "meta": {**machine_meta(), "mode": "quick" if quick else "full"},
    }


def figures(report: Report, payload: dict[str, Any]) -> dict[str, str]:
    """``soak_memory.png``: resident memory through each phase."""
    samples = payload["samples"]
    fig, axes = plt.subplots(1, len(samples), figsize=(3.6 * len(samples), 3.2), sharey=True)
    for ax, (name, m) in zip(np.atleast_1d(axes), samples.items(), strict=True):
        steps, rss = np.asarray(m["steps"], float), np.asarray(m["rss_mb"], float)
        warm = WARMUP * steps[-1]
        base = rss[np.searchsorted(steps, warm)] if len(rss) else 0.0
        ax.plot(steps, rss - base, "C0-")
        ax.axvline(warm, color="0.7", ls=":", label="end of warm-up")
        ax.axhline(0.0, color="0.85", lw=0.8)
        ax.set_title(name + (" (all processes)" if name == "subproc" else ""), fontsize=10)
        ax.set_xlabel("cycles" if name == "make_close" else "env steps")
        ax.xaxis.set_major_formatter(COUNTS)
    first = np.atleast_1d(axes)[0]
    first.set_ylabel("memory since warm-up (MB)")
    first.set_ylim(-5, 5)
    first.legend(fontsize=8)
    return {"memory": report.figure(fig, "memory")}


def markdown(payload: dict[str, Any], figs: dict[str, str]) -> str:
    """The text of soak.md; ``figs`` as :func:`figures` returns them."""
    rss, fds, steps = payload["rss_growth_mb"], payload["fd_growth"], payload["steps"]
    seconds = payload["seconds"]
    rows = [[k, steps[k], f"{rss[k]:+.2f}", f"{fds[k]:+d}", f"{seconds[k]:.0f}"] for k in steps]
    return "\n".join(
        [
            "# Soak",
            "",
            f"{payload['meta']['mode']} run, {payload['meta']['date']}: growth after the "
            "first 10 % (warm-up) of each phase.",
            "",
            md_table(
                ["phase", "steps", "memory growth (MB)", "descriptor growth", "seconds"], rows
            ),
            "",
            f"Errors: {payload['errors']}.",
            "",
            md_table(["goal", "met"], [[g, v] for g, v in payload["goals"].items()]),
            "",
            f"![memory]({figs['memory']})",
            "",
        ]
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = command_parser("python -m benchmarks.soak", __doc__, out="reports")
    parser.add_argument("--quick", action="store_true", help="a tenth of every phase")
    parser.add_argument("--scale", type=float, default=None, help="share of every phase (1)")
    parser.add_argument(
        "--phases", nargs="+", choices=list(PHASES), default=list(PHASES), help="phases to run"
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    scale = args.scale if args.scale is not None else 0.1 if args.quick else 1.0
    payload = run(args.phases, scale, quick=args.quick)
    report = Report("soak", args.out)
    figs = figures(report, payload)
    report.write_json(payload)
    md = report.write_markdown(markdown(payload, figs))
    print(f"errors: {payload['errors']}; goals: {payload['goals']}")
    print(f"Report: {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
