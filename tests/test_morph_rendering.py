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
        gpu._morph_uniforms()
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
