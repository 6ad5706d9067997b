"""Text drawn on video frames: time, pitch, roll and the stability margin m_s (Eq. 10).

Drawn with Pillow (a dependency of matplotlib, named in the project's dependencies) on the
RGB array the renderer returns, in a dark band at the top-left corner. Values that are not
finite are written "n/a", never as NaN.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np


@lru_cache(maxsize=8)
def _font(size: int):
    from PIL import ImageFont

    return ImageFont.load_default(size=size)


def _fmt(value: float, fmt: str, unit: str) -> str:
    return f"{value:{fmt}}{unit}" if math.isfinite(value) else "n/a"


def overlay_text(t: float, pitch: float, roll: float, margin: float) -> str:
    """The overlay line: ``t`` [s], ``pitch`` / ``roll`` [rad] (shown in degrees), ``margin``
    m_s [rad]."""
    return (
        f"t {_fmt(t, '6.2f', ' s')}   pitch {_fmt(math.degrees(pitch), '+6.1f', '°')}   "
        f"roll {_fmt(math.degrees(roll), '+6.1f', '°')}   m_s {_fmt(margin, '5.2f', ' rad')}"
    )


def draw_overlay(frame: np.ndarray, text: str) -> np.ndarray:
    """``frame`` (h, w, 3) uint8 with ``text`` on a dark band at its top (a new array). The
    font scales with the frame's width (about 2.4 % of it, at least 8 px)."""
    from PIL import Image, ImageDraw

    h, w = frame.shape[:2]
    size = max(8, int(round(0.024 * w)))
    img = Image.fromarray(np.ascontiguousarray(frame[..., :3]))
    draw = ImageDraw.Draw(img, "RGBA")
    font = _font(size)
    left, top, right, bottom = draw.textbbox((0, 0), text, font=font)
    pad = max(2, size // 3)
    draw.rectangle(
        (0, 0, min(w, right - left + 2 * pad), min(h, bottom + 2 * pad)), fill=(0, 0, 0, 150)
    )
    draw.text((pad - left, pad), text, font=font, fill=(255, 255, 255, 255))
    return np.asarray(img)
