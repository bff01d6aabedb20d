"""The player.clip JSON format: the issue's example, round trips, and located errors."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import player
from player import ClipFormatError, FileReadError, InvalidArgumentError

from factories import random_clip

EXAMPLE = {
    "format": "player.clip",
    "version": 1,
    "name": "wave",
    "channels": [
        {
            "target": "root",
            "path": "translation",
            "pre": "linear",
            "post": "cycle_offset",
            "keys": [
                {"time": 0, "value": [0, 0, 0]},
                {"time": 0.5, "value": [0, 1, 0], "in": "fixed", "tangent_in": [0, 2, 0], "out": "clamped"},
                {"time": 1, "value": [1, 0, 0], "out": "step"},
            ],
        },
        {
            "target": "arm",
            "path": "rotation",
            "interpolation": "slerp",
            "post": "bounce",
            "keys": [{"time": 0, "value": [0, 0, 0, 1]}, {"time": 1, "value": [0, 0, 0.7071068, 0.7071068]}],
        },
    ],
}


def _write(tmp_path: Path, document: object, name: str = "clip.json") -> Path:
    path = tmp_path / name
    path.write_text(document if isinstance(document, str) else json.dumps(document))
    return path


def test_issue_example_loads_with_its_rules_and_modes(tmp_path: Path) -> None:
    clip = player.load_clip(_write(tmp_path, EXAMPLE))
    assert clip.name == "wave"
    root = clip.track("root", "translation").channel
    assert (root.pre, root.post) == ("linear", "cycle_offset")
    assert root.rule_in == ("smooth", "fixed", "smooth")
    assert root.rule_out == ("smooth", "clamped", "step")
    np.testing.assert_array_equal(root.tangent_in[1], [0, 2, 0])
    np.testing.assert_array_equal(root.evaluate(0.5), [0, 1, 0])
    np.testing.assert_allclose(root.evaluate(1.5), [1, 1, 0], atol=1e-15)  # shifted by v_last - v_first
    arm = clip.track("arm", "rotation").channel
    assert (arm.interpolation, arm.post) == ("slerp", "bounce")
    np.testing.assert_allclose(arm.evaluate(1.5), arm.evaluate(0.5), atol=1e-15)


def test_round_trip_of_the_example_and_random_clips(tmp_path: Path) -> None:
    original = player.load_clip(_write(tmp_path, EXAMPLE))
    original.save(tmp_path / "saved.clip.json")
    assert player.load_clip(tmp_path / "saved.clip.json") == original
    for seed in range(5):
        clip = random_clip(np.random.default_rng(seed))
        clip.save(tmp_path / f"r{seed}.clip.json")
        again = player.load_clip(tmp_path / f"r{seed}.clip.json")
        assert again == clip
        times = np.linspace(-2, 6, 41)
        for track, other in zip(clip.tracks, again.tracks, strict=True):
            np.testing.assert_array_equal(track.channel.evaluate(times), other.channel.evaluate(times))


def test_end_velocities_round_trip(tmp_path: Path) -> None:
    """A rotation channel's given end angular velocities are saved and loaded (a fitted clip's
    linear extrapolation turned at its own end spans' once saved)."""
    document = _doc(channels=[{**ROTATION_CHANNEL, "post": "linear", "velocity_post": [0.5, 0, -2]}])
    clip = player.load_clip(_write(tmp_path, document))
    channel = clip.track("arm", "rotation").channel
    np.testing.assert_array_equal(channel.velocity_post, [0.5, 0.0, -2.0])
    assert channel.velocity_pre is None
    clip.save(tmp_path / "again.clip.json")
    saved = json.loads((tmp_path / "again.clip.json").read_text())["channels"][0]
    assert saved["velocity_post"] == [0.5, 0.0, -2.0] and "velocity_pre" not in saved
    assert player.load_clip(tmp_path / "again.clip.json") == clip


def test_saving_replaces_a_file_unless_told_to_keep_it(tmp_path: Path) -> None:
    """``save_clip`` and ``clip.save`` replace a file by default (as writing one in Python does);
    with ``overwrite=False`` they keep it (``OutputExistsError``), as the README's errors say."""
    from player.errors import OutputExistsError

    first, second = random_clip(np.random.default_rng(1)), random_clip(np.random.default_rng(2))
    path = tmp_path / "a.clip.json"
    first.save(path)
    kept = path.read_bytes()
    for save in (
        lambda: second.save(path, overwrite=False),
        lambda: player.save_clip(second, path, overwrite=False),
    ):
        with pytest.raises(OutputExistsError):
            save()
        assert path.read_bytes() == kept
    second.save(path)
    assert player.load_clip(path) == second


