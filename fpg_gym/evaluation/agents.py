"""Reference agents with Stable-Baselines3's ``predict`` signature, for the evaluation runner."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

__all__ = ["RandomAgent"]


class RandomAgent:
    """Uniformly random actions from an action space, batched over ``n_envs``.

    Each env has its own random stream; :meth:`seed_episode` (called by
    :func:`fpg_gym.evaluate` at every episode start) re-seeds it, so an episode's actions
    depend on its seed only, not on how many envs run beside it.

    Args:
        action_space: a ``gymnasium.spaces.Box`` (the single-env action space).
        observation_space: the single-env observation space; with it, :meth:`predict` accepts
            a lone observation as well as a batch. Without it, every input is a batch (what
            the evaluation runner passes).
        seed: seed of the streams used before any :meth:`seed_episode` call.
    """

    def __init__(self, action_space: spaces.Space, observation_space: spaces.Space | None = None,
                 seed: int | None = None) -> None:
        if not isinstance(action_space, spaces.Box):
            raise ValueError(f"RandomAgent needs a Box action space, got {type(action_space).__name__}")
        self.action_space = action_space
        self.observation_space = observation_space
        self.seed = seed
        self._rngs: list[np.random.Generator] = []
        self.reset(1)

    def reset(self, n_envs: int = 1) -> None:
        """Track ``n_envs`` envs with fresh streams derived from ``seed``."""
        base = np.random.SeedSequence(self.seed)
        self._rngs = [np.random.default_rng(child) for child in base.spawn(n_envs)]

    def seed_episode(self, index: int, seed: int) -> None:
        """Re-seed env ``index``'s stream at the start of an episode."""
        if not 0 <= index < len(self._rngs):
            raise ValueError(f"env index {index} out of range for {len(self._rngs)} envs")
        self._rngs[index] = np.random.default_rng(int(seed))

    def predict(self, observation: Any, state: Any = None, episode_start: np.ndarray | None = None,
                deterministic: bool = False) -> tuple[np.ndarray, Any]:
        """``(actions, state)``; ``actions`` has a leading env dimension iff the observation does."""
        if isinstance(observation, dict):
            key = next(iter(observation))
            first = np.asarray(observation[key])
            space = self.observation_space[key] if isinstance(self.observation_space, spaces.Dict) else None
        else:
            first = np.asarray(observation)
            space = self.observation_space
        batched = space is None or first.ndim == len(space.shape) + 1
        n = first.shape[0] if batched else 1
        if n != len(self._rngs):
            self.reset(n)
        low, high = self.action_space.low, self.action_space.high
        actions = np.stack([rng.uniform(low, high).astype(self.action_space.dtype) for rng in self._rngs])
        return (actions if batched else actions[0]), state

    @classmethod
    def from_env(cls, env: Any, seed: int | None = None) -> RandomAgent:
        """A random agent for ``env``'s (single-env) spaces."""
        return cls(env.action_space, env.observation_space, seed)
