"""Object permanence: how well each method fills in the ball while the screen hides it.

    python -m benchmarks.occlusion [--quick] [--out reports/] [--seeds N]

Seeded episodes (seeds 10000 + i, never used in pretraining) of every primitive x colour,
for both timing presets (paper: one 80 s loop; smooth: five 16 s loops), analytic vision.
Each episode hides the ball behind the screen for one window each of 1, 2, 4 and 8 s, in a
random order at random times, every window after at least 8 s of visible ball. Hidden = the
steps where the env reports the ball not visible. Two head conditions: still, and a scripted
yaw sinusoid (0.15 rad, 20 s period) that keeps the ball in the image.

Every method gets the same observations in the reference frame (:mod:`benchmarks.common.streams`)
and is scored against the true projection there, in pixels at 160 x 120:

- ``rmse_hidden_px``: RMSE of the estimate over the hidden steps;
- ``rmse_visible_px``: RMSE of the one-step prediction made for each visible step (the
  estimate itself is the observation there);
- ``by_window_s``: hidden RMSE per window length; ``error_vs_steps``: per step since the ball
  disappeared.

Methods (:mod:`benchmarks.common.trackers`): the shipped HP-RNNPB forward model (online
recognition), ``cv2.KalmanFilter`` constant velocity / acceleration with (q, r) set for
the lowest fill-in error on gaps cut into the pretraining episodes (and, as
``kalman_cv_ml`` / ``kalman_ca_ml``, by the likelihood of their innovations; never on these
episodes), hold-last-seen, and the shipped Elman and GRU baselines (same data and budget as
the HP-RNNPB; on the paper timing all three run in event time, see :mod:`hprnnpb.inference.timing`).
Writes ``occlusion.json``, ``occlusion.md`` and ``occlusion_*.png``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from benchmarks.common.fill_in import WINDOWS_S, Scores, draw_episode, rmse, score
from benchmarks.common.report import Report, machine_meta, md_table, plt
from benchmarks.common.streams import PX, Stream, head_sinusoid, record_stream
from benchmarks.common.trackers import (
    EXTRA_METHODS,
    METHODS,
    HoldLast,
    KalmanTracker,
    OnlineHPRNNPB,
    RNNTracker,
    Tracker,
    tune_kalman,
)
from hpcommon.options import command_parser
from hpcommon.progress import progress_bar
from hprnnpb import load
from hprnnpb.baselines.files import load_predictor
from hprnnpb.inference.online import OnlineRecognizer
from nao_observe_env.envs.env import NaoObserveEnv
from nao_observe_env.envs.settings import EnvSettings
from nao_observe_env.training.pretrain import record_forward_data
from nao_observe_env.wrappers.pretrained import baseline_path, find_forward_model

__all__ = [
    "WINDOWS_S",
    "Scores",
    "draw_episode",
    "main",
    "run_timing",
    "score",
]

#: Loops per evaluation episode (80 s either way).
EPISODE_LOOPS = {"paper": 1, "smooth": 5}
FIRST_SEED = 10_000


def methods_for(timing: str, models: dict[str, Any], kalman: dict[str, dict]) -> dict[str, Tracker]:
    """Fresh trackers of every method for one timing preset."""
    fm = models["hprnnpb"]
    return {
        "hprnnpb": OnlineHPRNNPB(OnlineRecognizer.from_checkpoint(fm)),
        "kalman_cv": KalmanTracker(2, kalman["kalman_cv"]["q"], kalman["kalman_cv"]["r"]),
        "kalman_ca": KalmanTracker(3, kalman["kalman_ca"]["q"], kalman["kalman_ca"]["r"]),
        **{
            name: KalmanTracker(2 if "cv" in name else 3, kalman[name]["q"], kalman[name]["r"])
            for name in EXTRA_METHODS
        },
        "hold_last": HoldLast(),
        "elman": RNNTracker(*models["elman"], "elman"),
        "gru": RNNTracker(*models["gru"], "gru"),
    }


def _tuning_streams(
    timing: str, meta: dict[str, Any], quick: bool
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Pretraining episodes (re-recorded with their seed, analytic vision) with simulated
    gaps of 5, 10, 20 and 40 steps: what the Kalman filters are tuned on."""
    settings = EnvSettings(vision="analytic", timing=timing)
    data_meta = meta["data"]
    data = record_forward_data(
        settings,
        per_class=1 if quick else data_meta["per_class"],
        loops=data_meta["loops"],
        seed=data_meta["seed"],
        progress=False,
    )
    rng = np.random.default_rng(0)
    streams = []
    for seq in data.sequences:
        hidden = np.zeros(len(seq), dtype=bool)
        t = 20
        for gap in rng.permutation([5, 10, 20, 40]):
            t += int(rng.integers(20, 60))
            if t + gap >= len(seq):
                break
            hidden[t : t + gap] = True
            t += gap
        streams.append((seq.astype(float), hidden))
    return streams


