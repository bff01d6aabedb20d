"""Benchmark: channel evaluation throughput of the Sampler vs scipy and plain Python.

Builds a deterministic clip of 20 channels (12 smooth translation channels, 8 slerp rotation
channels, 30 keys each over 2 s, cycling) in three layouts: ``shared``, every channel keyed at
the same times (as every channel of a glTF sampler, every joint of a BVH and baked clips are);
``own``, each channel at its own jittered times; and ``mocap``, every channel keyed at the same
241 times, 120 per second, as motion capture is (the BVH samples are 120 Hz), so a 60 fps
playhead moves two spans a frame. It samples the clip for N instances per frame, in
sequential (playback: each instance's time advances by 1/60 per frame from a random offset;
timed once playback is under way, as a sampler's first frame searches like random access) and
random (fresh random times every frame) mode, both writing into one pose kept from frame to
frame (``Sampler.sample(out=)``, as a player keeps one). The baselines run on the same
curves and times: ``scipy.interpolate.CubicHermiteSpline`` (built from the channels' keys and
resolved tangents; one spline for all translations where they share key times) plus
``scipy.spatial.transform.Slerp``, one call each per frame, also compared kind by kind (our
translations alone against the splines, our rotations alone against the Slerps), and
a plain-Python ``Channel::Evaluate`` (a loop over keys to find the span, Horner one component
at a time; slerp per quaternion), timed on a subset and extrapolated per evaluation. Every
figure is a ratio against baselines measured in the same run. Exit status 1 only when the
values our timed runs wrote disagree with scipy's (beyond 1e-9); timings are never asserted.

    python bench/sampling_bench.py [--quick] [--json out.json]
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np
from common import bench_main, key_times, text_table  # also puts this checkout ahead of an installed copy
from scipy.interpolate import CubicHermiteSpline
from scipy.spatial.transform import Rotation, Slerp

from player import Channel, Clip, RotationChannel, Sampler, Track
from player.animation.key_block import KeyBlock

TRANSLATIONS, ROTATIONS, KEYS, DURATION = 12, 8, 30, 2.0
#: Motion-capture rate of the ``mocap`` layout (keys per second).
CAPTURE_RATE = 120
CHANNELS = TRANSLATIONS + ROTATIONS
FPS = 60.0
SIZES, QUICK_SIZES = (1, 100, 1_000, 10_000), (1, 100)
#: frames per timed run for a given instance count (fewer for big crowds, to stay fast)
FRAMES = {1: 600, 100: 300, 1_000: 60, 10_000: 20}
QUICK_FRAMES = {1: 120, 100: 60}
REPEATS, QUICK_REPEATS = 7, 2
#: plain-Python channel evaluations timed (then extrapolated per evaluation)
PYTHON_EVALUATIONS, QUICK_PYTHON_EVALUATIONS = 20_000, 4_000
TOLERANCE = 1e-9
#: The issue's targets.
TARGET_SCIPY, TARGET_SCIPY_MIN_N, TARGET_PYTHON, TARGET_SEQ_RANDOM = 5.0, 1_000, 100.0, 1.5


LAYOUTS = ("shared", "own", "mocap")


def build_clip(seed: int = 7, layout: str = "shared") -> Clip:
    """The 20-channel clip: smooth translations, slerp rotations, all cycling (seeded).

    ``layout="shared"`` keys every channel at one set of times; ``"own"`` jitters each channel's;
    ``"mocap"`` keys every channel at ``CAPTURE_RATE`` keys per second.
    """
    rng = np.random.default_rng(seed)
    keys = round(DURATION * CAPTURE_RATE) + 1 if layout == "mocap" else KEYS
    shared_times = np.linspace(0.0, DURATION, keys) if layout == "mocap" else key_times(rng, keys, DURATION)

    def key_track() -> np.ndarray:
        return key_times(rng, keys, DURATION) if layout == "own" else shared_times

    tracks = []
    for i in range(TRANSLATIONS):
        values = np.cumsum(rng.normal(0.0, 0.2 * math.sqrt(KEYS / keys), (keys, 3)), axis=0)
        channel = Channel(
            key_track(),
            values,
            rule_in="smooth",
            rule_out="smooth",
            pre="cycle",
            post="cycle",
        )
        tracks.append(Track(f"t{i}", "translation", channel))
    for i in range(ROTATIONS):
        axes = rng.normal(size=(keys, 3))
        angles = np.cumsum(rng.uniform(-0.6, 0.6, keys) * (KEYS / keys))
        quats = Rotation.from_rotvec(axes / np.linalg.norm(axes, axis=1, keepdims=True) * angles[:, None])
        channel = RotationChannel(
            key_track(), quats.as_quat(), interpolation="slerp", pre="cycle", post="cycle"
        )
        tracks.append(Track(f"r{i}", "rotation", channel))
    return Clip("bench", tracks)


def frame_times(count: int, frames: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Sequential (frames, N) playback times and random (frames, N) times (seeded)."""
    rng = np.random.default_rng(seed)
    offsets = rng.uniform(0.0, DURATION, count)
    sequential = offsets[None, :] + np.arange(frames)[:, None] / FPS
    random = rng.uniform(0.0, DURATION, (frames, count))
    return sequential, random


