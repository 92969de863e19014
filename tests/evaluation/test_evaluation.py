"""The evaluation runner: seeds, num_envs invariance, metrics, errors, videos."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

import fpg_gym
from fpg_gym.evaluation.agents import RandomAgent
from fpg_gym.evaluation.loop import resolve_seeds
from fpg_gym.evaluation.metrics import register_episode_metrics
from fpg_gym.evaluation.records import EvalResult, aggregate
from fpg_gym.evaluation.runner import evaluate
from fpg_gym.policies import LowdimDiffusionPolicy, LowdimPolicyConfig
from fpg_gym.tasks.maze2d.expert import Maze2DExpertAgent
from fpg_gym.wrappers import FPGConfig, FPGPolicyWrapper, GuidedSampler

MAZE = "fpg/Maze2D-v0"
SHORT = {"max_episode_steps": 40}


def tiny_maze_policy() -> LowdimDiffusionPolicy:
    """Random-weight planner over Maze2D's position observation (fast, not trained)."""
    torch.manual_seed(0)
    cfg = LowdimPolicyConfig(horizon=8, action_dim=2, obs_dim=2, n_obs_steps=2, n_action_steps=4,
                             obs_key="observation",
                             unet={"down_dims": (16, 32), "diffusion_step_embed_dim": 16, "kernel_size": 3,
                                   "n_groups": 4})
    return LowdimDiffusionPolicy(cfg).eval()


def records(result: EvalResult) -> list:
    return [(e.episode, e.seed, e.episode_return, e.length, e.terminated, e.truncated, e.metrics)
            for e in result.episodes]


@pytest.fixture(scope="module")
def maze_env():
    env = gym.make(MAZE)
    yield env
    env.close()


def test_expert_metrics_and_json(maze_env):
    result = evaluate(Maze2DExpertAgent.from_env(maze_env), MAZE, episodes=4, seed_start=10, progress=False)
    assert [e.seed for e in result.episodes] == [10, 11, 12, 13]
    assert result.mean("success") == 1.0
    assert result.metrics["success"]["kind"] == "rate"
    assert result.metrics["path_length"]["kind"] == "mean"
    lo, hi = result.metrics["success"]["ci"]
    assert 0.0 < lo < 1.0 and hi == 1.0
    assert all(e.terminated and not e.truncated for e in result.episodes)
    assert result.env_steps == sum(e.length for e in result.episodes)
    text = json.dumps(result.to_dict())
    assert json.loads(text)["n_episodes"] == 4


def test_same_seed_same_episode_as_a_plain_loop(maze_env):
    """Episode i is exactly ``reset(seed=seeds[i])`` followed by the agent's actions."""
    agent = Maze2DExpertAgent.from_env(maze_env)
    result = evaluate(agent, MAZE, seeds=[7], progress=False)
    obs, _ = maze_env.reset(seed=7)
    agent.reset()
    total, steps = 0.0, 0
    while True:
        action, _ = agent.predict(obs)
        obs, reward, term, trunc, info = maze_env.step(action)
        total += reward
        steps += 1
        if term or trunc:
            break
    (ep,) = result.episodes
    assert (ep.length, ep.episode_return) == (steps, total)
    assert ep.metrics["path_length"] == info["path_length"]


@pytest.mark.parametrize("vectorization", ["sync", "async"])
def test_random_and_expert_identical_for_any_num_envs(maze_env, vectorization):
    seeds = [3, 1, 4, 15, 9]
    for make in (lambda: RandomAgent.from_env(maze_env, seed=0), lambda: Maze2DExpertAgent.from_env(maze_env)):
        base = evaluate(make(), MAZE, seeds=seeds, num_envs=1, env_kwargs=SHORT, progress=False)
        for n in (2, 3) if vectorization == "sync" else (2,):
            other = evaluate(make(), MAZE, seeds=seeds, num_envs=n, env_kwargs=SHORT,
                             vectorization=vectorization, progress=False)
            assert records(other) == records(base)
            assert other.metrics == base.metrics


def test_sampler_seed_changes_random_episodes_only_through_the_agent(maze_env):
    a = evaluate(RandomAgent.from_env(maze_env), MAZE, seeds=[0, 1], env_kwargs=SHORT, progress=False)
    b = evaluate(RandomAgent.from_env(maze_env), MAZE, seeds=[0, 1], env_kwargs=SHORT, sampler_seed=1,
                 progress=False)
    assert records(a) != records(b)


