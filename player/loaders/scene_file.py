"""The ``player.scene`` TOML format: camera, lights, ground and crowds of characters (see docs).

``load_scene`` validates the whole file strictly (unknown fields, types, ranges, NaN/inf, enum
names, missing files) and returns frozen dataclasses with absolute paths; models and clips are
not loaded here. ``Scene.instances(i)`` expands a character entry into deterministic
per-instance arrays (positions, time offsets, speeds, clip choice, colours) from seeded RNGs.
"""

from __future__ import annotations

import math
import os
import re
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from player.errors import InvalidArgumentError, SceneFormatError
from player.loaders.text_file import (
    as_path,
    line_and_column,
    name_without,
    nested_too_deeply,
    read_text,
    too_many_digits,
)

FORMAT, VERSION = "player.scene", 1
MAX_COUNT = 100_000
#: Largest scene file read (scenes are hand-written and small; TOML parsing is slow in Python).
MAX_SCENE_BYTES = 16 << 20
#: Most parts a dotted key may have (``a.b.c`` has 3): Python's TOML reader takes time quadratic
#: in the parts, so a file of one absurdly long dotted key would otherwise hang it.
MAX_KEY_PARTS = 64
_KEY_PART = r"(?:[A-Za-z0-9_-]++|\"(?:[^\"\\\n]|\\.)*+\"|'[^'\n]*+')"
_LONG_DOTTED_KEY = re.compile(rf"(?<![A-Za-z0-9_\-\"'])(?:{_KEY_PART}[ \t]*+\.[ \t]*+){{{MAX_KEY_PARTS},}}")
DEFAULT_BACKGROUND = (0.05, 0.06, 0.08)
DEFAULT_FOV = 40.0
DEFAULT_GROUND_COLORS = ((0.30, 0.31, 0.33), (0.24, 0.25, 0.27))
DEFAULT_SPACING = 2.0
WHITE = (1.0, 1.0, 1.0, 1.0)

#: File extensions allowed per path field (lower case).
MODEL_EXTENSIONS = (".gltf", ".glb", ".bvh")
MESH_EXTENSIONS = (".obj", ".ply", ".stl", ".off", ".gltf", ".glb")
SKELETON_EXTENSIONS = (".bvh", ".gltf", ".glb")
CLIP_EXTENSIONS = (".json", ".gltf", ".glb", ".bvh")
MODEL_CLIP_PREFIX = "model:"

Vec3 = tuple[float, float, float]
Rgba = tuple[float, float, float, float]


# ---- the scene's pieces -------------------------------------------------------------------


@dataclass(frozen=True)
class Camera:
    """Vertical ``fov`` in degrees; ``None`` fields are left to automatic framing."""

    fov: float = DEFAULT_FOV
    position: Vec3 | None = None
    target: Vec3 | None = None
    near: float | None = None
    far: float | None = None


@dataclass(frozen=True)
class Light:
    """A ``directional`` light (shining along ``direction``, not necessarily unit) or ``ambient``."""

    kind: str
    color: Vec3 = (1.0, 1.0, 1.0)
    intensity: float = 1.0
    direction: Vec3 | None = None


#: Range of the camera's near and far distances (world units), and of far / near: beyond
#: them the float32 projection and the 24-bit depth buffer give an empty picture.
CLIP_DISTANCES = (1e-6, 1e9)
MAX_DEPTH_RATIO = 1e8
#: Directional lights a scene may have (the renderer's ``MAX_DIRECTIONAL_LIGHTS``).
MAX_DIRECTIONAL_LIGHTS = 4
#: The lights of a scene that has no ``[[lights]]``: a warm key light and a soft ambient fill.
DEFAULT_LIGHTS = (
    Light("directional", (1.0, 0.98, 0.95), 1.0, (-0.4, -1.0, -0.3)),
    Light("ambient", (1.0, 1.0, 1.0), 0.25),
)


#: Widest ground drawn: its far corners set the far clipping plane, and beyond ~1e6 the depth
#: buffer cannot tell the ground from what stands on it (the ground vanished at 1e8).
MAX_GROUND_SIZE = 1e5
#: Largest camera coordinate and character scale: well inside what float32 drawing holds (a
#: camera at 1e300 gave an infinite near plane, a target there a garbage picture).
MAX_COORDINATE = 1e9
MAX_SCALE = 1e6
#: Largest time offset (either side of 0, seconds: 30 years) and speed (either way) a character
#: may have: 1e308 left the render to blame "the times rendered (from 0 to 0 s)", naming no field.
MAX_TIME_OFFSET = 1e9
MAX_SPEED = 1e6
#: How close (relative to the coordinates, at least 1) camera.position and camera.target may be.
MIN_CAMERA_GAP = 1e-6
#: Brightest light: the shaders' float32 colours overflow near 3.4e38 (1e39 turned scenes black).
MAX_INTENSITY = 1e6


