"""What the benchmark scripts share: the package import, jittered key times, the command line."""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
# This checkout's package, ahead of any installed copy (which had been benchmarked instead
# wherever one was installed) but behind PYTHONPATH, which names an older checkout for
# before/after figures: sys.path is the script's folder, then PYTHONPATH, then site-packages.
# Every PYTHONPATH entry is one on sys.path, an empty one too (it stands for the current folder).
_GIVEN = os.environ.get("PYTHONPATH", "")
sys.path.insert(1 + (len(_GIVEN.split(os.pathsep)) if _GIVEN else 0), str(REPO))


def key_times(rng: np.random.Generator, keys: int, duration: float) -> np.ndarray:
    """``keys`` strictly increasing times from 0 to ``duration``, jittered around an even grid."""
    grid = np.linspace(0.0, duration, keys)
    jitter = rng.uniform(-0.3, 0.3, keys) * (duration / (keys - 1))
    jitter[[0, -1]] = 0.0
    return grid + jitter


def text_table(
    header: Sequence[str], rows: Sequence[Sequence[str]], left: int = 0, total: bool = False
) -> list[str]:
    """Lines of a plain-text table: columns padded to width (the first ``left`` columns on the
    left, the rest right-aligned), a rule under the header and, with ``total``, one above the
    last row."""
    table = [header, *rows]
    widths = [max(len(row[i]) for row in table) for i in range(len(header))]
    rule = "  ".join("-" * width for width in widths)
    lines = [
        "  ".join(cell.ljust(widths[i]) if i < left else cell.rjust(widths[i]) for i, cell in enumerate(row))
        for row in table
    ]
    lines.insert(1, rule)
    if total and rows:
        lines.insert(len(lines) - 1, rule)
    return lines


def bench_main(
    argv: list[str] | None,
    description: str,
    quick_help: str,
    run: Callable[[bool], dict],
    table: Callable[[dict], str],
    status: Callable[[dict], int] = lambda result: 0,
    arguments: Callable[[argparse.ArgumentParser], None] | None = None,
) -> int:
    """Parse ``--quick``/``--json``, run, print the table, write JSON; return ``status(result)``.

    ``arguments(parser)``, if given, adds a script's own options; ``run`` then also gets them
    (``run(quick, args)``).
    """
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--json", type=Path, help="also write the results here")
    parser.add_argument("--quick", action="store_true", help=quick_help)
    if arguments is not None:
        arguments(parser)
    args = parser.parse_args(argv)
    result = run(args.quick) if arguments is None else run(args.quick, args)
    print(table(result))
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    return status(result)
