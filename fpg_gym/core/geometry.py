"""Grid geometry for the Maze2D benchmark (pure numpy / scipy, no torch).

Conventions
-----------
* **Occupancy grids** are boolean arrays ``occupancy[row, col]`` of shape ``(G, G)``;
  ``True`` marks an obstacle cell, ``False`` a free cell.
* **Workspace.** The grid covers the normalised square ``[-1, 1]^2``. The *column* index
  runs along world ``x`` and the *row* index along world ``y`` (row 0 is at ``y = -1``,
  so an image drawn with row 0 on top shows ``y`` pointing down).
* **Cell-centred coordinates.** Cell ``(r, c)`` is the square
  ``[-1 + c*h, -1 + (c+1)*h] x [-1 + r*h, -1 + (r+1)*h]`` with side ``h = 2/G``; its
  centre is at ``x = -1 + (c + 0.5) * h``, ``y = -1 + (r + 0.5) * h``. This is exactly
  the convention of ``torch.nn.functional.grid_sample(..., align_corners=False)`` with a
  grid whose last axis is ``(x, y)``, so a TSDF produced here can be sampled in torch with
  the same world points (use ``padding_mode="border"`` to match :func:`bilinear_lookup`).
* **Points** are arrays whose last axis is ``(x, y)`` in world units; **cells** are integer
  arrays whose last axis is ``(row, col)``.
* **Map border.** Unless ``border=False`` is passed, the outside of the square counts as an
  obstacle wall: :func:`tsdf` and :func:`inflate` behave as if the grid were surrounded by
  one ring of obstacle cells, so clearance goes to zero at the edge of the workspace.

TSDF definition
---------------
:func:`tsdf` returns, for every cell centre ``p``, a signed clearance in world units::

    s(p) = +(d_obs(p) - h/2)    if the cell is free,
    s(p) = -(d_free(p) - h/2)   if the cell is an obstacle,

where ``d_obs`` (``d_free``) is the Euclidean distance from the cell centre to the nearest
obstacle (free) cell *centre*, as computed by ``scipy.ndimage.distance_transform_edt``.
Subtracting half a cell turns centre-to-centre distances into distances to the cell
boundary (exact along the grid axes), so ``s >= h/2 > 0`` in free space and
``s <= -h/2 < 0`` inside obstacles; bilinear interpolation of the grid (see
:func:`bilinear_lookup`) crosses zero on the boundary between a free cell and an adjacent
obstacle cell. Values are finally clipped to ``[-truncation, truncation]``. Larger values
mean more clearance; ``s(p) <= 0`` means collision.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence

import numpy as np
from scipy import ndimage

__all__ = [
    "DEFAULT_TRUNCATION",
    "astar",
    "bilinear_lookup",
    "cell_size",
    "cell_to_world",
    "inflate",
    "line_of_sight",
    "path_length",
    "resample_path",
    "shortcut_path",
    "tsdf",
    "world_to_cell",
    "world_to_grid",
]

#: Default TSDF truncation distance, in world units (the workspace is ``[-1, 1]^2``).
DEFAULT_TRUNCATION = 0.2

_SQRT2 = math.sqrt(2.0)


def cell_size(size: int) -> float:
    """Side length ``h = 2 / size`` of one grid cell in world units."""
    return 2.0 / float(size)


def _square_grid(grid: np.ndarray, name: str = "occupancy") -> np.ndarray:
    grid = np.asarray(grid)
    if grid.ndim != 2 or grid.shape[0] != grid.shape[1] or grid.shape[0] < 1:
        raise ValueError(f"{name} must be a square 2-D (G, G) array, got shape {grid.shape}")
    return grid


def world_to_grid(points: np.ndarray | Sequence[float], size: int) -> np.ndarray:
    """Continuous grid coordinates ``(row, col)`` of world points (cell centres are integers).

    Args:
        points: array ``(..., 2)`` of world ``(x, y)``.
        size: grid size ``G``.

    Returns:
        float64 array ``(..., 2)`` with ``row = (y + 1) * G / 2 - 0.5`` and
        ``col = (x + 1) * G / 2 - 0.5`` (not clamped).
    """
    p = np.asarray(points, dtype=np.float64)
    scale = size / 2.0
    return np.stack([(p[..., 1] + 1.0) * scale - 0.5, (p[..., 0] + 1.0) * scale - 0.5], axis=-1)


def world_to_cell(points: np.ndarray | Sequence[float], size: int) -> np.ndarray:
    """Integer cell ``(row, col)`` containing each world point ``(x, y)``.

    Points outside ``[-1, 1]^2`` are clamped to the nearest border cell; a point exactly on a
    cell boundary belongs to the cell with the larger index (except at ``+1``, which belongs
    to the last cell).

    Args:
        points: array ``(..., 2)`` of world ``(x, y)``.
        size: grid size ``G``.

    Returns:
        int64 array ``(..., 2)`` of ``(row, col)``.
    """
    p = np.asarray(points, dtype=np.float64)
    scale = size / 2.0
    col = np.floor((p[..., 0] + 1.0) * scale)
    row = np.floor((p[..., 1] + 1.0) * scale)
    cells = np.stack([row, col], axis=-1)
    return np.clip(cells, 0, size - 1).astype(np.int64)


def cell_to_world(cells: np.ndarray | Sequence[int], size: int) -> np.ndarray:
    """World ``(x, y)`` of the centre of each cell ``(row, col)``.

    Args:
        cells: array ``(..., 2)`` of ``(row, col)`` (integers, or floats for sub-cell
            positions in continuous grid coordinates).
        size: grid size ``G``.

    Returns:
        float64 array ``(..., 2)``: ``x = -1 + (col + 0.5) * h``, ``y = -1 + (row + 0.5) * h``.
    """
    c = np.asarray(cells, dtype=np.float64)
    h = cell_size(size)
    return np.stack([-1.0 + (c[..., 1] + 0.5) * h, -1.0 + (c[..., 0] + 0.5) * h], axis=-1)


def inflate(occupancy: np.ndarray, radius_cells: float, border: bool = True) -> np.ndarray:
    """Inflate obstacles by a disk of ``radius_cells`` cells (binary dilation).

    A cell becomes an obstacle if its centre lies within ``radius_cells`` (Euclidean, in
    cells) of the centre of an obstacle cell, i.e. a binary dilation with the disk structuring
    element ``{(dr, dc): dr**2 + dc**2 <= radius_cells**2}``. It is computed with a
    Euclidean distance transform, so large radii cost the same as small ones.

    Args:
        occupancy: bool ``(G, G)``, ``True`` = obstacle.
        radius_cells: inflation radius in cells (``>= 0``; 0 returns a copy).
        border: if True the map border is treated as an obstacle wall and inflated too.

    Returns:
        New bool ``(G, G)`` array.
    """
    occ = _square_grid(occupancy).astype(bool)
    radius_cells = float(radius_cells)
    if not math.isfinite(radius_cells) or radius_cells < 0:
        raise ValueError(f"radius_cells must be a finite number >= 0, got {radius_cells}")
    if radius_cells == 0:
        return occ.copy()
    grid = np.pad(occ, 1, constant_values=True) if border else occ
    if not grid.any():
        return occ.copy()
    dist = ndimage.distance_transform_edt(~grid)
    out = dist <= radius_cells + 1e-9
    if border:
        out = out[1:-1, 1:-1]
    return out | occ


def tsdf(
    occupancy: np.ndarray, truncation: float | None = DEFAULT_TRUNCATION, border: bool = True
) -> np.ndarray:
    """Truncated signed distance field of an occupancy grid, in world units.

    See the module docstring for the exact definition: positive clearance in free cells
    (``>= h/2``), non-positive (``<= -h/2``) inside obstacles, clipped to
    ``[-truncation, truncation]``.

    Args:
        occupancy: bool ``(G, G)``, ``True`` = obstacle.
        truncation: truncation distance in world units (``> 0``), or None for no truncation.
        border: if True (default) the outside of the map is an obstacle wall.

    Returns:
        float32 ``(G, G)`` array indexed like ``occupancy``.
    """
    occ = _square_grid(occupancy).astype(bool)
    if truncation is not None:
        truncation = float(truncation)
        if not math.isfinite(truncation) or truncation <= 0:
            raise ValueError(f"truncation must be a finite number > 0 or None, got {truncation}")
    size = occ.shape[0]
    h = cell_size(size)
    grid = np.pad(occ, 1, constant_values=True) if border else occ
    big = np.inf if truncation is None else truncation
    if grid.all():
        out = np.full(grid.shape, -big)
    elif not grid.any():
        out = np.full(grid.shape, big)
    else:
        d_obs = ndimage.distance_transform_edt(~grid)  # free cells: distance to obstacles
        d_free = ndimage.distance_transform_edt(grid)  # obstacle cells: distance to free
        out = np.where(grid, -(d_free - 0.5), d_obs - 0.5) * h
    if border:
        out = out[1:-1, 1:-1]
    if truncation is not None:
        out = np.clip(out, -truncation, truncation)
    return out.astype(np.float32)


def bilinear_lookup(grid: np.ndarray, points: np.ndarray | Sequence[float]) -> np.ndarray:
    """Bilinearly interpolate a cell-centred grid at world points.

    Matches ``grid_sample(align_corners=False, padding_mode="border")``: the value at a cell
    centre is the cell's value, values vary linearly between neighbouring centres, and
    points beyond the outermost centres (or outside ``[-1, 1]^2``) are clamped to the border.

    Args:
        grid: ``(R, C)`` array indexed ``[row, col]`` (``row`` along ``y``, ``col`` along
            ``x``), covering ``[-1, 1]^2``.
        points: ``(..., 2)`` world ``(x, y)``.

    Returns:
        float64 array of shape ``points.shape[:-1]``.
    """
    g = np.asarray(grid, dtype=np.float64)
    if g.ndim != 2:
        raise ValueError(f"grid must be 2-D, got shape {g.shape}")
    p = np.asarray(points, dtype=np.float64)
    if p.shape[-1:] != (2,):
        raise ValueError(f"points must have shape (..., 2), got {p.shape}")
    rows, cols = g.shape
    u = np.clip((p[..., 0] + 1.0) * (cols / 2.0) - 0.5, 0.0, cols - 1)
    v = np.clip((p[..., 1] + 1.0) * (rows / 2.0) - 0.5, 0.0, rows - 1)
    c0 = np.floor(u).astype(np.int64)
    r0 = np.floor(v).astype(np.int64)
    c1 = np.minimum(c0 + 1, cols - 1)
    r1 = np.minimum(r0 + 1, rows - 1)
    fu = u - c0
    fv = v - r0
    top = g[r0, c0] * (1.0 - fu) + g[r0, c1] * fu
    bot = g[r1, c0] * (1.0 - fu) + g[r1, c1] * fu
    return top * (1.0 - fv) + bot * fv


def astar(
    free_mask: np.ndarray,
    start_cell: Sequence[int],
    goal_cell: Sequence[int],
    diagonal: bool = True,
) -> list[tuple[int, int]] | None:
    """Shortest grid path with A* (heapq, octile heuristic).

    Moves go to the 4 (or, with ``diagonal``, 8) neighbouring cells with cost 1 (axis) or
    sqrt(2) (diagonal). A diagonal move is only allowed when both adjacent axis cells are
    free, so paths never cut an obstacle corner. The heuristic is admissible and consistent,
    so the returned path is optimal.

    Args:
        free_mask: bool ``(G, G)``, ``True`` = traversable.
        start_cell: ``(row, col)``.
        goal_cell: ``(row, col)``.
        diagonal: allow diagonal moves.

    Returns:
        List of ``(row, col)`` tuples from start to goal (both included), or None when the
        start or goal cell is blocked/out of range or the goal is unreachable.
    """
    free = _square_grid(free_mask, "free_mask").astype(bool)
    size = free.shape[0]
    sr, sc = int(start_cell[0]), int(start_cell[1])
    gr, gc = int(goal_cell[0]), int(goal_cell[1])
    for r, c in ((sr, sc), (gr, gc)):
        if not (0 <= r < size and 0 <= c < size) or not free[r, c]:
            return None
    if (sr, sc) == (gr, gc):
        return [(sr, sc)]

    width = size + 2  # padded with a blocked ring so no bounds checks are needed
    flat = np.pad(free, 1, constant_values=False).ravel().tolist()
    start = (sr + 1) * width + sc + 1
    goal = (gr + 1) * width + gc + 1
    axis_moves = (1, -1, width, -width)
    diag_moves = (
        (width + 1, width, 1),
        (width - 1, width, -1),
        (-width + 1, -width, 1),
        (-width - 1, -width, -1),
    )
    diag_extra = _SQRT2 - 2.0

    def heuristic(idx: int) -> float:
        dy = abs(idx // width - gr - 1)
        dx = abs(idx % width - gc - 1)
        if diagonal:
            return dx + dy + diag_extra * (dx if dx < dy else dy)
        return float(dx + dy)

    inf = math.inf
    g_score = [inf] * (width * width)
    parent = [-1] * (width * width)
    closed = bytearray(width * width)
    g_score[start] = 0.0
    heap: list[tuple[float, float, int]] = [(heuristic(start), 0.0, start)]
    push, pop = heapq.heappush, heapq.heappop
    while heap:
        _, g_cur, cur = pop(heap)
        if closed[cur]:
            continue
        if cur == goal:
            break
        closed[cur] = 1
        for move in axis_moves:
            nxt = cur + move
            if flat[nxt] and not closed[nxt]:
                ng = g_cur + 1.0
                if ng < g_score[nxt]:
                    g_score[nxt] = ng
                    parent[nxt] = cur
                    push(heap, (ng + heuristic(nxt), ng, nxt))
        if diagonal:
            for move, a, b in diag_moves:
                nxt = cur + move
                if flat[nxt] and flat[cur + a] and flat[cur + b] and not closed[nxt]:
                    ng = g_cur + _SQRT2
                    if ng < g_score[nxt]:
                        g_score[nxt] = ng
                        parent[nxt] = cur
                        push(heap, (ng + heuristic(nxt), ng, nxt))
    else:
        return None
    path = []
    node = goal
    while node != -1:
        path.append((node // width - 1, node % width - 1))
        node = parent[node]
    path.reverse()
    return path


def line_of_sight(
    free_mask: np.ndarray,
    p: np.ndarray | Sequence[float],
    q: np.ndarray | Sequence[float],
) -> bool:
    """Whether the straight segment between world points ``p`` and ``q`` stays in free cells.

    Exact grid traversal: every cell whose interior the segment crosses must be free. Where
    the segment passes through a grid vertex (e.g. a diagonal between cell centres), both cells
    beside that vertex must be free too, matching the no-corner-cutting rule of :func:`astar`.
    Segments with an endpoint outside ``[-1, 1]^2`` are blocked. A sub-segment of a free
    segment is always free.

    Args:
        free_mask: bool ``(G, G)``, ``True`` = traversable.
        p: world ``(x, y)``.
        q: world ``(x, y)``.
    """
    free = np.asarray(free_mask, dtype=bool)
    size = free.shape[0]
    p = np.asarray(p, dtype=np.float64).reshape(2)
    q = np.asarray(q, dtype=np.float64).reshape(2)
    if np.any(np.abs(p) > 1.0) or np.any(np.abs(q) > 1.0):
        return False
    a = (p + 1.0) * (size / 2.0)  # continuous (x, y) in cell units: cell c spans [c, c + 1)
    d = (q + 1.0) * (size / 2.0) - a
    if not d.any():
        c, r = np.minimum(np.floor(a).astype(np.int64), size - 1)
        return bool(free[r, c])
    ts = [np.array([0.0, 1.0])]
    for axis in range(2):
        if d[axis] != 0.0:
            lo, hi = sorted((a[axis], a[axis] + d[axis]))
            lines = np.arange(np.ceil(lo), np.floor(hi) + 1.0)
            ts.append((lines - a[axis]) / d[axis])
    t = np.unique(np.clip(np.concatenate(ts), 0.0, 1.0))
    mids = a + ((t[:-1] + t[1:]) * 0.5)[:, None] * d
    cells = np.minimum(np.floor(mids).astype(np.int64), size - 1)
    if not free[cells[:, 1], cells[:, 0]].all():
        return False
    if d[0] != 0.0 and d[1] != 0.0:  # grid vertices on the segment: check both side cells
        inner = t[1:-1]
        pts = a + inner[:, None] * d
        near = np.abs(pts - np.round(pts)).max(axis=1) < 1e-9
        if near.any():
            vx, vy = np.round(pts[near]).T.astype(np.int64)
            sx = np.where(d[0] > 0, vx, vx - 1)  # column entered after the vertex
            bx = np.where(d[0] > 0, vx - 1, vx)  # column before it
            sy = np.where(d[1] > 0, vy, vy - 1)
            by = np.where(d[1] > 0, vy - 1, vy)
            rows = np.concatenate([by, sy])
            cols = np.concatenate([sx, bx])
            ok = (rows >= 0) & (rows < size) & (cols >= 0) & (cols < size)
            if not ok.all() or not free[rows, cols].all():
                return False
    return True


def shortcut_path(free_mask: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Greedy line-of-sight shortcutting of a polyline (endpoints kept).

    From the current anchor the path is extended while the straight segment from the anchor
    to the next vertex stays free (:func:`line_of_sight`); when it does not, the previous
    vertex becomes the next anchor. Every returned segment is collision-free on
    ``free_mask`` provided the input segments are.

    Args:
        free_mask: bool ``(G, G)``, ``True`` = traversable.
        points: ``(K, 2)`` world polyline.

    Returns:
        ``(K', 2)`` float64 polyline with ``K' <= K``.
    """
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) <= 2:
        return pts.copy()
    out = [pts[0]]
    anchor = 0
    j = 2
    while j < len(pts):
        if not line_of_sight(free_mask, pts[anchor], pts[j]):
            anchor = j - 1
            out.append(pts[anchor])
        j += 1
    out.append(pts[-1])
    return np.asarray(out)


