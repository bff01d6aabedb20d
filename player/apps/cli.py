"""The ``player`` command: info, sample, fit, bake and plot on clip, glTF and BVH files.

Errors in what the user gave (files, arguments) print one line on stderr and exit with 2;
Ctrl-C exits with 130 and SIGTERM with 143, both after removing half-written outputs.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import closing, contextmanager, suppress
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from player import __version__, interrupts
from player.animation.binding import PoseBinding
from player.animation.clip import Clip
from player.animation.looping import LOOP_MODES
from player.animation.rotation_channel import RotationChannel
from player.animation.sampler import Sampler
from player.animation.warm_up import warm_up
from player.apps.progress import is_terminal, progress_bar, say
from player.atomic_write import check_replaceable
from player.errors import InvalidArgumentError, OutputExistsError, PlayerError, PlayerWarning
from player.loaders.clip_file import save_clip
from player.loaders.files import choose_clip, file_kind, load_clips
from player.loaders.model import Model
from player.rendering.stage import Stage

if TYPE_CHECKING:
    from player.apps.plot import PngWriter

EXIT_USAGE = 2
#: Exit status after SIGTERM (128 + the signal's number, as shells report it).
EXIT_TERMINATED = interrupts.TERMINATED
#: What fit and bake write, and what plots are.
CLIP_OUTPUTS = (".clip.json", ".json")
PLOT_OUTPUTS = (".png",)


class UsageError(Exception):
    """A command-line argument is wrong (reported like argparse's own errors)."""


#: What argparse reads as a negative number rather than an option (its own misses -1e-3).
_NEGATIVE_NUMBER = re.compile(r"^-(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?$")


def _drop_stdout() -> None:
    """Point standard output at /dev/null, so that what is still buffered for a full disk or a
    closed pipe is not flushed again at exit (a second error, as a traceback)."""
    with suppress(OSError):
        sys.stdout.flush()
    try:
        descriptor = sys.stdout.fileno()
    except (OSError, ValueError):  # not a real file (captured, replaced): nothing to redirect
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, descriptor)
    os.close(devnull)


class _Parser(argparse.ArgumentParser):
    """argparse that reports a bad command line in one line instead of usage plus error, and
    takes negative numbers in scientific notation (``--at -1e-3``) as values, as it does -0.5."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{self.prog}: {message}")


def _finite(text: str) -> float:
    """A finite number."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid number {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def _positive(text: str) -> float:
    """A finite number greater than zero."""
    value = _finite(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"must be greater than 0, got {text!r}")
    return value


