"""A static node hierarchy (glTF nodes, BVH joints): names, parents and rest transforms.

World matrices of every node for many instances are computed one hierarchy level at a time
(a loop over depth, never over nodes or instances). Matrices follow the column-vector
convention, ``v' = M @ v``, stored as ordinary (row-major) numpy arrays: the translation is
the last column.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cached_property

import numpy as np

from player.animation.validation import all_finite, as_float_array, as_frame_array
from player.animation.world_kernel import kernel_tree, world_from_trs
from player.errors import InvalidArgumentError
from player.maths import quaternion as quat
from player.maths.transforms import decompose


def compose_matrices(translation: np.ndarray, rotation: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Local matrices T · R · S (..., 4, 4) from translations, quaternions and scales.

    Written entry by entry into one array (the arithmetic of ``quat.to_matrix3``, times the
    scale): a crowd composes hundreds of thousands of these per frame.
    """
    shape = np.broadcast_shapes(translation.shape[:-1], rotation.shape[:-1], scale.shape[:-1])
    x, y, z, w = (rotation[..., i] for i in range(4))
    with np.errstate(over="ignore", under="ignore", divide="ignore", invalid="ignore"):
        norm = np.sqrt(np.sum(rotation * rotation, axis=-1))
        s = 2.0 / (norm * norm)
    if not (np.isfinite(s) & (s > 0.0)).all():  # refused as by the world kernel (1e200 gave NaN)
        raise InvalidArgumentError(
            "a rotation quaternion has zero length (or one too large to square)", field="rotation"
        )
    xx, yy, zz = x * x * s, y * y * s, z * z * s
    xy, xz, yz = x * y * s, x * z * s, y * z * s
    wx, wy, wz = w * x * s, w * y * s, w * z * s
    sx, sy, sz = scale[..., 0], scale[..., 1], scale[..., 2]
    matrices = np.empty((*shape, 4, 4))
    for (row, column), entry, factor in (
        ((0, 0), 1.0 - (yy + zz), sx),
        ((0, 1), xy - wz, sy),
        ((0, 2), xz + wy, sz),
        ((1, 0), xy + wz, sx),
        ((1, 1), 1.0 - (xx + zz), sy),
        ((1, 2), yz - wx, sz),
        ((2, 0), xz - wy, sx),
        ((2, 1), yz + wx, sy),
        ((2, 2), 1.0 - (xx + yy), sz),
    ):
        np.multiply(entry, factor, out=matrices[..., row, column])
    matrices[..., :3, 3] = translation
    matrices[..., 3, :3] = 0.0
    matrices[..., 3, 3] = 1.0
    return matrices


def hierarchy_levels(parents: np.ndarray) -> list[np.ndarray]:
    """Node indices grouped by depth (roots first); a cycle or a bad parent index raises.

    Depths come from pointer jumping (each step doubles how far every node has looked up),
    so a deep chain costs O(N log N), not O(N × depth).
    """
    count = len(parents)
    if np.any((parents < -1) | (parents >= count)):
        node = int(np.argmax((parents < -1) | (parents >= count)))
        raise InvalidArgumentError(f"node {node} has parent {int(parents[node])}, out of range", key=node)
    depth = (parents >= 0).astype(np.int64)
    ancestor = np.array(parents, dtype=np.int64)
    for _ in range(int(np.ceil(np.log2(count + 1))) + 1):
        looking = np.flatnonzero(ancestor >= 0)
        if looking.size == 0:
            break
        above = ancestor[looking]
        depth[looking] += depth[above]  # both right-hand sides read the values of the last step
        ancestor[looking] = ancestor[above]
    if np.any(ancestor >= 0):  # still not at a root after log2(N) doublings: a cycle
        node = int(np.argmax(ancestor >= 0))
        raise InvalidArgumentError(f"node {node} is its own ancestor (the hierarchy has a cycle)", key=node)
    if count == 0:
        return []
    order = np.argsort(depth, kind="stable")
    return np.split(order, np.cumsum(np.bincount(depth))[:-1])


