"""Navigation guidance losses: the depth-image local cost map and path efficiency."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from fpg_gym.tasks.imagenav.robot import Camera
from fpg_gym.wrappers.guidance import GuidanceContext
from fpg_gym.wrappers.nav_guidance import DepthClearanceGuidance, DetourLoss, local_occupancy


def wall_depth(camera: Camera, distance: float) -> np.ndarray:
    """Depth image of a wall facing the camera at ``distance`` (floor below the horizon, sky above it)."""
    f = camera.focal_px
    rows = np.arange(camera.height) + 0.5 - camera.height / 2.0  # > 0 below the optical axis
    floor = np.where(rows > 0, camera.height_m * f / np.maximum(rows, 1e-9), np.inf)
    depth = np.minimum(floor, distance)  # the wall hides the floor behind it
    return np.repeat(depth[:, None], camera.width, axis=1).astype(np.float32)


def context(depth: np.ndarray, n: int = 1) -> GuidanceContext:
    return GuidanceContext(batch_index=torch.zeros(n, dtype=torch.long), obs={"depth": depth[None]})


def test_wall_ahead_is_occupied_and_the_floor_is_not():
    camera = Camera()
    loss = DepthClearanceGuidance(camera, extent=2.5, grid_size=50)
    occ = loss.occupancy(wall_depth(camera, 1.5))
    cols = np.flatnonzero(occ.any(axis=0))
    x_centres = -2.5 + (cols + 0.5) * 0.1
    assert occ.any() and np.all(np.abs(x_centres - 1.5) <= 0.1)  # only the wall's cells, not the floor
    rows = np.flatnonzero(occ.any(axis=1))
    half_width = 1.5 * np.tan(np.radians(camera.fov_deg / 2))  # the wall spans the field of view
    assert np.isclose((rows.max() - rows.min() + 1) * 0.1, 2 * half_width, atol=0.25)
    assert not loss.occupancy(wall_depth(camera, 30.0)).any()  # beyond the far plane: nothing seen


def test_clearance_drops_towards_the_wall_and_guidance_pushes_back():
    camera = Camera()
    loss = DepthClearanceGuidance(camera, margin=0.3, temperature=0.05)
    depth = wall_depth(camera, 1.0)
    grid = loss.local_tsdf(depth)
    # clearance along the x axis: about 1 m at the robot (truncated at 0.75), about 0.5 m halfway, <= 0 at the wall
    points = torch.tensor([[[0.0, 0.0], [0.5, 0.0], [1.0, 0.0]]])
    from fpg_gym.wrappers.guidance import bilinear_sample

    clear = bilinear_sample(torch.as_tensor(grid)[None], points, (-2.5, 2.5))[0]
    assert clear[0] == pytest.approx(0.75, abs=0.06)
    assert clear[1] == pytest.approx(0.5, abs=0.1)
    assert clear[2] <= 0.05
    chunk = torch.tensor([[[0.3, 0.0], [0.6, 0.0], [0.9, 0.0]]], requires_grad=True)
    value = loss(chunk, context(depth))
    value.backward()
    assert value.item() > 0
    assert chunk.grad[0, -1, 0] > 0  # descending the loss moves the last waypoint away from the wall
    far = torch.tensor([[[0.1, 0.0], [0.2, 0.0], [0.3, 0.0]]])
    assert loss(far, context(depth)).item() < value.item()


def test_cumulative_chunks_are_summed_before_the_lookup():
    camera = Camera()
    depth = wall_depth(camera, 1.0)
    absolute = DepthClearanceGuidance(camera)
    deltas = DepthClearanceGuidance(camera, cumulative=True)
    pos = torch.tensor([[[0.3, 0.1], [0.6, 0.1], [0.9, 0.2]]])
    assert deltas(pos.diff(dim=1, prepend=torch.zeros(1, 1, 2)), context(depth)).item() == pytest.approx(
        absolute(pos, context(depth)).item(), rel=1e-5)


def test_detour_loss_is_zero_for_straight_chunks_and_positive_for_zigzags():
    loss = DetourLoss()
    ctx = GuidanceContext(batch_index=torch.zeros(2, dtype=torch.long))
    straight = torch.linspace(0.1, 0.8, 8)[:, None] * torch.tensor([1.0, 0.5])
    zigzag = straight.clone()
    zigzag[1::2, 1] += 0.2
    per = loss(torch.stack([straight, zigzag]), ctx)
    assert per.shape == (2,)  # one value per candidate
    assert per[0].item() == pytest.approx(0.0, abs=1e-3)
    assert per[1].item() > 0.3


def test_bad_input():
    camera = Camera()
    with pytest.raises(ValueError, match="extent"):
        DepthClearanceGuidance(camera, extent=0)
    with pytest.raises(ValueError, match="obstacle_height"):
        DepthClearanceGuidance(camera, obstacle_height=(1.0, 0.5))
    with pytest.raises(ValueError, match="backproject"):
        DepthClearanceGuidance(object())
    loss = DepthClearanceGuidance(camera)
    with pytest.raises(ValueError, match="float"):
        loss.occupancy(np.zeros((96, 96), dtype=np.uint8))
    with pytest.raises(ValueError, match="batch of depth images"):
        loss(torch.zeros(1, 8, 2), GuidanceContext(batch_index=torch.zeros(1, dtype=torch.long),
                                                    obs={"depth": np.zeros((96, 96), np.float32)}))
    assert local_occupancy(np.zeros((0, 3)), 1.0, 8, (0.1, 1.0)).sum() == 0
