"""Compiled loops called straight through numba's entry point, without its per-call dispatch.

A numba dispatcher types every argument on every call before it picks the compiled code: at a
few instances that costs more than the loops themselves (0.4 µs of ``locate``'s call with its
13 arguments, 1.5–2 µs of each loop over channels keyed alone, whose tuples of arrays it
fingerprints). The compiled entry point takes the arguments as the one signature it was
compiled for and checks none of them: given an array of another dtype, layout or alignment it
would read it as that signature's. So a ``Direct`` is only for the sampler's per-frame path,
whose arrays it made itself or checked (``Sampler._sample``); every other caller, and the
sampler whenever an array it was handed is not plain, calls the dispatcher.
"""

from __future__ import annotations

from collections.abc import Callable

from numba.core.dispatcher import Dispatcher


class Direct:
    """One compiled loop, called through the entry point of its first call's argument types."""

    def __init__(self, dispatcher: Dispatcher) -> None:
        self.dispatcher = dispatcher
        self._signature: tuple | None = None
        self._entry: Callable | None = None

    @property
    def signature(self) -> tuple | None:
        """The numba types the entry point takes (``None`` before the first call)."""
        return self._signature

    def types_of(self, args: tuple) -> tuple:
        """The numba types the dispatcher would pick for ``args``."""
        return tuple(self.dispatcher.typeof_pyval(arg) for arg in args)

    def __call__(self, *args: object) -> object:
        """The loop on ``args``, which must have the types of every earlier call's (unchecked)."""
        entry = self._entry
        if entry is None:  # the first call: typed, compiled or loaded from numba's cache, once
            signature = self.types_of(args)
            entry = self._entry = self.dispatcher.compile(signature)
            self._signature = signature
        return entry(*args)
