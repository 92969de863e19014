"""An egocentric local view of ``fpg/Maze2D-v0`` for reinforcement-learning baselines.

A policy that sees the whole ``64 x 64`` map as a flat vector (SB3's ``MultiInputPolicy`` on the
env's ``Dict`` observation) has 4,096 inputs and learns nothing useful in minutes on a CPU; one that
sees only its position and goal cannot avoid walls. The usual middle ground in navigation RL is an
egocentric local view: the occupancy of the ``k x k`` cells centred on the agent plus the goal
relative to the agent.

Observation (``float32``, shape ``(4 + k * k,)``)::

    [ goal_x - x, goal_y - y,    # the goal relative to the agent (world units, in [-2, 2])
      x, y,                      # the agent position (world units, in [-1, 1])
      patch[0, 0], ..., patch[k-1, k-1] ]   # occupancy of the k x k cells around the agent, row-major

``patch[i, j]`` is ``map[r - k//2 + i, c - k//2 + j]`` where ``(r, c)`` is the cell holding the agent
(``row`` along ``y``, ``col`` along ``x``, :mod:`fpg_gym.core.geometry`'s convention); cells outside the
grid count as obstacles (``1``), like the workspace boundary does for motion.

:func:`local_view` is the pure function (single or batched observations); :class:`LocalViewObservation`
is the Gymnasium wrapper built on it.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

__all__ = ["LocalViewObservation", "local_view", "local_view_space"]


def _check_patch_size(patch_size: int) -> int:
    if isinstance(patch_size, bool) or not isinstance(patch_size, int | np.integer) or patch_size < 1 \
            or patch_size % 2 == 0:
        raise ValueError(f"patch_size must be an odd integer >= 1, got {patch_size!r}")
    return int(patch_size)


def local_view_space(patch_size: int) -> gym.spaces.Box:
    """The ``Box`` of :func:`local_view`'s output for one env."""
    k = _check_patch_size(patch_size)
    low = np.concatenate([np.full(2, -2.0), np.full(2, -1.0), np.zeros(k * k)]).astype(np.float32)
    high = np.concatenate([np.full(2, 2.0), np.full(2, 1.0), np.ones(k * k)]).astype(np.float32)
    return gym.spaces.Box(low, high, dtype=np.float32)


def local_view(observation: dict[str, Any], patch_size: int) -> np.ndarray:
    """The local view of a Maze2D ``Dict`` observation, or of a batch of them (leading env dimension).

    Args:
        observation: with keys ``observation`` (``(2,)`` or ``(n, 2)`` agent position), ``desired_goal``
            (same shape) and ``map`` (``(G, G)`` or ``(n, G, G)`` occupancy, 1 = obstacle).
        patch_size: ``k``, odd, the side of the patch in cells.

    Returns:
        ``float32`` array ``(4 + k * k,)`` or ``(n, 4 + k * k)``.
    """
    k = _check_patch_size(patch_size)
    missing = [key for key in ("observation", "desired_goal", "map") if key not in observation]
    if missing:
        raise ValueError(f"local_view needs a Maze2D observation with keys observation, desired_goal and map; "
                         f"missing {missing}")
    position = np.asarray(observation["observation"], dtype=np.float64)
    goal = np.asarray(observation["desired_goal"], dtype=np.float64)
    occupancy = np.asarray(observation["map"])
    batched = position.ndim == 2
    if not batched:
        position, goal, occupancy = position[None], goal[None], occupancy[None]
    if position.shape[-1] != 2 or goal.shape != position.shape or occupancy.ndim != 3 \
            or occupancy.shape[0] != position.shape[0] or occupancy.shape[1] != occupancy.shape[2]:
        raise ValueError(f"local_view expects positions (n, 2), goals (n, 2) and square maps (n, G, G); got "
                         f"{position.shape}, {goal.shape}, {occupancy.shape}")
    n, size = occupancy.shape[0], occupancy.shape[1]
    half = k // 2
    # the cell holding each agent (grid_sample(align_corners=False) convention), clipped to the grid
    cols = np.clip(np.floor((position[:, 0] + 1.0) * size / 2.0).astype(int), 0, size - 1)
    rows = np.clip(np.floor((position[:, 1] + 1.0) * size / 2.0).astype(int), 0, size - 1)
    padded = np.pad(occupancy.astype(np.float32), ((0, 0), (half, half), (half, half)), constant_values=1.0)
    offsets = np.arange(k)
    # in padded coordinates the patch of cell (r, c) starts at (r, c)
    patches = padded[np.arange(n)[:, None, None], rows[:, None, None] + offsets[None, :, None],
                     cols[:, None, None] + offsets[None, None, :]]
    features = np.concatenate([goal - position, position, patches.reshape(n, k * k)], axis=1).astype(np.float32)
    return features if batched else features[0]


class LocalViewObservation(gym.ObservationWrapper):
    """Replace a Maze2D ``Dict`` observation by its :func:`local_view` (a flat ``Box``).

    Example::

        env = LocalViewObservation(gym.make("fpg/Maze2D-v0", reward_type="dense"), patch_size=9)
        obs, info = env.reset(seed=0)   # obs.shape == (85,)
    """

    def __init__(self, env: gym.Env, patch_size: int = 9) -> None:
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, gym.spaces.Dict) or not {"observation", "desired_goal", "map"} <= set(space.spaces):
            raise ValueError(f"LocalViewObservation wraps fpg/Maze2D-v0 (a Dict observation with observation, "
                             f"desired_goal and map); got {space}")
        self.patch_size = _check_patch_size(patch_size)
        self.observation_space = local_view_space(self.patch_size)

    def observation(self, observation: dict[str, Any]) -> np.ndarray:
        return local_view(observation, self.patch_size)
