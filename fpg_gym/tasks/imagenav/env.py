"""ImageNav: image-goal navigation of a differential-drive robot along a topological map of images.

## Description

A robot (disk of radius 0.18 m, kinematic differential drive) must drive from a start pose to a goal pose in a
procedurally generated scene (:mod:`fpg_gym.tasks.imagenav.scenes`: ``"open"`` outdoor-like yards, 16 m x 16 m, or
``"indoor"`` flats of rooms, corridors and furniture, 12 m x 12 m; per-wall colours and procedural textures). It
sees only egocentric 96 x 96 RGB images (and optionally metric depth) rendered by pybullet's TinyRenderer in
``DIRECT`` mode, plus a *topological map*: the images taken along the expert's path every ``node_spacing`` (1 m,
spacing equalised so the last node is the goal), ending with the goal image. This is the setting of ViNT / NoMaD
style navigation policies.

Each episode follows one *route*: start pose, goal pose and the scene. The fixed, versioned suite
(:data:`fpg_gym.tasks.imagenav.routes.ROUTE_SUITE` ``"v0"``, :func:`fpg_gym.tasks.imagenav.routes.list_routes`) has
``"open-{s}-{r}"`` (3 scenes x 3 routes) and ``"indoor-{s}-{r}"`` (5 scenes x 2 routes); the expert needs
64-143 steps on them.

World frame: metres, yaw in radians; robot frame: ``x`` forward, ``y`` left. One step is ``dt = 0.25 s``.

## Action Space

``Box(-1, 1, (2,), float32)``: one waypoint ``(x, y)`` in the robot frame (m). It is tracked for one ``dt`` by the
controller of :func:`fpg_gym.tasks.imagenav.robot.track_waypoint`: the robot follows the circular arc tangent to its
heading through the waypoint, at the speed that would reach it within ``dt``, scaled down (same arc) to
``v <= 0.5 m/s``, ``|w| <= 1.5 rad/s``; a waypoint behind the robot (bearing beyond +-90 degrees) makes it turn in
place towards it; ``(0, 0)`` stands still. So a waypoint 0.125 m straight ahead is full speed, and the robot covers
at most 0.125 m per step. Components outside ``[-1, 1]`` are clipped; an action whose shape is not ``(2,)`` or that
contains NaN or inf raises ``ValueError``. The motion is checked for collision in 5 sub-steps against the exact 2-D
obstacle geometry: the robot stops at the last free sub-step (it never penetrates); such a step is *blocked*.

## Observation Space

``Dict``:

| key               | space                                | meaning                                             |
|-------------------|--------------------------------------|-----------------------------------------------------|
| `image`           | `Box(0, 255, (96, 96, 3), uint8)`    | current egocentric RGB                              |
| `context`         | `Box(0, 255, (C, 96, 96, 3), uint8)` | the ``C = context_size`` previous frames, oldest    |
|                   |                                      | first (at reset: the first frame repeated)          |
| `goal_image`      | `Box(0, 255, (96, 96, 3), uint8)`    | the last node of the topological map                |
| `subgoal_image`   | `Box(0, 255, (96, 96, 3), uint8)`    | the next node, chosen by a privileged oracle        |
| `depth`           | `Box(0, 20, (96, 96), float32)`      | metric z-depth (m) of `image` (``depth=True``)      |
| `expert_waypoint` | `Box(-1, 1, (2,), float32)`          | the A* expert's action, privileged                  |
|                   |                                      | (only with ``expert_obs=True``)                     |

The oracle localiser projects the robot position on the expert path (searching at most 2 m ahead of its previous
progress, never backwards, and not updating while the robot is more than 1.5 m from the path) and picks the first
node strictly ahead of that progress; ``info["node_index"]`` never decreases. With a user-supplied topological map
(``options["topomap"]``) its ``M`` nodes are assumed evenly spaced along the expert path.

The camera (``env.unwrapped.camera``, :class:`fpg_gym.tasks.imagenav.robot.Camera`) sits at the robot centre 0.5 m
above the floor, looks along the heading, 90 degree field of view, near 0.05 m, far 20 m (sky pixels: 20 m);
``camera.backproject(depth)`` gives robot-frame points ``(96, 96, 3)`` (the formula is in its docstring).

## Rewards

``(g_prev - g) - collision_penalty * new_collision + success_bonus * success`` with ``g`` the geodesic distance to
the goal (m, 8-connected on the 0.1 m grid inflated by the robot radius), ``collision_penalty = 0.5`` and
``success_bonus = 5``: following the shortest path earns about its length.

## Starting State

The route comes from ``options["route"]`` of ``reset``, else from the constructor's ``route``, else it is drawn
uniformly from the suite with the env's ``np_random`` (so ``reset(seed=s)`` fixes it). A route is a suite id or a
:class:`fpg_gym.tasks.imagenav.routes.Route` (any scene, e.g. training scenes ``"train-indoor-3"``). The robot starts
exactly at the route's start pose; everything is deterministic given the route (and the seed when the route is
drawn). ``options["topomap"]``: a user topological map, a list or array of ``(96, 96, 3)`` uint8 images (at least
one; the last one is the goal image), replacing the rendered one.

## Episode End

* Termination: success (``info["is_success"]``: within ``success_radius`` = 0.5 m of the goal position), or
  ``collisions >= max_collisions`` (10).
* Truncation: the ``TimeLimit`` of ``gym.make("fpg/ImageNav-v0")`` (400 steps); the raw env never truncates.

## Info

``pose`` (float64 ``(3,)`` x, y, yaw), ``goal_pose``, ``collisions`` (int: contact events so far, a contact event
being a blocked step that follows an unblocked one), ``collided`` (this step is blocked), ``path_length`` (m
travelled), ``shortest_path_length`` (the expert's planned path, A* on the grid inflated by 0.35 m then
line-of-sight shortcutting), ``distance_to_goal`` (Euclidean, m), ``geodesic_distance_to_goal``, ``is_success``,
``spl`` (``success * shortest / max(path_length, shortest)``, meaningful at episode end), ``node_index`` (the
oracle's subgoal node), ``num_nodes``, ``route_id``, ``scene_id``, ``route_suite``.

## Arguments

```python
gym.make("fpg/ImageNav-v0", route=None, depth=True, context_size=3, success_radius=0.5, max_collisions=10,
         node_spacing=1.0, collision_penalty=0.5, success_bonus=5.0, expert_obs=False, render_mode=None)
```

* ``route``: a suite route id / :class:`~fpg_gym.tasks.imagenav.routes.Route` used at every reset, or None (drawn).
* ``depth``: include the ``depth`` observation.
* ``context_size``: number of past frames in ``context`` (int >= 1).
* ``success_radius``, ``max_collisions``, ``node_spacing``, ``collision_penalty``, ``success_bonus``: see above.
* ``expert_obs``: add the privileged ``expert_waypoint`` observation (for
  :class:`fpg_gym.tasks.imagenav.expert.ImageNavExpertAgent` in the evaluation runner).
* ``render_mode``: None or ``"rgb_array"``: :meth:`render` returns a top-down map (3 px per 0.1 m): floor
  texture, obstacles dark, expert path (orange), topological nodes (blue, current subgoal yellow), trail (red),
  goal (green disk of ``success_radius``), robot (white disk with a heading tick).

Unknown keyword arguments raise ``TypeError``; invalid values and unknown route or scene ids raise ``ValueError``
(listing the valid ids).

## Version History

* v0: initial version (route suite v0).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from fpg_gym.core import geometry
from fpg_gym.core.raster import draw_disk, draw_polyline
from fpg_gym.tasks.imagenav.render import SceneRenderer, bench_render
from fpg_gym.tasks.imagenav.robot import Camera, track_waypoint
from fpg_gym.tasks.imagenav.routes import ROUTE_SUITE, Route, get_route, list_routes
from fpg_gym.tasks.imagenav.scenes import ROBOT_RADIUS, Scene, get_scene

__all__ = ["IMAGE_SHAPE", "ImageNavEnv", "bench_render", "check_topomap", "route_table"]

IMAGE_SHAPE = (96, 96, 3)
_OPTION_KEYS = ("route", "topomap")


def _number(value: Any, name: str, lo: float, strict: bool = False) -> float:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))
    ok = ok and math.isfinite(value) and (value > lo if strict else value >= lo)
    if not ok:
        raise ValueError(f"{name} must be a finite number {'>' if strict else '>='} {lo}, got {value!r}")
    return float(value)


def _int(value: Any, name: str, lo: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < lo:
        raise ValueError(f"{name} must be an integer >= {lo}, got {value!r}")
    return int(value)


def check_topomap(topomap: Any) -> np.ndarray:
    """Validate a user topological map (a non-empty list / array of ``(96, 96, 3)`` uint8 images) -> ``(M, 96, 96, 3)``.
    """
    if isinstance(topomap, np.ndarray):
        arr = topomap
        if arr.ndim == 3:
            raise ValueError(f"topomap must be a list or an (M, 96, 96, 3) array of images; got one image of shape "
                             f"{arr.shape} (wrap it in a list)")
    elif isinstance(topomap, (list, tuple)):
        if not topomap:
            raise ValueError("topomap must contain at least one (96, 96, 3) uint8 image (the goal), got an empty list")
        for i, img in enumerate(topomap):
            img = np.asarray(img)
            if img.shape != IMAGE_SHAPE or img.dtype != np.uint8:
                raise ValueError(f"topomap[{i}] must be a (96, 96, 3) uint8 image, got shape {img.shape} "
                                 f"dtype {img.dtype}")
        arr = np.stack([np.asarray(img) for img in topomap])
    else:
        raise ValueError(f"topomap must be a list or an (M, 96, 96, 3) uint8 array, got {type(topomap).__name__}")
    if arr.ndim != 4 or arr.shape[1:] != IMAGE_SHAPE or arr.shape[0] < 1:
        raise ValueError(f"topomap must have shape (M, 96, 96, 3) with M >= 1, got {arr.shape}")
    if arr.dtype != np.uint8:
        raise ValueError(f"topomap images must be uint8 (0-255), got dtype {arr.dtype}")
    return np.ascontiguousarray(arr).copy()


class ImageNavEnv(gym.Env):
    """Image-goal navigation with a topological map (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        route: str | Route | None = None,
        depth: bool = True,
        context_size: int = 3,
        success_radius: float = 0.5,
        max_collisions: int = 10,
        node_spacing: float = 1.0,
        collision_penalty: float = 0.5,
        success_bonus: float = 5.0,
        expert_obs: bool = False,
        render_mode: str | None = None,
    ) -> None:
        self._route_arg = None if route is None else get_route(route)
        self.depth = bool(depth)
        self.context_size = _int(context_size, "context_size", 1)
        self.success_radius = _number(success_radius, "success_radius", 0.0, strict=True)
        self.max_collisions = _int(max_collisions, "max_collisions", 1)
        self.node_spacing = _number(node_spacing, "node_spacing", 0.0, strict=True)
        self.collision_penalty = _number(collision_penalty, "collision_penalty", 0.0)
        self.success_bonus = _number(success_bonus, "success_bonus", 0.0)
        self.expert_obs = bool(expert_obs)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.camera = Camera()
        img = spaces.Box(0, 255, IMAGE_SHAPE, np.uint8)
        obs = {
            "image": img,
            "context": spaces.Box(0, 255, (self.context_size, *IMAGE_SHAPE), np.uint8),
            "goal_image": img,
            "subgoal_image": img,
        }
        if self.depth:
            obs["depth"] = spaces.Box(0.0, self.camera.far, IMAGE_SHAPE[:2], np.float32)
        if self.expert_obs:
            obs["expert_waypoint"] = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = spaces.Dict(obs)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._renderer = SceneRenderer(self.camera)
        self.route: Route | None = None
        self.scene: Scene | None = None
        self.topomap: np.ndarray | None = None
        self.expert_path: np.ndarray | None = None
        self.node_poses: np.ndarray | None = None
        self.goal_pose: np.ndarray | None = None
        self.episode_id = 0
        self._pose: np.ndarray | None = None
        self._map_base: np.ndarray | None = None
        self._map_key: str | None = None

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - set(_OPTION_KEYS))
        if unknown:
            raise ValueError(f"unknown reset options {unknown}; valid: {list(_OPTION_KEYS)}")
        if options.get("route") is not None:
            route = get_route(options["route"])
        elif self._route_arg is not None:
            route = self._route_arg
        else:
            ids = list_routes()
            route = get_route(ids[int(self.np_random.integers(len(ids)))])
        user_map = check_topomap(options["topomap"]) if options.get("topomap") is not None else None
        scene = get_scene(route.scene_id)
        path = scene.plan(route.start[:2], route.goal[:2])
        if path is None:
            raise ValueError(f"route {route.route_id!r}: the goal is not reachable from the start in {scene.scene_id}")
        self.route, self.scene, self.expert_path = route, scene, path
        self._renderer.load(scene)
        self.goal_pose = np.asarray(route.goal, dtype=np.float64)
        self._shortest = geometry.path_length(path)
        self._cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
        n_nodes = max(2, int(math.ceil(self._shortest / self.node_spacing - 1e-9)) + 1)
        node_s = np.linspace(0.0, self._shortest, n_nodes)
        self.node_poses = self._poses_along(node_s)
        if user_map is None:
            self.topomap = np.stack([self._renderer.render(p)[0] for p in self.node_poses])
        else:
            self.topomap = user_map
        m = len(self.topomap)
        self._node_s = np.linspace(0.0, self._shortest, m) if m > 1 else np.array([self._shortest])
        self._progress = 0.0
        self._node_index = 0
        self._update_node()
        self._pose = np.asarray(route.start, dtype=np.float64).copy()
        self._collisions = 0
        self._in_contact = False
        self._collided = False
        self._path_length = 0.0
        self._success = False
        self._geo = scene.geodesic_distance(self._pose[:2], self.goal_pose[:2])
        self._trail = [self._pose[:2].copy()]
        self.episode_id += 1
        self._fpg_expert = None
        rgb, depth = self._renderer.render(self._pose)
        self._frames: deque[np.ndarray] = deque([rgb] * (self.context_size + 1), maxlen=self.context_size + 1)
        self._depth = depth
        self._success = self._dist_to_goal() <= self.success_radius
        return self._obs(), self._info()

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if self._pose is None:
            raise RuntimeError("call reset() before step()")
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise ValueError(f"action must be a finite (2,) robot-frame waypoint (x, y), got {action!r}") from err
        if a.shape != (2,):
            raise ValueError(f"action must have shape (2,) (one robot-frame waypoint x, y in metres), got shape "
                             f"{a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite (no NaN / inf waypoints), got {a.tolist()}")
        a = np.clip(a, -1.0, 1.0)
        assert self.scene is not None and self.goal_pose is not None
        self._pose, blocked, moved = track_waypoint(self.scene, self._pose, a)
        new_collision = blocked and not self._in_contact
        self._collisions += int(new_collision)
        self._in_contact = self._collided = blocked
        self._path_length += moved
        self._trail.append(self._pose[:2].copy())
        rgb, depth = self._renderer.render(self._pose)
        self._frames.append(rgb)
        self._depth = depth
        self._update_progress()
        geo = self.scene.geodesic_distance(self._pose[:2], self.goal_pose[:2])
        self._success = self._dist_to_goal() <= self.success_radius
        reward = (self._geo - geo) - self.collision_penalty * float(new_collision)
        reward += self.success_bonus * float(self._success)
        self._geo = geo
        terminated = self._success or self._collisions >= self.max_collisions
        return self._obs(), float(reward), bool(terminated), False, self._info()

    # ------------------------------------------------------------------ internals
    def _poses_along(self, s: np.ndarray) -> np.ndarray:
        path, cum = self.expert_path, self._cum
        xs = np.interp(s, cum, path[:, 0])
        ys = np.interp(s, cum, path[:, 1])
        seg = np.diff(path, axis=0)
        heads = np.arctan2(seg[:, 1], seg[:, 0]) if len(seg) else np.zeros(1)
        k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, max(len(heads) - 1, 0))
        yaw = heads[k]
        yaw = np.where(s >= cum[-1] - 1e-9, self.goal_pose[2], yaw)
        return np.stack([xs, ys, yaw], axis=1)

    def _update_progress(self) -> None:
        path, cum = self.expert_path, self._cum
        xy = self._pose[:2]
        a, b = path[:-1], path[1:]
        ab = b - a
        seg = np.hypot(*ab.T)
        safe = np.where(seg > 0, seg, 1.0)
        t = np.clip(np.einsum("ij,ij->i", xy - a, ab) / (safe * safe), 0.0, 1.0)
        s = cum[:-1] + t * seg
        d = np.hypot(*(a + t[:, None] * ab - xy).T)
        ok = (s >= self._progress - 1e-9) & (s <= self._progress + 2.0)
        if ok.any():
            d = np.where(ok, d, np.inf)
            k = int(np.argmin(d))
            if d[k] <= 1.5:
                self._progress = max(self._progress, float(s[k]))
        self._update_node()

    def _update_node(self) -> None:
        ahead = np.nonzero(self._node_s > self._progress + 1e-6)[0]
        k = int(ahead[0]) if len(ahead) else len(self._node_s) - 1
        self._node_index = max(self._node_index, k)

    def _dist_to_goal(self) -> float:
        return float(np.hypot(*(self._pose[:2] - self.goal_pose[:2])))

    def _obs(self) -> dict[str, np.ndarray]:
        frames = list(self._frames)
        obs = {
            "image": frames[-1].copy(),
            "context": np.stack(frames[:-1]),
            "goal_image": self.topomap[-1].copy(),
            "subgoal_image": self.topomap[self._node_index].copy(),
        }
        if self.depth:
            obs["depth"] = self._depth.copy()
        if self.expert_obs:
            from fpg_gym.tasks.imagenav.expert import expert_waypoint

            obs["expert_waypoint"] = expert_waypoint(self)
        return obs

    def _info(self) -> dict[str, Any]:
        shortest = self._shortest
        spl = float(self._success) * shortest / max(self._path_length, shortest, 1e-9)
        return {
            "pose": self._pose.copy(),
            "goal_pose": self.goal_pose.copy(),
            "collisions": int(self._collisions),
            "collided": bool(self._collided),
            "path_length": float(self._path_length),
            "shortest_path_length": float(shortest),
            "distance_to_goal": self._dist_to_goal(),
            "geodesic_distance_to_goal": float(self._geo),
            "is_success": bool(self._success),
            "spl": float(spl),
            "node_index": int(self._node_index),
            "num_nodes": int(len(self.topomap)),
            "route_id": self.route.route_id,
            "scene_id": self.route.scene_id,
            "route_suite": ROUTE_SUITE,
        }

    # ------------------------------------------------------------------ rendering
    def render(self) -> np.ndarray | None:
        """Top-down RGB map (``render_mode="rgb_array"``), see the module docstring."""
        if self.render_mode is None:
            gym.logger.warn('Calling render() without a render_mode; use gym.make("fpg/ImageNav-v0", '
                            'render_mode="rgb_array").')
            return None
        if self._pose is None:
            raise RuntimeError("call reset() before render()")
        scene = self.scene
        if self._map_key != scene.scene_id:
            self._map_base = _map_base(scene)
            self._map_key = scene.scene_id
        img = self._map_base.copy()
        side = img.shape[0]

        def px(points: np.ndarray) -> np.ndarray:  # world -> maze2d drawing coords with north up
            p = np.asarray(points, dtype=np.float64) / scene.half
            return np.stack([p[..., 0], -p[..., 1]], axis=-1)

        m_per_px = scene.size / side
        draw_polyline(img, px(self.expert_path), (255, 150, 30), 2)
        for i, node in enumerate(self.node_poses if len(self.node_poses) == len(self.topomap) else []):
            colour = (250, 230, 40) if i == self._node_index else (40, 90, 230)
            draw_disk(img, px(node[:2]), 3.0, colour)
        if len(self._trail) >= 2:
            draw_polyline(img, px(np.asarray(self._trail)), (220, 40, 40), 2)
        draw_disk(img, px(self.goal_pose[:2]), self.success_radius / m_per_px, (40, 180, 70))
        draw_disk(img, px(self._pose[:2]), ROBOT_RADIUS / m_per_px, (255, 255, 255))
        tip = self._pose[:2] + 0.3 * np.array([math.cos(self._pose[2]), math.sin(self._pose[2])])
        draw_polyline(img, px(np.stack([self._pose[:2], tip])), (20, 20, 20), 2)
        return img

    def close(self) -> None:
        """Disconnect the pybullet client and release the texture folder (idempotent).

        The renderers of a process share one ``fpg_imagenav_tex_*`` folder; the last one closed removes it, so
        closing every env (e.g. ``AsyncVectorEnv.close()``, which closes the env in each worker) leaves none.
        """
        self._renderer.close()
        self._map_base = None
        self._map_key = None


def _map_base(scene: Scene) -> np.ndarray:
    import cv2

    scale = 3
    side = scene.grid_size * scale
    floor = cv2.resize(scene.floor_image, (side, side), interpolation=cv2.INTER_AREA)
    occ = np.flipud(scene.occupancy)  # row 0 at y = +size/2 (north up)
    occ = np.repeat(np.repeat(occ, scale, axis=0), scale, axis=1)
    img = (0.55 * floor + 0.45 * 255).astype(np.uint8)
    img[occ] = (60, 60, 70)
    return img


def route_table() -> list[dict[str, Any]]:
    """Rows ``route_id, scene_id, start, goal, shortest_path_length`` of the suite (for documentation)."""
    rows = []
    for rid in list_routes():
        r = get_route(rid)
        path = get_scene(r.scene_id).plan(r.start[:2], r.goal[:2])
        rows.append({"route_id": rid, "scene_id": r.scene_id, "start": r.start, "goal": r.goal,
                     "shortest_path_length": geometry.path_length(path)})
    return rows
