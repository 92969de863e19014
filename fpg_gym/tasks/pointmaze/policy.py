"""The planner on PointMaze: :class:`PointMazePlanner` (setpoints instead of displacements) and
:class:`PointMazeFPGAgent` (``FPGPolicyWrapper`` + frame + PD controller, SB3's ``predict``)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

from fpg_gym.core.geometry import tsdf as compute_tsdf
from fpg_gym.policies.adapter import ObsHistory
from fpg_gym.tasks.maze2d.policy import Maze2DPlanner
from fpg_gym.tasks.pointmaze.control import PDController, _PointMazeAgentBase, min_clearance, polyline_setpoints
from fpg_gym.tasks.pointmaze.env import CONTROL_DT, PointMazeFrame

__all__ = ["PointMazeFPGAgent", "PointMazePlanner"]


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
        speed: setpoint reference speed (normalised units/s).
        lookahead: setpoint lookahead along the plan (normalised units).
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
