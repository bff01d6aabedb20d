"""Building stages: from a scene file, from one model or clip file, or as a crowd demo.

Models and clip files are loaded once each (a clip file used by several characters is one
compiled clip shared by all of them).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from player.animation.clip import Clip
from player.animation.looping import check_loop_mode
from player.animation.root_motion import ground_displacement
from player.animation.validation import as_float_array
from player.errors import InvalidArgumentError, SceneFormatError
from player.loaders.files import choose_clip, file_kind, load_clips, load_model
from player.loaders.mesh import load_mesh
from player.loaders.model import MeshData, Model
from player.loaders.scene_file import MAX_COUNT, ClipRef, Scene, load_scene
from player.loaders.scene_file import Character as CharacterSpec
from player.maths.colour import srgb_to_linear
from player.maths.numbers import flag, whole_number
from player.maths.transforms import unit_vector
from player.rendering.stage import Environment, Light, Stage
from player.resources import asset_path

DEFAULT_SCENE = "scenes/default.scene.toml"
ROBOT = "models/robot.glb"


class _Cache:
    """Each file loaded once per stage build."""

    def __init__(self) -> None:
        self.files: dict[str, tuple[Model | None, dict[str, Clip]]] = {}
        self.meshes: dict[str, list[MeshData]] = {}

    def mesh(self, path: str) -> list[MeshData]:
        """A static mesh file's meshes (read once however many characters carry it)."""
        if path not in self.meshes:
            self.meshes[path] = load_mesh(path)
        return self.meshes[path]

    def load(self, path: str) -> tuple[Model | None, dict[str, Clip]]:
        if path not in self.files:
            self.files[path] = load_clips(path)
        return self.files[path]

    def model(self, path: str) -> Model:
        model, _ = self.load(path)
        if model is None:
            model = load_model(path)
        return model

    def clip(self, reference: ClipRef) -> Clip:
        _, clips = self.load(reference.path)
        return choose_clip(reference.path, clips, reference.name)


def environment_of(scene: Scene) -> Environment:
    """The scene's background, lights (linear, times intensity) and ground."""
    lights = tuple(
        Light(
            light.kind,
            srgb_to_linear(light.color) * light.intensity,
            None if light.direction is None else unit_vector(light.direction),
        )
        for light in scene.lights
    )
    ground = scene.ground
    return Environment(
        background=tuple(scene.background),
        lights=lights,
        ground_pattern=ground.pattern if ground.enabled else None,
        ground_colors=tuple(tuple(c) for c in ground.colors),
        ground_size=ground.size,
    )


def _character_model(spec: CharacterSpec, cache: _Cache, scene: Scene, number: int) -> Model:
    """The model a character draws: its model file, or its mesh carried by a skeleton node
    (a node the skeleton lacks is a ``SceneFormatError`` at ``characters[number].node``)."""
    if spec.model is not None:
        return cache.model(spec.model)
    skeleton_model = cache.model(spec.skeleton)
    skeleton = skeleton_model.skeleton
    if spec.node and not skeleton.has(spec.node):
        shown = ", ".join(skeleton.names[:8]) + (", ..." if skeleton.count > 8 else "")
        raise SceneFormatError(
            scene.path,
            f"characters[{number}].node",
            f"{Path(spec.skeleton).name} has no node named {spec.node!r} (its nodes: {shown})",
        )
    node = skeleton.index(spec.node) if spec.node else int(skeleton.levels[0][0])
    meshes = cache.mesh(spec.mesh)
    return Model(
        spec.mesh, skeleton_model.skeleton, skeleton_model.clips, meshes, {node: list(range(len(meshes)))}
    )


