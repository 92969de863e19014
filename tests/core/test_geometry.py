"""Tests for fpg_gym.core.geometry and fpg_gym.tasks.maze2d.maps."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from fpg_gym.core.geometry import (
    astar,
    bilinear_lookup,
    cell_size,
    cell_to_world,
    inflate,
    line_of_sight,
    path_length,
    resample_path,
    shortcut_path,
    tsdf,
    world_to_cell,
    world_to_grid,
)
from fpg_gym.tasks.maze2d.maps import MAP_STYLES, generate_map, sample_start_goal

G = 64
H_CELL = 2.0 / G


# --------------------------------------------------------------------------- coordinates
def test_cell_centres_follow_convention():
    centres = cell_to_world(np.array([[0, 0], [0, 3], [5, 0], [G - 1, G - 1]]), G)
    expected = np.array(
        [
            [-1 + 0.5 * H_CELL, -1 + 0.5 * H_CELL],
            [-1 + 3.5 * H_CELL, -1 + 0.5 * H_CELL],  # column 3 moves x
            [-1 + 0.5 * H_CELL, -1 + 5.5 * H_CELL],  # row 5 moves y
            [1 - 0.5 * H_CELL, 1 - 0.5 * H_CELL],
        ]
    )
    np.testing.assert_allclose(centres, expected)
    assert cell_size(G) == pytest.approx(H_CELL)


def test_world_cell_round_trip_and_clamping():
    rng = np.random.default_rng(0)
    cells = rng.integers(0, G, size=(200, 2))
    np.testing.assert_array_equal(world_to_cell(cell_to_world(cells, G), G), cells)
    # Any point inside a cell maps to it.
    jitter = rng.uniform(-0.49, 0.49, size=(200, 2))
    pts = cell_to_world(cells + jitter, G)
    np.testing.assert_array_equal(world_to_cell(pts, G), cells)
    np.testing.assert_allclose(world_to_grid(pts, G), cells + jitter, atol=1e-9)
    # Outside points clamp to border cells.
    clamped = world_to_cell([[-5.0, 3.0], [1.0, -1.0]], G)
    np.testing.assert_array_equal(clamped, [[G - 1, 0], [0, G - 1]])


# --------------------------------------------------------------------------- inflation
def _disk(radius: float) -> np.ndarray:
    k = int(math.ceil(radius))
    dr, dc = np.mgrid[-k : k + 1, -k : k + 1]
    return dr**2 + dc**2 <= radius**2


@pytest.mark.parametrize("radius", [1.0, 1.5, 2.0, 3.3])
def test_inflate_matches_disk_dilation(radius):
    occ = generate_map(3, G, "rectangles")
    expected = ndimage.binary_dilation(occ, structure=_disk(radius))
    np.testing.assert_array_equal(inflate(occ, radius, border=False), expected)
    with_border = inflate(occ, radius, border=True)
    padded = ndimage.binary_dilation(np.pad(occ, 1, constant_values=True), structure=_disk(radius))
    np.testing.assert_array_equal(with_border, padded[1:-1, 1:-1])
    assert with_border[0].all() and with_border[:, -1].all()  # border wall inflated


def test_inflate_zero_and_negative():
    occ = generate_map(1, G, "blobs")
    np.testing.assert_array_equal(inflate(occ, 0), occ)
    with pytest.raises(ValueError, match=">= 0"):
        inflate(occ, -1)


# --------------------------------------------------------------------------- A*
def _check_grid_path(path, free):
    for (r0, c0), (r1, c1) in zip(path[:-1], path[1:], strict=True):
        dr, dc = r1 - r0, c1 - c0
        assert max(abs(dr), abs(dc)) == 1, "path must move to an 8-neighbour each step"
        if dr and dc:  # no corner cutting
            assert free[r0 + dr, c0] and free[r0, c0 + dc]
    rows, cols = np.array(path).T
    assert free[rows, cols].all()


def test_astar_optimal_on_empty_grid():
    free = np.ones((16, 16), dtype=bool)
    path = astar(free, (1, 2), (10, 6))
    assert path[0] == (1, 2) and path[-1] == (10, 6)
    _check_grid_path(path, free)
    length = path_length(np.array(path, dtype=float))
    dx, dy = 4, 9
    assert length == pytest.approx(max(dx, dy) + (math.sqrt(2) - 1) * min(dx, dy))
    four = astar(free, (1, 2), (10, 6), diagonal=False)
    assert len(four) == dx + dy + 1


def test_astar_no_corner_cutting_and_unreachable():
    free = np.ones((5, 5), dtype=bool)
    free[1, 2] = free[2, 1] = False  # diagonal gap between (1,1) and (2,2)
    path = astar(free, (1, 1), (2, 2))
    _check_grid_path(path, free)
    assert len(path) > 2  # must go around, not squeeze through the corner
    wall = np.ones((8, 8), dtype=bool)
    wall[:, 4] = False
    assert astar(wall, (0, 0), (0, 7)) is None
    assert astar(wall, (0, 4), (0, 7)) is None  # blocked start
    assert astar(wall, (0, 0), (9, 0)) is None  # out of range
    assert astar(wall, (2, 2), (2, 2)) == [(2, 2)]


@pytest.mark.parametrize("style", ["rectangles", "blobs", "corridors"])
def test_astar_paths_collision_free_on_inflated_grid(style):
    for seed in range(6):
        occ = generate_map(seed, G, style)
        rng = np.random.default_rng(seed)
        start, goal = sample_start_goal(occ, rng, inflation=0.06)
        free = ~inflate(occ, 0.06 / H_CELL)
        s_cell, g_cell = (tuple(int(v) for v in world_to_cell(p, G)) for p in (start, goal))
        path = astar(free, s_cell, g_cell)
        assert path is not None, "sampled start/goal must be A*-reachable"
        assert path[0] == s_cell and path[-1] == g_cell
        _check_grid_path(path, free)
        inner = cell_to_world(np.array(path[1:-1]).reshape(-1, 2), G)
        pts = np.concatenate([[start], inner, [goal]])
        smooth = shortcut_path(free, pts)
        assert len(smooth) <= len(pts)
        assert path_length(smooth) <= path_length(pts) + 1e-9
        for p, q in zip(smooth[:-1], smooth[1:], strict=True):
            assert line_of_sight(free, p, q)


def test_line_of_sight():
    free = np.ones((G, G), dtype=bool)
    free[:, 32] = False
    assert line_of_sight(free, (-0.5, -0.5), (-0.5, 0.5))
    assert not line_of_sight(free, (-0.5, 0.0), (0.5, 0.0))
    assert not line_of_sight(free, (0.5, 0.0), (1.5, 0.0))  # leaves the workspace
    assert line_of_sight(free, (0.5, 0.0), (0.5, 0.0))
    # Exact traversal: a segment clipping the corner of a blocked cell is blocked.
    one = np.ones((8, 8), dtype=bool)
    one[4, 4] = False  # spans x, y in [0, 0.25)
    assert not line_of_sight(one, (-0.05, 0.2), (0.1, 0.3))  # nips the cell's corner region
    assert line_of_sight(one, (-0.05, 0.2), (-0.01, 0.3))
    # Through a grid vertex diagonally: both side cells must be free (no corner cutting).
    diag = np.ones((8, 8), dtype=bool)
    diag[3, 4] = False
    c33, c44 = cell_to_world(np.array([[3, 3], [4, 4]]), 8)
    assert not line_of_sight(diag, c33, c44)
    assert line_of_sight(np.ones((8, 8), bool), c33, c44)
    # Sub-segments of a free segment are free.
    occ = generate_map(2, G, "blobs")
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(300):
        p, q = rng.uniform(-0.99, 0.99, size=(2, 2))
        if line_of_sight(~occ, p, q):
            checked += 1
            t0, t1 = np.sort(rng.uniform(0, 1, 2))
            assert line_of_sight(~occ, p + t0 * (q - p), p + t1 * (q - p))
    assert checked > 20


# --------------------------------------------------------------------------- TSDF
@pytest.mark.parametrize("style", ["rectangles", "blobs", "corridors"])
def test_tsdf_sign_and_truncation(style):
    for seed in range(4):
        occ = generate_map(seed, G, style)
        field = tsdf(occ, truncation=0.2)
        assert field.dtype == np.float32 and field.shape == (G, G)
        assert (field[~occ] > 0).all(), "free cells must have positive clearance"
        assert (field[occ] <= 0).all(), "obstacle cells must be non-positive"
        assert field.max() <= 0.2 + 1e-7 and field.min() >= -0.2 - 1e-7


def test_tsdf_values_single_obstacle_and_border():
    occ = np.zeros((G, G), dtype=bool)
    occ[20:24, 30:34] = True
    field = tsdf(occ, truncation=None)
    h = H_CELL
    assert field[20, 29] == pytest.approx(0.5 * h)  # axis neighbour of the block
    assert field[20, 27] == pytest.approx(2.5 * h)
    assert field[19, 29] == pytest.approx((math.sqrt(2) - 0.5) * h)  # diagonal neighbour
    assert field[20, 30] == pytest.approx(-0.5 * h)  # obstacle edge cell
    assert field[21, 31] == pytest.approx(-1.5 * h)  # one cell deeper
    # Map border acts as a wall: the corner cell is half a cell from the edge.
    assert field[0, 0] == pytest.approx(0.5 * h)
    assert field[G // 2, 5] == pytest.approx(5.5 * h)
    no_border = tsdf(occ, truncation=None, border=False)
    assert no_border[0, 0] > field[0, 0]
    # Bilinear interpolation crosses zero on the free/obstacle boundary.
    boundary = np.array([-1 + 30 * h, -1 + 21.5 * h])  # x on the left face of the block
    assert abs(bilinear_lookup(field, boundary)) < 1e-6
    np.testing.assert_array_equal(tsdf(occ, 0.05), np.clip(field, -0.05, 0.05))


def test_tsdf_degenerate_grids():
    assert (tsdf(np.ones((8, 8), bool)) == -0.2).all()
    free = tsdf(np.zeros((8, 8), bool))
    assert (free > 0).all() and free.max() == pytest.approx(0.2)
    with pytest.raises(ValueError, match="square"):
        tsdf(np.zeros((4, 5), bool))
    with pytest.raises(ValueError, match="truncation"):
        tsdf(np.zeros((8, 8), bool), truncation=0.0)


# --------------------------------------------------------------------------- bilinear
def test_bilinear_exact_at_centres_and_linear_between():
    rng = np.random.default_rng(1)
    grid = rng.normal(size=(G, G))
    cells = rng.integers(0, G, size=(100, 2))
    at_centres = bilinear_lookup(grid, cell_to_world(cells, G))
    np.testing.assert_allclose(at_centres, grid[cells[:, 0], cells[:, 1]])
    # Linear between horizontally / vertically adjacent centres.
    r, c = 10, 20
    p0, p1 = cell_to_world(np.array([[r, c], [r, c + 1]]), G)
    for t in (0.1, 0.25, 0.5, 0.9):
        expected = (1 - t) * grid[r, c] + t * grid[r, c + 1]
        assert bilinear_lookup(grid, p0 + t * (p1 - p0)) == pytest.approx(expected)
    q1 = cell_to_world(np.array([r + 1, c]), G)
    mid = bilinear_lookup(grid, 0.5 * (p0 + q1))
    assert mid == pytest.approx(0.5 * (grid[r, c] + grid[r + 1, c]))
    # Cell corner: mean of the four surrounding centres.
    corner = p0 + 0.5 * H_CELL
    assert bilinear_lookup(grid, corner) == pytest.approx(grid[r : r + 2, c : c + 2].mean())
    # Clamped at the border.
    assert bilinear_lookup(grid, [-1.0, -1.0]) == pytest.approx(grid[0, 0])
    assert bilinear_lookup(grid, [3.0, -7.0]) == pytest.approx(grid[0, G - 1])
    assert bilinear_lookup(grid, np.zeros((3, 4, 2))).shape == (3, 4)


def test_bilinear_matches_torch_grid_sample():
    import torch

    rng = np.random.default_rng(2)
    grid = tsdf(generate_map(5, G))
    pts = rng.uniform(-1.1, 1.1, size=(500, 2))
    ref = torch.nn.functional.grid_sample(
        torch.as_tensor(grid, dtype=torch.float64)[None, None],
        torch.as_tensor(pts)[None, :, None, :],
        mode="bilinear",
        padding_mode="border",
        align_corners=False,
    )[0, 0, :, 0].numpy()
    np.testing.assert_allclose(bilinear_lookup(grid, pts), ref, atol=1e-6)


# --------------------------------------------------------------------------- resampling
def test_resample_path_endpoints_and_spacing():
    pts = np.array([[-0.9, -0.9], [0.5, -0.9], [0.5, 0.7], [0.6, 0.8]])
    total = path_length(pts)
    assert total == pytest.approx(1.4 + 1.6 + math.sqrt(0.02))
    for horizon in (2, 5, 32, 100):
        out = resample_path(pts, horizon)
        assert out.shape == (horizon, 2)
        np.testing.assert_array_equal(out[0], pts[0])
        np.testing.assert_array_equal(out[-1], pts[-1])
        chords = np.hypot(*np.diff(out, axis=0).T)
        spacing = total / (horizon - 1)
        assert chords.max() <= spacing + 1e-9  # chords never exceed the arc spacing
        if horizon >= 5:
            # Near-uniform: only the chords spanning a corner are shorter (>= spacing/sqrt2).
            assert chords.min() >= spacing / math.sqrt(2) - 1e-9
        if horizon >= 32:  # most chords lie on straight pieces and equal the arc spacing
            assert np.median(chords) == pytest.approx(spacing, rel=1e-6)


def test_resample_path_degenerate_and_errors():
    same = resample_path(np.array([[0.1, 0.2], [0.1, 0.2]]), 4)
    np.testing.assert_array_equal(same, np.tile([0.1, 0.2], (4, 1)))
    dup = resample_path(np.array([[0, 0], [0, 0], [1, 0]], dtype=float), 3)
    np.testing.assert_allclose(dup, [[0, 0], [0.5, 0], [1, 0]])
    with pytest.raises(ValueError, match="horizon"):
        resample_path(np.zeros((3, 2)), 1)
    with pytest.raises(ValueError, match=r"\(K, 2\)"):
        resample_path(np.zeros((3, 3)), 4)
    assert path_length(np.zeros((1, 2))) == 0.0


# --------------------------------------------------------------------------- maps
@pytest.mark.parametrize("style", MAP_STYLES)
def test_generate_map_deterministic_and_sane(style):
    a = generate_map(7, G, style)
    b = generate_map(7, G, style)
    np.testing.assert_array_equal(a, b)
    assert a.dtype == bool and a.shape == (G, G)
    assert 0.02 < a.mean() < 0.5
    others = [generate_map(s, G, style) for s in range(8, 12)]
    assert any((o != a).any() for o in others)


def test_generate_map_other_sizes_and_errors():
    for size in (8, 32, 100):
        assert generate_map(0, size, "corridors").shape == (size, size)
    with pytest.raises(ValueError, match="style"):
        generate_map(0, G, "caves")
    with pytest.raises(ValueError, match="seed"):
        generate_map(-1, G)


def test_sample_start_goal_reachable_and_separated():
    for seed in range(20):
        occ = generate_map(seed, G)
        kw = {"min_separation": 0.8, "inflation": 0.06}
        s, g = sample_start_goal(occ, np.random.default_rng(seed), **kw)
        free = ~inflate(occ, 0.06 / H_CELL)
        sc, gc = (tuple(world_to_cell(p, G)) for p in (s, g))
        assert free[sc] and free[gc]
        assert astar(free, sc, gc) is not None
        assert np.hypot(*(s - g)) >= 0.8 - 0.5 * H_CELL * math.sqrt(2)
        s2, g2 = sample_start_goal(occ, np.random.default_rng(seed), **kw)
        np.testing.assert_array_equal(s, s2)
        np.testing.assert_array_equal(g, g2)


def test_sample_start_goal_errors():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="no free cell"):
        sample_start_goal(np.ones((G, G), bool), rng)
    split = np.zeros((G, G), bool)
    split[:, 30:34] = True
    with pytest.raises(ValueError, match="not reachable"):
        sample_start_goal(split, rng, start=(-0.5, 0.0), goal=(0.5, 0.0))
    with pytest.raises(ValueError, match="inside an obstacle"):
        sample_start_goal(split, rng, start=(0.0, 0.0))
    with pytest.raises(ValueError, match="outside the workspace"):
        sample_start_goal(split, rng, goal=(1.5, 0.0))
    # A fixed start gets a goal on its own side of the wall.
    s, g = sample_start_goal(split, rng, start=(-0.5, 0.0))
    assert g[0] < -1 + 30 * H_CELL
