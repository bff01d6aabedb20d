"""Command-line edges a first-time user meets: every mistake is one stderr line and status 2,
outputs are checked before any work, clips loop the same way in windows and renders."""

from __future__ import annotations

import json
import math
import os
import signal
import stat
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from conftest import SAMPLES
from PIL import Image

from player import Sampler
from player.animation.binding import PoseBinding
from player.apps.cli import EXIT_TERMINATED, main
from player.apps.render import frame_view, framed_times, parse_frames, render_images
from player.errors import InvalidArgumentError, SceneFormatError, TimeRangeError
from player.loaders.clip_file import save_clip
from player.loaders.files import load_clips, load_model
from player.maths.transforms import perspective
from player.rendering.camera import Camera
from player.rendering.scene_stage import crowd_stage, stage_from_file
from player.resources import asset_path

FOX = SAMPLES / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"
BOX_ANIMATED = SAMPLES / "gltf" / "BoxAnimated" / "glTF-Binary" / "BoxAnimated.glb"
BOX_DURATION = 3.708329916000366
BVH = SAMPLES / "bvh" / "sinusoidal.bvh"
SIZE = ["--size", "64x48", "--msaa", "0", "--quiet"]


def fails_cleanly(capsys: pytest.CaptureFixture, *arguments: str) -> str:
    """Run the command in this process: it must exit 2 with one stderr line, which is returned."""
    assert main(list(arguments)) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "Traceback" not in error, error
    return error


def pixels(path: Path) -> np.ndarray:
    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"))


def test_negative_seeds_are_refused(capsys: pytest.CaptureFixture, tmp_path: Path) -> None:
    for command in (["crowd", "--headless"], ["view", str(BVH), "--headless"]):
        error = fails_cleanly(capsys, *command, "--seed=-1", "--out", str(tmp_path / "c.png"))
        assert "--seed" in error and "-1" in error
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("name", ["p.jpg", "p.svg", "p.xyz", "p"])
def test_plots_are_png_files_checked_before_any_work(
    capsys: pytest.CaptureFixture, tmp_path: Path, name: str
) -> None:
    error = fails_cleanly(capsys, "plot", str(BVH), "--out", str(tmp_path / name))
    assert name in error and ".png" in error
    clip = tmp_path / "f.clip.json"
    error = fails_cleanly(capsys, "fit", str(BVH), "--out", str(clip), "--plot", str(tmp_path / name))
    assert "--plot" in error
    assert not list(tmp_path.iterdir())  # nothing written, not even the fitted clip


def test_a_plot_that_cannot_be_written_leaves_nothing(capsys: pytest.CaptureFixture, tmp_path: Path) -> None:
    error = fails_cleanly(capsys, "plot", str(BVH), "--out", str(tmp_path / "missing" / "p.png"))
    assert (
        "the folder" in error and "missing" in error and "does not exist" in error
    )  # checked before plotting
    (tmp_path / "folder.png").mkdir()
    assert "is a directory" in fails_cleanly(capsys, "plot", str(BVH), "--out", str(tmp_path / "folder.png"))
    assert [p.name for p in tmp_path.iterdir()] == ["folder.png"]


def test_outputs_are_kept_unless_forced_and_get_normal_permissions(
    capsys: pytest.CaptureFixture, tmp_path: Path
) -> None:
    previous = os.umask(0o022)
    try:
        clip, plot = tmp_path / "b.clip.json", tmp_path / "p.png"
        assert main(["bake", str(BVH), "--fps", "10", "--out", str(clip)]) == 0
        assert main(["plot", str(BVH), "--out", str(plot)]) == 0
        capsys.readouterr()
        for path in (clip, plot):
            assert stat.S_IMODE(path.stat().st_mode) == 0o644, path  # not mkstemp's 0600
        before = clip.read_bytes()
        assert "--force" in fails_cleanly(capsys, "bake", str(BVH), "--fps", "5", "--out", str(clip))
        assert "--force" in fails_cleanly(capsys, "fit", str(BVH), "--out", str(clip))
        assert "--force" in fails_cleanly(capsys, "plot", str(BVH), "--out", str(plot))
        # The renderers' refusal comes from the API (OutputExistsError): worded for the command line.
        error = fails_cleanly(capsys, "render", str(BVH), "--size", "32x18", "--out", str(plot))
        assert "exists; pass --force to overwrite" in error and "force=True" not in error
        assert clip.read_bytes() == before
        assert main(["bake", str(BVH), "--fps", "5", "--out", str(clip), "--force"]) == 0
        assert clip.read_bytes() != before
        assert ".json" in fails_cleanly(
            capsys, "bake", str(BVH), "--fps", "5", "--out", str(tmp_path / "b.png")
        )
        assert "--plot" in fails_cleanly(
            capsys, "fit", str(BVH), "--out", str(tmp_path / "f.json"), "--channel", "x/y"
        )
    finally:
        os.umask(previous)


def test_a_plot_of_many_channels_draws_the_first_sixteen(
    capsys: pytest.CaptureFixture, tmp_path: Path
) -> None:
    out = tmp_path / "fox.png"
    assert main(["plot", str(FOX), "--out", str(out)]) == 0
    assert "the first 16 of 21 channels" in capsys.readouterr().out
    assert pixels(out).shape[0] > 400


def test_clip_names_apply_only_to_models_and_clip_files(
    capsys: pytest.CaptureFixture, tmp_path: Path
) -> None:
    error = fails_cleanly(capsys, "render", "--clip", "Nope", "--out", str(tmp_path / "x.png"))
    assert "'Nope'" in error and "scene" in error
    with pytest.raises(InvalidArgumentError) as caught:
        stage_from_file(None, "Walk")
    assert caught.value.field == "clip"
    assert "no clip" in fails_cleanly(
        capsys, "render", str(FOX), "--clip", "Nope", "--out", str(tmp_path / "y.png")
    )


def test_times_beyond_float32_are_refused_on_both_paths(
    capsys: pytest.CaptureFixture, tmp_path: Path
) -> None:
    """1e308 s of cycle_offset walking is more cycles than float64 counts; 1e39 s of linear
    drift puts a robot beyond what float32 drawing holds. Both are refused naming the times."""
    for path in ([], ["--gpu-animation"]):
        error = fails_cleanly(
            capsys, "render", "--time", "1e308", *SIZE, *path, "--out", str(tmp_path / "t.png")
        )
        assert "(from 1e+308 to 1e+308 s): times too far outside the keys" in error
        assert "2**53 or more cycles" in error
    assert not list(tmp_path.iterdir())
    from player import Channel, Clip, Track
    from player.rendering.stage import Stage
    from player.resources import asset_path

    robot = load_model(asset_path("models/robot.glb"))
    root = robot.skeleton.names[int(robot.skeleton.levels[0][0])]
    drift = Channel([0.0, 1.0], [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], post="linear")
    stage = Stage()
    stage.add_character(robot, [Clip("drift", [Track(root, "translation", drift)])], positions=[[0, 0, 0]])
    with pytest.raises(InvalidArgumentError, match=r"from 1e\+39 to 1e\+39 s.*float32 drawing holds"):
        frame_view(stage, [1e39], 1.0)
    with pytest.raises(
        InvalidArgumentError, match=r"stand 1e\+30 from the origin, where float32 drawing resolves"
    ):
        frame_view(stage, [1e30], 1.0)  # in float32's range, but its steps there are far larger than a robot
    frame_view(stage, [1e5], 1.0)  # far, but drawable


