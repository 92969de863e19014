"""Per-episode metrics of ``fpg/Maze2D-v0`` for the evaluation runner: success, collision (any step below the
clearance), collision steps and path length.

Registered by entry-point string in :func:`fpg_gym.envs.register_envs`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any


def episode_metrics(info: Mapping[str, Any], rewards: Sequence[float]) -> dict[str, float | bool]:
    collisions = int(info["collisions"])
    return {
        "success": bool(info["is_success"]),
        "collision": collisions > 0,
        "collision_steps": float(collisions),
        "path_length": float(info["path_length"]),
    }