@pytest.mark.parametrize("overwrite", ["False", "no", 0, 1, None, np.array(False)])
def test_saving_refuses_an_overwrite_that_is_not_a_bool(tmp_path: Path, overwrite: object) -> None:
    """``overwrite`` is True or False: the string "False" is truthy and had replaced the file."""
    clip = random_clip(np.random.default_rng(3))
    path = tmp_path / "a.clip.json"
    path.write_bytes(b"precious")
    for save in (
        lambda: clip.save(path, overwrite=overwrite),
        lambda: player.save_clip(clip, path, overwrite=overwrite),
    ):
        with pytest.raises(InvalidArgumentError) as caught:
            save()
        assert caught.value.field == "overwrite"
        assert path.read_bytes() == b"precious"


def test_saving_is_atomic_and_leaves_no_temporary_files(tmp_path: Path) -> None:
    clip = random_clip(np.random.default_rng(9))
    clip.save(tmp_path / "a.clip.json")
    clip.save(tmp_path / "a.clip.json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.clip.json"]


def test_the_built_in_wave_clip_loads(wave_clip_path: Path) -> None:
    clip = player.load_clip(wave_clip_path)
    assert {t.path for t in clip.tracks} == {"translation", "rotation", "scale", "blink"}


def _channel(**changes: object) -> dict:
    channel = json.loads(json.dumps(EXAMPLE["channels"][0]))
    channel.update(changes)
    return channel


def _key(index: int, **changes: object) -> dict:
    channel = _channel()
    channel["keys"][index].update(changes)
    return channel


def _doc(**changes: object) -> dict:
    document = json.loads(json.dumps(EXAMPLE))
    document.update(changes)
    return document


