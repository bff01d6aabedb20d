"""The player.scene TOML format: the documented example, defaults, layouts, seeded draws, errors."""

from __future__ import annotations

import copy
import json
import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from player.errors import FileReadError, InvalidArgumentError, SceneFormatError
from player.loaders.scene_file import (
    DEFAULT_LIGHTS,
    Camera,
    CharacterInstances,
    ClipRef,
    GridLayout,
    Ground,
    Light,
    RandomLayout,
    RingLayout,
    Uniform,
    load_scene,
)

DOCS = Path(__file__).resolve().parents[1] / "docs" / "scene-format.md"
DELETE = object()


def _toml(value: Any) -> str:
    """A Python value as a one-line TOML value (inline tables and arrays)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return hex(value) if value.bit_length() > 4000 else str(value)  # past str()'s 4300 digits
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(item) for item in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{key} = {_toml(item)}" for key, item in value.items()) + " }"
    raise TypeError(value)


def _write(folder: Path, document: dict[str, Any] | str, name: str = "test.scene.toml") -> Path:
    path = folder / name
    text = (
        document if isinstance(document, str) else "".join(f"{k} = {_toml(v)}\n" for k, v in document.items())
    )
    path.write_text(text, encoding="utf-8")
    return path


def _placeholders(folder: Path, *names: str) -> None:
    """Empty files standing in for models and clips (the scene reader does not parse them)."""
    for name in names:
        file = folder / name
        file.parent.mkdir(parents=True, exist_ok=True)
        file.write_bytes(b"")


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    _placeholders(
        tmp_path, "robot.glb", "walk.clip.json", "run.clip.json", "dance.bvh", "body.obj", "walk.bvh"
    )
    (tmp_path / "adir.glb").mkdir()
    return tmp_path


def _base(**character: Any) -> dict[str, Any]:
    return {
        "format": "player.scene",
        "version": 1,
        "characters": [{"model": "robot.glb", **character}],
    }


def _instances(folder: Path, **character: Any) -> CharacterInstances:
    return load_scene(_write(folder, _base(**character))).instances(0)


# ---- the documented example ---------------------------------------------------------------


def _docs_example() -> str:
    text = DOCS.read_text(encoding="utf-8")
    match = re.search(r"## Example\s+```toml\n(.*?)```", text, re.S)
    assert match, "docs/scene-format.md has an example"
    return match.group(1)


def test_documented_example_loads(tmp_path: Path) -> None:
    example = _docs_example()
    referenced = re.findall(r'"([\w/.]+\.(?:glb|gltf|bvh|obj|json))"', example)
    _placeholders(tmp_path, *referenced)
    scene = load_scene(_write(tmp_path, example, "plaza.scene.toml"))
    assert scene.path == str((tmp_path / "plaza.scene.toml").resolve())
    assert scene.name == "plaza"
    assert scene.background == (0.05, 0.06, 0.08)
    assert scene.camera == Camera(40.0, (6.0, 4.0, 8.0), (0.0, 1.0, 0.0), 0.05, 500.0)
    assert scene.lights == (
        Light("directional", (1.0, 0.98, 0.95), 1.0, (-0.4, -1.0, -0.3)),
        Light("ambient", (0.6, 0.7, 1.0), 0.3),
    )
    assert scene.ground == Ground(True, 40.0, "checker", ((0.30, 0.31, 0.33), (0.24, 0.25, 0.27)))
    robots, dancers, lanterns = scene.characters
    root = tmp_path.resolve()

    assert robots.kind == "gltf" and robots.model == str(root / "models" / "robot.glb")
    assert robots.clips == (
        ClipRef("file", str(root / "clips" / "walk.clip.json")),
        ClipRef("file", str(root / "clips" / "wave.clip.json")),
    )
    assert (robots.clip_choice, robots.count) == ("cycle", 25)
    assert robots.layout == GridLayout(2.0)
    assert robots.time_offset == Uniform(0.0, 2.0, 1) and robots.speed == Uniform(0.8, 1.2, 2)
    assert robots.colors == ((0.8, 0.5, 0.3, 1.0), (0.3, 0.5, 0.8, 1.0))

    assert dancers.kind == "bvh" and dancers.layout == RingLayout(9.0)
    assert dancers.clips == (ClipRef("model", str(root / "mocap" / "dance.bvh")),)  # the model's first

    assert lanterns.kind == "mesh" and lanterns.model is None
    assert lanterns.mesh == str(root / "parts" / "lantern.obj")
    assert lanterns.skeleton == str(root / "mocap" / "walk.bvh") and lanterns.node == "RightHand"
    assert lanterns.clips[0] == ClipRef("model", lanterns.skeleton, "walk")
    assert (lanterns.clip_choice, lanterns.clip_seed) == ("random", 4)
    assert lanterns.layout == RandomLayout(15.0, 5, (30.0, 0.0, 0.0))
    assert lanterns.colors == ((1.0, 0.9, 0.6, 1.0),) and lanterns.scale == 0.5

    robots_at = scene.instances(0)
    assert robots_at.count == 25 and robots_at.positions.shape == (25, 3)
    np.testing.assert_array_equal(robots_at.clip_index, np.arange(25) % 2)
    lantern_at = scene.instances(2)
    assert np.all(np.hypot(lantern_at.positions[:, 0] - 30.0, lantern_at.positions[:, 2]) <= 15.0)


def test_table_syntax_and_paths_in_subfolders(tmp_path: Path) -> None:
    _placeholders(tmp_path, "scenes/models/a.GLB", "shared/walk.clip.json")
    scene = load_scene(
        _write(
            tmp_path / "scenes",
            'format = "player.scene"\nversion = 1\n\n[[characters]]\nmodel = "models/a.GLB"\n'
            'clips = ["../shared/walk.clip.json"]\n[characters.layout]\nkind = "ring"\nradius = 3\n',
        )
    )
    (character,) = scene.characters
    assert character.model == str((tmp_path / "scenes" / "models" / "a.GLB").resolve())
    assert character.clips == (ClipRef("file", str((tmp_path / "shared" / "walk.clip.json").resolve())),)
    assert character.layout == RingLayout(3.0)


def test_absolute_paths_are_accepted(folder: Path) -> None:
    scene = load_scene(_write(folder, _base(clips=[str(folder / "walk.clip.json")])))
    assert scene.characters[0].clips[0].path == str((folder / "walk.clip.json").resolve())


# ---- defaults -----------------------------------------------------------------------------


def test_defaults_of_a_minimal_scene(folder: Path) -> None:
    scene = load_scene(_write(folder, _base(), "crowd.scene.toml"))
    assert scene.name == "crowd"
    assert scene.background == (0.05, 0.06, 0.08)
    assert scene.camera == Camera(40.0, None, None, None, None)
    assert scene.lights == DEFAULT_LIGHTS
    assert [light.kind for light in scene.lights] == ["directional", "ambient"]
    assert scene.ground == Ground(True, 40.0, "checker", ((0.30, 0.31, 0.33), (0.24, 0.25, 0.27)))
    (character,) = scene.characters
    assert character.clips == (ClipRef("model", str((folder / "robot.glb").resolve()), None),)
    assert (character.clip_choice, character.clip_seed, character.count) == ("cycle", None, 1)
    assert character.layout == GridLayout(2.0, None)
    assert (character.time_offset, character.speed, character.scale) == (0.0, 1.0, 1.0)
    assert character.colors == ((1.0, 1.0, 1.0, 1.0),)
    arrays = scene.instances(0)
    np.testing.assert_array_equal(arrays.positions, [[0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(arrays.time_offsets, [0.0])
    np.testing.assert_array_equal(arrays.speeds, [1.0])
    np.testing.assert_array_equal(arrays.clip_index, [0])
    np.testing.assert_array_equal(arrays.colors, [[1.0, 1.0, 1.0, 1.0]])


def test_explicit_empty_lights_means_none(folder: Path) -> None:
    document = _base()
    document["lights"] = []
    assert load_scene(_write(folder, document)).lights == ()


def test_partial_tables_keep_the_other_defaults(folder: Path) -> None:
    document = _base()
    document["camera"] = {"fov": 60}
    document["ground"] = {"pattern": "grid", "enabled": False}
    scene = load_scene(_write(folder, document))
    assert scene.camera == Camera(60.0)
    assert scene.ground == Ground(False, 40.0, "grid")
    assert isinstance(scene.camera.fov, float)


# ---- layouts ------------------------------------------------------------------------------


def test_grid_is_centred_with_the_given_spacing(folder: Path) -> None:
    arrays = _instances(folder, count=9, layout={"kind": "grid", "spacing": 1.5})
    positions = arrays.positions
    assert positions.dtype == np.float64 and positions.shape == (9, 3)
    np.testing.assert_array_equal(positions[:, 1], 0.0)
    np.testing.assert_allclose(positions.mean(axis=0), 0.0, atol=1e-12)
    np.testing.assert_allclose(sorted(set(positions[:, 0])), [-1.5, 0.0, 1.5])
    np.testing.assert_allclose(positions[:3, 2], -1.5)  # row 0 first, along +z
    np.testing.assert_allclose(positions[:3, 0], [-1.5, 0.0, 1.5])


def test_grid_columns_and_a_partial_last_row(folder: Path) -> None:
    arrays = _instances(folder, count=7, layout={"kind": "grid", "spacing": 2.0, "columns": 3})
    expected_x = [-2.0, 0.0, 2.0] * 3
    expected_z = [-2.0] * 3 + [0.0] * 3 + [2.0] * 3
    np.testing.assert_allclose(arrays.positions[:, 0], expected_x[:7])
    np.testing.assert_allclose(arrays.positions[:, 2], expected_z[:7])


def test_grid_default_columns_is_ceil_sqrt(folder: Path) -> None:
    arrays = _instances(folder, count=10, layout={"kind": "grid", "spacing": 1.0})
    assert len(set(arrays.positions[:, 0])) == 4  # ceil(sqrt(10)) columns
    assert len(set(arrays.positions[:, 2])) == 3


def test_layout_center_moves_every_layout(folder: Path) -> None:
    for layout in (
        {"kind": "grid", "spacing": 1.0},
        {"kind": "ring", "radius": 2.0},
        {"kind": "random", "radius": 2.0, "seed": 1},
    ):
        plain = _instances(folder, count=5, layout=layout).positions
        moved = _instances(folder, count=5, layout={**layout, "center": [10.0, 0.5, -3.0]}).positions
        np.testing.assert_allclose(moved - plain, np.tile([10.0, 0.5, -3.0], (5, 1)), atol=1e-12)


def test_ring_has_the_radius_and_even_angles(folder: Path) -> None:
    arrays = _instances(folder, count=8, layout={"kind": "ring", "radius": 4.0})
    positions = arrays.positions
    np.testing.assert_array_equal(positions[:, 1], 0.0)
    np.testing.assert_allclose(np.hypot(positions[:, 0], positions[:, 2]), 4.0)
    angles = np.arctan2(positions[:, 2], positions[:, 0]) % (2 * np.pi)
    np.testing.assert_allclose(angles, np.arange(8) * 2 * np.pi / 8, atol=1e-12)
    neighbours = np.linalg.norm(positions - np.roll(positions, 1, axis=0), axis=1)
    np.testing.assert_allclose(neighbours, neighbours[0])


def test_random_layout_is_inside_the_disc_and_deterministic(folder: Path) -> None:
    layout = {"kind": "random", "radius": 5.0, "seed": 42}
    first = _instances(folder, count=2000, layout=layout).positions
    again = _instances(folder, count=2000, layout=layout).positions
    other = _instances(folder, count=2000, layout={**layout, "seed": 43}).positions
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)
    distance = np.hypot(first[:, 0], first[:, 2])
    assert np.all(distance <= 5.0) and np.all(first[:, 1] == 0.0)
    # uniform over the area: E[d²] = R²/2, and a quarter of the points lie within R/2
    assert abs(np.mean(distance**2) - 12.5) < 0.6
    assert abs(np.mean(distance < 2.5) - 0.25) < 0.03
    draws = np.random.default_rng(42).random((2000, 2))
    np.testing.assert_allclose(distance, 5.0 * np.sqrt(draws[:, 0]))


# ---- seeded per-instance values ----------------------------------------------------------


def test_offsets_and_speeds_are_uniform_in_range_and_seeded(folder: Path) -> None:
    character = {
        "count": 500,
        "time_offset": {"min": 0.5, "max": 2.0, "seed": 1},
        "speed": {"min": 0.8, "max": 1.2, "seed": 2},
    }
    first = _instances(folder, **character)
    again = _instances(folder, **character)
    np.testing.assert_array_equal(first.time_offsets, again.time_offsets)
    np.testing.assert_array_equal(first.speeds, again.speeds)
    assert first.time_offsets.min() >= 0.5 and first.time_offsets.max() <= 2.0
    assert first.speeds.min() >= 0.8 and first.speeds.max() <= 1.2
    assert np.ptp(first.time_offsets) > 1.3  # spread over the range, not constant
    np.testing.assert_array_equal(first.time_offsets, np.random.default_rng(1).uniform(0.5, 2.0, 500))
    np.testing.assert_array_equal(first.speeds, np.random.default_rng(2).uniform(0.8, 1.2, 500))
    reseeded = _instances(folder, **{**character, "speed": {"min": 0.8, "max": 1.2, "seed": 3}})
    assert not np.array_equal(reseeded.speeds, first.speeds)


def test_constant_offsets_and_speeds_and_equal_range_ends(folder: Path) -> None:
    arrays = _instances(folder, count=4, time_offset=1.25, speed={"min": 2, "max": 2, "seed": 0})
    np.testing.assert_array_equal(arrays.time_offsets, [1.25] * 4)
    np.testing.assert_array_equal(arrays.speeds, [2.0] * 4)
    negative = _instances(folder, count=2, speed=-1.0, time_offset=-3)
    np.testing.assert_array_equal(negative.speeds, [-1.0, -1.0])
    np.testing.assert_array_equal(negative.time_offsets, [-3.0, -3.0])


def test_clip_choice_cycle_and_random(folder: Path) -> None:
    clips = ["walk.clip.json", "run.clip.json", "model:Idle"]
    cycle = _instances(folder, count=7, clips=clips)
    np.testing.assert_array_equal(cycle.clip_index, [0, 1, 2, 0, 1, 2, 0])
    assert cycle.clip_index.dtype == np.int64
    choice = {"kind": "random", "seed": 9}
    random = _instances(folder, count=300, clips=clips, clip_choice=choice)
    again = _instances(folder, count=300, clips=clips, clip_choice=choice)
    np.testing.assert_array_equal(random.clip_index, again.clip_index)
    np.testing.assert_array_equal(random.clip_index, np.random.default_rng(9).integers(0, 3, 300))
    assert set(random.clip_index.tolist()) == {0, 1, 2}
    explicit_cycle = _instances(folder, count=4, clips=clips, clip_choice={"kind": "cycle"})
    np.testing.assert_array_equal(explicit_cycle.clip_index, [0, 1, 2, 0])


def test_colours_are_cycled_and_get_alpha(folder: Path) -> None:
    arrays = _instances(folder, count=5, colors=[[1, 0, 0], [0, 1, 0, 0.5]])
    expected = [[1, 0, 0, 1], [0, 1, 0, 0.5]] * 3
    np.testing.assert_array_equal(arrays.colors, expected[:5])
    tinted = _instances(folder, count=2, color=[0.8, 0.5, 0.3])
    np.testing.assert_array_equal(tinted.colors, [[0.8, 0.5, 0.3, 1.0]] * 2)


def test_the_same_scene_gives_the_same_arrays(folder: Path) -> None:
    character = {
        "count": 64,
        "clips": ["walk.clip.json", "model:Run"],
        "clip_choice": {"kind": "random", "seed": 5},
        "layout": {"kind": "random", "radius": 10.0, "seed": 6},
        "time_offset": {"min": 0.0, "max": 3.0, "seed": 7},
        "speed": {"min": 0.5, "max": 1.5, "seed": 8},
        "colors": [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6], [0.7, 0.8, 0.9]],
    }
    path = _write(folder, _base(**character))
    first, second = load_scene(path), load_scene(path)
    assert first == second
    for a, b in ((first.instances(0), second.instances(0)), (first.instances(0), first.instances(0))):
        for name in ("positions", "time_offsets", "speeds", "clip_index", "colors"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
            assert not getattr(a, name).flags.writeable


def test_count_upper_limit_is_allowed(folder: Path) -> None:
    arrays = _instances(folder, count=100_000, layout={"kind": "random", "radius": 50.0, "seed": 1})
    assert arrays.positions.shape == (100_000, 3)


def test_instances_index_is_checked(folder: Path) -> None:
    scene = load_scene(_write(folder, _base()))
    for bad in (1, -1, True, "0", 0.0):
        with pytest.raises(InvalidArgumentError):
            scene.instances(bad)  # type: ignore[arg-type]
    assert scene.instances(np.int64(0)).count == 1


# ---- validation ---------------------------------------------------------------------------


def _path_parts(location: str) -> list[str | int]:
    parts: list[str | int] = []
    for name, index in re.findall(r"([A-Za-z_]+)|\[(\d+)\]", location):
        parts.append(name if name else int(index))
    return parts


def _edit(document: dict[str, Any], location: str, value: Any) -> None:
    parts = _path_parts(location)
    target: Any = document
    for part in parts[:-1]:
        target = target[part]
    if value is DELETE:
        del target[parts[-1]]
    else:
        target[parts[-1]] = value


CHARACTER = "characters[0]"
ERRORS: list[tuple[str, list[tuple[str, Any]], str, str]] = [
    # (id, edits, location, reason pattern)
    ("unknown top field", [("colour", 1)], "colour", "unknown field"),
    ("unknown camera field", [("camera", {"zoom": 2})], "camera.zoom", "unknown field.*fov"),
    (
        "unknown light field",
        [("lights", [{"kind": "ambient", "power": 1}])],
        "lights[0].power",
        "unknown field",
    ),
    ("unknown ground field", [("ground", {"tiles": 3})], "ground.tiles", "unknown field"),
    ("unknown character field", [(f"{CHARACTER}.animation", "x")], f"{CHARACTER}.animation", "unknown"),
    (
        "unknown layout field",
        [(f"{CHARACTER}.layout", {"kind": "ring", "radius": 2, "radiuss": 3})],
        f"{CHARACTER}.layout.radiuss",
        "unknown field",
    ),
    (
        "grid field on a ring",
        [(f"{CHARACTER}.layout", {"kind": "ring", "radius": 2, "spacing": 3})],
        f"{CHARACTER}.layout.spacing",
        "unknown field",
    ),
    (
        "unknown range field",
        [(f"{CHARACTER}.speed", {"min": 1, "max": 2, "seed": 1, "mean": 1.5})],
        f"{CHARACTER}.speed.mean",
        "unknown field",
    ),
    ("missing format", [("format", DELETE)], "format", "required"),
    ("wrong format", [("format", "player.clip")], "format", "player.scene"),
    ("version 2", [("version", 2)], "version", "unsupported version"),
    ("version string", [("version", "1")], "version", "expected the integer 1, got '1'"),
    ("version float", [("version", 1.0)], "version", "expected the integer 1, got 1.0"),
    ("missing characters", [("characters", DELETE)], "characters", "required"),
    ("empty characters", [("characters", [])], "characters", "at least one"),
    ("characters not array", [("characters", "robot.glb")], "characters", "must be an array"),
    ("character not table", [("characters", ["robot.glb"])], CHARACTER, "must be a table"),
    ("camera not table", [("camera", 3)], "camera", "must be a table"),
    ("fov bool", [("camera", {"fov": True})], "camera.fov", "must be a number, got a boolean"),
    ("fov string", [("camera", {"fov": "40"})], "camera.fov", "must be a number, got a string"),
    ("fov 1", [("camera", {"fov": 1})], "camera.fov", "> 1"),
    ("fov 179", [("camera", {"fov": 179.0})], "camera.fov", "< 179"),
    ("fov 200", [("camera", {"fov": 200})], "camera.fov", "< 179"),
    ("fov nan", [("camera", {"fov": math.nan})], "camera.fov", "finite"),
    ("position inf", [("camera", {"position": [0.0, math.inf, 1.0]})], "camera.position[1]", "finite"),
    ("position size", [("camera", {"position": [0, 1]})], "camera.position", "3 numbers, got 2"),
    ("target not array", [("camera", {"target": 1})], "camera.target", "must be an array"),
    ("near zero", [("camera", {"near": 0})], "camera.near", ">= 1e-06"),
    ("near tiny", [("camera", {"near": 1e-30})], "camera.near", ">= 1e-06"),
    ("far huge", [("camera", {"far": 1e308})], "camera.far", r"<= 1e\+09"),
    ("depth range", [("camera", {"near": 1e-3, "far": 1e6})], "camera.far", r"at most 1e\+08 x camera"),
    ("far before near", [("camera", {"near": 1.0, "far": 0.5})], "camera.far", "greater than camera.near"),
    (
        "target on position",
        [("camera", {"position": [1, 2, 3], "target": [1, 2, 3]})],
        "camera.target",
        "differ",
    ),
    ("background size", [("background", [0.1, 0.2])], "background", "3 numbers"),
    ("background nan", [("background", [0.1, math.nan, 0.2])], "background[1]", "finite"),
    ("background range", [("background", [0.1, 1.5, 0.2])], "background[1]", "<= 1"),
    ("name empty", [("name", "")], "name", "empty"),
    ("name number", [("name", 3)], "name", "must be a string"),
    ("lights not array", [("lights", {"kind": "ambient"})], "lights", "must be an array"),
    ("light kind", [("lights", [{"kind": "spot"}])], "lights[0].kind", "unknown value 'spot'"),
    ("light no kind", [("lights", [{"color": [1, 1, 1]}])], "lights[0].kind", "required"),
    (
        "directional without direction",
        [("lights", [{"kind": "directional"}])],
        "lights[0].direction",
        "required",
    ),
    (
        "zero direction",
        [("lights", [{"kind": "ambient"}, {"kind": "directional", "direction": [0, 0.0, 0]}])],
        "lights[1].direction",
        "zero",
    ),
    (
        "ambient with direction",
        [("lights", [{"kind": "ambient", "direction": [0, -1, 0]}])],
        "lights[0].direction",
        "only directional",
    ),
    (
        "negative intensity",
        [("lights", [{"kind": "ambient", "intensity": -0.5}])],
        "lights[0].intensity",
        ">= 0",
    ),
    ("light colour size", [("lights", [{"kind": "ambient", "color": [1, 1, 1, 1]}])], "lights[0].color", "3"),
    ("ground enabled int", [("ground", {"enabled": 1})], "ground.enabled", "true or false"),
    ("ground size zero", [("ground", {"size": 0})], "ground.size", "> 0"),
    ("ground size huge", [("ground", {"size": 1e8})], "ground.size", "<= 100000"),  # before: no ground
    (
        "intensity huge",
        [("lights", [{"kind": "ambient", "intensity": 1e39}])],
        "lights[0].intensity",
        "<= 1e",
    ),
    (
        "range too wide",
        [(f"{CHARACTER}.time_offset", {"min": -1e308, "max": 1e308, "seed": 1})],
        f"{CHARACTER}.time_offset.min",
        ">= -1e",
    ),
    # Accepted, these left the render to blame the time, naming neither file nor field:
    ("time offset huge", [(f"{CHARACTER}.time_offset", 1e308)], f"{CHARACTER}.time_offset", "<= 1e"),
    (
        "speed huge",
        [(f"{CHARACTER}.speed", {"min": 0, "max": 1e300, "seed": 1})],
        f"{CHARACTER}.speed.max",
        "<= 1e",
    ),
    (
        "spacing huge",
        [(f"{CHARACTER}.layout", {"kind": "grid", "spacing": 1e200})],
        f"{CHARACTER}.layout.spacing",
        "<= 1e",
    ),
    (
        "radius huge",
        [(f"{CHARACTER}.layout", {"kind": "ring", "radius": 1e39})],
        f"{CHARACTER}.layout.radius",
        "<= 1e",
    ),
    (
        "center huge",
        [(f"{CHARACTER}.layout", {"kind": "grid", "center": [1e39, 0, 0]})],
        f"{CHARACTER}.layout.center[0]",
        "<= 1e",
    ),
    ("ground pattern", [("ground", {"pattern": "dots"})], "ground.pattern", "unknown value 'dots'"),
    ("ground colours count", [("ground", {"colors": [[0, 0, 0]]})], "ground.colors", "2 colours"),
    ("ground colour range", [("ground", {"colors": [[0, 0, 0], [0, -1, 0]]})], "ground.colors[1][1]", ">= 0"),
    ("count zero", [(f"{CHARACTER}.count", 0)], f"{CHARACTER}.count", "between 1 and 100000"),
    ("count too many", [(f"{CHARACTER}.count", 100_001)], f"{CHARACTER}.count", "between 1 and 100000"),
    ("count float", [(f"{CHARACTER}.count", 25.0)], f"{CHARACTER}.count", "integer, got a float"),
    ("count bool", [(f"{CHARACTER}.count", True)], f"{CHARACTER}.count", "integer, got a boolean"),
    (
        "negative spacing",
        [(f"{CHARACTER}.layout", {"kind": "grid", "spacing": -1.0})],
        f"{CHARACTER}.layout.spacing",
        "> 0, got -1.0",
    ),
    (
        "zero spacing",
        [(f"{CHARACTER}.layout", {"kind": "grid", "spacing": 0})],
        f"{CHARACTER}.layout.spacing",
        "> 0",
    ),
    (
        "zero columns",
        [(f"{CHARACTER}.layout", {"kind": "grid", "columns": 0})],
        f"{CHARACTER}.layout.columns",
        "between 1 and 100000",
    ),
    ("layout kind", [(f"{CHARACTER}.layout", {"kind": "spiral"})], f"{CHARACTER}.layout.kind", "'spiral'"),
    ("layout no kind", [(f"{CHARACTER}.layout", {"spacing": 2})], f"{CHARACTER}.layout.kind", "required"),
    ("layout string", [(f"{CHARACTER}.layout", "grid")], f"{CHARACTER}.layout", "must be a table"),
    ("ring no radius", [(f"{CHARACTER}.layout", {"kind": "ring"})], f"{CHARACTER}.layout.radius", "required"),
    (
        "ring negative radius",
        [(f"{CHARACTER}.layout", {"kind": "ring", "radius": -2})],
        f"{CHARACTER}.layout.radius",
        "> 0",
    ),
    (
        "random no seed",
        [(f"{CHARACTER}.layout", {"kind": "random", "radius": 2})],
        f"{CHARACTER}.layout.seed",
        "required",
    ),
    (
        "random negative seed",
        [(f"{CHARACTER}.layout", {"kind": "random", "radius": 2, "seed": -1})],
        f"{CHARACTER}.layout.seed",
        ">= 0",
    ),
    (
        "random float seed",
        [(f"{CHARACTER}.layout", {"kind": "random", "radius": 2, "seed": 1.5})],
        f"{CHARACTER}.layout.seed",
        "integer",
    ),
    (
        "center size",
        [(f"{CHARACTER}.layout", {"kind": "grid", "center": [1, 2]})],
        f"{CHARACTER}.layout.center",
        "3 numbers",
    ),
    (
        "offset min > max",
        [(f"{CHARACTER}.time_offset", {"min": 2.0, "max": 1.0, "seed": 1})],
        f"{CHARACTER}.time_offset.max",
        "must be >= min",
    ),
    (
        "speed no seed",
        [(f"{CHARACTER}.speed", {"min": 0.8, "max": 1.2})],
        f"{CHARACTER}.speed.seed",
        "required",
    ),
    ("speed inf", [(f"{CHARACTER}.speed", math.inf)], f"{CHARACTER}.speed", "finite"),
    ("speed string", [(f"{CHARACTER}.speed", "fast")], f"{CHARACTER}.speed", "must be a number"),
    (
        "offset nan max",
        [(f"{CHARACTER}.time_offset", {"min": 0, "max": -math.nan, "seed": 1})],
        f"{CHARACTER}.time_offset.max",
        "finite",
    ),
    ("colour size", [(f"{CHARACTER}.color", [1, 0])], f"{CHARACTER}.color", "3 or 4 numbers"),
    ("colour range", [(f"{CHARACTER}.color", [1.2, 0, 0])], f"{CHARACTER}.color[0]", "<= 1"),
    (
        "colour and colours",
        [(f"{CHARACTER}.color", [1, 0, 0]), (f"{CHARACTER}.colors", [[1, 0, 0]])],
        f"{CHARACTER}.colors",
        "either color or colors",
    ),
    ("colours empty", [(f"{CHARACTER}.colors", [])], f"{CHARACTER}.colors", "at least one"),
    ("colours entry", [(f"{CHARACTER}.colors", [[1, 0, 0], "red"])], f"{CHARACTER}.colors[1]", "array"),
    ("scale zero", [(f"{CHARACTER}.scale", 0)], f"{CHARACTER}.scale", "> 0"),
    ("clip choice name", [(f"{CHARACTER}.clip_choice", "shuffle")], f"{CHARACTER}.clip_choice", "'shuffle'"),
    (
        "clip choice random no seed",
        [(f"{CHARACTER}.clip_choice", "random")],
        f"{CHARACTER}.clip_choice",
        "seed",
    ),
    (
        "clip choice table no seed",
        [(f"{CHARACTER}.clip_choice", {"kind": "random"})],
        f"{CHARACTER}.clip_choice.seed",
        "required",
    ),
    (
        "clip choice cycle with seed",
        [(f"{CHARACTER}.clip_choice", {"kind": "cycle", "seed": 1})],
        f"{CHARACTER}.clip_choice.seed",
        "only random",
    ),
    ("clips empty", [(f"{CHARACTER}.clips", [])], f"{CHARACTER}.clips", "at least one clip"),
    ("clips string", [(f"{CHARACTER}.clips", "walk.clip.json")], f"{CHARACTER}.clips", "must be an array"),
    ("clip empty name", [(f"{CHARACTER}.clips", ["model:"])], f"{CHARACTER}.clips[0]", "clip name"),
    ("clip number", [(f"{CHARACTER}.clips", ["walk.clip.json", 3])], f"{CHARACTER}.clips[1]", "string"),
    (
        "clip file missing",
        [(f"{CHARACTER}.clips", ["walk.clip.json", "clips/jump.clip.json"])],
        f"{CHARACTER}.clips[1]",
        "file not found: 'clips/jump.clip.json'",
    ),
    ("clip file extension", [(f"{CHARACTER}.clips", ["body.obj"])], f"{CHARACTER}.clips[0]", ".json"),
    (
        "model missing",
        [(f"{CHARACTER}.model", "nope.glb")],
        f"{CHARACTER}.model",
        "file not found: 'nope.glb'",
    ),
    ("model directory", [(f"{CHARACTER}.model", "adir.glb")], f"{CHARACTER}.model", "directory"),
    ("model extension", [(f"{CHARACTER}.model", "body.obj")], f"{CHARACTER}.model", ".gltf / .glb / .bvh"),
    ("model empty", [(f"{CHARACTER}.model", "")], f"{CHARACTER}.model", "empty"),
    ("no model or mesh", [(f"{CHARACTER}.model", DELETE)], f"{CHARACTER}.model", "required"),
    (
        "model and mesh",
        [(f"{CHARACTER}.mesh", "body.obj"), (f"{CHARACTER}.skeleton", "walk.bvh")],
        f"{CHARACTER}.mesh",
        "either model",
    ),
    ("model and node", [(f"{CHARACTER}.node", "Hips")], f"{CHARACTER}.node", "either model"),
    (
        "mesh without skeleton",
        [(f"{CHARACTER}.model", DELETE), (f"{CHARACTER}.mesh", "body.obj")],
        f"{CHARACTER}.skeleton",
        "required",
    ),
    (
        "skeleton without mesh",
        [(f"{CHARACTER}.model", DELETE), (f"{CHARACTER}.skeleton", "walk.bvh")],
        f"{CHARACTER}.skeleton",
        "only a character with a mesh",
    ),
    (
        "mesh missing",
        [
            (f"{CHARACTER}.model", DELETE),
            (f"{CHARACTER}.mesh", "gone.obj"),
            (f"{CHARACTER}.skeleton", "walk.bvh"),
        ],
        f"{CHARACTER}.mesh",
        "file not found",
    ),
    (
        "skeleton extension",
        [
            (f"{CHARACTER}.model", DELETE),
            (f"{CHARACTER}.mesh", "body.obj"),
            (f"{CHARACTER}.skeleton", "body.obj"),
        ],
        f"{CHARACTER}.skeleton",
        ".bvh",
    ),
    (
        "node empty",
        [
            (f"{CHARACTER}.model", DELETE),
            (f"{CHARACTER}.mesh", "body.obj"),
            (f"{CHARACTER}.skeleton", "walk.bvh"),
            (f"{CHARACTER}.node", ""),
        ],
        f"{CHARACTER}.node",
        "empty",
    ),
]


@pytest.mark.parametrize(
    ("edits", "location", "reason"), [case[1:] for case in ERRORS], ids=[c[0] for c in ERRORS]
)
def test_validation_errors_name_the_field(
    folder: Path, edits: list[tuple[str, Any]], location: str, reason: str
) -> None:
    document = copy.deepcopy(_base())
    for where, value in edits:
        _edit(document, where, value)
    path = _write(folder, document)
    with pytest.raises(SceneFormatError) as caught:
        load_scene(path)
    error = caught.value
    assert error.path == str(path)
    assert error.location == location, str(error)
    assert re.search(reason, error.reason), str(error)
    assert str(error) == f"{path}: {location}: {error.reason}"


def test_a_fifo_or_device_is_not_reported_missing(folder: Path) -> None:
    """Such a path exists but is no file to read: it was reported as "file not found"."""
    os.mkfifo(folder / "f.glb")
    (folder / "null.glb").symlink_to("/dev/null")
    for name in ("f.glb", "null.glb"):
        with pytest.raises(SceneFormatError, match="not a regular file") as caught:
            load_scene(_write(folder, _base(model=name)))
        assert caught.value.location == "characters[0].model"


def test_errors_in_a_later_character_name_its_index(folder: Path) -> None:
    document = _base()
    document["characters"] += [
        {"model": "dance.bvh"},
        {"model": "robot.glb", "layout": {"kind": "grid", "spacing": -2}},
    ]
    with pytest.raises(SceneFormatError) as caught:
        load_scene(_write(folder, document))
    assert caught.value.location == "characters[2].layout.spacing"


def test_a_mesh_character_with_its_skeleton_loads(folder: Path) -> None:
    document = _base()
    document["characters"] = [{"mesh": "body.obj", "skeleton": "walk.bvh", "clips": ["model:walk"]}]
    (character,) = load_scene(_write(folder, document)).characters
    assert character.kind == "mesh" and character.node is None
    assert character.clips == (ClipRef("model", str((folder / "walk.bvh").resolve()), "walk"),)


@pytest.mark.parametrize(
    ("text", "location"),
    [
        ('format = "player.scene"\nversion = = 1\n', "line 2 column 11"),
        ('format = "player.scene"\nversion = 1\nversion = 1\n', "line 3 column 12"),
        ('format = "player.scene\n', "line 1 column 23"),
        ("[camera]\nfov = 40\n[camera]\n", "line 3 column 8"),
    ],
    ids=["bad value", "duplicate key", "unterminated string", "table twice"],
)
def test_invalid_toml_reports_line_and_column(tmp_path: Path, text: str, location: str) -> None:
    with pytest.raises(SceneFormatError, match="invalid TOML") as caught:
        load_scene(_write(tmp_path, text))
    assert caught.value.location == location


def test_toml_dates_are_not_numbers(folder: Path) -> None:
    path = _write(
        folder,
        'format = "player.scene"\nversion = 1\ncharacters = [{ model = "robot.glb" }]\n'
        "[camera]\nfov = 1979-05-27\n",
    )
    with pytest.raises(SceneFormatError, match="must be a number, got a date") as caught:
        load_scene(path)
    assert caught.value.location == "camera.fov"


def test_invalid_utf8_is_a_scene_format_error(tmp_path: Path) -> None:
    path = tmp_path / "bad.scene.toml"
    path.write_bytes(b'format = "player.scene"\nname = "\xff\xfe"\n')
    with pytest.raises(SceneFormatError, match="UTF-8") as caught:
        load_scene(path)
    assert caught.value.location == "byte 32"


def test_missing_scene_file_and_directory(tmp_path: Path) -> None:
    with pytest.raises(FileReadError, match="no such file"):
        load_scene(tmp_path / "missing.toml")
    with pytest.raises(FileReadError, match="directory"):
        load_scene(tmp_path)


def test_at_most_four_directional_lights(tmp_path: Path) -> None:
    light = '[[lights]]\nkind = "directional"\ndirection = [0.0, -1.0, 0.0]\n'
    robot = Path(__file__).resolve().parents[1] / "assets" / "models" / "robot.glb"
    head = f'format = "player.scene"\nversion = 1\n[[characters]]\nmodel = "{robot}"\n'
    head += 'clips = ["x.clip.json"]\n'
    (tmp_path / "x.clip.json").write_text("{}")
    for count in (4, 5):
        scene = tmp_path / f"{count}.scene.toml"
        scene.write_text(head + light * count + '[[lights]]\nkind = "ambient"\n')
        if count == 4:
            assert sum(item.kind == "directional" for item in load_scene(scene).lights) == 4
        else:
            with pytest.raises(SceneFormatError, match="at most 4 directional") as caught:
                load_scene(scene)
            assert caught.value.location == "lights"


def test_the_total_count_and_grid_columns_are_bounded(folder: Path) -> None:
    """Twenty entries of 100 000 each were accepted (14 GB and minutes before the first frame),
    and 2**63 columns gave an OverflowError traceback, 2**63 - 1 four robots on one spot."""
    document = _base(count=60_000)
    document["characters"].append({"model": "robot.glb", "count": 40_000})
    assert sum(c.count for c in load_scene(_write(folder, document)).characters) == 100_000
    document["characters"].append({"model": "robot.glb"})
    with pytest.raises(
        SceneFormatError, match=r"characters\[2\]\.count: the scene's characters add up to more"
    ):
        load_scene(_write(folder, document))
    for columns in (2**63, 2**63 - 1, 100_001):
        with pytest.raises(SceneFormatError, match=r"characters\[0\]\.layout\.columns"):
            load_scene(_write(folder, _base(count=4, layout={"kind": "grid", "columns": columns})))


@pytest.mark.parametrize(
    ("change", "field", "reason"),
    [
        ({"scale": 10**400}, "characters[0].scale", "an integer of about 401 digits"),
        ({"count": 16**4000}, "characters[0].count", "an integer of about 4817 digits"),
        ({"scale": 1e7}, "characters[0].scale", "<= 1e+06"),
    ],
)
def test_huge_numbers_are_refused_by_field(folder: Path, change: dict, field: str, reason: str) -> None:
    """A 400-digit integer literal raised OverflowError from float(); a scale of 1e300 was
    blamed on the time ("characters are beyond the ±3.4e38 ...")."""
    with pytest.raises(SceneFormatError, match=rf"{re.escape(field)}: .*{re.escape(reason)}"):
        load_scene(_write(folder, _base(**change)))


@pytest.mark.parametrize(
    ("camera", "field"),
    [
        ({"position": [1e300, 0, 0]}, "camera.position[0]"),
        ({"target": [0, 1e300, 0]}, "camera.target[1]"),
        ({"position": [0, 1, 1e-300], "target": [0, 1, 0]}, "camera.target"),
    ],
)
def test_camera_points_are_bounded_and_apart(folder: Path, camera: dict, field: str) -> None:
    """Accepted, these failed at the render with an unlocated look_at error, an infinite near
    plane (three stderr lines) or, for the target, a garbage picture and exit 0."""
    document = _base()
    document["camera"] = camera
    with pytest.raises(SceneFormatError, match=rf"{re.escape(field)}: "):
        load_scene(_write(folder, document))


def test_integers_past_pythons_digit_limit_are_a_located_toml_error(folder: Path) -> None:
    """tomllib's int() of a 5000-digit literal raised a plain ValueError (a traceback), then an
    error with no place that told the user to call ``sys.set_int_max_str_digits()``. Digits in
    a comment, a string or a key are not the integer."""
    path = _write(folder, _base())
    text = (
        path.read_text()
        + "\n# "
        + "1" * 5000
        + '\n[camera]\n"'
        + "2" * 5000
        + '" = 1\nfov = [1,\n 1_'
        + "0" * 5000
        + "]\n"
    )
    path.write_text(text)
    line = text.count("\n")
    with pytest.raises(SceneFormatError) as caught:
        load_scene(path)
    assert caught.value.location == f"line {line} column 2"
    assert (
        caught.value.reason == "invalid TOML: an integer of 5001 digits is more than the 4300 Python converts"
    )


def test_nesting_too_deep_for_the_toml_reader_is_located(folder: Path) -> None:
    """The RecursionError had no place: now the line and column of the deepest bracket, with
    brackets in comments and strings not counted."""
    path = _write(folder, _base())
    text = path.read_text() + '# [[[[\nname = "[[[["\nx = [' + "[" * 2000 + "]" * 2001 + "\n"
    path.write_text(text)
    with pytest.raises(SceneFormatError) as caught:
        load_scene(path)
    assert caught.value.location == f"line {text.count(chr(10))} column {2005}"
    assert caught.value.reason == "invalid TOML: arrays or tables nested too deeply"


def test_only_keys_count_as_long_dotted_keys(tmp_path: Path) -> None:
    """A comment or a string of 70 dotted words had been refused as a 70-part dotted key."""
    _placeholders(tmp_path, "robot.glb")
    parts = ".".join(["v"] * 70)
    head = 'format = "player.scene"\nversion = 1\n'
    body = '[[characters]]\nmodel = "robot.glb"\n'
    for extra in (
        f"# {parts}\n",
        f'name = "{parts}"\n',
        'name = "' + "word. " * 70 + '"\n',
        f"name = '{parts}'\n",
        'name = """a\\"""' + parts + '"""\n',  # an escaped quote does not end a multi-line string
    ):
        assert load_scene(_write(tmp_path, head + extra + body)).characters[0].count == 1, extra
    for key in (f"{parts} = 1\n", '"a".' * 70 + '"b" = 1\n'):
        with pytest.raises(SceneFormatError, match=r"line 3: a dotted key with more than 64 parts"):
            load_scene(_write(tmp_path, head + key + body))


