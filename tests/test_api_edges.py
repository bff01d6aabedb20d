"""Hostile arguments to the Python API: documented errors naming the field, never a bare
numpy/Python exception, never a device replaced or a silently wrong value."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from conftest import SAMPLES

from player import Channel, Clip, RotationChannel, Sampler, Skeleton, Track
from player.animation.binding import PoseBinding
from player.apps.render import render_images
from player.errors import FileReadError, InvalidArgumentError, TimeRangeError
from player.loaders.clip_file import load_clip, save_clip
from player.loaders.files import load_clips, load_model
from player.loaders.mesh import load_mesh
from player.loaders.scene_file import load_scene
from player.maths import quaternion as quat
from player.rendering.output import open_sink
from player.rendering.scene_stage import crowd_stage, stage_from_file
from player.rendering.stage import Stage

BVH = SAMPLES / "bvh" / "sinusoidal.bvh"
FOX = SAMPLES / "gltf" / "Fox" / "glTF-Binary" / "Fox.glb"


def raises(field: str | None, call) -> InvalidArgumentError:
    with pytest.raises(InvalidArgumentError) as caught:
        call()
    if field is not None:
        assert caught.value.field == field, caught.value
    return caught.value


def test_booleans_text_and_huge_integers_are_not_numbers() -> None:
    for times in ([False, True], ["0", "1"], [0, 10**400], [False, 1.0]):  # one bool among numbers too
        assert "must be real numbers" in str(raises("time", lambda t=times: Channel(t, [0.0, 1.0])))
    raises("value", lambda: Channel([0.0, 1.0], [[True, 0, 0], [1, 1, 1]]))
    raises("t", lambda: Channel([0.0, 1.0], [0.0, 2.0]).evaluate([True, 0.5]))
    channel = Channel([0.0, 1.0], [0.0, 1.0])
    for t in (True, "1.5"):
        raises("t", lambda t=t: channel.evaluate(t))
    sampler = Sampler(load_clips(BVH)[1]["sinusoidal"], 2)
    raises("speeds", lambda: Sampler(sampler.compiled, 2, speeds=True))
    raises("time", lambda: sampler.seek(True))
    raises("times", lambda: sampler.sample([True, False]))


def test_text_in_object_arrays_dates_and_none_are_not_numbers() -> None:
    """Object arrays of strings were cast to their values, datetime64 and timedelta64 to tick
    counts, and None to NaN (blamed as "must be finite")."""
    words = np.array(["0", "1"], dtype=object)
    for times, kind in (
        (words, "not text"),
        (np.array([0, 1], dtype="M8[s]"), "not dates or times"),
        (np.array([0, 1], dtype="m8[s]"), "not dates or times"),
        (np.zeros(2, dtype="V8"), "must be real numbers"),
        ([0.0, None], "not None"),
    ):
        assert kind in str(raises("time", lambda t=times: Channel(t, [0.0, 1.0])))
    channel = Channel([0.0, 1.0], [0.0, 1.0])
    for t in (np.array(["0.5"], dtype=object), None, [np.datetime64(1, "s")]):
        assert "must be real numbers, not" in str(raises("t", lambda t=t: channel.evaluate(t)))
    raises("times", lambda: Sampler(_walk(), 2).sample(words))
    np.testing.assert_allclose(channel.evaluate(np.array([0.5, 1], dtype=object)), [0.5, 1.0])


def test_key_times_whose_span_overflows_are_refused() -> None:
    for make in (
        lambda: Channel([-1e308, 1e308], [0.0, 1.0]),
        lambda: RotationChannel([-1e308, 1e308], [[0, 0, 0, 1], [0, 0, 1, 0]]),
    ):
        assert "overflows" in str(raises("time", make))


def test_quaternions_of_any_finite_size_normalize() -> None:
    for scale in (1e160, 1e-170, 1.0):
        np.testing.assert_allclose(quat.normalize([0.0, 0.0, 3 * scale, 4 * scale]), [0, 0, 0.6, 0.8])
        assert quat.norm([0.0, 0.0, 3 * scale, 4 * scale]) == pytest.approx(5 * scale)
    channel = RotationChannel([0.0, 1.0], [[0.0, 0.0, 3e160, 4e160], [0.0, 0.0, 0.0, 1.0]])
    np.testing.assert_allclose(np.linalg.norm(channel.evaluate(0.5)), 1.0)
    np.testing.assert_allclose(channel.evaluate(0.0), [0, 0, 0.6, 0.8])
    ordinary = np.array([0.1, 0.2, 0.3, 0.4])  # the same bits as the plain formula
    plain = ordinary / np.sqrt(np.sum(ordinary * ordinary))
    assert quat.normalize(ordinary).tolist() == plain.tolist()


def test_outputs_never_replace_a_device_or_fifo(tmp_path: Path) -> None:
    clip = next(iter(load_clips(BVH)[1].values()))
    fifo = tmp_path / "pipe.clip.json"
    os.mkfifo(fifo)
    assert "not a regular file" in str(raises("path", lambda: save_clip(clip, fifo)))
    png = tmp_path / "pipe.png"
    os.mkfifo(png)
    for frames in (1, 2):
        name = png if frames == 1 else tmp_path / "pipe_{}.png"
        if frames == 2:
            os.mkfifo(tmp_path / "pipe_0.png")
        assert "not a regular file" in str(
            raises("out", lambda n=name, f=frames: open_sink(n, 30, f, force=True))
        )
    assert all(stat.S_ISFIFO(p.stat().st_mode) for p in tmp_path.iterdir())


def test_a_binding_takes_only_poses_of_its_own_clip() -> None:
    model = load_model(FOX)
    survey, walk = model.clips["Survey"], load_clips(BVH)[1]["sinusoidal"]
    binding = PoseBinding(model.skeleton, survey.compile())
    other = Sampler(walk, 2).sample([0.0, 0.5])
    assert "clip 'Survey'" in str(raises("pose", lambda: binding.world_matrices(other)))
    raises("pose", lambda: binding.world_matrices(None))
    assert binding.world_matrices(Sampler(survey, 2).sample([0.0, 0.5])).shape == (
        2,
        model.skeleton.count,
        4,
        4,
    )


def test_render_images_checks_its_arguments() -> None:
    stage = stage_from_file(BVH)
    for times in ([], [[0.0]], "x", [np.nan]):
        raises("times", lambda t=times: next(render_images(stage, t, (8, 6), 0)))
    for size in ("8x6", (8, 6, 1), (True, 6), (8.5, 6), (0, 6)):
        raises("size", lambda s=size: next(render_images(stage, [0.0], s, 0)))
    for samples in (3, -1, 1000, True):
        raises("samples", lambda n=samples: next(render_images(stage, [0.0], (8, 6), n)))
    assert next(render_images(stage, [0.0], (8, 6), 0)).shape == (6, 8, 3)


def test_add_character_checks_its_arguments() -> None:
    model = load_model(BVH)
    clip = model.clips["sinusoidal"]
    good = np.zeros((2, 3))
    cases = {
        "positions": [
            {"positions": np.full((2, 3), np.nan)},
            {"positions": np.zeros((2, 2))},
            {"positions": np.zeros((0, 3))},
        ],
        "tints": [{"tints": np.full((2, 4), np.nan)}, {"tints": np.ones(3)}],
        "time_offsets": [{"time_offsets": [0.0, 1.0, 2.0]}],
        "speeds": [{"speeds": [np.nan, 1.0]}, {"speeds": "x"}],
        "clip_index": [{"clip_index": [0]}, {"clip_index": [0.5, 0]}],
        "scale": [{"scale": np.nan}, {"scale": 0.0}],
    }
    for field, variants in cases.items():
        for extra in variants:
            arguments = {"positions": good, **extra}
            raises(field, lambda a=arguments: Stage().add_character(model, [clip], **a))
    Stage().add_character(model, [clip], positions=good, scale=-1.0)  # a mirrored character is fine


def test_skeleton_parents_are_whole_indices() -> None:
    raises("parents", lambda: Skeleton(["a", "b"], [-1, 0.5]))
    raises("parents", lambda: Skeleton(["a", "b"], [-1, 2**70]))
    raises("parents", lambda: Skeleton(["a"], ["x"]))
    assert Skeleton(["a", "b"], [-1, 0]).parents.tolist() == [-1, 0]


@pytest.mark.parametrize(
    "load",
    [load_clip, load_model, load_clips, stage_from_file, load_scene, load_mesh],
    ids=["clip", "model", "clips", "stage", "scene", "mesh"],
)
def test_a_file_name_holding_a_nul_is_a_file_read_error(load: Callable[[str], object]) -> None:
    """os calls raise a bare ValueError ("embedded null byte") for such names; only load_clip
    said what was wrong."""
    for name in ("a\0b.glb", "a\0b.bvh", "a\0b.scene.toml", "a\0b.obj", "a\0b.clip.json"):
        with pytest.raises(FileReadError, match="not a valid file name"):
            load(name)


def test_an_output_name_holding_a_nul_is_refused_by_field(tmp_path: Path) -> None:
    """open_sink raised a bare ValueError from os; save_clip called it a read error."""
    from player.apps.plot import plot_tracks

    clip = next(iter(load_clips(BVH)[1].values()))
    for field, write in (
        ("out", lambda: open_sink("x\0.png", 30, 1)),
        ("path", lambda: save_clip(clip, "a\0b.clip.json")),
        ("path", lambda: clip.save("a\0b.clip.json")),
        ("out", lambda: plot_tracks(clip.tracks[:1], "a\0.png")),
    ):
        with pytest.raises(InvalidArgumentError, match="not a valid file name") as caught:
            write()
        assert caught.value.field == field and not isinstance(caught.value, FileReadError)
    import matplotlib.pyplot as plt

    assert plt.get_fignums() == []  # the plot's figure was closed (it was left open)


def test_flags_names_and_clips_are_checked() -> None:
    raises("tracks", lambda: Clip("c", None))
    for path in (5, b"x.clip.json", None):
        raises("path", lambda p=path: load_clip(p))
    clip = next(iter(load_clips(BVH)[1].values()))
    raises("path", lambda: save_clip(clip, None))
    raises("clip", lambda: save_clip(None, "x.clip.json"))
    raises("shortest", lambda: quat.slerp([0, 0, 0, 1], [0, 0, 1, 0], 0.5, shortest=np.zeros(2)))
    raises("shortest", lambda: quat.nlerp([0, 0, 0, 1], [0, 0, 1, 0], 0.5, shortest="no"))
    raises("degrees", lambda: quat.from_euler([0, 0, 0], degrees="no"))
    np.testing.assert_allclose(
        quat.slerp([0, 0, 0, 1], [0, 0, 1, 0], 0.5, shortest=np.True_), [0, 0, 0.5**0.5, 0.5**0.5]
    )


def test_counts_dimensions_and_name_lengths_have_limits(tmp_path: Path) -> None:
    clip = next(iter(load_clips(BVH)[1].values()))
    for count in (10**30, 0, True):
        raises("count", lambda n=count: Sampler(clip, n))
    raises("value", lambda: Channel([0.0, 1.0, 2.0], np.zeros((3, 0))))
    assert "cannot write" in str(raises("out", lambda: open_sink(tmp_path / "f_{:0999999d}.png", 30, 3)))


def test_skeleton_arguments_are_checked() -> None:
    for names in (None, 5, "ab"):
        raises("names", lambda n=names: Skeleton(n, [-1]))
    raises("names", lambda: Skeleton([1, 2], [-1, 0]))
    for matrices in ({5: np.eye(4)}, {"a": np.eye(4)}, {0: np.zeros(3)}, [np.eye(4)]):
        raises("matrices", lambda m=matrices: Skeleton(["a"], [-1], matrices=m))
    fixed = Skeleton(["a"], [-1], matrices={0: 2 * np.eye(4)})
    assert fixed.matrix_nodes.tolist() == [True]


def test_skeleton_transforms_of_the_wrong_shape_are_refused() -> None:
    skeleton = Skeleton(["a", "b"], [-1, 0])
    trs = (np.zeros((2, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (2, 1)), np.ones((2, 3)))
    raises("translation", lambda: skeleton.local_matrices(np.zeros((2, 2)), *trs[1:]))
    raises("rotation", lambda: skeleton.local_matrices(trs[0], "x", trs[2]))
    raises("local", lambda: skeleton.world_matrices(np.zeros((2, 3, 4))))
    raises("scale", lambda: skeleton.world_from_trs(*trs[:2], np.ones((3, 3))))
    np.testing.assert_array_equal(
        skeleton.world_matrices(skeleton.local_matrices(*trs)), np.tile(np.eye(4), (2, 1, 1))
    )


def _far_clip(shared: bool) -> Clip:
    """A translation and a rotation extrapolated linearly after the keys and by cycle_offset before:
    on one key track (``shared``) or each keyed alone."""
    from player import Track

    times = [0.0, 1.0]
    turn = [[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, np.sqrt(0.5), np.sqrt(0.5)]]
    modes = {"pre": "cycle_offset", "post": "linear"}
    moves = Channel(times if shared else [0.0, 1.5], [[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]], **modes)
    return Clip(
        "far",
        [Track("a", "translation", moves), Track("a", "rotation", RotationChannel(times, turn, **modes))],
    )


@pytest.mark.parametrize("shared", [True, False], ids=["one key track", "keyed alone"])
def test_times_whose_extrapolation_overflows_are_refused_by_name(shared: bool) -> None:
    # Before, the sampler returned inf values, a channel warned and returned inf, and rotations
    # failed deep inside the quaternion product ("b contains NaN or infinite values").
    clip = _far_clip(shared)
    moves, turn = (track.channel for track in clip.tracks)
    sampler = Sampler(clip, 3)
    # After the keys (linear) the values overflow; before them (cycle_offset) the cycles do.
    for t, why in ((1e308, "the extrapolated values"), (-1e308, "a time lies 2\\*\\*53 or more cycles")):
        with pytest.raises(InvalidArgumentError, match=f"outside the keys: {why}") as caught:
            moves.evaluate(np.array([t]))
        assert caught.value.field == "times"
        with pytest.raises(InvalidArgumentError, match="too far outside the keys") as caught:
            sampler.sample([0.5, t, 0.25], mode="random")
        assert caught.value.field == "times"
    for t in (1e300, 1e17):  # the values still fit; the rotation has turned past 2**52 radians
        with pytest.raises(InvalidArgumentError, match="rotation turns by more than 2\\*\\*52 radians"):
            turn.evaluate(np.array([t]))
        far, near = (moves.evaluate(np.array([time]))[0] for time in (t, np.sign(t) * 1e12))
        np.testing.assert_allclose(far / t, near / (np.sign(t) * 1e12), rtol=1e-6)  # still the line
    # Far but resolvable times keep working, on both paths alike.
    t = np.array([1e12, -1e12, 0.5])
    pose = sampler.sample(t, mode="random")
    np.testing.assert_allclose(pose.get("a", "translation"), moves.evaluate(t), rtol=1e-15)
    np.testing.assert_allclose(pose.get("a", "rotation"), turn.evaluate(t), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(pose.get("a", "rotation"), axis=-1), 1.0, atol=1e-12)


@pytest.mark.parametrize("mode", ["cycle", "cycle_offset", "bounce"])
def test_times_more_cycles_out_than_float64_counts_are_refused_everywhere(mode: str) -> None:
    # t - t_first overflowing (or too many cycles to count) made the sampler's local times NaN
    # silently and the channels fail inside the quaternion maths with a confusing message.
    from player import Track
    from player.maths import quaternion as quat

    moves = Channel([-1e308, 0.0], [[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]], post=mode)
    turn = RotationChannel([-1e308, 0.0], quat.normalize([[0, 0, 0, 1.0], [0, 0, 1, 1.0]]), post=mode)
    alone = RotationChannel([-1e308, 1.0], quat.normalize([[0, 0, 0, 1.0], [0, 0, 1, 1.0]]), post=mode)
    shared = Clip("shared", [Track("a", "translation", moves), Track("a", "rotation", turn)])
    apart = Clip("alone", [Track("a", "translation", moves), Track("b", "rotation", alone)])
    for clip in (shared, apart):
        for sampling in ("random", "sequential"):
            with pytest.raises(InvalidArgumentError, match="2\\*\\*53 or more cycles") as caught:
                Sampler(clip, 2).sample([0.0, 1.7e308], sampling)
            assert caught.value.field == "times"
    for call in (moves.evaluate, moves.evaluate_derivative, turn.evaluate):
        with pytest.raises(InvalidArgumentError, match="2\\*\\*53 or more cycles"):
            call(1.7e308)
    short = Channel([0.0, 0.5], [[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]], post=mode)
    assert np.isfinite(short.evaluate(0.5 * 2.0**52)).all()  # 2**52 cycles: still counted
    with pytest.raises(InvalidArgumentError, match="2\\*\\*53 or more cycles"):
        short.evaluate(0.5 * 2.0**53)


def test_far_times_with_modes_that_hold_give_the_end_values_without_warnings() -> None:
    # map_time divided a huge time by the period in every mode and numpy warned (an error
    # under -W error), even where the mode just holds the end value.
    held = Channel([0.0, 0.5], [[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]], post="constant")
    np.testing.assert_array_equal(held.evaluate(1e308), [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(held.evaluate_derivative(1e308), [0.0, 0.0, 0.0])
    turn = RotationChannel([0.0, 0.5], [[0, 0, 0, 1.0], [0, 0, 1.0, 0]], post="constant")
    np.testing.assert_array_equal(turn.evaluate(1e308), [0.0, 0.0, 1.0, 0.0])


def test_the_turn_limit_is_on_the_rotation_angle_not_a_component() -> None:
    axis = np.ones(3) / np.sqrt(3.0)  # 1 radian a second about a diagonal axis
    keys = [[0.0, 0.0, 0.0, 1.0], [*(axis * np.sin(0.5)), np.cos(0.5)]]
    turn = RotationChannel([0.0, 1.0], keys, post="linear")
    assert np.isfinite(turn.evaluate(1.0 + 0.9 * 2.0**52)).all()
    with pytest.raises(InvalidArgumentError, match="more than 2\\*\\*52 radians"):
        turn.evaluate(1.0 + 1.1 * 2.0**52)  # its largest component has turned only 0.64 of that


def test_errors_survive_pickling_and_copying_with_their_details() -> None:
    # Errors cross process boundaries (multiprocessing, pytest-xdist): OutputExistsError used to
    # double its advice and FormatError could not be rebuilt at all.
    import copy
    import pickle

    from player.errors import FormatError, GltfFormatError, OutputExistsError, TimeRangeError

    errors = [
        InvalidArgumentError("bad", field="times", key=3),
        OutputExistsError("out.png exists"),
        TimeRangeError("times too far", 1e9),
        TimeRangeError("times too far", 1e9, "a.clip.json on robot.glb"),
        FormatError("a.json", "channels[0]", "bad"),
        GltfFormatError("a.gltf", "nodes[2]", "cycle"),
    ]
    for error in errors:
        for again in (pickle.loads(pickle.dumps(error)), copy.copy(error)):
            assert type(again) is type(error) and str(again) == str(error)
            assert vars(again) == vars(error)


@pytest.mark.parametrize("name", ["Box/glTF-Binary/Box.glb", "Fox/glTF-Binary/Fox.glb"])
def test_crowd_members_do_not_overlap_at_rest(name: str) -> None:
    """The grid spacing covers what a model draws, not only where its nodes are: Box's nodes
    coincide (spacing was 0.0009 for a 1-unit box) and Fox's bones span less than its body."""
    from player.rendering.scene_stage import crowd_spacing

    model = load_model(SAMPLES / "gltf" / name)
    alone = Stage()
    alone.add_character(model, [], positions=np.zeros((1, 3)))
    low, high = alone.bounds(np.zeros(1))
    footprint = max(high[0] - low[0], high[2] - low[2])
    spacing = crowd_spacing(model)
    assert spacing >= footprint, (spacing, footprint)
    positions = crowd_stage(SAMPLES / "gltf" / name, [], 4).characters[0].positions
    corner = positions[1] - positions[0]  # the first row's two spots (its clip's root motion aside)
    assert abs(corner[0]) == pytest.approx(spacing, rel=1e-3)