def project_onto_path(points: np.ndarray, cum: np.ndarray, progress: float, pos: np.ndarray,
                      lookahead: float = math.inf) -> tuple[float, float]:
    """Closest point to ``pos`` on a polyline at or after arc length ``progress``: ``(arc length, distance)``.

    ``points`` is ``(P, 2)`` with ``P >= 2`` and ``cum`` its cumulative arc lengths ``(P,)``. Only segments that
    start within ``lookahead`` of ``progress`` are searched (so a path folding back is not skipped). If none
    qualifies, the end of the path is returned.
    """
    a, b = points[:-1], points[1:]
    ab = b - a
    seg_len = np.hypot(*ab.T)
    safe = np.where(seg_len > 0, seg_len, 1.0)
    t = np.einsum("ij,ij->i", pos - a, ab) / (safe * safe)
    t_min = np.clip((progress - cum[:-1]) / safe, 0.0, 1.0)
    t = np.clip(t, t_min, 1.0)
    proj = a + t[:, None] * ab
    d = np.hypot(*(proj - pos).T)
    d = np.where(cum[1:] >= progress - 1e-12, d, np.inf)
    d = np.where(cum[:-1] <= progress + lookahead, d, np.inf)
    if not np.isfinite(d).any():
        return float(cum[-1]), float(np.hypot(*(points[-1] - pos)))
    k = int(np.argmin(d))
    return float(cum[k] + t[k] * seg_len[k]), float(d[k])


