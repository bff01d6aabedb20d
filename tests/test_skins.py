"""glTF skins, CPU side: parsing, joint matrices and the reference skinner, checked independently.

Expected values come from the raw file bytes (struct/numpy, not the reader's accessor module),
forward kinematics written here from the node TRS (scipy Rotation), the spec's LINEAR and
slerp interpolation (scipy Slerp), and the linear blend skinning formula done by hand.
Synthetic files (a triangle with two joints) cover the vertex attribute formats and errors.
"""

from __future__ import annotations

import base64
import json
import struct
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

import player
from player.animation.binding import PoseBinding
from player.animation.skinning import Skin, blend_matrices, joint_matrices, skin_vertices
from player.apps.render import render_images
from player.errors import GltfFormatError, InvalidArgumentError
from player.loaders.gltf import GltfModel, load_gltf
from player.rendering.scene_stage import crowd_stage
from player.rendering.stage import Stage

SAMPLES = Path(__file__).resolve().parents[1].parent / "shared" / "samples"
GLTF = SAMPLES / "gltf"
MODELS = ("RiggedSimple", "CesiumMan", "Fox")
UBYTE, USHORT, FLOAT = 5121, 5123, 5126
DTYPES = {5120: "<i1", UBYTE: "<u1", 5122: "<i2", USHORT: "<u2", 5125: "<u4", FLOAT: "<f4"}
SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def sample_path(name: str) -> Path:
    return GLTF / name / "glTF-Binary" / f"{name}.glb"


class RawGlb:
    """An independent GLB reader for the tests: JSON and BIN chunks, accessors via numpy strides."""

    def __init__(self, path: Path) -> None:
        data = path.read_bytes()
        magic, _, _ = struct.unpack_from("<4sII", data, 0)
        assert magic == b"glTF"
        json_length, _ = struct.unpack_from("<II", data, 12)
        self.json: dict[str, Any] = json.loads(data[20 : 20 + json_length])
        bin_length, _ = struct.unpack_from("<II", data, 20 + json_length)
        self.binary = data[28 + json_length : 28 + json_length + bin_length]

    def accessor(self, index: int) -> np.ndarray:
        """(count, n) raw components; MAT4 as (count, 4, 4) row-major (the file is column-major)."""
        accessor = self.json["accessors"][index]
        assert "sparse" not in accessor
        view = self.json["bufferViews"][accessor["bufferView"]]
        dtype = np.dtype(DTYPES[accessor["componentType"]])
        n = SIZES[accessor["type"]]
        stride = view.get("byteStride", n * dtype.itemsize)
        start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
        rows = np.ndarray((accessor["count"], n), dtype, self.binary, start, (stride, dtype.itemsize)).astype(
            np.float64 if dtype.kind == "f" else np.int64
        )
        if accessor.get("normalized"):
            rows = rows / float(np.iinfo(dtype).max)
        if accessor["type"] == "MAT4":
            return rows.reshape(-1, 4, 4).transpose(0, 2, 1)
        return rows

    def local_matrix(self, node: dict[str, Any]) -> np.ndarray:
        """T · R · S (or the column-major ``matrix``) of a node."""
        if "matrix" in node:
            return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T
        return trs_matrix(
            np.array(node.get("translation", [0.0, 0.0, 0.0])),
            np.array(node.get("rotation", [0.0, 0.0, 0.0, 1.0])),
            np.array(node.get("scale", [1.0, 1.0, 1.0])),
        )

    def skinned_node(self) -> int:
        return next(i for i, node in enumerate(self.json["nodes"]) if "skin" in node)


def trs_matrix(translation: np.ndarray, rotation: np.ndarray, scale: np.ndarray) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, :3] = Rotation.from_quat(rotation).as_matrix() @ np.diag(scale)
    matrix[:3, 3] = translation
    return matrix


def forward_kinematics(nodes: list[dict[str, Any]], local: dict[int, np.ndarray]) -> dict[int, np.ndarray]:
    """World matrix of every node by recursion from the roots (``local`` by node index)."""
    children = {child for node in nodes for child in node.get("children", [])}
    world: dict[int, np.ndarray] = {}

    def visit(index: int, parent: np.ndarray) -> None:
        world[index] = parent @ local[index]
        for child in nodes[index].get("children", []):
            visit(child, world[index])

    for root in range(len(nodes)):
        if root not in children:
            visit(root, np.eye(4))
    return world


