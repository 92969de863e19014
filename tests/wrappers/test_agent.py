"""FPGPolicyWrapper: receding horizon, batching, SB3 compatibility, diagnostics, bad input."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from fpg_gym.wrappers import FPGConfig, FPGPolicyWrapper, GoalReachingLoss


class PointEnv(gym.Env):
    """3-D observation, 2-D action: a point that moves by the action."""

    observation_space = gym.spaces.Box(-10, 10, (3,), np.float32)
    action_space = gym.spaces.Box(-1, 1, (2,), np.float32)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.pos = self.np_random.uniform(-1, 1, 2)
        self.t = 0
        return self._obs(), {}

    def _obs(self):
        return np.array([*self.pos, self.t / 10], np.float32)

    def step(self, action):
        self.pos = self.pos + 0.05 * np.clip(action, -1, 1)
        self.t += 1
        return self._obs(), -float(np.linalg.norm(self.pos)), False, self.t >= 12, {}


def test_receding_horizon_replans_every_n_action_steps(policy64):
    agent = FPGPolicyWrapper(policy64, config=FPGConfig(seed=0, num_candidates=2))
    env = PointEnv()
    obs, _ = env.reset(seed=0)
    agent.reset()
    for step in range(9):
        action = agent.act(obs)
        assert action.shape == (2,)
        assert agent.decisions_made == step // policy64.n_action_steps + 1
        obs, *_ = env.step(action)
    d = agent.last_decisions[0]
    assert d.candidates.shape == (2, policy64.horizon, 2) and d.weights.sum() == pytest.approx(1.0)
    assert {"denoise_ms", "sample_ms", "total_ms"} <= set(d.timings)


def test_batched_predict_and_episode_start(policy64):
    agent = FPGPolicyWrapper(policy64, config=FPGConfig(seed=0, num_candidates=2))
    obs = np.zeros((3, 3), np.float32)
    actions, state = agent.predict(obs)
    assert actions.shape == (3, 2) and state is None
    assert len(agent.last_decisions) == 3 and agent.decisions_made == 1
    agent.predict(obs)
    agent.predict(obs, episode_start=np.array([False, True, False]))
    # only env 1 was reset, so only it replanned
    assert [d.env_index for d in agent.last_decisions] == [1]
    single, _ = agent.predict(np.zeros(3, np.float32))
    assert single.shape == (2,)


def test_same_seed_same_actions(policy64):
    def run():
        agent = FPGPolicyWrapper(policy64, GoalReachingLoss(goal=[0.5, 0.5]), FPGConfig(seed=3, num_candidates=2))
        return np.stack([agent.act(np.full(3, 0.1, np.float32)) for _ in range(6)])

    assert np.array_equal(run(), run())


def test_sb3_evaluate_policy_accepts_the_agent(policy64):
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([PointEnv, PointEnv])
    agent = FPGPolicyWrapper(policy64, config=FPGConfig(seed=0, num_candidates=2, num_inference_steps=4))
    rewards, lengths = evaluate_policy(agent, venv, n_eval_episodes=2, return_episode_rewards=True)
    assert len(rewards) == 2 and all(length == 12 for length in lengths)


def test_bad_observations(policy64):
    agent = FPGPolicyWrapper(policy64, config=FPGConfig(seed=0, num_candidates=2))
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        agent.act(np.zeros(4, np.float32))
    with pytest.raises(ValueError, match="NaN"):
        agent.act(np.array([0.0, np.nan, 0.0], np.float32))
    with pytest.raises(ValueError, match="lacks keys"):
        agent.act({"state": np.zeros(3)})
    with pytest.raises(ValueError, match="DiffusionPolicyAdapter"):
        FPGPolicyWrapper(object())
    with pytest.raises(ValueError, match="n_action_steps"):
        FPGPolicyWrapper(policy64, n_action_steps=100)


def test_config_may_be_a_dict(policy64):
    agent = FPGPolicyWrapper(policy64, None, {"method": "none", "num_candidates": 2, "seed": 0})
    assert agent.config == FPGConfig(method="none", num_candidates=2, seed=0)
    assert agent.act(np.zeros(3, np.float32)).shape == (2,)
    with pytest.raises(ValueError, match="unknown FPGConfig fields"):
        FPGPolicyWrapper(policy64, None, {"methd": "none"})
    with pytest.raises(ValueError, match="config must be an FPGConfig, a dict"):
        FPGPolicyWrapper(policy64, None, "none")
    with pytest.raises(ValueError, match="seed"):
        FPGPolicyWrapper(policy64, None, {"seed": "a"})


def test_bare_array_is_refused_by_a_policy_with_several_keys():
    from fpg_gym.policies import load_policy

    policy = load_policy("builtin:maze2d")
    agent = FPGPolicyWrapper(policy, None, FPGConfig(method="none", num_candidates=1, seed=0))
    with pytest.raises(ValueError, match="bare ndarray.*'map': \\(64, 64\\).*'observation'.*'desired_goal'"):
        agent.act(np.zeros(5, np.float32))  # e.g. a PushT state array
    with pytest.raises(ValueError, match="bare ndarray"):
        agent.predict(np.zeros((2, 5), np.float32))



def _decisions_on_a_fixed_observation(policy, noise_per: str, plans: int = 3) -> list[np.ndarray]:
    """The candidates of ``plans`` consecutive decisions of one episode, all on the same observation."""
    agent = FPGPolicyWrapper(policy, config=FPGConfig(method="none", num_candidates=3, blending="random",
                                                      tail_steps=0, noise_per=noise_per))
    agent.reset(1)
    agent.seed_episode(0, 11)
    obs = np.full((1, 3), 0.2, np.float32)
    out = []
    for _ in range(plans * policy.n_action_steps):
        before = agent.decisions_made
        agent.predict(obs)
        if agent.decisions_made > before:
            out.append(agent.last_decisions[0].candidates)
    return out


def test_noise_per_episode_repeats_the_draws_at_every_decision(policy64):
    fresh = _decisions_on_a_fixed_observation(policy64, "decision")
    fixed = _decisions_on_a_fixed_observation(policy64, "episode")
    assert len(fresh) == len(fixed) == 3
    # the default draws new noise at every plan: the same observation gives other candidates
    assert not np.allclose(fresh[0], fresh[1])
    # per episode: the same observation history gives the same candidates, and the first plan is the default's
    assert np.array_equal(fixed[0], fresh[0])
    assert all(np.array_equal(fixed[0], later) for later in fixed[1:])
    # the K candidates of one plan still differ from each other
    assert not np.allclose(fixed[0][0], fixed[0][1])


def test_noise_per_episode_needs_episode_seeds(policy64):
    agent = FPGPolicyWrapper(policy64, config=FPGConfig(method="none", num_candidates=2, noise_per="episode"))
    with pytest.raises(ValueError, match="noise_per='episode' needs an episode seed"):
        agent.predict(np.zeros((2, 3), np.float32))
    with pytest.raises(ValueError, match="noise_per must be one of"):
        FPGConfig(noise_per="step")
