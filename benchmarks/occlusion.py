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
episodes), hold-last-seen, the shipped Elman and GRU baselines (same data and budget as
the HP-RNNPB; on the paper timing all three run in event time, see :mod:`hprnnpb.inference.timing`),
and, from the same pretraining recordings, ``kalman_cv_event``, ``template`` (the nearest
recording, time-aligned) and ``family_gaussian`` (a Gaussian over the recordings' Fourier
coefficients, filtered on the visible history), each in event time on the paper timing;
and ``elman_hold``, ``gru_hold``, ``kalman_cv_event_hold``, ``template_hold`` and
``family_gaussian_hold``, those baselines weighed against the hold hypothesis
(:mod:`hprnnpb.inference.hold`, each at its tau of ``HOLD_TAUS``), as the HP-RNNPB is where its
checkpoint records ``hold``. The goals compare with the better of ``gru`` and
``gru_hold`` in each column.
Writes ``occlusion.json``, ``occlusion.md`` and ``occlusion_*.png``.
"""

from __future__ import annotations

import argparse
import copy
import functools
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from benchmarks.common.fill_in import (
    EPISODE_LOOPS,
    EPISODE_SEEDS,
    FIRST_SEED,
    WINDOWS_S,
    Scores,
    draw_episode,
    fill_in_text,
    rmse,
    score,
)
from benchmarks.common.models import model_paths
from benchmarks.common.movements import (
    NOVEL_EPISODE_SEEDS,
    NOVEL_MEMBERS,
    held_out_movements,
)
from benchmarks.common.recordings import family_tracker, pretraining_data, template_tracker
from benchmarks.common.report import Report, machine_meta, md_table, plt
from benchmarks.common.streams import PX, Stream, head_sinusoid, record_stream
from benchmarks.common.trackers import (
    EVENT_METHODS,
    EXTRA_METHODS,
    HOLD_METHODS,
    HOLD_TAUS,
    METHODS,
    EventTime,
    FamilyGaussianTracker,
    HoldLast,
    KalmanTracker,
    TemplateTracker,
    Tracker,
    learned_trackers,
    tune_event_kalman,
    tune_kalman,
)
from hpcommon.encoding import decode
from hpcommon.options import command_parser, int_type
from hpcommon.progress import progress_bar
from hprnnpb import load, read_metadata
from hprnnpb.baselines.files import load_predictor
from hprnnpb.inference.posterior import recognition_of
from hprnnpb.inference.timing import dwell_timing_of
from nao_observe_env.envs.env import NaoObserveEnv

__all__ = [
    "WINDOWS_S",
    "Scores",
    "draw_episode",
    "main",
    "run_timing",
    "score",
]

#: The Kalman variants the headline compares with (the best of them, column by column),
#: the event-time one weighed against the hold hypothesis among them.
KALMANS: tuple[str, ...] = (
    "kalman_cv",
    "kalman_ca",
    "kalman_cv_ml",
    "kalman_ca_ml",
    "kalman_cv_event",
    "kalman_cv_event_hold",
)
#: Every method, in report order.
ALL_METHODS: tuple[str, ...] = (*METHODS, *EXTRA_METHODS, *EVENT_METHODS, *HOLD_METHODS)


def methods_for(
    timing: str,
    models: dict[str, Any],
    kalman: dict[str, dict],
    template: TemplateTracker,
    family: FamilyGaussianTracker,
) -> dict[str, Tracker]:
    """Fresh trackers of every method for one timing preset (``template`` and ``family``,
    built from the recordings once per run, are shared: :func:`score` resets every
    tracker)."""
    fm = models["hprnnpb"]
    event = dwell_timing_of(fm.metadata)

    def kf(name: str) -> KalmanTracker:
        order = 3 if "ca" in name else 2
        return KalmanTracker(order, kalman[name]["q"], kalman[name]["r"])

    return {
        **learned_trackers(models),
        **{name: kf(name) for name in ("kalman_cv", "kalman_ca", *EXTRA_METHODS)},
        "hold_last": HoldLast(),
        **{
            f"{name}{suffix}": EventTime(inner, event, f"{name}{suffix}", hold=hold)
            for name, inner in (
                ("kalman_cv_event", kf("kalman_cv_event")),
                ("template", template),
                ("family_gaussian", family),
            )
            for suffix, hold in (("", None), ("_hold", HOLD_TAUS[f"{name}_hold"]))
        },
    }


@functools.cache
def _tuned(timing: str, path: Path, quick: bool) -> tuple[tuple[np.ndarray, ...], dict[str, dict]]:
    """The pretraining recordings of the model at ``path`` and the Kalman filters' noise
    tuned on them: once per model in a run (the paper part and the novel part share them)."""
    fm = load(path)
    recordings, tuning = pretraining_data(timing, path, quick)
    grid = {
        "qs": (1e-5, 1e-3, 1e-2) if quick else (1e-6, 1e-5, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2),
        "rs": (3e-3, 3e-2) if quick else (1e-3, 3e-3, 1e-2, 3e-2, 1e-1),
    }
    width = 2 * fm.model.config.n_features
    kalman = tune_kalman(tuning, PX.repeat(1), width, **grid)
    kalman |= tune_event_kalman(tuning, PX.repeat(1), width, dwell_timing_of(fm.metadata), **grid)
    return recordings, kalman


def run_timing(
    timing: str,
    seeds: Sequence[int],
    quick: bool,
    *,
    primitives: Sequence[str] | None = None,
    paths: dict[str, Path] | None = None,
    moving_vision: str = "analytic",
) -> dict[str, Any]:
    """Every method on every episode of one timing preset, head still and moving.

    :param primitives: the movements (default: the env's, the paper's cosine and square).
    :param paths: the models (:func:`model_paths`; default: the shipped ones).
    :param moving_vision: the head-moving condition's vision: ``"render"`` (the rendered
        camera and colour detection, so detection and the gaze transform are exercised) or
        ``"analytic"`` (the exact projection).
    """
    paths = model_paths(timing) if paths is None else paths
    fm = load(paths["hprnnpb"])
    models = {
        "hprnnpb": fm,
        "elman": load_predictor(paths["elman"]),
        "gru": load_predictor(paths["gru"]),
    }
    recordings, tuned = _tuned(timing, Path(paths["hprnnpb"]).resolve(), quick)
    kalman = copy.deepcopy(tuned)  # the payload's own copy
    template = template_tracker(timing, fm.metadata, recordings)
    family = family_tracker(timing, fm.metadata, recordings)
    extra = {} if primitives is None else {"primitives": tuple(primitives)}
    loops = EPISODE_LOOPS[timing]
    env = NaoObserveEnv(vision="analytic", timing=timing, loops=loops, **extra)
    moving_env = (
        env
        if moving_vision == "analytic"
        else NaoObserveEnv(vision=moving_vision, timing=timing, loops=loops, **extra)
    )
    results: dict[str, dict[str, Scores]] = {"still": {}, "moving": {}}
    example: dict[str, Any] = {}
    episodes = 0
    try:
        jobs = [(s, p, c) for s in seeds for p in env.primitives for c in env.colours]
        for seed, prim, colour in progress_bar(jobs, desc=f"occlusion[{timing}]"):
            options = draw_episode(env, seed, prim, colour)
            for head, target, where in (
                ("still", None, env),
                ("moving", head_sinusoid(), moving_env),
            ):
                stream = record_stream(where, seed, options, target)
                for name, tracker in methods_for(timing, models, kalman, template, family).items():
                    sc = results[head].setdefault(name, Scores.empty())
                    est = score(tracker, stream, env.dt, sc)
                    if head == "still" and not example:
                        example["stream"] = stream
                    if head == "still" and example.get("stream") is stream:
                        example[name] = est
                episodes += 1
    finally:
        env.close()
        if moving_env is not env:
            moving_env.close()
    still, moving = results["still"], results["moving"]
    longest = round(max(WINDOWS_S) / env.dt)
    every = ALL_METHODS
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
            "vision": moving_vision,
        },
        "episodes": episodes,
        "hidden_steps": len(still["hprnnpb"].hidden),
        "kalman": kalman,
        "parameters": {
            "hprnnpb": sum(p.numel() for p in fm.model.parameters()),
            "elman": models["elman"][0].config.parameter_count(),
            "gru": models["gru"][0].config.parameter_count(),
        },
        "forward_model": {
            "epochs": fm.fit_result.epochs,
            "command": fm.metadata.get("command"),
            "file": Path(paths["hprnnpb"]).name,
            "family": (fm.metadata.get("data") or {}).get("family"),
            "recognition": recognition_of(fm.metadata, complete=True),
        },
    }
    out["best_kalman"] = best_kalman(out)
    out["goals"] = _goals(out, novel=primitives is not None)
    out["_example"] = example
    return out


def best_kalman(T: dict[str, Any]) -> dict[str, Any]:
    """The best Kalman variant (:data:`KALMANS`) for each column, chosen on these episodes:
    the choice favours the baseline, so a goal met against it is met against every variant."""

    def best(values: dict[str, float]) -> dict[str, Any]:
        name = min(KALMANS, key=lambda m: values[m])
        return {"method": name, "rmse_px": values[name]}

    return {
        "hidden": best(T["rmse_hidden_px"]),
        "visible": best(T["rmse_visible_px"]),
        "hidden_moving": best(T["head_moving"]["rmse_hidden_px"]),
        "by_window_s": {
            w: best({m: T["by_window_s"][m][w] for m in KALMANS})
            for w in T["by_window_s"]["hprnnpb"]
        },
    }


def better_gru(values: dict[str, float]) -> float:
    """The better of ``gru`` and ``gru_hold`` in one column: the goals' GRU."""
    return min(values["gru"], values["gru_hold"])


