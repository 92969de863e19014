"""The expert on PointMaze: A* on the rasterised ``maze_map``, the same setpoints and the same controller."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from fpg_gym.tasks.maze2d.expert import plan_path
from fpg_gym.tasks.pointmaze.control import PDController, _PointMazeAgentBase, polyline_setpoints
from fpg_gym.tasks.pointmaze.env import CONTROL_DT, PointMazeFrame

__all__ = ["PointMazeExpertAgent"]


class PointMazeExpertAgent(_PointMazeAgentBase):
    """A* on the rasterised ``maze_map`` + the same setpoints and PD controller.

    Replans from the current position every ``replan_every`` control steps (per env).
    """

    def __init__(self, frame: PointMazeFrame, replan_every: int = 16, speed: float = 0.5, lookahead: float = 0.08,
                 inflation: float = 0.06, controller: PDController | None = None) -> None:
        super().__init__(frame, controller)
        self.replan_every = int(replan_every)
        self.speed, self.lookahead, self.inflation = float(speed), float(lookahead), float(inflation)
        self._queues: list[list[np.ndarray]] = []

    @classmethod
    def from_env(cls, env: Any, **kwargs: Any) -> PointMazeExpertAgent:
        """Expert for a (possibly wrapped) PointMaze env."""
        return cls(PointMazeFrame.from_env(env), **kwargs)

    def reset(self, n_envs: int | None = None) -> None:
        """Forget plans of all envs."""
        self._queues = [[] for _ in range(n_envs or 1)]

    def plan(self, start_norm: np.ndarray, goal_norm: np.ndarray) -> np.ndarray:
        """A* polyline (normalised frame) from ``start_norm`` to ``goal_norm``; straight line if unreachable."""
        try:
            return plan_path(self.frame.occupancy.astype(bool), start_norm, goal_norm, inflation=self.inflation)
        except ValueError:
            return np.stack([np.asarray(start_norm, float), np.asarray(goal_norm, float)])

    def predict(self, observation: Mapping[str, Any], state: Any = None, episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """Batched (or single) PointMaze observation dict -> ``(actions, state)``."""
        batched = np.asarray(observation["observation"]).ndim == 2
        norm = self.frame.planner_obs(observation)
        pos = norm["observation"].reshape(-1, 2)
        goal = norm["desired_goal"].reshape(-1, 2)
        n = len(pos)
        if len(self._queues) != n:
            self.reset(n)
        starts = np.zeros(n, bool) if episode_start is None else np.asarray(episode_start, bool).reshape(n)
        setpoints = np.zeros((n, 2))
        for i in range(n):
            if starts[i]:
                self._queues[i] = []
            if not self._queues[i]:
                path = self.plan(pos[i], goal[i])
                self._queues[i] = list(
                    polyline_setpoints(path, self.replan_every, self.speed * CONTROL_DT, self.lookahead))
            setpoints[i] = self._queues[i].pop(0)
        actions = self._actions(setpoints, observation)
        return (actions if batched else actions[0]), state
