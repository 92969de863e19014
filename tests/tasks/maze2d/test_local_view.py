"""The egocentric local view of Maze2D (the SB3 baseline's observation)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import fpg_gym  # noqa: F401  (registers the envs)
from fpg_gym.tasks.maze2d.local_view import LocalViewObservation, local_view, local_view_space


def _cell_centre(row: int, col: int, size: int) -> tuple[float, float]:
    return -1 + (col + 0.5) * 2 / size, -1 + (row + 0.5) * 2 / size


def test_patch_is_the_cells_around_the_agent_with_the_outside_as_obstacle():
    size = 8
    occupancy = np.zeros((size, size), dtype=np.uint8)
    occupancy[2, 3] = 1  # one obstacle cell: row 2 (y), col 3 (x)
    x, y = _cell_centre(2, 2, size)  # the agent in the cell left of it
    obs = {"observation": np.array([x, y], np.float32), "desired_goal": np.array([0.5, -0.25], np.float32),
           "map": occupancy}
    view = local_view(obs, 3)
    assert view.shape == (4 + 9,) and view.dtype == np.float32
    np.testing.assert_allclose(view[:2], [0.5 - x, -0.25 - y], atol=1e-6)
    np.testing.assert_allclose(view[2:4], [x, y], atol=1e-6)
    patch = view[4:].reshape(3, 3)
    assert patch[1, 2] == 1 and patch.sum() == 1  # the obstacle is to the agent's +x side, nothing else

    corner = {**obs, "observation": np.array(_cell_centre(0, 0, size), np.float32)}
    patch = local_view(corner, 3)[4:].reshape(3, 3)
    assert patch[0].tolist() == [1, 1, 1] and patch[:, 0].tolist() == [1, 1, 1]  # outside the grid counts as wall
    assert patch[1:, 1:].sum() == 0


def test_batched_view_equals_the_single_views_and_lies_in_its_space():
    env = gym.make("fpg/Maze2D-v0")
    observations = [env.reset(seed=seed)[0] for seed in range(3)]
    env.close()
    batch = {key: np.stack([o[key] for o in observations]) for key in observations[0]}
    views = local_view(batch, 9)
    assert views.shape == (3, 85)
    for view, obs in zip(views, observations, strict=True):
        np.testing.assert_array_equal(view, local_view(obs, 9))
        assert local_view_space(9).contains(view)


def test_wrapper_and_bad_input():
    env = LocalViewObservation(gym.make("fpg/Maze2D-v0", reward_type="dense"), patch_size=5)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs) and obs.shape == (29,)
    obs, *_ = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs)
    env.close()
    with pytest.raises(ValueError, match="patch_size must be an odd integer"):
        local_view({}, 4)
    with pytest.raises(ValueError, match="missing \\['map'\\]"):
        local_view({"observation": np.zeros(2), "desired_goal": np.zeros(2)}, 3)
    with pytest.raises(ValueError, match="wraps fpg/Maze2D-v0"):
        LocalViewObservation(gym.make("fpg/PushT-v0"))
