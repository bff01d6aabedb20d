"""The ANIMATE pass written out for one packed clip: its tables as constants, straight-line code.

The loop pass of ``animate.comp`` reads every channel header and node from storage buffers and
keeps the parents' matrices in arrays indexed at run time. Generated for one clip, the headers
and the node table become constants the compiler folds in, each lane and node matrix gets its
own variable, and the pass writes only the outputs asked for (``Outputs``), including a mesh's
instance rows straight from the hierarchy, so no rows pass has to read the world matrices back.
On llvmpipe this made the crowd update about three times faster. The helpers it calls
(``map_time``, ``find_span``, ``evaluate``, ``rotation_scale``) are the loop pass's own.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

#: Lanes + nodes up to which clips get a generated pass; larger ones keep the loop pass, whose
#: compile time does not grow with the clip.
GENERATED_LIMIT = 64
#: Key tracks of up to this many keys find their span by comparisons with constants (no loads).
COMPARED_KEYS = 32
#: Storage-buffer binding of the first mesh's instance rows written by the generated pass.
ROWS_FIRST = 14
#: Storage blocks the generated pass may use besides the rows it writes: times, key times,
#: key data, buckets, placement, slots and world (pose is only written without rows).
BASE_BLOCKS = 7


@dataclass(frozen=True)
class Outputs:
    """What a generated pass writes: lane values, world matrices, and instance rows of meshes.

    ``rows`` holds, per mesh, the nodes it is drawn at; mesh i's rows buffer is bound at
    ``ROWS_FIRST + i`` and receives instance row ``slot * len(nodes) + j`` for its node j: the
    top three rows of placement × world (the tints have a buffer of their own, written once
    by the TINTS pass). Without ``world`` (skeleton space) the placements are folded into the
    roots' transforms instead of multiplying every row.
    """

    pose: bool = False
    world: bool = True
    rows: tuple[tuple[int, ...], ...] = ()


def _float(value: float) -> str:
    """A GLSL literal that reads back as exactly this float32."""
    value = float(np.float32(value))
    if not np.isfinite(value):
        raise ValueError(f"cannot write {value} into a shader")
    return repr(value)


def _vector(kind: str, values: Iterable[float]) -> str:
    """``vec3(...)``/``vec4(...)`` of float32 literals."""
    return f"{kind}({', '.join(_float(v) for v in values)})"


def _ivec4(values: Iterable[int]) -> str:
    """``ivec4(...)`` of integers."""
    return f"ivec4({', '.join(str(int(v)) for v in values)})"


def _double(value: float) -> str:
    """A GLSL double literal that reads back as exactly this float64."""
    if not np.isfinite(value):
        raise ValueError(f"cannot write {value} into a shader")
    return f"{float(value)!r}LF"


def _channel(header: np.void) -> str:
    """A channel header (``lanes.CHANNEL_DTYPE``) as a GLSL ``Channel`` constant."""
    parts = [_ivec4(header["info"]), _ivec4(header["modes"]), _vector("vec4", header["range"])]
    parts.append(f"dvec2({', '.join(_double(v) for v in header['ends'])})")
    parts += [_vector("vec4", header[name]) for name in ("slope_pre", "slope_post", "delta")]
    parts.append(_ivec4(header["track"]))
    for name in ("delta64", "slope_pre64", "slope_post64"):
        parts.append(f"dvec4({', '.join(_double(v) for v in header[name])})")
    return f"Channel({', '.join(parts)})"


def _rows_blocks(count: int) -> list[str]:
    """The storage blocks of ``count`` meshes' instance rows, at ``ROWS_FIRST`` on."""
    lines = []
    for index in range(count):
        block = f"Rows{index} {{ vec4 rows{index}[]; }}"
        lines.append(f"layout(std430, binding = {ROWS_FIRST + index}) writeonly buffer {block};")
    return lines


def _affine_rows(linear: str, offset: str) -> list[str]:
    """The three top rows (vec4 expressions) of the affine matrix [``linear`` | ``offset``]."""
    return [f"vec4({linear}[0].{a}, {linear}[1].{a}, {linear}[2].{a}, {offset}.{a})" for a in "xyz"]


def _matrix_rows(model: str) -> list[str]:
    """The three top rows (vec4 expressions) of the mat4 ``model``."""
    return [f"vec4({', '.join(f'{model}[{c}].{a}' for c in range(4))})" for a in "xyz"]


