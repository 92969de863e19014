"""Maze2D: a point agent navigating procedurally generated 2-D occupancy grids.

## Description

The Maze2D toy benchmark of *Fisher-Preserving Guidance*. Each episode takes place on a
``G x G`` occupancy grid (``G = size``, default 64) generated from a map seed by
:func:`fpg_gym.tasks.maze2d.maps.generate_map`, covering the normalised workspace ``[-1, 1]^2``. A point
agent starts at ``start`` and must reach ``goal``; both are sampled in the obstacle-inflated
free space so that an expert A* path between them exists. The env also exposes the map's
truncated signed distance field (TSDF, :func:`fpg_gym.core.geometry.tsdf`, world units, larger =
more clearance, ``<= 0`` = inside an obstacle) that guidance methods use, and collisions are
counted by sampling that TSDF at the agent position.

Coordinates follow :mod:`fpg_gym.core.geometry`: ``map[row, col]`` with ``col`` along ``x`` and
``row`` along ``y``; cell ``(r, c)`` has its centre at ``x = -1 + (c + 0.5) * 2/G``,
``y = -1 + (r + 0.5) * 2/G`` (``grid_sample(align_corners=False)`` convention).

## Action Space

``Box(-1, 1, (2,), float32)``: a desired displacement ``(dx, dy)`` in units of ``max_step``,
so the agent moves by ``max_step * clip(action, -1, 1)`` world units per step. Components
outside ``[-1, 1]`` are clipped to the box (no error). An action whose shape is not ``(2,)``
or that contains NaN/inf raises ``ValueError``.

Motion is blocked by obstacles: the straight move is checked at sub-samples spaced at most a
quarter cell apart, and if a sub-sample lies in an obstacle cell or outside the open square
``(-1, 1)^2`` the agent stops at the last free sub-sample (possibly not moving at all). Such a
step is reported as ``blocked`` and counted as a collision.

## Observation Space

A ``Dict`` in the gymnasium-robotics ``GoalEnv`` convention:

| key             | space                             | meaning                          |
|-----------------|-----------------------------------|----------------------------------|
| `observation`   | `Box(-1, 1, (2,), float32)`       | agent position `(x, y)`          |
| `achieved_goal` | `Box(-1, 1, (2,), float32)`       | agent position `(x, y)`          |
| `desired_goal`  | `Box(-1, 1, (2,), float32)`       | goal position `(x, y)`           |
| `map`           | `Box(0, 1, (G, G), uint8)`        | occupancy, 1 = obstacle          |

Every call returns fresh arrays (Gymnasium requires that returned data never share
memory between calls), so the `map` and the info `tsdf` are copies of the env's internal
read-only grids.

## Rewards

``compute_reward(achieved_goal, desired_goal, info)`` (vectorised over leading batch dims, as
used by hindsight relabelling): with ``d = ||achieved_goal - desired_goal||``,

* ``reward_type="sparse"`` (default): ``0`` if ``d <= goal_tolerance`` else ``-1``;
* ``reward_type="dense"``: ``-d``.

The step reward equals ``compute_reward`` applied to the returned observation.

## Starting State

On ``reset`` the map is generated from ``map_seed`` (a fixed constructor argument, or, when
it is None, drawn from the env's ``np_random``, so ``reset(seed=s)`` fixes map, start and
goal). Start and goal are then sampled with :func:`fpg_gym.tasks.maze2d.maps.sample_start_goal`: cell
centres (with a small jitter) in the same connected component of the free space inflated by
``inflation``, at least ``min_separation`` apart when possible. ``start``/``goal`` given to
the constructor, or ``options={"map_seed": int, "start": (x, y), "goal": (x, y)}`` given to
``reset``, override the sampling; a requested point outside the workspace, inside an
obstacle, or not reachable from the other one raises ``ValueError``.

## Episode End

* Termination: the agent is within ``goal_tolerance`` of the goal (``info["is_success"]``).
* Truncation: by the ``TimeLimit`` wrapper of ``gym.make("fpg/Maze2D-v0")``
  (``max_episode_steps=256``); the raw env never truncates.

## Info

``is_success``/``success`` (bool), ``collided`` (this step), ``blocked`` (this step's move was
stopped by an obstacle), ``collisions`` (running count), ``clearance`` (TSDF at the agent, world
units), ``distance_to_goal``, ``path_length`` (running, world units), ``map_seed``, ``tsdf``
(float32 ``(G, G)``), ``start``, ``goal`` (float32 ``(2,)``). ``reset`` additionally returns
``expert_path``: a float32 ``(horizon, 2)`` expert trajectory (:func:`fpg_gym.tasks.maze2d.expert.expert_plan`).

A step counts as a collision when it was blocked or when the TSDF clearance at the new
position is ``<= collision_clearance``.

## Arguments

```python
gym.make("fpg/Maze2D-v0", size=64, map_style="mixed", map_seed=None, horizon=32,
         max_step=0.05, goal_tolerance=0.05, collision_clearance=0.0, inflation=0.06,
         min_separation=0.8, reward_type="sparse", render_mode=None, start=None, goal=None)
```

* ``size``: grid size ``G`` (int ``>= 8``).
* ``map_style``: ``"mixed"``, ``"rectangles"``, ``"blobs"`` or ``"corridors"``.
* ``map_seed``: fixed map seed (int ``>= 0``) or None for a new map every reset.
* ``horizon``: number of waypoints ``H`` of ``expert_path`` (int ``>= 2``).
* ``max_step``: world distance per unit action (``> 0``).
* ``goal_tolerance``: success radius (``> 0``).
* ``collision_clearance``: TSDF threshold for counting collisions (finite float).
* ``inflation``: obstacle inflation radius for sampling and the expert (``>= 0``).
* ``min_separation``: desired start-goal distance (``>= 0``).
* ``reward_type``: ``"sparse"`` or ``"dense"``.
* ``render_mode``: None or ``"rgb_array"``.
* ``start``, ``goal``: fixed ``(x, y)`` for every reset, or None to sample.

Unknown keyword arguments raise ``TypeError``.

## Rendering

``render()`` (``render_mode="rgb_array"``) returns a ``uint8`` RGB image of side
``G * max(1, 384 // G)`` pixels (384 for ``G = 64``), drawn with plain numpy: obstacles dark,
free space shaded by TSDF clearance, the trail of the current episode (blue), the planned
trajectories set with ``env.unwrapped.set_plans([...])`` (one colour each), the goal
(green) and the agent (red). Row 0 of the image is ``y = -1`` (as ``imshow(map)`` shows it).

## Version History

* v0: initial release.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from fpg_gym.core.geometry import DEFAULT_TRUNCATION, cell_size
from fpg_gym.core.geometry import tsdf as compute_tsdf
from fpg_gym.core.raster import draw_disk, draw_polyline
from fpg_gym.tasks.maze2d.expert import expert_plan
from fpg_gym.tasks.maze2d.maps import (
    DEFAULT_INFLATION,
    DEFAULT_MIN_SEPARATION,
    MAP_STYLES,
    generate_map,
    sample_start_goal,
)

__all__ = ["Maze2DEnv"]

_REWARD_TYPES = ("sparse", "dense")
_RESET_OPTIONS = frozenset({"map_seed", "start", "goal"})
_TRAIL_MAXLEN = 10_000
_PLAN_COLOURS = (
    (230, 120, 20),
    (150, 60, 200),
    (20, 160, 160),
    (200, 40, 120),
    (120, 120, 20),
)


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


def _check_point(value: Any, name: str) -> tuple[float, float] | None:
    if value is None:
        return None
    arr = np.asarray(value, dtype=np.float64) if not isinstance(value, str) else None
    if arr is None or arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be None or a finite (x, y) pair, got {value!r}")
    if np.any(np.abs(arr) >= 1.0):
        raise ValueError(f"{name} must lie inside the workspace (-1, 1)^2, got {value!r}")
    return float(arr[0]), float(arr[1])


class Maze2DEnv(gym.Env):
    """Point-agent navigation on procedurally generated occupancy grids (see module docs)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        size: int = 64,
        map_style: str = "mixed",
        map_seed: int | None = None,
        horizon: int = 32,
        max_step: float = 0.05,
        goal_tolerance: float = 0.05,
        collision_clearance: float = 0.0,
        inflation: float = DEFAULT_INFLATION,
        min_separation: float = DEFAULT_MIN_SEPARATION,
        reward_type: str = "sparse",
        render_mode: str | None = None,
        start: Sequence[float] | None = None,
        goal: Sequence[float] | None = None,
    ) -> None:
        if not _is_int(size) or size < 8:
            raise ValueError(f"size must be an integer >= 8, got {size!r}")
        if map_style not in MAP_STYLES:
            raise ValueError(f"map_style must be one of {MAP_STYLES}, got {map_style!r}")
        if map_seed is not None and (not _is_int(map_seed) or map_seed < 0):
            raise ValueError(f"map_seed must be None or an integer >= 0, got {map_seed!r}")
        if not _is_int(horizon) or horizon < 2:
            raise ValueError(f"horizon must be an integer >= 2, got {horizon!r}")
        for name, value, lo, strict in (
            ("max_step", max_step, 0.0, True),
            ("goal_tolerance", goal_tolerance, 0.0, True),
            ("inflation", inflation, 0.0, False),
            ("min_separation", min_separation, 0.0, False),
        ):
            ok = _is_number(value) and math.isfinite(value)
            ok = ok and (value > lo if strict else value >= lo)
            if not ok:
                op = ">" if strict else ">="
                raise ValueError(f"{name} must be a finite number {op} {lo}, got {value!r}")
        if not (_is_number(collision_clearance) and math.isfinite(collision_clearance)):
            raise ValueError(
                f"collision_clearance must be a finite number, got {collision_clearance!r}"
            )
        if reward_type not in _REWARD_TYPES:
            raise ValueError(f"reward_type must be one of {_REWARD_TYPES}, got {reward_type!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )

        self.size = int(size)
        self.map_style = map_style
        self.map_seed = None if map_seed is None else int(map_seed)
        self.horizon = int(horizon)
        self.max_step = float(max_step)
        self.goal_tolerance = float(goal_tolerance)
        self.collision_clearance = float(collision_clearance)
        self.inflation = float(inflation)
        self.min_separation = float(min_separation)
        self.reward_type = reward_type
        self.render_mode = render_mode
        self.tsdf_truncation = DEFAULT_TRUNCATION
        self._fixed_start = _check_point(start, "start")
        self._fixed_goal = _check_point(goal, "goal")

        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        point = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.observation_space = spaces.Dict(
            {
                "observation": point,
                "achieved_goal": point,
                "desired_goal": spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32),
                "map": spaces.Box(0, 1, shape=(self.size, self.size), dtype=np.uint8),
            }
        )

        self._half_g = self.size / 2.0
        self._sub_spacing = 0.25 * cell_size(self.size)
        self._sparse = reward_type == "sparse"
        self._map_cache: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray, list, list]] = {}
        self._plans: list[np.ndarray] = []
        self._trail: deque[tuple[float, float]] = deque(maxlen=_TRAIL_MAXLEN)
        self._base_image: np.ndarray | None = None
        self._ready = False

    # ------------------------------------------------------------------ map handling
    def _load_map(self, map_seed: int) -> None:
        cached = self._map_cache.get(map_seed)
        if cached is None:
            occ = generate_map(map_seed, self.size, self.map_style)
            grid = occ.astype(np.uint8)
            field = compute_tsdf(occ, truncation=self.tsdf_truncation)
            occ.flags.writeable = False
            grid.flags.writeable = False
            field.flags.writeable = False
            cached = (occ, grid, field, occ.ravel().tolist(), field.astype(float).ravel().tolist())
            self._map_cache = {map_seed: cached}  # keep only the latest map
        self._occupancy, self._map, self._tsdf, self._blocked_flat, self._tsdf_flat = cached
        self._map_seed = map_seed
        self._base_image = None

    @property
    def occupancy(self) -> np.ndarray:
        """Read-only bool ``(G, G)`` occupancy of the current map (True = obstacle)."""
        return self._occupancy

    @property
    def tsdf(self) -> np.ndarray:
        """Read-only float32 ``(G, G)`` TSDF of the current map (world units)."""
        return self._tsdf

    @property
    def position(self) -> np.ndarray:
        """Current agent position as a new float64 ``(2,)`` array."""
        return np.array((self._x, self._y))

    def _cell_blocked(self, x: float, y: float) -> bool:
        if not (-1.0 < x < 1.0 and -1.0 < y < 1.0):
            return True
        g = self.size
        c = int((x + 1.0) * self._half_g)
        r = int((y + 1.0) * self._half_g)
        if c >= g:
            c = g - 1
        if r >= g:
            r = g - 1
        return self._blocked_flat[r * g + c]

    def _clearance(self, x: float, y: float) -> float:
        g = self.size
        gm1 = g - 1
        u = (x + 1.0) * self._half_g - 0.5
        v = (y + 1.0) * self._half_g - 0.5
        u = 0.0 if u < 0.0 else (gm1 if u > gm1 else u)
        v = 0.0 if v < 0.0 else (gm1 if v > gm1 else v)
        c0 = int(u)
        r0 = int(v)
        fu = u - c0
        fv = v - r0
        c1 = c0 + 1 if c0 < gm1 else c0
        r1 = r0 + 1 if r0 < gm1 else r0
        t = self._tsdf_flat
        top = t[r0 * g + c0] * (1.0 - fu) + t[r0 * g + c1] * fu
        bot = t[r1 * g + c0] * (1.0 - fu) + t[r1 * g + c1] * fu
        return top * (1.0 - fv) + bot * fv

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start a new episode; see the module docstring for ``options``."""
        super().reset(seed=seed)
        options = {} if options is None else dict(options)
        unknown = set(options) - _RESET_OPTIONS
        if unknown:
            raise ValueError(
                f"unknown reset option(s) {sorted(unknown)}; expected a subset of "
                f"{sorted(_RESET_OPTIONS)}"
            )
        map_seed = options.get("map_seed", self.map_seed)
        if map_seed is None:
            map_seed = int(self.np_random.integers(0, 2**31 - 1))
        elif not _is_int(map_seed) or map_seed < 0:
            raise ValueError(f"options['map_seed'] must be an integer >= 0, got {map_seed!r}")
        start = _check_point(options["start"], "start") if "start" in options else None
        goal = _check_point(options["goal"], "goal") if "goal" in options else None
        if start is None:
            start = self._fixed_start
        if goal is None:
            goal = self._fixed_goal
        # Observations are float32: validate requested points at that precision.
        if start is not None:
            start = tuple(np.asarray(start, dtype=np.float32).astype(np.float64).tolist())
        if goal is not None:
            goal = tuple(np.asarray(goal, dtype=np.float32).astype(np.float64).tolist())

        self._load_map(int(map_seed))
        s, g = sample_start_goal(
            self._occupancy,
            self.np_random,
            min_separation=self.min_separation,
            inflation=self.inflation,
            start=start,
            goal=goal,
        )
        # Requested points were rounded to float32 above; sampled ones sit at least a quarter
        # cell inside their cell, so rounding cannot move them into an obstacle.
        s32 = s.astype(np.float32)
        g32 = g.astype(np.float32)
        expert = expert_plan(self._occupancy, s32, g32, self.horizon, self.inflation)

        self._start32 = s32
        self._goal32 = g32
        self._start32.flags.writeable = False
        self._goal32.flags.writeable = False
        self._x, self._y = float(s32[0]), float(s32[1])
        self._gx, self._gy = float(g32[0]), float(g32[1])
        self._collisions = 0
        self._path_length = 0.0
        self._plans = []
        self._trail.clear()
        if self.render_mode is not None:
            self._trail.append((self._x, self._y))
        self._ready = True

        dx, dy = self._x - self._gx, self._y - self._gy
        dist = math.sqrt(dx * dx + dy * dy)
        success = dist <= self.goal_tolerance
        clearance = self._clearance(self._x, self._y)
        info = self._info(success, False, False, clearance, dist)
        info["expert_path"] = expert
        return self._obs(), info

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Move by ``max_step * clip(action, -1, 1)``, stopping before obstacles."""
        if not self._ready:
            raise RuntimeError("call reset() before step()")
        a = action if type(action) is np.ndarray else np.asarray(action, dtype=np.float64)
        if a.shape != (2,):
            raise ValueError(f"action must have shape (2,), got shape {a.shape}")
        ax = float(a[0])
        ay = float(a[1])
        if not (math.isfinite(ax) and math.isfinite(ay)):
            raise ValueError(f"action must be finite, got {a!r}")
        ax = -1.0 if ax < -1.0 else (1.0 if ax > 1.0 else ax)
        ay = -1.0 if ay < -1.0 else (1.0 if ay > 1.0 else ay)
        dx = ax * self.max_step
        dy = ay * self.max_step

        x0, y0 = self._x, self._y
        n = int(math.sqrt(dx * dx + dy * dy) / self._sub_spacing) + 1
        nx, ny = x0, y0
        blocked = False
        for k in range(1, n + 1):
            t = k / n
            px = x0 + t * dx
            py = y0 + t * dy
            if self._cell_blocked(px, py):
                blocked = True
                break
            nx, ny = px, py
        if nx != x0 or ny != y0:
            # Keep the state exactly representable in float32, so that observations and the
            # reward computed from them agree bit-for-bit with the internal state.
            qx, qy = (float(v) for v in np.array((nx, ny), dtype=np.float32))
            if self._cell_blocked(qx, qy):
                qx, qy = x0, y0
            nx, ny = qx, qy
        self._x, self._y = nx, ny
        mx, my = nx - x0, ny - y0
        self._path_length += math.sqrt(mx * mx + my * my)
        if self.render_mode is not None:
            self._trail.append((nx, ny))

        clearance = self._clearance(nx, ny)
        collided = blocked or clearance <= self.collision_clearance
        if collided:
            self._collisions += 1
        gx, gy = nx - self._gx, ny - self._gy
        dist = math.sqrt(gx * gx + gy * gy)
        success = dist <= self.goal_tolerance
        if self._sparse:
            reward = 0.0 if success else -1.0
        else:
            reward = -dist
        info = self._info(success, collided, blocked, clearance, dist)
        return self._obs(), reward, success, False, info

    def _obs(self) -> dict[str, np.ndarray]:
        pos = np.array((self._x, self._y), dtype=np.float32)
        return {
            "observation": pos,
            "achieved_goal": pos.copy(),
            "desired_goal": self._goal32.copy(),
            "map": self._map.copy(),
        }

    def _info(
        self, success: bool, collided: bool, blocked: bool, clearance: float, dist: float
    ) -> dict[str, Any]:
        return {
            "is_success": success,
            "success": success,
            "collided": collided,
            "blocked": blocked,
            "collisions": self._collisions,
            "clearance": clearance,
            "distance_to_goal": dist,
            "path_length": self._path_length,
            "map_seed": self._map_seed,
            "tsdf": self._tsdf.copy(),
            "start": self._start32.copy(),
            "goal": self._goal32.copy(),
        }

    def compute_reward(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any = None
    ) -> np.ndarray | float:
        """Goal-conditioned reward, vectorised over any leading batch dimensions.

        Args:
            achieved_goal: ``(..., 2)`` positions.
            desired_goal: ``(..., 2)`` goals (broadcastable against ``achieved_goal``).
            info: ignored (accepted for the GoalEnv / HER interface; may be a list of dicts).

        Returns:
            ``0``/``-1`` (sparse) or ``-distance`` (dense): a float for unbatched inputs,
            otherwise a float64 array of the batch shape.
        """
        a = np.asarray(achieved_goal, dtype=np.float64)
        d = np.asarray(desired_goal, dtype=np.float64)
        diff = a[..., :2] - d[..., :2]
        dist = np.sqrt(diff[..., 0] * diff[..., 0] + diff[..., 1] * diff[..., 1])
        if self._sparse:
            reward = np.where(dist <= self.goal_tolerance, 0.0, -1.0)
        else:
            reward = -dist
        if reward.ndim == 0:
            return float(reward)
        return reward

    # ------------------------------------------------------------------ rendering
    def set_plans(self, plans: Sequence[np.ndarray] | None) -> None:
        """Set planned trajectories (each ``(H, 2)`` world points) to draw in ``render()``."""
        if plans is None:
            self._plans = []
            return
        out = []
        for i, plan in enumerate(plans):
            arr = np.asarray(plan, dtype=np.float64)
            if arr.ndim != 2 or arr.shape[1] != 2:
                raise ValueError(f"plans[{i}] must have shape (H, 2), got {arr.shape}")
            out.append(arr.copy())
        self._plans = out

    def render(self) -> np.ndarray | None:
        """RGB ``uint8`` image of the current state (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            gym.logger.warn(
                "Calling render() without a render_mode; use "
                'gym.make("fpg/Maze2D-v0", render_mode="rgb_array").'
            )
            return None
        if not self._ready:
            raise RuntimeError("call reset() before render()")
        if self._base_image is None:
            self._base_image = self._draw_base()
        img = self._base_image.copy()
        scale = img.shape[0] / self.size
        thick = max(1, int(round(scale / 3)))
        for i, plan in enumerate(self._plans):
            colour = _PLAN_COLOURS[i % len(_PLAN_COLOURS)]
            draw_polyline(img, plan, colour, max(1, thick - 1))
            for p in plan:
                draw_disk(img, p, 1.2 * thick, colour)
        if len(self._trail) >= 2:
            draw_polyline(img, np.asarray(self._trail), (40, 90, 220), thick)
        tol_px = max(2.0, self.goal_tolerance * img.shape[0] / 2.0)
        draw_disk(img, (self._gx, self._gy), tol_px, (30, 170, 60))
        draw_disk(img, (self._x, self._y), max(2.0, 1.5 * thick + 1), (220, 30, 30))
        return img

    def _draw_base(self) -> np.ndarray:
        scale = max(1, 384 // self.size)
        t = np.clip(self._tsdf.astype(np.float64) / self.tsdf_truncation, -1.0, 1.0)
        free_t = np.clip(t, 0.0, 1.0)[..., None]
        occ_t = np.clip(-t, 0.0, 1.0)[..., None]
        near = np.array([255.0, 205.0, 160.0])
        far = np.array([250.0, 250.0, 250.0])
        wall = np.array([95.0, 95.0, 110.0])
        deep = np.array([45.0, 45.0, 55.0])
        free_col = near + (far - near) * free_t
        occ_col = wall + (deep - wall) * occ_t
        col = np.where(self._occupancy[..., None], occ_col, free_col).astype(np.uint8)
        return np.repeat(np.repeat(col, scale, axis=0), scale, axis=1)

    def close(self) -> None:
        """Release rendering buffers (safe to call repeatedly)."""
        self._base_image = None
        self._plans = []
