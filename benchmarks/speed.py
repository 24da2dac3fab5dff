"""Speed, as ratios against reference implementations measured in the same run.

    python -m benchmarks.speed [--out reports/] [--repeats 30]

* ``train_epoch_ms``: one full learning epoch (forward + backward + Adam update) on 20
  sequences x 80 steps with 50 + 50 hidden units; ``reference`` is the literal step loop of
  :mod:`hprnnpb.nn.reference` batched over the 20 sequences, ``fast`` the fused path of
  :meth:`HPRNNPB.forward`. Medians over repeats.
* ``recognition_s``: one 80-step sequence recognised to convergence (max |delta rho| <= 1e-4)
  by :func:`recognize` (L-BFGS; Adam on the fast path is timed too), against a naive loop of
  300 Adam iterations over the reference implementation.
* ``env_steps_per_s``: single-process steps per second of ``NaoObserve-v0`` with rendered
  (160 x 120) and analytic vision, where the simulator package is present;
  ``wrapped_env_steps_per_s``: ``NaoObserveOccluded-v0`` through ``gym.make`` (its checker
  wrappers included), without and with ``ForwardModelObservation``, in the same run.
* ``fit_defaults_s``: ``fit`` with its defaults (8 restarts screened with halving, 3
  finalists) on the reproduction's training data (:mod:`benchmarks.paper.experiment`), with
  1 and 2 worker processes in the same run, and their ratio, and 2 workers without the
  halving (``--fit-defaults``; minutes).
* ``online_step_ms``: median and 95th percentile of one
  :meth:`hprnnpb.inference.online.OnlineRecognizer.step` with the shipped paper-timing forward
  model.

Writes ``OUT/speed.json``, ``OUT/speed.md`` and ``OUT/speed_times.png``.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch

from benchmarks.common.report import Report, machine_meta, md_table, plt
from hpcommon.options import command_parser
from hprnnpb import HPRNNPB, PB, HPConfig, fit, recognize
from hprnnpb.data.dataset import pad
from hprnnpb.nn.cost import energy
from hprnnpb.nn.reference import reference_forward

__all__ = ["figures", "main", "markdown", "median_seconds", "run"]

N_SEQ, T_STEPS = 20, 80


def median_seconds(fn: Callable[[], Any], repeats: int, warmup: int = 3) -> float:
    """Median wall-clock seconds of ``fn`` over ``repeats`` calls after ``warmup``."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def paper_sized_data(seed: int = 0) -> list[np.ndarray]:
    """20 sequences of 80 steps in the paper's encoding (smooth random curves)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2 * np.pi, T_STEPS)
    seqs = []
    for i in range(N_SEQ):
        x = np.zeros((T_STEPS, 4), dtype=np.float32)
        layer = i % 2
        x[:, 2 * layer] = 0.5 + 0.3 * np.sin(t + rng.uniform(0, 6))
        x[:, 2 * layer + 1] = 0.5 + 0.2 * np.cos(2 * t + rng.uniform(0, 6))
        seqs.append(x)
    return seqs


def train_epoch(forward: Callable, model: HPRNNPB, seqs: list[np.ndarray]) -> Callable[[], None]:
    """One learning epoch (forward, BPTT, Adam on weights and rho) with ``forward``."""
    batch = pad(seqs)
    rho_d = torch.zeros(len(seqs), 1, requires_grad=True)
    rho_v = torch.zeros(len(seqs), 1, requires_grad=True)
    opt = torch.optim.Adam([*model.parameters(), rho_d, rho_v], lr=1e-3, fused=True)

    def epoch() -> None:
        opt.zero_grad(set_to_none=True)
        outputs, _ = forward(model, batch.inputs, PB(rho_d, rho_v))
        energy(outputs, batch.targets, batch.mask).backward()
        opt.step()

    return epoch


def naive_recognition(model: HPRNNPB, x: np.ndarray, iterations: int = 300) -> None:
    """The baseline: Adam on rho through the literal step loop, a fixed iteration count."""
    batch = pad([x])
    rho_d = torch.zeros(1, 1, requires_grad=True)
    rho_v = torch.zeros(1, 1, requires_grad=True)
    opt = torch.optim.Adam([rho_d, rho_v], lr=0.05)
    for _ in range(iterations):
        opt.zero_grad()
        out, _ = reference_forward(model, batch.inputs, PB(rho_d, rho_v))
        energy(out, batch.targets, batch.mask).backward()
        opt.step()


def env_speed(n_steps: int) -> dict[str, float] | None:
    """Steps per second of the env, or None where the simulator package lacks the probe."""
    try:
        from nao_observe_env.cli.speed import env_steps_per_s
    except ImportError:
        return None
    return {
        "render_160x120": env_steps_per_s("render", n_steps=n_steps),
        "analytic": env_steps_per_s("analytic", n_steps=n_steps * 10),
    }


def loop_speed(n_steps: int) -> dict[str, Any] | None:
    """The forward model in the loop: recogniser latency, and the registered occluded env
    through gym.make without and with the wrapper (analytic and rendered)."""
    try:
        from nao_observe_env.cli.speed import env_steps_per_s, online_step_ms
    except ImportError:
        return None
    env_id = "NaoObserveOccluded-v0"
    wrapped = {}
    for vision, n in (("analytic", 10 * n_steps), ("render", n_steps)):
        for label, wrap in (("unwrapped", False), ("wrapped", True)):
            wrapped[f"{vision}_{label}"] = env_steps_per_s(
                vision, n_steps=n, env_id=env_id, wrapped=wrap
            )
    return {"online_step_ms": online_step_ms(), "wrapped_env_steps_per_s": wrapped}


def fit_defaults_seconds(workers: Sequence[int] = (1, 2)) -> dict[str, Any]:
    """Wall seconds of ``fit`` with its defaults on the reproduction's training data (the
    main run's model seed), once per worker count; the results must be bitwise equal."""
    from benchmarks.paper.experiment import Settings, experiment_data

    s = Settings()
    data = experiment_data("analytic", s, quiet=True).train
    # each worker count with the defaults, then what the screening's halving buys: the
    # most workers with every restart screened in full
    variants = [(str(n), n, {}) for n in workers]
    variants.append(("no_halving", workers[-1], {"restart_halving": False}))
    seconds, results = {}, {}
    for key, n, changes in variants:
        model = HPRNNPB(HPConfig(n_features=data.n_features), seed=s.model_seed)
        t0 = time.perf_counter()
        result = fit(
            model, list(data.sequences), list(data.labels), progress=False, workers=n, **changes
        )
        seconds[key] = time.perf_counter() - t0
        results[key] = (result.loss_history, result.restart_chosen)
    first = results[str(workers[0])]
    return {
        **seconds,
        "ratio": seconds[str(workers[-1])] / seconds[str(workers[0])],
        "sequences": len(data),
        "bitwise_equal": all(results[str(n)] == first for n in workers),
        "halving_keeps_the_result": results["no_halving"] == first,
    }


