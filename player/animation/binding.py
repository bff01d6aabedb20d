"""Binding a compiled clip's channels to a skeleton's nodes (three.js: PropertyBinding).

The binding is index arrays built once; applying it to a pose scatters the sampled rows onto
the rest transforms of every instance at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from player.animation.clip import Clip
from player.animation.compiled_clip import CompiledClip
from player.animation.pose import Pose
from player.animation.skeleton import Skeleton
from player.errors import InvalidArgumentError


@dataclass(frozen=True)
class LocalTransforms:
    """Per-instance, per-node local TRS: translation (I, N, 3), rotation (I, N, 4), scale (I, N, 3)."""

    translation: np.ndarray
    rotation: np.ndarray
    scale: np.ndarray


def unbound_error(clip_name: str, unbound: list[str], most: int = 6) -> InvalidArgumentError:
    """The error for a clip animating nodes a skeleton lacks: the first ``most`` named, then
    how many there are in all (a clip made for another model can miss hundreds)."""
    shown = ", ".join(unbound[:most]) + (f", ... ({len(unbound)} in all)" if len(unbound) > most else "")
    return InvalidArgumentError(
        f"clip {clip_name!r} animates nodes the skeleton does not have: {shown}", field="clip"
    )


class PoseBinding:
    """Where each translation/rotation/scale row of a clip's poses goes in a skeleton.

    Channels whose target is not a node raise, unless ``strict=False`` (they are then ignored
    and listed in ``unbound``).
    """

    def __init__(self, skeleton: Skeleton, compiled: CompiledClip | Clip, strict: bool = True) -> None:
        if isinstance(compiled, Clip):  # as Sampler takes either
            compiled = compiled.compile()
        if not isinstance(skeleton, Skeleton):
            raise InvalidArgumentError(
                f"skeleton must be a Skeleton, got {type(skeleton).__name__}", field="skeleton"
            )
        if not isinstance(compiled, CompiledClip):
            raise InvalidArgumentError(
                f"the clip must be a Clip or a CompiledClip, got {type(compiled).__name__}", field="compiled"
            )
        self.skeleton = skeleton
        self.compiled = compiled
        self.unbound: list[str] = []
        self.rows: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        layout = compiled.layout
        for path, targets in (
            ("translation", layout.translation),
            ("rotation", layout.rotation),
            ("scale", layout.scale),
        ):
            bound = [(row, skeleton.index(name)) for row, name in enumerate(targets) if skeleton.has(name)]
            self.unbound += [f"{name}.{path}" for name in targets if not skeleton.has(name)]
            rows = np.array([r for r, _ in bound], dtype=np.int64)
            nodes = np.array([n for _, n in bound], dtype=np.int64)
            self.rows[path] = (rows, nodes)
        identity = np.arange(skeleton.count)
        #: Paths the clip animates for every node, rows in node order: the pose's arrays serve as is.
        self._in_order = {
            path
            for path, (_, nodes) in self.rows.items()
            if np.array_equal(nodes, identity)
            and len(getattr(layout, path)) == skeleton.count  # no unbound rows: rows are identity too
        }
        if strict and self.unbound:
            raise unbound_error(compiled.name, self.unbound)

    def local_transforms(self, pose: Pose) -> LocalTransforms:
        """Every node's local TRS for every instance: the rest pose overridden by the clip.

        Read-only where nothing needs copying: a path the clip does not animate is the rest
        pose broadcast, and one it animates for every node in order is the pose's own array.
        """
        expected = self.compiled.layout
        layout = getattr(pose, "layout", None)
        if not isinstance(pose, Pose) or (layout is not expected and layout != expected):
            raise InvalidArgumentError(
                f"the pose must be sampled from clip {self.compiled.name!r}, the clip this binding "
                f"is for (got a {type(pose).__name__} of other channels)",
                field="pose",
            )
        count = pose.count
        skeleton = self.skeleton
        result = []
        for path, rest in (
            ("translation", skeleton.translation),
            ("rotation", skeleton.rotation),
            ("scale", skeleton.scale),
        ):
            rows, nodes = self.rows[path]
            sampled = getattr(pose, path)
            if len(nodes) == 0:
                values = np.broadcast_to(rest, (count, *rest.shape))
            elif path in self._in_order:
                values = sampled
            else:
                values = np.repeat(rest[None], count, axis=0)
                values[:, nodes] = sampled[:, rows]
            result.append(values)
        return LocalTransforms(*result)

    def world_matrices(
        self, pose: Pose, *, base: np.ndarray | None = None, out: np.ndarray | None = None
    ) -> np.ndarray:
        """World matrices (I, N, 4, 4) of every node of every instance (``base``: placements)."""
        local = self.local_transforms(pose)
        return self.skeleton.world_from_trs(
            local.translation, local.rotation, local.scale, base=base, out=out
        )

    def gl_matrices(
        self, pose: Pose, *, base: np.ndarray | None = None, out: np.ndarray | None = None
    ) -> np.ndarray:
        """``world_matrices(pose)[..., :3, :]`` as float32 in one pass: the rows an instanced
        draw uploads (``GpuMesh`` instance rows)."""
        local = self.local_transforms(pose)
        return self.skeleton.gl_world_from_trs(
            local.translation, local.rotation, local.scale, base=base, out=out
        )
