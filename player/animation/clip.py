"""A clip: named channels, each bound to a node (``target``) and a property (``path``)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from player.animation.channel import Channel
from player.animation.rotation_channel import RotationChannel
from player.animation.validation import one_time
from player.errors import InvalidArgumentError

if TYPE_CHECKING:
    from player.animation.compiled_clip import CompiledClip

#: Paths with a fixed meaning; every other path is a free scalar or vector channel.
TRANSLATION, ROTATION, SCALE = "translation", "rotation", "scale"
VECTOR3_PATHS = (TRANSLATION, SCALE)


@dataclass(frozen=True, eq=True)
class Track:
    """One channel of a clip and what it animates: ``target`` node, ``path`` property."""

    target: str
    path: str
    channel: Channel | RotationChannel

    def __post_init__(self) -> None:
        for field in ("target", "path"):
            if not isinstance(getattr(self, field), str) or not getattr(self, field):
                raise InvalidArgumentError(f"track {field} must be a non-empty string", field=field)
        if self.path == ROTATION and not isinstance(self.channel, RotationChannel):
            raise InvalidArgumentError("a rotation track needs a RotationChannel", field="path")
        if self.path != ROTATION and not isinstance(self.channel, Channel):
            raise InvalidArgumentError(f"a {self.path} track needs a Channel", field="path")
        if self.path in VECTOR3_PATHS and (self.channel.is_scalar or self.channel.dimension != 3):
            raise InvalidArgumentError(f"a {self.path} track needs 3-vector values", field="value")

    @property
    def label(self) -> str:
        """``target.path``, the way errors and listings name a track."""
        return f"{self.target}.{self.path}"


class Clip:
    """A named set of tracks, at most one per (target, path).

    ``compile()`` packs it into an immutable ``CompiledClip`` shared by every sampler that plays
    it; the packed clip is cached and rebuilt only after a channel is edited.
    """

    def __init__(self, name: str, tracks: Iterable[Track], *, start: float | None = None) -> None:
        if not isinstance(name, str):
            raise InvalidArgumentError("clip name must be a string", field="name")
        self._name = name
        self._given_start = None if start is None else one_time(start, "start")
        try:
            self._tracks: tuple[Track, ...] = tuple(tracks)
        except TypeError:
            message = f"tracks must be a sequence of Track, got {tracks!r}"
            raise InvalidArgumentError(message, field="tracks") from None
        seen: dict[tuple[str, str], int] = {}
        for index, track in enumerate(self._tracks):
            if not isinstance(track, Track):
                raise InvalidArgumentError(f"tracks[{index}] is not a Track", field="channels")
            key = (track.target, track.path)
            if key in seen:
                raise InvalidArgumentError(
                    f"channels {seen[key]} and {index} both animate {track.label}",
                    field="channels",
                    key=index,
                )
            seen[key] = index
        self._compiled: CompiledClip | None = None
        self._compiled_revisions: tuple[int, ...] = ()

    # Read-only: the packed clip is cached by its channels' revisions, so a clip whose name or
    # tracks were swapped would go on sampling the old ones (make a new Clip instead).
    @property
    def name(self) -> str:
        """The clip's name."""
        return self._name

    @property
    def tracks(self) -> tuple[Track, ...]:
        """The clip's tracks, in order (their channels may be edited; the tuple is fixed)."""
        return self._tracks

    @property
    def given_start(self) -> float | None:
        """Where playback begins when that is before every key (glTF: 0); None: the earliest key."""
        return self._given_start

    @property
    def start(self) -> float:
        """Where playback begins: the earliest key time of any track, or ``given_start`` when that
        is earlier (0 for an empty clip without one)."""
        earliest = min((track.channel.start for track in self.tracks), default=None)
        if self.given_start is None:
            return 0.0 if earliest is None else earliest
        return self.given_start if earliest is None else min(self.given_start, earliest)

    @property
    def end(self) -> float:
        """Latest key time of any track (an empty clip ends where it starts)."""
        return max((track.channel.end for track in self.tracks), default=self.start)

    @property
    def duration(self) -> float:
        """``end - start``."""
        return self.end - self.start

    def track(self, target: str, path: str) -> Track:
        """The track animating ``target``'s ``path``."""
        for track in self.tracks:
            if track.target == target and track.path == path:
                return track
        raise InvalidArgumentError(f"clip {self.name!r} has no channel for {target}.{path}", field="path")

    def compile(self) -> CompiledClip:
        """The packed, immutable form of this clip (the same object until a channel changes)."""
        from player.animation.compiled_clip import CompiledClip

        revisions = tuple(track.channel.revision for track in self.tracks)
        if self._compiled is None or revisions != self._compiled_revisions:
            self._compiled = CompiledClip(self)
            self._compiled_revisions = revisions
        return self._compiled

    def save(self, path: str, *, overwrite: bool = True) -> None:
        """Write the clip as a ``player.clip`` JSON file (see README); with ``overwrite=False``
        an existing file is kept (``OutputExistsError``), as ``save_clip`` does."""
        from player.loaders.clip_file import save_clip

        save_clip(self, path, overwrite=overwrite)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Clip):
            return NotImplemented
        return (
            self.name == other.name and self.tracks == other.tracks and self.given_start == other.given_start
        )

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"Clip({self.name!r}, {len(self.tracks)} tracks, t=[{self.start:g}, {self.end:g}])"
