"""Micro-benchmarks for the fpg-gym environments."""

from __future__ import annotations

import time

import numpy as np

__all__ = ["bench_env"]


def bench_env(steps: int = 20000, seed: int = 0) -> dict[str, object]:
    """Measure raw ``Maze2DEnv.step`` throughput, single process.

    Steps the unwrapped env (no ``TimeLimit`` / checker wrappers) with uniformly random
    actions drawn in advance; episodes that terminate are reset, and the resets are excluded
    from the timing.

    Args:
        steps: number of timed ``step()`` calls (``>= 1``).
        seed: seed for the env reset and the random actions.

    Returns:
        ``{"env": "fpg/Maze2D-v0", "steps_per_second": float, "steps": int}``.
    """
    from fpg_gym.tasks.maze2d.env import Maze2DEnv

    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ValueError(f"steps must be an integer >= 1, got {steps!r}")
    steps = int(steps)
    env = Maze2DEnv()
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, size=(steps, 2)).astype(np.float32)
    env.reset(seed=seed)
    elapsed = 0.0
    clock = time.perf_counter
    t0 = clock()
    for k in range(steps):
        _, _, terminated, _, _ = env.step(actions[k])
        if terminated:
            elapsed += clock() - t0
            env.reset()
            t0 = clock()
    elapsed += clock() - t0
    env.close()
    return {
        "env": "fpg/Maze2D-v0",
        "steps_per_second": steps / elapsed if elapsed > 0 else float("inf"),
        "steps": steps,
    }
