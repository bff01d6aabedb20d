"""The built-in assets: the robot model, its walk and wave clips and the default scene.

The renderer draws these by default, so the tests pin what it relies on: the node names and
hierarchy, rest-pose proportions, a reproducible .glb, clips that bind to the robot and loop
without a seam, root motion that accumulates, feet that stay on the ground, and a scene
whose crowd does not walk into itself.
"""

from __future__ import annotations

import subprocess
import sys
from itertools import combinations
from pathlib import Path

import numpy as np
import pytest
import trimesh

import player
from player import Clip, PoseBinding, Sampler, load_clip, load_model
from player.loaders.scene_file import load_scene
from player.maths import quaternion as quat

REPO = Path(__file__).resolve().parents[1]
ASSETS = REPO / "assets"
ROBOT = ASSETS / "models" / "robot.glb"
WALK = ASSETS / "clips" / "robot_walk.clip.json"
WAVE = ASSETS / "clips" / "robot_wave.clip.json"
OLD_WAVE = ASSETS / "clips" / "wave.clip.json"
SCENE = ASSETS / "scenes" / "default.scene.toml"

#: Every node of the robot and its parent (None for the root).
PARENTS: dict[str, str | None] = {
    "root": None,
    "hips": "root",
    "torso": "hips",
    "head": "torso",
    "upper_arm.L": "torso",
    "forearm.L": "upper_arm.L",
    "upper_arm.R": "torso",
    "forearm.R": "upper_arm.R",
    "thigh.L": "hips",
    "shin.L": "thigh.L",
    "foot.L": "shin.L",
    "thigh.R": "hips",
    "shin.R": "thigh.R",
    "foot.R": "shin.R",
}
PARTS = [name for name in PARENTS if name != "root"]
#: Channels whose velocity must also be continuous across the loop (the big swings).
SWING_CHANNELS = {
    WALK: [
        "root.translation",
        "hips.translation",
        "hips.rotation",
        "thigh.L.rotation",
        "thigh.R.rotation",
        "shin.L.rotation",
        "shin.R.rotation",
        "upper_arm.L.rotation",
        "upper_arm.R.rotation",
        "forearm.L.rotation",
        "forearm.R.rotation",
    ],
    WAVE: ["upper_arm.R.rotation", "forearm.R.rotation", "torso.rotation", "torso.scale"],
}


@pytest.fixture(scope="module")
def robot() -> player.Model:
    """The committed robot model, loaded with our glTF reader."""
    return load_model(ROBOT)


@pytest.fixture(scope="module")
def walk() -> Clip:
    """The robot's walk cycle."""
    return load_clip(WALK)


def world_vertices(model: player.Model, world: np.ndarray, node: int) -> np.ndarray:
    """All vertices drawn at ``node`` (V, 3), placed by the node's world matrix ``world[node]``."""
    positions = np.concatenate([model.meshes[i].positions for i in model.node_meshes[node]]).astype(float)
    return positions @ world[node, :3, :3].T + world[node, :3, 3]


def posed_worlds(model: player.Model, clip: Clip, times: np.ndarray) -> np.ndarray:
    """World matrices (T, N, 4, 4) of every node at each clip time."""
    binding = PoseBinding(model.skeleton, clip.compile())
    pose = Sampler(clip, len(times)).sample(times, mode="random")
    return binding.world_matrices(pose)


# ---- the model -------------------------------------------------------------------------------


def test_robot_has_exactly_the_named_hierarchy(robot: player.Model) -> None:
    skeleton = robot.skeleton
    assert sorted(skeleton.names) == sorted(PARENTS)
    for name, parent in PARENTS.items():
        index = int(skeleton.parents[skeleton.index(name)])
        assert (skeleton.names[index] if index >= 0 else None) == parent, name
    assert robot.info.scene_roots == (skeleton.index("root"),)
    assert robot.clips == {}


def test_every_part_node_has_a_coloured_mesh(robot: player.Model) -> None:
    skeleton = robot.skeleton
    assert skeleton.index("root") not in robot.node_meshes
    for name in PARTS:
        meshes = robot.node_meshes.get(skeleton.index(name), [])
        assert meshes, f"{name} draws nothing"
        for i in meshes:
            mesh = robot.meshes[i]
            assert len(mesh.indices) > 0 and mesh.positions.shape == mesh.normals.shape
            assert np.allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-5)
    colours = {robot.meshes[i].base_color for meshes in robot.node_meshes.values() for i in meshes}
    assert len(colours) >= 4