def stage_from_scene(scene: Scene) -> Stage:
    """A stage with every character of ``scene``, its environment and its camera."""
    cache = _Cache()
    stage = Stage(environment=environment_of(scene), fov=scene.camera.fov, name=scene.name)
    if scene.camera.position is not None:
        stage.camera_position = np.asarray(scene.camera.position, dtype=np.float64)
    if scene.camera.target is not None:
        stage.camera_target = np.asarray(scene.camera.target, dtype=np.float64)
    stage.camera_near, stage.camera_far = scene.camera.near, scene.camera.far
    for number, spec in enumerate(scene.characters):
        model = _character_model(spec, cache, scene, number)
        clips = []
        for index, reference in enumerate(spec.clips):
            try:
                clips.append(cache.clip(reference))
            except InvalidArgumentError as failure:  # no such clip in the file or model: say where
                given = reference.source == "file" or reference.name is not None  # else: clips left out
                where = f"characters[{number}].clips" + (f"[{index}]" if given else "")
                raise SceneFormatError(scene.path, where, str(failure)) from None
        instances = spec.instances()
        try:
            stage.add_character(
                model,
                clips,
                positions=instances.positions,
                clip_index=instances.clip_index,
                time_offsets=instances.time_offsets,
                speeds=instances.speeds,
                tints=instances.colors,
                scale=spec.scale,
                source=f"{scene.path}: characters[{number}]",
            )
        except InvalidArgumentError as failure:  # clips that do not fit the model: say where
            where = (
                f"characters[{number}].clips"
                if failure.field in ("clip", "clips")
                else f"characters[{number}]"
            )
            raise SceneFormatError(scene.path, where, str(failure)) from None
    return stage


def default_scene_path() -> Path:
    """The built-in default scene file."""
    return asset_path(DEFAULT_SCENE)


#: The loop mode of a model's own clips (glTF, BVH): they hold their end poses, so playback
#: repeats them (three.js's default, ``LoopRepeat``). Clip files and scenes keep ``clip``: their
#: channels' authored extrapolation (cycle, cycle_offset root motion) decides.
MODEL_LOOP = "repeat"


def _with_loop(stage: Stage, loop: str | None, default: str) -> Stage:
    """``stage`` with loop mode ``loop`` (None: ``default``), checked."""
    stage.loop = check_loop_mode(default if loop is None else loop)
    return stage


def stage_from_file(
    path: str | os.PathLike[str] | None, clip: str | None = None, loop: str | None = None
) -> Stage:
    """A stage for a scene file, a model (glTF/BVH, one instance) or a clip file (on the robot).

    No path means the built-in default scene. ``clip`` picks a clip of a model or clip file (a
    scene names its characters' clips itself, so ``clip`` with a scene is an error). ``loop`` is
    the stage's loop mode; by default ``repeat`` for a model's own clips, else ``clip``.
    """
    name = None if path is None else str(path)
    if name is None or name.lower().endswith(".toml"):
        if clip is not None:
            raise InvalidArgumentError(
                f"a scene names its characters' clips itself; clip {clip!r} applies only to a model "
                "or clip file",
                field="clip",
            )
        scene = load_scene(default_scene_path() if name is None else name)
        return _with_loop(stage_from_scene(scene), loop, "clip")
    if file_kind(name) == "clip":
        _, clips = load_clips(name)
        model = load_model(asset_path(ROBOT))
        stage = Stage(name=Path(name).stem)
        chosen = [choose_clip(name, clips, clip)]
        stage.add_character(model, chosen, positions=np.zeros((1, 3)), source=f"{name} on {model.path}")
        return _with_loop(stage, loop, "clip")
    model, clips = load_clips(name)
    stage = Stage(name=Path(name).stem)
    # A model without clips stands still; one asked for a clip it lacks says so.
    chosen = [choose_clip(name, clips, clip)] if clips or clip is not None else []
    stage.add_character(model, chosen, positions=np.zeros((1, 3)))
    return _with_loop(stage, loop, MODEL_LOOP)


