"""The expert on PointMaze: A* on the rasterised ``maze_map``, the same setpoints and the same controller."""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

import numpy as np

from fpg_gym.tasks.maze2d.expert import plan_path
from fpg_gym.tasks.pointmaze.control import PDController, _PointMazeAgentBase, polyline_setpoints
from fpg_gym.tasks.pointmaze.env import CONTROL_DT, PointMazeFrame

__all__ = ["PointMazeExpertAgent"]

logger = logging.getLogger(__name__)


class PointMazeExpertAgent(_PointMazeAgentBase):
    """A* on the rasterised ``maze_map`` + the same setpoints and PD controller.

    Replans from the current position every ``replan_every`` control steps (per env).

    When A* finds no path the plan is a straight line to the goal, through walls. Such fallback plans are
    counted in ``fallback_plans`` (out of ``plans``, since construction) and logged with ``logging.warning``
    when an env starts to fall back (not again at each replan while it keeps falling back). After each
    :meth:`predict`, ``info`` is ``{"fallback": bool array (B,), "fallback_plans": int, "plans": int}``,
    ``fallback[i]`` telling whether env ``i`` follows such a line.
    """

    def __init__(self, frame: PointMazeFrame, replan_every: int = 16, speed: float = 0.5, lookahead: float = 0.08,
                 inflation: float = 0.06, controller: PDController | None = None) -> None:
        super().__init__(frame, controller)
        self.replan_every = int(replan_every)
        self.speed, self.lookahead, self.inflation = float(speed), float(lookahead), float(inflation)
        self._queues: list[list[np.ndarray]] = []
        self._fallback = np.zeros(0, dtype=bool)
        self.plans = 0
        self.fallback_plans = 0
        self.info: dict[str, Any] = {"fallback": np.zeros(0, dtype=bool), "fallback_plans": 0, "plans": 0}

    @classmethod
    def from_env(cls, env: Any, **kwargs: Any) -> PointMazeExpertAgent:
        """Expert for a (possibly wrapped) PointMaze env."""
        return cls(PointMazeFrame.from_env(env), **kwargs)

    def reset(self, n_envs: int | None = None) -> None:
        """Forget plans of all envs."""
        self._queues = [[] for _ in range(n_envs or 1)]
        self._fallback = np.zeros(len(self._queues), dtype=bool)

    def plan(self, start_norm: np.ndarray, goal_norm: np.ndarray) -> np.ndarray:
        """A* polyline (normalised frame) from ``start_norm`` to ``goal_norm``; straight line if unreachable."""
        return self.plan_with_status(start_norm, goal_norm)[0]

    def plan_with_status(self, start_norm: np.ndarray, goal_norm: np.ndarray) -> tuple[np.ndarray, bool]:
        """``(polyline, fallback)``: :meth:`plan`'s polyline and whether it is the straight-line fallback.

        Counts the plan in ``plans`` and a fallback in ``fallback_plans``.
        """
        self.plans += 1
        try:
            path = plan_path(self.frame.occupancy.astype(bool), start_norm, goal_norm, inflation=self.inflation)
            return path, False
        except ValueError:
            self.fallback_plans += 1
            return np.stack([np.asarray(start_norm, float), np.asarray(goal_norm, float)]), True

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
                self._fallback[i] = False
            if not self._queues[i]:
                path, fallback = self.plan_with_status(pos[i], goal[i])
                if fallback and not self._fallback[i]:
                    logger.warning("PointMaze expert: goal %s is not reachable from %s on the maze_map (env %d); "
                                   "following a straight line through walls (fallback %d of %d plans)",
                                   tuple(np.round(goal[i], 3).tolist()), tuple(np.round(pos[i], 3).tolist()), i,
                                   self.fallback_plans, self.plans)
                self._fallback[i] = fallback
                self._queues[i] = list(
                    polyline_setpoints(path, self.replan_every, self.speed * CONTROL_DT, self.lookahead))
            setpoints[i] = self._queues[i].pop(0)
        self.info = {"fallback": self._fallback.copy(), "fallback_plans": self.fallback_plans, "plans": self.plans}
        actions = self._actions(setpoints, observation)
        return (actions if batched else actions[0]), state