def test_rest_pose_proportions(robot: player.Model) -> None:
    skeleton = robot.skeleton
    world = skeleton.rest_world()
    points = {name: world_vertices(robot, world, skeleton.index(name)) for name in PARTS}
    lowest = min(p[:, 1].min() for p in points.values())
    assert abs(lowest) < 1e-4
    for side in "LR":
        assert points[f"foot.{side}"][:, 1].min() == pytest.approx(0.0, abs=1e-4)
        assert points[f"foot.{side}"][:, 2].max() > 0.1 > -points[f"foot.{side}"][:, 2].min()  # toes at +z
    assert points["head"][:, 1].max() == pytest.approx(1.8, abs=0.01)
    assert max(p[:, 1].max() for p in points.values()) == pytest.approx(1.8, abs=0.01)
    joint = {name: world[skeleton.index(name), :3, 3] for name in PARENTS}
    assert np.allclose(joint["root"], 0.0)
    assert joint["thigh.L"][0] > 0 > joint["thigh.R"][0]  # facing +z, the left side is +x
    assert joint["upper_arm.L"][0] > 0 > joint["upper_arm.R"][0]
    for chain in (("thigh", "shin", "foot"), ("upper_arm", "forearm")):
        heights = [joint[f"{part}.L"][1] for part in chain]
        assert heights == sorted(heights, reverse=True)  # each joint below the one above
    eyes = points["head"]
    assert eyes[:, 2].max() > 0.14  # the visor and eyes stand out at the front


def test_make_robot_reproduces_the_committed_file(tmp_path: Path) -> None:
    out = tmp_path / "robot.glb"
    for _ in range(2):
        subprocess.run(
            [sys.executable, str(ASSETS / "make_robot.py"), "--out", str(out)],
            check=True,
            capture_output=True,
            cwd=tmp_path,
        )
        assert out.read_bytes() == ROBOT.read_bytes()


def test_trimesh_reads_the_same_hierarchy() -> None:
    scene = trimesh.load(ROBOT, force="scene")
    parents = scene.graph.transforms.parents
    for name, parent in PARENTS.items():
        assert parents[name] == (parent or scene.graph.base_frame)
    assert scene.bounds[0][1] == pytest.approx(0.0, abs=1e-4)
    assert scene.bounds[1][1] == pytest.approx(1.8, abs=0.01)


# ---- the clips -------------------------------------------------------------------------------


@pytest.mark.parametrize("path", [WALK, WAVE, OLD_WAVE], ids=lambda p: p.name)
def test_clips_bind_strictly_to_the_robot(robot: player.Model, path: Path) -> None:
    binding = PoseBinding(robot.skeleton, load_clip(path).compile())
    assert binding.unbound == []


def velocity(channel: object, path: str, t: float, side: int, h: float = 1e-4) -> np.ndarray:
    """One-sided velocity at ``t`` (side -1: from the left, +1: from the right); rotations as ω."""
    a, b = (t - h, t) if side < 0 else (t, t + h)
    values = np.asarray(channel.evaluate(np.array([a, b])), dtype=float)
    if path == "rotation":
        turn = quat.multiply(quat.conjugate(values[0]), values[1])
        turn = turn if turn[3] >= 0 else -turn
        return 2.0 * quat.log(turn)[:3] / h
    return (values[1] - values[0]) / h


@pytest.mark.parametrize("path", [WALK, WAVE], ids=lambda p: p.name)
def test_cyclic_channels_loop_without_a_seam(path: Path) -> None:
    clip = load_clip(path)
    for track in clip.tracks:
        channel = track.channel
        assert channel.pre == channel.post, track.label
        assert channel.post in ("cycle", "cycle_offset"), track.label
        start, end = channel.start, channel.end
        assert (start, end) == (clip.start, clip.end), track.label  # one period for the whole clip
        if channel.post != "cycle":
            continue
        first, last = np.asarray(channel.evaluate(np.array([start, end])))
        if track.path == "rotation":
            assert quat.angle_between(first, last) < 1e-6, track.label
        else:
            assert np.allclose(first, last, atol=1e-12), track.label
        inside = np.asarray(channel.evaluate(np.array([start + 0.1, end + 0.1, start - 0.1, end - 0.1])))
        if track.path == "rotation":
            assert quat.angle_between(inside[0], inside[1]) < 1e-6, track.label
            assert quat.angle_between(inside[2], inside[3]) < 1e-6, track.label
        else:
            assert np.allclose(inside[0], inside[1]) and np.allclose(inside[2], inside[3]), track.label
    for label in SWING_CHANNELS[path]:
        track = next(t for t in clip.tracks if t.label == label)
        channel = track.channel
        times = np.linspace(channel.start, channel.end, 201)
        peak = max(np.abs(velocity(channel, track.path, t, +1)).max() for t in times[:-1])
        jump = velocity(channel, track.path, channel.end, -1) - velocity(channel, track.path, channel.end, +1)
        assert np.abs(jump).max() <= 0.02 * peak + 1e-3, f"{label}: velocity jumps by {jump} at the loop"


