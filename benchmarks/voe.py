"""Violation of expectation: is the forward model surprised when the impossible happens?

    python -m benchmarks.voe [--quick] [--out reports/] [--pairs N]

Pairs of seeded episodes with the settings of the registered ``NaoObserveOccluded-v0``
(paper timing, random 2-4 s screen windows, analytic vision), identical except for the env's
``violation``: ``colour`` (the ball changes colour behind the screen), ``jump_curve`` (it
reappears a quarter loop further on its curve) or ``jump_off`` (2.5 cm off its curve),
against ``none``. Score of an episode = the largest surprise in the first 5 steps after the
ball reappears from the first window (where the violation happens): for the HP-RNNPB the
squared error of the observation against the prediction made for it one step earlier,
summed over all 2k features (so a colour switch counts); for the constant-velocity Kalman
filter the Mahalanobis distance of its position innovation; for the family Gaussian (the
occlusion benchmark's ``family_gaussian``, from the same model's pretraining recordings) the
squared error of each seen row against its own prediction, the HP-RNNPB's measure.
``auc[kind]`` is the ROC AUC of the scores of the impossible episodes against the possible
ones (1: always more surprised by the impossible, 0.5: chance). Seeds start at 20000
(never used in pretraining).

``family_hold_auc`` is the same Gaussian weighed against the hold hypothesis
(``EventTime(hold=HOLD_TAUS["family_gaussian_hold"])``, :mod:`hprnnpb.inference.hold`), as
the HP-RNNPB is where its checkpoint records ``hold``; its surprise is measured against the
weighed prediction.

Writes ``voe.json`` (``{"auc": {kind: x}, "kalman_auc": {kind: x}, "family_auc": {kind: x},
"family_hold_auc": {kind: x}, "pairs": n, "novel": {"auc": ..., "kalman_auc": ...,
"family_auc": ..., "family_hold_auc": ...}}``), ``voe.md`` and ``voe_*.png``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from benchmarks.common.fill_in import fill_in_text
from benchmarks.common.movements import held_out_movements
from benchmarks.common.recordings import family_tracker, pretraining_data
from benchmarks.common.report import Report, machine_meta, md_table, plt
from benchmarks.common.streams import Stream, record_stream
from benchmarks.common.trackers import HOLD_TAUS, EventTime, KalmanTracker, Tracker
from hpcommon.options import command_parser
from hpcommon.progress import progress_bar
from hprnnpb import load
from hprnnpb.inference.online import OnlineRecognizer, Prediction
from hprnnpb.inference.posterior import recognition_of
from hprnnpb.inference.surprise import colour_free, surprise
from hprnnpb.inference.timing import dwell_timing_of
from nao_observe_env import ENV_KWARGS
from nao_observe_env.envs.env import NaoObserveEnv
from nao_observe_env.wrappers.pretrained import find_forward_model

__all__ = [
    "KINDS",
    "auc",
    "colour_free_surprises",
    "episode_score",
    "figure",
    "kalman_setting",
    "main",
    "markdown",
    "run",
]

KINDS: tuple[str, ...] = ("colour", "jump_curve", "jump_off")
#: The recogniser's conditions: as trained, and with one stream lesioned.
LESIONS: tuple[str, ...] = ("none", "dorsal", "ventral")
FIRST_SEED = 20_000
AFTER_STEPS = 5
ENV_ID = "NaoObserveOccluded-v0"
#: The AUC keys of the held-out part, with its table's headers, in order.
NOVEL_AUCS: dict[str, str] = {
    "auc": "HP-RNNPB AUC",
    "kalman_auc": "Kalman CV AUC",
    "family_auc": "family Gaussian AUC",
    "family_hold_auc": "family Gaussian + hold AUC",
}
FAMILY_TEXT = (
    "Family Gaussian: the occlusion benchmark's linear-Gaussian baseline "
    "(`benchmarks.common.trackers.FamilyGaussianTracker`), a Gaussian over the Fourier "
    "coefficients of the same model's pretraining recordings, filtered on the visible history "
    "in event time; its surprise is the squared error of each seen row, colour layers "
    "included, against its own prediction made for it, the HP-RNNPB's measure."
)


def auc(positive: Sequence[float], negative: Sequence[float]) -> float:
    """ROC AUC = P(score of a positive > score of a negative), ties counted half."""
    pos, neg = np.asarray(positive, float), np.asarray(negative, float)
    if pos.size == 0 or neg.size == 0:
        return float("nan")
    greater = (pos[:, None] > neg[None, :]).sum()
    ties = (pos[:, None] == neg[None, :]).sum()
    return float((greater + 0.5 * ties) / (pos.size * neg.size))


def surprises(tracker: Tracker, stream: Stream) -> np.ndarray:
    """The tracker's surprise at every step of ``stream``."""
    tracker.reset()
    return np.array([tracker.step(obs).surprise for obs in stream.observations()])


