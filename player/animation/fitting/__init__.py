"""Curve fitting: raw samples (BVH, baked clips) → as few cubic Hermite keys as a tolerance allows.

``fit_vector`` / ``fit_rotation`` fit one channel, ``fit_clip`` a whole clip with a
``FitReport``; ``rdp_decimate_*`` are the linear-key (ozz-style) baseline. The error bound
holds at every raw sample: it is verified on the finished channel, not assumed from the fit.
"""

from player.animation.fitting.clips import (
    DEGREES,
    UNITS,
    ChannelFitReport,
    FitReport,
    fit_clip,
    format_report,
    raw_samples,
)
from player.animation.fitting.curves import (
    CUT_RATIO,
    FittedCurve,
    detect_cuts,
    fit_rotation,
    fit_rotation_curve,
    fit_vector,
    fit_vector_curve,
    rotation_errors,
    vector_errors,
)
from player.animation.fitting.rdp import rdp_decimate_rotation, rdp_decimate_vector

__all__ = [
    "CUT_RATIO",
    "DEGREES",
    "UNITS",
    "ChannelFitReport",
    "FitReport",
    "FittedCurve",
    "detect_cuts",
    "fit_clip",
    "fit_rotation",
    "fit_rotation_curve",
    "fit_vector",
    "fit_vector_curve",
    "format_report",
    "raw_samples",
    "rdp_decimate_rotation",
    "rdp_decimate_vector",
    "rotation_errors",
    "vector_errors",
]

from player.submodules import importing_getattr

__getattr__ = importing_getattr(__name__)
