"""Navigation guidance losses a real robot can compute: depth clearance and path efficiency.

Both work on waypoint chunks in the robot frame (metres, x forward, y left), the frame of
NoMaD-style policies, and need no privileged scene geometry:

* :class:`DepthClearanceGuidance`: the egocentric depth image is back-projected to
  robot-frame points; points between ``obstacle_height`` bounds (not floor, not above the
  robot) mark the cells of a local occupancy grid centred on the robot; its TSDF (the core
  :func:`fpg_gym.core.geometry.tsdf`, in metres) feeds the paper's TSDF barrier
  (:class:`~fpg_gym.wrappers.guidance.TSDFBarrierLoss`). Space the camera does not see
  (behind the robot, outside the field of view, beyond ``extent``) counts as free.
* :class:`DetourLoss`: path efficiency, the chunk's length minus its chord from the robot
  to the last waypoint; zero for a straight chunk whatever its length, so it biases towards
  short, direct paths without penalising progress.

Example (the NoMaD-style policy of :mod:`fpg_gym.tasks.imagenav.policy`, whose chunks in env units are waypoint
positions in metres; a policy whose env-unit chunks are per-step displacements passes ``cumulative=True``)::

    camera = env.unwrapped.camera
    guidance = DepthClearanceGuidance(camera) + 0.5 * DetourLoss()
    agent = FPGPolicyWrapper(load_policy("builtin:imagenav"), guidance, imagenav_sampler_config(method="fpg-ops"))
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np
import torch

from fpg_gym.wrappers.guidance import GuidanceContext, TSDFBarrierLoss, _per_row, _PositionLoss

__all__ = ["DepthCamera", "DepthClearanceGuidance", "DetourLoss", "local_occupancy"]


class DepthCamera(Protocol):
    """What the clearance loss needs of a camera (``fpg_gym.tasks.imagenav.robot.Camera`` has it)."""

    far: float

    def backproject(self, depth: np.ndarray) -> np.ndarray:
        """Robot-frame points ``(H, W, 3)``: x forward, y left, z up from the floor."""
        ...


def local_occupancy(points: np.ndarray, extent: float, grid_size: int,
                    obstacle_height: tuple[float, float], valid: np.ndarray | None = None) -> np.ndarray:
    """Bool ``(G, G)`` occupancy of the square ``[-extent, extent]^2`` (rows <-> y, columns <-> x).

    ``points`` is ``(..., 3)`` robot-frame (x, y, z); a point marks its cell when its height is
    within ``obstacle_height`` and ``valid`` (if given) is True for it.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    keep = (pts[:, 2] > obstacle_height[0]) & (pts[:, 2] < obstacle_height[1])
    keep &= (np.abs(pts[:, 0]) < extent) & (np.abs(pts[:, 1]) < extent)
    if valid is not None:
        keep &= np.asarray(valid, dtype=bool).reshape(-1)
    occupancy = np.zeros((grid_size, grid_size), dtype=bool)
    cells = np.floor((pts[keep, :2] + extent) / (2.0 * extent) * grid_size).astype(np.int64)
    cells = np.clip(cells, 0, grid_size - 1)
    occupancy[cells[:, 1], cells[:, 0]] = True
    return occupancy


