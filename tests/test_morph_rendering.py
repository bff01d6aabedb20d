"""Morph targets on the GPU: displacements weighted per instance by the clip's ``weights``."""

from __future__ import annotations

import numpy as np
import pytest

from player import Channel, Clip, MeshData, Model, Skeleton, Track
from player.rendering import gpu_mesh
from player.rendering.context import headless_context, shader
from player.rendering.gpu_mesh import GpuMesh
from player.rendering.stage import Stage


def morph_quad() -> MeshData:
    """A unit quad in the xy plane with two targets: lift the top edge, and push x outwards."""
    positions = np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0]], dtype=np.float32)
    normals = np.tile(np.array([0, 0, 1], dtype=np.float32), (4, 1))
    targets = np.zeros((2, 4, 3), dtype=np.float32)
    targets[0, 2:, 1] = 1.0  # top edge up by 1
    targets[1, :, 0] = positions[:, 0]  # twice as wide
    return MeshData(
        "quad", positions, normals, np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32),
        morph_positions=targets, morph_normals=np.zeros_like(targets), morph_weights=np.array([0.0, 0.0]),
    )  # fmt: skip


@pytest.fixture(scope="module")
def ctx():
    context = headless_context()
    yield context
    context.release()


def test_morphed_positions_equal_the_weighted_sum(ctx) -> None:
    mesh = morph_quad()
    weights = np.array([[0.25, 0.0], [1.0, 0.5], [0.0, 1.0]])
    stage = Stage()
    clip = Clip(
        "breathe",
        [
            Track(
                "quad", "weights", Channel([0.0, 1.0], [[0, 0], [1, 1]], rule_in="linear", rule_out="linear")
            )
        ],
    )
    model = Model("quad.glb", Skeleton(("quad",), [-1]), {}, [mesh], {0: [0]})
    stage.add_character(model, [clip], positions=np.zeros((3, 3)), time_offsets=np.array([0.25, 0.5, 1.0]))
    batch = stage.batches(0.0)[0]
    np.testing.assert_allclose(batch.morph_weights, [[0.25, 0.25], [0.5, 0.5], [1.0, 1.0]])  # from the clip
    varyings = ["v_world", "v_normal", "v_color", "v_uv"]
    program = ctx.program(vertex_shader=shader("mesh.vert"), varyings=varyings)
    program["u_view_projection"].value = tuple(np.eye(4, dtype="f4").ravel())
    gpu = GpuMesh(ctx, program, mesh)
    unindexed = ctx.vertex_array(
        program,
        [
            (gpu.vertices, "3f 3f 4f 2f", "in_position", "in_normal", "in_color", "in_uv"),
            (gpu.instances, gpu_mesh.INSTANCE_FORMAT, *gpu_mesh.INSTANCE_ATTRIBUTES),
            (gpu.tints, "4f/i", "in_tint"),
        ],
    )
    target = ctx.simple_framebuffer((1, 1))
    target.use()
    for instance, w in enumerate(weights):
        rows, tints = gpu_mesh.instance_data(np.eye(4)[None], np.ones((1, 4)))
        gpu.instances.write(rows.tobytes())
        gpu.tints.write(tints.tobytes())
        program["u_morph_count"].value = gpu.morph_count  # what bind_material sets for the vertex stage
        gpu.morph_targets.use(gpu_mesh.MORPH_TARGETS_UNIT)
        program["u_morph_targets"].value = gpu_mesh.MORPH_TARGETS_UNIT
        gpu._upload_morph_weights(1, w[None])
        captured = ctx.buffer(reserve=4 * 12 * 4)
        unindexed.transform(captured, mode=ctx.POINTS, vertices=4)
        world = np.frombuffer(captured.read(), dtype=np.float32).reshape(4, 12)[:, :3]
        expected = mesh.positions + np.tensordot(w, mesh.morph_positions, axes=1)
        np.testing.assert_allclose(world, expected, atol=1e-6, err_msg=f"instance {instance}")
        captured.release()
    assert ctx.error == "GL_NO_ERROR"
    ctx.detect_framebuffer(0).use()
    for obj in (unindexed, target):
        obj.release()
    gpu.release()
    program.release()


def test_node_weights_replace_the_mesh_weights_on_both_paths(ctx) -> None:
    """glTF ``nodes[i].weights`` override the mesh's own default weights at that node: the node
    with weights draws as the mesh would with those weights, on the CPU and the GPU path."""
    from dataclasses import replace

    from player.apps.render import render_images

    weights = np.array([1.0, 0.5])
    mesh = morph_quad()  # its own weights are 0, 0
    skeleton = Skeleton(("quad",), [-1])
    still = Clip("still", [Track("quad", "translation", Channel([0.0, 1.0], [[0, 0, 0], [0, 0, 0]]))])
    models = {
        "node": Model("node.glb", skeleton, {}, [mesh], {0: [0]}, node_weights={0: weights}),
        "mesh": Model("mesh.glb", skeleton, {}, [replace(mesh, morph_weights=weights)], {0: [0]}),
        "plain": Model("plain.glb", skeleton, {}, [mesh], {0: [0]}),
    }
    images = {}
    for name, model in models.items():
        stage = Stage()
        character = stage.add_character(model, [still], positions=np.array([[0.0, 0, 0], [2.0, 0, 0]]))
        if name == "node":
            assert character.weighted_nodes == {0}
            np.testing.assert_array_equal(stage.batches(0.0)[0].morph_weights, [weights, weights])
        else:
            assert stage.batches(0.0)[0].morph_weights is None  # the mesh supplies its own
        for gpu in (False, True):
            images[name, gpu] = next(
                render_images(stage, np.array([0.0]), (96, 64), 0, ctx=ctx, gpu_animation=gpu)
            )
    assert ctx.error == "GL_NO_ERROR"
    for gpu in (False, True):
        np.testing.assert_array_equal(images["node", gpu], images["mesh", gpu])
        assert np.abs(images["node", gpu].astype(int) - images["plain", gpu].astype(int)).mean() > 1.0
    assert np.abs(images["node", True].astype(int) - images["node", False].astype(int)).mean() < 1.0


