"""Raw step throughput of :class:`fpg_gym.tasks.pusht.env.PushTEnv` per observation type.

Usage::

    python -m fpg_gym.bench.env_pusht --steps 2000 --obs-types state keypoints pixels
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from collections.abc import Sequence

import numpy as np

from fpg_gym.tasks.pusht.env import OBS_TYPES, PushTEnv

__all__ = ["bench_pusht"]

logger = logging.getLogger(__name__)


def bench_pusht(
    steps: int = 1000,
    obs_types: Sequence[str] = ("state", "keypoints", "pixels"),
    seed: int = 0,
    episode_steps: int = 300,
) -> dict[str, float]:
    """Measure raw ``env.step`` throughput (steps per second) of the unwrapped env for each ``obs_type``.

    Actions are uniform in ``[0, 512]^2`` from ``np.random.default_rng(seed)`` (the same sequence for every obs type);
    the env is reset (not timed) on termination and every ``episode_steps`` steps.
    """
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps <= 0:
        raise ValueError(f"steps must be a positive int, got {steps!r}")
    if isinstance(episode_steps, bool) or not isinstance(episode_steps, (int, np.integer)) or episode_steps <= 0:
        raise ValueError(f"episode_steps must be a positive int, got {episode_steps!r}")
    if isinstance(obs_types, str):
        obs_types = (obs_types,)
    bad = [o for o in obs_types if o not in OBS_TYPES]
    if bad:
        raise ValueError(f"unknown obs_types {bad}; choose from {OBS_TYPES}")
    actions = np.random.default_rng(seed).uniform(0, 512, size=(int(steps), 2)).astype(np.float32)
    results: dict[str, float] = {}
    for obs_type in obs_types:
        env = PushTEnv(obs_type=obs_type)
        env.reset(seed=seed)
        elapsed, t_in_episode = 0.0, 0
        for action in actions:
            start = time.perf_counter()
            _, _, terminated, _, _ = env.step(action)
            elapsed += time.perf_counter() - start
            t_in_episode += 1
            if terminated or t_in_episode >= episode_steps:
                env.reset()
                t_in_episode = 0
        env.close()
        results[obs_type] = steps / elapsed
        logger.info("PushT %s: %.0f steps/s", obs_type, results[obs_type])
    return results


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="PushTEnv step throughput per observation type.")
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--obs-types", nargs="+", default=["state", "keypoints", "pixels"], choices=OBS_TYPES)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    print(json.dumps(bench_pusht(steps=args.steps, obs_types=args.obs_types, seed=args.seed), indent=2))


if __name__ == "__main__":
    main()
