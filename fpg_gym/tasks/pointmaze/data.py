"""PointMaze expert plans in the ``fpg-gym-maze2d`` dataset format (for fine-tuning the planner)."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from fpg_gym.core.jsonio import write_json_file
from fpg_gym.tasks.maze2d.expert import expert_plan
from fpg_gym.tasks.pointmaze.env import DEFAULT_ENV_ID, PointMazeFrame, make_pointmaze

__all__ = ["collect_pointmaze"]

logger = logging.getLogger(__name__)


# ---------------------------------------------------------------------------- data
def collect_pointmaze(out_dir: str | Path, episodes: int, seed_start: int = 0, env_id: str = DEFAULT_ENV_ID,
                      horizon: int = 32, size: int = 64, inflation: float = 0.06) -> Path:
    """Expert waypoint plans on PointMaze start/goal pairs, in the ``fpg-gym-maze2d`` v1 format.

    Episode ``i`` is ``env.reset(seed=seed_start + i)``; its start and goal (normalised frame)
    and :func:`fpg_gym.tasks.maze2d.expert.expert_plan` on the rasterised map are stored (``map_seeds``
    holds the reset seeds). :func:`fpg_gym.tasks.maze2d.train.train_maze2d` trains on the folder.
    """
    from fpg_gym import __version__
    from fpg_gym.tasks.maze2d.data import DATA_FILE, FORMAT_NAME, FORMAT_VERSION, META_FILE

    env = make_pointmaze(env_id)
    frame = PointMazeFrame.from_env(env, size)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    starts = np.zeros((episodes, 2), np.float32)
    goals = np.zeros((episodes, 2), np.float32)
    trajs = np.zeros((episodes, horizon, 2), np.float32)
    seeds = np.arange(seed_start, seed_start + episodes, dtype=np.int64)
    for i, seed in enumerate(seeds):
        obs, _ = env.reset(seed=int(seed))
        norm = frame.planner_obs(obs)
        starts[i], goals[i] = norm["observation"], norm["desired_goal"]
        trajs[i] = expert_plan(frame.occupancy.astype(bool), starts[i], goals[i], horizon, inflation)
    env.close()
    maps = np.broadcast_to(frame.occupancy, (episodes, size, size)).astype(np.uint8)
    np.savez_compressed(out / DATA_FILE, maps=maps, starts=starts, goals=goals, trajectories=trajs, map_seeds=seeds)
    meta = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "episodes": int(episodes), "horizon": int(horizon),
            "size": int(size), "map_style": f"gymnasium-robotics:{env_id}", "seed_start": int(seed_start),
            "seed_end": int(seed_start + episodes), "inflation": float(inflation), "min_separation": 0.0,
            "fpg_gym_version": __version__, "creation_args": {"env_id": env_id, "episodes": int(episodes),
                                                               "seed_start": int(seed_start)}}
    write_json_file(meta, out / META_FILE)
    logger.info("wrote %d PointMaze expert plans to %s", episodes, out)
    return out
