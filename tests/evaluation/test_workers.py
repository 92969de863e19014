"""The local multi-process backend: same seeds, same records as the in-process runner."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from test_evaluation import tiny_maze_policy

from fpg_gym.evaluation.agents import RandomAgent
from fpg_gym.evaluation.runner import evaluate
from fpg_gym.evaluation.workers import EvalWorkers, worker_pool

MAZE = "fpg/Maze2D-v0"
SHORT = {"max_episode_steps": 20}


def rows(result):
    return [(e.episode, e.seed, e.episode_return, e.length, e.terminated, e.truncated, e.metrics)
            for e in result.episodes]


class NaNAgent(RandomAgent):
    """Random actions, except NaN from its third call on (the runner must refuse them)."""

    calls = 0

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        actions, state = super().predict(observation, state, episode_start, deterministic)
        self.calls += 1
        return (actions * np.nan if self.calls > 2 else actions), state


@pytest.fixture(scope="module")
def pool():
    # one thread per worker, as in this process below: same kernels, bitwise the same round-off
    with EvalWorkers(2, torch_threads=1) as shared:
        yield shared


@pytest.fixture
def one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def test_processes_match_local_for_the_fpg_agent(pool, one_thread):
    from fpg_gym.wrappers import FPGConfig, FPGPolicyWrapper

    def agent():
        return FPGPolicyWrapper(tiny_maze_policy(), config=FPGConfig(method="fpg-ops", num_inference_steps=3,
                                                                     tail_steps=2), plan_batch_size=1)

    seeds = [11, 12, 13]
    local = evaluate(agent(), MAZE, seeds=seeds, env_kwargs=SHORT, progress=False)
    remote = evaluate(agent(), MAZE, seeds=seeds, num_envs=2, env_kwargs=SHORT, pool=pool, progress=False)
    assert rows(remote) == rows(local)
    assert remote.metrics == local.metrics
    assert remote.num_envs == 2 and remote.env_steps == local.env_steps


def test_processes_match_local_for_a_random_agent_with_uneven_splits(pool):
    agent = RandomAgent.from_env(gym.make(MAZE), seed=3)
    seeds = list(range(40, 45))
    local = evaluate(agent, MAZE, seeds=seeds, num_envs=1, env_kwargs=SHORT, progress=False)
    for num_envs in (2, 3):
        remote = evaluate(agent, MAZE, seeds=seeds, num_envs=num_envs, env_kwargs=SHORT, pool=pool, progress=False)
        assert rows(remote) == rows(local)
    # the sampler seed still changes the agent's streams on the workers
    other = evaluate(agent, MAZE, seeds=seeds, num_envs=2, env_kwargs=SHORT, pool=pool, sampler_seed=1,
                     progress=False)
    assert rows(other) != rows(local)


def test_backend_processes_without_a_pool_starts_and_stops_its_own():
    agent = RandomAgent.from_env(gym.make(MAZE), seed=0)
    local = evaluate(agent, MAZE, seeds=[1, 2], env_kwargs=SHORT, progress=False)
    remote = evaluate(agent, MAZE, seeds=[1, 2], num_envs=2, env_kwargs=SHORT, backend="processes", workers=2,
                      progress=False)
    assert rows(remote) == rows(local)


def test_errors_in_a_worker_reach_the_caller(pool):
    agent = NaNAgent.from_env(gym.make(MAZE), seed=0)
    with pytest.raises(ValueError, match="NaN or inf actions"):
        evaluate(agent, MAZE, seeds=[1, 2], num_envs=2, env_kwargs=SHORT, pool=pool, progress=False)


def test_unpicklable_agent_is_refused_with_a_clear_error(pool):
    agent = RandomAgent.from_env(gym.make(MAZE), seed=0)
    agent.callback = lambda x: x  # lambdas do not pickle
    with pytest.raises(ValueError, match="cannot be pickled"):
        evaluate(agent, MAZE, seeds=[1, 2], num_envs=2, env_kwargs=SHORT, pool=pool, progress=False)


def test_bad_backend_arguments(tmp_path, pool):
    agent = RandomAgent.from_env(gym.make(MAZE), seed=0)
    with pytest.raises(ValueError, match="workers= is only used"):
        evaluate(agent, MAZE, seeds=[1], workers=2, progress=False)
    with pytest.raises(ValueError, match="cannot be combined"):
        evaluate(agent, MAZE, seeds=[1], pool=pool, backend="ray", progress=False)
    with pytest.raises(ValueError, match="video_dir"):
        evaluate(agent, MAZE, seeds=[1], backend="processes", video_dir=tmp_path, progress=False)
    with pytest.raises(ValueError, match="workers must be a positive int"):
        evaluate(agent, MAZE, seeds=[1], backend="processes", workers=0, progress=False)
    with pytest.raises(ValueError, match="disagrees"):
        evaluate(agent, MAZE, seeds=[1], pool=pool, workers=3, progress=False)
    with pytest.raises(ValueError, match="backend must be"):
        evaluate(agent, MAZE, seeds=[1], backend="threads", progress=False)
    with pytest.raises(ValueError, match="workers must be a positive int"):
        EvalWorkers(0)
    with pytest.raises(ValueError, match="workers is only used"), worker_pool("local", 2, 2):
        pass


def test_a_closed_pool_says_so():
    pool = EvalWorkers(1)
    pool.close()
    pool.close()  # idempotent
    agent = RandomAgent.from_env(gym.make(MAZE), seed=0)
    with pytest.raises(RuntimeError, match="closed"):
        evaluate(agent, MAZE, seeds=[1], pool=pool, progress=False)


def test_cli_eval_on_worker_processes(tmp_path, capsys):
    import json

    from fpg_gym.cli.main import main

    out = tmp_path / "t.json"
    assert main(["eval", "pusht", "--episodes", "2", "--num-envs", "2", "--steps", "2", "--methods", "none",
                 "fpg-ops", "--backend", "processes", "--workers", "2", "--json", str(out)]) == 0
    table = json.loads(out.read_text())
    assert table["n_episodes"] == 2 and set(table["methods"]) == {"none", "fpg-ops"}
    assert main(["eval", "pusht", "--episodes", "1", "--workers", "2"]) == 2
    assert "workers is only used" in capsys.readouterr().err