def _fpg_eval(policy, n: int, plan_batch_size: int | None) -> EvalResult:
    agent = FPGPolicyWrapper(policy, config=FPGConfig(method="fpg", num_inference_steps=3, tail_steps=2),
                             plan_batch_size=plan_batch_size)
    return evaluate(agent, MAZE, seeds=[5, 6, 7, 8, 9], num_envs=n, env_kwargs={"max_episode_steps": 12},
                    progress=False)


def test_fpg_agent_bitwise_identical_for_any_num_envs():
    """With per-episode streams and one env per sampler call, the diffusion agent's episodes
    do not depend on how many envs run beside it, to the last bit."""
    policy = tiny_maze_policy()
    base = _fpg_eval(policy, 1, plan_batch_size=1)
    assert len({e.metrics["path_length"] for e in base.episodes}) == len(base.episodes)  # episodes really differ
    for n in (2, 3):
        assert records(_fpg_eval(policy, n, plan_batch_size=1)) == records(base)


def test_fpg_agent_batched_planning_agrees_to_round_off():
    """Batched planning (the fast default) changes only float round-off."""
    policy = tiny_maze_policy()
    base = _fpg_eval(policy, 1, plan_batch_size=None)
    for n in (2, 3):
        other = _fpg_eval(policy, n, plan_batch_size=None)
        for a, b in zip(other.episodes, base.episodes, strict=True):
            assert (a.seed, a.length, a.metrics["success"], a.metrics["collision"]) == \
                (b.seed, b.length, b.metrics["success"], b.metrics["collision"])
            assert a.metrics["path_length"] == pytest.approx(b.metrics["path_length"], rel=1e-5)


def test_fpg_agent_seeded_episodes_repeat():
    policy = tiny_maze_policy()
    cfg = FPGConfig(method="none", num_inference_steps=3, tail_steps=2)
    a = evaluate(FPGPolicyWrapper(policy, config=cfg), MAZE, seeds=[1, 2], env_kwargs={"max_episode_steps": 8},
                 progress=False)
    b = evaluate(FPGPolicyWrapper(policy, config=cfg), MAZE, seeds=[1, 2], env_kwargs={"max_episode_steps": 8},
                 progress=False)
    assert records(a) == records(b)


def test_per_condition_generators_make_rows_independent_of_companions():
    policy = tiny_maze_policy()
    sampler = GuidedSampler(policy, FPGConfig(method="fpg", num_inference_steps=3, tail_steps=2))
    cond = torch.randn(3, policy.n_obs_steps * 2)

    def first_row(other: torch.Tensor) -> torch.Tensor:
        gens = [torch.Generator().manual_seed(11), torch.Generator().manual_seed(99)]
        result = sampler.sample(torch.stack([cond[0], other]), generator=gens)
        return result.actions[0]

    torch.testing.assert_close(first_row(cond[1]), first_row(cond[2]), rtol=0, atol=0)
    with pytest.raises(ValueError, match="one per condition"):
        sampler.sample(cond, generator=[torch.Generator()])


def test_video_written(tmp_path, maze_env):
    result = evaluate(Maze2DExpertAgent.from_env(maze_env), MAZE, seeds=[2, 3], num_envs=2, progress=False,
                      video_dir=tmp_path, agent_name="expert")
    (gif,) = sorted(tmp_path.glob("*.gif"))
    from PIL import Image

    with Image.open(gif) as img:
        assert img.n_frames == result.episodes[0].length + 1


def episode_length_metric(info, rewards):
    """A metric function named by entry-point string in the test below."""
    return {"steps_seen": float(len(rewards)), "ended_at_goal": bool(info["is_success"])}


def test_evaluate_uses_the_registered_metrics(maze_env):
    import gymnasium as gym

    env_id = "fpg-test/Maze2DMetrics-v0"
    if env_id not in gym.registry:
        gym.register(env_id, entry_point="fpg_gym.tasks.maze2d.env:Maze2DEnv", max_episode_steps=256)
    agent = Maze2DExpertAgent.from_env(maze_env)
    default = evaluate(agent, env_id, seeds=[2], progress=False)
    assert "steps_seen" not in default.metrics  # nothing registered: the generic metrics
    register_episode_metrics(env_id, f"{__name__}:episode_length_metric")
    result = evaluate(agent, env_id, seeds=[2, 3], progress=False)
    assert [e.metrics["steps_seen"] for e in result.episodes] == [float(e.length) for e in result.episodes]
    assert result.metrics["ended_at_goal"]["kind"] == "rate"
    register_episode_metrics(env_id, lambda info, rewards: {"constant": 1.0})
    assert evaluate(agent, env_id, seeds=[2], progress=False).metrics["constant"]["mean"] == 1.0
    with pytest.raises(ValueError, match="callable"):
        register_episode_metrics("x", 3)
    with pytest.raises(ValueError, match="package.module:function"):
        register_episode_metrics("x", "no_colon")
    register_episode_metrics(env_id, "fpg_gym.no_such_module:fn")
    with pytest.raises(ValueError, match="cannot be loaded"):
        evaluate(agent, env_id, seeds=[2], progress=False)


