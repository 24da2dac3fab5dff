"""Shared report plumbing: every benchmark writes NAME.md, NAME.json and NAME_*.png."""

from __future__ import annotations

import json
import os
import platform
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import torch
from matplotlib.ticker import FuncFormatter

from hpcommon.files import atomic_write, atomic_write_bytes

# Every benchmark's figures: panels laid out so that labels do not overlap, and axes that
# show their values as they are (no "+9.646e2" offset).
matplotlib.rcParams.update(
    {"figure.constrained_layout.use": True, "axes.formatter.useoffset": False}
)

__all__ = [
    "COUNTS",
    "Report",
    "figure_link",
    "fmt_px",
    "goals_table",
    "machine_meta",
    "md_table",
    "plt",
    "thousands",
    "unit_score",
    "write_gif",
]


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj


class Report:
    """Collects a benchmark's outputs in one folder.

    :param name: the benchmark name (file stem).
    :param out: the output folder.
    """

    def __init__(self, name: str, out: str | os.PathLike) -> None:
        self.name = name
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.figures: list[Path] = []

    def figure(self, fig: plt.Figure, suffix: str) -> str:
        """Save ``fig`` as NAME_suffix.png; returns the file name for markdown links."""
        path = self.out / f"{self.name}_{suffix}.png"
        atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=110, bbox_inches="tight"))
        plt.close(fig)
        self.figures.append(path)
        return path.name

    def write_json(self, payload: dict) -> Path:
        path = self.out / f"{self.name}.json"
        atomic_write_bytes(path, json.dumps(_jsonable(payload), indent=2).encode())
        return path

    def write_markdown(self, text: str) -> Path:
        path = self.out / f"{self.name}.md"
        atomic_write_bytes(path, text.encode())
        return path

    def publish(
        self,
        payload: dict,
        figure: Callable[[Report, dict], str],
        markdown: Callable[[dict, str], str],
    ) -> Path:
        """A one-figure benchmark's outputs, in the order that keeps the results: the JSON
        first, then ``figure(self, payload)`` (the figure's file name), then
        ``markdown(payload, figure_name)``; prints and returns the markdown's path. A figure
        or a page that fails leaves the JSON written."""
        self.write_json(payload)
        md = self.write_markdown(markdown(payload, figure(self, payload)))
        print(f"Report: {md}")
        return md


def machine_meta() -> dict[str, Any]:
    """Where and with what a benchmark ran."""
    return {
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "numpy": np.__version__,
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
        "torch_threads": torch.get_num_threads(),
    }


def md_table(header: list[str], rows: list[list[Any]]) -> str:
    """A GitHub markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def thousands(value: float, _: object = None) -> str:
    """A tick label for counts: 20000 -> "20k", 1500000 -> "1.5M" (short enough not to run
    into its neighbours)."""
    for size, unit in ((1e6, "M"), (1e3, "k")):
        if abs(value) >= size:
            return f"{value / size:g}{unit}"
    return f"{value:g}"


#: :func:`thousands` as a matplotlib formatter: ``ax.xaxis.set_major_formatter(COUNTS)``.
COUNTS = FuncFormatter(thousands)


def figure_link(name: str, file: str) -> str:
    """A markdown image link to a figure saved next to the report.

    :param name: the alternative text.
    :param file: the file name, as :meth:`Report.figure` returns it.

    :return: ``"![name](file)"``.
    """
    return f"![{name}]({file})"


def fmt_px(value: float, digits: int = 2) -> str:
    """A length in pixels for a report table.

    :param value: the length (px); non-finite values read "n/a".
    :param digits: decimals.

    :return: e.g. ``"1.25 px"``.
    """
    return f"{value:.{digits}f} px" if np.isfinite(value) else "n/a"


def unit_score(sep: Mapping[str, Mapping[str, Any]], prop: str) -> str:
    """The best unit and its score for one property of a separation record.

    :param sep: a record shaped like :func:`hprnnpb.evaluation.metrics.pb_separation`'s result,
        ``{prop: {"unit": name, "score": s, ...}}``.
    :param prop: the property, e.g. ``"colour"`` or ``"movement"``.

    :return: e.g. ``"pb_d / 14.71"``.
    """
    return f"{sep[prop]['unit']} / {sep[prop]['score']:.2f}"


def goals_table(goals: Mapping[str, bool], descriptions: Mapping[str, str] | None = None) -> str:
    """A markdown table of a benchmark's goals and whether each was met.

    :param goals: goal name -> met.
    :param descriptions: optional goal name -> what the goal asks, in words (adds a column).

    :return: The table.
    """
    if descriptions is None:
        return md_table(["goal", "met"], [[g, _yes_no(met)] for g, met in goals.items()])
    rows = [[g, descriptions.get(g, ""), _yes_no(met)] for g, met in goals.items()]
    return md_table(["goal", "what it asks", "met"], rows)


def _yes_no(flag: bool) -> str:
    return "yes" if flag else "no"


def write_gif(path, frames: list[np.ndarray], fps: float = 5.0, scale: int = 2) -> None:
    """An animated GIF of uint8 RGB frames (nearest-neighbour upscaled ``scale`` times)."""
    from PIL import Image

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
