"""Profile: where the milliseconds of one rendered crowd frame go, stage by stage.

N robots (the built-in ``models/robot.glb`` playing the walk clip on a grid, as ``player crowd``
makes them) rendered headless at 320x180 by the project's ``Renderer``. Each frame is split
into: ``sample`` (every clip group's ``Sampler.sample``), ``hierarchy`` (local transforms and
world matrices), ``batches`` (the rest of ``Stage.batches``: per-mesh instance matrices, tints,
palettes), ``submit`` (``Renderer.render``: instance data to float32, buffer writes, draw calls),
``gpu`` (``ctx.finish()``: the rasterizer finishing the frame) and ``read`` (``Renderer.read``).
The best of a few frames after a warm-up is printed per stage, with its share of the frame,
and the top functions by own time from ``cProfile`` over the CPU part of the same frames drawn
again (the timed frames run without the profiler, whose hooks slow Python code). Timings are never
asserted. Run against an older checkout (``PYTHONPATH=that/checkout``) for before/after figures.

    python bench/frame_profile.py [--quick] [--json out.json]
"""

from __future__ import annotations

import cProfile
import io
import math
import pstats
import sys
import time
from contextlib import contextmanager

from common import bench_main  # also puts this checkout ahead of an installed copy

from player.animation.binding import PoseBinding
from player.animation.sampler import Sampler
from player.apps.render import frame_view
from player.rendering.context import headless_context
from player.rendering.renderer import Renderer
from player.rendering.scene_stage import crowd_stage
from player.resources import asset_path

CLIP = "clips/robot_walk.clip.json"
SIZE = (320, 180)
SIZES, QUICK_SIZES = (100, 1_000), (100,)
FRAMES, QUICK_FRAMES = 5, 2
FPS = 60.0
STAGES = ("sample", "hierarchy", "batches", "submit", "gpu", "read")


class StageClock:
    """Wall time spent in ``Sampler.sample`` and ``PoseBinding.local_transforms``-onwards, per frame."""

    def __init__(self) -> None:
        self.seconds = {"sample": 0.0, "hierarchy": 0.0}
        self._patched: list[tuple[type, str, object]] = []

    def wrap(self, owner: type, name: str, stage: str) -> None:
        """Time every call of ``owner.name`` into ``stage``."""
        original = getattr(owner, name)

        def timed(*args, **kwargs):
            started = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                self.seconds[stage] += time.perf_counter() - started

        self._patched.append((owner, name, original))
        setattr(owner, name, timed)

    def restore(self) -> None:
        """Put the original methods back."""
        for owner, name, original in reversed(self._patched):
            setattr(owner, name, original)
        self._patched.clear()


def hierarchy_methods() -> list[tuple[type, str]]:
    """What the hierarchy stage consists of in this checkout (older ones lack the kernel)."""
    from player.animation.skeleton import Skeleton

    names = ["local_matrices", "world_matrices", "world_from_trs"]
    return [(PoseBinding, "local_transforms")] + [(Skeleton, n) for n in names if hasattr(Skeleton, n)]


@contextmanager
def clocked():
    """A ``StageClock`` timing the sampler and the hierarchy while the block runs."""
    clock = StageClock()
    clock.wrap(Sampler, "sample", "sample")
    for owner, name in hierarchy_methods():
        clock.wrap(owner, name, "hierarchy")
    try:
        yield clock
    finally:
        clock.restore()


def measure(ctx, count: int, frames: int) -> dict[str, object]:
    """Best per-stage milliseconds over ``frames`` frames (after a warm-up) for ``count`` robots."""
    stage = crowd_stage(None, [str(asset_path(CLIP))], count, seed=1)
    renderer = Renderer(ctx, SIZE)
    camera, ground = frame_view(stage, [0.5], renderer.aspect)
    best = {name: math.inf for name in STAGES}
    best_total = math.inf
    try:
        # Timed frames, the first a warm-up (first uploads); cProfile is off here: its per-call
        # hooks slowed the animation stages by 15-40 %.
        for frame in range(frames + 1):
            t = 0.5 + frame / FPS
            with clocked() as clock:
                started = time.perf_counter()
                batches = stage.batches(t)
                animated = time.perf_counter()
                renderer.render(stage, batches, camera, ground)
                submitted = time.perf_counter()
            ctx.finish()
            finished = time.perf_counter()
            renderer.read()
            read = time.perf_counter()
            if frame == 0:
                continue
            inner = clock.seconds["sample"] + clock.seconds["hierarchy"]
            parts = {
                "sample": clock.seconds["sample"],
                "hierarchy": clock.seconds["hierarchy"],
                "batches": (animated - started) - inner,
                "submit": submitted - animated,
                "gpu": finished - submitted,
                "read": read - finished,
            }
            for name, seconds in parts.items():
                best[name] = min(best[name], seconds)
            best_total = min(best_total, read - started)
        # The same frames again under cProfile, for the top functions of the CPU part.
        profile = cProfile.Profile()
        for frame in range(1, frames + 1):
            t = 0.5 + frame / FPS
            profile.enable()
            renderer.render(stage, stage.batches(t), camera, ground)
            profile.disable()
            ctx.finish()
        error = ctx.error
    finally:
        renderer.release()
    text = io.StringIO()
    pstats.Stats(profile, stream=text).sort_stats("tottime").print_stats(8)
    # the rows of the table (they start with the call count), not its "N function calls" header
    top = [
        line.strip()
        for line in text.getvalue().splitlines()
        if line.strip()[:1].isdigit() and "function calls" not in line
    ]
    return {
        "robots": count,
        "meshes": len(stage.meshes),
        "frames": frames,
        "stage_ms": {name: 1e3 * seconds for name, seconds in best.items()},
        "frame_ms": 1e3 * best_total,
        "gl_error": error,
        "top_functions": top[:8],
    }


def run(quick: bool) -> dict[str, object]:
    """Every row, and the renderer's name."""
    ctx = headless_context()
    try:
        rows = [measure(ctx, n, QUICK_FRAMES if quick else FRAMES) for n in (QUICK_SIZES if quick else SIZES)]
        renderer = f"{ctx.info['GL_RENDERER']} ({ctx.info['GL_VERSION']})"
    finally:
        ctx.release()
    return {"quick": quick, "size": list(SIZE), "renderer": renderer, "rows": rows}


def table(result: dict[str, object]) -> str:
    """Per N: ms per stage and its share of the frame, then the top functions by own time."""
    lines = []
    for row in result["rows"]:
        total = row["frame_ms"]
        lines.append(f"{row['robots']} robots ({row['meshes']} meshes on stage), best frame {total:.1f} ms:")
        for name in STAGES:
            ms = row["stage_ms"][name]
            lines.append(f"  {name:>9}  {ms:8.2f} ms  {100.0 * ms / total:5.1f} %")
        lines.append(f"  GL error after the frames: {row['gl_error']}")
        lines.append("  top functions by own time (cProfile, CPU part):")
        lines += [f"    {line}" for line in row["top_functions"]]
        lines.append("")
    lines.append(f"renderer: {result['renderer']}; {result['size'][0]}x{result['size'][1]}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Command line entry: run, print the profile, write JSON (always exit status 0)."""
    return bench_main(argv, __doc__.splitlines()[0], "only 100 robots, 2 frames (CI)", run, table)


if __name__ == "__main__":
    sys.exit(main())