def _seed(text: str) -> int:
    """A whole number >= 0 (numpy's seeds)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0, got {text!r}")
    return value


def _loop_option(command: argparse.ArgumentParser) -> None:
    """``--loop``: how playheads past a clip's end map back into it."""
    command.add_argument(
        "--loop",
        choices=LOOP_MODES,
        help="past a clip's end: clip (its channels' extrapolation), repeat, pingpong or once "
        "(default: repeat for a model's own clips, else clip)",
    )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    parser = _Parser(prog="player", description="Real-time keyframe animation player.")
    parser.add_argument("--version", action="version", version=f"player {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    info = commands.add_parser("info", help="summarize a clip, glTF or BVH file")
    info.add_argument("file", help="a .clip.json, .gltf, .glb or .bvh file")
    info.add_argument("--json", action="store_true", help="print the summary as JSON")
    info.set_defaults(run=run_info)

    sample = commands.add_parser(
        "sample", help="print channel values (clips) or node transforms (models) as JSON"
    )
    sample.add_argument("file", help="a .clip.json, .gltf, .glb or .bvh file")
    sample.add_argument("--clip", help="clip name inside a model (default: the first)")
    sample.add_argument(
        "--at", nargs="+", type=_finite, required=True, metavar="T", help="clip times in seconds"
    )
    sample.add_argument("--world", action="store_true", help="models: add each node's 4x4 world matrix")
    sample.add_argument(
        "--mode",
        choices=("sequential", "random"),
        default="random",
        help="span search (both give identical values)",
    )
    sample.set_defaults(run=run_sample)

    fit = commands.add_parser("fit", help="fit keyframes with tangents to sampled data within a tolerance")
    fit.add_argument("file", help="a .bvh, .gltf, .glb or .clip.json file")
    fit.add_argument("--clip", help="clip name inside a model (default: the first)")
    fit.add_argument(
        "--tol", type=_positive, default=0.5, help="position tolerance in scene units (default 0.5)"
    )
    fit.add_argument(
        "--angle-tol", type=_positive, default=0.5, help="rotation tolerance in degrees (default 0.5)"
    )
    fit.add_argument(
        "--smooth",
        action="store_true",
        help="one tangent per key for both sides: curves without velocity jumps at keys (more keys)",
    )
    fit.add_argument("--out", required=True, help="output .clip.json")
    fit.add_argument("--json", action="store_true", help="print the statistics as JSON")
    fit.add_argument(
        "--plot", help="also write a PNG of raw samples against the fit (with --channel, or the first 8)"
    )
    fit.add_argument("--channel", help="TARGET/PATH to plot (with --plot)")
    fit.add_argument("--force", action="store_true", help="overwrite existing output files")
    fit.add_argument("--quiet", action="store_true", help="no progress bar")
    fit.set_defaults(run=run_fit)

    bake = commands.add_parser("bake", help="sample a clip at a fixed rate into linear keys")
    bake.add_argument("file", help="a .clip.json, .gltf, .glb or .bvh file")
    bake.add_argument("--clip", help="clip name inside a model (default: the first)")
    bake.add_argument("--fps", type=_positive, required=True, help="samples per second")
    bake.add_argument("--out", required=True, help="output .clip.json")
    bake.add_argument("--force", action="store_true", help="overwrite an existing output file")
    bake.set_defaults(run=run_bake)

    plot = commands.add_parser("plot", help="draw curves with keys, tangent handles and extrapolation")
    plot.add_argument("file", help="a .clip.json, .gltf, .glb or .bvh file")
    plot.add_argument("--clip", help="clip name inside a model (default: the first)")
    plot.add_argument("--channel", help="TARGET/PATH to draw (default: all, the first 16 of more)")
    plot.add_argument("--out", required=True, help="output .png")
    plot.add_argument("--force", action="store_true", help="overwrite an existing output file")
    plot.set_defaults(run=run_plot)

    render = commands.add_parser("render", help="render frames headless (EGL) to PNG, MP4 or GIF")
    render.add_argument(
        "scene", nargs="?", help="a .scene.toml, model or clip file (default: the built-in scene)"
    )
    _view_options(render)
    render.add_argument("--fps", type=_positive, default=30.0, help="frames per second (default 30)")
    render.add_argument(
        "--frames", help="frame numbers A:B, B excluded, or N for 0:N (default: one frame, 0)"
    )
    render.add_argument("--time", type=_finite, help="render one still at this time instead of --frames")
    _loop_option(render)
    render.add_argument(
        "--out",
        help="DIR/frame_{:04d}.png, clip.mp4, clip.gif or still.png (default for one frame: render.png)",
    )
    render.add_argument("--force", action="store_true", help="overwrite existing output files")
    _gpu_option(render)
    render.set_defaults(run=run_render)

    play = commands.add_parser("play", help="play in a window (glfw)")
    play.add_argument(
        "file", nargs="?", help="a .scene.toml, model, clip or BVH file (default: the built-in scene)"
    )
    play.add_argument("--clip", help="clip name inside a model (default: the first)")
    play.add_argument("--size", default="1280x720", help="window size WIDTHxHEIGHT (default 1280x720)")
    play.add_argument("--msaa", type=int, default=4, choices=(0, 2, 4), help="multisampling (default 4)")
    play.add_argument("--frames", help="close after this many frames, N or A:B (for scripts and tests)")
    _loop_option(play)
    _gpu_option(play)
    play.set_defaults(run=run_play)

    crowd = commands.add_parser(
        "crowd", help="a crowd: N characters with their own offsets, speeds and clips"
    )
    crowd.add_argument("--count", type=int, default=100, help="number of characters (default 100)")
    crowd.add_argument("--model", help="a glTF/GLB or BVH model (default: the built-in robot)")
    crowd.add_argument(
        "--clip", action="append", default=[], help="a clip file (repeatable; default: the model's clips)"
    )
    crowd.add_argument("--seed", type=_seed, default=0, help="seed of offsets, speeds, clips and tints")
    crowd.add_argument("--headless", action="store_true", help="render to --out instead of opening a window")
    crowd.add_argument("--size", default="1280x720", help="image size WIDTHxHEIGHT (default 1280x720)")
    crowd.add_argument("--msaa", type=int, default=4, choices=(0, 2, 4), help="multisampling (default 4)")
    crowd.add_argument("--fps", type=_positive, help="headless: frames per second (default 30)")
    crowd.add_argument("--time", type=_finite, help="time of a headless still (default 1)")
    crowd.add_argument(
        "--frames", help="headless: frame numbers A:B, B excluded, or N for 0:N; window: close after as many"
    )
    crowd.add_argument("--out", help="output image or video (with --headless)")
    crowd.add_argument("--force", action="store_true", help="overwrite an existing output file")
    _loop_option(crowd)
    crowd.add_argument("--quiet", action="store_true", help="no progress bar")
    _gpu_option(crowd)
    crowd.set_defaults(run=run_crowd)

    view = commands.add_parser(
        "view", help="view a (skinned) glTF model, one or many, in a window or headless"
    )
    view.add_argument("model", help="a .gltf or .glb file")
    view.add_argument(
        "--clip",
        help="clip to play (default: the model's clips in turn, one per instance; one plays the first)",
    )
    view.add_argument("--count", type=int, default=1, help="number of instances (default 1)")
    view.add_argument("--seed", type=_seed, default=0, help="seed of offsets, speeds and tints")
    view.add_argument("--headless", action="store_true", help="render to --out instead of opening a window")
    view.add_argument("--size", default="1280x720", help="image size WIDTHxHEIGHT (default 1280x720)")
    view.add_argument("--msaa", type=int, default=4, choices=(0, 2, 4), help="multisampling (default 4)")
    view.add_argument("--fps", type=_positive, help="headless: frames per second (default 30)")
    view.add_argument("--time", type=_finite, help="time of a headless still")
    view.add_argument(
        "--frames", help="headless: frame numbers A:B, B excluded, or N for 0:N; window: close after as many"
    )
    _loop_option(view)
    view.add_argument("--out", help="output image or video (with --headless)")
    view.add_argument("--force", action="store_true", help="overwrite existing output files")
    view.add_argument("--quiet", action="store_true", help="no progress bar")
    _gpu_option(view)
    view.set_defaults(run=run_view)
    return parser


def _gpu_option(command: argparse.ArgumentParser) -> None:
    """``--gpu-animation``: animate characters with compute shaders (OpenGL 4.3+)."""
    command.add_argument(
        "--gpu-animation",
        action="store_true",
        help="sample clips and run hierarchies in a compute shader (needs OpenGL 4.3)",
    )


def _view_options(command: argparse.ArgumentParser) -> None:
    """Options shared by the rendering commands."""
    command.add_argument("--clip", help="clip name inside a model (default: the first)")
    command.add_argument("--size", default="1280x720", help="image size WIDTHxHEIGHT (default 1280x720)")
    command.add_argument(
        "--msaa", type=int, default=4, choices=(0, 2, 4), help="multisampling samples (default 4)"
    )
    command.add_argument("--quiet", action="store_true", help="no progress bar")


def _emit(document: Any) -> None:
    """Print a JSON document on one line."""
    sys.stdout.write(json.dumps(document) + "\n")


def _clip_of(arguments: argparse.Namespace) -> tuple[Model | None, Clip]:
    """The model (if any) and the chosen clip of the file named on the command line."""
    model, clips = load_clips(arguments.file)
    return model, choose_clip(arguments.file, clips, getattr(arguments, "clip", None))


# -- info ---------------------------------------------------------------------------------------
def clip_summary(clip: Clip) -> dict[str, Any]:
    """Name, time range and per-channel facts of a clip."""
    channels = []
    for track in clip.tracks:
        channel = track.channel
        if isinstance(channel, RotationChannel):
            interpolation = channel.interpolation
        else:
            interpolation = "/".join(sorted(set(channel.rule_in) | set(channel.rule_out)))
        channels.append(
            {
                "target": track.target,
                "path": track.path,
                "keys": channel.key_count,
                "interpolation": interpolation,
                "pre": channel.pre,
                "post": channel.post,
            }
        )
    interpolations = sorted({c["interpolation"] for c in channels})
    return {
        "name": clip.name,
        "start": clip.start,
        "end": clip.end,
        "duration": clip.duration,
        "channels": len(channels),
        "interpolations": interpolations,
        "tracks": channels,
    }


def file_summary(path: str) -> dict[str, Any]:
    """What ``player info`` reports for any supported file (a glTF file's images are checked
    from their headers, not decoded: nothing here reports pixels)."""
    if file_kind(path) == "gltf":
        from player.loaders.gltf import load_gltf

        model: Model | None = load_gltf(path, decode_images=False)
        clips = dict(model.clips)
    else:
        model, clips = load_clips(path)
    if model is None:
        clip = next(iter(clips.values()))
        return {"file": path, "kind": "clip", **clip_summary(clip)}
    summary: dict[str, Any] = {
        "file": path,
        "kind": Path(path).suffix.lower().lstrip("."),
        "nodes": model.skeleton.count,
        "meshes": len(model.meshes),
    }
    info = getattr(model, "info", None)  # glTF models carry counts of what the file holds
    if info is not None:
        summary.update({"meshes": info.meshes, "primitives": info.primitives, "skins": info.skins})
        summary["skipped_primitives"] = list(info.skipped_primitives)  # points and lines: not drawn
    animations = []
    for clip in clips.values():
        entry = {key: value for key, value in clip_summary(clip).items() if key != "tracks"}
        if info is not None and clip.name in info.interpolations:
            entry["interpolations"] = sorted(info.interpolations[clip.name])  # the file's sampler names
        animations.append(entry)
    summary["animations"] = animations
    return summary


def run_info(arguments: argparse.Namespace) -> int:
    """``player info``: a summary of the file, as text or JSON."""
    summary = file_summary(arguments.file)
    if arguments.json:
        _emit(summary)
        return 0
    lines = [f"{summary['file']} ({summary['kind']})"]
    if summary["kind"] == "clip":
        lines.append(f"  clip {summary['name']!r}: {summary['duration']:g} s, {summary['channels']} channels")
        lines += [
            f"    {t['target']}.{t['path']}: {t['keys']} keys, {t['interpolation']}, "
            f"pre {t['pre']}, post {t['post']}"
            for t in summary["tracks"]
        ]
    else:
        facts = ", ".join(
            f"{summary[k]} {k}" for k in ("nodes", "meshes", "primitives", "skins") if k in summary
        )
        lines.append(f"  {facts}")
        lines += [f"  skipped (not drawn): {where}" for where in summary.get("skipped_primitives", ())]
        for clip in summary["animations"]:
            lines.append(
                f"  animation {clip['name']!r}: {clip['duration']:g} s, {clip['channels']} channels, "
                f"{', '.join(clip['interpolations'])}"
            )
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


# -- sample -------------------------------------------------------------------------------------
def sample_document(
    model: Model | None, clip: Clip, times: np.ndarray, world: bool, mode: str
) -> dict[str, Any]:
    """Channel values (clip files) or every node's local (and world) transform (models) at ``times``."""
    pose = Sampler(clip, len(times)).sample(times, mode=mode)
    if model is None:
        channels = [
            {"target": t.target, "path": t.path, "values": pose.get(t.target, t.path).tolist()}
            for t in clip.tracks
        ]
        return {"clip": clip.name, "times": times.tolist(), "channels": channels}
    binding = PoseBinding(model.skeleton, clip.compile())
    local = binding.local_transforms(pose)
    skeleton = model.skeleton
    matrices = None
    if world:
        with np.errstate(over="ignore", invalid="ignore"):
            matrices = skeleton.world_matrices(
                skeleton.local_matrices(local.translation, local.rotation, local.scale)
            )
        overflow = skeleton.overflow(matrices)  # JSON has no inf or NaN
        if overflow is not None:
            at, reason = overflow
            raise InvalidArgumentError(f"{model.path}: at t = {times[at]:g} {reason}", field="at")
    nodes = []
    for index, name in enumerate(skeleton.names):
        entry: dict[str, Any] = {
            "index": index,
            "name": name,
            "translation": local.translation[:, index].tolist(),
            "rotation": local.rotation[:, index].tolist(),
            "scale": local.scale[:, index].tolist(),
        }
        if matrices is not None:
            entry["world"] = matrices[:, index].tolist()
        nodes.append(entry)
    return {"clip": clip.name, "times": times.tolist(), "nodes": nodes}


def run_sample(arguments: argparse.Namespace) -> int:
    """``player sample``: JSON values at each requested time."""
    model, clip = _clip_of(arguments)
    times = np.array(arguments.at, dtype=np.float64)
    _emit(sample_document(model, clip, times, arguments.world, arguments.mode))
    return 0


# -- fit, bake, plot ----------------------------------------------------------------------------
def _output(text: str, extensions: tuple[str, ...], force: bool, command: str, option: str = "--out") -> Path:
    """An output file name checked before any work: its extension, no folder in the way, and an
    existing file only with ``--force``."""
    path = Path(text)
    if not any(path.name.lower().endswith(ext) and len(path.name) > len(ext) for ext in extensions):
        raise UsageError(f"player {command}: {option} {text!r} must end in {' or '.join(extensions)}")
    if path.is_dir():
        raise UsageError(f"player {command}: {option} {text!r} is a directory")
    folder = path.parent
    if not folder.is_dir():  # found now, not after the work (and after other outputs are written)
        problem = "is not a folder" if folder.exists() else "does not exist"
        raise UsageError(f"player {command}: {option} {text!r}: the folder {folder} {problem}")
    try:
        check_replaceable(path)
    except OSError as error:
        raise UsageError(f"player {command}: {option} {text!r}: {error.strerror}") from None
    if os.path.lexists(path) and not force:
        raise UsageError(f"player {command}: {text} exists; pass --force to overwrite it")
    return path


def run_fit(arguments: argparse.Namespace) -> int:
    """``player fit``: fewest keys within the tolerances; prints the statistics."""
    from player.animation.fitting import fit_clip, format_report

    _output(arguments.out, CLIP_OUTPUTS, arguments.force, "fit")
    if arguments.plot is not None:
        _output(arguments.plot, PLOT_OUTPUTS, arguments.force, "fit", "--plot")
    elif arguments.channel is not None:
        raise UsageError("player fit: --channel chooses what --plot draws; give --plot too")
    _, clip = _clip_of(arguments)
    if arguments.plot is not None:  # a bad --channel (or nothing to plot) fails before anything is written
        from player.apps.plot import select_tracks

        if not clip.tracks:
            raise InvalidArgumentError(f"{arguments.file}: nothing to plot: the clip has no channels")
        try:
            select_tracks(clip.tracks, arguments.channel)
        except InvalidArgumentError as failure:  # which file has no such channel, as plot says
            raise InvalidArgumentError(f"{arguments.file}: {failure}", field=failure.field) from None
    try:
        with _fit_progress(arguments.quiet) as progress:
            fitted, report = fit_clip(
                clip, arguments.tol, arguments.angle_tol, smooth=arguments.smooth, progress=progress
            )
    except InvalidArgumentError as failure:  # the file's data cannot be fitted: name the file
        raise InvalidArgumentError(
            f"{arguments.file}: {failure}", field=failure.field, key=failure.key
        ) from None
    interrupts.check()
    plot: list[tuple[Path, bytes, bool]] = []
    if arguments.plot:  # made first and kept: an interrupt while it is made leaves no file
        _plot_fit(clip, fitted, arguments, write=lambda *png: plot.append(png))
    with interrupts.final():  # both files together, and then all is done
        save_clip(fitted, arguments.out, overwrite=arguments.force)
        if plot:
            from player.apps.plot import write_png

            write_png(*plot[0])
    if arguments.json:
        _emit(report.to_dict())
    else:
        sys.stdout.write(format_report(report) + "\n")
        from player.apps.plot import FIT_PANELS

        if arguments.plot and arguments.channel is None and len(fitted.tracks) > FIT_PANELS:
            sys.stdout.write(
                f"plotted the first {FIT_PANELS} of {len(fitted.tracks)} channels in {arguments.plot}; "
                "pick one with --channel\n"
            )
    return 0


#: Seconds a fit runs before its progress bar shows (most fits take less and print none).
FIT_PROGRESS_DELAY = 0.5


@contextmanager
def _fit_progress(quiet: bool) -> Iterator[Callable[[int, int], None] | None]:
    """A ``fit_clip`` progress callback drawing a bar in raw samples on stderr (None if ``quiet``
    or stderr is not a terminal), shown once the fit has run ``FIT_PROGRESS_DELAY`` seconds and
    cleared when it ends; a terminal that refuses it stops the bar alone (``progress.BarStream``)."""
    if quiet or not is_terminal(sys.stderr):
        yield None
        return
    bar = None

    def advance(done: int, total: int) -> None:
        nonlocal bar
        if bar is None:
            bar = progress_bar(total=total, desc="fit", unit="sample", delay=FIT_PROGRESS_DELAY)
        bar.update(done - bar.n)

    try:
        yield advance
    finally:
        if bar is not None:
            bar.close()


def _plot_fit(raw_clip: Clip, fitted: Clip, arguments: argparse.Namespace, write: PngWriter) -> None:
    """The raw samples (those the fit reproduced: ``fitting.raw_samples``) against the fitted
    channels (the first ``FIT_PANELS``), its PNG given to ``write``."""
    from player.animation.fitting import raw_samples
    from player.apps.plot import FIT_PANELS, plot_fit, select_tracks

    chosen = select_tracks(fitted.tracks, arguments.channel)[:FIT_PANELS]
    raw = []
    for track in chosen:
        times, values = raw_samples(raw_clip.track(track.target, track.path).channel)
        raw.append((f"{track.target}/{track.path}", times, values))
    tolerances = [arguments.angle_tol if t.path == "rotation" else arguments.tol for t in chosen]
    interrupts.check()  # a Ctrl-C numba swallowed while fitting: nothing written yet
    plot_fit(
        raw,
        chosen,
        arguments.plot,
        title=f"{raw_clip.name}: fit",
        tolerances=tolerances,
        overwrite=arguments.force,
        write=write,
    )


def run_bake(arguments: argparse.Namespace) -> int:
    """``player bake``: the clip sampled at ``--fps`` into linear keys."""
    from player.animation.baking import bake_clip

    _output(arguments.out, CLIP_OUTPUTS, arguments.force, "bake")
    _, clip = _clip_of(arguments)
    try:
        baked = bake_clip(clip, arguments.fps)
    except InvalidArgumentError as failure:  # name the file, as fit does
        raise InvalidArgumentError(
            f"{arguments.file}: {failure}", field=failure.field, key=failure.key
        ) from None
    interrupts.check()
    with interrupts.final():  # written is done: a signal from now on is too late to stop anything
        save_clip(baked, arguments.out, overwrite=arguments.force)
    keys = sum(track.channel.key_count for track in baked.tracks)
    sys.stdout.write(
        f"baked {clip.name!r} at {arguments.fps:g} fps: {len(baked.tracks)} channels, {keys} keys "
        f"-> {arguments.out}\n"
    )
    return 0


def run_plot(arguments: argparse.Namespace) -> int:
    """``player plot``: a PNG of the chosen curves (without ``--channel``, the first panels' worth)."""
    from player.apps.plot import MAX_PANELS, plot_tracks, select_tracks, write_png

    _output(arguments.out, PLOT_OUTPUTS, arguments.force, "plot")
    _, clip = _clip_of(arguments)
    title = f"{Path(arguments.file).name}: {clip.name}"
    interrupts.check()
    plot: list[tuple[Path, bytes, bool]] = []  # made first and kept, then written as fit does
    try:  # what is wrong with the clip names the file
        tracks = select_tracks(clip.tracks, arguments.channel)
        shown = tracks[:MAX_PANELS]
        plot_tracks(
            shown,
            arguments.out,
            title=title,
            clip_range=(clip.start, clip.end),
            overwrite=arguments.force,
            write=lambda *png: plot.append(png),
        )
    except InvalidArgumentError as failure:
        if failure.field == "out":  # about the output, which names itself
            raise
        raise InvalidArgumentError(f"{arguments.file}: {failure}", field=failure.field) from None
    with interrupts.final():  # written is done: a signal from now on is too late to stop anything
        write_png(*plot[0])
    more = (
        ""
        if len(shown) == len(tracks)
        else f" (the first {len(shown)} of {len(tracks)} channels; pick one with --channel)"
    )
    sys.stdout.write(f"wrote {arguments.out}{more}\n")
    return 0


def _write_frames(
    make_stage: Callable[[], Stage],
    times: np.ndarray,
    arguments: argparse.Namespace,
    fps: float,
    first_frame: int = 0,
) -> None:
    """Render ``times`` headless and write them to ``--out``. The output is opened (its name,
    folder and existing files checked) before ``make_stage`` loads anything, as every command
    checks its outputs first (an existing --out had been found only after the input loaded)."""
    from player.apps.render import parse_size, render_images
    from player.rendering.output import open_sink

    size = parse_size(arguments.size)
    with open_sink(arguments.out, fps, len(times), force=arguments.force, first_frame=first_frame) as sink:
        stage = make_stage()
        progress = not getattr(arguments, "quiet", False)
        gpu = getattr(arguments, "gpu_animation", False)
        frames = render_images(stage, times, size, arguments.msaa, progress=progress, gpu_animation=gpu)
        with closing(frames):  # a failed write releases the GL objects now, not at garbage collection
            for image in frames:
                sink.write(image)
        interrupts.check()  # one kept while the GL objects were released: nothing is published
        sink.close(commit=interrupts.final)  # once the file is in place, all is done
    merged = ""
    stored = getattr(sink, "gif_frames", len(times))
    if stored < len(times):
        merged = f" (as {stored} GIF frame{'s' if stored != 1 else ''}: identical frames in a row are one)"
    sys.stdout.write(f"wrote {len(times)} frame{'s' if len(times) != 1 else ''} -> {arguments.out}{merged}\n")


def _frames_of(arguments: argparse.Namespace, command: str) -> range | None:
    """``--frames`` as a range (None when not given); with ``--time`` too, a usage error."""
    from player.apps.render import parse_frames

    if arguments.frames is None:
        return None
    if getattr(arguments, "time", None) is not None:
        raise UsageError(f"player {command}: give --time (one still) or --frames (a sequence), not both")
    return parse_frames(arguments.frames)


def run_render(arguments: argparse.Namespace) -> int:
    """``player render``: headless frames of a scene (default: the built-in one)."""
    from player.apps.render import sequence_times
    from player.rendering.scene_stage import stage_from_file

    frames = _frames_of(arguments, "render")
    times = sequence_times(frames, arguments.time, arguments.fps)
    if arguments.out is None:
        if len(times) != 1:
            raise UsageError(
                "player render: --out is required for a sequence (e.g. --out frames/frame_{:04d}.png)"
            )
        arguments.out = "render.png"
    first = 0 if frames is None else frames.start
    scene = lambda: stage_from_file(arguments.scene, arguments.clip, arguments.loop)  # noqa: E731
    _write_frames(scene, times, arguments, arguments.fps, first)
    return 0


def _count(value: int, command: str) -> int:
    if not 1 <= value <= 100_000:
        raise UsageError(f"player {command}: --count must be 1..100000, got {value}")
    return value


#: Options that only a headless run uses: without ``--headless`` a window opens and writes nothing.
HEADLESS_ONLY = ("out", "time", "fps", "force", "quiet")
#: Frames per second of a headless crowd or view run without ``--fps``.
DEFAULT_FPS = 30.0


def _check_headless_options(arguments: argparse.Namespace, command: str) -> None:
    """Refuse headless-only options for a window (before anything loads): they were ignored,
    so ``player crowd --out c.png`` played a window, wrote nothing and exited 0."""
    if arguments.headless:
        return
    given = [  # ``--time 0`` is given too (0.0 == False)
        f"--{name}"
        for name in HEADLESS_ONLY
        if (value := getattr(arguments, name)) is not None and value is not False
    ]
    if given:
        raise UsageError(
            f"player {command}: {' and '.join(given)} {'needs' if len(given) == 1 else 'need'} "
            "--headless (without it a window opens and writes nothing)"
        )


def _headless_or_window(
    make_stage: Callable[[], Stage], arguments: argparse.Namespace, command: str, title: str
) -> int:
    """Render ``--frames`` (or the still at ``--time``, default ``still``) to ``--out`` with
    ``--headless``; else open a window that closes after ``--frames``' count, if given."""
    from player.apps.render import sequence_times

    frames = _frames_of(arguments, command)
    if not arguments.headless:
        from player.apps.window import play_stage

        limit = None if frames is None else len(frames)
        gpu = getattr(arguments, "gpu_animation", False)
        return play_stage(make_stage(), arguments.size, arguments.msaa, limit, title=title, gpu_animation=gpu)
    if not arguments.out:
        raise UsageError(f"player {command}: --headless needs --out")
    fps = DEFAULT_FPS if arguments.fps is None else arguments.fps
    still = arguments.time if arguments.time is not None else STILL_TIME[command]
    times = sequence_times(frames, None if frames is not None else still, fps)
    _write_frames(make_stage, times, arguments, fps, 0 if frames is None else frames.start)
    return 0


#: The time of a headless still when neither --time nor --frames is given.
STILL_TIME = {"crowd": 1.0, "view": 0.0}


def run_crowd(arguments: argparse.Namespace) -> int:
    """``player crowd``: N characters on a grid, in a window or rendered headless."""
    from player.rendering.scene_stage import crowd_stage

    _check_headless_options(arguments, "crowd")
    count = _count(arguments.count, "crowd")
    return _headless_or_window(
        lambda: crowd_stage(arguments.model, arguments.clip, count, seed=arguments.seed, loop=arguments.loop),
        arguments,
        "crowd",
        "player crowd",
    )


def run_view(arguments: argparse.Namespace) -> int:
    """``player view``: one model, or ``--count`` copies at different times, shown or rendered."""
    from player.rendering.scene_stage import crowd_stage

    _check_headless_options(arguments, "view")
    count = _count(arguments.count, "view")

    def make_stage() -> Stage:
        return crowd_stage(
            arguments.model,
            [],
            count,
            seed=arguments.seed,
            clip_name=arguments.clip,
            loop=arguments.loop,
            clips_in_turn=True,  # the first clip for one instance, as render and sample play
        )

    return _headless_or_window(make_stage, arguments, "view", f"player view - {Path(arguments.model).name}")


def run_play(arguments: argparse.Namespace) -> int:
    """``player play``: a window playing a scene, model, clip or BVH file."""
    from player.apps.window import play_stage
    from player.rendering.scene_stage import stage_from_file

    frames = _frames_of(arguments, "play")
    stage = stage_from_file(arguments.file, arguments.clip, arguments.loop)
    scene = arguments.file is None or arguments.file.lower().endswith(".toml")
    name = stage.name if scene else Path(arguments.file).name  # a scene's title is its name
    limit = None if frames is None else len(frames)
    title = f"player - {name}"
    return play_stage(stage, arguments.size, arguments.msaa, limit, title, arguments.gpu_animation)


#: Commands that sample clips (and so run the compiled loops).
ANIMATING = frozenset({"sample", "render", "play", "crowd", "view"})


def _warning_display(python_display: Callable[..., None]) -> Callable[..., None]:
    """A ``warnings.showwarning`` printing the library's warnings (a file left out) as one
    ``player: warning:`` line each, once per run (a mesh loaded for several characters warns
    once); other warnings go to ``python_display``."""
    shown: set[str] = set()

    def show(message, category, filename, lineno, file=None, line=None) -> None:
        if not issubclass(category, PlayerWarning):
            python_display(message, category, filename, lineno, file, line)
            return
        text = " ".join(str(message).split())
        if text not in shown:
            shown.add(text)
            print(f"player: warning: {text}", file=sys.stderr)

    return show


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (2 for bad input, with one stderr line)."""
    with interrupts.handling(), warnings.catch_warnings():  # both undone at the end, for callers in-process
        warnings.showwarning = _warning_display(warnings.showwarning)
        warnings.simplefilter("always", PlayerWarning)  # the display prints each text once
        return _run(argv)


def _run(argv: Sequence[str] | None) -> int:
    """``main`` inside its signal handling and warning display: run the command, turn failures
    into exit statuses."""
    try:
        arguments = build_parser().parse_args(argv)
        if arguments.command in ANIMATING and is_terminal(sys.stderr):
            # A person is watching: compile the loops now, saying so if it takes a while
            # (the first run after installing). Otherwise they compile on first use, silently.
            warm_up(notify=lambda notice: say(f"player: {notice}"))
            interrupts.check()
        status = arguments.run(arguments)
        interrupts.check()  # one kept while moderngl ran its last calls is reported, not lost
        return status
    except BaseException as failure:
        stop = interrupts.stop_for(failure)
        return _failure_status(failure) if stop is None else interrupts.stopped(stop)


def _failure_status(failure: BaseException) -> int:
    """Report a failure in its one line and return the exit status; raise what is not an input
    or output failure (a bug shows its traceback)."""
    if isinstance(failure, (PlayerError, UsageError)):
        # An existing output: the command line's way out, not the API's.
        text = (
            f"{failure.situation}; pass --force to overwrite"
            if isinstance(failure, OutputExistsError)
            else str(failure)
        )
        message = " ".join(text.split())
        print(f"player: error: {message}" if isinstance(failure, PlayerError) else message, file=sys.stderr)
        return EXIT_USAGE
    if isinstance(failure, OSError):  # standard output full or closed (a real file error is a PlayerError)
        _drop_stdout()
        if isinstance(failure, BrokenPipeError):  # `player info ... | head`: the reader is done
            return 1
        reason = failure.strerror or str(failure)
        where = f"{failure.filename}: " if failure.filename else "cannot write the output: "
        print(f"player: error: {where}{reason}", file=sys.stderr)
        return EXIT_USAGE
    if isinstance(failure, MemoryError):  # e.g. a command line asking for billions of samples
        print("player: error: out of memory (the input asks for more than this machine has)", file=sys.stderr)
        return EXIT_USAGE
    raise failure


if __name__ == "__main__":
    sys.exit(main())
