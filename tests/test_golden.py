"""The built-in default scene against a golden image kept in tests/golden (real EGL rendering).

Regenerate after an intended visual change with ``PLAYER_UPDATE_GOLDEN=1 python -m pytest
tests/test_golden.py`` and look at the new picture before committing it.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from player.apps.render import render_images
from player.loaders.scene_file import load_scene
from player.rendering.context import headless_context
from player.rendering.scene_stage import default_scene_path, stage_from_scene

GOLDEN = Path(__file__).resolve().parent / "golden" / "default_scene_320x180_t1.png"
SIZE = (320, 180)


@pytest.fixture(scope="module")
def frames() -> dict[int, np.ndarray]:
    """The default scene at t = 1 s with MSAA 4 and without."""
    ctx = headless_context()
    try:
        stage = lambda: stage_from_scene(load_scene(default_scene_path()))  # noqa: E731 - fresh samplers per render
        return {
            samples: next(render_images(stage(), np.array([1.0]), SIZE, samples, ctx=ctx))
            for samples in (4, 0)
        }
    finally:
        ctx.release()


def test_default_scene_matches_the_golden_image(frames: dict[int, np.ndarray]) -> None:
    image = frames[4]
    if os.environ.get("PLAYER_UPDATE_GOLDEN"):
        Image.fromarray(image).save(GOLDEN)
    with Image.open(GOLDEN) as stored:
        golden = np.asarray(stored.convert("RGB")).astype(int)
    difference = np.abs(image.astype(int) - golden)
    assert image.shape == golden.shape
    assert difference.mean() < 0.5, difference.mean()
    assert np.mean(difference.max(axis=-1) > 24) < 0.002  # at most a few stray pixels


def test_msaa_off_renders_the_same_scene_with_hard_edges(frames: dict[int, np.ndarray]) -> None:
    smooth, hard = frames[4].astype(int), frames[0].astype(int)
    difference = np.abs(smooth - hard).max(axis=-1)
    assert difference.mean() < 4.0  # the same picture ...
    changed = difference > 24
    assert 0.002 < changed.mean() < 0.2  # ... differing along edges only

    def edge_colours(image: np.ndarray) -> int:
        return len(np.unique(image[changed].reshape(-1, 3), axis=0))

    assert edge_colours(smooth) > edge_colours(hard)  # MSAA blends edge pixels into new shades


def test_default_scene_shows_a_crowd_on_the_ground(frames: dict[int, np.ndarray]) -> None:
    image = frames[4].astype(int)
    sky = np.round(np.array([0.12, 0.14, 0.19]) * 255)
    np.testing.assert_allclose(image[2, SIZE[0] // 2], sky, atol=3)  # background colour at the top
    orange = (image[..., 0] > 170) & (image[..., 1] > 60) & (image[..., 1] < 140) & (image[..., 2] < 70)
    assert orange.sum() > 50  # the robots' orange accents
