"""Shared fixtures: paths to the repository's assets and the shared third-party samples.

Also the hypothesis profiles: ``dev`` (the default) draws new examples every run, which is how
new failures are found; ``ci`` (``PLAYER_HYPOTHESIS_PROFILE=ci``, set by ``.ci/run``) draws the
same examples every run of the same test code, so a landing cannot fail on a fresh draw.
"""

from __future__ import annotations

import importlib
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import ModuleType

import pytest
from hypothesis import settings

settings.register_profile("dev", print_blob=True)
settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
settings.load_profile(os.environ.get("PLAYER_HYPOTHESIS_PROFILE", "dev"))

# The command lines the tests run in child processes print where they were if they crash
# (SIGSEGV and the like): a rare crash in CI then says where it happened.
os.environ.setdefault("PYTHONFAULTHANDLER", "1")

REPO = Path(__file__).resolve().parents[1]
ASSETS = REPO / "assets"
SAMPLES = REPO.parent / "shared" / "samples"
BENCH = REPO / "bench"


@contextmanager
def bench_script(name: str) -> Iterator[ModuleType]:
    """The module of ``bench/<name>.py``, imported with its folder on sys.path (for ``common``)."""
    sys.path.insert(0, str(BENCH))
    try:
        yield importlib.import_module(name)
    finally:
        sys.path.remove(str(BENCH))


@pytest.fixture
def wave_clip_path() -> Path:
    """The built-in wave clip, which uses several rules and extrapolation modes."""
    return ASSETS / "clips" / "wave.clip.json"
