"""The 60 fps crowd search: its doubling and bisecting on a model of frame times, and a real quick run.

Timings are never asserted: the search is tested on made-up verdicts, the real run only for the
structure of what it reports.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
from conftest import bench_script
from PIL import Image


@pytest.fixture(scope="module")
def crowd_fps():
    """The ``bench/crowd_fps.py`` module."""
    with bench_script("crowd_fps") as module:
        yield module


def _model(crowd_fps, largest_holding: int | None):
    """``measure(count)`` for a machine where crowds up to ``largest_holding`` hold, and the counts asked."""
    asked: list[int] = []

    def measure(count: int):
        asked.append(count)
        holds = largest_holding is not None and count <= largest_holding
        return crowd_fps.Trial(count, 40 * count, 1.0, 1.0, holds)

    return measure, asked


@pytest.mark.parametrize("largest", [1, 2, 3, 20, 37, 64, 1000])
def test_doubling_then_bisecting_finds_the_largest_crowd_that_holds(crowd_fps, largest: int) -> None:
    measure, asked = _model(crowd_fps, largest)
    search = crowd_fps.find_largest(measure, max_count=1 << 20, bisections=20, deadline=float("inf"))
    assert search.largest == largest and search.below == largest + 1
    assert not search.at_least and search.stopped_by is None and search.error is None
    doubling = [c for c in asked if c & (c - 1) == 0][: largest.bit_length() + 1]
    assert doubling == [1 << i for i in range(largest.bit_length() + 1)]  # 1, 2, 4, ... past it
    assert [t.count for t in search.trials] == asked
    assert len(asked) <= 2 * largest.bit_length() + 2  # bisecting, not stepping one by one


def test_few_bisections_give_a_crowd_that_held_below_the_answer(crowd_fps) -> None:
    measure, asked = _model(crowd_fps, 20)
    search = crowd_fps.find_largest(measure, max_count=1 << 20, bisections=1, deadline=float("inf"))
    assert asked == [1, 2, 4, 8, 16, 32, 24] and search.largest == 16 and search.below == 24
    assert crowd_fps.verdict(asdict(search) | {"path": "gpu"}) == "gpu: 16 robots hold 60 fps (24 do not)"


def test_the_search_stops_at_the_count_cap_or_the_deadline_and_says_at_least(crowd_fps) -> None:
    measure, asked = _model(crowd_fps, 10_000)
    capped = crowd_fps.find_largest(measure, max_count=10, bisections=4, deadline=float("inf"))
    assert asked == [1, 2, 4, 8, 10]
    assert capped.largest == 10 and capped.at_least and capped.stopped_by == "max count"
    ticks = iter(range(100))
    measure, asked = _model(crowd_fps, 10_000)
    timed = crowd_fps.find_largest(measure, 1 << 20, 4, deadline=2.5, clock=lambda: next(ticks))
    assert asked == [1, 2, 4, 8] and timed.largest == 8 and timed.at_least
    assert timed.stopped_by == "time limit"
    # Cut off while bisecting: the answer is a bracket, and says why it is not narrower.
    ticks = iter(range(100))
    measure, asked = _model(crowd_fps, 20)
    cut = crowd_fps.find_largest(measure, 1 << 20, 4, deadline=4.5, clock=lambda: next(ticks))
    assert asked == [1, 2, 4, 8, 16, 32] and (cut.largest, cut.below) == (16, 32)
    assert cut.stopped_by == "time limit" and not cut.at_least
    verdict = crowd_fps.verdict(asdict(cut) | {"path": "cpu"})
    assert verdict == "cpu: 16 robots hold 60 fps (32 do not) (stopped by the time limit)"


def test_a_failing_measurement_keeps_the_crowds_measured_before_it(crowd_fps) -> None:
    def measure(count: int):
        if count == 4:
            raise crowd_fps.PlayerError("4 robots on the gpu path left GL_OUT_OF_MEMORY")
        return crowd_fps.Trial(count, 40 * count, 1.0, 1.0, True)

    search = crowd_fps.find_largest(measure, 1 << 20, 4, deadline=float("inf"))
    assert [t.count for t in search.trials] == [1, 2] and search.largest == 2 and search.at_least
    assert search.stopped_by == "error" and "GL_OUT_OF_MEMORY" in search.error
    assert crowd_fps.verdict(asdict(search) | {"path": "gpu"}).startswith(
        "gpu: at least 2 robots hold 60 fps (stopped by the error: 4 robots: PlayerError: 4 robots"
    )

    def unavailable(count: int):
        raise crowd_fps.PlayerError("compute shaders need OpenGL 4.3")

    search = crowd_fps.find_largest(unavailable, 1 << 20, 4, deadline=float("inf"))
    assert search.trials == [] and search.largest is None
    assert crowd_fps.verdict(asdict(search) | {"path": "gpu"}).startswith("gpu: not measured (stopped by")


def test_a_machine_where_no_crowd_holds_says_so(crowd_fps) -> None:
    measure, asked = _model(crowd_fps, None)
    search = crowd_fps.find_largest(measure, max_count=1 << 20, bisections=4, deadline=float("inf"))
    assert asked == [1] and search.largest is None and not search.at_least
    assert crowd_fps.verdict(asdict(search) | {"path": "gpu"}) == "gpu: not even 1 robot holds 60 fps here"


def test_quick_run_renders_both_paths_and_writes_json(crowd_fps, tmp_path: Path, capsys) -> None:
    out = tmp_path / "fps.json"
    assert crowd_fps.main(["--quick", "--json", str(out)]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert any(line.startswith("GL: ") for line in printed)
    for path in crowd_fps.PATHS:  # a verdict per path (which one depends on the machine's speed)
        assert sum(line.startswith(f"{path}: ") and "60 fps" in line for line in printed) == 1, printed
    result = json.loads(out.read_text(encoding="utf-8"))
    assert result["quick"] is True and result["size"] == list(crowd_fps.QUICK_SIZE)
    assert [s["path"] for s in result["searches"]] == list(crowd_fps.PATHS)
    for search in result["searches"]:
        assert search["error"] is None, search["error"]
        counts = [t["count"] for t in search["trials"]]
        assert counts[0] == 1 and max(counts) <= crowd_fps.QUICK_MAX_COUNT
        for trial in search["trials"]:  # 40 meshes per robot, one instance row each
            assert trial["instances"] == 40 * trial["count"]
            assert trial["median_ms"] > 0.0
            assert trial["p95_ms"] <= result["budget_ms"] or not trial["holds"]
        held = [t["count"] for t in search["trials"] if t["holds"]]
        failed = [t["count"] for t in search["trials"] if not t["holds"]]
        assert search["largest"] == (max(held) if held else None)
        assert search["below"] == (min(failed) if failed else None)


def test_options_are_checked(crowd_fps, capsys) -> None:
    for bad in (["--size", "0x10"], ["--size", "wide"], ["--paths", "gpu,tpu"], ["--max-count", "-3"]):
        with pytest.raises(SystemExit) as exit_status:
            crowd_fps.main(bad)
        assert exit_status.value.code == 2
        assert "error" in capsys.readouterr().err


def test_the_plot_option_draws_a_picture_and_checks_its_name_first(crowd_fps, tmp_path: Path, capsys) -> None:
    picture = tmp_path / "fps.png"
    assert crowd_fps.main(["--quick", "--plot", str(picture)]) == 0
    with Image.open(picture) as image:
        assert image.format == "PNG" and image.width > 400 and image.height > 300
        pixels = np.asarray(image.convert("L"))
    assert pixels.std() > 10  # lines and labels on the white page, not an empty figure
    with pytest.raises(SystemExit) as exit_status:
        crowd_fps.main(["--quick", "--plot", str(tmp_path / "fps.jpg")])
    assert exit_status.value.code == 2 and ".png" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fps.png"]
