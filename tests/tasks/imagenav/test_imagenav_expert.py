"""ImageNav A* expert (every shipped route, env equivalence, runner agent) and the expert-data collector."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import fpg_gym  # noqa: F401  (registers the envs)
from fpg_gym.tasks.imagenav.data import collect_imagenav, load_imagenav_replay, plan_episode
from fpg_gym.tasks.imagenav.expert import ExpertConfig, ImageNavExpertAgent, expert_rollout, expert_waypoint
from fpg_gym.tasks.imagenav.routes import SUITE_ROUTES, list_routes
from fpg_gym.tasks.imagenav.scenes import TRAIN_SEED_OFFSET, _parse_scene_id, get_scene


@pytest.mark.parametrize("route_id", list_routes())
def test_expert_solves_every_shipped_route_without_collision(route_id):
    roll = expert_rollout(route_id)
    assert roll["success"], route_id
    assert roll["collisions"] == 0 and roll["min_clearance"] > 0.05
    assert 60 <= roll["steps"] <= 250
    assert roll["shortest_path_length"] >= 6.0


def test_env_with_expert_matches_the_kinematic_rollout():
    route = "open-2-0"
    roll = expert_rollout(route)
    env = gym.make("fpg/ImageNav-v0", route=route)
    try:
        _, info = env.reset(seed=0)
        poses = [info["pose"]]
        while True:
            _, _, term, trunc, info = env.step(expert_waypoint(env))
            poses.append(info["pose"])
            if term or trunc:
                break
    finally:
        env.close()
    assert info["is_success"] and info["collisions"] == 0
    np.testing.assert_allclose(np.asarray(poses), roll["poses"], atol=1e-9)


def test_expert_agent_in_the_runner_and_with_env():
    from fpg_gym.evaluation.runner import evaluate

    res = evaluate(ImageNavExpertAgent(), "fpg/ImageNav-v0", episodes=1, progress=False,
                   env_kwargs={"expert_obs": True, "route": "indoor-1-1"})
    assert res.mean("success") == 1.0 and res.mean("collisions") == 0.0 and res.mean("spl") > 0.8
    env = gym.make("fpg/ImageNav-v0", route="indoor-1-1")
    try:
        obs, _ = env.reset(seed=0)
        agent = ImageNavExpertAgent(env)
        action, _ = agent.predict(obs)
        assert action.shape == (2,) and action.dtype == np.float32
        np.testing.assert_array_equal(action, expert_waypoint(env))
        with pytest.raises(KeyError, match="expert_obs=True"):
            ImageNavExpertAgent().predict(obs)
    finally:
        env.close()
    with pytest.raises(ValueError, match="lookahead"):
        ExpertConfig(lookahead=float("nan"))


def test_training_scenes_are_disjoint_from_the_suite():
    suite_seeds = {_parse_scene_id(r.scene_id)[1] for r in SUITE_ROUTES.values()}
    assert max(suite_seeds) < TRAIN_SEED_OFFSET
    assert _parse_scene_id("train-indoor-0")[1] == TRAIN_SEED_OFFSET
    suite_pairs = [(r.start[:2], r.goal[:2]) for r in SUITE_ROUTES.values()]
    for i in range(4):
        route = plan_episode(i, scenes="suite")
        assert route.scene_id in {r.scene_id for r in SUITE_ROUTES.values()}
        assert not any(np.hypot(*np.subtract(route.start[:2], s)) < 1.0 and np.hypot(*np.subtract(route.goal[:2], g))
                       < 1.0 for s, g in suite_pairs)
        assert not get_scene(route.scene_id).collides(route.start[:2])
    assert plan_episode(3) == plan_episode(3)


def test_collect_and_load_tiny(tmp_path):
    out = tmp_path / "imagenav.zarr"
    summary = collect_imagenav(out, episodes=2, noise=0.3, burst_prob=0.5, max_steps=12, progress=False)
    assert summary["episodes"] == 2 and summary["steps"] == 24 and summary["steps_per_second"] > 0
    data = load_imagenav_replay(out)
    n = 24
    assert data["img"].shape == (n, 96, 96, 3) and data["img"].dtype == np.uint8
    assert data["depth"].shape == (n, 96, 96) and data["depth"].dtype == np.float16
    assert data["pose"].shape == (n, 3) and data["pose"].dtype == np.float32
    assert data["action"].shape == (n, 2) and data["action"].dtype == np.float32
    assert data["episode_ends"].tolist() == [12, 24] and data["episode_ends"].dtype == np.int64
    attrs = data["attrs"]
    assert attrs["route_suite"] == "v0" and attrs["dt"] == 0.25
    assert attrs["scene_ids"] == ["train-open-0", "train-indoor-0"]
    assert np.all(np.abs(data["action"]) <= 1.0)
    assert np.any(np.abs(data["action"] - data["expert_action"]).max(axis=1) > 1e-6)  # noise bursts happened
    # the stored frame is the env's observation at the stored pose
    env = gym.make("fpg/ImageNav-v0", route=plan_episode(0))
    try:
        obs, info = env.reset(seed=0)
        np.testing.assert_array_equal(obs["image"], data["img"][0])
        np.testing.assert_allclose(info["pose"], data["pose"][0], atol=1e-6)
    finally:
        env.close()
    suite = collect_imagenav(tmp_path / "suite.zarr", episodes=1, scenes="suite", depth=False, max_steps=5,
                             progress=False)
    loaded = load_imagenav_replay(suite["path"])
    assert "depth" not in loaded and loaded["attrs"]["scene_ids"][0].startswith("open-")
    with pytest.raises(ValueError, match="scenes"):
        collect_imagenav(tmp_path / "x.zarr", episodes=1, scenes="test")
    with pytest.raises(ValueError, match="episodes"):
        collect_imagenav(tmp_path / "x.zarr", episodes=0)
    with pytest.raises(ValueError, match="does not exist"):
        load_imagenav_replay(tmp_path / "missing.zarr")
