"""The PointMaze expert's straight-line fallback on an unreachable goal is counted, logged and reported.

Uses a hand-made ``maze_map`` and the expert's ``predict`` only, so neither MuJoCo nor gymnasium-robotics is needed.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest

from fpg_gym.tasks.pointmaze.env import PointMazeFrame
from fpg_gym.tasks.pointmaze.expert import PointMazeExpertAgent

LOGGER = "fpg_gym.tasks.pointmaze.expert"
# Two rooms separated by a full wall column; row 1 is the only row with free cells on both sides.
SPLIT = [[1, 1, 1, 1, 1],
         [1, 0, 1, 0, 1],
         [1, 0, 1, 0, 1],
         [1, 1, 1, 1, 1]]


def _obs(frame: PointMazeFrame, start_cell, goal_cell) -> dict[str, np.ndarray]:
    pos = frame.cell_center(*start_cell)
    return {"observation": np.concatenate([pos, np.zeros(2)]), "desired_goal": frame.cell_center(*goal_cell),
            "achieved_goal": pos}


def test_unreachable_goal_falls_back_and_is_reported(caplog):
    frame = PointMazeFrame(SPLIT, scaling=1.0)
    agent = PointMazeExpertAgent(frame, replan_every=4)
    obs = _obs(frame, (1, 1), (1, 3))
    start_n = frame.to_normalised(obs["observation"][:2])
    goal_n = frame.to_normalised(obs["desired_goal"])
    path, fallback = agent.plan_with_status(start_n, goal_n)
    assert fallback and path.shape == (2, 2)  # the straight line, through the wall
    assert agent.fallback_plans == 1 and agent.plans == 1
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        for _ in range(3 * agent.replan_every):  # three replans, all falling back
            agent.predict(obs)
    warned = [r for r in caplog.records if r.name == LOGGER and r.levelno == logging.WARNING]
    assert len(warned) == 1 and "straight line" in warned[0].getMessage()  # once per env, not per replan
    assert agent.fallback_plans == 4 and agent.plans == 4
    assert agent.info == {"fallback": agent.info["fallback"], "fallback_plans": 4, "plans": 4}
    assert agent.info["fallback"].tolist() == [True]


def test_batched_fallback_flags_and_reachable_goal():
    frame = PointMazeFrame(SPLIT, scaling=1.0)
    agent = PointMazeExpertAgent(frame)
    reachable, unreachable = _obs(frame, (1, 1), (2, 1)), _obs(frame, (1, 1), (2, 3))
    batch = {k: np.stack([reachable[k], unreachable[k]]) for k in reachable}
    actions, _ = agent.predict(batch, episode_start=np.ones(2, bool))
    assert actions.shape == (2, 2)
    assert agent.info["fallback"].tolist() == [False, True]
    assert agent.fallback_plans == 1 and agent.plans == 2
    path, fallback = agent.plan_with_status(frame.to_normalised(reachable["observation"][:2]),
                                            frame.to_normalised(reachable["desired_goal"]))
    assert not fallback and len(path) >= 2
    np.testing.assert_array_equal(agent.plan(frame.to_normalised(reachable["observation"][:2]),
                                             frame.to_normalised(reachable["desired_goal"])), path)


@pytest.mark.parametrize("episode_start", [True, False])
def test_new_episode_clears_the_flag(episode_start):
    frame = PointMazeFrame(SPLIT, scaling=1.0)
    agent = PointMazeExpertAgent(frame)
    agent.predict(_obs(frame, (1, 1), (1, 3)))
    assert agent.info["fallback"].tolist() == [True]
    agent.predict(_obs(frame, (1, 1), (2, 1)), episode_start=np.array([episode_start]))
    # A new episode replans at once; otherwise the queued fallback setpoints are still being followed.
    assert agent.info["fallback"].tolist() == [not episode_start]
