"""Where the shaders and built-in assets are: beside the package when installed, else the checkout.

A non-editable ``pip install .`` copies ``shaders/`` and ``assets/`` into the package as
``player/shaders`` and ``player/assets`` (see pyproject.toml); a source checkout has them at the
repository root.
"""

from __future__ import annotations

from pathlib import Path

from player.errors import FileReadError

_PACKAGE = Path(__file__).resolve().parent


def _folder(name: str) -> Path:
    """The installed copy of a data folder, or the checkout's."""
    for candidate in (_PACKAGE / name, _PACKAGE.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileReadError(f"the {name}/ folder is missing (looked in {_PACKAGE} and {_PACKAGE.parent})")


def shader_source(name: str) -> str:
    """The text of ``shaders/<name>``."""
    path = _folder("shaders") / name
    try:
        return path.read_text(encoding="utf-8")
    except OSError:
        raise FileReadError(f"{path}: shader file missing or unreadable") from None


def asset_path(relative: str) -> Path:
    """Absolute path of a built-in asset, e.g. ``scenes/default.scene.toml``."""
    path = _folder("assets") / relative
    if not path.exists():
        raise FileReadError(f"{path}: built-in asset missing")
    return path
