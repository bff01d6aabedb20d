"""Blended draws go farthest first (and a CPU batch's instances too), so the picture does not
depend on the order instances or meshes were added in."""

from __future__ import annotations

import numpy as np
import pytest

from player import Channel, Clip, MeshData, Model, Skeleton, Track
from player.apps.render import render_images
from player.rendering import renderer as renderer_module
from player.rendering.blending import back_to_front
from player.rendering.context import headless_context
from player.rendering.gpu_mesh import PreparedBatch
from player.rendering.stage import MeshBatch, Stage

EYE, TARGET = np.array([0.0, 0.6, 5.0]), np.array([0.0, 0.6, 0.0])


def placed(*z: float) -> np.ndarray:
    """Identity matrices moved to (0, 0, z) for each z."""
    matrices = np.tile(np.eye(4), (len(z), 1, 1))
    matrices[:, 2, 3] = z
    return matrices


def test_draws_and_their_instances_come_farthest_first() -> None:
    near_far = MeshBatch(
        0,
        placed(1.0, -3.0, 0.0),
        np.arange(12.0).reshape(3, 4),
        palette=np.arange(3.0)[:, None, None, None] * np.ones((3, 2, 4, 4)),
        morph_weights=np.array([[1.0], [2.0], [3.0]]),
    )
    far = MeshBatch(1, placed(-10.0), np.zeros((1, 4)))
    gpu = PreparedBatch(2, 5)
    gpu_middle = PreparedBatch(3, 5, center=(0.0, 0.0, -5.0))
    draws = [("a", near_far), ("b", far), ("c", gpu), ("d", gpu_middle)]
    ordered = back_to_front(draws, EYE, TARGET)
    assert [mesh for mesh, _ in ordered] == ["c", "b", "d", "a"]  # unplaced first, then by mean depth
    _, batch = ordered[3]
    np.testing.assert_array_equal(batch.matrices[:, 2, 3], [-3.0, 0.0, 1.0])
    np.testing.assert_array_equal(batch.tints[:, 0], [4.0, 8.0, 0.0])
    np.testing.assert_array_equal(batch.palette[:, 0, 0, 0], [1.0, 2.0, 0.0])
    np.testing.assert_array_equal(batch.morph_weights[:, 0], [2.0, 3.0, 1.0])
    assert ordered[0][1] is gpu


@pytest.fixture(scope="module")
def ctx():
    context = headless_context()
    yield context
    context.release()


def glass() -> MeshData:
    """A half-transparent, double-sided unit quad facing +z."""
    positions = np.array([[-0.5, 0, 0], [0.5, 0, 0], [0.5, 1, 0], [-0.5, 1, 0]], dtype=np.float32)
    normals = np.tile(np.array([0, 0, 1], dtype=np.float32), (4, 1))
    indices = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)
    return MeshData("glass", positions, normals, indices, base_color=(1.0, 1.0, 1.0, 0.5), alpha_mode="BLEND")


def glass_stage(
    panes: list[tuple[float, float]], tints: list[tuple[float, float, float, float]], eye: np.ndarray = EYE
) -> Stage:
    """Glass quads at (x, z) ``panes`` with ``tints`` (one character), seen from ``eye``."""
    still = Clip("still", [Track("pane", "translation", Channel([0.0, 1.0], [[0, 0, 0], [0, 0, 0]]))])
    model = Model("glass.glb", Skeleton(["pane"], [-1]), {}, [glass()], {0: [0]})
    stage = Stage(camera_position=eye, camera_target=TARGET)
    positions = np.array([[x, 0.0, z] for x, z in panes])
    stage.add_character(model, [still], positions=positions, tints=np.array(tints))
    return stage


def picture(
    ctx,
    panes: list[tuple[float, float]],
    tints: list[tuple[float, float, float, float]],
    gpu_animation: bool = False,
) -> np.ndarray:
    """Overlapping glass quads at (x, z) ``panes`` with ``tints``, seen from the front."""
    stage = glass_stage(panes, tints)
    return next(render_images(stage, np.array([0.0]), (80, 60), 0, ctx=ctx, gpu_animation=gpu_animation))