def _goals(T: dict[str, Any], *, novel: bool) -> dict[str, bool]:
    h, hm = T["rmse_hidden_px"], T["head_moving"]["rmse_hidden_px"]
    v, bk = T["rmse_visible_px"], T["best_kalman"]
    if novel:
        return {
            "hidden_le_0.8_gru": h["hprnnpb"] <= 0.8 * better_gru(h),
            "hidden_le_half_best_kalman": h["hprnnpb"] <= 0.5 * bk["hidden"]["rmse_px"],
            "moving_le_0.8_gru": hm["hprnnpb"] <= 0.8 * better_gru(hm),
            "moving_le_half_best_kalman": hm["hprnnpb"] <= 0.5 * bk["hidden_moving"]["rmse_px"],
        }
    return {
        "hidden_le_half_best_kalman": h["hprnnpb"] <= 0.5 * bk["hidden"]["rmse_px"],
        "hidden_below_hold_last": h["hprnnpb"] < h["hold_last"],
        "moving_le_half_best_kalman": hm["hprnnpb"] <= 0.5 * bk["hidden_moving"]["rmse_px"],
        "moving_below_hold_last": hm["hprnnpb"] < hm["hold_last"],
        "moving_le_1.3_still": hm["hprnnpb"] <= 1.3 * h["hprnnpb"],
        "hidden_le_gru": h["hprnnpb"] <= better_gru(h),
        "visible_le_1.2_gru": v["hprnnpb"] <= 1.2 * better_gru(v),
    }


