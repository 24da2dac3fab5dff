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

import argparse
import json
import time
from collections.abc import Sequence

import gymnasium as gym
import numpy as np
import torch

import nao_observe_env  # noqa: F401  (registers the ids)
from benchmarks import occlusion
from benchmarks.report import Report, md_table
from benchmarks.tracking import metrics, run_episode, write_gif
from nao_observe_env.tracking import PController, load_policy, make_tracking_env, policy_path
from nao_observe_env.wrappers import ForwardModelObservation

__all__ = ["main"]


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


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.demo", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--out", default="reports", help="output folder (reports)")
    parser.add_argument(
        "--no-occlusion-benchmark", action="store_true", help="skip the quick occlusion numbers"
    )
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    report = Report("demo", args.out)
    lines = ["# The HP-RNNPB as a forward model in the loop", ""]

    clip, stats = occluded_episode()
    write_gif(report.out / "demo_occluded.gif", clip, fps=5, scale=3)
    print(
        f"occluded episode: {stats['hidden_steps']} of {stats['steps']} steps hidden, "
        f"fill-in RMSE {stats['fill_in_px']:.1f} px (head following the estimate)"
    )
    lines += [
        "## 1. NaoObserveOccluded-v0: the head follows the forward model's estimate",
        "",
        f"{stats['hidden_steps']} of {stats['steps']} steps hidden behind the screen; the "
        f"fill-in's RMSE against the true ball while hidden: {stats['fill_in_px']:.1f} px "
        "(160x120). Cross: the detection; circle: the estimate; magenta tilted cross: the "
        "fill-in while the ball is hidden.",
        "",
        "![occluded](demo_occluded.gif)",
        "",
    ]

    if policy_path("ppo_forward").exists():
        env = make_tracking_env("ppo_forward", render_mode="rgb_array")
        frames: list[np.ndarray] = []
        try:
            episode = run_episode(load_policy("ppo_forward"), env, 30_000, frames)
        finally:
            env.close()
        write_gif(report.out / "demo_tracking.gif", frames, fps=5, scale=3)
        m = metrics([episode])
        lines += [
            "## 2. NaoObserveTracking-v0: the ppo_forward policy",
            "",
            md_table(
                ["visible (px)", "hidden (deg)", "on target"],
                [[f"{m['visible_px']:.1f}", f"{m['hidden_deg']:.1f}", f"{m['on_target']:.2f}"]],
            ),
            "",
            "![tracking](demo_tracking.gif)",
            "",
        ]
        print(f"ppo_forward: {json.dumps({k: round(v, 3) for k, v in m.items()})}")

    if not args.no_occlusion_benchmark:
        occlusion.main(["--quick", "--out", str(report.out)])
        data = json.loads((report.out / "occlusion.json").read_text())
        rows = [
            [timing, *(f"{T['rmse_hidden_px'][m]:.1f}" for m in occlusion.METHODS)]
            for timing, T in data["timings"].items()
        ]
        lines += [
            "## 3. Object permanence (quick run): hidden RMSE in px",
            "",
            md_table(["timing", *occlusion.METHODS], rows),
            "",
            "Full report: [occlusion.md](occlusion.md).",
            "",
        ]
    lines += [f"Made in {time.perf_counter() - t0:.0f} s.", ""]
    md = report.write_markdown("\n".join(lines))
    print(f"Report: {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
