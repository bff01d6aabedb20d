"""player: a real-time keyframe animation player (curves, channels, clips, crowd sampling).

The public API: ``load_clip``, ``Clip``/``Track``, ``Channel``, ``RotationChannel``,
``Sampler`` and ``Pose``; errors derive from ``PlayerError``.
"""

from player.animation.channel import Channel
from player.animation.clip import Clip, Track
from player.animation.compiled_clip import CompiledClip
from player.animation.pose import Pose
from player.animation.rotation_channel import RotationChannel
from player.animation.sampler import PlaybackState, Sampler
from player.errors import (
    ClipFormatError,
    FileReadError,
    FormatError,
    InvalidArgumentError,
    PlayerError,
)
from player.loaders.clip_file import load_clip, save_clip

__version__ = "0.1.0"

__all__ = [
    "Channel",
    "Clip",
    "ClipFormatError",
    "CompiledClip",
    "FileReadError",
    "FormatError",
    "InvalidArgumentError",
    "PlaybackState",
    "PlayerError",
    "Pose",
    "RotationChannel",
    "Sampler",
    "Track",
    "load_clip",
    "save_clip",
]
