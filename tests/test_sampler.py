"""The sampler: shared compiled clip data, per-instance state, sequential == random access."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import player
from player import Channel, Clip, InvalidArgumentError, RotationChannel, Sampler, Track
from player.animation.baking import bake_clip
from player.maths import quaternion as quat

from factories import random_clip


def _assert_same_pose(a: player.Pose, b: player.Pose) -> None:
    for name in ("translation", "rotation", "scale", "scalars"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def _cursor_rows(state: player.animation.sampler.PlaybackState) -> np.ndarray:
    """Every cursor of every instance, one row per instance (channels keyed alone are (C, N))."""
    return np.hstack([c.T if name.startswith("alone_") else c for name, c in state.cursors.items()])


def test_seed_example_twenty_characters_share_one_clip_and_keep_their_own_cursors() -> None:
    """Seed "Acceso secuencial": 20 runners, one clip stored once, 20 offsets, 20 cursors."""
    clip = random_clip(np.random.default_rng(20))
    offsets = np.linspace(0.0, 1.9, 20)
    sequential = Sampler(clip, 20, offsets=offsets)
    random = Sampler(clip, 20, offsets=offsets)
    assert sequential.compiled is random.compiled is clip.compile()
    # Every channel of this clip is keyed at its own times: one cursor per channel per runner.
    assert _cursor_rows(sequential.state).shape == (20, len(clip.tracks))
    rng = np.random.default_rng(1)
    distinct_rows = 0
    for step in range(600):
        # Mostly playback-like steps, with loops (long forward jumps) and seeks backwards.
        dt = 1 / 60 if step % 97 else float(rng.choice([-4.0, -0.5, 3.0, 7.5]))
        pose_seq = sequential.update(dt, "sequential")
        pose_rnd = random.update(dt, "random")
        _assert_same_pose(pose_seq, pose_rnd)
        distinct_rows = max(distinct_rows, len({tuple(row) for row in _cursor_rows(sequential.state)}))
    assert distinct_rows > 5, "instances at different offsets must sit on different spans"
    np.testing.assert_array_equal(sequential.state.playhead, random.state.playhead)


def test_each_instance_matches_the_channel_evaluated_alone() -> None:
    rng = np.random.default_rng(5)
    clip = random_clip(rng)
    times = rng.uniform(-3, 6, 64)
    pose = Sampler(clip, len(times)).sample(times, mode="random")
    for track in clip.tracks:
        expected = track.channel.evaluate(times)
        np.testing.assert_allclose(pose.get(track.target, track.path), expected, rtol=0, atol=1e-12)


def test_sequential_cursor_walks_and_falls_back_on_jumps() -> None:
    channel = Channel(np.arange(50.0), np.sin(np.arange(50.0)))
    clip = Clip("c", [Track("n", "x", channel)])
    sampler = Sampler(clip, 3)
    cursors = sampler.state.cursors["alone_scalars"]  # (channels keyed alone, instances)
    sampler.sample([0.5, 10.5, 48.9])
    np.testing.assert_array_equal(cursors[0], [0, 10, 48])
    sampler.sample([1.5, 3.5, 2.0])  # a step forward, a short walk back, a long jump back
    np.testing.assert_array_equal(cursors[0], [1, 3, 2])
    np.testing.assert_allclose(
        sampler.sample([1.5, 3.5, 2.0]).get("n", "x"), channel.evaluate([1.5, 3.5, 2.0])
    )


def test_cursors_start_empty_and_a_seek_clears_them() -> None:
    """No span is known before the first sample or after a seek: the next one searches, and
    lands where random access does."""
    from player.animation.block_kernels import NO_SPAN

    rng = np.random.default_rng(12)
    times = np.arange(121) / 60.0
    tracks = [
        Track("a", "translation", Channel(times, rng.normal(size=(121, 3)), post="cycle")),
        Track("a", "rotation", RotationChannel(times, rng.normal(size=(121, 4)), post="cycle")),
        Track("b", "x", Channel(times[::3], rng.normal(size=41))),  # keyed alone
    ]
    compiled = Clip("c", tracks).compile()
    sampler = Sampler(compiled, 4, offsets=[0.0, 0.5, 1.0, 1.9])
    assert set(sampler.state.cursors) == {"track0", "alone_scalars"}
    assert all((cursors == NO_SPAN).all() for cursors in sampler.state.cursors.values())
    sampler.update(1 / 60)
    assert all((cursors >= 0).all() for cursors in sampler.state.cursors.values())
    sampler.seek([1.7, 0.1, 0.3, 5.0])
    assert all((cursors == NO_SPAN).all() for cursors in sampler.state.cursors.values())
    got = sampler.update(1 / 60)
    expected = Sampler(compiled, 4).sample(sampler.state.playhead, mode="random")
    for name in ("translation", "rotation", "scalars"):
        np.testing.assert_array_equal(getattr(got, name), getattr(expected, name), err_msg=name)
    _, spans, _ = compiled.block_plan()[0][1].locate(sampler.state.playhead[:, None], None)
    np.testing.assert_array_equal(sampler.state.cursors["track0"], spans)


def test_pose_layout_names_rows() -> None:
    clip = random_clip(np.random.default_rng(2), tracks=3)
    pose = Sampler(clip, 4).sample(0.25)
    assert pose.translation.shape == (4, 3, 3)
    assert pose.rotation.shape == (4, 3, 4)
    assert pose.scale.shape == (4, 1, 3)
    assert pose.scalars.shape == (4, 5)
    assert pose.targets["translation"] == ("node0", "node1", "node2")
    assert pose.targets["scalars"] == ("mesh",) * 4 + ("head",)
    assert pose.get("head", "blink").shape == (4,)
    np.testing.assert_allclose(np.linalg.norm(pose.rotation, axis=-1), 1.0, atol=1e-12)
    with pytest.raises(InvalidArgumentError):
        pose.get("nobody", "translation")


def test_playback_state_is_small_and_separate_from_clip_data() -> None:
    clip = random_clip(np.random.default_rng(3))
    small, large = Sampler(clip, 10), Sampler(clip, 1000)
    assert small.compiled is large.compiled
    per_instance = (large.state.nbytes - small.state.nbytes) / 990
    assert not clip.compile().blocks  # every channel keyed at its own times
    # time, speed, offset + one cursor per channel (each keyed alone: a one-channel block)
    assert per_instance == 3 * 8 + len(clip.tracks) * 8
    with pytest.raises(ValueError):
        clip.compile().alone_blocks[0][0].coefficients[0, 0, 0] = 1.0  # shared data is read-only


def test_update_speeds_offsets_and_seek() -> None:
    channel = Channel([0.0, 10.0], [0.0, 10.0], rule_in="linear", rule_out="linear")
    clip = Clip("ramp", [Track("n", "x", channel)])
    sampler = Sampler(clip, 3, offsets=[0.0, 1.0, 2.0], speeds=[1.0, 2.0, -1.0])
    pose = sampler.update(1.0)
    np.testing.assert_allclose(pose.get("n", "x"), [1.0, 3.0, 1.0])
    sampler.seek(0.0)
    np.testing.assert_allclose(sampler.update(0.0).get("n", "x"), [0.0, 1.0, 2.0])


def test_recompiles_after_an_edit_only() -> None:
    channel = Channel([0.0, 1.0], [0.0, 1.0])
    clip = Clip("c", [Track("n", "x", channel)])
    first = clip.compile()
    assert clip.compile() is first
    channel.set_value(1, 5.0)
    second = clip.compile()
    assert second is not first
    assert Sampler(clip, 1).sample(1.0).get("n", "x")[0] == 5.0


@pytest.mark.parametrize(
    ("kwargs", "times"),
    [
        ({"count": 0}, None),
        ({"count": 2.5}, None),
        ({"count": 2, "offsets": [0.0]}, None),
        ({"count": 2, "speeds": [np.nan, 1.0]}, None),
        ({"count": 2}, [0.0, np.inf]),
        ({"count": 2}, [0.0, 1.0, 2.0]),
        ({"count": 2}, [[0.0, 1.0]]),
    ],
)
def test_bad_sampler_input_raises(kwargs: dict, times: list | None) -> None:
    clip = Clip("c", [Track("n", "x", Channel([0.0, 1.0], [0.0, 1.0]))])
    with pytest.raises(InvalidArgumentError):
        sampler = Sampler(clip, **kwargs)
        sampler.sample(times)


def test_times_in_plain_float64_arrays_are_checked_as_any_others() -> None:
    """Such times (the per-frame case) skip ``per_instance``'s steps: a NaN or inf among them is
    still refused by name, and other arrays of the same times (big-endian, strided, float32)
    give the same pose."""
    clip = _shared_key_clip(np.random.default_rng(42))
    sampler = Sampler(clip, 3)
    for bad in (np.array([0.0, np.nan, 1.0]), np.array([np.inf, 0.0, 1.0]), np.array([0.0, 1.0, -np.inf])):
        with pytest.raises(InvalidArgumentError, match="times must be finite") as caught:
            sampler.sample(bad)
        assert caught.value.field == "times"
    with pytest.raises(InvalidArgumentError, match=r"shape \(3,\)"):
        sampler.sample(np.zeros(4))
    times = np.array([0.25, 0.5, 1.75])
    expected = Sampler(clip, 3).sample(times, "random")
    for same in (times.astype(">f8"), np.repeat(times, 2)[::2], times.astype(np.float32).astype(np.float64)):
        _assert_same_pose(Sampler(clip, 3).sample(same, "random"), expected)


def test_unknown_mode_raises() -> None:
    clip = Clip("c", [Track("n", "x", Channel([0.0, 1.0], [0.0, 1.0]))])
    with pytest.raises(InvalidArgumentError, match="sampling mode"):
        Sampler(clip, 1).sample(0.0, mode="fast")


def test_empty_groups_and_single_key_channels() -> None:
    clip = Clip("c", [Track("n", "rotation", RotationChannel([2.0], [[0, 0, 1, 0]], post="linear"))])
    pose = Sampler(clip, 3).sample([-5.0, 2.0, 9.0])
    assert pose.translation.shape == (3, 0, 3)
    np.testing.assert_array_equal(pose.rotation[:, 0], np.tile([0.0, 0.0, 1.0, 0.0], (3, 1)))


def test_clip_validation() -> None:
    rotation = RotationChannel([0.0], [quat.IDENTITY])
    with pytest.raises(InvalidArgumentError):
        Track("n", "translation", rotation)
    with pytest.raises(InvalidArgumentError):
        Track("n", "rotation", Channel([0.0], [1.0]))
    with pytest.raises(InvalidArgumentError):
        Track("n", "scale", Channel([0.0], [[1.0, 1.0]]))
    with pytest.raises(InvalidArgumentError):
        Track("", "x", Channel([0.0], [1.0]))
    with pytest.raises(InvalidArgumentError, match="both animate"):
        Clip("c", [Track("n", "x", Channel([0.0], [1.0])), Track("n", "x", Channel([0.0], [2.0]))])


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    steps=st.lists(st.floats(-5.0, 5.0, allow_nan=False), min_size=1, max_size=30),
)
def test_property_sequential_equals_random_for_any_time_steps(seed: int, steps: list[float]) -> None:
    clip = random_clip(np.random.default_rng(seed), tracks=3)
    offsets = np.random.default_rng(seed + 1).uniform(-2, 4, 7)
    sequential, random = Sampler(clip, 7, offsets=offsets), Sampler(clip, 7, offsets=offsets)
    for dt in steps:
        _assert_same_pose(sequential.update(dt, "sequential"), random.update(dt, "random"))
        pose = random.sample(random.state.playhead, "random")
        assert np.all(np.isfinite(pose.translation))
        np.testing.assert_allclose(np.linalg.norm(pose.rotation, axis=-1), 1.0, atol=1e-12)


def test_few_and_many_instances_sample_channels_keyed_alone_alike() -> None:
    rng = np.random.default_rng(8)
    clip = random_clip(rng)
    count = 165
    many = Sampler(clip, count)
    assert _cursor_rows(many.state).shape == (count, len(clip.tracks))
    times = rng.uniform(-3.0, 6.0, count)
    pose = many.sample(times, mode="random")
    for track in clip.tracks:
        np.testing.assert_allclose(
            pose.get(track.target, track.path), track.channel.evaluate(times), rtol=0, atol=1e-12
        )
    few = Sampler(clip, 5).sample(times[:5], mode="random")
    for name in ("translation", "rotation", "scale", "scalars"):
        np.testing.assert_array_equal(getattr(pose, name)[:5], getattr(few, name), err_msg=name)
    sequential, random = Sampler(clip, count, offsets=times), Sampler(clip, count, offsets=times)
    for step in range(120):
        dt = 1 / 60 if step % 29 else 2.5
        a, b = sequential.update(dt, "sequential"), random.update(dt, "random")
        for name in ("translation", "rotation", "scale", "scalars"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize("count", [4, 300])
def test_poses_returned_earlier_keep_their_values_when_the_sampler_reuses_its_scratch(count: int) -> None:
    # The sampler reuses its span and time scratch from frame to frame, and blocks write
    # straight into the pose arrays: a pose handed out must never change afterwards.
    rng = np.random.default_rng(21)
    shared = np.sort(rng.uniform(0.0, 2.0, 6))
    tracks = [
        Track(f"n{i}", "translation", Channel(shared, rng.normal(size=(6, 3)), pre="cycle_offset"))
        for i in range(3)
    ] + [
        Track(f"n{i}", "rotation", RotationChannel(shared, quat.normalize(rng.normal(size=(6, 4)))))
        for i in range(3)
    ]
    tracks += random_clip(rng, tracks=3).tracks  # channels keyed alone too
    clip = Clip("mixed", tracks)
    sampler = Sampler(clip, count)
    first_times = rng.uniform(-3.0, 4.0, count)
    first = sampler.sample(first_times)
    kept = {name: getattr(first, name).copy() for name in ("translation", "rotation", "scale", "scalars")}
    for _ in range(3):
        sampler.sample(rng.uniform(-3.0, 4.0, count), "random")
        sampler.update(1 / 60)
    for name, values in kept.items():
        np.testing.assert_array_equal(getattr(first, name), values, err_msg=name)
    _assert_same_pose(first, Sampler(clip, count).sample(first_times, "random"))


def test_warm_up_compiles_every_loop_and_says_so_only_when_slow(monkeypatch: pytest.MonkeyPatch) -> None:
    from player.animation import warm_up as module

    notices: list[str] = []
    monkeypatch.setattr(module, "_done", False)
    module.warm_up(notify=notices.append, after=60.0)  # quick (cached or compiled): no notice
    assert notices == [] and module._done
    module.warm_up(notify=notices.append, after=0.0)  # done once per process: returns at once
    assert notices == []
    import time

    tiny_clip = module._tiny_clip

    def slow_clip() -> Clip:
        time.sleep(0.3)  # the timer thread fires well before this returns
        return tiny_clip()

    monkeypatch.setattr(module, "_tiny_clip", slow_clip)
    monkeypatch.setattr(module, "_done", False)
    module.warm_up(notify=notices.append, after=0.01)  # slower than its threshold: one notice
    assert notices == [module.NOTICE]


def test_a_clip_may_begin_before_its_keys() -> None:
    channel = Channel([1.0, 2.0], [0.0, 10.0], rule_in="linear", rule_out="linear")
    later = Clip("c", [Track("n", "x", channel)])
    assert (later.start, later.given_start, later.duration) == (1.0, None, 1.0)
    clip = Clip("c", [Track("n", "x", channel)], start=0)
    assert (clip.start, clip.given_start, clip.duration) == (0.0, 0.0, 2.0)
    assert clip != later and "t=[0, 2]" in repr(clip)
    assert Clip("c", [Track("n", "x", channel)], start=1.5).start == 1.0  # the earliest key is earlier
    empty = Clip("empty", [], start=3.0)
    assert (empty.start, empty.end, empty.duration) == (3.0, 3.0, 0.0)  # not -3 s long
    assert (Clip("empty", []).start, Clip("empty", []).duration) == (0.0, 0.0)
    baked = bake_clip(clip, 4.0)
    assert baked.given_start == 0.0 and baked.start == 0.0


@pytest.mark.parametrize("start", [float("nan"), float("inf"), True, "0", 10**400])
def test_a_clip_start_must_be_a_finite_number(start: object) -> None:
    with pytest.raises(InvalidArgumentError, match="start must be") as caught:
        Clip("c", [Track("n", "x", Channel([0.0], [1.0]))], start=start)
    assert caught.value.field == "start"


def _shared_key_clip(rng: np.random.Generator) -> Clip:
    """Three translations and two slerp rotations keyed at the same times (one key track)."""
    times = np.sort(rng.uniform(0.0, 2.0, 9))
    tracks = [
        Track(f"t{i}", "translation", Channel(times, rng.normal(size=(9, 3)), pre="cycle", post="bounce"))
        for i in range(3)
    ]
    for i in range(2):
        keys = quat.normalize(rng.normal(size=(9, 4)))
        tracks.append(Track(f"r{i}", "rotation", RotationChannel(times, keys, pre="cycle", post="bounce")))
    return Clip("shared", tracks)


@pytest.mark.parametrize("shared_keys", [False, True])
def test_sampling_into_a_kept_pose_gives_the_same_values_in_the_same_arrays(shared_keys: bool) -> None:
    """``sample(out=pose)`` writes over that pose's arrays (as ozz fills the caller's buffers)."""
    rng = np.random.default_rng(31)
    clip = _shared_key_clip(rng) if shared_keys else random_clip(rng)
    kept_sampler, fresh_sampler = Sampler(clip, 40), Sampler(clip, 40)
    pose = kept_sampler.sample(0.0)
    arrays = [pose.translation, pose.rotation, pose.scale, pose.scalars]
    for step in range(30):
        mode = "sequential" if step % 3 else "random"
        again = kept_sampler.update(0.07, mode, out=pose)
        assert again is pose
        now = [pose.translation, pose.rotation, pose.scale, pose.scalars]
        assert all(new is old for new, old in zip(now, arrays, strict=True))
        _assert_same_pose(pose, fresh_sampler.update(0.07, mode))
    # Times read from the kept pose itself are taken (copied) before it is written over.
    times = pose.translation.reshape(-1)[:40]  # the first rows' values, as one contiguous view
    expected = Sampler(clip, 40).sample(times.copy(), "random")
    _assert_same_pose(kept_sampler.sample(times, "random", out=pose), expected)


def test_sampling_into_a_pose_refuses_one_that_does_not_fit() -> None:
    clip = random_clip(np.random.default_rng(32))
    sampler = Sampler(clip, 5)
    pose = sampler.sample(0.3)
    with pytest.raises(InvalidArgumentError, match="out must be a Pose") as caught:
        sampler.sample(0.3, out=Sampler(random_clip(np.random.default_rng(33)), 5).sample(0.3))
    assert caught.value.field == "out"
    with pytest.raises(InvalidArgumentError, match="out must be a Pose"):
        sampler.sample(0.3, out=pose.rotation)
    with pytest.raises(InvalidArgumentError, match="for 5 instances"):
        sampler.sample(0.3, out=Sampler(clip, 6).sample(0.3))
    read_only = sampler.sample(0.3)
    sampler.sample(0.4, out=read_only)  # remembered as the pose sampled into ...
    read_only.rotation.flags.writeable = False  # ... and then made read-only
    with pytest.raises(InvalidArgumentError, match=r"out\.rotation must be writable"):
        sampler.sample(0.3, out=read_only)


def test_cursors_replaced_by_an_array_of_another_shape_are_refused() -> None:
    """The compiled loop writes the cursors without bounds checks: a wrong array must not reach it."""
    clip = _shared_key_clip(np.random.default_rng(34))
    sampler = Sampler(clip, 8)
    track = next(name for name in sampler.state.cursors if name.startswith("track"))
    sampler.state.cursors[track] = np.zeros((3, 1), dtype=np.int64)
    with pytest.raises(InvalidArgumentError, match=r"state\.cursors\['track.*\(8, 1\)") as caught:
        sampler.sample(0.5)
    assert caught.value.field == "cursors"
    sampler.sample(0.5, "random")  # random access uses no cursors


def test_playback_state_fields_assigned_badly_are_refused_by_name() -> None:
    """state.speed of shape (2,) for 4 instances, or text, raised numpy's errors on update; a
    NaN in state.time was blamed on dt."""
    clip = _shared_key_clip(np.random.default_rng(35))
    for name, value, reason in (
        ("speed", np.array([1.0, 2.0]), "shape"),
        ("speed", "fast", "not text"),
        ("time", np.array([0.0, np.nan, 0.0, 0.0]), "finite"),
        ("offset", None, "not None"),
    ):
        sampler = Sampler(clip, 4)
        setattr(sampler.state, name, value)
        with pytest.raises(InvalidArgumentError, match=reason) as caught:
            sampler.update(0.1)
        assert caught.value.field == name and f"state.{name}" in str(caught.value)
    sampler = Sampler(clip, 4)
    sampler.state.speed = 2.0  # one number for all, as Sampler(speeds=) takes
    sampler.update(0.25)
    np.testing.assert_array_equal(sampler.state.time, np.full(4, 0.5))


def test_a_kept_pose_whose_arrays_were_swapped_is_checked_again() -> None:
    """The remembered views serve only while the pose still holds the same, writable arrays."""
    clip = _shared_key_clip(np.random.default_rng(35))
    sampler, fresh = Sampler(clip, 6), Sampler(clip, 6)
    pose = sampler.sample(0.2)
    swapped = np.zeros_like(pose.translation)
    object.__setattr__(pose, "translation", swapped)  # behind the frozen dataclass's back
    sampler.sample(0.9, out=pose)
    np.testing.assert_array_equal(swapped, fresh.sample(0.9).translation)


def test_a_refused_out_leaves_the_playheads_where_they_were() -> None:
    clip = _shared_key_clip(np.random.default_rng(36))
    sampler = Sampler(clip, 4)
    for out, mode in (("not a pose", "sequential"), (None, "sideways")):
        with pytest.raises(InvalidArgumentError):
            sampler.update(0.5, mode, out=out)
        np.testing.assert_array_equal(sampler.state.playhead, np.zeros(4))


def test_a_hand_made_pose_with_overlapping_arrays_is_refused() -> None:
    clip = _shared_key_clip(np.random.default_rng(37))
    sampler = Sampler(clip, 3)
    pose = sampler.sample(0.1)
    shared = np.zeros(3 * 3 * 3 + 3 * 2 * 4)
    overlapping = player.Pose(
        shared[:27].reshape(3, 3, 3), shared[3:27].reshape(3, 2, 4), pose.scale, pose.scalars, pose.layout
    )
    with pytest.raises(InvalidArgumentError, match="overlaps"):
        sampler.sample(0.1, out=overlapping)


@pytest.mark.parametrize("garbage", [1 << 40, -(1 << 40), -5, 9, 8])
def test_cursors_holding_no_span_of_the_track_search_instead_of_reading_past_it(garbage: int) -> None:
    """A cursor outside the track's spans (edited by hand, or from another clip) is no cursor."""
    clip = _shared_key_clip(np.random.default_rng(38))  # 9 keys: spans 0..8
    sampler, reference = Sampler(clip, 5), Sampler(clip, 5)
    times = np.linspace(0.0, 1.9, 5)
    sampler.sample(times)
    for cursors in sampler.state.cursors.values():
        cursors[2] = garbage
    _assert_same_pose(sampler.sample(times + 0.01), reference.sample(times + 0.01, "random"))