ROT = "channels[0] (arm.rotation)"
TR = "channels[0] (root.translation)"
BAD_DOCUMENTS = [
    (_doc(extra=1), "extra", "unknown field"),
    ({k: v for k, v in EXAMPLE.items() if k != "format"}, "format", "missing"),
    (_doc(format="other"), "format", "player.clip"),
    (_doc(version=2), "version", "unsupported"),
    (_doc(version=True), "version", "expected the integer 1, got a boolean"),
    (_doc(version="1"), "version", "expected the integer 1, got a string"),
    (_doc(version=1.0), "version", "expected the integer 1, got 1.0"),
    (_doc(name=5), "name", "string"),
    (_doc(channels={}), "channels", "list"),
    (_doc(channels=[_channel(speed=2)]), f"{TR}.speed", "unknown field"),
    (_doc(channels=[{"path": "x", "keys": []}]), "channels[0].target", "missing"),
    (_doc(channels=[_channel(target="")]), "(.translation).target", "empty"),
    (_doc(channels=[_channel(interpolation="slerp")]), f"{TR}.interpolation", "only rotation"),
    (_doc(channels=[_channel(velocity_post=[0, 0, 1])]), f"{TR}.velocity_post", "only rotation"),
    (_doc(channels=[_channel(pre="loop")]), f"{TR}.pre", "unknown"),
    (_doc(channels=[_channel(keys=[])]), f"{TR}.keys", "non-empty"),
    (_doc(channels=[_key(1, weight=1)]), f"{TR} keys[1].weight", "unknown field"),
    (_doc(channels=[_key(1, time="0.5")]), f"{TR} keys[1].time", "number"),
    (_doc(channels=[_key(1, time=True)]), f"{TR} keys[1].time", "number"),
    (
        json.dumps(_doc(channels=[_key(1, time=12345.5)])).replace("12345.5", "1e400"),
        f"{TR} keys[1].time",
        "finite",
    ),
    (_doc(channels=[_key(2, value=[1, 0])]), f"{TR} keys[2].value", "3 numbers"),
    (_doc(channels=[_key(2, value=1.0)]), f"{TR} keys[2].value", "list of 3"),
    (_doc(channels=[_key(2, value=[1, "a", 0])]), f"{TR} keys[2].value[1]", "number"),
    (_doc(channels=[_key(1, time=0)]), f"{TR} keys[1].time", "repeats"),
    (_doc(channels=[_key(2, time=0.25)]), f"{TR} keys[2].time", "increasing"),
    (_doc(channels=[_key(0, out="bouncy")]), f"{TR} keys[0].out", "unknown"),
    (_doc(channels=[_key(0, **{"in": "step"})]), f"{TR} keys[0].in", "out side"),
    (_doc(channels=[_key(0, out="fixed")]), f"{TR} keys[0].tangent_out", "no tangent_out"),
    (_doc(channels=[_key(1, tangent_in=[0, 2])]), f"{TR} keys[1].tangent_in", "3 numbers"),
    (_doc(channels=[_key(0, out="linear", tangent_out=[0, 0, 0])]), f"{TR} keys[0].tangent_out", "fixed"),
    (_doc(channels=[_channel(), _channel()]), "channels[1] (root.translation)", "already animates"),
]
ROTATION_CHANNEL = EXAMPLE["channels"][1]
BAD_ROTATIONS = [
    ({"interpolation": "nlerp"}, f"{ROT}.interpolation", "unknown"),
    ({"velocity_pre": [0, 1]}, f"{ROT}.velocity_pre", "3 numbers"),
    (  # finite, but the normalization of the cubic overflows: it evaluated to [0, 0, 0, 0]
        {
            "interpolation": "cubic",
            "keys": [
                {
                    "time": 0,
                    "value": [0, 0, 0, 1],
                    "tangent_in": [0, 0, 0, 0],
                    "tangent_out": [0, 0, 1e200, 1e200],
                },
                {"time": 1, "value": [0, 0, 0, 1], "tangent_in": [0, 0, 0, 0], "tangent_out": [0, 0, 0, 0]},
            ],
        },
        f"{ROT} keys[0].tangent_out",
        "too large",
    ),
    ({"velocity_post": 2.0}, f"{ROT}.velocity_post", "list of 3"),
    ({"velocity_post": [0, "a", 1]}, f"{ROT}.velocity_post[1]", "number"),
    ({"keys": [{"time": 0, "value": [0, 0, 0, 2]}]}, f"{ROT} keys[0].value", "unit quaternion"),
    ({"keys": [{"time": 0, "value": [0, 0, 0, 0]}]}, f"{ROT} keys[0].value", "unit quaternion"),
    ({"keys": [{"time": 0, "value": [0, 0, 1]}]}, f"{ROT} keys[0].value", "4 numbers"),
    ({"keys": [{"time": 0, "value": [0, 0, 0, 1], "out": "step"}]}, f"{ROT} keys[0].out", "unknown field"),
    (
        {"keys": [{"time": 0, "value": [0, 0, 0, 1], "tangent_in": [0, 0, 0, 0]}]},
        f"{ROT} keys[0].tangent_in",
        "cubic",
    ),
    (  # a slerp channel: the tangent is the fault, not the keys without one
        {
            "keys": [
                {"time": 0, "value": [0, 0, 0, 1], "tangent_in": [0, 0, 0, 0]},
                {"time": 1, "value": [0, 0, 0, 1]},
            ]
        },
        f"{ROT} keys[0].tangent_in",
        "only used by cubic interpolation",
    ),
    (
        {
            "interpolation": "cubic",
            "keys": [
                {"time": 0, "value": [0, 0, 0, 1], "tangent_in": [0, 0, 0, 0], "tangent_out": [0, 0, 0, 0]},
                {"time": 1, "value": [0, 0, 0, 1]},
            ],
        },
        f"{ROT} keys[1].tangent_in",
        "cubic",
    ),
    (  # no key gives one: key 0 is named, as when only some do (not the channel, in API words)
        {
            "interpolation": "cubic",
            "keys": [{"time": 0, "value": [0, 0, 0, 1]}, {"time": 1, "value": [0, 0, 0, 1]}],
        },
        f"{ROT} keys[0].tangent_in",
        "every key of a cubic channel needs tangent_in",
    ),
    (
        {
            "interpolation": "cubic",
            "keys": [
                {"time": 0, "value": [0, 0, 0, 1], "tangent_in": [0, 0, 0, 0]},
                {"time": 1, "value": [0, 0, 0, 1], "tangent_in": [0, 0, 0, 0]},
            ],
        },
        f"{ROT} keys[0].tangent_out",
        "every key of a cubic channel needs tangent_out",
    ),
]


