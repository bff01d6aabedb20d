"""The windowed player in a real glfw window on a virtual X display (Xvfb, started here).

Keys are sent to the window through the X server with xdotool, as a user's would arrive.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from signals import AT_FIRST_CALL, assert_stopped, run_signalled

from player.apps import window as window_module
from player.apps.window import FRAME_STEP, SPEED_RANGE, PlayerWindow, frame_step
from player.rendering.context import GraphicsUnavailableError
from player.rendering.renderer import MAX_SIZE, gl_object_counts
from player.rendering.scene_stage import stage_from_file

SAMPLES = Path(__file__).resolve().parents[1].parent / "shared" / "samples"
BVH = SAMPLES / "bvh" / "sinusoidal.bvh"
BACKGROUND = np.round(np.array([0.05, 0.06, 0.08]) * 255)


def _wait_for_server(number: str) -> None:
    """Block until the X server accepts connections on its socket (at most 10 s)."""
    import socket

    deadline = time.monotonic() + 10
    while True:
        try:
            with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as probe:
                probe.connect(f"/tmp/.X11-unix/X{number}")
            return
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.05)


@pytest.fixture(scope="module")
def display() -> Iterator[str]:
    """A fresh Xvfb server; its display name is put in DISPLAY for the tests of this module."""
    for tool in ("Xvfb", "xdotool"):
        assert shutil.which(tool), f"{tool} is missing: apt-get install xvfb xdotool (.ci/run does)"
    read, write = os.pipe()
    server = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write), "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
        pass_fds=[write],
    )
    os.close(write)
    # Xvfb writes the number and then a newline; closing the pipe before the newline is
    # written makes that second write fail, and Xvfb exits. Read the whole line first.
    line = b""
    while not line.endswith(b"\n"):
        chunk = os.read(read, 16)
        assert chunk, "Xvfb exited before it reported its display number"
        line += chunk
    number = line.decode().strip()
    os.close(read)
    _wait_for_server(number)
    previous = os.environ.get("DISPLAY")
    os.environ["DISPLAY"] = f":{number}"
    try:
        yield os.environ["DISPLAY"]
    finally:
        server.terminate()
        server.wait(timeout=10)
        if previous is None:
            os.environ.pop("DISPLAY", None)
        else:
            os.environ["DISPLAY"] = previous


def send_key(window: PlayerWindow, key: str) -> None:
    """Deliver a key press to the window through the X server, then let the player see it."""
    title = window.glfw.get_window_title(window.window) if hasattr(window.glfw, "get_window_title") else None
    ids = subprocess.run(
        ["xdotool", "search", "--name", window.base_title], capture_output=True, text=True, timeout=10
    )
    window_id = ids.stdout.split()[0]
    subprocess.run(["xdotool", "key", "--window", window_id, key], check=True, timeout=10)
    deadline = time.monotonic() + 5
    before = (window.paused, window.time, window.speed, window.loop, window.should_close)
    while time.monotonic() < deadline:
        window.glfw.wait_events_timeout(0.05)
        if (window.paused, window.time, window.speed, window.loop, window.should_close) != before:
            return
    raise AssertionError(f"key {key} had no effect (title {title})")


@pytest.fixture
def window(display: str) -> Iterator[PlayerWindow]:
    player_window = PlayerWindow(stage_from_file(BVH), (320, 240), 4, title=f"player-test-{os.getpid()}")
    yield player_window
    player_window.close()


def test_window_draws_the_scene(window: PlayerWindow) -> None:
    for _ in range(3):
        window.step(1 / 60)
    screen = window.read_screen()
    assert screen.shape == (240, 320, 3)
    np.testing.assert_array_equal(screen[0, 0], BACKGROUND)  # the sky
    bones = np.all(screen.astype(int) > 150, axis=-1)  # light bones over a dark background
    assert bones.sum() > 200
    np.testing.assert_array_equal(screen, window.renderer.read())  # what the renderer drew is on screen


def test_keys_pause_step_speed_loop_and_quit(window: PlayerWindow) -> None:
    window.step(0.1)
    send_key(window, "space")
    assert window.paused
    held = window.time
    for _ in range(5):
        window.step(0.1)
    assert window.time == held  # paused: time holds while frames are drawn
    first = window.read_screen()
    send_key(window, "Right")
    assert window.time == pytest.approx(held + FRAME_STEP)
    window.step(0.1)
    assert not np.array_equal(window.read_screen(), first)  # the stepped frame shows the new pose
    send_key(window, "Left")
    assert window.time == pytest.approx(held)
    send_key(window, "Up")
    assert window.speed == 2.0
    send_key(window, "Down")
    send_key(window, "Down")
    assert window.speed == 0.5
    loop = window.loop
    send_key(window, "l")
    assert window.loop != loop
    send_key(window, "space")
    assert not window.paused
    window.step(0.2)
    assert window.time == pytest.approx(held + 0.1)  # 0.2 s at half speed
    send_key(window, "r")
    assert window.time == 0.0
    send_key(window, "Escape")
    assert window.should_close


def test_screenshot_and_resize(window: PlayerWindow, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    window.step(0.1)
    path = window.save_screenshot()
    assert path.exists() and path.stat().st_size > 1000
    window.glfw.set_window_size(window.window, 400, 200)
    deadline = time.monotonic() + 5
    while window.framebuffer_size() != (400, 200) and time.monotonic() < deadline:
        window.glfw.wait_events_timeout(0.05)
    window.step(0.1)
    assert window.read_screen().shape == (200, 400, 3)
    window.glfw.iconify_window(window.window)  # minimized: still steps without errors
    window.step(0.1)
    window.glfw.restore_window(window.window)
    window.step(0.1)
    assert window.ctx.error == "GL_NO_ERROR"


def test_play_command_runs_and_closes(display: str) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "player", "play", str(BVH), "--frames", "5", "--size", "200x150"],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr


@pytest.mark.parametrize(
    ("module", "path", "frames"),
    [
        # while the window's programs are built: kept, then it stops the endless play loop
        ("_moderngl", "make_uniform", []),
        # while the window closes after its frames: reported at the end, not lost
        ("moderngl", "Context.release", ["--frames", "5"]),
    ],
)
@pytest.mark.parametrize("sent", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_inside_moderngl_stops_the_window(
    display: str, module: str, path: str, frames: list[str], sent: int
) -> None:
    """A Ctrl-C in moderngl's callbacks segfaulted; one kept for later must still stop the window."""
    arguments = ["play", str(BVH), "--size", "200x150", *frames]
    assert_stopped(run_signalled(AT_FIRST_CALL, sent, arguments, module=module, path=path), sent)


