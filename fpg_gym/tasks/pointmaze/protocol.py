"""PointMaze rows through :func:`fpg_gym.evaluate`: the expert and the planner (``none``, ``fpg-ops+tg``)."""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any

from fpg_gym.tasks.pointmaze.env import DEFAULT_ENV_ID, make_pointmaze
from fpg_gym.tasks.pointmaze.expert import PointMazeExpertAgent
from fpg_gym.tasks.pointmaze.policy import PointMazeFPGAgent, PointMazePlanner

__all__ = ["EVAL_SEED_START", "evaluate_pointmaze"]

logger = logging.getLogger(__name__)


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
    from fpg_gym.policies import checkpoint_sha256, load_policy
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
    shas = {prefix: checkpoint_sha256(c) for prefix, c in checkpoints.items()}
    return {"env_id": env_id, "rows": rows, "checkpoint_sha256": shas,
            "settings": {"episodes": episodes, "seeds": [seeds[0], seeds[-1]], "replan_every": replan_every,
                         "num_envs": num_envs, "checkpoints": dict(checkpoints),
                         "checkpoints_sha256": dict(shas),
                         "candidates": 4,
                         "gamma": 0.05, "tsdf_margin": 0.05, "speed": PointMazePlanner.speed,
                         "lookahead": PointMazePlanner.lookahead, "pd_gains": [10.0, 1.0],
                         "max_episode_steps": 600}}
