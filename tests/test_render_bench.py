"""The rendering benchmark at its quick size: it runs, writes its JSON, and both ways draw the same image.

Timings are never asserted; only the structure of the result and the image agreement are.
"""

from __future__ import annotations

import json

import pytest
from conftest import bench_script

WAYS = ("instanced", "per_instance", "per_draw")


@pytest.fixture(scope="module")
def render_bench():
    """The ``bench/render_bench.py`` module."""
    with bench_script("render_bench") as module:
        yield module


def test_quick_run_writes_json_and_images_agree(render_bench, tmp_path, capsys):
    out = tmp_path / "render.json"
    assert render_bench.main(["--quick", "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "submit ratio" in printed and "machine:" in printed
    result = json.loads(out.read_text(encoding="utf-8"))
    assert result["quick"] is True and result["correct"] is True
    assert result["size"] == list(render_bench.SIZE) and result["gl_renderer"]
    rows = result["rows"]
    assert [r["instances"] for r in rows] == list(render_bench.QUICK_SIZES)
    for row in rows:
        meshes, count = row["meshes"], row["instances"]
        assert meshes > 0
        # one draw per mesh against one per mesh and instance, plus the ground each way
        assert row["instanced"]["draw_calls"] == meshes + 1
        assert row["per_instance"]["draw_calls"] == meshes * count + 1
        assert row["per_draw"]["draw_calls"] == meshes * count + 1
        for way in WAYS:
            assert row[way]["gl_error"] == "GL_NO_ERROR"
            assert row[way]["submit_ms"] > 0 and row[way]["frame_ms"] >= row[way]["submit_ms"]
        assert set(row["ratio"]) == set(row["ratio_per_draw"]) == {"submit", "frame"}
        assert row["image_per_draw"]["agree"] and row["image_per_draw"]["pixels_over_tolerance"] == 0
        image = row["image"]
        assert image["agree"] and image["pixels_over_tolerance"] == 0
        assert image["crowd_pixels"] > 0.01 * image["pixels"]  # the crowd is in the picture
