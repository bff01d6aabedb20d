"""Benchmark: drawing an instanced crowd against one draw call per instance (CPU submit, frame time).

A real crowd: N robots (the built-in ``models/robot.glb``, 40 meshes each) playing the built-in
walk clip on a grid (``crowd_stage``), framed as ``player render`` frames a stage and drawn by
the project's ``Renderer`` into its offscreen multisampled framebuffer at 320x180. The same
batches are drawn three ways: (a) instanced, what ``Renderer.render`` does (one ``GpuMesh.draw``
per mesh with every instance), (b) one draw per instance, as a naive loop would
(``GpuMesh.draw(matrices[i:i+1], tints[i:i+1])`` for each instance: one instance-buffer write and
one draw call each, the rows converted and the material uniforms set again every call), (c) one
draw per instance as a renderer without instancing would issue them (the material set once per
mesh, the rows converted once, then one row write and one draw call per instance: the cost of
the draw calls themselves, without (b)'s Python work per call). Everything else in the frame
(clear, ground, uniforms, MSAA resolve) is the renderer's own and the same for all three. The
batches (animation) are computed before the timed part and reported apart. Per frame: the CPU
submit time (wall time of ``Renderer.render``, every GL call issued, before ``ctx.finish()``)
and the full frame time (``render`` + ``ctx.finish()``), best of a few repeats after a warm-up,
for N = 100 and 1 000; the figures are ratios per-instance / instanced and per-draw / instanced
measured in the same run. Timings are never asserted. Every way must leave ``GL_NO_ERROR`` and
give the instanced image (``Renderer.read()`` compared pixel by pixel); exit status 1 only if
one does not (a correctness failure).

    python bench/render_bench.py [--quick] [--json out.json]
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
from common import bench_main, text_table  # also puts this checkout ahead of an installed copy

from player.apps.render import frame_view
from player.rendering.context import headless_context
from player.rendering.gpu_mesh import GpuMesh, instance_data
from player.rendering.renderer import Renderer
from player.rendering.scene_stage import ROBOT, crowd_stage
from player.rendering.stage import Stage
from player.resources import asset_path

CLIP = "clips/robot_walk.clip.json"
SIZE = (320, 180)
FPS = 60.0
START = 0.5  # seconds into the walk: every robot mid-stride
SIZES, QUICK_SIZES = (100, 1_000), (100, 300)
FRAMES, QUICK_FRAMES = 3, 2
REPEATS, QUICK_REPEATS = 3, 2
#: Images "agree" when at most this fraction of pixels differ by more than TOLERANCE (0..255).
TOLERANCE, BAD_FRACTION = 8, 1e-3
WAYS = ("instanced", "per_instance", "per_draw")
#: GL_RENDERER substrings of CPU rasterizers (the table says what that means for the figures).
SOFTWARE = ("llvmpipe", "softpipe", "swrast", "lavapipe")


class CountingMesh:
    """Stands in for a ``GpuMesh`` in ``Renderer.render``: counts draws, optionally one per instance.

    ``way`` is one of ``WAYS``: ``instanced`` (one call), ``per_instance`` (``GpuMesh.draw`` of
    one instance at a time) or ``per_draw`` (what a renderer without instancing does: the
    material set once per mesh and the rows converted once, then per instance one row write and
    one draw call; skinned or morphed meshes fall back to ``per_instance``).
    """

    def __init__(self, gpu: GpuMesh, way: str) -> None:
        self.gpu = gpu
        self.mesh = gpu.mesh  # what the renderer reads (alpha mode, sidedness)
        self.way = way
        self.draws = 0

    def draw(
        self,
        matrices: np.ndarray,
        tints: np.ndarray,
        palette: np.ndarray | None = None,
        morph_weights: np.ndarray | None = None,
    ) -> None:
        """All instances in one call, or a loop of single-instance calls."""
        if self.way == "instanced":
            self.draws += len(matrices) > 0
            self.gpu.draw(matrices, tints, palette, morph_weights)
            return
        gpu = self.gpu
        if self.way == "per_draw" and palette is None and not gpu.morph_count and len(matrices):
            rows, row_tints = instance_data(matrices, tints)
            gpu.reserve(1)
            gpu.bind_material()
            for i in range(len(rows)):
                gpu.instances.write(rows[i].tobytes())
                gpu.tints.write(row_tints[i].tobytes())
                gpu.vao.render(instances=1)
            gpu.rows_version += 1
            self.draws += len(matrices)
            return
        for i in range(len(matrices)):
            self.gpu.draw(
                matrices[i : i + 1],
                tints[i : i + 1],
                None if palette is None else palette[i : i + 1],
                None if morph_weights is None else morph_weights[i : i + 1],
            )
        self.draws += len(matrices)


class BenchRenderer(Renderer):
    """The project's renderer, its meshes wrapped to count draws and, if asked, draw per instance."""

    way = "instanced"
    wrapped: list[CountingMesh]

    def _gpu_mesh(self, stage: Stage, index: int) -> CountingMesh:
        wrapper = CountingMesh(super()._gpu_mesh(stage, index), self.way)
        self.wrapped.append(wrapper)
        return wrapper

    def draw_frame(self, stage, batches, camera, ground, way: str) -> int:
        """``render`` one frame the chosen way; the number of draw calls it issued (ground included)."""
        self.way = way
        self.wrapped = []
        self.render(stage, batches, camera, ground)
        drawn_ground = stage.environment.ground_pattern is not None and ground is not None
        return sum(w.draws for w in self.wrapped) + int(drawn_ground)


