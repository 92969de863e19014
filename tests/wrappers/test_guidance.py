"""Guidance losses: bilinear TSDF lookup, gradients, composition."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from fpg_gym.wrappers import (
    GoalReachingLoss,
    GuidanceContext,
    PathLengthLoss,
    SmoothnessLoss,
    TSDFBarrierLoss,
    bilinear_sample,
)


def _grid(g=8, seed=0):
    return torch.as_tensor(np.random.default_rng(seed).normal(size=(1, g, g)))


def test_bilinear_at_cell_centres_and_between():
    grid = _grid()
    g = grid.shape[-1]
    centres = -1 + (torch.arange(g, dtype=torch.float64) + 0.5) * 2 / g
    r, c = 3, 5
    pt = torch.tensor([[[centres[c], centres[r]]]], dtype=torch.float64)
    assert torch.allclose(bilinear_sample(grid, pt)[0, 0], grid[0, r, c])
    mid = torch.tensor([[[(centres[c] + centres[c + 1]) / 2, centres[r]]]], dtype=torch.float64)
    assert torch.allclose(bilinear_sample(grid, mid)[0, 0], (grid[0, r, c] + grid[0, r, c + 1]) / 2)


def test_bilinear_gradient_matches_finite_differences():
    grid = _grid()
    pts = torch.tensor([[[0.13, -0.41], [0.52, 0.27]]], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda p: bilinear_sample(grid, p), (pts,), eps=1e-6, atol=1e-6)


def test_tsdf_barrier_penalises_low_clearance():
    g = 16
    tsdf = torch.full((g, g), 0.5, dtype=torch.float64)
    tsdf[:, : g // 2] = -0.1  # left half is "inside an obstacle"
    loss = TSDFBarrierLoss(tsdf=tsdf, margin=0.05, temperature=0.02)
    ctx = GuidanceContext(batch_index=torch.zeros(2, dtype=torch.long))
    left = torch.full((1, 4, 2), -0.5, dtype=torch.float64)
    right = torch.full((1, 4, 2), 0.5, dtype=torch.float64)
    values = loss(torch.cat([left, right]), ctx)
    assert values.shape == (2,) and values[0] > 10 * values[1]


def test_tsdf_loss_reads_per_env_grids_from_context():
    grids = np.stack([np.full((8, 8), 1.0), np.full((8, 8), -1.0)]).astype(np.float32)
    ctx = GuidanceContext(batch_index=torch.tensor([0, 0, 1, 1]), info=[{"tsdf": grids[0]}, {"tsdf": grids[1]}])
    values = TSDFBarrierLoss(margin=0.05)(torch.zeros(4, 3, 2), ctx)
    assert values[0] == values[1] and values[2] == values[3] and values[2] > values[0]
    with pytest.raises(KeyError, match="tsdf"):
        TSDFBarrierLoss()(torch.zeros(1, 3, 2), GuidanceContext(batch_index=torch.zeros(1, dtype=torch.long)))


def test_losses_compose_and_have_sensible_values():
    ctx = GuidanceContext(batch_index=torch.zeros(1, dtype=torch.long), obs={"desired_goal": np.array([[1.0, 0.0]])})
    straight = torch.stack([torch.linspace(0, 1, 5), torch.zeros(5)], -1)[None].double()
    assert GoalReachingLoss()(straight, ctx).item() == pytest.approx(0.0)
    assert PathLengthLoss()(straight, ctx).item() == pytest.approx(1.0, abs=1e-4)
    assert SmoothnessLoss()(straight, ctx).item() == pytest.approx(0.0, abs=1e-12)
    combined = GoalReachingLoss(goal=[0.0, 1.0]) + 2.0 * PathLengthLoss()
    assert combined(straight, ctx).item() == pytest.approx(2.0 + 2.0, abs=1e-3)
    deltas = torch.full((1, 4, 2), 0.25, dtype=torch.float64)
    cum = GoalReachingLoss(goal=[1.0, 1.0], cumulative=True)
    assert cum(deltas, ctx).item() == pytest.approx(0.0)
    with pytest.raises(ValueError, match="temperature"):
        TSDFBarrierLoss(temperature=0.0)
    with pytest.raises(ValueError, match="barrier"):
        TSDFBarrierLoss(barrier="cubic")


def test_tsdf_subsamples_see_a_wall_between_waypoints():
    g = 32
    tsdf = torch.full((g, g), 0.3, dtype=torch.float64)
    tsdf[:, 15:17] = -0.05  # a thin wall at x ~ 0
    ctx = GuidanceContext(batch_index=torch.zeros(1, dtype=torch.long))
    across = torch.tensor([[[-0.15, 0.0], [0.15, 0.0]]], dtype=torch.float64)
    at_waypoints = TSDFBarrierLoss(tsdf=tsdf, margin=0.05)(across, ctx)
    dense = TSDFBarrierLoss(tsdf=tsdf, margin=0.05, subsamples=3)(across, ctx)
    assert dense.item() > 5 * at_waypoints.item()