@dataclass(frozen=True)
class Ground:
    """A square ground plane at y = 0 of side ``size``, drawn as a ``checker`` or a ``grid``."""

    enabled: bool = True
    size: float = 40.0
    pattern: str = "checker"
    colors: tuple[Vec3, Vec3] = DEFAULT_GROUND_COLORS


@dataclass(frozen=True)
class Uniform:
    """A per-instance value drawn uniformly from [min, max] with ``numpy.random.default_rng(seed)``."""

    min: float
    max: float
    seed: int

    def sample(self, count: int) -> np.ndarray:
        """``count`` draws, the same for the same seed every time."""
        return np.random.default_rng(self.seed).uniform(self.min, self.max, count)


@dataclass(frozen=True)
class GridLayout:
    """Rows of ``columns`` (default ceil(sqrt(count))) ``spacing`` apart, centred on ``center``."""

    spacing: float = DEFAULT_SPACING
    columns: int | None = None
    center: Vec3 = (0.0, 0.0, 0.0)
    kind: str = field(default="grid", init=False)

    def positions(self, count: int) -> np.ndarray:
        """(count, 3) positions: instance i in column i % columns, row i // columns (along +z)."""
        columns = self.columns if self.columns is not None else math.ceil(math.sqrt(count))
        rows = math.ceil(count / columns)
        index = np.arange(count)
        column, row = index % columns, index // columns
        result = np.zeros((count, 3))
        result[:, 0] = (column - (columns - 1) / 2.0) * self.spacing
        result[:, 2] = (row - (rows - 1) / 2.0) * self.spacing
        return result + np.asarray(self.center)


@dataclass(frozen=True)
class RingLayout:
    """Evenly spaced on a circle of ``radius`` around ``center`` (instance 0 on the +x side)."""

    radius: float
    center: Vec3 = (0.0, 0.0, 0.0)
    kind: str = field(default="ring", init=False)

    def positions(self, count: int) -> np.ndarray:
        """(count, 3) positions at angles 2π i / count, measured from +x towards +z."""
        angle = 2.0 * np.pi * np.arange(count) / count
        result = np.zeros((count, 3))
        result[:, 0] = self.radius * np.cos(angle)
        result[:, 2] = self.radius * np.sin(angle)
        return result + np.asarray(self.center)


@dataclass(frozen=True)
class RandomLayout:
    """Uniformly scattered over a disc of ``radius`` around ``center``, from ``default_rng(seed)``."""

    radius: float
    seed: int
    center: Vec3 = (0.0, 0.0, 0.0)
    kind: str = field(default="random", init=False)

    def positions(self, count: int) -> np.ndarray:
        """(count, 3) positions; radius · sqrt(u) makes the density uniform over the disc's area."""
        draws = np.random.default_rng(self.seed).random((count, 2))
        distance = self.radius * np.sqrt(draws[:, 0])
        angle = 2.0 * np.pi * draws[:, 1]
        result = np.zeros((count, 3))
        result[:, 0] = distance * np.cos(angle)
        result[:, 2] = distance * np.sin(angle)
        return result + np.asarray(self.center)


Layout = GridLayout | RingLayout | RandomLayout


@dataclass(frozen=True)
class ClipRef:
    """Where a clip comes from: a clip file (``source="file"``) or a clip inside the model.

    ``path`` is absolute: the clip file (a ``player.clip`` JSON, or a glTF/BVH whose first clip
    is meant), or for ``source="model"`` the character's model (or skeleton) file; ``name`` is
    the clip's name inside it, ``None`` for its first clip.
    """

    source: str
    path: str
    name: str | None = None


@dataclass(frozen=True, eq=False)
class CharacterInstances:
    """Per-instance arrays of one character entry, all of length N (read-only).

    ``positions`` (N, 3) float64, ``time_offsets`` (N,), ``speeds`` (N,), ``clip_index`` (N,)
    int64 into ``Character.clips``, ``colors`` (N, 4) float64 sRGB tints in [0, 1].
    """

    positions: np.ndarray
    time_offsets: np.ndarray
    speeds: np.ndarray
    clip_index: np.ndarray
    colors: np.ndarray

    @property
    def count(self) -> int:
        """Number of instances."""
        return len(self.positions)