def test_a_crowd_member_keeps_its_draws_whatever_the_count() -> None:
    """One random stream served clips, offsets, speeds and tints in turn, so adding one
    instance shifted every instance's offset, speed and tint (instance 0's tint went from
    (0.82, 0.27, 0.86) to (0.28, 0.75, 0.35) between 4 and 5). Offsets and tints are drawn per
    character, clips and speeds per lane (column): each keeps its draws whatever the count."""

    def draws(count: int) -> tuple[np.ndarray, ...]:
        character = crowd_stage(None, [], count, seed=7).characters[0]
        clip = np.empty(count, dtype=object)
        for group in character.groups:
            clip[group.members] = group.clip.name
        columns = int(np.ceil(np.sqrt(count)))
        lanes = [np.flatnonzero(np.arange(count) % columns == lane) for lane in range(columns)]
        assert all(len(set(clip[lane])) == 1 and len(set(character.speeds[lane])) == 1 for lane in lanes)
        first = [lane[0] for lane in lanes]
        return character.time_offsets, character.tints, clip[first], character.speeds[first]

    small, large = draws(4), draws(16)
    for few, many in zip(small, large, strict=True):
        assert np.array_equal(few, many[: len(few)])
    assert len(set(large[2])) == 2  # both robot clips are drawn


