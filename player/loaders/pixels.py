"""Decoded pictures (Pillow images of any mode) as the RGBA uint8 pixels textures upload."""

from __future__ import annotations

from typing import Any

import numpy as np

#: Pillow's modes for greyscale wider than 8 bits: 16-bit PNGs open as ``I;16`` (``I`` in older
#: versions). ``convert("RGBA")`` clips their 0..65535 levels at 255 (all but black turns white).
WIDE_GREY_MODES = ("I;16", "I;16L", "I;16B", "I")
WIDE_GREY_LEVELS = 65535.0


def rgba_pixels(picture: Any) -> np.ndarray:
    """(H, W, 4) uint8 RGBA of a Pillow image, top row first; 16-bit grey is scaled, not clipped.

    A 16-bit grey PNG's transparent level (its ``tRNS`` chunk) becomes alpha 0, as Pillow
    would give for 8-bit grey.
    """
    if picture.mode not in WIDE_GREY_MODES:
        return np.asarray(picture.convert("RGBA"), dtype=np.uint8)
    levels = np.asarray(picture).astype(np.float64)
    grey = np.rint(np.clip(levels, 0.0, WIDE_GREY_LEVELS) * (255.0 / WIDE_GREY_LEVELS)).astype(np.uint8)
    alpha = np.full_like(grey, 255)
    transparent = picture.info.get("transparency")
    if isinstance(transparent, int) and not isinstance(transparent, bool):
        alpha[levels == transparent] = 0
    return np.stack([grey, grey, grey, alpha], axis=-1)
