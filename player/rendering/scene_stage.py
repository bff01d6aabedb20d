"""Building stages: from a scene file, from one model or clip file, or as a crowd demo.

Models and clip files are loaded once each (a clip file used by several characters is one
compiled clip shared by all of them).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from player.animation.clip import Clip
from player.loaders.files import choose_clip, file_kind, load_clips, load_model
from player.loaders.mesh import load_mesh
from player.loaders.model import Model
from player.loaders.scene_file import Character as CharacterSpec
from player.loaders.scene_file import ClipRef, Scene, load_scene
from player.rendering.stage import Environment, Light, Stage, srgb_to_linear
from player.resources import asset_path

DEFAULT_SCENE = "scenes/default.scene.toml"
ROBOT = "models/robot.glb"


class _Cache:
    """Each file loaded once per stage build."""

    def __init__(self) -> None:
        self.files: dict[str, tuple[Model | None, dict[str, Clip]]] = {}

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
            None
            if light.direction is None
            else np.asarray(light.direction) / np.linalg.norm(light.direction),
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


def _character_model(spec: CharacterSpec, cache: _Cache) -> Model:
    """The model a character draws: its model file, or its mesh carried by a skeleton node."""
    if spec.model is not None:
        return cache.model(spec.model)
    skeleton_model = cache.model(spec.skeleton)
    node = (
        skeleton_model.skeleton.index(spec.node) if spec.node else int(skeleton_model.skeleton.levels[0][0])
    )
    meshes = load_mesh(spec.mesh)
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
    for spec in scene.characters:
        model = _character_model(spec, cache)
        clips = [cache.clip(reference) for reference in spec.clips]
        instances = spec.instances()
        stage.add_character(
            model,
            clips,
            positions=instances.positions,
            clip_index=instances.clip_index,
            time_offsets=instances.time_offsets,
            speeds=instances.speeds,
            tints=instances.colors,
            scale=spec.scale,
        )
    return stage


def default_scene_path() -> Path:
    """The built-in default scene file."""
    return asset_path(DEFAULT_SCENE)


def stage_from_file(path: str | os.PathLike[str] | None, clip: str | None = None) -> Stage:
    """A stage for a scene file, a model (glTF/BVH, one instance) or a clip file (on the robot).

    No path means the built-in default scene.
    """
    if path is None:
        return stage_from_scene(load_scene(default_scene_path()))
    name = str(path)
    if name.lower().endswith(".toml"):
        return stage_from_scene(load_scene(name))
    if file_kind(name) == "clip":
        _, clips = load_clips(name)
        model = load_model(asset_path(ROBOT))
        stage = Stage(name=Path(name).stem)
        stage.add_character(model, [choose_clip(name, clips, clip)], positions=np.zeros((1, 3)))
        return stage
    model, clips = load_clips(name)
    stage = Stage(name=Path(name).stem)
    chosen = [choose_clip(name, clips, clip)] if clips else []
    stage.add_character(model, chosen, positions=np.zeros((1, 3)))
    return stage


def crowd_stage(
    model_path: str | os.PathLike[str] | None,
    clip_paths: list[str],
    count: int,
    seed: int = 0,
    spacing: float | None = None,
    clip_name: str | None = None,
) -> Stage:
    """``count`` characters on a grid, each with its own time offset, speed and clip.

    Clips come from clip files, else the model's clip ``clip_name``, else all the model's
    clips; every clip is compiled once and shared by all the instances that play it.
    """
    model = load_model(model_path if model_path is not None else asset_path(ROBOT))
    clips: list[Clip] = []
    for path in clip_paths:
        _, found = load_clips(path)
        clips.append(choose_clip(path, found, None))
    if not clips and clip_name is not None:
        clips = [choose_clip(model.path, model.clips, clip_name)]
    if not clips:
        clips = list(model.clips.values())
    if not clips and model_path is None:
        clips = [choose_clip(p, load_clips(p)[1], None) for p in _robot_clips()]
    rng = np.random.default_rng(seed)
    extent = np.ptp(model.skeleton.rest_world()[:, :3, 3], axis=0).max() if model.skeleton.count > 1 else 1.0
    spacing = spacing if spacing is not None else max(float(extent), 1e-3) * 0.9
    columns = int(np.ceil(np.sqrt(count)))
    index = np.arange(count)
    positions = np.zeros((count, 3))
    positions[:, 0] = (index % columns - (columns - 1) / 2.0) * spacing
    positions[:, 2] = (index // columns - (int(np.ceil(count / columns)) - 1) / 2.0) * spacing
    longest = max((c.duration for c in clips), default=1.0) or 1.0
    stage = Stage(name="crowd")
    stage.add_character(
        model,
        clips,
        positions=positions,
        clip_index=rng.integers(0, max(len(clips), 1), count) if clips else None,
        time_offsets=rng.uniform(0.0, longest, count),
        speeds=rng.uniform(0.85, 1.15, count),
        tints=np.concatenate([rng.uniform(0.55, 1.0, (count, 3)), np.ones((count, 1))], axis=1),
    )
    return stage


def _robot_clips() -> list[str]:
    """The built-in robot's clip files."""
    return [str(asset_path("clips/robot_walk.clip.json")), str(asset_path("clips/robot_wave.clip.json"))]