def run_timing(timing: str, seeds: Sequence[int], quick: bool) -> dict[str, Any]:
    """Every method on every episode of one timing preset, head still and moving."""
    settings = EnvSettings(vision="analytic", timing=timing)
    fm = load(find_forward_model(settings))
    models = {
        "hprnnpb": fm,
        "elman": load_predictor(baseline_path("elman", timing)),
        "gru": load_predictor(baseline_path("gru", timing)),
    }
    kalman = tune_kalman(
        _tuning_streams(timing, fm.metadata, quick),
        PX.repeat(1),
        2 * len(settings.colours),
        qs=(1e-5, 1e-3, 1e-2) if quick else (1e-6, 1e-5, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2),
        rs=(3e-3, 3e-2) if quick else (1e-3, 3e-3, 1e-2, 3e-2, 1e-1),
    )
    env = NaoObserveEnv(vision="analytic", timing=timing, loops=EPISODE_LOOPS[timing])
    results: dict[str, dict[str, Scores]] = {"still": {}, "moving": {}}
    example: dict[str, Any] = {}
    episodes = 0
    try:
        jobs = [(s, p, c) for s in seeds for p in env.primitives for c in env.colours]
        for seed, prim, colour in progress_bar(jobs, desc=f"occlusion[{timing}]"):
            options = draw_episode(env, seed, prim, colour)
            windows = options["occlusion"]
            for head, target in (("still", None), ("moving", head_sinusoid())):
                stream = record_stream(env, seed, options, target)
                stream.meta["occlusion"] = windows
                for name, tracker in methods_for(timing, models, kalman).items():
                    sc = results[head].setdefault(name, Scores.empty())
                    est = score(tracker, stream, env.dt, sc)
                    if head == "still" and not example:
                        example["stream"] = stream
                    if head == "still" and example.get("stream") is stream:
                        example[name] = est
                episodes += 1
    finally:
        env.close()
    still, moving = results["still"], results["moving"]
    longest = round(max(WINDOWS_S) / settings.dt)
    every = (*METHODS, *EXTRA_METHODS)
    out = {
        "rmse_hidden_px": {m: rmse(still[m].hidden) for m in every},
        "rmse_visible_px": {m: rmse(still[m].visible) for m in every},
        "by_window_s": {m: {w: rmse(v) for w, v in still[m].by_window.items()} for m in every},
        "error_vs_steps": {
            m: [rmse(still[m].by_step.get(k, [])) for k in range(1, longest + 1)] for m in every
        },
        "head_moving": {
            "rmse_hidden_px": {m: rmse(moving[m].hidden) for m in every},
            "rmse_visible_px": {m: rmse(moving[m].visible) for m in every},
        },
        "episodes": episodes,
        "hidden_steps": len(still["hprnnpb"].hidden),
        "kalman": kalman,
        "forward_model": {"epochs": fm.fit_result.epochs, "command": fm.metadata.get("command")},
    }
    h, hm = out["rmse_hidden_px"], out["head_moving"]["rmse_hidden_px"]
    out["goals"] = {
        "hidden_le_half_kalman_cv": h["hprnnpb"] <= 0.5 * h["kalman_cv"],
        "hidden_below_hold_last": h["hprnnpb"] < h["hold_last"],
        "moving_le_half_kalman_cv": hm["hprnnpb"] <= 0.5 * hm["kalman_cv"],
        "moving_below_hold_last": hm["hprnnpb"] < hm["hold_last"],
        "moving_le_1.3_still": hm["hprnnpb"] <= 1.3 * h["hprnnpb"],
    }
    out["_example"] = example
    return out


