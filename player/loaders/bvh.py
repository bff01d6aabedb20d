"""BVH motion-capture files: the joint hierarchy becomes a ``Skeleton``, the motion one ``Clip``.

Conventions: each joint's rest translation is its OFFSET and its rest rotation the identity;
Euler angles (degrees) are composed in the joint's own channel order, intrinsic (channels
``Zrotation Xrotation Yrotation`` give q = qZ · qX · qY). Position channels, on the root or on
any other joint, REPLACE the OFFSET as the node's translation (a component without a channel
keeps the OFFSET's value). A block's OFFSET and a joint's CHANNELS come before its first
child, in either order; a joint without a CHANNELS line has no channels (it stays at its
OFFSET). ``End Site`` blocks (a name after ``End Site`` on its line is ignored, as Blender
does) become leaf nodes called ``<parent>_end``
(``<parent>_end2``, ``_end3`` ... if that name is taken). Key i sits at ``i * Frame Time``;
translations are piecewise linear, rotations slerped. Keywords and channel names are matched
case-insensitively; a joint name is the rest of its line (up to a brace), so it may hold spaces.
"""

from __future__ import annotations

import os
import re
import warnings
from array import array
from dataclasses import dataclass
from itertools import islice
from pathlib import Path

import numpy as np

from player.animation.channel import Channel
from player.animation.clip import ROTATION, TRANSLATION, Clip, Track
from player.animation.rotation_channel import RotationChannel
from player.animation.skeleton import Skeleton
from player.errors import BvhFormatError, InvalidArgumentError
from player.loaders.hierarchy import MAX_DEPTH
from player.loaders.model import Model
from player.loaders.motion_numbers import CONVERTED, NEEDS_EXACT, scan_numbers
from player.loaders.text_file import MAX_TEXT_BYTES, as_path, decode_text, read_regular_file
from player.maths import quaternion as quat

__all__ = ["BvhEndSite", "BvhFile", "BvhJoint", "bone_segments", "load_bvh", "parse_bvh"]

#: The six channel names BVH allows, in the canonical spelling (matched case-insensitively).
CHANNEL_NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
_CHANNEL_LOOKUP = {name.lower(): name for name in CHANNEL_NAMES}

#: A plain decimal number (no nan/inf, no underscores, no hex), as BVH writers produce.
# One way to match each number (``\d+\.?\d*`` could split "10" as "1" "0" and made a failing
# motion row backtrack exponentially: a 42-column row ending in "nan" never finished).
_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
_INTEGER = re.compile(r"[+-]?\d+")
#: Digits an integer field (Frames, a CHANNELS count) may have; longer ones are refused unread.
_MAX_DIGITS = 18
_NON_FINITE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)
_TOKEN = re.compile(r"[{}]|[^\s{}]+")
_FRAMES = re.compile(r"frames\s*:\s*(\S*)", re.IGNORECASE)
_FRAME_TIME = re.compile(r"frame\s+time\s*:\s*(\S*)", re.IGNORECASE)
#: A whole motion row of such numbers, matched on the stripped line (a failing line is then read
#: token by token). Leading spaces in the pattern made a failing line backtrack quadratically:
#: 200 000 spaces before a bad value took two minutes to refuse.
_ROW = re.compile(rf"{_NUMBER.pattern}(?:\s+{_NUMBER.pattern})*")
#: Characters of motion text scanned at once (a longer line is scanned whole).
_CHUNK_CHARS = 1 << 20


@dataclass
class BvhJoint:
    """A ROOT or JOINT: name, parent node index (-1 for roots), OFFSET and channels in file order.

    ``first_column`` is the index of its first channel's value in a motion row; ``line`` is
    where the joint is declared. ``channels`` is ``()`` for a joint without a CHANNELS line
    (None only while the parser has not reached the end of the joint's header).
    """

    name: str
    parent: int
    line: int
    offset: np.ndarray | None = None
    channels: tuple[str, ...] | None = None
    first_column: int = 0

    def column(self, channel: str) -> int | None:
        """The motion-row column of this joint's ``channel`` (None when it has no such channel)."""
        channels = self.channels or ()
        return self.first_column + channels.index(channel) if channel in channels else None

    @property
    def rotation_order(self) -> str:
        """Axes of this joint's rotation channels in file order, e.g. ``"ZXY"`` ("" without any)."""
        return "".join(name[0] for name in self.channels or () if name.endswith("rotation"))