def test_crowd_walkers_start_on_their_spots_and_keep_their_distance() -> None:
    """Random offsets (up to 3 s of a 1.1 units/s walk) and speeds per character put walkers up
    to 3.3 units ahead of their spots and into each other: of 100 robots the closest two were
    1.6 mm apart. Now each starts on its grid spot and a lane walks at one speed."""
    count = 100
    stage = crowd_stage(None, [], count, seed=0)
    character = stage.characters[0]
    spacing = abs(float(np.diff(np.unique(np.round(character.positions[:, 0], 6)))[0]))
    closest = np.inf
    for t in np.linspace(0.0, 8.0, 41):
        world = character.pose(t, stage.loop)[0]
        ground = world[:, :, [0, 2], 3].mean(axis=1)  # each robot's nodes, averaged
        gaps = np.linalg.norm(ground[:, None] - ground[None], axis=-1)
        np.fill_diagonal(gaps, np.inf)
        closest = min(closest, float(gaps.min()))
    assert closest > 0.9 * spacing, (closest, spacing)


def test_import_player_is_light_and_every_name_still_resolves() -> None:
    """``import player`` loads no numpy (the command's Ctrl-C handling starts before the heavy
    imports); the public names and ``player.animation.fitting``-style paths resolve on use."""
    probe = (
        "import sys, player\n"
        "assert 'numpy' not in sys.modules, 'numpy imported'\n"
        "assert player.Sampler.__name__ == 'Sampler' and player.PlayerError.__name__ == 'PlayerError'\n"
        "assert player.animation.fitting.fit_clip and player.loaders.gltf.load_gltf\n"
        "assert 'Sampler' in dir(player)\n"
        "for name in ('nothing', 'animation.nothing'):\n"
        "    try:\n"
        "        eval('player.' + name)\n"
        "    except AttributeError:\n"
        "        continue\n"
        "    raise SystemExit(name + ' resolved')\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, check=False
    )
    assert result.returncode == 0, result.stderr


