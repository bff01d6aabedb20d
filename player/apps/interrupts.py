"""Ctrl-C that cannot be lost on the way.

numba loads its cached machine code through ctypes callbacks (llvmlite), and a
``KeyboardInterrupt`` raised inside such a callback is printed as "Exception ignored ..." and
dropped: a render interrupted while its loops loaded ran on to the end and exited 0. The
command's handler therefore also records the interrupt, the unraisable-exception hook keeps
that record silently, and ``check`` raises it again at the next frame.
"""

from __future__ import annotations

import signal
import sys
import threading
from types import FrameType
from typing import Any

#: Exit statuses of a Ctrl-C (128 + SIGINT) and a SIGTERM (128 + SIGTERM).
INTERRUPTED = 128 + signal.SIGINT
TERMINATED = 128 + signal.SIGTERM


class Terminated(BaseException):
    """SIGTERM arrived: unwinds like Ctrl-C, so half-written outputs are removed on the way."""


class _Pending:
    """Whether a Ctrl-C (or SIGTERM: ``terminated``) has come that no exception has reported yet."""

    interrupted = False
    terminated = False


def _on_sigint(signum: int, frame: FrameType | None) -> None:
    _Pending.interrupted = True
    raise KeyboardInterrupt


def on_sigterm(signum: int, frame: FrameType | None) -> None:
    """The SIGTERM handler: raise ``Terminated`` (and keep it for ``check``, as for Ctrl-C)."""
    _Pending.interrupted = _Pending.terminated = True
    raise Terminated


def _unraisable(previous: Any) -> Any:
    def hook(info: Any) -> None:
        if isinstance(info.exc_value, KeyboardInterrupt):  # swallowed by a callback: kept for check()
            _Pending.interrupted = True
            return
        if _Pending.interrupted:  # the wreckage of what the interrupt broke off (llvmlite's
            return  # half-built objects failing in __del__): the one line says it all
        previous(info)

    return hook


def install() -> None:
    """Use this module's Ctrl-C handling for the process (the ``player`` command does, first
    thing), where Python's default handler is in place and in the main thread."""
    if threading.current_thread() is not threading.main_thread():
        return
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _on_sigint)
        sys.unraisablehook = _unraisable(sys.unraisablehook)
    handle_sigterm()


def handle_sigterm() -> bool:
    """Make SIGTERM unwind like Ctrl-C (``on_sigterm``) where nobody chose otherwise (an
    ignored SIGTERM stays ignored), and only in the main thread (the only one signals reach);
    True when this call installed the handler."""
    if threading.current_thread() is not threading.main_thread():
        return False
    if signal.getsignal(signal.SIGTERM) != signal.SIG_DFL:
        return False
    signal.signal(signal.SIGTERM, on_sigterm)
    return True


def pending() -> bool:
    """True once a Ctrl-C or SIGTERM has come (until ``clear``)."""
    return _Pending.interrupted


def terminated() -> bool:
    """True once a SIGTERM has come (until ``clear``)."""
    return _Pending.terminated


def check() -> None:
    """Raise ``KeyboardInterrupt`` (``Terminated``) if a Ctrl-C (SIGTERM) came and was
    swallowed on its way."""
    if _Pending.terminated:
        raise Terminated
    if _Pending.interrupted:
        raise KeyboardInterrupt


def clear() -> None:
    """Forget a Ctrl-C or SIGTERM once it has been reported."""
    _Pending.interrupted = _Pending.terminated = False


def stopped(stop: BaseException) -> int:
    """Report a Ctrl-C (``KeyboardInterrupt``) or SIGTERM (``Terminated``) in its one line on
    stderr, forget it, and return the exit status (``INTERRUPTED`` or ``TERMINATED``)."""
    clear()
    if isinstance(stop, Terminated):
        sys.stderr.write("player: terminated\n")
        return TERMINATED
    sys.stderr.write("player: interrupted\n")
    return INTERRUPTED
