"""The glTF reader on the shared third-party samples, checked against independent decoding.

Expected values are computed here from the raw file bytes (struct/numpy, not the reader's
accessor module) and the glTF 2.0 interpolation formulas (Appendix C), then compared with
what the sampler gives for the loaded clips.
"""

from __future__ import annotations

import base64
import json
import struct
import urllib.parse
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

import player
from player.loaders.gltf import gltf_summary, load_gltf
from player.loaders.model import Model

SAMPLES = Path(__file__).resolve().parents[1].parent / "shared" / "samples"
GLTF = SAMPLES / "gltf"
NODE_ANIMATIONS = SAMPLES / "asset-generator" / "Animation_Node"
COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


class RawGltf:
    """A minimal, independent glTF reader for the tests: JSON, buffers, FLOAT accessors."""

    def __init__(self, path: Path) -> None:
        data = path.read_bytes()
        binary = b""
        if data[:4] == b"glTF":
            (json_length,) = struct.unpack_from("<I", data, 12)
            self.json = json.loads(data[20 : 20 + json_length])
            if 20 + json_length < len(data):
                (bin_length,) = struct.unpack_from("<I", data, 20 + json_length)
                binary = data[28 + json_length : 28 + json_length + bin_length]
        else:
            self.json = json.loads(data)
        self.buffers = []
        for buffer in self.json.get("buffers", []):
            uri = buffer.get("uri")
            if uri is None:
                self.buffers.append(binary)
            elif uri.startswith("data:"):
                self.buffers.append(base64.b64decode(uri.split(",", 1)[1]))
            else:
                self.buffers.append((path.parent / urllib.parse.unquote(uri)).read_bytes())

    def floats(self, index: int) -> np.ndarray:
        """FLOAT accessor ``index`` as (count, n) float64, read element by element with struct."""
        accessor = self.json["accessors"][index]
        assert accessor["componentType"] == 5126 and "sparse" not in accessor
        view = self.json["bufferViews"][accessor["bufferView"]]
        n = COMPONENTS[accessor["type"]]
        start = view.get("byteOffset", 0) + accessor.get("byteOffset", 0)
        stride = view.get("byteStride", 4 * n)
        buffer = self.buffers[view["buffer"]]
        rows = [struct.unpack_from(f"<{n}f", buffer, start + k * stride) for k in range(accessor["count"])]
        return np.array(rows, dtype=np.float64)

    def node_name(self, index: int) -> str:
        return self.json["nodes"][index].get("name") or f"node{index}"


