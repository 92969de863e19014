"""Evaluation throughput: env steps per second of :func:`fpg_gym.evaluate` per setting.

Settings (``num_envs`` and backend), all on the same map seeds:

* ``"1"``: one env, in this process (the baseline of every ratio);
* ``"2-local"``: two envs vectorised in this process (batched planning);
* ``"2-processes"``: two envs on the ``"processes"`` backend, one worker process each
  (agent and env together, :mod:`fpg_gym.evaluation.workers`), on a persistent pool started and warmed
  up before the timed rounds, as ``fpg-gym eval`` does for its methods. The pool start-up is
  measured on its own and reported as ``pool_start_s``.

The settings run interleaved round by round (``1, 2-local, 2-processes, 1, ...``) so machine
load affects them alike; each reported ratio is the median over rounds of
``throughput(setting) / throughput("1")`` measured in the same round.
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from typing import Any

import torch

__all__ = ["bench_eval", "SETTINGS"]

SETTINGS = ("1", "2-local", "2-processes")


def bench_eval(episodes: int = 8, rounds: int = 3, method: str = "fpg-ops+tg", max_episode_steps: int = 64,
               seed_start: int = 1_000_000, progress: bool = False) -> dict[str, Any]:
    """Throughput of the Maze2D closed-loop protocol (shipped planner, ``method``) per setting.

    Returns per-round steps/s, the median ratios to ``num_envs=1`` and whether the target
    (``2-processes`` at least 1.6x) is met.
    """
    from fpg_gym.evaluation.runner import evaluate
    from fpg_gym.evaluation.workers import EvalWorkers
    from fpg_gym.policies import load_policy
    from fpg_gym.tasks.maze2d.protocol import EvalSettings, map_seed_options, maze2d_agent, maze2d_env_kwargs

    if episodes < 2 or rounds < 1:
        raise ValueError(f"need episodes >= 2 and rounds >= 1, got episodes={episodes}, rounds={rounds}")
    settings = EvalSettings(max_episode_steps=max_episode_steps, closed_loop_maps=episodes)
    policy = load_policy(settings.checkpoint)
    seeds = list(range(seed_start, seed_start + episodes))
    common = {"env_kwargs": maze2d_env_kwargs(settings, policy), "reset_options": map_seed_options,
              "progress": progress}
    # first-call costs (allocator, kernel selection) stay out of the timed rounds
    evaluate(maze2d_agent(settings, method, policy), "fpg/Maze2D-v0", seeds=seeds[:1],
             **{**common, "env_kwargs": {**common["env_kwargs"], "max_episode_steps": 8}})
    start = time.perf_counter()
    with EvalWorkers(2) as pool:
        pool.warm_up()
        pool_start_s = time.perf_counter() - start
        evaluate(maze2d_agent(settings, method, policy), "fpg/Maze2D-v0", seeds=seeds[:2], num_envs=2, pool=pool,
                 **{**common, "env_kwargs": {**common["env_kwargs"], "max_episode_steps": 8}})
        runs = {"1": {"num_envs": 1}, "2-local": {"num_envs": 2}, "2-processes": {"num_envs": 2, "pool": pool}}
        per_round: list[dict[str, float]] = []
        env_steps: dict[str, int] = {}
        for _ in range(rounds):
            row: dict[str, float] = {}
            for key, extra in runs.items():
                t0 = time.perf_counter()
                result = evaluate(maze2d_agent(settings, method, policy), "fpg/Maze2D-v0", seeds=seeds,
                                  **common, **extra)
                row[key] = result.env_steps / (time.perf_counter() - t0)
                env_steps[key] = result.env_steps
            per_round.append(row)
    if len(set(env_steps.values())) != 1:
        raise RuntimeError(f"the settings ran different episodes (env steps {env_steps}): not comparable")
    ratios = {key: statistics.median(r[key] / r["1"] for r in per_round) for key in SETTINGS}
    return {
        "benchmark": "eval_throughput", "env": "fpg/Maze2D-v0", "method": method, "episodes": episodes,
        "max_episode_steps": max_episode_steps, "env_steps_per_setting": env_steps["1"], "rounds": rounds,
        "torch_threads_in_process": torch.get_num_threads(), "torch_threads_per_worker": pool.torch_threads,
        "cpu_count": os.cpu_count(), "load_average_at_end": list(os.getloadavg()),
        "machine": platform.machine(), "pool_start_s": pool_start_s, "steps_per_second": per_round,
        "ratio_to_num_envs_1": ratios,
        "target": {"setting": "2-processes", "min_ratio": 1.6, "met": ratios["2-processes"] >= 1.6},
    }
