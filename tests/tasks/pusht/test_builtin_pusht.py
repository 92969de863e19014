"""The shipped low-dim PushT diffusion policy (``builtin:pusht``)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

import fpg_gym  # noqa: F401  (registers fpg/* envs)
from fpg_gym.policies.loading import builtin_path, load_policy
from fpg_gym.policies.native import LowdimDiffusionPolicy
from fpg_gym.wrappers.agent import FPGPolicyWrapper
from fpg_gym.wrappers.sampler import FPGConfig


@pytest.fixture(scope="module")
def policy() -> LowdimDiffusionPolicy:
    torch.set_num_threads(1)
    return load_policy("builtin:pusht")


def test_builtin_loads_with_diffusion_policy_shapes(policy: LowdimDiffusionPolicy) -> None:
    assert isinstance(policy, LowdimDiffusionPolicy)
    assert (policy.horizon, policy.n_obs_steps, policy.n_action_steps, policy.action_dim) == (16, 2, 8, 2)
    assert policy.action_start == 1  # Diffusion Policy: n_obs_steps - 1
    assert policy.obs_keys == ("keypoints",) and policy.obs_shapes == {"keypoints": (20,)}
    assert policy.scheduler.config.num_train_timesteps == 100
    size = (builtin_path("pusht") / "model.safetensors").stat().st_size
    assert size < 6_000_000
    # the action normaliser covers the arena
    lo = policy.unnormalize_action(torch.full((2,), -1.0))
    hi = policy.unnormalize_action(torch.full((2,), 1.0))
    assert torch.all(lo < 100) and torch.all(hi > 400)


def _rollout(env: gym.Env, seed: int, steps: int, agent: FPGPolicyWrapper | None) -> float:
    obs, _ = env.reset(seed=seed)
    still = obs[-2:].copy()
    best = 0.0
    for _ in range(steps):
        action = agent.act(obs) if agent is not None else still
        obs, reward, terminated, truncated, _ = env.step(action)
        best = max(best, float(reward))
        if terminated or truncated:
            break
    return best


def test_unguided_decision_on_the_env(policy: LowdimDiffusionPolicy) -> None:
    env = gym.make("fpg/PushT-v0", obs_type="keypoints", render_mode=None)
    obs, _ = env.reset(seed=100000)
    agent = FPGPolicyWrapper(policy, config=FPGConfig(method="none", num_candidates=1, seed=0))
    action = agent.act(obs)
    assert action.shape == (2,) and np.all(np.isfinite(action))
    assert np.all(action > -100) and np.all(action < 612)
    decision = agent.last_decisions[0]
    assert decision.chunk.shape == (16, 2)
    np.testing.assert_allclose(action, decision.chunk[1], atol=1e-5)  # first executed action is index 1


def test_short_rollout_beats_a_still_agent(policy: LowdimDiffusionPolicy) -> None:
    env = gym.make("fpg/PushT-v0", obs_type="keypoints", render_mode=None)
    seeds, steps = (100001, 100002, 100003), 120  # held-out seeds (training used 0-204)
    trained = [_rollout(env, s, steps, FPGPolicyWrapper(policy, config=FPGConfig(method="none", num_candidates=1,
                                                                                   seed=0)))
               for s in seeds]
    still = [_rollout(env, s, steps, None) for s in seeds]
    # measured: trained 0.002 / 0.966 / 0.982, still 0.003 / 0.131 / 0.005
    assert np.mean(trained) > np.mean(still) + 0.3, (trained, still)