# -- the spec's interpolation formulas ---------------------------------------------------------
def span_of(times: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Span index k (t_k <= t < t_k+1, clamped to the key range) and u in [0, 1] per time."""
    clamped = np.clip(t, times[0], times[-1])
    k = np.clip(np.searchsorted(times, clamped, side="right") - 1, 0, max(len(times) - 2, 0))
    if len(times) == 1:
        return k, np.zeros_like(t)
    u = (clamped - times[k]) / (times[k + 1] - times[k])
    return k, u


def expected_linear(times: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    k, u = span_of(times, t)
    return values[k] + u[:, None] * (values[k + 1] - values[k])


def expected_step(times: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    k, u = span_of(times, t)
    return np.where((u >= 1.0)[:, None], values[np.minimum(k + 1, len(times) - 1)], values[k])


def expected_slerp(times: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """glTF slerp: a = acos(|d|), s = sign(d), sin(a(1-u))/sin(a) q_k + s sin(au)/sin(a) q_k+1."""
    k, u = span_of(times, t)
    q0, q1 = values[k], values[k + 1]
    d = np.sum(q0 * q1, axis=1)
    s = np.where(d < 0, -1.0, 1.0)
    a = np.arccos(np.clip(np.abs(d), -1.0, 1.0))
    small = a < 1e-9
    safe = np.where(small, 1.0, np.sin(a))
    w0 = np.where(small, 1.0 - u, np.sin(a * (1 - u)) / safe)
    w1 = np.where(small, u, np.sin(a * u) / safe)
    result = w0[:, None] * q0 + (s * w1)[:, None] * q1
    return result / np.linalg.norm(result, axis=1, keepdims=True)


def expected_cubic(times: np.ndarray, triplets: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Hermite on (in-tangent a, value v, out-tangent b) triplets with dt-scaled tangents."""
    k, u = span_of(times, t)
    a, v, b = triplets[:, 0], triplets[:, 1], triplets[:, 2]
    dt = (times[k + 1] - times[k])[:, None]
    u = u[:, None]
    u2, u3 = u * u, u * u * u
    return (
        (2 * u3 - 3 * u2 + 1) * v[k]
        + dt * (u3 - 2 * u2 + u) * b[k]
        + (-2 * u3 + 3 * u2) * v[k + 1]
        + dt * (u3 - u2) * a[k + 1]
    )


def probe_times(times: np.ndarray) -> np.ndarray:
    """Keys, midpoints, random times between, and times before the first / after the last key."""
    rng = np.random.default_rng(7)
    inner = rng.uniform(times[0], times[-1], 40)
    middles = (times[:-1] + times[1:]) / 2
    outside = [times[0] - 1.0, times[0] - 1e-3, times[-1] + 1e-3, times[-1] + 2.0]
    return np.concatenate([times, middles, inner, outside])


def expected_channel(raw: RawGltf, sampler: dict, path: str, t: np.ndarray) -> np.ndarray:
    """The value the spec gives for one sampler at times ``t``."""
    times = raw.floats(sampler["input"])[:, 0]
    output = raw.floats(sampler["output"])
    interpolation = sampler.get("interpolation", "LINEAR")
    if interpolation == "CUBICSPLINE":
        value = expected_cubic(times, output.reshape(len(times), 3, -1), t)
        return value / np.linalg.norm(value, axis=1, keepdims=True) if path == "rotation" else value
    if interpolation == "STEP":
        return expected_step(times, output, t)
    if path == "rotation":
        return expected_slerp(times, output / np.linalg.norm(output, axis=1, keepdims=True), t)
    return expected_linear(times, output, t)


def assert_same_rotation(actual: np.ndarray, expected: np.ndarray, atol: float) -> None:
    """Quaternions equal up to sign (q and -q are the same rotation)."""
    sign = np.where(np.sum(actual * expected, axis=1) < 0, -1.0, 1.0)[:, None]
    np.testing.assert_allclose(actual, sign * expected, atol=atol)


def check_animation(path: Path, animation_index: int = 0, channels: slice = slice(None)) -> int:
    """Sample the loaded clip at many times and compare every chosen channel with the spec."""
    raw = RawGltf(path)
    model = load_gltf(path)
    animation = raw.json["animations"][animation_index]
    clip = list(model.clips.values())[animation_index]
    checked = 0
    for channel in animation["channels"][channels]:
        sampler = animation["samplers"][channel["sampler"]]
        target = channel["target"]
        node, kind = raw.node_name(target["node"]), target["path"]
        t = probe_times(raw.floats(sampler["input"])[:, 0])
        pose = player.Sampler(clip, len(t)).sample(t, mode="random")
        actual = pose.get(node, kind)
        expected = expected_channel(raw, sampler, kind, t)
        scale = max(1.0, float(np.abs(expected).max()))
        if kind == "rotation":
            assert_same_rotation(actual, expected, 2e-6)
        else:
            np.testing.assert_allclose(actual, expected, rtol=0, atol=1e-9 * scale)
        checked += 1
    return checked


@pytest.mark.parametrize("number", range(6))
def test_animation_node_samples_match_the_spec(number: int) -> None:
    assert check_animation(NODE_ANIMATIONS / f"Animation_Node_0{number}.gltf") == 1


@pytest.mark.parametrize(
    "relative, channels",
    [
        ("AnimatedCube/glTF/AnimatedCube.gltf", 1),
        ("BoxAnimated/glTF-Binary/BoxAnimated.glb", 2),
        ("AnimatedTriangle/glTF-Embedded/AnimatedTriangle.gltf", 1),
        ("RiggedSimple/glTF-Binary/RiggedSimple.glb", 3),
    ],
)
def test_sample_models_match_the_spec(relative: str, channels: int) -> None:
    assert check_animation(GLTF / relative) == channels


def test_cesium_man_joints_match_the_spec() -> None:
    path = GLTF / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
    assert check_animation(path, 0, slice(0, 57, 4)) == 15


@pytest.mark.parametrize("animation", range(3))
def test_fox_joints_match_the_spec(animation: int) -> None:
    assert check_animation(GLTF / "Fox" / "glTF-Binary" / "Fox.glb", animation, slice(0, 21, 3)) == 7


def test_exact_values_on_keys_and_clamped_outside() -> None:
    """On a key the pose is that key's value; before/after the keys it holds the end values."""
    path = NODE_ANIMATIONS / "Animation_Node_00.gltf"
    raw = RawGltf(path)
    sampler = raw.json["animations"][0]["samplers"][0]
    times, values = raw.floats(sampler["input"])[:, 0], raw.floats(sampler["output"])
    clip = load_gltf(path).clip()
    t = np.concatenate([times, [times[0] - 5.0, times[-1] + 5.0]])
    pose = player.Sampler(clip, len(t)).sample(t, mode="random")
    np.testing.assert_array_equal(
        pose.get("node0", "translation"), np.vstack([values, values[0], values[-1]])
    )


def test_linear_spans_are_straight_lines() -> None:
    """LINEAR becomes ``linear`` rules on both sides: the Hermite span is lerp (A = B = 0)."""
    model = load_gltf(GLTF / "Fox" / "glTF-Binary" / "Fox.glb")
    for clip in model.clips.values():
        for track in clip.tracks:
            if track.path != "translation":
                continue
            channel = track.channel
            assert set(channel.rule_in) == set(channel.rule_out) == {"linear"}
            scale = max(1.0, float(np.abs(channel.values).max()))
            np.testing.assert_allclose(channel.coefficients[:, :2], 0.0, atol=1e-13 * scale)
            times, values = channel.times, channel.values
            u = np.linspace(0.0, 1.0, 9)
            t = times[:-1, None] + u * np.diff(times)[:, None]
            lerp = values[:-1, None] + (u[None, :, None]) * (values[1:, None] - values[:-1, None])
            np.testing.assert_allclose(channel.evaluate(t), lerp, rtol=0, atol=4e-16 * scale * 4)


def test_interpolation_kinds_map_to_channels() -> None:
    step = load_gltf(NODE_ANIMATIONS / "Animation_Node_03.gltf").clip().tracks[0].channel
    assert set(step.rule_out) == {"step"} and step.pre == step.post == "constant"
    cubic = load_gltf(NODE_ANIMATIONS / "Animation_Node_05.gltf").clip().tracks[0].channel
    assert isinstance(cubic, player.RotationChannel) and cubic.interpolation == "cubic"
    slerp = load_gltf(NODE_ANIMATIONS / "Animation_Node_01.gltf").clip().tracks[0].channel
    assert slerp.interpolation == "slerp"


# -- node hierarchy -------------------------------------------------------------------------
def local_matrix(node: dict) -> np.ndarray:
    """A node's local matrix from its JSON: column-major ``matrix`` or T · R · S."""
    if "matrix" in node:
        return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T
    matrix = np.eye(4)
    rotation = Rotation.from_quat(node.get("rotation", [0, 0, 0, 1])).as_matrix()
    matrix[:3, :3] = rotation * np.array(node.get("scale", [1, 1, 1]))[None, :]
    matrix[:3, 3] = node.get("translation", [0, 0, 0])
    return matrix


def world_by_recursion(nodes: list[dict]) -> dict[int, np.ndarray]:
    children = {child for node in nodes for child in node.get("children", [])}
    world: dict[int, np.ndarray] = {}

    def visit(index: int, parent: np.ndarray) -> None:
        world[index] = parent @ local_matrix(nodes[index])
        for child in nodes[index].get("children", []):
            visit(child, world[index])

    for index in range(len(nodes)):
        if index not in children:
            visit(index, np.eye(4))
    return world


@pytest.mark.parametrize(
    "relative",
    [
        "Box/glTF-Binary/Box.glb",
        "Duck/glTF-Binary/Duck.glb",
        "BoxAnimated/glTF-Binary/BoxAnimated.glb",
        "CesiumMan/glTF-Binary/CesiumMan.glb",
        "Fox/glTF-Binary/Fox.glb",
        "RiggedSimple/glTF-Binary/RiggedSimple.glb",
    ],
)
def test_rest_world_matrices_match_recursive_computation(relative: str) -> None:
    raw = RawGltf(GLTF / relative)
    skeleton = load_gltf(GLTF / relative).skeleton
    expected = world_by_recursion(raw.json["nodes"])
    world = skeleton.rest_world()
    assert skeleton.count == len(raw.json["nodes"])
    for index, matrix in expected.items():
        np.testing.assert_allclose(
            world[index], matrix, rtol=1e-12, atol=1e-9 * max(1.0, np.abs(matrix).max())
        )


def test_scene_roots_and_names() -> None:
    model = load_gltf(GLTF / "Fox" / "glTF" / "Fox.gltf")
    assert model.info.scene_roots == (0, 1)
    assert model.skeleton.names[:3] == ("root", "fox", "_rootJoint")
    box = load_gltf(GLTF / "Box" / "glTF" / "Box.gltf")
    assert box.skeleton.names == ("node0", "node1")
    assert list(box.skeleton.parents) == [-1, 0] and bool(box.skeleton.matrix_nodes[0])


# -- variants and meshes ------------------------------------------------------------------------
def assert_same_model(first: Model, second: Model, exact_skeleton: bool = True) -> None:
    a, b = first.skeleton, second.skeleton
    assert a.names == b.names
    np.testing.assert_array_equal(a.parents, b.parents)
    for field in ("translation", "rotation", "scale", "local_rest"):
        if exact_skeleton:
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
        else:
            np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=0, atol=1e-12)
    assert first.clips == second.clips
    assert list(first.clips) == list(second.clips)
    assert first.node_meshes == second.node_meshes
    assert len(first.meshes) == len(second.meshes)
    for mine, theirs in zip(first.meshes, second.meshes, strict=True):
        assert mine.name == theirs.name and mine.base_color == theirs.base_color
        for field in ("positions", "normals", "indices", "colors", "uvs", "texture"):
            x, y = getattr(mine, field), getattr(theirs, field)
            assert (x is None) == (y is None), field
            if x is not None:
                assert x.dtype == y.dtype
                np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize(
    "model, variants, exact",
    [
        ("Box", ["glTF/Box.gltf", "glTF-Binary/Box.glb", "glTF-Embedded/Box.gltf"], True),
        (
            "BoxAnimated",
            ["glTF/BoxAnimated.gltf", "glTF-Binary/BoxAnimated.glb", "glTF-Embedded/BoxAnimated.gltf"],
            True,
        ),
        ("Fox", ["glTF/Fox.gltf", "glTF-Binary/Fox.glb"], True),
        ("AnimatedTriangle", ["glTF/AnimatedTriangle.gltf", "glTF-Embedded/AnimatedTriangle.gltf"], True),
        # The embedded files print a few matrix entries with one digit less (1 ulp apart).
        ("RiggedSimple", ["glTF-Binary/RiggedSimple.glb", "glTF-Embedded/RiggedSimple.gltf"], False),
        ("Duck", ["glTF-Binary/Duck.glb", "glTF-Embedded/Duck.gltf"], False),
    ],
)
def test_variants_load_identically(model: str, variants: list[str], exact: bool) -> None:
    loaded = [load_gltf(GLTF / model / variant) for variant in variants]
    for other in loaded[1:]:
        assert_same_model(loaded[0], other, exact)


