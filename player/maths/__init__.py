"""Curve and rotation mathematics: polynomials, Bézier, Hermite, quaternions (numpy, float64)."""

from player.submodules import importing_getattr

__getattr__ = importing_getattr(__name__)
