"""Per-episode metrics of ``fpg/ImageNav-v0`` for the evaluation runner: success, collisions (contact events), SPL and
path length.

Registered by entry-point string in :func:`fpg_gym.envs.register_envs`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any


def episode_metrics(info: Mapping[str, Any], rewards: Sequence[float]) -> dict[str, float | bool]:
    return {
        "success": bool(info["is_success"]),
        "collisions": float(info["collisions"]),
        "spl": float(info["spl"]),
        "path_length": float(info["path_length"]),
    }