@dataclass
class BvhEndSite:
    """An ``End Site`` leaf: the node index of the joint it hangs from and its OFFSET."""

    parent: int
    line: int
    offset: np.ndarray | None = None


@dataclass
class BvhFile:
    """A parsed BVH file: its nodes in file order (parents first), the frame time and the motion.

    ``nodes`` holds joints and End Sites, each with the index of its parent in ``nodes``;
    ``motion`` has shape (frames, channels), one row per frame.
    """

    path: str
    nodes: list[BvhJoint | BvhEndSite]
    frame_time: float
    motion: np.ndarray

    @property
    def joints(self) -> list[BvhJoint]:
        """The ROOT and JOINT nodes, in file order."""
        return [node for node in self.nodes if isinstance(node, BvhJoint)]

    @property
    def frame_count(self) -> int:
        """Number of frames (rows of ``motion``)."""
        return self.motion.shape[0]

    @property
    def channel_count(self) -> int:
        """Values per frame: the sum of every joint's CHANNELS count."""
        return self.motion.shape[1]


class _Tokens:
    """The hierarchy's tokens with their line numbers: braces are tokens of their own.

    Lines are split into tokens only as the parser reaches them, so it stops at MOTION: the
    whole file tokenized up front (when no line is MOTION alone, as in ``MOTION 1``) held some
    twenty times the motion block in memory (880 MB for a 41 MB capture) only to refuse it.
    """

    def __init__(self, path: str, lines: list[str]) -> None:
        self.path = path
        self.lines = lines
        self.items: list[tuple[int, str]] = []
        self.read = 0  # lines tokenized so far
        self.position = 0
        self.last_line = _last_line(lines)

    def error(self, line: int, reason: str) -> BvhFormatError:
        """A format error at ``line`` of this file."""
        return BvhFormatError(self.path, f"line {line}", reason)

    def peek(self) -> tuple[int, str] | None:
        """The next token and its line, without consuming it (None at the end)."""
        while self.position >= len(self.items) and self.read < len(self.lines):
            self.read += 1
            self.items += ((self.read, token) for token in _TOKEN.findall(self.lines[self.read - 1]))
        return self.items[self.position] if self.position < len(self.items) else None

    def next(self, expected: str) -> tuple[int, str]:
        """Consume the next token; the end of the file is an error saying what was ``expected``."""
        item = self.peek()
        if item is None:
            raise self.error(self.last_line, f"the file ends where {expected} was expected")
        self.position += 1
        return item

    def number(self, what: str, line: int) -> float:
        """Consume one finite decimal number; errors point at ``line`` (the keyword's)."""
        return _parse_number(self.path, line, self.next(what)[1], what)


def _parse_number(path: str, line: int, token: str, what: str) -> float:
    """``token`` as a finite float; anything else (nan, inf, overflow, text) raises."""
    if _NUMBER.fullmatch(token):
        value = float(token)
        if np.isfinite(value):
            return value
        raise BvhFormatError(path, f"line {line}", f"{what}: {token[:40]!r} overflows (not a finite number)")
    if _NON_FINITE.fullmatch(token):
        raise BvhFormatError(path, f"line {line}", f"{what}: {token!r} is not a finite number")
    raise BvhFormatError(path, f"line {line}", f"{what}: expected a number, got {token[:40]!r}")


def _whole_number(text: str) -> int | None:
    """``text`` as an integer when it is a plain decimal integer of at most 18 digits, else None."""
    if not _INTEGER.fullmatch(text) or len(text.lstrip("+-")) > _MAX_DIGITS:
        return None
    return int(text)


def _split_lines(text: str) -> list[str]:
    """Lines as an editor numbers them (LF, CRLF or CR endings)."""
    if "\r" in text:  # two copies of the text only for files that need them
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    return text.split("\n")


