"""Long runs: hundreds of headless frames keep memory and GL objects flat; the same command twice
gives the same bytes. (``bench/soak.py`` is the full-size version: 5 000 frames of 500 characters.)
"""

from __future__ import annotations

import contextlib
import ctypes
import gc
import hashlib
import itertools
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import moderngl
import numpy as np
import pytest

from player.apps.render import render_images
from player.rendering.context import headless_context
from player.rendering.renderer import gl_object_counts
from player.rendering.scene_stage import crowd_stage
from player.rendering.stage import Stage
from player.resources import asset_path

SAMPLES = Path(__file__).resolve().parents[1].parent / "shared" / "samples"
WALK = SAMPLES / "bvh" / "AV_8Walk_Meredith_HVHA_Rep1.bvh"
BVH = SAMPLES / "bvh" / "sinusoidal.bvh"
EVERY = 25
#: RSS may grow this much over the second half of a run (allocator noise; a leaked frame of
#: 160x120 pixels each frame would add 11 MiB over 200 frames).
RSS_SLACK_MIB = 3.0
REPEAT_FRAMES = 3


@pytest.fixture(scope="module")
def ctx() -> Iterator[moderngl.Context]:
    context = headless_context()
    yield context
    context.release()


def resident_mib() -> float:
    """This process's resident memory (Linux), after a collection and handing free heap memory
    back (glibc's ``malloc_trim``), so freed frames the heap still holds do not count."""
    gc.collect()
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    with open("/proc/self/statm", encoding="ascii") as statm:
        return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def digest(image: np.ndarray) -> str:
    return hashlib.sha256(image.tobytes()).hexdigest()


def long_run(ctx, stage: Stage, frames: int, size: tuple[int, int], gpu: bool) -> None:
    """Render ``frames`` frames and check memory, GL objects, GL errors and repeatability."""
    assert ctx.error == "GL_NO_ERROR"
    before = gl_object_counts(ctx)
    times = np.arange(frames) / 30.0
    rss: list[float] = []
    objects: list[dict[str, int]] = []
    first: list[str] = []
    for index, image in enumerate(render_images(stage, times, size, 4, ctx=ctx, gpu_animation=gpu)):
        if index < REPEAT_FRAMES:
            first.append(digest(image))
        if index % EVERY == 0 or index == frames - 1:
            rss.append(resident_mib())
            objects.append(gl_object_counts(ctx))
    assert ctx.error == "GL_NO_ERROR"
    assert objects[0] != before  # the first frame uploaded the meshes
    assert all(counts == objects[0] for counts in objects)  # and nothing was made after it
    assert gl_object_counts(ctx) == before  # everything released once the images ended
    middle = len(rss) // 2
    assert rss[-1] - rss[middle] < RSS_SLACK_MIB, f"RSS grew over the second half: {np.round(rss, 1)}"
    again = render_images(stage, times, size, 4, ctx=ctx, gpu_animation=gpu)  # the same times frame alike
    assert [digest(image) for image in itertools.islice(again, REPEAT_FRAMES)] == first
    again.close()
    assert gl_object_counts(ctx) == before and ctx.error == "GL_NO_ERROR"


def test_a_long_cpu_render_keeps_memory_and_gl_objects_flat(ctx) -> None:
    long_run(ctx, crowd_stage(WALK, [], 20), 400, (160, 120), gpu=False)  # motion capture, bones


def test_a_long_gpu_animated_render_keeps_memory_and_gl_objects_flat(ctx) -> None:
    robots = crowd_stage(None, [str(asset_path("clips/robot_walk.clip.json"))], 4, seed=5)
    long_run(ctx, robots, 300, (96, 64), gpu=True)  # compute passes write the rows every frame


COMMANDS = {
    "default-scene-png-sequence": (
        ["render", "--frames", "0:3", "--size", "96x64", "--out", "f_{:02d}.png"],
        ["f_00.png", "f_01.png", "f_02.png"],
    ),
    "gpu-crowd-still": (
        ["crowd", "--count", "6", "--headless", "--gpu-animation", "--size", "96x64", "--out", "c.png"],
        ["c.png"],
    ),
    "mp4": (["render", str(BVH), "--frames", "0:6", "--size", "64x48", "--out", "clip.mp4"], ["clip.mp4"]),
    "gif": (["render", str(BVH), "--frames", "0:4", "--size", "64x48", "--out", "clip.gif"], ["clip.gif"]),
}


@pytest.mark.parametrize("command", COMMANDS)
def test_the_same_command_twice_gives_identical_files(tmp_path: Path, command: str) -> None:
    arguments, outputs = COMMANDS[command]
    runs = [tmp_path / "a", tmp_path / "b"]
    processes = []
    for folder in runs:  # both at once, each in its own process
        folder.mkdir()
        processes.append(
            subprocess.Popen(
                [sys.executable, "-m", "player", *arguments[:-1], str(folder / arguments[-1]), "--quiet"],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
        )
    for process in processes:
        _, errors = process.communicate(timeout=300)
        assert process.returncode == 0, errors
    for name in outputs:
        a, b = ((folder / name).read_bytes() for folder in runs)
        assert len(a) > 100 and a == b, name
    assert sorted(p.name for p in runs[0].iterdir()) == sorted(outputs)  # no temporary file left