def test_walk_cycle_period_and_content(walk: Clip) -> None:
    assert walk.start == 0.0 and 1.0 <= walk.end <= 1.2
    tracks = {track.label: track.channel for track in walk.tracks}
    assert {f"{part}.{side}.rotation" for part in ("thigh", "shin", "foot") for side in "LR"} <= set(tracks)
    assert {f"{part}.{side}.rotation" for part in ("upper_arm", "forearm") for side in "LR"} <= set(tracks)
    assert tracks["root.translation"].post == "cycle_offset" == tracks["root.translation"].pre
    rules = {
        rule for c in tracks.values() if not hasattr(c, "interpolation") for rule in c.rule_in + c.rule_out
    }
    assert {"smooth", "clamped", "linear", "fixed"} <= rules
    interpolations = {c.interpolation for c in tracks.values() if hasattr(c, "interpolation")}
    assert {"squad", "slerp"} <= interpolations
    # arms swing opposite to the legs: the left arm goes back when the left thigh comes forward
    times = np.linspace(0.0, walk.end, 64, endpoint=False)
    thigh = np.asarray(tracks["thigh.L.rotation"].evaluate(times))[:, 0]
    arm = np.asarray(tracks["upper_arm.L.rotation"].evaluate(times))[:, 0]
    assert np.corrcoef(thigh, arm)[0, 1] < -0.8


def test_walk_root_motion_accumulates_every_cycle(robot: player.Model, walk: Clip) -> None:
    period = walk.end - walk.start
    root = next(t.channel for t in walk.tracks if t.label == "root.translation")
    advance = np.asarray(root.evaluate(walk.end)) - np.asarray(root.evaluate(walk.start))
    assert advance[0] == 0.0 and advance[1] == 0.0 and advance[2] > 0.8  # forward, along +z
    times = np.random.default_rng(7).uniform(-3.0, 3.0, 40)
    both = np.concatenate([times, times + period])
    sampler = Sampler(walk, len(both))
    pose = sampler.sample(both, mode="random")
    now, later = slice(0, len(times)), slice(len(times), None)
    root_row = pose.targets["translation"].index("root")
    delta = pose.translation[later] - pose.translation[now]
    assert np.allclose(delta[:, root_row], advance, atol=1e-9)
    assert np.allclose(np.delete(delta, root_row, axis=1), 0.0, atol=1e-9)
    dots = np.abs(np.sum(pose.rotation[later] * pose.rotation[now], axis=-1))
    assert np.allclose(dots, 1.0, atol=1e-9)
    assert np.allclose(pose.scale[later], pose.scale[now], atol=1e-9)
    # the whole body moves by the same offset: world(t + period) = shift · world(t)
    worlds = PoseBinding(robot.skeleton, walk.compile()).world_matrices(pose)
    shift = np.eye(4)
    shift[:3, 3] = advance
    assert np.allclose(worlds[later], shift @ worlds[now], atol=1e-9)
    # cycle_offset is continuous: the root moves at a steady speed
    speed = np.asarray(root.evaluate(np.array([2.0 + 1e-4]))) - np.asarray(root.evaluate(np.array([2.0])))
    assert np.allclose(speed / 1e-4, advance / period, atol=1e-6)


