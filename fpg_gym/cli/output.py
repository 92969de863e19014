"""What every ``fpg-gym`` command writes: one JSON writer and the plot file-name scheme."""

from __future__ import annotations

from pathlib import Path

from fpg_gym.core.jsonio import dumps, to_strict_json, write_json_file

__all__ = ["plot_path", "save_json", "to_strict_json", "write_json"]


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
