"""Pictures of every Pillow mode a texture may arrive in, as RGBA uint8 pixels."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from player.loaders.pixels import rgba_pixels


@pytest.mark.parametrize("mode", ["I;16", "I"])
def test_wide_grey_is_scaled_not_clipped(mode: str) -> None:
    levels = np.array([[0, 257, 32768, 65535]], dtype=np.uint16)
    picture = Image.fromarray(levels).convert(mode) if mode == "I" else Image.fromarray(levels)
    assert picture.mode == mode
    pixels = rgba_pixels(picture)
    assert pixels.dtype == np.uint8 and pixels.shape == (1, 4, 4)
    assert pixels[0, :, 0].tolist() == [0, 1, 128, 255]
    assert (pixels[..., :3] == pixels[..., :1]).all() and (pixels[..., 3] == 255).all()


def test_eight_bit_modes_convert_as_pillow_does() -> None:
    picture = Image.new("LA", (2, 1), (90, 40))
    assert rgba_pixels(picture).tolist() == [[[90, 90, 90, 40], [90, 90, 90, 40]]]
    rgb = Image.new("RGB", (1, 1), (1, 2, 3))
    assert rgba_pixels(rgb).tolist() == [[[1, 2, 3, 255]]]