@dataclass(frozen=True)
class Character:
    """One ``[[characters]]`` entry: what to draw, which clips, and how its crowd is laid out.

    Exactly one of ``model`` (glTF/GLB or BVH) and ``mesh`` (with ``skeleton`` and optionally
    the ``node`` it is bound to) is set; every path is absolute. ``colors`` are cycled over
    instances (``(WHITE,)`` when the file gives no tint).
    """

    clips: tuple[ClipRef, ...]
    model: str | None = None
    mesh: str | None = None
    skeleton: str | None = None
    node: str | None = None
    clip_choice: str = "cycle"
    clip_seed: int | None = None
    count: int = 1
    layout: Layout = field(default_factory=GridLayout)
    time_offset: float | Uniform = 0.0
    speed: float | Uniform = 1.0
    colors: tuple[Rgba, ...] = (WHITE,)
    scale: float = 1.0

    @property
    def kind(self) -> str:
        """``gltf`` or ``bvh`` (a model file), or ``mesh`` (a static mesh on a skeleton)."""
        if self.model is None:
            return "mesh"
        return "bvh" if self.model.lower().endswith(".bvh") else "gltf"

    def instances(self) -> CharacterInstances:
        """Deterministic per-instance arrays: the same entry gives the same arrays every time."""
        count = self.count
        clips = len(self.clips)
        if self.clip_choice == "random":
            clip_index = np.random.default_rng(self.clip_seed).integers(0, clips, count)
        else:
            clip_index = np.arange(count) % clips
        palette = np.asarray(self.colors, dtype=np.float64).reshape(-1, 4)
        arrays = (
            self.layout.positions(count),
            _per_instance(self.time_offset, count),
            _per_instance(self.speed, count),
            clip_index.astype(np.int64),
            palette[np.arange(count) % len(palette)],
        )
        for array in arrays:
            array.setflags(write=False)
        return CharacterInstances(*arrays)


def _per_instance(value: float | Uniform, count: int) -> np.ndarray:
    """A constant or a seeded uniform draw, as a (count,) float64 array."""
    if isinstance(value, Uniform):
        return value.sample(count)
    return np.full(count, float(value))


@dataclass(frozen=True)
class Scene:
    """A loaded scene file: every path absolute, every default filled in (see docs/scene-format.md)."""

    path: str
    name: str
    characters: tuple[Character, ...]
    background: Vec3 = DEFAULT_BACKGROUND
    camera: Camera = field(default_factory=Camera)
    lights: tuple[Light, ...] = DEFAULT_LIGHTS
    ground: Ground = field(default_factory=Ground)

    def instances(self, character_index: int) -> CharacterInstances:
        """Per-instance arrays of ``characters[character_index]``."""
        if (
            isinstance(character_index, bool)
            or not isinstance(character_index, int | np.integer)
            or not 0 <= character_index < len(self.characters)
        ):
            raise InvalidArgumentError(
                f"character_index must be an integer in 0..{len(self.characters) - 1}, "
                f"got {character_index!r}",
                field="character_index",
            )
        return self.characters[int(character_index)].instances()


# ---- reading ------------------------------------------------------------------------------


def load_scene(path: str | os.PathLike[str]) -> Scene:
    """Read and validate a ``player.scene`` TOML file; any problem raises one located error.

    ``SceneFormatError`` names the file, the field (``characters[2].layout.spacing``) and the
    reason; a missing or unreadable scene file raises ``FileReadError``.
    """
    file = as_path(path)
    try:
        return _Reader(file).scene(_parse(file, read_text(file, SceneFormatError, MAX_SCENE_BYTES)))
    except MemoryError:
        raise SceneFormatError(str(file), "", "the file needs more memory than is available") from None


#: What a dotted key cannot be part of: comments, and string values (multi-line ones first);
#: blanked out before the search for long dotted keys, which had refused a comment or a
#: string of 64 dotted words. A quoted key part is kept, as ``x``s of its length.
_NOT_KEYS = re.compile(
    r'"""(?:[^\\]|\\[\s\S])*?"""'  # a multi-line basic string, escapes too (\""" goes on)
    r"|'''[\s\S]*?'''"  # a multi-line literal string
    r'|"(?:[^"\\\n]|\\.)*"'  # a basic string
    r"|'[^'\n]*'"  # a literal string
    r"|#[^\n]*"  # a comment
)


