"""The exceptions the library raises on bad input, so callers can catch one documented family."""

from __future__ import annotations

import numpy as np


class PlayerError(Exception):
    """Base class of every error ``player`` raises because of bad input or a bad file."""


class InvalidArgumentError(PlayerError, ValueError):
    """An argument given through the Python API is invalid (shape, NaN/inf, unknown name, order).

    ``field`` names the offending argument (``times``, ``tangent_in`` ...) and ``key`` the key
    index where one is at fault, so file loaders can point at the same place in a file.
    """

    def __init__(self, message: str, *, field: str | None = None, key: int | None = None) -> None:
        self.field = field
        self.key = key
        super().__init__(message)

    def __reduce__(self) -> tuple:
        """Pickled (and copied) with its field and key."""
        return (_rebuild, (type(self), str(self), self.field, self.key))


class OutputExistsError(InvalidArgumentError):
    """An output file exists and replacing it was not asked for (``force=True`` for the frame
    sinks, ``overwrite=True`` for ``save_clip``; ``--force`` on the command line).

    ``situation`` says what exists (``out.png exists``), so the command line can word the way
    out in its own terms.
    """

    def __init__(self, situation: str) -> None:
        self.situation = situation
        super().__init__(
            f"{situation} and is kept (force=True, or overwrite=True for save_clip, replaces it)", field="out"
        )

    def __reduce__(self) -> tuple:
        return (type(self), (self.situation,))


class TimeRangeError(InvalidArgumentError):
    """Times so far outside the keys that extrapolating there cannot be represented in float64
    (values that overflow, more cycles than it counts, a rotation turned beyond 2**52 radians).

    ``time`` is the given time farthest from zero, when the caller that raises knows the times
    (``Sampler.sample``, ``Channel.evaluate``), else None; ``field`` is ``times``. ``source``
    says where the character it was raised for comes from, when raised while drawing one
    (``Character.source``: a model file, ``CLIP on MODEL``, ``SCENE: characters[i]``), else None;
    the message starts with it.
    """

    def __init__(self, reason: str, time: float | None = None, source: str | None = None) -> None:
        self.reason = reason
        self.time = time
        self.source = source
        where = "" if time is None else f" (the times reach {time:g} s)"
        super().__init__(("" if source is None else f"{source}: ") + reason + where, field="times")

    def __reduce__(self) -> tuple:
        return (type(self), (self.reason, self.time, self.source))

    def at(self, times: object) -> TimeRangeError:
        """This error naming the time farthest from zero among ``times``."""
        values = np.asarray(times, dtype=np.float64).reshape(-1)
        return TimeRangeError(self.reason, float(values[np.argmax(np.abs(values))]), self.source)

    def of(self, source: str) -> TimeRangeError:
        """This error naming ``source`` as where it comes from, unless it names one already (the
        innermost caller knows best)."""
        return self if self.source is not None else TimeRangeError(self.reason, self.time, source)


class FileReadError(PlayerError, OSError):
    """A file could not be read: missing, a directory or special file, unreadable, too large,
    or changed while read (text that is not valid UTF-8 is its format's error instead)."""


class FormatError(PlayerError, ValueError):
    """A file's content is malformed; the message names the file and the offending field.

    ``path`` is the file, ``location`` the field inside it (for example
    ``channels[0] (root.translation) keys[1].tangent_in``), ``reason`` what is wrong.
    """

    def __init__(self, path: str, location: str, reason: str) -> None:
        self.path = str(path)
        self.location = location
        self.reason = reason
        where = f"{self.path}: {location}: " if location else f"{self.path}: "
        super().__init__(where + reason)

    def __reduce__(self) -> tuple:
        """Pickled (and copied) from its parts (the message alone cannot rebuild it)."""
        return (type(self), (self.path, self.location, self.reason))


class ClipFormatError(FormatError):
    """A ``player.clip`` JSON file is malformed (unknown field, wrong type or size, bad keys)."""


class GltfFormatError(FormatError):
    """A glTF 2.0 file (.gltf/.glb, with its buffers) is malformed or unsupported."""


class BvhFormatError(FormatError):
    """A BVH motion-capture file is malformed."""


class SceneFormatError(FormatError):
    """A scene file is malformed (unknown field, wrong type, missing asset)."""


class MeshFormatError(FormatError):
    """A mesh file could not be read as triangles (unsupported or malformed)."""


class PlayerWarning(UserWarning):
    """Base class of the warnings ``player`` gives when it goes on without part of an input."""


class MissingFileWarning(PlayerWarning):
    """A file an input refers to (an OBJ's material library, a texture) is missing or unreadable;
    the input is loaded without it. The message names the input and each file left out."""


def _rebuild(kind: type, message: str, field: str | None, key: int | None) -> InvalidArgumentError:
    """An unpickled ``InvalidArgumentError`` (or a subclass taking the same arguments)."""
    return kind(message, field=field, key=key)
