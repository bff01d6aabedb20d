"""Rendering with moderngl: one renderer for windows and headless frames."""

from player.submodules import importing_getattr

__getattr__ = importing_getattr(__name__)
