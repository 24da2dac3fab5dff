"""The paper's visual pre-processing: HSV thresholding per colour filter + image moments.

Paper "Results": "The original image ... was pre-processed with thresholding in HSV
color-space and the coordinates of its centroid in the image moment were calculated." Each
colour filter k gives one input layer: the centroid ``(u, v) = (x / W, y / H)`` of the pixels
passing filter k goes into layer k, every other layer stays ``(0, 0)`` (docs/design.md, "Input
s^b(t)"). Pixel coordinates are continuous (pixel ``i`` covers ``[i, i + 1)``), matching
:mod:`nao_observe_env.geometry.camera`.

Thresholds are in OpenCV's HSV (H in 0..179, S and V in 0..255). They were tuned on frames
rendered by the scene's TinyRenderer set-up (ambient 0.6, diffuse 0.45, no specular): the
yellow ball renders at H 28-29 and the green one at H 61-62 with S 230-255; every other body
of the scene (white / grey robots, grey-blue box, blue occluder, white background) has S <= 90
or H > 100 and never passes a filter (tested).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from hpcommon.encoding import encode as encode_rows
from nao_observe_env.geometry.colours import ColourFilter

__all__ = ["Detection", "detect", "draw_detections", "encode"]


@dataclass(frozen=True)
class Detection:
    """Result of one colour filter on one image.

    :param found: at least ``min_area`` pixels passed the filter.
    :param x: centroid x in pixels (continuous, right), NaN if not found.
    :param y: centroid y in pixels (continuous, down), NaN if not found.
    :param area: number of pixels that passed.
    """

    found: bool
    x: float
    y: float
    area: int


def detect(
    image: np.ndarray, filters: Sequence[ColourFilter], min_area: int = 3
) -> list[Detection]:
    """Threshold an RGB image in HSV per filter and return each mask's centroid (moments).

    :param image: uint8 RGB image (H, W, 3).
    :param filters: colour filters, in layer order.
    :param min_area: fewest passing pixels that count as a detection (>= 1).
    """
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"image must be uint8 (H, W, 3), got {image.dtype} {image.shape}")
    if min_area < 1:
        raise ValueError(f"min_area must be >= 1, got {min_area!r}")
    hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)
    out = []
    for f in filters:
        mask = cv2.inRange(hsv, f.lower, f.upper)
        m = cv2.moments(mask, binaryImage=True)
        area = round(m["m00"])
        if area >= min_area:
            out.append(Detection(True, m["m10"] / m["m00"] + 0.5, m["m01"] / m["m00"] + 0.5, area))
        else:
            out.append(Detection(False, float("nan"), float("nan"), area))
    return out


def encode(detections: Sequence[Detection], width: int, height: int) -> np.ndarray:
    """The paper's input vector ``[u_0, v_0, u_1, v_1, ...]`` (float32, zeros where a filter
    found nothing), through the one definition of the encoding, :func:`hpcommon.encoding.encode`."""
    n = len(detections)
    vec = np.zeros(2 * n, dtype=np.float32)
    for k, d in enumerate(detections):
        if d.found:
            vec += encode_rows(np.array([[d.x / width, d.y / height]]), k, n)[0]
    return vec


def draw_detections(
    image: np.ndarray, detections: Sequence[Detection], filters: Sequence[ColourFilter]
) -> np.ndarray:
    """A copy of ``image`` with a cross at each found centroid in the filter's own colour."""
    out = np.ascontiguousarray(image).copy()
    size = max(4, image.shape[1] // 20)
    for d, f in zip(detections, filters, strict=True):
        if d.found:
            colour = tuple(int(255 * c) for c in f.rgba[:3])
            centre = (round(d.x - 0.5), round(d.y - 0.5))
            cv2.drawMarker(out, centre, (255, 0, 255), cv2.MARKER_CROSS, size + 2, 3)
            cv2.drawMarker(out, centre, colour, cv2.MARKER_CROSS, size, 1)
    return out