def _moving_clip(path: Path, start: list[float], end: list[float]) -> Path:
    """A clip file moving the robot's root from ``start`` to ``end`` over 1 s, then on (linear)."""
    keys = [{"time": 0, "value": start}, {"time": 1, "value": end}]
    channel = {"target": "root", "path": "translation", "keys": keys, "post": "linear"}
    path.write_text(json.dumps({"format": "player.clip", "version": 1, "channels": [channel]}))
    return path


def test_characters_beyond_float32_name_where_they_come_from(
    capsys: pytest.CaptureFixture, tmp_path: Path
) -> None:
    """Characters "beyond the ±3.4e38 that float32 drawing holds" were refused naming no file;
    now the clip file on its model (render, crowd) or the scene and which of its characters."""
    robot = asset_path("models/robot.glb")
    drift = _moving_clip(tmp_path / "drift.clip.json", [0, 0, 0], [1, 0, 0])
    still = _moving_clip(tmp_path / "still.clip.json", [0, 0, 0], [0, 0, 0])
    out = str(tmp_path / "out.png")
    beyond = "at the times rendered (from 1e+39 to 1e+39 s) characters are beyond the ±3.4e38"
    error = fails_cleanly(capsys, "render", str(drift), "--time", "1e39", *SIZE, "--out", out)
    assert error.startswith(f"player: error: {drift} on {robot}: {beyond}"), error
    crowd = ["crowd", "--headless", "--count", "2", "--clip", str(drift), "--time", "1e39"]
    error = fails_cleanly(capsys, *crowd, *SIZE, "--out", out)
    assert error.startswith(f"player: error: {drift} on {robot}: {beyond}"), error
    scene = tmp_path / "two.scene.toml"
    scene.write_text(
        'format = "player.scene"\nversion = 1\n'
        f'[[characters]]\nmodel = "{robot}"\nclips = ["{still.name}"]\ncount = 1\n'
        f'[[characters]]\nmodel = "{robot}"\nclips = ["{drift.name}"]\ncount = 2\n'
    )
    error = fails_cleanly(capsys, "render", str(scene), "--time", "1e39", *SIZE, "--out", out)
    assert error.startswith(f"player: error: {scene}: characters[1]: {beyond}"), error  # not [0]
    far = _moving_clip(tmp_path / "far.clip.json", [1e10, 0, 0], [1e10, 0, 0])  # the sibling check
    error = fails_cleanly(capsys, "render", str(far), "--time", "0", *SIZE, "--out", out)
    assert error.startswith(f"player: error: {far} on {robot}: at the times rendered"), error
    assert "stand 1e+10 from the origin" in error
    assert not list(tmp_path.glob("*.png"))


def test_times_too_far_outside_the_keys_name_where_the_character_comes_from(
    capsys: pytest.CaptureFixture, tmp_path: Path
) -> None:
    """ "times too far outside the keys" found while rendering named no file: framing 1e300 s of
    a cycling clip (2**53 or more cycles) on either path, or a GPU crowd update past its float32
    extrapolation (2e38 s of drift, within what the CPU path draws). Now the character's source
    comes first, the time still named."""
    robot = asset_path("models/robot.glb")
    cycling = tmp_path / "cycling.clip.json"
    keys = [{"time": 0, "value": [0, 0, 0]}, {"time": 1, "value": [1, 0, 0]}]
    channel = {"target": "root", "path": "translation", "keys": keys, "post": "cycle"}
    cycling.write_text(json.dumps({"format": "player.clip", "version": 1, "channels": [channel]}))
    out = str(tmp_path / "out.png")
    for path in ([], ["--gpu-animation"]):
        error = fails_cleanly(capsys, "render", str(cycling), "--time", "1e300", *SIZE, *path, "--out", out)
        assert error == (
            f"player: error: {cycling} on {robot}: at the times rendered (from 1e+300 to 1e+300 s): "
            "times too far outside the keys: a time lies 2**53 or more cycles outside the keys, more "
            "than float64 counts (the times reach 1e+300 s)\n"
        ), error
    still = _moving_clip(tmp_path / "still.clip.json", [0, 0, 0], [0, 0, 0])
    drift = _moving_clip(tmp_path / "drift.clip.json", [0, 0, 0], [1, 0, 0])
    scene = tmp_path / "two.scene.toml"
    scene.write_text(
        'format = "player.scene"\nversion = 1\n'
        f'[[characters]]\nmodel = "{robot}"\nclips = ["{still.name}"]\ncount = 1\n'
        f'[[characters]]\nmodel = "{robot}"\nclips = ["{drift.name}"]\ncount = 1\n'
    )
    # The GPU update refuses 2e38 s of drift (the CPU path would draw it, were it framed).
    from player.rendering.context import headless_context
    from player.rendering.gpu_animation import GpuStageAnimator
    from player.rendering.renderer import Renderer

    ctx = headless_context()
    renderer = Renderer(ctx, (16, 16), 0)
    animator = GpuStageAnimator(renderer, stage_from_file(str(scene)))
    try:
        with pytest.raises(TimeRangeError) as caught:
            animator.batches(2e38)
        assert str(caught.value).startswith(
            f"{scene}: characters[1]: times too far outside the keys for the GPU path: its float32 "
            "extrapolation holds from -inf to 1.70141e+38 s"
        ), caught.value  # characters[1] drifts; [0] stands still
        assert caught.value.time == 2e38
    finally:
        animator.release()
        renderer.release()
        ctx.release()
    # Framed together with the one standing at the origin, the drifting one (within float32
    # itself) puts the camera beyond it (a frame of ground only, an overflow warning, exit 0).
    for path in ([], ["--gpu-animation"]):
        error = fails_cleanly(capsys, "render", str(scene), "--time", "3e38", *SIZE, *path, "--out", out)
        assert error == (
            f"player: error: {scene}: characters[0], {scene}: characters[1]: the characters framed "
            "together span 3e+38: the camera that frames them, and the ground under them, lie beyond the "
            "±3.4e38 that float32 drawing holds (a time far past their clips' extrapolation)\n"
        ), error
    assert not list(tmp_path.glob("*.png"))
    assert main(["render", str(scene), "--time", "1e30", *SIZE, "--out", out]) == 0  # within float32
    stage = stage_from_file(str(cycling))
    with pytest.raises(TimeRangeError) as caught:  # the API: Stage.batches says so too
        stage.batches(1e300)
    assert (caught.value.source, caught.value.time) == (f"{cycling} on {robot}", 1e300)
    assert str(caught.value).startswith(f"{cycling} on {robot}: times too far outside the keys")