def _walk() -> Clip:
    return Clip("walk", [Track("a", "translation", Channel([0.0, 1.0], [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]))])


def test_update_refuses_a_dt_that_is_not_one_number_or_overflows_and_keeps_the_state() -> None:
    """update(1e308) twice left time inf and every later update failing; update([0.1]) raised
    a bare TypeError from float()."""
    sampler = Sampler(_walk(), 2)
    sampler.update(1e308)
    before = sampler.state.time.copy()
    with pytest.raises(InvalidArgumentError, match="past float64") as caught:
        sampler.update(1e308)
    assert caught.value.field == "dt"
    np.testing.assert_array_equal(sampler.state.time, before)
    for dt in ([0.1], np.array([0.1, 0.2])):
        with pytest.raises(InvalidArgumentError, match="dt must be one number") as caught:
            sampler.update(dt)
    sampler.seek(0.0)
    assert sampler.update(0.5).get("a", "translation")[0, 0] == pytest.approx(0.5)


@pytest.mark.parametrize("index", [True, 1.5, "1", None, np.float64(1.0)])
def test_key_indices_must_be_whole_numbers(index: object) -> None:
    """remove_key(True) removed key 1; 1.5 and '1' raised numpy's IndexError and TypeError."""
    channel = Channel([0.0, 1.0, 2.0], [0.0, 1.0, 0.0])
    for edit in (channel.remove_key, lambda i: channel.set_value(i, 5.0), lambda i: channel.move_key(i, 0.5)):
        with pytest.raises(InvalidArgumentError, match="a key index is a whole number") as caught:
            edit(index)
        assert caught.value.field == "index"
    assert channel.key_count == 3
    channel.remove_key(np.int64(1))  # numpy integers are whole numbers
    assert channel.key_count == 2


