"""Fine-tuning ``builtin:maze2d`` on PointMaze expert plans (the shipped ``builtin:pointmaze``)."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

from fpg_gym.tasks.pointmaze.data import collect_pointmaze
from fpg_gym.tasks.pointmaze.env import DEFAULT_ENV_ID

__all__ = ["finetune_pointmaze"]

logger = logging.getLogger(__name__)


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