def _row_stores(index: int, nodes: tuple[int, ...], column: int, rows: list[str]) -> list[str]:
    """Three vec4 stores: ``rows`` as the instance's row for ``nodes[column]`` of mesh ``index``."""
    at = f"(slots[instance] * {len(nodes)} + {column}) * 3"
    # Three whole vec4 stores: llvmpipe's cost is per store, whatever its width.
    return [f"    rows{index}[{at} + {r}] = {row};" for r, row in enumerate(rows)]


#: The start of every generated ``main``: one invocation per instance.
_MAIN_START = [
    "void main() {",
    "    int instance = invocation_index();",
    "    if (instance >= u_count) {",
    "        return;",
    "    }",
]


def _declarations(outputs: Outputs) -> list[str]:
    """The storage blocks of the outputs (every declared block counts against the limit)."""
    lines = []
    if outputs.pose:
        lines.append("layout(std430, binding = 5) writeonly buffer Pose { vec4 pose[]; };")
    if outputs.world:
        lines.append("layout(std430, binding = 6) writeonly buffer World { vec4 world[]; };")
    if not outputs.rows:
        return lines
    lines += [
        "layout(std430, binding = 7) readonly buffer Placement { mat4 placement[]; };",
        "layout(std430, binding = 9) readonly buffer Slots { int slots[]; };",
    ]
    return lines + _rows_blocks(len(outputs.rows))


class _Lanes:
    """Each lane's evaluation, written once where first needed, after its key track's mapping.

    Lanes are evaluated next to the node that uses them, and only if something reads them
    (a node, or the pose output). A track of few keys finds its span by comparing the time
    with its key times as constants; longer ones search the bucket grid (``find_span``).
    """

    def __init__(self, headers: np.ndarray, key_times: np.ndarray, pose: bool) -> None:
        self.headers, self.key_times, self.pose = headers, key_times, pose
        self.tracks: list[int] = []  # the first lane of each lane's key track
        for lane, header in enumerate(headers):
            self.tracks.append(self.tracks[-1] if lane and header["track"][0] else lane)
        self.done: set[int] = set()
        self.mapped: set[int] = set()

    def _span(self, lane: int) -> str:
        """The GLSL expression of the span of ``local<lane>`` on ``lane``'s keys (``find_span``):
        for few keys, comparisons of the float64 local time with the key times as constants."""
        first, count = int(self.headers[lane]["info"][1]), int(self.headers[lane]["info"][2])
        if count > COMPARED_KEYS:
            return f"find_span(CHANNEL{lane}, local{lane})"
        keys = self.key_times[first + 1 : first + count]  # key k <= t counts k: the span, padding included
        return " + ".join(f"int(local{lane}.exact >= {_double(k)})" for k in keys) or "0"

    def need(self, *lanes: int) -> list[str]:
        """The lines that evaluate ``lanes`` (-1: none) not evaluated yet."""
        lines = []
        for lane in lanes:
            if lane < 0 or lane in self.done:
                continue
            track = self.tracks[lane]
            if track not in self.mapped:
                lines.append(f"    Local local{track} = map_time(t, CHANNEL{track});")
                lines.append(f"    int span{track} = {self._span(track)};")
                lines.append(f"    float u{track} = span_u(CHANNEL{track}, local{track}, span{track});")
                self.mapped.add(track)
            value = f"evaluate(CHANNEL{lane}, local{track}, span{track}, u{track})"
            lines.append(f"    vec4 lane{lane} = {value};")
            if self.pose:
                lines.append(f"    pose[instance * {len(self.headers)} + {lane}] = lane{lane};")
            self.done.add(lane)
        return lines


