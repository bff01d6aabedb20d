"""The ``player`` command's entry point: the command line is imported inside its Ctrl-C handling.

Importing it loads numpy, numba, moderngl and the rest (about a second); a Ctrl-C then printed
a traceback from inside the imports. Here it is one line and exit status 130, as it is later.
(Where the interrupt passed through a C extension, Python itself may end the process by
SIGINT after that line; a shell reports 130 for that too.)
"""

from __future__ import annotations

import sys
from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``player.apps.cli.main``, importing it first; then ignore SIGINT and SIGTERM.

    The command has finished and said so: a signal from then on must not change that. Python
    puts the default handlers back while it exits (a few tenths of a second), and one arriving
    then killed a finished command (exit -2 with its output complete). Ignored, it stays ignored.
    """
    try:
        from player import interrupts
    except KeyboardInterrupt:  # a Ctrl-C before the handlers are in place: the same one line
        sys.stderr.write("player: interrupted\n")
        return 130  # interrupts.INTERRUPTED (importing signal here would widen the window)

    status = _run(argv)
    interrupts.ignore_from_now()
    return status


def _run(argv: Sequence[str] | None) -> int:
    """``main`` until the command's exit status."""
    from player import interrupts

    interrupts.install()
    try:
        from player.apps.cli import main as run

        interrupts.check()
    except BaseException as failure:
        # Ctrl-C inside a C extension's import can surface as another error (numpy: "could not
        # import module 'datetime'"): it was the interrupt all the same.
        stop = interrupts.stop_for(failure)
        if stop is None:  # a real failure to import: show it
            raise
        return interrupts.stopped(stop)
    return run(argv)
