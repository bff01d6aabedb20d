"""Headless frames: a stage rendered through EGL at chosen times, to PNG, MP4 or GIF.

``render_images`` is the whole pipeline without files (tests use it); ``run_render`` is the
``player render`` command. The same command gives the same frames: times are frame numbers
over the fps, instances come from seeded draws, and the renderer is deterministic.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from functools import partial
from typing import TYPE_CHECKING

import numpy as np

from player import interrupts
from player.animation.looping import REPEATING_LOOPS
from player.animation.validation import FLOAT32_MAX, as_float_array
from player.errors import InvalidArgumentError, TimeRangeError
from player.rendering.camera import Camera
from player.rendering.renderer import Renderer
from player.rendering.stage import Character, Stage

if TYPE_CHECKING:
    import moderngl

#: How many times across a sequence (or one run of repeating clips) are sampled to frame the
#: camera and size the ground, for a stage of up to ``FRAMING_INSTANCES`` instances: 5 missed
#: the peaks between them (BoxAnimated's box left the top of the picture, AnimatedTriangle sank
#: through the floor). Larger crowds take fewer, at least ``FRAMING_SAMPLES_LEAST``: their
#: instances are at many phases at once already, and each sample costs a whole crowd update.
FRAMING_SAMPLES = 48
FRAMING_SAMPLES_LEAST = 5
FRAMING_INSTANCES = 100
#: How far (in the framed extent) a ground below y = 0 sits under the lowest point sampled.
GROUND_MARGIN = 0.02


def framing_samples(stage: Stage) -> int:
    """How many times to frame ``stage`` at (see ``FRAMING_SAMPLES``)."""
    instances = sum(character.count for character in stage.characters)
    return max(
        FRAMING_SAMPLES_LEAST, min(FRAMING_SAMPLES, FRAMING_SAMPLES * FRAMING_INSTANCES // max(instances, 1))
    )


#: Fewest float32 steps (at their distance from the origin) the framed characters must span:
#: a robot 1e10 from the origin drew as background only, exit 0 (vertices are drawn in float32
#: world coordinates; camera-relative drawing would lift this).
FLOAT32_STEPS = 16

#: Most frames one ``--frames`` range selects (over 19 days at 60 fps).
MAX_FRAMES = 100_000_000


def _whole(text: str) -> bool:
    """True for a whole number written in ASCII digits (``str.isdigit`` also takes '²'), of at
    most 18 digits: ``int`` refuses over 4300, and no size or frame number comes near 10^18."""
    return text.isascii() and text.isdigit() and len(text.lstrip("0")) <= 18


def parse_size(text: str) -> tuple[int, int]:
    """``WIDTHxHEIGHT`` as two positive integers."""
    width, sep, height = text.lower().partition("x")
    if not sep or not _whole(width) or not _whole(height):
        raise InvalidArgumentError(f"size must look like 1280x720, got {text!r}", field="size")
    if int(width) < 1 or int(height) < 1:
        raise InvalidArgumentError(f"size must be at least 1x1, got {text!r}", field="size")
    return int(width), int(height)


def parse_frames(text: str) -> range:
    """``A:B`` frame numbers A (included) to B (excluded), 0 <= A < B; ``N`` is ``0:N``."""
    start, sep, stop = text.partition(":")
    if not sep:
        start, stop = "0", start
    start, stop = start.strip(), stop.strip()
    if not _whole(start) or not _whole(stop):
        raise InvalidArgumentError(
            f"frames must look like 0:120 (whole frame numbers A:B, B excluded) or 120, got {text!r}",
            field="frames",
        )
    if int(start) >= int(stop):
        raise InvalidArgumentError(
            f"frames {text!r} select no frame: the start must be less than the stop", field="frames"
        )
    if int(stop) > 2**53:  # beyond that, frame numbers are not exact as float64 times
        raise InvalidArgumentError(f"frames {text!r}: frame numbers must be at most 2^53", field="frames")
    if int(stop) - int(start) > MAX_FRAMES:
        raise InvalidArgumentError(
            f"frames {text!r} select {int(stop) - int(start)} frames, more than the {MAX_FRAMES} one "
            "command renders",
            field="frames",
        )
    return range(int(start), int(stop))


def framed_times(stage: Stage, times: np.ndarray) -> np.ndarray:
    """The times a render frames: a sequence's own; for one still of repeating clips, one run
    of the clips (as the window frames), so stills at any times share one view and show the
    motion (framed on the instant alone, the camera would follow whatever moved). Stills of
    clips that run on (``clip``, ``once``: walkers leave their start) frame their instant."""
    if len(times) != 1 or not stage.duration > 0.0 or stage.loop not in REPEATING_LOOPS:
        return times
    return np.linspace(0.0, stage.duration, framing_samples(stage))


def framing_times(times: np.ndarray, samples: int) -> np.ndarray:
    """``samples`` times spread over the rendered ones, so moving characters stay in view."""
    return np.unique(np.quantile(times, np.linspace(0.0, 1.0, samples)))


#: How many times its framed distance a fixed camera (with no far plane) zooms out to.
ZOOM_OUT_DISTANCES = 1e4


def frame_view(
    stage: Stage, times: np.ndarray, aspect: float
) -> tuple[Camera, tuple[np.ndarray, float, float]]:
    """The camera (the stage's own, or framed on its bounds) and the ground: centre (x, z), half
    size and height. A scene's ground is its square on y = 0 centred on the origin; otherwise the
    ground follows what is framed, at y = 0 or under the lowest point shown if that is lower
    (a model hanging below the origin is not cut by an opaque floor)."""
    return view_of_bounds(stage, *framed_bounds(stage, times), aspect)


def framed_bounds(stage: Stage, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The box ``frame_view`` frames: what is on stage over ``times`` (the costly part: a crowd
    update per sample; the window keeps it for a resize, which changes only the aspect)."""
    rendered = (
        f"at the times rendered (from {np.min(times):g} to {np.max(times):g} s)"  # as the user gave them
    )
    samples = framing_times(times, framing_samples(stage))
    try:
        low, high = stage.bounds(samples)
    except TimeRangeError as failure:  # named by the times rendered, not those framing samples
        raise TimeRangeError(f"{rendered}: {failure.reason}", source=failure.source).at(times) from None
    magnitude = _reach(low, high)
    if not magnitude <= FLOAT32_MAX:
        far = [c for c in stage.characters if not _reach(*stage.bounds(samples, [c])) <= FLOAT32_MAX]
        raise InvalidArgumentError(
            f"{_sources(far)}{rendered} characters are beyond the ±3.4e38 that float32 drawing holds "
            f"{_why_beyond(stage, far)}",
            field="time",
        )
    step = float(np.spacing(np.float32(magnitude)))  # float32's resolution out there
    extent = float(np.max(high - low))
    if extent < FLOAT32_STEPS * step:  # all of them are out there: the box is smaller than a step
        raise InvalidArgumentError(
            f"{_sources(stage.characters)}{rendered} the characters stand {magnitude:g} from the "
            f"origin, where float32 drawing resolves steps of {step:g}: too coarse for their size "
            f"({extent:g}) to be drawn",
            field="time",
        )
    return low, high


def _reach(low: np.ndarray, high: np.ndarray) -> float:
    """The largest coordinate of the box ``low``..``high``, in magnitude."""
    return float(np.abs(np.concatenate([low, high])).max(initial=0.0))


def _why_beyond(stage: Stage, characters: list[Character]) -> str:
    """Why ``characters`` lie beyond float32, for an error: they already do at t = 0 (their
    spots, keys or offsets are that large: a BVH OFFSET of 1e39 had been blamed on the time), or
    a time far past their clips' extrapolation took them there."""
    try:
        at_start = _reach(*stage.bounds(np.zeros(1), characters))
    except (TimeRangeError, InvalidArgumentError):
        at_start = np.inf
    if not at_start <= FLOAT32_MAX:
        return "(already at t = 0: their spots, keys or offsets are that large)"
    return "(a time far past their clips' extrapolation)"


#: How many characters' sources an error names before counting the rest.
NAMED_SOURCES = 3


def _sources(characters: list[Character]) -> str:
    """``"A, B: "``: where ``characters`` came from (``Character.source``, each once), as an
    error's prefix; empty for none."""
    sources = list(dict.fromkeys(c.source or c.name for c in characters))
    if not sources:
        return ""
    more = len(sources) - NAMED_SOURCES
    named = ", ".join(sources[:NAMED_SOURCES]) + (f" and {more} more" if more > 0 else "")
    return f"{named}: "


def view_of_bounds(
    stage: Stage, low: np.ndarray, high: np.ndarray, aspect: float
) -> tuple[Camera, tuple[np.ndarray, float, float]]:
    """``frame_view`` of the box ``low``..``high`` (from ``framed_bounds``)."""
    if stage.environment.ground_pattern is not None:  # a drawn ground is part of the picture
        low = np.minimum(low, [low[0], 0.0, low[2]])
    center = (low + high) / 2.0
    extent = float(np.max(high - low))
    if stage.camera_position is not None:
        target = stage.camera_target if stage.camera_target is not None else center
        camera = Camera.looking(stage.camera_position, target, stage.fov)
        # A fixed camera sees as far as it sees, whatever the frames: no far plane drawn from the
        # characters' reach over the rendered range, so that a frame rendered alone or within a
        # longer run is the same image (the reach gave 355 or 633, and 15 pixels differed).
        camera.far = math.inf
        camera.zoom_limit = ZOOM_OUT_DISTANCES * camera.distance  # the window's wheel
        camera.near = fixed_camera_near(stage, camera)
    else:  # looking at the scene's target, from where the whole box is in the picture
        camera = Camera.framing(low, high, stage.fov, aspect, target=stage.camera_target)
    size = stage.environment.ground_size
    if size is not None:  # a scene's ground: a fixed square centred on the origin (scene-format.md)
        ground_center, half, height = np.zeros(2), size / 2.0, 0.0
    else:  # otherwise it follows what is framed
        ground_center, half, height = center[[0, 2]], max(extent * 1.5, 1e-3), float(low[1])
        if height < 0.0:  # a little lower still: the lowest point may fall between the samples
            height -= GROUND_MARGIN * extent
    offset = float(np.linalg.norm(ground_center - center[[0, 2]]))
    camera.far = max(camera.far, camera.distance + half * 2.0 + offset)
    near, far = stage.camera_near, stage.camera_far  # the scene's own clipping distances win
    if near is not None:
        camera.near = near
        camera.far = far if far is not None else max(camera.far, near * 2.0)
    elif far is not None:
        camera.far = far
        camera.near = min(camera.near, far / 2.0)
    _check_float32_view(stage, camera, aspect, (ground_center, half, height), extent)
    return camera, (ground_center, half, height)


#: A fixed camera's near plane lies at most this fraction of the way to the nearest
#: character's spot (or down to the ground under them): their bodies reach towards the eye.
NEAR_OF_NEAREST = 0.25


def fixed_camera_near(stage: Stage, camera: Camera) -> float:
    """The near plane of a camera the scene places: a thousandth of the way to its target, but
    never past a quarter of the way to the nearest character's spot or to the ground plane
    under them (at least 0.001). From the spots, not the framed poses, so that a frame
    rendered alone or within a longer run is the same image; a target far past the characters
    (10 000 units out) had put the plane at 10, past a robot 4 units from the eye."""
    eye = np.asarray(camera.position, dtype=np.float64)
    limits = [camera.distance * 1e-3]
    spots = [character.positions for character in stage.characters if len(character.positions)]
    ground = 0.0  # the ground plane: at y = 0, or lower under characters standing lower
    if spots:
        positions = np.concatenate(spots)
        limits.append(NEAR_OF_NEAREST * float(np.linalg.norm(positions - eye, axis=1).min()))
        ground = min(float(positions[:, 1].min()), 0.0)
    if stage.environment.ground_pattern is not None:
        limits.append(NEAR_OF_NEAREST * abs(float(eye[1]) - ground))
    return max(min(limits), 1e-3)


def _check_float32_view(
    stage: Stage, camera: Camera, aspect: float, ground: tuple[np.ndarray, float, float], extent: float
) -> None:
    """Refuse a view float32 drawing cannot hold: characters so far apart that the camera
    framing them, its matrices or the ground reach past ±3.4e38 (one robot at the origin and
    one 2e38 out drew a frame of ground only, with an overflow warning, and exit 0)."""
    ground_center, half, height = ground
    reach = max(
        float(np.abs(camera.position).max()),
        float(np.abs(ground_center).max()) + half,
        abs(height),
        float(np.abs(camera.view_projection(aspect)).max()),
    )
    if not reach <= FLOAT32_MAX:
        raise InvalidArgumentError(
            f"{_sources(stage.characters)}the characters framed together span {extent:g}: the "
            "camera that frames them, and the ground under them, lie beyond the ±3.4e38 that "
            f"float32 drawing holds {_why_beyond(stage, stage.characters)}",
            field="time",
        )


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

    times = as_float_array(times, "times")
    if times.ndim != 1 or len(times) == 0:
        raise InvalidArgumentError(
            f"times must be a non-empty 1-D array, got shape {times.shape}", field="times"
        )
    own = ctx is None
    ctx = headless_context() if own else ctx
    renderer = animator = bar = None
    try:
        renderer = Renderer(ctx, size, samples)
        if gpu_animation:
            from player.rendering.gpu_animation import GpuStageAnimator

            animator = GpuStageAnimator(renderer, stage)
        camera, ground = frame_view(stage, framed_times(stage, times), renderer.aspect)
        batches = stage.batches if animator is None else partial(animator.batches, camera=camera)
        steps = times
        if progress and len(times) > 1:
            from player.apps.progress import progress_bar

            bar = progress_bar(times, desc="render", unit="frame")
            steps = times if bar is None else bar
        for t in steps:
            interrupts.check()  # one swallowed while numba loaded, or kept under moderngl
            try:
                renderer.render(stage, batches(float(t)), camera, ground)
            except TimeRangeError as failure:  # which frame, after the character's source
                reason = f"at time {t:g}: {failure.reason}"
                raise TimeRangeError(reason, failure.time, failure.source) from None
            except InvalidArgumentError as failure:  # say which frame: e.g. a time out of range
                raise InvalidArgumentError(f"at time {t:g}: {failure}", field=failure.field) from None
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
