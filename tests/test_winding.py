"""Mirroring transforms flip the winding (glTF: the determinant of a node's global transform):
single-sided meshes under them must still show their outside, on the CPU and the GPU path."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from player import Channel, Clip, MeshData, Model, Skeleton, Track
from player.animation.skinning import Skin
from player.apps.render import render_images
from player.rendering.context import headless_context
from player.rendering.stage import Stage
from player.rendering.winding import FRONT, MIRRORED, VARIES, mesh_winding, node_signs, scale_sign

MIRROR_X = (-1.0, 1.0, 1.0)


def scale_clip(node: str, keys: list[tuple[float, float, float]]) -> Clip:
    """A clip that keys ``node``'s scale at 0, 1, 2, … s."""
    return Clip("scale", [Track(node, "scale", Channel(np.arange(len(keys), dtype=float), keys))])


def test_node_signs_follow_rest_scales_matrices_and_scale_keys() -> None:
    skeleton = Skeleton(
        ["root", "arm", "hand", "leg", "fixed"],
        [-1, 0, 1, 0, 0],
        scale=[(1, 1, 1), MIRROR_X, (1, -1, 1), (1, 1, 1), (1, 1, 1)],
        matrices={4: np.diag([1.0, 1.0, -1.0, 1.0])},
    )
    np.testing.assert_array_equal(node_signs(skeleton, []), [1, -1, 1, 1, -1])  # two mirrors cancel
    mirrored_root = scale_clip("root", [(-2, 1, 1), (-1, 3, 1)])  # every key mirrors x
    np.testing.assert_array_equal(node_signs(skeleton, [mirrored_root]), [-1, 1, -1, -1, 1])
    flipping = scale_clip("leg", [(1, 1, 1), (-1, 1, 1)])  # passes through zero on the way
    assert node_signs(skeleton, [flipping])[3] == VARIES
    both = [scale_clip("leg", [(2, 2, 2)]), scale_clip("leg", [(-2, 2, 2)])]  # clips that disagree
    assert node_signs(skeleton, both)[3] == VARIES
    assert node_signs(skeleton, [scale_clip("fixed", [(1, 1, 1)])])[4] == -1  # a matrix node's own
    assert node_signs(Skeleton(["flat"], [-1], scale=[(1, 0, 1)]), [])[0] == VARIES


def test_scale_curves_that_can_reach_zero_between_keys_or_far_out_vary() -> None:
    """The sign is that of every time the channel gives, not only of its keys."""

    def sign(keys, **options) -> int:
        return scale_sign(Channel(np.arange(len(keys), dtype=float), keys, **options).data)

    breathing = [(1.0, 1.0, 1.0), (1.012, 1.012, 1.012), (1.0, 1.0, 1.0)]  # the robot's torso
    assert sign(breathing, rule_in="smooth", rule_out="smooth", post="cycle") == FRONT
    assert sign([(-1.0, 2.0, 1.0), (-3.0, 1.0, 1.0)], rule_in="smooth", rule_out="smooth") == MIRRORED
    steep = {
        "rule_in": "fixed",
        "rule_out": "fixed",
        "tangent_in": [(-3, 0, 0)] * 2,
        "tangent_out": [(-3, 0, 0)] * 2,
    }
    assert sign([(0.2, 1, 1), (0.2, 1, 1)], **steep) == VARIES  # dips below 0 inside the span
    shrinking = [(1.0, 1.0, 1.0), (0.5, 1.0, 1.0)]
    assert sign(shrinking, post="linear") == VARIES  # reaches 0 at t = 2
    assert sign(shrinking, pre="linear") == FRONT  # grows going back
    assert sign(shrinking, post="cycle_offset") == VARIES
    assert sign(shrinking, pre="cycle_offset", post="cycle") == FRONT
    assert sign([(1.0, 1.0, 1.0)], post="linear") == FRONT  # one key: no slope


def test_clips_that_keep_a_nodes_rest_scale_count_too() -> None:
    """Instances playing a clip without the node's scale keep its rest sign: with another clip
    that un-mirrors it, the node's sign varies from instance to instance."""
    skeleton = Skeleton(["body"], [-1], scale=[MIRROR_X])
    moves = Clip("moves", [Track("body", "translation", Channel([0.0, 1.0], [[0, 0, 0], [1, 0, 0]]))])
    unmirrors = scale_clip("body", [(1, 1, 1)] * 2)
    assert node_signs(skeleton, [moves])[0] == MIRRORED
    assert node_signs(skeleton, [unmirrors])[0] == FRONT
    assert node_signs(skeleton, [unmirrors, moves])[0] == VARIES
    stage = Stage()
    one_clip = stage.add_character(
        Model("m.glb", skeleton, {}, [coloured_box()], {0: [0]}),
        [unmirrors, moves],
        positions=np.zeros((2, 3)),
    )
    assert one_clip.mesh_windings == {0: FRONT}  # clip_index all 0: nobody plays "moves"


def test_bone_boxes_follow_the_placement_sign() -> None:
    skeleton = Skeleton(["hips", "knee"], [-1, 0], translation=[(0, 0, 0), (0, 1, 0)])
    bvh = Model("walk.bvh", skeleton, {})
    for scale, winding in ((1.0, FRONT), (-1.0, MIRRORED)):
        stage = Stage()
        character = stage.add_character(bvh, [], positions=np.zeros((1, 3)), scale=scale)
        assert character.mesh_windings == {character.bone_mesh: winding}
        (batch,) = stage.batches(0.0)
        assert batch.winding == winding
        assert np.sign(np.linalg.det(batch.matrices[0, :3, :3])) == winding