def sorted_rows(array: np.ndarray) -> np.ndarray:
    return array[np.lexsort(array.T[::-1])]


@pytest.mark.parametrize("relative", ["Box/glTF-Binary/Box.glb", "Duck/glTF-Binary/Duck.glb"])
def test_meshes_match_trimesh(relative: str) -> None:
    scene = trimesh.load(GLTF / relative, process=False)
    geometry = list(scene.geometry.values())
    model = load_gltf(GLTF / relative)
    assert len(model.meshes) == len(geometry) == 1
    mesh, reference = model.meshes[0], geometry[0]
    assert mesh.indices.shape == reference.faces.shape
    np.testing.assert_allclose(
        sorted_rows(mesh.positions.astype(np.float64)), sorted_rows(reference.vertices)
    )
    np.testing.assert_array_equal(mesh.indices, reference.faces)
    assert mesh.positions.dtype == mesh.normals.dtype == np.float32 and mesh.indices.dtype == np.uint32


def test_mesh_attributes_and_textures() -> None:
    duck = load_gltf(GLTF / "Duck" / "glTF-Binary" / "Duck.glb").meshes[0]
    raw = RawGltf(GLTF / "Duck" / "glTF-Binary" / "Duck.glb")
    primitive = raw.json["meshes"][0]["primitives"][0]
    np.testing.assert_array_equal(
        duck.normals, raw.floats(primitive["attributes"]["NORMAL"]).astype(np.float32)
    )
    np.testing.assert_array_equal(
        duck.uvs, raw.floats(primitive["attributes"]["TEXCOORD_0"]).astype(np.float32)
    )
    assert duck.texture is not None and duck.texture.dtype == np.uint8 and duck.texture.shape[2] == 4
    assert duck.colors is None and duck.base_color == (1.0, 1.0, 1.0, 1.0)
    fox = load_gltf(GLTF / "Fox" / "glTF" / "Fox.gltf")
    mesh = fox.meshes[0]
    assert fox.node_meshes == {1: [0]}
    # Fox has no normals: they are computed, unit length, and face the same way as the faces.
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-6)
    corners = mesh.positions[mesh.indices.astype(np.int64)].astype(np.float64)
    face = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    assert np.mean(np.sum(face * mesh.normals[mesh.indices[:, 0]], axis=1) > 0) > 0.9


def test_summary() -> None:
    summary = gltf_summary(load_gltf(GLTF / "Fox" / "glTF-Binary" / "Fox.glb"))
    assert summary["nodes"] == 26 and summary["meshes"] == 1 and summary["primitives"] == 1
    assert summary["skins"] == 1
    assert [entry["name"] for entry in summary["animations"]] == ["Survey", "Walk", "Run"]
    assert all(
        entry["channels"] == 21 and entry["interpolations"] == ["LINEAR"] for entry in summary["animations"]
    )
    assert summary["animations"][0]["duration"] == pytest.approx(3.4166667461395264)
    json.dumps(summary)
    cube = gltf_summary(load_gltf(NODE_ANIMATIONS / "Animation_Node_04.gltf"))
    assert cube["animations"] == [
        {"name": "animation0", "duration": 2.0, "channels": 1, "interpolations": ["CUBICSPLINE"]}
    ]
    with pytest.raises(player.InvalidArgumentError):
        gltf_summary(Model("x", load_gltf(GLTF / "Box" / "glTF" / "Box.gltf").skeleton))
