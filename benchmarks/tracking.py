"""Predictive tracking: every head policy on the same seeded ``NaoObserveTracking-v0`` episodes.

    python -m benchmarks.tracking [--quick] [--out reports/] [--episodes N] [--vision render]

Policies (:mod:`nao_observe_env.tracking`): ``p_centroid`` (proportional control on the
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
- ``reacquire_steps``: steps from the ball's reappearance until it is on target (|e| < 0.1,
  e the ball's offset from the centre in half-image units), averaged over reappearances (an
  episode's end counts as reacquired then);
- ``on_target``: share of all steps with |e| < 0.1.

Writes ``tracking.json`` (``{"policies": {name: {...}}, "episodes": n, "train_minutes":
{name: m}}``), ``tracking.md``, ``tracking_gaze.png``, ``tracking_learning.png`` and
``tracking_ppo_forward.gif``.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from benchmarks.report import Report, machine_meta, md_table, plt
from hprnnpb.progress import progress_bar
from nao_observe_env.gaze import camera_poses
from nao_observe_env.tracking import (
    LEARNED,
    POLICIES,
    load_policy,
    make_tracking_env,
    policy_metadata,
    policy_path,
)

FIRST_SEED = 30_000
ON_TARGET = 0.1


def available_policies() -> list[str]:
    """The controllers and every learned policy that is shipped."""
    return [p for p in POLICIES if p not in LEARNED or policy_path(p).exists()]


def _angles(info: dict[str, Any], layout) -> tuple[float, float, float]:
    """(gaze azimuth, ball azimuth, angle between them) in degrees; azimuths in the
    observer's torso frame (0: straight ahead, positive: to its left)."""
    rot, pos = camera_poses(np.asarray(info["head"], dtype=float), layout)
    axis = rot[:, 0]
    to_ball = np.asarray(info["ball_world"], dtype=float) - pos
    to_ball /= np.linalg.norm(to_ball)
    angle = math.degrees(math.acos(float(np.clip(axis @ to_ball, -1.0, 1.0))))
    torso = layout.observer_torso_pose[:3, :3]
    a, b = torso.T @ axis, torso.T @ to_ball
    return math.degrees(math.atan2(a[1], a[0])), math.degrees(math.atan2(b[1], b[0])), angle


def run_episode(policy: Any, env: Any, seed: int, frames: list | None = None) -> dict[str, Any]:
    """One episode; returns the per-step record the metrics and figures use."""
    obs, info = env.reset(seed=seed)
    layout = env.unwrapped.layout
    rec: dict[str, list] = {"err": [], "px": [], "hidden": [], "deg": [], "gaze": [], "ball": []}
    while True:
        e = (np.asarray(info["ball_uv"]) - 0.5) * 2
        rec["err"].append(float(np.hypot(*e)) if np.all(np.isfinite(e)) else math.inf)
        px = (np.asarray(info["ball_uv"]) - 0.5) * [160, 120]
        rec["px"].append(float(np.hypot(*px)) if np.all(np.isfinite(px)) else math.inf)
        rec["hidden"].append(not info["visible"])
        gaze, ball, angle = _angles(info, layout)
        rec["deg"].append(angle)
        rec["gaze"].append(gaze)
        rec["ball"].append(ball)
        if frames is not None:
            frames.append(env.render())
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    return {k: np.array(v) for k, v in rec.items()}


def metrics(episodes: list[dict[str, np.ndarray]]) -> dict[str, float]:
    visible, hidden, reacquire, on = [], [], [], []
    for ep in episodes:
        h, err = ep["hidden"], ep["err"]
        visible += list(ep["px"][~h])
        hidden += list(ep["deg"][h])
        on += list(err < ON_TARGET)
        for t in np.flatnonzero(h[:-1] & ~h[1:]) + 1:  # first visible step after a hidden one
            later = np.flatnonzero(err[t:] < ON_TARGET)
            reacquire.append(int(later[0]) if later.size else len(err) - t)
    finite = [v for v in visible if math.isfinite(v)]
    return {
        "visible_px": float(np.mean(finite)) if finite else float("nan"),
        "hidden_deg": float(np.mean(hidden)) if hidden else float("nan"),
        "reacquire_steps": float(np.mean(reacquire)) if reacquire else float("nan"),
        "on_target": float(np.mean(on)),
    }