def test_model_clips_repeat_by_default_and_hold_with_loop_clip(
    capsys: pytest.CaptureFixture, tmp_path: Path
) -> None:
    """glTF clips hold their end poses; the player repeats them (as the window does)."""
    frames = {}
    for loop, times in {
        "default": (0.5, BOX_DURATION + 0.5),
        "clip": (BOX_DURATION + 0.5, BOX_DURATION + 1.0),
    }.items():
        for t in times:
            out = tmp_path / f"{loop}_{t:.2f}.png"
            extra = [] if loop == "default" else ["--loop", loop]
            assert (
                main(["render", str(BOX_ANIMATED), "--time", str(t), *SIZE, *extra, "--out", str(out)]) == 0
            )
            frames[loop, t] = pixels(out)
    capsys.readouterr()
    a, b = frames["default", 0.5], frames["default", BOX_DURATION + 0.5]
    assert np.abs(a.astype(int) - b).max() <= 1  # one cycle later, the same picture
    assert np.array_equal(frames["clip", BOX_DURATION + 0.5], frames["clip", BOX_DURATION + 1.0])  # held
    assert not np.array_equal(a, frames["clip", BOX_DURATION + 0.5])
    assert stage_from_file(BOX_ANIMATED).loop == "repeat"
    assert stage_from_file(None).loop == "clip"  # the robots' authored cycle_offset walk
    assert crowd_stage(FOX, [], 2).loop == "repeat"
    assert crowd_stage(None, [], 2).loop == "clip"
    still = SAMPLES / "gltf" / "Box" / "glTF-Binary" / "Box.glb"  # no animation: play and view agree
    assert stage_from_file(still).loop == crowd_stage(still, [], 1, clips_in_turn=True).loop == "repeat"
    with pytest.raises(InvalidArgumentError):
        stage_from_file(BVH, loop="sideways")


def test_a_scene_ground_stays_at_the_origin(tmp_path: Path) -> None:
    """The default scene's walkers leave; its ground stays under the camera's view (scene-format.md)."""
    stage = stage_from_file(None)
    for t in (0.0, 100.0):
        _, (center, half, height) = frame_view(stage, np.array([t]), 16 / 9)
        assert np.array_equal(center, [0.0, 0.0]) and half == 20.0 and height == 0.0
    late = next(render_images(stage, np.array([100.0]), (64, 36), 0))
    background = np.round(255 * (np.array([0.12, 0.14, 0.19]) + 0.0))  # sRGB written as is
    assert np.abs(late[-1].astype(float) - background).max(axis=1).min() > 10  # the bottom row is ground
    model = stage_from_file(BVH)  # no scene ground: it follows what is framed
    low, high = model.bounds(np.array([0.0]))
    _, (center, _, height) = frame_view(model, np.array([0.0]), 1.0)
    np.testing.assert_allclose(center, ((np.minimum(low, [low[0], 0.0, low[2]]) + high) / 2.0)[[0, 2]])
    assert height == min(low[1], 0.0)


def test_a_model_hanging_below_the_origin_has_its_ground_under_it() -> None:
    """AnimatedTriangle turns about the origin: an opaque floor at y = 0 would cut it."""
    stage = stage_from_file(SAMPLES / "gltf" / "AnimatedTriangle" / "glTF" / "AnimatedTriangle.gltf")
    times = np.array([0.5])  # a quarter turn: the triangle reaches below y = 0
    low, _ = stage.bounds(times)
    assert low[1] < -0.1
    _, ground = frame_view(stage, times, 1.0)
    assert low[1] - 0.05 < ground[2] < low[1]  # just under it (a margin for what sampling misses)
    with_ground = next(render_images(stage, times, (64, 64), 0)).astype(int)
    stage.environment = replace(stage.environment, ground_pattern=None)
    alone = next(render_images(stage, times, (64, 64), 0)).astype(int)
    background = np.round(255 * np.array(stage.environment.background))  # cleared to, as sRGB
    triangle = np.abs(alone - background).max(axis=2) > 8
    assert triangle.sum() > 50
    covered = np.abs(with_ground - alone).max(axis=2)[triangle] > 8  # the floor drawn over it
    assert covered.mean() < 0.02


def test_crowd_and_view_render_sequences(capsys: pytest.CaptureFixture, tmp_path: Path) -> None:
    gif = tmp_path / "crowd.gif"
    assert main(["crowd", "--headless", "--count", "4", "--frames", "0:3", *SIZE, "--out", str(gif)]) == 0
    with Image.open(gif) as image:
        assert image.n_frames == 3
    assert (
        main(
            ["view", str(FOX), "--headless", "--frames", "2", *SIZE, "--out", str(tmp_path / "v_{:02d}.png")]
        )
        == 0
    )
    assert sorted(p.name for p in tmp_path.glob("v_*.png")) == ["v_00.png", "v_01.png"]
    capsys.readouterr()
    error = fails_cleanly(
        capsys, "crowd", "--headless", "--time", "1", "--frames", "0:3", "--out", str(tmp_path / "c.gif")
    )
    assert "--time" in error and "--frames" in error
    assert "player view:" in fails_cleanly(capsys, "view", str(FOX), "--count", "0")
    assert "frames '0' select no frame" in fails_cleanly(capsys, "play", "--frames", "0")

    # Headless-only options for a window were ignored: a window played, nothing was written, exit 0.
    for arguments, given in (
        (["crowd", "--count", "4", "--frames", "5", "--out", str(tmp_path / "w.png")], "--out needs"),
        (["view", str(FOX), "--time", "3"], "--time needs"),
        (["crowd", "--count", "1", "--time", "0"], "--time needs"),  # 0.0 == False slipped through
        (["crowd", "--force", "--quiet"], "--force and --quiet need"),
        (["crowd", "--fps", "5", "--frames", "3"], "--fps needs"),  # ignored in a window
        (["view", str(FOX), "--fps", "5"], "--fps needs"),
    ):
        assert f"player {arguments[0]}: {given} --headless" in fails_cleanly(capsys, *arguments)
    assert not (tmp_path / "w.png").exists()


def test_outputs_are_checked_before_the_input_loads(capsys: pytest.CaptureFixture, tmp_path: Path) -> None:
    """An existing --out was found only after the input had loaded (render, crowd, view); now
    first, as fit, bake and plot do. A folder made for an output is gone again when the input fails."""
    taken = tmp_path / "taken.png"
    taken.write_bytes(b"x")
    missing = str(tmp_path / "missing.glb")
    for arguments in (
        ["render", missing, "--out", str(taken)],
        ["view", missing, "--headless", "--out", str(taken)],
        ["crowd", "--model", missing, "--headless", "--out", str(taken)],
    ):
        error = fails_cleanly(capsys, *arguments)
        assert error == f"player: error: {taken} exists; pass --force to overwrite\n", error
    error = fails_cleanly(
        capsys, "render", missing, "--frames", "0:3", "--out", str(tmp_path / "new" / "a.mp4")
    )
    assert "missing.glb" in error and not (tmp_path / "new").exists()