def test_walk_plants_the_feet(robot: player.Model, walk: Clip) -> None:
    times = np.linspace(0.0, 2.0 * walk.end, 801)
    worlds = posed_worlds(robot, walk, times)
    skeleton = robot.skeleton
    root = worlds[:, skeleton.index("root"), 2, 3]
    for node in robot.node_meshes:
        lowest = min(world_vertices(robot, world, node)[:, 1].min() for world in worlds)
        assert lowest > -0.003, f"{skeleton.names[node]} goes {-lowest:.3f} below the ground"
    for side in "LR":
        foot = skeleton.index(f"foot.{side}")
        ankle = worlds[:, foot, :3, 3]
        sole = np.array([world_vertices(robot, world, foot)[:, 1].min() for world in worlds])
        planted = sole < 0.001
        assert 0.3 < planted.mean() < 0.7, f"foot.{side} is on the ground {planted.mean():.0%} of the time"
        edges = np.flatnonzero(np.diff(planted.astype(int))) + 1
        runs = [run for run in np.split(np.arange(len(times)), edges) if planted[run[0]] and len(run) > 10]
        assert len(runs) >= 2
        for run in runs:  # each step: the foot stays where it was put down
            slide = np.ptp(ankle[run][:, [0, 2]], axis=0).max()
            assert slide < 0.01, f"foot.{side} slides {slide:.3f} units during a step"
        assert np.ptp(ankle[:, 2] - root) > 0.4  # while the legs do stride
        assert sole.max() > 0.04  # and lift the feet


def test_wave_stands_still_and_waves(robot: player.Model) -> None:
    wave = load_clip(WAVE)
    tracks = {track.label: track.channel for track in wave.tracks}
    assert {"root.translation", "hips.translation"}.isdisjoint(tracks)
    assert tracks["head.rotation"].interpolation == "step"
    assert any(
        "clamped" in c.rule_in + c.rule_out for c in tracks.values() if not hasattr(c, "interpolation")
    )
    assert tracks["forearm.R.rotation"].post in ("cycle", "bounce")
    times = np.linspace(wave.start, wave.end, 301)
    worlds = posed_worlds(robot, wave, times)
    skeleton = robot.skeleton
    hand = worlds[:, skeleton.index("forearm.R"), :3, :3] @ np.array([0.0, -0.3, 0.0])
    hand += worlds[:, skeleton.index("forearm.R"), :3, 3]
    assert hand[:, 1].max() > 1.8  # the hand goes up above the head
    assert hand[np.argmax(hand[:, 1]), 0] < 0  # on the robot's right (-x)
    assert np.ptp(hand[hand[:, 1] > 1.6, 0]) > 0.2  # and swings from side to side
    for side in "LR":
        foot = worlds[:, skeleton.index(f"foot.{side}")]
        assert np.allclose(foot, foot[0])


# ---- the default scene -----------------------------------------------------------------------


def test_default_scene_loads_with_existing_files(robot: player.Model) -> None:
    scene = load_scene(SCENE)
    assert scene.ground.enabled and scene.ground.pattern == "checker"
    assert {light.kind for light in scene.lights} == {"directional", "ambient"}
    assert len(scene.characters) >= 1
    for character in scene.characters:
        assert character.model is not None and Path(character.model).is_file()
        assert Path(character.model).resolve() == ROBOT.resolve()
        for ref in character.clips:
            assert ref.source == "file" and Path(ref.path).is_file()
            PoseBinding(robot.skeleton, load_clip(ref.path).compile())
        assert {Path(ref.path).name for ref in character.clips} == {WALK.name, WAVE.name}
    total = sum(character.count for character in scene.characters)
    assert 9 <= total <= 16


def test_default_crowd_never_walks_into_itself() -> None:
    scene = load_scene(SCENE)
    character = scene.characters[0]
    arrays = scene.instances(0)
    elapsed = np.linspace(0.0, 60.0, 601)
    roots = np.zeros((len(elapsed), arrays.count, 3))
    for index, ref in enumerate(character.clips):
        chosen = np.flatnonzero(arrays.clip_index == index)
        clip = load_clip(ref.path)
        if not chosen.size or "root" not in {t.target for t in clip.tracks if t.path == "translation"}:
            continue
        sampler = Sampler(clip, len(chosen))
        for step, t in enumerate(elapsed):
            pose = sampler.sample(arrays.time_offsets[chosen] + arrays.speeds[chosen] * t, mode="random")
            roots[step, chosen] = pose.get("root", "translation")
    positions = arrays.positions[None] + roots * character.scale
    closest = min(
        np.hypot(*(positions[:, i, [0, 2]] - positions[:, j, [0, 2]]).T).min()
        for i, j in combinations(range(arrays.count), 2)
    )
    assert closest > 1.0
