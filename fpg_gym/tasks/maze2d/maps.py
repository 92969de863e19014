"""Procedural Maze2D maps and start/goal sampling.

Every map is a boolean occupancy grid ``occupancy[row, col]`` (``True`` = obstacle) covering
the workspace ``[-1, 1]^2``; see :mod:`fpg_gym.core.geometry` for the coordinate conventions.
Maps are a pure function of ``(seed, size, style)``: :func:`generate_map` draws everything from
``np.random.default_rng(seed)``.

Styles
------
``"rectangles"``
    Random axis-aligned rectangles (obstacle fraction capped near 35 %).
``"blobs"``
    Random rotated ellipses (obstacle fraction capped near 35 %).
``"corridors"``
    A perfect maze carved by randomized depth-first search on a coarse ``n x n`` grid
    (``n`` in 4..6), scaled up with thin walls and wide corridors; a few extra walls are
    knocked down so that the maze has loops.
``"mixed"``
    One of the three styles above, chosen uniformly by the same seeded generator.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence

import numpy as np
from scipy import ndimage

from fpg_gym.core.geometry import cell_size, cell_to_world, inflate, world_to_cell

__all__ = [
    "DEFAULT_INFLATION",
    "DEFAULT_MIN_SEPARATION",
    "MAP_STYLES",
    "generate_map",
    "sample_start_goal",
]

logger = logging.getLogger(__name__)

#: Map styles accepted by :func:`generate_map`.
MAP_STYLES: tuple[str, ...] = ("mixed", "rectangles", "blobs", "corridors")
_BASE_STYLES = ("rectangles", "blobs", "corridors")

#: Default obstacle inflation radius for planning and start/goal sampling (world units).
DEFAULT_INFLATION = 0.06
#: Default minimum straight-line distance between start and goal (world units).
DEFAULT_MIN_SEPARATION = 0.8

_MAX_OBSTACLE_FRACTION = 0.35


def generate_map(seed: int, size: int = 64, style: str = "mixed") -> np.ndarray:
    """Generate an occupancy grid deterministically from ``seed``.

    Args:
        seed: non-negative integer seed (``np.random.default_rng(seed)``).
        size: grid size ``G`` (``>= 8``).
        style: one of :data:`MAP_STYLES`.

    Returns:
        bool ``(size, size)`` array, ``True`` = obstacle.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 8:
        raise ValueError(f"size must be an integer >= 8, got {size!r}")
    if style not in MAP_STYLES:
        raise ValueError(f"style must be one of {MAP_STYLES}, got {style!r}")
    rng = np.random.default_rng(int(seed))
    size = int(size)
    if style == "mixed":
        style = _BASE_STYLES[int(rng.integers(len(_BASE_STYLES)))]
    if style == "rectangles":
        return _rectangles(rng, size)
    if style == "blobs":
        return _blobs(rng, size)
    return _corridors(rng, size)


def _rectangles(rng: np.random.Generator, size: int) -> np.ndarray:
    occ = np.zeros((size, size), dtype=bool)
    n = int(rng.integers(8, 17))
    lo, hi = max(2, round(0.06 * size)), max(3, round(0.25 * size))
    for _ in range(n):
        h, w = (int(v) for v in rng.integers(lo, hi + 1, size=2))
        r = int(rng.integers(0, size - h + 1))
        c = int(rng.integers(0, size - w + 1))
        trial = occ.copy()
        trial[r : r + h, c : c + w] = True
        if trial.mean() > _MAX_OBSTACLE_FRACTION:
            continue
        occ = trial
    return occ


def _blobs(rng: np.random.Generator, size: int) -> np.ndarray:
    occ = np.zeros((size, size), dtype=bool)
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float64) + 0.5
    n = int(rng.integers(7, 15))
    for _ in range(n):
        cy, cx = rng.uniform(0, size, size=2)
        a, b = rng.uniform(0.04 * size, 0.13 * size, size=2)
        theta = rng.uniform(0, np.pi)
        ct, st = math.cos(theta), math.sin(theta)
        dx, dy = xx - cx, yy - cy
        u = (ct * dx + st * dy) / a
        v = (-st * dx + ct * dy) / b
        trial = occ | (u * u + v * v <= 1.0)
        if trial.mean() > _MAX_OBSTACLE_FRACTION:
            continue
        occ = trial
    return occ


