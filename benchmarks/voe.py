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
filter the Mahalanobis distance of its position innovation. ``auc[kind]`` is the ROC AUC of
the scores of the impossible episodes against the possible ones (1: always more surprised
by the impossible, 0.5: chance). Seeds start at 20000 (never used in pretraining).

Writes ``voe.json`` (``{"auc": {kind: x}, "kalman_auc": {kind: x}, "pairs": n}``),
``voe.md`` and ``voe_surprise.png``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from benchmarks.common.report import Report, machine_meta, md_table, plt
from benchmarks.common.streams import Stream, record_stream
from benchmarks.common.trackers import KalmanTracker, OnlineHPRNNPB, Tracker
from hpcommon.options import command_parser
from hpcommon.progress import progress_bar
from hprnnpb import load
from hprnnpb.inference.online import OnlineRecognizer
from nao_observe_env import ENV_KWARGS
from nao_observe_env.envs.env import NaoObserveEnv
from nao_observe_env.wrappers.pretrained import find_forward_model

__all__ = ["KINDS", "auc", "episode_score", "figure", "kalman_setting", "main", "markdown", "run"]

KINDS: tuple[str, ...] = ("colour", "jump_curve", "jump_off")
FIRST_SEED = 20_000
AFTER_STEPS = 5
ENV_ID = "NaoObserveOccluded-v0"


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


def run(pairs: int, kalman: dict[str, Any], quick: bool = False) -> dict[str, Any]:
    """Score ``pairs`` episode pairs per kind with both trackers: the payload of voe.json.

    :param pairs: episode pairs per violation kind.
    :param kalman: the CV Kalman filter's ``q``, ``r`` and where they came from (``source``).
    :param quick: recorded as the run's mode.

    :return: The payload, with ``_example`` (the first pair's streams and surprises, for
        :func:`figure`; not JSON) that :func:`main` drops before writing.
    """
    t0 = time.perf_counter()
    env_kwargs = {**ENV_KWARGS[ENV_ID], "vision": "analytic"}
    env = NaoObserveEnv(**env_kwargs)
    fm = load(find_forward_model(env.settings))
    hp = OnlineHPRNNPB(OnlineRecognizer.from_checkpoint(fm))
    kf = KalmanTracker(2, kalman["q"], kalman["r"], 2 * len(env.colours))
    scores: dict[str, dict[str, list[float]]] = {
        name: {k: [] for k in ("none", *KINDS)} for name in ("hprnnpb", "kalman_cv")
    }
    example: dict[str, Any] = {}
    try:
        jobs = [(i, kind) for i in range(pairs) for kind in ("none", *KINDS)]
        for i, kind in progress_bar(jobs, desc="voe"):
            seed = FIRST_SEED + i
            options = {
                "primitive": env.primitives[i % 2],
                "colour": env.colours[(i // 2) % 2],
                "violation": kind,
            }
            stream = record_stream(env, seed, options)
            for name, tracker in (("hprnnpb", hp), ("kalman_cv", kf)):
                values = surprises(tracker, stream)
                scores[name][kind].append(episode_score(values, stream))
                if name == "hprnnpb" and i == 0 and kind in ("none", "jump_curve"):
                    example[kind] = (stream, values)
    finally:
        env.close()
    out = {
        "auc": {k: auc(scores["hprnnpb"][k], scores["hprnnpb"]["none"]) for k in KINDS},
        "kalman_auc": {k: auc(scores["kalman_cv"][k], scores["kalman_cv"]["none"]) for k in KINDS},
        "pairs": pairs,
        "scores": scores,
        "forward_model": {"command": fm.metadata.get("command")},
        "kalman": kalman,
    }
    out["goals"] = {f"auc_{k}_ge_0.95": out["auc"][k] >= 0.95 for k in KINDS}
    out["_example"] = example
    out["meta"] = {
        **machine_meta(),
        "mode": "quick" if quick else "full",
        "seconds": time.perf_counter() - t0,
        "env_id": ENV_ID,
    }
    return out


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


def markdown(payload: dict[str, Any], fig: str) -> str:
    """The text of voe.md; ``fig`` is the file name :func:`figure` returned."""
    rows = [
        [
            k,
            f"{payload['auc'][k]:.3f}",
            f"{payload['kalman_auc'][k]:.3f}",
            f"{np.nanmedian(payload['scores']['hprnnpb'][k]):.3g}",
        ]
        for k in KINDS
    ]
    rows.append(["none", "", "", f"{np.nanmedian(payload['scores']['hprnnpb']['none']):.3g}"])
    return "\n".join(
        [
            "# Violation of expectation",
            "",
            f"{payload['pairs']} seeded episode pairs per kind ({ENV_ID} settings, analytic "
            f"vision), {payload['meta']['date']}. Score: the largest surprise in the first "
            f"{AFTER_STEPS} steps after the ball reappears from the first window. AUC: impossible "
            "against possible episodes (1 = always more surprised by the impossible). HP-RNNPB: "
            "the shipped forward model through `OnlineRecognizer` with its default recognition "
            '(`method="ekf"`, as in the env wrapper); its surprise is the squared error of the '
            "newest observation against the prediction made for it.",
            "",
            md_table(
                [
                    "violation",
                    "HP-RNNPB AUC",
                    "Kalman CV AUC (Mahalanobis, position only)",
                    "HP-RNNPB median score",
                ],
                rows,
            ),
            "",
            md_table(["goal", "met"], [[g, v] for g, v in payload["goals"].items()]),
            "",
            f"![surprise]({fig})",
            "",
        ]
    )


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
    parser.add_argument("--quick", action="store_true", help="10 pairs per kind")
    parser.add_argument("--pairs", type=int, default=None, help="pairs per kind (40; quick 10)")
    parser.add_argument(
        "--kalman-q",
        type=float,
        default=None,
        help="CV Kalman q (default: the tuned value in OUT/occlusion.json, else 1e-3)",
    )
    parser.add_argument("--kalman-r", type=float, default=None, help="CV Kalman r (see --kalman-q)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    pairs = args.pairs or (10 if args.quick else 40)
    kalman = kalman_setting(args.out, args.kalman_q, args.kalman_r)
    payload = run(pairs, kalman, quick=args.quick)
    report = Report("voe", args.out)
    fig = figure(report, payload)
    payload.pop("_example")
    report.write_json(payload)
    path = report.write_markdown(markdown(payload, fig))
    print("auc: " + ", ".join(f"{k} {v:.3f}" for k, v in payload["auc"].items()))
    print("kalman_auc: " + ", ".join(f"{k} {v:.3f}" for k, v in payload["kalman_auc"].items()))
    print(f"Report: {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
