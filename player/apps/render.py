"""Headless frames: a stage rendered through EGL at chosen times, to PNG, MP4 or GIF.

``render_images`` is the whole pipeline without files (tests use it); ``run_render`` is the
``player render`` command. The same command gives the same frames: times are frame numbers
over the fps, instances come from seeded draws, and the renderer is deterministic.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np

from player.errors import InvalidArgumentError
from player.rendering.camera import Camera
from player.rendering.renderer import Renderer
from player.rendering.stage import Stage

if TYPE_CHECKING:
    import moderngl

#: How many times across a sequence are sampled to frame the camera and size the ground.
FRAMING_SAMPLES = 5


def parse_size(text: str) -> tuple[int, int]:
    """``WIDTHxHEIGHT`` as two positive integers."""
    width, sep, height = text.lower().partition("x")
    if not sep or not width.isdigit() or not height.isdigit() or int(width) < 1 or int(height) < 1:
        raise InvalidArgumentError(f"size must look like 1280x720, got {text!r}", field="size")
    return int(width), int(height)


def parse_frames(text: str) -> range:
    """``A:B`` frame numbers A (included) to B (excluded), 0 <= A < B."""
    start, sep, stop = text.partition(":")
    if not sep or not start.strip().isdigit() or not stop.strip().isdigit() or int(start) >= int(stop):
        raise InvalidArgumentError(
            f"frames must look like 0:120 (start < stop), got {text!r}", field="frames"
        )
    return range(int(start), int(stop))


def framing_times(times: np.ndarray) -> np.ndarray:
    """A few times spread over the rendered ones, so moving characters stay in view."""
    return np.unique(np.quantile(times, np.linspace(0.0, 1.0, FRAMING_SAMPLES)))


def frame_view(stage: Stage, times: np.ndarray, aspect: float) -> tuple[Camera, tuple[np.ndarray, float]]:
    """The camera (the stage's own, or framed on its bounds) and the ground (centre, half size)."""
    low, high = stage.bounds(framing_times(times))
    low = np.minimum(low, [low[0], 0.0, low[2]])  # the ground is part of the picture
    center = (low + high) / 2.0
    extent = float(np.max(high - low))
    if stage.camera_position is not None:
        target = stage.camera_target if stage.camera_target is not None else center
        camera = Camera.looking(stage.camera_position, target, stage.fov)
        camera.far = max(camera.distance * 4.0 + extent * 4.0, 100.0)
        camera.near = max(camera.distance * 1e-3, 1e-3)
    elif stage.camera_target is not None:
        camera = Camera.framing(low, high, stage.fov, aspect)
        camera.target = np.asarray(stage.camera_target, dtype=np.float64)
    else:
        camera = Camera.framing(low, high, stage.fov, aspect)
    size = stage.environment.ground_size
    half = size / 2.0 if size is not None else max(extent * 1.5, 1e-3)
    camera.far = max(camera.far, camera.distance + half * 2.0)
    return camera, (center[[0, 2]], half)


def render_images(
    stage: Stage,
    times: np.ndarray,
    size: tuple[int, int],
    samples: int = 4,
    ctx: moderngl.Context | None = None,
    progress: bool = False,
    gpu_animation: bool = False,
) -> Iterator[np.ndarray]:
    """Yield one (H, W, 3) uint8 image per time, rendered headless with one renderer.

    Without ``ctx`` a headless EGL context is made (and released at the end). With
    ``gpu_animation`` the characters are animated by compute shaders (OpenGL 4.3+). Every GL
    object made here is released when the images end, when the generator is closed (or
    garbage-collected) early, and when anything raises, also while setting up.
    """
    from player.rendering.context import headless_context

    times = np.asarray(times, dtype=np.float64)
    own = ctx is None
    ctx = headless_context() if own else ctx
    renderer = animator = bar = None
    try:
        renderer = Renderer(ctx, size, samples)
        if gpu_animation:
            from player.rendering.gpu_animation import GpuStageAnimator

            animator = GpuStageAnimator(renderer, stage)
        batches = stage.batches if animator is None else animator.batches
        camera, ground = frame_view(stage, times, renderer.aspect)
        steps = times
        if progress and len(times) > 1:
            from tqdm import tqdm

            steps = bar = tqdm(times, desc="render", unit="frame", leave=False)
        for t in steps:
            renderer.render(stage, batches(float(t)), camera, ground)
            yield renderer.read()
    finally:
        if bar is not None:
            bar.close()
        try:
            if animator is not None:
                animator.release()
            if renderer is not None:
                renderer.release()
        finally:
            if own:
                ctx.release()


def sequence_times(frames: range | None, time: float | None, fps: float) -> np.ndarray:
    """Times of the frames to render: one ``time``, or frame numbers over ``fps``."""
    if time is not None:
        if not math.isfinite(time):
            raise InvalidArgumentError("time must be finite", field="time")
        return np.array([float(time)])
    frames = frames if frames is not None else range(0, 1)
    return np.arange(frames.start, frames.stop, dtype=np.float64) / fps