def test_a_blended_crowd_looks_the_same_whatever_the_instance_order(
    ctx, monkeypatch: pytest.MonkeyPatch
) -> None:
    red, blue = (1.0, 0.1, 0.1, 1.0), (0.1, 0.2, 1.0, 1.0)
    near, far = (0.0, 0.0), (0.3, -1.0)
    near_first = picture(ctx, [near, far], [red, blue])
    far_first = picture(ctx, [far, near], [blue, red])
    assert ctx.error == "GL_NO_ERROR"
    np.testing.assert_array_equal(near_first, far_first)
    overlap = near_first[25, 40].astype(int)
    assert overlap[0] > overlap[2]  # the near red pane over the far blue one
    # Drawn in the order given, the near pane first, the far one would blend over it; that it
    # shows at all says blended draws write no depth (a depth write would hide it).
    monkeypatch.setattr(renderer_module, "back_to_front", lambda draws, eye, target: draws)
    unsorted = picture(ctx, [near, far], [red, blue])
    assert np.abs(unsorted.astype(int) - near_first.astype(int)).max() > 20
    assert unsorted[25, 40, 2] > unsorted[25, 40, 0]  # blue over red


def test_the_gpu_path_draws_a_blended_crowd_farthest_first_too(ctx) -> None:
    """The GPU writes the instances' rows, so the CPU cannot reorder them after: the animator
    gives each instance its row farthest first (before, the near pane added first was drawn
    first and the far one blended over it: 44 levels off the CPU's picture)."""
    red, blue = (1.0, 0.1, 0.1, 1.0), (0.1, 0.2, 1.0, 1.0)
    near, far = (0.0, 0.0), (0.3, -1.0)
    cpu = picture(ctx, [near, far], [red, blue])
    for panes, tints in (([near, far], [red, blue]), ([far, near], [blue, red])):
        np.testing.assert_array_equal(picture(ctx, panes, tints, gpu_animation=True), cpu)
    assert ctx.error == "GL_NO_ERROR"


def test_gpu_rows_follow_the_camera_round(ctx) -> None:
    """Seen from behind, the other pane is the far one: its row comes first, with its tint."""
    from player.rendering.camera import Camera
    from player.rendering.gpu_animation import GpuStageAnimator
    from player.rendering.renderer import Renderer

    red, blue = (1.0, 0.1, 0.1, 1.0), (0.1, 0.2, 1.0, 1.0)
    stage = glass_stage([(0.0, 0.0), (0.3, -1.0)], [red, blue])
    renderer = Renderer(ctx, (32, 24), 0)
    animator = None
    try:
        animator = GpuStageAnimator(renderer, stage)
        mesh = renderer.gpu_mesh(stage, 0)
        behind = np.array([0.0, 0.6, -5.0])
        for eye, first_z, first_red in ((EYE, -1.0, False), (behind, 0.0, True), (EYE, -1.0, False)):
            animator.batches(0.0, Camera.looking(eye, TARGET))
            ctx.finish()
            rows = np.frombuffer(mesh.instances.read(), dtype=np.float32)[: 2 * 12].reshape(2, 3, 4)
            tints = np.frombuffer(mesh.tints.read(), dtype=np.float32)[:8].reshape(2, 4)
            assert rows[0, 2, 3] == first_z  # the first row drawn stands farthest
            assert (tints[0, 0] > tints[0, 2]) == first_red  # and keeps its own tint
    finally:
        if animator is not None:
            animator.release()
        renderer.release()


def test_a_failing_blended_draw_leaves_depth_writes_on(ctx, monkeypatch: pytest.MonkeyPatch) -> None:
    """moderngl keeps the depth mask on the framebuffer: left off, every later clear would
    keep the old depth. A blended draw that raises must turn it back on."""
    from player.rendering.camera import Camera
    from player.rendering.gpu_mesh import GpuMesh
    from player.rendering.renderer import Renderer

    still = Clip("still", [Track("pane", "translation", Channel([0.0, 1.0], [[0, 0, 0], [0, 0, 0]]))])
    stage = Stage()
    stage.add_character(
        Model("glass.glb", Skeleton(["pane"], [-1]), {}, [glass()], {0: [0]}),
        [still],
        positions=np.zeros((1, 3)),
    )
    renderer = Renderer(ctx, (32, 24), 0)
    try:

        def failing(*args, **kwargs) -> None:
            raise RuntimeError("draw failed")

        monkeypatch.setattr(GpuMesh, "draw", failing)
        with pytest.raises(RuntimeError, match="draw failed"):
            renderer.render(stage, stage.batches(0.0), Camera.looking(EYE, TARGET), None)
        assert renderer.target.depth_mask is True
    finally:
        renderer.release()
        ctx.detect_framebuffer(0).use()
