"""GPU skinning of glTF characters: the shader against the CPU reference, clips and crowds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from player import Channel, Clip, MeshData, Model, Skeleton, Track
from player.animation.skinning import Skin, skin_vertices
from player.apps.render import render_images
from player.errors import InvalidArgumentError
from player.rendering import gpu_mesh
from player.rendering.context import headless_context, shader
from player.rendering.gpu_mesh import GpuMesh
from player.rendering.scene_stage import crowd_stage
from player.rendering.stage import Stage

SAMPLES = Path(__file__).resolve().parents[1].parent / "shared" / "samples" / "gltf"
CESIUM = SAMPLES / "CesiumMan" / "glTF-Binary" / "CesiumMan.glb"
FOX = SAMPLES / "Fox" / "glTF-Binary" / "Fox.glb"
RIGGED = SAMPLES / "RiggedSimple" / "glTF-Binary" / "RiggedSimple.glb"
SIZE = (160, 100)


@pytest.fixture(scope="module")
def ctx():
    context = headless_context()
    yield context
    context.release()


@pytest.mark.parametrize("path", [CESIUM, FOX])
def test_gpu_skinned_positions_equal_the_cpu_reference(ctx, path: Path) -> None:
    """Transform feedback captures what the skinned vertex shader computes for every vertex."""
    assert ctx.error == "GL_NO_ERROR"
    stage = crowd_stage(path, [], 3, seed=4)
    batch = next(b for b in stage.batches(0.37) if b.palette is not None)
    mesh = stage.meshes[batch.mesh]
    varyings = ["v_world", "v_normal", "v_color", "v_uv"]
    program = ctx.program(vertex_shader=shader("skinned.vert"), varyings=varyings)
    program["u_view_projection"].value = tuple(np.eye(4, dtype="f4").ravel())
    gpu = GpuMesh(ctx, program, mesh)  # the renderer's own buffers and palette upload
    instance = 2
    rows, tints = gpu_mesh.instance_data(
        batch.matrices[instance : instance + 1], batch.tints[instance : instance + 1]
    )
    gpu.instances.write(rows.tobytes())
    gpu.tints.write(tints.tobytes())
    gpu._upload_palette(batch.palette[instance : instance + 1])
    unindexed = ctx.vertex_array(  # one captured record per vertex, in vertex order
        program,
        [
            (gpu.vertices, "3f 3f 4f 2f", "in_position", "in_normal", "in_color", "in_uv"),
            (gpu.instances, gpu_mesh.INSTANCE_FORMAT, *gpu_mesh.INSTANCE_ATTRIBUTES),
            (gpu.tints, "4f/i", "in_tint"),
            (gpu.influences, "4u4 4f", "in_joints", "in_weights"),
        ],
    )
    captured = ctx.buffer(reserve=len(mesh.positions) * 12 * 4)
    target = ctx.simple_framebuffer((1, 1))
    target.use()
    unindexed.transform(captured, mode=ctx.POINTS, vertices=len(mesh.positions))
    assert ctx.error == "GL_NO_ERROR"
    record = np.frombuffer(captured.read(), dtype=np.float32).reshape(-1, 12)
    skinned, normals = skin_vertices(
        mesh.positions, mesh.normals, mesh.joints, mesh.weights, batch.palette[instance]
    )
    model = batch.matrices[instance]
    expected = (model @ np.c_[skinned, np.ones(len(skinned))].T).T[:, :3]
    size = np.ptp(expected, axis=0).max()
    np.testing.assert_allclose(record[:, :3], expected, atol=2e-5 * size, rtol=0)
    valid = np.linalg.norm(normals, axis=1) > 0.5
    gpu_normals = record[valid, 3:6] / np.linalg.norm(record[valid, 3:6], axis=1, keepdims=True)
    world_normals = normals[valid] @ np.linalg.inv(model[:3, :3])  # inverse-transpose, as row vectors
    world_normals /= np.linalg.norm(world_normals, axis=1, keepdims=True)
    assert np.min(np.sum(gpu_normals * world_normals, axis=1)) > 0.9999
    ctx.detect_framebuffer(0).use()  # never release the bound framebuffer (moderngl rebinds it)
    for obj in (unindexed, captured, target):
        obj.release()
    gpu.release()
    program.release()


def test_fox_plays_all_three_clips(ctx) -> None:
    images = {}
    for clip in ("Survey", "Walk", "Run"):
        stage = crowd_stage(FOX, [], 1, clip_name=clip)
        stage.characters[0].time_offsets[:] = 0.0
        frames = list(render_images(stage, np.array([0.1, 0.45]), SIZE, ctx=ctx))
        assert not np.array_equal(frames[0], frames[1]), clip  # the pose changes over time
        images[clip] = frames[1]
    assert not np.array_equal(images["Walk"], images["Run"])
    assert not np.array_equal(images["Survey"], images["Walk"])


def test_crowd_of_200_skinned_characters_one_draw_call_per_primitive(
    ctx, monkeypatch: pytest.MonkeyPatch
) -> None:
    stage = crowd_stage(CESIUM, [], 200, seed=1)
    batches = stage.batches(0.8)
    skinned = [b for b in batches if b.palette is not None]
    primitives = len(stage.meshes)
    assert len(skinned) == primitives and all(len(b.matrices) == 200 for b in skinned)
    palette = skinned[0].palette
    assert palette.shape[:2] == (200, 20)  # 19 joints and the mesh node
    assert not np.allclose(palette[0], palette[1])  # different offsets: different poses
    calls: list[int] = []
    original = GpuMesh.draw

    def counting(self, matrices, tints, palette=None, morph_weights=None):
        calls.append(len(matrices))
        return original(self, matrices, tints, palette, morph_weights)

    monkeypatch.setattr(GpuMesh, "draw", counting)
    image = next(render_images(stage, np.array([0.8]), (320, 180), ctx=ctx))
    assert calls == [200] * primitives
    same_time = crowd_stage(CESIUM, [], 200, seed=1)
    same_time.characters[0].time_offsets[:] = 0.0
    same_time.characters[0].speeds[:] = 1.0
    together = next(render_images(same_time, np.array([0.8]), (320, 180), ctx=ctx))
    assert np.mean(np.any(image != together, axis=-1)) > 0.01  # offsets show as different poses


def test_skinned_models_as_scene_characters(ctx, tmp_path: Path) -> None:
    import os

    from player.loaders.scene_file import load_scene
    from player.rendering.scene_stage import stage_from_scene

    scene = tmp_path / "men.scene.toml"
    model = os.path.relpath(CESIUM, tmp_path)
    scene.write_text(
        'format = "player.scene"\nversion = 1\n\n[[characters]]\n'
        f'model = "{model}"\ncount = 6\nlayout = {{ kind = "ring", radius = 2.0 }}\n'
        "time_offset = { min = 0.0, max = 2.0, seed = 5 }\n"
    )
    stage = stage_from_scene(load_scene(scene))
    batches = stage.batches(0.5)
    assert [len(b.matrices) for b in batches] == [6] and batches[0].palette.shape == (6, 20, 4, 4)
    image = next(render_images(stage, np.array([0.5]), SIZE, ctx=ctx))
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 50


@pytest.mark.parametrize("gpu_animation", [False, True])
def test_palettes_beyond_the_texture_size_limit(
    ctx, monkeypatch: pytest.MonkeyPatch, gpu_animation: bool
) -> None:
    """A palette needing more rows than GL's largest texture takes wider rows (the shaders read
    each texture's width); one that no texture can hold is refused. Before, GL refused the
    texture and the crowd was silently not drawn. The limit is made small here: 30 RiggedSimples
    (2 joints and the mesh node, no texture) need 30 x 3 x 4 = 360 texels."""
    stage = crowd_stage(RIGGED, [], 30, seed=1)
    times = np.array([0.8])
    reference = next(render_images(stage, times, SIZE, ctx=ctx, gpu_animation=gpu_animation))
    monkeypatch.setattr(gpu_mesh, "PALETTE_WIDTH", 4)  # 90 rows: more than the limit below
    monkeypatch.setattr(gpu_mesh, "texture_size_limit", lambda _ctx: 32)  # rows of 32 instead
    wide = next(render_images(stage, times, SIZE, ctx=ctx, gpu_animation=gpu_animation))
    np.testing.assert_array_equal(wide, reference)
    assert ctx.error == "GL_NO_ERROR"
    monkeypatch.setattr(gpu_mesh, "texture_size_limit", lambda _ctx: 16)  # 16 x 16 < 360 texels
    with pytest.raises(InvalidArgumentError, match=r"joint palettes of mesh .* need 360 texels, more than"):
        next(render_images(stage, times, SIZE, ctx=ctx, gpu_animation=gpu_animation))
    assert ctx.error == "GL_NO_ERROR"


def test_framing_follows_the_skinned_vertices() -> None:
    """The camera frames where the skinned mesh is drawn, not its bind pose: here the skeleton's
    root walks from x = 0 to 10 while the mesh node stays at the origin."""
    skeleton = Skeleton(["body", "root"], [-1, -1])
    triangle = np.array([[-0.4, 0, 0], [0.4, 0, 0], [0, 0.8, 0], [3, 0, 0]], dtype=np.float32)
    mesh = MeshData(
        "tri",
        triangle,
        np.tile(np.array([0, 0, 1], dtype=np.float32), (4, 1)),
        np.array([[0, 1, 2]], dtype=np.uint32),
        joints=np.zeros((4, 4), dtype=np.uint16),
        weights=np.array([[1, 0, 0, 0]] * 3 + [[0, 0, 0, 0]], dtype=np.float32),  # vertex 3: rigid
        skin=0,
    )
    skin = Skin("rig", [1], np.eye(4)[None], mesh_node=0)
    walk = Clip(
        "walk",
        [
            Track(
                "root",
                "translation",
                Channel([0.0, 1.0], [[0, 0, 0], [10, 0, 0]], rule_in="linear", rule_out="linear"),
            )
        ],
    )
    model = Model("rig.glb", skeleton, {"walk": walk}, [mesh], {0: [0]}, skins=[skin])
    stage = Stage()
    stage.add_character(model, [walk], positions=np.zeros((1, 3)))
    low, high = stage.bounds(np.array([0.0, 1.0]))
    np.testing.assert_allclose(low, [-0.4, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(high, [10.4, 0.8, 0.0], atol=1e-6)  # the rigid vertex 3 stays at x = 3
    low, high = stage.bounds(np.array([0.5]))
    np.testing.assert_allclose([low[0], high[0]], [3.0, 5.4], atol=1e-6)  # 4.6..5.4 and the rigid 3