def flat_quad(targets: np.ndarray | None = None) -> MeshData:
    """A quad without normals as the glTF loader makes it: one corner per triangle and vertex,
    flat normals; with ``targets`` (T, 4, 3) it morphs by them (weights 1)."""
    from player.loaders.gltf.meshes import face_normals

    positions = np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0]], dtype=np.float64)
    indices = np.array([[0, 1, 2], [0, 2, 3]])
    corners = indices.reshape(-1)
    normals = np.repeat(face_normals(positions, indices), 3, axis=0).astype(np.float32)
    morph = {}
    if targets is not None:
        morph = {
            "morph_positions": targets[:, corners].astype(np.float32),
            "morph_weights": np.ones(len(targets)),
        }
    return MeshData(
        "quad", positions[corners].astype(np.float32), normals, np.arange(6, dtype=np.uint32).reshape(2, 3),
        double_sided=True, flat_normals=True, **morph,
    )  # fmt: skip


@pytest.mark.parametrize("side", [1.0, -1.0])
@pytest.mark.parametrize("deformer", ["morph", "skin"])
def test_a_deforming_mesh_without_normals_is_shaded_by_its_deformed_faces(
    ctx, deformer: str, side: float
) -> None:
    """Flat normals are made from the rest positions: a morph (or a skin) that tilted the faces
    kept them lit as at rest (mean difference 13 levels). Now each pixel takes its face's normal
    as deformed, on both paths: the quad draws exactly as a quad built in the deformed place."""
    from dataclasses import replace

    from player.animation.skinning import Skin
    from player.apps.render import render_images
    from player.loaders.gltf.meshes import face_normals

    forward = np.zeros((4, 3))
    forward[1:3, 2] = 0.8  # the right edge comes forward: both triangles tilt, differently
    skeleton = Skeleton(("quad", "edge"), [-1, -1])
    keep = Channel([0.0, 1.0], [[0, 0, 0], [0, 0, 0]])
    clip = Clip("still", [Track("quad", "translation", keep), Track("edge", "translation", keep)])
    skins = []
    if deformer == "morph":
        deformed = flat_quad(forward[None])
    else:  # the right edge's corners follow joint "edge", which the clip holds 0.8 forward
        clip = Clip(
            "still",
            [
                Track("quad", "translation", keep),
                Track("edge", "translation", Channel([0.0, 1.0], [forward[1], forward[1]])),
            ],
        )
        follows = np.array([0, 1, 1, 0, 1, 0])  # corners 0 1 2 0 2 3: does it follow the edge?
        joints = np.zeros((6, 4), dtype=np.uint16)
        joints[:, 0] = follows
        weights = np.zeros((6, 4), dtype=np.float32)
        weights[:, 0] = 1.0
        deformed = replace(flat_quad(), joints=joints, weights=weights, skin=0)
        skins = [Skin("rig", [0, 1], np.stack([np.eye(4)] * 2), mesh_node=0)]
    moved = flat_quad().positions + forward[[0, 1, 2, 0, 2, 3]].astype(np.float32)
    normals = np.repeat(face_normals(moved.astype(np.float64), np.arange(6).reshape(2, 3)), 3, axis=0)
    built = replace(flat_quad(), positions=moved, normals=normals.astype(np.float32))
    models = {
        "deformed": Model("deformed.glb", skeleton, {}, [deformed], {0: [0]}, skins=skins),
        "built": Model("built.glb", skeleton, {}, [built], {0: [0]}),
        "rest normals": Model(
            "rest.glb", skeleton, {}, [replace(deformed, flat_normals=False)], {0: [0]}, skins=skins
        ),
    }
    images = {}
    for name, model in models.items():
        stage = Stage()
        stage.environment = replace(stage.environment, ground_pattern=None)  # framed alike: no ground
        stage.camera_position, stage.camera_target = np.array([0.3, 0.4, 2.5 * side]), np.zeros(3)
        stage.add_character(model, [clip], positions=np.zeros((1, 3)))
        for gpu in (False, True):
            images[name, gpu] = next(
                render_images(stage, np.array([0.0]), (96, 64), 0, ctx=ctx, gpu_animation=gpu)
            ).astype(int)
    assert ctx.error == "GL_NO_ERROR"
    for gpu in (False, True):
        np.testing.assert_array_equal(images["deformed", gpu], images["built", gpu])
        assert np.abs(images["rest normals", gpu] - images["built", gpu]).max() >= 4  # what it was
    assert (images["built", False] != images["built", False][0, 0]).sum() > 1000  # the quad is in view
