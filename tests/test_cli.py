"""The ``player`` command line: ``player sample`` output and one-line errors with status 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import player
from player.apps.cli import main


def _run(*arguments: str) -> subprocess.CompletedProcess[str]:
    """Run the real command line in a child process, as a user would."""
    return subprocess.run(
        [sys.executable, "-m", "player", *arguments], capture_output=True, text=True, timeout=60, check=False
    )


def test_sample_prints_every_channel_at_every_time(wave_clip_path: Path) -> None:
    result = _run("sample", str(wave_clip_path), "--at", "0", "0.25", "1.5")
    assert result.returncode == 0, result.stderr
    document = json.loads(result.stdout)
    clip = player.load_clip(wave_clip_path)
    assert document["clip"] == "wave"
    assert document["times"] == [0.0, 0.25, 1.5]
    assert [(c["target"], c["path"]) for c in document["channels"]] == [
        (t.target, t.path) for t in clip.tracks
    ]
    for entry, track in zip(document["channels"], clip.tracks, strict=True):
        expected = track.channel.evaluate(np.array(document["times"]))
        np.testing.assert_array_equal(np.array(entry["values"]), expected)
    blink = next(c for c in document["channels"] if c["path"] == "blink")
    assert all(isinstance(v, float) for v in blink["values"])  # scalar channel: plain numbers


def test_sequential_and_random_modes_print_the_same(
    wave_clip_path: Path, capsys: pytest.CaptureFixture
) -> None:
    times = [str(t) for t in np.linspace(-1, 5, 25)]
    outputs = []
    for mode in ("sequential", "random"):
        assert main(["sample", str(wave_clip_path), "--mode", mode, "--at", *times]) == 0
        outputs.append(capsys.readouterr().out)
    assert outputs[0] == outputs[1]


@pytest.mark.parametrize(
    ("arguments", "needle"),
    [
        (["sample", "{missing}", "--at", "0"], "no such file"),
        (["sample", "{bad}", "--at", "0"], "keys[1].time"),
        (["sample", "{wave}", "--at", "nan"], "finite"),
        (["sample", "{wave}", "--at", "x"], "invalid"),
        (["sample", "{wave}"], "--at"),
        (["dance"], "invalid choice"),
        ([], "required"),
    ],
)
def test_errors_are_one_line_on_stderr_with_status_2(
    tmp_path: Path, wave_clip_path: Path, arguments: list[str], needle: str
) -> None:
    bad = tmp_path / "bad.clip.json"
    bad.write_text(
        '{"format": "player.clip", "version": 1, "channels": [{"target": "a", "path": "x", '
        '"keys": [{"time": 1, "value": 0}, {"time": 0, "value": 1}]}]}'
    )
    paths = {"missing": str(tmp_path / "missing.json"), "bad": str(bad), "wave": str(wave_clip_path)}
    result = _run(*[a.format(**paths) for a in arguments])
    assert result.returncode == 2
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert needle in lines[0]
    assert "Traceback" not in result.stderr