def test_no_display_gives_an_install_hint(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(GraphicsUnavailableError, match="xvfb"):
        PlayerWindow(stage_from_file(BVH))
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = subprocess.run(
        [sys.executable, "-m", "player", "play", str(BVH)],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
        check=False,
    )
    assert result.returncode == 2 and "xvfb" in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_missing_egl_gives_an_install_hint() -> None:
    env = {**os.environ, "__EGL_VENDOR_LIBRARY_FILENAMES": "/nonexistent/egl_vendor.json"}
    result = subprocess.run(
        [sys.executable, "-m", "player", "render", str(BVH), "--out", "/nonexistent/x.png"],
        capture_output=True, text=True, timeout=60, env=env, check=False,
    )  # fmt: skip
    assert result.returncode == 2
    assert "libegl1" in result.stderr and len(result.stderr.strip().splitlines()) == 1


def _pointer(window: PlayerWindow, *actions: str) -> None:
    """Run xdotool pointer actions on the window, then let the player process the events."""
    ids = subprocess.run(
        ["xdotool", "search", "--name", window.base_title], capture_output=True, text=True, timeout=10
    )
    window_id = ids.stdout.split()[0]
    subprocess.run(["xdotool", *[a.replace("WID", window_id) for a in actions]], check=True, timeout=10)
    for _ in range(10):
        window.glfw.wait_events_timeout(0.05)


def test_mouse_orbits_and_zooms(window: PlayerWindow) -> None:
    window.paused = True  # hold the pose: only the camera changes the picture
    window.step(0.0)
    before = window.read_screen()
    yaw, distance = window.camera.yaw, window.camera.distance
    _pointer(window, "mousemove", "--window", "WID", "100", "120", "mousedown", "1")
    _pointer(window, "mousemove", "--window", "WID", "220", "120")
    _pointer(window, "mouseup", "1")
    assert window.camera.yaw != yaw  # a left drag turned the camera around its target
    window.step(0.0)
    assert not np.array_equal(window.read_screen(), before)
    _pointer(window, "mousemove", "--window", "WID", "160", "120", "click", "4")  # wheel up
    assert window.camera.distance < distance


def _wm_state(window: PlayerWindow, iconic: bool) -> None:
    """Do what a window manager does to minimize (or restore) a window: set its ICCCM WM_STATE
    (3 iconic, 1 normal) and unmap it. Xvfb has no window manager to do it for glfw."""
    x11 = ctypes.CDLL("libX11.so.6")
    x11.XInternAtom.restype = ctypes.c_ulong
    x11.XInternAtom.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int]
    x11.XChangeProperty.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong,
                                    ctypes.c_int, ctypes.c_int, ctypes.c_void_p, ctypes.c_int]  # fmt: skip
    x11.XUnmapWindow.argtypes = [ctypes.c_void_p, ctypes.c_ulong]
    x11.XFlush.argtypes = [ctypes.c_void_p]
    display, handle = window.glfw.get_x11_display(), window.glfw.get_x11_window(window.window)
    state = x11.XInternAtom(display, b"WM_STATE", 0)
    data = (ctypes.c_long * 2)(3 if iconic else 1, 0)
    x11.XChangeProperty(display, handle, state, state, 32, 0, data, 2)  # 0: PropModeReplace
    if iconic:
        x11.XUnmapWindow(display, handle)
    x11.XFlush(display)