def first_reappearance(stream: Stream) -> int | None:
    """The first visible step after the first run of hidden steps."""
    gaps = stream.gaps()
    if not gaps:
        return None
    start, n = gaps[0]
    end = start + n
    return end if end < len(stream.hidden) else None


def episode_score(values: np.ndarray, stream: Stream) -> float:
    """Largest surprise in the first 5 steps after the ball reappears."""
    t = first_reappearance(stream)
    if t is None:
        return float("nan")
    return float(np.max(values[t : t + AFTER_STEPS]))


def predictions(recognizer: OnlineRecognizer, stream: Stream) -> list[Prediction]:
    """The recogniser's prediction at every step of ``stream`` (from a reset)."""
    recognizer.reset()
    return [recognizer.step(obs) for obs in stream.observations()]


def colour_free_surprises(stream: Stream, preds: Sequence[Prediction]) -> np.ndarray:
    """The surprise of every seen row against the prediction made for it one step earlier
    with its colour taken out and its position kept (:func:`colour_free`): what a lesion that
    removed the colour and nothing else would leave (0 at hidden steps and at the first)."""
    out = np.zeros(len(preds))
    for t, row in enumerate(stream.observations()):
        if t and row is not None:
            out[t] = surprise(row, colour_free(preds[t - 1].next))
    return out