def path_length(points: np.ndarray | Sequence[Sequence[float]]) -> float:
    """Total Euclidean length of a polyline ``(K, 2)`` (0 for fewer than two points)."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or len(pts) < 2:
        return 0.0
    return float(np.hypot(*np.diff(pts, axis=0).T).sum())


def resample_path(points: np.ndarray | Sequence[Sequence[float]], horizon: int) -> np.ndarray:
    """Resample a polyline to exactly ``horizon`` points equally spaced in arc length.

    The first and last output points are exactly the first and last input points; the
    others lie on the input polyline at arc lengths ``k * L / (horizon - 1)``. A polyline of
    zero length yields ``horizon`` copies of its first point.

    Args:
        points: ``(K, 2)`` polyline with ``K >= 1``.
        horizon: number of output points (``>= 2``).

    Returns:
        float64 ``(horizon, 2)`` array.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 1:
        raise ValueError(f"points must have shape (K, 2) with K >= 1, got {pts.shape}")
    horizon = int(horizon)
    if horizon < 2:
        raise ValueError(f"horizon must be an integer >= 2, got {horizon}")
    seg = np.hypot(*np.diff(pts, axis=0).T)
    keep = np.concatenate([[True], seg > 0])
    pts_u = pts[keep]
    if len(pts_u) < 2:
        return np.repeat(pts[:1], horizon, axis=0)
    cum = np.concatenate([[0.0], np.cumsum(seg[seg > 0])])
    target = np.linspace(0.0, cum[-1], horizon)
    out = np.stack([np.interp(target, cum, pts_u[:, 0]), np.interp(target, cum, pts_u[:, 1])], 1)
    out[0] = pts[0]
    out[-1] = pts[-1]
    return out
