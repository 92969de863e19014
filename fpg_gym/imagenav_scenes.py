"""Procedural scenes, the robot's kinematics, the egocentric camera and the fixed route suite of ``fpg/ImageNav-v0``.

Scenes
------
A :class:`Scene` is a square floor of side ``size`` metres centred on the world origin
(``x, y in [-size/2, size/2]``), bounded by walls, with axis-aligned box obstacles (walls, furniture, buildings)
and vertical cylinders (trees, pillars). Two procedural generators, seeded, build them (:func:`make_scene`):

* ``"open"`` (16 m x 16 m): an outdoor-like yard: low perimeter fence (a different colour on each side), a few
  building-sized boxes with brick / window / stripe textures, trees and hedges, a patchwork of ground textures
  (grass, asphalt, paving) and sky above.
* ``"indoor"`` (12 m x 12 m): a flat cut into rooms and corridors by a binary space partition; every wall has one
  door (1.1 m), every wall *face* takes the colour and pattern of the room it faces, every room has its own floor
  pattern, and rooms hold 1-3 pieces of furniture (tables, shelves, crates, pillars) kept clear of the doors.

Appearance comes from procedural textures: a 256 x 256 atlas of 8 x 8 tiles (two colours x a pattern: stripes,
bricks, checker, dots, windows, ...; tile ``u`` repeats every metre along a face) for the obstacles, and one floor
image per scene (32 px per metre). The geometry is merged into three pybullet bodies (floor, obstacles, nothing
else), subdivided into quads of at most 0.25 m, because TinyRenderer does not clip triangles at the camera's near
plane (large triangles that reach behind the camera are drawn wrongly or not at all).

Geometry for planning uses :mod:`fpg_gym.geometry` on the scene's occupancy grid (cell :data:`CELL` = 0.1 m,
``G = size / CELL``): world metres map to the normalised square by ``p / (size / 2)``. Collision checks are exact
2-D tests of the robot's disk against the boxes and cylinders (:meth:`Scene.clearance`), not grid look-ups.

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

Routes
------
:data:`ROUTE_SUITE` ``"v0"``: the fixed routes of :data:`SUITE_ROUTES` (start and goal poses), in the fixed suite
scenes of :data:`SUITE_SCENES`: ``"open-{s}-{r}"`` (3 scenes x 3 routes) and ``"indoor-{s}-{r}"`` (5 x 2).
Training scenes for data collection are ``"train-open-{k}"`` / ``"train-indoor-{k}"``, whose generator seeds
(``TRAIN_SEED_OFFSET + k``) are disjoint from the suite's.
"""

from __future__ import annotations

import atexit
import functools
import hashlib
import logging
import math
import os
import re
import shutil
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fpg_gym import geometry

__all__ = [
    "CELL",
    "DT",
    "PLAN_INFLATION",
    "ROBOT_RADIUS",
    "ROUTE_SUITE",
    "SCENE_KINDS",
    "SUBSTEPS",
    "SUITE_ROUTES",
    "SUITE_SCENES",
    "TRAIN_SEED_OFFSET",
    "V_MAX",
    "W_MAX",
    "Camera",
    "Route",
    "Scene",
    "SceneRenderer",
    "bench_render",
    "get_route",
    "get_scene",
    "list_routes",
    "list_scenes",
    "make_scene",
    "sample_route",
    "track_waypoint",
    "waypoint_velocity",
]

logger = logging.getLogger(__name__)

ROUTE_SUITE = "v0"
SCENE_KINDS: tuple[str, ...] = ("open", "indoor")
CELL = 0.1  # planning grid resolution (m)
ROBOT_RADIUS = 0.18  # m
PLAN_INFLATION = 0.35  # m, obstacle inflation of the planning grid (robot radius + margin)
DT = 0.25  # s, one env step
V_MAX = 0.5  # m/s
W_MAX = 1.5  # rad/s
SUBSTEPS = 5
TRAIN_SEED_OFFSET = 10_000
_SIZES = {"open": 16.0, "indoor": 12.0}
_SUITE_SEED_BASE = {"open": 100, "indoor": 200}
_N_SUITE_SCENES = {"open": 3, "indoor": 5}
_SEG = 0.25  # max quad size of the render meshes (m)
_TILE = 32
_ATLAS_TILES = 8
_FLOOR_PX_PER_M = 32


# ================================================================================================ textures
def _hsv(h: float, s: float, v: float) -> np.ndarray:
    i = int(h * 6.0) % 6
    f = h * 6.0 - int(h * 6.0)
    p, q, t = v * (1 - s), v * (1 - f * s), v * (1 - (1 - f) * s)
    rgb = [(v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q)][i]
    return np.array(rgb) * 255.0


_WALL_PATTERNS = ("solid", "vstripes", "hstripes", "bricks", "checker", "diagonal", "dots", "windows", "wainscot")


