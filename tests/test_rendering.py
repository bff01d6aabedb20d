"""Real rendering through EGL (llvmpipe here): projection, motion, instancing, sRGB, textures."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from player import Channel, Clip, MeshData, Model, Skeleton, Track
from player.apps.render import render_images
from player.errors import InvalidArgumentError, PlayerWarning
from player.maths.transforms import unit_vector
from player.rendering import gpu_mesh
from player.rendering.camera import Camera
from player.rendering.context import RenderError, headless_context
from player.rendering.renderer import Renderer
from player.rendering.scene_stage import stage_from_file
from player.rendering.stage import Environment, Light, MeshBatch, Stage, bone_matrices, bone_mesh
from player.rendering.winding import FRONT, MIRRORED, VARIES

SAMPLES = Path(__file__).resolve().parents[1].parent / "shared" / "samples"
SIZE = (160, 120)
BACKGROUND = (0.2, 0.4, 0.6)
PLAIN = Environment(
    background=BACKGROUND,
    lights=(
        Light("directional", np.array([0.8, 0.8, 0.8]), np.array([0.0, -1.0, 0.0])),
        Light("ambient", np.full(3, 0.2)),
    ),
    ground_pattern=None,
)


@pytest.fixture(scope="module")
def ctx():
    context = headless_context()
    yield context
    context.release()


@pytest.fixture(autouse=True)
def no_gl_errors(ctx):
    """Every test starts without a GL error and leaves none."""
    assert ctx.error == "GL_NO_ERROR"
    yield
    assert ctx.error == "GL_NO_ERROR"


def cube(color: tuple[float, float, float, float] = (1.0, 0.1, 0.1, 1.0)) -> MeshData:
    """A unit cube centred on the origin."""
    box = bone_mesh()
    positions = box.positions - np.array([0.0, 0.5, 0.0], dtype=np.float32)
    return MeshData("cube", positions, box.normals, box.indices, base_color=color)


def box_model(names: tuple[str, ...] = ("box",)) -> Model:
    skeleton = Skeleton(names, [-1] * len(names), translation=np.zeros((len(names), 3)))
    return Model("box.glb", skeleton, {}, [cube()], {i: [0] for i in range(len(names))})


def moving_clip(target: str = "box") -> Clip:
    channel = Channel([0.0, 1.0], [[-2.0, 0.0, 0.0], [2.0, 0.0, 0.0]], rule_in="linear", rule_out="linear")
    return Clip("move", [Track(target, "translation", channel)])


def camera() -> Camera:
    return Camera.looking(np.array([0.0, 2.0, 9.0]), np.zeros(3), 40.0)


def draw(ctx, stage: Stage, t: float, samples: int = 4, batches: list[MeshBatch] | None = None) -> np.ndarray:
    renderer = Renderer(ctx, SIZE, samples)
    try:
        renderer.render(stage, stage.batches(t) if batches is None else batches, camera(), None)
        assert ctx.error == "GL_NO_ERROR"
        return renderer.read()
    finally:
        renderer.release()


def project(point: np.ndarray) -> tuple[int, int]:
    """Pixel (column, row from the top) of a world point, from the camera's matrices."""
    clip = camera().view_projection(SIZE[0] / SIZE[1]) @ np.append(point, 1.0)
    ndc = clip[:3] / clip[3]
    return int((ndc[0] + 1) / 2 * SIZE[0]), int((1 - ndc[1]) / 2 * SIZE[1])


def background_bytes() -> np.ndarray:
    return np.round(np.array(BACKGROUND) * 255).astype(np.uint8)


def single_box_stage(clip: Clip | None = None) -> Stage:
    stage = Stage(environment=PLAIN)
    stage.add_character(box_model(), [clip] if clip else [], positions=np.zeros((1, 3)))
    return stage


def test_projected_centre_and_background(ctx) -> None:
    stage = single_box_stage(moving_clip())
    for t, x in ((0.25, -1.0), (0.75, 1.0)):
        image = draw(ctx, stage, t)
        column, row = project(np.array([x, 0.0, 0.0]))
        red, green, blue = image[row, column].astype(int)
        assert red > 200 and red > 2 * green and red > 2 * blue, (t, image[row, column])
        other_column, _ = project(np.array([-x, 0.0, 0.0]))  # where the box is not
        np.testing.assert_array_equal(image[row, other_column], background_bytes())
        np.testing.assert_array_equal(image[0, 0], background_bytes())


def test_frames_differ_only_where_the_character_moves(ctx) -> None:
    stage = Stage(environment=PLAIN)
    stage.add_character(box_model(("box", "still")), [moving_clip()], positions=np.zeros((1, 3)))
    stage.characters[0].skeleton = Skeleton(("box", "still"), [-1, -1], translation=[[0, 0, 0], [0, 2.2, 0]])
    stage.characters[0].groups[0].binding = type(stage.characters[0].groups[0].binding)(
        stage.characters[0].skeleton, stage.characters[0].groups[0].sampler.compiled
    )
    first, second = draw(ctx, stage, 0.0), draw(ctx, stage, 1.0)
    changed = np.any(first != second, axis=-1)
    assert changed.sum() > 100
    allowed = np.zeros_like(changed)
    for x in (-2.0, 2.0):  # the moving box's screen rectangle at both times, 2 pixels margin
        corners = [
            project(np.array([x + dx, dy, dz]))
            for dx in (-0.5, 0.5)
            for dy in (-0.5, 0.5)
            for dz in (-0.5, 0.5)
        ]
        columns, rows = zip(*corners, strict=True)
        allowed[max(min(rows) - 2, 0) : max(rows) + 3, max(min(columns) - 2, 0) : max(columns) + 3] = True
    assert not np.any(changed & ~allowed)
    column, row = project(np.array([0.0, 2.2, 0.0]))
    assert first[row, column, 0] > 120  # the still box is drawn, and the same in both frames
    np.testing.assert_array_equal(
        first[row - 3 : row + 4, column - 3 : column + 4], second[row - 3 : row + 4, column - 3 : column + 4]
    )