def test_read_only_cursors_and_outputs_are_refused_before_the_compiled_loops() -> None:
    clip = _shared_key_clip(np.random.default_rng(39))
    sampler = Sampler(clip, 4)
    track = next(name for name in sampler.state.cursors if name.startswith("track"))
    sampler.state.cursors[track].flags.writeable = False
    with pytest.raises(InvalidArgumentError, match="writable") as caught:
        sampler.sample(0.5)
    assert caught.value.field == "cursors"
    plan = clip.compile().block_plan()
    block = next(block for _, block, _ in plan if block.width == 4 * 2)  # the two rotations
    located = block.locate(np.full((4, 1), 0.3), None)
    read_only = np.zeros((4, 8))
    read_only.flags.writeable = False
    with pytest.raises(InvalidArgumentError, match="writable") as caught:
        block.evaluate_at(*located, out=read_only)
    assert caught.value.field == "out"
    with pytest.raises(InvalidArgumentError, match="writable"):
        block.arcs.slerp(located[1][:, 0], located[2], out=np.frombuffer(bytes(256)).reshape(4, 8))


def test_cursors_changed_after_sampling_are_checked_and_used_again() -> None:
    """The sampler keeps each track's cursor view from frame to frame: it serves only while the
    state holds the same writable int64 array, and a replacement is the one then updated."""
    from player.animation.block_kernels import NO_SPAN

    clip = _shared_key_clip(np.random.default_rng(41))
    sampler, reference = Sampler(clip, 4), Sampler(clip, 4)
    track = next(name for name in sampler.state.cursors if name.startswith("track"))
    times = np.linspace(0.0, 1.9, 4)
    sampler.sample(times)  # the view of this track's cursors is kept
    replaced = np.full((4, 1), NO_SPAN, dtype=np.int64)
    sampler.state.cursors[track] = replaced
    _assert_same_pose(sampler.sample(times + 0.01), reference.sample(times + 0.01, "random"))
    assert (replaced >= 0).all()  # the new array holds the spans now
    for wrong in (replaced.astype(np.int32), replaced.view(np.float64), replaced.reshape(1, 4)):
        sampler.state.cursors[track] = wrong
        with pytest.raises(InvalidArgumentError, match=r"state\.cursors") as caught:
            sampler.sample(times)
        assert caught.value.field == "cursors"
    sampler.state.cursors[track] = replaced
    sampler.sample(times)
    replaced.flags.writeable = False  # the very array the kept view was made of
    with pytest.raises(InvalidArgumentError, match="writable"):
        sampler.sample(times)