def _keys_only(text: str) -> str:
    """``text`` with comments and strings blanked (newlines kept, so lines still count): a
    string or comment becomes spaces, a quoted string ``x``s (it may be a key part)."""

    def blank(match: re.Match[str]) -> str:
        token = match[0]
        if token.startswith(("#", '"""', "'''")):
            return re.sub(r"[^\n]", " ", token)
        return "x" * len(token)

    return _NOT_KEYS.sub(blank, text)


def _parse(file: Path, text: str) -> dict[str, Any]:
    """The TOML document of ``text``; syntax errors name the line and column."""
    long_key = _LONG_DOTTED_KEY.search(_keys_only(text))
    if long_key is not None:
        line = text.count("\n", 0, long_key.start()) + 1
        raise SceneFormatError(
            str(file),
            f"line {line}",
            f"a dotted key with more than {MAX_KEY_PARTS} parts is nested too deeply",
        )
    try:
        return tomllib.loads(text)
    except RecursionError:
        where, reason = nested_too_deeply(_keys_only(text), "", "invalid TOML")
        raise SceneFormatError(
            str(file), where, reason.replace("nested", "arrays or tables nested")
        ) from None
    except tomllib.TOMLDecodeError as failure:
        message = str(failure)
        where = re.search(r"\(at line (\d+), column (\d+)\)$", message)
        location = f"line {where[1]} column {where[2]}" if where else ""
        if "(at end of document)" in message:
            location = "end of document"
        reason = re.sub(r"\s*\(at [^()]*\)$", "", message)
        raise SceneFormatError(str(file), location, f"invalid TOML: {reason}") from None
    except ValueError as failure:  # not a TOMLDecodeError: an integer past Python's 4300 digits
        raise SceneFormatError(str(file), *_huge_integer(text, failure)) from None


def _huge_integer(text: str, failure: ValueError) -> tuple[str, str]:
    """Where and why for an integer value of more digits than Python converts: tomllib says
    neither where nor, usefully, why (it suggested ``sys.set_int_max_str_digits()``)."""
    for match in re.finditer(r"(?:=|\[|,)\s*([+-]?\d[\d_]*)", _keys_only(text)):
        digits = sum(c.isdigit() for c in match[1])
        if digits > sys.get_int_max_str_digits():
            return line_and_column(text, match.start(1)), f"invalid TOML: {too_many_digits(digits)}"
    return "", f"invalid TOML: {failure}"


def _shown(value: int | float) -> str:
    """A number as an error shows it: an integer too long to print whole by its size."""
    if isinstance(value, int) and abs(value).bit_length() > 64:
        return f"an integer of about {int(abs(value).bit_length() * 0.30103) + 1} digits"
    return str(value)


