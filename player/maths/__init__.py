"""Curve and rotation mathematics: polynomials, Bézier, Hermite, quaternions (numpy, float64)."""