def crowd_stage(
    model_path: str | os.PathLike[str] | None,
    clip_paths: list[str],
    count: int,
    seed: int = 0,
    spacing: float | None = None,
    clip_name: str | None = None,
    loop: str | None = None,
    clips_in_turn: bool = False,
) -> Stage:
    """``count`` characters on a grid, each with its own time offset and tint, and each lane
    of the grid (the columns, or the rows where the clips walk along x) its own clip and speed
    (seeded by ``seed``; instance i and lane k draw the same ones whatever the count).

    Clips come from clip files, else the model's clip ``clip_name``, else all the model's
    clips; every clip is compiled once and shared by all the instances that play it. Each lane
    draws its clip at random (seeded), or with ``clips_in_turn`` instance i plays clip i mod the
    clip count at its own speed (one instance: the first clip from its start, untinted). Every
    character starts on its grid spot whatever its time offset (the ground its clip had carried
    it to by then is taken off, ``root_motion``), so walkers in a lane, at one speed, keep their
    distance; random offsets and speeds per character had walkers start up to 3 units ahead and
    walk into each other. ``loop`` as for ``stage_from_file``: by default ``repeat`` when the
    clips are the model's own (or it has none, as ``stage_from_file`` has it). ``count`` is
    1 .. ``MAX_COUNT`` (as in a scene file), ``seed`` a whole number >= 0, ``clip_paths`` a list
    of file names, ``spacing`` a positive number.
    """
    count, seed, clip_paths, spacing = _crowd_arguments(count, seed, clip_paths, spacing)
    clips_in_turn = flag(clips_in_turn, "clips_in_turn")
    model = load_model(model_path if model_path is not None else asset_path(ROBOT))
    clips: list[Clip] = []
    for path in clip_paths:
        _, found = load_clips(path)
        clips.append(choose_clip(path, found, None))
    # A model's own clips repeat, as in stage_from_file; so does a model with none (the window
    # said "loop clip" in view and "loop repeat" in play for the same still model).
    own_clips = not clips and model_path is not None
    if not clips and clip_name is not None:
        clips = [choose_clip(model.path, model.clips, clip_name)]
    if not clips:
        clips = list(model.clips.values())
    if not clips and model_path is None:
        clips = [choose_clip(p, load_clips(p)[1], None) for p in _robot_clips()]
    # One stream per attribute, so that instance i keeps its clip, offset, speed and tint
    # whatever the count (one shared stream shifted every later attribute with it).
    clip_rng, offset_rng, speed_rng, tint_rng = (
        np.random.default_rng(stream) for stream in np.random.SeedSequence(seed).spawn(4)
    )
    spacing = spacing if spacing is not None else crowd_spacing(model)
    mode = check_loop_mode(loop if loop is not None else MODEL_LOOP if own_clips else "clip")
    stage = Stage(name="crowd")
    sources = ", ".join(str(path) for path in clip_paths)  # clip files on another model: both named
    try:
        positions, clip_index, offsets, speeds, tints = _crowd_layout(
            model, clips, count, spacing, mode, (clip_rng, offset_rng, speed_rng, tint_rng), clips_in_turn
        )
        stage.add_character(
            model,
            clips,
            positions=positions,
            clip_index=clip_index,
            time_offsets=offsets,
            speeds=speeds,
            tints=tints,
            source=f"{sources} on {model.path}" if clip_paths else None,
        )
    except InvalidArgumentError as failure:
        if not clip_paths:
            raise
        # Clip files made for another model: say which files, on which model.
        raise InvalidArgumentError(f"{sources} on {model.path}: {failure}", field="clip") from None
    stage.loop = mode
    return stage