def best_of(repeats: int, run, setup=None) -> float:
    """Best wall time of ``run()`` over ``repeats`` runs, after one warm-up run.

    ``setup()``, if given, runs untimed before each run.
    """
    best = math.inf
    for repeat in range(repeats + 1):
        if setup is not None:
            setup()
        started = time.perf_counter()
        run()
        if repeat:
            best = min(best, time.perf_counter() - started)
    return best


class ScipyBaseline:
    """The translations as CubicHermiteSplines and one Slerp per rotation channel, each built once.

    Translation channels keyed at the same times share one spline of all their components
    (``CubicHermiteSpline`` takes (K, ...) values), as a scipy user would build it: one span
    search per frame for all of them, as our sampler makes. Slerp takes one rotation sequence.
    """

    def __init__(self, clip: Clip) -> None:
        self.slerps = []
        channels = [track.channel for track in clip.tracks if track.path == "translation"]
        for channel in channels:
            assert np.array_equal(channel.tangent_in, channel.tangent_out)  # smooth: in == out
        self.shared = all(np.array_equal(c.times, channels[0].times) for c in channels)
        if self.shared:  # one spline of (K, channels, 3) values
            values = np.stack([c.values for c in channels], axis=1)
            tangents = np.stack([c.tangent_out for c in channels], axis=1)
            self.splines = [CubicHermiteSpline(channels[0].times, values, tangents)]
        else:
            self.splines = [CubicHermiteSpline(c.times, c.values, c.tangent_out) for c in channels]
        for track in clip.tracks:
            if track.path == "rotation":
                channel = track.channel
                self.slerps.append(Slerp(channel.times, Rotation.from_quat(channel.values)))

    def translations(self, times: np.ndarray) -> list[np.ndarray]:
        """Every translation channel's (N, 3) values at ``times`` (wrapped to the cycle)."""
        wrapped = np.mod(times, DURATION)
        if self.shared:
            return list(np.moveaxis(self.splines[0](wrapped), 1, 0))
        return [s(wrapped) for s in self.splines]

    def rotations(self, times: np.ndarray) -> list[np.ndarray]:
        """Every rotation channel's (N, 4) quaternions at ``times`` (wrapped to the cycle)."""
        wrapped = np.mod(times, DURATION)
        return [s(wrapped).as_quat() for s in self.slerps]

    def evaluate(self, times: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Translations (N, 3) and rotations (N, 4) of every channel at ``times`` (wrapped to the cycle)."""
        return self.translations(times), self.rotations(times)


class PythonBaseline:
    """The seed's ``Channel::Evaluate`` in plain Python: linear key search, Horner per component."""

    def __init__(self, clip: Clip) -> None:
        self.channels = []
        for track in clip.tracks:
            channel = track.channel
            times = [float(t) for t in channel.times]
            if track.path == "translation":
                coefficients = channel.coefficients.tolist()  # (K-1, 4, D) as [A, B, C, D]
                inv_dt = channel.inv_dt.tolist()
                self.channels.append(("curve", times, coefficients, inv_dt))
            else:
                self.channels.append(("slerp", times, channel.aligned_values.tolist(), None))

    @staticmethod
    def span(times: list[float], t: float) -> int:
        """Index of the span holding ``t`` (a plain loop over the keys)."""
        last = len(times) - 2
        for i in range(last):
            if t < times[i + 1]:
                return i
        return last

    def evaluate(self, index: int, t: float) -> list[float]:
        """Value of channel ``index`` at time ``t`` (cycled into the key range)."""
        kind, times, data, inv_dt = self.channels[index]
        t = t % DURATION
        i = self.span(times, t)
        u = (t - times[i]) * (1.0 / (times[i + 1] - times[i]) if inv_dt is None else inv_dt[i])
        if kind == "curve":
            a, b, c, d = data[i]
            return [d[k] + u * (c[k] + u * (b[k] + u * a[k])) for k in range(len(d))]
        q0, q1 = data[i], data[i + 1]
        cos = sum(x * y for x, y in zip(q0, q1, strict=True))
        if cos > 0.9995:
            out = [x + u * (y - x) for x, y in zip(q0, q1, strict=True)]
        else:
            angle = math.acos(min(1.0, cos))
            s = math.sin(angle)
            w0, w1 = math.sin((1.0 - u) * angle) / s, math.sin(u * angle) / s
            out = [w0 * x + w1 * y for x, y in zip(q0, q1, strict=True)]
        norm = math.sqrt(sum(x * x for x in out))
        return [x / norm for x in out]


def random_search_seconds(compiled, times: np.ndarray, repeats: int) -> float | None:
    """Seconds the random-access span searches of ``times`` (frames, N) take on their own.

    Each key track is searched once per frame, as ``Sampler.sample`` does. ``None`` when some
    channels are sampled alone in one compiled pass (their searches cannot be timed apart).
    """
    if compiled.solo_groups:
        return None
    tracks = {}
    for name, block, _ in compiled.block_plan():
        tracks.setdefault(name, block)  # the blocks of one track share its search
    scratch = KeyBlock.new_scratch(times.shape[1])

    def run():
        for frame in times:
            column = frame[:, None]
            for block in tracks.values():
                block.locate(column, None, scratch)

    return best_of(repeats, run)


def playback(compiled, count: int, lead_in: np.ndarray):
    """``(setup, run_of)``: ``setup()`` starts a sampler with playback under way and
    ``run_of(times, mode)`` a run that samples every frame of ``times`` into its pose."""
    playing: list = []  # the sampler and the pose it samples into, frame after frame

    def setup() -> None:
        # Playback already under way: a new sampler plays the frame before the first timed
        # one (its cursors then hold spans; a first frame searches, as random access does).
        # Both modes then sample into that frame's pose (``out=``), as a player keeps one.
        sampler = Sampler(compiled, count)
        playing[:] = [sampler, sampler.sample(lead_in, "sequential")]

    def run_of(times: np.ndarray, mode: str):
        def run():
            sampler, pose = playing
            for frame in times:
                sampler.sample(frame, mode, out=pose)
            return pose

        return run

    return setup, run_of


def measure(clip: Clip, count: int, frames: int, repeats: int, python_evaluations: int) -> dict[str, object]:
    """Throughputs (channel evaluations per second) of ours and the baselines for ``count`` instances."""
    sequential, random = frame_times(count, frames, seed=count)
    evaluations = count * CHANNELS * frames
    compiled = clip.compile()
    lead_in = sequential[0] - 1.0 / FPS

    start, ours = playback(compiled, count, lead_in)
    seq_seconds = best_of(repeats, ours(sequential, "sequential"), start)
    random_seconds = best_of(repeats, ours(random, "random"), start)
    search_seconds = random_search_seconds(compiled, random, repeats)
    # Per kind, for the per-kind baselines: the translations alone and the rotations alone
    # (each a clip of its own, so each pays its own span search where the full clip shares one).
    kind_seconds = {}
    for kind in ("translation", "rotation"):
        part = Clip(kind, [track for track in clip.tracks if track.path == kind]).compile()
        part_start, part_run = playback(part, count, lead_in)
        kind_seconds[kind] = best_of(repeats, part_run(sequential, "sequential"), part_start)

    scipy_baseline = ScipyBaseline(clip)

    def spline_run():
        for frame in sequential:
            scipy_baseline.translations(frame)

    def slerp_run():
        for frame in sequential:
            scipy_baseline.rotations(frame)

    spline_seconds, slerp_seconds = best_of(repeats, spline_run), best_of(repeats, slerp_run)
    scipy_seconds = spline_seconds + slerp_seconds

    python_baseline = PythonBaseline(clip)
    subset = [float(t) for t in np.resize(sequential.reshape(-1), max(1, python_evaluations // CHANNELS))]

    def python_run():
        for t in subset:
            for index in range(CHANNELS):
                python_baseline.evaluate(index, t)

    python_seconds_subset = best_of(repeats, python_run)
    python_per_eval = python_seconds_subset / (len(subset) * CHANNELS)

    # Agreement, on the poses the timed runs write: the last sequential frame after playing
    # every frame before it (cursors under way) and the last random frame, ours vs scipy vs
    # plain Python.
    translation_error, rotation_error, python_error = 0.0, 0.0, 0.0
    for times, mode in ((sequential, "sequential"), (random, "random")):
        start()
        pose = ours(times, mode)()
        last = times[-1]
        splines, slerps = scipy_baseline.evaluate(last)
        for i, expected in enumerate(splines):
            got = pose.get(f"t{i}", "translation")
            translation_error = max(translation_error, float(np.abs(got - expected).max()))
        for i, expected in enumerate(slerps):
            got = pose.get(f"r{i}", "rotation")
            sign = np.where(np.sum(got * expected, axis=-1) < 0.0, -1.0, 1.0)[:, None]  # q ~ -q
            rotation_error = max(rotation_error, float(np.abs(got - sign * expected).max()))
        for n in range(min(count, 20)):
            for i in range(TRANSLATIONS):
                got = pose.get(f"t{i}", "translation")[n]
                python_error = max(
                    python_error, float(np.abs(got - python_baseline.evaluate(i, float(last[n]))).max())
                )
            for i in range(ROTATIONS):
                got = pose.get(f"r{i}", "rotation")[n]
                expected = np.array(python_baseline.evaluate(TRANSLATIONS + i, float(last[n])))
                python_error = max(python_error, float(1.0 - abs(np.dot(got, expected))))

    ours_seq, ours_random = evaluations / seq_seconds, evaluations / random_seconds
    scipy_rate, python_rate = evaluations / scipy_seconds, 1.0 / python_per_eval
    translation_evaluations = count * TRANSLATIONS * frames
    rotation_evaluations = count * ROTATIONS * frames
    return {
        "instances": count,
        "frames": frames,
        "blocks": len(getattr(compiled, "blocks", ())),  # older checkouts have none
        "evaluations": evaluations,
        "ours_sequential": ours_seq,
        "ours_random": ours_random,
        "scipy": scipy_rate,
        "python": python_rate,
        "python_evaluations_timed": len(subset) * CHANNELS,
        "seq_over_scipy": ours_seq / scipy_rate,
        "seq_over_python": ours_seq / python_rate,
        "seq_over_random": ours_seq / ours_random,
        # Per kind: our translations alone against CubicHermiteSpline, our rotations alone
        # against Slerp (the combined scipy figure is mostly Slerp's time).
        "ours_translation_sequential": translation_evaluations / kind_seconds["translation"],
        "ours_rotation_sequential": rotation_evaluations / kind_seconds["rotation"],
        "scipy_spline": translation_evaluations / spline_seconds,
        "scipy_slerp": rotation_evaluations / slerp_seconds,
        "scipy_spline_shared": scipy_baseline.shared,
        "translation_seq_over_spline": spline_seconds / kind_seconds["translation"],
        "rotation_seq_over_slerp": slerp_seconds / kind_seconds["rotation"],
        "scipy_slerp_share": slerp_seconds / scipy_seconds,
        # The share of a random-access frame spent searching, and the seq/random ratio if the
        # sequential search cost nothing: what sequential access can gain at most.
        "random_search_share": None if search_seconds is None else search_seconds / random_seconds,
        "seq_over_random_ceiling": None
        if search_seconds is None
        else random_seconds / max(random_seconds - search_seconds, 1e-12),
        "max_translation_difference_vs_scipy": translation_error,
        "max_rotation_difference_vs_scipy": rotation_error,
        "max_difference_vs_python": python_error,
    }


def run(quick: bool) -> dict[str, object]:
    """Every row of the table (per key layout) and the target verdicts, as a dict."""
    sizes = QUICK_SIZES if quick else SIZES
    frames = QUICK_FRAMES if quick else FRAMES
    repeats = QUICK_REPEATS if quick else REPEATS
    python_evaluations = QUICK_PYTHON_EVALUATIONS if quick else PYTHON_EVALUATIONS
    rows = []
    for layout in LAYOUTS:
        clip = build_clip(layout=layout)
        for n in sizes:
            rows.append({"layout": layout, **measure(clip, n, frames[n], repeats, python_evaluations)})
    agree = all(
        max(r["max_translation_difference_vs_scipy"], r["max_rotation_difference_vs_scipy"]) <= TOLERANCE
        for r in rows
    )

    def met(layout: str, key: str, target: float) -> bool | None:
        # None: not measured (no row with enough instances, e.g. --quick)
        big = [r for r in rows if r["layout"] == layout and r["instances"] >= TARGET_SCIPY_MIN_N]
        return all(r[key] >= target for r in big) if big else None

    return {
        "channels": {
            "translation": TRANSLATIONS,
            "rotation": ROTATIONS,
            "keys": KEYS,
            "duration": DURATION,
            "capture_rate": CAPTURE_RATE,
        },
        "quick": quick,
        "rows": rows,
        "agree": agree,
        "tolerance": TOLERANCE,
        "targets": {
            "seq_over_scipy_at_least": TARGET_SCIPY,
            "seq_over_scipy_min_instances": TARGET_SCIPY_MIN_N,
            "seq_over_python_at_least": TARGET_PYTHON,
            "seq_over_random_at_least": TARGET_SEQ_RANDOM,
            **{
                f"{layout}_{name}_met": met(layout, key, target)
                for layout in LAYOUTS
                for name, key, target in (
                    ("scipy", "seq_over_scipy", TARGET_SCIPY),
                    ("spline", "translation_seq_over_spline", TARGET_SCIPY),
                    ("python", "seq_over_python", TARGET_PYTHON),
                    ("seq_random", "seq_over_random", TARGET_SEQ_RANDOM),
                )
            },
        },
    }


def rate(value: float) -> str:
    """An evaluations-per-second figure, compact."""
    return f"{value:.3g}" if value < 1e3 else f"{value / 1e6:.3f}M"


def verdict(met: bool | None) -> str:
    return "not measured" if met is None else ("met" if met else "NOT met")


def table(result: dict[str, object]) -> str:
    """The result as a text table plus agreement and the target verdicts."""
    header = (
        "keys",
        "N",
        "frames",
        "ours seq/s",
        "ours rand/s",
        "scipy/s",
        "python/s",
        "seq/scipy",
        "tr/spline",
        "rot/slerp",
        "seq/python",
        "seq/rand",
        "search %",
        "seq/rand max",
    )
    rows = [
        (
            r["layout"],
            str(r["instances"]),
            str(r["frames"]),
            rate(r["ours_sequential"]),
            rate(r["ours_random"]),
            rate(r["scipy"]),
            rate(r["python"]),
            f"{r['seq_over_scipy']:.2f}",
            f"{r['translation_seq_over_spline']:.2f}",
            f"{r['rotation_seq_over_slerp']:.2f}",
            f"{r['seq_over_python']:.1f}",
            f"{r['seq_over_random']:.2f}",
            "-" if r["random_search_share"] is None else f"{100 * r['random_search_share']:.0f}",
            "-" if r["seq_over_random_ceiling"] is None else f"{r['seq_over_random_ceiling']:.2f}",
        )
        for r in result["rows"]
    ]
    lines = text_table(header, rows)
    targets = result["targets"]
    worst = max(r["max_translation_difference_vs_scipy"] for r in result["rows"])
    worst_rot = max(r["max_rotation_difference_vs_scipy"] for r in result["rows"])
    slerp_share = [r["scipy_slerp_share"] for r in result["rows"]]
    worst_py = max(r["max_difference_vs_python"] for r in result["rows"])
    c = result["channels"]
    lines += [
        "",
        f"clip: {c['translation']} smooth translation + {c['rotation']} slerp rotation channels, "
        f"{c['keys']} keys (mocap: {round(c['duration'] * c['capture_rate']) + 1}) over {c['duration']:g} s, "
        "cycling; rates are channel evaluations per second (instances x 20 channels x frames / s)",
        "scipy: CubicHermiteSpline (one for all translations where they share key times, else one per "
        "channel) + one Slerp per rotation channel, one call each per frame on the sequential times; "
        f"Slerp takes {100 * min(slerp_share):.0f}-{100 * max(slerp_share):.0f} % of scipy's time",
        "tr/spline: our translations alone (a clip of them) against the CubicHermiteSplines; rot/slerp: "
        "our rotations alone against the Slerps (each part pays its own span search)",
        "python: plain-Python Channel::Evaluate timed on a subset "
        f"({result['rows'][0]['python_evaluations_timed']} evaluations per row) "
        "and extrapolated per evaluation",
        "search %: share of a random-access frame spent in the span searches (timed alone); seq/rand max: "
        "about the seq/rand ratio if sequential searching cost nothing, random frame / (random frame - "
        "searches) ('-': channels keyed alone share one compiled pass, not timed apart)",
        f"agree: {'yes' if result['agree'] else 'no'} (max |ours - scipy| on translations {worst:.2e}, "
        f"rotations {worst_rot:.2e} (q ~ -q), tolerance {result['tolerance']:g}; vs python {worst_py:.1e}); "
        "checked on the poses the timed runs wrote",
        "keys: shared = every channel keyed at the same times (one block per kind); "
        f"own = each channel at its own times; mocap = shared, {result['channels']['capture_rate']} keys "
        "per second (a 60 fps playhead moves two spans a frame)",
        f"targets, judged on the rows with >= {targets['seq_over_scipy_min_instances']} instances:",
        *(
            f"  {layout:>6} keys: seq >= {targets['seq_over_scipy_at_least']:g}x scipy: "
            f"{verdict(targets[f'{layout}_scipy_met'])} "
            f"(translations alone vs CubicHermiteSpline: {verdict(targets[f'{layout}_spline_met'])}); "
            f">= {targets['seq_over_python_at_least']:g}x plain python: "
            f"{verdict(targets[f'{layout}_python_met'])}; "
            f">= {targets['seq_over_random_at_least']:g}x random: "
            f"{verdict(targets[f'{layout}_seq_random_met'])}"
            for layout in LAYOUTS
        ),
    ]
    return "\n".join(line.rstrip() for line in lines)


def main(argv: list[str] | None = None) -> int:
    """Command line entry: run, print the table, write JSON; 1 when ours and scipy disagree."""
    return bench_main(
        argv,
        __doc__.splitlines()[0],
        "only N = 1 and 100, fewer frames (CI)",
        run,
        table,
        lambda result: 0 if result["agree"] else 1,
    )


if __name__ == "__main__":
    sys.exit(main())