def run(
    repeats: int = 30,
    env_steps: int = 300,
    no_env: bool = False,
    naive_iterations: int = 300,
    fit_defaults: bool = False,
) -> dict[str, Any]:
    """Every measure, each against its reference: the payload of speed.json.

    :param repeats: timed repeats per measure.
    :param env_steps: timed env steps per vision.
    :param no_env: skip the env and in-the-loop measures.
    :param naive_iterations: iterations of the naive recognition actually timed (the time is
        scaled to 300).
    :param fit_defaults: also time ``fit``'s defaults with 1 and 2 workers.
    """
    seqs = paper_sized_data()
    model = HPRNNPB(HPConfig(), seed=0)
    fast = median_seconds(train_epoch(HPRNNPB.forward, model, seqs), repeats)
    model = HPRNNPB(HPConfig(), seed=0)
    ref = median_seconds(train_epoch(reference_forward, model, seqs), max(5, repeats // 3))
    epoch = {"reference": ref * 1e3, "fast": fast * 1e3, "ratio": fast / ref}

    trained = HPRNNPB(HPConfig(), seed=0)
    fit(trained, seqs, epochs=300, progress=False)
    x = seqs[3]

    def converge(method: str, iters: list[int]) -> Callable[[], None]:
        def once() -> None:
            _, hist = recognize(
                trained, x, method=method, iterations=1000, lr=0.05, tol=1e-4, return_history=True
            )
            iters.append(len(hist) - 1)

        return once

    iters_lbfgs: list[int] = []
    iters_adam: list[int] = []
    rec = median_seconds(converge("lbfgs", iters_lbfgs), repeats=5, warmup=1)
    rec_adam = median_seconds(converge("adam", iters_adam), repeats=3, warmup=1)
    t0 = time.perf_counter()
    naive_recognition(trained, x, naive_iterations)
    naive = (time.perf_counter() - t0) * 300 / naive_iterations
    recognition = {
        "fast": rec,
        "method": "lbfgs",
        "iterations": int(statistics.median(iters_lbfgs)),
        "adam_fast_path": rec_adam,
        "adam_iterations": int(statistics.median(iters_adam)),
        "naive_300_adam_reference": naive,
        "naive_iterations_timed": naive_iterations,
        "ratio": rec / naive,
    }

    envs = None if no_env else env_speed(env_steps)
    loop = None if no_env else loop_speed(env_steps)
    defaults = fit_defaults_seconds() if fit_defaults else None

    payload: dict[str, Any] = {
        "meta": {**machine_meta(), "sequences": N_SEQ, "steps": T_STEPS, "hidden": "50 + 50"},
        "train_epoch_ms": epoch,
        "recognition_s": rec,
        "recognition": recognition,
        "goals": {
            "train_epoch_fast_le_5ms": epoch["fast"] <= 5.0,
            "train_epoch_ratio_le_0.15": epoch["ratio"] <= 0.15,
            "recognition_le_0.5s": rec <= 0.5,
        },
    }
    if envs is not None:
        payload["env_steps_per_s"] = envs
        payload["goals"]["env_render_ge_100"] = envs["render_160x120"] >= 100
        payload["goals"]["env_analytic_ge_2000"] = envs["analytic"] >= 2000
    if defaults is not None:
        payload["fit_defaults_s"] = defaults
        payload["goals"]["fit_defaults_2_workers_le_0.6"] = defaults["ratio"] <= 0.6
    if loop is not None:
        payload.update(loop)
        payload["goals"]["online_step_median_le_1ms"] = loop["online_step_ms"]["median"] <= 1.0
        payload["goals"]["wrapped_analytic_ge_700"] = (
            loop["wrapped_env_steps_per_s"]["analytic_wrapped"] >= 700
        )
    return payload


def figures(report: Report, payload: dict[str, Any]) -> dict[str, str]:
    """``speed_times.png``: the learning epoch and the recognition against their references."""
    epoch, recognition = payload["train_epoch_ms"], payload["recognition"]
    naive, rec_adam = recognition["naive_300_adam_reference"], recognition["adam_fast_path"]
    rec = recognition["fast"]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
    axes[0].bar(["reference", "fast"], [epoch["reference"], epoch["fast"]], color=["0.6", "C0"])
    axes[0].set_ylabel("ms per epoch")
    axes[0].set_title(f"learning epoch (ratio {epoch['ratio']:.2f})")
    axes[1].bar(
        ["naive 300 Adam", "Adam", "L-BFGS"], [naive, rec_adam, rec], color=["0.6", "C1", "C0"]
    )
    axes[1].set_ylabel("seconds")
    axes[1].set_title("recognition of one 80-step sequence")
    return {"times": report.figure(fig, "times")}


def markdown(payload: dict[str, Any], figs: dict[str, str]) -> str:
    """The text of speed.md; ``figs`` as :func:`figures` returns them."""
    epoch, recognition = payload["train_epoch_ms"], payload["recognition"]
    naive, rec_adam = recognition["naive_300_adam_reference"], recognition["adam_fast_path"]
    rec = recognition["fast"]
    meta = payload["meta"]
    rows = [
        [
            "train epoch (ms)",
            f"{epoch['reference']:.2f}",
            f"{epoch['fast']:.2f}",
            f"{epoch['ratio']:.3f}",
        ],
        ["recognition, L-BFGS (s)", f"{naive:.2f}", f"{rec:.3f}", f"{rec / naive:.3f}"],
        ["recognition, Adam (s)", f"{naive:.2f}", f"{rec_adam:.3f}", f"{rec_adam / naive:.3f}"],
    ]
    lines = [
        "# Speed",
        "",
        f"{meta['date']}, torch {meta['torch']}, {meta['torch_threads']} thread(s).",
        "",
        md_table(["measure", "reference", "fast", "ratio"], rows),
        "",
        f"![times]({figs['times']})",
        "",
    ]
    envs = payload.get("env_steps_per_s")
    if envs is not None:
        lines += [md_table(["env", "steps/s"], [[k, f"{v:.0f}"] for k, v in envs.items()]), ""]
    if "online_step_ms" in payload:
        online = payload["online_step_ms"]
        lines += [
            f"Online recognition step (shipped paper-timing model, {online['steps']} steps, "
            f"{100 * online['hidden_share']:.0f} % hidden): median {online['median']:.3f} ms, "
            f"95th percentile {online['p95']:.3f} ms.",
            "",
            md_table(
                ["NaoObserveOccluded-v0 via gym.make", "steps/s"],
                [[k, f"{v:.0f}"] for k, v in payload["wrapped_env_steps_per_s"].items()],
            ),
            "",
        ]
    if "fit_defaults_s" in payload:
        d = payload["fit_defaults_s"]
        lines += [
            f"`fit` with its defaults on the reproduction's {d['sequences']} training sequences "
            f"(8 restarts screened, 3 finalists): {d['1']:.1f} s with one worker process, "
            f"{d['2']:.1f} s with two (ratio {d['ratio']:.2f}; results bitwise equal: "
            f"{d['bitwise_equal']}). Without the screening's halving (every restart screened "
            f"for 1000 epochs, `restart_halving=False`), two workers took {d['no_halving']:.1f} s "
            f"(the same result: {d['halving_keeps_the_result']}).",
            "",
        ]
    lines += [md_table(["goal", "met"], [[k, v] for k, v in payload["goals"].items()]), ""]
    return "\n".join(lines)


def _print_summary(payload: dict[str, Any]) -> None:
    epoch, recognition = payload["train_epoch_ms"], payload["recognition"]
    print(
        f"train_epoch_ms: reference {epoch['reference']:.2f}, fast {epoch['fast']:.2f}, "
        f"ratio {epoch['ratio']:.3f}"
    )
    print(
        f"recognition_s: {recognition['fast']:.3f} (L-BFGS, {recognition['iterations']} "
        f"iterations to tol 1e-4); Adam on the fast path {recognition['adam_fast_path']:.3f} "
        f"({recognition['adam_iterations']} iterations); naive 300 Adam iterations on the "
        f"reference: {recognition['naive_300_adam_reference']:.2f} s"
    )
    if "fit_defaults_s" in payload:
        d = payload["fit_defaults_s"]
        print(
            f"fit_defaults_s: 1 worker {d['1']:.1f}, 2 workers {d['2']:.1f}, ratio "
            f"{d['ratio']:.2f}, bitwise equal {d['bitwise_equal']}; 2 workers without halving "
            f"{d['no_halving']:.1f} (same result: {d['halving_keeps_the_result']})"
        )
    envs = payload.get("env_steps_per_s")
    if envs is not None:
        print("env_steps_per_s: " + ", ".join(f"{k} {v:.0f}" for k, v in envs.items()))
    if "online_step_ms" in payload:
        online = payload["online_step_ms"]
        print(f"online_step_ms: median {online['median']:.3f}, p95 {online['p95']:.3f}")
        print(
            "wrapped_env_steps_per_s: "
            + ", ".join(f"{k} {v:.0f}" for k, v in payload["wrapped_env_steps_per_s"].items())
        )


def main(argv: Sequence[str] | None = None) -> int:
    parser = command_parser("python -m benchmarks.speed", __doc__, out="reports")
    parser.add_argument("--repeats", type=int, default=30, help="timed repeats per measure")
    parser.add_argument("--threads", type=int, default=1, help="torch threads")
    parser.add_argument("--env-steps", type=int, default=300, help="timed env steps per vision")
    parser.add_argument("--no-env", action="store_true", help="skip the env measurement")
    parser.add_argument(
        "--naive-iterations",
        type=int,
        default=300,
        help="iterations of the naive recognition",
    )
    parser.add_argument(
        "--fit-defaults",
        action="store_true",
        help="also time fit's defaults with 1 and 2 worker processes (minutes)",
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    payload = run(
        args.repeats, args.env_steps, args.no_env, args.naive_iterations, args.fit_defaults
    )
    _print_summary(payload)
    report = Report("speed", args.out)
    figs = figures(report, payload)
    report.write_json(payload)
    md = report.write_markdown(markdown(payload, figs))
    print(f"Report: {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
