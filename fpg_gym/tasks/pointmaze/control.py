"""Driving PointMaze from a plan: setpoints along the polyline, clearance, D4RL's PD controller, the agent base."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from fpg_gym.core.geometry import bilinear_lookup
from fpg_gym.tasks.pointmaze.env import PointMazeFrame

__all__ = ["PDController", "min_clearance", "polyline_setpoints"]


# ---------------------------------------------------------------------------- control
def polyline_setpoints(points: np.ndarray, count: int, step: float, lookahead: float) -> np.ndarray:
    """``count`` setpoints along a polyline (its first row is the agent), ``step`` apart by arc length.

    Setpoint ``k`` (``k = 1..count``) is the point at arc length ``lookahead + k * step``, clamped
    to the polyline's end (the goal). Works on ``(K, 2)`` numpy polylines in any units.
    """
    pts = np.asarray(points, dtype=np.float64)
    seg = np.hypot(*np.diff(pts, axis=0).T) if len(pts) > 1 else np.zeros(0)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.minimum(lookahead + step * np.arange(1, count + 1), cum[-1])
    if cum[-1] <= 0:
        return np.repeat(pts[-1:], count, axis=0)
    return np.stack([np.interp(s, cum, pts[:, 0]), np.interp(s, cum, pts[:, 1])], axis=1)


def min_clearance(tsdf_grid: np.ndarray, plan: np.ndarray) -> float:
    """Smallest bilinear TSDF value along ``plan`` ``(K, 2)``, sampled every quarter grid cell."""
    pts = np.asarray(plan, dtype=np.float64)
    spacing = 0.25 * 2.0 / tsdf_grid.shape[0]
    dense = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        dense.append(a + (np.arange(1, n + 1)[:, None] / n) * (b - a))
    return float(bilinear_lookup(tsdf_grid, np.concatenate(dense)).min())


class PDController:
    """PointMaze force from a world setpoint: ``clip(kp (target - pos) - kd vel, -1, 1)`` (D4RL's gains)."""

    def __init__(self, kp: float = 10.0, kd: float = 1.0) -> None:
        self.kp = float(kp)
        self.kd = float(kd)

    def __call__(self, target: np.ndarray, pos: np.ndarray, vel: np.ndarray) -> np.ndarray:
        """Batched ``(B, 2)`` world target, position and velocity -> float32 ``(B, 2)`` actions."""
        action = self.kp * (np.asarray(target) - np.asarray(pos)) - self.kd * np.asarray(vel)
        return np.clip(action, -1.0, 1.0).astype(np.float32)


class _PointMazeAgentBase:
    """Shared batched ``predict`` plumbing: the frame, the PD controller, the action shape."""

    def __init__(self, frame: PointMazeFrame, controller: PDController | None = None) -> None:
        self.frame = frame
        self.controller = controller or PDController()

    def _actions(self, setpoints_norm: np.ndarray, obs: Mapping[str, Any]) -> np.ndarray:
        state = np.asarray(obs["observation"], dtype=np.float64).reshape(-1, 4)
        targets = self.frame.to_world(np.asarray(setpoints_norm, dtype=np.float64).reshape(-1, 2))
        return self.controller(targets, state[:, :2], state[:, 2:4])
