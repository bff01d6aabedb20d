"""Pictures of animation curves (seed: "las curvas de animación"): keys, tangents, extrapolation.

``plot_tracks`` draws each channel over its keys and beyond, with the key points, the in/out
tangent handles (Bézier-style, a third of the neighbouring span long) and the extrapolated
regions shaded and labelled with their mode. ``plot_fit`` draws raw samples against a fitted
curve with the error below. matplotlib is an optional extra (``pip install '.[plot]'``).
"""

from __future__ import annotations

import io
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from player.animation.channel import Channel
from player.animation.clip import Track
from player.animation.rotation_channel import RotationChannel
from player.atomic_write import output_path, write_atomically
from player.errors import InvalidArgumentError
from player.maths import quaternion as quat

#: At most this many channels in one picture; pick others with ``--channel``.
MAX_PANELS = 16
#: Fitted channels one ``fit`` picture shows: two panels each (the curves, the errors).
FIT_PANELS = MAX_PANELS // 2
SAMPLES = 800
#: Latest time (either side of 0) a plot's window may reach: numpy's sample spacing and
#: matplotlib's transforms overflow near float64's limit (a BVH frame time of 1e306 s).
MAX_PLOT_TIME = 1e250
#: Curves drawn per panel: a channel of more components (morph weights of many targets) shows
#: its first ones, and its title says so (drawing 100 000 filled 10 GB).
MAX_COMPONENTS = 16
COMPONENTS = {3: "xyz", 4: "xyzw"}
#: What puts a plot's PNG bytes at a path: ``write(path, data, overwrite)``.
PngWriter = Callable[[Path, bytes, bool], None]


