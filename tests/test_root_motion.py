"""Root motion: the ground a clip carries its body node over, against the motion rows themselves."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from player.animation import root_motion
from player.animation.root_motion import ground_displacement
from player.loaders.bvh import load_bvh

FPS = 30
FRAMES = 60 * FPS + 1  # a one-minute take


def swaying_walk(tmp_path: Path) -> tuple[Path, np.ndarray]:
    """A one-minute BVH whose root sways 10 units sideways (x) once a second while it walks
    1.3 units a second along z; returns the file and the root's (x, z) on every frame."""
    frame = np.arange(FRAMES)
    ground = np.stack([10.0 * np.sin(2.0 * np.pi * frame / FPS), 1.3 * frame / FPS], axis=1)
    rows = "\n".join(f"{x:.17g} 90 {z:.17g} 0 0 0" for x, z in ground)
    text = (
        "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n"
        " CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
        " End Site\n {\n  OFFSET 0 10 0\n }\n}\n"
        f"MOTION\nFrames: {FRAMES}\nFrame Time: {1.0 / FPS!r}\n{rows}\n"
    )
    path = tmp_path / "sway.bvh"
    path.write_text(text)
    return path, ground


@pytest.mark.parametrize(("loop", "chunk"), [("clip", 2048), ("repeat", 2048), ("clip", 4)])
def test_ground_displacement_of_a_long_take_is_its_root_position(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, loop: str, chunk: int
) -> None:
    """The displacement at a playhead is where the root stands there less where it starts: the
    root motion was sampled at 256 playheads across the minute and interpolated between them
    (0.23 s apart), so a sway of 10 units a second came out 1.2 units off."""
    monkeypatch.setattr(root_motion, "CHUNK", chunk)  # playheads posed a few at a time, too
    path, ground = swaying_walk(tmp_path)
    model = load_bvh(path)
    clip = model.clip()
    frames = np.array([0, 7, 22, 100, 1234, 1793, FRAMES - 2])
    playheads = np.concatenate([frames / FPS, (frames[1:] - 0.5) / FPS])  # on frames and halfway
    expected = np.concatenate([ground[frames], (ground[frames[1:] - 1] + ground[frames[1:]]) / 2.0])
    got = ground_displacement(model.skeleton, clip, playheads, loop)
    np.testing.assert_allclose(got, expected - ground[0], rtol=0.0, atol=1e-9)
