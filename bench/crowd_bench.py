"""Benchmark: the per-frame crowd update (sampling, hierarchy, upload data) for N characters.

A synthetic 20-joint skeleton (a spine with a head, two arms and two legs) and a clip that
animates every joint's rotation (slerp, 30 keys over 2 s, cycling) and the root's translation
(smooth), all keyed at the same times (as a BVH's joints and a glTF sampler's channels are).
Per frame, for N characters each at its own playhead: ``Sampler.sample(times)`` →
``PoseBinding.gl_matrices(pose, out=rows)`` (the hierarchy, written straight into the float32
instance rows an instanced draw uploads, each matrix's top three rows, reused from frame to
frame). Prints ms per frame,
µs per instance, bytes of playback state per extra instance next to the compiled clip's size (stored once) and
whether 10 000 characters fit in a 33 ms frame on this machine. Timings are never asserted.

    python bench/crowd_bench.py [--quick] [--json out.json]
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
from common import bench_main, key_times, text_table  # also puts this checkout ahead of an installed copy

from player import Channel, Clip, RotationChannel, Sampler, Track
from player.animation.binding import PoseBinding
from player.animation.skeleton import Skeleton
from player.errors import PlayerError
from player.maths import quaternion as quat
from player.rendering.context import headless_context

KEYS, DURATION, FPS = 30, 2.0, 60.0
SIZES, QUICK_SIZES = (100, 1_000, 10_000), (100, 1_000)
FRAMES, QUICK_FRAMES = 10, 4
REPEATS, QUICK_REPEATS = 3, 2
BUDGET_MS, BUDGET_COUNT = 33.0, 10_000
#: What one more character adds to the memory a frame's update uses (the clip is stored once).
PER_INSTANCE = (
    "state_bytes_per_extra_instance",
    "scratch_bytes_per_extra_instance",
    "pose_bytes_per_extra_instance",
    "rows_bytes_per_instance",
)

#: (name, parent name) of the 20 joints, parents first.
JOINTS = (
    ("hips", None),
    ("spine", "hips"),
    ("chest", "spine"),
    ("neck", "chest"),
    ("head", "neck"),
    ("shoulder_l", "chest"),
    ("arm_l", "shoulder_l"),
    ("forearm_l", "arm_l"),
    ("hand_l", "forearm_l"),
    ("shoulder_r", "chest"),
    ("arm_r", "shoulder_r"),
    ("forearm_r", "arm_r"),
    ("hand_r", "forearm_r"),
    ("thigh_l", "hips"),
    ("shin_l", "thigh_l"),
    ("foot_l", "shin_l"),
    ("thigh_r", "hips"),
    ("shin_r", "thigh_r"),
    ("foot_r", "shin_r"),
    ("toe_r", "foot_r"),
)


def build_skeleton(seed: int = 3) -> Skeleton:
    """The 20-node tree with seeded rest offsets (about 0.2 units per bone)."""
    rng = np.random.default_rng(seed)
    names = [name for name, _ in JOINTS]
    parents = [-1 if parent is None else names.index(parent) for _, parent in JOINTS]
    translation = rng.normal(0.0, 0.1, (len(names), 3)) + np.array([0.0, 0.2, 0.0])
    translation[0] = [0.0, 1.0, 0.0]
    return Skeleton(names, parents, translation=translation)


def build_clip(skeleton: Skeleton, seed: int = 11) -> Clip:
    """Every joint's rotation (slerp) and the root's translation (smooth), all cycling.

    All channels are keyed at the same times, as a BVH's joints and a glTF sampler's are.
    """
    rng = np.random.default_rng(seed)
    times = key_times(rng, KEYS, DURATION)
    tracks = []
    for name in skeleton.names:
        axes = rng.normal(size=(KEYS, 3))
        angles = rng.uniform(-0.5, 0.5, KEYS)
        keys = quat.from_axis_angle(axes / np.linalg.norm(axes, axis=1, keepdims=True), angles)
        channel = RotationChannel(times, keys, interpolation="slerp", pre="cycle", post="cycle")
        tracks.append(Track(name, "rotation", channel))
    root = skeleton.names[0]
    values = np.cumsum(rng.normal(0.0, 0.05, (KEYS, 3)), axis=0) + skeleton.translation[0]
    tracks.append(Track(root, "translation", Channel(times, values, pre="cycle", post="cycle")))
    return Clip("crowd", tracks)


def measure(
    clip: Clip, skeleton: Skeleton, count: int, frames: int, repeats: int, ctx: object | None
) -> dict[str, object]:
    """Best time per frame of the whole update and of each stage for ``count`` characters.

    With a GL context ``ctx`` the rows are also written into a GL buffer (the upload);
    without one that stage is not measured.
    """
    compiled = clip.compile()
    binding = PoseBinding(skeleton, compiled)
    offsets = np.random.default_rng(count).uniform(0.0, DURATION, count)
    times = offsets[None, :] + np.arange(frames + 1)[:, None] / FPS
    data = np.empty((count, skeleton.count, 3, 4), dtype=np.float32)  # the upload rows, reused
    buffer = None if ctx is None else ctx.buffer(reserve=data.nbytes)
    stage = dict.fromkeys(("sample", "hierarchy", *(() if buffer is None else ("upload",))), math.inf)
    best_total = math.inf
    for repeat in range(repeats + 1):  # the first pass is the warm-up
        sampler = Sampler(compiled, count)
        sampler.sample(times[0])
        parts = dict.fromkeys(stage, 0.0)
        for frame in times[1:]:
            t0 = time.perf_counter()
            pose = sampler.sample(frame)
            t1 = time.perf_counter()
            binding.gl_matrices(pose, out=data)  # world matrices' top rows, float32 (instance rows)
            t2 = time.perf_counter()
            parts["sample"] += t1 - t0
            parts["hierarchy"] += t2 - t1
            if buffer is not None:
                buffer.write(data)
                ctx.finish()
                parts["upload"] += time.perf_counter() - t2
        if repeat == 0:
            continue
        best_total = min(best_total, sum(parts.values()) / frames)
        for name, seconds in parts.items():
            stage[name] = min(stage[name], seconds / frames)
    if buffer is not None:
        buffer.release()
    many, one = Sampler(compiled, count), Sampler(compiled, 1)

    def per_extra(big: int, small: int) -> float:
        return (big - small) / (count - 1) if count > 1 else float(small)

    def pose_nbytes(pose) -> int:
        return sum(a.nbytes for a in (pose.translation, pose.rotation, pose.scale, pose.scalars))

    # the pose a frame samples into and the rows it uploads are per instance too
    pose_many, pose_one = pose_nbytes(many.sample(times[0])), pose_nbytes(one.sample(times[0][:1]))

    return {
        "instances": count,
        "frames": frames,
        "ms_per_frame": 1e3 * best_total,
        "us_per_instance": 1e6 * best_total / count,
        "stage_ms": {name: 1e3 * seconds for name, seconds in stage.items()},
        "state_bytes": many.state.nbytes,
        "state_bytes_per_extra_instance": per_extra(many.state.nbytes, one.state.nbytes),
        # (older checkouts, measured for "before" figures, have no reused scratch)
        "scratch_bytes_per_extra_instance": per_extra(
            getattr(many, "scratch_nbytes", 0), getattr(one, "scratch_nbytes", 0)
        ),
        "pose_bytes_per_extra_instance": per_extra(pose_many, pose_one),
        "rows_bytes_per_instance": data.nbytes / count,
        "upload_bytes_per_frame": data.nbytes,
    }


def run(quick: bool) -> dict[str, object]:
    """Every row of the table and the budget verdict, as a dict."""
    skeleton = build_skeleton()
    clip = build_clip(skeleton)
    sizes = QUICK_SIZES if quick else SIZES
    frames = QUICK_FRAMES if quick else FRAMES
    repeats = QUICK_REPEATS if quick else REPEATS
    try:
        ctx = headless_context()
    except PlayerError as failure:  # no GL here: the upload is not measured
        ctx, upload_unmeasured = None, str(failure)
    else:
        upload_unmeasured = None
    try:
        rows = [measure(clip, skeleton, n, frames, repeats, ctx) for n in sizes]
    finally:
        if ctx is not None:
            ctx.release()
    budget = next((r for r in rows if r["instances"] == BUDGET_COUNT), None)
    return {
        "joints": skeleton.count,
        "levels": len(skeleton.levels),
        "channels": len(clip.tracks),
        "keys": KEYS,
        "compiled_clip_bytes": clip.compile().nbytes,
        "quick": quick,
        "rows": rows,
        "upload_unmeasured": upload_unmeasured,
        "budget_ms": BUDGET_MS,
        "budget_instances": BUDGET_COUNT,
        # None: not measured (--quick)
        "fits_budget": None if budget is None else budget["ms_per_frame"] <= BUDGET_MS,
    }


def table(result: dict[str, object]) -> str:
    """The result as a text table plus memory figures and the budget verdict."""
    header = (
        "N",
        "ms/frame",
        "us/instance",
        "sample ms",
        "hierarchy+rows ms",
        "upload ms",
        "state B/inst",
        "scratch B/inst",
        "pose B/inst",
        "upload B/frame",
    )
    rows = [
        (
            str(r["instances"]),
            f"{r['ms_per_frame']:.2f}",
            f"{r['us_per_instance']:.2f}",
            f"{r['stage_ms']['sample']:.2f}",
            f"{r['stage_ms']['hierarchy']:.2f}",
            f"{r['stage_ms']['upload']:.2f}" if "upload" in r["stage_ms"] else "-",
            f"{r['state_bytes_per_extra_instance']:.1f}",
            f"{r['scratch_bytes_per_extra_instance']:.1f}",
            f"{r['pose_bytes_per_extra_instance']:.1f}",
            str(r["upload_bytes_per_frame"]),
        )
        for r in result["rows"]
    ]
    lines = text_table(header, rows)
    us = [r["us_per_instance"] for r in result["rows"]]
    fits = result["fits_budget"]
    if fits is None:
        budget = "not measured (--quick)"
    else:
        ms = next(r for r in result["rows"] if r["instances"] == result["budget_instances"])["ms_per_frame"]
        budget = f"{'yes' if fits else 'no'} ({ms:.1f} ms)"
    lines += [
        "",
        f"skeleton: {result['joints']} joints in {result['levels']} levels; "
        f"clip: {result['channels']} channels ({result['joints']} slerp rotations + root translation), "
        f"{result['keys']} keys each",
        "per frame: Sampler.sample -> PoseBinding.gl_matrices (the world matrices' top three rows, float32, "
        "written in the same compiled pass) -> Buffer.write of those rows + ctx.finish()",
        *(
            [f"upload not measured (no GL context: {result['upload_unmeasured']})"]
            if result["upload_unmeasured"]
            else []
        ),
        f"us per instance from the smallest to the largest N: {us[0]:.2f} -> {us[-1]:.2f} "
        f"({us[-1] / us[0]:.2f}x)",
        f"compiled clip (stored once): {result['compiled_clip_bytes']} bytes; "
        "playback state per extra instance: "
        f"{result['rows'][-1]['state_bytes_per_extra_instance']:.1f} bytes, plus "
        f"{result['rows'][-1]['scratch_bytes_per_extra_instance']:.1f} bytes of per-frame working "
        "arrays the sampler reuses; with the pose it samples into "
        f"({result['rows'][-1]['pose_bytes_per_extra_instance']:.0f} bytes) and the float32 rows "
        f"({result['rows'][-1]['rows_bytes_per_instance']:.0f} bytes), "
        f"{sum(result['rows'][-1][k] for k in PER_INSTANCE):.0f} bytes per extra instance in all",
        f"{result['budget_instances']} characters within {result['budget_ms']:g} ms "
        f"on this machine: {budget}",
    ]
    return "\n".join(line.rstrip() for line in lines)


def main(argv: list[str] | None = None) -> int:
    """Command line entry: run, print the table, write JSON (always exit status 0)."""
    return bench_main(argv, __doc__.splitlines()[0], "only N = 100 and 1000, fewer frames (CI)", run, table)


if __name__ == "__main__":
    sys.exit(main())
