"""GPU crowd animation (compute shaders, real EGL) against the CPU sampler and hierarchy."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from player import Channel, Clip, RotationChannel, Sampler, Track
from player.animation.binding import PoseBinding
from player.animation.extrapolation import map_time
from player.animation.skeleton import Skeleton
from player.animation.skinning import draw_palette
from player.apps.render import render_images
from player.errors import InvalidArgumentError, TimeRangeError
from player.loaders.files import load_clips, load_model
from player.maths import quaternion as quat
from player.rendering.context import GraphicsUnavailableError, headless_context
from player.rendering.gpu_animation import GpuClip, GpuCrowd, GpuStageAnimator
from player.rendering.gpu_animation import compute as gpu_animation
from player.rendering.gpu_animation import gpu_clip as gpu_clip_module
from player.rendering.gpu_animation.animate_source import Outputs
from player.rendering.gpu_mesh import GpuMesh
from player.rendering.renderer import Renderer
from player.rendering.scene_stage import crowd_stage
from player.rendering.stage import Stage
from player.resources import asset_path

from factories import random_clip

MODES = ("constant", "linear", "cycle", "cycle_offset", "bounce")
INTERPOLATIONS = ("step", "slerp", "squad", "cubic")
RULES = ("constant", "linear", "smooth", "clamped", "step", "step_next")
CESIUM = (
    Path(__file__).resolve().parents[1].parent / "shared" / "samples" / "gltf" / "CesiumMan" / "glTF-Binary"
)
#: Keep clip times this far (after extrapolation) from every key: float32 rounding may flip a step.
KEY_MARGIN = 1e-4


@pytest.fixture(scope="module")
def ctx():
    context = headless_context()
    yield context
    context.release()


@pytest.fixture(autouse=True, params=["generated", "loop", "generated-storage", "loop-storage"])
def animate_pass(request, monkeypatch: pytest.MonkeyPatch) -> str:
    """Every test on both ANIMATE passes, written for the clip (the default) and the loop pass,
    each reading its keys from a uniform block (llvmpipe's default where they fit) and from a
    storage buffer (a GPU's default: the renderer is taken for hardware)."""
    if request.param.startswith("loop"):
        monkeypatch.setattr(gpu_clip_module, "GENERATED_LIMIT", -1)
    if request.param.endswith("storage"):
        monkeypatch.setattr(gpu_clip_module, "software_renderer", lambda ctx: False)
    return request.param


def off_key_times(clip: Clip, times: np.ndarray) -> np.ndarray:
    """``times`` without those whose local time in some channel lies within KEY_MARGIN of a key."""
    keep = np.ones(len(times), dtype=bool)
    for track in clip.tracks:
        data = track.channel.data
        local = map_time(times, data.times[0], data.times[-1], data.pre, data.post)
        near = np.abs(local.time[:, None] - data.times[None, :]).min(axis=1) < KEY_MARGIN
        keep &= ~near | local.held  # held on an end key: exact on both sides
    return times[keep]


def run_gpu(ctx, clip: Clip, skeleton: Skeleton, times: np.ndarray, strict: bool = True) -> GpuCrowd:
    """A crowd of len(times) instances updated once at ``times``, checking for GL errors."""
    assert ctx.error == "GL_NO_ERROR"
    crowd = GpuCrowd(GpuClip(ctx, clip, skeleton, strict=strict), len(times))
    assert crowd.clip.generated == (gpu_clip_module.GENERATED_LIMIT >= 0)  # the pass under test
    if not gpu_clip_module.software_renderer(ctx):
        assert crowd.clip.uniform_keys == 0  # the key storage under test
    crowd.update(times)
    assert ctx.error == "GL_NO_ERROR"
    return crowd


def assert_close(gpu: np.ndarray, cpu: np.ndarray, tolerance: float = 5e-5) -> None:
    """Equal to float32 precision: |gpu - cpu| <= tolerance * (1 + |cpu|)."""
    assert gpu.shape == cpu.shape
    error = np.abs(gpu - cpu) / (1.0 + np.abs(cpu))
    assert error.max(initial=0.0) <= tolerance, f"worst relative error {error.max():.3g}"


def assert_matrices_close(gpu: np.ndarray, cpu: np.ndarray, tolerance: float = 1e-4) -> None:
    """Matrices (..., 4, 4) equal to float32 precision relative to each matrix's largest entry."""
    assert gpu.shape == cpu.shape
    scale = 1.0 + np.abs(cpu).max(axis=(-1, -2), keepdims=True)
    error = np.abs(gpu - cpu) / scale
    assert error.max(initial=0.0) <= tolerance, f"worst relative error {error.max():.3g}"


def assert_pose_equal(crowd: GpuCrowd, clip: Clip, times: np.ndarray) -> None:
    """Every track's GPU values equal the CPU sampler's."""
    cpu = Sampler(clip, len(times)).sample(times)
    gpu = crowd.read_pose()
    for track in clip.tracks:
        assert_close(gpu.get(track.target, track.path), cpu.get(track.target, track.path))


def chain_skeleton(names: list[str], seed: int = 0, branch: int = 0) -> Skeleton:
    """A chain of nodes (each the child of the one ``branch + 1`` before it), random rest TRS."""
    rng = np.random.default_rng(seed)
    parents = [i - 1 - branch if i > branch else -1 for i in range(len(names))]
    rotation = quat.normalize(rng.normal(size=(len(names), 4)))
    return Skeleton(
        names, parents, translation=rng.normal(0, 0.3, (len(names), 3)), rotation=rotation,
        scale=rng.uniform(0.8, 1.2, (len(names), 3)),
    )  # fmt: skip


def vector_clip(rng: np.random.Generator) -> Clip:
    """Free vector channels of 1 to 5 components for every (pre, post) pair and every rule."""
    tracks = []
    for index, (pre, post) in enumerate(itertools.product(MODES, MODES)):
        count = 2 + index % 5
        times = np.cumsum(rng.uniform(0.1, 0.5, count)) - 0.4
        dimension = 1 + index % 5
        values = rng.normal(size=(count,) if dimension == 1 else (count, dimension))
        rules = [RULES[(index + k) % len(RULES)] for k in range(count)]
        channel = Channel(times, values, rule_out=rules, pre=pre, post=post)
        tracks.append(Track("body", f"v_{pre}_{post}", channel))
    return Clip("vectors", tracks)


def test_vector_channels_every_extrapolation_mode_and_rule(ctx) -> None:
    rng = np.random.default_rng(1)
    clip = vector_clip(rng)
    times = off_key_times(clip, rng.uniform(-6.0, 7.0, 400))
    crowd = run_gpu(ctx, clip, chain_skeleton(["body"]), times)
    assert_pose_equal(crowd, clip, times)


def test_span_search_on_many_uneven_keys(ctx) -> None:
    rng = np.random.default_rng(9)
    times = np.cumsum(np.geomspace(1e-3, 0.4, 80))  # crowded at the start, sparse at the end
    values = rng.normal(size=(80, 2))
    keys = quat.normalize(np.array([0.3, 0.1, -0.2, 0.9]) + rng.normal(0.0, 0.02, (80, 4)))  # gentle turns
    clip = Clip(
        "uneven",
        [
            Track("a", "steps", Channel(times, values, rule_out="step", post="cycle")),
            Track("a", "rotation", RotationChannel(times[::-1].max() - times[::-1], keys, pre="bounce")),
        ],
    )
    sample = off_key_times(clip, np.concatenate([rng.uniform(-6.0, 12.0, 300), rng.uniform(0.0, 0.2, 300)]))
    crowd = run_gpu(ctx, clip, chain_skeleton(["a"]), sample)
    assert_pose_equal(crowd, clip, sample)


def rotation_clip(rng: np.random.Generator, names: list[str]) -> Clip:
    """Per node a rotation (every interpolation and mode pair in turn) and a translation."""
    tracks = []
    pairs = list(itertools.product(MODES, MODES))
    for index, name in enumerate(names):
        kind = INTERPOLATIONS[index % 4]
        pre, post = pairs[(index * 7) % len(pairs)]
        count = 2 + index % 6
        times = np.cumsum(rng.uniform(0.1, 0.6, count)) - 0.3
        extra = {}
        if kind == "cubic":
            extra = {"tangent_in": rng.normal(size=(count, 4)), "tangent_out": rng.normal(size=(count, 4))}
        keys = quat.normalize(rng.normal(size=(count, 4)))  # cubic keys must be unit
        tracks.append(
            Track(
                name,
                "rotation",
                RotationChannel(times, keys, interpolation=kind, pre=pre, post=post, **extra),
            )
        )
        if index % 3 == 0:
            values = rng.normal(0, 0.5, (count, 3))
            tracks.append(Track(name, "translation", Channel(times * 0.7, values, pre=post, post=pre)))
        if index % 5 == 1:
            values = rng.uniform(0.5, 1.5, (count, 3))
            tracks.append(Track(name, "scale", Channel(times, values, pre="linear", post="bounce")))
    return Clip("rotations", tracks)


def test_rotations_every_interpolation_and_mode_on_a_deep_hierarchy(ctx) -> None:
    rng = np.random.default_rng(2)
    names = [f"n{i}" for i in range(24)]
    skeleton = chain_skeleton(names, seed=3, branch=0)  # 24 levels deep
    clip = rotation_clip(rng, names)
    assert {t.channel.interpolation for t in clip.tracks if t.path == "rotation"} == set(INTERPOLATIONS)
    times = off_key_times(clip, rng.uniform(-5.0, 6.0, 300))
    crowd = run_gpu(ctx, clip, skeleton, times)
    assert_pose_equal(crowd, clip, times)
    cpu = PoseBinding(skeleton, clip.compile()).world_matrices(Sampler(clip, len(times)).sample(times))
    assert_matrices_close(crowd.read_world(), cpu)


@pytest.mark.parametrize("mode", ["cycle_offset", "linear"])
def test_rotation_cycle_offset_and_linear_extrapolation_far_out(ctx, mode: str) -> None:
    rng = np.random.default_rng(4)
    tracks = []
    for index, kind in enumerate(INTERPOLATIONS):
        count = 4
        times = np.array([0.0, 0.3, 0.7, 1.0]) + index * 0.1
        extra = {}
        if kind == "cubic":
            extra = {"tangent_in": rng.normal(size=(count, 4)), "tangent_out": rng.normal(size=(count, 4))}
        keys = quat.from_axis_angle(rng.normal(size=(count, 3)), rng.uniform(0.2, 2.5, count))
        channel = RotationChannel(times, keys, interpolation=kind, pre=mode, post=mode, **extra)
        tracks.append(Track(f"n{index}", "rotation", channel))
    clip = Clip(mode, tracks)
    times = off_key_times(clip, rng.uniform(-4.0, 5.0, 200))
    crowd = run_gpu(ctx, clip, chain_skeleton([f"n{i}" for i in range(4)], branch=3), times)
    assert_pose_equal(crowd, clip, times)


def test_one_key_channels_are_constant(ctx) -> None:
    tracks = [Track("a", f"v_{m}", Channel([0.5], [[1.0, -2.0, 3.0]], pre=m, post=m)) for m in MODES]
    tracks += [Track("a", "translation", Channel([0.2], [[0.1, 0.2, 0.3]], pre="linear", post="cycle"))]
    for index, kind in enumerate(INTERPOLATIONS):
        extra = {"tangent_in": [[0.3, 0, 0, 0]], "tangent_out": [[0, 0.2, 0, 0]]} if kind == "cubic" else {}
        channel = RotationChannel(
            [0.1 * index], quat.normalize([[0.1, 0.2, 0.3, 0.9]]), interpolation=kind, post="linear", **extra
        )
        tracks.append(Track(f"r{index}", "rotation", channel))
    clip = Clip("one key", tracks)
    times = np.linspace(-3.0, 3.0, 37)
    crowd = run_gpu(ctx, clip, chain_skeleton(["a", "r0", "r1", "r2", "r3"]), times)
    assert_pose_equal(crowd, clip, times)
    assert np.all(crowd.read_pose().get("a", "v_linear") == np.float32([1.0, -2.0, 3.0]))


@pytest.mark.parametrize("base", [100.0, 10_000.0, 100_000.0])
def test_keys_far_from_time_zero_keep_float32_resolution(ctx, base: float) -> None:
    """Keys stored relative to each channel's first key, and clip times mapped to that relative
    time in double: a clip cut from a long timeline is as precise as one keyed from 0 (at
    10 000 s the absolute float32 times had given 0.264 for 0.25)."""
    frames = base + np.arange(31) / 30.0
    rng = np.random.default_rng(3)
    turns = np.cumsum(rng.uniform(-0.3, 0.3, len(frames)))
    quaternions = np.stack(
        [np.zeros_like(turns), np.sin(turns / 2), np.zeros_like(turns), np.cos(turns / 2)], axis=1
    )
    clip = Clip(
        "late",
        [
            Track(
                "a",
                "translation",
                Channel(frames, rng.normal(size=(len(frames), 3)), rule_in="linear", rule_out="linear"),
            ),
            Track("b", "rotation", RotationChannel(frames, quaternions, pre="cycle", post="cycle")),
        ],
    )
    times = base + np.array([1 / 120, 1 / 60, 1 / 40, 0.37, 0.5001, 0.99])
    times = np.concatenate([times, times + 3.0])  # and cycled on from there
    crowd = run_gpu(ctx, clip, chain_skeleton(["a", "b"]), times)
    assert_pose_equal(crowd, clip, times)


def test_times_beyond_float32_where_the_clip_holds(ctx) -> None:
    """Times are uploaded and mapped in float64: a clip that holds its end keys draws at 1e39 s
    on the GPU path too (it refused every time over 3.4e38); one that cycles is refused there,
    as on the CPU path."""
    held = Clip("held", [Track("a", "translation", Channel([0.0, 1.0], [[0, 0, 0], [1, 2, 3]]))])
    times = np.array([-1e300, 1e39, 0.5])
    crowd = run_gpu(ctx, held, chain_skeleton(["a"]), times)
    assert_pose_equal(crowd, held, times)
    cycling = Clip(
        "cycling", [Track("a", "translation", Channel([0.0, 1.0], [[0, 0, 0], [1, 2, 3]], post="cycle"))]
    )
    with pytest.raises(TimeRangeError):
        run_gpu(ctx, cycling, chain_skeleton(["a"]), np.array([1e39]))
    with pytest.raises(TimeRangeError):
        Sampler(cycling, 1).sample(1e39)
    assert ctx.error == "GL_NO_ERROR"


def test_an_empty_clip_gives_the_rest_pose(ctx) -> None:
    skeleton = chain_skeleton(["a", "b", "c"], branch=1)
    crowd = run_gpu(ctx, Clip("empty", []), skeleton, np.zeros(5))
    assert_matrices_close(crowd.read_world(), np.broadcast_to(skeleton.rest_world(), (5, 3, 4, 4)), 1e-6)
    assert crowd.read_pose().translation.shape == (5, 0, 3)


def test_fixed_matrix_nodes_and_unanimated_nodes_keep_their_rest_transform(ctx) -> None:
    rng = np.random.default_rng(5)
    fixed = np.eye(4)
    fixed[:3, :3] = quat.to_matrix3(quat.normalize(rng.normal(size=4))) * 1.5
    fixed[:3, 3] = [0.2, -0.4, 0.9]
    names = ["root", "fixed", "child", "leaf", "other"]
    skeleton = Skeleton(
        names, [-1, 0, 1, 2, 0], translation=rng.normal(size=(5, 3)),
        rotation=quat.normalize(rng.normal(size=(5, 4))), matrices={1: fixed},
    )  # fmt: skip
    tracks = [
        Track("fixed", "rotation", RotationChannel([0, 1], quat.normalize(rng.normal(size=(2, 4))))),
        Track("child", "rotation", RotationChannel([0, 1], quat.normalize(rng.normal(size=(2, 4))))),
        Track("root", "translation", Channel([0, 1], rng.normal(size=(2, 3)), post="cycle_offset")),
    ]
    clip = Clip("fixed", tracks)
    times = off_key_times(clip, rng.uniform(-1.0, 3.0, 50))
    crowd = run_gpu(ctx, clip, skeleton, times)
    cpu = PoseBinding(skeleton, clip.compile()).world_matrices(Sampler(clip, len(times)).sample(times))
    world = crowd.read_world()
    assert_matrices_close(world, cpu)
    assert_matrices_close(world[:, 1], np.broadcast_to(cpu[:, 0] @ fixed, world[:, 1].shape))


def test_random_clips_and_many_work_group_rows(ctx, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(6)
    clip = random_clip(rng)
    names = [f"node{i}" for i in range(6)] + ["mesh", "head"]
    skeleton = chain_skeleton(names, seed=7, branch=1)
    monkeypatch.setattr(gpu_animation, "MAX_GROUPS", 2)  # 7 groups run as 4 rows of 2
    times = off_key_times(clip, rng.uniform(-4.0, 6.0, 420))
    crowd = run_gpu(ctx, clip, skeleton, times)
    assert_pose_equal(crowd, clip, times)
    cpu = PoseBinding(skeleton, clip.compile()).world_matrices(Sampler(clip, len(times)).sample(times))
    assert_matrices_close(crowd.read_world(), cpu)


def robot_stage(count: int) -> Stage:
    """``count`` robots walking on a grid, each at its own offset and speed."""
    return crowd_stage(None, [str(asset_path("clips/robot_walk.clip.json"))], count, seed=3)


def test_robot_rows_equal_the_cpu_batches(ctx) -> None:
    stage = robot_stage(12)
    renderer = Renderer(ctx, (64, 48), 0)
    animator = GpuStageAnimator(renderer, stage)
    character = stage.characters[0]
    (entry,) = animator.characters
    try:
        for t in (0.0, 0.37, 1.91):
            gpu_batches = animator.batches(t)
            assert ctx.error == "GL_NO_ERROR"
            world, _, _ = character.pose(t, stage.loop)
            (crowd,) = entry.crowds
            gpu_world = character.placement[:, None] @ crowd.read_world()
            assert_matrices_close(gpu_world, world)
            for cpu_batch, gpu_batch, target in zip(
                character.batches(t, stage.loop), gpu_batches, crowd.targets, strict=True
            ):
                assert gpu_batch.mesh == cpu_batch.mesh and gpu_batch.count == len(cpu_batch.matrices)
                matrices, tints = crowd.read_rows(target)
                assert_matrices_close(matrices, cpu_batch.matrices)
                assert_close(tints, cpu_batch.tints, 1e-6)
    finally:
        animator.release()
        renderer.release()


def test_a_clip_the_gpu_cannot_pack_keeps_its_character_on_the_cpu_path(ctx) -> None:
    """Keys 1e-39 s apart, which float32 cannot resolve: the CPU path draws them, and
    ``--gpu-animation`` refused the whole render instead of leaving that character to it."""
    from player.rendering.renderer import gl_object_counts

    close = Channel([0.0, 1e-39, 1.0], [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    robot = load_model(asset_path("models/robot.glb"))
    walk = load_clips(asset_path("clips/robot_walk.clip.json"))[1]
    stage = Stage()
    stage.add_character(robot, list(walk.values()), positions=np.zeros((2, 3)))
    stage.add_character(
        robot, [Clip("close", [Track("hips", "translation", close)])], positions=np.ones((1, 3))
    )
    renderer = Renderer(ctx, (64, 48), 0)
    for index in range(len(stage.meshes)):
        renderer.gpu_mesh(stage, index)
    meshes_only = gl_object_counts(ctx)
    animator = GpuStageAnimator(renderer, stage)
    try:
        walkers, fallback = animator.characters
        assert fallback is stage.characters[1] and walkers is not stage.characters[0]  # GPU, CPU
        drawn = animator.batches(0.5)
        cpu = stage.characters[1].batches(0.5, stage.loop)
        for gpu_batch, cpu_batch in zip(drawn[-len(cpu) :], cpu, strict=True):
            np.testing.assert_array_equal(gpu_batch.matrices, cpu_batch.matrices)
    finally:
        animator.release()
    assert gl_object_counts(ctx) == meshes_only  # nothing left of the refused packing either
    renderer.release()


@pytest.mark.parametrize("direct", [0, 1, 100])
def test_rows_written_by_the_animate_pass_or_a_rows_pass_equal_the_cpu_batches(ctx, direct: int) -> None:
    # The generated pass writes the first ``direct_rows`` meshes' rows itself (as many as the
    # storage-block limit allows) and leaves the rest to the rows pass; every split gives the
    # CPU's rows, and world matrices and poses read back afterwards are the same frame's.
    stage = robot_stage(5)
    renderer = Renderer(ctx, (64, 48), 0)
    animator = GpuStageAnimator(renderer, stage)
    character = stage.characters[0]
    ((entry,), (clip,)) = animator.characters, animator.clips.values()
    (crowd,) = entry.crowds
    if clip.generated:
        assert 0 < clip.direct_rows < len(crowd.targets)  # the robot has more meshes than fit
        clip.direct_rows = min(direct, clip.direct_rows)  # 100: as many as the limit allows
    try:
        for t in (0.21, 1.4):
            cpu_batches = character.batches(t, stage.loop)
            animator.batches(t)
            assert ctx.error == "GL_NO_ERROR"
            for cpu_batch, target in zip(cpu_batches, crowd.targets, strict=True):
                matrices, tints = crowd.read_rows(target)
                assert_matrices_close(matrices, cpu_batch.matrices)
                assert_close(tints, cpu_batch.tints, 1e-6)
            world, _, _ = character.pose(t, stage.loop)
            assert_matrices_close(character.placement[:, None] @ crowd.read_world(), world)
    finally:
        animator.release()
        renderer.release()


def test_poses_and_world_matrices_read_back_are_the_last_updates(ctx) -> None:
    # A plain update of the generated pass writes neither (nothing draws from them); reading
    # one re-animates the last update's times, and the next update forgets that again.
    skeleton = chain_skeleton(["a", "b", "c"], seed=4)
    rng = np.random.default_rng(6)
    tracks = [Track(name, "rotation", RotationChannel([0.0, 0.5, 1.2], rng.normal(size=(3, 4)), post="cycle"))
              for name in ("a", "b", "c")]  # fmt: skip
    clip = Clip("three", tracks)
    binding = PoseBinding(skeleton, clip.compile())
    first, second = (off_key_times(clip, rng.uniform(0.0, 3.0, 40))[:20] for _ in range(2))
    crowd = GpuCrowd(GpuClip(ctx, clip, skeleton), 20)
    for t in (first, second):
        crowd.update(first)
        crowd.update(t)  # reading back follows the last update
        expected = binding.world_matrices(Sampler(clip, 20).sample(t))
        assert_matrices_close(crowd.read_world(), expected)
        assert_pose_equal(crowd, clip, t)
    crowd.release()
    crowd.clip.release()


def test_rows_are_placement_times_world_and_tints_survive_a_grown_buffer(ctx) -> None:
    # The generated pass folds the placements into the roots; the tints are written once, and
    # again whenever the mesh's buffers are replaced. Projective placements are refused: the
    # instance rows hold three rows of an affine matrix.
    from player.rendering.context import shader
    from player.rendering.stage import bone_mesh

    skeleton = chain_skeleton(["a", "b", "c", "d"], seed=9, branch=1)
    rng = np.random.default_rng(10)
    tracks = [Track(name, "rotation", RotationChannel([0.0, 0.6, 1.0], rng.normal(size=(3, 4)), post="cycle"))
              for name in ("a", "b", "d")]  # fmt: skip
    clip = Clip("four", tracks)
    count = 6
    placement = np.tile(np.eye(4), (count, 1, 1))
    placement[:, :3] = rng.normal(size=(count, 3, 4))
    tints = rng.uniform(0.0, 1.0, (count, 4))
    slots = rng.permutation(count)
    program = ctx.program(vertex_shader=shader("mesh.vert"), fragment_shader=shader("mesh.frag"))
    mesh = GpuMesh(ctx, program, bone_mesh())
    gpu_clip = GpuClip(ctx, clip, skeleton)
    projective = placement.copy()
    projective[2, 3] = (0.1, 0.0, 0.2, 1.5)
    with pytest.raises(InvalidArgumentError, match="affine"):
        GpuCrowd(gpu_clip, count, placement=projective)
    crowd = GpuCrowd(gpu_clip, count, placement=placement, tints=tints, slots=slots)
    nodes = np.array([3, 0, 1])
    target = crowd.add_mesh(mesh, nodes)
    t = off_key_times(clip, rng.uniform(0.0, 2.0, 40))[:count]
    world = PoseBinding(skeleton, clip.compile()).world_matrices(Sampler(clip, count).sample(t))
    expected = np.empty((count, len(nodes), 4, 4))
    expected[slots] = placement[:, None] @ world[:, nodes]
    for grow in (False, True):
        if grow:
            mesh.reserve(mesh.capacity + 1)  # a new buffer store: the tints must be written again
        crowd.update(t)
        matrices, row_tints = crowd.read_rows(target)
        assert_matrices_close(matrices, expected.reshape(-1, 4, 4))
        assert_close(row_tints, np.repeat(tints[np.argsort(slots)], len(nodes), axis=0), 1e-6)
    slots = slots[::-1].copy()  # a new draw order (blending): rows and their tints move with it
    crowd.set_slots(slots)
    expected[slots] = placement[:, None] @ world[:, nodes]
    crowd.update(t)
    matrices, row_tints = crowd.read_rows(target)
    assert_matrices_close(matrices, expected.reshape(-1, 4, 4))
    assert_close(row_tints, np.repeat(tints[np.argsort(slots)], len(nodes), axis=0), 1e-6)
    for bad in ([0] * count, np.arange(count + 1), np.arange(count) + 1):
        with pytest.raises(InvalidArgumentError, match="slots"):
            crowd.set_slots(bad)
    for obj in (crowd, crowd.clip, mesh, program):
        obj.release()


def test_robot_world_matrices_equal_the_cpu_path(ctx) -> None:
    model = load_model(asset_path("models/robot.glb"))
    _, clips = load_clips(asset_path("clips/robot_walk.clip.json"))
    clip = next(iter(clips.values()))
    times = np.random.default_rng(8).uniform(-2.0, 3.0, 64)
    crowd = run_gpu(ctx, clip, model.skeleton, times)
    cpu = PoseBinding(model.skeleton, clip.compile()).world_matrices(Sampler(clip, len(times)).sample(times))
    assert_matrices_close(crowd.read_world(), cpu)


def test_skinned_palettes_equal_the_cpu_joint_matrices(ctx) -> None:
    stage = crowd_stage(CESIUM / "CesiumMan.glb", [], 5, seed=4)
    character = stage.characters[0]
    renderer = Renderer(ctx, (64, 48), 0)
    animator = GpuStageAnimator(renderer, stage)
    try:
        t = 0.61
        animator.batches(t)
        assert ctx.error == "GL_NO_ERROR"
        crowd = animator.characters[0].crowds[0]
        world, _, _ = character.pose(t, stage.loop)
        for mesh, nodes in character.mesh_nodes:
            skin = character.mesh_skins.get(mesh)
            target = next(target for target in crowd.targets if target.mesh is renderer.meshes[mesh])
            if skin is not None:  # the GPU's in the skeleton's frame: the CPU's under the placement
                cpu = draw_palette(skin, world, character.inverse_placement, int(nodes[0]))
                assert_matrices_close(crowd.read_palette(target), cpu)
    finally:
        animator.release()
        renderer.release()


@pytest.mark.parametrize("samples", [0, 4])
def test_gpu_frames_equal_cpu_frames(ctx, samples: int) -> None:
    times = np.array([0.0, 0.45])
    stage = robot_stage(9)
    cpu = list(render_images(stage, times, (160, 120), samples, ctx=ctx))
    gpu = list(render_images(stage, times, (160, 120), samples, ctx=ctx, gpu_animation=True))
    assert ctx.error == "GL_NO_ERROR"
    for a, b in zip(cpu, gpu, strict=True):
        assert np.abs(a.astype(np.int16) - b.astype(np.int16)).mean() < 1.0
    assert np.abs(cpu[0].astype(np.int16) - cpu[1].astype(np.int16)).mean() > 0.1  # the robots move


def test_skinned_gpu_frame_equals_cpu_frame(ctx) -> None:
    stage = crowd_stage(CESIUM / "CesiumMan.glb", [], 4, seed=2)
    cpu = next(render_images(stage, np.array([0.8]), (120, 90), 0, ctx=ctx))
    gpu = next(render_images(stage, np.array([0.8]), (120, 90), 0, ctx=ctx, gpu_animation=True))
    assert np.abs(cpu.astype(np.int16) - gpu.astype(np.int16)).mean() < 1.0


def test_bad_inputs_raise_clear_errors(ctx) -> None:
    skeleton = chain_skeleton(["a", "b"])
    clip = Clip("c", [Track("a", "rotation", RotationChannel([0, 1], [[0, 0, 0, 1], [0, 0, 1, 0]]))])
    gpu_clip = GpuClip(ctx, clip, skeleton)
    with pytest.raises(InvalidArgumentError, match="positive integer"):
        GpuCrowd(gpu_clip, 0)
    crowd = GpuCrowd(gpu_clip, 3)
    with pytest.raises(InvalidArgumentError, match=r"shape \(3,\)"):
        crowd.update(np.zeros(4))
    with pytest.raises(InvalidArgumentError, match="finite"):
        crowd.update([0.0, np.nan, 1.0])
    with pytest.raises(InvalidArgumentError, match="placement"):
        GpuCrowd(gpu_clip, 2, placement=np.eye(4))
    with pytest.raises(InvalidArgumentError, match="slots"):
        GpuCrowd(gpu_clip, 2, slots=[1, 1], slot_count=3)
    with pytest.raises(InvalidArgumentError, match=r"does not have: z\.rotation"):
        GpuClip(ctx, Clip("z", [Track("z", "rotation", clip.tracks[0].channel)]), skeleton)
    loose = GpuClip(ctx, Clip("z", [Track("z", "rotation", clip.tracks[0].channel)]), skeleton, strict=False)
    assert loose.unbound == ["z.rotation"]
    projective = np.eye(4)
    projective[3, 2] = 0.5
    with pytest.raises(InvalidArgumentError, match="affine"):
        GpuClip(ctx, clip, Skeleton(["a", "b"], [-1, 0], matrices={1: projective}))
    model = load_model(asset_path("models/robot.glb"))
    renderer = Renderer(ctx, (8, 8), 0)
    mesh = GpuMesh(ctx, renderer.mesh_program, model.meshes[0])
    with pytest.raises(InvalidArgumentError, match="node indices"):
        crowd.add_mesh(mesh, [5])
    with pytest.raises(InvalidArgumentError, match="GpuMesh"):
        crowd.add_mesh("mesh", [0])
    for obj in (mesh, renderer, crowd, loose, gpu_clip):
        obj.release()
    assert ctx.error == "GL_NO_ERROR"


def test_contexts_without_compute_shaders_are_refused() -> None:
    class OldContext:
        version_code = 330

    skeleton = chain_skeleton(["a"])
    with pytest.raises(GraphicsUnavailableError, match=r"OpenGL 4\.3"):
        GpuClip(OldContext(), Clip("empty", []), skeleton)


def test_lanes_on_a_shared_key_track_reuse_one_search(ctx) -> None:
    """Consecutive lanes keyed at the same times with the same modes share the mapped time and
    span (flagged by the packer); a lane keyed elsewhere or with other modes searches again."""
    from player.rendering.gpu_animation.lanes import pack_lanes, track_lanes

    rng = np.random.default_rng(21)
    times = np.array([0.0, 0.4, 1.1, 1.5, 2.0])
    other = np.array([0.0, 0.7, 2.0])
    names = [f"j{i}" for i in range(6)]
    tracks = [
        Track(names[0], "translation", Channel(times, rng.normal(size=(5, 3)), pre="cycle", post="cycle")),
        Track(
            names[1], "rotation", RotationChannel(times, rng.normal(size=(5, 4)), pre="cycle", post="cycle")
        ),
        Track(
            names[2], "rotation", RotationChannel(times, rng.normal(size=(5, 4)), pre="cycle", post="cycle")
        ),
        Track(
            names[3], "rotation", RotationChannel(other, rng.normal(size=(3, 4)), pre="cycle", post="cycle")
        ),
        Track(
            names[4], "rotation", RotationChannel(other, rng.normal(size=(3, 4)), pre="bounce", post="cycle")
        ),
        Track(names[5], "weights", Channel(other, rng.normal(size=(3, 6)), pre="bounce", post="cycle")),
    ]
    headers = pack_lanes([lane for track in tracks for lane in track_lanes(track)])[0]
    # translation, rotation x2 (same times), rotation (other times), other modes, 6 weights = 2 lanes
    assert headers["track"][:, 0].tolist() == [0, 1, 1, 0, 0, 1, 1]
    clip = Clip("shared", tracks)
    skeleton = chain_skeleton(names, seed=3)
    sample = off_key_times(clip, np.random.default_rng(2).uniform(-3.0, 5.0, 300))
    crowd = run_gpu(ctx, clip, skeleton, sample)
    assert_pose_equal(crowd, clip, sample)


@pytest.mark.parametrize("kind", INTERPOLATIONS)
def test_each_rotation_kind_alone_compiles_only_its_code_and_matches_the_cpu(ctx, kind: str) -> None:
    # The ANIMATE pass leaves out the code of lane kinds and modes a clip does not use
    # (HAS_* defines); each subset must still compile and give the CPU's results.
    from player.rendering.gpu_animation.lanes import lane_features, pack_lanes, track_lanes

    rng = np.random.default_rng(INTERPOLATIONS.index(kind))
    times = np.array([0.0, 0.4, 1.1, 1.5])
    extra = (
        {"tangent_in": rng.normal(size=(4, 4)), "tangent_out": rng.normal(size=(4, 4))}
        if kind == "cubic"
        else {}
    )
    skeleton = Skeleton(["a", "b"], [-1, 0], translation=[[0, 0, 0], [0, 1, 0]])
    keys = quat.normalize(rng.normal(size=(4, 4)))
    channel = RotationChannel(times, keys, interpolation=kind, post="cycle", **extra)
    clip = Clip(kind, [Track("b", "rotation", channel)])
    headers = pack_lanes([lane for track in clip.tracks for lane in track_lanes(track)])[0]
    assert lane_features(headers) == {kind.upper()}
    t = off_key_times(clip, rng.uniform(-1.0, 4.0, 40))
    crowd = run_gpu(ctx, clip, skeleton, t)
    expected = PoseBinding(skeleton, clip.compile()).world_matrices(Sampler(clip, len(t)).sample(t))
    assert_close(crowd.read_world(), expected)
    crowd.release()
    crowd.clip.release()


def test_lane_features_name_vectors_and_the_modes_that_add_to_values() -> None:
    from player.rendering.gpu_animation.lanes import lane_features, pack_lanes, track_lanes

    times = [0.0, 1.0]
    tracks = [
        Track("a", "translation", Channel(times, [[0, 0, 0], [1, 1, 1]], pre="linear")),
        Track("a", "rotation", RotationChannel(times, [[0, 0, 0, 1], [0, 0, 1, 0]], post="cycle_offset")),
        Track("b", "rotation", RotationChannel(times, [[0, 0, 0, 1], [0, 1, 0, 0]], interpolation="step")),
    ]
    headers = pack_lanes([lane for track in tracks for lane in track_lanes(track)])[0]
    assert lane_features(headers) == {"VECTOR", "SLERP", "STEP", "LINEAR", "CYCLE_OFFSET"}
    assert lane_features(headers[:0]) == frozenset()


def test_generated_source_writes_float32_constants_exactly_and_refuses_what_it_cannot() -> None:
    from player.rendering.gpu_animation import animate_source

    values = np.random.default_rng(3).normal(0.0, 1e3, 200).astype(np.float32)
    assert all(np.float32(float(animate_source._float(v))) == v for v in values)
    with pytest.raises(ValueError, match="cannot write"):
        animate_source._float(float("nan"))


def test_keys_in_a_uniform_block_or_a_storage_buffer_give_identical_results(ctx) -> None:
    """The key storage changes where the ANIMATE pass reads, not what: rows, poses and world
    matrices bit for bit. A software GL takes the uniform block where the keys fit it; a
    clip too big for one stays in storage, and asking for the block then raises."""
    rng = np.random.default_rng(31)
    skeleton = chain_skeleton([f"node{i}" for i in range(4)])
    clip = random_clip(rng, tracks=4)
    times = rng.uniform(-1.0, 3.0, 70)
    results = []
    for uniform in (True, False):
        gpu_clip = GpuClip(ctx, clip, skeleton, uniform_keys=uniform)
        assert (gpu_clip.uniform_keys > 0) == uniform
        crowd = GpuCrowd(gpu_clip, len(times))
        crowd.update(times)
        kind = type(gpu_clip.animate_program(Outputs(pose=True, world=True))["KeyData"]).__name__
        assert kind == ("UniformBlock" if uniform else "StorageBlock")
        results.append((crowd.read_world(), crowd.read_pose().rotation, crowd.read_pose().translation))
        crowd.release()
        gpu_clip.release()
    for uniform, storage in zip(*results, strict=True):
        np.testing.assert_array_equal(uniform, storage)
    assert ctx.error == "GL_NO_ERROR"

    auto = GpuClip(ctx, clip, skeleton)
    assert (auto.uniform_keys > 0) == gpu_clip_module.software_renderer(ctx)
    auto.release()
    key_times = np.linspace(0.0, 10.0, 1 + gpu_animation.uniform_block_bytes(ctx) // 16)
    track = Track("node0", "translation", Channel(key_times, np.zeros((len(key_times), 3))))
    long_clip = Clip("long", [track])
    assert GpuClip(ctx, long_clip, skeleton).uniform_keys == 0
    with pytest.raises(InvalidArgumentError, match="do not fit a uniform block") as raised:
        GpuClip(ctx, long_clip, skeleton, uniform_keys=True)
    assert raised.value.field == "uniform_keys"


@pytest.mark.parametrize("keys", [10, 40])  # span by comparisons with constants; by the bucket grid
def test_times_on_keys_give_the_keys_exactly(ctx, keys: int) -> None:
    rng = np.random.default_rng(keys)
    times = np.cumsum(rng.uniform(0.05, 0.3, keys)).astype(np.float32).astype(np.float64)
    rotations = quat.normalize(np.array([0.2, 0.1, -0.3, 0.9]) + rng.normal(0.0, 0.1, (keys, 4)))
    positions = rng.normal(size=(keys, 3))
    tracks = [
        Track("a", "translation", Channel(times, positions)),
        Track("a", "rotation", RotationChannel(times, rotations)),
    ]
    clip = Clip("on keys", tracks)
    crowd = run_gpu(ctx, clip, chain_skeleton(["a"]), times)  # instance i at key i, the last included
    pose = crowd.read_pose()
    np.testing.assert_array_equal(pose.get("a", "translation"), positions.astype(np.float32))
    expected = clip.tracks[1].channel.data.keys.astype(np.float32)  # hemisphere-aligned keys
    np.testing.assert_array_equal(pose.get("a", "rotation"), expected)


@pytest.mark.parametrize("base", [3600.0, 86400.0, 7 * 86400.0], ids=["an hour", "a day", "a week"])
def test_long_playback_maps_clip_times_as_precisely_as_the_cpu(ctx, base: float) -> None:
    # Clip times are mapped into the key ranges in double precision: in float32 a time of one
    # day resolves only 8 ms, and after a week of the robots' walk (cycle_offset) the joints
    # were 0.12 off in rotation. Now the pose equals the CPU sampler's to float32 precision.
    model = load_model(asset_path("models/robot.glb"))
    _, clips = load_clips(asset_path("clips/robot_walk.clip.json"))
    clip = next(iter(clips.values()))
    times = off_key_times(clip, base + np.random.default_rng(5).uniform(-1.0, 1.0, 48))
    crowd = run_gpu(ctx, clip, model.skeleton, times)
    try:
        assert_pose_equal(crowd, clip, times)
        pose = Sampler(clip, len(times)).sample(times)
        world = PoseBinding(model.skeleton, clip.compile()).world_matrices(pose)
        assert_matrices_close(crowd.read_world(), world)
    finally:
        crowd.release()


@pytest.mark.parametrize("mode", ["linear", "cycle_offset", "cycle", "bounce"])
def test_far_times_turn_as_on_the_cpu_and_are_refused_where_the_cpu_refuses(ctx, mode: str) -> None:
    # Cycle counts, overshoots and the angles they turn are float64 on the GPU too (the angle
    # reduced modulo 2 pi before float32): after a week of turning at 1 radian a second the
    # rotation still equals the CPU's. Where the CPU refuses (2**52 radians, 2**53 cycles) so
    # does the GPU; before, it drew noise.
    from player.errors import TimeRangeError

    skeleton = Skeleton(["a"], [-1])
    turn = [[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, np.sin(0.5), np.cos(0.5)]]  # 1 radian a second
    channel = RotationChannel([0.0, 1.0], turn, pre=mode, post=mode)
    moves = Channel([0.0, 1.0], [[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]], pre=mode, post=mode)
    clip = Clip(mode, [Track("a", "rotation", channel), Track("a", "translation", moves)])
    week = 7 * 86400.0
    # Up to 4e15 s (4e15 radians): one double 2 pi was 2.4e-16 off a turn, 3.5 degrees by then.
    times = np.array([0.25, 3600.3, 86400.6, week + 0.7, -week - 0.2, 1e12 + 0.4, 1e14 + 0.3, 4e15])
    crowd = run_gpu(ctx, clip, skeleton, times)
    try:
        assert_pose_equal(crowd, clip, times)
        too_far = 1e16  # 2**52 radians are 4.5e15 s here, 2**53 cycles 9e15 s
        with pytest.raises(TimeRangeError, match="extrapolation holds from") as caught:
            crowd.update(np.array([0.25, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, too_far]))
        assert caught.value.time == too_far and caught.value.field == "times"
        with pytest.raises(TimeRangeError):
            Sampler(clip, 1).sample(too_far)  # the CPU refuses there too
    finally:
        crowd.release()


def test_far_turns_about_an_oblique_axis_equal_the_cpus(ctx) -> None:
    # The angle turned is |v| of the float64 turn vector, summed in the CPU's order: a dvec3
    # length() adds y^2 + z^2 first on llvmpipe, one ulp off in 1 of 8 turns, and one ulp is
    # all float64 holds of 1e14 radians: 0.005 off at -1e14 s, 0.057 at 1e15 s. (About one axis,
    # as above, the sum has one term and every order agrees.)
    axis = np.array([0.48, 0.6, 0.64])
    keys = [[0.0, 0.0, 0.0, 1.0], [*(axis * np.sin(0.5)), np.cos(0.5)]]  # 1 radian a second
    channel = RotationChannel([0.0, 1.0], keys, pre="cycle_offset", post="linear", velocity_post=axis)
    clip = Clip("oblique", [Track("a", "rotation", channel)])
    far = np.array([1e9, 1e11, 1e12, 1e13, 1e14, 1e15]) + 0.3
    times = np.concatenate([far, -far])
    crowd = run_gpu(ctx, clip, Skeleton(["a"], [-1]), times)
    try:
        assert_pose_equal(crowd, clip, times)
    finally:
        crowd.release()


def test_the_bucket_grid_bounds_the_span_of_every_time_the_shader_can_look_up() -> None:
    """Each bucket holds the first and last span (by float64 comparisons of the times, as the
    CPU finds it) of any time the shader's float32 bucket index sends there, and its halvings
    cover them, for even, uneven and clustered keys and keys float32 cannot tell apart."""
    from player.rendering.gpu_animation.lanes import span_buckets

    rng = np.random.default_rng(31)
    layouts = [
        np.arange(10_000) / 120.0,  # a long capture: float32 bucket indices near the edges
        np.append(np.linspace(0.0, 1.0, 5000), 1e4),  # nearly every key in the first bucket
        np.cumsum(rng.exponential(1.0, 3000) ** 4) + 7.0,  # clusters and gaps, far from 0
        np.array([0.0, 1000.0, 1000.0 + 1e-6, 1001.0]),  # two keys one float32 value apart from 0
        np.concatenate([[0.0], 1e6 + np.arange(60) / 60.0]),  # ~4 keys per float32 value
        np.array([0.0, 1.0]),
        np.array([2.0, 2.5, 4.0]),
    ]
    for times in layouts:
        table, rate, halvings = span_buckets(times)
        inside = rng.uniform(times[0], times[-1], 100_000)
        near = np.concatenate([times, np.nextafter(times, -np.inf), np.nextafter(times, np.inf)])
        t = np.clip(np.concatenate([inside, near]), times[0], times[-1])  # mapped local times
        bucket = np.clip(
            ((t - times[0]).astype(np.float32) * np.float32(rate)).astype(np.int64), 0, len(table) - 1
        )
        span = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1)
        assert np.all(table[bucket, 0] <= span) and np.all(span <= table[bucket, 1]), len(times)
        assert np.all(table[:, 1] - table[:, 0] < 2**halvings)


def test_long_and_unevenly_keyed_tracks_find_their_spans_in_bounded_steps(ctx) -> None:
    # Keys: 70 000 in the first second and one 1 000 s later, so the first bucket of the even
    # grid holds all of them. The shader had walked from the bucket's first span key by key and
    # llvmpipe stops a loop after 65 535 steps: times past that span came out wrong (-26.8 for a
    # sine in [-1, 1]) and an update took over a second; a bucket's binary search is bounded.
    # Then a 10 000-key capture at 120 Hz with a time whose float32 bucket index lands a
    # bucket past its span: the generated pass's backward walk had given the other instances of
    # its SIMD group u = 0.
    rng = np.random.default_rng(32)
    uneven = np.append(np.linspace(0.0, 1.0, 70_000), 1e6)
    capture = np.arange(10_000) / 120.0
    # Times the float32 bucket index sends a bucket past their span: the first key of that
    # bucket is after them (the even grid's span at each bucket's start, as the old table had).
    candidates = rng.uniform(0.0, capture[-1], 100_000)
    rate = np.float32(2 * (len(capture) - 1) / capture[-1])
    index = (candidates.astype(np.float32) * rate).astype(np.int64)
    starts = np.searchsorted(capture, index / np.float64(rate), side="right") - 1
    behind = candidates[capture.astype(np.float32)[starts] > candidates.astype(np.float32)]
    assert len(behind)
    for key_times, times in [
        (uneven, rng.uniform(0.0, 1.0, 512)),
        (capture, np.concatenate([behind[:1], np.arange(1, 8) + 0.0037])),  # one SIMD group of 8
    ]:
        values = np.stack(
            [np.sin(key_times * 50.0), np.cos(key_times * 5.0), np.zeros(len(key_times))], axis=1
        )
        channel = Channel(key_times, values, rule_in="linear", rule_out="linear")
        clip = Clip("long", [Track("a", "translation", channel)])
        crowd = run_gpu(ctx, clip, chain_skeleton(["a"]), times)
        try:
            assert_pose_equal(crowd, clip, times)
        finally:
            crowd.release()


def _wave_variant(tmp_path: Path, name: str, change) -> str:
    """assets/clips/wave.clip.json with ``change(document)`` applied, saved as ``name``."""
    import json

    document = json.loads(asset_path("clips/wave.clip.json").read_text())
    document["name"] = name
    change(document)
    path = tmp_path / f"{name}.clip.json"
    path.write_text(json.dumps(document))
    return str(path)


def _blink(document: dict) -> dict:
    (blink,) = [channel for channel in document["channels"] if channel["path"] == "blink"]
    return blink


def test_free_channels_neither_fail_nor_limit_the_gpu_stage(ctx, tmp_path: Path) -> None:
    # Nothing draws a free channel (here the wave's head.blink), but the GPU stage had packed it:
    # a key of 1e39 failed the float32 packing with a ValueError, and a linear extrapolation of
    # 1e31/s narrowed the drawable times to 1.7e7 s. Both draw as the CPU path draws them.
    def huge_key(document: dict) -> None:
        _blink(document)["keys"][1]["value"] = 1e39

    def steep(document: dict) -> None:
        blink = _blink(document)
        blink["post"], blink["keys"][1]["out"], blink["keys"][2]["value"] = "linear", "linear", 1e30

    for name, change in (("huge", huge_key), ("steep", steep)):
        stage = crowd_stage(None, [_wave_variant(tmp_path, name, change)], 3, seed=1)
        renderer = Renderer(ctx, (64, 48), 0)
        animator = GpuStageAnimator(renderer, stage)
        try:
            (entry,) = animator.characters
            assert entry.crowds, name  # the GPU path took it
            character = stage.characters[0]
            for t in (0.5, 1e9):
                animator.batches(t)
                assert ctx.error == "GL_NO_ERROR"
                world, _, _ = character.pose(t, stage.loop)
                (crowd,) = entry.crowds
                assert_matrices_close(character.placement[:, None] @ crowd.read_world(), world)
        finally:
            animator.release()
            renderer.release()


def test_drawn_values_beyond_float32_and_bad_frame_times_are_refused_by_field(ctx, tmp_path: Path) -> None:
    def far(document: dict) -> None:
        (root,) = [c for c in document["channels"] if c["path"] == "translation"]
        root["keys"][1]["value"] = [1e39, 0.0, 0.0]

    stage = crowd_stage(None, [_wave_variant(tmp_path, "far", far)], 2, seed=1)
    renderer = Renderer(ctx, (64, 48), 0)
    try:
        with pytest.raises(
            InvalidArgumentError, match=r"root.translation has keys .* beyond float32"
        ) as raised:
            GpuClip(ctx, stage.characters[0].groups[0].clip, stage.characters[0].skeleton)  # was a ValueError
        assert raised.value.field == "clip"
        fallback = GpuStageAnimator(renderer, stage)  # the stage leaves that character to the CPU path
        try:
            assert fallback.characters == [stage.characters[0]]
        finally:
            fallback.release()
        for times, reason in (([0.0, 1e39], "spread over more time"), ([0.0, 1e-39, 1.0], "closer together")):
            clip = Clip("keys", [Track("a", "translation", Channel(times, np.zeros((len(times), 3))))])
            with pytest.raises(InvalidArgumentError, match=f"a.translation has keys {reason} than float32"):
                GpuClip(ctx, clip, chain_skeleton(["a"]))
        animator = GpuStageAnimator(renderer, robot_stage(2))
        try:
            for bad in (math.nan, math.inf, np.array([1.0, 2.0]), "1"):
                with pytest.raises(InvalidArgumentError, match="time"):
                    animator.batches(bad)
        finally:
            animator.release()
    finally:
        renderer.release()


def test_gpu_stage_time_range_errors_name_the_stage_time(ctx) -> None:
    """As ``Stage.batches``: the time given, not the clip time (offset and speed applied)."""
    stage = robot_stage(3)
    renderer = Renderer(ctx, (64, 48), 0)
    animator = GpuStageAnimator(renderer, stage)
    try:
        t = 2.0**60
        with pytest.raises(TimeRangeError) as gpu:
            animator.batches(t)
        with pytest.raises(TimeRangeError) as cpu:
            stage.batches(t)
        assert gpu.value.time == cpu.value.time == t
    finally:
        animator.release()
        renderer.release()


@pytest.mark.parametrize("mode", ["cycle", "bounce", "cycle_offset"])
def test_the_gpu_never_draws_a_time_the_cpu_refuses(ctx, mode: str) -> None:
    # Cycles count from the first key: the GPU's limit had been a period too far out (at
    # t = 2**53 over keys [0, 1] the CPU refused and the GPU drew).
    track = Track(
        "a", "translation", Channel([0.0, 1.0], [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], pre=mode, post=mode)
    )
    clip = Clip("c", [track])
    gpu_clip = GpuClip(ctx, clip, chain_skeleton(["a"]))
    low, high = gpu_clip.drawable_times
    sampler = Sampler(clip, 1)
    for t in (low, high):  # the limits themselves are drawn by both
        sampler.sample(np.array([t]))
    for t in (2.0**53, -(2.0**53)):
        with pytest.raises(TimeRangeError):
            sampler.sample(np.array([t]))
        assert not low <= t <= high
    gpu_clip.release()


def test_a_long_take_is_as_precise_at_its_end_as_at_its_start(ctx) -> None:
    # u came from float32 seconds since the first key, which resolve 0.12 ms half an hour in
    # (1.5 % of a 120 Hz span): values late in a long capture were 3.6e-4 off the CPU's. u is now
    # formed in float64, and where a time within float32 rounding of a key is searched into the
    # span past it, that span's curve carries on to the right value.
    key_times = np.arange(30 * 60 * 120 + 1) / 120.0
    values = np.stack([np.sin(key_times * 2.0), np.cos(key_times * 3.0), 0.5 * np.sin(key_times)], axis=1)
    clip = Clip(
        "take", [Track("a", "translation", Channel(key_times, values, rule_in="linear", rule_out="linear"))]
    )
    rng = np.random.default_rng(33)
    times = np.concatenate(
        [rng.uniform(0.0, 10.0, 256), rng.uniform(key_times[-1] - 10.0, key_times[-1], 256)]
    )
    crowd = run_gpu(ctx, clip, chain_skeleton(["a"]), times)
    try:
        gpu = crowd.read_pose().translation[:, 0]
        cpu = Sampler(clip, len(times)).sample(times).translation[:, 0]
        error = np.abs(gpu - cpu).max(axis=1)
        assert error[:256].max() < 5e-6 and error[256:].max() < 2e-5, (error[:256].max(), error[256:].max())
    finally:
        crowd.release()


def test_free_channels_refuse_on_the_gpu_stage_what_they_refuse_on_the_cpu(ctx, tmp_path: Path) -> None:
    # The GPU stage does not pack free channels, but a time whose free extrapolation overflows
    # float64 is refused by the CPU stage, so it must be by the GPU stage too.
    def overflowing(document: dict) -> None:
        blink = _blink(document)
        blink["post"], blink["keys"][1]["out"], blink["keys"][2]["value"] = "linear", "linear", 1e300

    stage = crowd_stage(None, [_wave_variant(tmp_path, "overflowing", overflowing)], 3, seed=1)
    renderer = Renderer(ctx, (64, 48), 0)
    animator = GpuStageAnimator(renderer, stage)
    try:
        assert animator.characters[0].crowds  # the GPU path took it
        stage.batches(0.5)
        animator.batches(0.5)
        with pytest.raises(TimeRangeError, match="overflow float64") as cpu:
            stage.batches(1e9)
        with pytest.raises(TimeRangeError, match="overflow float64") as gpu:
            animator.batches(1e9)
        assert cpu.value.time == gpu.value.time == 1e9
    finally:
        animator.release()
        renderer.release()


def test_crowd_times_with_masked_entries_are_refused(ctx) -> None:
    clip = Clip("c", [Track("a", "translation", Channel([0.0, 1.0], [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))])
    crowd = GpuCrowd(GpuClip(ctx, clip, chain_skeleton(["a"])), 2)
    try:
        with pytest.raises(InvalidArgumentError, match="times has masked entries"):
            crowd.update(np.ma.masked_array([0.25, 0.75], mask=[False, True]))  # was read as 0.75
        crowd.update(np.ma.masked_array([0.25, 0.75]))  # nothing masked: numbers
    finally:
        crowd.release()


@pytest.mark.parametrize("rule", ["step", "step_next"])
def test_step_rules_hold_the_cpus_key_at_times_within_float32_rounding_of_a_key(ctx, rule: str) -> None:
    # The span is searched in float32: a time a hair before a key had been searched into the
    # span after it, and a step held the next key (29 of 29 such times, and 12 of 59 frames of
    # a bounce-mirrored cycle at 60 fps). The float64 times now set the span right.
    key_times = np.arange(31) / 30.0
    values = np.stack([np.arange(31.0), np.zeros(31), np.zeros(31)], axis=1)  # the key's index
    vector = Track("a", "translation", Channel(key_times, values, rule_out=rule, post="bounce"))
    turns = [quat.from_axis_angle([0.0, 0.0, 1.0], 0.1 * k) for k in range(31)]
    rotation = Track("a", "rotation", RotationChannel(key_times, turns, interpolation="step", post="cycle"))
    clip = Clip("steps", [vector, rotation])
    times = np.concatenate(
        [
            np.nextafter(key_times[1:], -np.inf),
            np.nextafter(key_times[1:], np.inf),
            1.0 + np.arange(1, 120) / 60.0,
            [5e-324, 1e-310, 1e-46],  # u rounds to float32 0 just after the key at 0: step_next held it
        ]
    )
    crowd = run_gpu(ctx, clip, chain_skeleton(["a"]), times)
    try:
        cpu, gpu = Sampler(clip, len(times)).sample(times), crowd.read_pose()
        np.testing.assert_array_equal(
            gpu.get("a", "translation"), cpu.get("a", "translation").astype(np.float32)
        )
        assert_close(gpu.get("a", "rotation"), cpu.get("a", "rotation"))
    finally:
        crowd.release()


def test_a_skinned_mesh_whose_node_loses_its_scale_still_draws(ctx) -> None:
    """glTF ignores a skinned mesh's own node transform: squashed to zero scale, the mesh still
    draws as its joints move it, on both paths (the CPU path had refused the singular matrix,
    the GPU path had drawn NaN joints, and then such characters stayed on the CPU)."""
    model = load_model(CESIUM / "CesiumMan.glb")
    skinned = {index for index, mesh in enumerate(model.meshes) if mesh.skin is not None}
    mesh_node = next(node for node, meshes in model.node_meshes.items() if skinned & set(meshes))
    name = model.skeleton.names[mesh_node]
    base = next(iter(model.clips.values()))
    squash = Track(name, "scale", Channel([0.0, 1.0], [[1.0, 1.0, 1.0], [0.0, 0.0, 0.0]]))
    stage = Stage()
    stage.add_character(model, [Clip("squash", [*base.tracks, squash])], positions=np.zeros((2, 3)))
    plain = Stage()
    plain.add_character(model, [base], positions=np.zeros((2, 3)))
    renderer = Renderer(ctx, (32, 32), 0)
    animator = GpuStageAnimator(renderer, stage)
    try:
        assert animator.characters != stage.characters  # the GPU path draws it
    finally:
        animator.release()
        renderer.release()
    times = np.array([0.5, 1.5])
    squashed = list(render_images(stage, times, (96, 72), 0, ctx=ctx, gpu_animation=True))
    cpu = list(render_images(stage, times, (96, 72), 0, ctx=ctx))
    reference = list(render_images(plain, times, (96, 72), 0, ctx=ctx))
    for gpu_frame, cpu_frame, plain_frame in zip(squashed, cpu, reference, strict=True):
        assert np.abs(gpu_frame.astype(int) - cpu_frame.astype(int)).max() <= 8
        np.testing.assert_array_equal(cpu_frame, plain_frame)  # the mesh node's scale changes nothing


def test_times_a_float64_ulp_either_side_of_every_key_match_the_cpu(ctx) -> None:
    # The span is searched in float32 and then set right by the keys' own float64 times, the
    # comparisons the CPU makes: a time one ulp before a key had been searched (and, measured
    # from the first key, even compared in float64) as on it, so a step rule held the wrong key
    # (the world matrices of random clips were up to 2.0 off).
    rng = np.random.default_rng(34)
    for _ in range(6):
        clip = random_clip(rng)
        keys = np.concatenate([track.channel.data.times for track in clip.tracks])
        times = np.concatenate([np.nextafter(keys, -np.inf), keys, np.nextafter(keys, np.inf)])
        crowd = run_gpu(ctx, clip, chain_skeleton([f"node{i}" for i in range(6)], seed=3), times)
        try:
            assert_pose_equal(crowd, clip, times)
        finally:
            crowd.release()


def test_keys_float32_cannot_tell_apart_find_their_spans(ctx) -> None:
    # Two keys one float32 value apart (from the first key), and keys 1/60 s apart 10⁶ s after
    # it (about four to a float32 value): the float32 search had counted every key of that
    # value, several spans past the time's (-119 for a value between 0 and 5; STEP rotations a
    # key or more off). The search compares float64 times, as the CPU does.
    rng = np.random.default_rng(35)
    for key_times in (
        np.array([0.0, 1000.0, 1000.0 + 1e-6, 1001.0]),
        np.concatenate([[0.0], 1e6 + np.arange(60) / 60.0]),
    ):
        count = len(key_times)
        vector = Channel(key_times, rng.normal(size=(count, 3)), rule_in="linear", rule_out="linear")
        turns = [quat.from_axis_angle([0.0, 0.0, 1.0], 0.3 * k) for k in range(count)]
        clip = Clip(
            "close",
            [
                Track("a", "translation", vector),
                Track("a", "rotation", RotationChannel(key_times, turns, interpolation="step")),
            ],
        )
        inside = np.concatenate(
            [key_times[1:] - 3e-5, key_times[1:] - 1e-7, (key_times[1:] + key_times[:-1]) / 2]
        )
        times = np.concatenate([inside, key_times])
        crowd = run_gpu(ctx, clip, chain_skeleton(["a"]), times)
        try:
            assert_pose_equal(crowd, clip, times)
        finally:
            crowd.release()


def test_a_cycle_offset_lane_draws_its_keys_however_large_its_delta(ctx) -> None:
    """Less than 3 cycles' reach (a delta near float32's limit) made the margin 0 cycles: the
    drawable times shrank to the first key and a time between the keys was refused."""
    channel = Channel(
        [0.0, 1.0], [[0.0, 0.0, 0.0], [1e38, 0.0, 0.0]], pre="cycle_offset", post="cycle_offset"
    )
    clip = Clip("c", [Track("a", "translation", channel)])
    gpu_clip = GpuClip(ctx, clip, chain_skeleton(["a"]))
    low, high = gpu_clip.drawable_times
    gpu_clip.release()
    assert low <= 0.0 and high >= 1.0
    times = np.array([0.0, 0.5, 1.0])
    crowd = run_gpu(ctx, clip, chain_skeleton(["a"]), times)
    try:
        assert_pose_equal(crowd, clip, times)
    finally:
        crowd.release()


def test_the_cpu_samples_every_edge_of_the_drawable_times() -> None:
    """The GPU path never draws a time the CPU refuses: at the edges of ``drawable_times`` the
    CPU refused 453 of 3000 random rotation channels (the cycles before the first key are one
    more than reached, and a rounded time turned one ulp past 2**52 radians)."""
    from player.errors import TimeRangeError
    from player.rendering.gpu_animation.lanes import drawable_times, pack_lanes, track_lanes

    rng = np.random.default_rng(0)
    refused = []
    for trial in range(600):
        mode = ["linear", "cycle_offset"][trial % 2]
        times = np.unique(np.sort(rng.uniform(-10, 10, int(rng.integers(2, 5)))) * 10 ** rng.uniform(-3, 3))
        if trial % 3 == 0:  # keyed far from 0: the time's own rounding (a margin of the reach fell short)
            times = times + 10 ** rng.uniform(3, 12)
        if len(times) < 2:
            continue
        extra = {}
        if mode == "linear" and trial % 4 == 0:
            scale = 10 ** rng.uniform(-5, 5)
            extra = {"velocity_pre": rng.normal(size=3) * scale, "velocity_post": rng.normal(size=3) * scale}
        kind = str(rng.choice(["slerp", "squad", "step"]))
        keys = quat.normalize(rng.normal(size=(len(times), 4)))
        channel = RotationChannel(times, keys, pre=mode, post=mode, interpolation=kind, **extra)
        clip = Clip("c", [Track("a", "rotation", channel)])
        headers = pack_lanes([lane for track in clip.tracks for lane in track_lanes(track)])[0]
        sampler = Sampler(clip, 1)
        for edge in drawable_times(headers):
            if np.isfinite(edge):
                try:
                    sampler.sample(np.array([edge]), mode="random")
                except TimeRangeError:
                    refused.append((trial, mode, edge))
    assert refused == []
