"""What scene cameras and grounds show: the near plane of a placed camera, framing without a
ground, and the ground's square (real EGL renders, checked by their pixels)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from player.apps.render import fixed_camera_near, frame_view, render_images
from player.loaders.scene_file import load_scene
from player.rendering.context import headless_context
from player.rendering.scene_stage import stage_from_scene
from player.resources import asset_path

SIZE = (160, 120)
BACKGROUND = (0.0, 0.0, 0.0)


@pytest.fixture(scope="module")
def ctx():
    context = headless_context()
    yield context
    context.release()


def scene(tmp_path: Path, text: str):
    """The stage of a scene file of ``text`` after the format lines, with the built-in robot."""
    path = tmp_path / "view.scene.toml"
    path.write_text(
        f'format = "player.scene"\nversion = 1\nbackground = [0.0, 0.0, 0.0]\n{text}', encoding="utf-8"
    )
    return stage_from_scene(load_scene(path))


ROBOT = (
    f'[[characters]]\nmodel = "{asset_path("models/robot.glb")}"\n'
    f'clips = ["{asset_path("clips/robot_wave.clip.json")}"]\n'
)


def drawn(image: np.ndarray) -> np.ndarray:
    """Where ``image`` is not the black background."""
    return image.astype(int).sum(axis=-1) > 12


def test_a_target_far_past_the_characters_does_not_clip_them(ctx, tmp_path: Path) -> None:
    """A camera 4 units from the robot looking at a point 10 000 units away: the near plane
    had been a thousandth of that, 10, past the robot, which was not drawn."""
    camera = (
        "[camera]\nposition = [0.0, 1.0, 4.0]\ntarget = [0.0, 1.0, -10000.0]\n[ground]\nenabled = false\n"
    )
    stage = scene(tmp_path, camera + ROBOT)
    camera_of, _ = frame_view(stage, np.array([0.0]), SIZE[0] / SIZE[1])
    assert camera_of.near == pytest.approx(0.25 * np.linalg.norm([0.0, 1.0, 4.0]))  # a quarter of the way
    image = next(render_images(stage, np.array([0.0]), SIZE, 0, ctx=ctx))
    assert drawn(image).mean() > 0.05  # the robot fills a good part of the picture
    near = scene(tmp_path, "[camera]\nposition = [0.0, 1.0, 4.0]\ntarget = [0.0, 1.0, -10.0]\n" + ROBOT)
    placed = frame_view(near, np.array([0.0]), 1.0)[0]
    assert fixed_camera_near(near, placed) == pytest.approx(0.014)  # a thousandth of the way


def test_a_stage_without_characters_keeps_its_ground_in_front_of_the_near_plane(ctx) -> None:
    """A camera half a unit above the ground looking at a point 10 000 units out: the ground
    limit had applied only with characters on stage (near 10, no ground drawn)."""
    from player.rendering.stage import Stage

    stage = Stage(camera_position=np.array([0.0, 0.5, 4.0]), camera_target=np.array([0.0, 0.5, -10000.0]))
    camera, _ = frame_view(stage, np.array([0.0]), 4 / 3)
    assert camera.near == pytest.approx(0.125)  # a quarter of the way down to the ground
    image = next(render_images(stage, np.array([0.0]), (80, 60), 0, ctx=ctx))
    background = image[0, 0].astype(int)
    assert (np.abs(image.astype(int) - background).sum(axis=-1) > 6).any(axis=1).sum() > 10  # ground rows


def test_a_hidden_ground_does_not_pull_the_framing_down(ctx, tmp_path: Path) -> None:
    """A robot standing at y = 30 with the ground hidden: the framing had still reached down
    to y = 0, leaving it a few pixels at the top of an empty picture."""
    lifted = ROBOT + 'layout = { kind = "grid", center = [0.0, 30.0, 0.0] }\n'
    image = next(
        render_images(
            scene(tmp_path, "[ground]\nenabled = false\n" + lifted), np.array([0.0]), SIZE, 0, ctx=ctx
        )
    )
    rows = np.flatnonzero(drawn(image).any(axis=1))
    assert rows[-1] - rows[0] > 0.6 * SIZE[1]  # framed: the robot spans most of the height
    shown = next(render_images(scene(tmp_path, lifted), np.array([0.0]), SIZE, 0, ctx=ctx))
    assert drawn(shown).mean() > drawn(image).mean()  # with the ground, the ground is framed too


def test_the_ground_is_a_square(ctx, tmp_path: Path) -> None:
    """Seen from straight above, a 10 × 10 ground reaches its corners' diagonal: the fade went
    by the distance from the middle, so (4, 0, 3), inside the square, was background."""
    top = "[camera]\nposition = [0.0, 12.0, 0.0001]\ntarget = [0.0, 0.0, 0.0]\nfov = 60.0\n"
    top += "[ground]\nsize = 10.0\n"
    stage = scene(tmp_path, top + ROBOT.replace("[[characters]]", "[[characters]]\nscale = 0.01"))
    image = next(render_images(stage, np.array([0.0]), (120, 120), 0, ctx=ctx))
    # x to the right and z down the picture, 2·12·tan(30°) = 13.86 units across 120 pixels
    pixels_per_unit = 120 / (2 * 12 * np.tan(np.radians(30)))

    def at(x: float, z: float) -> np.ndarray:
        return image[int(60 + z * pixels_per_unit), int(60 + x * pixels_per_unit)].astype(int)

    assert at(4.0, 3.0).sum() > 40 and at(-4.0, -3.0).sum() > 40 and at(0.0, 2.9).sum() > 40  # ground
    assert at(5.8, 0.0).sum() < 12 and at(0.0, -5.8).sum() < 12  # beyond the edges: background