def _pyplot():
    """matplotlib's pyplot with the file-only Agg backend, or a clear error if it is missing."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise InvalidArgumentError("plotting needs matplotlib: pip install 'player[plot]'") from None
    return plt


def _component_names(dimension: int, scalar: bool) -> list[str]:
    if scalar:
        return ["value"]
    return list(COMPONENTS.get(dimension, [f"c{i}" for i in range(dimension)]))


def _time_window(start: float, end: float, margin: float) -> tuple[float, float]:
    """From before ``start`` to after ``end`` (a clip's first and last key), so both
    extrapolations show; every panel of a picture shares it."""
    # At least a millisecond, and wide enough to be told apart from the times at all (a single
    # key at 1e17 s, where float64 steps by 16 s, gave a window that rounded away).
    magnitude = max(abs(start), abs(end))
    span = max(end - start, 1e-3, 1024.0 * float(np.spacing(magnitude)))
    window = start - margin * span, end + margin * span
    if not all(abs(t) <= MAX_PLOT_TIME for t in window):  # NaN too: the axes' arithmetic overflows
        raise InvalidArgumentError(
            f"the time range [{start:g}, {end:g}] is too large to plot (beyond ±{MAX_PLOT_TIME:g} s "
            "with its margins, the axes' arithmetic overflows)",
            field="time",
        )
    return window


def _drawn(channel: Channel | RotationChannel) -> Channel | RotationChannel:
    """The channel as drawn: at most its first ``MAX_COMPONENTS`` components (each component's
    curve depends on that component's keys alone, so it is the same curve)."""
    if not isinstance(channel, Channel) or channel.dimension <= MAX_COMPONENTS:
        return channel
    given_in, given_out = channel.given_tangents()
    part = slice(0, MAX_COMPONENTS)
    return Channel(
        channel.times,
        np.asarray(channel.values).reshape(channel.key_count, -1)[:, part],
        rule_in=list(channel.rule_in),
        rule_out=list(channel.rule_out),
        tangent_in=given_in[:, part],
        tangent_out=given_out[:, part],
        pre=channel.pre,
        post=channel.post,
    )


def _shown(channel: Channel | RotationChannel) -> str:
    """What a panel's title adds for a channel drawn in part (see ``_drawn``)."""
    if isinstance(channel, Channel) and channel.dimension > MAX_COMPONENTS:
        return f", the first {MAX_COMPONENTS} of {channel.dimension} components"
    return ""


def _values(channel: Channel | RotationChannel, times: np.ndarray) -> np.ndarray:
    """Evaluated values as (T, D); rotations are sign-aligned so the plot has no flips."""
    values = np.asarray(channel.evaluate(times)).reshape(len(times), -1)
    if isinstance(channel, RotationChannel):
        values = quat.align_hemisphere(values)
    return values


def _key_values(channel: Channel | RotationChannel, times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """The drawn curve at the key times (``times`` holds them): exactly the keys, and for
    rotations on the same sign as the curve (aligned on their own, a cycle's keys could sit on
    the opposite sign to the curve that enters them)."""
    return values[np.searchsorted(times, channel.times)]


def _tangents(channel: Channel | RotationChannel, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Per-key in/out tangents (K, D) to draw as handles, or None where there are none.

    A cubic rotation's curve is drawn normalized, so its handles are the tangents with their
    part along the key taken out (the normalized curve's slope there), on the drawn key's sign.
    """
    if isinstance(channel, RotationChannel):
        if channel.interpolation != "cubic":
            return None
        stored = np.asarray(channel.values)  # as given: unit to within the glTF tolerance
        length = np.linalg.norm(stored, axis=1, keepdims=True)
        unit = stored / length
        sign = np.where(np.sum(unit * keys, axis=1, keepdims=True) < 0.0, -1.0, 1.0)

        def slope(tangent: np.ndarray) -> np.ndarray:  # of q / |q|: (q' - q̂ (q̂ · q')) / |q|
            return sign * (tangent - unit * np.sum(unit * tangent, axis=1, keepdims=True)) / length

        return slope(np.asarray(channel.tangent_in)), slope(np.asarray(channel.tangent_out))
    shape = (channel.key_count, channel.dimension)
    return np.asarray(channel.tangent_in).reshape(shape), np.asarray(channel.tangent_out).reshape(shape)


def _draw_handles(axes, channel: Channel | RotationChannel, keys: np.ndarray, colors: list) -> None:
    """Tangent handles: from each key, a third of the neighbouring span along each tangent.

    Skipped for dense (mocap) channels of more than 100 keys, where they would hide the curve.
    """
    tangents = _tangents(channel, keys)
    if tangents is None or not 2 <= channel.key_count <= 100:
        return
    times = np.asarray(channel.times)
    gaps = np.diff(times)
    before = np.concatenate([gaps[:1], gaps]) / 3.0
    after = np.concatenate([gaps, gaps[-1:]]) / 3.0
    steps = set()
    if isinstance(channel, Channel):
        steps = {i for i, rule in enumerate(channel.rule_out) if rule in ("step", "step_next")}
    tangent_in, tangent_out = tangents
    last = channel.key_count - 1
    # A step span ignores the next key's in tangent; the first key's in tangent and the last
    # key's out tangent shape nothing unless linear extrapolation follows them: not where a
    # rotation's velocity_pre/velocity_post is given instead (a handle there pointed away from
    # the extrapolated curve).
    rotation = isinstance(channel, RotationChannel)
    pre_handle = channel.pre == "linear" and not (rotation and channel.velocity_pre is not None)
    post_handle = channel.post == "linear" and not (rotation and channel.velocity_post is not None)
    for component in range(keys.shape[1]):
        for i, (t, v) in enumerate(zip(times, keys[:, component], strict=True)):
            ends = []
            if i - 1 not in steps and (i > 0 or pre_handle):
                ends.append((t - before[i], v - before[i] * tangent_in[i, component]))
            if i not in steps and (i < last or post_handle):
                ends.append((t + after[i], v + after[i] * tangent_out[i, component]))
            for end_t, end_v in ends:
                axes.plot([t, end_t], [v, end_v], color=colors[component], linewidth=0.8, alpha=0.7)
                axes.plot([end_t], [end_v], marker="s", markersize=2.5, color=colors[component], alpha=0.7)


def _shade_extrapolation(axes, channel: Channel | RotationChannel, window: tuple[float, float]) -> None:
    """Grey bands over the extrapolated regions, labelled with their modes."""
    for lo, hi, label in (
        (window[0], channel.start, f"pre: {channel.pre}"),
        (channel.end, window[1], f"post: {channel.post}"),
    ):
        if hi <= lo:
            continue
        axes.axvspan(lo, hi, color="0.85", alpha=0.6, linewidth=0)
        axes.text(
            (lo + hi) / 2,
            0.96,
            label,
            transform=axes.get_xaxis_transform(),
            ha="center",
            va="top",
            fontsize=8,
            color="0.3",
        )


def select_tracks(tracks: Sequence[Track], channel: str | None) -> list[Track]:
    """The tracks to draw: one named ``TARGET/PATH`` (or ``TARGET.PATH``), else all."""
    if channel is None:
        return list(tracks)
    for separator in ("/", "."):
        target, _, path = channel.rpartition(separator)
        chosen = [t for t in tracks if t.target == target and t.path == path]
        if chosen:
            return chosen
    names = ", ".join(f"{t.target}/{t.path}" for t in tracks[:20])
    raise InvalidArgumentError(
        f"no channel {channel!r} (channels: {names}{' ...' if len(tracks) > 20 else ''})", field="channel"
    )


def plot_tracks(
    tracks: Sequence[Track],
    out: str | Path,
    title: str = "",
    margin: float = 0.5,
    clip_range: tuple[float, float] | None = None,
    *,
    overwrite: bool = True,
    write: PngWriter | None = None,
) -> Path:
    """Write a PNG with one panel per track: curve, keys, tangent handles, extrapolation bands.

    Every panel shows the same times: ``clip_range`` (the clip's start and end; default the
    tracks' first and last keys) and ``margin`` of its length on either side. ``write`` (default
    ``write_png``) is given the path, the PNG's bytes and ``overwrite``, as in ``plot_fit``.
    """
    if not tracks:
        raise InvalidArgumentError("nothing to plot: the clip has no channels")
    if len(tracks) > MAX_PANELS:
        raise InvalidArgumentError(
            f"{len(tracks)} channels are too many for one picture (at most {MAX_PANELS}); "
            "choose one with --channel"
        )
    if clip_range is None:
        clip_range = (min(t.channel.start for t in tracks), max(t.channel.end for t in tracks))
    window = _time_window(*clip_range, margin)
    plt = _pyplot()
    figure, panels = plt.subplots(
        len(tracks), 1, figsize=(10, 2.4 * len(tracks)), squeeze=False, sharex=True, layout="constrained"
    )
    palette = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for axes, track in zip(panels[:, 0], tracks, strict=True):
        channel = _drawn(track.channel)
        times = np.union1d(np.linspace(*window, SAMPLES), channel.times)
        values = _values(channel, times)
        scalar = isinstance(channel, Channel) and channel.is_scalar
        names = _component_names(values.shape[1], scalar)
        colors = [palette[i % len(palette)] for i in range(values.shape[1])]
        _shade_extrapolation(axes, channel, window)
        for component, name in enumerate(names):
            axes.plot(times, values[:, component], color=colors[component], linewidth=1.4, label=name)
        keys = _key_values(channel, times, values)
        _draw_handles(axes, channel, keys, colors)
        dense_keys = channel.key_count > 100  # mocap: one key per frame, small dots only
        for component in range(keys.shape[1]):
            axes.plot(
                channel.times,
                keys[:, component],
                "o",
                color=colors[component],
                markersize=1.5 if dense_keys else 4,
                markeredgecolor=colors[component] if dense_keys else "k",
                markeredgewidth=0.0 if dense_keys else 0.5,
            )
        kind = channel.interpolation if isinstance(channel, RotationChannel) else "keys"
        shown = _shown(track.channel)
        axes.set_title(
            f"{track.target}/{track.path}  ({channel.key_count} {kind}{shown})", fontsize=9, loc="left"
        )
        axes.set_xlim(*window)
        axes.grid(alpha=0.3)
        columns = -(-len(names) // 6)  # six entries a column fit the panel's height
        axes.legend(
            fontsize=7, loc="upper left", bbox_to_anchor=(1.005, 1.0), borderaxespad=0.0, ncols=columns
        )
    panels[-1, 0].set_xlabel("time (s)")
    if title:
        figure.suptitle(title, fontsize=11)
    return _save(plt, figure, out, overwrite, write)


#: Raw samples per panel up to which ``plot_fit`` draws each as a ring; more are a grey band
#: under the fit (a 1 064-frame capture's rings hid its fitted curves).
RING_SAMPLES = 200


def plot_fit(
    raw: Sequence[tuple[str, np.ndarray, np.ndarray]],
    fitted: Sequence[Track],
    out: str | Path,
    title: str = "",
    tolerances: Sequence[float] | None = None,
    *,
    overwrite: bool = True,
    write: PngWriter | None = None,
) -> Path:
    """Write a PNG comparing raw samples with fitted channels; below each, the error per sample.

    ``raw`` holds (label, times, values) per fitted track, in the same order as ``fitted``;
    ``tolerances`` (one per track, in units or degrees) are drawn as dashed lines on the errors.
    ``write(path, data, overwrite)`` puts the PNG in place (default ``write_png``; the command
    line keeps it, to write it with the fitted clip).
    """
    if not raw:
        raise InvalidArgumentError("nothing to plot: the clip has no channels")
    if len(raw) > FIT_PANELS:
        raise InvalidArgumentError(f"at most {FIT_PANELS} fitted channels per picture; choose with --channel")
    plt = _pyplot()
    figure, panels = plt.subplots(
        2 * len(raw),
        1,
        figsize=(10, 3.4 * len(raw)),
        squeeze=False,
        height_ratios=[3, 1] * len(raw),
        layout="constrained",
    )
    palette = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for index, ((label, times, values), track) in enumerate(zip(raw, fitted, strict=True)):
        curve_axes, error_axes = panels[2 * index, 0], panels[2 * index + 1, 0]
        channel = track.channel
        rotation = isinstance(channel, RotationChannel)
        values = np.asarray(values).reshape(len(times), -1)
        dense = np.union1d(np.linspace(times[0], times[-1], SAMPLES), channel.times)
        fitted_values = _values(_drawn(channel), dense)
        at_samples = np.asarray(channel.evaluate(times)).reshape(len(times), -1)
        if rotation:
            values = quat.align_hemisphere(values)
            error = np.degrees(quat.angle_between(at_samples, values))
            unit = "deg"
        else:
            error = np.linalg.norm(at_samples - values, axis=1)
            unit = "units"
        values = values[:, :MAX_COMPONENTS]  # the error counts every component; the curves, the first
        scalar = isinstance(channel, Channel) and channel.is_scalar
        for component, name in enumerate(_component_names(values.shape[1], scalar)):
            color = palette[component % len(palette)]
            raw_label = "raw samples" if component == 0 else None
            curve_axes.plot(
                dense, fitted_values[:, component], color=color, linewidth=1.2, label=f"fit {name}"
            )
            if len(times) > RING_SAMPLES:  # rings this dense merge into a black band hiding the fit
                curve_axes.plot(
                    times,
                    values[:, component],
                    color="0.6",
                    linewidth=3.5,
                    alpha=0.6,
                    zorder=1.5,  # under the fit's line
                    label=raw_label,
                )
            else:
                # Raw samples as hollow grey rings over the fit, so both show where they coincide.
                curve_axes.plot(
                    times,
                    values[:, component],
                    "o",
                    markerfacecolor="none",
                    markeredgecolor="0.35",
                    markeredgewidth=0.7,
                    markersize=3.5,
                    label=raw_label,
                )
        keys = _key_values(channel, dense, fitted_values)
        key_size = 3.0 if channel.key_count <= RING_SAMPLES // 2 else 1.6  # dense keys: smaller dots
        for component in range(keys.shape[1]):
            curve_axes.plot(channel.times, keys[:, component], "o", color="k", markersize=key_size)
        curve_axes.set_title(
            f"{label}: {len(times)} samples -> {channel.key_count} keys{_shown(channel)}",
            fontsize=9,
            loc="left",
        )
        curve_axes.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.005, 1.0), borderaxespad=0.0)
        curve_axes.grid(alpha=0.3)
        error_axes.plot(times, error, color="tab:red", linewidth=1.0)
        if tolerances is not None:
            error_axes.axhline(tolerances[index], color="0.3", linestyle="--", linewidth=0.8)
        error_axes.set_ylabel(f"error ({unit})", fontsize=8)
        error_axes.grid(alpha=0.3)
    panels[-1, 0].set_xlabel("time (s)")
    if title:
        figure.suptitle(title, fontsize=11)
    return _save(plt, figure, out, overwrite, write)


def _save(plt, figure, out: str | Path, overwrite: bool = True, write: PngWriter | None = None) -> Path:
    """Save as PNG (no timestamp metadata, so the same input gives the same file) and close;
    ``write`` (default ``write_png``) puts the bytes at ``out``."""
    try:  # the figure is closed whatever is wrong with the name
        path = output_path(out)
        _check_png_name(path)
        image = io.BytesIO()
        figure.savefig(image, format="png", dpi=100, metadata={"Software": None})
    finally:
        plt.close(figure)
    (write or write_png)(path, image.getvalue(), overwrite)
    return path


def _check_png_name(path: Path) -> None:
    if path.suffix.lower() != ".png":
        raise InvalidArgumentError(f"plots are PNG files: {str(path)!r} must end in .png", field="out")


def write_png(path: Path, data: bytes, overwrite: bool = True) -> None:
    """Write a plot's PNG bytes whole or not at all (``atomic_write``). A name not ending in
    ``.png``, or a folder that cannot be written, raises ``InvalidArgumentError`` naming it;
    without ``overwrite`` an existing file (one that appeared meanwhile too) ``OutputExistsError``."""
    try:
        _check_png_name(path)
        write_atomically(path, data, replace=overwrite)  # OutputExistsError
    except OSError as failure:
        reason = failure.strerror or failure
        raise InvalidArgumentError(f"cannot write {path}: {reason}", field="out") from None
