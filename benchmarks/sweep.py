"""Seed and hyperparameter sweeps of the reproduction's training and of the forward-model
pretraining, as Ray Tune trials.

    python -m benchmarks.sweep --seeds 0-9 [--grid KEY=V1,V2 ...] [--address auto|HOST:PORT]
        [--cpus-per-trial 1] [--concurrency N] [--in-process] [--epochs N] [--out reports/]
        [--task paper|forward] [--env-id NaoObserve-v0]

``--task paper`` (the default): each trial trains the HP-RNNPB on the reproduction's
analytic data with ``fit``'s settings (:class:`hprnnpb.FitConfig`'s defaults, changed by
the ``--grid`` keys, which are FitConfig fields with values parsed as JSON scalars;
``seed`` is the model seed) and scores it with the reproduction's goals
(:func:`benchmarks.paper_experiment.trial`). ``--task forward``: each trial pretrains a
forward model for ``--env-id`` with that env's recipe changed by the grid and scores its
fill-in behind the screen on development episodes
(:func:`benchmarks.forward_trial.forward_trial`). Trials report their metrics to Tune.
Without ``--address`` Ray starts a local instance on this machine's cores; with one
(``auto`` or ``HOST:PORT``) it joins that cluster and runs unchanged. Without Ray installed,
or with ``--in-process``, the same trial function runs in this process, one trial after the
other (the full reproduction's seed sweep does that).

Writes ``sweep.json`` (``{"engine": "ray" | "in-process", "task": ..., "trials":
[{"config": {...}, "goals": {name: bool}, "colour_unit": "pb_d" | "pb_v", "movement_unit":
..., "worst_cell": x, "seconds": s}]}``; forward trials have ``rmse_hidden_px``,
``hold_last_hidden_px`` and ``rmse_visible_px`` instead of the units and cells),
``sweep.md`` and ``sweep_trials.png``. Ray is the optional extra ``.[sweep]``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from benchmarks.paper_experiment import trial
from benchmarks.report import Report, machine_meta, md_table, plt
from hprnnpb import FitConfig

__all__ = [
    "grid_configs",
    "main",
    "parse_grid",
    "parse_seeds",
    "run_in_process",
    "run_ray",
    "run_trials",
    "trial_function",
]

#: The sweepable tasks (:func:`trial_function` imports the forward one lazily: it needs the
#: simulator).
TASKS = ("paper", "forward")


def trial_function(task: str) -> Any:
    """The trial function of ``task`` (one of :data:`TASKS`)."""
    if task == "paper":
        return trial
    if task == "forward":
        from benchmarks.forward_trial import forward_trial

        return forward_trial
    raise ValueError(f"task must be one of {TASKS}, got {task!r}")


def parse_seeds(text: str) -> list[int]:
    """``"0-9"`` -> 0..9, ``"1,4,7"`` -> [1, 4, 7], ``"3"`` -> [3]."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            lo, _, hi = part.strip().partition("-")
            seeds += list(range(int(lo), int(hi or lo) + 1))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"seeds must look like 0-9 or 1,4,7 (non-negative ints), got {text!r}"
        ) from None
    if not seeds:
        raise argparse.ArgumentTypeError(f"no seeds in {text!r}")
    return seeds


_FIELDS = set(FitConfig.defaults())


def parse_grid(items: Sequence[str]) -> dict[str, list[Any]]:
    """``["pb_lr=0.03,0.1", "closed_loop=0,0.2"]`` -> {"pb_lr": [0.03, 0.1], ...}: FitConfig
    fields, values parsed as JSON scalars (``true``, ``null``, numbers; else strings)."""
    grid: dict[str, list[Any]] = {}
    for item in items:
        if "=" not in item:
            raise argparse.ArgumentTypeError(f"--grid takes KEY=V1,V2,..., got {item!r}")
        key, values = item.split("=", 1)
        key = key.strip()
        if key not in _FIELDS or key == "seed":
            raise argparse.ArgumentTypeError(
                f"--grid key {key!r} is not a FitConfig field (seeds go in --seeds); known: "
                f"{sorted(_FIELDS - {'seed'})}"
            )
        parsed = []
        for v in values.split(","):
            try:
                parsed.append(json.loads(v))
            except json.JSONDecodeError:
                parsed.append(v)
        grid[key] = parsed
    return grid


