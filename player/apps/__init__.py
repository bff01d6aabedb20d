"""Command-line applications built on the library."""

from player.submodules import importing_getattr

__getattr__ = importing_getattr(__name__)