def test_frame_numbers_in_messages_are_the_command_lines(
    capsys: pytest.CaptureFixture, tmp_path: Path
) -> None:
    """A GIF's too-long run of identical frames named its frame counting from the run's start
    (frame 1 of --frames 100:103); and a pattern giving two frames one name (frames 1 and 10
    of {:0<2}) overwrote one with the other: refused before anything is rendered."""
    error = fails_cleanly(
        capsys,
        "render",
        "--loop",
        "once",
        "--fps",
        "0.002",
        "--frames",
        "100:103",
        *SIZE,
        "--out",
        str(tmp_path / "g.gif"),
    )
    assert "identical frames in a row (up to frame 101)" in error, error
    error = fails_cleanly(
        capsys, "render", "--frames", "1:12", *SIZE, "--out", str(tmp_path / "col" / "f_{:0<2}.png")
    )
    assert error == (
        f"player: error: {tmp_path / 'col' / 'f_10.png'}: the pattern gives frames 1 and 10 the same "
        "name; use a zero-padded field such as {:04d}\n"
    ), error
    assert not (tmp_path / "col").exists() and not (tmp_path / "g.gif").exists()


def test_frame_ranges() -> None:
    assert parse_frames("0:120") == range(0, 120)
    assert parse_frames("30") == range(0, 30)
    assert parse_frames(" 3 : 5 ") == range(3, 5)
    huge, endless = f"{2**53 + 1}", "9" * 5000  # int() refuses 5000 digits with a ValueError
    for text in (
        "10:5",
        "0",
        "0:0",
        "-5:3",
        "a:b",
        "1.5:3",
        "",
        "²",
        "0:²",
        "99999999999999999999",
        huge,
        "0:100000001",
        f"0:{endless}",
    ):
        with pytest.raises(InvalidArgumentError) as caught:
            parse_frames(text)
        assert caught.value.field == "frames"


def test_sizes_must_be_positive(capsys: pytest.CaptureFixture) -> None:
    assert "at least 1x1" in fails_cleanly(capsys, "render", "--size", "0x0")
    assert "1280x720" in fails_cleanly(capsys, "render", "--size", "wide")
    assert "1280x720" in fails_cleanly(capsys, "render", "--size", "²x90")  # before: a ValueError traceback
    assert "1280x720" in fails_cleanly(capsys, "render", "--size", "1x" + "9" * 5000)
    assert "whole frame numbers" in fails_cleanly(capsys, "render", "--frames", "²")


def test_errors_name_the_file_and_the_field(capsys: pytest.CaptureFixture, tmp_path: Path) -> None:
    error = fails_cleanly(capsys, "crowd", "--headless", "--clip", str(FOX), "--out", str(tmp_path / "c.png"))
    assert str(FOX) in error and "(21 in all)" in error and len(error) < 400
    scene = tmp_path / "node.scene.toml"
    scene.write_text(
        'format = "player.scene"\nversion = 1\n[[characters]]\n'
        f'mesh = "{SAMPLES / "gltf" / "Box" / "glTF-Binary" / "Box.glb"}"\nskeleton = "{BVH}"\n'
        'node = "NoSuchJoint"\ncount = 1\n'
    )
    with pytest.raises(SceneFormatError) as caught:
        stage_from_file(scene)
    assert caught.value.location == "characters[0].node" and "NoSuchJoint" in str(caught.value)
    assert str(scene) in fails_cleanly(capsys, "render", str(scene), "--out", str(tmp_path / "n.png"))


def test_sigterm_removes_the_half_written_output(tmp_path: Path) -> None:
    """Killed politely mid-render, the command says so, exits 143 and leaves no temporary file."""
    out = tmp_path / "long.gif"
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "player",
            "render",
            "--frames",
            "0:2000",
            "--size",
            "32x24",
            "--msaa",
            "0",
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while (
        not list(tmp_path.glob(".long.gif.*.tmp")) and process.poll() is None and time.monotonic() < deadline
    ):
        time.sleep(0.05)
    assert process.poll() is None, "the render ended before it could be interrupted"
    time.sleep(0.3)  # a few frames into the temporary file
    process.send_signal(signal.SIGTERM)
    _, error = process.communicate(timeout=60)
    assert process.returncode == EXIT_TERMINATED == 143
    assert error.strip().splitlines()[-1] == "player: terminated"
    assert list(tmp_path.iterdir()) == []


def test_stills_of_a_repeating_clip_share_one_view() -> None:
    """Framed on the instant, the camera followed the moving box: stills looked alike."""
    stage = stage_from_file(BOX_ANIMATED)
    cameras = [frame_view(stage, framed_times(stage, np.array([t])), 1.0)[0] for t in (0.5, 1.5, 2.5)]
    for camera in cameras[1:]:
        np.testing.assert_array_equal(camera.position, cameras[0].position)
        np.testing.assert_array_equal(camera.target, cameras[0].target)
    stills = [next(render_images(stage, np.array([t]), (48, 48), 0)) for t in (0.5, 1.5)]
    assert np.abs(stills[0].astype(int) - stills[1]).max() > 60  # the box visibly moved
    walkers = stage_from_file(None)  # clip mode: walkers leave, so a still frames its instant
    np.testing.assert_array_equal(framed_times(walkers, np.array([10.0])), [10.0])
    sequence = np.array([0.0, 1.0])  # sequences frame their own times
    np.testing.assert_array_equal(framed_times(stage, sequence), sequence)


@pytest.mark.parametrize("aspect", [16 / 9, 1.0, 0.5])
@pytest.mark.parametrize(
    "low, high",
    [
        ((-10.0, 0.0, -10.0), (10.0, 1.8, 10.0)),
        ((-0.3, 0.0, -0.2), (0.3, 1.8, 0.2)),
        ((0, 0, 0), (4.0, 0.1, 0.5)),
    ],
)
def test_framing_fits_the_box_tightly(aspect: float, low: tuple, high: tuple) -> None:
    """Every corner in the picture, and the box as large as the margin allows (a wide flat crowd
    framed by its bounding sphere filled about half the picture)."""
    from player.rendering.camera import FRAME_FILL, Camera

    camera = Camera.framing(np.array(low), np.array(high), 40.0, aspect)
    corners = np.array(
        [[x, y, z, 1.0] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])]
    )
    clip = corners @ camera.view_projection(aspect).T
    assert np.all(clip[:, 3] > 0)  # all in front of the eye, and between the near and far planes
    ndc = clip[:, :3] / clip[:, 3:]
    assert np.all(np.abs(ndc[:, 2]) <= 1.0)
    extent = np.abs(ndc[:, :2]).max(axis=0)
    assert extent.max() == pytest.approx(FRAME_FILL, abs=1e-9) and np.all(extent <= FRAME_FILL + 1e-9)


