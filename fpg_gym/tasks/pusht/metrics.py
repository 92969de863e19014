"""Per-episode metrics of ``fpg/PushT-v0`` for the evaluation runner: score (max reward over the episode, Diffusion
Policy's protocol) and success.

Registered by entry-point string in :func:`fpg_gym.envs.register_envs`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any


def episode_metrics(info: Mapping[str, Any], rewards: Sequence[float]) -> dict[str, float | bool]:
    return {
        "score": float(max(rewards)) if len(rewards) else 0.0,
        "success": bool(info.get("is_success", False)),
    }
