"""Keyframe channels, rotation channels, clips and the per-instance sampler."""

from player.submodules import importing_getattr

__getattr__ = importing_getattr(__name__)
