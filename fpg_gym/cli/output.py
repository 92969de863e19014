"""What every ``fpg-gym`` command writes: one JSON writer and the plot file-name scheme (and the reader of the
JSONs the commands that work on saved results load)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from fpg_gym.core.jsonio import dumps, to_strict_json, write_json_file

__all__ = ["plot_path", "read_json", "save_json", "to_strict_json", "write_json"]


def read_json(path: str) -> Any:
    """A saved result; a file that is not JSON is a ``ValueError`` naming it."""
    try:
        return json.loads(Path(path).expanduser().read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path} is not JSON: {err}") from err


def _dumps(obj: object) -> str:
    return dumps(obj, default=str)


def save_json(obj: object, path: str | None) -> None:
    """Write ``obj`` as strict JSON to ``path`` (NaN becomes ``null``); nothing without a path."""
    if path:
        write_json_file(obj, path, default=str)


def write_json(obj: object, path: str | None = None) -> None:
    """Print ``obj`` as JSON on stdout (a command whose result is that JSON), and save it to ``path`` too."""
    save_json(obj, path)
    print(_dumps(obj))


def plot_path(json_path: str | None, name: str) -> Path | None:
    """``<json stem>_<name>.png`` next to the JSON file (None without one)."""
    if not json_path:
        return None
    p = Path(json_path)
    return p.with_name(p.stem + f"_{name}.png")
