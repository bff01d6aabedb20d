"""Channels sharing key times are sampled as blocks: one search, one ``u``, every member at once."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from player import Channel, Clip, RotationChannel, Sampler, Track
from player.animation.curve_block import CurveBlock
from player.animation.rotation_block import RotationBlock
from player.maths import quaternion as quat

MODES = ["constant", "linear", "cycle", "cycle_offset", "bounce"]
RULES = ["constant", "linear", "smooth", "clamped", "step", "step_next"]
KINDS = ["step", "slerp", "squad", "cubic"]


def shared_clip(rng: np.random.Generator, keys: int = 7, pre: str = "cycle", post: str = "cycle") -> Clip:
    """Every kind of channel keyed at the same times (as glTF samplers and BVH joints are)."""
    times = np.cumsum(rng.uniform(0.05, 0.6, keys)) - 0.3
    tracks = []
    for i in range(4):
        tracks.append(
            Track(
                f"n{i}",
                "translation",
                Channel(
                    times,
                    rng.normal(size=(keys, 3)),
                    rule_out=list(rng.choice(RULES, keys)),
                    pre=pre,
                    post=post,
                ),
            )
        )
        tracks.append(
            Track(f"n{i}", "scale", Channel(times, rng.uniform(0.5, 2.0, (keys, 3)), pre=pre, post=post))
        )
        extra = {}
        kind = KINDS[i]
        if kind == "cubic":
            extra = {"tangent_in": rng.normal(size=(keys, 4)), "tangent_out": rng.normal(size=(keys, 4))}
        for j in range(2):  # two channels of each interpolation, so every kind forms a block
            tracks.append(
                Track(
                    f"r{i}{j}",
                    "rotation",
                    RotationChannel(
                        times,
                        quat.normalize(rng.normal(size=(keys, 4))),
                        interpolation=kind,
                        pre=pre,
                        post=post,
                        **extra,
                    ),
                )
            )
    tracks.append(Track("mesh", "weights", Channel(times, rng.uniform(0, 1, (keys, 2)), pre=pre, post=post)))
    tracks.append(Track("head", "blink", Channel(times, rng.uniform(0, 1, keys), pre=pre, post=post)))
    own = np.array([-0.25, 0.1, 0.45])  # keyed at its own times: packed on its own
    tracks.append(Track("alone", "translation", Channel(own, rng.normal(size=(3, 3)), pre=pre, post=post)))
    return Clip("shared", tracks)


def test_channels_sharing_key_times_form_blocks_and_the_rest_one_channel_blocks() -> None:
    compiled = shared_clip(np.random.default_rng(0)).compile()
    curves = [block for block, _ in compiled.blocks if isinstance(block, CurveBlock)]
    rotations = [block for block, _ in compiled.blocks if isinstance(block, RotationBlock)]
    assert len(curves) == 1 and curves[0].channel_count == 10  # 4 translations, 4 scales, 2 free
    assert curves[0].width == 4 * 3 + 4 * 3 + 2 + 1
    assert sorted(int(b.interpolation) for b in rotations) == [0, 1, 2, 3]
    assert all(b.channel_count == 2 for b in rotations)
    assert len(compiled.alone_blocks) == 1  # keyed at its own times: a one-channel block
    assert compiled.layout.translation[0] == "alone"
    # Every block sits on the one key track: one search serves them all.
    assert compiled.block_tracks == [0] * len(compiled.blocks)
    # Per instance: time, speed, offset, one cursor for the key track, one for the lone channel.
    small, large = Sampler(compiled, 1), Sampler(compiled, 101)
    assert (large.state.nbytes - small.state.nbytes) / 100 == 3 * 8 + 2 * 8
    assert "track0" in large.state.cursors


@pytest.mark.parametrize("pre", MODES)
@pytest.mark.parametrize("post", MODES)
def test_every_block_member_matches_its_channel_evaluated_alone(pre: str, post: str) -> None:
    rng = np.random.default_rng(MODES.index(pre) * 5 + MODES.index(post))
    clip = shared_clip(rng, pre=pre, post=post)
    keys = clip.tracks[0].channel.times
    times = np.concatenate([rng.uniform(keys[0] - 3.0, keys[-1] + 3.0, 200), keys, [keys[0] - 1e-9]])
    pose = Sampler(clip, len(times)).sample(times, mode="random")
    for track in clip.tracks:
        expected = track.channel.evaluate(times)
        got = pose.get(track.target, track.path)
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12, err_msg=track.label)
        on_keys = slice(200, 200 + len(keys)) if len(track.channel.times) == len(keys) else slice(0, 0)
        # On a key the key itself, bit for bit (the channel gives that too).
        np.testing.assert_array_equal(got[on_keys], expected[on_keys], err_msg=track.label)


def test_sequential_and_random_blocks_are_bit_identical_through_loops_and_jumps() -> None:
    rng = np.random.default_rng(4)
    clip = shared_clip(rng, pre="bounce", post="cycle_offset")
    offsets = rng.uniform(-2.0, 4.0, 50)
    sequential, random = Sampler(clip, 50, offsets=offsets), Sampler(clip, 50, offsets=offsets)
    for step in range(400):
        dt = 1 / 60 if step % 37 else float(rng.choice([-3.0, 0.2, 5.5]))
        a, b = sequential.update(dt, "sequential"), random.update(dt, "random")
        for name in ("translation", "rotation", "scale", "scalars"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@settings(max_examples=40, deadline=None)
@given(
    st.integers(1, 6),
    st.sampled_from(MODES),
    st.sampled_from(MODES),
    st.lists(st.floats(-20.0, 20.0, allow_nan=False), min_size=1, max_size=12),
    st.integers(0, 2**31 - 1),
)
def test_blocks_agree_with_channels_for_any_keys_and_times(
    keys: int, pre: str, post: str, times: list[float], seed: int
) -> None:
    clip = shared_clip(np.random.default_rng(seed), keys=keys, pre=pre, post=post)
    t = np.array(times)
    pose = Sampler(clip, len(t)).sample(t, mode="sequential")
    for track in clip.tracks:
        np.testing.assert_allclose(
            pose.get(track.target, track.path), track.channel.evaluate(t), rtol=0, atol=1e-11
        )
    assert np.isfinite(pose.rotation).all()
    np.testing.assert_allclose(np.linalg.norm(pose.rotation, axis=-1), 1.0, atol=1e-12)


def test_slerp_block_on_coincident_keys_holds_the_key() -> None:
    q = np.array([[0.0, 0.0, 0.0, 1.0]] * 3)
    channels = [RotationChannel([0.0, 1.0, 2.0], q, interpolation="slerp") for _ in range(2)]
    clip = Clip("still", [Track(f"j{i}", "rotation", c) for i, c in enumerate(channels)])
    pose = Sampler(clip, 5).sample(np.linspace(0.0, 2.0, 5))
    np.testing.assert_allclose(pose.rotation, np.broadcast_to(q[0], (5, 2, 4)), atol=1e-15)


def test_a_nodes_translation_and_rotation_on_one_input_share_a_track() -> None:
    """glTF writes one sampler per channel but often one input accessor per node: its
    translation and rotation (different kinds) sit on one key track and share the search."""
    rng = np.random.default_rng(6)
    times = np.array([0.0, 0.5, 1.25, 2.0])
    tracks = [
        Track("hand", "translation", Channel(times, rng.normal(size=(4, 3)))),
        Track("hand", "rotation", RotationChannel(times, rng.normal(size=(4, 4)))),
        Track("foot", "rotation", RotationChannel(times, rng.normal(size=(4, 4)), post="cycle")),
    ]
    compiled = Clip("node", tracks).compile()
    assert len(compiled.blocks) == 2 and compiled.block_tracks == [0, 0]  # "foot" cycles: alone
    assert len(compiled.alone_blocks) == 1
    t = rng.uniform(-1.0, 3.0, 40)
    sequential = Sampler(compiled, 40)
    assert [name for name in sequential.state.cursors if name.startswith("track")] == ["track0"]
    pose = sequential.sample(t)
    for track in tracks:
        np.testing.assert_allclose(pose.get(track.target, track.path), track.channel.evaluate(t), atol=1e-12)
    random = Sampler(compiled, 40).sample(t, mode="random")
    np.testing.assert_array_equal(pose.rotation, random.rotation)


def test_the_compiled_slerp_sine_is_within_two_ulp_of_numpy_on_its_whole_range() -> None:
    import numba

    from player.animation.block_kernels import quarter_sine

    @numba.njit
    def sines(x: np.ndarray) -> np.ndarray:
        out = np.empty_like(x)
        for i in range(x.size):
            out[i] = quarter_sine(x[i])
        return out

    x = np.concatenate([np.linspace(0.0, np.pi / 2, 200_001), [1e-300, 1e-8, np.pi / 4]])
    got, expected = sines(x), np.sin(x)
    assert sines(np.zeros(1))[0] == 0.0  # exactly the start key at u = 0
    assert np.all(np.abs(got - expected) <= 2 * np.spacing(np.maximum(np.abs(expected), 1e-300)))


@pytest.mark.parametrize("members", [1, 3, 8, 20, 300])
def test_slerp_blocks_give_each_instance_the_same_bits_whatever_the_crowd_size(members: int) -> None:
    # ``arc_slerp`` works through the instances in chunks (SLERP_CHUNK), with vector code
    # inside a chunk and scalar code for what is left over: an instance's rotation must not
    # depend on how many are sampled with it, nor on where the chunks fall.
    from player.animation.block_kernels import SLERP_CHUNK

    rng = np.random.default_rng(members)
    times = np.cumsum(rng.uniform(0.1, 0.5, 9))
    channels = [RotationChannel(times, quat.normalize(rng.normal(size=(9, 4)))) for _ in range(members)]
    clip = Clip("arcs", [Track(f"n{i}", "rotation", c) for i, c in enumerate(channels)])
    count = 2 * SLERP_CHUNK + 37
    t = rng.uniform(times[0], times[-1], count)
    t[:3] = times[:3]  # on keys: exactly the key
    crowd = Sampler(clip, count).sample(t, "random").rotation
    for start, size in ((0, 1), (5, 7), (SLERP_CHUNK - 2, 5), (count - 40, 40)):
        part = Sampler(clip, size).sample(t[start : start + size], "random").rotation
        np.testing.assert_array_equal(crowd[start : start + size], part)
    for i, channel in enumerate(channels):
        np.testing.assert_allclose(crowd[:, i], channel.evaluate(t), rtol=0, atol=2e-15)
        np.testing.assert_array_equal(crowd[:3, i], channel.data.keys[:3])


def test_sequential_cursors_step_to_the_next_span_and_search_on_jumps() -> None:
    times = np.linspace(0.0, 1.0, 11)
    block = (
        Clip("steps", [Track("a", "translation", Channel(times, np.arange(33.0).reshape(11, 3)))])
        .compile()
        .alone_blocks[0][0]
    )
    cursors = block.new_cursors(3)
    for t in ([0.05, 0.55, 0.95], [0.15, 0.65, 0.95], [0.95, 0.05, 1.0], [0.5, 0.5, 0.0]):
        clip_times = np.array(t)[:, None]
        _, spans, u = block.locate(clip_times, cursors)
        _, expected, expected_u = block.locate(clip_times, None)
        np.testing.assert_array_equal(spans, expected)
        np.testing.assert_array_equal(u, expected_u)
        np.testing.assert_array_equal(cursors, expected)


def test_seeking_from_any_cursor_finds_the_span_a_search_finds() -> None:
    """Sequential access seeks outwards from the cursor (keys denser than frames move several
    spans a frame): from every start span, forwards and backwards, the same span as ``_search``."""
    import numba

    from player.animation.block_kernels import _search, _seek

    @numba.njit
    def both(times: np.ndarray, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        sought = np.empty((times.size, queries.size), dtype=np.int64)
        searched = np.empty(queries.size, dtype=np.int64)
        for q in range(queries.size):
            searched[q] = _search(times, queries[q])
            for start in range(times.size):
                sought[start, q] = _seek(times, start, queries[q])
        return sought, searched

    rng = np.random.default_rng(8)
    for count in (1, 2, 3, 5, 17, 64, 129):
        times = np.sort(rng.uniform(0.0, 1.0, count))
        if count > 4:
            times[3] = times[4] = times[2]  # repeated key times
        queries = np.concatenate(
            [rng.uniform(-0.5, 1.5, 300), times, np.nextafter(times, -np.inf), [np.nan, np.inf, -np.inf]]
        )
        sought, searched = both(times, queries)
        np.testing.assert_array_equal(sought, np.broadcast_to(searched, sought.shape), err_msg=str(count))


def test_sequential_playback_of_keys_denser_than_frames_matches_random_access() -> None:
    """120 Hz keys played at 60 fps (and at 4x, and backwards): the cursors land where a search does."""
    rng = np.random.default_rng(9)
    times = np.arange(241) / 120.0
    tracks = [
        Track("a", "translation", Channel(times, np.cumsum(rng.normal(size=(241, 3)), axis=0), post="cycle")),
        Track("a", "rotation", RotationChannel(times, rng.normal(size=(241, 4)), post="cycle")),
    ]
    clip = Clip("dense", tracks).compile()
    offsets = rng.uniform(0.0, 2.0, 64)
    speeds = rng.choice([1.0, 4.0, -1.0, 0.5], 64)
    sequential = Sampler(clip, 64, offsets=offsets, speeds=speeds)
    random = Sampler(clip, 64, offsets=offsets, speeds=speeds)
    for _ in range(300):
        a, b = sequential.update(1 / 60, "sequential"), random.update(1 / 60, "random")
        np.testing.assert_array_equal(a.translation, b.translation)
        np.testing.assert_array_equal(a.rotation, b.rotation)
    block = clip.block_plan()[0][1]
    _, spans, _ = block.locate(sequential.state.playhead[:, None], None)
    np.testing.assert_array_equal(sequential.state.cursors["track0"], spans)
    assert len(np.unique(spans)) > 30  # the instances are spread over the clip, not held on a key


def test_compiled_span_search_equals_searchsorted_with_repeated_and_outside_times() -> None:
    import numba

    from player.animation.block_kernels import _search

    @numba.njit
    def spans(times: np.ndarray, queries: np.ndarray) -> np.ndarray:
        out = np.empty(queries.size, dtype=np.int64)
        for i in range(queries.size):
            out[i] = _search(times, queries[i])
        return out

    rng = np.random.default_rng(5)
    for count in (1, 2, 3, 7, 31, 32, 33, 200):
        times = np.sort(rng.uniform(0.0, 1.0, count))
        if count > 3:
            times[2] = times[3]  # a repeated key time
        queries = np.concatenate([rng.uniform(-0.5, 1.5, 500), times, np.nextafter(times, -np.inf)])
        expected = np.maximum(np.searchsorted(times, queries, side="right") - 1, 0)
        np.testing.assert_array_equal(spans(times, queries), expected, err_msg=str(count))


def test_compiled_block_loops_refuse_arrays_of_the_wrong_size() -> None:
    # The compiled loops do not check bounds, so the Python side must: a wrong-sized scratch,
    # cursor or output array raises instead of writing past its end.
    from player import InvalidArgumentError

    times = np.linspace(0.0, 1.0, 5)
    compiled = Clip("c", [Track("a", "translation", Channel(times, np.zeros((5, 3))))]).compile()
    block = compiled.alone_blocks[0][0]
    t = np.full((4, 1), 0.5)
    with pytest.raises(InvalidArgumentError, match="4 instances"):
        block.locate(t, None, block.new_scratch(3))
    bad_cursors = [block.new_cursors(2), block.new_cursors(4).astype(np.int32), np.zeros((4, 1)), [[0]] * 4]
    frozen = block.new_cursors(4)
    frozen.flags.writeable = False
    for cursors in [*bad_cursors, frozen]:  # each would be compiled anew, fail inside, or not update
        with pytest.raises(InvalidArgumentError, match=r"cursors must be writable int64 of shape \(4, 1\)"):
            block.locate(t, cursors)
    located = block.locate(t, None)
    with pytest.raises(InvalidArgumentError, match="out must be"):
        block.evaluate_at(*located, out=np.empty((3, 3)))
    with pytest.raises(InvalidArgumentError, match="out must be"):
        block.evaluate_at(*located, out=np.empty((4, 6))[:, ::2])
    np.testing.assert_array_equal(block.evaluate_at(*located, out=np.empty((4, 3))), np.zeros((4, 3)))


def test_channels_keyed_alone_are_sampled_together_per_pose_array() -> None:
    # Vectors, step and slerp rotations keyed alone go to one compiled loop per pose array
    # (no Python loop over them); squad and cubic rotations stay blocks of their own.
    rng = np.random.default_rng(17)

    def times(count: int) -> np.ndarray:
        return np.sort(rng.uniform(0.0, 2.0, count))

    tracks = [Track(f"t{i}", "translation", Channel(times(5), rng.normal(size=(5, 3)))) for i in range(3)]
    tangents = {"tangent_in": rng.normal(size=(4, 4)), "tangent_out": rng.normal(size=(4, 4))}
    tracks += [
        Track(
            f"r{index}",
            "rotation",
            RotationChannel(
                times(4),
                quat.normalize(rng.normal(size=(4, 4))),
                interpolation=kind,
                **(tangents if kind == "cubic" else {}),
            ),
        )
        for index, kind in enumerate(("step", "slerp", "squad", "cubic", "slerp"))
    ]
    tracks += [Track("m", "weights", Channel(times(3), rng.uniform(size=(3, 2)), pre="cycle_offset"))]
    compiled = Clip("alone", tracks).compile()
    assert [name for name, _, _ in compiled.solo_groups] == [
        "alone_translation",
        "alone_rotation",
        "alone_scalars",
    ]
    assert [group.channel_count for _, group, _ in compiled.solo_groups] == [3, 3, 1]
    assert sorted(block.interpolation.name for block, _ in compiled.solo) == ["CUBIC", "SQUAD"]
    assert len(compiled.alone_blocks) == len(tracks)
    t = rng.uniform(-1.0, 3.0, 50)
    pose = Sampler(compiled, 50).sample(t)
    for track in tracks:
        np.testing.assert_allclose(
            pose.get(track.target, track.path),
            track.channel.evaluate(t),
            rtol=0,
            atol=1e-12,
            err_msg=track.target,
        )


@pytest.mark.parametrize("count", [40, 600])
def test_channels_keyed_alone_on_one_range_share_one_time_mapping(count: int) -> None:
    """Channels keyed alone are reordered so that those with the same first and last key and
    extrapolation modes come together and map the times once; each still gets its own spans,
    extrapolation and columns, the same in both access modes."""
    rng = np.random.default_rng(23)

    def inner(first: float, last: float, count: int) -> np.ndarray:
        return np.concatenate([[first], np.sort(rng.uniform(first, last, count - 2)), [last]])

    ranges = [  # (first, last, pre, post), interleaved so that the reordering matters
        (0.0, 2.0, "cycle", "cycle"),
        (0.5, 2.0, "cycle", "cycle"),
        (0.0, 2.0, "cycle", "linear"),
        (0.0, 2.0, "cycle", "cycle"),
        (-0.0, 2.0, "cycle", "cycle"),
        (0.5, 2.0, "cycle", "cycle"),
        (0.0, 2.0, "cycle_offset", "bounce"),
        (0.0, 2.0, "cycle", "cycle"),
    ]
    tracks = []
    for i, (first, last, pre, post) in enumerate(ranges):
        modes = {"pre": pre, "post": post}
        keys = 6 + i
        times, values = inner(first, last, keys), rng.normal(size=(keys, 3))  # every channel on its own keys
        tracks.append(Track(f"t{i}", "translation", Channel(times, values, **modes)))
        times, values = inner(first, last, keys), rng.normal(size=(keys, 4))
        tracks.append(Track(f"r{i}", "rotation", RotationChannel(times, values, **modes)))
    compiled = Clip("ranges", tracks).compile()
    assert [name for name, _, _ in compiled.solo_groups] == ["alone_translation", "alone_rotation"]
    for _, group, _ in compiled.solo_groups:
        # five distinct ranges (-0.0 is kept apart from 0.0): five channels map, three reuse
        assert group.same_range.tolist().count(False) == 5 and group.channel_count == 8
    offsets = rng.uniform(-3.0, 5.0, count)
    sequential = Sampler(compiled, count, offsets=offsets)
    random = Sampler(compiled, count, offsets=offsets)
    for frame in range(12):
        a, b = sequential.update(1 / 30, "sequential"), random.update(1 / 30, "random")
        np.testing.assert_array_equal(a.translation, b.translation)
        np.testing.assert_array_equal(a.rotation, b.rotation)
        t = sequential.state.playhead
        for track in tracks:
            expected, sampled = track.channel.evaluate(t), a.get(track.target, track.path)
            if track.path == "rotation":  # q and -q are one rotation
                expected = expected * np.sign(np.sum(expected * sampled, axis=-1))[:, None]
            message = f"{track.target} {frame}"
            np.testing.assert_allclose(sampled, expected, rtol=0, atol=1e-9, err_msg=message)


def test_compiled_clips_describe_themselves() -> None:
    shared = [0.0, 1.0, 2.0]
    clip = Clip(
        "mix",
        [
            Track("a", "translation", Channel(shared, [[0, 0, 0], [1, 0, 0], [0, 0, 0]])),
            Track("b", "translation", Channel(shared, [[0, 0, 0], [0, 1, 0], [0, 0, 0]])),
            Track("c", "x", Channel([0.0, 0.5], [1.0, 2.0])),
        ],
    )
    assert repr(clip.compile()) == "CompiledClip('mix', blocks of [2] channels, 1 keyed alone)"


@pytest.mark.parametrize("keys", [np.array([0.25, 0.5, 1.0, 2.25]), np.array([0.75])])
def test_the_compiled_time_mapping_is_map_time_bit_for_bit_in_every_mode_pair(keys: np.ndarray) -> None:
    """``block_kernels.locate`` maps without a branch per time; it must still be ``map_time``."""
    from player.animation import extrapolation
    from player.animation.block_kernels import TIME_TOO_FAR, locate
    from player.animation.key_block import KeyBlock
    from player.errors import TimeRangeError

    rng = np.random.default_rng(len(keys))
    t_first, t_last = float(keys[0]), float(keys[-1])
    # Ends, their neighbours, and times up to about 1e15 cycles out (the refusal starts at 2**53).
    hostile = [t_first, t_last, np.nextafter(t_last, 9.0), np.nextafter(t_first, -9.0), 1e15, -1e15, 3e15]
    times = np.concatenate([rng.uniform(-9.0, 12.0, 500), hostile, rng.uniform(-1e6, 1e6, 50)])
    bounds, inv_dt = np.append(keys, np.inf), np.append(1.0 / np.diff(keys), 0.0)
    modes = [int(mode) for mode in extrapolation.Extrapolation]
    for pre in modes:
        for post in modes:
            scratch = KeyBlock.new_scratch(len(times))
            floats, flags, _ = scratch.kernel_arrays
            arguments = (t_first, t_last, pre, post, keys, bounds, inv_dt, np.zeros(1, dtype=np.int64), False)
            status = locate(times, *arguments, *scratch.kernel_arrays)
            expected = extrapolation.map_time(times, t_first, t_last, pre, post)
            assert status != TIME_TOO_FAR, (pre, post)
            names = ("time", "cycles", "overshoot", "before", "mirrored", "held")
            for row, name in zip([*floats[:3], *flags], names, strict=True):
                np.testing.assert_array_equal(row, getattr(expected, name), err_msg=f"{name}: {pre}, {post}")
            # Times too far out to count their cycles are refused wherever the mode repeats, as
            # map_time refuses them.
            far = np.array([1e300, -1e300])
            refused = locate(far, *arguments, *KeyBlock.new_scratch(2).kernel_arrays) == TIME_TOO_FAR
            repeats = bool({pre, post} - {extrapolation.CONSTANT, extrapolation.LINEAR})
            assert refused == (len(keys) > 1 and repeats), (pre, post)
            try:
                extrapolation.map_time(far, t_first, t_last, pre, post)
            except TimeRangeError:
                assert refused, (pre, post)
            else:
                assert not refused, (pre, post)


@pytest.mark.filterwarnings("ignore::PendingDeprecationWarning")  # np.matrix is on its way out
def test_the_checked_block_calls_refuse_what_would_run_past_their_arrays() -> None:
    """``locate``, ``evaluate_at`` and ``Arcs.slerp`` feed loops that check no bounds."""
    from player.errors import InvalidArgumentError

    times = np.array([0.0, 0.5, 1.0])
    keys = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.6, 0.8], [0.0, 0.6, 0.0, 0.8]])
    block = RotationBlock([RotationChannel(times, keys).data])
    with pytest.raises(InvalidArgumentError, match=r"t must have shape \(N, 1\)"):
        block.locate(np.zeros((20, 3)), None, block.new_scratch(20))
    local, spans, u = block.locate(np.full((4, 1), 0.3), None)
    with pytest.raises(InvalidArgumentError, match=r"spans 0\.\.2"):
        block.evaluate_at(local, np.full((4, 1), 7), u)
    with pytest.raises(InvalidArgumentError, match="spans and u must have shape"):
        block.evaluate_at(local, spans[:2], u)
    with pytest.raises(InvalidArgumentError, match="out must be writable float64"):
        block.evaluate_at(local, spans, u, out=np.matrix(np.zeros((4, 4))))
    with pytest.raises(InvalidArgumentError, match="out must be writable float64"):
        block.arcs.slerp(np.zeros(2000, dtype=np.int64), np.full(2000, 0.5), out=np.zeros((1, 4)))
    with pytest.raises(InvalidArgumentError, match="out must be writable float64"):
        block.arcs.slerp(spans[:, 0], u, out=[[0.0] * 4] * 4)
    with pytest.raises(InvalidArgumentError, match="span must be int64 spans"):
        block.arcs.slerp(np.full(4, 3), u)
    with pytest.raises(InvalidArgumentError, match=r"span must have shape \(N,\)"):
        block.arcs.slerp(np.zeros((2, 4), dtype=np.int64), np.full((2, 1), 0.5), out=np.zeros((2, 4)))
    with pytest.raises(InvalidArgumentError, match="t must be real numbers"):
        block.locate([["a"]], None)
    np.testing.assert_array_equal(block.arcs.slerp(spans[:, 0], u), block.evaluate_at(local, spans, u))
    listed = block.evaluate_at(local, spans.tolist(), u.tolist())  # plain lists are arrays too
    np.testing.assert_array_equal(listed, block.evaluate_at(local, spans, u))
    np.testing.assert_array_equal(block.locate([[0.3]] * 4, None)[2], u)