def _settle(window: PlayerWindow, done) -> None:
    """Let glfw process X events until ``done()`` holds (at most 5 s)."""
    deadline = time.monotonic() + 5
    while not done() and time.monotonic() < deadline:
        window.glfw.wait_events_timeout(0.05)
    assert done()


def _shows_the_bones(window: PlayerWindow, size: tuple[int, int]) -> None:
    """Two frames, then the screen must show the renderer's picture of the bones at ``size``.

    The screen is read from the back buffer after the swap, which keeps what was drawn except
    on the first swap after a resize (Mesa reallocates the buffer then): hence two frames.
    """
    window.step(0.05)
    window.step(0.05)
    screen = window.read_screen()
    assert screen.shape == (size[1], size[0], 3)
    assert np.all(screen.astype(int) > 150, axis=-1).sum() > 50  # light bones over a dark background
    np.testing.assert_array_equal(screen, window.renderer.read())


def test_resize_minimize_and_restore_keep_drawing(
    window: PlayerWindow, monkeypatch: pytest.MonkeyPatch
) -> None:
    glfw = window.glfw
    window.step(0.1)
    objects = gl_object_counts(window.ctx)
    assert window.ctx.error == "GL_NO_ERROR"
    for size in ((400, 200), (160, 300), (321, 241), (320, 240)):  # odd sizes too
        glfw.set_window_size(window.window, *size)
        _settle(window, lambda size=size: window.framebuffer_size() == size)
        _shows_the_bones(window, size)
    assert gl_object_counts(window.ctx) == objects  # each size's framebuffers replaced the last ones
    framebuffers, frames = list(window.renderer.framebuffers), window.frames

    _wm_state(window, iconic=True)  # minimized, as a window manager does it
    _settle(window, lambda: window.minimized)
    held = window.time
    for _ in range(3):
        window.step(0.1)  # the clock runs on; nothing is drawn or presented
    assert window.time == pytest.approx(held + 0.3) and window.frames == frames
    with monkeypatch.context() as patch:  # minimized where the framebuffer shrinks to 0x0 (Windows)
        patch.setattr(glfw, "get_framebuffer_size", lambda handle: (0, 0))
        assert window.minimized and window.framebuffer_size() == (1, 1)
        window.step(0.1)
        window._on_cursor(window.window, 5.0, 5.0)  # a drag divides by the size
    assert window.frames == frames and window.renderer.framebuffers == framebuffers  # kept, not remade
    assert window.ctx.error == "GL_NO_ERROR"

    glfw.restore_window(window.window)  # maps the window again
    _wm_state(window, iconic=False)
    _settle(window, lambda: not window.minimized)
    _shows_the_bones(window, (320, 240))
    assert window.frames == frames + 2
    assert gl_object_counts(window.ctx) == objects
    assert window.ctx.error == "GL_NO_ERROR"


