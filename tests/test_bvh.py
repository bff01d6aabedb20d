"""BVH loader: the third-party sample files against an independent parser, scipy and FK; bad files."""

from __future__ import annotations

import itertools
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp

import player
import player.loaders.gltf
import player.loaders.mesh
import player.loaders.scene_file
from player.animation.binding import PoseBinding
from player.animation.rotation_channel import RotationChannel
from player.errors import BvhFormatError, FileReadError
from player.loaders.bvh import _motion_rows, _plain_values, _read_bvh_text, bone_segments, load_bvh, parse_bvh
from player.loaders.model import Model
from player.loaders.motion_numbers import CONVERTED, NEEDS_EXACT, NOT_NUMBERS, scan_numbers
from player.maths import quaternion as quat

SAMPLES = Path(__file__).resolve().parents[1].parent / "shared" / "samples"
BVH = SAMPLES / "bvh"

#: Hand-checked from the file headers: (stem, joints, channels, frames, frame time, rotation order).
SAMPLE_FILES = [
    ("AV_8Walk_Meredith_HVHA_Rep1", 23, 72, 1064, 0.008333, "XYZ"),
    ("sinusoidal", 4, 15, 120, 0.016666666666666666, "XYZ"),
    ("test_freebvh", 55, 168, 69, 0.0333333, "ZYX"),
]
SAMPLE_IDS = [entry[0] for entry in SAMPLE_FILES]


# --------------------------------------------------------------------------- an independent reader


@dataclass
class RefNode:
    """A node as the reference reader sees it: joints and End Sites alike."""

    name: str
    parent: int
    end_site: bool
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    channels: list[str] = field(default_factory=list)
    first_column: int = 0

    def values(self, row: np.ndarray) -> dict[str, float]:
        """This node's channel values in one motion row, by channel name."""
        return dict(
            zip(self.channels, row[self.first_column : self.first_column + len(self.channels)], strict=True)
        )

    def series(self, motion: np.ndarray, names: list[str]) -> np.ndarray:
        """The named channels of this node over all frames, (frames, len(names))."""
        return motion[:, [self.first_column + self.channels.index(name) for name in names]]

    def angles(self, motion: np.ndarray) -> np.ndarray:
        """Rotation channel values (degrees) in channel order, (frames, axes)."""
        return self.series(motion, [f"{axis}rotation" for axis in self.order])

    @property
    def order(self) -> str:
        """Rotation axes in channel order."""
        return "".join(name[0] for name in self.channels if name.endswith("rotation"))


@dataclass
class RefFile:
    """What the reference reader returns."""

    nodes: list[RefNode]
    frame_time: float
    motion: np.ndarray

    @property
    def joints(self) -> list[RefNode]:
        """ROOT and JOINT nodes."""
        return [node for node in self.nodes if not node.end_site]


def reference_read(path: Path) -> RefFile:
    """A deliberately simple whitespace-token BVH reader (single-token joint names, valid files)."""
    tokens = path.read_text().split()
    assert tokens[0] == "HIERARCHY"
    nodes: list[RefNode] = []
    stack: list[int] = []
    columns = 0
    i = 1
    while tokens[i] != "MOTION":
        token = tokens[i]
        if token in ("ROOT", "JOINT"):
            nodes.append(RefNode(tokens[i + 1], stack[-1] if stack else -1, False))
            i += 2
        elif token == "End":
            assert tokens[i + 1] == "Site"
            nodes.append(RefNode(nodes[stack[-1]].name + "_end", stack[-1], True))
            i += 2
        elif token == "{":
            stack.append(len(nodes) - 1)
            i += 1
        elif token == "}":
            stack.pop()
            i += 1
        elif token == "OFFSET":
            nodes[stack[-1]].offset = np.array([float(x) for x in tokens[i + 1 : i + 4]])
            i += 4
        elif token == "CHANNELS":
            count = int(tokens[i + 1])
            nodes[stack[-1]].channels = tokens[i + 2 : i + 2 + count]
            nodes[stack[-1]].first_column = columns
            columns += count
            i += 2 + count
        else:
            raise AssertionError(f"reference reader: unexpected {token!r}")
    assert tokens[i + 1 : i + 2] == ["Frames:"] and tokens[i + 3 : i + 5] == ["Frame", "Time:"]
    frames, frame_time = int(tokens[i + 2]), float(tokens[i + 5])
    motion = np.array([float(x) for x in tokens[i + 6 :]]).reshape(frames, columns)
    return RefFile(nodes, frame_time, motion)


def reference_local(node: RefNode, row: np.ndarray) -> np.ndarray:
    """Local 4x4 of a node in one frame: translation = position channels (else OFFSET), then rotation."""
    values = node.values(row)
    local = np.eye(4)
    local[:3, 3] = [values.get(f"{axis}position", node.offset[k]) for k, axis in enumerate("XYZ")]
    if node.order:
        angles = [values[f"{axis}rotation"] for axis in node.order]
        local[:3, :3] = Rotation.from_euler(node.order, angles, degrees=True).as_matrix()
    return local


def reference_world(ref: RefFile, frame: int) -> np.ndarray:
    """World matrices (N, 4, 4) of one frame by recursive forward kinematics."""
    children: dict[int, list[int]] = {}
    for index, node in enumerate(ref.nodes):
        children.setdefault(node.parent, []).append(index)
    world = np.zeros((len(ref.nodes), 4, 4))

    def visit(index: int, parent_world: np.ndarray) -> None:
        world[index] = parent_world @ reference_local(ref.nodes[index], ref.motion[frame])
        for child in children.get(index, []):
            visit(child, world[index])

    for root in children[-1]:
        visit(root, np.eye(4))
    return world


def assert_same_rotations(actual: np.ndarray, expected: np.ndarray, atol: float = 1e-9) -> None:
    """Quaternions (..., 4) equal up to sign (q and -q are the same rotation)."""
    distance = np.minimum(
        np.linalg.norm(actual - expected, axis=-1), np.linalg.norm(actual + expected, axis=-1)
    )
    assert float(distance.max(initial=0.0)) < atol


@pytest.fixture(scope="module", params=SAMPLE_FILES, ids=SAMPLE_IDS)
def sample(request: pytest.FixtureRequest) -> tuple[tuple, Model, RefFile]:
    """(header facts, loaded model, reference reading) of one sample file."""
    entry = request.param
    path = BVH / f"{entry[0]}.bvh"
    return entry, load_bvh(path), reference_read(path)


# --------------------------------------------------------------------------- the sample files


