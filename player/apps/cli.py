"""The ``player`` command: ``player sample CLIP --at T ...`` (more subcommands follow).

Errors in what the user gave (files, arguments) print one line on stderr and exit with 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence

import numpy as np

from player import __version__
from player.animation.sampler import Sampler
from player.errors import PlayerError
from player.loaders.clip_file import load_clip

EXIT_USAGE = 2


class UsageError(Exception):
    """A command-line argument is wrong (reported like argparse's own errors)."""


class _Parser(argparse.ArgumentParser):
    """argparse that reports a bad command line in one line instead of usage plus error."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{self.prog}: {message}")


def _time(text: str) -> float:
    """A finite number of seconds."""
    value = float(text)
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"time must be a finite number, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = _Parser(prog="player", description="Real-time keyframe animation player.")
    parser.add_argument("--version", action="version", version=f"player {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sample = commands.add_parser("sample", help="print a clip's channel values at given times as JSON")
    sample.add_argument("clip", help="a player.clip JSON file")
    sample.add_argument(
        "--at", nargs="+", type=_time, required=True, metavar="T", help="clip times in seconds"
    )
    sample.add_argument(
        "--mode",
        choices=("sequential", "random"),
        default="random",
        help="span search used (both give identical values)",
    )
    sample.set_defaults(run=run_sample)
    return parser


def _plain(values: np.ndarray) -> list:
    """Numbers as JSON-ready Python floats (rows stay lists)."""
    return values.tolist()


def run_sample(arguments: argparse.Namespace) -> int:
    """``player sample``: sample every channel of a clip at each requested time."""
    clip = load_clip(arguments.clip)
    times = np.array(arguments.at, dtype=np.float64)
    pose = Sampler(clip, len(times)).sample(times, mode=arguments.mode)
    channels = [
        {"target": track.target, "path": track.path, "values": _plain(pose.get(track.target, track.path))}
        for track in clip.tracks
    ]
    document = {"clip": clip.name, "times": _plain(times), "channels": channels}
    sys.stdout.write(json.dumps(document) + "\n")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (2 for bad input, with one stderr line)."""
    try:
        arguments = build_parser().parse_args(argv)
        return arguments.run(arguments)
    except (PlayerError, UsageError) as failure:
        message = " ".join(str(failure).split())
        print(f"player: error: {message}" if isinstance(failure, PlayerError) else message, file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("player: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
