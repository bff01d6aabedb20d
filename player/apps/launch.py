"""The ``player`` command's entry point: the command line is imported inside its Ctrl-C handling.

Importing it loads numpy, numba, moderngl and the rest (about a second); a Ctrl-C then printed
a traceback from inside the imports. Here it is one line and exit status 130, as it is later.
(Where the interrupt passed through a C extension, Python itself may end the process by
SIGINT after that line; a shell reports 130 for that too.)
"""

from __future__ import annotations

from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``player.apps.cli.main``, importing it first."""
    from player import interrupts

    interrupts.install()
    try:
        from player.apps.cli import main as run

        interrupts.check()
    except Exception:
        if not interrupts.pending():  # a real failure to import: show it
            raise
        # Ctrl-C inside a C extension's import can surface as another error (numpy: "could not
        # import module 'datetime'"): it was the interrupt all the same.
        return interrupts.stopped(interrupts.Terminated() if interrupts.terminated() else KeyboardInterrupt())
    except (KeyboardInterrupt, interrupts.Terminated) as stop:
        return interrupts.stopped(stop)
    return run(argv)
