"""bench/gpu_bench.py's exit status: 1 when the GPU's results disagree with the CPU's, never on timings."""

from __future__ import annotations

import importlib
import math
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench"


@pytest.fixture(scope="module")
def gpu_bench():
    sys.path.insert(0, str(BENCH))
    try:
        yield importlib.import_module("gpu_bench")
    finally:
        sys.path.remove(str(BENCH))


def sizes(*differences: tuple[float, float]) -> dict:
    return {
        "rows": [{"max_abs_difference": world, "max_rows_difference": rows} for world, rows in differences]
    }


def test_float32_rounding_agrees_and_more_does_not(gpu_bench) -> None:
    """The rows that were timed had been compared but never counted: a wrong GPU pass exited 0."""
    assert gpu_bench.agreement_status(sizes((3.8e-7, 3.6e-7), (4.2e-7, 4.8e-7))) == 0
    assert gpu_bench.agreement_status(sizes((3.8e-7, 3.6e-7), (4.2e-7, 0.25))) == 1  # the rows
    assert gpu_bench.agreement_status(sizes((0.25, 3.6e-7))) == 1  # the world matrices
    assert gpu_bench.agreement_status(sizes((math.nan, 0.0))) == 1
    assert gpu_bench.agreement_status(sizes()) == 0  # no GL: said in the table, nothing to compare
