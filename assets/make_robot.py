"""Build the built-in robot: an articulated, blocky humanoid of rigid parts, written as a .glb.

Usage: ``python assets/make_robot.py [--out PATH]`` (default: ``assets/models/robot.glb`` beside
this script). The output is deterministic: running the script twice gives byte-identical files.

The model is a glTF 2.0 binary with a node hierarchy (no skin): every part is a mesh drawn at
its node, offset inside the node so that rotating the node pivots the part at its joint::

    root (on the ground, the character's origin)
    └── hips                      (0, 0.95, 0)     pelvis, waist joint
        ├── torso                 (0, 0.08, 0)     chest, orange chest panel
        │   ├── head              (0, 0.47, 0)     neck, head, visor, eyes, ears
        │   ├── upper_arm.L       (+0.29, 0.40, 0) shoulder ball, upper arm
        │   │   └── forearm.L     (0, -0.30, 0)    elbow ball, forearm, orange hand
        │   └── upper_arm.R       (-0.29, 0.40, 0)
        │       └── forearm.R     (0, -0.30, 0)
        ├── thigh.L               (+0.11, -0.05, 0) hip ball, thigh
        │   └── shin.L            (0, -0.42, 0)    knee ball, shin, orange shin guard
        │       └── foot.L        (0, -0.40, 0)    ankle ball, foot
        └── thigh.R ... foot.R    (mirrored in x)

Translations are each node's joint pivot relative to its parent. Y is up, the robot faces +Z
(so its left, ``.L``, is +X), its feet touch y = 0 and the top of its head is at y = 1.8 in the
rest pose (arms hanging straight down). Each node has one mesh with one primitive per colour;
colours are material ``baseColorFactor``s (linear RGB, converted from the sRGB picks below).

Geometry comes from trimesh's primitives (boxes, icospheres, cylinders); boxes and cylinder caps
are flat shaded, spheres and cylinder sides smooth. Vertex data are rounded before conversion to
float32 so that the bytes do not depend on last-bit differences of the maths library. The glTF
container (JSON chunk + BIN chunk) is written here with ``struct`` and ``json``: trimesh's own
exporter would not keep the pivots and names exactly as given.
"""

from __future__ import annotations

import argparse
import json
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

DEFAULT_OUT = Path(__file__).resolve().parent / "models" / "robot.glb"

#: sRGB colour picks of the parts (converted to linear for glTF's baseColorFactor).
COLOURS: dict[str, tuple[float, float, float]] = {
    "body": (0.80, 0.82, 0.85),
    "accent": (0.96, 0.52, 0.13),
    "joint": (0.17, 0.18, 0.20),
    "dark": (0.30, 0.31, 0.34),
    "visor": (0.05, 0.07, 0.10),
    "eye": (0.35, 0.92, 1.00),
}
#: (metallic, roughness) per colour: glossy visor, slightly metallic body.
FINISH: dict[str, tuple[float, float]] = {
    "body": (0.1, 0.55),
    "accent": (0.0, 0.5),
    "joint": (0.3, 0.45),
    "dark": (0.2, 0.6),
    "visor": (0.2, 0.15),
    "eye": (0.0, 0.3),
}

GLB_MAGIC, GLB_VERSION = 0x46546C67, 2
CHUNK_JSON, CHUNK_BIN = 0x4E4F534A, 0x004E4942
FLOAT, UNSIGNED_SHORT, UNSIGNED_INT = 5126, 5123, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


def srgb_to_linear(value: float) -> float:
    """One sRGB component in [0, 1] as linear light (the IEC 61966-2-1 curve)."""
    return value / 12.92 if value <= 0.04045 else ((value + 0.055) / 1.055) ** 2.4


# ---- geometry --------------------------------------------------------------------------------


@dataclass
class Part:
    """Triangles of one rigid piece in its node's frame, with per-vertex normals and a colour name."""

    positions: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    colour: str