class Skeleton:
    """Nodes with unique names, parent indices (-1 for roots) and rest TRS.

    A node may instead carry a fixed local ``matrix`` (glTF allows it for nodes that are not
    animated); ``matrix_nodes`` marks them. The hierarchy uses the matrix itself; their rest
    TRS (what a pose reports for them) is its decomposition (``transforms.decompose``), whatever
    TRS was given.
    """

    def __init__(
        self,
        names: Sequence[str],
        parents: Sequence[int] | np.ndarray,
        translation: object = None,
        rotation: object = None,
        scale: object = None,
        matrices: dict[int, np.ndarray] | None = None,
    ) -> None:
        if isinstance(names, str) or not isinstance(names, Sequence | np.ndarray):
            raise InvalidArgumentError(
                f"names must be a sequence of node names, got {names!r}", field="names"
            )
        self.names = tuple(names)
        if not all(isinstance(name, str) for name in self.names):
            raise InvalidArgumentError("node names must be strings", field="names")
        count = len(self.names)
        if len(set(self.names)) != count:
            seen: set[str] = set()
            duplicate = next(name for name in self.names if name in seen or seen.add(name))
            raise InvalidArgumentError(f"node name {duplicate!r} is used twice", field="name")
        given = as_float_array(parents, "parents").reshape(-1)
        if np.any(given != np.round(given)) or np.any(np.abs(given) > 2**62):
            raise InvalidArgumentError("parents must be whole node indices (-1 for a root)", field="parents")
        self.parents = given.astype(np.int64)
        if len(self.parents) != count:
            raise InvalidArgumentError(f"{count} node names but {len(self.parents)} parents", field="parents")
        self.levels = hierarchy_levels(self.parents)
        self.order = np.concatenate([np.zeros(0, dtype=np.int64), *self.levels])  # parents first
        self.translation = self._rest(translation, (count, 3), 0.0, "translation")
        self.rotation = quat.normalize(self._rest(rotation, (count, 4), 0.0, "rotation", identity=True))
        self.scale = self._rest(scale, (count, 3), 1.0, "scale")
        self.local_rest = compose_matrices(self.translation, self.rotation, self.scale)
        self.matrix_nodes = np.zeros(count, dtype=bool)
        if matrices is not None and not isinstance(matrices, dict):
            raise InvalidArgumentError("matrices must map node indices to 4x4 matrices", field="matrices")
        for node, matrix in (matrices or {}).items():
            if isinstance(node, bool) or not isinstance(node, int | np.integer) or not 0 <= node < count:
                raise InvalidArgumentError(
                    f"matrices: {node!r} is not a node index (0..{count - 1})", field="matrices"
                )
            local = as_float_array(matrix, "matrices")
            if local.shape != (4, 4):
                raise InvalidArgumentError(
                    f"matrices[{node}] must be 4x4, got shape {local.shape}", field="matrices"
                )
            self.local_rest[node] = local
            self.matrix_nodes[node] = True
        if self.matrix_nodes.any():
            rest = decompose(self.local_rest[self.matrix_nodes])
            for name, part in zip(("translation", "rotation", "scale"), rest, strict=True):
                array = getattr(self, name).copy()  # never the caller's array
                array[self.matrix_nodes] = part
                setattr(self, name, array)
        self._index = {name: i for i, name in enumerate(self.names)}
        # The tree as the compiled kernel takes it (private copies, made once).
        self._kernel_tree = kernel_tree(self.order, self.parents, self.matrix_nodes, self.local_rest)
        self._check_rest_world()
        for array in (
            self.order,
            self.parents,
            self.translation,
            self.rotation,
            self.scale,
            self.local_rest,
            self.matrix_nodes,
        ):
            array.setflags(write=False)

    @staticmethod
    def _rest(
        values: object, shape: tuple[int, int], fill: float, field: str, identity: bool = False
    ) -> np.ndarray:
        """A rest-transform array of ``shape``; missing means identity (zeros / unit scale / w=1)."""
        if values is None:
            array = np.full(shape, fill)
            if identity:
                array[:, 3] = 1.0
            return array
        array = as_float_array(values, field)
        if array.shape != shape:
            raise InvalidArgumentError(
                f"rest {field} must have shape {shape}, got {array.shape}", field=field
            )
        return array

    @property
    def count(self) -> int:
        """Number of nodes."""
        return len(self.names)

    def index(self, name: str) -> int:
        """Index of the node called ``name``."""
        try:
            return self._index[name]
        except KeyError:
            raise InvalidArgumentError(f"no node named {name!r}") from None

    def has(self, name: str) -> bool:
        """True when a node is called ``name``."""
        return name in self._index

    def _trs(self, translation: object, rotation: object, scale: object) -> tuple[np.ndarray, ...]:
        """Per-node TRS as float arrays (..., N, 3 | 4 | 3), else ``InvalidArgumentError`` (float64
        arrays pass as they are: this is on every frame's path, and the kernel flags non-finite
        values)."""
        arrays = tuple(
            as_frame_array(value, name)
            for value, name in ((translation, "translation"), (rotation, "rotation"), (scale, "scale"))
        )
        for array, width, name in zip(arrays, (3, 4, 3), ("translation", "rotation", "scale"), strict=True):
            if array.ndim < 2 or array.shape[-2:] != (self.count, width):
                raise InvalidArgumentError(
                    f"{name} must be (..., {self.count}, {width}), a row for each of the {self.count} nodes, "
                    f"got shape {array.shape}",
                    field=name,
                )
        return arrays

    def local_matrices(self, translation: np.ndarray, rotation: np.ndarray, scale: np.ndarray) -> np.ndarray:
        """Local matrices (..., N, 4, 4) from per-node TRS; matrix nodes keep their fixed matrix."""
        translation, rotation, scale = self._trs(translation, rotation, scale)
        fixed = self.matrix_nodes
        if fixed.any():  # their fixed matrices replace whatever TRS they were given
            translation, rotation, scale = (
                np.where(fixed[:, None], rest, given)
                for rest, given in (
                    (self.translation, translation),
                    (self.rotation, rotation),
                    (self.scale, scale),
                )
            )
        # Checked here as the world kernel checks them: NaN rows made NaN matrices silently.
        for array, name in ((translation, "translation"), (rotation, "rotation"), (scale, "scale")):
            if not all_finite(array):
                raise InvalidArgumentError(f"{name} must be finite (found NaN or inf)", field=name)
        local = compose_matrices(translation, rotation, scale)
        if fixed.any():
            local[..., fixed, :, :] = self.local_rest[fixed]
        return local

    def overflow(self, world: np.ndarray) -> tuple[int, str] | None:
        """Of world matrices (M, nodes, 4, 4), the first of the M whose matrix of some node is
        not finite, with the reason naming that node; None when all are finite."""
        bad = ~np.isfinite(world).all(axis=(2, 3))
        if not bad.any():
            return None
        at, node = (int(i) for i in np.argwhere(bad)[0])
        return at, f"the world transform of node {node} ({self.names[node]!r}) overflows float64"

    @cached_property
    def roots(self) -> np.ndarray:
        """Each node's root (N,): which tree of the hierarchy it belongs to."""
        roots = np.arange(self.count)
        for level in self.levels[1:]:
            roots[level] = roots[self.parents[level]]
        roots.setflags(write=False)
        return roots

    def world_matrices(self, local: np.ndarray) -> np.ndarray:
        """World matrices (..., N, 4, 4): each node's parent world times its local matrix."""
        local = as_float_array(local, "local")
        if local.ndim < 3 or local.shape[-3:] != (self.count, 4, 4):
            raise InvalidArgumentError(
                f"local matrices must be (..., {self.count}, 4, 4), got shape {local.shape}", field="local"
            )
        world = local.copy()
        for level in self.levels[1:]:
            world[..., level, :, :] = world[..., self.parents[level], :, :] @ local[..., level, :, :]
        return world

    def _run_kernel(
        self,
        translation: np.ndarray,
        rotation: np.ndarray,
        scale: np.ndarray,
        base: np.ndarray | None,
        out: np.ndarray | None,
        dtype: type,
    ) -> np.ndarray:
        """Run ``world_kernel`` over every leading index: (..., N, 4, 4) float64, or the top three
        rows (..., N, 3, 4) float32."""
        translation, rotation, scale = self._trs(translation, rotation, scale)
        parts = [(translation, 3), (rotation, 4), (scale, 3)]
        leading = [array.shape[:-2] for array, _ in parts]
        if base is not None:
            base = as_frame_array(base, "base")  # the kernel flags non-finite bases
            if base.shape[-2:] != (4, 4):
                raise InvalidArgumentError(
                    f"base matrices must be (..., 4, 4), got {base.shape}", field="base"
                )
            leading.append(base.shape[:-2])
        try:
            shape = np.broadcast_shapes(*leading)
        except ValueError:
            raise InvalidArgumentError(
                f"translation, rotation, scale (and base) must have the same leading shape or 1, got "
                f"{', '.join(str(lead) for lead in leading)}",
                field="translation",
            ) from None
        count = int(np.prod(shape))

        def flat(array: np.ndarray, tail: tuple[int, ...]) -> np.ndarray:
            # Shared by every instance (no leading axes, all of size 1 or broadcast): pass it once.
            lead = array.ndim - len(tail)
            if all(array.shape[k] == 1 or array.strides[k] == 0 for k in range(lead)):
                return array[(0,) * lead].reshape(1, *tail)
            return np.broadcast_to(array, (*shape, *tail)).reshape(count, *tail)

        rows = 4 if dtype == np.float64 else 3
        result_shape = (*shape, self.count, rows, 4)
        if out is None:
            out = np.empty(result_shape, dtype=dtype)
        elif (
            not isinstance(out, np.ndarray)
            or out.shape != result_shape
            or out.dtype != dtype
            or not out.flags.c_contiguous
            or not out.flags.writeable
        ):
            raise InvalidArgumentError(
                f"out must be a writable C-contiguous {np.dtype(dtype).name} array of shape {result_shape}",
                field="out",
            )
        if count == 0:  # no instances: nothing to chain
            return out
        inputs = [flat(array, (self.count, width)) for array, width in parts]
        target = out.reshape(count, self.count, rows, 4)
        outputs = {"world": target} if dtype == np.float64 else {"gl": target}
        world_from_trs(
            *inputs,
            self._kernel_tree,
            count=count,
            base=None if base is None else flat(base, (4, 4)),
            **outputs,
        )
        return out

    def world_from_trs(
        self,
        translation: np.ndarray,
        rotation: np.ndarray,
        scale: np.ndarray,
        *,
        base: np.ndarray | None = None,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """World matrices (..., N, 4, 4) straight from per-node local TRS (unit quaternions).

        The same as ``base @ world_matrices(local_matrices(...))`` in one compiled pass (see
        ``world_kernel``): what a crowd frame runs for every character. ``base`` (..., 4, 4)
        places each instance; ``out`` is reused instead of a new array when given.
        """
        return self._run_kernel(translation, rotation, scale, base, out, np.float64)

    def gl_world_from_trs(
        self,
        translation: np.ndarray,
        rotation: np.ndarray,
        scale: np.ndarray,
        *,
        base: np.ndarray | None = None,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """``world_from_trs(...)[..., :3, :]`` in the same pass, float32: the instance rows a
        ``GpuMesh`` draws from (its top three rows; the matrices must be affine).

        The hierarchy is chained in float64; only the written result is float32.
        """
        return self._run_kernel(translation, rotation, scale, base, out, np.float32)

    def rest_world(self) -> np.ndarray:
        """World matrices (N, 4, 4) of the rest pose."""
        return self.world_matrices(self.local_rest)

    def _check_rest_world(self) -> None:
        """Refuse rest transforms that are finite alone but whose chain overflows float64 (two
        offsets of 1e308 gave a world of inf and NaN, sampled and drawn as if nothing were
        wrong): the first such node in hierarchy order is named."""
        with np.errstate(over="ignore", invalid="ignore"):
            world = self.rest_world()
        bad = ~np.isfinite(world).all(axis=(1, 2))
        if bad.any():
            node = int(next(n for n in self.order if bad[n]))
            raise InvalidArgumentError(
                f"node {node} ({self.names[node]!r}): its rest transform chained with its parents' "
                "overflows float64 (the offsets or scales are too large)",
                field="translation",
                key=node,
            )

    def __repr__(self) -> str:
        return f"Skeleton({self.count} nodes, {len(self.levels)} levels)"
