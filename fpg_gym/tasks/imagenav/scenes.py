"""Procedural scenes of ``fpg/ImageNav-v0``: geometry, appearance, planning grid and geodesic fields.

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

Geometry for planning uses :mod:`fpg_gym.core.geometry` on the scene's occupancy grid (cell :data:`CELL` = 0.1 m,
``G = size / CELL``): world metres map to the normalised square by ``p / (size / 2)``. Collision checks are exact
2-D tests of the robot's disk against the boxes and cylinders (:meth:`Scene.clearance`), not grid look-ups.

The robot and its camera are in :mod:`~fpg_gym.tasks.imagenav.robot`, rendering in
:mod:`~fpg_gym.tasks.imagenav.render`, the route suite in :mod:`~fpg_gym.tasks.imagenav.routes`.
"""

from __future__ import annotations

import functools
import hashlib
import logging
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fpg_gym.core import geometry

__all__ = ["CELL", "PLAN_INFLATION", "ROBOT_RADIUS", "SCENE_KINDS", "TRAIN_SEED_OFFSET", "Scene", "get_scene",
           "list_scenes", "make_scene"]

logger = logging.getLogger(__name__)

SCENE_KINDS: tuple[str, ...] = ("open", "indoor")
CELL = 0.1  # planning grid resolution (m)
ROBOT_RADIUS = 0.18  # m
PLAN_INFLATION = 0.35  # m, obstacle inflation of the planning grid (robot radius + margin)
TRAIN_SEED_OFFSET = 10_000
_SIZES = {"open": 16.0, "indoor": 12.0}
_SUITE_SEED_BASE = {"open": 100, "indoor": 200}
_N_SUITE_SCENES = {"open": 3, "indoor": 5}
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
        """World metres -> :mod:`fpg_gym.core.geometry`'s normalised square ``[-1, 1]^2``."""
        return np.asarray(points, dtype=np.float64) / self.half

    def from_norm(self, points: np.ndarray | Sequence[float]) -> np.ndarray:
        return np.asarray(points, dtype=np.float64) * self.half

    @property
    def occupancy(self) -> np.ndarray:
        """bool ``(G, G)`` occupancy (True = a cell overlapping an obstacle), in the grid convention of
        :mod:`fpg_gym.core.geometry`."""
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

        A* (8-connected, :func:`fpg_gym.core.geometry.astar`) on :meth:`free_mask`, then line-of-sight shortcutting
        (:func:`fpg_gym.core.geometry.shortcut_path`); the exact start and goal replace the end cells' centres. A start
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
