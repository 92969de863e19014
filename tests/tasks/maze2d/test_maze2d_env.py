"""Tests for the fpg/Maze2D-v0 environment and the expert."""

from __future__ import annotations

import logging
import re
import tracemalloc
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from scipy import ndimage

import fpg_gym  # noqa: F401  (registers fpg/Maze2D-v0)
from fpg_gym.bench.env import bench_env
from fpg_gym.core.geometry import (
    bilinear_lookup,
    cell_to_world,
    inflate,
    line_of_sight,
    tsdf,
    world_to_cell,
)
from fpg_gym.tasks.maze2d.env import Maze2DEnv
from fpg_gym.tasks.maze2d.expert import Maze2DExpertAgent, expert_plan
from fpg_gym.tasks.maze2d.maps import generate_map

G = 64
INFO_KEYS = {
    "is_success",
    "success",
    "collided",
    "blocked",
    "collisions",
    "clearance",
    "distance_to_goal",
    "path_length",
    "map_seed",
    "tsdf",
    "start",
    "goal",
}


def _rollout(env, actions):
    out = []
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        out.append((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            break
    return out


def _assert_same(a, b):
    assert gym.utils.env_checker.data_equivalence(a, b, exact=True)


# --------------------------------------------------------------------------- API basics
def test_registered_and_spaces():
    env = gym.make("fpg/Maze2D-v0")
    assert env.spec.max_episode_steps == 256
    base = env.unwrapped
    assert isinstance(base, Maze2DEnv)
    assert base.action_space == gym.spaces.Box(-1, 1, (2,), np.float32)
    obs, info = env.reset(seed=0)
    assert set(obs) == {"observation", "achieved_goal", "desired_goal", "map"}
    assert obs["map"].dtype == np.uint8 and obs["map"].shape == (G, G)
    assert env.observation_space.contains(obs)
    assert INFO_KEYS <= set(info) and info["expert_path"].shape == (32, 2)
    assert info["tsdf"].dtype == np.float32 and info["tsdf"].shape == (G, G)
    np.testing.assert_array_equal(obs["observation"], info["start"])
    np.testing.assert_array_equal(obs["desired_goal"], info["goal"])
    np.testing.assert_array_equal(obs["map"], generate_map(info["map_seed"], G).astype(np.uint8))
    np.testing.assert_array_equal(info["tsdf"], tsdf(obs["map"].astype(bool)))
    # Internal grids are read-only; returned ones are fresh copies.
    assert not base.tsdf.flags.writeable and not base.occupancy.flags.writeable
    obs2, _, _, _, info2 = env.step(np.zeros(2, np.float32))
    assert not np.shares_memory(obs["map"], obs2["map"])
    assert not np.shares_memory(info["tsdf"], info2["tsdf"])
    env.close()


def test_gymnasium_check_env():
    from gymnasium.utils.env_checker import check_env

    env = gym.make("fpg/Maze2D-v0", render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any checker warning fails the test
        check_env(env.unwrapped)
    env.close()


def test_sb3_check_env():
    from stable_baselines3.common import env_checker as sb3_checker
    for reward_type in ("sparse", "dense"):
        with warnings.catch_warnings():
            # SB3 only warns that the (G, G) map is neither an image nor a vector.
            warnings.simplefilter("error")
            warnings.filterwarnings("ignore", message=".*unconventional shape.*")
            sb3_checker.check_env(Maze2DEnv(reward_type=reward_type), warn=True)


# --------------------------------------------------------------------------- determinism
def test_sb3_check_env_documented_call():
    """The call documented in docs/envs/maze2d.md ("Checking the env with Stable-Baselines3") runs as written."""
    page = (Path(__file__).resolve().parents[3] / "docs" / "envs" / "maze2d.md").read_text()
    section = page.split("### Checking the env with Stable-Baselines3", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.DOTALL).group(1)
    assert 'env = gym.make("fpg/Maze2D-v0")' in code and "check_env(env.unwrapped)" in code
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # anything but the documented map-shape advice fails the test
        warnings.filterwarnings("ignore", message=".*unconventional shape.*")
        namespace: dict = {}
        exec(compile(code, "docs/envs/maze2d.md", "exec"), namespace)
    namespace["env"].close()


def test_seeded_reset_and_transitions_are_deterministic():
    actions = np.random.default_rng(0).uniform(-1.5, 1.5, size=(60, 2)).astype(np.float32)
    env_a, env_b = Maze2DEnv(), Maze2DEnv()
    for seed in (0, 1, 12345):
        ra, rb = env_a.reset(seed=seed), env_b.reset(seed=seed)
        _assert_same(ra, rb)
        _assert_same(_rollout(env_a, actions), _rollout(env_b, actions))
        # Re-seeding the same env reproduces everything.
        _assert_same(env_a.reset(seed=seed), ra)
    maps = {env_a.reset(seed=s)[1]["map_seed"] for s in range(6)}
    assert len(maps) == 6  # different seeds give different maps


def test_fixed_map_seed_varies_only_start_goal():
    env = Maze2DEnv(map_seed=42)
    starts = set()
    for seed in range(5):
        obs, info = env.reset(seed=seed)
        assert info["map_seed"] == 42
        np.testing.assert_array_equal(obs["map"], generate_map(42, G).astype(np.uint8))
        starts.add(tuple(obs["observation"].tolist()))
    assert len(starts) == 5
    _, info = env.reset(seed=0, options={"map_seed": 7})
    assert info["map_seed"] == 7


# --------------------------------------------------------------------------- dynamics
def test_out_of_bounds_action_is_clipped():
    env_a, env_b = Maze2DEnv(), Maze2DEnv()
    env_a.reset(seed=3)
    env_b.reset(seed=3)
    for big, clipped in (([5.0, -7.0], [1.0, -1.0]), ([0.3, 40.0], [0.3, 1.0])):
        oa, *_ = env_a.step(np.array(big, np.float32))
        ob, *_ = env_b.step(np.array(clipped, np.float32))
        _assert_same(oa, ob)


def test_motion_scale_and_float_actions():
    env = Maze2DEnv(map_style="blobs")
    obs, _ = env.reset(seed=0)
    for a in ([0.4, -0.2], (0.1, 0.1), [-1.0, 0.0]):
        prev = obs["observation"].astype(np.float64)
        obs, _, _, _, info = env.step(a)  # lists / tuples accepted
        if not info["blocked"]:
            np.testing.assert_allclose(obs["observation"] - prev, 0.05 * np.array(a), atol=1e-6)


@pytest.mark.parametrize(
    ("action", "match"),
    [
        (np.zeros(3, np.float32), r"shape \(2,\)"),
        (np.zeros((1, 2), np.float32), r"shape \(2,\)"),
        (np.array([np.nan, 0.0], np.float32), "finite"),
        (np.array([0.0, np.inf]), "finite"),
    ],
)
def test_bad_actions_raise(action, match):
    env = Maze2DEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


def test_step_before_reset_raises():
    with pytest.raises(RuntimeError, match="reset"):
        Maze2DEnv().step(np.zeros(2, np.float32))


def _free_cell_next_to_wall(occ):
    rows, cols = np.nonzero(~occ[:, :-1] & occ[:, 1:])
    k = len(rows) // 2
    return int(rows[k]), int(cols[k])


def test_obstacles_block_motion_and_count_collisions():
    occ = generate_map(5, G, "corridors")
    r, c = _free_cell_next_to_wall(occ)  # obstacle at (r, c + 1)
    start = cell_to_world(np.array([r, c]), G)
    far = np.argwhere(~occ)[0]
    env = Maze2DEnv(map_seed=5, map_style="corridors", min_separation=0.0)
    env.reset(seed=0, options={"start": start, "goal": cell_to_world(far, G)})
    obs, _, _, _, info = env.step(np.array([1.0, 0.0], np.float32))
    assert info["blocked"] and info["collided"] and info["collisions"] == 1
    x = float(obs["observation"][0])
    assert start[0] <= x < -1 + (c + 1) * 2 / G  # stopped in front of the wall
    assert tuple(world_to_cell(obs["observation"], G)) == (r, c)
    _, _, _, _, info = env.step(np.array([1.0, 0.0], np.float32))
    assert info["blocked"] and info["collisions"] == 2


def test_random_walk_never_enters_obstacles():
    env = gym.make("fpg/Maze2D-v0", map_style="corridors")
    rng = np.random.default_rng(1)
    obs, _ = env.reset(seed=1)
    occ = env.unwrapped.occupancy
    collisions = 0
    for _ in range(3000):
        obs, _, term, trunc, info = env.step(rng.uniform(-1, 1, 2).astype(np.float32))
        r, c = world_to_cell(obs["observation"], G)
        assert not occ[r, c]
        assert info["clearance"] == pytest.approx(
            bilinear_lookup(info["tsdf"], obs["observation"].astype(np.float64)), abs=1e-6
        )
        collisions += info["collided"]
        if term or trunc:
            obs, _ = env.reset()
            occ = env.unwrapped.occupancy
    assert collisions > 0  # a random walk in corridors bumps into walls


def test_collision_clearance_threshold():
    env_lo = Maze2DEnv(map_seed=5, map_style="corridors", collision_clearance=-1.0)
    env_hi = Maze2DEnv(map_seed=5, map_style="corridors", collision_clearance=1.0)
    env_lo.reset(seed=0)
    env_hi.reset(seed=0)
    _, _, _, _, info_lo = env_lo.step(np.zeros(2, np.float32))
    _, _, _, _, info_hi = env_hi.step(np.zeros(2, np.float32))
    assert not info_lo["collided"] and info_lo["collisions"] == 0
    assert info_hi["collided"] and info_hi["collisions"] == 1  # clearance <= 1 always


def test_success_terminates_and_rewards():
    goal = None
    for reward_type in ("sparse", "dense"):
        env = Maze2DEnv(map_seed=0, reward_type=reward_type, min_separation=0.0)
        obs, info = env.reset(seed=0)
        start = obs["observation"].astype(np.float64)
        goal = start + np.array([0.03, 0.0])
        if env.occupancy[tuple(world_to_cell(goal, G))]:
            goal = start - np.array([0.03, 0.0])
        obs, info = env.reset(seed=0, options={"start": start, "goal": goal})
        direction = np.sign(goal[0] - start[0])
        obs, reward, terminated, truncated, info = env.step(np.array([direction, 0.0], np.float32))
        assert terminated and not truncated and info["is_success"] and info["success"]
        dist = float(np.hypot(*(obs["achieved_goal"] - obs["desired_goal"])))
        assert reward == (0.0 if reward_type == "sparse" else -dist)
        assert reward == env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)


def test_compute_reward_vectorised():
    env = Maze2DEnv()
    achieved = np.array([[0.0, 0.0], [0.5, 0.5], [0.01, 0.0]], np.float32)
    desired = np.zeros((3, 2), np.float32)
    infos = [{}, {}, {}]
    np.testing.assert_array_equal(env.compute_reward(achieved, desired, infos), [0.0, -1.0, 0.0])
    assert env.compute_reward(achieved[1], desired[1], {}) == -1.0
    batch = np.zeros((4, 5, 2))
    assert env.compute_reward(batch, batch, None).shape == (4, 5)
    dense = Maze2DEnv(reward_type="dense")
    np.testing.assert_allclose(
        dense.compute_reward(achieved, desired, np.array(infos)), [0.0, -np.sqrt(0.5), -0.01]
    )


# --------------------------------------------------------------------------- bad config
def test_unknown_kwarg_via_gym_make():
    with pytest.raises(TypeError, match="not_a_kwarg"):
        gym.make("fpg/Maze2D-v0", not_a_kwarg=1)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"size": 4}, "size must be an integer >= 8"),
        ({"map_style": "caves"}, "map_style must be one of"),
        ({"map_seed": -3}, "map_seed must be None or an integer >= 0"),
        ({"horizon": 1}, "horizon must be an integer >= 2"),
        ({"max_step": 0.0}, "max_step must be a finite number > 0"),
        ({"goal_tolerance": float("nan")}, "goal_tolerance must be a finite number"),
        ({"inflation": -0.1}, "inflation must be a finite number >= 0"),
        ({"collision_clearance": float("inf")}, "collision_clearance must be a finite number"),
        ({"reward_type": "shaped"}, "reward_type must be one of"),
        ({"render_mode": "human"}, "render_mode must be None or one of"),
        ({"start": (0.0, 2.0)}, "workspace"),
        ({"goal": (0.0,)}, "finite"),
    ],
)
def test_invalid_constructor_values(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Maze2DEnv(**kwargs)


def test_requested_start_goal_validation():
    occ = generate_map(0, G, "rectangles")
    labels, n = ndimage.label(~occ)
    assert n >= 2, "map seed 0 (rectangles) has two disconnected free regions"
    sizes = np.bincount(labels.ravel())
    small = int(np.argsort(sizes[1:])[0]) + 1
    big = int(np.argmax(sizes[1:])) + 1
    p_small = cell_to_world(np.argwhere(labels == small)[0], G)
    p_big = cell_to_world(np.argwhere(labels == big)[0], G)
    p_obs = cell_to_world(np.argwhere(occ)[0], G)
    env = Maze2DEnv(map_seed=0, map_style="rectangles")
    with pytest.raises(ValueError, match="not reachable"):
        env.reset(seed=0, options={"start": p_small, "goal": p_big})
    with pytest.raises(ValueError, match="inside an obstacle"):
        env.reset(seed=0, options={"start": p_obs})
    with pytest.raises(ValueError, match="inside an obstacle"):
        Maze2DEnv(map_seed=0, map_style="rectangles", goal=tuple(p_obs)).reset(seed=0)
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(seed=0, options={"starts": p_big})
    # A requested start in the small region gets a goal in the same region.
    obs, info = env.reset(seed=0, options={"start": p_small})
    g_cell = tuple(world_to_cell(obs["desired_goal"], G))
    assert labels[g_cell] == small
    np.testing.assert_allclose(info["expert_path"][0], p_small, atol=1e-6)


# --------------------------------------------------------------------------- resources
def test_no_memory_growth_over_10000_steps():
    env = gym.make("fpg/Maze2D-v0")
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(11_000, 2)).astype(np.float32)
    env.reset(seed=0)

    def run(chunk):
        for a in chunk:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()

    tracemalloc.start()
    try:
        run(actions[:1000])  # warm up (caches, first resets)
        before, _ = tracemalloc.get_traced_memory()
        run(actions[1000:])
        after, _ = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert after - before < 1_000_000, f"memory grew by {after - before} bytes"