def grid_configs(seeds: Sequence[int], grid: dict[str, list[Any]], **fixed: Any) -> list[dict]:
    """Every combination of the grid, for every seed (each validated as a FitConfig)."""
    keys = sorted(grid)
    configs = []
    for values in itertools.product(*(grid[k] for k in keys)):
        for seed in seeds:
            config = {**fixed, **dict(zip(keys, values, strict=True)), "seed": seed}
            FitConfig().replace(**{k: v for k, v in config.items() if k in _FIELDS})
            configs.append(config)
    return configs


def run_trials(
    configs: Sequence[dict], *, quiet: bool = True, prefer_ray: bool = True
) -> tuple[list[dict[str, Any]], str]:
    """The trials on a local Ray instance when Ray is installed (and ``prefer_ray``), else in
    this process; returns ``(results, engine)``."""
    if prefer_ray:
        try:
            import ray  # noqa: F401
        except ImportError:
            pass
        else:
            storage = os.path.abspath(os.path.join("reports", "ray_results"))
            return run_ray(configs, None, 1.0, None, storage), "ray"
    del quiet
    return run_in_process(configs), "in-process"


def run_in_process(configs: Sequence[dict], task: str = "paper") -> list[dict[str, Any]]:
    """The trials one after the other in this process."""
    from hprnnpb.progress import progress_bar

    run = trial_function(task)
    return [run(c) for c in progress_bar(configs, desc="trials")]


def _tune_trial(space: dict[str, Any]) -> None:  # pragma: no cover - runs in Ray workers
    import torch
    from ray import tune

    torch.set_num_threads(1)
    result = trial_function(space.get("task", "paper"))(space["config"])
    tune.report({**{k: v for k, v in result.items() if k != "config"}, "result": result})


