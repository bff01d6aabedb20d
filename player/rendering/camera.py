"""A perspective orbit camera: framing a bounding box, orbit, zoom and pan (for the window)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from player.maths.transforms import look_at, perspective

UP = np.array([0.0, 1.0, 0.0])
#: Direction (from the target) the camera frames a scene from by default: front, right, above.
DEFAULT_VIEW = np.array([0.55, 0.45, 1.0])
#: How much of the picture's half width or height a framed box may fill (the rest is margin).
FRAME_FILL = 0.92


#: How far out a camera without a far plane zooms, in near distances.
ZOOM_OUT_NEARS = 1e7


@dataclass
class Camera:
    """Looks at ``target`` from ``distance`` along the ``yaw``/``pitch`` direction (radians)."""

    target: np.ndarray
    distance: float
    yaw: float
    pitch: float
    fov: float = 40.0
    near: float = 0.05
    far: float = 500.0
    #: How far out ``zoom`` goes when ``far`` is infinite (None: ``ZOOM_OUT_NEARS`` near
    #: distances); ``frame_view`` sets it from where it puts the camera.
    zoom_limit: float | None = None

    @classmethod
    def looking(cls, position: np.ndarray, target: np.ndarray, fov: float = 40.0) -> Camera:
        """A camera at ``position`` looking at ``target``."""
        offset = np.asarray(position, dtype=np.float64) - np.asarray(target, dtype=np.float64)
        distance = float(np.linalg.norm(offset))
        yaw = math.atan2(offset[0], offset[2])
        pitch = math.asin(float(np.clip(offset[1] / max(distance, 1e-12), -1.0, 1.0)))
        return cls(np.array(target, dtype=np.float64), distance, yaw, pitch, fov)

    @classmethod
    def framing(
        cls,
        low: np.ndarray,
        high: np.ndarray,
        fov: float = 40.0,
        aspect: float = 16 / 9,
        target: np.ndarray | None = None,
    ) -> Camera:
        """A camera from ``DEFAULT_VIEW`` that sees the whole box ``low``..``high``, as close as
        it can: each of the box's corners projects inside ``FRAME_FILL`` of the picture's half
        width and height (a bounding sphere would leave a wide, flat crowd small in the frame).
        It looks at ``target`` (default the box's centre), from as far as that needs."""
        low, high = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)
        center = (low + high) / 2.0 if target is None else np.asarray(target, dtype=np.float64)
        direction = DEFAULT_VIEW / np.linalg.norm(DEFAULT_VIEW)
        right = np.cross(-direction, UP)
        right /= np.linalg.norm(right)
        up = np.cross(right, -direction)
        corners = np.array(
            [[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])]
        )
        offsets = corners - center
        radius = max(float(np.linalg.norm(offsets, axis=1).max()), 1e-3)  # the box's, seen from center
        across, upward, towards = offsets @ right, offsets @ up, offsets @ direction
        half = math.radians(fov) / 2.0
        tan_y = math.tan(half) * FRAME_FILL
        tan_x = tan_y * aspect
        # A corner at (x, y) across the view and z towards the eye is in the picture when
        # |x| <= (distance - z) tan_x and |y| <= (distance - z) tan_y.
        fitted = float(np.max(towards + np.maximum(np.abs(across) / tan_x, np.abs(upward) / tan_y)))
        distance = max(fitted, float(towards.max()) + radius * 0.05, 1e-3 / math.sin(half))
        camera = cls.looking(center + direction * distance, center, fov)
        camera.near = max((distance - float(towards.max())) * 0.5, distance * 0.001, 1e-3)
        camera.far = distance + radius * 4.0 + 10.0
        return camera

    @property
    def position(self) -> np.ndarray:
        """World position of the eye."""
        direction = np.array(
            [
                math.cos(self.pitch) * math.sin(self.yaw),
                math.sin(self.pitch),
                math.cos(self.pitch) * math.cos(self.yaw),
            ]
        )
        return self.target + direction * self.distance

    def view(self) -> np.ndarray:
        """World-to-camera matrix."""
        return look_at(self.position, self.target, UP)

    def projection(self, aspect: float) -> np.ndarray:
        """Camera-to-clip matrix for a viewport of ``aspect`` = width / height."""
        return perspective(self.fov, aspect, self.near, self.far)

    def view_projection(self, aspect: float) -> np.ndarray:
        """World-to-clip matrix."""
        return self.projection(aspect) @ self.view()

    def orbit(self, d_yaw: float, d_pitch: float) -> None:
        """Turn around the target; the pitch stays short of straight up or down."""
        self.yaw += d_yaw
        self.pitch = float(np.clip(self.pitch + d_pitch, -1.5, 1.5))

    def zoom(self, factor: float) -> None:
        """Move towards (factor < 1) or away from the target."""
        closest = min(self.near * 2.0, self.far * 0.5)  # a scene's own near/far may be close
        closest = min(closest, self.distance)  # never pushed out from nearer than that
        # Out to half the far plane; with none (a fixed camera's), to ``zoom_limit`` or 1e7 near
        # distances, where the depth buffer still tells surfaces apart (and the matrices stay
        # finite), and never nearer than the camera already is.
        if math.isfinite(self.far):
            farthest = self.far * 0.5
        else:
            farthest = self.zoom_limit if self.zoom_limit is not None else self.near * ZOOM_OUT_NEARS
        farthest = max(farthest, self.distance)  # never jump in from beyond the limit
        self.distance = float(np.clip(self.distance * factor, closest, farthest))  # closest <= farthest

    def pan(self, dx: float, dy: float) -> None:
        """Slide target and eye sideways/up by fractions of the distance."""
        view = self.view()
        right, up = view[0, :3], view[1, :3]
        self.target = self.target + (right * dx + up * dy) * self.distance