def test_sample_structure_matches_header_and_reference(sample) -> None:
    (stem, joints, channels, frames, frame_time, order), model, ref = sample
    assert len(ref.joints) == joints
    assert sum(len(node.channels) for node in ref.nodes) == channels
    assert ref.motion.shape == (frames, channels)
    assert ref.frame_time == frame_time
    assert {node.order for node in ref.joints} == {order}
    skeleton = model.skeleton
    assert skeleton.names == tuple(node.name for node in ref.nodes)
    assert skeleton.parents.tolist() == [node.parent for node in ref.nodes]
    np.testing.assert_array_equal(skeleton.translation, [node.offset for node in ref.nodes])
    np.testing.assert_array_equal(skeleton.rotation, np.tile([0.0, 0.0, 0.0, 1.0], (len(ref.nodes), 1)))
    assert list(model.clips) == [stem]
    clip = model.clip()
    assert clip.name == stem and model.meshes == []
    assert clip.start == 0.0 and clip.end == (frames - 1) * frame_time
    for track in clip.tracks:
        np.testing.assert_array_equal(track.channel.times, np.arange(frames) * frame_time)


def test_sample_tracks_are_one_per_animated_property(sample) -> None:
    _, model, ref = sample
    clip = model.clip()
    expected = []
    for node in ref.joints:
        if any(name.endswith("position") for name in node.channels):
            expected.append((node.name, "translation"))
        if node.order:
            expected.append((node.name, "rotation"))
    assert [(track.target, track.path) for track in clip.tracks] == expected
    for track in clip.tracks:
        if track.path == "rotation":
            assert track.channel.interpolation == "slerp"
        else:
            assert set(track.channel.rule_in) == set(track.channel.rule_out) == {"linear"}


def test_sample_rotations_on_frames_equal_scipy(sample) -> None:
    _, model, ref = sample
    clip = model.clip()
    frames = ref.motion.shape[0]
    pose = player.Sampler(clip, frames).sample(np.arange(frames) * ref.frame_time, mode="random")
    for node in ref.joints:
        angles = node.angles(ref.motion)
        expected = Rotation.from_euler(node.order.upper(), angles, degrees=True).as_quat()
        assert_same_rotations(pose.get(node.name, "rotation"), expected)


def test_sample_rotations_between_frames_equal_scipy_slerp(sample) -> None:
    _, model, ref = sample
    clip = model.clip()
    frames = ref.motion.shape[0]
    rng = np.random.default_rng(7)
    spans = rng.integers(0, frames - 1, 300)
    times = (spans + rng.uniform(0.02, 0.98, 300)) * ref.frame_time
    pose = player.Sampler(clip, 300).sample(times, mode="random")
    key_times = np.arange(frames) * ref.frame_time
    for node in ref.joints:
        angles = node.angles(ref.motion)
        expected = Slerp(key_times, Rotation.from_euler(node.order, angles, degrees=True))(times).as_quat()
        assert_same_rotations(pose.get(node.name, "rotation"), expected)


def test_sample_root_translation_is_the_position_channels_and_lerps(sample) -> None:
    _, model, ref = sample
    clip = model.clip()
    root = ref.nodes[0]
    positions = root.series(ref.motion, ["Xposition", "Yposition", "Zposition"])
    frames = len(positions)
    on_keys = player.Sampler(clip, frames).sample(np.arange(frames) * ref.frame_time, mode="random")
    np.testing.assert_array_equal(on_keys.get(root.name, "translation"), positions)
    rng = np.random.default_rng(3)
    spans = rng.integers(0, frames - 1, 200)
    fraction = rng.uniform(0.0, 1.0, 200)
    between = player.Sampler(clip, 200).sample((spans + fraction) * ref.frame_time, mode="random")
    f = fraction[:, None]
    expected = (1 - f) * positions[spans] + f * positions[spans + 1]
    np.testing.assert_allclose(between.get(root.name, "translation"), expected, rtol=0, atol=1e-9)