def _last_line(lines: list[str]) -> int:
    """The number of the last line with any text (1 for a blank file): where end-of-file errors point."""
    return next((index + 1 for index in range(len(lines) - 1, -1, -1) if lines[index].strip()), 1)


def _describe(node: BvhJoint | BvhEndSite, nodes: list[BvhJoint | BvhEndSite]) -> str:
    """How messages name a joint or an End Site."""
    if isinstance(node, BvhJoint):
        return f"{'ROOT' if node.parent < 0 else 'JOINT'} {node.name!r}"
    return f"the End Site of {_describe(nodes[node.parent], nodes)}"


class _HierarchyParser:
    """Reads HIERARCHY up to MOTION; iterative (a stack of open blocks), so deep nesting is fine."""

    def __init__(self, tokens: _Tokens) -> None:
        self.tokens = tokens
        self.nodes: list[BvhJoint | BvhEndSite] = []
        self.stack: list[tuple[int, int]] = []  # open blocks, innermost last: (node index, '{' line)
        self.columns = 0
        self.names: dict[str, int] = {}  # joint name -> line where it is declared
        # joints given no CHANNELS by the time their header ended -> the line where it ended
        self.no_channels: dict[int, int] = {}

    def error(self, line: int, reason: str) -> BvhFormatError:
        """A format error at ``line``."""
        return self.tokens.error(line, reason)

    def describe(self, node: BvhJoint | BvhEndSite) -> str:
        """How messages name ``node``."""
        return _describe(node, self.nodes)

    def open_block(self) -> str:
        """The innermost open block, for unbalanced-brace messages."""
        index, line = self.stack[-1]
        return f"the block of {self.describe(self.nodes[index])} opened at line {line}"

    def parse(self) -> tuple[list[BvhJoint | BvhEndSite], int]:
        """Every node (file order) and the line of the MOTION keyword."""
        tokens = self.tokens
        line, token = tokens.next("HIERARCHY")
        if token.upper() != "HIERARCHY":
            raise self.error(line, f"a BVH file starts with HIERARCHY, not {token!r}")
        while tokens.peek() is not None:
            line, token = tokens.next("a keyword")
            keyword = token.upper()
            top = self.nodes[self.stack[-1][0]] if self.stack else None
            if keyword == "MOTION":
                if self.stack:
                    raise self.error(
                        line, f"unbalanced braces: MOTION inside {self.open_block()} (missing '}}')"
                    )
                if not self.nodes:
                    raise self.error(line, "the hierarchy has no ROOT joint")
                return self.nodes, line
            if token == "}":
                if top is None:
                    raise self.error(line, "unbalanced braces: '}' without a matching '{'")
                self.check_complete(self.stack[-1][0], line)
                self.stack.pop()
            elif token == "{":
                where = "outside any joint" if top is None else f"in {self.describe(top)}"
                raise self.error(line, f"unbalanced braces: unexpected '{{' {where}")
            elif keyword in ("ROOT", "JOINT", "END"):
                self.child(line, token, top)
            elif top is None:
                raise self.error(line, f"unknown keyword {token!r} (expected ROOT or MOTION)")
            elif keyword == "OFFSET":
                self.offset(line, top)
            elif keyword == "CHANNELS" and isinstance(top, BvhJoint):
                self.channels(line, top, self.stack[-1][0])
            elif keyword == "CHANNELS":
                raise self.error(line, f"{self.describe(top)} cannot have CHANNELS")
            else:
                raise self.error(line, f"unknown keyword {token!r} in {self.describe(top)}")
        if self.stack:
            raise self.error(
                tokens.last_line,
                f"unbalanced braces: the file ends inside {self.open_block()} (missing '}}')",
            )
        if not self.nodes:
            raise self.error(tokens.last_line, "the hierarchy has no ROOT joint")
        raise self.error(tokens.last_line, "no MOTION section after the hierarchy")

    def child(self, line: int, token: str, top: BvhJoint | BvhEndSite | None) -> None:
        """A ROOT, JOINT or End Site header and its opening brace."""
        keyword = token.upper()
        if keyword == "ROOT" and top is not None:
            raise self.error(line, f"ROOT inside {self.describe(top)} (a ROOT must be top-level)")
        if keyword != "ROOT" and not isinstance(top, BvhJoint):
            where = "outside any ROOT" if top is None else f"inside {self.describe(top)}"
            raise self.error(line, f"{'End Site' if keyword == 'END' else token} {where}")
        parent = self.stack[-1][0] if self.stack else -1
        if keyword == "END":
            site_line, site = self.tokens.next("'Site' after 'End'")
            if site.upper() != "SITE":
                raise self.error(site_line, f"unknown keyword 'End {site}' (expected 'End Site')")
            # Some writers name the End Site ("End Site LeftToe"); as Blender does, the name is
            # ignored (the node is called after its joint).
            while (
                (after := self.tokens.peek()) is not None and after[0] == site_line and after[1] not in "{}"
            ):
                self.tokens.next("'{'")
            node: BvhJoint | BvhEndSite = BvhEndSite(parent, line)
        else:
            node = BvhJoint(self.joint_name(token, line), parent, line)
            if node.name in self.names:
                raise self.error(
                    line, f"joint name {node.name!r} is used twice (first at line {self.names[node.name]})"
                )
            self.names[node.name] = line
        if top is not None:
            self.check_complete(self.stack[-1][0], line)
        if len(self.stack) >= MAX_DEPTH:
            raise self.error(
                line,
                f"{self.describe(node)} is nested more than {MAX_DEPTH} levels deep (the deepest "
                "hierarchy this reader accepts)",
            )
        brace_line, brace = self.tokens.next(f"'{{' after {token}")
        if brace != "{":
            raise self.error(brace_line, f"expected '{{' to open {self.describe(node)}, got {brace!r}")
        self.nodes.append(node)
        self.stack.append((len(self.nodes) - 1, brace_line))

    def joint_name(self, keyword: str, line: int) -> str:
        """The name after ROOT/JOINT: the rest of the keyword's line up to a brace.

        A name on a line of its own is refused: the next line's tokens had been taken for it,
        so ``JOINT`` above ``OFFSET 0 1 0`` made a joint called 'OFFSET 0 1 0'.
        """
        tokens = self.tokens
        parts = []
        while (following := tokens.peek()) is not None and following[0] == line and following[1] not in "{}":
            parts.append(tokens.next("a joint name")[1])
        if not parts:
            raise self.error(line, f"{keyword} without a joint name (it goes on the {keyword} line)")
        return " ".join(parts)

    def offset(self, line: int, node: BvhJoint | BvhEndSite) -> None:
        """``OFFSET x y z``, once per block (before or after the joint's CHANNELS)."""
        if node.offset is not None:
            raise self.error(line, f"{self.describe(node)} has a second OFFSET")
        what = f"OFFSET of {self.describe(node)}"
        node.offset = np.array([self.tokens.number(f"{what}, {axis}", line) for axis in "xyz"])
        after = self.tokens.peek()
        if after is not None and after[0] == line and _NUMBER.fullmatch(after[1]):
            raise self.error(line, f"{what} has more than 3 numbers")

    def channels(self, line: int, joint: BvhJoint, index: int) -> None:
        """``CHANNELS n name...``: a count 0..6, then that many distinct valid channel names.

        Once per joint, before its first child (``index`` is the joint's node index).
        """
        tokens = self.tokens
        if index in self.no_channels:
            raise self.error(
                line,
                f"the CHANNELS of {self.describe(joint)} come after its first child (line "
                f"{self.no_channels[index]}): they belong before it, with the OFFSET",
            )
        if joint.channels is not None:
            raise self.error(line, f"{self.describe(joint)} has a second CHANNELS line")
        count_line, count_text = tokens.next("the CHANNELS count")
        count = _whole_number(count_text)
        if count is None or not 0 <= count <= 6:
            raise self.error(
                count_line,
                f"CHANNELS of {self.describe(joint)}: the count must be 0..6, got {count_text[:40]!r}",
            )
        names: list[str] = []
        last_line = count_line
        for _ in range(count):
            last_line, token = tokens.next(f"{count} channel names")
            name = _CHANNEL_LOOKUP.get(token.lower())
            if name is None:
                raise self.error(
                    line,
                    f"CHANNELS {count} of {self.describe(joint)}: after {len(names)} channel name(s) comes "
                    f"{token!r}, which is not one of {', '.join(CHANNEL_NAMES)}",
                )
            if name in names:
                raise self.error(line, f"CHANNELS of {self.describe(joint)} lists {name} twice")
            names.append(name)
        after = tokens.peek()
        if after is not None and after[0] == last_line and after[1].lower() in _CHANNEL_LOOKUP:
            raise self.error(
                line, f"CHANNELS {count} of {self.describe(joint)} lists more than {count} names"
            )
        joint.channels = tuple(names)
        joint.first_column = self.columns
        self.columns += count

    def check_complete(self, index: int, line: int) -> None:
        """Node ``index``'s header ends at ``line`` (its first child or its '}'): it must have
        given its OFFSET; a joint without CHANNELS by then has none (zero motion columns)."""
        node = self.nodes[index]
        if node.offset is None:
            raise self.error(line, f"{self.describe(node)} (line {node.line}) has no OFFSET")
        if isinstance(node, BvhJoint) and node.channels is None:
            node.channels = ()
            node.first_column = self.columns
            self.no_channels[index] = line


