"""Topological localiser: no flicker on a standing robot, progress when moving, bounded backtracking."""

from __future__ import annotations

import numpy as np
import pytest

from fpg_gym.tasks.imagenav.topomap import LocalizerConfig, TopologicalLocalizer, TopoNavAgent

SPACING = 4.0  # env steps between consecutive nodes


def true_distances(position: float, nodes: np.ndarray) -> np.ndarray:
    """Temporal distance (steps) from a robot at route position ``position`` (in steps) to nodes."""
    return np.abs(nodes * SPACING - position)


def run(localizer: TopologicalLocalizer, positions, rng, noise: float) -> list[int]:
    nodes = []
    for pos in positions:
        window = localizer.window
        localizer.update_from_distances(window, true_distances(pos, window) + rng.normal(0, noise, window.size))
        nodes.append(localizer.node)
    return nodes


@pytest.mark.parametrize("start", [0, 3, 7])
def test_standing_robot_never_changes_node(start):
    rng = np.random.default_rng(start)
    loc = TopologicalLocalizer(num_nodes=10, start_node=start)
    subgoals = []
    for _ in range(2000):
        window = loc.window
        loc.update_from_distances(window, true_distances(start * SPACING, window) + rng.normal(0, 1.0, window.size))
        subgoals.append(loc.subgoal)
        assert loc.node == start
    assert set(subgoals) == {min(start + 1, 9)}


def test_raw_argmin_would_flicker_but_localiser_does_not():
    """A robot standing between two nodes: the raw argmin flips; the localiser moves at most once, forward."""
    rng = np.random.default_rng(1)
    loc = TopologicalLocalizer(num_nodes=10, start_node=3)
    raw, nodes = [], []
    for _ in range(1000):
        window = loc.window
        fixed = np.arange(2, 7)  # the raw argmin over a fixed window around the robot
        raw_d = true_distances(3.5 * SPACING, fixed) + rng.normal(0, 1.0, fixed.size)
        raw.append(int(fixed[np.argmin(raw_d)]))
        loc.update_from_distances(window, true_distances(3.5 * SPACING, window) + rng.normal(0, 1.0, window.size))
        nodes.append(loc.node)
    assert np.count_nonzero(np.diff(raw)) > 100
    changes = np.count_nonzero(np.diff(nodes))
    assert changes <= 1 and min(nodes) >= 3 and max(nodes) <= 4


def test_steady_progress_advances_monotonically():
    rng = np.random.default_rng(2)
    loc = TopologicalLocalizer(num_nodes=8)
    nodes = run(loc, np.linspace(0, 7 * SPACING, 200), rng, noise=1.0)
    assert nodes[-1] == 7 and loc.at_goal and loc.subgoal == 7
    assert np.all(np.diff(nodes) >= 0)
    assert len(set(nodes)) == 8  # visits every node
    # the localised node follows the robot within about one node
    positions = np.linspace(0, 7 * SPACING, 200) / SPACING
    assert np.max(np.abs(np.asarray(nodes) - positions)) < 1.6


@pytest.mark.parametrize("max_backtrack", [0, 1])
def test_never_moves_back_more_than_allowed(max_backtrack):
    rng = np.random.default_rng(3)
    loc = TopologicalLocalizer(num_nodes=10, config=LocalizerConfig(max_backtrack=max_backtrack, window_back=3))
    run(loc, np.linspace(0, 6 * SPACING, 60), rng, noise=0.5)
    reached = loc.node
    assert reached >= 5
    # then the robot is carried back to the start: distances favour node 0
    nodes = run(loc, np.zeros(200), rng, noise=0.5)
    assert min(nodes) == reached - max_backtrack and loc.furthest == reached


def test_reach_distance_rule_and_validation():
    loc = TopologicalLocalizer(num_nodes=5, config=LocalizerConfig(reach_distance=1.5))
    loc.update_from_distances(loc.window, true_distances(-3.0, loc.window))  # before node 0: go to node 0
    assert loc.node == 0 and loc.subgoal == 0
    for _ in range(3):
        loc.update_from_distances(loc.window, true_distances(-0.5, loc.window))
    assert loc.subgoal == 1  # reached: latched to the next node
    loc.update_from_distances(loc.window, true_distances(-3.0, loc.window))
    assert loc.subgoal == 1
    with pytest.raises(ValueError, match="equal length"):
        loc.update_from_distances([0, 1], [1.0])
    with pytest.raises(ValueError, match="NaN"):
        loc.update_from_distances([0], [np.nan])
    with pytest.raises(ValueError, match="patience"):
        LocalizerConfig(patience=0)
    with pytest.raises(ValueError, match="topomap"):
        TopologicalLocalizer(np.zeros((3, 8, 8, 3), dtype=np.float32), lambda o, i: np.zeros(len(i)))


class _RecordingAgent:
    def __init__(self):
        self.goals = []

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        self.goals.append(np.asarray(observation["subgoal_image"]).copy())
        n = 1 if np.asarray(observation["image"]).ndim == 3 else len(observation["image"])
        return (np.zeros(2, np.float32) if n == 1 else np.zeros((n, 2), np.float32)), state


def test_topo_nav_agent_overwrites_subgoal_image():
    topomap = np.stack([np.full((96, 96, 3), 10 * i, dtype=np.uint8) for i in range(6)])

    def distance(obs, images):  # the robot "is" where its image's value says
        pos = float(obs["image"][0, 0, 0]) / 10 * SPACING
        return true_distances(pos, images[:, 0, 0, 0].astype(float) / 10)

    inner = _RecordingAgent()
    agent = TopoNavAgent(inner, distance, topomap=topomap)
    agent.reset()
    obs = {"image": topomap[0].copy(), "context": np.zeros((3, 96, 96, 3), np.uint8),
           "subgoal_image": np.zeros((96, 96, 3), np.uint8)}
    action, _ = agent.predict(obs)
    assert action.shape == (2,)
    assert np.array_equal(inner.goals[-1], topomap[1]) and agent.nodes == [0]
    for _ in range(3):
        agent.predict(dict(obs, image=topomap[2].copy()))
    assert agent.nodes == [2] and np.array_equal(inner.goals[-1], topomap[3])
    batched = {k: np.stack([v, v]) for k, v in obs.items()}
    agent.reset(2)
    actions, _ = agent.predict(batched, episode_start=np.array([True, True]))
    assert actions.shape == (2, 2) and inner.goals[-1].shape == (2, 96, 96, 3)
    agent.set_idle(1)  # an idle env (no episode left) is not localised
    before = agent.nodes[1]
    agent.predict({k: np.stack([v, v]) for k, v in dict(obs, image=topomap[4].copy()).items()})
    assert agent.nodes[1] == before and np.array_equal(inner.goals[-1][1], obs["subgoal_image"])
    agent_without = TopoNavAgent(_RecordingAgent(), distance)
    with pytest.raises(ValueError, match="no topomap"):
        agent_without.predict(obs)
    agent_without.set_topomap(topomap)
    agent_without.predict(obs)