@pytest.mark.parametrize("target", [(6.0, 0.0, 0.0), (0.0, 5.0, -3.0), (30.0, 0.0, 30.0)])
def test_framing_around_a_given_target_keeps_the_whole_box(tmp_path: Path, target: tuple) -> None:
    """A scene camera with a target and no position: the eye was placed for the box's centre and
    then slid to look at the target, so 6 of 9 robots crowded into a corner or left the picture.
    It is now placed looking at the target, far enough back for the whole box."""
    from player.rendering.camera import FRAME_FILL, Camera

    low, high = np.array([-1.0, 0.0, -1.0]), np.array([13.0, 1.8, 13.0])
    camera = Camera.framing(low, high, 40.0, 1.5, target=np.array(target))
    np.testing.assert_allclose(camera.target, target, atol=1e-12)
    corners = np.array(
        [[x, y, z, 1.0] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])]
    )
    clip = corners @ camera.view_projection(1.5).T
    assert np.all(clip[:, 3] > 0)
    ndc = clip[:, :3] / clip[:, 3:]
    assert np.all(np.abs(ndc) <= [FRAME_FILL + 1e-9, FRAME_FILL + 1e-9, 1.0])
    assert np.abs(ndc[:, :2]).max() == pytest.approx(FRAME_FILL, abs=1e-9)  # as close as it can
    # Through a scene file: every robot of a 3 x 3 grid lands in the picture.
    scene = tmp_path / "grid.scene.toml"
    assets = Path(__file__).resolve().parents[1] / "assets"
    scene.write_text(
        'format = "player.scene"\nversion = 1\n'
        f'[[characters]]\nmodel = "{(assets / "models" / "robot.glb").as_posix()}"\n'
        f'clips = ["{(assets / "clips" / "robot_wave.clip.json").as_posix()}"]\n'
        'count = 9\nlayout = { kind = "grid", spacing = 6.0 }\n[camera]\ntarget = [6.0, 0.0, 0.0]\n'
    )
    from player.apps.render import framed_bounds, view_of_bounds
    from player.rendering.scene_stage import stage_from_file

    stage = stage_from_file(str(scene))
    low, high = framed_bounds(stage, np.array([0.5]))
    camera, _ = view_of_bounds(stage, low, high, 1.5)
    origins = np.concatenate([c.positions for c in stage.characters])
    points = np.concatenate([origins, np.ones((len(origins), 1))], axis=1) @ camera.view_projection(1.5).T
    assert len(origins) == 9 and np.all(np.abs(points[:, :2] / points[:, 3:]) < FRAME_FILL)


def test_a_bad_plot_channel_leaves_no_fitted_clip(capsys: pytest.CaptureFixture, tmp_path: Path) -> None:
    out, plot = tmp_path / "f.clip.json", tmp_path / "p.png"
    error = fails_cleanly(
        capsys, "fit", str(BVH), "--out", str(out), "--plot", str(plot), "--channel", "nope/x"
    )
    assert "no channel" in error and str(BVH) in error and not list(tmp_path.iterdir())  # which file
    assert ".png" in fails_cleanly(capsys, "plot", str(BVH), "--out", str(tmp_path / ".png"))


def test_fit_says_when_its_plot_shows_only_the_first_channels(
    capsys: pytest.CaptureFixture, tmp_path: Path
) -> None:
    """fit --plot of a clip of 24 channels drew the first 8 and said nothing (plot says so)."""
    walk = SAMPLES / "bvh" / "AV_8Walk_Meredith_HVHA_Rep1.bvh"
    out, plot = tmp_path / "f.clip.json", tmp_path / "p.png"
    assert (
        main(["fit", str(walk), "--tol", "5", "--angle-tol", "5", "--out", str(out), "--plot", str(plot)])
        == 0
    )
    said = capsys.readouterr().out.splitlines()[-1]
    assert said == f"plotted the first 8 of 24 channels in {plot}; pick one with --channel"
    assert main(["fit", str(BVH), "--out", str(out), "--plot", str(plot), "--force"]) == 0
    assert "plotted the first" not in capsys.readouterr().out  # five channels: all drawn


def test_saving_a_clip_to_a_folder_name_is_a_clean_error(tmp_path: Path) -> None:
    clip = next(iter(load_clips(BVH)[1].values()))
    for name in (".", str(tmp_path) + "/", ""):
        with pytest.raises(InvalidArgumentError, match="cannot write"):
            save_clip(clip, name)
    assert list(tmp_path.iterdir()) == []


def test_huge_times_are_one_line_naming_the_time(capsys: pytest.CaptureFixture, tmp_path: Path) -> None:
    error = fails_cleanly(
        capsys, "crowd", "--headless", "--time", "1.7e308", "--out", str(tmp_path / "c.png")
    )
    assert "1.7e+308" in error and "overflows" in error


def test_instance_rows_must_fit_float32_and_gpu_times_need_not() -> None:
    from player.rendering.context import headless_context
    from player.rendering.gpu_animation import GpuClip, GpuCrowd
    from player.rendering.gpu_mesh import instance_data

    matrices = np.tile(np.eye(4), (2, 1, 1))
    matrices[1, 0, 3] = 1e39  # fine in float64, inf in float32
    with pytest.raises(InvalidArgumentError, match="float32") as caught:
        instance_data(matrices, np.ones((2, 4)))
    assert caught.value.field == "matrices"
    model = load_model(BVH)
    ctx = headless_context()
    try:
        clip = next(iter(model.clips.values()))
        gpu_clip = GpuClip(ctx, clip, model.skeleton)
        crowd = GpuCrowd(gpu_clip, 2)
        times = np.array([0.0, 1e39])  # beyond float32, but uploaded as float64 and held by the clip
        crowd.update(times)
        cpu = PoseBinding(model.skeleton, clip.compile()).world_matrices(Sampler(clip, 2).sample(times))
        np.testing.assert_allclose(crowd.read_world(), cpu, atol=1e-4 * (1 + np.abs(cpu).max()))
        crowd.release()
        gpu_clip.release()
    finally:
        ctx.release()


def test_sigterm_handling_leaves_other_choices_alone(capsys: pytest.CaptureFixture) -> None:
    """An ignored SIGTERM stays ignored, and main() runs off the main thread too."""
    import threading

    previous = signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        assert main(["info", str(BVH)]) == 0
        assert signal.getsignal(signal.SIGTERM) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
    codes: list[int] = []
    worker = threading.Thread(target=lambda: codes.append(main(["info", str(BVH)])))
    worker.start()
    worker.join(timeout=60)
    assert codes == [0]
    capsys.readouterr()


