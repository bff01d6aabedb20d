"""Soak: thousands of headless crowd frames; memory, GL objects and frame time must stay flat.

Renders N frames (default 5 000) of a C-character crowd (default 500) through the real headless
pipeline, ``player.apps.render.render_images`` (one ``Renderer`` at 320x180 with 4x MSAA, as
``player render`` draws), keeping no frame (each is read back, then dropped; the first few are
hashed). Model: the motion-capture walk ``../shared/samples/bvh/AV_8Walk_Meredith_HVHA_Rep1.bvh``
(23 joints, 1 064 frames at 120 fps) drawn as bone boxes, each character at its own offset and
speed: a real captured clip on a real skeleton, and affordable. 500 of them take about 55 ms a
frame on llvmpipe with 2 cores, so the full run takes about 5 minutes; 500 built-in robots
(40 meshes each, about 0.6 ms per robot per frame there) would take about 25. A second,
shorter run (1 000 frames of 20 robots, about 30 s) drives the GPU animation path
(``gpu_animation=True``: compute shaders write the instance rows); only robots can show it,
since BVH bone boxes keep the CPU path.

Every K frames (100; ``--quick``: 20) it samples the resident memory (``/proc/self/statm``,
after ``gc.collect()`` and glibc's ``malloc_trim``, so freed memory the heap still holds does
not read as a leak) and the GL objects alive in the context
(``player.rendering.renderer.gl_object_counts``: every buffer, texture, renderbuffer,
framebuffer, vertex array, sampler, query, program and shader, probed by name in GL, so
objects that no Python object refers to any more count too). It also times each frame (the
wall time of one ``next()``: animate, draw, read back). Reported per run: RSS at the first
sample after the first tenth, at the end and at its peak, growth per 1 000 frames (a fit over
the samples after the first tenth), GL objects before the run, at its start (after the first
frame: meshes are uploaded on first use), at its end and after the images end (everything
released again), the median frame time of the first and the last tenth and their ratio
(drift), ``ctx.error``, and whether the first frames rendered again after the run (a new
renderer, the same stage and times, stopped after those frames) are byte-identical.

Timings are printed and never asserted. Exit status 1 only on a leak or a wrong result: the GL
objects change after the first frame or are not all released at the end, a GL error, frames
that differ when rendered again, or RSS growing over the second half of a run by more than
``LEAK_MIB_PER_1000`` per 1 000 frames (at least ``LEAK_SLACK_MIB``, for allocator noise).
``--quick``: 200 frames of 50 characters and 100 frames of 4 robots.

    python bench/soak.py [--quick] [--json out.json]
"""

from __future__ import annotations

import ctypes
import functools
import gc
import hashlib
import itertools
import os
import resource
import sys
import time
from collections.abc import Callable

import numpy as np
from common import REPO, bench_main, text_table  # also puts this checkout ahead of an installed copy

from player.apps.render import render_images
from player.errors import PlayerError
from player.rendering.context import headless_context
from player.rendering.renderer import gl_object_counts
from player.rendering.scene_stage import crowd_stage

BVH = REPO.parent / "shared" / "samples" / "bvh" / "AV_8Walk_Meredith_HVHA_Rep1.bvh"
SIZE, SAMPLES, FPS = (320, 180), 4, 30.0
#: (name, model: None for the built-in robot, characters, frames, GPU animation) of each run.
RUNS = (("cpu", BVH, 500, 5_000, False), ("gpu", None, 20, 1_000, True))
QUICK_RUNS = (("cpu", BVH, 50, 200, False), ("gpu", None, 4, 100, True))
EVERY, QUICK_EVERY = 100, 20
#: Frames rendered again after a run, which must give the same bytes.
REPEAT_FRAMES = 3
LEAK_MIB_PER_1000, LEAK_SLACK_MIB = 2.0, 4.0
MIB = 1024.0 * 1024.0


@functools.cache
def _malloc_trim() -> Callable[[int], int] | None:
    """glibc's ``malloc_trim`` (None elsewhere)."""
    try:
        return ctypes.CDLL("libc.so.6").malloc_trim
    except (OSError, AttributeError):
        return None


def resident_bytes() -> int:
    """This process's resident memory (Linux; else its peak, ``getrusage``), after a collection.

    Garbage is collected and glibc's free heap memory handed back first (``malloc_trim``): the
    heap otherwise keeps up to tens of MiB of freed frame temporaries for a while, a plateau
    that reads like a leak and then goes away.
    """
    gc.collect()
    trim = _malloc_trim()
    if trim is not None:
        trim(0)
    try:
        with open("/proc/self/statm", encoding="ascii") as statm:
            return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def digest(image: np.ndarray) -> str:
    return hashlib.sha256(image.tobytes()).hexdigest()


