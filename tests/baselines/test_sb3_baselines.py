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
    settings = SB3Settings(algo="sac-her", observation="full", reward_type="sparse", timesteps=300, eval_episodes=3,
                           num_envs=3, eval_max_episode_steps=64, diffusion_methods=("none",), net_arch=(32, 32))
    record = train_sb3(settings, tmp_path, progress=False)
    model = load_sb3_model(settings, record["model"])
    assert type(model.replay_buffer).__name__ == "HerReplayBuffer"
    table = run_sb3_comparison(settings, tmp_path, model=model, progress=False)
    assert list(table["agents"]) == ["sb3-sac-her", "random", "expert", "diffusion:none"]
    for row in table["agents"].values():
        assert row["n"] == 3 and 0 <= row["success_rate"] <= 1
    assert table["agents"]["expert"]["success_rate"] > table["agents"]["random"]["success_rate"]
    assert json.loads((tmp_path / "sb3_comparison.json").read_text())["n_episodes"] == 3
    assert (tmp_path / "sb3_comparison_bars.png").is_file()  # <json stem>_bars.png
    assert table["figure"] == str(tmp_path / "sb3_comparison_bars.png")
    for row in table["agents"].values():
        assert row["ci_method"]["path_length"] == "t" and row["path_length_ci"][0] >= 0.0

    ppo = SB3Settings(algo="ppo", observation="full", timesteps=200, net_arch=(32, 32))
    record = train_sb3(ppo, tmp_path, progress=False)
    assert type(load_sb3_model(ppo, record["model"])).__name__ == "PPO"


def test_local_view_ppo_trains_on_vectorised_envs_and_is_evaluated_on_dict_observations(tmp_path):
    """The default (README) baseline: PPO on the local view over vectorised envs, fed the env's Dict obs at eval."""
    from fpg_gym.baselines.sb3 import LocalViewAgent, make_training_env

    settings = SB3Settings(timesteps=600, train_envs=2, eval_episodes=2, num_envs=2, eval_max_episode_steps=20,
                           diffusion_methods=(), net_arch=(16, 16))
    assert (settings.algo, settings.observation, settings.reward_type) == ("ppo", "local", "dense")
    env = make_training_env(settings)
    assert env.num_envs == 2 and env.observation_space.shape == (4 + 9 * 9,)
    env.close()
    record = train_sb3(settings, tmp_path, progress=False)
    agent = load_sb3_model(settings, record["model"])
    assert isinstance(agent, LocalViewAgent) and type(agent.model).__name__ == "PPO"
    table = run_sb3_comparison(settings, tmp_path, model=agent, progress=False)
    assert list(table["agents"]) == ["sb3-ppo", "random", "expert"] and table["agents"]["sb3-ppo"]["n"] == 2


def test_bad_settings():
    with pytest.raises(ValueError, match="unknown algo"):
        SB3Settings(algo="dqn")
    with pytest.raises(ValueError, match="needs observation='full'"):
        SB3Settings(algo="sac-her")
    with pytest.raises(ValueError, match="unknown observation"):
        SB3Settings(observation="map")
    with pytest.raises(ValueError, match="patch_size must be odd"):
        SB3Settings(patch_size=8)
    with pytest.raises(ValueError, match="train_envs must be an integer >= 1"):
        SB3Settings(train_envs=0)


def test_sb3_bar_chart_units_intervals_and_range(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.container import BarContainer

    from fpg_gym.baselines.sb3 import plot_sb3_bars

    figures, real_close = [], plt.close
    monkeypatch.setattr(plt, "close", lambda fig=None: figures.append(fig))  # keep the figures to inspect them
    row = {"success_rate": 0.0, "success_rate_ci": [0.0, 0.11], "collision_rate": 1.0,
           "collision_rate_ci": [0.89, 1.0], "path_length": 0.1, "path_length_ci": [-0.3, 0.5],
           "n": 30}  # an old normal interval below 0
    new = {**row, "path_length_ci": [0.0, 0.5], "ci_method": {"success_rate": "wilson", "collision_rate": "wilson",
                                                             "path_length": "t"}}
    table = {"env_id": "fpg/Maze2D-v0", "n_episodes": 30, "agents": {"old": row}}
    path = plot_sb3_bars(table, tmp_path / "sb3_comparison_bars.png")
    assert path.is_file()
    success, collision, length = figures[-1].axes
    assert "map units" in length.get_ylabel() and "map width = 2" in length.get_ylabel()
    assert "95% Wilson" in success.get_title() and "95% Wilson" in collision.get_title()
    assert "95% normal, clipped to >= 0" in length.get_title() and success.get_xlabel() == "agent"
    bars = next(c for c in length.containers if isinstance(c, BarContainer))
    assert min(seg[:, 1].min() for seg in bars.errorbar.lines[2][0].get_segments()) >= 0.0
    plot_sb3_bars({**table, "agents": {"new": new}}, tmp_path / "b.png")
    assert "95% t, clipped to >= 0" in figures[-1].axes[2].get_title()
    for fig in figures:
        real_close(fig)


def test_train_sb3_cli_prints_the_table_and_writes_json_with_bars(tmp_path, capsys):
    from fpg_gym.cli.main import main

    out, json_path = tmp_path / "run", tmp_path / "results" / "sb3_small.json"
    assert main(["train-sb3", "maze2d", "--timesteps", "300", "--train-envs", "2", "--episodes", "2",
                 "--num-envs", "2", "--diffusion-methods", "--eval-seed-start", "1100000", "--out", str(out),
                 "--json", str(json_path)]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("Maze2D (2 held-out maps, seeds 1100000..1100001)") and "sb3-ppo" in printed
    assert "{" not in printed
    table = json.loads(json_path.read_text())
    assert table["seeds"] == [1100000, 1100001] and table["checkpoint"] is None  # no diffusion rows loaded
    assert table["training"]["settings"]["observation"] == "local" and table["figure"].endswith("sb3_small_bars.png")
    assert (json_path.parent / "sb3_small_bars.png").is_file() and (out / "sb3_ppo.zip").is_file()
    # sac-her relabels goals: it needs --observation full
    assert main(["train-sb3", "maze2d", "--algo", "sac-her", "--out", str(out)]) == 2