def test_a_mesh_without_its_material_renders_with_one_warning_line(
    capsys: pytest.CaptureFixture, tmp_path: Path
) -> None:
    (tmp_path / "lone.obj").write_text("mtllib gone.mtl\nusemtl paint\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    scene = tmp_path / "lone.scene.toml"
    character = f'[[characters]]\nmesh = "lone.obj"\nskeleton = "{BVH}"\ncount = 2\n'
    # Two characters carry the same mesh: it is read once and its warning printed once.
    scene.write_text('format = "player.scene"\nversion = 1\n' + character + character)
    out = tmp_path / "lone.png"
    assert main(["render", str(scene), "--size", "48x27", "--out", str(out)]) == 0
    error = capsys.readouterr().err
    assert (
        error == f"player: warning: {tmp_path / 'lone.obj'}: drawn without gone.mtl (not found next to it)\n"
    )
    assert out.exists()


def test_motion_too_large_to_fit_names_the_file_and_channel(
    capsys: pytest.CaptureFixture, tmp_path: Path
) -> None:
    huge = tmp_path / "huge.bvh"
    rows = ["0 0 0 0 0 0", "1e160 0 0 10 0 0", "2e160 0 0 20 0 0", "1e160 0 0 20 0 0"]
    huge.write_text(
        "HIERARCHY\nROOT hip\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition Zrotation "
        "Xrotation Yrotation\n End Site\n {\n OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 4\nFrame Time: 0.1\n"
        + "\n".join(rows)
        + "\n"
    )
    out = tmp_path / "o.clip.json"
    error = fails_cleanly(capsys, "fit", str(huge), "--tol", "0.5", "--angle-tol", "0.5", "--out", str(out))
    assert f"{huge}: hip.translation: values beyond" in error and "cannot be fitted" in error
    assert not out.exists()


def test_view_plays_the_models_clips_in_turn() -> None:
    """Without --clip, one copy plays the first clip (as render and sample do) and N copies take
    the clips in turn, whatever the seed; before, each copy drew one at random."""
    for seed in (0, 1):
        one = crowd_stage(FOX, [], 1, seed=seed, clips_in_turn=True)
        assert [group.clip.name for group in one.characters[0].groups] == ["Survey"]
    many = crowd_stage(FOX, [], 6, seed=1, clips_in_turn=True).characters[0]
    names = list(load_model(FOX).clips)
    played = {}
    for group in many.groups:
        for member in group.members:
            played[int(member)] = group.clip.name
    assert [played[i] for i in range(6)] == [names[i % 3] for i in range(6)]


def test_every_output_is_checked_before_any_is_written(capsys: pytest.CaptureFixture, tmp_path: Path) -> None:
    """A --plot in a missing folder (or onto a FIFO) fails before the fitted clip is saved."""
    out = tmp_path / "fit.clip.json"
    error = fails_cleanly(
        capsys, "fit", str(BVH), "--out", str(out), "--plot", str(tmp_path / "nope" / "p.png")
    )
    assert f"the folder {tmp_path / 'nope'} does not exist" in error and not out.exists()
    fifo = tmp_path / "pipe.png"
    os.mkfifo(fifo)
    error = fails_cleanly(capsys, "fit", str(BVH), "--out", str(out), "--plot", str(fifo), "--force")
    assert "not a regular file" in error and not out.exists()
    error = fails_cleanly(
        capsys, "bake", str(BVH), "--fps", "30", "--out", str(tmp_path / "f" / "b.clip.json")
    )
    assert "does not exist" in error


def test_a_scene_clip_that_does_not_fit_its_model_names_the_scene_field(
    capsys: pytest.CaptureFixture, tmp_path: Path
) -> None:
    fox = SAMPLES / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"
    scene = tmp_path / "mixed.scene.toml"
    robot = asset_path("models/robot.glb")
    scene.write_text(
        f'format = "player.scene"\nversion = 1\n[[characters]]\nmodel = "{robot}"\nclips = ["{fox}"]\n'
    )
    error = fails_cleanly(capsys, "render", str(scene), "--out", str(tmp_path / "x.png"), *SIZE)
    assert f"{scene}: characters[0].clips: clip 'Survey' animates nodes the skeleton does not have" in error


def test_fitting_an_empty_clip_with_a_plot_fails_before_writing(
    capsys: pytest.CaptureFixture, tmp_path: Path
) -> None:
    empty = tmp_path / "empty.clip.json"
    empty.write_text('{"format": "player.clip", "version": 1, "channels": []}')
    out = tmp_path / "o.clip.json"
    error = fails_cleanly(capsys, "fit", str(empty), "--out", str(out), "--plot", str(tmp_path / "o.png"))
    assert "nothing to plot" in error and not out.exists()  # before: a traceback, and o.clip.json written


def test_a_clip_asked_of_a_model_without_clips_is_an_error(
    capsys: pytest.CaptureFixture, tmp_path: Path
) -> None:
    box = SAMPLES / "gltf" / "Box" / "glTF-Binary" / "Box.glb"
    error = fails_cleanly(
        capsys, "render", str(box), "--clip", "nope", "--out", str(tmp_path / "b.png"), *SIZE
    )
    assert "has no animation clips (asked for 'nope')" in error  # before: accepted, and ignored
    assert (
        main(["render", str(box), "--out", str(tmp_path / "b.png"), *SIZE]) == 0
    )  # without --clip: it stands


def test_a_fixed_camera_frames_the_same_whatever_the_range() -> None:
    """The default scene fixes its camera, but its far plane came from the characters' reach
    over the frames rendered (633 for 0..118 s, 355 for 60 s alone): frame 30 of a 60-frame run
    at 0.5 fps differed in 15 pixels from the same frame rendered alone. The far plane is now
    infinite for a fixed camera, so the projection no longer depends on the range."""
    stage = stage_from_file(None)
    views = [
        frame_view(stage, framed_times(stage, times), 16 / 9)[0] for times in (np.arange(60) / 0.5, [60.0])
    ]
    assert views[0].far == math.inf
    np.testing.assert_array_equal(views[0].projection(16 / 9), views[1].projection(16 / 9))
    np.testing.assert_array_equal(views[0].view(), views[1].view())


def test_the_infinite_far_projection_is_the_limit_of_finite_ones() -> None:
    infinite = perspective(50.0, 1.5, 0.1, math.inf)
    np.testing.assert_allclose(perspective(50.0, 1.5, 0.1, 1e12), infinite, rtol=0, atol=1e-10)
    point = infinite @ [3.0, 2.0, -1e6, 1.0]
    assert -1.0 < point[2] / point[3] < 1.0  # however far, in front of the far end of depth


def test_perspective_refuses_bad_arguments_by_field() -> None:
    """Its errors had no field, "60" raised a bare TypeError and True was taken as 1 degree."""
    for arguments, field in (
        ((0.0, 1.0, 0.1, 10.0), "fov_y_degrees"),
        (("60", 1.0, 0.1, 10.0), "fov_y_degrees"),
        ((True, 1.0, 0.1, 10.0), "fov_y_degrees"),
        ((60.0, [1.0, 2.0], 0.1, 10.0), "aspect"),
        ((60.0, 1.0, 0.0, 10.0), "near"),
        ((60.0, 1.0, 0.1, 0.05), "far"),
        ((60.0, 1.0, 0.1, math.nan), "far"),
    ):
        with pytest.raises(InvalidArgumentError) as caught:
            perspective(*arguments)
        assert caught.value.field == field, arguments
    assert perspective(np.float32(60.0), 1, 0.1, 10)[1, 1] == pytest.approx(3.0**0.5)


@pytest.mark.parametrize("command", ["bake", "fit"])
def test_a_clip_output_that_appears_while_the_command_works_is_kept(
    capsys: pytest.CaptureFixture, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, command: str
) -> None:
    """The existence check ran only before the work: a file created during a 7 s fit was
    overwritten without --force. The clip is now linked into place only if the name is free."""
    out = tmp_path / "r.clip.json"
    real_save = save_clip

    def late_save(clip, path, **options):  # the user's file appears as the work finishes
        out.write_text('{"precious": true}')
        real_save(clip, path, **options)

    monkeypatch.setattr("player.apps.cli.save_clip", late_save)
    extra = ["--fps", "5"] if command == "bake" else []
    error = fails_cleanly(capsys, command, str(BVH), *extra, "--out", str(out))
    assert f"{out} exists; pass --force to overwrite" in error
    assert out.read_text() == '{"precious": true}' and [p.name for p in tmp_path.iterdir()] == [out.name]
    assert main([command, str(BVH), *extra, "--out", str(out), "--force"]) == 0  # forced: replaced
    assert out.read_text().startswith('{"format": "player.clip"')


def test_bake_errors_name_the_file(capsys: pytest.CaptureFixture, tmp_path: Path) -> None:
    error = fails_cleanly(capsys, "bake", str(BVH), "--fps", "1e9", "--out", str(tmp_path / "x.clip.json"))
    assert error.startswith(f"player: error: {BVH}: ") and "at 1e+09 fps makes more than" in error


def test_a_camera_without_a_far_plane_zooms_out_only_so_far() -> None:
    """With an infinite far plane the zoom had no limit: far enough out the matrices overflow."""
    camera = Camera.looking([0.0, 2.0, 10.0], [0.0, 0.0, 0.0])
    camera.near, camera.far = 0.01, math.inf
    for _ in range(10_000):
        camera.zoom(1.25)
    assert camera.distance == pytest.approx(0.01 * 1e7)
    assert np.isfinite(camera.view_projection(1.5)).all()


def test_a_plot_that_appears_while_fit_works_is_kept(
    capsys: pytest.CaptureFixture, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """--plot's PNG replaced a file created during the fit, without --force."""
    out, plot = tmp_path / "r.clip.json", tmp_path / "fit.png"
    from player.animation import fitting

    real_fit = fitting.fit_clip

    def late_fit(*arguments, **options):
        plot.write_bytes(b"mine")
        return real_fit(*arguments, **options)

    monkeypatch.setattr(fitting, "fit_clip", late_fit)
    error = fails_cleanly(capsys, "fit", str(BVH), "--out", str(out), "--plot", str(plot))
    assert f"{plot} exists; pass --force" in error and plot.read_bytes() == b"mine"


def test_a_ctrl_c_that_numba_swallowed_stops_fit_before_it_writes(
    capsys: pytest.CaptureFixture, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Only render looked for a Ctrl-C that llvmlite's callbacks had swallowed: fit wrote its
    output and exited 0."""
    from player import interrupts

    monkeypatch.setattr(interrupts._Pending, "interrupted", True)
    out = tmp_path / "r.clip.json"
    assert main(["fit", str(BVH), "--out", str(out)]) == 130
    assert not out.exists() and "interrupted" in capsys.readouterr().err
    assert not interrupts.pending()  # reported, then forgotten


def test_negative_times_in_scientific_notation_are_values(capsys: pytest.CaptureFixture) -> None:
    """--at -1e-3 was read as an unknown option ('expected at least one argument')."""
    assert main(["sample", str(asset_path("clips/wave.clip.json")), "--at", "-1e-3", "0.5", "-2e-1"]) == 0
    assert json.loads(capsys.readouterr().out)["times"] == [-0.001, 0.5, -0.2]


@pytest.mark.parametrize("target", ["folder", "/dev/null"])
def test_a_folder_or_device_given_as_input_is_named_so(
    capsys: pytest.CaptureFixture, tmp_path: Path, target: str
) -> None:
    """It said "unsupported file type '(none)'"."""
    path = tmp_path if target == "folder" else Path(target)
    error = fails_cleanly(capsys, "info", str(path))
    assert ("is a directory, not a file" if target == "folder" else "not a regular file") in error


def test_a_full_standard_output_is_one_line() -> None:
    """`player info ... > /dev/full` ended in a traceback (OSError: No space left on device)."""
    with open("/dev/full", "w") as full:
        result = subprocess.run(
            [sys.executable, "-m", "player", "info", str(BVH)],
            stdout=full, stderr=subprocess.PIPE, text=True, timeout=120, check=False,
        )  # fmt: skip
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "player: error: cannot write the output: No space left on device"
    ]


def test_zooming_out_a_fixed_camera_with_a_tiny_near_moves_out() -> None:
    """With near = 1e-6 the cap (1e7 near distances, 10) sat below the framed distance (10.48):
    one notch out jumped the camera in to 10 and no further out."""
    stage = stage_from_file(None)
    camera, _ = frame_view(stage, framed_times(stage, np.linspace(0.0, 3.0, 5)), 16 / 9)
    camera.near = 1e-6
    start = camera.distance
    camera.zoom(1 / 0.9)
    assert camera.distance == pytest.approx(start / 0.9)
    for _ in range(1000):
        camera.zoom(1.25)
    assert camera.distance == pytest.approx(start * 1e4) and np.isfinite(camera.view_projection(1.5)).all()


def test_what_an_interrupt_breaks_off_is_not_printed(monkeypatch: pytest.MonkeyPatch) -> None:
    """After a Ctrl-C, llvmlite's half-built objects failing in __del__ printed a traceback after
    the one line; other unraisable errors still reach the previous hook."""
    from player import interrupts

    seen = []
    hook = interrupts._unraisable(seen.append)
    error = type("Info", (), {"exc_value": AttributeError("_as_parameter_")})()
    hook(error)
    assert seen == [error]
    monkeypatch.setattr(interrupts._Pending, "interrupted", True)
    hook(error)
    assert seen == [error]


def test_a_signal_kept_before_a_failure_is_what_is_reported_and_then_forgotten(
    capsys: pytest.CaptureFixture, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A SIGTERM kept while ffmpeg started, then that start failed: the command said "error"
    (exit 2) and kept the signal, so the next command in the process, with no signal at all,
    printed "player: terminated" and returned 143."""
    from player import interrupts
    from player.rendering import output

    def failing_start(self: output.Mp4Sink, width: int, height: int) -> None:
        interrupts.on_sigterm(signal.SIGTERM, sys._getframe())  # inside the held start: kept
        raise InvalidArgumentError("ffmpeg could not start", field="out")

    monkeypatch.setattr(output.Mp4Sink, "_start", failing_start)
    out = tmp_path / "a.mp4"
    assert (
        main(["render", str(BVH), "--frames", "0:2", "--size", "32x24", "--quiet", "--out", str(out)]) == 143
    )
    assert capsys.readouterr().err.strip() == "player: terminated" and not out.exists()
    assert not interrupts.pending()
    assert main(["info", str(BVH)]) == 0


@pytest.mark.parametrize(
    ("handler", "raised"),
    [("_on_sigint", KeyboardInterrupt), ("on_sigterm", "Terminated")],
)
def test_a_held_step_runs_whole_and_then_the_signal_is_raised(
    monkeypatch: pytest.MonkeyPatch, handler: str, raised: type[BaseException] | str
) -> None:
    """What the handlers do when a signal comes inside ``held`` (starting ffmpeg): the step
    finishes, then the signal is raised; outside a step, or a second time, it is raised at once."""
    from player import interrupts

    raised = getattr(interrupts, raised) if isinstance(raised, str) else raised
    for name in ("interrupted", "terminated", "holding"):
        monkeypatch.setattr(interrupts._Pending, name, getattr(interrupts._Pending, name))
    handle = getattr(interrupts, handler)
    steps = []
    with interrupts.handling():  # the command's handlers, which report what is raised
        with pytest.raises(raised), interrupts.held():
            with interrupts.held():  # nested: only the outer step's end raises
                handle(0, sys._getframe())
                steps.append("inner done")
            steps.append("outer done")
        assert steps == ["inner done", "outer done"] and interrupts._Pending.holding == 0
        interrupts.clear()
        with pytest.raises(raised):
            handle(0, sys._getframe())
        interrupts.clear()
        with pytest.raises(raised), interrupts.held():
            handle(0, sys._getframe())
            handle(0, sys._getframe())  # a second one: at once
            steps.append("not reached")
        assert "not reached" not in steps
        interrupts.clear()
        with pytest.raises(ZeroDivisionError), interrupts.held():  # the step's own failure goes on
            handle(0, sys._getframe())
            _ = 1 / 0
        assert interrupts.pending()  # for the command to report
        interrupts.clear()
    # Without them (the library used directly) a step reports the Ctrl-C it kept and forgets it.
    with pytest.raises(KeyboardInterrupt) as caught, interrupts.held():
        interrupts._on_sigint(0, sys._getframe())
        _ = 1 / 0
    assert isinstance(caught.value.__context__, ZeroDivisionError) and not interrupts.pending()


@pytest.mark.parametrize("name", ["BoxAnimated", "AnimatedTriangle"])
def test_framing_keeps_a_repeating_motion_in_the_picture(name: str) -> None:
    """Framing looked at 5 times only: BoxAnimated's box left the top of a still (NDC y 1.035),
    AnimatedTriangle's corner went below the picture (its framing saw 108° of the turn)."""
    stage = stage_from_file(next((SAMPLES / "gltf" / name / "glTF").glob("*.gltf")))
    camera, (_, _, ground_height) = frame_view(stage, framed_times(stage, np.array([1.483])), 16 / 9)
    view_projection = camera.view_projection(16 / 9)
    for t in np.linspace(0.0, stage.duration, 200):
        low, high = stage.bounds(np.array([t]))
        corners = np.array(
            [[x, y, z, 1.0] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])]
        )
        clip = corners @ view_projection.T
        assert np.abs(clip[:, :2] / clip[:, 3:]).max() <= 1.0, t  # every corner in the picture
        assert ground_height <= low[1] + 1e-9, t  # nothing below the floor


def test_zooming_in_from_beyond_the_limit_moves_in_one_notch() -> None:
    """A scene's far = 15 puts the zoom limit (7.5) inside the framed distance (10.48): one notch
    in jumped to 7.5 instead of moving by its factor."""
    camera = Camera.looking([0.0, 2.0, 10.0], [0.0, 0.0, 0.0])
    camera.near, camera.far = 0.01, 15.0
    start = camera.distance
    camera.zoom(1 / 0.9)
    assert camera.distance == start  # out: held where it is
    camera.zoom(0.9)
    assert camera.distance == pytest.approx(start * 0.9)


@pytest.mark.parametrize(
    ("clips", "where", "reason"),
    [
        (
            'clips = ["model:Nope"]',
            "characters[0].clips[0]",
            "no clip named 'Nope' (clips: Survey, Walk, Run)",
        ),
        ("", "characters[0].clips", "has no animation clips"),
    ],
)
def test_scene_clips_that_are_not_there_are_located(
    tmp_path: Path, clips: str, where: str, reason: str
) -> None:
    """An unknown model:NAME or a clip-less model named the model file only, not the scene."""
    model = SAMPLES / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb" if clips else asset_path("models/robot.glb")
    scene = tmp_path / "s.scene.toml"
    scene.write_text(f'format = "player.scene"\nversion = 1\n[[characters]]\nmodel = "{model}"\n{clips}\n')
    with pytest.raises(SceneFormatError) as caught:
        stage_from_file(scene)
    assert caught.value.location == where and reason in str(caught.value)


def test_zooming_in_from_nearer_than_the_closest_does_not_move_out() -> None:
    """A scene with near = 2 and the camera 3 away: one notch in pushed it out to 4 (2 · near)."""
    camera = Camera.looking([0.0, 1.0, 3.0], [0.0, 1.0, 0.0])
    camera.near, camera.far = 2.0, 100.0
    camera.zoom(0.9)
    assert camera.distance == pytest.approx(3.0)


def test_characters_too_far_out_for_float32_to_draw_are_refused(
    capsys: pytest.CaptureFixture, tmp_path: Path
) -> None:
    """A robot moved 1e10 from the origin (far inside float32's range) drew as background only,
    exit 0: float32 resolves 1024-unit steps there. Refused now; at 1e6 (steps of 1/16) it draws."""
    import json

    for offset, refused in ((1e10, True), (1e6, False)):
        keys = [{"time": t, "value": [offset, 0.0, 0.0]} for t in (0, 1)]
        clip = {
            "format": "player.clip",
            "version": 1,
            "channels": [{"target": "root", "path": "translation", "keys": keys}],
        }
        path = tmp_path / f"far{offset:g}.clip.json"
        path.write_text(json.dumps(clip))
        arguments = [
            "render",
            str(path),
            "--size",
            "32x24",
            "--quiet",
            "--out",
            str(tmp_path / f"{offset:g}.png"),
        ]
        if refused:
            error = fails_cleanly(capsys, *arguments)
            assert "stand 1e+10 from the origin, where float32 drawing resolves steps of 1024" in error
        else:
            assert main(arguments) == 0 and (tmp_path / f"{offset:g}.png").exists()


def test_characters_beyond_float32_from_the_start_are_not_blamed_on_the_time(
    capsys: pytest.CaptureFixture, tmp_path: Path
) -> None:
    """A BVH whose OFFSET of 1e39 puts a joint beyond float32 (within float64) at every time: the
    refusal had said "a time far past their clips' extrapolation" at t = 0, inside the clip."""
    bvh = tmp_path / "far.bvh"
    bvh.write_text(
        "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "  JOINT Far\n  {\n    OFFSET 1e39 0 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "    End Site\n    {\n      OFFSET 0 1 0\n    }\n  }\n}\n"
        "MOTION\nFrames: 2\nFrame Time: 0.5\n0 0 0 0 0 0\n0 10 0 0 0 0\n"
    )
    out = str(tmp_path / "far.png")
    error = fails_cleanly(capsys, "render", str(bvh), "--time", "0.25", *SIZE, "--out", out)
    assert "beyond the ±3.4e38 that float32 drawing holds" in error, error
    assert "already at t = 0: their spots, keys or offsets are that large" in error, error
    assert "far past" not in error, error