def test_aggregate_rates_and_means():
    from fpg_gym.evaluation.records import EpisodeRecord

    recs = [EpisodeRecord(i, i, float(i), 10, True, False, {"success": i % 2 == 0, "x": float(i)}) for i in range(4)]
    out = aggregate(recs)
    assert out["success"]["mean"] == 0.5 and out["success"]["kind"] == "rate"
    assert out["x"]["mean"] == 1.5 and out["x"]["kind"] == "mean"
    lo, hi = out["x"]["ci"]
    assert lo < 1.5 < hi


# ---------------------------------------------------------------------------- bad input
def test_agent_without_predict():
    with pytest.raises(ValueError, match="no predict"):
        evaluate(object(), MAZE, episodes=1)


def test_unregistered_env():
    with pytest.raises(ValueError, match="not registered"):
        evaluate(RandomAgent(gym.spaces.Box(-1, 1, (2,))), "fpg/NoSuchEnv-v0", episodes=1)


def test_seeds_shorter_than_episodes():
    with pytest.raises(ValueError, match="need one seed per episode"):
        resolve_seeds(5, [1, 2])
    with pytest.raises(ValueError, match="distinct"):
        resolve_seeds(2, [1, 1])
    with pytest.raises(ValueError, match="positive"):
        resolve_seeds(0, None)


def test_wrong_action_shape(maze_env):
    class Bad:
        def predict(self, obs, state=None, episode_start=None, deterministic=False):
            return np.zeros((len(obs["observation"]), 3)), state

    with pytest.raises(ValueError, match="expected"):
        evaluate(Bad(), MAZE, episodes=1, progress=False)


def test_nan_actions_rejected_by_the_env(maze_env):
    class NaNAgent:
        def predict(self, obs, state=None, episode_start=None, deterministic=False):
            return np.full((len(obs["observation"]), 2), np.nan, dtype=np.float32), state

    with pytest.raises(ValueError, match="NaN"):
        evaluate(NaNAgent(), MAZE, episodes=1, progress=False)


def test_unknown_env_kwarg(maze_env):
    with pytest.raises((ValueError, TypeError), match="no_such_kwarg"):
        evaluate(RandomAgent.from_env(maze_env), MAZE, episodes=1, env_kwargs={"no_such_kwarg": 1}, progress=False)


def test_bad_backend_and_vectorization(maze_env):
    agent = RandomAgent.from_env(maze_env)
    with pytest.raises(ValueError, match="backend"):
        evaluate(agent, MAZE, episodes=1, backend="spark")
    with pytest.raises(ValueError, match="vectorization"):
        evaluate(agent, MAZE, episodes=1, vectorization="threads")
    with pytest.raises(ValueError, match="num_envs"):
        evaluate(agent, MAZE, episodes=1, num_envs=0)


def test_package_level_evaluate():
    from fpg_gym.evaluation.runner import evaluate as runner

    assert fpg_gym.evaluate is runner
    with pytest.raises(AttributeError):
        fpg_gym.no_such_thing  # noqa: B018


def test_idle_sub_envs_cost_no_planning():
    """Sub-envs without an episode left are told so; the diffusion agent stops planning for them."""
    policy = tiny_maze_policy()
    agent = FPGPolicyWrapper(policy, config=FPGConfig(method="none", num_inference_steps=2, tail_steps=1))
    planned: list[int] = []
    original = agent._plan

    def counting(env_indices, raw_obs, info):
        planned.extend(env_indices)
        return original(env_indices, raw_obs, info)

    agent._plan = counting
    result = evaluate(agent, MAZE, seeds=[1, 2, 3], num_envs=2, env_kwargs={"max_episode_steps": 9}, progress=False)
    # 3 episodes of 9 steps, a plan every 4 steps: 3 plans each; the idle slot adds none
    assert [e.length for e in result.episodes] == [9, 9, 9]
    assert len(planned) == 9