def test_mesh_winding_of_plain_skinned_and_placed_draws() -> None:
    signs = np.array([1, -1, 1, VARIES])
    assert mesh_winding(signs, [0, 2], None, 1) == FRONT
    assert mesh_winding(signs, [1], None, 1) == MIRRORED
    assert mesh_winding(signs, [1], None, -1) == FRONT  # a mirrored instance scale cancels it
    assert mesh_winding(signs, [0, 1], None, 1) == VARIES  # one draw, both kinds
    assert mesh_winding(signs, [3], None, 1) == VARIES
    mirrored_bind = np.stack([np.eye(4), np.diag([-1.0, 1.0, 1.0, 1.0])])
    assert mesh_winding(signs, [0], Skin("s", [0, 1], mirrored_bind), 1) == FRONT  # -1 · -1
    assert mesh_winding(signs, [0], Skin("s", [0, 2], mirrored_bind), 1) == VARIES
    assert mesh_winding(signs, [1], Skin("s", [0, 2], np.stack([np.eye(4)] * 2)), 1) == FRONT


def coloured_box() -> MeshData:
    """A single-sided box, off the origin and longer in x, each face its own colour, CCW outside."""
    corners = np.array([[x, y, z] for x in (0.2, 1.4) for y in (0.0, 0.8) for z in (-0.3, 0.3)])
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    palette = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [0, 1, 1], [1, 0, 1]], dtype=float)
    positions, normals, colors, indices = [], [], [], []
    for face, quad in enumerate(quads):
        p = corners[list(quad)]
        normal = np.cross(p[1] - p[0], p[2] - p[0])
        normal /= np.linalg.norm(normal)
        if np.dot(normal, p.mean(axis=0) - corners.mean(axis=0)) < 0:  # outward, counter-clockwise
            p, normal = p[::-1], -normal
        base = len(positions)
        positions += list(p)
        normals += [normal] * 4
        colors += [[*palette[face], 1.0]] * 4
        indices += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return MeshData(
        "box",
        np.array(positions, dtype=np.float32),
        np.array(normals, dtype=np.float32),
        np.array(indices, dtype=np.uint32),
        colors=np.array(colors, dtype=np.float32),
        double_sided=False,
    )


def mirrored_in_data(mesh: MeshData) -> MeshData:
    """The mesh mirrored in x in its vertex data, triangles turned to stay counter-clockwise."""
    flip = np.array([-1.0, 1.0, 1.0], dtype=np.float32)
    return replace(
        mesh,
        positions=mesh.positions * flip,
        normals=mesh.normals * flip,
        indices=np.ascontiguousarray(mesh.indices[:, ::-1]),
    )


@pytest.fixture(scope="module")
def ctx():
    context = headless_context()
    yield context
    context.release()


def frame(ctx, model: Model, clip: Clip, gpu: bool) -> np.ndarray:
    """Two instances of ``model`` playing ``clip``, at t = 0, from a fixed camera."""
    stage = Stage(camera_position=np.array([2.5, 2.0, 3.5]), camera_target=np.array([0.0, 0.4, 0.0]))
    stage.add_character(model, [clip], positions=np.array([[0.0, 0, 0], [-1.5, 0, -1.5]]))
    return next(render_images(stage, np.array([0.0]), (120, 90), 0, ctx=ctx, gpu_animation=gpu))


@pytest.mark.parametrize("gpu", [False, True], ids=["cpu", "gpu"])
def test_a_mirrored_single_sided_mesh_shows_its_outside(
    ctx, gpu: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A node scaled by -1 in x draws the box exactly as the box mirrored in its vertex data:
    GL culls the other side (MIRRORED), or the fragment shader does where the sign may change
    (VARIES: an animated scale through zero, here at its mirrored key)."""
    box = coloured_box()
    mirrored = Model("mirrored.glb", Skeleton(["body"], [-1], scale=[MIRROR_X]), {}, [box], {0: [0]})
    plain = Model("plain.glb", Skeleton(["body"], [-1]), {}, [mirrored_in_data(box)], {0: [0]})
    expected = frame(ctx, plain, scale_clip("body", [(1, 1, 1)] * 2), gpu)
    for keys, winding in (([MIRROR_X] * 2, MIRRORED), ([MIRROR_X, (1, 1, 1)], VARIES)):
        clip = scale_clip("body", keys)
        assert Stage().add_character(mirrored, [clip], positions=np.zeros((1, 3))).mesh_windings == {
            0: winding
        }
        np.testing.assert_array_equal(frame(ctx, mirrored, clip, gpu), expected, err_msg=str(winding))
    assert ctx.error == "GL_NO_ERROR"
    # Culled as if unmirrored (as before), the box shows its inside: the comparison can tell.
    monkeypatch.setattr("player.rendering.stage.mesh_winding", lambda *args: FRONT)
    inside_out = frame(ctx, mirrored, scale_clip("body", [MIRROR_X] * 2), gpu)
    assert np.abs(inside_out.astype(int) - expected.astype(int)).mean() > 1.0
