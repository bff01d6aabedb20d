"""Shared fixtures: paths to the repository's assets and the shared third-party samples."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
ASSETS = REPO / "assets"
SAMPLES = REPO.parent / "shared" / "samples"


@pytest.fixture
def wave_clip_path() -> Path:
    """The built-in wave clip, which uses several rules and extrapolation modes."""
    return ASSETS / "clips" / "wave.clip.json"
