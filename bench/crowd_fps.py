"""Benchmark: the largest crowd that holds 60 fps, found by doubling the crowd, then bisecting.

Robots (the built-in ``models/robot.glb``: 40 meshes, 3 384 vertices, walking; the crowd
``player crowd`` makes) drawn headless by the project's ``Renderer``, by default at 1920x1080
with 4x MSAA. One frame = the animation (``gpu`` path: ``GpuStageAnimator.batches``, which
writes N times and dispatches the compute shaders; ``cpu`` path: ``Stage.batches``, sampling and
hierarchy in numpy and numba) + ``Renderer.render`` + ``ctx.finish()``; nothing is read back (a
window would swap instead). A crowd holds 60 fps when the 95th percentile of its frame times,
over one second of frames after a warm-up, is within 1000/60 ms. Per path the crowd doubles from
one robot until it no longer holds, then bisects between the last that held and the first that
did not. The search stops at ``--max-count`` robots or after ``--time-limit`` seconds; the answer
then reads "at least". Prints every crowd tried and the largest that held; ``--json`` writes them.
Timings are never asserted. This is the figure issue 6 asks of a machine with a real GPU; on
llvmpipe (the CPU as the GPU) it is small.

    python bench/crowd_fps.py [--size 1920x1080] [--samples 4] [--paths gpu,cpu]
                              [--max-count 1048576] [--time-limit 300] [--plot fps.png]
                              [--quick] [--json out.json]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import moderngl
import numpy as np
from common import bench_main, text_table  # also puts this checkout ahead of an installed copy
from tqdm import tqdm

from player.apps.render import frame_view
from player.errors import PlayerError
from player.rendering.context import headless_context
from player.rendering.renderer import SAMPLE_COUNTS, Renderer
from player.rendering.scene_stage import crowd_stage
from player.resources import asset_path

CLIP = "clips/robot_walk.clip.json"
FPS = 60.0
BUDGET_MS = 1000.0 / FPS
PERCENTILE = 95.0
SIZE, QUICK_SIZE = (1920, 1080), (160, 90)
SAMPLES, QUICK_SAMPLES = 4, 0
FRAMES, QUICK_FRAMES = 60, 3  # one second of frames at 60 fps
WARM_UP = 10  # frames before timing: first uses compile shaders and fill caches
BISECTIONS = 4  # after the doubling: the answer is within 1/16 of the last crowd that held
MAX_COUNT, QUICK_MAX_COUNT = 1 << 20, 4
TIME_LIMIT, QUICK_TIME_LIMIT = 300.0, 60.0
PATHS = ("gpu", "cpu")


@dataclass
class Trial:
    """One crowd measured: robots, instance rows drawn per frame, frame times (ms), verdict."""

    count: int
    instances: int
    median_ms: float
    p95_ms: float
    holds: bool


@dataclass
class Search:
    """The crowds one path tried, in order, and what they say: the answer lies in
    ``largest .. below - 1`` (``below`` None: no crowd tried failed)."""

    path: str
    trials: list[Trial] = field(default_factory=list)
    largest: int | None = None  # the largest crowd that held (None: none did)
    below: int | None = None  # the smallest crowd that did not hold
    at_least: bool = False  # no crowd failed before the search stopped: ``largest`` is a lower bound
    stopped_by: str | None = None  # "max count", "time limit" or "error" when it stopped early
    error: str | None = None  # what went wrong ("error"), e.g. no compute shaders for the gpu path


#: Failures a crowd's measurement may end with; the search keeps what it found before.
MEASURE_ERRORS = (PlayerError, moderngl.Error, MemoryError, OSError)


def find_largest(
    measure: Callable[[int], Trial], max_count: int, bisections: int, deadline: float, clock=time.monotonic
) -> Search:
    """Double the crowd from 1 while ``measure(count).holds``, then bisect ``bisections`` times.

    Stops early at ``max_count``, when ``clock()`` passes ``deadline`` (checked after each
    crowd) or when a measurement fails (``MEASURE_ERRORS``), keeping the crowds measured.
    """
    search = Search(path="")
    good, bad = 0, None

    def tried(count: int) -> Trial | None:
        try:
            trial = measure(count)
        except MEASURE_ERRORS as failure:
            search.stopped_by = "error"
            search.error = f"{count} robots: " + " ".join(f"{type(failure).__name__}: {failure}".split())
            return None
        search.trials.append(trial)
        return trial

    count = 1
    while True:  # doubling
        trial = tried(count)
        if trial is None:
            break
        if not trial.holds:
            bad = count
            break
        good = count
        if count >= max_count or clock() > deadline:
            search.stopped_by = "max count" if count >= max_count else "time limit"
            break
        count = min(2 * count, max_count)
    for _ in range(bisections if bad is not None else 0):
        middle = (good + bad) // 2
        if middle <= good:
            break
        if clock() > deadline:
            search.stopped_by = "time limit"
            break
        trial = tried(middle)
        if trial is None:
            break
        good, bad = (middle, bad) if trial.holds else (good, middle)
    search.largest, search.below = good or None, bad
    search.at_least = bad is None and good > 0
    return search


def frame_clock(ctx, size: tuple[int, int], samples: int, path: str, frames: int) -> Callable[[int], Trial]:
    """``measure(count)``: the frame times of ``count`` walking robots on one path."""

    allowed = math.floor(frames * (1.0 - PERCENTILE / 100.0))  # slow frames a crowd that holds may have

    def measure(count: int) -> Trial:
        stage = crowd_stage(None, [str(asset_path(CLIP))], count, seed=1)
        renderer = Renderer(ctx, size, samples)
        animator = None
        try:
            if path == "gpu":
                from player.rendering.gpu_animation import GpuStageAnimator

                animator = GpuStageAnimator(renderer, stage)
            batches = stage.batches if animator is None else animator.batches
            camera, ground = frame_view(stage, [0.5], renderer.aspect)
            seconds, over = [], 0
            for frame in range(WARM_UP + frames):
                started = time.perf_counter()
                renderer.render(stage, batches(0.5 + frame / FPS), camera, ground)
                ctx.finish()
                seconds.append(time.perf_counter() - started)
                over += frame >= WARM_UP and seconds[-1] > BUDGET_MS / 1e3
                if over > allowed:  # already too many slow frames to hold: a big crowd fails fast
                    break
            error = ctx.error
            if error != "GL_NO_ERROR":
                raise PlayerError(f"{count} robots on the {path} path left {error}")
        finally:
            if animator is not None:
                animator.release()
            renderer.release()
        timed = 1e3 * np.array(seconds[WARM_UP:] or seconds[-1:])
        p95 = float(np.percentile(timed, PERCENTILE))
        instances = sum(c.count * sum(len(nodes) for _, nodes in c.mesh_nodes) for c in stage.characters)
        return Trial(count, instances, float(np.median(timed)), p95, p95 <= BUDGET_MS and over <= allowed)

    return measure


def run(quick: bool, args: argparse.Namespace) -> dict[str, object]:
    """Every path's search, the machine's GL and the settings (``--quick``: CI's), as a dict."""
    if quick:
        size, samples, max_count, limit = QUICK_SIZE, QUICK_SAMPLES, QUICK_MAX_COUNT, QUICK_TIME_LIMIT
        frames, bisections = QUICK_FRAMES, 1
    else:
        size, samples, max_count, limit = args.size, args.samples, args.max_count, args.time_limit
        frames, bisections = FRAMES, BISECTIONS
    paths = args.paths
    ctx = headless_context()
    searches = []
    try:
        gl = f"{ctx.info['GL_RENDERER']} ({ctx.info['GL_VERSION']})"
        deadline = time.monotonic() + limit
        for number, path in enumerate(paths):  # each path gets an equal share of the time left
            own_deadline = time.monotonic() + (deadline - time.monotonic()) / (len(paths) - number)
            measure = frame_clock(ctx, size, samples, path, frames)
            with tqdm(desc=f"{path} path", unit="crowd", leave=False, disable=None) as bar:

                def shown(count: int, measure=measure, bar=bar) -> Trial:
                    bar.set_postfix(robots=count)
                    trial = measure(count)
                    bar.update()
                    return trial

                search = find_largest(shown, max_count, bisections, own_deadline)
            search.path = path
            searches.append(search)
    finally:
        ctx.release()
    result = {
        "quick": quick,
        "gl_renderer": gl,
        "size": list(size),
        "samples": samples,
        "budget_ms": BUDGET_MS,
        "percentile": PERCENTILE,
        "frames": frames,
        "max_count": max_count,
        "time_limit_s": limit,
        "searches": [asdict(search) for search in searches],
    }
    if args.plot is not None:
        plot_searches(result, args.plot)
    return result


def plot_searches(result: dict[str, object], path: Path) -> None:
    """Frame time (median and p95) against crowd size per path, with the 60 fps budget, as a PNG."""
    from player.apps.plot import _pyplot

    plt = _pyplot()
    figure, axes = plt.subplots(figsize=(7.0, 4.2), dpi=120)
    try:
        for search, colour in zip(result["searches"], ("tab:blue", "tab:orange"), strict=False):
            trials = sorted(search["trials"], key=lambda trial: trial["count"])
            if not trials:
                continue
            counts = [trial["count"] for trial in trials]
            axes.plot(
                counts, [t["p95_ms"] for t in trials], "o-", color=colour, label=f"{search['path']}: p95"
            )
            axes.plot(
                counts,
                [t["median_ms"] for t in trials],
                ".:",
                color=colour,
                label=f"{search['path']}: median",
            )
            if search["largest"] is not None:
                axes.axvline(search["largest"], color=colour, alpha=0.3, linewidth=6)
        axes.axhline(result["budget_ms"], color="black", linestyle="--", label="60 fps (16.7 ms)")
        axes.set_xscale("log", base=2)
        axes.set_yscale("log")
        axes.set_xlabel("robots (40 instanced meshes each)")
        axes.set_ylabel("frame time (ms)")
        width, height = result["size"]
        axes.set_title(
            f"{result['gl_renderer'][:60]}, {width}x{height}, {result['samples']}x MSAA", fontsize=9
        )
        axes.legend(fontsize=8)
        axes.grid(True, which="both", alpha=0.3)
        figure.tight_layout()
        figure.savefig(path)
    finally:
        plt.close(figure)


def verdict(search: dict) -> str:
    """The answer of one path's search in words."""
    name, largest, below = search["path"], search["largest"], search["below"]
    stopped = search["stopped_by"]
    why = f" (stopped by the {stopped}" + (f": {search['error']}" if search["error"] else "") + ")"
    if largest is None:
        if below == 1:
            return f"{name}: not even 1 robot holds 60 fps here"
        return f"{name}: not measured{why if stopped else ''}"
    answer = f"at least {largest}" if search["at_least"] else str(largest)
    bracket = f" ({below} do not)" if below is not None and below > largest + 1 else ""
    return f"{name}: {answer} robots hold 60 fps{bracket}{why if stopped else ''}"


def table(result: dict[str, object]) -> str:
    """Every crowd tried per path, then each path's answer and the settings."""
    rows = [
        [
            s["path"],
            str(t["count"]),
            str(t["instances"]),
            f"{t['median_ms']:.2f}",
            f"{t['p95_ms']:.2f}",
            "yes" if t["holds"] else "no",
        ]
        for s in result["searches"]
        for t in s["trials"]
    ]
    lines = text_table(["path", "robots", "instances", "median ms", "p95 ms", "holds"], rows, left=1)
    lines.append("")
    lines += [verdict(s) for s in result["searches"]]
    width, height = result["size"]
    lines.append(
        f"GL: {result['gl_renderer']}; {width}x{height}, {result['samples']}x MSAA; "
        f"a crowd holds 60 fps when the p{result['percentile']:g} of {result['frames']} frames "
        f"is at most {result['budget_ms']:.1f} ms"
    )
    lines.append(
        "frame: animate (gpu: GpuStageAnimator.batches; cpu: Stage.batches) + Renderer.render + ctx.finish()"
    )
    return "\n".join(lines)


def _size(text: str) -> tuple[int, int]:
    """``WIDTHxHEIGHT`` as two positive whole numbers."""
    width, _, height = text.lower().partition("x")
    try:
        size = (int(width), int(height))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must be WIDTHxHEIGHT, got {text!r}") from None
    if min(size) < 1:
        raise argparse.ArgumentTypeError(f"size must be positive, got {text!r}")
    return size


def _paths(text: str) -> tuple[str, ...]:
    """A comma-separated list of paths, each ``gpu`` or ``cpu``."""
    paths = tuple(p.strip() for p in text.split(",") if p.strip())
    if not paths or any(p not in PATHS for p in paths):
        raise argparse.ArgumentTypeError(f"paths must be among {', '.join(PATHS)}, got {text!r}")
    return paths


def _positive(kind: type) -> Callable[[str], float]:
    """A parser of positive numbers of ``kind`` (int: whole numbers) for argparse."""
    noun = "a whole number" if kind is int else "a number"

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {noun}, got {text!r}") from None
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
        return value

    return parse


def options(parser: argparse.ArgumentParser) -> None:
    """The search's own options."""
    parser.add_argument("--size", type=_size, default=SIZE, help="WIDTHxHEIGHT (default 1920x1080)")
    parser.add_argument("--samples", type=int, choices=SAMPLE_COUNTS, default=SAMPLES, help="MSAA samples")
    parser.add_argument("--paths", type=_paths, default=PATHS, help="gpu, cpu or both (default gpu,cpu)")
    parser.add_argument("--max-count", type=_positive(int), default=MAX_COUNT, help="most robots tried")
    parser.add_argument(
        "--time-limit", type=_positive(float), default=TIME_LIMIT, help="seconds for the whole search"
    )
    parser.add_argument("--plot", type=_png, help="also draw frame time against crowd size into this .png")


def _png(text: str) -> Path:
    """An output picture's name: it must end in .png (checked before the search runs)."""
    if not text.lower().endswith(".png"):
        raise argparse.ArgumentTypeError(f"the plot is a .png file, got {text!r}")
    return Path(text)


def main(argv: list[str] | None = None) -> int:
    """Command line entry: run the searches, print them, write JSON (always exit status 0)."""
    quick = "CI: 160x90 without MSAA, 3 frames, at most 4 robots, one bisection, in place of those options"
    return bench_main(argv, __doc__.splitlines()[0], quick, run, table, arguments=options)


if __name__ == "__main__":
    sys.exit(main())
