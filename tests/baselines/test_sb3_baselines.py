"""SB3 baselines in the same loop: HER on Maze2D's GoalEnv interface, PPO, one table."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from fpg_gym.baselines.sb3 import SB3Settings, load_sb3_model, run_sb3_comparison, train_sb3  # noqa: E402


def test_her_uses_the_goal_env_reward():
    """HER relabels with env.compute_reward: it must agree with the reward step() returned."""
    env = gym.make("fpg/Maze2D-v0", max_episode_steps=20)
    obs, info = env.reset(seed=0)
    for _ in range(5):
        obs, reward, *_ , info = env.step(env.action_space.sample())
        again = env.unwrapped.compute_reward(obs["achieved_goal"][None], obs["desired_goal"][None], [info])
        assert np.allclose(again, reward)


def test_sac_her_and_ppo_train_save_load_and_share_one_table(tmp_path):
    settings = SB3Settings(algo="sac-her", timesteps=300, eval_episodes=3, num_envs=3, eval_max_episode_steps=25,
                           diffusion_methods=("none",), net_arch=(32, 32))
    record = train_sb3(settings, tmp_path, progress=False)
    model = load_sb3_model(settings, record["model"])
    assert type(model.replay_buffer).__name__ == "HerReplayBuffer"
    table = run_sb3_comparison(settings, tmp_path, model=model, progress=False)
    assert list(table["agents"]) == ["sb3-sac-her", "random", "expert", "diffusion:none"]
    for row in table["agents"].values():
        assert row["n"] == 3 and 0 <= row["success_rate"] <= 1
    assert table["agents"]["expert"]["success_rate"] > table["agents"]["random"]["success_rate"]
    assert json.loads((tmp_path / "sb3_comparison.json").read_text())["n_episodes"] == 3
    assert (tmp_path / "sb3_comparison.png").is_file()

    ppo = SB3Settings(algo="ppo", timesteps=200, net_arch=(32, 32))
    record = train_sb3(ppo, tmp_path, progress=False)
    assert type(load_sb3_model(ppo, record["model"])).__name__ == "PPO"


def test_bad_settings():
    with pytest.raises(ValueError, match="unknown algo"):
        SB3Settings(algo="dqn")
