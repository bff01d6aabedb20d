"""The installed package works on its own: shaders and assets are found outside the checkout."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from PIL import Image

REPO = Path(__file__).resolve().parents[1]


def test_render_from_another_folder_uses_the_installed_data(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    probe = "import player, player.resources as r; print(player.__file__); print(r._folder('shaders'))"
    where = subprocess.run(
        [sys.executable, "-c", probe],
        cwd=tmp_path, capture_output=True, text=True, env=env, timeout=60, check=False,
    )  # fmt: skip
    assert where.returncode == 0, f"the project must be installed (pip install .): {where.stderr}"
    package, shaders = (Path(line) for line in where.stdout.split())
    if REPO not in package.parents:  # a real (non-editable) install: data copied into the package
        assert shaders == package.parent / "shaders"
    result = subprocess.run(
        [sys.executable, "-m", "player", "render", "--size", "64x40", "--out", "still.png", "--quiet"],
        cwd=tmp_path, capture_output=True, text=True, env=env, timeout=120, check=False,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    with Image.open(tmp_path / "still.png") as image:
        pixels = np.asarray(image.convert("RGB"))
    assert pixels.shape == (40, 64, 3) and len(np.unique(pixels.reshape(-1, 3), axis=0)) > 20
