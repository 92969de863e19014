"""What every ``fpg-gym`` command writes: one JSON writer and the plot file-name scheme."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

__all__ = ["plot_path", "save_json", "to_strict_json", "write_json"]


def to_strict_json(obj: Any) -> Any:
    """``obj`` with NaN and infinities replaced by ``None`` (strict JSON has no such numbers)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: to_strict_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_strict_json(v) for v in obj]
    return obj


def _dumps(obj: object) -> str:
    return json.dumps(to_strict_json(obj), indent=2, default=str, allow_nan=False)


def save_json(obj: object, path: str | None) -> None:
    """Write ``obj`` as strict JSON to ``path`` (NaN becomes ``null``); nothing without a path."""
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(_dumps(obj) + "\n")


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