def test_step_speed():
    result = bench_env(steps=20_000, seed=0)
    assert result["env"] == "fpg/Maze2D-v0" and result["steps"] == 20_000
    assert result["steps_per_second"] >= 20_000, result


# --------------------------------------------------------------------------- rendering
def test_render_rgb_array():
    env = gym.make("fpg/Maze2D-v0", render_mode="rgb_array")
    obs, info = env.reset(seed=2)
    for _ in range(5):
        obs, *_ = env.step(np.array([0.5, 0.5], np.float32))
    img = env.render()
    assert img.dtype == np.uint8 and img.shape == (384, 384, 3)
    row, col = ((obs["observation"][::-1] + 1) * 192).astype(int)
    np.testing.assert_array_equal(img[row, col], [220, 30, 30])  # agent drawn at its position
    env.unwrapped.set_plans([info["expert_path"]])
    with_plan = env.render()
    assert (with_plan != img).any()
    with pytest.raises(ValueError, match=r"\(H, 2\)"):
        env.unwrapped.set_plans([np.zeros(5)])
    with pytest.warns(UserWarning, match="render_mode"):
        assert Maze2DEnv().render() is None  # no render_mode: warns and returns None


# --------------------------------------------------------------------------- expert
def test_expert_plan_shape_endpoints_and_collision_free():
    for seed in range(10):
        env = Maze2DEnv(map_seed=seed)
        _, info = env.reset(seed=seed)
        occ = env.occupancy
        free = ~inflate(occ, env.inflation * G / 2)
        for horizon in (16, 32):
            traj = expert_plan(occ, info["start"], info["goal"], horizon, env.inflation)
            assert traj.shape == (horizon, 2) and traj.dtype == np.float32
            np.testing.assert_array_equal(traj[0], info["start"])
            np.testing.assert_array_equal(traj[-1], info["goal"])
        np.testing.assert_array_equal(traj, info["expert_path"])
        # Every chord of the H=32 trajectory stays out of the inflated obstacles.
        for p, q in zip(traj[:-1], traj[1:], strict=True):
            assert line_of_sight(free, p, q)
        chords = np.hypot(*np.diff(traj, axis=0).T)
        assert chords.max() <= 2.0 * chords.mean()  # close to uniform spacing