def test_cursors_of_channels_keyed_alone_are_checked_too() -> None:
    """Their compiled loop runs without bounds checks: a wrong array is refused, not written past."""
    clip = random_clip(np.random.default_rng(40))
    sampler = Sampler(clip, 50)
    name = next(name for name in sampler.state.cursors if name.startswith("alone_"))
    rows = sampler.state.cursors[name].shape[0]
    for wrong in (np.zeros((rows, 2), dtype=np.int64), np.zeros((rows, 50)), [[0] * 50] * rows):
        sampler.state.cursors[name] = wrong
        for mode in ("sequential", "random"):
            with pytest.raises(InvalidArgumentError, match=rf"state\.cursors\['{name}'\]") as caught:
                sampler.sample(0.5, mode)
            assert caught.value.field == "cursors"


def test_frames_with_and_without_extrapolation_extras_alternate_correctly() -> None:
    """The per-frame locate fills cycles and overshoots only on frames that have some: a frame
    without must not leave the next one stale values, nor read the previous one's."""
    rng = np.random.default_rng(41)
    times = np.sort(rng.uniform(0.0, 2.0, 7))
    modes = {"pre": "linear", "post": "cycle_offset"}
    turns = quat.normalize(rng.normal(size=(7, 4)))
    tracks = [
        Track("a", "translation", Channel(times, rng.normal(size=(7, 3)), **modes)),
        Track("a", "rotation", RotationChannel(times, turns, **modes)),
        Track("b", "translation", Channel(times, rng.normal(size=(7, 3)), pre="cycle_offset", post="linear")),
    ]
    clip = Clip("extras", tracks)
    sampler = Sampler(clip, 30)
    inside = np.linspace(times[0], times[-1], 30)
    frames = [inside, inside - 3.0, inside, inside + 5.5, inside + 5.5, inside, inside - 0.2]
    for frame, at in enumerate(frames):
        pose = sampler.sample(at, "sequential" if frame % 2 else "random")
        for track in clip.tracks:
            expected = track.channel.evaluate(at)
            got = pose.get(track.target, track.path)
            np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9, err_msg=f"frame {frame}")