def run(
    pairs: int,
    kalman: dict[str, Any],
    quick: bool = False,
    first_seed: int = FIRST_SEED,
    primitives: Sequence[str] | None = None,
    model: str | os.PathLike | None = None,
) -> dict[str, Any]:
    """Score ``pairs`` episode pairs per kind: the HP-RNNPB's surprise (whole, its "what" and
    "where" parts, and under each lesion), the Kalman filter's and the family Gaussian's: the
    payload of voe.json.

    :param pairs: episode pairs per violation kind.
    :param kalman: the CV Kalman filter's ``q``, ``r`` and where they came from (``source``).
    :param quick: recorded as the run's mode; the family Gaussian then learns from one
        pretraining episode per class (as in the occlusion benchmark's quick mode).
    :param first_seed: the first pair's seed (development runs use others than the report's).
    :param primitives: the movements (default: the env id's); with others, the shipped model
        that fits the rest of the settings serves them (``allow_new_primitives``), and both
        episodes of a pair show the same new movement.
    :param model: the forward model's checkpoint (default: the shipped one that fits).

    :return: The payload, with ``_example`` (the first pair's streams, surprises and PB
        traces, for the figures; not JSON) that :func:`main` drops before writing.
    """
    t0 = time.perf_counter()
    env_kwargs = {**ENV_KWARGS[ENV_ID], "vision": "analytic"}
    if primitives is not None:
        env_kwargs["primitives"] = tuple(primitives)
    env = NaoObserveEnv(**env_kwargs)
    new = primitives is not None
    path = find_forward_model(env.settings, allow_new_primitives=new) if model is None else model
    fm = load(path)
    recognizers = {
        lesion: OnlineRecognizer.from_checkpoint(fm, lesion=None if lesion == "none" else lesion)
        for lesion in LESIONS
    }
    kf = KalmanTracker(2, kalman["q"], kalman["r"], 2 * len(env.colours))
    timing = env.settings.timing
    recordings, _ = pretraining_data(timing, path, quick)
    gaussian = family_tracker(timing, fm.metadata, recordings)
    event = dwell_timing_of(fm.metadata)
    family = EventTime(gaussian, event, "family_gaussian")
    family_hold = EventTime(
        gaussian, event, "family_gaussian_hold", hold=HOLD_TAUS["family_gaussian_hold"]
    )
    conditions = ("none", *KINDS)
    baselines = {"kalman_cv": kf, "family_gaussian": family, "family_gaussian_hold": family_hold}
    scores: dict[str, dict[str, list[float]]] = {
        name: {k: [] for k in conditions} for name in ("hprnnpb", *baselines)
    }
    lesioned: dict[str, dict[str, list[float]]] = {
        lesion: {k: [] for k in conditions} for lesion in LESIONS
    }
    lesioned_parts: dict[str, dict[str, dict[str, list[float]]]] = {
        lesion: {part: {k: [] for k in conditions} for part in ("what", "where")}
        for lesion in LESIONS
    }
    free: dict[str, list[float]] = {k: [] for k in conditions}
    example: dict[str, Any] = {"traces": {}}
    try:
        jobs = [(i, kind) for i in range(pairs) for kind in conditions]
        for i, kind in progress_bar(jobs, desc="voe"):
            seed = first_seed + i
            options = {
                "primitive": env.primitives[i % len(env.primitives)],
                "colour": env.colours[(i // 2) % 2],
                "violation": kind,
            }
            stream = record_stream(env, seed, options)
            for lesion, recognizer in recognizers.items():
                preds = predictions(recognizer, stream)
                values = np.array([p.surprise for p in preds])
                lesioned[lesion][kind].append(episode_score(values, stream))
                for part in ("what", "where"):
                    split = np.array([getattr(p, f"surprise_{part}") for p in preds])
                    lesioned_parts[lesion][part][kind].append(episode_score(split, stream))
                if lesion != "none":
                    continue
                scores["hprnnpb"][kind].append(lesioned["none"][kind][-1])
                free[kind].append(episode_score(colour_free_surprises(stream, preds), stream))
                if i == 0:
                    example[kind] = (stream, values)
                    example["traces"][kind] = (stream, np.stack([p.pb_values for p in preds]))
            for name, tracker in baselines.items():
                scores[name][kind].append(episode_score(surprises(tracker, stream), stream))
    finally:
        env.close()
    lesion_parts = {
        lesion: {
            f"{part}_auc": {k: auc(by_part[part][k], by_part[part]["none"]) for k in KINDS}
            for part in ("what", "where")
        }
        for lesion, by_part in lesioned_parts.items()
    }
    plain = lesion_parts["none"]  # the unlesioned recogniser's parts: the per-stream table
    dissociation = {
        "per_stream": {
            k: {"what_auc": plain["what_auc"][k], "where_auc": plain["where_auc"][k]} for k in KINDS
        },
        "lesion": {
            lesion: {k: auc(lesioned[lesion][k], lesioned[lesion]["none"]) for k in KINDS}
            for lesion in LESIONS
        },
        "lesion_parts": lesion_parts,
        "colour_free": {k: auc(free[k], free["none"]) for k in KINDS},
        "scores": {"parts": lesioned_parts["none"], "lesion": lesioned, "colour_free": free},
        "n_pb_dorsal": fm.model.config.n_pb_dorsal,
    }
    out = {
        "auc": {k: auc(scores["hprnnpb"][k], scores["hprnnpb"]["none"]) for k in KINDS},
        "kalman_auc": {k: auc(scores["kalman_cv"][k], scores["kalman_cv"]["none"]) for k in KINDS},
        "family_auc": {
            k: auc(scores["family_gaussian"][k], scores["family_gaussian"]["none"]) for k in KINDS
        },
        "family_hold_auc": {
            k: auc(scores["family_gaussian_hold"][k], scores["family_gaussian_hold"]["none"])
            for k in KINDS
        },
        "pairs": pairs,
        "first_seed": first_seed,
        "scores": scores,
        "forward_model": {
            "file": Path(path).name,
            "command": fm.metadata.get("command"),
            "family": (fm.metadata.get("data") or {}).get("family"),
            "recognition": recognition_of(fm.metadata, complete=True),
        },
        "movements": list(env.primitives),
        "kalman": kalman,
        "dissociation": dissociation,
    }
    out["goals"] = {f"auc_{k}_ge_0.95": out["auc"][k] >= 0.95 for k in KINDS}
    out["dissociation_goals"] = dissociation_goals(dissociation)
    out["_example"] = example
    out["meta"] = {
        **machine_meta(),
        "mode": "quick" if quick else "full",
        "seconds": time.perf_counter() - t0,
        "env_id": ENV_ID,
    }
    return out


def dissociation_goals(d: dict[str, Any]) -> dict[str, bool]:
    """The what/where goals: each part separates its own violation (AUC >= 0.95) and not
    the other's (<= 0.65); a lesion of a stream takes its violation's AUC to <= 0.65 and
    leaves the other's at >= 0.9."""
    per, les = d["per_stream"], d["lesion"]
    jumps = ("jump_curve", "jump_off")
    return {
        "what_auc_colour_ge_0.95": per["colour"]["what_auc"] >= 0.95,
        "what_auc_jumps_le_0.65": all(per[k]["what_auc"] <= 0.65 for k in jumps),
        "where_auc_jumps_ge_0.95": all(per[k]["where_auc"] >= 0.95 for k in jumps),
        "where_auc_colour_le_0.65": per["colour"]["where_auc"] <= 0.65,
        "ventral_lesion_colour_le_0.65": les["ventral"]["colour"] <= 0.65,
        "ventral_lesion_jumps_ge_0.9": all(les["ventral"][k] >= 0.9 for k in jumps),
        "dorsal_lesion_jumps_le_0.65": all(les["dorsal"][k] <= 0.65 for k in jumps),
        "dorsal_lesion_colour_ge_0.9": les["dorsal"]["colour"] >= 0.9,
    }


def figure(report: Report, payload: dict[str, Any], dt: float = 0.2) -> str:
    """``voe_surprise.png``: the HP-RNNPB's surprise over the first pair (needs ``_example``)."""
    example = payload["_example"]
    fig, ax = plt.subplots(figsize=(10, 3.6))
    for kind, colour in (("none", "C0"), ("jump_curve", "C3")):
        stream, values = example[kind]
        t = np.arange(len(values)) * dt
        label = "possible (no violation)" if kind == "none" else "impossible (jump_curve)"
        ax.semilogy(t, np.maximum(values, 1e-7), color=colour, lw=1, label=label)
        for start, n in stream.gaps():
            ax.axvspan(start * dt, (start + n) * dt, color="0.9", zorder=0)
    ax.set_xlabel("time (s); grey: ball hidden")
    ax.set_ylabel("surprise (squared error, image units)")
    ax.set_title("HP-RNNPB surprise over one episode pair (same seed)")
    ax.legend(fontsize=8)
    return report.figure(fig, "surprise")


def dissociation_figures(
    report: Report, payload: dict[str, Any], dt: float = 0.2
) -> dict[str, str]:
    """``voe_pb_traces.png`` (PB^d and PB^v through the first episode of each kind; needs
    ``_example``) and ``voe_lesions.png`` (the lesion table as bars)."""
    traces = payload["_example"]["traces"]
    n1 = payload["dissociation"]["n_pb_dorsal"]
    kinds = ("none", *KINDS)
    fig, axes = plt.subplots(len(kinds), 1, figsize=(9, 1.9 * len(kinds)), sharex=True)
    for ax, kind in zip(axes, kinds, strict=True):
        stream, pb = traces[kind]
        t = np.arange(len(pb)) * dt
        ax.plot(t, pb[:, :n1], "C1-", lw=1.2, label="PB^d (feeds the ventral, 'what' layer)")
        ax.plot(t, pb[:, n1:], "C0-", lw=1.2, label="PB^v (feeds the dorsal, 'where' layer)")
        for start, n in stream.gaps():
            ax.axvspan(start * dt, (start + n) * dt, color="0.9", zorder=0)
        ax.set_ylabel(f"{kind}\nPB = f(rho)")
    axes[0].legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("time (s); grey: ball hidden (the violation happens behind the screen)")
    fig.suptitle("The working PB through one episode of each kind (seed of the first pair)")
    names = {"traces": report.figure(fig, "pb_traces")}
    lesion = payload["dissociation"]["lesion"]
    fig, ax = plt.subplots(figsize=(7, 3.4))
    width = 0.26
    for j, (name, colour) in enumerate((("none", "0.5"), ("dorsal", "C0"), ("ventral", "C1"))):
        x = np.arange(len(KINDS)) + (j - 1) * width
        ax.bar(x, [lesion[name][k] for k in KINDS], width, color=colour, label=f"lesion: {name}")
    ax.axhline(0.5, color="0.3", ls=":", lw=1)
    ax.set_xticks(np.arange(len(KINDS)), KINDS)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("surprise ROC-AUC (impossible vs possible)")
    ax.set_title("Surprise under a lesion of each stream")
    ax.legend(fontsize=8, loc="lower right")
    names["lesions"] = report.figure(fig, "lesions")
    return names


def markdown(payload: dict[str, Any], fig: str, dissociation: dict[str, str] | None = None) -> str:
    """The text of voe.md; ``fig`` is the file name :func:`figure` returned, ``dissociation``
    what :func:`dissociation_figures` returned."""
    rows = [
        [
            k,
            f"{payload['auc'][k]:.3f}",
            f"{payload['kalman_auc'][k]:.3f}",
            f"{payload['family_auc'][k]:.3f}",
            f"{payload['family_hold_auc'][k]:.3f}",
            f"{np.nanmedian(payload['scores']['hprnnpb'][k]):.3g}",
        ]
        for k in KINDS
    ]
    none = np.nanmedian(payload["scores"]["hprnnpb"]["none"])
    rows.append(["none", "", "", "", "", f"{none:.3g}"])
    return "\n".join(
        [
            "# Violation of expectation",
            "",
            f"{payload['pairs']} seeded episode pairs per kind ({ENV_ID} settings, analytic "
            f"vision), {payload['meta']['date']}. Score: the largest surprise in the first "
            f"{AFTER_STEPS} steps after the ball reappears from the first window. AUC: impossible "
            "against possible episodes (1 = always more surprised by the impossible). HP-RNNPB: "
            f"the shipped forward model `{payload['forward_model']['file']}` through "
            '`OnlineRecognizer` with its default recognition (`method="ekf"`) and the settings '
            f"its checkpoint records ({fill_in_text(payload['forward_model'])}), as in the env "
            "wrapper; its surprise is the squared error of the newest observation against the "
            "prediction made for it (while hidden, the one the fill-in follows). " + FAMILY_TEXT,
            "",
            md_table(
                [
                    "violation",
                    "HP-RNNPB AUC",
                    "Kalman CV AUC (Mahalanobis, position only)",
                    "family Gaussian AUC",
                    "family Gaussian + hold AUC",
                    "HP-RNNPB median score",
                ],
                rows,
            ),
            "",
            md_table(["goal", "met"], [[g, v] for g, v in payload["goals"].items()]),
            "",
            f"![surprise]({fig})",
            "",
            *_novel_text(payload),
            *_dissociation_text(payload, dissociation or {}),
        ]
    )


def _novel_text(payload: dict[str, Any]) -> list[str]:
    novel = payload.get("novel")
    if not novel:
        return []
    rows = [[k, *(f"{novel[key][k]:.3f}" for key in NOVEL_AUCS)] for k in KINDS]
    return [
        "## Held-out movements",
        "",
        f"{novel['pairs']} pairs per kind again, on movements no model was trained on ("
        + ", ".join(f"`{m}`" for m in novel["movements"])
        + "). Both episodes of a pair show the same new movement, so a high AUC means the "
        "violation surprised the model, not the movement's being new.",
        "",
        md_table(["violation", *NOVEL_AUCS.values()], rows),
        "",
        md_table(["goal", "met"], [[g, v] for g, v in novel["goals"].items()]),
        "",
    ]


def _dissociation_text(payload: dict[str, Any], figs: dict[str, str]) -> list[str]:
    d = payload["dissociation"]
    per, les = d["per_stream"], d["lesion"]
    parts = d.get("lesion_parts", {})
    lines = [
        "## What and where: per-stream surprise and lesions",
        "",
        "The surprise of the newest observation, split: *what*, how differently the "
        "observation and its prediction spread over the colour layers "
        "(`Prediction.surprise_what`, in [0, 2]); *where*, the squared distance of the seen "
        "and predicted (u, v), each summed over the layers, so whatever the colour and "
        "however the prediction spreads over the layers (`surprise_where`; both are the "
        "row's what x where factors, `hprnnpb.inference.surprise.row_factors`). Each is scored "
        "as the surprise is (the largest in the first steps after the reappearance). A "
        "lesion holds one stream's output at its mean over the training data while the "
        "other runs as trained (`OnlineRecognizer(lesion=...)`: x^d or x^v of the "
        "horizontal product). In event time it also holds that stream's factor of the row "
        "the recogniser carries between waypoints (the last row seen, moved on by the "
        "network's displacement) at its training mean: the ventral lesion the row's colour "
        "layers, the dorsal lesion its position (`hprnnpb.inference.lesion` says what is "
        "clamped and why). The lesion was chosen on development pairs (seeds "
        "21000-21009), never on these. The where part sums over the layers so that a "
        "prediction spread over them, as a lesion that removes the colour leaves it, is not "
        "counted as a position error; that too was chosen on development pairs (the "
        "shipped paper-timing model, seeds 21000-21029: colour 0.614 against 0.623 with "
        "each row's carrying-layer pair, the jumps 1.00 either way).",
        "",
        md_table(
            ["violation", "what AUC", "where AUC"],
            [[k, f"{per[k]['what_auc']:.3f}", f"{per[k]['where_auc']:.3f}"] for k in KINDS],
        ),
        "",
        "Surprise AUC under each lesion:",
        "",
        md_table(
            ["lesion", *KINDS],
            [[name, *(f"{les[name][k]:.3f}" for k in KINDS)] for name in LESIONS],
        ),
        "",
    ]
    free = d.get("colour_free")
    if free:
        lines += [
            "A ceiling for a lesion that takes the colour out: the unlesioned recogniser's "
            "predictions with the colour spread evenly over the layers and the position kept "
            "(`hprnnpb.inference.surprise.colour_free`), scored with the same surprise: "
            + ", ".join(f"{k} {free[k]:.3f}" for k in KINDS)
            + ".",
            "",
        ]
    if parts:
        lines += [
            "The same, split into the what and where parts of the surprise (a diagnostic: "
            "what each lesioned recogniser still notices):",
            "",
            md_table(
                ["lesion", *(f"what: {k}" for k in KINDS), *(f"where: {k}" for k in KINDS)],
                [
                    [
                        name,
                        *(f"{parts[name]['what_auc'][k]:.3f}" for k in KINDS),
                        *(f"{parts[name]['where_auc'][k]:.3f}" for k in KINDS),
                    ]
                    for name in LESIONS
                ],
            ),
            "",
        ]
    lines += [
        md_table(["goal", "met"], [[g, v] for g, v in payload["dissociation_goals"].items()]),
        "",
    ]
    for key, alt in (("lesions", "lesions"), ("traces", "PB traces")):
        if key in figs:
            lines += [f"![{alt}]({figs[key]})", ""]
    lines += [_reading(d), ""]
    return lines


def _reading(d: dict[str, Any]) -> str:
    """What the tables say against the paper's claim (that the ventral stream carries what
    and the dorsal stream where), in a few sentences."""
    per, les = d["per_stream"], d["lesion"]
    parts = d.get("lesion_parts", {})
    jumps = ("jump_curve", "jump_off")

    def both(values: dict[str, float]) -> str:
        return " and ".join(f"{values[k]:.2f}" for k in jumps)

    text = []
    if per["colour"]["what_auc"] >= 0.95 and all(per[k]["where_auc"] >= 0.95 for k in jumps):
        text.append(
            "The split of the surprise separates the kinds: a colour change is a *what* "
            "surprise, a jump a *where* surprise."
        )
        if per["colour"]["where_auc"] > 0.65:
            text.append(
                f"A colour change also raises the where part a little (AUC "
                f"{per['colour']['where_auc']:.2f}): in some episodes the position is "
                "predicted worse for a few steps after the colour changed, which the network "
                "never saw in training."
            )
    else:
        text.append("The split of the surprise does not separate the kinds cleanly.")
    text.append("That is a property of the observation's error; the lesions ask the streams.")
    ventral, dorsal = les["ventral"], les["dorsal"]
    if ventral["colour"] <= 0.65:
        what = parts.get("ventral", {}).get("what_auc", {}).get("colour")
        rest = (
            f" (the what part keeps AUC {what:.2f}: the dorsal factor has a (u, v) per "
            "colour layer)"
            if what is not None and what > 0.65
            else ""
        )
        text.append(
            f"A ventral lesion takes the colour surprise away (AUC {ventral['colour']:.2f}): "
            "with x^v and the held row's colour layers at their means, the prediction keeps "
            f"only what the dorsal factor says of the colour{rest}."
        )
    else:
        text.append(
            f"A ventral lesion leaves the colour surprise (AUC {ventral['colour']:.2f}): the "
            "colour still reaches the prediction through the dorsal factor."
        )
    if min(ventral[k] for k in jumps) < 0.9:
        where = parts.get("ventral", {}).get("where_auc")
        text.append(f"It costs the jumps their surprise too ({both(ventral)}).")
        if where and min(where[k] for k in jumps) >= 0.9:
            text.append(f"The where part still separates them ({both(where)}).")
        elif where:
            text.append(
                f"The where part falls as well ({both(where)}): every output unit is a "
                "product of both streams, so with x^v at its mean the predicted position is "
                "off too."
            )
        free = d.get("colour_free")
        measured = (
            f" Measured: the unlesioned recogniser's own predictions, with only the colour "
            f"taken out, give the jumps {both(free)}."
            if free
            else ""
        )
        text.append(
            "Even a position kept intact would not be enough. The whole surprise is the "
            "squared error over all 2k features, in coordinates where 0 means absent. With "
            "the colour unknown, the prediction spreads the object over the layers, and the "
            "spread dominates the error of a one-layer observation. Spread evenly over two "
            "layers, a jump from p to p' changes the error by p' . (p' - p), which is as "
            f"often negative as positive.{measured} So no lesion that takes the colour out of "
            "the prediction can leave the jumps at 0.9 on this surprise."
        )
    if max(dorsal[k] for k in jumps) <= 0.65 and dorsal["colour"] >= 0.9:
        text.append(
            f"A dorsal lesion takes the jumps' surprise away ({both(dorsal)}) and leaves the "
            f"colour's ({dorsal['colour']:.2f}): the position is carried by the dorsal factor "
            "(and the held row's position), the colour by the ventral factor."
        )
    else:
        text.append(
            f"Under a dorsal lesion the jumps keep some surprise ({both(dorsal)}; colour "
            f"{dorsal['colour']:.2f}): the ventral factor scales the product, so it carries "
            "part of the position too."
        )
    return " ".join(text)


def kalman_setting(out: str, q: float | None, r: float | None) -> dict[str, Any]:
    """The CV Kalman filter's noise: ``--kalman-q`` / ``--kalman-r``, else the tuned values in
    OUT/occlusion.json, else q = 1e-3, r = 3e-3."""
    kalman: dict[str, Any] = {"q": 1e-3, "r": 3e-3, "source": "default"}
    occlusion = Report("occlusion", out).out / "occlusion.json"
    if occlusion.exists():
        tuned = json.loads(occlusion.read_text())["timings"]["paper"]["kalman"]["kalman_cv"]
        kalman = {"q": tuned["q"], "r": tuned["r"], "source": str(occlusion)}
    if q is not None:
        kalman["q"], kalman["source"] = q, "--kalman-q"
    if r is not None:
        kalman["r"], kalman["source"] = r, "--kalman-r"
    return kalman


def main(argv: Sequence[str] | None = None) -> int:
    parser = command_parser("python -m benchmarks.voe", __doc__, out="reports")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="10 pairs per kind; the family Gaussian from one pretraining episode per class",
    )
    parser.add_argument("--pairs", type=int, default=None, help="pairs per kind (40; quick 10)")
    parser.add_argument(
        "--kalman-q",
        type=float,
        default=None,
        help="CV Kalman q (default: the tuned value in OUT/occlusion.json, else 1e-3)",
    )
    parser.add_argument("--kalman-r", type=float, default=None, help="CV Kalman r (see --kalman-q)")
    parser.add_argument(
        "--model", default=None, help="forward-model checkpoint (default: the shipped one)"
    )
    parser.add_argument(
        "--novel",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="also score pairs on held-out movements (benchmarks.common.movements)",
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    pairs = args.pairs or (10 if args.quick else 40)
    kalman = kalman_setting(args.out, args.kalman_q, args.kalman_r)
    payload = run(pairs, kalman, quick=args.quick, model=args.model)
    if args.novel:
        family = (payload["forward_model"]["family"] or {}).get("name", "mixed")
        movements = held_out_movements(family)
        new = run(pairs, kalman, quick=args.quick, primitives=movements, model=args.model)
        payload["novel"] = {
            **{key: new[key] for key in NOVEL_AUCS},
            "movements": movements,
            "pairs": pairs,
            "goals": {f"auc_{k}_ge_0.95": new["auc"][k] >= 0.95 for k in KINDS},
        }
    report = Report("voe", args.out)
    fig = figure(report, payload)
    figs = dissociation_figures(report, payload)
    payload.pop("_example")
    report.write_json(payload)
    path = report.write_markdown(markdown(payload, fig, figs))
    print("auc: " + ", ".join(f"{k} {v:.3f}" for k, v in payload["auc"].items()))
    print("kalman_auc: " + ", ".join(f"{k} {v:.3f}" for k, v in payload["kalman_auc"].items()))
    for key in ("family_auc", "family_hold_auc"):
        print(f"{key}: " + ", ".join(f"{k} {v:.3f}" for k, v in payload[key].items()))
    for name, aucs in payload["dissociation"]["lesion"].items():
        print(f"lesion {name}: " + ", ".join(f"{k} {v:.3f}" for k, v in aucs.items()))
    if "novel" in payload:
        for key in ("auc", "family_auc", "family_hold_auc"):
            novel = payload["novel"][key]
            print(f"novel {key}: " + ", ".join(f"{k} {v:.3f}" for k, v in novel.items()))
    print(f"Report: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