def soak(ctx, stage, frames: int, every: int, gpu: bool, label: str) -> dict[str, object]:
    """Render ``frames`` frames of ``stage``; samples of RSS and GL objects, frame times, checks."""
    from tqdm import tqdm

    times = np.arange(frames) / FPS
    before = gl_object_counts(ctx)
    ctx.error  # noqa: B018 - reading the flag clears it: count only this run's errors
    durations = np.zeros(frames)
    samples: list[tuple[int, int, dict[str, int]]] = []  # (frames rendered, RSS, GL objects)
    first: list[str] = []
    images = render_images(stage, times, SIZE, SAMPLES, ctx=ctx, gpu_animation=gpu)
    bar = tqdm(total=frames, desc=f"soak {label}", unit="frame", leave=False, disable=None)
    try:
        for index in range(frames):
            start = time.perf_counter()
            image = next(images)
            durations[index] = time.perf_counter() - start
            if index < REPEAT_FRAMES:
                first.append(digest(image))
            if index % every == 0 or index == frames - 1:
                samples.append((index + 1, resident_bytes(), gl_object_counts(ctx)))
            bar.update()
    finally:
        images.close()  # the renderer (and the GPU animator) are released here
        bar.close()
    error = ctx.error
    after = gl_object_counts(ctx)
    # The same times again (they frame the camera), stopped early: the generator is closed.
    repeat = render_images(stage, times, SIZE, SAMPLES, ctx=ctx, gpu_animation=gpu)
    again = [digest(image) for image in itertools.islice(repeat, REPEAT_FRAMES)]
    repeat.close()
    error_again = ctx.error
    after_again = gl_object_counts(ctx)

    done = np.array([s[0] for s in samples], dtype=np.float64)
    rss = np.array([s[1] for s in samples], dtype=np.float64) / MIB
    objects = [s[2] for s in samples]
    settled = done >= max(frames / 10.0, 2.0)  # after the first tenth: caches and arenas have grown
    growth = float(np.polyfit(done[settled], rss[settled], 1)[0] * 1000.0) if settled.sum() >= 2 else 0.0
    middle = int(np.searchsorted(done, frames / 2.0))
    second_half = float(rss[-1] - rss[min(middle, len(rss) - 1)])
    allowed = max(LEAK_MIB_PER_1000 * frames / 2000.0, LEAK_SLACK_MIB)
    tenth = max(frames // 10, 1)
    first_ms = float(np.median(durations[1 : tenth + 1]) * 1000.0)  # frame 0 compiles and uploads
    last_ms = float(np.median(durations[-tenth:]) * 1000.0)
    flat = all(o == objects[0] for o in objects)
    failures = []
    if not flat:
        failures.append("GL objects changed during the run")
    if after != before or after_again != before:
        failures.append("GL objects left after the images ended")
    if error != "GL_NO_ERROR" or error_again != "GL_NO_ERROR":
        failures.append(f"GL error {error if error != 'GL_NO_ERROR' else error_again}")
    if again != first:
        failures.append("frames rendered again differ")
    if second_half > allowed:
        failures.append(f"RSS grew {second_half:.1f} MiB over the second half (allowed {allowed:.1f})")
    character = stage.characters[0]
    return {
        "name": label,
        "model": character.name,
        "characters": character.count,
        "gpu_animation": gpu,
        "frames": frames,
        "every": every,
        "rss_mib": {
            "start": float(rss[settled][0] if settled.any() else rss[0]),
            "end": float(rss[-1]),
            "peak": float(rss.max()),
            "samples": rss.round(2).tolist(),
        },
        "rss_growth_mib_per_1000": growth,
        "rss_second_half_mib": second_half,
        "rss_allowed_mib": allowed,
        "gl_objects": {
            "before": sum(before.values()),
            "start": sum(objects[0].values()),
            "end": sum(objects[-1].values()),
            "min": min(sum(o.values()) for o in objects),
            "max": max(sum(o.values()) for o in objects),
            "after": sum(after.values()),
            "start_by_kind": {k: v for k, v in objects[0].items() if v},
            "flat": flat,
        },
        "frame_ms": {
            "first_tenth": first_ms,
            "last_tenth": last_ms,
            "drift": last_ms / first_ms,
            "mean": float(durations[1:].mean() * 1000.0) if frames > 1 else float(durations[0] * 1000.0),
            "first_frame": float(durations[0] * 1000.0),
        },
        "seconds": float(durations.sum()),
        "gl_error": error,
        "repeat_identical": again == first,
        "failures": failures,
    }


def run(quick: bool) -> dict[str, object]:
    """Every run of ``RUNS`` (``QUICK_RUNS``) on one headless context."""
    if not BVH.exists():
        raise SystemExit(f"the soak needs the shared samples: {BVH} is missing")
    ctx = headless_context()
    try:
        info = {"renderer": ctx.info["GL_RENDERER"], "version": ctx.info["GL_VERSION"]}
        every = QUICK_EVERY if quick else EVERY
        rows, skipped = [], []
        for label, model, characters, frames, gpu in QUICK_RUNS if quick else RUNS:
            stage = crowd_stage(model, [], characters)
            try:
                rows.append(soak(ctx, stage, frames, every, gpu, label))
            except PlayerError as error:  # e.g. no compute shaders for the GPU path
                skipped.append(f"{label}: {error}")
    finally:
        ctx.release()
    return {
        "gl_renderer": info["renderer"],
        "gl_version": info["version"],
        "size": list(SIZE),
        "samples": SAMPLES,
        "fps": FPS,
        "quick": quick,
        "rows": rows,
        "skipped": skipped,
        "leak_mib_per_1000": LEAK_MIB_PER_1000,
        "ok": all(not r["failures"] for r in rows),
    }


def table(result: dict[str, object]) -> str:
    """The result as a text table, the checks and the machine line."""
    header = (
        "run", "model", "chars", "frames", "RSS start MiB", "RSS end MiB", "peak", "MiB/1000 fr",
        "GL before", "GL start", "GL end", "GL after", "ms first 10%", "ms last 10%", "drift",
    )  # fmt: skip
    rows = [
        (
            r["name"],
            r["model"],
            str(r["characters"]),
            str(r["frames"]),
            f"{r['rss_mib']['start']:.1f}",
            f"{r['rss_mib']['end']:.1f}",
            f"{r['rss_mib']['peak']:.1f}",
            f"{r['rss_growth_mib_per_1000']:+.2f}",
            str(r["gl_objects"]["before"]),
            str(r["gl_objects"]["start"]),
            str(r["gl_objects"]["end"]),
            str(r["gl_objects"]["after"]),
            f"{r['frame_ms']['first_tenth']:.1f}",
            f"{r['frame_ms']['last_tenth']:.1f}",
            f"{r['frame_ms']['drift']:.2f}x",
        )
        for r in result["rows"]
    ]
    lines = text_table(header, rows)
    width, height = result["size"]
    lines += [
        "",
        f"{width}x{height}, {result['samples']} MSAA samples, {result['fps']:g} fps frame times; RSS and GL "
        "objects sampled every " + ", ".join(f"{r['every']} frames ({r['name']})" for r in result["rows"]),
        "RSS start: the first sample after the first tenth; MiB/1000 fr: fitted over those samples; "
        "GL start: after the first frame; GL after: once the images ended (must equal GL before)",
    ]
    for r in result["rows"]:
        kinds = ", ".join(f"{k} {v}" for k, v in r["gl_objects"]["start_by_kind"].items())
        verdict = "ok" if not r["failures"] else "FAILED: " + "; ".join(r["failures"])
        lines.append(
            f"{r['name']}: {r['seconds']:.0f} s; first frame {r['frame_ms']['first_frame']:.0f} ms, mean "
            f"{r['frame_ms']['mean']:.1f} ms; GL objects {kinds} (min {r['gl_objects']['min']}, max "
            f"{r['gl_objects']['max']}); RSS over the second half {r['rss_second_half_mib']:+.1f} MiB "
            f"(allowed {r['rss_allowed_mib']:.1f}); {r['gl_error']}; frames again "
            f"{'identical' if r['repeat_identical'] else 'DIFFER'}; {verdict}"
        )
    lines += [f"not run: {line}" for line in result["skipped"]]
    lines.append(f"machine: {result['gl_renderer']} ({result['gl_version']})")
    return "\n".join(line.rstrip() for line in lines)


def main(argv: list[str] | None = None) -> int:
    """Command line entry: run, print the table, write JSON; status 1 only on a leak or wrong result."""
    return bench_main(
        argv,
        __doc__.splitlines()[0],
        "200 frames of 50 characters and 100 frames of 4 robots (CI)",
        run,
        table,
        lambda result: 0 if result["ok"] else 1,
    )


if __name__ == "__main__":
    sys.exit(main())
