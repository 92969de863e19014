"""Strict JSON for every result file: NaN and infinities become ``null`` (strict JSON readers reject them).

A number that cannot be estimated (an interval from one episode, a rate over no events) is
``NaN`` in memory and ``null`` on disk.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

__all__ = ["dumps", "to_strict_json", "write_json_file"]


def to_strict_json(obj: Any) -> Any:
    """``obj`` with NaN and infinities replaced by ``None``, numpy scalars and tuples made plain."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: to_strict_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_strict_json(v) for v in obj]
    item = getattr(obj, "item", None)  # numpy scalars
    if callable(item) and getattr(obj, "shape", None) == ():
        return to_strict_json(item())
    return obj


def dumps(obj: Any, **kwargs: Any) -> str:
    """``json.dumps`` of :func:`to_strict_json` (indent 2 unless given), refusing NaN instead of writing it."""
    kwargs.setdefault("indent", 2)
    return json.dumps(to_strict_json(obj), allow_nan=False, **kwargs)


def write_json_file(obj: Any, path: str | Path, **kwargs: Any) -> Path:
    """Write ``obj`` as strict JSON (with a final newline) to ``path``, creating its folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(dumps(obj, **kwargs) + "\n")
    return path
