"""The robot of ``fpg/ImageNav-v0``: its kinematics (the waypoint controller) and its egocentric camera.

Kinematics
----------
:func:`track_waypoint` is the env's controller: a robot-frame waypoint ``(x, y)`` is tracked for one control
period ``dt`` (:data:`DT`) along the circular arc that leaves the robot tangent to its heading and passes through
the waypoint (curvature ``2 y / d^2``), at the speed that reaches it in ``dt``, scaled down uniformly (same arc) so
that ``|v| <= V_MAX`` and ``|w| <= W_MAX``; a waypoint behind the robot (``|atan2(y, x)| > pi/2``) makes it turn in
place towards it. The motion is integrated in :data:`SUBSTEPS` sub-steps; when a sub-step would bring the disk of
radius :data:`ROBOT_RADIUS` into an obstacle the robot stops at the last free sub-step for the rest of the period
(it never penetrates) and the step is *blocked*.

Camera
------
:class:`Camera`: pinhole at the robot centre, ``height_m`` = 0.5 m above the floor, looking along the heading,
square image with ``fov_deg`` = 90 (horizontal = vertical), near 0.05 m, far 20 m. Depth is the metric z-depth
along the optical axis (``far * near / (far - (far - near) * zbuf)``); pixels where nothing was drawn (the sky)
get ``far``. :meth:`Camera.backproject` turns a depth image into robot-frame points.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fpg_gym.tasks.imagenav.scenes import ROBOT_RADIUS, Scene

__all__ = ["DT", "ROBOT_RADIUS", "SUBSTEPS", "V_MAX", "W_MAX", "Camera", "track_waypoint", "waypoint_velocity"]

DT = 0.25  # s, one env step
V_MAX = 0.5  # m/s
W_MAX = 1.5  # rad/s
SUBSTEPS = 5


def waypoint_velocity(waypoint: Sequence[float], dt: float = DT) -> tuple[float, float]:
    """``(v, w)`` commanded by the controller for a robot-frame waypoint (see the module docstring)."""
    x, y = float(waypoint[0]), float(waypoint[1])
    d = math.hypot(x, y)
    if d < 1e-9:
        return 0.0, 0.0
    alpha = math.atan2(y, x)
    if abs(alpha) > math.pi / 2:
        return 0.0, math.copysign(min(W_MAX, abs(alpha) / dt), alpha)
    theta = 2.0 * alpha  # heading change along the arc tangent at the start through the waypoint
    arc = d if abs(alpha) < 1e-9 else d * theta / (2.0 * math.sin(alpha))
    v, w = arc / dt, theta / dt
    scale = max(1.0, v / V_MAX, abs(w) / W_MAX)
    return v / scale, w / scale


def track_waypoint(scene: Scene, pose: Sequence[float], waypoint: Sequence[float], dt: float = DT,
                   substeps: int = SUBSTEPS) -> tuple[np.ndarray, bool, float]:
    """One control period: returns ``(new_pose, blocked, distance_travelled)``."""
    v, w = waypoint_velocity(waypoint, dt)
    x, y, yaw = (float(c) for c in pose)
    h = dt / substeps
    travelled = 0.0
    for _ in range(substeps):
        if abs(w) < 1e-9:
            nx, ny = x + v * h * math.cos(yaw), y + v * h * math.sin(yaw)
        else:
            r = v / w
            nx = x + r * (math.sin(yaw + w * h) - math.sin(yaw))
            ny = y - r * (math.cos(yaw + w * h) - math.cos(yaw))
        if v != 0.0 and scene.collides((nx, ny)):
            return np.array([x, y, wrap_angle(yaw)]), True, travelled
        travelled += abs(v) * h
        x, y, yaw = nx, ny, yaw + w * h
    return np.array([x, y, wrap_angle(yaw)]), False, travelled


def wrap_angle(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


# ================================================================================================ camera
@dataclass(frozen=True)
class Camera:
    """Egocentric pinhole camera at the robot centre, looking along the heading (no pitch)."""

    width: int = 96
    height: int = 96
    fov_deg: float = 90.0
    near: float = 0.05
    far: float = 20.0
    height_m: float = 0.5

    @property
    def focal_px(self) -> float:
        """Focal length in pixels (square pixels; ``fov_deg`` is both the vertical and horizontal field of view)."""
        return (self.height / 2.0) / math.tan(math.radians(self.fov_deg) / 2.0)

    def depth_from_zbuffer(self, zbuf: np.ndarray) -> np.ndarray:
        """Metric z-depth (m) from pybullet's non-linear depth buffer in ``[0, 1]``."""
        z = np.asarray(zbuf, dtype=np.float64)
        return (self.far * self.near / (self.far - (self.far - self.near) * z)).astype(np.float32)

    def backproject(self, depth: np.ndarray) -> np.ndarray:
        """Robot-frame points ``(H, W, 3)`` (x forward, y left, z up from the floor) of a depth image ``(H, W)``.

        For pixel row ``v`` and column ``u`` (centres at ``+0.5``): ``x = d``,
        ``y = -(u + 0.5 - W/2) d / f``, ``z = height_m - (v + 0.5 - H/2) d / f`` with ``f`` = :attr:`focal_px`.
        """
        d = np.asarray(depth, dtype=np.float64)
        if d.shape != (self.height, self.width):
            raise ValueError(f"depth must have shape {(self.height, self.width)}, got {d.shape}")
        v, u = np.mgrid[0:self.height, 0:self.width].astype(np.float64)
        f = self.focal_px
        y = -(u + 0.5 - self.width / 2.0) * d / f
        z = self.height_m - (v + 0.5 - self.height / 2.0) * d / f
        return np.stack([d, y, z], axis=-1)


# ================================================================================================ rendering
