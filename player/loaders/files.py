"""Choosing a loader by file type: clip files, glTF models and BVH motion capture."""

from __future__ import annotations

import os

from player.animation.clip import Clip
from player.errors import FileReadError, InvalidArgumentError
from player.loaders.clip_file import load_clip
from player.loaders.model import Model
from player.loaders.text_file import as_path, refuse_unless_regular

CLIP_SUFFIXES = (".json",)
GLTF_SUFFIXES = (".gltf", ".glb")
BVH_SUFFIXES = (".bvh",)


def file_kind(path: str | os.PathLike[str]) -> str:
    """``clip``, ``gltf`` or ``bvh`` from the file name; other names raise ``FileReadError``
    (what is not a file name at all, ``InvalidArgumentError``)."""
    file = as_path(path)
    try:
        mode = os.stat(file).st_mode
    except OSError:
        mode = None  # missing or unreadable: the loader that reads it reports that
    if mode is not None:  # a folder or device is said to be one, whatever its name
        refuse_unless_regular(file, mode, "")
    suffix = file.suffix.lower()
    for kind, suffixes in (("clip", CLIP_SUFFIXES), ("gltf", GLTF_SUFFIXES), ("bvh", BVH_SUFFIXES)):
        if suffix in suffixes:
            return kind
    known = ", ".join(CLIP_SUFFIXES + GLTF_SUFFIXES + BVH_SUFFIXES)
    raise FileReadError(f"{path}: unsupported file type {suffix or '(none)'!r} (expected one of: {known})")


def load_model(path: str | os.PathLike[str]) -> Model:
    """Load a glTF/GLB or BVH file into a ``Model`` (skeleton, clips, meshes)."""
    kind = file_kind(path)
    if kind == "gltf":
        from player.loaders.gltf import load_gltf

        return load_gltf(path)
    if kind == "bvh":
        from player.loaders.bvh import load_bvh

        return load_bvh(path)
    raise FileReadError(f"{path}: a clip file has no model (nodes); give a .gltf, .glb or .bvh file")


def load_clips(path: str | os.PathLike[str]) -> tuple[Model | None, dict[str, Clip]]:
    """Every clip a file holds, and its model (None for a clip file)."""
    if file_kind(path) == "clip":
        clip = load_clip(path)
        return None, {clip.name: clip}
    model = load_model(path)
    return model, dict(model.clips)


def choose_clip(path: str | os.PathLike[str], clips: dict[str, Clip], name: str | None) -> Clip:
    """The clip called ``name`` (default: the first one), with an error listing the names."""
    if not clips:
        asked = "" if name is None else f" (asked for {name!r})"
        raise InvalidArgumentError(f"{path}: has no animation clips{asked}", field="clip")
    if name is None:
        return next(iter(clips.values()))
    if name not in clips:
        raise InvalidArgumentError(
            f"{path}: no clip named {name!r} (clips: {', '.join(clips)})", field="clip"
        )
    return clips[name]
