"""Sweeps and the Ray backend: same seeds, same results as the local backend.

The tests that start a local Ray instance (about 30-90 s on 2 cores) are marked ``slow``:
``pytest -m slow tests/evaluation/test_sweeps.py``.
"""

from __future__ import annotations

import functools

import gymnasium as gym
import pytest
import ray  # noqa: E402  (the [test] extra installs it)
from test_evaluation import tiny_maze_policy

from fpg_gym.evaluation.agents import RandomAgent
from fpg_gym.evaluation.runner import evaluate
from fpg_gym.evaluation.sweeps import SweepJob, connect_ray, run_sweep
from fpg_gym.tasks.maze2d.expert import Maze2DExpertAgent

MAZE = "fpg/Maze2D-v0"
SHORT = {"max_episode_steps": 30}


def make_random() -> RandomAgent:
    return RandomAgent.from_env(gym.make(MAZE), seed=0)


def make_expert() -> Maze2DExpertAgent:
    return Maze2DExpertAgent.from_env(gym.make(MAZE))


def make_fpg(method: str):
    from fpg_gym.wrappers import FPGConfig, FPGPolicyWrapper

    return FPGPolicyWrapper(tiny_maze_policy(), config=FPGConfig(method=method, num_inference_steps=3, tail_steps=2),
                            plan_batch_size=1)


def rows(result):
    return [(e.episode, e.seed, e.episode_return, e.length, e.metrics) for e in result.episodes]


@pytest.fixture(scope="module")
def local_ray():
    import sys

    # the workers cannot import test modules: ship this module's factories by value
    import test_evaluation
    from ray import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    cloudpickle.register_pickle_by_value(test_evaluation)
    connect_ray(None, num_cpus=2)
    yield ray
    ray.shutdown()


@pytest.mark.slow
def test_ray_sweep_identical_to_local(local_ray):
    jobs = [
        SweepJob("random", make_random, MAZE, seeds=[4, 2, 9, 7, 5], env_kwargs=SHORT, num_envs=2),
        SweepJob("expert", make_expert, MAZE, seeds=[1, 3, 8], env_kwargs=SHORT),
        SweepJob("fpg", functools.partial(make_fpg, "fpg-ops"), MAZE, seeds=[11, 12, 13], num_envs=2,
                 env_kwargs={"max_episode_steps": 10}),
    ]
    local = run_sweep(jobs, backend="local", progress=False)
    remote = run_sweep(jobs, backend="ray", episodes_per_task=2, progress=False)
    assert list(remote) == ["random", "expert", "fpg"]
    for name in local:
        assert rows(remote[name]) == rows(local[name]), name
        assert remote[name].metrics == local[name].metrics


@pytest.mark.slow
def test_evaluate_backend_ray_matches_local(local_ray):
    agent = make_expert()
    local = evaluate(agent, MAZE, seeds=[0, 1, 2, 3], env_kwargs=SHORT, progress=False)
    remote = evaluate(make_expert(), MAZE, seeds=[0, 1, 2, 3], env_kwargs=SHORT, backend="ray", progress=False)
    assert rows(remote) == rows(local)


def test_unreachable_ray_address():
    if ray.is_initialized():
        ray.shutdown()
    with pytest.raises(ValueError, match="cannot reach a Ray cluster"):
        connect_ray("127.0.0.1:9")
    with pytest.raises(ValueError, match="host:port"):
        connect_ray("nonsense")


def test_sweep_errors():
    with pytest.raises(ValueError, match="unique"):
        run_sweep([SweepJob("a", make_random, MAZE, [0]), SweepJob("a", make_random, MAZE, [1])])
    with pytest.raises(ValueError, match="backend"):
        run_sweep([], backend="dask")
