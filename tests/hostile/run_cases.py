"""Run corpus files through the Python API and the CLI's ``main`` in one process; report JSON lines.

    python tests/hostile/run_cases.py FOLDER NAME [NAME ...]

For each named file (relative to FOLDER) it prints ``{"start": NAME}`` before the attempt (so a
caller whose process died knows which file killed it) and then one result line:
``{"name", "api": {...}, "cli": {...}, "warnings": [...]}``. ``api`` is the exception the loader
raised (class, whether it is a ``PlayerError``, message, traceback when it is not); ``cli`` is
the exit status and the stdout/stderr of ``player.apps.cli.main`` (``info FILE``, or
``render SCENE`` for scene files). The caller sets the memory limit and the timeout.
"""

from __future__ import annotations

import contextlib
import io
import json
import sys
import tempfile
import traceback
import warnings
from pathlib import Path
from typing import Any

from player.apps.cli import main
from player.errors import PlayerError
from player.loaders.files import load_clips, load_model
from player.loaders.scene_file import load_scene


def api_call(path: Path) -> object:
    """The loader the file's format uses (scenes, clips, models)."""
    name = path.name.lower()
    if name.endswith(".toml"):
        return load_scene(path)
    if name.endswith(".json"):
        return load_clips(path)
    return load_model(path)


def cli_arguments(path: Path, output: Path) -> list[str]:
    """The command that reads the file: ``info`` (models, clips, BVH) or ``render`` (scenes)."""
    if path.name.lower().endswith(".toml"):
        return ["render", str(path), "--out", str(output), "--quiet"]
    return ["info", str(path)]


def describe(failure: BaseException | None) -> dict[str, Any]:
    """What the exception was (None when the call succeeded)."""
    if failure is None:
        return {"type": None}
    result: dict[str, Any] = {
        "type": type(failure).__name__,
        "classes": [cls.__name__ for cls in type(failure).__mro__],
        "player_error": isinstance(failure, PlayerError),
        "message": str(failure),
    }
    if not isinstance(failure, PlayerError):
        result["traceback"] = "".join(traceback.format_exception(failure))[-4000:]
    return result


def run(path: Path, scratch: Path) -> dict[str, Any]:
    """One file through the API and the CLI, with every warning recorded."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        failure: BaseException | None = None
        try:
            api_call(path)
        except Exception as error:
            failure = error
        api = describe(failure)
        stdout, stderr = io.StringIO(), io.StringIO()
        cli: dict[str, Any]
        try:
            with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
                status = main(cli_arguments(path, scratch / "render.png"))
            cli = {"status": status}
        except SystemExit as exit_:
            cli = {"status": exit_.code}
        except Exception as error:
            cli = {"status": None, "exception": describe(error)}
        cli.update(stdout=stdout.getvalue()[-2000:], stderr=stderr.getvalue()[-4000:])
    return {
        "api": api,
        "cli": cli,
        "warnings": [f"{w.category.__name__}: {w.message} ({w.filename}:{w.lineno})" for w in caught],
    }


def run_all(folder: Path, names: list[str]) -> None:
    with tempfile.TemporaryDirectory() as scratch:
        for name in names:
            print(json.dumps({"start": name}), flush=True)
            result = run(folder / name, Path(scratch))
            print(json.dumps({"name": name, **result}), flush=True)


if __name__ == "__main__":
    run_all(Path(sys.argv[1]), sys.argv[2:])
