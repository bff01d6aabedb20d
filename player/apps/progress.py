"""Progress bars on stderr for long commands (render, fit): tqdm, drawn only on a terminal (a
log or a pipe would collect every redraw), written so that a terminal that refuses the bar
(closed, or gone) stops the bar, not the work."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterable
from typing import Any


class BarStream:
    """stderr as a progress bar writes to it: a write or flush that fails ends the bar's output,
    not the command, which had exited 1 with nothing written; anything else (``fileno``,
    ``encoding``) is stderr's."""

    def __init__(self, stream: Any) -> None:
        self.stream = stream
        self.lost = False

    def write(self, text: str) -> None:
        self._attempt(self.stream.write, text)

    def flush(self) -> None:
        self._attempt(self.stream.flush)

    def _attempt(self, call: Callable[..., object], *arguments: object) -> None:
        if self.lost:
            return
        try:
            call(*arguments)
        except OSError:
            self.lost = True

    def __getattr__(self, name: str) -> Any:
        return getattr(self.stream, name)


def say(text: str) -> None:
    """``text`` as one line on stderr, for a person watching (a notice, not a result): a stderr
    that refuses it (closed, or a terminal that has gone) drops the line, not the command (the
    warm-up notice, written from a timer thread, had ended in that thread's traceback)."""
    stream = sys.stderr
    if stream is None:
        return
    try:
        stream.write(text + "\n")
        stream.flush()
    except (OSError, ValueError):  # ValueError: a closed file object
        pass


def is_terminal(stream: Any) -> bool:
    """Whether ``stream`` is a terminal; False for none (stderr closed at start-up is None), or
    one that cannot say (it had ended ``render ... 2>&-`` with exit status 1)."""
    try:
        return bool(stream.isatty())
    except (AttributeError, OSError, ValueError):
        return False


def progress_bar(iterable: Iterable[Any] | None = None, **options: Any) -> Any:
    """A tqdm bar on stderr (``options`` as tqdm takes them; it is cleared when it closes), or
    None where stderr is not a terminal: in a log file or a pipe the bar's redraws, ``\r`` after
    ``\r``, had come out as lines ahead of a failure's one line."""
    if not is_terminal(sys.stderr):
        return None
    from tqdm import tqdm

    return tqdm(
        iterable,
        leave=False,
        file=BarStream(sys.stderr),
        dynamic_ncols=True,  # the terminal's width: tqdm measures only sys.stderr itself
        **options,
    )
