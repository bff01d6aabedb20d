"""player: a real-time keyframe animation player (curves, channels, clips, crowd sampling).

The public API: ``load_clip``, ``Clip``/``Track``, ``Channel``, ``RotationChannel``,
``Sampler`` and ``Pose``; errors derive from ``PlayerError``.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

from player.submodules import importing_getattr

_submodule = importing_getattr("player")

#: Where each public name lives. They are imported on first use (PEP 562), so that
#: ``import player`` (and the ``player`` command starting up) loads numpy, numba and the rest
#: only when needed, inside the command line's Ctrl-C handling.
_HOMES = {
    "PoseBinding": "player.animation.binding",
    "Channel": "player.animation.channel",
    "Clip": "player.animation.clip",
    "Track": "player.animation.clip",
    "CompiledClip": "player.animation.compiled_clip",
    "Pose": "player.animation.pose",
    "RotationChannel": "player.animation.rotation_channel",
    "PlaybackState": "player.animation.sampler",
    "Sampler": "player.animation.sampler",
    "Skeleton": "player.animation.skeleton",
    **dict.fromkeys(
        (
            "BvhFormatError",
            "ClipFormatError",
            "FileReadError",
            "FormatError",
            "GltfFormatError",
            "InvalidArgumentError",
            "MeshFormatError",
            "OutputExistsError",
            "PlayerError",
            "SceneFormatError",
            "TimeRangeError",
        ),
        "player.errors",
    ),
    "load_clip": "player.loaders.clip_file",
    "save_clip": "player.loaders.clip_file",
    "load_model": "player.loaders.files",
    "MeshData": "player.loaders.model",
    "Model": "player.loaders.model",
}

if TYPE_CHECKING:  # what type checkers and IDEs see
    from player.animation.binding import PoseBinding
    from player.animation.channel import Channel
    from player.animation.clip import Clip, Track
    from player.animation.compiled_clip import CompiledClip
    from player.animation.pose import Pose
    from player.animation.rotation_channel import RotationChannel
    from player.animation.sampler import PlaybackState, Sampler
    from player.animation.skeleton import Skeleton
    from player.errors import (
        BvhFormatError,
        ClipFormatError,
        FileReadError,
        FormatError,
        GltfFormatError,
        InvalidArgumentError,
        MeshFormatError,
        OutputExistsError,
        PlayerError,
        SceneFormatError,
        TimeRangeError,
    )
    from player.loaders.clip_file import load_clip, save_clip
    from player.loaders.files import load_model
    from player.loaders.model import MeshData, Model


def __getattr__(name: str) -> Any:
    """Import a public name's module on first use and cache the name here."""
    home = _HOMES.get(name)
    if home is None:  # a subpackage or module (``player.animation.fitting``), or nothing
        return _submodule(name)
    value = getattr(import_module(home), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})


__version__ = "0.1.0"

__all__ = [
    "BvhFormatError",
    "Channel",
    "Clip",
    "ClipFormatError",
    "CompiledClip",
    "FileReadError",
    "FormatError",
    "GltfFormatError",
    "InvalidArgumentError",
    "MeshData",
    "MeshFormatError",
    "Model",
    "OutputExistsError",
    "PlaybackState",
    "PlayerError",
    "Pose",
    "PoseBinding",
    "RotationChannel",
    "Sampler",
    "SceneFormatError",
    "Skeleton",
    "TimeRangeError",
    "Track",
    "load_clip",
    "load_model",
    "save_clip",
]