class _Reader:
    """Validation of one parsed document; every check raises ``SceneFormatError`` at its location."""

    def __init__(self, file: Path) -> None:
        self.file = file
        self.folder = file.resolve().parent

    def fail(self, location: str, reason: str) -> SceneFormatError:
        """The error to raise for ``location`` (raised by the caller so flow stays visible)."""
        return SceneFormatError(str(self.file), location, reason)

    # -- generic checks --

    def table(
        self, value: Any, location: str, allowed: tuple[str, ...], required: tuple[str, ...] = ()
    ) -> dict[str, Any]:
        """A TOML table with only ``allowed`` keys and every ``required`` one."""
        if not isinstance(value, dict):
            raise self.fail(location or "(top level)", f"must be a table, got {_type_name(value)}")
        for key in value:
            if key not in allowed:
                raise self.fail(_join(location, key), f"unknown field (allowed: {', '.join(allowed)})")
        for key in required:
            if key not in value:
                raise self.fail(_join(location, key), "required field is missing")
        return value

    def number(
        self,
        value: Any,
        location: str,
        low: float | None = None,
        high: float | None = None,
        *,
        open_low: bool = False,
        open_high: bool = False,
    ) -> float:
        """A finite number (int or float, not bool) within the given bounds."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(location, f"must be a number, got {_type_name(value)}")
        try:
            number = float(value)
        except OverflowError:  # an integer literal of hundreds of digits
            raise self.fail(location, f"must be a finite number, got {_shown(value)}") from None
        if not math.isfinite(number):
            raise self.fail(location, f"must be a finite number, got {value}")
        if low is not None and (number < low or (open_low and number == low)):
            raise self.fail(location, f"must be {'>' if open_low else '>='} {low:g}, got {_shown(value)}")
        if high is not None and (number > high or (open_high and number == high)):
            raise self.fail(location, f"must be {'<' if open_high else '<='} {high:g}, got {_shown(value)}")
        return number

    def integer(self, value: Any, location: str, low: int, high: int | None = None) -> int:
        """An integer (not a float, not bool) in [low, high]."""
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(location, f"must be an integer, got {_type_name(value)}")
        if value < low or (high is not None and value > high):
            bound = f"between {low} and {high}" if high is not None else f">= {low}"
            raise self.fail(location, f"must be {bound}, got {_shown(value)}")
        return value

    def seed(self, value: Any, location: str) -> int:
        """A random seed: an integer >= 0."""
        return self.integer(value, location, 0)

    def string(self, value: Any, location: str) -> str:
        """A non-empty string."""
        if not isinstance(value, str):
            raise self.fail(location, f"must be a string, got {_type_name(value)}")
        if not value:
            raise self.fail(location, "must not be empty")
        return value

    def boolean(self, value: Any, location: str) -> bool:
        """``true`` or ``false``."""
        if not isinstance(value, bool):
            raise self.fail(location, f"must be true or false, got {_type_name(value)}")
        return value

    def choice(self, value: Any, location: str, names: tuple[str, ...]) -> str:
        """One of ``names``."""
        name = self.string(value, location)
        if name not in names:
            raise self.fail(location, f"unknown value {name!r} (expected one of: {', '.join(names)})")
        return name

    def array(self, value: Any, location: str) -> list[Any]:
        """A TOML array."""
        if not isinstance(value, list):
            raise self.fail(location, f"must be an array, got {_type_name(value)}")
        return value

    def vector(
        self,
        value: Any,
        location: str,
        sizes: tuple[int, ...] = (3,),
        low: float | None = None,
        high: float | None = None,
    ) -> tuple[float, ...]:
        """An array of ``sizes`` finite numbers, each within [low, high]."""
        items = self.array(value, location)
        if len(items) not in sizes:
            wanted = " or ".join(str(size) for size in sizes)
            raise self.fail(location, f"must have {wanted} numbers, got {len(items)}")
        return tuple(self.number(item, f"{location}[{i}]", low, high) for i, item in enumerate(items))

    def color(self, value: Any, location: str, sizes: tuple[int, ...] = (3,)) -> tuple[float, ...]:
        """An sRGB colour: 3 (or, where allowed, 4) numbers in [0, 1]."""
        return self.vector(value, location, sizes, 0.0, 1.0)

    def file_path(self, value: Any, location: str, extensions: tuple[str, ...] | None = None) -> str:
        """An existing file, relative to the scene's folder, as an absolute path."""
        text = self.string(value, location)
        shown = repr(text) if len(text) <= 200 else repr(text[:200]) + "..."
        if extensions is not None and not text.lower().endswith(extensions):
            raise self.fail(location, f"{shown} must be a {' / '.join(extensions)} file")
        if "\0" in text:
            raise self.fail(location, f"{shown} is not a valid file name (it holds a NUL character)")
        try:
            resolved = (self.folder / text).resolve()
            directory, regular = resolved.is_dir(), resolved.is_file()
        except (OSError, RuntimeError) as failure:
            reason = getattr(failure, "strerror", None) or failure
            raise self.fail(location, f"cannot use the path {shown}: {reason}") from None
        if directory:
            raise self.fail(location, f"{shown} is a directory, not a file ({resolved})")
        if not regular:
            exists = resolved.exists()  # a FIFO, device or socket is there, but is no file to read
            what = "not a regular file (a FIFO, device or socket)" if exists else "file not found"
            raise self.fail(location, f"{what}: {shown} ({resolved})")
        if extensions is not None and not resolved.name.lower().endswith(extensions):
            # Loaders go by the name of the file read: a link named robot.glb to a file without
            # extension had failed at the render ("unsupported file type"), naming no field.
            raise self.fail(
                location,
                f"{shown} links to {resolved}, whose name is not a {' / '.join(extensions)} file "
                "(files are read by their own names)",
            )
        return str(resolved)

    # -- the format --

    def scene(self, document: dict[str, Any]) -> Scene:
        """The whole document."""
        top = self.table(
            document,
            "",
            ("format", "version", "name", "background", "camera", "lights", "ground", "characters"),
            ("format", "version", "characters"),
        )
        if top["format"] != FORMAT:
            raise self.fail("format", f"must be {FORMAT!r}, got {top['format']!r}")
        version = top["version"]
        if isinstance(version, bool) or not isinstance(version, int):
            raise self.fail("version", f"expected the integer {VERSION}, got {version!r}")
        if version != VERSION:
            raise self.fail("version", f"unsupported version {version!r} (this reader knows {VERSION})")
        name = name_without(self.file, (".scene.toml", ".toml"))
        if "name" in top:
            name = self.string(top["name"], "name")
        background = (
            self.color(top["background"], "background") if "background" in top else DEFAULT_BACKGROUND
        )
        camera = self.camera(top["camera"]) if "camera" in top else Camera()
        lights = (
            tuple(
                self.light(item, f"lights[{i}]") for i, item in enumerate(self.array(top["lights"], "lights"))
            )
            if "lights" in top
            else DEFAULT_LIGHTS
        )
        if sum(light.kind == "directional" for light in lights) > MAX_DIRECTIONAL_LIGHTS:
            raise self.fail(
                "lights",
                f"at most {MAX_DIRECTIONAL_LIGHTS} directional lights (the renderer adds up that many)",
            )
        ground = self.ground(top["ground"]) if "ground" in top else Ground()
        entries = self.array(top["characters"], "characters")
        if not entries:
            raise self.fail("characters", "must list at least one character")
        characters, total = [], 0
        for i, item in enumerate(entries):
            characters.append(self.character(item, f"characters[{i}]"))
            total += characters[-1].count
            if total > MAX_COUNT:
                raise self.fail(
                    f"characters[{i}].count",
                    f"the scene's characters add up to more than {MAX_COUNT} instances",
                )
        return Scene(
            path=str(self.file.resolve()),
            name=name,
            characters=tuple(characters),
            background=background,  # type: ignore[arg-type]
            camera=camera,
            lights=lights,
            ground=ground,
        )

    def camera(self, value: Any) -> Camera:
        """The ``[camera]`` table."""
        table = self.table(value, "camera", ("fov", "position", "target", "near", "far"))
        fov = (
            self.number(table["fov"], "camera.fov", 1.0, 179.0, open_low=True, open_high=True)
            if "fov" in table
            else DEFAULT_FOV
        )
        reach = (-MAX_COORDINATE, MAX_COORDINATE)
        position = (
            self.vector(table["position"], "camera.position", (3,), *reach) if "position" in table else None
        )
        target = self.vector(table["target"], "camera.target", (3,), *reach) if "target" in table else None
        low, high = CLIP_DISTANCES
        near = self.number(table["near"], "camera.near", low, high) if "near" in table else None
        far = self.number(table["far"], "camera.far", low, high) if "far" in table else None
        if near is not None and far is not None and far <= near:
            raise self.fail("camera.far", f"must be greater than camera.near ({near:g}), got {far:g}")
        if near is not None and far is not None and far > near * MAX_DEPTH_RATIO:
            raise self.fail(
                "camera.far",
                f"must be at most {MAX_DEPTH_RATIO:g} x camera.near ({near:g}): the depth buffer "
                f"cannot tell such a range apart, got {far:g}",
            )
        if position is not None and target is not None:
            gap = math.dist(position, target)
            if gap <= MIN_CAMERA_GAP * max(1.0, *(abs(c) for c in (*position, *target))):
                raise self.fail(
                    "camera.target", "must differ from camera.position (by more than a millionth)"
                )
        return Camera(fov, position, target, near, far)  # type: ignore[arg-type]

    def light(self, value: Any, location: str) -> Light:
        """One ``[[lights]]`` entry."""
        table = self.table(value, location, ("kind", "direction", "color", "intensity"), ("kind",))
        kind = self.choice(table["kind"], f"{location}.kind", ("directional", "ambient"))
        direction = None
        if kind == "directional":
            if "direction" not in table:
                raise self.fail(f"{location}.direction", "required field is missing (a directional light)")
            direction = self.vector(table["direction"], f"{location}.direction")
            if not any(direction):
                raise self.fail(f"{location}.direction", "must not be the zero vector")
        elif "direction" in table:
            raise self.fail(f"{location}.direction", "only directional lights have a direction")
        color = self.color(table["color"], f"{location}.color") if "color" in table else (1.0, 1.0, 1.0)
        intensity = (
            self.number(table["intensity"], f"{location}.intensity", 0.0, MAX_INTENSITY)
            if "intensity" in table
            else 1.0
        )
        return Light(kind, color, intensity, direction)  # type: ignore[arg-type]

    def ground(self, value: Any) -> Ground:
        """The ``[ground]`` table."""
        table = self.table(value, "ground", ("enabled", "size", "pattern", "colors"))
        defaults = Ground()
        enabled = self.boolean(table["enabled"], "ground.enabled") if "enabled" in table else defaults.enabled
        size = (
            self.number(table["size"], "ground.size", 0.0, MAX_GROUND_SIZE, open_low=True)
            if "size" in table
            else defaults.size
        )
        pattern = (
            self.choice(table["pattern"], "ground.pattern", ("checker", "grid"))
            if "pattern" in table
            else defaults.pattern
        )
        colors = defaults.colors
        if "colors" in table:
            items = self.array(table["colors"], "ground.colors")
            if len(items) != 2:
                raise self.fail("ground.colors", f"must list 2 colours, got {len(items)}")
            colors = tuple(self.color(item, f"ground.colors[{i}]") for i, item in enumerate(items))  # type: ignore[assignment]
        return Ground(enabled, size, pattern, colors)

    def character(self, value: Any, location: str) -> Character:
        """One ``[[characters]]`` entry."""
        table = self.table(
            value,
            location,
            (
                "model",
                "mesh",
                "skeleton",
                "node",
                "clips",
                "clip_choice",
                "count",
                "layout",
                "time_offset",
                "speed",
                "color",
                "colors",
                "scale",
            ),
        )
        at = f"{location}."
        model = mesh = skeleton = node = None
        if "model" in table:
            for other in ("mesh", "skeleton", "node"):
                if other in table:
                    raise self.fail(at + other, "give either model, or mesh with skeleton, not both")
            model = self.file_path(table["model"], at + "model", MODEL_EXTENSIONS)
        elif "mesh" in table:
            mesh = self.file_path(table["mesh"], at + "mesh", MESH_EXTENSIONS)
            if "skeleton" not in table:
                raise self.fail(at + "skeleton", "required field is missing (a mesh is bound to a skeleton)")
            skeleton = self.file_path(table["skeleton"], at + "skeleton", SKELETON_EXTENSIONS)
            node = self.string(table["node"], at + "node") if "node" in table else None
        else:
            for other in ("skeleton", "node"):
                if other in table:
                    raise self.fail(at + other, "only a character with a mesh has a skeleton and node")
            raise self.fail(at + "model", "required field is missing (give model, or mesh with skeleton)")
        owner = model if model is not None else skeleton
        assert owner is not None
        clips = self.clips(table.get("clips"), at + "clips", owner)
        clip_choice, clip_seed = "cycle", None
        if "clip_choice" in table:
            clip_choice, clip_seed = self.clip_choice(table["clip_choice"], at + "clip_choice")
        count = self.integer(table["count"], at + "count", 1, MAX_COUNT) if "count" in table else 1
        layout: Layout = self.layout(table["layout"], at + "layout") if "layout" in table else GridLayout()
        time_offset = (
            self.spread(table["time_offset"], at + "time_offset", MAX_TIME_OFFSET)
            if "time_offset" in table
            else 0.0
        )
        speed = self.spread(table["speed"], at + "speed", MAX_SPEED) if "speed" in table else 1.0
        if "color" in table and "colors" in table:
            raise self.fail(at + "colors", "give either color or colors, not both")
        colors: tuple[Rgba, ...] = (WHITE,)
        if "color" in table:
            colors = (_rgba(self.color(table["color"], at + "color", (3, 4))),)
        elif "colors" in table:
            items = self.array(table["colors"], at + "colors")
            if not items:
                raise self.fail(at + "colors", "must list at least one colour")
            colors = tuple(
                _rgba(self.color(item, f"{at}colors[{i}]", (3, 4))) for i, item in enumerate(items)
            )
        scale = (
            self.number(table["scale"], at + "scale", 0.0, MAX_SCALE, open_low=True)
            if "scale" in table
            else 1.0
        )
        return Character(
            clips=clips,
            model=model,
            mesh=mesh,
            skeleton=skeleton,
            node=node,
            clip_choice=clip_choice,
            clip_seed=clip_seed,
            count=count,
            layout=layout,
            time_offset=time_offset,
            speed=speed,
            colors=colors,
            scale=scale,
        )

    def clips(self, value: Any, location: str, owner: str) -> tuple[ClipRef, ...]:
        """The clip list; absent means the model's first clip."""
        if value is None:
            return (ClipRef("model", owner, None),)
        items = self.array(value, location)
        if not items:
            raise self.fail(
                location, "must list at least one clip (or leave it out to use the model's first)"
            )
        refs = []
        for i, item in enumerate(items):
            text = self.string(item, f"{location}[{i}]")
            if text.startswith(MODEL_CLIP_PREFIX):
                name = text[len(MODEL_CLIP_PREFIX) :]
                if not name:
                    raise self.fail(f"{location}[{i}]", "'model:' must be followed by a clip name")
                refs.append(ClipRef("model", owner, name))
            else:
                refs.append(ClipRef("file", self.file_path(text, f"{location}[{i}]", CLIP_EXTENSIONS)))
        return tuple(refs)

    def clip_choice(self, value: Any, location: str) -> tuple[str, int | None]:
        """``"cycle"`` or ``{ kind = "random", seed = N }`` (also ``{ kind = "cycle" }``)."""
        if isinstance(value, str):
            kind = self.choice(value, location, ("cycle", "random"))
            if kind == "random":
                raise self.fail(location, 'random needs a seed: write { kind = "random", seed = 1 }')
            return kind, None
        table = self.table(value, location, ("kind", "seed"), ("kind",))
        kind = self.choice(table["kind"], f"{location}.kind", ("cycle", "random"))
        if kind == "cycle":
            if "seed" in table:
                raise self.fail(f"{location}.seed", "only random clip choice takes a seed")
            return kind, None
        if "seed" not in table:
            raise self.fail(f"{location}.seed", "required field is missing (random clip choice)")
        return kind, self.seed(table["seed"], f"{location}.seed")

    def layout(self, value: Any, location: str) -> Layout:
        """``{ kind = "grid" | "ring" | "random", ... }``."""
        if not isinstance(value, dict):
            raise self.fail(location, f"must be a table, got {_type_name(value)}")
        if "kind" not in value:
            raise self.fail(f"{location}.kind", "required field is missing")
        kind = self.choice(value["kind"], f"{location}.kind", ("grid", "ring", "random"))
        at = f"{location}."
        if kind == "grid":
            table = self.table(value, location, ("kind", "spacing", "columns", "center"))
            spacing = (
                self.number(table["spacing"], at + "spacing", 0.0, MAX_COORDINATE, open_low=True)
                if "spacing" in table
                else DEFAULT_SPACING
            )
            columns = (
                self.integer(table["columns"], at + "columns", 1, MAX_COUNT) if "columns" in table else None
            )
            return GridLayout(spacing, columns, self.center(table, at))
        if kind == "ring":
            table = self.table(value, location, ("kind", "radius", "center"), ("radius",))
            return RingLayout(
                self.number(table["radius"], at + "radius", 0.0, MAX_COORDINATE, open_low=True),
                self.center(table, at),
            )
        table = self.table(value, location, ("kind", "radius", "seed", "center"), ("radius", "seed"))
        radius = self.number(table["radius"], at + "radius", 0.0, MAX_COORDINATE, open_low=True)
        return RandomLayout(radius, self.seed(table["seed"], at + "seed"), self.center(table, at))

    def center(self, table: dict[str, Any], at: str) -> Vec3:
        """A layout's optional ``center`` (default the origin)."""
        if "center" not in table:
            return (0.0, 0.0, 0.0)
        return self.vector(table["center"], at + "center", (3,), -MAX_COORDINATE, MAX_COORDINATE)  # type: ignore[return-value]

    def spread(self, value: Any, location: str, reach: float) -> float | Uniform:
        """A number, or ``{ min, max, seed }`` for a uniform per-instance draw, within ±``reach``."""
        if not isinstance(value, dict):
            return self.number(value, location, -reach, reach)
        table = self.table(value, location, ("min", "max", "seed"), ("min", "max", "seed"))
        low = self.number(table["min"], f"{location}.min", -reach, reach)
        high = self.number(table["max"], f"{location}.max", -reach, reach)
        if low > high:
            raise self.fail(f"{location}.max", f"must be >= min ({low:g}), got {high:g}")
        return Uniform(low, high, self.seed(table["seed"], f"{location}.seed"))


def _rgba(color: tuple[float, ...]) -> Rgba:
    """RGB or RGBA as RGBA (alpha 1 when not given)."""
    return (color[0], color[1], color[2], color[3] if len(color) == 4 else 1.0)


def _join(location: str, key: str) -> str:
    """``location.key`` (just ``key`` at the top level)."""
    return f"{location}.{key}" if location else key


def _type_name(value: Any) -> str:
    """The TOML name of a parsed value's type, for error messages."""
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a float"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "a table"
    return f"a {type(value).__name__}"
