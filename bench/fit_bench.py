"""Benchmark: cubic key fitting vs linear-key RDP decimation (ozz-style) on a BVH clip.

Fits every channel of the clip with ``player.animation.fitting.fit_clip`` and decimates the
same raw samples with ``rdp_decimate_vector``/``rdp_decimate_rotation`` at the same
tolerances, then prints keys, errors and times (also as JSON). Every error is re-measured
independently through the runtime ``Sampler`` on the finished clips. Exit status 1 only when
an error bound is broken; the key-count targets are reported, and timings are never asserted.

    python bench/fit_bench.py [--bvh PATH] [--tol 0.5] [--angle-tol 0.5] [--json out.json] [--quick]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from common import REPO, text_table  # also puts this checkout ahead of an installed copy

from player import Channel, Clip, RotationChannel, Sampler, Track
from player.animation.fitting import (
    fit_clip,
    raw_samples,
    rdp_decimate_rotation,
    rdp_decimate_vector,
)
from player.loaders.bvh import load_bvh
from player.maths import quaternion as quat

DEFAULT_BVH = REPO.parent / "shared" / "samples" / "bvh" / "AV_8Walk_Meredith_HVHA_Rep1.bvh"
QUICK_FRAMES = 120
#: The issue's targets: at most this fraction of the raw keys, and this many times fewer than RDP.
TARGET_KEPT, TARGET_RATIO = 0.10, 2.0


def first_frames(clip: Clip, frames: int) -> Clip:
    """The clip cut to each channel's first ``frames`` raw samples (as linear/slerp keys, like BVH)."""
    tracks = []
    for track in clip.tracks:
        times, values = raw_samples(track.channel)
        times, values = times[:frames], values[:frames]
        if track.path == "rotation":
            channel: Channel | RotationChannel = RotationChannel(times, values, interpolation="slerp")
        else:
            channel = Channel(times, values, rule_in="linear", rule_out="linear")
        tracks.append(Track(track.target, track.path, channel))
    return Clip(clip.name, tracks)


def rdp_clip(clip: Clip, tolerance: float, angle_tolerance: float) -> Clip:
    """Each channel's raw samples decimated by RDP into linear (rotations: slerp) keys."""
    tracks = []
    for track in clip.tracks:
        times, values = raw_samples(track.channel)
        if track.path == "rotation":
            kept = rdp_decimate_rotation(times, values, angle_tolerance)
            channel: Channel | RotationChannel = RotationChannel(
                times[kept], values[kept], interpolation="slerp"
            )
        else:
            kept = rdp_decimate_vector(times, values, tolerance)
            channel = Channel(times[kept], values[kept], rule_in="linear", rule_out="linear")
        tracks.append(Track(track.target, track.path, channel))
    return Clip(clip.name, tracks)


def sampled_errors(raw: Clip, candidate: Clip) -> dict[str, float]:
    """Max error per track of ``candidate`` at ``raw``'s sample times, through the runtime Sampler."""
    errors = {}
    for track, other in zip(raw.tracks, candidate.tracks, strict=True):
        times, values = raw_samples(track.channel)
        pose = Sampler(Clip("check", [other]), len(times)).sample(times, mode="random")
        got = pose.get(other.target, other.path)
        if track.path == "rotation":
            error = np.degrees(quat.angle_between(got, values))
        else:
            error = np.linalg.norm(np.reshape(got - values, (len(times), -1)), axis=1)
        errors[track.label] = float(error.max())
    return errors


