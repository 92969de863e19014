"""Expert planner and closed-loop expert agent for Maze2D.

The expert plans with A* (:func:`fpg_gym.geometry.astar`, 8-connected, no corner cutting) on
the occupancy grid inflated by ``inflation`` world units (border included), shortcuts the cell
path with line-of-sight checks on the same inflated grid, and, for :func:`expert_plan`,
resamples it by arc length to a fixed horizon with the exact start and goal as endpoints.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from fpg_gym.geometry import (
    astar,
    cell_size,
    cell_to_world,
    inflate,
    resample_path,
    shortcut_path,
    world_to_cell,
)
from fpg_gym.maps import DEFAULT_INFLATION

__all__ = ["Maze2DExpertAgent", "expert_plan", "plan_path"]


def plan_path(
    occupancy: np.ndarray,
    start: Sequence[float] | np.ndarray,
    goal: Sequence[float] | np.ndarray,
    inflation: float = DEFAULT_INFLATION,
    smooth: bool = True,
) -> np.ndarray:
    """Collision-free polyline from ``start`` to ``goal`` (world units).

    A* runs on the grid inflated by ``inflation``; if the start or goal cell is blocked there
    (or no path exists) the inflation is halved and finally dropped, so any pair of points in
    the same free region gets a path. The polyline is ``[start, cell centres..., goal]``,
    optionally shortcut with line of sight on the grid that was used.

    Args:
        occupancy: bool ``(G, G)``, ``True`` = obstacle.
        start: world ``(x, y)``.
        goal: world ``(x, y)``.
        inflation: obstacle inflation radius in world units.
        smooth: apply line-of-sight shortcutting.

    Returns:
        float64 ``(K, 2)`` polyline, ``K >= 2``, whose first/last rows equal start/goal.

    Raises:
        ValueError: if the goal is unreachable from the start even without inflation.
    """
    occ = np.asarray(occupancy, dtype=bool)
    size = occ.shape[0]
    h = cell_size(size)
    s = np.asarray(start, dtype=np.float64).reshape(2)
    g = np.asarray(goal, dtype=np.float64).reshape(2)
    s_cell = tuple(int(v) for v in world_to_cell(s, size))
    g_cell = tuple(int(v) for v in world_to_cell(g, size))
    radii = [inflation, inflation / 2.0, 0.0] if inflation > 0 else [0.0]
    for radius in radii:
        free = ~inflate(occ, radius / h) if radius > 0 else ~occ
        if not (free[s_cell] and free[g_cell]):
            continue
        cells = astar(free, s_cell, g_cell)
        if cells is None:
            continue
        inner = cell_to_world(np.asarray(cells[1:-1], dtype=np.float64).reshape(-1, 2), size)
        pts = np.concatenate([s[None], inner, g[None]], axis=0)
        if smooth:
            pts = shortcut_path(free, pts)
        return pts
    raise ValueError(
        f"goal {tuple(g.tolist())} is not reachable from start {tuple(s.tolist())} on this map"
    )


def expert_plan(
    occupancy: np.ndarray,
    start: Sequence[float] | np.ndarray,
    goal: Sequence[float] | np.ndarray,
    horizon: int = 32,
    inflation: float = DEFAULT_INFLATION,
) -> np.ndarray:
    """Expert trajectory of exactly ``horizon`` waypoints from ``start`` to ``goal``.

    :func:`plan_path` (A* on the inflated grid + line-of-sight shortcutting) resampled with
    :func:`fpg_gym.geometry.resample_path`; row 0 is ``start`` and row ``horizon - 1`` is
    ``goal`` exactly (up to float32 rounding).

    Returns:
        float32 ``(horizon, 2)`` array of world ``(x, y)`` waypoints.
    """
    path = plan_path(occupancy, start, goal, inflation=inflation)
    return resample_path(path, horizon).astype(np.float32)


class _Plan:
    __slots__ = ("cum", "key", "points", "progress")

    def __init__(self, key: Any, points: np.ndarray) -> None:
        self.key = key
        self.points = points
        seg = np.hypot(*np.diff(points, axis=0).T)
        self.cum = np.concatenate([[0.0], np.cumsum(seg)])
        self.progress = 0.0


class Maze2DExpertAgent:
    """Closed-loop expert for ``fpg/Maze2D-v0`` with an SB3-style ``predict``.

    On the first call for an episode (or when the map or goal changes, or the agent has
    drifted more than ``replan_distance`` from its path) it plans with :func:`plan_path` from
    the current position. Each call then projects the position onto the path (never moving
    backwards along it), aims at the point ``lookahead`` further along, and returns the
    action that moves there, scaled so its largest component is at most 1 (the action box).

    Args:
        max_step: the env's ``max_step`` (world units per unit action).
        inflation: planning inflation radius (world units).
        lookahead: arc-length lookahead (default ``max_step``).
        replan_distance: replan when farther than this from the path
            (default ``3 * max_step``).
    """

    def __init__(
        self,
        max_step: float = 0.05,
        inflation: float = DEFAULT_INFLATION,
        lookahead: float | None = None,
        replan_distance: float | None = None,
    ) -> None:
        if not max_step > 0:
            raise ValueError(f"max_step must be > 0, got {max_step}")
        self.max_step = float(max_step)
        self.inflation = float(inflation)
        self.lookahead = float(lookahead) if lookahead is not None else self.max_step
        self.replan_distance = (
            float(replan_distance) if replan_distance is not None else 3.0 * self.max_step
        )
        self._plans: dict[int, _Plan] = {}

    @classmethod
    def from_env(cls, env: Any, **kwargs: Any) -> Maze2DExpertAgent:
        """Build an agent matching a (possibly wrapped) ``Maze2DEnv``'s step size and inflation."""
        base = env.unwrapped
        kwargs.setdefault("max_step", base.max_step)
        kwargs.setdefault("inflation", base.inflation)
        return cls(**kwargs)

    def reset(self) -> None:
        """Forget all cached plans."""
        self._plans.clear()

    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Actions for one observation dict or a batch (leading dimension) of them.

        Args:
            observation: dict with ``"observation"`` (position first), ``"desired_goal"`` and
                ``"map"``; arrays may carry a leading batch dimension.
            state: unused (returned unchanged), for SB3 compatibility.
            episode_start: optional bool per batch element; True forces a replan.
            deterministic: unused; the expert is deterministic.

        Returns:
            ``(actions, state)`` with float32 actions of shape ``(2,)`` or ``(B, 2)``.
        """
        pos = np.asarray(observation["observation"], dtype=np.float64)
        goal = np.asarray(observation["desired_goal"], dtype=np.float64)
        maps = np.asarray(observation["map"])
        batched = pos.ndim == 2
        if not batched:
            pos, goal, maps = pos[None], goal[None], maps[None]
        starts = (
            np.zeros(len(pos), dtype=bool)
            if episode_start is None
            else np.broadcast_to(np.asarray(episode_start, dtype=bool), (len(pos),))
        )
        actions = np.zeros((len(pos), 2), dtype=np.float32)
        for i in range(len(pos)):
            actions[i] = self._act(i, pos[i, :2], goal[i, :2], maps[i], bool(starts[i]))
        return (actions if batched else actions[0]), state

    def _act(self, idx: int, pos: np.ndarray, goal: np.ndarray, grid: np.ndarray, new: bool):
        key = (hash(np.ascontiguousarray(grid, dtype=np.uint8).tobytes()), *goal.tolist())
        plan = self._plans.get(idx)
        if new or plan is None or plan.key != key:
            plan = self._replan(idx, key, pos, goal, grid)
        s, dist = _project(plan, pos)
        if dist > self.replan_distance:
            plan = self._replan(idx, key, pos, goal, grid)
            s, dist = _project(plan, pos)
        plan.progress = s
        target_s = s + self.lookahead
        if target_s >= plan.cum[-1]:
            target = plan.points[-1]
        else:
            target = np.array(
                [np.interp(target_s, plan.cum, plan.points[:, k]) for k in range(2)]
            )
        action = (target - pos) / self.max_step
        peak = float(np.max(np.abs(action)))
        if peak > 1.0:
            action = action / peak
        return action

    def _replan(self, idx: int, key: Any, pos: np.ndarray, goal: np.ndarray, grid: np.ndarray):
        occ = np.asarray(grid).astype(bool)
        try:
            points = plan_path(occ, pos, goal, inflation=self.inflation)
        except ValueError:
            points = np.stack([pos, goal])  # unreachable: head straight for the goal
        plan = _Plan(key, points)
        self._plans[idx] = plan
        return plan


def _project(plan: _Plan, pos: np.ndarray) -> tuple[float, float]:
    """Arc length of the closest point on the plan at or after ``plan.progress``, and distance."""
    pts, cum = plan.points, plan.cum
    a, b = pts[:-1], pts[1:]
    ab = b - a
    seg_len = np.hypot(*ab.T)
    safe = np.where(seg_len > 0, seg_len, 1.0)
    t = np.einsum("ij,ij->i", pos - a, ab) / (safe * safe)
    t_min = np.clip((plan.progress - cum[:-1]) / safe, 0.0, 1.0)
    t = np.clip(t, t_min, 1.0)
    proj = a + t[:, None] * ab
    d = np.hypot(*(proj - pos).T)
    d = np.where(cum[1:] >= plan.progress - 1e-12, d, np.inf)
    if not np.isfinite(d).any():
        return float(cum[-1]), float(np.hypot(*(pts[-1] - pos)))
    k = int(np.argmin(d))
    return float(cum[k] + t[k] * seg_len[k]), float(d[k])