def figures(report: Report, examples: dict[str, dict[str, np.ndarray]]) -> dict[str, str]:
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
    fig, ax = plt.subplots(figsize=(6, 3.6))
    drawn = False
    for name in LEARNED:
        curve = policy_metadata(name).get("learning_curve")
        if curve:
            ax.plot(curve["timesteps"], curve["mean_reward"], label=name)
            drawn = True
    ax.set_xlabel("env steps")
    ax.set_ylabel("mean episode reward (evaluation)")
    ax.set_title("learning curves (evaluation on the analytic vision)")
    if drawn:
        ax.legend(fontsize=8)
    names["learning"] = report.figure(fig, "learning")
    return names


def write_gif(path, frames: list[np.ndarray], fps: float = 5.0, scale: int = 2) -> None:
    """An animated GIF of uint8 RGB frames (nearest-neighbour upscaled ``scale`` times)."""
    from PIL import Image

    from hprnnpb.files import atomic_write

    images = [
        Image.fromarray(np.repeat(np.repeat(f, scale, axis=0), scale, axis=1)) for f in frames
    ]
    atomic_write(
        path,
        lambda f: images[0].save(
            f,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=int(1000 / fps),
            loop=0,
        ),
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.tracking", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--quick", action="store_true", help="6 episodes per policy")
    parser.add_argument("--episodes", type=int, default=None, help="per policy (20; quick 6)")
    parser.add_argument("--vision", default="render", help="env vision (render)")
    parser.add_argument("--out", default="reports", help="output folder (reports)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    n = args.episodes or (6 if args.quick else 20)
    t0 = time.perf_counter()
    report = Report("tracking", args.out)
    results, examples, frames = {}, {}, []
    for name in progress_bar(available_policies(), desc="tracking"):
        policy = load_policy(name)
        env = make_tracking_env(name, vision=args.vision, render_mode="rgb_array")
        try:
            episodes = []
            for i in range(n):
                record_frames = frames if name == "ppo_forward" and i == 0 else None
                episodes.append(run_episode(policy, env, FIRST_SEED + i, record_frames))
        finally:
            env.close()
        results[name] = metrics(episodes)
        examples[name] = episodes[0]
    figs = figures(report, examples)
    if frames:
        write_gif(report.out / "tracking_ppo_forward.gif", frames)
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
    payload = {
        "policies": results,
        "episodes": n,
        "train_minutes": train_minutes,
        "goals": goals,
        "meta": {
            **machine_meta(),
            "vision": args.vision,
            "first_seed": FIRST_SEED,
            "seconds": time.perf_counter() - t0,
            "mode": "quick" if args.quick else "full",
        },
    }
    report.write_json(payload)
    rows = [
        [
            name,
            f"{r['visible_px']:.2f}",
            f"{r['hidden_deg']:.2f}",
            f"{r['reacquire_steps']:.2f}",
            f"{r['on_target']:.3f}",
            f"{train_minutes.get(name) or 0:.1f}" if name in LEARNED else "-",
        ]
        for name, r in results.items()
    ]
    lines = [
        "# Predictive tracking",
        "",
        f"{n} seeded NaoObserveTracking-v0 episodes per policy (seeds from {FIRST_SEED}, "
        f"{args.vision} vision), {payload['meta']['date']}. *visible*: mean px of the ball from "
        "the image centre while seen; *hidden*: mean angle (deg) between the optical axis and "
        "the true ball while hidden; *reacquire*: steps from reappearance to |e| < 0.1; "
        "*on target*: share of steps with |e| < 0.1.",
        "",
        md_table(
            [
                "policy",
                "visible (px)",
                "hidden (deg)",
                "reacquire (steps)",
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
    if frames:
        lines += ["![ppo_forward](tracking_ppo_forward.gif)", ""]
    md = report.write_markdown("\n".join(lines))
    for name, r in results.items():
        print(f"{name:>12}: " + ", ".join(f"{k} {v:.3f}" for k, v in r.items()))
    print(f"Report: {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