STYLE = {
    "hprnnpb": ("C0", "-"),
    "kalman_cv": ("C3", "--"),
    "kalman_ca": ("C1", "--"),
    "hold_last": ("0.5", ":"),
    "elman": ("C4", "-."),
    "gru": ("C2", "-."),
}


def figures(report: Report, timings: dict[str, dict[str, Any]], dt: float) -> dict[str, str]:
    names = {}
    fig, axes = plt.subplots(1, len(timings), figsize=(6 * len(timings), 4), sharey=False)
    for ax, (timing, T) in zip(np.atleast_1d(axes), timings.items(), strict=True):
        for m in METHODS:
            err = T["error_vs_steps"][m]
            c, ls = STYLE[m]
            ax.plot(np.arange(1, len(err) + 1) * dt, err, color=c, ls=ls, label=m)
        ax.set_xlabel("time since the ball disappeared (s)")
        ax.set_ylabel("RMSE of the fill-in (px at 160x120)")
        ax.set_title(f"{timing} timing, head still")
        ax.set_yscale("log")
    np.atleast_1d(axes)[0].legend(fontsize=8)
    names["error"] = report.figure(fig, "error_vs_steps")
    for timing, T in timings.items():
        ex = T["_example"]
        stream: Stream = ex["stream"]
        layer = int(np.argmax(np.abs(stream.truth[0]).reshape(-1, 2).sum(1)))
        t = np.arange(len(stream.hidden)) * dt
        fig, axes = plt.subplots(2, 1, figsize=(11, 5.5), sharex=True)
        for j, (ax, axis) in enumerate(zip(axes, ("u", "v"), strict=True)):
            ax.plot(t, stream.truth[:, 2 * layer + j] * PX[j], "k.", ms=2, label="true")
            for m in ("hprnnpb", "gru", "kalman_cv", "hold_last"):
                c, ls = STYLE[m]
                est = np.where(stream.hidden, ex[m][:, 2 * layer + j] * PX[j], np.nan)
                ax.plot(t, est, color=c, ls=ls, label=m)
            for start, n in stream.gaps():
                ax.axvspan(start * dt, (start + n) * dt, color="0.9", zorder=0)
            ax.set_ylabel(f"{axis} (px, reference image)")
        axes[0].legend(fontsize=8, ncol=5)
        axes[-1].set_xlabel("time (s); grey: ball hidden")
        meta = stream.meta
        axes[0].set_title(
            f"{timing} timing: {meta['primitive']}, {meta['colour']}, seed {meta['seed']}: "
            "true path and fill-ins while hidden"
        )
        names[f"episode_{timing}"] = report.figure(fig, f"episode_{timing}")
    return names


