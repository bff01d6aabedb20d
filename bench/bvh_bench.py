"""Benchmark: reading a long BVH capture's motion in bulk (compiled) vs a loop per row (``float()``).

Builds a capture of about 70 000 rows (ten minutes at 120 fps) by repeating the motion rows of
the walk in ``../shared/samples/bvh``, then times, best of several runs: the motion rows read
by the loader's bulk reader (``_motion_rows``) and by a loop of ``str.split`` and ``float()``
per row into an ``array('d')``, what the loader did for every row before (without its checks,
so a floor under its time); the whole ``parse_bvh``; and ``load_bvh`` (parse plus the skeleton
and the clip's tracks) of the capture, what it spends after ``parse_bvh``, and of the walk itself
(1 064 frames, where the calls per joint weigh more than the numbers). It checks that the
bulk reader, the loop and the loader's row-by-row fallback (``bulk=False``) give the same values
bit for bit (exit status 1 if not) and reports the peak memory ``parse_bvh`` allocates per byte
of text. Timings are never asserted.

    python bench/bvh_bench.py [--rows 70000] [--json out.json] [--quick]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import tracemalloc
from array import array
from collections.abc import Callable
from pathlib import Path

import numpy as np
from common import REPO, bench_main, text_table  # also puts this checkout ahead of an installed copy

from player.loaders.bvh import _motion_rows, _split_lines, load_bvh, parse_bvh

WALK = REPO.parent / "shared" / "samples" / "bvh" / "AV_8Walk_Meredith_HVHA_Rep1.bvh"
ROWS, QUICK_ROWS = 70_000, 2_000
REPEATS, QUICK_REPEATS = 5, 2
WALK_REPEATS = 10  # load_bvh of the walk itself takes about 10 ms


def capture(rows: int) -> str:
    """The walk's hierarchy and Frame Time with its motion rows repeated to ``rows`` rows."""
    text = WALK.read_text(encoding="utf-8")
    head, motion = text.split("MOTION", 1)
    lines = _split_lines(motion)
    samples = [line for line in lines[3:] if line.strip()]
    body = [samples[index % len(samples)] for index in range(rows)]
    return "\n".join([head.rstrip("\n"), "MOTION", f"Frames: {rows}", lines[2].strip(), *body]) + "\n"


def best(call: Callable[[], object], repeats: int) -> float:
    """The shortest of ``repeats`` timed calls, in seconds (after one untimed call)."""
    call()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return min(times)


def run(quick: bool, args: argparse.Namespace) -> dict:
    """Every figure of the table, as a dict."""
    rows = QUICK_ROWS if quick else args.rows
    repeats = QUICK_REPEATS if quick else REPEATS
    text = capture(rows)
    lines = _split_lines(text)
    first = next(index for index, line in enumerate(lines) if line.lower().startswith("frame time")) + 1
    columns = len(lines[first].split())

    def bulk() -> tuple[np.ndarray, np.ndarray]:
        return _motion_rows("capture.bvh", lines, first, rows, columns)

    def per_row() -> np.ndarray:
        values = array("d")
        for line in lines[first:]:
            row = line.split()
            if row:
                values.extend(map(float, row))
        return np.frombuffer(values, dtype=np.float64)

    expected = per_row().view(np.int64)
    fallback = _motion_rows("capture.bvh", lines, first, rows, columns, bulk=False)[0]
    same = [np.array_equal(values.view(np.int64), expected) for values in (bulk()[0], fallback)]
    identical = all(same)
    bulk_s, rows_s = best(bulk, repeats), best(per_row, repeats)
    parse_s = best(lambda: parse_bvh(text, "capture.bvh"), repeats)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "capture.bvh"
        path.write_text(text, encoding="utf-8")
        load_s = best(lambda: load_bvh(path), max(1, repeats // 2))
    walk_s = best(lambda: load_bvh(WALK), WALK_REPEATS)
    tracemalloc.start()
    try:
        parse_bvh(text, "capture.bvh")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return {
        "quick": quick,
        "rows": rows,
        "columns": columns,
        "megabytes": len(text) / 1e6,
        "identical": identical,
        "bulk_s": bulk_s,
        "per_row_s": rows_s,
        "ratio": rows_s / bulk_s,
        "parse_bvh_s": parse_s,
        "load_bvh_s": load_s,
        "after_parse_s": load_s - parse_s,  # reading the file, the skeleton and the clip
        "walk_load_bvh_s": walk_s,
        "peak_bytes_per_byte": peak / len(text),
    }


def table(result: dict) -> str:
    """The plain-text report."""
    header = ["rows", "MB", "bulk s", "per row s", "ratio", "parse_bvh s", "load_bvh s", "after parse s"]
    header += ["walk load_bvh ms", "peak B/B"]
    row = [
        f"{result['rows']}",
        f"{result['megabytes']:.1f}",
        f"{result['bulk_s']:.3f}",
        f"{result['per_row_s']:.3f}",
        f"{result['ratio']:.1f}x",
        f"{result['parse_bvh_s']:.3f}",
        f"{result['load_bvh_s']:.3f}",
        f"{result['after_parse_s']:.3f}",
        f"{1e3 * result['walk_load_bvh_s']:.2f}",
        f"{result['peak_bytes_per_byte']:.2f}",
    ]
    lines = text_table(header, [row])
    lines.append(
        f"motion: {result['rows']} rows x {result['columns']} values; bulk, per-row loop and "
        "row-by-row fallback " + ("identical bit for bit" if result["identical"] else "DIFFER")
    )
    return "\n".join(lines)


def options(parser: argparse.ArgumentParser) -> None:
    """The script's own option: the capture's length."""
    parser.add_argument("--rows", type=int, default=ROWS, help=f"motion rows (default {ROWS})")


def main(argv: list[str] | None = None) -> int:
    """Command line entry: run, print the table, write JSON; exit status 1 if the readers differ."""
    return bench_main(
        argv,
        __doc__.splitlines()[0],
        f"{QUICK_ROWS} rows, fewer runs (CI)",
        run,
        table,
        status=lambda result: 0 if result["identical"] else 1,
        arguments=options,
    )


if __name__ == "__main__":
    sys.exit(main())
