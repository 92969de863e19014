"""gymnasium-robotics' PointMaze, seen through the planner's frame: :func:`make_pointmaze` and :class:`PointMazeFrame`.

(The package docstring :mod:`fpg_gym.tasks.pointmaze` explains the whole adapter.)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from fpg_gym.core.geometry import world_to_cell

__all__ = ["CONTROL_DT", "DEFAULT_ENV_ID", "PointMazeFrame", "make_pointmaze"]

#: The PointMaze map used here: 8 x 8 cells rasterise to exactly 8 x 8 grid cells each on 64 x 64.
DEFAULT_ENV_ID = "PointMaze_Medium-v3"
#: PointMaze's control period (MuJoCo timestep 0.01 s, frame skip 1).
CONTROL_DT = 0.01


def make_pointmaze(env_id: str = DEFAULT_ENV_ID, **kwargs: Any) -> Any:
    """``gym.make(env_id, continuing_task=False, **kwargs)`` after registering gymnasium-robotics.

    ``continuing_task=False`` ends the episode at the goal (PointMaze's default keeps going).
    """
    import gymnasium as gym
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    kwargs.setdefault("continuing_task", False)
    return gym.make(env_id, **kwargs)


try:  # registers the PointMaze ids, so that ``fpg_gym.evaluate("PointMaze_Medium-v3", ...)`` can make them
    import gymnasium_robotics as _gymnasium_robotics  # noqa: F401
except ImportError:  # the optional [robotics] extra is not installed
    _gymnasium_robotics = None


# ---------------------------------------------------------------------------- the frame
class PointMazeFrame:
    """World <-> normalised frame and the rasterised occupancy grid of one PointMaze maze.

    Args:
        maze_map: PointMaze's ``maze_map`` (list of rows; ``1`` = wall, anything else free).
        scaling: ``maze_size_scaling`` (world units per maze cell).
        size: grid size ``G`` (the planner's ``map_size``).
    """

    def __init__(self, maze_map: Sequence[Sequence[Any]], scaling: float, size: int = 64) -> None:
        walls = np.array([[1 if cell == 1 else 0 for cell in row] for row in maze_map], dtype=np.uint8)
        if walls.ndim != 2 or walls.size == 0:
            raise ValueError(f"maze_map must be a non-empty list of equal-length rows, got shape {walls.shape}")
        self.walls = walls
        self.scaling = float(scaling)
        self.size = int(size)
        rows, cols = walls.shape
        self.x_center = cols / 2 * self.scaling  # gymnasium_robotics' Maze.x_map_center
        self.y_center = rows / 2 * self.scaling
        self.half_extent = max(rows, cols) * self.scaling / 2.0
        self.occupancy = self._rasterise()
        #: PointMaze's ball radius (0.1 world units) in normalised units.
        self.ball_radius = 0.1 / self.half_extent

    @classmethod
    def from_env(cls, env: Any, size: int = 64) -> PointMazeFrame:
        """The frame of a (possibly wrapped) PointMaze env."""
        maze = env.unwrapped.maze
        return cls(maze.maze_map, maze.maze_size_scaling, size)

    # world coordinates are PointMaze's (x, y), origin at the maze centre
    def to_normalised(self, xy: np.ndarray) -> np.ndarray:
        """World ``(..., 2)`` -> normalised ``(..., 2)`` (a linear map; the maze centre -> 0)."""
        return np.asarray(xy, dtype=np.float64) / self.half_extent

    def to_world(self, xy: np.ndarray) -> np.ndarray:
        """Normalised ``(..., 2)`` -> world ``(..., 2)``."""
        return np.asarray(xy, dtype=np.float64) * self.half_extent

    def maze_cell(self, xy: np.ndarray) -> tuple[int, int]:
        """PointMaze's ``cell_xy_to_rowcol`` of one world point (may be outside the maze)."""
        x, y = np.asarray(xy, dtype=np.float64).reshape(2)
        return int(np.floor((self.y_center - y) / self.scaling)), int(np.floor((x + self.x_center) / self.scaling))

    def cell_center(self, row: int, col: int) -> np.ndarray:
        """PointMaze's ``cell_rowcol_to_xy``: world centre of maze cell ``(row, col)``."""
        return np.array([(col + 0.5) * self.scaling - self.x_center, self.y_center - (row + 0.5) * self.scaling])

    def _rasterise(self) -> np.ndarray:
        g = self.size
        centres = -1.0 + (np.arange(g) + 0.5) * 2.0 / g
        yy, xx = np.meshgrid(centres, centres, indexing="ij")  # grid row r <-> y, col c <-> x
        world = self.to_world(np.stack([xx, yy], axis=-1))
        rows = np.floor((self.y_center - world[..., 1]) / self.scaling).astype(np.int64)
        cols = np.floor((world[..., 0] + self.x_center) / self.scaling).astype(np.int64)
        inside = (rows >= 0) & (rows < self.walls.shape[0]) & (cols >= 0) & (cols < self.walls.shape[1])
        occ = np.ones((g, g), dtype=np.uint8)
        occ[inside] = self.walls[rows[inside], cols[inside]]
        return occ

    def grid_cell(self, xy_world: np.ndarray) -> tuple[int, int]:
        """Grid ``(row, col)`` of a world point."""
        return tuple(int(v) for v in world_to_cell(self.to_normalised(xy_world), self.size))

    def planner_obs(self, obs: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """PointMaze observation dict (optionally batched) -> the planner's keys, normalised.

        Returns ``map`` (uint8 ``(G, G)`` or ``(B, G, G)``), ``observation`` (position),
        ``desired_goal`` and ``velocity`` (normalised units per second).
        """
        state = np.asarray(obs["observation"], dtype=np.float64)
        goal = np.asarray(obs["desired_goal"], dtype=np.float64)
        batched = state.ndim == 2
        grid = self.occupancy if not batched else np.broadcast_to(self.occupancy, (len(state), *self.occupancy.shape))
        return {
            "map": np.ascontiguousarray(grid),
            "observation": self.to_normalised(state[..., :2]).astype(np.float32),
            "desired_goal": self.to_normalised(goal[..., :2]).astype(np.float32),
            "velocity": self.to_normalised(state[..., 2:4]).astype(np.float32),
        }