def flat(mesh: trimesh.Trimesh, colour: str) -> Part:
    """A mesh flat shaded: three vertices of its own per triangle, with the face normal."""
    positions = mesh.vertices[mesh.faces].reshape(-1, 3)
    normals = np.repeat(mesh.face_normals, 3, axis=0)
    return Part(positions, normals, np.arange(len(positions)).reshape(-1, 3), colour)


def box(low: tuple[float, float, float], high: tuple[float, float, float], colour: str) -> Part:
    """An axis-aligned box between corners ``low`` and ``high`` (flat shaded)."""
    low_a, high_a = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    transform = trimesh.transformations.translation_matrix((low_a + high_a) / 2.0)
    return flat(trimesh.creation.box(extents=high_a - low_a, transform=transform), colour)


def ball(centre: tuple[float, float, float], radius: float, colour: str) -> Part:
    """A smooth sphere (icosphere, 320 triangles) of ``radius`` at ``centre``."""
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    unit = sphere.vertices / np.linalg.norm(sphere.vertices, axis=1, keepdims=True)
    return Part(unit * radius + np.asarray(centre), unit, np.asarray(sphere.faces), colour)


def rod(centre: tuple[float, float, float], radius: float, length: float, axis: str, colour: str) -> Part:
    """A cylinder along ``axis`` ('x' or 'y'): smooth sides, flat caps, 20 sections."""
    # trimesh's cylinder runs along z: turn it onto x (about y) or onto y (about x).
    if axis == "x":
        turn = trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0])
    else:
        turn = trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0])
    mesh = trimesh.creation.cylinder(radius=radius, height=length, sections=20, transform=turn)
    part = flat(mesh, colour)
    direction = np.eye(3)["xy".index(axis)]
    along = part.normals @ direction
    side = np.abs(along) < 0.5
    radial = part.positions[side] - np.outer(part.positions[side] @ direction, direction)
    part.normals[side] = radial / np.linalg.norm(radial, axis=1, keepdims=True)
    part.positions = part.positions + np.asarray(centre)
    return part


# ---- the robot -------------------------------------------------------------------------------


@dataclass
class Node:
    """A glTF node: name, translation from its parent's pivot, parts and children."""

    name: str
    translation: tuple[float, float, float]
    parts: list[Part] = field(default_factory=list)
    children: list[Node] = field(default_factory=list)


def arm(side: str) -> Node:
    """``upper_arm.<side>`` with its forearm: shoulder at the torso's top corner (x mirrored)."""
    sign = 1.0 if side == "L" else -1.0
    forearm = Node(
        f"forearm.{side}",
        (0.0, -0.30, 0.0),
        [
            ball((0.0, 0.0, 0.0), 0.052, "joint"),
            box((-0.048, -0.22, -0.048), (0.048, -0.03, 0.048), "body"),
            box((-0.046, -0.33, -0.058), (0.046, -0.215, 0.058), "accent"),
        ],
    )
    return Node(
        f"upper_arm.{side}",
        (sign * 0.29, 0.40, 0.0),
        [
            ball((0.0, 0.0, 0.0), 0.075, "joint"),
            box((-0.056, -0.28, -0.056), (0.056, -0.03, 0.056), "body"),
            box((-0.06, -0.12, -0.06), (0.06, -0.09, 0.06), "accent"),
        ],
        [forearm],
    )


def leg(side: str) -> Node:
    """``thigh.<side>`` → shin → foot: hip pivot beside the pelvis, knee, ankle (x mirrored)."""
    sign = 1.0 if side == "L" else -1.0
    foot = Node(
        f"foot.{side}",
        (0.0, -0.40, 0.0),
        [
            ball((0.0, 0.0, 0.0), 0.05, "joint"),
            box((-0.066, -0.08, -0.075), (0.066, -0.015, 0.17), "dark"),
            box((-0.068, -0.077, 0.11), (0.068, -0.03, 0.178), "accent"),
        ],
    )
    shin = Node(
        f"shin.{side}",
        (0.0, -0.42, 0.0),
        [
            ball((0.0, 0.0, 0.0), 0.062, "joint"),
            box((-0.06, -0.36, -0.065), (0.06, -0.045, 0.065), "body"),
            box((-0.045, -0.30, 0.065), (0.045, -0.09, 0.08), "accent"),
        ],
        [foot],
    )
    return Node(
        f"thigh.{side}",
        (sign * 0.11, -0.05, 0.0),
        [
            ball((0.0, 0.0, 0.0), 0.07, "joint"),
            box((-0.07, -0.38, -0.075), (0.07, -0.045, 0.075), "body"),
        ],
        [shin],
    )


