"""FPG on an env we did not write: gymnasium-robotics' PointMaze (MuJoCo).

What a user needs to drive any goal-conditioned env with a map planner, shown on
``PointMaze_Medium-v3`` (``pip install "fpg-gym[robotics]"``):

* :class:`PointMazeFrame`: the observation adapter. PointMaze's ``maze_map`` (``1`` = wall,
  cells of ``maze_size_scaling`` world units, row 0 at the top, see
  ``gymnasium_robotics.envs.maze.maze.Maze.cell_rowcol_to_xy``) becomes a ``G x G`` occupancy
  grid in the planner's normalised frame ``[-1, 1]^2`` (fpg_gym's convention: row 0 at
  ``y = -1``, columns along ``x``, :mod:`fpg_gym.core.geometry`). The world square of side
  ``max(rows, cols) * scaling`` centred on the maze maps onto ``[-1, 1]^2``; anything outside
  the maze is wall. The 8 x 8 Medium maze gives exactly 8 x 8 grid cells per maze cell.
  :meth:`PointMazeFrame.planner_obs` turns a (batched) PointMaze observation dict into the
  planner's ``{"map", "observation", "desired_goal"}`` in that frame.
* :class:`PointMazePlanner`: the shipped Maze2D planner whose ``to_env_actions`` returns
  **position setpoints** (normalised frame, one per control step, along the planned polyline
  at a constant reference speed) instead of Maze2D displacements. ``FPGPolicyWrapper`` is used
  as it is: it samples, guides, blends, queues ``n_action_steps`` setpoints and replans.
* :class:`PDController`: D4RL's waypoint controller (``action = kp (target - pos) - kd vel``,
  clipped to the action box) turns a setpoint into PointMaze's 2-D force action, using the
  velocity in ``observation[2:4]``.
* :class:`PointMazeFPGAgent`: ``FPGPolicyWrapper`` + the adapter + the PD controller, with
  SB3's batched ``predict`` (and ``reset``/``seed_episode``), so :func:`fpg_gym.evaluate` runs it.
* :class:`PointMazeExpertAgent`: the "planner on its ``maze_map``": A* (:func:`fpg_gym.tasks.maze2d.expert.plan_path`)
  on the rasterised map, the same setpoints and the same controller.
* :func:`collect_pointmaze`: expert plans on PointMaze start/goal pairs in the ``fpg-gym-maze2d``
  dataset format; :func:`finetune_pointmaze` fine-tunes ``builtin:maze2d`` on them
  (``python -m fpg_gym.pointmaze finetune --out DIR``; the result ships as ``builtin:pointmaze``).
* :func:`evaluate_pointmaze`: expert and planner rows (``none``, ``fpg-ops+tg``) through
  :func:`fpg_gym.evaluate` on the same reset seeds (``python -m fpg_gym.pointmaze eval --json OUT``).

Importing this module registers PointMaze's episode metrics with the evaluation runner.
Measured results: ``docs/pointmaze.md``.

The guidance loss needs nothing new: :class:`~fpg_gym.wrappers.TSDFGuidance` computes the TSDF
from the adapted observation's ``map``.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from fpg_gym.core.geometry import bilinear_lookup, world_to_cell
from fpg_gym.core.geometry import tsdf as compute_tsdf
from fpg_gym.evaluation.metrics import register_episode_metrics
from fpg_gym.policies.adapter import ObsHistory
from fpg_gym.tasks.maze2d.expert import expert_plan, plan_path
from fpg_gym.tasks.maze2d.policy import Maze2DPlanner

__all__ = [
    "DEFAULT_ENV_ID",
    "PDController",
    "PointMazeExpertAgent",
    "PointMazeFPGAgent",
    "PointMazeFrame",
    "PointMazePlanner",
    "collect_pointmaze",
    "evaluate_pointmaze",
    "finetune_pointmaze",
    "make_pointmaze",
    "min_clearance",
    "pointmaze_metrics",
    "polyline_setpoints",
]

logger = logging.getLogger(__name__)

#: The PointMaze map used here: 8 x 8 cells rasterise to exactly 8 x 8 grid cells each on 64 x 64.
DEFAULT_ENV_ID = "PointMaze_Medium-v3"
#: PointMaze's control period (MuJoCo timestep 0.01 s, frame skip 1).
CONTROL_DT = 0.01


def make_pointmaze(env_id: str = DEFAULT_ENV_ID, **kwargs: Any) -> Any:
    """``gym.make(env_id, continuing_task=False, **kwargs)`` after registering gymnasium-robotics.

    ``continuing_task=False`` ends the episode at the goal (PointMaze's default keeps going).
    """
    import gymnasium as gym
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    kwargs.setdefault("continuing_task", False)
    return gym.make(env_id, **kwargs)


def pointmaze_metrics(info: Mapping[str, Any], rewards: Sequence[float]) -> dict[str, float | bool]:
    """PointMaze episode metrics: ``success`` (within 0.45 of the goal at the last step)."""
    return {"success": bool(info.get("success", False))}


try:  # registers the PointMaze ids, so that ``fpg_gym.evaluate("PointMaze_Medium-v3", ...)`` can make them
    import gymnasium_robotics as _gymnasium_robotics  # noqa: F401
except ImportError:  # the optional [robotics] extra is not installed
    _gymnasium_robotics = None

for _env_id in ("PointMaze_Medium-v3", "PointMaze_UMaze-v3", "PointMaze_Large-v3"):
    register_episode_metrics(_env_id, pointmaze_metrics)


# ---------------------------------------------------------------------------- the frame
class PointMazeFrame:
    """World <-> normalised frame and the rasterised occupancy grid of one PointMaze maze.

    Args:
        maze_map: PointMaze's ``maze_map`` (list of rows; ``1`` = wall, anything else free).
        scaling: ``maze_size_scaling`` (world units per maze cell).
        size: grid size ``G`` (the planner's ``map_size``).
    """

    def __init__(self, maze_map: Sequence[Sequence[Any]], scaling: float, size: int = 64) -> None:
        walls = np.array([[1 if cell == 1 else 0 for cell in row] for row in maze_map], dtype=np.uint8)
        if walls.ndim != 2 or walls.size == 0:
            raise ValueError(f"maze_map must be a non-empty list of equal-length rows, got shape {walls.shape}")
        self.walls = walls
        self.scaling = float(scaling)
        self.size = int(size)
        rows, cols = walls.shape
        self.x_center = cols / 2 * self.scaling  # gymnasium_robotics' Maze.x_map_center
        self.y_center = rows / 2 * self.scaling
        self.half_extent = max(rows, cols) * self.scaling / 2.0
        self.occupancy = self._rasterise()
        #: PointMaze's ball radius (0.1 world units) in normalised units.
        self.ball_radius = 0.1 / self.half_extent

    @classmethod
    def from_env(cls, env: Any, size: int = 64) -> PointMazeFrame:
        """The frame of a (possibly wrapped) PointMaze env."""
        maze = env.unwrapped.maze
        return cls(maze.maze_map, maze.maze_size_scaling, size)

    # world coordinates are PointMaze's (x, y), origin at the maze centre
    def to_normalised(self, xy: np.ndarray) -> np.ndarray:
        """World ``(..., 2)`` -> normalised ``(..., 2)`` (a linear map; the maze centre -> 0)."""
        return np.asarray(xy, dtype=np.float64) / self.half_extent

    def to_world(self, xy: np.ndarray) -> np.ndarray:
        """Normalised ``(..., 2)`` -> world ``(..., 2)``."""
        return np.asarray(xy, dtype=np.float64) * self.half_extent

    def maze_cell(self, xy: np.ndarray) -> tuple[int, int]:
        """PointMaze's ``cell_xy_to_rowcol`` of one world point (may be outside the maze)."""
        x, y = np.asarray(xy, dtype=np.float64).reshape(2)
        return int(np.floor((self.y_center - y) / self.scaling)), int(np.floor((x + self.x_center) / self.scaling))

    def cell_center(self, row: int, col: int) -> np.ndarray:
        """PointMaze's ``cell_rowcol_to_xy``: world centre of maze cell ``(row, col)``."""
        return np.array([(col + 0.5) * self.scaling - self.x_center, self.y_center - (row + 0.5) * self.scaling])

    def _rasterise(self) -> np.ndarray:
        g = self.size
        centres = -1.0 + (np.arange(g) + 0.5) * 2.0 / g
        yy, xx = np.meshgrid(centres, centres, indexing="ij")  # grid row r <-> y, col c <-> x
        world = self.to_world(np.stack([xx, yy], axis=-1))
        rows = np.floor((self.y_center - world[..., 1]) / self.scaling).astype(np.int64)
        cols = np.floor((world[..., 0] + self.x_center) / self.scaling).astype(np.int64)
        inside = (rows >= 0) & (rows < self.walls.shape[0]) & (cols >= 0) & (cols < self.walls.shape[1])
        occ = np.ones((g, g), dtype=np.uint8)
        occ[inside] = self.walls[rows[inside], cols[inside]]
        return occ

    def grid_cell(self, xy_world: np.ndarray) -> tuple[int, int]:
        """Grid ``(row, col)`` of a world point."""
        return tuple(int(v) for v in world_to_cell(self.to_normalised(xy_world), self.size))

    def planner_obs(self, obs: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """PointMaze observation dict (optionally batched) -> the planner's keys, normalised.

        Returns ``map`` (uint8 ``(G, G)`` or ``(B, G, G)``), ``observation`` (position),
        ``desired_goal`` and ``velocity`` (normalised units per second).
        """
        state = np.asarray(obs["observation"], dtype=np.float64)
        goal = np.asarray(obs["desired_goal"], dtype=np.float64)
        batched = state.ndim == 2
        grid = self.occupancy if not batched else np.broadcast_to(self.occupancy, (len(state), *self.occupancy.shape))
        return {
            "map": np.ascontiguousarray(grid),
            "observation": self.to_normalised(state[..., :2]).astype(np.float32),
            "desired_goal": self.to_normalised(goal[..., :2]).astype(np.float32),
            "velocity": self.to_normalised(state[..., 2:4]).astype(np.float32),
        }


# ---------------------------------------------------------------------------- control
def polyline_setpoints(points: np.ndarray, count: int, step: float, lookahead: float) -> np.ndarray:
    """``count`` setpoints along a polyline (its first row is the agent), ``step`` apart by arc length.

    Setpoint ``k`` (``k = 1..count``) is the point at arc length ``lookahead + k * step``, clamped
    to the polyline's end (the goal). Works on ``(K, 2)`` numpy polylines in any units.
    """
    pts = np.asarray(points, dtype=np.float64)
    seg = np.hypot(*np.diff(pts, axis=0).T) if len(pts) > 1 else np.zeros(0)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.minimum(lookahead + step * np.arange(1, count + 1), cum[-1])
    if cum[-1] <= 0:
        return np.repeat(pts[-1:], count, axis=0)
    return np.stack([np.interp(s, cum, pts[:, 0]), np.interp(s, cum, pts[:, 1])], axis=1)


def min_clearance(tsdf_grid: np.ndarray, plan: np.ndarray) -> float:
    """Smallest bilinear TSDF value along ``plan`` ``(K, 2)``, sampled every quarter grid cell."""
    pts = np.asarray(plan, dtype=np.float64)
    spacing = 0.25 * 2.0 / tsdf_grid.shape[0]
    dense = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        dense.append(a + (np.arange(1, n + 1)[:, None] / n) * (b - a))
    return float(bilinear_lookup(tsdf_grid, np.concatenate(dense)).min())


class PDController:
    """PointMaze force from a world setpoint: ``clip(kp (target - pos) - kd vel, -1, 1)`` (D4RL's gains)."""

    def __init__(self, kp: float = 10.0, kd: float = 1.0) -> None:
        self.kp = float(kp)
        self.kd = float(kd)

    def __call__(self, target: np.ndarray, pos: np.ndarray, vel: np.ndarray) -> np.ndarray:
        """Batched ``(B, 2)`` world target, position and velocity -> float32 ``(B, 2)`` actions."""
        action = self.kp * (np.asarray(target) - np.asarray(pos)) - self.kd * np.asarray(vel)
        return np.clip(action, -1.0, 1.0).astype(np.float32)


class PointMazePlanner(Maze2DPlanner):
    """The Maze2D planner, emitting position setpoints for a low-level controller.

    ``to_env_actions`` returns ``(B, H, 2)`` setpoints in the normalised frame: the points along
    the planned (blended) waypoint polyline at arc length ``lookahead + k * speed * dt``. The
    denoiser, map encoder, inpainting and weights are the Maze2D planner's.
    """

    speed: float = 0.5  # normalised units per second (2 world units/s on Medium)
    lookahead: float = 0.08  # normalised units ahead of the agent

    @classmethod
    def from_planner(cls, planner: Maze2DPlanner, speed: float = 0.5, lookahead: float = 0.08) -> PointMazePlanner:
        """Copy a loaded :class:`Maze2DPlanner` (e.g. ``load_policy("builtin:maze2d")``)."""
        new = cls(planner.config)
        new.load_state_dict(planner.state_dict())
        new.speed = float(speed)
        new.lookahead = float(lookahead)
        return new.to(planner.dtype).eval()

    def to_env_actions(self, chunk: torch.Tensor, obs_history: ObsHistory) -> torch.Tensor:
        points = chunk.detach().double().cpu().numpy()
        out = [polyline_setpoints(p, self.horizon, self.speed * CONTROL_DT, self.lookahead) for p in points]
        return torch.as_tensor(np.stack(out), dtype=chunk.dtype)


class _PointMazeAgentBase:
    """Shared batched ``predict`` plumbing: the frame, the PD controller, the action shape."""

    def __init__(self, frame: PointMazeFrame, controller: PDController | None = None) -> None:
        self.frame = frame
        self.controller = controller or PDController()

    def _actions(self, setpoints_norm: np.ndarray, obs: Mapping[str, Any]) -> np.ndarray:
        state = np.asarray(obs["observation"], dtype=np.float64).reshape(-1, 4)
        targets = self.frame.to_world(np.asarray(setpoints_norm, dtype=np.float64).reshape(-1, 2))
        return self.controller(targets, state[:, :2], state[:, 2:4])


class PointMazeFPGAgent(_PointMazeAgentBase):
    """The diffusion planner (with or without FPG) on PointMaze, SB3-``predict`` compatible.

    Every ``replan_every`` control steps (per env) the inner :class:`FPGPolicyWrapper` plans a
    start-to-goal polyline on the rasterised map from the current position; the setpoints along
    it are tracked by the PD controller.

    Args:
        policy: a :class:`Maze2DPlanner` (converted with :meth:`PointMazePlanner.from_planner`).
        frame: the env's :class:`PointMazeFrame`.
        guidance: guidance losses (e.g. ``[TSDFGuidance(margin=0.05)]``) or None.
        config: the sampler's :class:`FPGConfig`.
        replan_every: control steps between plans (at most the planner's horizon).
        speed, lookahead: setpoint reference speed (normalised units/s) and lookahead.
        controller: the PD controller.
    """

    def __init__(self, policy: Maze2DPlanner, frame: PointMazeFrame, guidance: Any = None, config: Any = None,
                 replan_every: int = 16, speed: float = 0.5, lookahead: float = 0.08,
                 controller: PDController | None = None, plan_batch_size: int | None = None) -> None:
        from fpg_gym.wrappers import FPGPolicyWrapper

        super().__init__(frame, controller)
        planner = policy if isinstance(policy, PointMazePlanner) else PointMazePlanner.from_planner(policy)
        planner.speed, planner.lookahead = float(speed), float(lookahead)
        if planner.config.map_size != frame.size:
            raise ValueError(f"planner map_size {planner.config.map_size} != frame size {frame.size}")
        self.wrapper = FPGPolicyWrapper(planner, guidance=guidance, config=config, n_action_steps=replan_every,
                                        plan_batch_size=plan_batch_size)
        self._tsdf = compute_tsdf(frame.occupancy.astype(bool))
        self.plans = 0
        self.plans_through_walls = 0

    def plan_clearance(self, plan: np.ndarray) -> float:
        """Smallest TSDF clearance (normalised units) along a plan's polyline, densified to 1/4 cell."""
        return min_clearance(self._tsdf, plan)

    @classmethod
    def from_env(cls, env: Any, policy: Maze2DPlanner, **kwargs: Any) -> PointMazeFPGAgent:
        """Agent for a (possibly wrapped) PointMaze env."""
        return cls(policy, PointMazeFrame.from_env(env, policy.config.map_size), **kwargs)

    def reset(self, n_envs: int | None = None) -> None:
        """Forget plans of all envs."""
        self.wrapper.reset(n_envs)

    def seed_episode(self, index: int, seed: int) -> None:
        """New episode in env ``index``; its sampler noise comes from ``seed``."""
        self.wrapper.seed_episode(index, seed)

    def predict(self, observation: Mapping[str, Any], state: Any = None, episode_start: np.ndarray | None = None,
                deterministic: bool = False) -> tuple[np.ndarray, Any]:
        """Batched (or single) PointMaze observation dict -> ``(actions, state)``."""
        batched = np.asarray(observation["observation"]).ndim == 2
        planner_obs = self.frame.planner_obs(observation)
        before = self.wrapper.decisions_made
        setpoints, _ = self.wrapper.predict(planner_obs, episode_start=episode_start)
        if self.wrapper.decisions_made != before:  # count plans whose polyline enters a wall (ball radius)
            for decision in self.wrapper.last_decisions:
                self.plans += 1
                self.plans_through_walls += self.plan_clearance(decision.chunk) < self.frame.ball_radius
        actions = self._actions(setpoints, observation)
        return (actions if batched else actions[0]), state


class PointMazeExpertAgent(_PointMazeAgentBase):
    """A* on the rasterised ``maze_map`` + the same setpoints and PD controller.

    Replans from the current position every ``replan_every`` control steps (per env).
    """

    def __init__(self, frame: PointMazeFrame, replan_every: int = 16, speed: float = 0.5, lookahead: float = 0.08,
                 inflation: float = 0.06, controller: PDController | None = None) -> None:
        super().__init__(frame, controller)
        self.replan_every = int(replan_every)
        self.speed, self.lookahead, self.inflation = float(speed), float(lookahead), float(inflation)
        self._queues: list[list[np.ndarray]] = []

    @classmethod
    def from_env(cls, env: Any, **kwargs: Any) -> PointMazeExpertAgent:
        """Expert for a (possibly wrapped) PointMaze env."""
        return cls(PointMazeFrame.from_env(env), **kwargs)

    def reset(self, n_envs: int | None = None) -> None:
        """Forget plans of all envs."""
        self._queues = [[] for _ in range(n_envs or 1)]

    def plan(self, start_norm: np.ndarray, goal_norm: np.ndarray) -> np.ndarray:
        """A* polyline (normalised frame) from ``start_norm`` to ``goal_norm``; straight line if unreachable."""
        try:
            return plan_path(self.frame.occupancy.astype(bool), start_norm, goal_norm, inflation=self.inflation)
        except ValueError:
            return np.stack([np.asarray(start_norm, float), np.asarray(goal_norm, float)])

    def predict(self, observation: Mapping[str, Any], state: Any = None, episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        """Batched (or single) PointMaze observation dict -> ``(actions, state)``."""
        batched = np.asarray(observation["observation"]).ndim == 2
        norm = self.frame.planner_obs(observation)
        pos = norm["observation"].reshape(-1, 2)
        goal = norm["desired_goal"].reshape(-1, 2)
        n = len(pos)
        if len(self._queues) != n:
            self.reset(n)
        starts = np.zeros(n, bool) if episode_start is None else np.asarray(episode_start, bool).reshape(n)
        setpoints = np.zeros((n, 2))
        for i in range(n):
            if starts[i]:
                self._queues[i] = []
            if not self._queues[i]:
                path = self.plan(pos[i], goal[i])
                self._queues[i] = list(
                    polyline_setpoints(path, self.replan_every, self.speed * CONTROL_DT, self.lookahead))
            setpoints[i] = self._queues[i].pop(0)
        actions = self._actions(setpoints, observation)
        return (actions if batched else actions[0]), state


# ---------------------------------------------------------------------------- data
def collect_pointmaze(out_dir: str | Path, episodes: int, seed_start: int = 0, env_id: str = DEFAULT_ENV_ID,
                      horizon: int = 32, size: int = 64, inflation: float = 0.06) -> Path:
    """Expert waypoint plans on PointMaze start/goal pairs, in the ``fpg-gym-maze2d`` v1 format.

    Episode ``i`` is ``env.reset(seed=seed_start + i)``; its start and goal (normalised frame)
    and :func:`fpg_gym.tasks.maze2d.expert.expert_plan` on the rasterised map are stored (``map_seeds``
    holds the reset seeds). :func:`fpg_gym.tasks.maze2d.train.train_maze2d` trains on the folder.
    """
    from fpg_gym import __version__
    from fpg_gym.tasks.maze2d.data import DATA_FILE, FORMAT_NAME, FORMAT_VERSION, META_FILE

    env = make_pointmaze(env_id)
    frame = PointMazeFrame.from_env(env, size)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    starts = np.zeros((episodes, 2), np.float32)
    goals = np.zeros((episodes, 2), np.float32)
    trajs = np.zeros((episodes, horizon, 2), np.float32)
    seeds = np.arange(seed_start, seed_start + episodes, dtype=np.int64)
    for i, seed in enumerate(seeds):
        obs, _ = env.reset(seed=int(seed))
        norm = frame.planner_obs(obs)
        starts[i], goals[i] = norm["observation"], norm["desired_goal"]
        trajs[i] = expert_plan(frame.occupancy.astype(bool), starts[i], goals[i], horizon, inflation)
    env.close()
    maps = np.broadcast_to(frame.occupancy, (episodes, size, size)).astype(np.uint8)
    np.savez_compressed(out / DATA_FILE, maps=maps, starts=starts, goals=goals, trajectories=trajs, map_seeds=seeds)
    meta = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "episodes": int(episodes), "horizon": int(horizon),
            "size": int(size), "map_style": f"gymnasium-robotics:{env_id}", "seed_start": int(seed_start),
            "seed_end": int(seed_start + episodes), "inflation": float(inflation), "min_separation": 0.0,
            "fpg_gym_version": __version__, "creation_args": {"env_id": env_id, "episodes": int(episodes),
                                                               "seed_start": int(seed_start)}}
    (out / META_FILE).write_text(json.dumps(meta, indent=2) + "\n")
    logger.info("wrote %d PointMaze expert plans to %s", episodes, out)
    return out


# ---------------------------------------------------------------------------- evaluation
#: Reset seeds of the evaluation episodes (training data uses seeds from 0; disjoint below a million).
EVAL_SEED_START = 1_000_000


def evaluate_pointmaze(checkpoints: Mapping[str, str], episodes: int = 50, seed_start: int = EVAL_SEED_START,
                       env_id: str = DEFAULT_ENV_ID, methods: Sequence[str] = ("none", "fpg-ops+tg"),
                       replan_every: int = 16, num_envs: int = 1, progress: bool = False) -> dict[str, Any]:
    """Expert and planner rows through :func:`fpg_gym.evaluate` on the same reset seeds.

    Args:
        checkpoints: row-name prefix -> checkpoint (``{"builtin": "builtin:maze2d", ...}``).
        episodes: episodes per row (reset seeds ``seed_start ...``).
        methods: ``"none"`` (plain sampling) and/or ``"fpg-ops+tg"`` (FPG-OPS-projected
            :class:`~fpg_gym.wrappers.TSDFGuidance`, margin 0.05, gamma 0.05), K = 4 candidates.
        replan_every: control steps between plans.

    Returns:
        ``{"rows": {name: {"metrics", "plans", "plans_through_walls", "wall_s"}}, "settings": {...}}``.
    """
    import time

    from fpg_gym.evaluation.runner import evaluate
    from fpg_gym.policies import load_policy
    from fpg_gym.wrappers import FPGConfig, TSDFGuidance

    env = make_pointmaze(env_id)
    seeds = list(range(seed_start, seed_start + episodes))
    kwargs = {"seeds": seeds, "num_envs": num_envs, "env_kwargs": {"continuing_task": False}, "progress": progress}
    rows: dict[str, Any] = {}
    t0 = time.perf_counter()
    expert = PointMazeExpertAgent.from_env(env, replan_every=replan_every)
    rows["expert (A* on maze_map)"] = {"metrics": evaluate(expert, env_id, **kwargs).metrics,
                                       "wall_s": time.perf_counter() - t0}
    for prefix, checkpoint in checkpoints.items():
        policy = load_policy(checkpoint)
        for method in methods:
            sampler_method, guided = {"none": ("none", False), "fpg-ops+tg": ("fpg-ops", True),
                                      "tg": ("tg", True)}[method]
            config = FPGConfig(method=sampler_method, gamma=0.05, num_candidates=4, tail_steps=4, seed=0)
            agent = PointMazeFPGAgent.from_env(env, policy, guidance=[TSDFGuidance(margin=0.05)] if guided else None,
                                               config=config, replan_every=replan_every)
            t0 = time.perf_counter()
            result = evaluate(agent, env_id, **kwargs)
            rows[f"{prefix} {method}"] = {"metrics": result.metrics, "plans": agent.plans,
                                          "plans_through_walls": agent.plans_through_walls,
                                          "plans_through_walls_rate": agent.plans_through_walls / max(agent.plans, 1),
                                          "wall_s": time.perf_counter() - t0}
            logger.info("replan_every=%d %s %s: success %.3f, plans through walls %d/%d", replan_every, prefix,
                        method, result.metrics["success"]["mean"], agent.plans_through_walls, agent.plans)
    env.close()
    return {"env_id": env_id, "rows": rows,
            "settings": {"episodes": episodes, "seeds": [seeds[0], seeds[-1]], "replan_every": replan_every,
                         "num_envs": num_envs, "checkpoints": dict(checkpoints), "candidates": 4,
                         "gamma": 0.05, "tsdf_margin": 0.05, "speed": PointMazePlanner.speed,
                         "lookahead": PointMazePlanner.lookahead, "pd_gains": [10.0, 1.0],
                         "max_episode_steps": 600}}


def finetune_pointmaze(out_dir: str | Path, data_dir: str | Path | None = None, episodes: int = 2000,
                       seed_start: int = 0, base: str = "builtin:maze2d", steps: int = 400, lr: float = 3e-4,
                       warmup_steps: int = 50, batch_size: int = 64, env_id: str = DEFAULT_ENV_ID,
                       progress: bool = False) -> dict[str, Any]:
    """Fine-tune a Maze2D planner (default ``builtin:maze2d``) on PointMaze expert plans.

    Collects :func:`collect_pointmaze` data (reset seeds ``seed_start ...``, disjoint from
    :data:`EVAL_SEED_START`) into ``data_dir`` (default ``out_dir/data``) unless it is already
    there, then trains with :func:`fpg_gym.policies.training.train_policy` (EMA, the 8 square
    symmetries). ``out_dir`` becomes a native checkpoint folder with ``train_summary.json``.
    """
    from fpg_gym.policies import load_policy
    from fpg_gym.policies.training import TrainConfig, train_policy
    from fpg_gym.tasks.maze2d.data import DATA_FILE
    from fpg_gym.tasks.maze2d.train import maze2d_batch_fn

    out = Path(out_dir)
    data = Path(data_dir) if data_dir is not None else out / "data"
    if not (data / DATA_FILE).is_file():
        collect_pointmaze(data, episodes=episodes, seed_start=seed_start, env_id=env_id)
    policy = load_policy(base)
    cfg = TrainConfig(steps=steps, batch_size=batch_size, lr=lr, warmup_steps=warmup_steps,
                      log_every=min(50, steps), save_every=max(100, steps), seed=0)
    batches = maze2d_batch_fn(data, cfg.batch_size, tsdf_truncation=policy.config.tsdf_truncation)
    summary = train_policy(policy, batches, out, cfg, progress=progress)
    logger.info("fine-tuned %s for %d steps in %.0f s, final loss %.4f", base, steps, summary["elapsed_s"],
                summary["final_loss"])
    return summary


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m fpg_gym.pointmaze eval --json out.json [...]`` or ``... finetune --out DIR [...]``."""
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    ev = sub.add_parser("eval", help="expert and planner rows through fpg_gym.evaluate")
    ev.add_argument("--json", required=True, help="output JSON")
    ev.add_argument("--checkpoint", action="append", default=None,
                    help="NAME=CHECKPOINT (repeatable; default builtin=builtin:maze2d)")
    ev.add_argument("--episodes", type=int, default=50)
    ev.add_argument("--replan-every", type=int, nargs="+", default=[16],
                    help="control steps between plans; several values give one condition each")
    ev.add_argument("--env-id", default=DEFAULT_ENV_ID)
    ft = sub.add_parser("finetune", help="collect PointMaze expert plans and fine-tune builtin:maze2d")
    ft.add_argument("--out", required=True, help="checkpoint folder")
    ft.add_argument("--data", default=None, help="dataset folder (default OUT/data)")
    ft.add_argument("--episodes", type=int, default=2000)
    ft.add_argument("--steps", type=int, default=400)
    ft.add_argument("--lr", type=float, default=3e-4)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if args.command == "finetune":
        finetune_pointmaze(args.out, args.data, episodes=args.episodes, steps=args.steps, lr=args.lr)
        return
    checkpoints = dict(item.split("=", 1) for item in (args.checkpoint or ["builtin=builtin:maze2d"]))
    out = {"env_id": args.env_id, "conditions": {
        f"replan_every={k}": evaluate_pointmaze(checkpoints, episodes=args.episodes, env_id=args.env_id,
                                                 replan_every=k) for k in args.replan_every}}
    path = Path(args.json)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=2) + "\n")
    logger.info("wrote %s", path)


if __name__ == "__main__":
    main()