def test_gpu_animation_in_a_window_draws_what_the_cpu_path_draws(display: str) -> None:
    # The compute-shader path needs an OpenGL 4.3 window; it must show the same crowd, move it
    # with the clock, and free its GL objects with the window.
    from player.rendering.scene_stage import crowd_stage

    screens = {}
    for gpu in (False, True):
        window = PlayerWindow(
            crowd_stage(None, [], 6, seed=1), (320, 180), 4, f"gpu-{gpu}-{os.getpid()}", gpu
        )
        try:
            assert (window.animator is not None) == gpu
            assert window.ctx.version_code >= (430 if gpu else 330)
            window.paused, window.time = True, 0.7
            window.step(0.0)
            screens[gpu] = window.read_screen()
            window.time = 1.3
            window.step(0.0)
            screens[gpu, "later"] = window.read_screen()
            assert window.ctx.error == "GL_NO_ERROR"
            if gpu:
                made = gl_object_counts(window.ctx)
                window.animator.release()
                window.animator = None
                assert sum(gl_object_counts(window.ctx).values()) < sum(made.values())  # it held its own
        finally:
            window.close()
    difference = np.abs(screens[True].astype(int) - screens[False].astype(int))
    assert difference.mean() < 0.5 and np.mean(difference.max(axis=-1) > 24) < 0.002
    assert not np.array_equal(screens[True, "later"], screens[True])  # the robots walked on
    robots = np.any(screens[True] != screens[True][0, 0], axis=-1)
    assert robots.mean() > 0.05  # something is drawn besides the sky


def test_play_command_animates_on_the_gpu_in_a_window(display: str) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "player", "play", "--gpu-animation", "--frames", "3", "--size", "160x90"],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr


