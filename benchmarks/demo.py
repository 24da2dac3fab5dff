"""The forward model in the loop, shown: ``make demo``.

    python -m benchmarks.demo [--out reports/] [--no-occlusion-benchmark]

1. One ``NaoObserveOccluded-v0`` episode (rendered camera, OpenCV vision) wrapped with the
   shipped HP-RNNPB (:class:`~nao_observe_env.wrappers.ForwardModelObservation`); the head
   follows the forward model's estimate with a proportional controller, so it keeps looking
   where the ball is while the screen hides it. GIF of the observer's view: the detection
   (cross), the estimate (circle) and the fill-in while hidden (magenta tilted cross).
2. The ``ppo_forward`` policy tracking the ball through the occlusions of
   ``NaoObserveTracking-v0`` (when it is shipped).
3. The quick object-permanence numbers (``python -m benchmarks.occlusion --quick``).

Writes ``demo.md``, ``demo_occluded.gif`` and ``demo_tracking.gif`` (and the occlusion
report) into ``--out``; nothing is trained.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

import nao_observe_env  # noqa: F401  (registers the ids)
from benchmarks.common.episodes import metrics, run_episode
from benchmarks.common.report import Report, md_table, write_gif
from benchmarks.common.trackers import METHODS
from hpcommon.options import command_parser
from nao_observe_env.policies.tracking import (
    PController,
    load_policy,
    make_tracking_env,
    policy_path,
)
from nao_observe_env.wrappers.forward_model import ForwardModelObservation

__all__ = ["figures", "main", "markdown", "occluded_episode", "run"]


def occluded_episode(seed: int = 3) -> tuple[list[np.ndarray], dict[str, float]]:
    """The head following the estimate through one paper-timing episode with occlusion."""
    env = ForwardModelObservation(gym.make("NaoObserveOccluded-v0", render_mode="rgb_array"))
    controller = PController("estimate", gain=0.7)
    frames, errors, hidden = [], [], []
    try:
        obs, info = env.reset(seed=seed)
        while True:
            frames.append(env.render())
            fm = info["forward_model"]
            if fm["hidden"]:
                err = (fm["estimate_uv"] - info["ball_uv"]) * [160, 120]
                errors.append(float(np.hypot(*err)))
            hidden.append(fm["hidden"])
            obs, _, _, truncated, info = env.step(controller.predict(obs)[0])
            if truncated:
                break
    finally:
        env.close()
    hidden_arr = np.array(hidden)
    first = int(np.argmax(hidden_arr)) if hidden_arr.any() else len(frames) // 2
    clip = frames[max(0, first - 50) : first + 60 : 2]  # around the first occlusion
    stats = {
        "steps": len(frames),
        "hidden_steps": int(hidden_arr.sum()),
        "fill_in_px": float(np.sqrt(np.mean(np.square(errors)))) if errors else float("nan"),
    }
    return clip, stats


def run(out: str | Path, occlusion_benchmark: bool = True) -> dict[str, Any]:
    """The demo's episodes and, unless skipped, the quick occlusion benchmark (run as its own
    command into ``out``, read from its JSON).

    Prints one line per part as it ends. Nothing is written as demo.json: the payload is what
    :func:`figures` and :func:`markdown` need.

    :return: ``{"occluded": stats, "tracking": metrics or None, "occlusion": {timing:
        {method: hidden RMSE px}} or None, "seconds"}``, with ``_occluded_clip`` and
        ``_tracking_frames`` (the GIFs' frames) for :func:`figures`.
    """
    t0 = time.perf_counter()
    clip, stats = occluded_episode()
    print(
        f"occluded episode: {stats['hidden_steps']} of {stats['steps']} steps hidden, "
        f"fill-in RMSE {stats['fill_in_px']:.1f} px (head following the estimate)"
    )
    tracking, frames = None, None
    if policy_path("ppo_forward").exists():
        env = make_tracking_env("ppo_forward", vision="render", render_mode="rgb_array")
        frames = []
        try:
            episode = run_episode(load_policy("ppo_forward"), env, 30_000, frames)
        finally:
            env.close()
        tracking = metrics([episode])
        print(f"ppo_forward: {json.dumps({k: round(v, 3) for k, v in tracking.items()})}")
    occlusion = None
    if occlusion_benchmark:
        # another benchmark: run as its own command, read from its JSON
        command = [
            sys.executable,
            "-m",
            "benchmarks.occlusion",
            "--quick",
            "--novel",
            "off",
            "--out",
        ]
        subprocess.run([*command, str(out)], check=True)
        data = json.loads((Path(out) / "occlusion.json").read_text())
        occlusion = {
            timing: {m: T["rmse_hidden_px"][m] for m in METHODS}
            for timing, T in data["timings"].items()
        }
    return {
        "occluded": stats,
        "tracking": tracking,
        "occlusion": occlusion,
        "seconds": time.perf_counter() - t0,
        "_occluded_clip": clip,
        "_tracking_frames": frames,
    }


def figures(report: Report, payload: dict[str, Any]) -> dict[str, str]:
    """``demo_occluded.gif`` and, where ``ppo_forward`` ran, ``demo_tracking.gif``."""
    names = {}
    path = report.out / "demo_occluded.gif"
    write_gif(path, payload["_occluded_clip"], fps=5, scale=3)
    names["occluded"] = path.name
    if payload["_tracking_frames"] is not None:
        path = report.out / "demo_tracking.gif"
        write_gif(path, payload["_tracking_frames"], fps=5, scale=3)
        names["tracking"] = path.name
    return names


def markdown(payload: dict[str, Any], figs: dict[str, str]) -> str:
    """The text of demo.md; ``figs`` as :func:`figures` returns them."""
    stats = payload["occluded"]
    lines = ["# The HP-RNNPB as a forward model in the loop", ""]
    lines += [
        "## 1. NaoObserveOccluded-v0: the head follows the forward model's estimate",
        "",
        f"{stats['hidden_steps']} of {stats['steps']} steps hidden behind the screen; the "
        f"fill-in's RMSE against the true ball while hidden: {stats['fill_in_px']:.1f} px "
        "(160x120). Cross: the detection; circle: the estimate; magenta tilted cross: the "
        "fill-in while the ball is hidden.",
        "",
        f"![occluded]({figs['occluded']})",
        "",
    ]
    m = payload["tracking"]
    if m is not None:
        lines += [
            "## 2. NaoObserveTracking-v0: the ppo_forward policy",
            "",
            md_table(
                ["visible (px)", "hidden (deg)", "on target"],
                [[f"{m['visible_px']:.1f}", f"{m['hidden_deg']:.1f}", f"{m['on_target']:.2f}"]],
            ),
            "",
            f"![tracking]({figs['tracking']})",
            "",
        ]
    if payload["occlusion"] is not None:
        methods = METHODS
        rows = [
            [timing, *(f"{hidden[m]:.1f}" for m in methods)]
            for timing, hidden in payload["occlusion"].items()
        ]
        lines += [
            "## 3. Object permanence (quick run): hidden RMSE in px",
            "",
            md_table(["timing", *methods], rows),
            "",
            "Full report: [occlusion.md](occlusion.md).",
            "",
        ]
    lines += [f"Made in {payload['seconds']:.0f} s.", ""]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    parser = command_parser("python -m benchmarks.demo", __doc__, out="reports")
    parser.add_argument(
        "--no-occlusion-benchmark", action="store_true", help="skip the quick occlusion numbers"
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    report = Report("demo", args.out)
    payload = run(report.out, occlusion_benchmark=not args.no_occlusion_benchmark)
    figs = figures(report, payload)
    md = report.write_markdown(markdown(payload, figs))
    print(f"Report: {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