def _header_value(
    path: str, lines: list[str], start: int, pattern: re.Pattern[str], what: str
) -> tuple[str, int]:
    """The value on the next non-blank line after line ``start``, which must read ``what``."""
    index = start
    while index < len(lines) and not lines[index].strip():
        index += 1
    if index >= len(lines):
        raise BvhFormatError(path, f"line {_last_line(lines)}", f"the file ends where '{what}' was expected")
    match = pattern.fullmatch(lines[index].strip())
    if match is None or not match.group(1):
        raise BvhFormatError(path, f"line {index + 1}", f"expected '{what}', got {lines[index].strip()!r}")
    return match.group(1), index + 1


def _parse_motion(path: str, lines: list[str], motion_line: int, columns: int) -> tuple[float, np.ndarray]:
    """Frame time and the (frames, columns) motion block after the MOTION keyword's line."""
    if len(_TOKEN.findall(lines[motion_line - 1])) != 1:
        raise BvhFormatError(path, f"line {motion_line}", "MOTION must be alone on its line")
    if columns == 0:
        raise BvhFormatError(path, f"line {motion_line}", "no joint has CHANNELS, so there is no motion")
    frames_text, frames_line = _header_value(path, lines, motion_line, _FRAMES, "Frames: N")
    frames = _whole_number(frames_text)
    if frames is None:
        what = "a whole number" if not _INTEGER.fullmatch(frames_text) else f"at most {_MAX_DIGITS} digits"
        raise BvhFormatError(
            path, f"line {frames_line}", f"Frames: expected {what}, got {frames_text[:40]!r}"
        )
    if frames <= 0:
        raise BvhFormatError(path, f"line {frames_line}", f"Frames: {frames}: the file has no motion")
    time_text, time_line = _header_value(path, lines, frames_line, _FRAME_TIME, "Frame Time: seconds")
    frame_time = _parse_number(path, time_line, time_text, "Frame Time")
    if frame_time <= 0.0:
        raise BvhFormatError(
            path, f"line {time_line}", f"Frame Time must be > 0 seconds, got {time_text[:40]}"
        )
    if frame_time < np.finfo(np.float64).tiny:  # 1 / frame_time, each span's rate, would overflow
        raise BvhFormatError(path, f"line {time_line}", f"Frame Time {time_text[:40]} is too small")
    if not np.isfinite((frames - 1) * frame_time):
        raise BvhFormatError(
            path, f"line {time_line}", f"Frame Time {time_text[:40]} times {frames} frames overflows"
        )
    values, row_lines = _motion_rows(path, lines, time_line, frames, columns)
    motion = values.reshape(frames, columns)
    bad = ~np.isfinite(motion)
    if bad.any():  # a number too large for float64 (1e999) reads as inf
        row_index, column = (int(i) for i in np.argwhere(bad)[0])
        line = int(row_lines[row_index])
        token = lines[line - 1].split()[column]
        raise BvhFormatError(
            path,
            f"line {line}",
            f"motion row {row_index + 1}: {token[:40]!r} overflows (not a finite number)",
        )
    return frame_time, motion


