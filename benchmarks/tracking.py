"""Predictive tracking: every head policy on the same seeded ``NaoObserveTracking-v0`` episodes.

    python -m benchmarks.tracking [--quick] [--out reports/] [--episodes N] [--vision render]

Policies (:mod:`nao_observe_env.policies.tracking`): ``p_centroid`` (proportional control on the
detected centroid), ``p_forward`` (the same on the forward model's next-step prediction),
``ppo`` / ``ppo_forward`` (and ``sac`` / ``sac_forward`` where shipped): plain vs
forward-model observation. Seeds start at 30000 (never used in training); vision is the
rendered camera with the OpenCV pipeline (the learned policies were trained on the analytic
vision).

Metrics, from the TRUE ball position:

- ``visible_px``: mean distance (px at 160x120) of the ball from the image centre while it
  is visible;
- ``hidden_deg``: mean angle between the camera's optical axis and the true ball direction
  while the ball is hidden;
- ``hidden_end_deg``: that angle at the last hidden step of each occlusion;
- ``reacquire_steps``: steps from the ball's reappearance until it is on target (|e| < 0.1,
  e the ball's offset from the centre in half-image units), averaged over reappearances (an
  episode's end counts as reacquired then);
- ``anticipation``: the share of reappearances whose first visible step is already on
  target (von Hofsten's measure of predictive tracking);
- ``on_target``: share of all steps with |e| < 0.1.

Writes ``tracking.json`` (``{"policies": {name: {...}}, "episodes": n, "train_minutes":
{name: m}}``), ``tracking.md``, ``tracking_gaze.png``, ``tracking_learning.png`` and
``tracking_ppo_forward.gif``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from benchmarks.common.episodes import metrics, run_episode
from benchmarks.common.report import COUNTS, Report, machine_meta, md_table, plt, write_gif
from hpcommon.options import command_parser
from hpcommon.progress import progress_bar
from nao_observe_env.policies.tracking import (
    LEARNED,
    POLICIES,
    load_policy,
    make_tracking_env,
    policy_metadata,
    policy_path,
)

__all__ = ["FIRST_SEED", "available_policies", "figures", "main", "markdown", "run"]

FIRST_SEED = 30_000


def available_policies() -> list[str]:
    """The controllers and every learned policy that is shipped."""
    return [p for p in POLICIES if p not in LEARNED or policy_path(p).exists()]


def run(n: int, vision: str = "render", quick: bool = False) -> dict[str, Any]:
    """Every available policy on ``n`` seeded episodes: the payload of tracking.json.

    :param n: episodes per policy (seeds from :data:`FIRST_SEED`).
    :param vision: the env's vision.
    :param quick: recorded as the run's mode.

    :return: The payload, with ``_examples`` (each policy's first episode) and ``_frames``
        (the first ``ppo_forward`` episode's frames) for :func:`figures`; not JSON,
        :func:`main` drops them before writing.
    """
    t0 = time.perf_counter()
    results, examples, frames = {}, {}, []
    for name in progress_bar(available_policies(), desc="tracking"):
        policy = load_policy(name)
        env = make_tracking_env(name, vision=vision, render_mode="rgb_array")
        try:
            episodes = []
            for i in range(n):
                record_frames = frames if name == "ppo_forward" and i == 0 else None
                episodes.append(run_episode(policy, env, FIRST_SEED + i, record_frames))
        finally:
            env.close()
        results[name] = metrics(episodes)
        examples[name] = episodes[0]
    train_minutes = {
        name: policy_metadata(name).get("train_minutes") for name in results if name in LEARNED
    }
    goals = {}
    if "ppo_forward" in results and "ppo" in results:
        f, p, c = results["ppo_forward"], results["ppo"], results["p_centroid"]
        goals = {
            "hidden_le_half_ppo": f["hidden_deg"] <= 0.5 * p["hidden_deg"],
            "hidden_le_half_p_centroid": f["hidden_deg"] <= 0.5 * c["hidden_deg"],
            "visible_le_1.1_ppo": f["visible_px"] <= 1.1 * p["visible_px"],
        }
    return {
        "policies": results,
        "episodes": n,
        "train_minutes": train_minutes,
        "goals": goals,
        "meta": {
            **machine_meta(),
            "vision": vision,
            "first_seed": FIRST_SEED,
            "seconds": time.perf_counter() - t0,
            "mode": "quick" if quick else "full",
        },
        "_examples": examples,
        "_frames": frames,
    }


def figures(report: Report, payload: dict[str, Any]) -> dict[str, str]:
    """``tracking_gaze.png``, ``tracking_learning.png`` and, where ``ppo_forward`` ran,
    ``tracking_ppo_forward.gif`` (key ``"ppo_forward"``); needs ``_examples`` and ``_frames``."""
    examples: dict[str, dict[str, np.ndarray]] = payload["_examples"]
    names = {}
    fig, axes = plt.subplots(len(examples), 1, figsize=(10, 2.1 * len(examples)), sharex=True)
    for ax, (name, ep) in zip(np.atleast_1d(axes), examples.items(), strict=True):
        t = np.arange(len(ep["gaze"])) * 0.2
        ax.plot(t, ep["ball"], "k-", lw=1, label="ball direction")
        ax.plot(t, ep["gaze"], "C0-", lw=1.2, label="gaze (optical axis)")
        h = ep["hidden"]
        for start in np.flatnonzero(h & ~np.r_[False, h[:-1]]):
            end = start + int(np.argmax(~h[start:])) if (~h[start:]).any() else len(h)
            ax.axvspan(start * 0.2, end * 0.2, color="0.9", zorder=0)
        ax.set_ylabel(f"{name}\nazimuth (deg, left +)")
    np.atleast_1d(axes)[0].legend(fontsize=8, loc="upper right")
    np.atleast_1d(axes)[-1].set_xlabel("time (s); grey: ball hidden")
    fig.suptitle("Gaze and ball direction over one episode (same seed for every policy)")
    names["gaze"] = report.figure(fig, "gaze")
    names["learning"] = learning_figure(report)
    if payload["_frames"]:
        path = report.out / "tracking_ppo_forward.gif"
        write_gif(path, payload["_frames"])
        names["ppo_forward"] = path.name
    return names


def learning_figure(report: Report) -> str:
    """``tracking_learning.png``: every shipped learned policy's evaluation reward during
    training (from its record)."""
    fig, ax = plt.subplots(figsize=(6, 3.6))
    drawn = False
    for name in LEARNED:
        curve = policy_metadata(name).get("learning_curve")
        if curve:
            ax.plot(curve["timesteps"], curve["mean_reward"], label=name)
            drawn = True
    ax.set_xlabel("env steps")
    ax.xaxis.set_major_formatter(COUNTS)
    ax.set_ylabel("mean episode reward (evaluation)")
    ax.set_title("learning curves (evaluation on the analytic vision)")
    if drawn:
        ax.legend(fontsize=8)
    return report.figure(fig, "learning")


def markdown(payload: dict[str, Any], figs: dict[str, str]) -> str:
    """The text of tracking.md; ``figs`` as :func:`figures` returns them."""
    results, train_minutes, goals = payload["policies"], payload["train_minutes"], payload["goals"]
    rows = [
        [
            name,
            f"{r['visible_px']:.2f}",
            f"{r['hidden_deg']:.2f}",
            f"{r['hidden_end_deg']:.2f}",
            f"{r['reacquire_steps']:.2f}",
            f"{r['anticipation']:.2f}",
            f"{r['on_target']:.3f}",
            f"{train_minutes.get(name) or 0:.1f}" if name in LEARNED else "-",
        ]
        for name, r in results.items()
    ]
    lines = [
        "# Predictive tracking",
        "",
        f"{payload['episodes']} seeded NaoObserveTracking-v0 episodes per policy (seeds from "
        f"{FIRST_SEED}, {payload['meta']['vision']} vision), {payload['meta']['date']}. "
        "*visible*: mean px of the ball from the image centre while seen; *hidden*: mean angle "
        "(deg) between the optical axis and the true ball while hidden, and at the last hidden "
        "step of each occlusion; *reacquire*: steps from reappearance to |e| < 0.1; "
        "*anticipation*: share of reappearances already at |e| < 0.1; *on target*: share of "
        "steps with |e| < 0.1.",
        "",
        md_table(
            [
                "policy",
                "visible (px)",
                "hidden (deg)",
                "last hidden step (deg)",
                "reacquire (steps)",
                "anticipation",
                "on target",
                "training (min)",
            ],
            rows,
        ),
        "",
        md_table(["goal", "met"], [[g, v] for g, v in goals.items()]) if goals else "",
        "",
        f"![gaze]({figs['gaze']})",
        "",
        f"![learning]({figs['learning']})",
        "",
    ]
    if "ppo_forward" in figs:
        lines += [f"![ppo_forward]({figs['ppo_forward']})", ""]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = command_parser("python -m benchmarks.tracking", __doc__, out="reports")
    parser.add_argument("--quick", action="store_true", help="6 episodes per policy")
    parser.add_argument("--episodes", type=int, default=None, help="per policy (20; quick 6)")
    parser.add_argument("--vision", default="render", help="env vision")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    n = args.episodes or (6 if args.quick else 20)
    report = Report("tracking", args.out)
    payload = run(n, args.vision, quick=args.quick)
    figs = figures(report, payload)
    payload.pop("_examples")
    payload.pop("_frames")
    report.write_json(payload)
    md = report.write_markdown(markdown(payload, figs))
    for name, r in payload["policies"].items():
        print(f"{name:>12}: " + ", ".join(f"{k} {v:.3f}" for k, v in r.items()))
    print(f"Report: {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
