"""Windowed playback with glfw: the same renderer as headless frames, drawn to a window.

Keys: space pause/resume, ←/→ one frame back/forward (pauses), ↑/↓ speed ×2/÷2, L cycles the
loop mode, R restarts, F frames everything, S saves a screenshot, Esc or Q quits. Mouse: left
drag orbits, right (or middle) drag pans, the wheel zooms. The title shows time, speed, loop
mode and fps.
"""

from __future__ import annotations

import math
import os
import sys
import time as clock
from pathlib import Path
from types import ModuleType

import numpy as np

from player import interrupts
from player.animation.looping import LOOP_MODES, REPEATING_LOOPS
from player.apps.render import framed_bounds, parse_size, view_of_bounds
from player.errors import PlayerError
from player.rendering.context import GraphicsUnavailableError, built, detach_egl
from player.rendering.renderer import MAX_SIZE, Renderer
from player.rendering.stage import Stage

#: Frame step of ←/→, in seconds.
#: ←/→ step to the frames of this rate (t = k / 30, as a headless render at 30 fps has them).
STEP_RATE = 30
FRAME_STEP = 1.0 / STEP_RATE
#: ↑/↓ double and halve the speed within these (beyond, playback would leave the clips' range in
#: seconds, or stop for good at 0).
SPEED_RANGE = (1.0 / 1024.0, 1024.0)
#: How long a minimized window waits for events per step, in seconds (it draws nothing).
MINIMIZED_WAIT = 0.05
XVFB_HINT = (
    "no X display to open a window on; set DISPLAY, or run under a virtual display "
    "(Debian: apt-get install xvfb; xvfb-run player play ...), or use player render for headless frames"
)


def _glfw() -> ModuleType:
    """glfw, initialised, or a clear error naming what to install."""
    try:
        import glfw
    except ImportError:
        raise GraphicsUnavailableError("glfw is not installed; pip install glfw") from None
    glfw.ERROR_REPORTING = "ignore"
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise GraphicsUnavailableError(XVFB_HINT)
    if not glfw.init():
        raise GraphicsUnavailableError(f"cannot initialise glfw ({XVFB_HINT})")
    return glfw


