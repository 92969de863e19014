"""Per-episode metrics of PointMaze for the evaluation runner (registered by entry-point string in
:func:`fpg_gym.envs.register_envs` for the PointMaze ids)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["pointmaze_metrics"]


def pointmaze_metrics(info: Mapping[str, Any], rewards: Sequence[float]) -> dict[str, float | bool]:
    """PointMaze episode metrics: ``success`` (within 0.45 of the goal at the last step)."""
    return {"success": bool(info.get("success", False))}
