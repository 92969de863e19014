"""PointMaze (gymnasium-robotics, MuJoCo) driven by fpg-gym's planner and expert through ``evaluate``."""

from __future__ import annotations

import gymnasium_robotics  # noqa: E402, F401  (the [test] extra installs it: a broken install fails, never skips)
import mujoco  # noqa: E402, F401
import numpy as np
import pytest

from fpg_gym import evaluate  # noqa: E402
from fpg_gym.core.geometry import cell_to_world, world_to_cell  # noqa: E402
from fpg_gym.tasks.pointmaze.control import polyline_setpoints  # noqa: E402
from fpg_gym.tasks.pointmaze.data import collect_pointmaze  # noqa: E402
from fpg_gym.tasks.pointmaze.env import DEFAULT_ENV_ID, PointMazeFrame, make_pointmaze  # noqa: E402
from fpg_gym.tasks.pointmaze.expert import PointMazeExpertAgent  # noqa: E402
from fpg_gym.tasks.pointmaze.policy import PointMazeFPGAgent, PointMazePlanner  # noqa: E402

ENV_KWARGS = {"continuing_task": False}


@pytest.fixture(scope="module")
def env():
    env = make_pointmaze()
    yield env
    env.close()


@pytest.fixture(scope="module")
def frame(env) -> PointMazeFrame:
    return PointMazeFrame.from_env(env)


def test_frame_round_trip_and_rasterisation(env, frame):
    maze = env.unwrapped.maze
    walls = frame.walls
    assert walls.shape == (8, 8) and frame.occupancy.shape == (64, 64)
    rng = np.random.default_rng(0)
    world = rng.uniform(-4, 4, size=(100, 2))
    np.testing.assert_allclose(frame.to_world(frame.to_normalised(world)), world, atol=1e-12)
    for row in range(walls.shape[0]):
        for col in range(walls.shape[1]):
            xy = frame.cell_center(row, col)
            np.testing.assert_allclose(xy, maze.cell_rowcol_to_xy(np.array([row, col])), atol=1e-12)
            assert tuple(maze.cell_xy_to_rowcol(xy)) == (row, col) == frame.maze_cell(xy)
            # the grid cell under a maze cell's centre, and a whole 8 x 8 block of grid cells, agree with maze_map
            r, c = frame.grid_cell(xy)
            assert frame.occupancy[r, c] == (maze.maze_map[row][col] == 1)
            block = frame.occupancy[(7 - row) * 8 : (8 - row) * 8, col * 8 : (col + 1) * 8]
            assert (block == (maze.maze_map[row][col] == 1)).all()
    # grid cell centres go back to the maze cell they were rasterised from
    cells = np.array([[r, c] for r in range(0, 64, 5) for c in range(0, 64, 3)])
    centres = frame.to_world(cell_to_world(cells, 64))
    for (r, c), xy in zip(cells, centres, strict=True):
        assert tuple(world_to_cell(frame.to_normalised(xy), 64)) == (r, c)
        row, col = frame.maze_cell(xy)
        assert frame.occupancy[r, c] == walls[row, col]


def test_planner_obs_is_normalised_and_batched(env, frame):
    obs, _ = env.reset(seed=3)
    single = frame.planner_obs(obs)
    assert single["map"].shape == (64, 64)
    np.testing.assert_allclose(single["observation"], obs["observation"][:2] / 4.0, rtol=1e-6)
    np.testing.assert_allclose(single["desired_goal"], obs["desired_goal"] / 4.0, rtol=1e-6)
    r, c = world_to_cell(single["observation"], 64)
    assert frame.occupancy[r, c] == 0  # the ball starts in a free cell
    batch = frame.planner_obs({k: np.stack([v, v]) for k, v in obs.items()})
    assert batch["map"].shape == (2, 64, 64) and batch["observation"].shape == (2, 2)


def test_polyline_setpoints_follow_the_path():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    pts = polyline_setpoints(path, 4, 0.5, 0.25)
    np.testing.assert_allclose(pts, [[0.75, 0.0], [1.0, 0.25], [1.0, 0.75], [1.0, 1.0]])


def test_expert_reaches_the_goal():
    env = make_pointmaze()
    result = evaluate(PointMazeExpertAgent.from_env(env), DEFAULT_ENV_ID, seeds=[0, 1], env_kwargs=ENV_KWARGS)
    env.close()
    assert result.metrics["success"]["mean"] == 1.0
    assert all(e.length < 600 for e in result.episodes)


def test_fpg_agent_runs_through_evaluate(env):
    from fpg_gym.policies import load_policy
    from fpg_gym.wrappers import FPGConfig, TSDFGuidance

    policy = load_policy("builtin:maze2d")
    config = FPGConfig(method="fpg-ops", num_inference_steps=3, num_candidates=2, tail_steps=2, seed=0)
    agent = PointMazeFPGAgent.from_env(env, policy, guidance=[TSDFGuidance(margin=0.05)], config=config,
                                       replan_every=8)
    assert isinstance(agent.wrapper.policy, PointMazePlanner)
    result = evaluate(agent, DEFAULT_ENV_ID, seeds=[5, 6], num_envs=2, env_kwargs={**ENV_KWARGS,
                                                                                   "max_episode_steps": 20})
    assert all(1 <= e.length <= 20 for e in result.episodes)
    assert agent.plans >= 2
    obs, _ = env.reset(seed=5)
    agent.reset(1)
    action, _ = agent.predict(obs)
    assert action.shape == (2,) and action.dtype == np.float32 and np.all(np.abs(action) <= 1.0)


def test_collect_pointmaze_writes_a_maze2d_dataset(tmp_path, frame):
    from fpg_gym.tasks.maze2d.data import load_maze2d_dataset

    data = load_maze2d_dataset(collect_pointmaze(tmp_path / "data", episodes=3))
    assert data.maps.shape == (3, 64, 64) and data.horizon == 32
    np.testing.assert_array_equal(data.maps[0], frame.occupancy)
    np.testing.assert_allclose(data.trajectories[:, 0], data.starts, atol=1e-6)
    np.testing.assert_allclose(data.trajectories[:, -1], data.goals, atol=1e-6)


def test_finetune_pointmaze_writes_a_loadable_checkpoint(tmp_path):
    import json

    from fpg_gym.policies import load_policy
    from fpg_gym.tasks.pointmaze.train import finetune_pointmaze

    summary = finetune_pointmaze(tmp_path / "ckpt", episodes=4, steps=2, batch_size=4, warmup_steps=1)
    assert summary["steps"] == 2 and np.isfinite(summary["final_loss"])
    assert json.loads((tmp_path / "ckpt" / "train_summary.json").read_text())["step"] == 2
    assert load_policy(tmp_path / "ckpt").config.map_size == 64