class PlayerWindow:
    """A glfw window playing a stage; ``step()`` runs one frame, ``run()`` until closed."""

    def __init__(
        self,
        stage: Stage,
        size: tuple[int, int] = (1280, 720),
        samples: int = 4,
        title: str = "player",
        gpu_animation: bool = False,
    ) -> None:
        import moderngl

        glfw = self.glfw = _glfw()
        detach_egl()
        # The GPU animation path needs compute shaders (OpenGL 4.3); drawing alone needs 3.3.
        major, minor = (4, 3) if gpu_animation else (3, 3)
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, major)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, minor)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        glfw.window_hint(glfw.RESIZABLE, True)
        self.window = glfw.create_window(size[0], size[1], title, None, None)
        if not self.window:
            glfw.terminate()
            needs = " (--gpu-animation needs compute shaders; macOS stops at 4.1)" if gpu_animation else ""
            raise GraphicsUnavailableError(
                f"cannot open an OpenGL {major}.{minor} window{needs} ({XVFB_HINT})"
            )
        self.ctx = self.renderer = self.animator = None
        self._said_too_large: tuple[int, int] | None = None  # the window size said to be too large
        try:  # a failure from here on (a context, a clip the GPU path refuses) closes what is open
            glfw.make_context_current(self.window)
            glfw.swap_interval(1)
            self.ctx = built(moderngl.create_context, require=100 * major + 10 * minor)
            self.stage = stage
            self.base_title = title
            self.renderer = Renderer(self.ctx, self.framebuffer_size(), samples)
            if gpu_animation:  # else None: the CPU animates
                from player.rendering.gpu_animation import GpuStageAnimator

                self.animator = GpuStageAnimator(self.renderer, stage)
            self.time = 0.0
            self.speed = 1.0
            self.paused = False
            self._frame_camera()
        except BaseException:
            self.close()
            raise
        self.frames = 0
        self.fps = 0.0
        self.screenshots: list[Path] = []
        self._last = clock.perf_counter()
        self._drag: tuple[int, float, float] | None = None
        glfw.set_key_callback(self.window, self._on_key)
        glfw.set_mouse_button_callback(self.window, self._on_button)
        glfw.set_cursor_pos_callback(self.window, self._on_cursor)
        glfw.set_scroll_callback(self.window, self._on_scroll)

    # -- state ----------------------------------------------------------------------------
    def framebuffer_size(self) -> tuple[int, int]:
        """The size drawn in the window, in pixels: its drawable size, at least 1×1 (also when
        minimized) and at most ``MAX_SIZE`` a side. A window resized past that (across several
        screens) had ended the session (exit 2); its lower left is drawn, and a line says so
        once for that size."""
        width, height = (max(int(side), 1) for side in self.glfw.get_framebuffer_size(self.window))
        drawn = min(width, MAX_SIZE), min(height, MAX_SIZE)
        if drawn != (width, height) and self._said_too_large != (width, height):
            self._said_too_large = (width, height)
            print(
                f"player: the window is {width}x{height} pixels, more than the {MAX_SIZE} a side "
                f"drawn: {drawn[0]}x{drawn[1]} of it is drawn",
                file=sys.stderr,
            )
        return drawn

    @property
    def minimized(self) -> bool:
        """True while the window is iconified or has no drawable area (nothing it drew would show)."""
        glfw = self.glfw
        width, height = glfw.get_framebuffer_size(self.window)
        return width < 1 or height < 1 or bool(glfw.get_window_attrib(self.window, glfw.ICONIFIED))

    def _frame_camera(self) -> None:
        """Frame everything on stage (the F key): over one run of the clips when they repeat
        (every time wraps into it), else over the run from now on (walkers that left their
        start stay in view)."""
        duration = max(self.stage.duration, 0.0)
        start = 0.0 if self.stage.loop in REPEATING_LOOPS else self.time
        times = np.linspace(start, start + duration, 5)
        self._framed_box = framed_bounds(self.stage, times)
        self._framed_loop = self.stage.loop
        self._view_framed_box()

    def _reframe(self, refit: bool = False) -> None:
        """Frame again (F, a resize): ``_view_framed_box`` with ``refit``, else ``_frame_camera``.
        Where the stage cannot be framed now (characters walked past what float32 drawing
        resolves, a time past their clips' extrapolation) one line on stderr says so and the view
        stays: the refusal had come out of the key callback and ended the whole session (exit 2)."""
        try:
            self._view_framed_box() if refit else self._frame_camera()
        except PlayerError as failure:
            self._framed_size = self.framebuffer_size()  # said once for this size, not every frame
            message = " ".join(str(failure).split())
            sys.stderr.write(f"player: the view was not framed again: {message}\n")

    def _view_framed_box(self) -> None:
        """The camera and ground of the box last framed, at the window's aspect now: a resize
        reframes without sampling the stage again (for 100 robots, 340 ms a step while dragging)."""
        self.camera, self.ground = view_of_bounds(self.stage, *self._framed_box, self.renderer.aspect)
        self._framed_size = self.framebuffer_size()
        self._camera_moved = False  # by the mouse since this framing: a resize keeps that view

    @property
    def loop(self) -> str:
        """The stage's clip loop mode."""
        return self.stage.loop

    def handle_key(self, key: int) -> None:
        """React to one key press (also used by the key callback)."""
        glfw = self.glfw
        if key in (glfw.KEY_ESCAPE, glfw.KEY_Q):
            glfw.set_window_should_close(self.window, True)
        elif key == glfw.KEY_SPACE:
            self.paused = not self.paused
        elif key in (glfw.KEY_RIGHT, glfw.KEY_LEFT):
            self.paused = True
            self.time = frame_step(self.time, 1 if key == glfw.KEY_RIGHT else -1)
        elif key == glfw.KEY_UP:
            self.speed = min(self.speed * 2.0, SPEED_RANGE[1])
        elif key == glfw.KEY_DOWN:
            self.speed = max(self.speed / 2.0, SPEED_RANGE[0])
        elif key == glfw.KEY_L:
            self.stage.loop = LOOP_MODES[(LOOP_MODES.index(self.stage.loop) + 1) % len(LOOP_MODES)]
        elif key == glfw.KEY_R:
            self.time = 0.0
        elif key == glfw.KEY_F:
            self._reframe()
        elif key == glfw.KEY_S:
            self.save_screenshot()

    def _on_key(self, window, key: int, scancode: int, action: int, mods: int) -> None:
        glfw = self.glfw
        held = (glfw.KEY_RIGHT, glfw.KEY_LEFT, glfw.KEY_UP, glfw.KEY_DOWN)  # these repeat when held
        if action == glfw.PRESS or (action == glfw.REPEAT and key in held):
            self.handle_key(key)

    def _on_button(self, window, button: int, action: int, mods: int) -> None:
        if action == self.glfw.PRESS:
            x, y = self.glfw.get_cursor_pos(self.window)
            self._drag = (button, x, y)
        else:
            self._drag = None

    def _on_cursor(self, window, x: float, y: float) -> None:
        if self._drag is None:
            return
        button, last_x, last_y = self._drag
        width, height = self.framebuffer_size()
        dx, dy = (x - last_x) / width, (y - last_y) / height
        if button == self.glfw.MOUSE_BUTTON_LEFT:
            self.camera.orbit(-dx * 2 * np.pi, dy * np.pi)
        else:
            self.camera.pan(-dx, dy)
        self._drag = (button, x, y)
        self._camera_moved = True

    def _on_scroll(self, window, x_offset: float, y_offset: float) -> None:
        self.camera.zoom(0.9 ** float(y_offset))
        self._camera_moved = True

    # -- frames ---------------------------------------------------------------------------
    def step(self, dt: float | None = None) -> None:
        """One frame: advance the clock (real time unless ``dt``), draw, present, poll events.

        While minimized the clock runs on but nothing is drawn (``frames`` counts drawn frames):
        the step waits up to ``MINIMIZED_WAIT`` for events instead, and the renderer keeps its
        framebuffers for the size the window comes back at.
        """
        now = clock.perf_counter()
        elapsed = now - self._last if dt is None else dt
        self._last = now
        if not self.paused:
            self.time += elapsed * self.speed
        if self.minimized:
            self.glfw.wait_events_timeout(MINIMIZED_WAIT)
            return
        size = self.framebuffer_size()
        self.renderer.resize(size)
        if size != self._framed_size and not self._camera_moved:  # a new shape: fit it again
            if self.stage.loop == self._framed_loop and self.stage.loop in REPEATING_LOOPS:
                # the same run as framed (every time wraps into it): only the aspect changed
                self._reframe(refit=True)
            else:  # from now on, as F frames
                self._reframe()
        if self.animator is None:
            batches = self.stage.batches(self.time)
        else:  # the camera: blended instances drawn farthest first from where it is now
            batches = self.animator.batches(self.time, self.camera)
        self.renderer.render(self.stage, batches, self.camera, self.ground)
        self.renderer.present(self.ctx.screen, size)
        self.glfw.swap_buffers(self.window)
        self.frames += 1
        rate = 1.0 / max(elapsed, 1e-6)
        # The rate of the second frame starts the average (the first has no interval before it).
        self.fps = 0.0 if self.frames == 1 else rate if self.frames == 2 else 0.9 * self.fps + 0.1 * rate
        state = f"x{self.speed:g}" + (" paused" if self.paused else "")
        self.glfw.set_window_title(
            self.window,
            f"{self.base_title} | t {self.time:.2f} s | {state} | loop {self.loop} | {self.fps:.0f} fps",
        )
        self.glfw.poll_events()

    def read_screen(self) -> np.ndarray:
        """What the window's default framebuffer shows, (H, W, 3) uint8, top row first."""
        width, height = self.framebuffer_size()
        pending = self.ctx.error  # reading clears it: report a real earlier error, not ours
        data = self.ctx.screen.read(viewport=(0, 0, width, height), components=3, alignment=1)
        # moderngl selects GL_COLOR_ATTACHMENT0 as the read buffer even on the window's default
        # framebuffer, which GL flags as an invalid operation before reading the back buffer as
        # usual; that one flag is dropped so it cannot hide or fake errors of our own.
        self.ctx.error  # noqa: B018 - reading the flag clears it
        if pending != "GL_NO_ERROR":
            raise RuntimeError(f"OpenGL error before reading the screen: {pending}")
        return np.frombuffer(data, dtype=np.uint8).reshape(height, width, 3)[::-1].copy()

    def save_screenshot(self) -> Path | None:
        """Write the last frame to ``screenshot_NNN.png`` in the current folder (never overwriting).

        A screenshot that cannot be written (a read-only folder, a full disk) is said in one line
        on stderr and returns None: the window plays on (it had ended the whole session, exit 2).
        """
        from player.rendering.output import open_sink

        index = 1
        while os.path.lexists(f"screenshot_{index:03d}.png"):  # a dangling link counts as taken
            index += 1
        path = Path(f"screenshot_{index:03d}.png")
        try:
            with open_sink(path, 30.0, 1) as sink:
                sink.write(self.renderer.read())
        except PlayerError as failure:
            sys.stderr.write(f"player: the screenshot was not saved: {failure}\n")
            return None
        self.screenshots.append(path)
        return path

    @property
    def should_close(self) -> bool:
        """True once Esc/Q was pressed or the window was closed."""
        return bool(self.glfw.window_should_close(self.window))

    def run(self, max_frames: int | None = None) -> None:
        """Play until closed (or for ``max_frames`` frames)."""
        while not self.should_close and (max_frames is None or self.frames < max_frames):
            interrupts.check()  # a Ctrl-C kept while moderngl or numba called back into Python
            self.step()

    def close(self) -> None:
        """Free GL objects and close the window (also of a window whose opening failed part way)."""
        if self.animator is not None:
            self.animator.release()
        if self.renderer is not None:
            self.renderer.release()
        if self.ctx is not None:
            self.ctx.release()
        self.glfw.destroy_window(self.window)
        self.glfw.terminate()


def play_stage(
    stage: Stage, size: str, samples: int, max_frames: int | None, title: str, gpu_animation: bool = False
) -> int:
    """Open a window on ``stage`` and play it (animated by compute shaders with ``gpu_animation``)."""
    window = PlayerWindow(stage, parse_size(size), samples, title, gpu_animation)
    try:
        window.run(max_frames)
    finally:
        window.close()
    return 0


def frame_step(time: float, direction: int) -> float:
    """The next (``direction`` 1) or previous (-1) frame time k / STEP_RATE from ``time``: exact
    frame times, as a headless render has them, however many steps are taken."""
    position = time * STEP_RATE
    nearest = round(position)
    if abs(position - nearest) < 1e-6:  # on a frame: the one next to it
        frame = nearest + direction
    else:  # between frames: the next one that way
        frame = math.floor(position) + 1 if direction > 0 else math.ceil(position) - 1
    return frame / STEP_RATE
