"""Expert planner and closed-loop expert agent for Maze2D.

The expert plans with A* (:func:`fpg_gym.core.geometry.astar`, 8-connected, no corner cutting) on
the occupancy grid inflated by ``inflation`` world units (border included), shortcuts the cell
path with line-of-sight checks on the same inflated grid, and, for :func:`expert_plan`,
resamples it by arc length to a fixed horizon with the exact start and goal as endpoints.

:class:`Maze2DExpertAgent` never raises on an unreachable goal: it heads for the goal in a straight line
(through walls, where the env stops it) and reports that fallback with ``logging.warning``, in
``agent.fallback_plans`` and in ``agent.info["fallback"]``.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

import numpy as np

from fpg_gym.core.geometry import (
    astar,
    cell_size,
    cell_to_world,
    inflate,
    line_of_sight,
    path_length,
    project_onto_path,
    resample_path,
    shortcut_path,
    world_to_cell,
)
from fpg_gym.tasks.maze2d.maps import DEFAULT_INFLATION

__all__ = ["Maze2DExpertAgent", "expert_plan", "plan_path"]

logger = logging.getLogger(__name__)


def _plan(
    occupancy: np.ndarray,
    start: Sequence[float] | np.ndarray,
    goal: Sequence[float] | np.ndarray,
    inflation: float,
    smooth: bool,
) -> tuple[np.ndarray, np.ndarray]:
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
        return pts, free
    raise ValueError(
        f"goal {tuple(g.tolist())} is not reachable from start {tuple(s.tolist())} on this map"
    )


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
    return _plan(occupancy, start, goal, inflation, smooth)[0]


def _resample_keeping_corners(path: np.ndarray, horizon: int, free: np.ndarray) -> np.ndarray:
    """Arc-length resampling whose chords stay collision-free on ``free``.

    Starts from uniform arc-length samples; whenever a chord between consecutive samples
    leaves the free space (it cuts a corner of the polyline), the sample nearest to that
    corner is pinned onto the corner and the samples between pinned ones are re-spaced
    uniformly. Stops when all chords are free or no sample can be pinned.
    """
    seg = np.hypot(*np.diff(path, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = cum[-1]
    anchors = {0: 0.0, horizon - 1: total}
    corners = cum[1:-1]
    for _ in range(horizon):
        idx = np.array(sorted(anchors))
        s = np.interp(np.arange(horizon), idx, [anchors[i] for i in idx])
        pts = np.stack([np.interp(s, cum, path[:, 0]), np.interp(s, cum, path[:, 1])], axis=1)
        pts[0], pts[-1] = path[0], path[-1]
        bad = next(
            (k for k in range(horizon - 1) if not line_of_sight(free, pts[k], pts[k + 1])), None
        )
        if bad is None:
            return pts
        inside = corners[(corners > s[bad]) & (corners < s[bad + 1])]
        options = [i for i in (bad, bad + 1) if i not in anchors]
        if len(inside) == 0 or not options:
            break
        corner = float(inside[np.argmin(np.abs(inside - 0.5 * (s[bad] + s[bad + 1])))])
        anchors[min(options, key=lambda i: abs(s[i] - corner))] = corner
    if len(path) <= horizon:
        return _resample_on_vertices(path, seg, horizon)
    return pts


def _resample_on_vertices(path: np.ndarray, seg: np.ndarray, horizon: int) -> np.ndarray:
    """Samples at every vertex of ``path`` plus uniform subdivisions of each segment.

    The ``horizon - 1`` intervals are shared among the segments in proportion to their
    lengths (largest remainder, at least one each), so every chord lies on a path segment.
    """
    intervals = horizon - 1
    ideal = seg / seg.sum() * intervals
    counts = np.maximum(1, np.floor(ideal).astype(np.int64))
    while counts.sum() > intervals:  # too many: take from segments most above their share
        over = np.where(counts > 1, counts - ideal, -np.inf)
        counts[int(np.argmax(over))] -= 1
    while counts.sum() < intervals:  # too few: give to segments most below their share
        counts[int(np.argmax(ideal - counts))] += 1
    pieces = []
    for k, n in enumerate(counts):
        t = np.arange(n)[:, None] / n
        pieces.append(path[k] + t * (path[k + 1] - path[k]))
    pieces.append(path[-1:])
    return np.concatenate(pieces)


def expert_plan(
    occupancy: np.ndarray,
    start: Sequence[float] | np.ndarray,
    goal: Sequence[float] | np.ndarray,
    horizon: int = 32,
    inflation: float = DEFAULT_INFLATION,
) -> np.ndarray:
    """Expert trajectory of exactly ``horizon`` waypoints from ``start`` to ``goal``.

    :func:`plan_path` (A* on the inflated grid + line-of-sight shortcutting), resampled by arc
    length (:func:`fpg_gym.core.geometry.resample_path`). Where a straight chord between two
    consecutive uniform samples would cut a corner of the path through the inflated obstacles,
    the nearest sample is moved onto that corner and the samples between such pinned corners
    are re-spaced uniformly. If that still leaves a cutting chord and the path has at most
    ``horizon`` vertices, every vertex becomes a sample and each segment is subdivided
    uniformly (intervals shared in proportion to segment length). Either way the
    piecewise-linear trajectory stays collision-free on the inflated grid whenever
    ``horizon`` is at least the number of path vertices. Row 0 is
    ``start`` and row ``horizon - 1`` is ``goal`` exactly (up to float32 rounding).

    Returns:
        float32 ``(horizon, 2)`` array of world ``(x, y)`` waypoints.
    """
    horizon = int(horizon)
    if horizon < 2:
        raise ValueError(f"horizon must be an integer >= 2, got {horizon}")
    path, free = _plan(occupancy, start, goal, inflation, smooth=True)
    if path_length(path) == 0.0:
        return resample_path(path, horizon).astype(np.float32)
    return _resample_keeping_corners(path, horizon, free).astype(np.float32)


class _Plan:
    __slots__ = ("cum", "fallback", "key", "points", "progress")

    def __init__(self, key: Any, points: np.ndarray, fallback: bool = False) -> None:
        self.key = key
        self.points = points
        self.fallback = fallback  # A* found no path: a straight line from the position to the goal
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

    If the goal is unreachable (:func:`plan_path` raises), the plan is a straight line to the goal,
    through walls: each such fallback is logged with ``logging.warning`` and counted in
    ``fallback_plans`` (out of ``plans``, both since construction; :meth:`reset` keeps them).
    After each :meth:`predict`, ``info`` is ``{"fallback": bool array (B,), "fallback_plans": int,
    "plans": int}`` where ``fallback[i]`` says whether batch element ``i`` follows such a line.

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
        self.plans = 0
        self.fallback_plans = 0
        self.info: dict[str, Any] = {"fallback": np.zeros(0, dtype=bool), "fallback_plans": 0, "plans": 0}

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
        fallback = np.array([self._plans[i].fallback for i in range(len(pos))], dtype=bool)
        self.info = {"fallback": fallback, "fallback_plans": self.fallback_plans, "plans": self.plans}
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
        self.plans += 1
        fallback = False
        try:
            points = plan_path(occ, pos, goal, inflation=self.inflation)
        except ValueError as exc:
            points = np.stack([pos, goal])  # unreachable: head straight for the goal
            fallback = True
            self.fallback_plans += 1
            logger.warning("Maze2D expert: %s; following a straight line to the goal through walls "
                           "(fallback %d of %d plans)", exc, self.fallback_plans, self.plans)
        plan = _Plan(key, points, fallback)
        self._plans[idx] = plan
        return plan


def _project(plan: _Plan, pos: np.ndarray) -> tuple[float, float]:
    """Arc length of the closest point on the plan at or after ``plan.progress``, and distance."""
    return project_onto_path(plan.points, plan.cum, plan.progress, pos)
