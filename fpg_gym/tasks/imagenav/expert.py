"""A* expert for ``fpg/ImageNav-v0``.

The expert plans on the scene's inflated floor grid (:meth:`fpg_gym.tasks.imagenav.scenes.Scene.plan`: A* of
:mod:`fpg_gym.core.geometry` on the occupancy grid inflated by
:data:`~fpg_gym.tasks.imagenav.scenes.PLAN_INFLATION`, then
line-of-sight shortcutting) and follows the path with a lookahead rule, producing the same kind of action as any
policy: one robot-frame waypoint, tracked by the env's controller
(:func:`~fpg_gym.tasks.imagenav.robot.track_waypoint`).

Following rule (:class:`ExpertConfig`): project the robot position on the path (never backwards), take the point
``lookahead`` metres further along, express it in the robot frame; when its bearing exceeds ``turn_bearing`` the
waypoint is shortened to ``turn_distance`` so that the controller turns (almost) in place instead of sweeping a wide
arc. The expert replans from the current position when it is more than ``replan_distance`` from the path (after a
perturbation).

Three ways to use it:

* :func:`expert_waypoint` ``(env)`` -> ``(2,)`` float32 waypoint for the current state of a (possibly wrapped)
  :class:`~fpg_gym.tasks.imagenav.env.ImageNavEnv`; it keeps its plan on the env.
* :class:`ImageNavExpertAgent`: an SB3-style ``predict`` agent. In :func:`fpg_gym.evaluate` (which builds its own
  envs) make the env expose the expert's waypoint as privileged observation:
  ``evaluate(ImageNavExpertAgent(), "fpg/ImageNav-v0", env_kwargs={"expert_obs": True}, ...)``; the agent then
  returns ``obs["expert_waypoint"]``. Given an env directly (``ImageNavExpertAgent(env)``) it calls
  :func:`expert_waypoint` on it instead.
* :func:`expert_rollout` ``(route)``: the kinematics alone (no rendering), for checking routes quickly.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from fpg_gym.core import geometry
from fpg_gym.tasks.imagenav.robot import track_waypoint
from fpg_gym.tasks.imagenav.routes import Route, get_route
from fpg_gym.tasks.imagenav.scenes import PLAN_INFLATION, ROBOT_RADIUS, Scene, get_scene

__all__ = ["ExpertConfig", "ImageNavExpert", "ImageNavExpertAgent", "expert_rollout", "expert_waypoint"]

SUCCESS_RADIUS = 0.5


@dataclass
class ExpertConfig:
    """Settings of the path follower (metres, radians)."""

    lookahead: float = 0.3
    turn_bearing: float = 0.5
    turn_distance: float = 0.05
    replan_distance: float = 0.5
    inflation: float = PLAN_INFLATION

    def __post_init__(self) -> None:
        for name in ("lookahead", "turn_bearing", "turn_distance", "replan_distance"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"ExpertConfig.{name} must be a finite number > 0, got {value!r}")
        if not (math.isfinite(self.inflation) and self.inflation >= ROBOT_RADIUS):
            raise ValueError(f"ExpertConfig.inflation must be >= the robot radius {ROBOT_RADIUS}, got {self.inflation}")


class ImageNavExpert:
    """Path follower for one episode: ``reset(scene, goal_xy, path=None)`` then ``waypoint(pose)`` every step."""

    def __init__(self, config: ExpertConfig | None = None) -> None:
        self.config = config or ExpertConfig()
        self.scene: Scene | None = None
        self.goal: np.ndarray | None = None
        self.path: np.ndarray | None = None
        self._cum = np.zeros(1)
        self._progress = 0.0

    def settings(self) -> dict[str, float]:
        return asdict(self.config)

    def reset(self, scene: Scene, goal_xy: np.ndarray, start_xy: np.ndarray | None = None,
              path: np.ndarray | None = None) -> None:
        """Start an episode towards ``goal_xy``; plan from ``start_xy`` unless a ``path`` is given."""
        self.scene = scene
        self.goal = np.asarray(goal_xy, dtype=np.float64)[:2].copy()
        if path is None:
            if start_xy is None:
                raise ValueError("reset() needs start_xy or path")
            path = self._plan(np.asarray(start_xy, dtype=np.float64)[:2])
        self._set_path(np.asarray(path, dtype=np.float64))

    def _plan(self, start: np.ndarray) -> np.ndarray:
        assert self.scene is not None and self.goal is not None
        path = self.scene.plan(start, self.goal, self.config.inflation)
        if path is None:  # e.g. pushed into the inflated zone: plan with the bare robot radius
            path = self.scene.plan(start, self.goal, ROBOT_RADIUS + 0.02)
        if path is None:
            path = np.stack([start, self.goal])
        return path

    def _set_path(self, path: np.ndarray) -> None:
        self.path = path
        seg = np.hypot(*np.diff(path, axis=0).T) if len(path) > 1 else np.zeros(0)
        self._cum = np.concatenate([[0.0], np.cumsum(seg)])
        self._progress = 0.0

    def _project(self, xy: np.ndarray) -> tuple[float, float]:
        if len(self.path) < 2:
            return 0.0, float(np.hypot(*(xy - self.path[0])))
        # look only 2 m ahead of the current progress, so that a path folding back is not skipped
        return geometry.project_onto_path(self.path, self._cum, self._progress, xy, lookahead=2.0)

    def waypoint(self, pose: np.ndarray) -> np.ndarray:
        """Robot-frame waypoint ``(2,)`` float32 for the robot at ``pose = (x, y, yaw)``."""
        if self.path is None:
            raise RuntimeError("ImageNavExpert.waypoint() before reset()")
        cfg = self.config
        xy = np.asarray(pose[:2], dtype=np.float64)
        yaw = float(pose[2])
        s, dist = self._project(xy)
        if dist > cfg.replan_distance:
            self._set_path(self._plan(xy))
            s, dist = self._project(xy)
        self._progress = max(self._progress, s)
        target_s = self._progress + cfg.lookahead
        if target_s >= self._cum[-1]:
            target = self.path[-1]
        else:
            target = np.array([np.interp(target_s, self._cum, self.path[:, k]) for k in range(2)])
        dx, dy = target - xy
        c, sn = math.cos(yaw), math.sin(yaw)
        local = np.array([c * dx + sn * dy, -sn * dx + c * dy])
        d = float(np.hypot(*local))
        if d > 1e-9 and abs(math.atan2(local[1], local[0])) > cfg.turn_bearing:
            local = local * (min(d, cfg.turn_distance) / d)
        peak = float(np.max(np.abs(local)))
        if peak > 1.0:
            local = local / peak
        return local.astype(np.float32)


def expert_waypoint(env: Any) -> np.ndarray:
    """The expert's waypoint ``(2,)`` float32 for the current state of an ImageNav env (wrapped or not).

    The plan is made at the first call of an episode (from the env's precomputed expert path) and kept on the env
    (attribute ``_fpg_expert``); it replans after perturbations.
    """
    base = env.unwrapped
    if getattr(base, "_pose", None) is None:
        raise RuntimeError("expert_waypoint() needs an env that has been reset")
    state = getattr(base, "_fpg_expert", None)
    if state is None or state[0] != base.episode_id:
        expert = ImageNavExpert()
        expert.reset(base.scene, base.goal_pose[:2], path=base.expert_path)
        state = (base.episode_id, expert)
        base._fpg_expert = state
    return state[1].waypoint(base._pose)


class ImageNavExpertAgent:
    """SB3-style agent that returns the expert's waypoints.

    Args:
        env: optional env (or vector env's list of envs) to query with :func:`expert_waypoint`. Without it the agent
            reads ``obs["expert_waypoint"]``, which the env adds when made with ``expert_obs=True`` (use that in
            :func:`fpg_gym.evaluate`).
    """

    def __init__(self, env: Any = None) -> None:
        self.envs = None if env is None else (list(env) if isinstance(env, (list, tuple)) else [env])

    def reset(self, *args: Any) -> None:  # the runner calls reset(n_envs)
        return None

    def predict(self, observation: dict[str, np.ndarray], state: Any = None, episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        if self.envs is not None:
            acts = np.stack([expert_waypoint(e) for e in self.envs])
            batched = np.asarray(observation["image"]).ndim == 4
            return (acts if batched else acts[0]), state
        if "expert_waypoint" not in observation:
            raise KeyError("observation has no 'expert_waypoint': make the env with expert_obs=True "
                           "(gym.make('fpg/ImageNav-v0', expert_obs=True)) or give the agent the env")
        return np.asarray(observation["expert_waypoint"], dtype=np.float32).copy(), state


def expert_rollout(route: str | Route, max_steps: int = 400, config: ExpertConfig | None = None,
                   success_radius: float = SUCCESS_RADIUS) -> dict[str, Any]:
    """Run the expert on ``route`` with the env's kinematics only (no rendering).

    Returns ``success``, ``steps``, ``collisions`` (contact events), ``path_length``, ``shortest_path_length``,
    ``min_clearance`` (m, robot surface to obstacles), ``poses`` ``(T+1, 3)`` and ``actions`` ``(T, 2)``.
    """
    route = get_route(route)
    scene = get_scene(route.scene_id)
    expert = ImageNavExpert(config)
    expert.reset(scene, np.asarray(route.goal[:2]), start_xy=np.asarray(route.start[:2]))
    shortest = geometry.path_length(expert.path)
    pose = np.asarray(route.start, dtype=np.float64)
    goal = np.asarray(route.goal[:2], dtype=np.float64)
    poses, actions = [pose.copy()], []
    collisions, length, in_contact = 0, 0.0, False
    min_clear = float(scene.clearance(pose[:2])) - ROBOT_RADIUS
    success = False
    for _ in range(max_steps):
        a = expert.waypoint(pose)
        pose, blocked, moved = track_waypoint(scene, pose, a)
        collisions += int(blocked and not in_contact)
        in_contact = blocked
        length += moved
        poses.append(pose.copy())
        actions.append(a)
        min_clear = min(min_clear, float(scene.clearance(pose[:2])) - ROBOT_RADIUS)
        if np.hypot(*(pose[:2] - goal)) <= success_radius:
            success = True
            break
    return {"success": success, "steps": len(actions), "collisions": collisions, "path_length": length,
            "shortest_path_length": shortest, "min_clearance": min_clear, "poses": np.asarray(poses),
            "actions": np.asarray(actions, dtype=np.float32)}
