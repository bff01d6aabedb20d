"""Submodules as attributes of their package, imported when first used.

``import player`` loads nothing heavy (see ``player/__init__``), so ``player.animation.channel``
is not imported until something needs it; each package's ``__getattr__`` made here imports
``package.name`` on first access, as an eager package would have had it already.
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import import_module
from types import ModuleType


def importing_getattr(package: str) -> Callable[[str], ModuleType]:
    """A module ``__getattr__`` for ``package`` that imports its submodule ``name`` on access."""

    def __getattr__(name: str) -> ModuleType:
        try:
            return import_module(f"{package}.{name}")
        except ModuleNotFoundError as failure:
            if failure.name != f"{package}.{name}":  # the submodule exists but fails to import
                raise
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None

    return __getattr__
