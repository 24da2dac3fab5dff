"""Running sweep trials: in this process, or as Ray Tune trials."""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from typing import Any

from benchmarks.paper.experiment import trial

__all__ = ["TASKS", "run_in_process", "run_ray", "run_trials", "trial_function"]

#: The sweepable tasks (:func:`trial_function` imports the forward one lazily: it needs the
#: simulator).
TASKS = ("paper", "forward")


def trial_function(task: str) -> Any:
    """The trial function of ``task`` (one of :data:`TASKS`)."""
    if task == "paper":
        return trial
    if task == "forward":
        from benchmarks.sweep.forward_trial import forward_trial

        return forward_trial
    raise ValueError(f"task must be one of {TASKS}, got {task!r}")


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
    from hpcommon.progress import progress_bar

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