def test_instanced_drawing_equals_one_draw_call_per_instance(ctx, monkeypatch: pytest.MonkeyPatch) -> None:
    stage = Stage(environment=PLAIN)
    rng = np.random.default_rng(3)
    positions = np.column_stack([rng.uniform(-3, 3, 9), np.zeros(9), rng.uniform(-2, 1, 9)])
    tints = np.column_stack([rng.uniform(0.3, 1, (9, 3)), np.ones(9)])
    stage.add_character(
        box_model(), [moving_clip()], positions=positions, tints=tints, time_offsets=rng.uniform(0, 1, 9)
    )
    calls: list[int] = []
    original = gpu_mesh.GpuMesh.draw

    def counting(self, matrices, tints, palette=None, morph_weights=None):
        calls.append(len(matrices))
        return original(self, matrices, tints, palette, morph_weights)

    monkeypatch.setattr(gpu_mesh.GpuMesh, "draw", counting)
    batches = stage.batches(0.4)
    instanced = draw(ctx, stage, 0.4, batches=batches)
    assert calls == [9]  # one draw call for the nine instances
    calls.clear()
    singles = [
        MeshBatch(b.mesh, b.matrices[i : i + 1], b.tints[i : i + 1])
        for b in batches
        for i in range(len(b.matrices))
    ]
    separate = draw(ctx, stage, 0.4, batches=singles)
    assert calls == [1] * 9
    np.testing.assert_array_equal(instanced, separate)
    assert len({tuple(p) for p in instanced.reshape(-1, 3)}) > 20  # many shades: the tints are applied


def test_output_is_srgb_encoded(ctx) -> None:
    ambient_only = Environment(
        background=(0, 0, 0), lights=(Light("ambient", np.full(3, 0.2)),), ground_pattern=None
    )
    white = Model("w.glb", Skeleton(("box",), [-1]), {}, [cube((1.0, 1.0, 1.0, 1.0))], {0: [0]})
    stage = Stage(environment=ambient_only)
    stage.add_character(white, [], positions=np.zeros((1, 3)))
    image = draw(ctx, stage, 0.0, samples=0)
    column, row = project(np.zeros(3))
    expected = 255 * (1.055 * 0.2 ** (1 / 2.4) - 0.055)  # linear 0.2 -> sRGB 124.2, not 51 (0.2 * 255)
    assert abs(int(image[row, column, 0]) - expected) <= 1.0


def test_msaa_on_and_off(ctx) -> None:
    stage = single_box_stage(moving_clip())
    plain, smooth = draw(ctx, stage, 0.3, samples=0), draw(ctx, stage, 0.3, samples=4)
    assert np.mean(np.abs(plain.astype(int) - smooth.astype(int))) < 2.0

    def blended(image: np.ndarray) -> int:
        red = image[..., 0].astype(int)
        return int(np.sum((red > background_bytes()[0] + 10) & (red < 120)))

    assert blended(smooth) > blended(plain)  # edge pixels mixing box and background


