"""The BVH reading benchmark at its quick size: it runs, writes its JSON, and its readers agree.

Timings are never asserted; only the structure of the result and the readers' agreement are.
"""

from __future__ import annotations

import json

import pytest
from conftest import bench_script


@pytest.fixture(scope="module")
def bvh_bench():
    """The ``bench/bvh_bench.py`` module."""
    with bench_script("bvh_bench") as module:
        yield module


def test_quick_run_writes_json_and_the_readers_agree(bvh_bench, tmp_path, capsys):
    out = tmp_path / "bvh.json"
    assert bvh_bench.main(["--quick", "--json", str(out)]) == 0
    assert "identical bit for bit" in capsys.readouterr().out
    result = json.loads(out.read_text(encoding="utf-8"))
    assert result["quick"] is True and result["identical"] is True
    assert result["rows"] == bvh_bench.QUICK_ROWS and result["columns"] == 72
    timed = ("bulk_s", "per_row_s", "parse_bvh_s", "load_bvh_s", "walk_load_bvh_s")
    assert all(result[key] > 0 for key in timed)
    assert result["after_parse_s"] == result["load_bvh_s"] - result["parse_bvh_s"]


def test_the_capture_repeats_the_walk_to_the_rows_asked_for(bvh_bench):
    from player.loaders.bvh import parse_bvh

    bvh = parse_bvh(bvh_bench.capture(2500))
    assert bvh.motion.shape == (2500, 72)
    assert (bvh.motion[1064:2128] == bvh.motion[:1064]).all()
