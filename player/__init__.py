"""player: a real-time keyframe animation player (curves, channels, clips, crowd sampling).

The public API: ``load_clip``, ``Clip``/``Track``, ``Channel``, ``RotationChannel``,
``Sampler`` and ``Pose``; errors derive from ``PlayerError``.
"""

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