def run_ray(
    configs: Sequence[dict],
    address: str | None,
    cpus_per_trial: float,
    concurrency: int | None,
    storage: str,
    task: str = "paper",
) -> list[dict[str, Any]]:
    """The trials as Ray Tune trials (a local Ray instance, or the cluster at ``address``)."""
    import ray
    from ray import tune

    ray.init(
        address=address,
        num_cpus=None if address else os.cpu_count(),
        include_dashboard=False,
        ignore_reinit_error=True,
        log_to_driver=False,
        runtime_env={"env_vars": {"OMP_NUM_THREADS": "1"}},
    )
    try:
        tuner = tune.Tuner(
            tune.with_resources(_tune_trial, {"cpu": cpus_per_trial}),
            param_space={"config": tune.grid_search(list(configs)), "task": task},
            tune_config=tune.TuneConfig(max_concurrent_trials=concurrency),
            run_config=tune.RunConfig(storage_path=storage, name="sweep", verbose=0),
        )
        grid = tuner.fit()
        results = []
        for r in grid:
            if r.error:
                raise RuntimeError(f"a trial failed: {r.error}")
            results.append(r.metrics["result"])
    finally:
        ray.shutdown()
    order = {json.dumps(c, sort_keys=True): i for i, c in enumerate(configs)}
    return sorted(results, key=lambda r: order.get(json.dumps(r["config"], sort_keys=True), 0))


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.sweep", description=__doc__.split("\n")[0]
    )
    parser.add_argument(
        "--seeds",
        type=parse_seeds,
        default=parse_seeds("0-9"),
        help="model seeds, e.g. 0-9 or 1,4,7 (0-9)",
    )
    parser.add_argument(
        "--grid",
        nargs="*",
        default=[],
        metavar="KEY=V1,V2",
        help="FitConfig fields to sweep (values as JSON scalars)",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="Ray cluster: auto or HOST:PORT (default: start a local instance)",
    )
    parser.add_argument("--cpus-per-trial", type=float, default=1.0, help="CPUs per trial (1)")
    parser.add_argument(
        "--concurrency",
        type=int,
        default=None,
        help="at most this many trials at once (default: as the CPUs allow)",
    )
    parser.add_argument("--in-process", action="store_true", help="no Ray: one trial at a time")
    parser.add_argument("--epochs", type=int, default=None, help="override FitConfig.epochs")
    parser.add_argument(
        "--task",
        choices=TASKS,
        default="paper",
        help="paper: the reproduction's training; forward: the forward-model pretraining (paper)",
    )
    parser.add_argument(
        "--env-id",
        default="NaoObserve-v0",
        help="the env whose forward model --task forward pretrains (NaoObserve-v0)",
    )
    parser.add_argument("--out", default="reports", help="output folder (reports)")
    args = parser.parse_args(argv)
    fixed: dict[str, Any] = {} if args.epochs is None else {"epochs": args.epochs}
    if args.task == "forward":
        fixed["env_id"] = args.env_id
    configs = grid_configs(args.seeds, parse_grid(args.grid), **fixed)
    t0 = time.perf_counter()
    engine = "in-process"
    if not args.in_process:
        try:
            import ray  # noqa: F401

            engine = "ray"
        except ImportError:
            print("Ray is not installed (pip install -e '.[sweep]'): running in-process")
    if engine == "ray":
        storage = os.path.abspath(os.path.join(args.out, "ray_results"))
        trials = run_ray(
            configs, args.address, args.cpus_per_trial, args.concurrency, storage, args.task
        )
    else:
        trials = run_in_process(configs, args.task)
    seconds = time.perf_counter() - t0
    report = Report("sweep", args.out)
    payload = {
        "engine": engine,
        "task": args.task,
        "trials": trials,
        "wall_seconds": seconds,
        "meta": {
            **machine_meta(),
            "address": args.address,
            "concurrency": args.concurrency,
            "cpus_per_trial": args.cpus_per_trial,
        },
    }
    forward = args.task == "forward"
    key, label = (
        ("rmse_hidden_px", "fill-in RMSE while hidden (px)")
        if forward
        else ("worst_cell", "worst prediction cell (MSE)")
    )
    fig, ax = plt.subplots(figsize=(7, 3.4))
    x = np.arange(len(trials))
    ax.bar(
        x,
        [t[key] for t in trials],
        color=["C2" if all(t["goals"].values()) else "C3" for t in trials],
    )
    if forward:
        ax.plot(x, [t["hold_last_hidden_px"] for t in trials], "k_", ms=14, label="hold last")
        ax.legend(fontsize=8)
    else:
        ax.set_yscale("log")
    ax.set_xticks(x, [str(t["config"].get("seed")) for t in trials], fontsize=7)
    ax.set_xlabel("trial (model seed); green: every goal met")
    ax.set_ylabel(label)
    ax.set_title("sweep trials")
    fig_name = report.figure(fig, "trials")
    report.write_json(payload)
    if forward:
        header = ["config", "hidden px", "hold-last px", "visible px", "final C", "all goals"]
        cells = [
            [
                f"{t['rmse_hidden_px']:.2f}",
                f"{t['hold_last_hidden_px']:.2f}",
                f"{t['rmse_visible_px']:.2f}",
                f"{t['final_loss']:.4g}",
            ]
            for t in trials
        ]
    else:
        header = ["config", "colour unit", "movement unit", "worst cell", "all goals"]
        cells = [[t["colour_unit"], t["movement_unit"], f"{t['worst_cell']:.2e}"] for t in trials]
    rows = [
        [json.dumps(t["config"]), *c, all(t["goals"].values()), f"{t['seconds']:.0f}"]
        for t, c in zip(trials, cells, strict=True)
    ]
    met = sum(all(t["goals"].values()) for t in trials)
    what = f"forward-model pretraining for {args.env_id}" if forward else "the reproduction"
    md = report.write_markdown(
        "\n".join(
            [
                "# Sweep",
                "",
                f"{len(trials)} trials of {what} on {engine} in {seconds:.0f} s; every goal "
                f"met in {met}.",
                "",
                md_table([*header, "s"], rows),
                "",
                f"![trials]({fig_name})",
                "",
            ]
        )
    )
    print(f"{len(trials)} trials ({engine}) in {seconds:.0f} s; all goals met in {met}")
    print(f"Report: {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
