"""OpenGL contexts: headless through EGL, or a glfw window's; missing pieces get install hints."""

from __future__ import annotations

import ctypes
import re
from collections.abc import Callable
from typing import TYPE_CHECKING, TypeVar

from player import interrupts
from player.errors import PlayerError
from player.resources import shader_source

T = TypeVar("T")

if TYPE_CHECKING:
    import moderngl

#: OpenGL version the shaders need (core profile).
GL_VERSION = 330


class GraphicsUnavailableError(PlayerError, RuntimeError):
    """No usable OpenGL: EGL or an X display is missing; the message says what to install."""


class RenderError(PlayerError, RuntimeError):
    """OpenGL reported an error while drawing a frame, so the frame would be wrong; the message
    names the GL error. Raised instead of writing or showing that frame."""


def check_gl(ctx: moderngl.Context, doing: str) -> None:
    """Raise ``RenderError`` if GL flagged an error since the last check (reading clears it)."""
    error = ctx.error
    if error != "GL_NO_ERROR":
        raise RenderError(f"OpenGL reported {error} while {doing}: the frame would be wrong")


EGL_HINT = "install EGL and Mesa's drivers (Debian: apt-get install libegl1 libgl1-mesa-dri)"


def headless_context() -> moderngl.Context:
    """A standalone OpenGL 3.3+ context through EGL (no display needed)."""
    try:
        import moderngl
    except ImportError as failure:
        raise GraphicsUnavailableError(
            f"moderngl is not installed ({failure}); pip install moderngl"
        ) from None
    try:
        ctx = built(moderngl.create_standalone_context, backend="egl", require=GL_VERSION)
    except Exception as failure:  # moderngl raises plain Exceptions for missing libraries
        reason = " ".join(str(failure).split()) or type(failure).__name__
        raise GraphicsUnavailableError(
            f"cannot create a headless OpenGL context through EGL ({reason}); {EGL_HINT}"
        ) from None
    return ctx


def detach_egl() -> None:
    """Make no EGL context current on this thread (a no-op without libEGL).

    A headless EGL context left current makes Mesa's GLX refuse to make a window's context
    current (X error BadAccess, which ends the process), so windows call this first.
    """
    try:
        egl = ctypes.CDLL("libEGL.so.1")
    except OSError:
        return
    egl.eglGetCurrentDisplay.restype = ctypes.c_void_p
    egl.eglMakeCurrent.argtypes = [ctypes.c_void_p] * 4
    display = egl.eglGetCurrentDisplay()
    if display:
        egl.eglMakeCurrent(display, None, None, None)


def built(make: Callable[..., T], *args: object, **kwargs: object) -> T:
    """``make(*args, **kwargs)`` run whole (``interrupts.held``), for moderngl's contexts,
    programs and compute shaders: moderngl makes them through Python callbacks whose results
    its C code does not check, and a Ctrl-C raised in one was a segfault."""
    with interrupts.held():
        return make(*args, **kwargs)


def shader(name: str, defines: tuple[str, ...] = ()) -> str:
    """A shader file's source with ``#include "file"`` lines replaced by that file (one level)
    and a ``#define`` of each of ``defines`` after its ``#version`` line (variants of one file)."""

    def include(match: re.Match[str]) -> str:
        return shader_source(match.group(1))

    source = re.sub(r'^#include "([^"]+)"\s*$', include, shader_source(name), flags=re.MULTILINE)
    if not defines:
        return source
    version, _, body = source.partition("\n")
    return version + "\n" + "".join(f"#define {define}\n" for define in defines) + body
