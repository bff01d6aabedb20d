"""GL hygiene: no GL error before or after normal use, and every GL object released again.

Objects are counted in GL itself (``gl_object_counts`` probes every name of every kind), so an
object counts whoever made it and whether or not a Python object still refers to it; the
moderngl objects a piece of code makes are also recorded (by wrapping the context's factory
methods) to check that each one is released. Every test starts and ends without a GL error.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import moderngl
import numpy as np
import pytest

from player import Channel, Clip, MeshData, Model, Skeleton, Track
from player.apps.render import frame_view, render_images
from player.errors import InvalidArgumentError
from player.loaders.files import load_clips
from player.rendering.context import headless_context
from player.rendering.gpu_animation import GpuClip, GpuCrowd, GpuStageAnimator, gpu_clip
from player.rendering.gpu_mesh import GpuMesh
from player.rendering.output import open_sink
from player.rendering.renderer import Renderer, gl_object_counts
from player.rendering.scene_stage import crowd_stage
from player.rendering.stage import Stage
from player.resources import asset_path

SAMPLES = Path(__file__).resolve().parents[1].parent / "shared" / "samples"
CESIUM = SAMPLES / "gltf" / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
BVH = SAMPLES / "bvh" / "sinusoidal.bvh"
SIZE = (64, 48)
FACTORIES = ("buffer", "texture", "renderbuffer", "depth_renderbuffer", "framebuffer", "program",
             "vertex_array", "compute_shader")  # fmt: skip


@pytest.fixture(scope="module")
def ctx() -> Iterator[moderngl.Context]:
    context = headless_context()
    yield context
    context.release()


@pytest.fixture(autouse=True)
def no_gl_errors(ctx: moderngl.Context) -> Iterator[None]:
    """Every test starts without a GL error and leaves none."""
    assert ctx.error == "GL_NO_ERROR"
    yield
    assert ctx.error == "GL_NO_ERROR"


class Made:
    """The moderngl objects made through ``ctx`` while recording (its factory methods wrapped)."""

    def __init__(self, ctx: moderngl.Context, monkeypatch: pytest.MonkeyPatch) -> None:
        self.objects: list[object] = []
        for name in FACTORIES:
            monkeypatch.setattr(ctx, name, self._recording(getattr(ctx, name)))

    def _recording(self, factory):
        def make(*args, **kwargs):
            obj = factory(*args, **kwargs)
            self.objects.append(obj)
            return obj

        return make

    def alive(self) -> list[object]:
        """The recorded objects not released yet."""
        return [obj for obj in self.objects if not isinstance(obj.mglo, moderngl.InvalidObject)]


@pytest.fixture
def made(ctx: moderngl.Context, monkeypatch: pytest.MonkeyPatch) -> Made:
    return Made(ctx, monkeypatch)


def morph_quad() -> MeshData:
    """A quad with two morph targets (the mesh keeps a target texture, draws a weight texture)."""
    positions = np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0]], dtype=np.float32)
    targets = np.zeros((2, 4, 3), dtype=np.float32)
    targets[0, 2:, 1] = 1.0
    return MeshData(
        "quad", positions, np.tile(np.array([0, 0, 1], dtype=np.float32), (4, 1)),
        np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32),
        morph_positions=targets, morph_weights=np.array([0.0, 0.0]),
    )  # fmt: skip


def morph_stage() -> Stage:
    """Three morphing quads whose clip animates their weights."""
    channel = Channel([0.0, 1.0], [[0, 0], [1, 1]], rule_in="linear", rule_out="linear")
    model = Model("quad.glb", Skeleton(("quad",), [-1]), {}, [morph_quad()], {0: [0]})
    stage = Stage()
    stage.add_character(model, [Clip("breathe", [Track("quad", "weights", channel)])], positions=np.eye(3))
    return stage


def emissive_stage() -> Stage:
    """Two quads with emissive textures: one reading the base colour UVs, one UVs of its own
    (its emissive UV buffer and the EMISSIVE_UV program variant)."""
    texture = np.full((2, 2, 4), 200, dtype=np.uint8)
    shared = MeshData(
        "glow", morph_quad().positions, morph_quad().normals, morph_quad().indices,
        uvs=np.zeros((4, 2), dtype=np.float32), texture=texture, emissive=(1.0, 0.5, 0.0),
        emissive_texture=texture,
    )  # fmt: skip
    own = MeshData(
        "own", shared.positions, shared.normals, shared.indices, uvs=shared.uvs, texture=texture,
        emissive=(0.0, 0.5, 1.0), emissive_texture=texture, emissive_uvs=np.ones((4, 2), dtype=np.float32),
    )  # fmt: skip
    model = Model("glow.glb", Skeleton(("a", "b"), [-1, -1]), {}, [shared, own], {0: [0], 1: [1]})
    stage = Stage()
    stage.add_character(model, [], positions=np.eye(3)[:2])
    return stage


def robot_stage(count: int = 3) -> Stage:
    return crowd_stage(None, [str(asset_path("clips/robot_walk.clip.json"))], count, seed=1)


def draw(renderer: Renderer, stage: Stage, t: float = 0.3) -> None:
    camera, ground = frame_view(stage, np.array([t]), renderer.aspect)
    renderer.render(stage, stage.batches(t), camera, ground)
    renderer.read()


# The renderer and its meshes -------------------------------------------------------------------


@pytest.mark.parametrize(
    "stage_of", [robot_stage, lambda: crowd_stage(CESIUM, [], 2), morph_stage, emissive_stage]
)
def test_renderer_release_frees_every_object_it_made(ctx, made: Made, stage_of) -> None:
    before = gl_object_counts(ctx)
    stage = stage_of()  # plain meshes with a ground; skinned and textured; morph targets; emissive
    renderer = Renderer(ctx, SIZE, 4)
    steady = []
    for t in (0.0, 0.4, 0.8):
        draw(renderer, stage, t)
        assert ctx.error == "GL_NO_ERROR"
        steady.append(gl_object_counts(ctx))
    assert steady[1] == steady[0] and steady[2] == steady[0]  # made on the first frame, not per frame
    drawn = steady[-1]
    assert sum(drawn.values()) > sum(before.values()) + len(stage.meshes)
    renderer.release()
    assert gl_object_counts(ctx) == before
    assert made.objects and made.alive() == []
    renderer.release()  # a second release does nothing
    assert ctx.error == "GL_NO_ERROR"


def test_gpu_mesh_release_frees_its_morph_textures(ctx, made: Made) -> None:
    before = gl_object_counts(ctx)
    renderer = Renderer(ctx, SIZE, 0)
    empty = gl_object_counts(ctx)
    mesh = GpuMesh(ctx, renderer.mesh_program, morph_quad())
    renderer.target.use()
    mesh.draw(np.tile(np.eye(4), (3, 1, 1)), np.ones((3, 4)), morph_weights=np.full((3, 2), 0.5))
    assert mesh.morph_targets is not None and mesh.morph_weights is not None
    mesh.release()
    assert gl_object_counts(ctx) == empty  # the morph target and weight textures too
    renderer.release()
    assert gl_object_counts(ctx) == before and made.alive() == []


def test_a_new_stage_releases_the_old_stage_meshes(ctx) -> None:
    renderer = Renderer(ctx, SIZE, 4)
    empty = gl_object_counts(ctx)
    robots, bones = robot_stage(), crowd_stage(BVH, [], 2)
    draw(renderer, robots)
    with_robots = gl_object_counts(ctx)
    robot_meshes = list(renderer.meshes.values())
    assert len(robot_meshes) == len(robots.meshes)
    draw(renderer, bones)  # another stage: the robots' meshes are freed, the bones uploaded
    assert all(isinstance(mesh.vao.mglo, moderngl.InvalidObject) for mesh in robot_meshes)
    assert all(isinstance(mesh.vertices.mglo, moderngl.InvalidObject) for mesh in robot_meshes)
    with_bones = gl_object_counts(ctx)
    fresh = Renderer(ctx, SIZE, 4)  # the bones alone cost what they cost on a fresh renderer
    fresh_empty = gl_object_counts(ctx)
    draw(fresh, bones)
    fresh_bones = gl_object_counts(ctx)
    fresh.release()
    assert {k: with_bones[k] - empty[k] for k in empty} == {k: fresh_bones[k] - fresh_empty[k] for k in empty}
    draw(renderer, robots)  # and back: uploaded again, as many objects as the first time
    assert gl_object_counts(ctx) == with_robots
    renderer.release_meshes()
    assert gl_object_counts(ctx) == empty and renderer.meshes == {}
    draw(renderer, robots)  # drawing after release_meshes uploads again
    assert gl_object_counts(ctx) == with_robots
    renderer.release()


def test_resizing_replaces_the_framebuffers(ctx, made: Made) -> None:
    renderer = Renderer(ctx, SIZE, 4)
    stage = robot_stage(1)
    draw(renderer, stage)
    counts = gl_object_counts(ctx)
    for size in ((100, 60), (1, 1), (37, 91), SIZE):
        renderer.resize(size)
        draw(renderer, stage)
        assert renderer.read().shape == (size[1], size[0], 3)
    assert gl_object_counts(ctx) == counts
    renderer.release()
    assert made.alive() == []


def test_failures_part_way_release_what_was_made(ctx, made: Made, monkeypatch: pytest.MonkeyPatch) -> None:
    before = gl_object_counts(ctx)
    with pytest.raises(InvalidArgumentError, match="image size"):
        Renderer(ctx, (0, 10), 4)  # programs and the ground were made before the size was checked
    assert gl_object_counts(ctx) == before
    with pytest.raises(InvalidArgumentError, match="image size"):
        next(render_images(robot_stage(1), np.zeros(1), (10, 99999), ctx=ctx))
    assert gl_object_counts(ctx) == before
    renderer = Renderer(ctx, SIZE, 0)
    empty = gl_object_counts(ctx)
    textured = crowd_stage(CESIUM, [], 1)
    real_texture = ctx.texture

    def refuse(*args, **kwargs):
        if len(args) > 1 and args[1] == 4 and kwargs.get("dtype", "f1") == "f1":  # the colour texture
            raise moderngl.Error("out of memory")
        return real_texture(*args, **kwargs)

    monkeypatch.setattr(ctx, "texture", refuse)
    with pytest.raises(moderngl.Error):
        draw(renderer, textured)  # the mesh's buffers and vertex array were made before its texture
    assert gl_object_counts(ctx) == empty
    renderer.release()
    assert gl_object_counts(ctx) == before and made.alive() == []


# Output sinks ----------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["f_{:02d}.png", "clip.mp4", "anim.gif"])
def test_rendering_into_sinks_leaves_no_error_and_no_objects(ctx, tmp_path: Path, name: str) -> None:
    before = gl_object_counts(ctx)
    times = np.arange(3) / 10.0
    with open_sink(tmp_path / name, 10.0, len(times)) as sink:
        for image in render_images(robot_stage(2), times, SIZE, 4, ctx=ctx):
            assert ctx.error == "GL_NO_ERROR"
            sink.write(image)
    assert ctx.error == "GL_NO_ERROR"
    assert gl_object_counts(ctx) == before
    assert len(sink.paths) == (3 if name.endswith(".png") else 1)


def test_images_stopped_early_or_failing_release_everything(ctx, monkeypatch: pytest.MonkeyPatch) -> None:
    before = gl_object_counts(ctx)
    stage = robot_stage(2)
    for gpu in (False, True):
        images = render_images(stage, np.arange(5) / 10.0, SIZE, 4, ctx=ctx, gpu_animation=gpu)
        next(images)
        assert gl_object_counts(ctx) != before
        images.close()  # a consumer that stops early
        assert gl_object_counts(ctx) == before
    real = stage.batches
    calls = []

    def failing(t: float, characters: list | None = None):
        calls.append(t)
        if len(calls) > 8:  # after the framing samples and two frames
            raise RuntimeError("boom")
        return real(t, characters)

    monkeypatch.setattr(stage, "batches", failing)
    with pytest.raises(RuntimeError, match="boom"):
        for _ in render_images(stage, np.arange(5) / 10.0, SIZE, 4, ctx=ctx):
            pass
    assert gl_object_counts(ctx) == before


# The GPU animation path ------------------------------------------------------------------------


def test_gpu_clip_and_crowd_release_what_they_made(ctx, made: Made) -> None:
    before = gl_object_counts(ctx)
    stage = crowd_stage(CESIUM, [], 3)
    character = stage.characters[0]
    renderer = Renderer(ctx, SIZE, 0)
    for index in range(len(stage.meshes)):
        renderer.gpu_mesh(stage, index)
    meshes_only = gl_object_counts(ctx)
    clip = GpuClip(ctx, character.groups[0].clip, character.skeleton)
    crowd = GpuCrowd(clip, character.count)
    for mesh, nodes in character.mesh_nodes:
        crowd.add_mesh(renderer.meshes[mesh], nodes, character.mesh_skins.get(mesh))
    crowd.update(np.linspace(0.0, 1.0, character.count))
    assert ctx.error == "GL_NO_ERROR"
    assert gl_object_counts(ctx) != meshes_only
    mesh, nodes = next((m, n) for m, n in character.mesh_nodes if m in character.mesh_skins)
    with pytest.raises(InvalidArgumentError, match="needs its Skin"):
        crowd.add_mesh(renderer.meshes[mesh], nodes)  # its node table was made, then the skin refused
    crowd.release()
    clip.release()
    # What stays is the renderer's: its meshes, and the palette texture add_mesh sized for the
    # skinned one (the mesh owns it and frees it).
    assert renderer.meshes[mesh].palette is not None
    meshes_only["textures"] += 1
    assert gl_object_counts(ctx) == meshes_only
    crowd.release()
    clip.release()  # again: nothing
    renderer.release()
    assert gl_object_counts(ctx) == before and made.alive() == []


def test_stage_animator_release_and_failures(ctx, made: Made, monkeypatch: pytest.MonkeyPatch) -> None:
    before = gl_object_counts(ctx)
    for stage in (robot_stage(4), crowd_stage(CESIUM, [], 2)):  # plain meshes; skinned ones
        renderer = Renderer(ctx, SIZE, 4)
        animator = GpuStageAnimator(renderer, stage)
        camera, ground = frame_view(stage, np.zeros(1), renderer.aspect)
        for t in (0.0, 0.5):
            renderer.render(stage, animator.batches(t), camera, ground)
            assert ctx.error == "GL_NO_ERROR"
        animator.release()
        renderer.release()
        assert gl_object_counts(ctx) == before
    stage = robot_stage(2)
    model, clips = load_clips(CESIUM)
    stage.add_character(model, list(clips.values())[:1], positions=np.ones((1, 3)))
    renderer = Renderer(ctx, SIZE, 0)
    for index in range(len(stage.meshes)):
        renderer.gpu_mesh(stage, index)
    meshes_only = gl_object_counts(ctx)
    real = gpu_clip.compute_program
    passes: list[str] = []

    def refuse_the_second_clip(*args, **kwargs):
        passes.append(args[1])
        if passes.count("ANIMATE") == 2:
            raise moderngl.Error("cannot compile")
        return real(*args, **kwargs)

    with monkeypatch.context() as patch:
        patch.setattr(gpu_clip, "compute_program", refuse_the_second_clip)
        with pytest.raises(moderngl.Error, match="cannot compile"):
            GpuStageAnimator(renderer, stage)  # the robots' crowd was prepared, then CesiumMan's failed
    assert passes.count("ANIMATE") == 2
    # What stays is the renderer's: its meshes, and the palette texture add_mesh sized for the
    # skinned one before its crowd's passes were compiled (the mesh owns it and frees it).
    meshes_only["textures"] += 1
    assert gl_object_counts(ctx) == meshes_only
    real_add = GpuCrowd.add_mesh
    added = []

    def refuse_the_third_mesh(crowd, *args, **kwargs):
        added.append(args[0])
        if len(added) == 3:
            raise InvalidArgumentError("no room")
        return real_add(crowd, *args, **kwargs)

    monkeypatch.setattr(GpuCrowd, "add_mesh", refuse_the_third_mesh)
    with pytest.raises(InvalidArgumentError, match="no room"):
        GpuStageAnimator(renderer, stage)  # a crowd being filled with meshes when this failed
    assert gl_object_counts(ctx) == meshes_only
    renderer.release()
    assert gl_object_counts(ctx) == before and made.alive() == []