def test_the_compiled_clip_of_a_sampler_cannot_be_swapped() -> None:
    """Its cursors and working arrays are made for the clip it was built with."""
    sampler = Sampler(random_clip(np.random.default_rng(42)), 4)
    with pytest.raises(AttributeError):
        sampler.compiled = random_clip(np.random.default_rng(43), tracks=12).compile()  # type: ignore[misc]


def _misaligned_copy(array: np.ndarray) -> np.ndarray:
    """A writable copy of a float64 array at an address no multiple of 8 (numba: unaligned)."""
    buffer = bytearray(array.nbytes + 1)
    copy = np.frombuffer(buffer, dtype=np.float64, count=array.size, offset=1).reshape(array.shape)
    copy[...] = array
    assert not copy.flags.aligned and copy.flags.writeable
    return copy


def test_the_compiled_entry_points_get_arguments_of_the_types_they_were_compiled_for(monkeypatch) -> None:
    """``direct_calls`` checks nothing per call: every call the sampler makes through an entry
    point must hand it arguments of the very numba types the dispatcher would have picked, in
    every layout, mode and crowd size, into new poses and kept ones, after a seek too."""
    from player.animation.direct_calls import Direct

    calls: list[str] = []
    call = Direct.__call__

    def checked(self: Direct, *args: object) -> object:
        if self.signature is not None:
            assert self.types_of(args) == self.signature, self.dispatcher.__name__
        calls.append(self.dispatcher.__name__)
        return call(self, *args)

    monkeypatch.setattr(Direct, "__call__", checked)
    rng = np.random.default_rng(43)
    for clip in (random_clip(rng, tracks=8), _shared_key_clip(rng), random_clip(rng, tracks=3)):
        for count in (1, 2, 129):
            sampler = Sampler(clip, count, offsets=rng.uniform(-1.0, 3.0, count))
            pose = sampler.update(0.1)
            for mode in ("sequential", "random", "sequential"):
                sampler.update(1 / 60, mode, out=pose)
                sampler.sample(rng.uniform(-1.0, 3.0, count), mode)
            sampler.seek(0.5)
            sampler.update(1 / 60, out=pose)
    assert {"locate", "solo_curves", "solo_rotations", "_all_finite"} <= set(calls)


