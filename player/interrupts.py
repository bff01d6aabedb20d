"""Ctrl-C and SIGTERM that are never lost and never break a step in half.

numba loads its cached machine code through ctypes callbacks (llvmlite), and a
``KeyboardInterrupt`` raised inside such a callback is printed as "Exception ignored ..." and
dropped: a render interrupted while its loops loaded ran on to the end and exited 0. The
command's handler therefore also records the interrupt, the unraisable-exception hook keeps
that record silently, and ``check`` raises it again at the next frame. Worse, the dropped
callback leaves numba's library without its machine code, and numba then writes through the
null address of a symbol it never got (``set_env``): a segfault. So while llvmlite's
execution engine runs (where LLVM calls those callbacks), signals are only recorded too; the
rest of numba's compiling stays interruptible (a first run compiles for about 10 s).

moderngl's C code calls back into Python while it builds a program (``_moderngl.make_uniform``
and the like) and stores what the callback returns without checking it: an exception raised
there by the handler is a NULL pointer and a segfault (moderngl 5.13). While any moderngl frame
is on the stack, the handlers only record the signal, and ``check`` raises it later (every
frame, and before the command publishes or returns). Steps that must not be cut in half run
under ``held``, which raises a signal that came during the step once the step is done (a second
one at once): starting ffmpeg (an interrupt inside ``subprocess.Popen`` left it running
unwatched, and it wrote the temporary MP4 again after the sink had removed it), creating a
temporary file and recording it, and moderngl's contexts and programs
(``player.rendering.context.built``), also for callers of the library without these handlers.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

#: Exit statuses of a Ctrl-C (128 + SIGINT) and a SIGTERM (128 + SIGTERM).
INTERRUPTED = 128 + signal.SIGINT
TERMINATED = 128 + signal.SIGTERM


class Terminated(BaseException):
    """SIGTERM arrived: unwinds like Ctrl-C, so half-written outputs are removed on the way."""


class _Pending:
    """Whether a Ctrl-C (or SIGTERM: ``terminated``) has come that no exception has reported yet,
    and how many ``held`` steps are running."""

    interrupted = False
    terminated = False
    holding = 0


#: Modules (and packages) whose C code calls back into Python without checking for an
#: exception: moderngl (its wrappers are on the stack below every callback: ``_moderngl``'s
#: helpers, glcontext's loader, whatever they call), and llvmlite's execution engine (LLVM's
#: object cache calls numba back through ctypes, which drops an exception there and returns no
#: machine code). An interrupt that comes under one of their frames is only recorded.
CALLED_FROM_C = ("moderngl", "_moderngl", "glcontext", "llvmlite.binding.executionengine")


def _raise_now(frame: FrameType | None, again: bool) -> bool:
    """Whether a signal that came at ``frame`` is raised there: not under a ``CALLED_FROM_C``
    module's frame (from ``frame`` down); inside a ``held`` step only when it comes ``again``
    (a second signal: the way out of a step that hangs)."""
    while frame is not None:
        module = str(frame.f_globals.get("__name__", ""))
        if any(module == name or module.startswith(name + ".") for name in CALLED_FROM_C):
            return False
        frame = frame.f_back
    return again or not _Pending.holding


def _on_sigint(signum: int, frame: FrameType | None) -> None:
    again, _Pending.interrupted = _Pending.interrupted, True
    if _raise_now(frame, again):
        raise KeyboardInterrupt


def on_sigterm(signum: int, frame: FrameType | None) -> None:
    """The SIGTERM handler: raise ``Terminated`` (and keep it for ``check``, as for Ctrl-C),
    or only keep it for later (``_raise_now``)."""
    again, _Pending.interrupted, _Pending.terminated = _Pending.interrupted, True, True
    if _raise_now(frame, again):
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


def _in_main_thread() -> bool:
    """Signals reach only the main thread: elsewhere there is nothing to handle or hold."""
    return threading.current_thread() is threading.main_thread()


def install() -> None:
    """Use this module's handling for the process (the ``player`` command does, first thing):
    SIGINT and SIGTERM where Python's defaults are in place (an ignored SIGTERM stays ignored),
    and the unraisable-exception hook; only in the main thread, the only one signals reach."""
    if _in_main_thread():
        _take_over()


def _take_over() -> tuple[bool, bool, Any]:
    """Install the handlers where the defaults are in place: whether SIGINT's and SIGTERM's were
    replaced, and the unraisable hook that was in place (to restore)."""
    hook = sys.unraisablehook
    sigint = signal.getsignal(signal.SIGINT) is signal.default_int_handler
    if sigint:
        signal.signal(signal.SIGINT, _on_sigint)
        sys.unraisablehook = _unraisable(hook)
    sigterm = signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
    if sigterm:
        signal.signal(signal.SIGTERM, on_sigterm)
    return sigint, sigterm, hook


def _give_back(sigint: bool, sigterm: bool, hook: Any) -> None:
    """Undo ``_take_over``."""
    if sigint:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        sys.unraisablehook = hook
    if sigterm:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


@contextmanager
def handling() -> Iterator[None]:
    """``install`` for the block only (the defaults come back after it): the command line run
    in-process (``player.apps.cli.main``)."""
    if not _in_main_thread():
        yield
        return
    taken = _take_over()
    try:
        yield
    finally:
        _give_back(*taken)


def ignore_from_now() -> None:
    """Ignore SIGINT and SIGTERM from now on where this module handles them (the command, done
    and reported, is exiting); only in the main thread."""
    if not _in_main_thread():
        return
    if signal.getsignal(signal.SIGINT) is _on_sigint:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    if signal.getsignal(signal.SIGTERM) is on_sigterm:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)


def pending() -> bool:
    """True once a Ctrl-C or SIGTERM has come (until ``clear``)."""
    return _Pending.interrupted


def kept() -> BaseException | None:
    """The exception a Ctrl-C or SIGTERM that came and is not reported yet stands for, or None."""
    if _Pending.terminated:
        return Terminated()
    return KeyboardInterrupt() if _Pending.interrupted else None


def check() -> None:
    """Raise ``KeyboardInterrupt`` (``Terminated``) if a Ctrl-C (SIGTERM) came and was kept or
    swallowed on its way."""
    stop = kept()
    if stop is not None:
        raise stop


def stop_for(failure: BaseException) -> BaseException | None:
    """What a command that ended in ``failure`` reports instead of it: ``failure`` itself when it
    is a Ctrl-C or SIGTERM, one kept before it (the failure is often its wreckage), else None."""
    if isinstance(failure, KeyboardInterrupt | Terminated):
        return failure
    return kept()


@contextmanager
def held() -> Iterator[None]:
    """Run the block whole: a Ctrl-C or SIGTERM that comes inside it is raised when it ends (a
    second one at once). Where nobody handles Ctrl-C (Python's default handler: the API used
    directly), this module's handler is put in for the block, and the Ctrl-C it kept is raised
    and forgotten at the end, also in place of an exception from the block. Signals reach only
    the main thread, so elsewhere this holds nothing."""
    if not _in_main_thread():
        yield
        return
    own = signal.getsignal(signal.SIGINT) is signal.default_int_handler
    if own:
        signal.signal(signal.SIGINT, _on_sigint)
    _Pending.holding += 1
    try:
        yield
    finally:
        _Pending.holding -= 1
        if own:
            signal.signal(signal.SIGINT, signal.default_int_handler)
            stop = kept()
            if stop is not None:  # nobody else will report it
                clear()
                raise stop
    if not _Pending.holding:
        check()


@contextmanager
def final() -> Iterator[None]:
    """The command's last output step, run whole (``held``). Once it has succeeded the command's
    work is done and in place, so a signal that came during it, or comes later, stops nothing:
    it is dropped, and further ones are ignored (``ignore_from_now``). Should the step fail,
    this is ``held``."""
    with held():
        yield
        ignore_from_now()
        clear()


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