def robot() -> Node:
    """The whole robot as a node tree (see the module docstring for the layout)."""
    head = Node(
        "head",
        (0.0, 0.47, 0.0),
        [
            rod((0.0, 0.03, 0.0), 0.05, 0.09, "y", "joint"),
            box((-0.14, 0.06, -0.13), (0.14, 0.30, 0.13), "body"),
            box((-0.118, 0.135, 0.125), (0.118, 0.235, 0.142), "visor"),
            box((-0.082, 0.168, 0.138), (-0.032, 0.2, 0.148), "eye"),
            box((0.032, 0.168, 0.138), (0.082, 0.2, 0.148), "eye"),
            rod((0.0, 0.185, 0.0), 0.04, 0.33, "x", "accent"),
        ],
    )
    torso = Node(
        "torso",
        (0.0, 0.08, 0.0),
        [
            box((-0.22, 0.04, -0.13), (0.22, 0.46, 0.13), "body"),
            box((-0.12, 0.24, 0.125), (0.12, 0.38, 0.145), "accent"),
            box((-0.09, 0.10, 0.125), (0.09, 0.13, 0.14), "dark"),
            box((-0.09, 0.15, 0.125), (0.09, 0.18, 0.14), "dark"),
            box((-0.17, 0.43, -0.10), (0.17, 0.47, 0.10), "joint"),
        ],
        [head, arm("L"), arm("R")],
    )
    hips = Node(
        "hips",
        (0.0, 0.95, 0.0),
        [
            box((-0.17, -0.10, -0.11), (0.17, 0.04, 0.11), "body"),
            box((-0.175, -0.02, -0.115), (0.175, 0.015, 0.115), "accent"),
            rod((0.0, 0.08, 0.0), 0.12, 0.10, "y", "joint"),
        ],
        [torso, leg("L"), leg("R")],
    )
    return Node("root", (0.0, 0.0, 0.0), [], [hips])


# ---- glTF writer -----------------------------------------------------------------------------