def _motion_rows(
    path: str,
    lines: list[str],
    first: int,
    frames: int,
    columns: int,
    bulk: bool = True,
    chunk: int = _CHUNK_CHARS,
) -> tuple[np.ndarray, np.ndarray]:
    """The motion rows in ``lines[first:]``: all their values (flat, row after row) and each
    row's line number. There must be ``frames`` rows of ``columns`` values; blank lines are skipped.

    The lines go to ``scan_numbers`` (compiled) about ``chunk`` characters at a time, so no
    Python code runs per row and the text is never split into a list of strings; numbers it
    leaves to an exact parser (more than 15 or 16 significant digits) go to numpy's. A chunk
    it cannot vouch for (text that is not ASCII, a token that is not a plain decimal number)
    is read row by row (``_rows_one_by_one``, the reference both paths match bit for bit),
    which says what is wrong and where, or reads what Python's ``float()`` takes beyond ASCII
    (other Unicode digits and spaces). Rows are counted as they come, so the announced frame
    count allocates nothing. ``bulk=False`` reads every chunk row by row (the benchmark's
    baseline and the tests' reference).
    """
    count = len(lines) - first
    lengths = np.fromiter(map(len, islice(lines, first, None)), dtype=np.int64, count=count)
    ends = np.cumsum(lengths + 1)  # characters up to the end of each line, its newline included
    del lengths
    chunks: list[np.ndarray] = []
    chunk_lines: list[np.ndarray] = []
    room = np.empty(0)  # where scan_numbers writes a chunk's numbers, reused
    rows = 0
    start = 0
    while start < count:
        base = int(ends[start - 1]) if start else 0
        stop = max(start + 1, int(np.searchsorted(ends, base + chunk, side="right")))
        lo, hi = first + start, first + stop
        text = "\n".join(lines[lo:hi])
        values = None
        if bulk and text.isascii():
            data = np.frombuffer(text.encode("ascii"), dtype=np.uint8)
            del text
            counts = np.zeros(hi - lo, dtype=np.int64)
            if room.size <= data.size // 2:
                room = np.empty(data.size // 2 + 1)  # a number and a space at least per number
            tokens, status = scan_numbers(data, counts, room)
            numbers = lo + 1 + np.flatnonzero(counts)  # the line number of each row
            sizes = counts[counts > 0]
            wrong = np.flatnonzero(sizes != columns)
            bad = min(int(wrong[0]) if len(wrong) else len(sizes), frames - rows)
            if bad < len(sizes):  # a row of the wrong size, or one too many
                line = int(numbers[bad])
                _rows_one_by_one(path, lines, lo, line - 1, rows, frames, columns)  # the rows before
                if rows + bad == frames:
                    raise _too_many_rows(path, line, frames)
                raise _wrong_size(path, line, rows + bad + 1, int(sizes[bad]), columns)
            if status == CONVERTED:
                values = room[:tokens].copy()
            elif status == NEEDS_EXACT:  # long or far-scaled numbers: numpy's exact parser
                values = _plain_values(data, tokens)
            del data
        if values is None:
            values, numbers = _rows_one_by_one(path, lines, lo, hi, rows, frames, columns)
        chunks.append(values)
        chunk_lines.append(numbers)
        rows += len(numbers)
        start = stop
    if rows < frames:
        raise BvhFormatError(
            path,
            f"line {_last_line(lines)}",
            f"Frames: {frames} announces {frames} motion rows, but the file has {rows}",
        )
    return np.concatenate(chunks), np.concatenate(chunk_lines)


def _plain_values(data: np.ndarray, expected: int) -> np.ndarray | None:
    """The ``expected`` numbers of ``data``, ASCII text that ``scan_numbers`` found to be plain
    decimal numbers and whitespace alone (so every byte up to 32 is a space), by numpy's text
    parser, which rounds as ``float()`` does; None if it does not read them all."""
    if expected == 0:
        return np.empty(0)
    space = data <= 32
    # Exactly one ',' between tokens: the parser must then end each number at a ',', so
    # "1e", "1.2.3" or "1-2" cannot pass as a shorter number (or two) as they might with
    # spaces, which it treats as optional.
    follows_token = space.copy()
    follows_token[0] = False
    follows_token[1:] &= ~space[:-1]
    compact = np.where(follows_token, np.uint8(44), data)[~space | follows_token]
    if compact[-1] == 44:
        compact = compact[:-1]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # numpy < 2.3 only warns when the text stops matching
            values = np.fromstring(compact.tobytes(), dtype=np.float64, sep=",")
    except (ValueError, DeprecationWarning):
        return None
    return values if values.size == expected else None


def _rows_one_by_one(
    path: str, lines: list[str], start: int, stop: int, rows: int, frames: int, columns: int
) -> tuple[np.ndarray, np.ndarray]:
    """The values and row line numbers of ``lines[start:stop]``, read a row at a time by
    ``float()``, after ``rows`` rows: the reference the bulk reader matches, and the one that
    says which line and value are wrong."""
    values = array("d")
    numbers: list[int] = []
    for index in range(start, stop):
        row = lines[index].split()
        if not row:
            continue
        row_number = rows + len(numbers) + 1
        if row_number > frames:
            raise _too_many_rows(path, index + 1, frames)
        numbers.append(index + 1)
        if len(row) != columns:
            raise _wrong_size(path, index + 1, row_number, len(row), columns)
        if _ROW.fullmatch(lines[index].strip()) is None:
            for token in row:
                _parse_number(path, index + 1, token, f"motion row {row_number}")
        values.extend(map(float, row))
    return np.frombuffer(values, dtype=np.float64), np.array(numbers, dtype=np.int64)


def _too_many_rows(path: str, line: int, frames: int) -> BvhFormatError:
    """The error for a row past the announced frame count."""
    return BvhFormatError(
        path, f"line {line}", f"unexpected text after the last of the {frames} motion rows (Frames: {frames})"
    )


def _wrong_size(path: str, line: int, row: int, size: int, columns: int) -> BvhFormatError:
    """The error for a motion row of ``size`` values where the CHANNELS add up to ``columns``."""
    return BvhFormatError(
        path, f"line {line}", f"motion row {row} has {size} values, but the CHANNELS add up to {columns}"
    )


def parse_bvh(text: str, path: str = "<string>") -> BvhFile:
    """Parse BVH text; every malformation raises ``BvhFormatError`` naming ``path`` and the line."""
    if not isinstance(text, str):
        raise InvalidArgumentError(f"BVH text must be a str, got {type(text).__name__}", field="text")
    if not text or text.isspace():  # (strip() would copy the whole text)
        raise BvhFormatError(path, "line 1", "the file is empty (expected HIERARCHY)")
    lines = _split_lines(text)
    nodes, motion_line = _HierarchyParser(_Tokens(path, lines)).parse()
    columns = sum(len(node.channels or ()) for node in nodes if isinstance(node, BvhJoint))
    frame_time, motion = _parse_motion(path, lines, motion_line, columns)
    return BvhFile(path, nodes, frame_time, motion)


def _skeleton(bvh: BvhFile) -> Skeleton:
    """The nodes as a ``Skeleton``: joint names as given, End Sites as ``<parent>_end`` (made unique)."""
    taken = {joint.name for joint in bvh.joints}
    names = []
    for node in bvh.nodes:
        if isinstance(node, BvhJoint):
            names.append(node.name)
            continue
        base = f"{names[node.parent]}_end"
        name, suffix = base, 2
        while name in taken:
            name, suffix = f"{base}{suffix}", suffix + 1
        taken.add(name)
        names.append(name)
    parents = [node.parent for node in bvh.nodes]
    try:
        return Skeleton(names, parents, translation=np.array([node.offset for node in bvh.nodes]))
    except InvalidArgumentError as failure:  # offsets that overflow once chained: name the line
        line = bvh.nodes[failure.key].line if failure.key is not None else 1
        raise BvhFormatError(bvh.path, f"line {line}", f"OFFSET: {failure}") from None


def _clip(bvh: BvhFile, name: str) -> Clip:
    """One clip: a linear translation track per joint with position channels, a slerp rotation
    track per joint with rotation channels; key i at ``i * frame_time``."""
    times = np.arange(bvh.frame_count) * bvh.frame_time
    tracks = []
    for joint in bvh.joints:
        try:
            # Values near the float limit overflow in the span coefficients: refused, not inf/NaN.
            with np.errstate(over="raise", invalid="raise", divide="raise", under="ignore"):
                tracks += _joint_tracks(bvh, joint, times)
        except InvalidArgumentError as failure:
            raise BvhFormatError(
                bvh.path, f"line {joint.line}", f"the motion of {joint.name!r} cannot be keyed: {failure}"
            ) from None
        except FloatingPointError as failure:
            raise BvhFormatError(
                bvh.path,
                f"line {joint.line}",
                f"the motion of {joint.name!r} cannot be keyed: its values are too large "
                f"(the curve arithmetic overflows: {failure})",
            ) from None
    return Clip(name, tracks)


def _joint_tracks(bvh: BvhFile, joint: BvhJoint, times: np.ndarray) -> list[Track]:
    """The translation track (if the joint has position channels) and rotation track (if rotations)."""
    tracks = []
    columns = [joint.column(f"{axis}position") for axis in "XYZ"]
    if any(column is not None for column in columns):
        values = np.repeat(np.asarray(joint.offset)[None], bvh.frame_count, axis=0)
        for axis, column in enumerate(columns):
            if column is not None:
                values[:, axis] = bvh.motion[:, column]
        channel = Channel(times, values, rule_in="linear", rule_out="linear")
        tracks.append(Track(joint.name, TRANSLATION, channel))
    order = joint.rotation_order
    if order:
        rotations = [joint.column(f"{letter}rotation") for letter in order]  # increasing
        if len(rotations) == 3 and rotations[2] - rotations[0] == 2:
            # Three adjacent columns (as writers put them): a view, which from_euler's deg2rad
            # reads once into a new array; copying each column out of the 72-wide rows took
            # 1.6 ms of a joint's time over 70 000 frames.
            angles = bvh.motion[:, rotations[0] : rotations[0] + 3]
        else:
            angles = np.zeros((bvh.frame_count, 3))
            for axis, column in enumerate(rotations):
                angles[:, axis] = bvh.motion[:, column]
        # Axes without a channel turn by 0, so any completion of the order is the same rotation.
        full = order + "".join(letter for letter in "XYZ" if letter not in order)
        keys = quat.from_euler(angles, full, degrees=True)
        tracks.append(Track(joint.name, ROTATION, RotationChannel(times, keys, interpolation="slerp")))
    return tracks


def _read_bvh_text(path: str | os.PathLike[str]) -> str:
    """The file's text; invalid UTF-8 is reported with the line of the bad byte, not just its offset."""
    file = Path(path)
    return decode_text(read_regular_file(file, limit=MAX_TEXT_BYTES), file, BvhFormatError, by_line=True)


def load_bvh(path: str | os.PathLike[str]) -> Model:
    """Load a BVH file as a ``Model``: the skeleton and one clip named after the file's stem.

    Malformed files raise ``BvhFormatError`` (file and line in the message); missing or
    unreadable ones ``FileReadError``.
    """
    name = str(as_path(path))
    try:
        bvh = parse_bvh(_read_bvh_text(path), name)
        skeleton = _skeleton(bvh)
        clip = _clip(bvh, Path(name).stem)
    except InvalidArgumentError as failure:
        raise BvhFormatError(name, "", str(failure)) from None
    except MemoryError:
        raise BvhFormatError(name, "", "the file needs more memory than is available") from None
    return Model(name, skeleton, {clip.name: clip})


def bone_segments(skeleton: Skeleton) -> list[tuple[int, int]]:
    """(parent, child) node index pairs, one per non-root node: the bones to draw."""
    return [(int(parent), child) for child, parent in enumerate(skeleton.parents) if parent >= 0]