class DepthClearanceGuidance(TSDFBarrierLoss):
    """Obstacle clearance from the egocentric depth image (a robot-frame local TSDF).

    Args:
        camera: a :class:`DepthCamera` (e.g. ``env.unwrapped.camera`` of ``fpg/ImageNav-v0``).
        extent: half-width of the local map in metres (the map is ``[-extent, extent]^2``).
        grid_size: cells per side.
        obstacle_height: points with a height in this range (m) are obstacles.
        margin: the clearance margin ``mu`` (m) of the barrier; include the robot radius.
        temperature: ``tau`` (m).
        truncation: TSDF truncation (m).
        depth_key: observation key of the ``(H, W)`` metric depth image.
        cache_size: local maps kept (a decision's reverse steps reuse its map).
        **kw: :class:`TSDFBarrierLoss` / position options (``cumulative=True`` for chunks of
            per-step displacements, ``subsamples``, ``barrier``, ``weight``).
    """

    def __init__(self, camera: DepthCamera, extent: float = 2.5, grid_size: int = 50,
                 obstacle_height: tuple[float, float] = (0.05, 1.5), margin: float = 0.3,
                 temperature: float = 0.05, truncation: float = 0.75, depth_key: str = "depth",
                 cache_size: int = 64, **kw: Any):
        if extent <= 0 or grid_size < 4 or truncation <= 0:
            raise ValueError(f"need extent > 0, grid_size >= 4 and truncation > 0, got {extent}, {grid_size}, "
                             f"{truncation}")
        if not obstacle_height[0] < obstacle_height[1]:
            raise ValueError(f"obstacle_height must be (low, high) with low < high, got {obstacle_height}")
        if not callable(getattr(camera, "backproject", None)) or not hasattr(camera, "far"):
            raise ValueError(f"camera must have backproject(depth) and far, got {type(camera).__name__}")
        super().__init__(tsdf=None, margin=margin, temperature=temperature, bounds=(-extent, extent), **kw)
        self.camera = camera
        self.extent, self.grid_size = float(extent), int(grid_size)
        self.obstacle_height = (float(obstacle_height[0]), float(obstacle_height[1]))
        self.truncation = float(truncation)
        self.depth_key = depth_key
        self.cache_size = cache_size
        self._cache: dict[bytes, np.ndarray] = {}

    def occupancy(self, depth: np.ndarray) -> np.ndarray:
        """The local occupancy grid ``(G, G)`` of one ``(H, W)`` depth image."""
        depth = np.asarray(depth)
        if depth.ndim == 3 and depth.shape[-1] == 1:
            depth = depth[..., 0]
        if depth.ndim != 2 or not np.issubdtype(depth.dtype, np.floating):
            raise ValueError(f"depth must be a float (H, W) image in metres, got {depth.dtype} {depth.shape}")
        valid = np.isfinite(depth) & (depth > 0) & (depth < 0.999 * float(self.camera.far))
        points = self.camera.backproject(np.where(valid, depth, 0.0))
        return local_occupancy(points, self.extent, self.grid_size, self.obstacle_height, valid)

    def local_tsdf(self, depth: np.ndarray) -> np.ndarray:
        """Signed clearance (m) over the local map of one depth image (cached)."""
        from fpg_gym.core.geometry import tsdf

        key = np.ascontiguousarray(depth).tobytes()
        if key not in self._cache:
            if len(self._cache) >= self.cache_size:
                self._cache.pop(next(iter(self._cache)))
            # geometry.tsdf measures in units of the half-width (its grid spans [-1, 1])
            grid = tsdf(self.occupancy(depth), truncation=self.truncation / self.extent, border=False)
            self._cache[key] = (grid * self.extent).astype(np.float32)
        return self._cache[key]

    def grid_for(self, context: GuidanceContext, like: torch.Tensor) -> torch.Tensor:
        depths = np.asarray(context.get(self.depth_key))  # (B, H, W) or (B, H, W, 1), one per env
        if depths.ndim == 4 and depths.shape[-1] == 1:
            depths = depths[..., 0]
        if depths.ndim != 3:
            raise ValueError(f"expected a batch of depth images (B, H, W) under {self.depth_key!r}, "
                             f"got shape {depths.shape}")
        grids = np.stack([self.local_tsdf(d) for d in depths])
        return _per_row(grids, context, like)


class DetourLoss(_PositionLoss):
    """Path efficiency: ``sum_i ||p_{i+1} - p_i|| - ||p_H - p_0||`` (smoothed by ``eps``).

    ``from_origin=True`` (default) prepends the robot's position ``(0, 0)`` (robot-frame
    chunks), so a first waypoint off to the side counts as a detour too.
    """

    def __init__(self, eps: float = 1e-6, from_origin: bool = True, position_dims: Sequence[int] = (0, 1), **kw: Any):
        super().__init__(position_dims=position_dims, **kw)
        self.eps = eps
        self.from_origin = from_origin

    def per_candidate(self, actions, context):
        pos = self.positions(actions, context)
        if self.from_origin:
            pos = torch.cat([torch.zeros_like(pos[:, :1]), pos], dim=1)
        length = (pos.diff(dim=1).pow(2).sum(-1) + self.eps).sqrt().sum(-1)
        chord = ((pos[:, -1] - pos[:, 0]).pow(2).sum(-1) + self.eps).sqrt()
        return length - chord