@pytest.mark.parametrize(
    ("document", "location", "reason"),
    BAD_DOCUMENTS
    + [
        (_doc(channels=[{**ROTATION_CHANNEL, **change}]), location, reason)
        for change, location, reason in BAD_ROTATIONS
    ],
)
def test_bad_documents_name_the_file_and_the_field(
    tmp_path: Path, document: dict | str, location: str, reason: str
) -> None:
    path = _write(tmp_path, document)
    with pytest.raises(ClipFormatError) as caught:
        player.load_clip(path)
    message = str(caught.value)
    assert message.startswith(str(path) + ": ")
    assert location in caught.value.location, message
    assert reason in message, message
    assert "\n" not in message


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ('{"format": "player.clip", "version": 1, "channels": [', "invalid JSON"),
        ('{"format": "player.clip", "version": 1, "channels": [], "channels": []}', "appears twice"),
        (
            '{"format": "player.clip", "version": 1, "channels": [{"target": "a", "path": "x", '
            '"keys": [{"time": NaN, "value": 1}]}]}',
            "NaN",
        ),
        (
            '{"format": "player.clip", "version": 1, "channels": [{"target": "a", "path": "x", '
            '"keys": [{"time": 0, "value": -Infinity}]}]}',
            "Infinity",
        ),
        ("[" * 100000 + "]" * 100000, "line 1 column 100000: invalid JSON: nested too deeply"),
        ("[1, 2]", "expected an object"),
        ("", "invalid JSON"),
    ],
)
def test_malformed_json(tmp_path: Path, text: str, reason: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(ClipFormatError, match=reason) as caught:
        player.load_clip(path)
    assert str(path) in str(caught.value)


def _json_with(document: dict, old: str, new: str) -> str:
    """``document`` as JSON text with ``old`` (once) replaced by ``new``: literals and repeated
    fields that ``json.dumps`` does not write."""
    text = json.dumps(document)
    assert text.count(old) == 1, old
    return text.replace(old, new)


_AT = '"@"'  # a placeholder value, replaced by a NaN or Infinity literal
_ROTATION = {**ROTATION_CHANNEL, "post": "linear", "velocity_post": [0, 0, 1]}


@pytest.mark.parametrize(
    ("text", "location", "reason"),
    [
        (_json_with(_doc(channels=[_key(1, time="@")]), _AT, "NaN"), f"{TR} keys[1].time", "NaN"),
        (
            _json_with(_doc(channels=[_key(2, value=[1, 0, "@"])]), _AT, "-Infinity"),
            f"{TR} keys[2].value[2]",
            "-Infinity",
        ),
        (
            _json_with(_doc(channels=[_key(1, tangent_in=["@", 2, 0])]), _AT, "Infinity"),
            f"{TR} keys[1].tangent_in[0]",
            "Infinity",
        ),
        (
            _json_with(_doc(channels=[{**_ROTATION, "velocity_post": [0, "@", 1]}]), _AT, "NaN"),
            f"{ROT}.velocity_post[1]",
            "NaN",
        ),
        (_json_with(_doc(start="@"), _AT, "Infinity"), "start", "Infinity"),
        (_json_with(_doc(version="@"), _AT, "NaN"), "version", "NaN"),
        (_json_with(_doc(name="@"), _AT, "NaN"), "name", "NaN"),
        (
            _json_with(
                _doc(channels=[{"target": "m", "path": "blink", "keys": [{"time": 0, "value": "@"}]}]),
                _AT,
                "NaN",
            ),
            "channels[0] (m.blink) keys[0].value",
            "NaN",
        ),
    ],
    ids=[
        "key_time",
        "value_item",
        "tangent_item",
        "velocity_item",
        "start",
        "version",
        "name",
        "scalar_value",
    ],
)
def test_nan_and_infinity_literals_are_refused_at_their_field(
    tmp_path: Path, text: str, location: str, reason: str
) -> None:
    """A NaN/Infinity literal names the channel, key and field it stands in, as the README
    says (the JSON parser's hook had raised with no location: "invalid JSON: NaN ...")."""
    path = _write(tmp_path, text)
    with pytest.raises(ClipFormatError) as caught:
        player.load_clip(path)
    assert caught.value.location == location, str(caught.value)
    assert caught.value.reason == f"{reason} is not a valid JSON number"
    assert str(caught.value) == f"{path}: {location}: {reason} is not a valid JSON number"


@pytest.mark.parametrize(
    ("digits", "location", "shown"),
    [
        (401, f"{TR} keys[1].value[1]", "1000000000...0000 (401 digits)"),  # a float's overflow
        (5001, f"{TR} keys[1].value[1]", "1000000000...0000 (5001 digits)"),  # past int()'s 4300
        (5001, "version", "1000000000...0000 (5001 digits)"),
    ],
)
def test_integers_too_long_for_a_float_are_refused_at_their_field(
    tmp_path: Path, digits: int, location: str, shown: str
) -> None:
    """An integer of more than the 4300 digits Python converts failed the whole file with no
    place ("invalid JSON: an integer has more digits ..."); a 400-digit one was printed whole."""
    field = location.rpartition(" ")[2] if " " in location else location
    document = _doc(version="@") if field == "version" else _doc(channels=[_key(1, value=[0, "@", 0])])
    path = _write(tmp_path, _json_with(document, _AT, "1" + "0" * (digits - 1)))
    with pytest.raises(ClipFormatError) as caught:
        player.load_clip(path)
    assert str(caught.value) == f"{path}: {location}: number {shown} is not finite"


@pytest.mark.parametrize(
    ("old", "new", "location", "field"),
    [
        ('"time": 0.5', '"time": 0.5, "time": 0.75', f"{TR} keys[1].time", "time"),
        ('"out": "step"', '"out": "step", "out": "step"', f"{TR} keys[2].out", "out"),
        ('"pre": "linear"', '"pre": "linear", "pre": "cycle"', f"{TR}.pre", "pre"),
        ('"version": 1', '"version": 1, "version": 1', "version", "version"),
        ('"name": "wave"', '"name": "wave", "name": "wave"', "name", "name"),
    ],
    ids=["key_time", "key_out", "channel_pre", "top_version", "top_name"],
)
def test_a_field_given_twice_is_refused_at_its_object(
    tmp_path: Path, old: str, new: str, location: str, field: str
) -> None:
    """A repeated field names where it is, top level, channel or key (the parser's hook had
    raised with no location)."""
    path = _write(tmp_path, _json_with(EXAMPLE, old, new))
    with pytest.raises(ClipFormatError) as caught:
        player.load_clip(path)
    assert caught.value.location == location, str(caught.value)
    assert caught.value.reason == f"field {field!r} appears twice in one object"


@pytest.mark.parametrize(
    ("text", "location", "reason"),
    [
        (
            _json_with(EXAMPLE, '"value": [0, 1, 0]', '"value": {"a": 1, "a": 2}'),
            f"{TR} keys[1].value",
            "got an object",
        ),
        (
            _json_with(_doc(channels=[_channel()]), '"keys": [', '"keys": [NaN, '),
            f"{TR} keys[0]",
            "NaN is not a valid JSON number",
        ),
        (_json_with(EXAMPLE, '"channels": [', '"channels": [Infinity, '), "channels[0]", "Infinity is not"),
        (_json_with(_doc(speed=["@"]), _AT, "NaN"), "speed", "unknown field"),
    ],
    ids=["object_as_value", "key_as_nan", "channel_as_infinity", "in_unknown_field"],
)
def test_literals_and_repeats_where_no_number_or_field_belongs_are_refused(
    tmp_path: Path, text: str, location: str, reason: str
) -> None:
    """A NaN or a repeated field that no number or field check meets still fails the load."""
    path = _write(tmp_path, text)
    with pytest.raises(ClipFormatError) as caught:
        player.load_clip(path)
    assert caught.value.location == location, str(caught.value)
    assert reason in caught.value.reason


def test_invalid_utf8_missing_file_and_directory(tmp_path: Path) -> None:
    path = tmp_path / "bad.json"
    path.write_bytes(b'{"name": "\xff\xfe"}')
    with pytest.raises(ClipFormatError, match="UTF-8"):
        player.load_clip(path)
    with pytest.raises(FileReadError, match="no such file"):
        player.load_clip(tmp_path / "missing.json")
    with pytest.raises(FileReadError, match="directory"):
        player.load_clip(tmp_path)


def test_scalar_and_vector_free_channels(tmp_path: Path) -> None:
    document = _doc(
        channels=[
            {
                "target": "m",
                "path": "weights",
                "keys": [{"time": 0, "value": [0, 1]}, {"time": 1, "value": [1, 0]}],
            },
            {
                "target": "m",
                "path": "blink",
                "keys": [{"time": 0, "value": 0, "out": "step"}, {"time": 1, "value": 1}],
            },
            {"target": "m", "path": "mixed", "keys": [{"time": 0, "value": 0}, {"time": 1, "value": [1]}]},
        ]
    )
    with pytest.raises(ClipFormatError, match=r"channels\[2\] \(m.mixed\) keys\[1\].value"):
        player.load_clip(_write(tmp_path, document))
    document["channels"].pop()
    clip = player.load_clip(_write(tmp_path, document))
    assert clip.track("m", "blink").channel.is_scalar
    assert clip.track("m", "weights").channel.dimension == 2


def test_a_start_before_the_keys_round_trips(tmp_path: Path) -> None:
    document = {**EXAMPLE, "start": -0.5}
    clip = player.load_clip(_write(tmp_path, document))
    assert (clip.given_start, clip.start, clip.end) == (-0.5, -0.5, 1.0)
    clip.save(tmp_path / "saved.clip.json")
    assert json.loads((tmp_path / "saved.clip.json").read_text())["start"] == -0.5
    again = player.load_clip(tmp_path / "saved.clip.json")
    assert again == clip and again.start == -0.5
    assert again != player.load_clip(_write(tmp_path, EXAMPLE, "plain.json"))  # the start counts


@pytest.mark.parametrize(("start", "reason"), [("0", "expected a number"), (True, "expected a number")])
def test_a_bad_start_is_refused(tmp_path: Path, start: object, reason: str) -> None:
    with pytest.raises(ClipFormatError, match=rf": start: {reason}"):
        player.load_clip(_write(tmp_path, {**EXAMPLE, "start": start}))


def test_a_start_so_early_the_duration_overflows(tmp_path: Path) -> None:
    with pytest.raises(ClipFormatError, match=r": start: the clip spans .* the duration overflows"):
        player.load_clip(
            _write(
                tmp_path,
                {
                    **EXAMPLE,
                    "start": -1.7e308,
                    "channels": [{"target": "a", "path": "x", "keys": [{"time": 1.7e308, "value": 1}]}],
                },
            )
        )


def test_rotation_keys_whose_spans_overflow_are_refused(tmp_path: Path) -> None:
    keys = [{"time": t, "value": [0, 0, 0, 1]} for t in (0, 1e-310, 1)]  # 1 / dt overflows
    document = {
        "format": "player.clip",
        "version": 1,
        "channels": [{"target": "a", "path": "rotation", "keys": keys}],
    }
    with pytest.raises(
        ClipFormatError, match=r"channels\[0\] \(a.rotation\) keys\[1\]\.time: key times 1e-310 apart"
    ):
        player.load_clip(_write(tmp_path, document))


@pytest.mark.parametrize(
    ("file", "name"),
    [
        ("walk.v2.clip.json", "walk.v2"),
        (".hidden.clip.json", ".hidden"),
        ("plain.json", "plain"),
        ("x.CLIP.JSON", "x"),
    ],
)
def test_a_clip_without_a_name_is_named_after_its_file(tmp_path: Path, file: str, name: str) -> None:
    """The name was cut at the first dot: walk.v2.clip.json was 'walk', .hidden.clip.json ''."""
    document = {"format": "player.clip", "version": 1, "channels": []}
    (tmp_path / file).write_text(json.dumps(document))
    assert player.load_clip(tmp_path / file).name == name


@pytest.mark.parametrize(
    ("keys", "where", "reason"),
    [
        ([{"time": 0, "value": 1}, {"time": 1, "value": [2]}], "keys[1].value", "expected a number"),
        ([{"time": 0, "value": 1, "tangent_in": [1, 2]}], "keys[0].tangent_in", "expected a number"),
        (
            [{"time": 0, "value": 1}, {"time": 1e-320, "value": 2}],
            "keys[1].time",
            "apart: 1/(t1 - t0) overflows",
        ),
        ([{"time": 0, "value": []}], "keys[0].value", "expected at least one number, got an empty list"),
    ],
)
def test_errors_give_the_real_reason_and_field(tmp_path: Path, keys: list, where: str, reason: str) -> None:
    """A list where the scalar channel's first key gave a number said "expected 0 numbers";
    keys 1e-320 apart were blamed on the values ("too large") with no key named."""
    document = {
        "format": "player.clip",
        "version": 1,
        "channels": [{"target": "a", "path": "w", "keys": keys}],
    }
    (tmp_path / "a.clip.json").write_text(json.dumps(document))
    with pytest.raises(
        ClipFormatError, match=rf"channels\[0\] \(a\.w\) {re.escape(where)}: .*{re.escape(reason)}"
    ):
        player.load_clip(tmp_path / "a.clip.json")