STYLE = {
    "hprnnpb": ("C0", "-"),
    "kalman_cv": ("C3", "--"),
    "kalman_ca": ("C1", "--"),
    "hold_last": ("0.5", ":"),
    "elman": ("C4", "-."),
    "gru": ("C2", "-."),
    "kalman_cv_event": ("C5", "--"),
    "template": ("C8", ":"),
    "family_gaussian": ("C9", "--"),
    "elman_hold": ("C4", ":"),
    "gru_hold": ("C2", ":"),
    "kalman_cv_event_hold": ("C5", ":"),
    "template_hold": ("C8", "-."),
    "family_gaussian_hold": ("C9", ":"),
}


def _episode_figure(
    report: Report, T: dict[str, Any], dt: float, title: str, name: str, methods: Sequence[str]
) -> str:
    """The example episode's true path and each method's fill-in while the ball is hidden."""
    ex = T["_example"]
    stream: Stream = ex["stream"]
    layer = int(decode(stream.truth[:1])[1][0])
    t = np.arange(len(stream.hidden)) * dt
    fig, axes = plt.subplots(2, 1, figsize=(11, 5.5), sharex=True)
    for j, (ax, axis) in enumerate(zip(axes, ("u", "v"), strict=True)):
        ax.plot(t, stream.truth[:, 2 * layer + j] * PX[j], "k.", ms=2, label="true")
        for m in methods:
            c, ls = STYLE[m]
            est = np.where(stream.hidden, ex[m][:, 2 * layer + j] * PX[j], np.nan)
            ax.plot(t, est, color=c, ls=ls, label=m)
        for start, n in stream.gaps():
            ax.axvspan(start * dt, (start + n) * dt, color="0.9", zorder=0)
        ax.set_ylabel(f"{axis} (px, reference image)")
    axes[0].legend(fontsize=8, ncol=len(methods) + 1)
    axes[-1].set_xlabel("time (s); grey: ball hidden")
    meta = stream.meta
    axes[0].set_title(
        f"{title}: {meta['primitive']}, {meta['colour']}, seed {meta['seed']}: "
        "true path and fill-ins while hidden"
    )
    return report.figure(fig, name)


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
        names[f"episode_{timing}"] = _episode_figure(
            report,
            T,
            dt,
            f"{timing} timing",
            f"episode_{timing}",
            ("hprnnpb", "gru", "kalman_cv", "hold_last"),
        )
    return names