def run(path: Path, tolerance: float, angle_tolerance: float, frames: int | None) -> dict[str, object]:
    """Fit and decimate the clip of the BVH at ``path``; every number of the table, as a dict."""
    started = time.perf_counter()
    clip = load_bvh(path).clip()
    if frames is not None:
        clip = first_frames(clip, frames)
    load_seconds = time.perf_counter() - started

    started = time.perf_counter()
    fitted, report = fit_clip(clip, tolerance, angle_tolerance)
    fit_seconds = time.perf_counter() - started
    started = time.perf_counter()
    smoothed, smooth_report = fit_clip(clip, tolerance, angle_tolerance, smooth=True)
    smooth_seconds = time.perf_counter() - started
    started = time.perf_counter()
    decimated = rdp_clip(clip, tolerance, angle_tolerance)
    rdp_seconds = time.perf_counter() - started

    ours_errors, rdp_errors = sampled_errors(clip, fitted), sampled_errors(clip, decimated)
    smooth_errors = sampled_errors(clip, smoothed)
    channels = []
    for track, ours, smooth, rdp, entry, smooth_entry in zip(
        clip.tracks,
        fitted.tracks,
        smoothed.tracks,
        decimated.tracks,
        report.channels,
        smooth_report.channels,
        strict=True,
    ):
        limit = angle_tolerance if track.path == "rotation" else tolerance
        channels.append(
            {
                "channel": track.label,
                "unit": entry.unit,
                "tolerance": limit,
                "raw": entry.raw_samples,
                "ours": ours.channel.key_count,
                "smooth": smooth.channel.key_count,
                "rdp": rdp.channel.key_count,
                "ours_max_error": ours_errors[track.label],
                "smooth_max_error": smooth_errors[track.label],
                "rdp_max_error": rdp_errors[track.label],
                "ours_rms_error": entry.rms_error,
                "cuts": entry.cuts,
                "ours_corners": entry.corners,
                "smooth_corners": smooth_entry.corners,
                "dimension": 4 if track.path == "rotation" else ours.channel.dimension,
            }
        )
    raw = sum(c["raw"] for c in channels)
    ours_keys = sum(c["ours"] for c in channels)
    rdp_keys = sum(c["rdp"] for c in channels)
    smooth_keys = sum(c["smooth"] for c in channels)
    within = all(
        max(c["ours_max_error"], c["smooth_max_error"], c["rdp_max_error"]) <= c["tolerance"]
        for c in channels
    )
    kept, ratio = ours_keys / raw, rdp_keys / ours_keys
    return {
        "bvh": str(path),
        "frames": frames,
        "tolerance": tolerance,
        "angle_tolerance": angle_tolerance,
        "channels": channels,
        "raw_keys": raw,
        "ours": {
            "keys": ours_keys,
            "kept_fraction": kept,
            # value + in tangent + out tangent per key
            "floats": sum(3 * c["ours"] * c["dimension"] for c in channels),
            "max_error_units": report.max_error("units"),
            "max_error_deg": report.max_error("deg"),
            "rms_error_units": report.rms_error("units"),
            "rms_error_deg": report.rms_error("deg"),
            "seconds": fit_seconds,
            "corners": sum(c["ours_corners"] for c in channels),
        },
        # one tangent per key (C1): corners only where a rotation span had to take its chord
        "smooth": {
            "keys": smooth_keys,
            "kept_fraction": smooth_keys / raw,
            "floats": sum(3 * c["smooth"] * c["dimension"] for c in channels),
            "max_error_units": smooth_report.max_error("units"),
            "max_error_deg": smooth_report.max_error("deg"),
            "seconds": smooth_seconds,
            "corners": sum(c["smooth_corners"] for c in channels),
        },
        "rdp": {
            "keys": rdp_keys,
            "kept_fraction": rdp_keys / raw,
            "floats": sum(c["rdp"] * c["dimension"] for c in channels),
            "max_error_units": max(
                (c["rdp_max_error"] for c in channels if c["unit"] == "units"), default=0.0
            ),
            "max_error_deg": max((c["rdp_max_error"] for c in channels if c["unit"] == "deg"), default=0.0),
            "seconds": rdp_seconds,
        },
        "ratio_rdp_over_ours": ratio,
        "load_seconds": load_seconds,
        "within_tolerance": within,
        "targets": {
            "kept_at_most": TARGET_KEPT,
            "ratio_at_least": TARGET_RATIO,
            "kept_met": kept <= TARGET_KEPT,
            "ratio_met": ratio >= TARGET_RATIO,
        },
    }


