"""Environment registration for the ``fpg/*`` namespace."""

from __future__ import annotations

import gymnasium as gym

_ENVS: dict[str, dict] = {
    "fpg/Maze2D-v0": {"entry_point": "fpg_gym.envs.maze2d:Maze2DEnv", "max_episode_steps": 256},
    "fpg/PushT-v0": {"entry_point": "fpg_gym.envs.pusht:PushTEnv", "max_episode_steps": 300},
    "fpg/ImageNav-v0": {"entry_point": "fpg_gym.envs.imagenav:ImageNavEnv", "max_episode_steps": 400},
}


def register_envs() -> None:
    """Register every ``fpg/*`` env id with Gymnasium (idempotent)."""
    for env_id, kwargs in _ENVS.items():
        if env_id not in gym.envs.registry:
            gym.register(id=env_id, **kwargs)