def markdown(payload: dict[str, Any], figs: dict[str, str]) -> str:
    lines = [
        "# Object permanence: filling in the hidden ball",
        "",
        f"{payload['episodes']} episodes ({payload['meta']['mode']} run, "
        f"{payload['meta']['date']}):"
        " every primitive x colour, seeds from 10000, analytic vision, windows of 1, 2, 4 and 8 s"
        " per episode. Errors in pixels at 160x120 in the reference image (the head's start"
        " pose). *hidden*: the estimate while the env reports the ball not visible; *visible*:"
        " the one-step prediction for each visible step. *hprnnpb*: the shipped forward model"
        ' through `OnlineRecognizer` with its default recognition (`method="ekf"`, as in the'
        " env wrapper) and the training PB table as its bank of hypotheses. Paper timing: the"
        " HP-RNNPB, Elman and GRU were trained on the waypoints and run in event time with the"
        " dwell timing their checkpoints record (`hprnnpb.inference.timing`); smooth timing:"
        " every step.",
        "",
    ]
    for timing, T in payload["timings"].items():
        rows = []
        for m in (*METHODS, *EXTRA_METHODS):
            w = T["by_window_s"][m]
            rows.append(
                [
                    m,
                    f"{T['rmse_hidden_px'][m]:.2f}",
                    f"{T['head_moving']['rmse_hidden_px'][m]:.2f}",
                    f"{T['rmse_visible_px'][m]:.2f}",
                ]
                + [f"{w[k]:.2f}" for k in w]
            )
        k = T["kalman"]
        lines += [
            f"## {timing} timing ({T['episodes']} episodes, {T['hidden_steps']} hidden steps"
            " head still)",
            "",
            md_table(
                [
                    "method",
                    "hidden, still",
                    "hidden, head moving",
                    "visible (1 step)",
                    "1 s window",
                    "2 s",
                    "4 s",
                    "8 s",
                ],
                rows,
            ),
            "",
            "Kalman noise, set on the pretraining episodes: for the lowest fill-in error "
            f"(kalman_cv: q = {k['kalman_cv']['q']:g}, r = {k['kalman_cv']['r']:g}; kalman_ca: "
            f"q = {k['kalman_ca']['q']:g}, r = {k['kalman_ca']['r']:g}) and by maximum "
            f"likelihood of the innovations (kalman_cv_ml: q = {k['kalman_cv_ml']['q']:g}, "
            f"r = {k['kalman_cv_ml']['r']:g}; kalman_ca_ml: q = {k['kalman_ca_ml']['q']:g}, "
            f"r = {k['kalman_ca_ml']['r']:g}), image units. The goals compare with the "
            "fill-in-tuned filter, the stronger one here.",
            "",
            md_table(["goal", "met"], [[g, v] for g, v in T["goals"].items()]),
            "",
            f"![episode]({figs[f'episode_{timing}']})",
            "",
        ]
    lines += [f"![error vs steps]({figs['error']})", ""]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = command_parser("python -m benchmarks.occlusion", __doc__, out="reports")
    parser.add_argument("--quick", action="store_true", help="1 seed, smaller Kalman grid")
    parser.add_argument("--seeds", type=int, default=None, help="seeds per class (5; quick 1)")
    parser.add_argument(
        "--timings",
        nargs="+",
        choices=("paper", "smooth"),
        default=["paper", "smooth"],
        help="timing presets (paper smooth)",
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    n_seeds = args.seeds or (1 if args.quick else 5)
    seeds = [FIRST_SEED + i for i in range(n_seeds)]
    t0 = time.perf_counter()
    timings = {t: run_timing(t, seeds, args.quick) for t in args.timings}
    report = Report("occlusion", args.out)
    figs = figures(report, timings, 0.2)
    for T in timings.values():
        T.pop("_example")
    payload = {
        "timings": timings,
        "episodes": sum(T["episodes"] for T in timings.values()),
        "meta": {
            **machine_meta(),
            "mode": "quick" if args.quick else "full",
            "seeds": seeds,
            "seconds": time.perf_counter() - t0,
        },
    }
    report.write_json(payload)
    md = report.write_markdown(markdown(payload, figs))
    for timing, T in timings.items():
        h = T["rmse_hidden_px"]
        print(f"[{timing}] hidden RMSE px: " + ", ".join(f"{m} {h[m]:.2f}" for m in METHODS))
        print(f"[{timing}] goals: {T['goals']}")
    print(f"Report: {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
