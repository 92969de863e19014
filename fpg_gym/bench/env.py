"""Raw env step throughput: one timing loop (:func:`step_throughput`) for every env.

``fpg-gym bench env --env maze2d|pusht`` runs :func:`bench_env` / :func:`bench_pusht`; ImageNav's
rendering rate is :func:`fpg_gym.tasks.imagenav.render.bench_render`.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["bench_env", "bench_pusht", "step_throughput"]

logger = logging.getLogger(__name__)


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def step_throughput(env: Any, actions: np.ndarray, seed: int = 0, episode_steps: int | None = None) -> float:
    """Steps per second of ``env.step`` over ``actions`` (one row per step), resets excluded from the timing.

    The env (unwrapped: no ``TimeLimit`` or checker wrappers) is reset with ``seed`` first, and again
    (untimed) when an episode terminates or, with ``episode_steps``, after that many steps.
    """
    clock = time.perf_counter
    env.reset(seed=seed)
    elapsed, in_episode = 0.0, 0
    t0 = clock()
    for action in actions:
        _, _, terminated, _, _ = env.step(action)
        in_episode += 1
        if terminated or (episode_steps is not None and in_episode >= episode_steps):
            elapsed += clock() - t0
            env.reset()
            in_episode = 0
            t0 = clock()
    elapsed += clock() - t0
    return len(actions) / elapsed if elapsed > 0 else float("inf")


def bench_env(steps: int = 20000, seed: int = 0) -> dict[str, object]:
    """Raw ``Maze2DEnv.step`` throughput with uniformly random actions drawn in advance.

    Returns ``{"env": "fpg/Maze2D-v0", "steps_per_second": float, "steps": int}``.
    """
    from fpg_gym.tasks.maze2d.env import Maze2DEnv

    steps = _positive_int("steps", steps)
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, size=(steps, 2)).astype(np.float32)
    env = Maze2DEnv()
    try:
        rate = step_throughput(env, actions, seed)
    finally:
        env.close()
    return {"env": "fpg/Maze2D-v0", "steps_per_second": rate, "steps": steps}


def bench_pusht(steps: int = 1000, obs_types: Sequence[str] = ("state", "keypoints", "pixels"), seed: int = 0,
                episode_steps: int = 300) -> dict[str, float]:
    """Raw ``PushTEnv.step`` throughput (steps per second) for each ``obs_type``.

    Actions are uniform in ``[0, 512]^2`` from ``np.random.default_rng(seed)`` (the same sequence for every obs
    type); the env is reset (not timed) on termination and every ``episode_steps`` steps.
    """
    from fpg_gym.tasks.pusht.env import OBS_TYPES, PushTEnv

    steps = _positive_int("steps", steps)
    episode_steps = _positive_int("episode_steps", episode_steps)
    if isinstance(obs_types, str):
        obs_types = (obs_types,)
    bad = [o for o in obs_types if o not in OBS_TYPES]
    if bad:
        raise ValueError(f"unknown obs_types {bad}; choose from {OBS_TYPES}")
    actions = np.random.default_rng(seed).uniform(0, 512, size=(steps, 2)).astype(np.float32)
    results: dict[str, float] = {}
    for obs_type in obs_types:
        env = PushTEnv(obs_type=obs_type)
        try:
            results[obs_type] = step_throughput(env, actions, seed, episode_steps)
        finally:
            env.close()
        logger.info("PushT %s: %.0f steps/s", obs_type, results[obs_type])
    return results
