"""Seed and hyperparameter sweeps of the reproduction's training and of the forward-model
pretraining, as Ray Tune trials.

    python -m benchmarks.sweep --seeds 0-9 [--grid KEY=V1,V2 ...] [--address auto|HOST:PORT]
        [--cpus-per-trial 1] [--concurrency N] [--in-process] [--epochs N] [--out reports/]
        [--task paper|forward] [--env-id NaoObserve-v0]

``--task paper`` (the default): each trial trains the HP-RNNPB on the reproduction's
analytic data with ``fit``'s settings (:class:`hprnnpb.FitConfig`'s defaults, changed by
the ``--grid`` keys, which are FitConfig fields with values parsed as JSON scalars;
``seed`` is the model seed) and scores it with the reproduction's goals
(:func:`benchmarks.paper.experiment.trial`). ``--task forward``: each trial pretrains a
forward model for ``--env-id`` with that env's recipe changed by the grid and scores its
fill-in behind the screen on development episodes
(:func:`benchmarks.sweep.forward_trial.forward_trial`). Trials report their metrics to Tune.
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

import json
import os
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from benchmarks.common.grids import grid_configs, parse_grid, parse_seeds
from benchmarks.common.report import Report, machine_meta, md_table, plt
from benchmarks.sweep.trials import TASKS, run_in_process, run_ray
from hpcommon.options import argument_type, command_parser

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    parser = command_parser("python -m benchmarks.sweep", __doc__, out="reports")
    parser.add_argument(
        "--seeds",
        type=argument_type(parse_seeds),
        default="0-9",  # argparse parses a text default with the type
        help="model seeds, e.g. 0-9 or 1,4,7",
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
    parser.add_argument("--cpus-per-trial", type=float, default=1.0, help="CPUs per trial")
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
        help="paper: the reproduction's training; forward: the forward-model pretraining",
    )
    parser.add_argument(
        "--env-id",
        default="NaoObserve-v0",
        help="the env whose forward model --task forward pretrains",
    )
    args = parser.parse_args(argv)
    fixed: dict[str, Any] = {} if args.epochs is None else {"epochs": args.epochs}
    if args.task == "forward":
        fixed["env_id"] = args.env_id
    try:
        configs = grid_configs(args.seeds, parse_grid(args.grid), **fixed)
    except ValueError as err:
        parser.error(str(err))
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