def animated_locals(raw: RawGlb, animation: dict[str, Any], t: float) -> dict[int, np.ndarray]:
    """Every node's local matrix at time ``t``: LINEAR channels (lerp / scipy Slerp), held outside."""
    nodes = raw.json["nodes"]
    trs = {
        i: [
            np.array(node.get("translation", [0.0, 0.0, 0.0])),
            np.array(node.get("rotation", [0.0, 0.0, 0.0, 1.0])),
            np.array(node.get("scale", [1.0, 1.0, 1.0])),
        ]
        for i, node in enumerate(nodes)
    }
    for channel in animation["channels"]:
        sampler = animation["samplers"][channel["sampler"]]
        assert sampler.get("interpolation", "LINEAR") == "LINEAR"
        times = raw.accessor(sampler["input"])[:, 0]
        values = raw.accessor(sampler["output"])
        clamped = float(np.clip(t, times[0], times[-1]))
        slot = ("translation", "rotation", "scale").index(channel["target"]["path"])
        if slot == 1:
            value = Slerp(times, Rotation.from_quat(values))([clamped]).as_quat()[0]
        else:
            k = int(np.clip(np.searchsorted(times, clamped, side="right") - 1, 0, len(times) - 2))
            u = (clamped - times[k]) / (times[k + 1] - times[k])
            value = values[k] + u * (values[k + 1] - values[k])
        trs[channel["target"]["node"]][slot] = value
    local = {i: trs_matrix(*trs[i]) for i in trs}
    for i, node in enumerate(nodes):
        if "matrix" in node:
            local[i] = raw.local_matrix(node)
    return local


