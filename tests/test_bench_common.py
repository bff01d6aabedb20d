"""bench/common.py imports this checkout's package, ahead of an installed copy, behind PYTHONPATH."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

#: A script that puts a stand-in for an installed copy where site-packages would be (after the
#: script's folder and PYTHONPATH), imports the benchmarks' common module, then says which
#: package ``import player`` found.
PROBE = """
import os, sys
given = os.environ.get("PYTHONPATH", "")
sys.path.insert(1 + (len(given.split(os.pathsep)) if given else 0), sys.argv[1])
sys.path[0] = sys.argv[2]  # as when a script in bench/ runs: its folder first
import common, player
print(player.__file__)
"""


def stand_in(folder: Path) -> Path:
    """A package named player that is not this checkout's."""
    (folder / "player").mkdir(parents=True)
    (folder / "player" / "__init__.py").write_text("")
    return folder


def probe(installed: Path, pythonpath: Path | str | None, folder: Path | None = None) -> Path:
    env = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    result = subprocess.run(
        [sys.executable, "-c", PROBE, str(installed), str(REPO / "bench")],
        capture_output=True,
        text=True,
        env=env,
        cwd=folder,
        check=True,
        timeout=60,
    )
    return Path(result.stdout.strip()).resolve()


def test_the_benchmarks_measure_this_checkout_not_an_installed_copy(tmp_path: Path) -> None:
    """An installed copy had been benchmarked wherever one was (fit_bench failed on an old one)."""
    installed = stand_in(tmp_path / "site")
    assert probe(installed, None) == (REPO / "player" / "__init__.py").resolve()


def test_pythonpath_still_chooses_an_older_checkout(tmp_path: Path) -> None:
    """``PYTHONPATH=older/checkout python bench/frame_profile.py`` gives the before figures."""
    installed, older = stand_in(tmp_path / "site"), stand_in(tmp_path / "older")
    assert probe(installed, older) == (older / "player" / "__init__.py").resolve()


def test_an_empty_pythonpath_entry_still_counts(tmp_path: Path) -> None:
    """``PYTHONPATH=:older`` puts the current folder, then older, on sys.path: run from outside
    the checkout, the checkout had gone in between them, ahead of the older one."""
    installed, older = stand_in(tmp_path / "site"), stand_in(tmp_path / "older")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    found = probe(installed, f"{os.pathsep}{older}", elsewhere)
    assert found == (older / "player" / "__init__.py").resolve()