def test_errors_name_their_field() -> None:
    channel = Channel([0.0, 1.0], [0.0, 1.0])
    cases = [
        (lambda: Sampler(_walk(), 1).sample(0.0, mode="fast"), "mode"),
        (lambda: setattr(channel, "pre", "sideways"), "pre"),
        (lambda: setattr(channel, "post", "sideways"), "post"),
        (lambda: channel.set_rules(0, rule_out="bogus"), "out"),
        (lambda: channel.set_rules(0, rule_in="step"), "in"),
        (lambda: channel.remove_key(5), "index"),
        (lambda: Channel([0.0], [1.0]).remove_key(0), "index"),
        (lambda: _walk().track("b", "translation"), "path"),
        (lambda: Sampler(_walk(), 1).sample(0.0).get("b", "translation"), "path"),
        (lambda: RotationChannel([0.0, 1.0], [[0, 0, 0, 1]] * 2, interpolation="spline"), "interpolation"),
    ]
    for call, field in cases:
        with pytest.raises(InvalidArgumentError) as caught:
            call()
        assert caught.value.field == field, (field, caught.value)


def test_pose_binding_takes_a_clip_and_refuses_other_things() -> None:
    skeleton = Skeleton(["a"], [-1])
    clip = _walk()
    binding = PoseBinding(skeleton, clip)  # compiled for it, as Sampler does
    assert binding.compiled is clip.compile()
    for bad, field in ((None, "compiled"), ("walk", "compiled")):
        with pytest.raises(InvalidArgumentError) as caught:
            PoseBinding(skeleton, bad)
        assert caught.value.field == field
    with pytest.raises(InvalidArgumentError) as caught:
        PoseBinding("skeleton", clip)
    assert caught.value.field == "skeleton"