class GlbWriter:
    """Collects buffer views, accessors, materials, meshes and nodes into one glTF 2.0 binary."""

    def __init__(self) -> None:
        self.binary = bytearray()
        self.gltf: dict = {
            "asset": {"version": "2.0", "generator": "player assets/make_robot.py"},
            "scene": 0,
            "scenes": [{"name": "robot", "nodes": [0]}],
            "nodes": [],
            "meshes": [],
            "materials": [],
            "accessors": [],
            "bufferViews": [],
            "buffers": [],
        }
        self.material_index: dict[str, int] = {}

    def view(self, data: bytes, target: int) -> int:
        """Append ``data`` (4-byte aligned) as a buffer view; its index."""
        self.binary += b"\0" * (-len(self.binary) % 4)
        self.gltf["bufferViews"].append(
            {"buffer": 0, "byteOffset": len(self.binary), "byteLength": len(data), "target": target}
        )
        self.binary += data
        return len(self.gltf["bufferViews"]) - 1

    def accessor(self, array: np.ndarray, target: int, bounds: bool = False) -> int:
        """An accessor over a new view of ``array`` (float32 VEC3, or integer SCALAR indices)."""
        if array.dtype == np.float32:
            entry = {"componentType": FLOAT, "type": "VEC3"}
        else:
            entry = {"componentType": UNSIGNED_SHORT if array.dtype == np.uint16 else UNSIGNED_INT}
            entry["type"] = "SCALAR"
        entry = {"bufferView": self.view(array.tobytes(), target), **entry, "count": len(array)}
        if bounds:
            entry["min"] = [float(v) for v in array.min(axis=0)]
            entry["max"] = [float(v) for v in array.max(axis=0)]
        self.gltf["accessors"].append(entry)
        return len(self.gltf["accessors"]) - 1

    def material(self, colour: str) -> int:
        """The material of a colour name (created on first use)."""
        if colour not in self.material_index:
            metallic, roughness = FINISH[colour]
            factor = [round(srgb_to_linear(c), 6) for c in COLOURS[colour]] + [1.0]
            self.gltf["materials"].append(
                {
                    "name": colour,
                    "pbrMetallicRoughness": {
                        "baseColorFactor": factor,
                        "metallicFactor": metallic,
                        "roughnessFactor": roughness,
                    },
                }
            )
            self.material_index[colour] = len(self.gltf["materials"]) - 1
        return self.material_index[colour]

    def mesh(self, name: str, parts: list[Part]) -> int:
        """One mesh of ``parts``: a primitive per colour (in order of first use)."""
        primitives = []
        for colour in dict.fromkeys(part.colour for part in parts):
            group = [part for part in parts if part.colour == colour]
            offsets = np.cumsum([0] + [len(part.positions) for part in group])
            positions = np.round(np.concatenate([p.positions for p in group]), 5).astype(np.float32)
            normals = np.concatenate([p.normals for p in group])
            normals = np.round(normals / np.linalg.norm(normals, axis=1, keepdims=True), 6)
            faces = np.concatenate([p.faces + offset for p, offset in zip(group, offsets[:-1], strict=True)])
            index_type = np.uint16 if len(positions) < 65535 else np.uint32
            primitives.append(
                {
                    "attributes": {
                        "POSITION": self.accessor(positions, ARRAY_BUFFER, bounds=True),
                        "NORMAL": self.accessor(normals.astype(np.float32), ARRAY_BUFFER),
                    },
                    "indices": self.accessor(faces.reshape(-1).astype(index_type), ELEMENT_ARRAY_BUFFER),
                    "material": self.material(colour),
                    "mode": 4,
                }
            )
        self.gltf["meshes"].append({"name": name, "primitives": primitives})
        return len(self.gltf["meshes"]) - 1

    def node(self, node: Node) -> int:
        """Add ``node`` and its subtree (depth first, parents before children); its index."""
        entry: dict = {"name": node.name}
        if any(node.translation):
            entry["translation"] = [float(v) for v in node.translation]
        index = len(self.gltf["nodes"])
        self.gltf["nodes"].append(entry)
        if node.parts:
            entry["mesh"] = self.mesh(node.name, node.parts)
        if node.children:
            entry["children"] = [self.node(child) for child in node.children]
        return index

    def glb(self) -> bytes:
        """The finished file: header, JSON chunk (space padded), BIN chunk (zero padded)."""
        self.binary += b"\0" * (-len(self.binary) % 4)
        self.gltf["buffers"] = [{"byteLength": len(self.binary)}]
        text = json.dumps(self.gltf, separators=(",", ":")).encode("utf-8")
        text += b" " * (-len(text) % 4)
        total = 12 + 8 + len(text) + 8 + len(self.binary)
        return b"".join(
            [
                struct.pack("<III", GLB_MAGIC, GLB_VERSION, total),
                struct.pack("<II", len(text), CHUNK_JSON),
                text,
                struct.pack("<II", len(self.binary), CHUNK_BIN),
                bytes(self.binary),
            ]
        )


def build_glb() -> bytes:
    """The robot as .glb bytes."""
    writer = GlbWriter()
    writer.node(robot())
    return writer.glb()


def main(argv: list[str] | None = None) -> None:
    """Write the robot to ``--out`` (default ``assets/models/robot.glb``)."""
    parser = argparse.ArgumentParser(description="Build the built-in robot model (.glb).")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output .glb path")
    args = parser.parse_args(argv)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    data = build_glb()
    args.out.write_bytes(data)
    print(f"wrote {args.out} ({len(data)} bytes)")


if __name__ == "__main__":
    main()