def test_arrays_the_entry_points_cannot_take_go_through_numbas_dispatch_with_the_same_bits() -> None:
    """Misaligned pose arrays and cursors that are not C-ordered are accepted, as before, and
    sampled through the dispatcher (which compiles for them): the same bits as plain arrays."""
    from player.animation.block_kernels import NO_SPAN

    rng = np.random.default_rng(44)
    clip = random_clip(rng, tracks=8)
    times = [rng.uniform(-1.0, 3.0, 5) for _ in range(4)]
    plain, odd = Sampler(clip, 5), Sampler(clip, 5)
    kept = plain.sample(times[0] - 0.01)
    first = odd.sample(times[0] - 0.01)
    misaligned = player.Pose(
        *(_misaligned_copy(getattr(first, name)) for name in ("translation", "rotation", "scale", "scalars")),
        first.layout,
    )
    for name, cursors in odd.state.cursors.items():  # every other column of a wider array
        wide = np.full((cursors.shape[0], 2 * cursors.shape[1]), NO_SPAN, dtype=np.int64)
        wide[:, ::2] = cursors
        odd.state.cursors[name] = wide[:, ::2]
        assert not odd.state.cursors[name].flags.c_contiguous
    for t in times:
        for mode in ("sequential", "random"):
            _assert_same_pose(odd.sample(t, mode, out=misaligned), plain.sample(t, mode, out=kept))
    for name, cursors in odd.state.cursors.items():
        np.testing.assert_array_equal(cursors, plain.state.cursors[name])