def _segments(total: int, n: int, wall: int) -> np.ndarray:
    """Block index (0..2n-2) of each pixel along one axis: even = corridor, odd = wall."""
    corridor_total = total - (n - 1) * wall
    base, extra = divmod(corridor_total, n)
    widths = []
    for k in range(n):
        widths.append(base + (1 if k < extra else 0))
        if k < n - 1:
            widths.append(wall)
    return np.repeat(np.arange(2 * n - 1), widths)


def _corridors(rng: np.random.Generator, size: int) -> np.ndarray:
    n = int(rng.integers(4, 7))
    wall = max(1, round(size / 32))
    if size - (n - 1) * wall < 2 * n:
        n = max(2, (size + wall) // (2 + wall))
    blocks = np.ones((2 * n - 1, 2 * n - 1), dtype=bool)
    blocks[::2, ::2] = False
    visited = np.zeros((n, n), dtype=bool)
    start = (int(rng.integers(n)), int(rng.integers(n)))
    stack = [start]
    visited[start] = True
    moves = ((0, 1), (1, 0), (0, -1), (-1, 0))
    while stack:
        i, j = stack[-1]
        options = [
            (i + di, j + dj)
            for di, dj in moves
            if 0 <= i + di < n and 0 <= j + dj < n and not visited[i + di, j + dj]
        ]
        if not options:
            stack.pop()
            continue
        ni, nj = options[int(rng.integers(len(options)))]
        blocks[i + ni, j + nj] = False  # wall between (i, j) and (ni, nj) in block coords
        visited[ni, nj] = True
        stack.append((ni, nj))
    # Braid: knock down some remaining walls so the maze has loops.
    walls = [
        (r, c)
        for r in range(2 * n - 1)
        for c in range(2 * n - 1)
        if (r + c) % 2 == 1 and blocks[r, c]
    ]
    for r, c in walls:
        if rng.random() < 0.15:
            blocks[r, c] = False
    seg = _segments(size, n, wall)
    return blocks[np.ix_(seg, seg)].copy()


def _point_in_free_cell(
    point: Sequence[float], occupancy: np.ndarray, name: str
) -> tuple[np.ndarray, tuple[int, int]]:
    p = np.asarray(point, dtype=np.float64)
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must be a finite (x, y) pair, got {point!r}")
    if np.any(np.abs(p) > 1.0):
        raise ValueError(f"{name} {tuple(p.tolist())} lies outside the workspace [-1, 1]^2")
    r, c = (int(v) for v in world_to_cell(p, occupancy.shape[0]))
    if occupancy[r, c]:
        raise ValueError(f"{name} {tuple(p.tolist())} lies inside an obstacle (cell {r}, {c})")
    return p, (r, c)


def sample_start_goal(
    occupancy: np.ndarray,
    rng: np.random.Generator,
    min_separation: float = DEFAULT_MIN_SEPARATION,
    inflation: float = DEFAULT_INFLATION,
    start: Sequence[float] | None = None,
    goal: Sequence[float] | None = None,
    jitter: float = 0.25,
) -> tuple[np.ndarray, np.ndarray]:
    """Sample a start and a goal that are reachable from each other.

    Sampled points lie in cells that are free after inflating the obstacles by ``inflation``
    (world units; border included, see :func:`fpg_gym.core.geometry.inflate`), in the same
    4-connected component of that inflated free space, which is exactly the set of cells A*
    (8-connected, no corner cutting) can reach. A point is a cell centre plus a uniform jitter
    of ``+-jitter`` cells. The goal is at least ``min_separation`` away from the start when
    the component allows it; otherwise the farthest cell of the component is used. If the
    inflation leaves no free cell, the raw free space is used instead.

    ``start`` and/or ``goal`` may be given to fix them: a given point must lie in a free cell
    of the raw map and, if both are given, in the same connected free region; the missing
    one is sampled among the (inflated-free, else free) cells reachable from the given one.

    Args:
        occupancy: bool ``(G, G)``, ``True`` = obstacle.
        rng: numpy generator used for all random choices.
        min_separation: desired minimum start-goal distance (world units).
        inflation: obstacle inflation radius (world units).
        start: optional fixed start ``(x, y)``.
        goal: optional fixed goal ``(x, y)``.
        jitter: half-width of the uniform jitter around cell centres, in cells (``< 0.5``).

    Returns:
        ``(start, goal)``, two float64 arrays of shape ``(2,)``.

    Raises:
        ValueError: if the map has no free cell, a given point is outside the workspace,
            in an obstacle, or not reachable, or no reachable counterpart exists.
    """
    occ = np.asarray(occupancy, dtype=bool)
    if occ.ndim != 2 or occ.shape[0] != occ.shape[1]:
        raise ValueError(f"occupancy must be a square (G, G) array, got shape {occ.shape}")
    size = occ.shape[0]
    h = cell_size(size)
    free = ~occ
    if not free.any():
        raise ValueError("map has no free cell: cannot place a start and a goal")

    candidates = ~inflate(occ, inflation / h) if inflation > 0 else free.copy()
    if not candidates.any():
        logger.debug("inflation %.3f leaves no free cell; sampling in raw free space", inflation)
        candidates = free.copy()

    def to_point(cell: np.ndarray) -> np.ndarray:
        offset = rng.uniform(-jitter, jitter, size=2)
        return cell_to_world(cell.astype(np.float64) + offset, size)

    if start is not None or goal is not None:
        raw_labels, _ = ndimage.label(free)
        fixed = {}
        for name, point in (("start", start), ("goal", goal)):
            if point is not None:
                fixed[name] = _point_in_free_cell(point, occ, name)
        if len(fixed) == 2:
            (s, s_cell), (g, g_cell) = fixed["start"], fixed["goal"]
            if raw_labels[s_cell] != raw_labels[g_cell]:
                raise ValueError(
                    f"goal {tuple(g.tolist())} is not reachable from start {tuple(s.tolist())}"
                )
            return s, g
        name, (p, p_cell) = next(iter(fixed.items()))
        region = raw_labels == raw_labels[p_cell]
        pool = candidates & region
        pool[p_cell] = False
        if not pool.any():
            pool = region.copy()
            pool[p_cell] = False
        if not pool.any():
            raise ValueError(f"no free cell is reachable from the given {name} {tuple(p.tolist())}")
        cells = np.argwhere(pool)
        q = to_point(_pick_far(cells, cell_to_world(cells, size), p, min_separation, rng))
        return (p, q) if name == "start" else (q, p)

    labels, _ = ndimage.label(candidates)
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    usable = sizes[labels] >= 2
    if not usable.any():
        raise ValueError("map has no two connected free cells: cannot place a start and a goal")
    all_cells = np.argwhere(usable)
    s_cell = all_cells[int(rng.integers(len(all_cells)))]
    comp = np.argwhere(labels == labels[tuple(s_cell)])
    comp_world = cell_to_world(comp, size)
    for _ in range(10):
        s_world = cell_to_world(s_cell, size)
        d = np.hypot(*(comp_world - s_world).T)
        if (d >= min_separation).any():
            break
        s_cell = all_cells[int(rng.integers(len(all_cells)))]
        comp = np.argwhere(labels == labels[tuple(s_cell)])
        comp_world = cell_to_world(comp, size)
    s_world = cell_to_world(s_cell, size)
    g_cell = _pick_far(comp, comp_world, s_world, min_separation, rng)
    if tuple(g_cell) == tuple(s_cell):  # component of size >= 2 always has another cell
        g_cell = comp[int(np.argmax(np.hypot(*(comp_world - s_world).T)))]
    return to_point(s_cell), to_point(g_cell)


def _pick_far(
    cells: np.ndarray,
    world: np.ndarray,
    origin: np.ndarray,
    min_separation: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """A random cell at least ``min_separation`` from ``origin``, else the farthest one."""
    d = np.hypot(*(world - origin).T)
    far = np.flatnonzero(d >= min_separation)
    if len(far):
        return cells[far[int(rng.integers(len(far)))]]
    logger.debug("no cell at distance >= %.3f; using the farthest reachable cell", min_separation)
    return cells[int(np.argmax(d))]