def compare(a: np.ndarray, b: np.ndarray) -> dict[str, object]:
    """How two (H, W, 3) uint8 images differ."""
    diff = np.abs(a.astype(np.int16) - b.astype(np.int16)).max(axis=2)
    differing = int(np.count_nonzero(diff))
    bad = int(np.count_nonzero(diff > TOLERANCE))
    return {
        "identical": differing == 0,
        "max_diff": int(diff.max()),
        "differing_pixels": differing,
        "pixels_over_tolerance": bad,
        "agree": bad <= BAD_FRACTION * diff.size,
    }


def measure(ctx, count: int, frames: int, repeats: int) -> dict[str, object]:
    """Both ways of drawing a crowd of ``count`` robots: best submit and frame ms, draws, image check."""
    stage = crowd_stage(asset_path(ROBOT), [str(asset_path(CLIP))], count)
    renderer = BenchRenderer(ctx, SIZE)
    try:
        times = START + np.arange(frames) / FPS
        camera, ground = frame_view(stage, times, renderer.aspect)
        t0 = time.perf_counter()
        frame_batches = [stage.batches(float(t)) for t in times]
        animate_ms = 1e3 * (time.perf_counter() - t0) / frames
        best = {way: {"submit": math.inf, "frame": math.inf} for way in WAYS}
        draws = dict.fromkeys(WAYS, 0)
        errors = dict.fromkeys(WAYS, "GL_NO_ERROR")
        images = {}
        for repeat in range(repeats + 1):  # the first pass is the warm-up (uploads the meshes)
            for way in WAYS:
                submit = frame = 0.0
                for batches in frame_batches:
                    ctx.finish()  # start idle: nothing of the previous frame is still pending
                    t0 = time.perf_counter()
                    draws[way] = renderer.draw_frame(stage, batches, camera, ground, way)
                    t1 = time.perf_counter()
                    ctx.finish()
                    t2 = time.perf_counter()
                    submit += t1 - t0
                    frame += t2 - t0
                if repeat:
                    best[way]["submit"] = min(best[way]["submit"], submit / frames)
                    best[way]["frame"] = min(best[way]["frame"], frame / frames)
                error = ctx.error  # reading it clears it: keep the first error seen
                if errors[way] == "GL_NO_ERROR":
                    errors[way] = error
                images[way] = renderer.read()  # the last frame, same batches both ways
        renderer.render(stage, [], camera, ground)  # the same frame without the crowd
        ctx.finish()
        empty = renderer.read()
        row: dict[str, object] = {
            "instances": count,
            "meshes": len(frame_batches[0]),
            "samples": renderer.samples,
            "animate_ms": animate_ms,
        }
        for way in WAYS:
            row[way] = {
                "draw_calls": draws[way],
                "submit_ms": 1e3 * best[way]["submit"],
                "frame_ms": 1e3 * best[way]["frame"],
                "gl_error": errors[way],
            }
        for key, way in (("ratio", "per_instance"), ("ratio_per_draw", "per_draw")):
            row[key] = {
                figure: row[way][f"{figure}_ms"] / row["instanced"][f"{figure}_ms"]
                for figure in ("submit", "frame")
            }
        extra_draws = draws["per_instance"] - draws["instanced"]
        for key, way in (
            ("extra_submit_us_per_draw", "per_instance"),
            ("extra_submit_us_per_lean_draw", "per_draw"),
        ):
            extra_ms = row[way]["submit_ms"] - row["instanced"]["submit_ms"]
            row[key] = 1e3 * extra_ms / extra_draws if extra_draws else None
        row["image"] = compare(images["instanced"], images["per_instance"])
        row["image_per_draw"] = compare(images["instanced"], images["per_draw"])
        # pixels the crowd covers (so the agreement is about something drawn)
        row["image"]["crowd_pixels"] = int(np.count_nonzero((images["instanced"] != empty).any(axis=2)))
        row["image"]["pixels"] = int(empty.shape[0] * empty.shape[1])
        return row
    finally:
        renderer.release()


