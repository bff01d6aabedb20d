"""``player render`` and ``player crowd --headless``: real frames to PNG, MP4 and GIF files."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
from PIL import Image

SAMPLES = Path(__file__).resolve().parents[1].parent / "shared" / "samples"
FOX = SAMPLES / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"
BVH = SAMPLES / "bvh" / "sinusoidal.bvh"


def _player(*arguments: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "player", *arguments], capture_output=True, text=True, timeout=300, check=False
    )


def _pixels(path: Path) -> np.ndarray:
    with Image.open(path) as image:
        return np.asarray(image.convert("RGB"))


def test_png_sequence_is_deterministic_and_moves(tmp_path: Path) -> None:
    for run in ("a", "b"):
        result = _player("render", str(BVH), "--size", "96x64", "--fps", "10", "--frames", "3:6",
                         "--out", str(tmp_path / run / "frame_{:04d}.png"))  # fmt: skip
        assert result.returncode == 0, result.stderr
    names = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert names == ["frame_0003.png", "frame_0004.png", "frame_0005.png"]
    for name in names:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    frames = [_pixels(tmp_path / "a" / name) for name in names]
    assert frames[0].shape == (64, 96, 3)
    assert not np.array_equal(frames[0], frames[2])  # the skeleton moves between frames


def test_still_video_and_gif(tmp_path: Path) -> None:
    import imageio_ffmpeg

    still = tmp_path / "still.png"
    assert (
        _player(
            "render", str(FOX), "--clip", "Walk", "--time", "0.3", "--size", "80x60", "--out", str(still)
        ).returncode
        == 0
    )
    assert _pixels(still).shape == (60, 80, 3)
    video = tmp_path / "clip.mp4"
    result = _player("render", str(BVH), "--frames", "0:8", "--size", "64x48", "--out", str(video))
    assert result.returncode == 0, result.stderr
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(video))
    assert frames == 8 and abs(seconds - 8 / 30) < 0.05
    gif = tmp_path / "clip.gif"
    assert (
        _player("render", str(BVH), "--frames", "0:4", "--size", "64x48", "--out", str(gif)).returncode == 0
    )
    with Image.open(gif) as animation:
        assert animation.n_frames >= 2
    # A model that does not move: its 5 frames are one GIF frame, and the command says so.
    box = FOX.parents[2] / "Box" / "glTF" / "Box.gltf"
    still_gif = tmp_path / "box.gif"
    result = _player(
        "render", str(box), "--frames", "0:5", "--size", "32x24", "--quiet", "--out", str(still_gif)
    )
    assert result.returncode == 0, result.stderr
    assert (
        result.stdout
        == f"wrote 5 frames -> {still_gif} (as 1 GIF frame: identical frames in a row are one)\n"
    )
    with Image.open(still_gif) as animation:
        assert animation.n_frames == 1


def test_existing_output_needs_force(tmp_path: Path) -> None:
    out = tmp_path / "still.png"
    out.write_bytes(b"keep me")
    refused = _player("render", str(BVH), "--size", "32x32", "--out", str(out))
    assert refused.returncode == 2 and "--force" in refused.stderr
    assert out.read_bytes() == b"keep me"
    assert _player("render", str(BVH), "--size", "32x32", "--out", str(out), "--force").returncode == 0
    assert _pixels(out).shape == (32, 32, 3)


def test_crowd_headless(tmp_path: Path) -> None:
    out = tmp_path / "crowd.png"
    result = _player(
        "crowd", "--model", str(FOX), "--count", "12", "--headless", "--size", "120x80", "--out", str(out)
    )
    assert result.returncode == 0, result.stderr
    image = _pixels(out).astype(int)
    orange = (image[..., 0] > 150) & (image[..., 1] < 130) & (image[..., 2] < 90)
    assert orange.sum() > 30  # foxes on the ground


def test_bad_render_arguments(tmp_path: Path) -> None:
    for arguments in (
        ["render", str(BVH), "--size", "big", "--out", str(tmp_path / "x.png")],
        ["render", str(BVH), "--frames", "5:2", "--out", str(tmp_path / "x_{}.png")],
        ["render", str(BVH), "--frames", "0:3", "--out", str(tmp_path / "x.png")],
        ["render", str(BVH), "--out", str(tmp_path / "x.bmp")],
        ["render", str(tmp_path / "missing.glb"), "--out", str(tmp_path / "x.png")],
        ["crowd", "--count", "0", "--headless", "--out", str(tmp_path / "x.png")],
        ["crowd", "--headless"],
    ):
        result = _player(*arguments)
        assert result.returncode == 2, arguments
        assert len(result.stderr.strip().splitlines()) == 1 and "Traceback" not in result.stderr, (
            result.stderr
        )


def test_view_skinned_model_headless(tmp_path: Path) -> None:
    still, video = tmp_path / "fox.png", tmp_path / "fox.mp4"
    result = _player("view", str(FOX), "--clip", "Run", "--count", "4", "--headless", "--time", "0.4",
                     "--size", "96x64", "--out", str(still))  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert _pixels(still).shape == (64, 96, 3)
    result = _player(
        "view", str(FOX), "--headless", "--frames", "0:6", "--size", "64x48", "--out", str(video), "--quiet"
    )
    assert result.returncode == 0, result.stderr
    import imageio_ffmpeg

    assert imageio_ffmpeg.count_frames_and_secs(str(video))[0] == 6
    refused = _player("view", str(FOX), "--clip", "Dance", "--headless", "--out", str(tmp_path / "x.png"))
    assert refused.returncode == 2 and "Survey, Walk, Run" in refused.stderr


def test_crowd_gpu_animation_matches_the_cpu_frame(tmp_path: Path) -> None:
    frames = {}
    for name, extra in (("cpu", []), ("gpu", ["--gpu-animation"])):
        out = tmp_path / f"{name}.png"
        result = _player("crowd", "--count", "6", "--headless", "--size", "96x64", "--msaa", "0",
                         "--out", str(out), *extra)  # fmt: skip
        assert result.returncode == 0, result.stderr
        frames[name] = _pixels(out).astype(int)
    assert np.abs(frames["cpu"] - frames["gpu"]).mean() < 1.0  # (windows: tests/test_window.py)