def _node(row: np.void, placed: bool) -> list[str]:
    """One node's world transform (``linear<n>``, ``offset<n>``) from its parent's and its local TRS.

    ``placed``: a root's transform starts from the instance's (affine) placement.
    """
    parent, translation, rotation, scale = (int(v) for v in row["links"])
    node, fixed = int(row["flags"][0]), int(row["flags"][1])
    if fixed:
        columns = np.asarray(row["local_rest"]).reshape(4, 4)  # column-major
        linear = _vector("mat3", columns[:3, :3].reshape(-1))
        offset = _vector("vec3", columns[3, :3])
    else:
        offset = f"lane{translation}.xyz" if translation >= 0 else _vector("vec3", row["translation"][:3])
        quaternion = f"lane{rotation}" if rotation >= 0 else _vector("vec4", row["rotation"])
        size = f"lane{scale}.xyz" if scale >= 0 else _vector("vec3", row["scale"][:3])
        linear = f"rotation_scale({quaternion}, {size})"
    lines = [f"    mat3 linear{node} = {linear};", f"    vec3 offset{node} = {offset};"]
    if parent >= 0:
        lines.append(f"    offset{node} = linear{parent} * offset{node} + offset{parent};")
        lines.append(f"    linear{node} = linear{parent} * linear{node};")
    elif placed:
        lines.append(f"    offset{node} = mat3(placement_matrix) * offset{node} + placement_matrix[3].xyz;")
        lines.append(f"    linear{node} = mat3(placement_matrix) * linear{node};")
    return lines


def _writes(node: int, node_count: int, outputs: Outputs, placed: bool) -> list[str]:
    """The stores of one node's world rows and of the instance rows of meshes drawn at it.

    ``placed``: the node's transform already includes the placement.
    """
    lines = []
    m, p = f"linear{node}", f"offset{node}"
    if outputs.world:
        row = f"instance * {3 * node_count} + {3 * node}"
        lines += [f"    world[{row} + {axis}] = {value};" for axis, value in enumerate(_affine_rows(m, p))]
    for index, nodes in enumerate(outputs.rows):
        for column, drawn in enumerate(nodes):
            if drawn != node:
                continue
            if placed:
                lines += _row_stores(index, nodes, column, _affine_rows(m, p))
                continue
            model = f"model{index}_{column}"
            lines.append(
                f"    mat4 {model} = placement_matrix * mat4(vec4({m}[0], 0.0), vec4({m}[1], 0.0), "
                f"vec4({m}[2], 0.0), vec4({p}, 1.0));"
            )
            lines += _row_stores(index, nodes, column, _matrix_rows(model))
    return lines


def animate_main(headers: np.ndarray, key_times: np.ndarray, nodes: np.ndarray, outputs: Outputs) -> str:
    """GLSL after ``animate.comp`` (compiled with GENERATED_MAIN): constants and ``main``.

    ``headers`` and ``key_times`` are ``lanes.pack_lanes``'s, ``nodes`` is ``lanes.node_table``
    (topological order); every node index, key and lane in them must be in range.
    """
    lines = _declarations(outputs)
    key_times = np.asarray(key_times["time"], dtype=np.float64)
    lines += [f"const Channel CHANNEL{lane} = {_channel(header)};" for lane, header in enumerate(headers)]
    lines += [*_MAIN_START, "    double t = times[instance];"]
    placed = not outputs.world
    if outputs.rows:
        lines.append("    mat4 placement_matrix = placement[instance];")
    lanes = _Lanes(headers, key_times, outputs.pose)
    for row in nodes:
        if not row["flags"][1]:
            lines += lanes.need(*(int(v) for v in row["links"][1:]))
        lines += _node(row, placed)
        lines += _writes(int(row["flags"][0]), len(nodes), outputs, placed)
    if outputs.pose:
        lines += lanes.need(*range(len(headers)))
    lines.append("}")
    return "\n".join(lines) + "\n"


def rows_main(node_count: int, rows: tuple[tuple[int, ...], ...]) -> str:
    """GLSL after ``animate.comp`` (PASS_ROWS with GENERATED_MAIN): meshes' rows from world matrices.

    One invocation per instance writes the rows of every mesh in ``rows`` (per mesh, the
    nodes it is drawn at; mesh i bound at ``ROWS_FIRST + i``), as ``Outputs.rows`` does, but
    from the world matrices an ANIMATE pass wrote: one dispatch for the meshes past the
    ANIMATE pass's storage-block limit instead of one each.
    """
    lines = _rows_blocks(len(rows))
    lines += [*_MAIN_START, "    mat4 placement_matrix = placement[instance];"]
    for node in sorted({node for nodes in rows for node in nodes}):
        world = f"world_matrix(instance * {node_count} + {node})"
        lines.append(f"    mat4 model{node} = placement_matrix * {world};")
    for index, nodes in enumerate(rows):
        for column, node in enumerate(nodes):
            lines += _row_stores(index, nodes, column, _matrix_rows(f"model{node}"))
    lines.append("}")
    return "\n".join(lines) + "\n"
