"""A sampled pose: every channel of a clip evaluated for N instances, grouped by kind."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from player.animation.clip import ROTATION, SCALE, TRANSLATION
from player.errors import InvalidArgumentError


@dataclass(frozen=True)
class ScalarColumns:
    """Where one free (non-TRS) channel sits in ``Pose.scalars``: columns ``start:stop``."""

    target: str
    path: str
    start: int
    stop: int
    is_scalar: bool


@dataclass(frozen=True)
class PoseLayout:
    """Which node each pose row belongs to; built once per compiled clip and shared."""

    translation: tuple[str, ...]
    rotation: tuple[str, ...]
    scale: tuple[str, ...]
    scalar_columns: tuple[ScalarColumns, ...]

    @property
    def scalar_width(self) -> int:
        """Total number of columns of ``Pose.scalars``."""
        return self.scalar_columns[-1].stop if self.scalar_columns else 0

    @property
    def targets(self) -> Mapping[str, tuple[str, ...]]:
        """Node names per row: ``translation``, ``rotation``, ``scale``, and per column ``scalars``."""
        per_column = tuple(c.target for c in self.scalar_columns for _ in range(c.start, c.stop))
        return {
            TRANSLATION: self.translation,
            ROTATION: self.rotation,
            SCALE: self.scale,
            "scalars": per_column,
        }


@dataclass(frozen=True, eq=False)
class Pose:
    """Sampled values for N instances.

    ``translation`` (N, Ct, 3), ``rotation`` (N, Cr, 4) unit x, y, z, w, ``scale`` (N, Cs, 3),
    ``scalars`` (N, W) holding every other channel's components side by side; ``targets``
    names the node of each row (and of each scalar column).
    """

    translation: np.ndarray
    rotation: np.ndarray
    scale: np.ndarray
    scalars: np.ndarray
    layout: PoseLayout

    @property
    def count(self) -> int:
        """Number of instances N."""
        return self.translation.shape[0]

    @property
    def targets(self) -> Mapping[str, tuple[str, ...]]:
        """Node names per row of each array (see ``PoseLayout.targets``)."""
        return self.layout.targets

    def get(self, target: str, path: str) -> np.ndarray:
        """One channel's values for all instances: (N, D), or (N,) for a scalar channel."""
        rows = {
            TRANSLATION: (self.layout.translation, self.translation),
            ROTATION: (self.layout.rotation, self.rotation),
            SCALE: (self.layout.scale, self.scale),
        }
        if path in rows:
            names, values = rows[path]
            if target in names:
                return values[:, names.index(target)]
        for columns in self.layout.scalar_columns:
            if columns.target == target and columns.path == path:
                block = self.scalars[:, columns.start : columns.stop]
                return block[:, 0] if columns.is_scalar else block
        raise InvalidArgumentError(f"the pose has no channel for {target}.{path}", field="path")
