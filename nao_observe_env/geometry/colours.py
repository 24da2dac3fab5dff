"""The ball's colours: the simulator's RGBA and each colour filter's HSV box (data only)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["COLOURS", "ColourFilter", "get_colour"]


@dataclass(frozen=True)
class ColourFilter:
    """One colour: the ball's rendered RGBA and its HSV threshold box (OpenCV units).

    :param name: colour name, e.g. ``"yellow"``.
    :param rgba: the ball's colour in the simulator (0..1).
    :param lower: inclusive HSV lower bound (H 0..179, S, V 0..255).
    :param upper: inclusive HSV upper bound.
    """

    name: str
    rgba: tuple[float, float, float, float]
    lower: tuple[int, int, int]
    upper: tuple[int, int, int]


#: The paper's two ball colours, in layer order.
COLOURS: dict[str, ColourFilter] = {
    "yellow": ColourFilter("yellow", (1.0, 0.95, 0.0, 1.0), (20, 120, 60), (38, 255, 255)),
    "green": ColourFilter("green", (0.1, 0.75, 0.15, 1.0), (45, 120, 40), (80, 255, 255)),
}


def get_colour(name: str) -> ColourFilter:
    """Look up a colour filter; a ``ValueError`` lists the known colours otherwise."""
    try:
        return COLOURS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown colour {name!r}; known colours: {sorted(COLOURS)}") from None