def novel_figures(report: Report, timings: dict[str, dict[str, Any]], dt: float) -> dict[str, str]:
    """One held-out movement filled in by each method, per timing."""
    return {
        f"novel_episode_{timing}": _episode_figure(
            report,
            T,
            dt,
            f"{timing} timing, held out",
            f"novel_episode_{timing}",
            (
                "hprnnpb",
                "gru",
                "elman",
                "kalman_cv_event",
                "template",
                "family_gaussian",
                "gru_hold",
                "hold_last",
            ),
        )
        for timing, T in timings.items()
    }


def _section(title: str, T: dict[str, Any]) -> list[str]:
    """One timing's tables: every method, the best Kalman filter, the goals."""
    rows = []
    for m in ALL_METHODS:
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
    bk = T["best_kalman"]
    rows.append(
        [
            "*best Kalman*",
            f"{bk['hidden']['rmse_px']:.2f} ({bk['hidden']['method']})",
            f"{bk['hidden_moving']['rmse_px']:.2f} ({bk['hidden_moving']['method']})",
            f"{bk['visible']['rmse_px']:.2f} ({bk['visible']['method']})",
        ]
        + [f"{b['rmse_px']:.2f} ({b['method']})" for b in bk["by_window_s"].values()]
    )
    k = T["kalman"]
    noise = "; ".join(f"{name}: q = {k[name]['q']:g}, r = {k[name]['r']:g}" for name in k)
    params = ", ".join(f"{m} {n:,}" for m, n in T["parameters"].items())
    vision = T["head_moving"]["vision"]
    return [
        f"## {title} ({T['episodes']} episodes, {T['hidden_steps']} hidden steps head still)",
        "",
        f"Forward model `{T['forward_model']['file']}` ({fill_in_text(T['forward_model'])}); "
        f"parameters: {params}. Head moving: "
        + (
            "the rendered camera and colour detection, mapped into the reference frame."
            if vision == "render"
            else "analytic vision (the exact projection: the gaze transform is exact, so "
            "this column repeats the still one up to the head's effect on visibility)."
        ),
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
        "Kalman noise, set on the pretraining episodes (fill-in error, or for `_ml` the "
        f"likelihood of the innovations), image units: {noise} (`kalman_cv_event_hold`: "
        "`kalman_cv_event`'s). *best Kalman*: the best "
        "variant for each column, chosen on these episodes (in the baseline's favour); the "
        "goals compare with it, and with the better of `gru` and `gru_hold` in each column.",
        "",
        md_table(["goal", "met"], [[g, v] for g, v in T["goals"].items()]),
        "",
    ]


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
        ' through `OnlineRecognizer` with its default recognition (`method="ekf"`) and the'
        " settings its checkpoint records, as in the env wrapper. Paper timing: the HP-RNNPB,"
        " Elman, GRU, `kalman_cv_event`, `template` and `family_gaussian` step on the"
        " waypoints, in event time with the dwell timing the forward model's checkpoint records"
        " (`hprnnpb.inference.timing`); smooth timing: every step. *family_gaussian*: a"
        " Gaussian over the Fourier coefficients of the pretraining recordings' paths (6"
        " harmonics over two loops), the Kalman filter of that prior on the visible history,"
        " not told where in its loop the movement is (`benchmarks.common.trackers`)."
        " *`<method>_hold`*: that method weighed against the ball's holding still"
        " (`hprnnpb.inference.hold`), as the HP-RNNPB is where its checkpoint records `hold`,"
        " tempered by "
        + ", ".join(f"{tau:g} (`{m}`)" for m, tau in HOLD_TAUS.items())
        + " checked steps; `kalman_cv_event_hold` is one of the Kalman variants.",
        "",
        "Models: "
        + (
            "**the family models** (`nao-observe pretrain --family mixed`, "
            "`forward_family_<timing>.pt`) and the Elman and GRU baselines trained on their "
            "data (`*_family_<timing>.pt`)."
            if payload["meta"].get("models") == "family"
            else f"{payload['meta'].get('models', 'paper data')}: the wrapper's default for "
            "the paper's movements (`forward_<timing>.pt`, trained on the paper's cosine and "
            "square) and the baselines trained on its data (`elman_<timing>.pt`, "
            "`gru_<timing>.pt`)."
        ),
        "",
    ]
    models = payload["meta"].get("models", "paper data")
    if models in ("family", "paper data"):  # the shipped files: their seed page
        flag, where = (
            (" --family-models", "the held-out movements of the novel part below")
            if models == "family"
            else ("", "the paper's movements")
        )
        lines += [
            "Each network here is one file, one draw of its training seed. "
            f"`python -m benchmarks.model_seeds{flag}` ([model_seeds.md](model_seeds.md), "
            "beside this page) retrains each from five seeds with the same recipe and data, "
            f"and scores them on {where}: this page's episodes and more.",
            "",
        ]
    for timing, T in payload["timings"].items():
        lines += _section(f"{timing} timing", T)
        lines += [f"![episode]({figs[f'episode_{timing}']})", ""]
    novel = payload.get("novel")
    if novel:
        lines += [
            "# Movements the models never saw",
            "",
            "The same methods, models and Kalman noise on held-out movements: "
            + ", ".join(f"`{m}`" for m in novel["movements"])
            + ". None of them is in any model's training data.",
            "",
        ]
        for timing, T in novel["timings"].items():
            lines += _section(f"{timing} timing, held-out movements", T)
            key = f"novel_episode_{timing}"
            if key in figs:
                lines += [f"![episode]({figs[key]})", ""]
    if "error" in figs:
        lines += [f"![error vs steps]({figs['error']})", ""]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = command_parser("python -m benchmarks.occlusion", __doc__, out="reports")
    parser.add_argument("--quick", action="store_true", help="1 seed, smaller Kalman grid")
    parser.add_argument(
        "--seeds",
        type=int_type(1),
        default=None,
        help=f"seeds per class ({EPISODE_SEEDS}; quick 1)",
    )
    parser.add_argument(
        "--timings",
        nargs="+",
        choices=("paper", "smooth"),
        default=["paper", "smooth"],
        help="timing presets (paper smooth)",
    )
    parser.add_argument(
        "--novel",
        choices=("test", "dev", "off"),
        default="test",
        help="the held-out part: test movements (the circle, figure eight, triangle and "
        "held-out family members), dev (development family members only: for choosing a "
        "recipe), off",
    )
    models = parser.add_mutually_exclusive_group()
    models.add_argument(
        "--family-models",
        action="store_true",
        help="the shipped family models and the baselines trained on their data "
        "(forward_/elman_/gru_family_<timing>.pt) instead of the paper-data ones",
    )
    models.add_argument(
        "--models-dir",
        default=None,
        help="use forward_/elman_/gru_<timing>.pt from this folder (default: the shipped)",
    )
    parser.add_argument(
        "--moving-vision",
        choices=("render", "analytic"),
        default=None,
        help="vision of the head-moving condition (default: render; quick: analytic)",
    )
    parser.add_argument(
        "--paper-movements",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="run the part on the paper's movements",
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    n_seeds = args.seeds or (1 if args.quick else EPISODE_SEEDS)
    seeds = [FIRST_SEED + i for i in range(n_seeds)]
    vision = args.moving_vision or ("analytic" if args.quick else "render")
    t0 = time.perf_counter()
    paths = {t: model_paths(t, args.models_dir, family=args.family_models) for t in args.timings}
    common = {"moving_vision": vision}
    timings = (
        {t: run_timing(t, seeds, args.quick, paths=paths[t], **common) for t in args.timings}
        if args.paper_movements
        else {}
    )
    novel: dict[str, Any] | None = None
    if args.novel != "off":
        family = "mixed"
        for t in args.timings:
            spec = (read_metadata(paths[t]["hprnnpb"]).get("data") or {}).get("family")
            family = spec["name"] if spec else family
        movements = held_out_movements(family, args.novel, 1 if args.quick else NOVEL_MEMBERS)
        if args.quick:
            movements = movements[:2]
        novel = {
            "movements": movements,
            "use": args.novel,
            "timings": {
                t: run_timing(
                    t,
                    seeds[:1] if args.quick else seeds[:NOVEL_EPISODE_SEEDS],
                    args.quick,
                    primitives=movements,
                    paths=paths[t],
                    **common,
                )
                for t in args.timings
            },
        }
    report = Report("occlusion", args.out)
    figs = figures(report, timings, 0.2) if timings else {}
    if novel:
        figs |= novel_figures(report, novel["timings"], 0.2)
    for T in [*timings.values(), *(novel["timings"].values() if novel else [])]:
        T.pop("_example")
    payload = {
        "timings": timings,
        "episodes": sum(T["episodes"] for T in timings.values()),
        "novel": novel,
        "meta": {
            **machine_meta(),
            "mode": "quick" if args.quick else "full",
            "seeds": seeds,
            "seconds": time.perf_counter() - t0,
            "models": "family"
            if args.family_models
            else (str(args.models_dir) if args.models_dir else "paper data"),
        },
    }
    report.write_json(payload)
    md = report.write_markdown(markdown(payload, figs))
    parts = [("", timings)] + ([("novel ", novel["timings"])] if novel else [])
    for label, part in parts:
        for timing, T in part.items():
            h = T["rmse_hidden_px"]
            print(
                f"[{label}{timing}] hidden RMSE px: "
                + ", ".join(f"{m} {h[m]:.2f}" for m in ALL_METHODS)
            )
            print(f"[{label}{timing}] goals: {T['goals']}")
    print(f"Report: {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