def _pattern_tile(kind: str, c1: np.ndarray, c2: np.ndarray, rng: np.random.Generator, n: int = _TILE) -> np.ndarray:
    """An ``(n, n, 3)`` uint8 tile: ``c1`` background, ``c2`` pattern (row 0 = top of the face)."""
    yy, xx = np.mgrid[0:n, 0:n]
    if kind == "solid":
        mask = np.zeros((n, n), bool)
    elif kind == "vstripes":
        w = int(rng.integers(3, 8))
        mask = (xx // w) % 2 == 0
    elif kind == "hstripes":
        w = int(rng.integers(3, 8))
        mask = (yy // w) % 2 == 0
    elif kind == "bricks":
        bh = 6
        off = ((yy // bh) % 2) * 8
        mask = (yy % bh == 0) | ((xx + off) % 16 == 0)
    elif kind == "checker":
        w = int(rng.choice([4, 8, 16]))
        mask = ((xx // w) + (yy // w)) % 2 == 0
    elif kind == "diagonal":
        w = int(rng.choice([8, 16]))
        mask = ((xx + yy) % w) < w // 3
    elif kind == "dots":
        mask = ((xx % 8 - 4) ** 2 + (yy % 8 - 4) ** 2) <= 4
    elif kind == "windows":
        mask = ((xx % 16) > 3) & ((xx % 16) < 13) & ((yy % 16) > 3) & ((yy % 16) < 12)
    elif kind == "wainscot":
        mask = yy > int(n * 0.6)
    else:  # pragma: no cover - internal
        raise ValueError(kind)
    img = np.where(mask[..., None], c2, c1)
    img = img + rng.normal(0.0, 6.0, size=img.shape)  # a little grain
    return np.clip(img, 0, 255).astype(np.uint8)


def _random_colours(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    h = float(rng.uniform())
    c1 = _hsv(h, float(rng.uniform(0.25, 0.8)), float(rng.uniform(0.45, 0.95)))
    h2 = (h + float(rng.choice([0.0, 0.08, 0.5]))) % 1.0
    c2 = _hsv(h2, float(rng.uniform(0.2, 0.9)), float(rng.uniform(0.15, 0.6)))
    return c1, c2


_FLOOR_PATTERNS = {
    "indoor": ("planks", "tiles", "carpet", "checker"),
    "open": ("grass", "asphalt", "paving", "gravel"),
}


def _floor_patch(kind: str, w: int, h: int, rng: np.random.Generator) -> np.ndarray:
    """``(h, w, 3)`` uint8 floor texture for one region (``_FLOOR_PX_PER_M`` px per metre)."""
    yy, xx = np.mgrid[0:h, 0:w]
    m = _FLOOR_PX_PER_M
    if kind == "planks":
        base = _hsv(float(rng.uniform(0.05, 0.11)), float(rng.uniform(0.4, 0.7)), float(rng.uniform(0.45, 0.8)))
        lines = (yy % (m // 4) == 0) | (((xx + (yy // (m // 4)) * 11) % m) == 0)
        img = np.where(lines[..., None], base * 0.6, base)
    elif kind == "tiles":
        base = _hsv(float(rng.uniform()), float(rng.uniform(0.05, 0.3)), float(rng.uniform(0.7, 0.95)))
        lines = (xx % (m // 2) == 0) | (yy % (m // 2) == 0)
        img = np.where(lines[..., None], base * 0.5, base)
    elif kind == "carpet":
        base = _hsv(float(rng.uniform()), float(rng.uniform(0.3, 0.7)), float(rng.uniform(0.3, 0.7)))
        img = np.broadcast_to(base, (h, w, 3)) + rng.normal(0, 14, (h, w, 1))
    elif kind == "checker":
        c1, c2 = _random_colours(rng)
        img = np.where((((xx // (m // 2)) + (yy // (m // 2))) % 2 == 0)[..., None], c1, c2 * 1.4)
    elif kind == "grass":
        base = _hsv(float(rng.uniform(0.22, 0.33)), float(rng.uniform(0.4, 0.7)), float(rng.uniform(0.35, 0.6)))
        img = np.broadcast_to(base, (h, w, 3)) + rng.normal(0, 18, (h, w, 1))
    elif kind == "asphalt":
        v = float(rng.uniform(0.25, 0.45))
        img = np.full((h, w, 3), v * 255.0) + rng.normal(0, 10, (h, w, 1))
        img[(yy % (2 * m)) < 3] = (230, 220, 120)  # lane markings every 2 m
    elif kind == "paving":
        base = _hsv(float(rng.uniform(0.0, 0.12)), float(rng.uniform(0.1, 0.4)), float(rng.uniform(0.55, 0.8)))
        lines = (xx % (m // 3) == 0) | (yy % (m // 3) == 0)
        img = np.where(lines[..., None], base * 0.55, base)
    elif kind == "gravel":
        base = _hsv(float(rng.uniform(0.07, 0.12)), float(rng.uniform(0.15, 0.35)), float(rng.uniform(0.55, 0.75)))
        img = np.broadcast_to(base, (h, w, 3)) + rng.normal(0, 28, (h, w, 1))
    else:  # pragma: no cover - internal
        raise ValueError(kind)
    return np.clip(img, 0, 255).astype(np.uint8)


# ================================================================================================ scenes
@dataclass(eq=False)
class Scene:
    """A generated scene: obstacles, textures and its planning grid.

    Attributes:
        scene_id: ``"open-0"``, ``"indoor-3"``, ``"train-indoor-17"``, ...
        kind: ``"open"`` or ``"indoor"``.
        seed: generator seed.
        size: side of the square floor (m), centred on the origin.
        boxes: float64 ``(K, 5)``: ``x0, y0, x1, y1, height`` of axis-aligned boxes (walls included).
        box_tiles: int ``(K, 4)``: atlas tile of the faces facing ``-x, +x, -y, +y``.
        cylinders: float64 ``(C, 4)``: ``x, y, radius, height``.
        cylinder_tiles: int ``(C,)``.
        atlas: uint8 ``(256, 256, 3)`` obstacle texture atlas (8 x 8 tiles).
        floor_image: uint8 ``(P, P, 3)`` floor texture (row 0 at ``y = +size/2``).
        regions: ``(x0, y0, x1, y1)`` rooms (indoor) or ground patches (open).
    """

    scene_id: str
    kind: str
    seed: int
    size: float
    boxes: np.ndarray
    box_tiles: np.ndarray
    cylinders: np.ndarray
    cylinder_tiles: np.ndarray
    atlas: np.ndarray
    floor_image: np.ndarray
    regions: list[tuple[float, float, float, float]] = field(default_factory=list)
    _cache: dict = field(default_factory=dict, repr=False)

    @property
    def half(self) -> float:
        return self.size / 2.0

    @property
    def grid_size(self) -> int:
        """Planning grid side ``G = size / CELL``."""
        return int(round(self.size / CELL))

    # ------------------------------------------------------------------ geometry
    def to_norm(self, points: np.ndarray | Sequence[float]) -> np.ndarray:
        """World metres -> :mod:`fpg_gym.geometry`'s normalised square ``[-1, 1]^2``."""
        return np.asarray(points, dtype=np.float64) / self.half

    def from_norm(self, points: np.ndarray | Sequence[float]) -> np.ndarray:
        return np.asarray(points, dtype=np.float64) * self.half

    @property
    def occupancy(self) -> np.ndarray:
        """bool ``(G, G)`` occupancy (True = a cell overlapping an obstacle), :mod:`fpg_gym.geometry` convention."""
        occ = self._cache.get("occ")
        if occ is None:
            g, h = self.grid_size, self.half
            occ = np.zeros((g, g), dtype=bool)
            for x0, y0, x1, y1, _ in self.boxes:
                c0, c1 = int(math.floor((x0 + h) / CELL + 1e-9)), int(math.ceil((x1 + h) / CELL - 1e-9))
                r0, r1 = int(math.floor((y0 + h) / CELL + 1e-9)), int(math.ceil((y1 + h) / CELL - 1e-9))
                occ[max(r0, 0):min(r1, g), max(c0, 0):min(c1, g)] = True
            if len(self.cylinders):
                centres = geometry.cell_to_world(np.stack(np.mgrid[0:g, 0:g], -1), g) * h
                for x, y, r, _ in self.cylinders:
                    occ |= np.hypot(centres[..., 0] - x, centres[..., 1] - y) <= r + CELL * 0.7072
            occ.flags.writeable = False
            self._cache["occ"] = occ
        return occ

    def free_mask(self, inflation: float = PLAN_INFLATION) -> np.ndarray:
        """bool ``(G, G)``: cells whose centre is at least ``inflation`` m from every occupied cell's centre."""
        key = ("free", round(float(inflation), 6))
        free = self._cache.get(key)
        if free is None:
            free = ~geometry.inflate(self.occupancy, float(inflation) / CELL, border=True)
            free.flags.writeable = False
            self._cache[key] = free
        return free

    def clearance(self, xy: np.ndarray | Sequence[float]) -> np.ndarray:
        """Exact distance (m) from point(s) ``(..., 2)`` to the nearest obstacle surface (0 inside one)."""
        p = np.asarray(xy, dtype=np.float64)
        flat = p.reshape(-1, 2)
        out = np.full(len(flat), np.inf)
        if len(self.boxes):
            b = self.boxes
            dx = np.maximum(np.maximum(b[None, :, 0] - flat[:, None, 0], flat[:, None, 0] - b[None, :, 2]), 0.0)
            dy = np.maximum(np.maximum(b[None, :, 1] - flat[:, None, 1], flat[:, None, 1] - b[None, :, 3]), 0.0)
            out = np.minimum(out, np.hypot(dx, dy).min(axis=1))
        if len(self.cylinders):
            c = self.cylinders
            d = np.hypot(flat[:, None, 0] - c[None, :, 0], flat[:, None, 1] - c[None, :, 1]) - c[None, :, 2]
            out = np.minimum(out, np.maximum(d, 0.0).min(axis=1))
        return out.reshape(p.shape[:-1])

    def collides(self, xy: np.ndarray | Sequence[float], radius: float = ROBOT_RADIUS) -> bool:
        """Whether a disk of ``radius`` at ``xy`` overlaps an obstacle or leaves the floor."""
        x, y = float(xy[0]), float(xy[1])
        if abs(x) > self.half - radius or abs(y) > self.half - radius:
            return True
        return bool(self.clearance((x, y)) < radius)

    def world_to_cell(self, xy: np.ndarray | Sequence[float]) -> np.ndarray:
        return geometry.world_to_cell(self.to_norm(xy), self.grid_size)

    def cell_to_world(self, cells: np.ndarray | Sequence[int]) -> np.ndarray:
        return self.from_norm(geometry.cell_to_world(cells, self.grid_size))

    def plan(self, start_xy: Sequence[float], goal_xy: Sequence[float],
             inflation: float = PLAN_INFLATION) -> np.ndarray | None:
        """Shortest collision-free path (m, ``(K, 2)``) from ``start_xy`` to ``goal_xy``, or None.

        A* (8-connected, :func:`fpg_gym.geometry.astar`) on :meth:`free_mask`, then line-of-sight shortcutting
        (:func:`fpg_gym.geometry.shortcut_path`); the exact start and goal replace the end cells' centres. A start
        or goal inside the inflated obstacles is snapped to the nearest free cell within 0.5 m.
        """
        key = ("plan", *np.round(np.asarray(start_xy, dtype=np.float64)[:2], 6).tolist(),
               *np.round(np.asarray(goal_xy, dtype=np.float64)[:2], 6).tolist(), round(float(inflation), 6))
        plans = self._cache.setdefault("plans", {})
        if key in plans:
            return None if plans[key] is None else plans[key].copy()
        if len(plans) > 64:
            plans.clear()
        plans[key] = out = self._plan(start_xy, goal_xy, inflation)
        return None if out is None else out.copy()

    def _plan(self, start_xy: Sequence[float], goal_xy: Sequence[float], inflation: float) -> np.ndarray | None:
        free = self.free_mask(inflation)
        cells = []
        for pt in (start_xy, goal_xy):
            cell = self._nearest_free(free, np.asarray(pt, dtype=np.float64)[:2])
            if cell is None:
                return None
            cells.append(cell)
        path = geometry.astar(free, cells[0], cells[1])
        if path is None:
            return None
        pts = self.to_norm(self.cell_to_world(np.asarray(path)))
        pts = geometry.shortcut_path(free, pts)
        out = self.from_norm(pts)
        out = np.concatenate([np.asarray(start_xy, dtype=np.float64)[None, :2], out[1:-1],
                              np.asarray(goal_xy, dtype=np.float64)[None, :2]]) if len(out) >= 2 else out
        return out

    def _nearest_free(self, free: np.ndarray, xy: np.ndarray, max_dist: float = 0.5) -> tuple[int, int] | None:
        r, c = (int(v) for v in self.world_to_cell(xy))
        if free[r, c]:
            return r, c
        k = int(math.ceil(max_dist / CELL))
        g = self.grid_size
        best, best_d = None, math.inf
        for rr in range(max(0, r - k), min(g, r + k + 1)):
            for cc in range(max(0, c - k), min(g, c + k + 1)):
                if free[rr, cc]:
                    d = (rr - r) ** 2 + (cc - c) ** 2
                    if d < best_d:
                        best, best_d = (rr, cc), d
        return best

    def geodesic_field(self, goal_xy: Sequence[float], inflation: float = ROBOT_RADIUS) -> np.ndarray:
        """float64 ``(G, G)`` 8-connected geodesic distance (m) from every cell to ``goal_xy`` (inf: unreachable)."""
        key = ("geo", round(float(goal_xy[0]), 4), round(float(goal_xy[1]), 4), round(float(inflation), 6))
        field_ = self._cache.get(key)
        if field_ is None:
            free = self.free_mask(inflation)
            goal = self._nearest_free(free, np.asarray(goal_xy, dtype=np.float64))
            field_ = _dijkstra(free, goal) * CELL if goal is not None else np.full(free.shape, np.inf)
            field_.flags.writeable = False
            self._cache = {k: v for k, v in self._cache.items() if not (isinstance(k, tuple) and k[0] == "geo")}
            self._cache[key] = field_
        return field_

    def geodesic_distance(self, xy: Sequence[float], goal_xy: Sequence[float]) -> float:
        """Geodesic distance (m) from ``xy`` to ``goal_xy`` on the grid (nearest reachable cell around ``xy``)."""
        fld = self.geodesic_field(goal_xy)
        r, c = (int(v) for v in self.world_to_cell(xy))
        g = self.grid_size
        win = fld[max(0, r - 2):min(g, r + 3), max(0, c - 2):min(g, c + 3)]
        v = float(win.min()) if win.size else math.inf
        return v if math.isfinite(v) else float(np.hypot(xy[0] - goal_xy[0], xy[1] - goal_xy[1]))

    def fingerprint(self) -> str:
        """Short hash of the geometry and textures (to detect accidental changes of the suite)."""
        if "fingerprint" in self._cache:
            return self._cache["fingerprint"]
        h = hashlib.sha256()
        for arr in (np.round(self.boxes, 4), np.round(self.cylinders, 4), self.box_tiles, self.atlas,
                    self.floor_image):
            h.update(np.ascontiguousarray(arr).tobytes())
        self._cache["fingerprint"] = h.hexdigest()[:16]
        return self._cache["fingerprint"]


def _dijkstra(free: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
    """8-connected grid distances (in cells) to ``goal`` over ``free`` cells (no corner cutting)."""
    import heapq

    g = free.shape[0]
    w = g + 2
    flat = np.pad(free, 1, constant_values=False).ravel().tolist()
    dist = [math.inf] * (w * w)
    start = (goal[0] + 1) * w + goal[1] + 1
    dist[start] = 0.0
    heap = [(0.0, start)]
    s2 = math.sqrt(2.0)
    axis = (1, -1, w, -w)
    diag = ((w + 1, w, 1), (w - 1, w, -1), (-w + 1, -w, 1), (-w - 1, -w, -1))
    while heap:
        d, cur = heapq.heappop(heap)
        if d > dist[cur]:
            continue
        for m in axis:
            n = cur + m
            if flat[n] and d + 1.0 < dist[n]:
                dist[n] = d + 1.0
                heapq.heappush(heap, (d + 1.0, n))
        for m, a, b in diag:
            n = cur + m
            if flat[n] and flat[cur + a] and flat[cur + b] and d + s2 < dist[n]:
                dist[n] = d + s2
                heapq.heappush(heap, (d + s2, n))
    return np.asarray(dist).reshape(w, w)[1:-1, 1:-1].copy()


def _atlas(rng: np.random.Generator) -> np.ndarray:
    n = _ATLAS_TILES
    atlas = np.zeros((n * _TILE, n * _TILE, 3), np.uint8)
    for i in range(n * n):
        r, c = divmod(i, n)
        c1, c2 = _random_colours(rng)
        kind = _WALL_PATTERNS[int(rng.integers(len(_WALL_PATTERNS)))]
        atlas[r * _TILE:(r + 1) * _TILE, c * _TILE:(c + 1) * _TILE] = _pattern_tile(kind, c1, c2, rng)
    return atlas


def _boxes_overlap(a: Sequence[float], b: Sequence[float], gap: float) -> bool:
    return not (a[2] + gap <= b[0] or b[2] + gap <= a[0] or a[3] + gap <= b[1] or b[3] + gap <= a[1])


def _perimeter(h: float, t: float, height: float) -> list[list[float]]:
    return [[-h, -h, -h + t, h, height], [h - t, -h, h, h, height],
            [-h, -h, h, -h + t, height], [-h, h - t, h, h, height]]


def _make_indoor(seed: int, rng: np.random.Generator) -> dict[str, Any]:
    size = _SIZES["indoor"]
    h = size / 2.0
    t, wall_h, door, min_room = 0.12, 2.2, 1.1, 2.8
    walls = _perimeter(h, t, wall_h)
    doors: list[tuple[float, float]] = []
    inner = (-h + t, -h + t, h - t, h - t)
    leaves = [inner]
    target = int(rng.integers(5, 8))

    def split_ok(rect: tuple[float, float, float, float], axis: int, pos: float) -> bool:
        # the new wall must not end in a door of the walls it meets
        lo, hi = (rect[1], rect[3]) if axis == 0 else (rect[0], rect[2])
        for dx, dy in doors:
            along, across = (dx, dy) if axis == 0 else (dy, dx)
            if abs(along - pos) < door / 2 + 0.5 and (abs(across - lo) < 0.3 or abs(across - hi) < 0.3):
                return False
        return True

    def wall_with_door(rect, axis, pos) -> None:
        lo, hi = (rect[1], rect[3]) if axis == 0 else (rect[0], rect[2])
        d = float(rng.uniform(lo + 0.3 + door / 2, hi - 0.3 - door / 2))
        doors.append((pos, d) if axis == 0 else (d, pos))
        for a, b in ((lo, d - door / 2), (d + door / 2, hi)):
            if b - a > 1e-6:
                walls.append([pos - t / 2, a, pos + t / 2, b, wall_h] if axis == 0
                             else [a, pos - t / 2, b, pos + t / 2, wall_h])

    tries = 0
    while len(leaves) < target and tries < 200:
        tries += 1
        leaves.sort(key=lambda r: (r[2] - r[0]) * (r[3] - r[1]))
        rect = leaves[-1]
        w_, h_ = rect[2] - rect[0], rect[3] - rect[1]
        axis = 0 if w_ >= h_ else 1  # 0: wall at x = pos (splits along x)
        length = w_ if axis == 0 else h_
        if length < 2 * min_room:
            break
        lo = rect[0] if axis == 0 else rect[1]
        corridor = length >= 2 * min_room + 1.6 and rng.uniform() < 0.35
        if corridor:
            cw = 1.6
            pos = float(rng.uniform(lo + min_room, lo + length - min_room - cw))
            if not (split_ok(rect, axis, pos) and split_ok(rect, axis, pos + cw)):
                continue
            wall_with_door(rect, axis, pos)
            wall_with_door(rect, axis, pos + cw)
            parts = [(lo, pos - t / 2), (pos + t / 2, pos + cw - t / 2), (pos + cw + t / 2, lo + length)]
        else:
            pos = float(rng.uniform(lo + min_room, lo + length - min_room))
            if not split_ok(rect, axis, pos):
                continue
            wall_with_door(rect, axis, pos)
            parts = [(lo, pos - t / 2), (pos + t / 2, lo + length)]
        leaves.pop()
        for a, b in parts:
            leaves.append((a, rect[1], b, rect[3]) if axis == 0 else (rect[0], a, rect[2], b))

    # furniture, kept clear of doors and of each other
    furniture: list[list[float]] = []
    for rect in leaves:
        rw, rh = rect[2] - rect[0], rect[3] - rect[1]
        if min(rw, rh) < 2.0:
            continue  # corridors stay empty
        for _ in range(int(rng.integers(1, 4))):
            for _attempt in range(20):
                kind = rng.choice(["table", "shelf", "crate", "pillar"], p=[0.35, 0.3, 0.2, 0.15])
                if kind == "table":
                    sx, sy, hz = rng.uniform(0.8, 1.4), rng.uniform(0.6, 1.0), 0.75
                elif kind == "shelf":
                    sx, sy, hz = rng.uniform(0.35, 0.5), rng.uniform(1.0, 2.0), 1.8
                elif kind == "crate":
                    sx = sy = rng.uniform(0.5, 0.8)
                    hz = rng.uniform(0.6, 1.0)
                else:
                    sx = sy = 0.3
                    hz = wall_h
                if rng.uniform() < 0.5:
                    sx, sy = sy, sx
                if kind == "shelf":  # against a wall
                    if sx < sy:
                        x0 = rect[0] if rng.uniform() < 0.5 else rect[2] - sx
                        y0 = rng.uniform(rect[1], rect[3] - sy)
                    else:
                        y0 = rect[1] if rng.uniform() < 0.5 else rect[3] - sy
                        x0 = rng.uniform(rect[0], rect[2] - sx)
                else:
                    x0 = rng.uniform(rect[0] + 0.7, rect[2] - 0.7 - sx) if rw > sx + 1.4 else None
                    y0 = rng.uniform(rect[1] + 0.7, rect[3] - 0.7 - sy) if rh > sy + 1.4 else None
                    if x0 is None or y0 is None:
                        continue
                box = [float(x0), float(y0), float(x0 + sx), float(y0 + sy), float(hz)]
                near_door = any(box[0] - 1.2 < dx < box[2] + 1.2 and box[1] - 1.2 < dy < box[3] + 1.2
                                for dx, dy in doors)
                if near_door or any(_boxes_overlap(box, f, 0.9) for f in furniture):
                    continue
                furniture.append(box)
                break
    return {"size": size, "boxes": walls + furniture, "n_walls": len(walls), "cylinders": [], "regions": leaves}


def _make_open(seed: int, rng: np.random.Generator) -> dict[str, Any]:
    size = _SIZES["open"]
    h = size / 2.0
    boxes = _perimeter(h, 0.15, 1.2)
    obstacles: list[list[float]] = []
    n_build = int(rng.integers(4, 7))
    for _ in range(200):
        if len(obstacles) >= n_build:
            break
        sx, sy = rng.uniform(1.2, 3.2), rng.uniform(1.2, 3.2)
        x0, y0 = rng.uniform(-h + 1.5, h - 1.5 - sx), rng.uniform(-h + 1.5, h - 1.5 - sy)
        box = [float(x0), float(y0), float(x0 + sx), float(y0 + sy), float(rng.uniform(2.0, 4.0))]
        if not any(_boxes_overlap(box, o, 1.6) for o in obstacles):
            obstacles.append(box)
    n_hedge = int(rng.integers(2, 5))
    hedges: list[list[float]] = []
    for _ in range(200):
        if len(hedges) >= n_hedge:
            break
        length = rng.uniform(1.5, 3.0)
        sx, sy = (length, 0.4) if rng.uniform() < 0.5 else (0.4, length)
        x0, y0 = rng.uniform(-h + 1.2, h - 1.2 - sx), rng.uniform(-h + 1.2, h - 1.2 - sy)
        box = [float(x0), float(y0), float(x0 + sx), float(y0 + sy), float(rng.uniform(0.6, 1.0))]
        if not any(_boxes_overlap(box, o, 1.4) for o in obstacles + hedges):
            hedges.append(box)
    trees: list[list[float]] = []
    n_trees = int(rng.integers(6, 12))
    for _ in range(400):
        if len(trees) >= n_trees:
            break
        r = float(rng.uniform(0.15, 0.35))
        x, y = float(rng.uniform(-h + 1.0, h - 1.0)), float(rng.uniform(-h + 1.0, h - 1.0))
        fp = [x - r, y - r, x + r, y + r]
        if any(_boxes_overlap(fp, o, 1.3) for o in obstacles + hedges):
            continue
        if any(math.hypot(x - tx, y - ty) < r + tr + 1.3 for tx, ty, tr, _ in trees):
            continue
        trees.append([x, y, r, float(rng.uniform(2.5, 4.0))])
    patch = 4.0
    regions = [(-h + i * patch, -h + j * patch, -h + (i + 1) * patch, -h + (j + 1) * patch)
               for j in range(int(size / patch)) for i in range(int(size / patch))]
    return {"size": size, "boxes": boxes + obstacles + hedges, "n_walls": 4, "cylinders": trees,
            "regions": regions}


def _region_of(regions: Sequence[tuple[float, float, float, float]], x: float, y: float) -> int:
    for i, (x0, y0, x1, y1) in enumerate(regions):
        if x0 - 1e-6 <= x <= x1 + 1e-6 and y0 - 1e-6 <= y <= y1 + 1e-6:
            return i
    best = min(range(len(regions)), key=lambda i: math.hypot(
        x - (regions[i][0] + regions[i][2]) / 2, y - (regions[i][1] + regions[i][3]) / 2))
    return best


def _build_scene(scene_id: str, kind: str, seed: int) -> Scene:
    for attempt in range(50):
        rng = np.random.default_rng([seed, attempt, 0x1A6E])
        layout = _make_indoor(seed, rng) if kind == "indoor" else _make_open(seed, rng)
        size = layout["size"]
        boxes = np.asarray(layout["boxes"], dtype=np.float64).reshape(-1, 5)
        cyl = np.asarray(layout["cylinders"], dtype=np.float64).reshape(-1, 4)
        regions = [tuple(float(v) for v in r) for r in layout["regions"]]
        # textures and tiles
        atlas = _atlas(rng)
        n_tiles = _ATLAS_TILES * _ATLAS_TILES
        region_tiles = rng.permutation(n_tiles)[:len(regions)] if len(regions) <= n_tiles else \
            rng.integers(n_tiles, size=len(regions))
        box_tiles = np.zeros((len(boxes), 4), dtype=np.int64)
        nw = layout["n_walls"]
        side_tiles = rng.permutation(n_tiles)[:4]
        for k, (x0, y0, x1, y1, _) in enumerate(boxes):
            if k < 4 and kind == "open":
                box_tiles[k] = side_tiles[k]  # one colour per fence side
            elif k < nw and kind == "indoor":  # wall faces take the colour of the room they face
                cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
                for f, (px, py) in enumerate(((x0 - 0.3, cy), (x1 + 0.3, cy), (cx, y0 - 0.3), (cx, y1 + 0.3))):
                    box_tiles[k, f] = region_tiles[_region_of(regions, px, py)]
            else:
                box_tiles[k] = int(rng.integers(n_tiles))
        cyl_tiles = rng.integers(n_tiles, size=len(cyl)).astype(np.int64)
        px = int(round(size * _FLOOR_PX_PER_M))
        floor = np.zeros((px, px, 3), np.uint8)
        pats = _FLOOR_PATTERNS[kind]
        h = size / 2.0
        for x0, y0, x1, y1 in regions:
            c0, c1 = int(round((x0 + h) * _FLOOR_PX_PER_M)), int(round((x1 + h) * _FLOOR_PX_PER_M))
            r0, r1 = int(round((h - y1) * _FLOOR_PX_PER_M)), int(round((h - y0) * _FLOOR_PX_PER_M))
            r0, c0 = max(r0 - 4, 0), max(c0 - 4, 0)  # cover the wall footprints too
            r1, c1 = min(r1 + 4, px), min(c1 + 4, px)
            floor[r0:r1, c0:c1] = _floor_patch(pats[int(rng.integers(len(pats)))], c1 - c0, r1 - r0, rng)
        scene = Scene(scene_id, kind, seed, size, boxes, box_tiles, cyl, cyl_tiles, atlas, floor, regions)
        # accept when the free space is (mostly) one connected component
        free = scene.free_mask(PLAN_INFLATION)
        from scipy import ndimage

        lab, n = ndimage.label(free)
        if n == 0:
            continue
        sizes = np.bincount(lab.ravel())[1:]
        if sizes.max() >= 0.97 * free.sum() and free.mean() > 0.35:
            scene._cache["component"] = lab == (int(np.argmax(sizes)) + 1)
            return scene
    raise RuntimeError(f"could not generate a connected {kind} scene for seed {seed}")  # pragma: no cover


_SCENE_ID = re.compile(r"^(?:(train)-)?(open|indoor)-(\d+)$")


def _parse_scene_id(scene_id: str) -> tuple[str, int]:
    m = _SCENE_ID.match(scene_id) if isinstance(scene_id, str) else None
    if m is None:
        raise ValueError(f"unknown scene id {scene_id!r}; valid ids: {list_scenes()} "
                         "or 'train-open-<k>' / 'train-indoor-<k>' (k >= 0) for training scenes")
    train, kind, idx = m.group(1), m.group(2), int(m.group(3))
    if train:
        return kind, TRAIN_SEED_OFFSET + idx
    if idx >= _N_SUITE_SCENES[kind]:
        raise ValueError(f"unknown scene id {scene_id!r}; valid suite ids: {list_scenes()}")
    return kind, _SUITE_SEED_BASE[kind] + idx


def make_scene(kind: str, seed: int, scene_id: str | None = None) -> Scene:
    """Generate a scene of ``kind`` (``"open"`` or ``"indoor"``) from ``seed`` (deterministic, not cached)."""
    if kind not in SCENE_KINDS:
        raise ValueError(f"unknown scene kind {kind!r}; valid kinds: {list(SCENE_KINDS)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    return _build_scene(scene_id or f"{kind}-seed{int(seed)}", kind, int(seed))


@functools.lru_cache(maxsize=16)
def get_scene(scene_id: str) -> Scene:
    """The scene with id ``scene_id`` (suite ``"open-0"`` ... or training ``"train-indoor-7"``), cached."""
    kind, seed = _parse_scene_id(scene_id)
    return _build_scene(scene_id, kind, seed)


def list_scenes() -> list[str]:
    """Ids of the suite's scenes."""
    return [f"{k}-{i}" for k in SCENE_KINDS for i in range(_N_SUITE_SCENES[k])]


# ================================================================================================ kinematics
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
            return np.array([x, y, _wrap(yaw)]), True, travelled
        travelled += abs(v) * h
        x, y, yaw = nx, ny, yaw + w * h
    return np.array([x, y, _wrap(yaw)]), False, travelled


def _wrap(a: float) -> float:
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
_TEX_DIR: str | None = None


def _texture_dir() -> str:
    global _TEX_DIR
    if _TEX_DIR is None or not os.path.isdir(_TEX_DIR):
        _TEX_DIR = tempfile.mkdtemp(prefix="fpg_imagenav_tex_")
        atexit.register(shutil.rmtree, _TEX_DIR, True)
    return _TEX_DIR


def _write_png(arr: np.ndarray, name: str) -> str:
    import cv2

    path = os.path.join(_texture_dir(), name)
    if not os.path.exists(path):
        tmp = f"{path}.{os.getpid()}.tmp.png"
        cv2.imwrite(tmp, np.ascontiguousarray(arr[..., ::-1]))
        os.replace(tmp, path)
    return path


def _obstacle_mesh(scene: Scene) -> tuple[list, list, list, list]:
    verts: list[list[float]] = []
    uvs: list[list[float]] = []
    normals: list[list[float]] = []
    idx: list[int] = []
    n = _ATLAS_TILES
    eps = 0.5 / (n * _TILE)

    def face(p0: np.ndarray, p1: np.ndarray, height: float, normal: Sequence[float], tile: int) -> None:
        """Vertical face from floor point p0 to p1 (seen from the normal side, p0 on the left)."""
        length = float(np.hypot(*(p1 - p0)))
        k = max(1, int(math.ceil(length / _SEG - 1e-9)))
        tr, tc = divmod(int(tile), n)
        u0, v0 = tc / n + eps, tr / n + eps
        du, dv = 1.0 / n - 2 * eps, 1.0 / n - 2 * eps
        for i in range(k):
            a, b = i * length / k, (i + 1) * length / k
            m = math.floor(a + 1e-9)
            ua, ub = a - m, min(b - m, 1.0)
            qa = p0 + (p1 - p0) * (a / length)
            qb = p0 + (p1 - p0) * (b / length)
            base = len(verts)
            verts.extend([[qa[0], qa[1], 0.0], [qb[0], qb[1], 0.0], [qb[0], qb[1], height], [qa[0], qa[1], height]])
            uvs.extend([[u0 + du * ua, v0 + dv], [u0 + du * ub, v0 + dv], [u0 + du * ub, v0], [u0 + du * ua, v0]])
            normals.extend([list(normal)] * 4)
            idx.extend([base, base + 1, base + 2, base, base + 2, base + 3])

    for (x0, y0, x1, y1, hz), tiles in zip(scene.boxes, scene.box_tiles, strict=True):
        face(np.array([x0, y1]), np.array([x0, y0]), hz, (-1, 0, 0), tiles[0])
        face(np.array([x1, y0]), np.array([x1, y1]), hz, (1, 0, 0), tiles[1])
        face(np.array([x0, y0]), np.array([x1, y0]), hz, (0, -1, 0), tiles[2])
        face(np.array([x1, y1]), np.array([x0, y1]), hz, (0, 1, 0), tiles[3])
    for (x, y, r, hz), tile in zip(scene.cylinders, scene.cylinder_tiles, strict=True):
        sides = 8
        for i in range(sides):
            a0, a1 = 2 * math.pi * i / sides, 2 * math.pi * (i + 1) / sides
            p0 = np.array([x + r * math.cos(a0), y + r * math.sin(a0)])
            p1 = np.array([x + r * math.cos(a1), y + r * math.sin(a1)])
            am = (a0 + a1) / 2
            face(p1, p0, hz, (math.cos(am), math.sin(am), 0.0), tile)
    return verts, idx, uvs, normals


def _floor_mesh(scene: Scene) -> tuple[list, list, list, list]:
    h = scene.half
    k = int(math.ceil(scene.size / _SEG))
    g = np.linspace(-h, h, k + 1)
    xx, yy = np.meshgrid(g, g)
    verts = np.stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)], axis=1)
    uvs = np.stack([(verts[:, 0] + h) / scene.size, (h - verts[:, 1]) / scene.size], axis=1)
    uvs = 1e-4 + uvs * (1 - 2e-4)
    idx = []
    w = k + 1
    for r in range(k):
        for c in range(k):
            a = r * w + c
            idx.extend([a, a + 1, a + w + 1, a, a + w + 1, a + w])
    normals = [[0.0, 0.0, 1.0]] * len(verts)
    return verts.tolist(), idx, uvs.tolist(), normals


_SKY = np.array([178, 204, 235], dtype=np.uint8)


class SceneRenderer:
    """A pybullet ``DIRECT`` client that renders a :class:`Scene` with TinyRenderer.

    ``load(scene)`` builds the scene's two bodies (floor, obstacles), ``render(pose)`` returns
    ``(rgb uint8 (H, W, 3), depth float32 (H, W))`` for a robot pose ``(x, y, yaw)``, ``close()`` disconnects
    (idempotent). The client connects lazily on the first ``load``.
    """

    def __init__(self, camera: Camera | None = None) -> None:
        self.camera = camera or Camera()
        self._p: Any = None
        self._client: int = -1
        self._scene_key: str | None = None
        cam = self.camera
        self._proj: Any = None
        self._kw = dict(shadow=0, lightDirection=[-0.6, -0.4, 1.0], lightAmbientCoeff=0.55, lightDiffuseCoeff=0.5,
                        lightSpecularCoeff=0.0)
        self._shape = (cam.height, cam.width)

    @property
    def client(self) -> int:
        """The pybullet client id (-1 before the first ``load`` and after ``close``)."""
        return self._client

    def _connect(self) -> None:
        if self._client >= 0:
            return
        import pybullet

        self._p = pybullet
        self._client = pybullet.connect(pybullet.DIRECT)
        if self._client < 0:  # pragma: no cover - pybullet ran out of clients
            raise RuntimeError("pybullet.connect(DIRECT) failed")
        cam = self.camera
        self._proj = pybullet.computeProjectionMatrixFOV(cam.fov_deg, cam.width / cam.height, cam.near, cam.far)

    def load(self, scene: Scene) -> None:
        """Build ``scene`` in the client (a no-op if it is already loaded)."""
        self._connect()
        key = f"{scene.scene_id}-{scene.fingerprint()}"
        if key == self._scene_key:
            return
        p, c = self._p, self._client
        p.resetSimulation(physicsClientId=c)
        atlas_tex = p.loadTexture(_write_png(scene.atlas, f"{key}-atlas.png"), physicsClientId=c)
        floor_tex = p.loadTexture(_write_png(scene.floor_image, f"{key}-floor.png"), physicsClientId=c)
        meshes = scene._cache.get("meshes")
        if meshes is None:
            meshes = scene._cache["meshes"] = (_floor_mesh(scene), _obstacle_mesh(scene))
        for (verts, idx, uvs, normals), tex in zip(meshes, (floor_tex, atlas_tex), strict=True):
            vs = p.createVisualShape(p.GEOM_MESH, vertices=verts, indices=idx, uvs=uvs, normals=normals,
                                     physicsClientId=c)
            body = p.createMultiBody(baseMass=0, baseVisualShapeIndex=vs, basePosition=[0, 0, 0], physicsClientId=c)
            p.changeVisualShape(body, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1], physicsClientId=c)
        self._scene_key = key
        floor = scene.floor_image.reshape(-1, 3).mean(axis=0)
        self._floor_colour = floor.astype(np.uint8)

    def render(self, pose: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        if self._scene_key is None:
            raise RuntimeError("SceneRenderer.render() before load()")
        p, cam = self._p, self.camera
        x, y, yaw = float(pose[0]), float(pose[1]), float(pose[2])
        eye = [x, y, cam.height_m]
        target = [x + math.cos(yaw), y + math.sin(yaw), cam.height_m]
        view = p.computeViewMatrix(eye, target, [0, 0, 1])
        _, _, rgba, zbuf, _ = p.getCameraImage(cam.width, cam.height, view, self._proj, renderer=p.ER_TINY_RENDERER,
                                               flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=self._client,
                                               **self._kw)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(cam.height, cam.width, 4)[..., :3].copy()
        zbuf = np.asarray(zbuf, dtype=np.float32).reshape(cam.height, cam.width)
        empty = zbuf >= 1.0 - 1e-7
        if empty.any():  # sky above the horizon, floor colour below (never seen in practice)
            rows = np.arange(cam.height)[:, None] < cam.height / 2.0
            rgb[empty & rows] = _SKY
            rgb[empty & ~rows] = self._floor_colour
        depth = cam.depth_from_zbuffer(zbuf)
        depth[empty] = cam.far
        return rgb, depth

    def close(self) -> None:
        if self._client >= 0 and self._p is not None:
            try:
                if self._p.isConnected(self._client):
                    self._p.disconnect(physicsClientId=self._client)
            except Exception:  # pragma: no cover - interpreter shutdown
                pass
        self._client = -1
        self._scene_key = None

    def __del__(self) -> None:  # pragma: no cover - best effort
        self.close()


def bench_render(frames: int = 300, scene_id: str = "indoor-0", seed: int = 0) -> dict[str, Any]:
    """Frames per second of the egocentric renderer (single process) at random free poses of ``scene_id``.

    Returns ``{"frames", "seconds", "fps", "width", "height", "scene_id", "renderer"}``.
    """
    if frames < 1:
        raise ValueError(f"frames must be >= 1, got {frames}")
    scene = get_scene(scene_id)
    renderer = SceneRenderer()
    try:
        renderer.load(scene)
        rng = np.random.default_rng(seed)
        free = np.argwhere(scene.free_mask())
        cells = free[rng.integers(len(free), size=frames)]
        poses = np.concatenate([scene.cell_to_world(cells), rng.uniform(-math.pi, math.pi, (frames, 1))], axis=1)
        renderer.render(poses[0])
        t0 = time.perf_counter()
        for pose in poses:
            renderer.render(pose)
        seconds = time.perf_counter() - t0
    finally:
        renderer.close()
    cam = renderer.camera
    return {"frames": frames, "seconds": seconds, "fps": frames / seconds, "width": cam.width, "height": cam.height,
            "scene_id": scene_id, "renderer": "pybullet ER_TINY_RENDERER (DIRECT)"}


# ================================================================================================ routes
@dataclass(frozen=True)
class Route:
    """A navigation task: start and goal poses ``(x, y, yaw)`` in scene ``scene_id``."""

    route_id: str
    scene_id: str
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    suite: str = ROUTE_SUITE


def sample_route(scene: Scene, rng: np.random.Generator, route_id: str = "random", min_length: float = 6.0,
                 max_length: float = 20.0, min_turns: int = 2, max_tries: int = 200,
                 avoid: Sequence[Route] = ()) -> Route:
    """Random start/goal pair in ``scene`` whose planned path is ``min_length``-``max_length`` m long with at least
    ``min_turns`` turns (path vertices turning by more than 20 degrees).

    The start yaw is the first path direction plus up to +-60 degrees; the goal yaw is the arrival direction.
    Pairs whose start *and* goal lie within 1 m of those of a route in ``avoid`` are rejected.
    """
    free = scene.free_mask(PLAN_INFLATION + 0.1)
    comp = scene._cache.get("component")
    if comp is not None:
        free = free & comp
    cells = np.argwhere(free)
    for _ in range(max_tries):
        a, b = cells[rng.integers(len(cells), size=2)]
        s = scene.cell_to_world(a) + rng.uniform(-0.04, 0.04, 2)
        g = scene.cell_to_world(b) + rng.uniform(-0.04, 0.04, 2)
        if np.hypot(*(s - g)) < min_length * 0.5:
            continue
        path = scene.plan(s, g)
        if path is None or len(path) < 2:
            continue
        length = geometry.path_length(path)
        if not min_length <= length <= max_length:
            continue
        seg = np.diff(path, axis=0)
        head = np.arctan2(seg[:, 1], seg[:, 0])
        turns = int(np.sum(np.abs(np.angle(np.exp(1j * np.diff(head)))) > math.radians(20)))
        if turns < min_turns:
            continue
        if any(np.hypot(*(s - r.start[:2])) < 1.0 and np.hypot(*(g - r.goal[:2])) < 1.0 for r in avoid):
            continue
        syaw = _wrap(float(head[0] + rng.uniform(-math.pi / 3, math.pi / 3)))
        return Route(route_id, scene.scene_id, (round(float(s[0]), 3), round(float(s[1]), 3), round(syaw, 3)),
                     (round(float(g[0]), 3), round(float(g[1]), 3), round(float(head[-1]), 3)))
    raise RuntimeError(f"no route found in scene {scene.scene_id} after {max_tries} tries")


# The fixed suite v0 (generated once by ``_generate_suite()`` and frozen here; do not edit without bumping
# ROUTE_SUITE). Poses are (x, y, yaw) in metres / radians.
SUITE_SCENES: dict[str, str] = {}  # scene_id -> fingerprint, filled below
SUITE_ROUTES: dict[str, Route] = {}

_SUITE_TABLE: dict[str, tuple[str, tuple[float, float, float], tuple[float, float, float]]] = {
    "open-0-0": ("open-0", (-6.885, -6.335, 0.117), (6.181, 3.957, 0.857)),  # steps 143 len 18.4 clr 0.188
    "open-0-1": ("open-0", (-1.967, 0.071, 0.298), (7.252, 5.932, 1.322)),  # steps 93 len 12.1 clr 0.212
    "open-0-2": ("open-0", (-5.948, 6.971, -1.824), (1.339, -5.277, -1.599)),  # steps 121 len 15.3 clr 0.128
    "open-1-0": ("open-1", (-6.259, -3.675, 0.001), (1.038, 2.228, 0.926)),  # steps 78 len 10.1 clr 0.199
    "open-1-1": ("open-1", (6.55, -5.26, 1.365), (-0.238, 6.377, 2.264)),  # steps 109 len 14.2 clr 0.177
    "open-1-2": ("open-1", (4.637, 3.781, -1.71), (-6.589, -4.583, -2.202)),  # steps 117 len 14.9 clr 0.195
    "open-2-0": ("open-2", (-0.224, -1.171, 2.53), (-6.647, 3.667, 3.029)),  # steps 67 len 8.9 clr 0.177
    "open-2-1": ("open-2", (-6.865, 2.729, -1.017), (-2.385, -6.69, -1.258)),  # steps 89 len 11.5 clr 0.167
    "open-2-2": ("open-2", (-5.91, -1.117, -0.59), (2.342, 4.371, 0.47)),  # steps 79 len 10.1 clr 0.175
    "indoor-0-0": ("indoor-0", (2.551, 4.535, -1.985), (-3.223, 1.255, 1.637)),  # steps 95 len 12.4 clr 0.180
    "indoor-0-1": ("indoor-0", (-5.364, -3.479, 0.529), (4.928, 3.889, 0.531)),  # steps 117 len 15.1 clr 0.183
    "indoor-1-0": ("indoor-1", (-1.29, 0.138, 2.994), (-1.489, 4.917, 0.156)),  # steps 64 len 8.5 clr 0.180
    "indoor-1-1": ("indoor-1", (0.317, 5.273, -2.124), (2.476, 0.486, 1.356)),  # steps 73 len 9.5 clr 0.222
    "indoor-2-0": ("indoor-2", (-4.62, 5.02, -1.301), (5.037, 2.828, 0.137)),  # steps 91 len 11.9 clr 0.170
    "indoor-2-1": ("indoor-2", (1.374, -3.336, 1.082), (4.957, 1.657, -1.174)),  # steps 68 len 9.0 clr 0.169
    "indoor-3-0": ("indoor-3", (-3.913, -5.114, 1.466), (2.232, 0.435, -1.264)),  # steps 130 len 16.7 clr 0.193
    "indoor-3-1": ("indoor-3", (-0.915, -3.428, 0.36), (-3.463, 2.633, -2.081)),  # steps 133 len 17.2 clr 0.184
    "indoor-4-0": ("indoor-4", (-3.833, -4.055, 0.396), (4.353, 0.214, -0.523)),  # steps 126 len 16.1 clr 0.199
    "indoor-4-1": ("indoor-4", (2.185, 1.811, 0.792), (-5.015, 4.248, 2.463)),  # steps 123 len 15.8 clr 0.187
}

_SUITE_FINGERPRINTS: dict[str, str] = {
    "open-0": "272edd29b920ac2a",
    "open-1": "92eb15e9cd9c2e1b",
    "open-2": "c62b0af286070b6b",
    "indoor-0": "bc15bcbfdf0cb01c",
    "indoor-1": "d4f6f1ef3db93e2a",
    "indoor-2": "a16a79b1b006c406",
    "indoor-3": "af0218dc3d7325a7",
    "indoor-4": "e39bf4e148b28075",
}


def _generate_suite(routes_per_scene: dict[str, int] | None = None) -> dict[str, Route]:
    """Regenerate the suite's routes from the suite scenes (used once to write :data:`_SUITE_TABLE`)."""
    from fpg_gym.imagenav_expert import expert_rollout

    per = routes_per_scene or {"open": 3, "indoor": 2}
    out: dict[str, Route] = {}
    for sid in list_scenes():
        kind, seed = _parse_scene_id(sid)
        scene = get_scene(sid)
        rng = np.random.default_rng([seed, 0xC0FFEE])
        routes: list[Route] = []
        while len(routes) < per[kind]:
            rid = f"{sid}-{len(routes)}"
            route = sample_route(scene, rng, rid, min_length=8.0, max_length=20.0, min_turns=2, avoid=routes)
            roll = expert_rollout(route)
            if roll["success"] and roll["collisions"] == 0 and 60 <= roll["steps"] <= 230:
                routes.append(route)
        out.update({r.route_id: r for r in routes})
    return out


for _rid, (_sid, _start, _goal) in _SUITE_TABLE.items():
    SUITE_ROUTES[_rid] = Route(_rid, _sid, tuple(_start), tuple(_goal))
SUITE_SCENES.update(_SUITE_FINGERPRINTS)


def list_routes(kind: str | None = None) -> list[str]:
    """Ids of the suite's routes (``kind``: ``"open"``, ``"indoor"`` or None for all)."""
    if kind is not None and kind not in SCENE_KINDS:
        raise ValueError(f"unknown scene kind {kind!r}; valid kinds: {list(SCENE_KINDS)}")
    return [r for r in SUITE_ROUTES if kind is None or r.startswith(f"{kind}-")]


def get_route(route: str | Route) -> Route:
    """The suite route with id ``route`` (a :class:`Route` is returned as is); ``ValueError`` listing valid ids."""
    if isinstance(route, Route):
        _parse_scene_id(route.scene_id)
        return route
    if not isinstance(route, str) or route not in SUITE_ROUTES:
        raise ValueError(f"unknown route id {route!r} (route suite {ROUTE_SUITE}); valid ids: {list_routes()}")
    return SUITE_ROUTES[route]