def test_rendering_is_deterministic_and_textures_show(ctx) -> None:
    duck = stage_from_file(SAMPLES / "gltf" / "Duck" / "glTF-Binary" / "Duck.glb")
    first = next(render_images(duck, np.array([0.0]), SIZE, ctx=ctx))
    second = next(render_images(duck, np.array([0.0]), SIZE, ctx=ctx))
    np.testing.assert_array_equal(first, second)
    center = (
        first[SIZE[1] // 3 : 2 * SIZE[1] // 3, SIZE[0] // 3 : 2 * SIZE[0] // 3].reshape(-1, 3).astype(int)
    )
    yellow = (center[:, 0] > 150) & (center[:, 1] > 120) & (center[:, 2] < 90)
    assert yellow.mean() > 0.2  # the duck's yellow texture, not its white base colour


def _material_stage(**material: object) -> Stage:
    """One cube with the given material fields, in front of the camera."""
    import dataclasses

    mesh = dataclasses.replace(cube((1.0, 0.1, 0.1, 0.4)), **material)
    stage = Stage(environment=PLAIN)
    stage.add_character(
        Model("m.glb", Skeleton(("box",), [-1]), {}, [mesh], {0: [0]}), [], positions=np.zeros((1, 3))
    )
    return stage


def test_alpha_modes(ctx) -> None:
    column, row = project(np.zeros(3))
    opaque = draw(ctx, _material_stage(alpha_mode="OPAQUE"), 0.0)[row, column].astype(int)
    masked = draw(ctx, _material_stage(alpha_mode="MASK", alpha_cutoff=0.5), 0.0)[row, column]
    kept = draw(ctx, _material_stage(alpha_mode="MASK", alpha_cutoff=0.3), 0.0)[row, column].astype(int)
    blended = draw(ctx, _material_stage(alpha_mode="BLEND"), 0.0)[row, column].astype(int)
    np.testing.assert_array_equal(masked, background_bytes())  # alpha 0.4 < cutoff 0.5: discarded
    np.testing.assert_array_equal(kept, opaque)  # above the cutoff: drawn as opaque
    expected = 0.4 * opaque + 0.6 * background_bytes()  # blended over the background (sRGB values)
    assert np.all(np.abs(blended - expected) <= 2), (blended, expected)


def test_single_sided_materials_cull_back_faces(ctx) -> None:
    inside = Camera.looking(np.array([0.0, 0.0, 0.2]), np.array([0.0, 0.0, -1.0]), 60.0)  # inside the cube

    def centre(double_sided: bool) -> np.ndarray:
        renderer = Renderer(ctx, SIZE, 0)
        try:
            stage = _material_stage(double_sided=double_sided)
            renderer.render(stage, stage.batches(0.0), inside, None)
            return renderer.read()[SIZE[1] // 2, SIZE[0] // 2]
        finally:
            renderer.release()

    np.testing.assert_array_equal(centre(False), background_bytes())  # only back faces face us: culled
    assert centre(True)[0] > 100  # double-sided: the inner side of the far wall shows


CLAMP_TO_EDGE, MIRRORED_REPEAT, REPEAT, NEAREST, LINEAR = 33071, 33648, 10497, 9728, 9729


def striped_quad(wrap_s: int, filter_min: int = LINEAR) -> MeshData:
    """A quad from x = -2 to 2 facing the camera, u running 0 → 2 across it, with a texture whose
    columns are red, red, red, green: each wrap mode shows its own colour at each u."""
    positions = np.array([[-2, -1, 0], [2, -1, 0], [2, 1, 0], [-2, 1, 0]], dtype=np.float32)
    texture = np.zeros((4, 4, 4), dtype=np.uint8)
    texture[..., 3] = 255
    texture[:, :3, 0] = 255
    texture[:, 3, 1] = 255
    return MeshData(
        "quad",
        positions,
        np.tile(np.array([0, 0, 1], dtype=np.float32), (4, 1)),
        np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32),
        uvs=np.array([[0, 0.5], [2, 0.5], [2, 0.5], [0, 0.5]], dtype=np.float32),
        texture=texture,
        double_sided=True,
        texture_wrap=(wrap_s, REPEAT),
        texture_filter=(LINEAR, filter_min),
    )


@pytest.mark.parametrize("filter_min", [LINEAR, 9987])  # LINEAR_MIPMAP_LINEAR too
def test_texture_wrap_modes(ctx, filter_min: int) -> None:
    """Clamped coordinates keep the edge texels and never filter across to the opposite edge;
    mirrored ones fold back; repeated ones start again."""

    def colours(wrap_s: int) -> dict[float, np.ndarray]:
        stage = Stage(environment=PLAIN)
        model = Model("q.glb", Skeleton(("quad",), [-1]), {}, [striped_quad(wrap_s, filter_min)], {0: [0]})
        stage.add_character(model, [], positions=np.zeros((1, 3)))
        image = draw(ctx, stage, 0.0, samples=0)
        picked = {}
        for u in (0.03, 0.5, 1.1, 1.5, 1.875, 1.97):
            column, row = project(np.array([2.0 * u - 2.0, 0.0, 0.0]))
            picked[u] = image[row, column].astype(int)
        return picked

    # Texels are filtered in linear light: a pixel a little off a texel centre shows a trace of
    # its neighbour (a few percent is 16 in the sRGB picture), a seam a mix of both.
    def red(rgb: np.ndarray) -> bool:
        return rgb[0] > 100 and rgb[1] < 30

    def green(rgb: np.ndarray) -> bool:
        return rgb[1] > 100 and rgb[0] < 30

    clamped, mirrored, repeated = (colours(mode) for mode in (CLAMP_TO_EDGE, MIRRORED_REPEAT, REPEAT))
    assert red(clamped[0.03]) and red(clamped[0.5]), clamped  # no green from the far edge at u = 0
    assert all(green(clamped[u]) for u in (1.1, 1.5, 1.875, 1.97)), clamped  # past 1: the edge column
    assert red(mirrored[0.03]) and green(mirrored[1.1]) and red(mirrored[1.5]) and red(mirrored[1.97]), (
        mirrored
    )
    assert red(repeated[0.5]) and red(repeated[1.5]) and green(repeated[1.875]), repeated
    for u in (0.03, 1.97):  # filtered across the seam: red and green mixed
        assert not red(repeated[u]) and not green(repeated[u]), repeated


def test_textures_over_the_gl_size_limit_are_scaled_down(ctx, monkeypatch: pytest.MonkeyPatch) -> None:
    """GL refuses a texture with a side over GL_MAX_TEXTURE_SIZE (the mesh then drew black): it is
    box-filtered down to fit, with a warning. Here the limit is made 2 for a 4x4 texture."""
    stage = Stage(environment=PLAIN)
    model = Model("q.glb", Skeleton(("quad",), [-1]), {}, [striped_quad(REPEAT)], {0: [0]})
    stage.add_character(model, [], positions=np.zeros((1, 3)))
    monkeypatch.setattr(gpu_mesh, "texture_size_limit", lambda _ctx: 2)
    with pytest.warns(
        PlayerWarning, match=r"texture of mesh 'quad' is 4x4, more than this GL's 2-texel limit"
    ):
        image = draw(ctx, stage, 0.0, samples=0)
    column, row = project(np.array([-1.5, 0.0, 0.0]))  # u = 0.25: the first texel (two red columns)
    assert image[row, column][0] > 100 and image[row, column][1] < 10, image[row, column]
    with pytest.warns(PlayerWarning, match="is 10x3, .* drawn scaled to 5x2"):
        scaled = gpu_mesh.fit_texture(np.zeros((3, 10, 4), dtype=np.uint8), 5, "m")
    assert scaled.shape == (2, 5, 4) and scaled.dtype == np.uint8  # aspect kept, within the limit


def glowing_quad(wrap_s: int, uvs: bool = False) -> MeshData:
    """``striped_quad``'s texture as the emissive texture (NEAREST) of a black quad (wrap ``wrap_s``), read
    at its UVs, or with ``uvs`` at emissive UVs of its own (the same values: the base colour
    texture then reads u = 0.5 alone)."""
    quad = striped_quad(wrap_s)
    return replace(
        quad,
        texture=None,
        base_color=(0.0, 0.0, 0.0, 1.0),
        uvs=np.full_like(quad.uvs, 0.5) if uvs else quad.uvs,
        emissive=(1.0, 1.0, 1.0),
        emissive_texture=quad.texture,
        emissive_uvs=quad.uvs if uvs else None,
        emissive_wrap=(wrap_s, REPEAT),
        emissive_filter=(NEAREST, NEAREST),
    )


@pytest.mark.parametrize("own_uvs", [False, True], ids=["shared-uvs", "own-uvs"])
def test_the_emissive_texture_takes_its_own_wrap_modes_unlit(ctx, own_uvs: bool) -> None:
    """An emissive texture alone on a black quad, with no light at all, shows its texels as the
    base colour one does under light: clamped, mirrored and repeated each as glTF says (its own
    sampler, ``emissive_wrap``), read at the shared ``uvs`` or at ``emissive_uvs``."""
    dark = Environment(background=(0.0, 0.0, 0.0), lights=(), ground_pattern=None)

    def colours(wrap_s: int) -> list[list[int]]:
        stage = Stage(environment=dark)
        model = Model("q.glb", Skeleton(("quad",), [-1]), {}, [glowing_quad(wrap_s, own_uvs)], {0: [0]})
        stage.add_character(model, [], positions=np.zeros((1, 3)))
        image = draw(ctx, stage, 0.0, samples=0)
        return {
            u: image[project(np.array([2.0 * u - 2.0, 0.0, 0.0]))[::-1]].astype(int) for u in (0.5, 1.1, 1.5)
        }

    red, green = [255, 0, 0], [0, 255, 0]
    clamped, mirrored, repeated = (colours(mode) for mode in (CLAMP_TO_EDGE, MIRRORED_REPEAT, REPEAT))
    assert [clamped[u].tolist() for u in (0.5, 1.1, 1.5)] == [red, green, green], clamped
    assert [mirrored[u].tolist() for u in (0.5, 1.1, 1.5)] == [red, green, red], mirrored
    assert [repeated[u].tolist() for u in (0.5, 1.1, 1.5)] == [red, red, red], repeated


def test_each_kind_of_emission_has_a_program_of_its_own(ctx) -> None:
    """An emissive texture is sampled, and UVs of its own interpolated, only by the program
    variants made for them (llvmpipe would run a texture fetch behind a false uniform branch for
    every mesh): the renderer picks each mesh's, and a GpuMesh given another refuses the mesh,
    naming the field, instead of drawing its emission wrong or not at all."""
    renderer = Renderer(ctx, SIZE, 0)
    meshes = {
        gpu_mesh.EMISSION_FACTOR: replace(striped_quad(REPEAT), emissive=(1.0, 0.0, 0.0)),
        gpu_mesh.EMISSION_TEXTURE: glowing_quad(REPEAT),
        gpu_mesh.EMISSION_OWN_UVS: glowing_quad(REPEAT, uvs=True),
    }
    try:
        programs = {variant: renderer.program_for(False, variant) for variant in meshes}
        assert programs[gpu_mesh.EMISSION_FACTOR] is renderer.mesh_program
        assert len({id(program) for program in programs.values()}) == 3
        assert (
            "u_emissive_texture" not in renderer.mesh_program
            and "in_emissive_uv" not in renderer.mesh_program
        )
        assert "in_emissive_uv" not in programs[gpu_mesh.EMISSION_TEXTURE]
        assert "in_emissive_uv" in programs[gpu_mesh.EMISSION_OWN_UVS]
        for variant, mesh in meshes.items():
            assert gpu_mesh.emission(mesh) == variant
            gpu_mesh.GpuMesh(ctx, programs[variant], mesh).release()
            for other, program in programs.items():
                if other != variant:
                    with pytest.raises(InvalidArgumentError, match="needs the mesh program with") as raised:
                        gpu_mesh.GpuMesh(ctx, program, mesh)
                    expected = "emissive_uvs" if variant == gpu_mesh.EMISSION_OWN_UVS else "emissive_texture"
                    assert raised.value.field == expected
    finally:
        renderer.release()


def test_emissive_textures_over_the_gl_size_limit_are_scaled_down(
    ctx, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The emissive texture is made as the base colour one is: past the GL's size limit it is
    scaled down with a warning naming it, not left for GL to refuse."""
    stage = Stage(environment=Environment(background=(0.0, 0.0, 0.0), lights=(), ground_pattern=None))
    stage.add_character(
        Model("q.glb", Skeleton(("quad",), [-1]), {}, [glowing_quad(REPEAT)], {0: [0]}),
        [],
        positions=np.zeros((1, 3)),
    )
    monkeypatch.setattr(gpu_mesh, "texture_size_limit", lambda _ctx: 2)
    with pytest.warns(PlayerWarning, match=r"the emissive texture of mesh 'quad' is 4x4, .* scaled to 2x2"):
        image = draw(ctx, stage, 0.0, samples=0)
    column, row = project(np.array([-1.5, 0.0, 0.0]))  # u = 0.25: the first texel (two red columns)
    assert image[row, column].tolist() == [255, 0, 0], image[row, column]


def test_a_gl_error_fails_the_frame_instead_of_passing_it_off(ctx) -> None:
    """GL flags errors rather than stopping: a frame drawn with one pending could be wrong, so
    the renderer checks once per frame and raises ``RenderError`` naming it."""
    limit = gpu_mesh.texture_size_limit(ctx)
    oversized = ctx.texture((limit + 1, 1), 4)  # GL refuses it: GL_INVALID_VALUE, no exception
    try:
        with pytest.raises(RenderError, match="OpenGL reported GL_INVALID_VALUE while drawing the frame"):
            draw(ctx, single_box_stage(), 0.0)
    finally:
        oversized.release()
    assert ctx.error == "GL_NO_ERROR"  # the check read (and so cleared) it
    draw(ctx, single_box_stage(), 0.0)  # and the next frame draws


@pytest.mark.parametrize("scale", [1e-200, 1e-320, 1e300])
def test_light_directions_of_any_length_light_alike(ctx, scale: float) -> None:
    """Any non-zero length: norms that under- or overflow float64 gave NaN and a black frame."""
    np.testing.assert_array_equal(unit_vector([scale, -scale, 0.0]), unit_vector([1.0, -1.0, 0.0]))

    def lit(direction: list[float]) -> np.ndarray:
        lights = (
            Light("directional", np.full(3, 0.8), np.array(direction)),
            Light("ambient", np.full(3, 0.2)),
        )
        stage = Stage(environment=Environment(background=BACKGROUND, lights=lights, ground_pattern=None))
        stage.add_character(box_model(), [], positions=np.zeros((1, 3)))
        return draw(ctx, stage, 0.0)

    np.testing.assert_array_equal(lit([scale, -scale, 0.0]), lit([1.0, -1.0, 0.0]))


def test_every_directional_light_adds_its_light(ctx) -> None:
    """A light from above and a slanted one: they light the cube differently, and together more."""
    white = Model("w.glb", Skeleton(("box",), [-1]), {}, [cube((1.0, 1.0, 1.0, 1.0))], {0: [0]})

    def lit(*directions: tuple[float, float, float]) -> np.ndarray:
        lights = tuple(Light("directional", np.full(3, 0.5), np.array(d)) for d in directions)
        stage = Stage(environment=Environment(background=(0, 0, 0), lights=lights, ground_pattern=None))
        stage.add_character(white, [], positions=np.zeros((1, 3)))
        return draw(ctx, stage, 0.0, samples=0).astype(int)

    down, slanted = (0.0, -1.0, 0.0), (0.0, -1.0, -1.0)  # onto the top; onto the top and the front
    left, right, both = lit(down), lit(slanted), lit(down, slanted)
    assert not np.array_equal(left, right)
    assert np.all(both >= np.maximum(left, right) - 1)  # the second light adds, it does not replace
    assert (both > np.maximum(left, right) + 8).sum() > 20
    five = tuple(Light("directional", np.ones(3), np.array([0.0, -1.0, 0.0])) for _ in range(5))
    stage = Stage(environment=Environment(lights=five))
    stage.add_character(white, [], positions=np.zeros((1, 3)))
    with pytest.raises(InvalidArgumentError, match="at most 4 directional"):
        draw(ctx, stage, 0.0)


def test_a_scenes_clipping_distances_are_used(tmp_path: Path) -> None:
    from player.apps.render import frame_view
    from player.loaders.scene_file import MAX_DIRECTIONAL_LIGHTS
    from player.rendering.renderer import MAX_DIRECTIONAL_LIGHTS as DRAWN

    assert MAX_DIRECTIONAL_LIGHTS == DRAWN
    assert (
        f"const int MAX_LIGHTS = {DRAWN};"
        in (Path(__file__).parents[1] / "shaders" / "lighting.glsl").read_text()
    )
    scene = tmp_path / "clip.scene.toml"
    base = (
        'format = "player.scene"\nversion = 1\n'
        "[camera]\nposition = [0.0, 1.5, 6.0]\ntarget = [0.0, 1.0, 0.0]\n"
        "{extra}\n[[characters]]\n"
        f'model = "{Path(__file__).parents[1] / "assets" / "models" / "robot.glb"}"\n'
        f'clips = ["{Path(__file__).parents[1] / "assets" / "clips" / "robot_wave.clip.json"}"]\n'
    )
    images = {}
    for name, extra in (("auto", ""), ("near", "near = 0.01\nfar = 100.0"), ("cut", "near = 5.5\nfar = 7.0")):
        scene.write_text(base.format(extra=extra))
        stage = stage_from_file(scene)
        camera, _ = frame_view(stage, np.array([0.5]), 1.0)
        if name != "auto":
            expected = [float(v.split("=")[1]) for v in extra.splitlines()]
            assert [camera.near, camera.far] == expected
        images[name] = next(render_images(stage, np.array([0.5]), (48, 48), 0)).astype(int)
    assert np.abs(images["auto"] - images["near"]).max() <= 2  # the robot is within both ranges
    assert np.abs(images["auto"] - images["cut"]).max() > 40  # a 1.5-unit slab cuts the robot and the ground


def test_textures_are_filtered_in_linear_light(ctx) -> None:
    """A black and white checker of one-texel squares seen from afar (minified through the
    mipmaps) averages the light: 0.5 linear, 188 in the sRGB picture. Decoded after filtering,
    as before, it was 128 (the average of the sRGB codes)."""
    checker = np.zeros((256, 256, 4), dtype=np.uint8)
    checker[..., 3] = 255
    checker[(np.add.outer(np.arange(256), np.arange(256)) % 2) == 0, :3] = 255
    quad = replace(
        striped_quad(REPEAT, 9987),
        texture=checker,
        uvs=np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=np.float32),
    )
    ambient_white = Environment(
        background=(0, 0, 0), lights=(Light("ambient", np.ones(3)),), ground_pattern=None
    )
    stage = Stage(environment=ambient_white)
    stage.add_character(
        Model("q.glb", Skeleton(("quad",), [-1]), {}, [quad], {0: [0]}), [], positions=np.zeros((1, 3))
    )
    image = draw(ctx, stage, 0.0, samples=0)
    column, row = project(np.zeros(3))
    assert abs(int(image[row, column, 0]) - 188) <= 3, image[row, column]


def test_mirrored_repeat_is_minified_like_repeat_at_its_folds(ctx) -> None:
    """A texture of 16-texel black and white stripes mirrored 20 times across the quad: seen from
    afar it averages the light, 188 in the sRGB picture, everywhere. Sampled with the derivatives
    of the folded coordinates, which nearly stand still where they turn back, the folds picked
    the finest mipmap and drew white lines two pixels wide (255) through the grey."""
    stripes = np.zeros((256, 256, 4), dtype=np.uint8)
    stripes[..., 3] = 255
    stripes[:, (np.arange(256) // 16) % 2 == 0, :3] = 255
    ambient_white = Environment(
        background=(0, 0, 0), lights=(Light("ambient", np.ones(3)),), ground_pattern=None
    )
    rows = {}
    for wrap in (REPEAT, MIRRORED_REPEAT):
        quad = replace(
            striped_quad(wrap, 9987),
            positions=np.array([[-4, -1, 0], [4, -1, 0], [4, 1, 0], [-4, 1, 0]], dtype=np.float32),
            texture=stripes,
            uvs=np.array([[0, 0], [40, 0], [40, 1], [0, 1]], dtype=np.float32),
        )
        stage = Stage(environment=ambient_white)
        stage.add_character(
            Model("q.glb", Skeleton(("quad",), [-1]), {}, [quad], {0: [0]}), [], positions=np.zeros((1, 3))
        )
        (left, row), (right, _) = project(np.array([-3.5, 0.0, 0.0])), project(np.array([3.5, 0.0, 0.0]))
        rows[wrap] = draw(ctx, stage, 0.0, samples=0)[row, left:right, 0].astype(int)
    for wrap, row in rows.items():
        assert np.all(np.abs(row - 188) <= 3), f"{wrap}: {row.tolist()}"


@pytest.mark.parametrize("depth_scale", [0.0, 1e-20])
@pytest.mark.parametrize("skinned", [False, True])
def test_a_flat_mesh_flattened_along_its_normal_stays_lit(ctx, skinned: bool, depth_scale: float) -> None:
    """A quad facing the camera under a matrix that scales its normal's axis to 0 (or to 1e-20,
    whose inverse float32 cannot hold) is the same quad, lit as under the identity. The normals
    went through the inverse of that singular matrix: not finite, they left only the ambient
    light (89 of 217)."""
    lights = (
        Light("directional", np.full(3, 0.5), np.array([0.0, 0.0, -1.0])),
        Light("ambient", np.full(3, 0.1)),
    )
    stage = Stage(environment=Environment(background=(0, 0, 0), lights=lights, ground_pattern=None))
    quad = replace(striped_quad(REPEAT), texture=None, uvs=None, base_color=(1.0, 1.0, 1.0, 1.0))
    if skinned:
        influences = np.tile(np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32), (4, 1))
        quad = replace(quad, joints=np.zeros((4, 4), dtype=np.uint16), weights=influences, skin=0)
    stage.meshes.append(quad)
    flattened = np.diag([1.0, 1.0, depth_scale, 1.0])

    def lit(matrix: np.ndarray) -> np.ndarray:
        if skinned:  # the joint flattens it, under an identity placement
            palette = np.stack([matrix, np.eye(4)])[None]
            batch = MeshBatch(0, np.eye(4)[None], np.ones((1, 4)), palette=palette)
        else:
            batch = MeshBatch(0, matrix[None], np.ones((1, 4)))
        column, row = project(np.zeros(3))
        return draw(ctx, stage, 0.0, samples=0, batches=[batch])[row, column].astype(int)

    halfway = unit_vector(np.array([0.0, 0.0, 1.0]) + unit_vector(camera().position))  # Blinn-Phong
    linear = 0.1 + 0.5 + 0.5 * 0.25 * halfway[2] ** 48  # ambient, diffuse, highlight (white)
    expected = 255 * (1.055 * linear ** (1 / 2.4) - 0.055)
    assert np.all(np.abs(lit(np.eye(4)) - expected) <= 2)
    np.testing.assert_array_equal(lit(flattened), lit(np.eye(4)))


@pytest.mark.parametrize(
    ("field", "value", "says"),
    [
        ("colors", np.ones((4, 3), dtype=np.float32), r"colors must be \(V, 4\) RGBA .* shape \(4, 3\)"),
        ("colors", np.ones((3, 4), dtype=np.float32), r"colors .* for its 4 vertices, got shape \(3, 4\)"),
        ("uvs", np.zeros((4, 3), dtype=np.float32), r"uvs must be \(V, 2\)"),
        ("normals", np.zeros((2, 3), dtype=np.float32), r"normals must be \(V, 3\) for its 4 vertices"),
        ("indices", np.array([[0, 1, 2], [0, 2, 4]], dtype=np.uint32), r"indices must be .* 0\.\.3"),
        ("texture", np.full((2, 2, 3), 255, dtype=np.uint8), r"texture must be \(H, W, 4\) uint8"),
        ("texture", np.ones((2, 2, 4), dtype=np.float32), r"texture .* uint8 RGBA, got float32"),
        (
            "emissive_texture",
            np.full((2, 2, 3), 255, dtype=np.uint8),
            r"emissive_texture must be \(H, W, 4\)",
        ),
        ("emissive_uvs", np.zeros((3, 2), dtype=np.float32), r"emissive_uvs must be \(V, 2\) for its 4"),
        ("emissive", (-0.5, 0.0, 0.0), r"emissive must be 3 numbers >= 0 .* got \(-0\.5, 0\.0, 0\.0\)"),
        ("emissive", (float("nan"), 0.0, 0.0), r"emissive must be 3 numbers >= 0"),
        ("emissive", (1.0, 1.0), r"emissive must be 3 numbers"),
        ("emissive", (1e39, 0.0, 0.0), r"emissive .* that float32 holds"),
    ],
)
def test_mesh_data_the_buffers_cannot_take_is_refused(ctx, field: str, value: np.ndarray, says: str) -> None:
    """A MeshData built through the API with RGB colours drew black, an index past the vertices
    made GL read beyond the buffer, an RGB texture failed inside moderngl and a float one drew
    black: each is refused naming the mesh and the field, before any GL object is made."""
    stage = Stage(environment=PLAIN)
    stage.meshes.append(replace(striped_quad(REPEAT), **{field: value}))
    batch = MeshBatch(0, np.eye(4)[None], np.ones((1, 4)))
    with pytest.raises(InvalidArgumentError, match=f"mesh 'quad': {says}") as raised:
        draw(ctx, stage, 0.0, samples=0, batches=[batch])
    assert raised.value.field == field


def test_textures_scaled_down_to_the_gl_limit_are_averaged_in_linear_light() -> None:
    """An opaque black and white checker of one-texel squares halved to fit the limit: each
    texel the average of the light, 0.5, which is 188 in sRGB (as GL's mipmaps of it average);
    averaged as sRGB codes it was 128. Alpha is linear: a 0/255 checker of it averages to 128."""
    squares = (np.add.outer(np.arange(4), np.arange(4)) % 2) == 0
    checker = np.full((4, 4, 4), 255, dtype=np.uint8)
    checker[squares, :3] = 0
    transparent = np.full((4, 4, 4), 255, dtype=np.uint8)
    transparent[squares, 3] = 0
    with pytest.warns(PlayerWarning, match="drawn scaled to 2x2"):
        scaled, faded = (gpu_mesh.fit_texture(image, 2, "m") for image in (checker, transparent))
    half = round(255 * (1.055 * 0.5 ** (1 / 2.4) - 0.055))  # 188
    np.testing.assert_array_equal(scaled, np.tile([half, half, half, 255], (2, 2, 1)))
    np.testing.assert_array_equal(faded, np.tile([255, 255, 255, 128], (2, 2, 1)))


@pytest.mark.parametrize(
    ("mirror", "winding"), [(1.0, FRONT), (-1.0, MIRRORED), (-1.0, VARIES), (1.0, VARIES)]
)
def test_double_sided_blended_meshes_draw_their_back_faces_first(ctx, mirror: float, winding: int) -> None:
    """A closed double-sided BLEND surface: the faces turned away lie behind those turned to the
    camera, so they blend first (back faces, then front faces). Here a red quad faces the camera
    in front of a green one turned away, listed after it: drawn in index order the far green
    blended over the near red, (64, 128, 0) instead of (128, 64, 0). Mirrored by x = -x (the
    same quads, each turning the other way on screen), culled in GL or in the shader: the same."""
    near = [[-1, -1, 0.5], [1, -1, 0.5], [1, 1, 0.5], [-1, 1, 0.5]]  # counter-clockwise from +z
    far = [[-1, -1, -0.5], [-1, 1, -0.5], [1, 1, -0.5], [1, -1, -0.5]]  # counter-clockwise from -z
    positions = np.array([*near, *far], dtype=np.float32)
    normals = np.repeat(np.array([[0, 0, 1], [0, 0, -1]], dtype=np.float32), 4, axis=0)
    colors = np.repeat(np.array([[1, 0, 0, 1], [0, 1, 0, 1]], dtype=np.float32), 4, axis=0)
    indices = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]], dtype=np.uint32)
    quads = MeshData(
        "quads", positions, normals, indices, colors=colors, base_color=(1.0, 1.0, 1.0, 0.5),
        alpha_mode="BLEND", double_sided=True,
    )  # fmt: skip
    ambient_white = Environment(
        background=(0, 0, 0), lights=(Light("ambient", np.ones(3)),), ground_pattern=None
    )
    stage = Stage(environment=ambient_white)
    stage.meshes.append(quads)
    batch = MeshBatch(0, np.diag([mirror, 1.0, 1.0, 1.0])[None], np.ones((1, 4)), winding=winding)
    column, row = project(np.zeros(3))
    pixel = draw(ctx, stage, 0.0, samples=0, batches=[batch])[row, column].astype(int)
    far_then_near = 0.5 * np.array([255, 0, 0]) + 0.5 * (0.5 * np.array([0, 255, 0]))  # sRGB blending
    assert np.all(np.abs(pixel - far_then_near) <= 1), pixel


def test_a_ply_colour_byte_draws_as_that_byte_in_white_light(ctx, tmp_path: Path) -> None:
    """A PLY triangle of colour bytes (128, 64, 200) under white ambient light draws as those
    bytes, as Blender and MeshLab show it: read as linear light, 128 had come out as 188."""
    from player.loaders.mesh import load_mesh

    path = tmp_path / "grey.ply"
    path.write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\n"
        "property float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "-2 -2 0 128 64 200\n2 -2 0 128 64 200\n0 2 0 128 64 200\n3 0 1 2\n"
    )
    (triangle,) = load_mesh(path)
    ambient_white = Environment(
        background=(0, 0, 0), lights=(Light("ambient", np.ones(3)),), ground_pattern=None
    )
    stage = Stage(environment=ambient_white)
    stage.add_character(
        Model("grey.ply", Skeleton(("mesh",), [-1]), {}, [replace(triangle, double_sided=True)], {0: [0]}),
        [],
        positions=np.zeros((1, 3)),
    )
    column, row = project(np.zeros(3))
    assert np.abs(draw(ctx, stage, 0.0, samples=0)[row, column, :3].astype(int) - [128, 64, 200]).max() <= 1


def test_a_bone_of_no_length_draws_nothing() -> None:
    """A child animated exactly onto its parent leaves a bone of no length: it had been drawn as
    a flat square of the bone's width at the joint; it collapses to a point (no area to draw),
    while its neighbour keeps its box."""
    world = np.tile(np.eye(4), (1, 3, 1, 1))
    children = np.array([[[0.0, 0.0, 0.0], [0.0, 0.0, 2.0]]])
    boxes = bone_matrices(world, children, np.array([0, 0]), 0.1)
    np.testing.assert_array_equal(boxes[0, 0, :3, :3], np.zeros((3, 3)))
    # the other box: its +Y axis turned onto +Z and stretched to 2, 0.1 wide across
    corners = boxes[0, 1] @ np.array([[0.5, 1.0, 0.5, 1.0], [-0.5, 0.0, -0.5, 1.0]]).T
    np.testing.assert_allclose(corners[:3].T, [[0.05, -0.05, 2.0], [-0.05, 0.05, 0.0]], atol=1e-12)


def test_bones_are_sized_by_their_own_tree() -> None:
    """A second root far away (a prop, a second figure: BVH files may have several ROOTs) made
    every bone 3.5 % of the whole extent, 35 units thick on a 2-unit figure 1 000 units from a
    prop; each bone is now sized by its own tree's joints, here as if the prop were not there."""
    names = ("hips", "head", "prop", "tip")
    translation = np.array([[0.0, 0.0, 0.0], [0.0, 2.0, 0.0], [1000.0, 0.0, 0.0], [0.0, 0.5, 0.0]])
    skeleton = Skeleton(names, [-1, 0, -1, 2], translation=translation)
    np.testing.assert_array_equal(skeleton.roots, [0, 0, 2, 2])
    alone = Skeleton(names[:2], [-1, 0], translation=translation[:2])
    model = Model("two.glb", skeleton, {}, [cube()], {})
    character = Stage().add_character(model, [], positions=np.zeros((1, 3)), bones=True)
    reference = Stage().add_character(
        Model("one.glb", alone, {}, [cube()], {}), [], positions=np.zeros((1, 3)), bones=True
    )
    np.testing.assert_array_equal(character.bone_pairs, [[0, 1], [2, 3]])
    np.testing.assert_allclose(character.bone_width, [2.0 * 0.035, 0.5 * 0.035])
    np.testing.assert_allclose(reference.bone_width, [2.0 * 0.035])