def animation_times(raw: RawGlb, animation: dict[str, Any]) -> np.ndarray:
    """Key times, times between keys, and times before and after the clip."""
    keys = np.unique(np.concatenate([raw.accessor(s["input"])[:, 0] for s in animation["samplers"]]))
    between = (keys[:-1] + keys[1:]) / 2
    rng = np.random.default_rng(3)
    return np.concatenate(
        [
            keys[[0, 1, len(keys) // 2, -1]],
            between[[0, len(between) // 3, -1]],
            rng.uniform(keys[0], keys[-1], 3),
            [keys[0] - 0.5, keys[-1] + 0.5],
        ]
    )


# -- the samples ---------------------------------------------------------------------------------
@pytest.mark.parametrize("name", MODELS)
def test_skins_match_the_raw_bytes(name: str) -> None:
    raw = RawGlb(sample_path(name))
    model = load_gltf(sample_path(name))
    (skin_json,) = raw.json["skins"]
    (skin,) = model.skins
    node = raw.skinned_node()
    assert skin.joints.dtype == np.int64 and skin.joints.tolist() == skin_json["joints"]
    assert skin.inverse_bind.shape == (len(skin_json["joints"]), 4, 4)
    np.testing.assert_array_equal(skin.inverse_bind, raw.accessor(skin_json["inverseBindMatrices"]))
    assert (skin.skeleton, skin.mesh_node, skin.source) == (skin_json.get("skeleton"), node, 0)
    assert skin.name == skin_json.get("name", "skin0")
    attributes = raw.json["meshes"][raw.json["nodes"][node]["mesh"]]["primitives"][0]["attributes"]
    (mesh_index,) = model.node_meshes[node]
    mesh = model.meshes[mesh_index]
    assert mesh.skin == 0 and mesh.joints.dtype == np.uint16 and mesh.weights.dtype == np.float32
    weights = raw.accessor(attributes["WEIGHTS_0"])
    np.testing.assert_array_equal(mesh.weights, weights.astype(np.float32))  # valid sums are kept as is
    np.testing.assert_array_equal(mesh.joints, np.where(weights > 0, raw.accessor(attributes["JOINTS_0"]), 0))
    assert int(mesh.joints.max()) < skin.joint_count


@pytest.mark.parametrize("name, every", [("RiggedSimple", 1), ("CesiumMan", 3), ("Fox", 4)])
def test_joint_world_matrices_follow_the_animation(name: str, every: int) -> None:
    raw = RawGlb(sample_path(name))
    model = load_gltf(sample_path(name))
    (skin,) = model.skins
    skin_json = raw.json["skins"][0]
    inverse_bind = raw.accessor(skin_json["inverseBindMatrices"])
    mesh_node = raw.skinned_node()
    chosen = np.arange(0, skin.joint_count, every)
    for index, animation in enumerate(raw.json["animations"]):
        clip = model.clips[animation.get("name") or f"animation{index}"]
        times = animation_times(raw, animation)
        pose = player.Sampler(clip, len(times)).sample(times, mode="random")
        world = PoseBinding(model.skeleton, clip.compile()).world_matrices(pose)
        matrices = joint_matrices(skin, world)
        assert matrices.shape == (len(times), skin.joint_count, 4, 4)
        for instance, t in enumerate(times):
            expected = forward_kinematics(raw.json["nodes"], animated_locals(raw, animation, t))
            scale = max(1.0, max(float(np.abs(expected[j][:3, 3]).max()) for j in skin_json["joints"]))
            for j in chosen:
                node = skin_json["joints"][j]
                np.testing.assert_allclose(world[instance, node], expected[node], rtol=0, atol=1e-9 * scale)
                by_hand = np.linalg.inv(expected[mesh_node]) @ expected[node] @ inverse_bind[j]
                np.testing.assert_allclose(matrices[instance, j], by_hand, rtol=0, atol=1e-9 * scale)


@pytest.mark.parametrize("name", ["CesiumMan", "Fox"])
def test_rest_pose_is_the_bind_pose(name: str) -> None:
    model = load_gltf(sample_path(name))
    (skin,) = model.skins
    mesh = model.meshes[model.node_meshes[skin.mesh_node][0]]
    matrices = joint_matrices(skin, model.skeleton.rest_world()[None])[0]
    # float32 inverse-bind matrices: translations are exact to ~1e-7 of the model's size.
    scale = max(1.0, float(np.abs(mesh.positions).max()))
    np.testing.assert_allclose(matrices, np.broadcast_to(np.eye(4), matrices.shape), atol=1e-6 * scale)
    positions, normals = skin_vertices(mesh.positions, mesh.normals, mesh.joints, mesh.weights, matrices)
    np.testing.assert_allclose(positions, mesh.positions, rtol=0, atol=1e-6 * scale)
    np.testing.assert_allclose(normals, mesh.normals, rtol=0, atol=1e-4)


def test_rigged_simple_rest_pose_is_its_bind_pose_in_the_z_up_frame() -> None:
    """RiggedSimple's inverse-bind matrices bind the mesh in the frame of node Z_UP, not of the
    mesh node (Armature turns the mesh node 90°): at rest every joint matrix is the same rigid
    turn, and the skinned mesh in world space is the bind positions placed by Z_UP."""
    model = load_gltf(sample_path("RiggedSimple"))
    (skin,) = model.skins
    mesh = model.meshes[model.node_meshes[skin.mesh_node][0]]
    rest = model.skeleton.rest_world()
    matrices = joint_matrices(skin, rest[None])[0]
    common = np.linalg.inv(rest[skin.mesh_node]) @ rest[model.skeleton.index("Z_UP")]
    np.testing.assert_allclose(matrices, np.broadcast_to(common, matrices.shape), atol=1e-6)
    positions, _ = skin_vertices(mesh.positions, None, mesh.joints, mesh.weights, matrices)
    in_world = positions @ rest[skin.mesh_node][:3, :3].T + rest[skin.mesh_node][:3, 3]
    bind = mesh.positions @ rest[model.skeleton.index("Z_UP")][:3, :3].T
    np.testing.assert_allclose(in_world, bind, rtol=0, atol=1e-5)
    unturned = (positions - common[:3, 3]) @ common[:3, :3]  # the common turn undone
    np.testing.assert_allclose(unturned, mesh.positions, rtol=0, atol=1e-5)


def test_cpu_skinning_matches_the_formula_by_hand() -> None:
    model = load_gltf(sample_path("CesiumMan"))
    (skin,) = model.skins
    clip = model.clip()
    pose = player.Sampler(clip, 2).sample([0.4, 1.3], mode="random")
    matrices = joint_matrices(skin, PoseBinding(model.skeleton, clip.compile()).world_matrices(pose))
    mesh = model.meshes[0]
    chosen = np.array([0, 17, 400, 1234, 2500, 3272])
    rows = (mesh.positions[chosen], mesh.normals[chosen], mesh.joints[chosen], mesh.weights[chosen])
    for instance in range(2):
        palette = matrices[instance]
        positions, normals = skin_vertices(*rows, palette)
        for row, vertex in enumerate(chosen):
            blended = sum(
                float(mesh.weights[vertex, k]) * palette[int(mesh.joints[vertex, k])] for k in range(4)
            )
            point = blended @ np.append(mesh.positions[vertex].astype(float), 1.0)
            normal = np.linalg.inv(blended[:3, :3]).T @ mesh.normals[vertex].astype(float)
            np.testing.assert_allclose(positions[row], point[:3], rtol=0, atol=1e-5)
            np.testing.assert_allclose(normals[row], normal / np.linalg.norm(normal), rtol=0, atol=1e-5)


def test_skinning_of_exact_numbers() -> None:
    """Joints: a translation, a mirrored 90° turn, the plain turn, a stretch along x; one vertex each,
    one blended half and half, one with no weights (unskinned)."""
    move = np.eye(4)
    move[:3, 3] = [1.0, 2.0, 3.0]
    turn = np.array([[0.0, -1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    mirror = np.diag([-1.0, 1.0, 1.0, 1.0]) @ turn  # swaps x and y: det -1
    stretch = np.diag([2.0, 1.0, 1.0, 1.0])
    positions = np.array([[1.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0], [2.0, 2.0, 2.0], [1.0, 1.0, 0]])
    normals = np.array([[1.0, 0, 0], [0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0], [0.6, 0.8, 0]])
    joints = np.array([[0, 0, 0, 0], [0, 2, 0, 0], [1, 0, 0, 0], [3, 3, 0, 0], [3, 0, 0, 0]])
    weights = np.array([[1.0, 0, 0, 0], [0.5, 0.5, 0, 0], [1.0, 0, 0, 0], [0.0, 0, 0, 0], [1.0, 0, 0, 0]])
    palette = np.stack([move, mirror, turn, stretch])
    moved, turned = skin_vertices(positions, normals, joints, weights, palette)
    # vertex 1: (move + turn) / 2 applied to (1, 0, 0): ((2, 2, 3) + (0, 1, 0)) / 2.
    expected = [[2.0, 2.0, 3.0], [1.0, 1.5, 1.5], [1.0, 0, 0], [2.0, 2.0, 2.0], [2.0, 1.0, 0]]
    np.testing.assert_allclose(moved, expected, atol=1e-15)
    # The mirror is its own inverse-transpose (no flip); the stretch's is diag(1/2, 1, 1).
    expected = [[1.0, 0, 0], [0, 0, 1.0], [0, 1.0, 0], [0, 1.0, 0], [0.6, 1.6, 0] / np.hypot(0.6, 1.6)]
    np.testing.assert_allclose(turned, expected, atol=1e-15)


def test_joint_matrices_are_batched_over_instances() -> None:
    model = load_gltf(sample_path("Fox"))
    (skin,) = model.skins
    clip = model.clips["Run"]
    times = np.linspace(0.0, clip.duration, 7)
    world = PoseBinding(model.skeleton, clip.compile()).world_matrices(
        player.Sampler(clip, 7).sample(times, mode="random")
    )
    batched = joint_matrices(skin, world)
    for instance in range(7):
        np.testing.assert_allclose(batched[instance], joint_matrices(skin, world[instance]), atol=1e-12)
    moved = world[:, skin.mesh_node] @ np.diag([2.0, 2.0, 2.0, 1.0])
    relative = joint_matrices(skin, world, mesh_world=moved)
    np.testing.assert_allclose(relative[:, :, :3, :], batched[:, :, :3, :] / 2, atol=1e-9)
    world_space = joint_matrices(Skin("free", skin.joints, skin.inverse_bind), world)
    np.testing.assert_allclose(world_space, world[:, skin.joints] @ skin.inverse_bind, atol=1e-12)
    with pytest.raises(InvalidArgumentError):
        joint_matrices(skin, world[:, :5])


# -- synthetic files: a triangle with two joints -------------------------------------------------
class SkinnedTriangle:
    """Nodes: 0 the mesh node (skin 0), 1 root joint, 2 its child joint; one buffer (data URI)."""

    def __init__(
        self,
        joints: Any = ((0, 0, 0, 0), (1, 0, 0, 0), (0, 1, 0, 0)),
        weights: Any = ((1, 0, 0, 0), (1, 0, 0, 0), (0.25, 0.75, 0, 0)),
        joint_type: int = USHORT,
        weight_type: int = FLOAT,
    ) -> None:
        self.data = bytearray()
        self.json: dict[str, Any] = {
            "asset": {"version": "2.0"},
            "bufferViews": [],
            "accessors": [],
            "scenes": [{"nodes": [0, 1]}],
            "nodes": [
                {"name": "body", "mesh": 0, "skin": 0},
                {"name": "hip", "children": [2], "translation": [0.0, 1.0, 0.0]},
                {"name": "knee", "translation": [0.0, 1.0, 0.0]},
            ],
        }
        positions = self.accessor([[0, 0, 0], [1, 0, 0], [0, 2, 0]], FLOAT, "VEC3")
        bind = np.stack([np.eye(4), np.eye(4)])
        bind[:, 1, 3] = [-1.0, -2.0]  # row-major inverse of the joints' rest world matrices
        matrices = self.accessor(bind.transpose(0, 2, 1).reshape(2, 16), FLOAT, "MAT4")
        self.json["skins"] = [{"joints": [1, 2], "inverseBindMatrices": matrices, "skeleton": 1}]
        attributes = {
            "POSITION": positions,
            "JOINTS_0": self.accessor(joints, joint_type, "VEC4"),
            "WEIGHTS_0": self.accessor(weights, weight_type, "VEC4", normalized=weight_type != FLOAT),
        }
        self.json["meshes"] = [{"primitives": [{"attributes": attributes}]}]

    def accessor(self, values: Any, component: int, kind: str, **fields: Any) -> int:
        raw = np.asarray(values, dtype=DTYPES[component]).tobytes()
        self.data += b"\0" * (-len(self.data) % 4)
        self.json["bufferViews"].append({"buffer": 0, "byteOffset": len(self.data), "byteLength": len(raw)})
        self.data += raw
        accessor = {"bufferView": len(self.json["bufferViews"]) - 1, "componentType": component}
        self.json["accessors"].append({**accessor, "type": kind, "count": len(values), **fields})
        return len(self.json["accessors"]) - 1

    @property
    def attributes(self) -> dict[str, int]:
        return self.json["meshes"][0]["primitives"][0]["attributes"]

    def write(self, path: Path) -> Path:
        uri = "data:application/octet-stream;base64," + base64.b64encode(bytes(self.data)).decode()
        self.json["buffers"] = [{"byteLength": len(self.data), "uri": uri}]
        path.write_text(json.dumps(self.json))
        return path


def load_triangle(tmp_path: Path, triangle: SkinnedTriangle) -> GltfModel:
    return load_gltf(triangle.write(tmp_path / "triangle.gltf"))


#: (WEIGHTS_0 component type, stored weights, the first two decoded weights of each vertex).
WEIGHT_FORMATS = [
    (FLOAT, [[1, 0, 0, 0], [0.5, 0.5, 0, 0], [0.25, 0.75, 0, 0]], [[1, 0], [0.5, 0.5], [0.25, 0.75]]),
    (
        UBYTE,
        [[255, 0, 0, 0], [128, 127, 0, 0], [51, 204, 0, 0]],
        [[1, 0], [128 / 255, 127 / 255], [0.2, 0.8]],
    ),
    (
        USHORT,
        [[65535, 0, 0, 0], [1, 65534, 0, 0], [13107, 52428, 0, 0]],
        [[1, 0], [1 / 65535, 65534 / 65535], [0.2, 0.8]],
    ),
]


@pytest.mark.parametrize("joint_type", [UBYTE, USHORT])
@pytest.mark.parametrize("weight_type, raw, expected", WEIGHT_FORMATS)
def test_joint_and_weight_formats(
    tmp_path: Path, joint_type: int, weight_type: int, raw: list[list[float]], expected: list[list[float]]
) -> None:
    joints = [[1, 0, 0, 0], [0, 1, 0, 0], [1, 0, 0, 0]]
    model = load_triangle(tmp_path, SkinnedTriangle(joints, raw, joint_type, weight_type))
    (mesh,) = model.meshes
    assert mesh.joints.dtype == np.uint16 and mesh.weights.dtype == np.float32 and mesh.skin == 0
    np.testing.assert_array_equal(mesh.joints, [[1, 0, 0, 0], [0, 1, 0, 0], [1, 0, 0, 0]])
    full = np.zeros((3, 4))
    full[:, :2] = expected
    np.testing.assert_allclose(mesh.weights, full, rtol=0, atol=1e-7)
    (skin,) = model.skins
    assert skin.name == "skin0" and skin.joints.tolist() == [1, 2] and skin.mesh_node == 0
    np.testing.assert_allclose(skin.inverse_bind[:, 1, 3], [-1.0, -2.0])


def test_weights_not_summing_to_one_are_renormalized(tmp_path: Path) -> None:
    weights = [[0.2, 0.2, 0, 0], [3.0, 1.0, 0, 0], [0.3, 0.7, 0, 0]]
    (mesh,) = load_triangle(tmp_path, SkinnedTriangle(weights=weights)).meshes
    np.testing.assert_allclose(mesh.weights[:, :2], [[0.5, 0.5], [0.75, 0.25], [0.3, 0.7]], rtol=0, atol=1e-7)
    # A sum within the validator's tolerance is kept bit for bit.
    np.testing.assert_array_equal(mesh.weights[2], np.float32([0.3, 0.7, 0, 0]))
    quantized = [[100, 100, 0, 0], [255, 0, 0, 0], [200, 50, 0, 0]]
    (mesh,) = load_triangle(tmp_path, SkinnedTriangle(weights=quantized, weight_type=UBYTE)).meshes
    np.testing.assert_allclose(mesh.weights[:, :2], [[0.5, 0.5], [1.0, 0.0], [0.8, 0.2]], rtol=0, atol=1e-7)
    np.testing.assert_allclose(mesh.weights.sum(axis=1), 1.0, atol=1e-6)


def test_all_zero_weights_leave_the_vertex_unskinned(tmp_path: Path) -> None:
    joints = [[7, 1, 0, 0], [0, 0, 0, 0], [1, 1, 1, 1]]  # 7: out of range, but its weight is 0
    weights = [[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0]]
    model = load_triangle(tmp_path, SkinnedTriangle(joints, weights))
    (mesh,) = model.meshes
    np.testing.assert_array_equal(mesh.joints, [[0, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]])
    np.testing.assert_array_equal(mesh.weights, [[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 0]])
    # Move both joints up by 5: skinned vertices follow, the zero-weight one stays in place.
    local = model.skeleton.local_rest.copy()
    local[1, 1, 3] += 5.0
    matrices = joint_matrices(model.skins[0], model.skeleton.world_matrices(local)[None])[0]
    positions, _ = skin_vertices(mesh.positions, None, mesh.joints, mesh.weights, matrices)
    np.testing.assert_allclose(positions, [[0, 5, 0], [1, 5, 0], [0, 2, 0]], atol=1e-12)


def test_inverse_bind_matrices_default_to_identity_and_extra_ones_are_ignored(tmp_path: Path) -> None:
    triangle = SkinnedTriangle()
    del triangle.json["skins"][0]["inverseBindMatrices"]
    (skin,) = load_triangle(tmp_path, triangle).skins
    np.testing.assert_array_equal(skin.inverse_bind, np.stack([np.eye(4), np.eye(4)]))
    triangle = SkinnedTriangle()
    extra = np.tile(np.eye(4).reshape(16), (3, 1))
    extra[1, 13] = 4.0  # column-major: row 1, column 3
    triangle.json["skins"][0]["inverseBindMatrices"] = triangle.accessor(extra, FLOAT, "MAT4")
    (skin,) = load_triangle(tmp_path, triangle).skins
    assert skin.inverse_bind.shape == (2, 4, 4) and skin.inverse_bind[1, 1, 3] == 4.0


def test_several_and_shared_skins(tmp_path: Path) -> None:
    """Skins 0 and 1 share mesh 0 (nodes 0 and 3), node 4 reuses skin 0, skin 2 is unused."""
    triangle = SkinnedTriangle()
    document = triangle.json
    document["nodes"] += [
        {"name": "twin", "mesh": 0, "skin": 1},
        {"name": "copy", "mesh": 0, "skin": 0},
        {"name": "statue", "mesh": 0},
    ]
    document["scenes"][0]["nodes"] += [3, 4, 5]
    document["skins"] += [{"name": "legs", "joints": [2, 1]}, {"name": "spare", "joints": [2]}]
    model = load_triangle(tmp_path, triangle)
    summary = [(s.name, s.source, s.mesh_node, s.joints.tolist()) for s in model.skins]
    assert summary == [
        ("skin0", 0, 0, [1, 2]),
        ("legs", 1, 3, [2, 1]),
        ("spare", 2, None, [2]),
        ("skin0", 0, 4, [1, 2]),
    ]
    assert model.node_meshes == {0: [0], 3: [1], 4: [2], 5: [3]}
    assert [mesh.skin for mesh in model.meshes] == [0, 1, 3, None]
    assert all(mesh.positions is model.meshes[0].positions for mesh in model.meshes)
    assert model.info.skins == 3
    statue = model.meshes[3]  # drawn rigidly at its node: no joints or weights to skin it by
    assert statue.joints is None and statue.weights is None and model.meshes[0].joints is not None
    stage = Stage()
    stage.add_character(model, list(model.clips.values()), positions=np.zeros((1, 3)))
    for gpu_animation in (False, True):  # before: "skinned mesh needs one joint palette per instance"
        image = next(render_images(stage, np.array([0.5]), (48, 32), samples=0, gpu_animation=gpu_animation))
        assert image.shape == (32, 48, 3)


# -- malformed skins -------------------------------------------------------------------------------
def set_skin(key: str, value: Any) -> Callable[[SkinnedTriangle], None]:
    def change(triangle: SkinnedTriangle) -> None:
        triangle.json["skins"][0][key] = value

    return change


def inverse_bind(
    values: Any, component: int = FLOAT, kind: str = "MAT4"
) -> Callable[[SkinnedTriangle], None]:
    def change(triangle: SkinnedTriangle) -> None:
        triangle.json["skins"][0]["inverseBindMatrices"] = triangle.accessor(values, component, kind)

    return change


def set_node(index: int, key: str, value: Any) -> Callable[[SkinnedTriangle], None]:
    def change(triangle: SkinnedTriangle) -> None:
        triangle.json["nodes"][index][key] = value

    return change


def attribute(key: str, values: Any, component: int, **fields: Any) -> Callable[[SkinnedTriangle], None]:
    def change(triangle: SkinnedTriangle) -> None:
        triangle.attributes[key] = triangle.accessor(values, component, "VEC4", **fields)

    return change


def drop_attribute(key: str) -> Callable[[SkinnedTriangle], None]:
    def change(triangle: SkinnedTriangle) -> None:
        del triangle.attributes[key]

    return change


def unparent_knee(triangle: SkinnedTriangle) -> None:
    triangle.json["nodes"][1]["children"] = []


IDENTITY = np.eye(4).reshape(16)
NAN_MATRIX = np.where(np.eye(4).reshape(16) == 1, np.nan, 0.0)
PROJECTIVE = IDENTITY + np.eye(1, 16, 3)[0]  # column-major entry 3 is row 3, column 0: last row [1, 0, 0, 1]


@pytest.mark.parametrize(
    "change, location, fragment",
    [
        (set_skin("joints", [1, 9]), "skins[0].joints[1]", "out of range"),
        (set_skin("joints", [1, 1]), "skins[0].joints[1]", "listed twice"),
        (set_skin("joints", []), "skins[0].joints", "at least 1"),
        (unparent_knee, "skins[0].joints", "common root"),
        (set_skin("skeleton", 2), "skins[0].skeleton", "not joint 1 or one of its ancestors"),
        (set_skin("skeleton", 7), "skins[0].skeleton", "out of range"),
        (inverse_bind([IDENTITY]), "skins[0].inverseBindMatrices (accessors[", "fewer than the 2 joints"),
        (inverse_bind([IDENTITY[:9]] * 2, kind="MAT3"), "skins[0].inverseBindMatrices", "got FLOAT MAT3"),
        (inverse_bind([IDENTITY] * 2, component=UBYTE), "skins[0].inverseBindMatrices", "UNSIGNED_BYTE"),
        (inverse_bind([IDENTITY, NAN_MATRIX]), "skins[0].inverseBindMatrices", "matrix 1 is NaN"),
        (inverse_bind([PROJECTIVE, IDENTITY]), "skins[0].inverseBindMatrices", "not [0, 0, 0, 1]"),
        (set_node(0, "skin", 3), "nodes[0].skin", "skins index 3 is out of range"),
        (set_node(1, "skin", 0), "nodes[1].skin", "must also have a mesh"),
        (
            attribute("JOINTS_0", [[0, 0, 0, 0], [2, 0, 0, 0], [0, 0, 0, 0]], USHORT),
            "meshes[0].primitives[0].attributes.JOINTS_0 (accessors[",
            "vertex 1 uses joint 2 (weight 1), but skins[0] of nodes[0] has only 2 joints",
        ),
        (  # indexed, without normals: split into corners for flat shading, still named by file vertex
            lambda triangle: (
                attribute("JOINTS_0", [[0, 0, 0, 0], [1, 0, 0, 0], [2, 0, 0, 0]], USHORT)(triangle),
                triangle.json["meshes"][0]["primitives"][0].update(
                    indices=triangle.accessor([2, 0, 1, 1, 0, 2], USHORT, "SCALAR")
                ),
            ),
            "meshes[0].primitives[0].attributes.JOINTS_0 (accessors[",
            "vertex 2 uses joint 2 (weight 0.25), but skins[0] of nodes[0] has only 2 joints",
        ),
        (
            attribute("WEIGHTS_0", [[1, 0, 0, 0], [1.5, -0.5, 0, 0], [1, 0, 0, 0]], FLOAT),
            "meshes[0].primitives[0].attributes.WEIGHTS_0 (accessors[",
            "vertex 1 has a negative weight",
        ),
        (
            attribute("WEIGHTS_0", [[1, 0, 0, 0], [np.nan, 0, 0, 0], [1, 0, 0, 0]], FLOAT),
            "attributes.WEIGHTS_0",
            "vertex 1 has a NaN",
        ),
        (
            attribute("WEIGHTS_0", [[1, 0, 0, 0]] * 3, 5120, normalized=True),
            "attributes.WEIGHTS_0",
            "got normalized BYTE",
        ),
        (attribute("JOINTS_0", [[0, 0, 0, 0]] * 3, FLOAT), "attributes.JOINTS_0", "got FLOAT VEC4"),
        (attribute("JOINTS_0", [[0, 0, 0, 0]] * 2, USHORT), "attributes.JOINTS_0", "has 2 elements"),
        (
            attribute("JOINTS_1", [[0, 0, 0, 0]] * 3, USHORT),
            "attributes.WEIGHTS_1",
            "JOINTS_1 needs WEIGHTS_1",
        ),
        (
            attribute("WEIGHTS_2", [[0, 0, 0, 0]] * 3, FLOAT),
            "attributes.JOINTS_1",
            "the sets must run 0 to 2",
        ),
        (
            lambda triangle: (
                attribute("WEIGHTS_0", [[0.2] * 4, [1, 0, 0, 0], [1, 0, 0, 0]], FLOAT)(triangle),
                attribute("JOINTS_1", [[1, 0, 0, 0]] * 3, USHORT)(triangle),
                attribute("WEIGHTS_1", [[0.2, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]], FLOAT)(triangle),
            ),
            "attributes.WEIGHTS_0",
            "vertex 0 has 5 joint influences; at most 4 per vertex are supported",
        ),
        (drop_attribute("WEIGHTS_0"), "attributes.WEIGHTS_0", "JOINTS_0 needs WEIGHTS_0"),
        (drop_attribute("JOINTS_0"), "attributes.JOINTS_0", "WEIGHTS_0 needs JOINTS_0"),
    ],
)
def test_bad_skins(
    tmp_path: Path, change: Callable[[SkinnedTriangle], None], location: str, fragment: str
) -> None:
    triangle = SkinnedTriangle()
    change(triangle)
    path = triangle.write(tmp_path / "bad.gltf")
    with pytest.raises(GltfFormatError) as caught:
        load_gltf(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: ") and location in caught.value.location, message
    assert fragment in message, message


def test_further_influence_sets_are_gathered_into_four(tmp_path: Path) -> None:
    """JOINTS_1/WEIGHTS_1 had been refused by name, even all zeros; now each vertex's non-zero
    weights, from any set, fill its four slots (a set of zeros changes nothing)."""
    plain = load_gltf(SkinnedTriangle().write(tmp_path / "plain.gltf")).meshes[0]
    zeros = SkinnedTriangle()
    attribute("JOINTS_1", [[1, 1, 1, 1]] * 3, USHORT)(zeros)
    attribute("WEIGHTS_1", [[0, 0, 0, 0]] * 3, FLOAT)(zeros)
    padded = load_gltf(zeros.write(tmp_path / "zeros.gltf")).meshes[0]
    np.testing.assert_array_equal(padded.joints, plain.joints)
    np.testing.assert_array_equal(padded.weights, plain.weights)
    split = SkinnedTriangle(weights=((1, 0, 0, 0), (1, 0, 0, 0), (0.25, 0, 0, 0)))  # the 0.75 moves on
    attribute("JOINTS_1", [[0, 0, 0, 0], [0, 0, 0, 0], [0, 1, 0, 0]], USHORT)(split)
    attribute("WEIGHTS_1", [[0, 0, 0, 0], [0, 0, 0, 0], [0, 0.75, 0, 0]], FLOAT)(split)
    moved = load_gltf(split.write(tmp_path / "split.gltf")).meshes[0]
    np.testing.assert_array_equal(moved.joints[2], [0, 1, 0, 0])
    np.testing.assert_allclose(moved.weights[2], [0.25, 0.75, 0, 0])
    np.testing.assert_array_equal(moved.weights[:2], plain.weights[:2])


def test_skinned_node_needs_joint_attributes(tmp_path: Path) -> None:
    triangle = SkinnedTriangle()
    del triangle.attributes["JOINTS_0"], triangle.attributes["WEIGHTS_0"]
    path = triangle.write(tmp_path / "bare.gltf")
    with pytest.raises(GltfFormatError, match=r"attributes: missing JOINTS_0/WEIGHTS_0.*nodes\[0\]"):
        load_gltf(path)
    del triangle.json["nodes"][0]["skin"]  # without the skin the same mesh loads, unskinned
    (mesh,) = load_gltf(triangle.write(tmp_path / "bare.gltf")).meshes
    assert mesh.skin is None and mesh.joints is None and mesh.weights is None


def test_skin_and_skinning_arguments_are_checked() -> None:
    with pytest.raises(InvalidArgumentError):
        Skin("none", [], np.zeros((0, 4, 4)))
    with pytest.raises(InvalidArgumentError):
        Skin("twice", [1, 1], np.stack([np.eye(4)] * 2))
    with pytest.raises(InvalidArgumentError):
        Skin("short", [1, 2], np.eye(4)[None])
    skin = Skin("ok", [1, 2], np.stack([np.eye(4)] * 2))
    assert not skin.joints.flags.writeable and not skin.inverse_bind.flags.writeable
    palette = np.stack([np.eye(4)] * 2)
    one = np.zeros((1, 3))
    with pytest.raises(InvalidArgumentError):
        skin_vertices(one, None, [[2, 0, 0, 0]], [[1.0, 0, 0, 0]], palette)
    with pytest.raises(InvalidArgumentError):
        skin_vertices(one, None, [[0, 0, 0]], [[1.0, 0, 0]], palette)
    with pytest.raises(InvalidArgumentError):
        skin_vertices(one, None, [[0, 0, 0, 0]], [[1.0, 0, 0, 0]], palette[:, :3])


@pytest.mark.parametrize(
    ("make", "reason"),
    [
        (lambda eye: Skin("s", [0.5, 1.7], eye), "whole node indices"),
        (lambda eye: Skin("s", [True, False], eye), "not booleans"),
        (lambda eye: Skin("s", ["0", "1"], eye), "not text"),
        (lambda eye: Skin("s", [0, 2.0**64], eye), "whole node indices"),
        (lambda eye: Skin("s", [0, 1], eye, mesh_node=-1), "mesh_node must be None or a node index"),
        (lambda eye: Skin("s", [0, 1], eye, mesh_node=1.5), "mesh_node must be None or a node index"),
    ],
)
def test_skin_joint_indices_are_checked_not_altered(make, reason: str) -> None:
    """[0.5, 1.7] became [0, 1], [True, False] [1, 0], mesh_node=-1 used the last node."""
    with pytest.raises(InvalidArgumentError, match=reason):
        make(np.tile(np.eye(4), (2, 1, 1)))


def test_skinning_functions_refuse_nan_and_text() -> None:
    eye = np.tile(np.eye(4), (2, 1, 1))
    with pytest.raises(InvalidArgumentError, match="weights must be finite"):
        blend_matrices(np.zeros((1, 4), int), np.full((1, 4), np.nan), eye)
    with pytest.raises(InvalidArgumentError, match="joints' world matrices must be finite"):
        joint_matrices(Skin("s", [0, 1], eye), np.full((1, 2, 4, 4), np.nan))
    with pytest.raises(InvalidArgumentError, match="positions must be real numbers, not text"):
        skin_vertices([["a", "b", "c"]], None, np.zeros((1, 4), int), np.zeros((1, 4)), eye)


@pytest.mark.parametrize(
    ("sample", "change"),
    [
        ("RiggedSimple", {"scale": [0.0, 0.0, 0.0]}),
        ("RiggedSimple", {"scale": [1e-20] * 3}),
        ("RiggedSimple", {"translation": [1e7] * 3}),
        ("CesiumMan", {"translation": [1e7, 1e7, -1e7]}),  # its weights are 1e-7 off 1 in float32
    ],
)
@pytest.mark.parametrize("gpu", [False, True])
def test_a_skinned_mesh_node_s_own_transform_is_ignored(
    tmp_path: Path, sample: str, change: dict, gpu: bool
) -> None:
    """glTF: only the joints move a skinned mesh; its node's transform does not apply. The
    mesh had been drawn under that node with joints relative to it: scale 0 was refused
    (singular), scale 1e-20 drew nothing on the GPU (float32 inverse), and 1e7 out the mesh
    shifted by float32 cancellation; CesiumMan's weights, 1e-7 off 1, then carried that share
    of the far node into 100 of its vertices, a unit off. (Node 2 is each file's mesh node.)"""
    source = SAMPLES / "gltf" / sample / "glTF-Embedded"
    document = json.loads((source / f"{sample}.gltf").read_text())
    (tmp_path / "plain.gltf").write_text(json.dumps(document))
    document["nodes"][2].update(change)  # Cylinder: the skinned mesh's node
    (tmp_path / "moved.gltf").write_text(json.dumps(document))
    frames = {}
    for name in ("plain", "moved"):
        stage = crowd_stage(str(tmp_path / f"{name}.gltf"), [], 1, seed=0)
        frames[name] = next(render_images(stage, np.array([1.0]), (96, 72), 0, gpu_animation=gpu))
    difference = np.abs(frames["plain"].astype(int) - frames["moved"].astype(int))
    assert (difference.sum(axis=-1) > 30).sum() == 0