def _crowd_arguments(
    count: object, seed: object, clip_paths: object, spacing: object
) -> tuple[int, int, list, float | None]:
    """``crowd_stage``'s count, seed, clip file list and spacing, checked before anything loads
    (a count of 0 divided by zero, a string of clip paths was read a character at a time)."""
    if not isinstance(clip_paths, list | tuple):  # a str would be read as one path per character
        raise InvalidArgumentError(
            f"clip_paths must be a list of clip file names, got {type(clip_paths).__name__}",
            field="clip_paths",
        )
    if spacing is not None:
        given = as_float_array(spacing, "spacing")
        if given.shape != () or given <= 0.0:
            raise InvalidArgumentError(
                f"spacing must be one positive number, got {spacing!r}", field="spacing"
            )
        spacing = float(given)
    return (
        whole_number(count, "count", 1, MAX_COUNT),
        whole_number(seed, "seed", 0),
        list(clip_paths),
        spacing,
    )


def _crowd_layout(
    model: Model,
    clips: list[Clip],
    count: int,
    spacing: float,
    mode: str,
    streams: tuple[np.random.Generator, ...],
    clips_in_turn: bool,
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, np.ndarray, np.ndarray]:
    """Positions, clip indices, time offsets, speeds and tints of a crowd (see ``crowd_stage``)."""
    clip_rng, offset_rng, speed_rng, tint_rng = streams
    columns = int(np.ceil(np.sqrt(count)))
    index = np.arange(count)
    positions = np.zeros((count, 3))
    positions[:, 0] = (index % columns - (columns - 1) / 2.0) * spacing
    positions[:, 2] = (index // columns - (int(np.ceil(count / columns)) - 1) / 2.0) * spacing
    # Lanes run the way the clips walk: the columns (along z), or the rows for walks along x.
    # A clip's stride is its own pass from start to end (repeat would wrap the end to the start).
    strides = [ground_displacement(model.skeleton, clip, np.array([clip.end]), "clip")[0] for clip in clips]
    widest = max(strides, key=lambda stride: float(np.abs(stride).max()), default=np.zeros(2))
    lanes = index % columns if abs(widest[1]) >= abs(widest[0]) else index // columns
    drawn = index if clips_in_turn else lanes  # who draws a speed: each character, or each lane
    if not clips:
        clip_index = None
    elif clips_in_turn:
        clip_index = index % len(clips)
    else:
        clip_index = clip_rng.integers(0, len(clips), int(lanes.max()) + 1)[lanes]
    longest = max((c.duration for c in clips), default=1.0) or 1.0
    offsets = offset_rng.uniform(0.0, longest, count)
    speeds = speed_rng.uniform(0.85, 1.15, int(drawn.max()) + 1)[drawn]
    tints = np.concatenate([tint_rng.uniform(0.55, 1.0, (count, 3)), np.ones((count, 1))], axis=1)
    if (
        clips_in_turn and count == 1
    ):  # one model viewed: its first clip from the start, untinted, as render plays it
        offsets, speeds, tints = np.zeros(1), np.ones(1), np.ones((1, 4))
    for number, clip in enumerate(clips):  # everyone on their spot at t = 0
        members = np.flatnonzero(clip_index == number)
        positions[np.ix_(members, [0, 2])] -= ground_displacement(
            model.skeleton, clip, offsets[members], mode
        )
    return positions, clip_index, offsets, speeds, tints


def crowd_spacing(model: Model) -> float:
    """Grid spacing for a crowd of ``model``: 0.9 of its skeleton's extent (room to move), and
    at least 1.2 times the footprint of what it draws at rest (x or z), so that models whose
    nodes sit close together (a box, a fox's bones) do not overlap."""
    extent = np.ptp(model.skeleton.rest_world()[:, :3, 3], axis=0).max() if model.skeleton.count > 1 else 1.0
    alone = Stage()
    alone.add_character(model, [], positions=np.zeros((1, 3)))
    low, high = alone.bounds(np.zeros(1))
    footprint = max(float(high[0] - low[0]), float(high[2] - low[2]))
    return max(float(extent) * 0.9, footprint * 1.2, 1e-3)


def _robot_clips() -> list[str]:
    """The built-in robot's clip files."""
    return [str(asset_path("clips/robot_walk.clip.json")), str(asset_path("clips/robot_wave.clip.json"))]