@pytest.mark.filterwarnings("ignore:the matrix subclass:PendingDeprecationWarning")
def test_cursors_of_ndarray_subclasses_reach_the_entry_points_as_plain_arrays(monkeypatch) -> None:
    """An ``np.matrix`` of cursors passes the cursor checks (an int64 ndarray of the shape), but
    its reshape to the (N,) a key track's loop takes stays 2-D: through the entry point of a
    1-D signature numba would fill a 1-D array's struct from a 2-D array. The sampler views
    such cursors as plain arrays of the same memory."""
    from player.animation.direct_calls import Direct

    mismatches: list[str] = []
    call = Direct.__call__

    def checked(self: Direct, *args: object) -> object:
        if self.signature is not None and self.types_of(args) != self.signature:
            mismatches.append(self.dispatcher.__name__)
        return call(self, *args)

    monkeypatch.setattr(Direct, "__call__", checked)
    rng = np.random.default_rng(45)
    for clip in (random_clip(rng, tracks=8), _shared_key_clip(rng)):
        sampler, reference = Sampler(clip, 3), Sampler(clip, 3)
        sampler.sample(np.zeros(3))
        reference.sample(np.zeros(3))
        matrices = {name: np.matrix(cursors) for name, cursors in sampler.state.cursors.items()}
        sampler.state.cursors.update(matrices)
        for t in (0.3, 0.7, 1.6):
            _assert_same_pose(sampler.sample(np.full(3, t)), reference.sample(np.full(3, t)))
        for name, cursors in matrices.items():
            np.testing.assert_array_equal(np.asarray(cursors), reference.state.cursors[name])
    assert mismatches == []


@pytest.mark.filterwarnings("ignore:the matrix subclass:PendingDeprecationWarning")
def test_poses_of_ndarray_subclasses_are_sampled_into_as_plain_arrays() -> None:
    """``out``'s arrays need only the size, dtype and C order: an ``np.matrix`` (whose reshape
    stays a matrix, indexed as one) is sampled into through a plain view, as a plain pose is."""
    rng = np.random.default_rng(46)
    for clip in (random_clip(rng, tracks=8), _shared_key_clip(rng)):
        sampler, reference = Sampler(clip, 3), Sampler(clip, 3)
        first = sampler.sample(np.zeros(3))
        reference.sample(np.zeros(3))
        names = ("translation", "rotation", "scale", "scalars")
        out = player.Pose(*(np.matrix(getattr(first, name).reshape(1, -1)) for name in names), first.layout)
        for t in (0.3, 0.7, 1.6):
            expected = reference.sample(np.full(3, t))
            sampled = sampler.sample(np.full(3, t), out=out)
            for name in names:
                np.testing.assert_array_equal(
                    np.asarray(getattr(sampled, name)).ravel(), getattr(expected, name).ravel()
                )