def test_links_are_read_as_the_files_they_link_to(tmp_path: Path) -> None:
    """A model linked as robot.glb to a file named without extension had passed the scene's
    extension check and failed at the render ("unsupported file type '(none)'", naming no
    field): files are read by their own names, so it is refused at the field. A linked scene
    file's paths start from the folder of the file it links to (its assets travel with it)."""
    from player.rendering.scene_stage import stage_from_scene
    from player.resources import asset_path

    store = tmp_path / "store"
    (store / "models").mkdir(parents=True)
    (store / "blob_robot").write_bytes(Path(asset_path("models/robot.glb")).read_bytes())
    (store / "models" / "robot.glb").write_bytes(Path(asset_path("models/robot.glb")).read_bytes())
    (store / "models" / "alias.glb").symlink_to(store / "blob_robot")
    head = 'format = "player.scene"\nversion = 1\n[[characters]]\n'
    (store / "alias.scene.toml").write_text(head + 'model = "models/alias.glb"\n', encoding="utf-8")
    with pytest.raises(SceneFormatError) as caught:
        load_scene(store / "alias.scene.toml")
    assert caught.value.location == "characters[0].model"
    assert f"links to {store / 'blob_robot'}, whose name is not a .gltf / .glb / .bvh file" in str(
        caught.value
    )
    (store / "wave.clip.json").write_bytes(Path(asset_path("clips/robot_wave.clip.json")).read_bytes())
    real = head + 'model = "models/robot.glb"\nclips = ["wave.clip.json"]\n'
    (store / "real.scene.toml").write_text(real, encoding="utf-8")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "linked.scene.toml").symlink_to(store / "real.scene.toml")
    scene = load_scene(elsewhere / "linked.scene.toml")
    assert scene.characters[0].model == str(store / "models" / "robot.glb")
    assert stage_from_scene(scene).characters[0].count == 1