def test_a_window_that_fails_to_open_part_way_closes_what_it_opened(
    display: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A renderer (or context, or GPU animator) that fails used to leave the window open and
    # glfw initialised; now the failure closes what was opened and the next window opens as usual.
    from player.apps import window as window_module
    from player.errors import PlayerError
    from player.rendering import gpu_animation
    from player.rendering.scene_stage import crowd_stage

    def refuse(*arguments, **keywords):
        raise PlayerError("refused for the test")

    title = f"fails-{os.getpid()}"
    for module, name in ((window_module, "Renderer"), (gpu_animation, "GpuStageAnimator")):
        with monkeypatch.context() as patch:
            patch.setattr(module, name, refuse)
            with pytest.raises(PlayerError, match="refused for the test"):
                PlayerWindow(crowd_stage(None, [], 2, seed=1), (160, 90), 0, title, True)
        search = ["xdotool", "search", "--name", title]
        left = subprocess.run(search, capture_output=True, text=True, timeout=10)
        assert left.stdout.split() == [], name  # no window of that name is left on the display
    window = PlayerWindow(stage_from_file(BVH), (160, 90), 0, f"after-{os.getpid()}")
    try:
        window.step(1 / 60)
        assert window.ctx.error == "GL_NO_ERROR"
    finally:
        window.close()


def test_frame_steps_land_on_exact_frame_times() -> None:
    """30 steps from 0 are t = 1.0 exactly (adding 1/30 thirty times gives 0.9999999999999999,
    which showed the clip's end pose instead of frame 30's)."""
    t = 0.0
    for _ in range(30):
        t = frame_step(t, 1)
    assert t == 1.0 == 30 / 30
    assert frame_step(0.52, 1) == 16 / 30 and frame_step(0.52, -1) == 15 / 30  # between frames
    assert frame_step(0.5, -1) == 14 / 30 and frame_step(-0.1, -1) == -4 / 30


def test_held_keys_and_limits(window: PlayerWindow, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Only the arrows repeat when held (a held S wrote 23 screenshots); the speed stays within
    SPEED_RANGE (70 presses of Up ran the time out of range; Down could reach 0 for good); the
    title keeps the speed while paused; a dangling link's name is not taken for a screenshot."""
    glfw = window.glfw
    monkeypatch.chdir(tmp_path)
    window.step(0.1)
    for _ in range(5):
        window._on_key(window.window, glfw.KEY_S, 0, glfw.REPEAT, 0)
        window._on_key(window.window, glfw.KEY_SPACE, 0, glfw.REPEAT, 0)
    assert window.screenshots == [] and not window.paused
    window._on_key(window.window, glfw.KEY_RIGHT, 0, glfw.REPEAT, 0)
    assert window.paused and window.time == 4 / 30  # from 0.1 = frame 3
    for _ in range(70):
        window.handle_key(glfw.KEY_UP)
    assert window.speed == SPEED_RANGE[1]
    for _ in range(2000):
        window.handle_key(glfw.KEY_DOWN)
    assert window.speed == SPEED_RANGE[0]
    window.handle_key(glfw.KEY_UP)
    assert window.speed == 2 * SPEED_RANGE[0]
    window.step(0.1)
    assert f"x{window.speed:g} paused" in glfw.get_window_title(window.window)
    os.symlink(tmp_path / "nowhere.png", tmp_path / "screenshot_001.png")
    assert window.save_screenshot() == Path("screenshot_002.png")


def test_a_screenshot_that_cannot_be_written_leaves_the_window_playing(
    window: PlayerWindow, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """S in a folder no file can be made in (/proc) had ended the whole session with exit 2:
    now one line says so and the window plays on."""
    monkeypatch.chdir("/proc")
    window.step(0.1)
    window.handle_key(window.glfw.KEY_S)
    error = capsys.readouterr().err
    assert error.startswith("player: the screenshot was not saved: ") and error.count("\n") == 1, error
    assert window.screenshots == [] and not window.should_close
    before = window.time
    window.step(0.1)
    assert window.time > before


def test_f_frames_the_run_from_now_and_a_resize_refits(
    window: PlayerWindow, monkeypatch: pytest.MonkeyPatch
) -> None:
    """F samples the stage again; a resize of repeating clips only refits the box framed last
    to the new shape (sampling it again cost 340 ms a step for 100 robots while dragging)."""
    framed: list[np.ndarray] = []
    viewed: list[float] = []
    bounds, view = window_module.framed_bounds, window_module.view_of_bounds

    def recording_bounds(stage, times):
        framed.append(np.array(times))
        return bounds(stage, times)

    def recording_view(stage, low, high, aspect):
        viewed.append(aspect)
        return view(stage, low, high, aspect)

    monkeypatch.setattr(window_module, "framed_bounds", recording_bounds)
    monkeypatch.setattr(window_module, "view_of_bounds", recording_view)
    window.stage.loop = "clip"  # walkers may leave: frame from now on
    window.time = 30.0
    window.handle_key(window.glfw.KEY_F)
    assert framed[-1][0] == 30.0 and framed[-1][-1] == 30.0 + window.stage.duration
    window.stage.loop = "repeat"  # every time wraps into one run
    window.handle_key(window.glfw.KEY_F)
    assert framed[-1][0] == 0.0
    samples, views = len(framed), len(viewed)
    window.glfw.set_window_size(window.window, 200, 300)
    deadline = time.monotonic() + 5
    while window.framebuffer_size() != (200, 300) and time.monotonic() < deadline:
        window.glfw.wait_events_timeout(0.05)
    window.step(0.0)
    assert (len(framed), len(viewed)) == (samples, views + 1)  # refitted, not sampled again
    assert viewed[-1] == pytest.approx(200 / 300)
    window.stage.loop = "clip"  # not repeating: a resize frames from now, as F does
    window.glfw.set_window_size(window.window, 260, 300)
    while window.framebuffer_size() != (260, 300) and time.monotonic() < deadline + 5:
        window.glfw.wait_events_timeout(0.05)
    window.step(0.0)
    assert len(framed) == samples + 1 and framed[-1][0] == window.time
    window.camera.zoom(0.5)
    window._camera_moved = True  # as the mouse sets it: a view the user chose is kept
    window.glfw.set_window_size(window.window, 300, 200)
    while window.framebuffer_size() != (300, 200) and time.monotonic() < deadline + 10:
        window.glfw.wait_events_timeout(0.05)
    window.step(0.0)
    assert (len(framed), len(viewed)) == (samples + 1, views + 2)


def test_a_window_larger_than_the_renderer_draws_its_lower_left(
    display: str, capsys: pytest.CaptureFixture
) -> None:
    """A window resized past 8192 pixels a side (across several screens) ended the session:
    the renderer refused the size (exit 2). Now 8192 of it is drawn, said once."""
    window = PlayerWindow(stage_from_file(None), (320, 240), 0, title=f"player-large-{os.getpid()}")
    try:
        window.step(0.0)
        window.glfw.set_window_size(window.window, MAX_SIZE + 8, 64)
        _settle(window, lambda: window.glfw.get_framebuffer_size(window.window)[0] == MAX_SIZE + 8)
        capsys.readouterr()
        frames = window.frames
        window.step(0.0)
        window.step(0.0)
        error = capsys.readouterr().err
        said = f"the window is {MAX_SIZE + 8}x64 pixels, more than the {MAX_SIZE} a side drawn"
        assert error == f"player: {said}: {MAX_SIZE}x64 of it is drawn\n"
        assert window.frames == frames + 2 and window.renderer.size == (MAX_SIZE, 64)
        picture = window.read_screen()
        assert picture.shape == (64, MAX_SIZE, 3) and picture.std() > 0  # drawn, not blank
        assert window.ctx.error == "GL_NO_ERROR" and not window.should_close
    finally:
        window.close()


def test_framing_a_stage_that_cannot_be_framed_leaves_the_window_playing(
    display: str, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    """A robot that walked a million units out (where float32 drawing cannot resolve it) cannot
    be framed: F, and a resize, which frame from now on, raised that refusal out of the key
    callback and step and ended the whole session (exit 2). Now one line says so, the view
    stays, and the window plays on."""
    assets = Path(__file__).resolve().parents[1] / "assets"
    scene = tmp_path / "far.scene.toml"
    scene.write_text(
        'format = "player.scene"\nversion = 1\nname = "far"\n\n[[characters]]\n'
        f'model = "{(assets / "models" / "robot.glb").as_posix()}"\n'
        f'clips = ["{(assets / "clips" / "robot_walk.clip.json").as_posix()}"]\n'
        "count = 1\ntime_offset = 953240.0\n"  # 12 units short of 2^20 from the origin at t = 0
    )
    window = PlayerWindow(stage_from_file(scene), (320, 240), 0, title=f"player-far-{os.getpid()}")
    try:
        window.step(0.1)
        capsys.readouterr()
        window.paused, window.time = True, 20.0  # the robot stands past 2^20 now
        camera = window.camera
        _pointer(window, "key", "--window", "WID", "f")  # F through the X server, as a user's
        error = capsys.readouterr().err
        assert error.startswith("player: the view was not framed again: ") and error.count("\n") == 1, error
        assert "too coarse" in error and window.camera is camera and not window.should_close
        window.glfw.set_window_size(window.window, 200, 150)  # a resize frames again too
        _settle(window, lambda: window.framebuffer_size() == (200, 150))
        frames = window.frames
        window.step(0.0)
        window.step(0.0)  # the same size: said once, not every frame
        error = capsys.readouterr().err
        assert error.startswith("player: the view was not framed again: ") and error.count("\n") == 1, error
        assert window.frames == frames + 2 and window.camera is camera
        window.paused = False
        window.step(0.1)
        assert window.time == pytest.approx(20.1)
        assert window.ctx.error == "GL_NO_ERROR"
    finally:
        window.close()
