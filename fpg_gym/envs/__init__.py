"""Registration of the ``fpg/*`` environments, by entry-point strings as Gymnasium does.

Each env lives in its task's folder (``fpg_gym/tasks/<task>/env.py``) and is imported only
when it is made. Its per-episode metric function (``fpg_gym/tasks/<task>/metrics.py``) is
registered with the evaluation runner the same way, as a string.

The modules ``fpg_gym.envs.maze2d``, ``fpg_gym.envs.pusht`` and ``fpg_gym.envs.imagenav`` are
re-export shims of the old import paths, kept for one release.
"""

from __future__ import annotations

import gymnasium as gym

from fpg_gym.evaluation.metrics import register_episode_metrics

__all__ = ["ENV_SPECS", "EXTERNAL_METRICS", "register_envs"]

ENV_SPECS: dict[str, dict[str, object]] = {
    "fpg/Maze2D-v0": {"entry_point": "fpg_gym.tasks.maze2d.env:Maze2DEnv", "max_episode_steps": 256,
                      "metrics": "fpg_gym.tasks.maze2d.metrics:episode_metrics"},
    "fpg/PushT-v0": {"entry_point": "fpg_gym.tasks.pusht.env:PushTEnv", "max_episode_steps": 300,
                     "metrics": "fpg_gym.tasks.pusht.metrics:episode_metrics"},
    "fpg/PushTKeepOut-v0": {"entry_point": "fpg_gym.tasks.pusht.keep_out:make_pusht_keep_out",
                            "max_episode_steps": 300, "metrics": "fpg_gym.tasks.pusht.keep_out:episode_metrics"},
    "fpg/ImageNav-v0": {"entry_point": "fpg_gym.tasks.imagenav.env:ImageNavEnv", "max_episode_steps": 400,
                        "metrics": "fpg_gym.tasks.imagenav.metrics:episode_metrics"},
}


#: metric functions of envs registered by other packages (gymnasium-robotics' PointMaze)
EXTERNAL_METRICS: dict[str, str] = {
    env_id: "fpg_gym.tasks.pointmaze.metrics:pointmaze_metrics"
    for env_id in ("PointMaze_Medium-v3", "PointMaze_UMaze-v3", "PointMaze_Large-v3")
}


def register_envs() -> None:
    """Register every ``fpg/*`` env id with Gymnasium and its metrics with the runner (idempotent)."""
    for env_id, spec in ENV_SPECS.items():
        if env_id not in gym.envs.registry:
            gym.register(id=env_id, entry_point=spec["entry_point"], max_episode_steps=spec["max_episode_steps"])
        register_episode_metrics(env_id, str(spec["metrics"]))
    for env_id, entry_point in EXTERNAL_METRICS.items():
        register_episode_metrics(env_id, entry_point)
