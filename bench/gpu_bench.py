"""Benchmark: the per-frame crowd update on the CPU against the GPU compute path, same run.

The crowd of ``crowd_bench`` (a 20-joint skeleton, a clip of 20 slerp rotations and a root
translation, all cycling), N characters each at its own playhead. CPU path, as crowd_bench
measures it: ``Sampler.sample(times)`` → ``PoseBinding.gl_matrices(pose, out=rows)``, and
"+upload" writes those rows into a GL buffer (``Buffer.write``, ``ctx.finish()``).
GPU path (``player.rendering.gpu_animation``): write the N times, dispatch the compute shader
that samples every channel and runs the hierarchy into a world-matrix buffer, ``ctx.finish()``;
"+rows" writes the instance rows of a mesh drawn at every joint (what a draw reads) instead of
the world matrices.
The speedup compares the two complete updates, CPU+upload against GPU+rows: both end with the
rows a draw reads in a GL buffer. Prints ms per frame, µs per instance, the speedup, the
largest difference between the two paths' world matrices and whether the GPU path is at least
2x faster at 10 000 characters; the exit status is 1 when the world matrices or the rows differ
by more than float32 rounding (``AGREEMENT``). On a machine without a GPU the GL is Mesa's
llvmpipe (on the CPU cores). Timings are never asserted.

    python bench/gpu_bench.py [--quick] [--json out.json]
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable

import numpy as np
from common import bench_main, text_table  # also puts this checkout ahead of an installed copy
from crowd_bench import build_clip, build_skeleton

from player import Sampler
from player.animation.binding import PoseBinding
from player.errors import PlayerError
from player.rendering.stage import bone_mesh

DURATION, FPS = 2.0, 60.0
SIZES, QUICK_SIZES = (100, 1_000, 10_000), (100, 1_000)
FRAMES, QUICK_FRAMES = 10, 4
REPEATS, QUICK_REPEATS = 9, 2
TARGET_SPEEDUP, TARGET_COUNT = 2.0, 10_000


def frame_times(count: int, frames: int) -> np.ndarray:
    """Playheads (frames + 1, N): seeded offsets advancing one 60 fps frame at a time."""
    offsets = np.random.default_rng(count).uniform(0.0, DURATION, count)
    return offsets[None, :] + np.arange(frames + 1)[:, None] / FPS


def best_per_frame(steps: dict[str, Callable], times: np.ndarray, repeats: int) -> dict[str, float]:
    """Best mean seconds per frame of each ``step(frame_times)`` over ``repeats`` (after a warm-up).

    The paths take turns within each repeat, so a busy machine slows them alike.
    """
    best = dict.fromkeys(steps, math.inf)
    for repeat in range(repeats + 1):
        for name, step in steps.items():
            step(times[0])
            start = time.perf_counter()
            for frame in times[1:]:
                step(frame)
            if repeat:
                best[name] = min(best[name], (time.perf_counter() - start) / (len(times) - 1))
    return best


def measure(ctx, clip, skeleton, count: int, frames: int, repeats: int) -> dict[str, object]:
    """CPU and GPU seconds per frame for ``count`` characters, and their largest difference."""
    from player.rendering.context import shader
    from player.rendering.gpu_animation import GpuClip, GpuCrowd
    from player.rendering.gpu_mesh import GpuMesh

    times = frame_times(count, frames)
    compiled = clip.compile()
    binding = PoseBinding(skeleton, compiled)
    sampler = Sampler(compiled, count)

    rows = np.empty((count, skeleton.count, 3, 4), dtype=np.float32)  # reused, as crowd_bench does

    upload = ctx.buffer(reserve=rows.nbytes)

    def cpu_step(frame: np.ndarray) -> np.ndarray:
        return binding.gl_matrices(sampler.sample(frame), out=rows)

    def cpu_upload_step(frame: np.ndarray) -> None:
        upload.write(cpu_step(frame))
        ctx.finish()

    gpu_clip = GpuClip(ctx, clip, skeleton)
    crowd = GpuCrowd(gpu_clip, count)
    program = ctx.program(vertex_shader=shader("mesh.vert"), fragment_shader=shader("mesh.frag"))
    mesh = GpuMesh(ctx, program, bone_mesh())
    with_rows = GpuCrowd(gpu_clip, count)
    target = with_rows.add_mesh(mesh, np.arange(skeleton.count))

    def gpu_step(frame: np.ndarray) -> None:
        crowd.update(frame)
        ctx.finish()

    def rows_step(frame: np.ndarray) -> None:
        with_rows.update(frame)
        ctx.finish()

    steps = {"cpu": cpu_step, "upload": cpu_upload_step, "gpu": gpu_step, "rows": rows_step}
    best = best_per_frame(steps, times, repeats)
    cpu_seconds, upload_seconds = best["cpu"], best["upload"]
    gpu_seconds, rows_seconds = best["gpu"], best["rows"]
    crowd.update(times[-1])
    cpu_world = binding.world_matrices(Sampler(compiled, count).sample(times[-1]))
    error = float(np.abs(crowd.read_world() - cpu_world).max())
    # The rows the speedup's GPU side writes, against the CPU side's rows (both float32).
    with_rows.update(times[-1])
    gpu_rows = with_rows.read_rows(target)[0].reshape(count, skeleton.count, 4, 4)[..., :3, :]
    cpu_rows = binding.gl_matrices(Sampler(compiled, count).sample(times[-1]))
    rows_error = float(np.abs(gpu_rows - cpu_rows).max())
    gl_error = ctx.error
    for obj in (upload, with_rows, mesh, program, crowd, gpu_clip):
        obj.release()
    return {
        "instances": count,
        "frames": frames,
        "cpu_ms": 1e3 * cpu_seconds,
        "cpu_upload_ms": 1e3 * upload_seconds,
        "gpu_ms": 1e3 * gpu_seconds,
        "gpu_rows_ms": 1e3 * rows_seconds,
        "cpu_us_per_instance": 1e6 * upload_seconds / count,
        "gpu_us_per_instance": 1e6 * rows_seconds / count,
        # Like for like: both end with every joint's instance row in a GL buffer a draw reads.
        "speedup": upload_seconds / rows_seconds,
        "world_speedup": cpu_seconds / gpu_seconds,
        "max_abs_difference": error,
        "max_rows_difference": rows_error,
        "gl_error": gl_error,
        "upload_bytes_per_frame": {"cpu": count * skeleton.count * 48, "gpu": count * 8},  # float64 times
    }


def run(quick: bool) -> dict[str, object]:
    """Every row of the table and the 2x verdict, as a dict (``unavailable`` without compute GL)."""
    from player.rendering.context import headless_context

    skeleton = build_skeleton()
    clip = build_clip(skeleton)
    sizes = QUICK_SIZES if quick else SIZES
    frames = QUICK_FRAMES if quick else FRAMES
    repeats = QUICK_REPEATS if quick else REPEATS
    result: dict[str, object] = {
        "joints": skeleton.count,
        "channels": len(clip.tracks),
        "quick": quick,
        "rows": [],
        "target_speedup": TARGET_SPEEDUP,
        "target_instances": TARGET_COUNT,
        "meets_target": None,  # None: not measured (--quick, or no compute shaders)
        "unavailable": None,
    }
    try:
        ctx = headless_context()
    except PlayerError as failure:
        result["unavailable"] = str(failure)
        return result
    try:
        result["renderer"] = ctx.info.get("GL_RENDERER", "?")
        result["rows"] = [measure(ctx, clip, skeleton, n, frames, repeats) for n in sizes]
    except PlayerError as failure:  # e.g. an OpenGL without compute shaders
        result["unavailable"] = str(failure)
    finally:
        ctx.release()
    target = next((r for r in result["rows"] if r["instances"] == TARGET_COUNT), None)
    if target is not None:
        result["meets_target"] = target["speedup"] >= TARGET_SPEEDUP
    return result


def table(result: dict[str, object]) -> str:
    """The result as a text table plus the 2x verdict."""
    if result["unavailable"]:
        return f"GPU path not measured: {result['unavailable']}"
    header = (
        "N",
        "cpu ms",
        "cpu+upload ms",
        "gpu ms",
        "gpu+rows ms",
        "speedup",
        "cpu us/inst",
        "gpu us/inst",
        "max |diff|",
        "rows |diff|",
    )
    rows = [
        (
            str(r["instances"]),
            f"{r['cpu_ms']:.2f}",
            f"{r['cpu_upload_ms']:.2f}",
            f"{r['gpu_ms']:.2f}",
            f"{r['gpu_rows_ms']:.2f}",
            f"{r['speedup']:.2f}x",
            f"{r['cpu_us_per_instance']:.2f}",
            f"{r['gpu_us_per_instance']:.2f}",
            f"{r['max_abs_difference']:.1e}",
            f"{r['max_rows_difference']:.1e}",
        )
        for r in result["rows"]
    ]
    lines = text_table(header, rows)
    meets = result["meets_target"]
    if meets is None:
        verdict = "not measured (--quick)"
    else:
        speedup = next(r for r in result["rows"] if r["instances"] == result["target_instances"])["speedup"]
        verdict = f"{'yes' if meets else 'no'} ({speedup:.1f}x)"
    errors = sorted({r["gl_error"] for r in result["rows"]})
    lines += [
        "",
        f"GL: {result['renderer']}; GL errors: {', '.join(errors)}",
        f"skeleton: {result['joints']} joints; clip: {result['channels']} channels",
        "cpu: Sampler.sample -> PoseBinding.gl_matrices (float32 rows); +upload: Buffer.write of "
        "the rows, ctx.finish()",
        "gpu: write N times -> compute dispatch (world matrices) -> ctx.finish(); +rows: the instance rows "
        "of a mesh at every joint instead, written into its GL buffer by the same pass",
        "speedup and us/inst: cpu+upload against gpu+rows (both leave the rows a draw reads in a GL buffer)",
        "max |diff|: world matrices, gpu against cpu; rows |diff|: the instance rows gpu+rows wrote against "
        "the cpu rows",
        f"GPU path >= {result['target_speedup']:g}x the CPU path at {result['target_instances']} "
        f"characters: {verdict}",
    ]
    return "\n".join(line.rstrip() for line in lines)


#: The largest difference between the GPU's and the CPU's world matrices or rows that counts as
#: agreement: float32 rounding of values a few units large (seen: 3.6e-7 to 4.8e-7).
AGREEMENT = 1e-4


def agreement_status(result: dict) -> int:
    """0 when every size's world matrices and rows agree within ``AGREEMENT``, else 1."""
    differences = [max(r["max_abs_difference"], r["max_rows_difference"]) for r in result["rows"]]
    return 0 if all(difference <= AGREEMENT for difference in differences) else 1  # NaN disagrees


def main(argv: list[str] | None = None) -> int:
    """Command line entry: run, print the table, write JSON; 1 when the GPU's results disagree
    with the CPU's (timings never change the status)."""
    return bench_main(
        argv,
        __doc__.splitlines()[0],
        "only N = 100 and 1000, fewer frames (CI)",
        run,
        table,
        agreement_status,
    )


if __name__ == "__main__":
    sys.exit(main())
