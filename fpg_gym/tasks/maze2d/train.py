"""Training the Maze2D planner on an expert dataset (``fpg-gym train maze2d``).

:func:`maze2d_batch_fn` draws ``(obs_history, trajectories)`` batches with the 8 symmetries of
the square as augmentation; :func:`train_maze2d` runs the generic trainer
(:func:`fpg_gym.policies.training.train_policy`) on them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from fpg_gym.core.geometry import tsdf as compute_tsdf
from fpg_gym.policies.training import BatchFn, TrainConfig, resumable_policy, train_policy
from fpg_gym.tasks.maze2d.data import load_maze2d_dataset
from fpg_gym.tasks.maze2d.policy import Maze2DPlanner, Maze2DPolicyConfig

__all__ = ["maze2d_batch_fn", "train_maze2d"]


def _square_symmetry(grids: list[torch.Tensor], points: list[torch.Tensor], code: int):
    """Apply one of the 8 symmetries of the square to grids ``(B, G, G)`` and points ``(..., 2)``.

    Rows are y and columns x, so a transpose swaps x and y and a flip negates one.
    """
    if code & 4:
        grids = [g.transpose(-1, -2) for g in grids]
        points = [p.flip(-1) for p in points]
    if code & 1:
        grids = [g.flip(-1) for g in grids]
        points = [p * torch.tensor([-1.0, 1.0], dtype=p.dtype) for p in points]
    if code & 2:
        grids = [g.flip(-2) for g in grids]
        points = [p * torch.tensor([1.0, -1.0], dtype=p.dtype) for p in points]
    return grids, points


def maze2d_batch_fn(data_path: str | Path, batch_size: int, augment: bool = True,
                    tsdf_truncation: float | None = 0.2) -> BatchFn:
    """Batches ``(obs_history, trajectories)`` from a Maze2D expert dataset.

    With ``tsdf_truncation`` the maps' TSDFs are computed once here and passed as
    ``obs_history['tsdf']`` (the planner would otherwise compute them per batch).
    """
    data = load_maze2d_dataset(data_path)
    maps = torch.as_tensor(data.maps).float()
    trajs = torch.as_tensor(data.trajectories).float()
    tsdfs = None
    if tsdf_truncation is not None:
        tsdfs = torch.as_tensor(np.stack([compute_tsdf(m.astype(bool), truncation=tsdf_truncation)
                                          for m in data.maps]))
    n = maps.shape[0]

    def batch(generator: torch.Generator):
        idx = torch.randint(0, n, (batch_size,), generator=generator)
        grids = [maps[idx]] + ([tsdfs[idx]] if tsdfs is not None else [])
        traj = trajs[idx]
        if augment:
            code = int(torch.randint(0, 8, (1,), generator=generator))
            grids, (traj,) = _square_symmetry(grids, [traj], code)
        obs = {"map": grids[0][:, None], "observation": traj[:, :1, :], "desired_goal": traj[:, -1:, :]}
        if tsdfs is not None:
            obs["tsdf"] = grids[1][:, None]
        return obs, traj

    return batch


def train_maze2d(data: str | Path, out: str | Path, cfg: TrainConfig | None = None, resume: bool = False,
                 progress: bool = True, policy_config=None) -> dict:
    """Train the Maze2D planner on an expert dataset written by ``fpg-gym collect maze2d``."""
    cfg = cfg or TrainConfig()
    meta = load_maze2d_dataset(data)
    pcfg = policy_config or Maze2DPolicyConfig(horizon=meta.horizon, map_size=meta.size)
    if (pcfg.horizon, pcfg.map_size) != (meta.horizon, meta.size):
        raise ValueError(
            f"dataset has horizon {meta.horizon} and map size {meta.size}; the policy config expects "
            f"{pcfg.horizon} and {pcfg.map_size}"
        )
    torch.manual_seed(cfg.seed)
    policy = resumable_policy(out, resume)
    if policy is None:
        policy = Maze2DPlanner(pcfg)
    truncation = pcfg.tsdf_truncation if pcfg.tsdf_features else None
    summary = train_policy(policy, maze2d_batch_fn(data, cfg.batch_size, tsdf_truncation=truncation), out, cfg,
                           resume, progress)
    summary["episodes"] = len(meta)
    return summary