def test_sample_world_matrices_equal_forward_kinematics(sample) -> None:
    _, model, ref = sample
    clip = model.clip()
    frames = np.array([0, 1, ref.motion.shape[0] // 2, ref.motion.shape[0] - 1])
    pose = player.Sampler(clip, len(frames)).sample(frames * ref.frame_time, mode="random")
    world = PoseBinding(model.skeleton, clip.compile()).world_matrices(pose)
    for instance, frame in enumerate(frames):
        np.testing.assert_allclose(world[instance], reference_world(ref, int(frame)), rtol=0, atol=1e-9)


def test_bone_segments_pair_every_child_with_its_parent(sample) -> None:
    _, model, ref = sample
    segments = bone_segments(model.skeleton)
    assert segments == [(node.parent, index) for index, node in enumerate(ref.nodes) if node.parent >= 0]
    assert all(isinstance(a, int) and isinstance(b, int) for a, b in segments)


def test_walk_has_end_sites_as_leaves() -> None:
    skeleton = load_bvh(BVH / "AV_8Walk_Meredith_HVHA_Rep1.bvh").skeleton
    assert skeleton.count == 30
    assert skeleton.names[:4] == ("Hips", "Spine", "Head", "Head_end")
    assert skeleton.parents[3] == 2 and not np.isin(3, skeleton.parents)
    np.testing.assert_array_equal(skeleton.translation[0], [11.2666, 35.4190, -54.3259])


# --------------------------------------------------------------------------- a hand-written file

SMALL = """HIERARCHY
ROOT hips
{
  OFFSET 1 2 3
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT spine
  {
    OFFSET 0 5 0
    CHANNELS 3 Yrotation Xrotation Zrotation
    JOINT arm
    {
      OFFSET 2 0 0
      CHANNELS 6 Zrotation Yposition Xrotation Xposition Zposition Yrotation
      End Site
      {
        OFFSET 1 0 0
      }
    }
  }
  JOINT leg
  {
    OFFSET 0 -1 0
    CHANNELS 1 Xrotation
    End Site
    {
      OFFSET 0 -3 0
    }
  }
  JOINT tail
  {
    OFFSET 0 0 -1
    CHANNELS 0
  }
}
ROOT prop
{
  OFFSET 5 0 0
  CHANNELS 2 Yposition Zrotation
}
MOTION
Frames: 3
Frame Time: 0.5
0.5 1 -2 10 20 30 40 -50 60 70 7 80 8 9 90 15 1.5 45
1 2 3 -10 -20 -30 -40 50 -60 -70 -7 -80 -8 -9 -90 -15 2.5 -45
0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0
"""


def write(tmp_path: Path, text: str | bytes, name: str = "small.bvh") -> Path:
    """Write ``text`` to ``tmp_path / name`` exactly as given (no newline translation)."""
    path = tmp_path / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


def test_small_file_structure(tmp_path: Path) -> None:
    model = load_bvh(write(tmp_path, SMALL))
    skeleton = model.skeleton
    assert skeleton.names == ("hips", "spine", "arm", "arm_end", "leg", "leg_end", "tail", "prop")
    assert skeleton.parents.tolist() == [-1, 0, 1, 2, 0, 4, 0, -1]
    np.testing.assert_array_equal(
        skeleton.translation,
        [[1, 2, 3], [0, 5, 0], [2, 0, 0], [1, 0, 0], [0, -1, 0], [0, -3, 0], [0, 0, -1], [5, 0, 0]],
    )
    clip = model.clip("small")
    labels = [track.label for track in clip.tracks]
    assert labels == [
        "hips.translation",
        "hips.rotation",
        "spine.rotation",
        "arm.translation",
        "arm.rotation",
        "leg.rotation",
        "prop.translation",
        "prop.rotation",
    ]
    assert clip.end == 1.0


def turn(axis: str, degrees: list[float]) -> Rotation:
    """Elementary rotations about one axis, one per frame."""
    return Rotation.from_euler(axis, np.array(degrees)[:, None], degrees=True)


def test_small_file_values_use_each_joints_own_order(tmp_path: Path) -> None:
    clip = load_bvh(write(tmp_path, SMALL)).clip()
    pose = player.Sampler(clip, 3).sample([0.0, 0.5, 1.0], mode="random")
    # Each joint composes its rotation channels in its own order, intrinsic: q = q1 * q2 * q3.
    expected = {
        "hips": turn("z", [10, -10, 0]) * turn("x", [20, -20, 0]) * turn("y", [30, -30, 0]),
        "spine": turn("y", [40, -40, 0]) * turn("x", [-50, 50, 0]) * turn("z", [60, -60, 0]),
        "arm": turn("z", [70, -70, 0]) * turn("x", [80, -80, 0]) * turn("y", [90, -90, 0]),
        "leg": turn("x", [15, -15, 0]),
        "prop": turn("z", [45, -45, 0]),
    }
    for joint, rotation in expected.items():
        assert_same_rotations(pose.get(joint, "rotation"), rotation.as_quat())
    # Position channels replace the OFFSET, also on a non-root joint; a missing component keeps
    # the OFFSET's value.
    np.testing.assert_array_equal(pose.get("hips", "translation"), [[0.5, 1, -2], [1, 2, 3], [0, 0, 0]])
    np.testing.assert_array_equal(pose.get("arm", "translation"), [[8, 7, 9], [-8, -7, -9], [0, 0, 0]])
    np.testing.assert_array_equal(pose.get("prop", "translation"), [[5, 1.5, 0], [5, 2.5, 0], [5, 0, 0]])


@pytest.mark.parametrize("name", ["small", "walk"])
def test_rotation_keys_are_from_euler_of_angles_copied_column_by_column(tmp_path: Path, name: str) -> None:
    """Adjacent rotation columns are handed to ``from_euler`` as a view of the motion, others
    (interleaved with positions, fewer than three) copied into zero-filled angles: both give the
    channel that angles copied column by column give, bit for bit."""
    path = write(tmp_path, SMALL) if name == "small" else BVH / "AV_8Walk_Meredith_HVHA_Rep1.bvh"
    bvh, clip = parse_bvh(_read_bvh_text(path), str(path)), load_bvh(path).clip()
    times = np.arange(bvh.frame_count) * bvh.frame_time
    for joint in bvh.joints:
        order = joint.rotation_order
        if not order:
            continue
        angles = np.zeros((bvh.frame_count, 3))
        for axis, letter in enumerate(order):
            angles[:, axis] = bvh.motion[:, joint.column(f"{letter}rotation")]
        full = order + "".join(letter for letter in "XYZ" if letter not in order)
        expected = RotationChannel(times, quat.from_euler(angles, full, degrees=True))
        channel = clip.track(joint.name, "rotation").channel
        assert channel == expected
        assert channel.values.tobytes() == expected.values.tobytes()
        assert channel.aligned_values.tobytes() == expected.aligned_values.tobytes()


def test_small_file_world_matrices_equal_forward_kinematics(tmp_path: Path) -> None:
    path = write(tmp_path, SMALL)
    model, ref = load_bvh(path), reference_read(path)
    clip = model.clip()
    pose = player.Sampler(clip, 3).sample([0.0, 0.5, 1.0], mode="random")
    world = PoseBinding(model.skeleton, clip.compile()).world_matrices(pose)
    for frame in range(3):
        np.testing.assert_allclose(world[frame], reference_world(ref, frame), rtol=0, atol=1e-12)


def test_layout_variants_parse_the_same(tmp_path: Path) -> None:
    """CRLF or CR endings, tabs, braces on the header line, blank lines, a BOM, lower-case keywords."""
    reference = load_bvh(write(tmp_path, SMALL))
    variants = {
        "crlf": SMALL.replace("\n", "\r\n"),
        "cr": SMALL.replace("\n", "\r"),
        "tabs": SMALL.replace("  ", "\t").replace(" ", " \t "),
        "braces": SMALL.replace("\n  {", " {").replace("\n    {", " {").replace("\n{", "{"),
        "blank": SMALL.replace("\n", "\n\n"),
        "bom": "\ufeff" + SMALL,
        "lower": SMALL.replace("Xrotation", "xrotation").replace("End Site", "end site"),
        "no_final_newline": SMALL.rstrip("\n"),
    }
    for name, text in variants.items():
        model = load_bvh(write(tmp_path, text, f"{name}.bvh"))
        assert model.skeleton.names == reference.skeleton.names, name
        np.testing.assert_array_equal(model.skeleton.translation, reference.skeleton.translation)
        clip = model.clip()
        assert clip.name == name
        assert [t.label for t in clip.tracks] == [t.label for t in reference.clip().tracks], name
        for ours, theirs in zip(clip.tracks, reference.clip().tracks, strict=True):
            assert ours.channel == theirs.channel, name


def test_end_site_names_are_made_unique(tmp_path: Path) -> None:
    text = """HIERARCHY
ROOT a
{
  OFFSET 0 0 0
  CHANNELS 3 Xrotation Yrotation Zrotation
  End Site
  {
    OFFSET 1 0 0
  }
  End Site
  {
    OFFSET 0 1 0
  }
  JOINT a_end
  {
    OFFSET 0 0 1
    CHANNELS 0
  }
}
MOTION
Frames: 1
Frame Time: 0.1
1 2 3
"""
    skeleton = load_bvh(write(tmp_path, text)).skeleton
    assert skeleton.names == ("a", "a_end2", "a_end3", "a_end")
    assert skeleton.parents.tolist() == [-1, 0, 0, 0]


def test_a_name_after_end_site_is_ignored(tmp_path: Path) -> None:
    """``End Site LeftToe``, as some writers put it (Blender ignores the name): it was refused
    ("expected '{' to open the End Site ..., got 'LeftToe'")."""
    text = SMALL.replace("      End Site\n", "      End Site arm tip\n")
    text = text.replace("    End Site\n    {", "    End Site x {")  # the brace on the same line
    assert text.count("End Site arm tip") == 1 and text.count("End Site x {") == 1
    model, reference = load_bvh(write(tmp_path, text, "named.bvh")), load_bvh(write(tmp_path, SMALL))
    assert model.skeleton.names == reference.skeleton.names
    np.testing.assert_array_equal(model.skeleton.translation, reference.skeleton.translation)


def test_joint_names_may_hold_spaces_and_colons(tmp_path: Path) -> None:
    text = SMALL.replace("JOINT spine", "JOINT mixamo:Spine 1").replace("ROOT prop", "ROOT prop two")
    names = load_bvh(write(tmp_path, text)).skeleton.names
    assert names[1] == "mixamo:Spine 1" and names[-1] == "prop two"


def test_offset_and_channels_come_in_either_order_and_channels_may_be_missing(tmp_path: Path) -> None:
    """CHANNELS before OFFSET, and a joint with no CHANNELS line (zero channels: static at its
    OFFSET), read as the usual layout; both had been refused."""
    reference = load_bvh(write(tmp_path, SMALL))
    lines = SMALL.split("\n")
    for first in (3, 7, 11):  # the OFFSET / CHANNELS pairs of hips, spine and arm
        assert lines[first].lstrip().startswith("OFFSET") and lines[first + 1].lstrip().startswith("CHANNELS")
        lines[first], lines[first + 1] = lines[first + 1], lines[first]
    text = "\n".join(lines).replace("    CHANNELS 0\n", "")
    assert text.count("CHANNELS") == SMALL.count("CHANNELS") - 1
    model = load_bvh(write(tmp_path, text, "reordered.bvh"))
    assert model.skeleton.names == reference.skeleton.names
    np.testing.assert_array_equal(model.skeleton.translation, reference.skeleton.translation)
    tracks, expected = model.clip().tracks, reference.clip().tracks
    assert [t.label for t in tracks] == [t.label for t in expected]
    for ours, theirs in zip(tracks, expected, strict=True):
        assert ours.channel == theirs.channel
    np.testing.assert_array_equal(parse_bvh(text).motion, parse_bvh(SMALL).motion)


def test_a_joint_without_channels_between_animated_ones_takes_no_columns(tmp_path: Path) -> None:
    """A ROOT and a middle JOINT without CHANNELS: the columns go to the joints that have them."""
    text = (
        "HIERARCHY\nROOT base\n{\n OFFSET 1 2 3\n JOINT hips\n {\n"
        "  CHANNELS 3 Xposition Yposition Zposition\n  OFFSET 0 1 0\n"
        "  JOINT mid\n  {\n   OFFSET 0 2 0\n   JOINT knee\n   {\n"
        "    OFFSET 0 3 0\n    CHANNELS 1 Zrotation\n    End Site\n    {\n     OFFSET 0 4 0\n    }\n"
        "   }\n  }\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.5\n7 8 9 90\n4 5 6 -90\n"
    )
    bvh = parse_bvh(text)
    assert [(j.name, j.channels, j.first_column) for j in bvh.joints] == [
        ("base", (), 0),
        ("hips", ("Xposition", "Yposition", "Zposition"), 0),
        ("mid", (), 3),
        ("knee", ("Zrotation",), 3),
    ]
    model = load_bvh(write(tmp_path, text, "static.bvh"))
    clip = model.clip()
    assert [t.label for t in clip.tracks] == ["hips.translation", "knee.rotation"]
    np.testing.assert_array_equal(
        model.skeleton.translation, [[1, 2, 3], [0, 1, 0], [0, 2, 0], [0, 3, 0], [0, 4, 0]]
    )
    pose = player.Sampler(clip, 2).sample([0.0, 0.5], mode="random")
    np.testing.assert_array_equal(pose.get("hips", "translation"), [[7, 8, 9], [4, 5, 6]])
    assert_same_rotations(pose.get("knee", "rotation"), turn("z", [90, -90]).as_quat())


def test_single_frame_clip_is_constant(tmp_path: Path) -> None:
    text = SMALL.replace("Frames: 3", "Frames: 1").rsplit("\n", 3)[0] + "\n"
    clip = load_bvh(write(tmp_path, text)).clip()
    assert clip.end == 0.0
    pose = player.Sampler(clip, 2).sample([0.0, 5.0], mode="random")
    np.testing.assert_array_equal(pose.get("hips", "translation"), [[0.5, 1, -2]] * 2)


def test_parse_bvh_exposes_the_raw_channels() -> None:
    bvh = parse_bvh(SMALL, "small.bvh")
    assert bvh.frame_count == 3 and bvh.channel_count == 18 and bvh.frame_time == 0.5
    arm = bvh.joints[2]
    assert arm.name == "arm" and arm.rotation_order == "ZXY" and arm.column("Xposition") == 12
    assert bvh.joints[4].channels == () and bvh.joints[4].rotation_order == ""


# --------------------------------------------------------------------------- random files


@st.composite
def random_bvh(draw: st.DrawFn) -> str:
    """A random valid BVH text: a random tree, random channel subsets in random orders."""
    count = draw(st.integers(1, 6))
    parents = [-1] + [draw(st.integers(-1, i - 1)) for i in range(1, count)]
    names = ["Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"]
    channels = [
        draw(st.permutations(names).flatmap(lambda p: st.integers(0, 6).map(lambda n, p=p: p[:n])))
        for _ in range(count)
    ]
    offsets = [draw(st.lists(st.integers(-20, 20), min_size=3, max_size=3)) for _ in range(count)]
    frames = draw(st.integers(1, 4))
    width = sum(len(c) for c in channels)
    if width == 0:
        channels[0] = ["Zrotation"]
        width = 1
    motion = draw(
        st.lists(
            st.lists(st.floats(-400, 400, allow_nan=False), min_size=width, max_size=width),
            min_size=frames,
            max_size=frames,
        )
    )
    lines = ["HIERARCHY"]

    def emit(node: int, depth: int) -> None:
        pad = "  " * depth
        lines.append(f"{pad}{'ROOT' if parents[node] < 0 else 'JOINT'} j{node}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {' '.join(map(str, offsets[node]))}")
        lines.append(f"{pad}  CHANNELS {len(channels[node])} {' '.join(channels[node])}".rstrip())
        for child in range(node + 1, count):
            if parents[child] == node:
                emit(child, depth + 1)
        lines.append(pad + "}")

    for root in range(count):
        if parents[root] < 0:
            emit(root, 0)
    lines += ["MOTION", f"Frames: {frames}", "Frame Time: 0.25"]
    lines += [" ".join(repr(v) for v in row) for row in motion]
    return "\n".join(lines) + "\n"


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_bvh())
def test_random_files_match_forward_kinematics(text: str) -> None:
    with tempfile.TemporaryDirectory() as folder:
        path = write(Path(folder), text, "random.bvh")
        model, ref = load_bvh(path), reference_read(path)
    clip = model.clip()
    frames = ref.motion.shape[0]
    assert model.skeleton.names == tuple(node.name for node in ref.nodes)
    pose = player.Sampler(clip, frames).sample(np.arange(frames) * 0.25, mode="random")
    world = PoseBinding(model.skeleton, clip.compile()).world_matrices(pose)
    for frame in range(frames):
        np.testing.assert_allclose(world[frame], reference_world(ref, frame), rtol=0, atol=1e-9)


# --------------------------------------------------------------------------- bad files

BASE = """HIERARCHY
ROOT hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT knee
\t{
\t\tOFFSET 0 -4 0
\t\tCHANNELS 3 Xrotation Yrotation Zrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 -4 0
\t\t}
\t}
}
MOTION
Frames: 2
Frame Time: 0.04
0 1 2 3 4 5 6 7 8
1 2 3 4 5 6 7 8 9
"""
BASE_LINES = BASE.split("\n")


def edit(line: int, new: str | None = None, *, insert: str | None = None) -> str:
    """BASE with line ``line`` (1-based) replaced by ``new`` (None: deleted), or ``insert`` put before it."""
    lines = list(BASE_LINES)
    if insert is not None:
        lines.insert(line - 1, insert)
    elif new is None:
        del lines[line - 1]
    else:
        lines[line - 1] = new
    return "\n".join(lines)


def test_base_file_is_valid(tmp_path: Path) -> None:
    model = load_bvh(write(tmp_path, BASE, "base.bvh"))
    assert model.skeleton.names == ("hips", "knee", "knee_end")


# (case id, file text, line the error names, words the message must contain)
BAD_FILES = [
    ("no_motion", BASE.split("MOTION")[0], 15, "no MOTION section"),
    ("frames_zero", edit(17, "Frames: 0"), 17, "no motion"),
    ("frames_negative", edit(17, "Frames: -3"), 17, "no motion"),
    ("frames_fraction", edit(17, "Frames: 2.5"), 17, "whole number"),
    ("frames_missing", edit(17), 17, "expected 'Frames: N'"),
    ("frames_line_empty_value", edit(17, "Frames:"), 17, "expected 'Frames: N'"),
    ("frame_time_missing", edit(18), 18, "expected 'Frame Time"),
    ("frame_time_zero", edit(18, "Frame Time: 0"), 18, "must be > 0"),
    ("frame_time_negative", edit(18, "Frame Time: -0.04"), 18, "must be > 0"),
    ("frame_time_nan", edit(18, "Frame Time: nan"), 18, "not a finite number"),
    ("frame_time_text", edit(18, "Frame Time: fast"), 18, "expected a number"),
    ("row_short", edit(20, "1 2 3 4 5 6 7 8"), 20, "motion row 2 has 8 values, but the CHANNELS add up to 9"),
    ("row_long", edit(19, "0 1 2 3 4 5 6 7 8 9"), 19, "motion row 1 has 10 values"),
    ("too_few_rows", edit(17, "Frames: 3"), 20, "announces 3 motion rows, but the file has 2"),
    ("too_many_rows", edit(17, "Frames: 1"), 20, "after the last of the 1 motion rows"),
    ("garbage_after_rows", BASE + "\nthe end\n", 22, "unexpected text after the last"),
    ("row_not_a_number", edit(19, "0 1 2 3 4 x 6 7 8"), 19, "expected a number, got 'x'"),
    ("row_nan", edit(20, "1 2 3 nan 5 6 7 8 9"), 20, "'nan' is not a finite number"),
    ("row_inf", edit(20, "1 2 3 4 5 6 7 8 -inf"), 20, "'-inf' is not a finite number"),
    ("row_overflow", edit(19, "0 1 2 3 4 5 6 7 1e999"), 19, "overflows"),
    ("row_underscore", edit(19, "0 1 2 3 4 5 6 7 1_0"), 19, "expected a number, got '1_0'"),
    ("row_huge_jump", edit(19, "1e308 1 2 3 4 5 6 7 8").replace("\n1 2", "\n-1e308 2"), 2, "cannot be keyed"),
    ("row_comma", edit(19, "0 1 2 3 4 5 6 7 8,0"), 19, "expected a number"),
    # plain characters only (the whole block is then checked by float() alone): still refused
    ("row_bare_exponent", edit(20, "1 2 3 4 1e 6 7 8 9"), 20, "motion row 2: expected a number, got '1e'"),
    ("row_two_points", edit(19, "0 1 2 3 4 5 1.2.3 7 8"), 19, "motion row 1: expected a number, got '1.2.3'"),
    ("row_two_signs", edit(19, "0 --1 2 3 4 5 6 7 8"), 19, "expected a number, got '--1'"),
    ("row_lone_point", edit(20, "1 2 3 4 5 6 7 . 9"), 20, "expected a number, got '.'"),
    ("missing_close_brace", edit(14), 15, "unbalanced braces: MOTION inside the block of ROOT 'hips'"),
    ("extra_close_brace", edit(16, insert="}"), 16, "unbalanced braces: '}' without a matching '{'"),
    ("extra_open_brace", edit(8, insert="\t{"), 8, "unbalanced braces: unexpected '{'"),
    ("file_ends_in_block", "\n".join(BASE_LINES[:13]), 13, "ends inside the block of JOINT 'knee'"),
    (
        "unknown_channel",
        edit(9, "\t\tCHANNELS 3 Xrotation Yrotation Wrotation"),
        9,
        "'Wrotation', which is not",
    ),
    ("duplicate_channel", edit(9, "\t\tCHANNELS 3 Xrotation Yrotation Xrotation"), 9, "Xrotation twice"),
    ("too_few_channel_names", edit(9, "\t\tCHANNELS 3 Xrotation Yrotation"), 9, "after 2 channel name(s)"),
    ("too_many_channel_names", edit(9, "\t\tCHANNELS 2 Xrotation Yrotation Zrotation"), 9, "more than 2"),
    ("channel_count_seven", edit(9, "\t\tCHANNELS 7 Xrotation"), 9, "count must be 0..6"),
    ("channel_count_text", edit(9, "\t\tCHANNELS three"), 9, "count must be 0..6"),
    ("duplicate_joint_name", edit(6, "\tJOINT hips"), 6, "'hips' is used twice (first at line 2)"),
    ("unknown_keyword", edit(8, "\t\tOFFSETS 0 -4 0"), 8, "unknown keyword 'OFFSETS'"),
    ("unknown_top_level", edit(2, "BONE hips"), 2, "unknown keyword 'BONE'"),
    ("end_without_site", edit(10, "\t\tEnd Point"), 10, "expected 'End Site'"),
    (
        "end_site_without_brace",
        edit(11, "\t\t\tOFFSET 0 -4 0").replace("End Site", "End Site tip"),
        11,
        "expected '{'",
    ),
    ("missing_offset", edit(8), 9, "JOINT 'knee' (line 6) has no OFFSET"),
    ("root_missing_offset", edit(4), 5, "ROOT 'hips' (line 2) has no OFFSET"),
    (
        "empty_joint_block",
        "\n".join(BASE_LINES[:7] + BASE_LINES[13:]),
        8,
        "JOINT 'knee' (line 6) has no OFFSET",
    ),
    ("end_site_missing_offset", edit(12), 12, "End Site of JOINT 'knee' (line 10) has no OFFSET"),
    ("second_offset", edit(9, insert="\t\tOFFSET 1 1 1"), 9, "second OFFSET"),
    ("second_offset_after_channels", edit(10, insert="\t\tOFFSET 1 1 1"), 10, "second OFFSET"),
    ("second_channels", edit(9, insert="\t\tCHANNELS 1 Xrotation"), 10, "second CHANNELS line"),
    (  # without CHANNELS the joint has none once its first child starts: a later line is refused
        "channels_after_child",
        edit(9).replace("\t\t}\n\t}", "\t\t}\n\t\tCHANNELS 3 Xrotation Yrotation Zrotation\n\t}"),
        13,
        "the CHANNELS of JOINT 'knee' come after its first child (line 9)",
    ),
    ("offset_short", edit(8, "\t\tOFFSET 0 -4"), 8, "expected a number, got 'CHANNELS'"),
    ("offset_long", edit(8, "\t\tOFFSET 0 -4 0 1"), 8, "more than 3 numbers"),
    ("offset_nan", edit(8, "\t\tOFFSET 0 nan 0"), 8, "not a finite number"),
    ("offset_text", edit(4, "\tOFFSET 0 zero 0"), 4, "expected a number, got 'zero'"),
    (  # each finite, but chained they overflow: the world was inf and NaN, sampled and drawn
        "offsets_overflow_chained",
        BASE.replace("\tOFFSET 0 0 0", "\tOFFSET 0 1e308 0", 1).replace(
            "\t\tOFFSET 0 -4 0", "\t\tOFFSET 0 1e308 0", 1
        ),
        6,
        "OFFSET: node 1 ('knee'): its rest transform chained with its parents' overflows",
    ),
    ("channels_in_end_site", edit(12, insert="\t\t\tCHANNELS 0"), 12, "cannot have CHANNELS"),
    ("joint_in_end_site", edit(12, insert="\t\t\tJOINT toe"), 12, "JOINT inside the End Site"),
    ("nested_root", edit(6, "\tROOT knee"), 6, "ROOT inside ROOT 'hips'"),
    ("joint_at_top_level", edit(2, "JOINT hips"), 2, "JOINT outside any ROOT"),
    ("joint_without_name", edit(6, "\tJOINT"), 6, "JOINT without a joint name"),
    ("joint_name_on_the_next_line", edit(6, "\tJOINT\n\tknee"), 6, "JOINT without a joint name"),
    (
        "root_without_name_above_offset",  # had been named 'OFFSET 0 0 0', then wanted '{' at line 4
        BASE.replace("ROOT hips\n{\n", "ROOT\n"),
        2,
        "ROOT without a joint name",
    ),
    ("joint_without_brace", edit(7, "\tOFFSET 0 0 0"), 7, "expected '{' to open JOINT 'knee'"),
    ("no_hierarchy_keyword", edit(1, "HIERARCH"), 1, "starts with HIERARCHY"),
    ("no_root", "HIERARCHY\nMOTION\nFrames: 1\nFrame Time: 1\n1\n", 2, "no ROOT joint"),
    ("motion_not_alone", edit(16, "MOTION now"), 16, "alone on its line"),
    ("channel_count_zero_with_names", edit(5, "\tCHANNELS 0 Xposition"), 5, "lists more than 0 names"),
    ("header_only", "HIERARCHY\n", 1, "no ROOT joint"),
    ("empty", "", 1, "empty"),
    ("blank", "\n  \t\n\n", 1, "empty"),
    ("invalid_utf8", BASE.encode().replace(b"knee", b"kn\xffee", 1), 6, "not valid UTF-8"),
    ("invalid_utf8_after_bom", b"\xef\xbb\xbf" + BASE.encode().replace(b"knee", b"kn\xffee", 1), 6, "UTF-8"),
]


@pytest.mark.parametrize(
    ("text", "line", "words"), [case[1:] for case in BAD_FILES], ids=[c[0] for c in BAD_FILES]
)
def test_bad_file_raises_bvh_format_error_naming_file_and_line(
    tmp_path: Path, text: str | bytes, line: int, words: str
) -> None:
    path = write(tmp_path, text, "broken.bvh")
    with pytest.raises(BvhFormatError) as caught:
        load_bvh(path)
    error = caught.value
    assert error.path == str(path) and error.location == f"line {line}"
    assert str(error).startswith(f"{path}: line {line}: ") and "broken.bvh" in str(error)
    assert words in error.reason


def test_no_channels_at_all_is_no_motion(tmp_path: Path) -> None:
    text = edit(9, "\t\tCHANNELS 0").replace(
        "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation", "CHANNELS 0"
    )
    with pytest.raises(BvhFormatError, match="line 16: no joint has CHANNELS"):
        load_bvh(write(tmp_path, text))


def test_missing_file_and_directory_raise_file_read_error(tmp_path: Path) -> None:
    with pytest.raises(FileReadError, match="no such file"):
        load_bvh(tmp_path / "missing.bvh")
    with pytest.raises(FileReadError, match="directory"):
        load_bvh(tmp_path)


@settings(max_examples=200, deadline=None)
@given(st.data())
def test_mangled_files_raise_only_bvh_format_error(data: st.DataObject) -> None:
    """Random edits of a valid file either load or raise BvhFormatError, never anything else."""
    text = BASE
    for _ in range(data.draw(st.integers(1, 3))):
        start = data.draw(st.integers(0, len(text)))
        stop = data.draw(st.integers(start, min(len(text), start + 8)))
        text = (
            text[:start]
            + data.draw(st.text(alphabet="{} \n\t0123456789.-eEnaXrotaionJOINTEndSite:", max_size=6))
            + text[stop:]
        )
    with tempfile.TemporaryDirectory() as folder:
        path = write(Path(folder), text, "mangled.bvh")
        try:
            load_bvh(path)
        except BvhFormatError as error:
            assert error.location.startswith("line ") and str(path) in str(error)


def _chain_bvh(joints: int, rows: list[str], frame_time: str = "0.033333") -> str:
    """A chain of ``joints`` joints (a 6-channel root, 3 rotation channels each after) and ``rows``."""
    lines = [
        "HIERARCHY",
        "ROOT j0",
        "{",
        "OFFSET 0 0 0",
        "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
    ]
    for index in range(1, joints):
        lines += [f"JOINT j{index}", "{", "OFFSET 0 1 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
    lines += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * joints
    return "\n".join([*lines, "MOTION", f"Frames: {len(rows)}", f"Frame Time: {frame_time}", *rows]) + "\n"


def test_a_bad_number_in_a_long_row_of_integers_is_refused_at_once() -> None:
    """A 39-column row of whole numbers ending in 'nan' hung the loader: the row pattern could
    split each integer several ways and backtracked through all of them (2 s at 22 columns,
    doubling with each)."""
    text = _chain_bvh(12, [" ".join(["10"] * 39), " ".join(["10"] * 38 + ["nan"])])
    with pytest.raises(BvhFormatError, match=r"line \d+: motion row 2: 'nan' is not a finite number"):
        parse_bvh(text)


def test_a_bad_value_after_many_spaces_is_refused_at_once() -> None:
    """A row of 200 000 spaces before a bad value took two minutes to refuse: the row pattern's
    leading spaces backtracked quadratically once the rest of the line failed to match."""
    text = _chain_bvh(1, ["0 0 0 0 0 0", " " * 200_000 + "0 0 0 0 0 x"])
    with pytest.raises(BvhFormatError, match=r"line 15: motion row 2: expected a number, got 'x'"):
        parse_bvh(text)


def test_a_motion_line_with_more_on_it_is_refused_without_tokenizing_the_motion() -> None:
    """``MOTION 1`` (no line MOTION alone) made the hierarchy reader split the whole file into
    (line, token) pairs before it refused the line: 880 MB held for a 41 MB capture."""
    import tracemalloc

    rows = [" ".join(["0.5"] * 42)] * 4000  # 168 000 numbers, 0.7 MB of text
    text = _chain_bvh(13, rows).replace("\nMOTION\n", "\nMOTION 1\n")
    tracemalloc.start()
    try:
        with pytest.raises(BvhFormatError, match=r"line 71: MOTION must be alone on its line"):
            parse_bvh(text)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 4 * len(text), f"{peak / len(text):.1f} bytes held per byte of text"


def test_long_bad_tokens_are_quoted_short_and_a_subnormal_frame_time_is_refused() -> None:
    token = "1" * 6000 + "x"
    with pytest.raises(BvhFormatError) as caught:
        parse_bvh(_chain_bvh(1, [" ".join(["0"] * 5 + [token])]))
    assert len(str(caught.value)) < 200 and f"got {token[:40]!r}" in str(caught.value)
    # 1e-310 > 0, but 1 / 1e-310 overflows: it was blamed on the motion of the root joint
    with pytest.raises(BvhFormatError, match=r"line 13: Frame Time 1e-310 is too small"):
        parse_bvh(_chain_bvh(1, ["0 0 0 0 0 0", "0 0 0 0 0 0"], frame_time="1e-310"))


@pytest.mark.parametrize(
    "call",
    [
        lambda: load_bvh(None),
        lambda: load_bvh(5),
        lambda: player.load_model(None),
        lambda: parse_bvh(None),
        lambda: parse_bvh(b"HIERARCHY"),
        lambda: player.loaders.gltf.load_gltf(None),
        lambda: player.loaders.mesh.load_mesh(None),
        lambda: player.loaders.scene_file.load_scene(3.5),
    ],
)
def test_loaders_refuse_what_is_not_a_file_name_or_text(call) -> None:
    """These raised TypeError or AttributeError from inside pathlib and str methods."""
    with pytest.raises(player.InvalidArgumentError, match=r"must be a (file name|str)"):
        call()


def test_a_skeleton_whose_first_pose_overflows_is_refused_not_drawn_empty(tmp_path: Path) -> None:
    """A root moved to 5e307 with a joint 1.5e308 further (the rest pose is fine): the first
    pose's extent was inf, no bone was long enough to draw, and a render wrote an empty frame
    with exit 0."""
    from player.rendering.stage import Stage

    path = write(
        tmp_path,
        "HIERARCHY\nROOT hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n"
        " JOINT knee\n {\n  OFFSET 0 1.5e308 0\n  CHANNELS 1 Xrotation\n"
        "  End Site\n  {\n   OFFSET 0 1 0\n  }\n }\n}\n"
        "MOTION\nFrames: 2\nFrame Time: 0.5\n0 5e307 0 0\n0 5e307 0 0\n",
        "far.bvh",
    )
    model = load_bvh(path)
    with pytest.raises(player.InvalidArgumentError) as caught:
        Stage().add_character(model, [model.clip()], positions=np.zeros((1, 3)))
    assert str(caught.value) == (
        f"{path}: at t = 0 (the start of clip 'far') the world transform of node 1 ('knee') overflows float64"
    )
    assert caught.value.field == "clip"


def test_joints_at_offset_zero_moved_by_position_channels_get_bones(tmp_path: Path) -> None:
    """Position channels replace a joint's OFFSET, so a joint at offset 0 that they move has a
    bone: only rest offsets counted, so Hips -> Chest (20 units of a 30-unit figure) was never
    drawn, and a capture whose offsets are all 0 drew nothing at all (bone width 1e-4)."""
    from player.rendering.stage import Stage

    six = "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation"
    text = (
        "HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n"
        f" JOINT Chest\n {{\n  OFFSET 0 0 0\n  {six}\n"
        f"  JOINT Head\n  {{\n   OFFSET 0 0 0\n   {six}\n"
        "   End Site\n   {\n    OFFSET 0 0 0\n   }\n  }\n }\n}\n"
        "MOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0 0 20 0 0 0 0 0 10 0 0 0 0\n"
    )
    model = load_bvh(write(tmp_path, text, "zero.bvh"))
    character = Stage().add_character(model, [model.clip()], positions=np.zeros((1, 3)))
    names = [tuple(model.skeleton.names[i] for i in pair) for pair in character.bone_pairs]
    assert names == [("Hips", "Chest"), ("Chest", "Head")]  # not the End Site: nothing moves it
    assert character.bone_width == pytest.approx(30 * 0.035)  # from the first pose's 30 units


# --------------------------------------------------------------------------- the motion reader


def bits(values: np.ndarray) -> np.ndarray:
    """The float64 values as integers: equal arrays have equal bits (-0.0 is not 0.0)."""
    return np.ascontiguousarray(values, dtype=np.float64).view(np.int64)


@pytest.mark.parametrize("stem", SAMPLE_IDS)
def test_sample_motion_is_bit_for_bit_what_float_reads(stem: str) -> None:
    path = BVH / f"{stem}.bvh"
    motion = parse_bvh(_read_bvh_text(path), str(path)).motion
    np.testing.assert_array_equal(bits(motion), bits(reference_read(path).motion))


def scan(token_text: str) -> tuple[int, int, np.ndarray]:
    """``scan_numbers`` on one line of ASCII text: (tokens, status, values)."""
    data = np.frombuffer(token_text.encode("ascii"), dtype=np.uint8)
    counts = np.zeros(token_text.count("\n") + 1, dtype=np.int64)
    room = np.empty(data.size // 2 + 1)
    tokens, status = scan_numbers(data, counts, room)
    assert counts.sum() == tokens == len(token_text.split())
    return tokens, status, room[:tokens]


def test_the_compiled_scan_takes_exactly_the_numbers_float_takes() -> None:
    """Every token of up to 5 characters of digits, signs, points and exponents: a number
    exactly when the plain decimal grammar says so, and then float()'s value to the bit."""
    number = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
    seen = {CONVERTED: 0, NEEDS_EXACT: 0, NOT_NUMBERS: 0}
    for size in range(1, 6):
        for token in map("".join, itertools.product("05+-.eE", repeat=size)):
            _, status, values = scan(token)
            seen[status] += 1
            assert (status != NOT_NUMBERS) == bool(number.fullmatch(token)), token
            if status == CONVERTED:
                assert bits(values)[0] == bits(np.array([float(token)]))[0], token
            elif status == NEEDS_EXACT:  # 5e555 and the like: numpy's exact parser
                exact = _plain_values(np.frombuffer(token.encode(), dtype=np.uint8), 1)
                assert exact is not None and bits(exact)[0] == bits(np.array([float(token)]))[0], token
    assert all(seen.values()), seen  # each way is taken


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.one_of(
            st.floats(allow_nan=False, allow_infinity=False).map(repr),
            st.floats(-1e4, 1e4).map(lambda v: f"{v:.4f}"),
            st.floats(-1e6, 1e6).map(lambda v: f"{v:.6e}"),
            st.integers(-(10**20), 10**20).map(str),
            st.from_regex(
                r"[+-]?([0-9]{1,22}\.?[0-9]{0,22}|\.[0-9]{1,22})([eE][+-]?[0-9]{1,3})?", fullmatch=True
            ),
        ),
        min_size=1,
        max_size=40,
    )
)
def test_the_compiled_scan_reads_numbers_as_float_does(tokens: list[str]) -> None:
    text = " ".join(tokens)
    count, status, values = scan(text)
    assert status in (CONVERTED, NEEDS_EXACT)
    if status == NEEDS_EXACT:
        values = _plain_values(np.frombuffer(text.encode(), dtype=np.uint8), count)
    np.testing.assert_array_equal(bits(values), bits(np.array([float(t) for t in tokens])))


def read_motion(lines: list[str], frames: int, columns: int, **options: object) -> object:
    """``_motion_rows`` of ``lines``: (values bits, row lines), or the message it raised."""
    try:
        values, rows = _motion_rows("m.bvh", lines, 0, frames, columns, **options)
    except BvhFormatError as error:
        return str(error)
    return bits(values).tolist(), rows.tolist()


def test_an_exponent_too_long_to_read_whole_is_not_brought_back_by_leading_zeros() -> None:
    """The scan stops adding exponent digits past 100 000; 100 001 fraction digits (zeros, then
    a 1) must not then bring '0.00…01e1000000' back into the fast path as 0.1: float() reads it
    as inf (which ``parse_bvh`` refuses as an overflow), and nearby exponents as float() does."""
    zeros = "0" * 100_000
    overflow = f"0.{zeros}1e1000000"
    assert read_motion([f"1 {overflow} 2"], 1, 3) == read_motion([f"1 {overflow} 2"], 1, 3, bulk=False)
    assert read_motion([f"1 {overflow} 2"], 1, 3)[0][1] == bits(np.array([np.inf]))[0]  # parse_bvh refuses it
    for token in (f"0.{zeros}1e100003", f"0.{zeros}1e099999", f"{zeros}0.{zeros}1e100001"):
        assert read_motion([f"{token} 1"], 1, 2) == read_motion([f"{token} 1"], 1, 2, bulk=False), token[-12:]
        assert read_motion([f"{token} 1"], 1, 2)[0][0] == bits(np.array([float(token)]))[0], token[-12:]


_TOKENS = st.one_of(
    st.floats(-1e5, 1e5).map(lambda v: f"{v:.4f}"),
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.sampled_from(["0", "-0", "+.5", "5.", "1e999", "-1e-999", "nan", "inf", "1e", "1.2.3", "--1", "."]),
    st.sampled_from(["x", "1_0", "\u0661\u0662", "\u0665.\u0660", "1,5", "\x00", "+-"]),
    st.text(alphabet="0123456789+-.eE", min_size=1, max_size=5),
)


@settings(max_examples=300, deadline=None)
@given(st.data())
def test_bulk_and_row_by_row_motion_readers_agree(data: st.DataObject) -> None:
    """The compiled reader gives the row reader's values to the bit and its errors word for
    word, whatever the chunk size: ASCII and not, wrong sizes, too few or many rows, bad values."""
    columns = data.draw(st.integers(1, 4))
    spaces = st.sampled_from([" ", "  ", "\t", " \t ", "\x0b", "\x0c", "\x1c", "\x1f", "\xa0", "\u3000"])
    lines = []
    for _ in range(data.draw(st.integers(0, 8))):
        kind = data.draw(st.sampled_from(["row"] * 6 + ["blank", "short", "long"]))
        if kind == "blank":
            lines.append(data.draw(st.sampled_from(["", " ", "\t\t"])))
            continue
        size = columns + {"row": 0, "short": -1, "long": 1}[kind]
        tokens = [
            data.draw(_TOKENS if data.draw(st.integers(0, 9)) == 0 else _TOKENS.branches[0])
            for _ in range(size)
        ]
        line = data.draw(st.sampled_from(["", " ", "\t"]))  # before the values
        for index, token in enumerate(tokens):
            line += (data.draw(spaces) if index else "") + token
        lines.append(line + data.draw(st.sampled_from(["", " ", "\x0c"])))
    rows = sum(1 for line in lines if line.split())
    frames = max(1, rows + data.draw(st.sampled_from([0, 0, 0, -1, 1])))
    expected = read_motion(lines, frames, columns, bulk=False)
    for chunk in (1, data.draw(st.integers(2, 60)), 1 << 20):
        assert read_motion(lines, frames, columns, chunk=chunk) == expected, chunk


def test_non_ascii_numbers_and_spaces_read_as_float_reads_them() -> None:
    """Arabic-Indic digits and a no-break space, which float() and str.split() take: such rows
    are read row by row (the compiled reader takes ASCII only), with the values as before."""
    text = _chain_bvh(1, ["1 2 3 4 5 6", "\u0661\u0662.\u0665 0\xa00 0 0 0", "7 8 9 10 11 12"])
    np.testing.assert_array_equal(
        parse_bvh(text).motion, [[1, 2, 3, 4, 5, 6], [12.5, 0, 0, 0, 0, 0], [7, 8, 9, 10, 11, 12]]
    )


def test_a_long_capture_reads_as_float_reads_it_across_chunks() -> None:
    """Rows in many number styles over several chunks: the first thousand rows take the fast
    path, the others (with 17-digit values) the exact parser, one non-ASCII row the row reader."""
    rng = np.random.default_rng(5)
    values = rng.normal(0.0, 200.0, (3000, 12))
    styles = [
        lambda v: f"{v:.4f}",
        lambda v: repr(float(v)),  # 17 significant digits: the exact parser
        lambda v: f"{v:.3e}",
        lambda v: str(int(v)),
        lambda v: f"{v:+.8f}".rstrip("0"),
    ]
    rows = [
        " ".join(styles[(r + c) % len(styles) if r >= 1000 else 0](v) for c, v in enumerate(row))
        for r, row in enumerate(values)
    ]
    rows[1700] = rows[1700].replace("0", "\u0660", 1)  # one non-ASCII row: its chunk goes row by row
    lines = [line for row in rows for line in (row, "")]  # blank lines between the rows
    expected = np.array([[float(token) for token in row.split()] for row in rows])
    for chunk in (4096, 1 << 20):
        motion, row_lines = _motion_rows("long.bvh", lines, 0, len(rows), 12, chunk=chunk)
        np.testing.assert_array_equal(bits(motion), bits(expected).reshape(-1))
        assert row_lines.tolist() == list(range(1, 2 * len(rows), 2))