def test_expert_agent_reaches_goal_in_closed_loop():
    env = gym.make("fpg/Maze2D-v0")
    agent = Maze2DExpertAgent.from_env(env)
    successes, collisions = 0, 0
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        agent.reset()
        done = False
        while not done:
            action, _ = agent.predict(obs, deterministic=True)
            obs, _, term, trunc, info = env.step(action)
            done = term or trunc
        successes += bool(info["is_success"])
        collisions += info["collisions"]
    assert successes >= 16, f"expert reached the goal in only {successes}/20 maps"
    assert collisions <= 20


def test_expert_agent_batched_predict():
    envs = [Maze2DEnv() for _ in range(3)]
    obs = [e.reset(seed=i)[0] for i, e in enumerate(envs)]
    batch = {k: np.stack([o[k] for o in obs]) for k in obs[0]}
    agent = Maze2DExpertAgent()
    actions, state = agent.predict(batch, episode_start=np.ones(3, bool))
    assert actions.shape == (3, 2) and actions.dtype == np.float32 and state is None
    assert np.all(np.abs(actions) <= 1.0)
    single, _ = Maze2DExpertAgent().predict(obs[1])
    np.testing.assert_allclose(single, actions[1])


def _split_map() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A map cut in two by a full-height wall, a start on the left and a goal on the right of it."""
    occ = np.zeros((G, G), dtype=bool)
    occ[:, G // 2 - 2: G // 2 + 2] = True
    start = cell_to_world(np.array([G // 2, 8]), G)
    goal = cell_to_world(np.array([G // 2, G - 9]), G)
    return occ, start, goal


def test_expert_agent_reports_fallback_on_unreachable_goal(caplog):
    occ, start, goal = _split_map()
    with pytest.raises(ValueError, match="not reachable"):
        expert_plan(occ, start, goal)
    obs = {"observation": start.astype(np.float32), "desired_goal": goal.astype(np.float32),
           "map": occ.astype(np.uint8)}
    agent = Maze2DExpertAgent()
    with caplog.at_level(logging.WARNING, logger="fpg_gym.tasks.maze2d.expert"):
        action, _ = agent.predict(obs)
    warned = [r for r in caplog.records if r.levelno == logging.WARNING and r.name == "fpg_gym.tasks.maze2d.expert"]
    assert len(warned) == 1 and "straight line" in warned[0].getMessage()
    assert agent.fallback_plans == 1 and agent.plans == 1
    assert agent.info["fallback"].tolist() == [True] and agent.info["fallback_plans"] == 1
    np.testing.assert_allclose(action, [1.0, 0.0], atol=1e-6)  # the straight line: +x, into the wall
    # Batched, with a reachable goal in element 0: only element 1 falls back; the counter accumulates.
    reachable = cell_to_world(np.array([G // 2 + 10, 8]), G).astype(np.float32)
    batch = {"observation": np.stack([obs["observation"]] * 2), "map": np.stack([obs["map"]] * 2),
             "desired_goal": np.stack([reachable, obs["desired_goal"]])}
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="fpg_gym.tasks.maze2d.expert"):
        agent.predict(batch, episode_start=np.ones(2, bool))
    assert agent.info["fallback"].tolist() == [False, True]
    assert agent.fallback_plans == 2 and agent.plans == 3 and len(caplog.records) == 1


def test_expert_agent_no_fallback_on_env_episodes():
    env = Maze2DEnv()
    agent = Maze2DExpertAgent.from_env(env)
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        agent.predict(obs, episode_start=np.ones(1, bool))
        assert agent.info["fallback"].tolist() == [False]
    assert agent.fallback_plans == 0 and agent.plans == 5