def test_out_must_be_a_writable_array() -> None:
    """A read-only out ended in a numba TypingError; a list in an AttributeError."""
    skeleton = Skeleton(["a"], [-1])
    clip = _walk()
    binding, pose = PoseBinding(skeleton, clip), Sampler(clip, 2).sample(0.5)
    frozen = np.empty((2, 1, 4, 4))
    frozen.setflags(write=False)
    for out in (frozen, [[0.0]]):
        with pytest.raises(InvalidArgumentError, match="out must be a writable") as caught:
            binding.world_matrices(pose, out=out)
        assert caught.value.field == "out"


def test_clip_name_and_tracks_cannot_be_swapped_under_the_cache() -> None:
    """Reassigning tracks kept sampling the old, cached channels (same revision numbers)."""
    clip = _walk()
    for name, value in (("tracks", ()), ("name", "run"), ("given_start", 0.0)):
        with pytest.raises(AttributeError):
            setattr(clip, name, value)
    assert clip.name == "walk" and len(clip.tracks) == 1


def test_compiled_clips_are_read_only_through_and_through() -> None:
    clip = Clip(
        "c",
        [Track("a", "w", Channel([0.0, 1.0], [0.0, 1.0])), Track("b", "w", Channel([0.0, 2.0], [1.0, 0.0]))],
    )
    for _, group, _ in clip.compile().solo_groups:
        for name in ("columns", "widths", "value_start"):
            assert not getattr(group, name).flags.writeable, name