def run(quick: bool) -> dict[str, object]:
    """Every row of the table and the machine it ran on, as a dict."""
    sizes = QUICK_SIZES if quick else SIZES
    frames = QUICK_FRAMES if quick else FRAMES
    repeats = QUICK_REPEATS if quick else REPEATS
    ctx = headless_context()
    try:
        rows = [measure(ctx, n, frames, repeats) for n in sizes]
        info = {"renderer": ctx.info["GL_RENDERER"], "version": ctx.info["GL_VERSION"]}
    finally:
        ctx.release()
    ok = all(
        r["image"]["agree"]
        and r["image_per_draw"]["agree"]
        and r["image"]["crowd_pixels"] > 0
        and all(r[way]["gl_error"] == "GL_NO_ERROR" for way in WAYS)
        for r in rows
    )
    return {
        "gl_renderer": info["renderer"],
        "gl_version": info["version"],
        "size": list(SIZE),
        "samples": rows[0]["samples"],
        "model": ROBOT,
        "clip": CLIP,
        "quick": quick,
        "frames": frames,
        "repeats": repeats,
        "rows": rows,
        "correct": ok,
    }


def table(result: dict[str, object]) -> str:
    """The result as a text table plus the image check and the machine line."""
    header = (
        "N",
        "draws inst",
        "draws per-inst",
        "submit inst ms",
        "submit per-inst ms",
        "submit ratio",
        "frame inst ms",
        "frame per-inst ms",
        "frame ratio",
        "extra us/draw",
        "frame per-draw ms",
        "per-draw ratio",
        "extra us/lean draw",
        "animate ms",
    )
    rows = [
        (
            str(r["instances"]),
            str(r["instanced"]["draw_calls"]),
            str(r["per_instance"]["draw_calls"]),
            f"{r['instanced']['submit_ms']:.2f}",
            f"{r['per_instance']['submit_ms']:.2f}",
            f"{r['ratio']['submit']:.1f}x",
            f"{r['instanced']['frame_ms']:.2f}",
            f"{r['per_instance']['frame_ms']:.2f}",
            f"{r['ratio']['frame']:.1f}x",
            "-" if r["extra_submit_us_per_draw"] is None else f"{r['extra_submit_us_per_draw']:.1f}",
            f"{r['per_draw']['frame_ms']:.2f}",
            f"{r['ratio_per_draw']['frame']:.2f}x",
            "-"
            if r["extra_submit_us_per_lean_draw"] is None
            else f"{r['extra_submit_us_per_lean_draw']:.1f}",
            f"{r['animate_ms']:.2f}",
        )
        for r in result["rows"]
    ]
    lines = text_table(header, rows)
    width, height = result["size"]
    lines += [
        "",
        f"crowd: {result['model']} playing {result['clip']}, {result['rows'][0]['meshes']} meshes "
        f"per robot; {width}x{height}, {result['samples']} MSAA samples; best of {result['repeats']} "
        f"runs of {result['frames']} frames after a warm-up",
        "submit: wall time of Renderer.render (all GL calls issued); frame: render + ctx.finish(); "
        "ratio: per-instance / instanced; extra us/draw: (submit per-inst - inst) / extra draw calls; "
        "animate: Stage.batches per frame, outside the timed draw",
        "per-inst: GpuMesh.draw of one instance at a time (rows converted and the material set again per "
        "call); per-draw: as a renderer without instancing draws, the material set once per mesh and the "
        "rows converted once, then a row write and a draw call per instance (the draw-call cost itself)",
    ]
    if any(name in result["gl_renderer"].lower() for name in SOFTWARE):
        lines.append(
            "software rasterizer: vertex work runs inside the draw calls and the resolve waits for the "
            "rasterizer, so submit ~ frame time here; on a GPU submit is the CPU's share alone"
        )
    for r in result["rows"]:
        image = r["image"]
        verdict = "identical" if image["identical"] else ("agree" if image["agree"] else "DIFFER")
        lean = r["image_per_draw"]
        verdict_lean = "identical" if lean["identical"] else ("agree" if lean["agree"] else "DIFFER")
        errors = ", ".join(f"{way} {r[way]['gl_error']}" for way in WAYS)
        lines.append(
            f"N = {r['instances']}: images {verdict} (per-draw {verdict_lean}; "
            f"max diff {image['max_diff']}, "
            f"{image['differing_pixels']} pixels differ, {image['pixels_over_tolerance']} by more "
            f"than {TOLERANCE}; the crowd covers {image['crowd_pixels']} of {image['pixels']}); "
            f"GL errors: {errors}"
        )
    lines.append(f"machine: {result['gl_renderer']} ({result['gl_version']})")
    return "\n".join(line.rstrip() for line in lines)


def main(argv: list[str] | None = None) -> int:
    """Command line entry: run, print the table, write JSON; status 1 only on a wrong image or GL error."""
    return bench_main(
        argv,
        __doc__.splitlines()[0],
        "only N = 100 and 300, fewer frames (CI)",
        run,
        table,
        lambda result: 0 if result["correct"] else 1,
    )


if __name__ == "__main__":
    sys.exit(main())