def table(result: dict[str, object]) -> str:
    """The result as a text table: one row per channel, then the totals, times and targets."""
    header = (
        "channel",
        "unit",
        "raw",
        "ours",
        "ours %",
        "smooth",
        "smooth %",
        "rdp",
        "rdp %",
        "rdp/ours",
        "ours max",
        "smooth max",
        "rdp max",
    )
    rows = []
    for c in result["channels"]:
        rows.append(
            (
                c["channel"],
                c["unit"],
                str(c["raw"]),
                str(c["ours"]),
                f"{100 * c['ours'] / c['raw']:.1f}",
                str(c["smooth"]),
                f"{100 * c['smooth'] / c['raw']:.1f}",
                str(c["rdp"]),
                f"{100 * c['rdp'] / c['raw']:.1f}",
                f"{c['rdp'] / c['ours']:.2f}",
                f"{c['ours_max_error']:.5f}",
                f"{c['smooth_max_error']:.5f}",
                f"{c['rdp_max_error']:.5f}",
            )
        )
    ours, smooth, rdp = result["ours"], result["smooth"], result["rdp"]
    rows.append(
        (
            "total",
            "",
            str(result["raw_keys"]),
            str(ours["keys"]),
            f"{100 * ours['kept_fraction']:.1f}",
            str(smooth["keys"]),
            f"{100 * smooth['kept_fraction']:.1f}",
            str(rdp["keys"]),
            f"{100 * rdp['kept_fraction']:.1f}",
            f"{result['ratio_rdp_over_ours']:.2f}",
            "",
            "",
            "",
        )
    )
    lines = text_table(header, rows, left=2, total=True)
    targets = result["targets"]
    scope = "" if result["frames"] is None else f"; first {result['frames']} frames only"
    seconds = (
        f"load {result['load_seconds']:.2f} s   fit {ours['seconds']:.2f} s   smooth fit"
        f" {smooth['seconds']:.2f} s   rdp {rdp['seconds']:.2f} s"
    )
    lines += [
        "",
        f"tolerance {result['tolerance']:g} units, {result['angle_tolerance']:g} deg{scope}",
        f"max error  ours: {ours['max_error_units']:.6f} units, {ours['max_error_deg']:.6f} deg"
        f"   rdp: {rdp['max_error_units']:.6f} units, {rdp['max_error_deg']:.6f} deg"
        f"   (within tolerance: {'yes' if result['within_tolerance'] else 'NO'})",
        f"rms error  ours: {ours['rms_error_units']:.5f} units, {ours['rms_error_deg']:.5f} deg",
        f"smooth (one tangent per key): max error {smooth['max_error_units']:.6f} units,"
        f" {smooth['max_error_deg']:.6f} deg; keys with a velocity jump: ours {ours['corners']},"
        f" smooth {smooth['corners']}",
        f"floats stored (value + tangents)  ours: {ours['floats']}   smooth: {smooth['floats']}"
        f"   rdp: {rdp['floats']}",
        f"time  {seconds}",
        f"target kept <= {100 * targets['kept_at_most']:g}%: {'met' if targets['kept_met'] else 'NOT met'}"
        f" ({100 * ours['kept_fraction']:.2f}%)",
        f"target rdp/ours >= {targets['ratio_at_least']:g}: {'met' if targets['ratio_met'] else 'NOT met'}"
        f" ({result['ratio_rdp_over_ours']:.2f}x)",
    ]
    return "\n".join(line.rstrip() for line in lines)


def main(argv: list[str] | None = None) -> int:
    """Command line entry: run, print the table, write JSON; 1 when a bound is broken."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bvh", type=Path, default=DEFAULT_BVH, help="BVH file (default: the walk sample)")
    parser.add_argument("--tol", type=float, default=0.5, help="position tolerance, scene units")
    parser.add_argument("--angle-tol", type=float, default=0.5, help="rotation tolerance, degrees")
    parser.add_argument("--json", type=Path, help="also write the results here")
    parser.add_argument("--quick", action="store_true", help=f"only the first {QUICK_FRAMES} frames (CI)")
    args = parser.parse_args(argv)
    result = run(args.bvh, args.tol, args.angle_tol, QUICK_FRAMES if args.quick else None)
    print(table(result))
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    return 0 if result["within_tolerance"] else 1


if __name__ == "__main__":
    sys.exit(main())