def test_stage_inputs_are_checked_by_field_and_time_errors_name_the_stage_time() -> None:
    """batches('1') raised numpy's UFuncTypeError, batches(nan) blamed an overflow, a Clip for
    the clip list a TypeError; a far time was reported as the clip time (4e17 for 1e17 at
    speed 4)."""
    model = load_model(SAMPLES / "gltf" / "BoxAnimated" / "glTF-Binary" / "BoxAnimated.glb")
    clip = next(iter(model.clips.values()))
    stage = Stage()
    with pytest.raises(InvalidArgumentError, match="clips must be a list of Clip") as caught:
        stage.add_character(model, clip, positions=np.zeros((1, 3)))
    assert caught.value.field == "clips"
    rotating = Clip(
        "spin",
        [
            Track(
                "node0", "rotation", RotationChannel([0.0, 1.0], [[0, 0, 0, 1], [0, 0, 1, 0]], post="linear")
            )
        ],
    )
    stage.add_character(
        load_model(SAMPLES / "gltf" / "Box" / "glTF-Binary" / "Box.glb"),
        [rotating],
        positions=np.zeros((1, 3)),
        speeds=[4.0],
    )
    stage.loop = "clip"
    for t, reason in (("1", "not text"), (np.nan, "finite"), ([0.0, 1.0], "one number")):
        with pytest.raises(InvalidArgumentError, match=reason) as caught:
            stage.batches(t)
        assert caught.value.field == "time"
    with pytest.raises(TimeRangeError) as caught:
        stage.batches(1e17)
    assert caught.value.time == 1e17


