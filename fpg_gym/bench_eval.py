"""Evaluation throughput: env steps per second of :func:`fpg_gym.evaluate` for several ``num_envs``.

All settings run in one process, interleaved round by round (``num_envs = 1, 2, 1, 2, ...``),
so machine load affects them alike; the reported ratio is the median over rounds of
``throughput(n) / throughput(1)`` measured in the same round.
"""

from __future__ import annotations

import platform
import statistics
import time
from collections.abc import Sequence
from typing import Any

import torch

__all__ = ["bench_eval"]


def bench_eval(num_envs: Sequence[int] = (1, 2), episodes: int = 4, rounds: int = 3, method: str = "fpg-ops+tg",
               max_episode_steps: int = 64, seed_start: int = 1_000_000, progress: bool = False) -> dict[str, Any]:
    """Throughput of the Maze2D closed-loop protocol (shipped planner, ``method``) per ``num_envs``.

    Each round evaluates the same ``episodes`` map seeds once per ``num_envs`` value (batched
    planning, sync vector envs). Returns per-round steps/s and the median ratios.
    """
    from fpg_gym.evaluation import evaluate
    from fpg_gym.maze2d_eval import EvalSettings, map_seed_options, maze2d_agent, maze2d_env_kwargs
    from fpg_gym.policies import load_policy

    if 1 not in num_envs:
        raise ValueError(f"num_envs must include 1 (the baseline of the ratios), got {list(num_envs)}")
    settings = EvalSettings(max_episode_steps=max_episode_steps, closed_loop_maps=episodes)
    policy = load_policy(settings.checkpoint)
    seeds = list(range(seed_start, seed_start + episodes))
    per_round: list[dict[int, float]] = []
    warmup = evaluate(maze2d_agent(settings, method, policy), "fpg/Maze2D-v0", seeds=seeds[:1], progress=False,
                      env_kwargs={**maze2d_env_kwargs(settings, policy), "max_episode_steps": 8},
                      reset_options=map_seed_options)
    del warmup  # first-call costs (allocator, kernel selection) stay out of the timed rounds
    for _ in range(rounds):
        row: dict[int, float] = {}
        for n in num_envs:
            start = time.perf_counter()
            result = evaluate(maze2d_agent(settings, method, policy), "fpg/Maze2D-v0", seeds=seeds, num_envs=n,
                              env_kwargs=maze2d_env_kwargs(settings, policy), reset_options=map_seed_options,
                              progress=progress)
            row[n] = result.env_steps / (time.perf_counter() - start)
        per_round.append(row)
    ratios = {str(n): statistics.median(r[n] / r[1] for r in per_round) for n in num_envs}
    return {
        "benchmark": "eval_throughput", "env": "fpg/Maze2D-v0", "method": method, "episodes": episodes,
        "max_episode_steps": max_episode_steps, "rounds": rounds, "torch_threads": torch.get_num_threads(),
        "machine": platform.machine(), "steps_per_second": [{str(n): v for n, v in r.items()} for r in per_round],
        "ratio_to_num_envs_1": ratios, "target": {"num_envs": 2, "min_ratio": 1.6},
    }