def test_a_rotation_key_too_close_is_refused_on_the_edit() -> None:
    """insert_key(6e-309, ...) was accepted, then evaluate() and compile() failed on it."""
    channel = RotationChannel([0.0, 1.0], [[0, 0, 0, 1], [0, 0, 1, 0]])
    before = channel.evaluate(np.linspace(0.0, 1.0, 5))
    with pytest.raises(InvalidArgumentError, match="6e-309 apart") as caught:
        channel.insert_key(6e-309, [1, 0, 0, 0])
    assert (caught.value.field, caught.value.key, channel.key_count) == ("time", 1, 2)
    np.testing.assert_array_equal(channel.evaluate(np.linspace(0.0, 1.0, 5)), before)


def test_crowd_stage_checks_its_arguments_by_field() -> None:
    """count 0 divided by zero, -1 and 1.5 and a bad seed raised numpy's errors, a string of
    clip paths was read a character at a time; batches(characters=[1]) an AttributeError."""
    for field, arguments in (
        ("count", {"count": 0}),
        ("count", {"count": -1}),
        ("count", {"count": 1.5}),
        ("count", {"count": True}),
        ("seed", {"count": 2, "seed": -1}),
        ("seed", {"count": 2, "seed": 1.5}),
        ("spacing", {"count": 2, "spacing": "x"}),
        ("spacing", {"count": 2, "spacing": 0.0}),
        ("clips_in_turn", {"count": 2, "clips_in_turn": "no"}),
    ):
        raises(field, lambda a=arguments: crowd_stage(None, [], **a))
    raises("clip_paths", lambda: crowd_stage(None, "walk.clip.json", 2))
    raises("characters", lambda: Stage().batches(0.0, characters=[1]))
    assert len(crowd_stage(None, (), np.int64(2), seed=np.int64(3)).characters[0].positions) == 2
