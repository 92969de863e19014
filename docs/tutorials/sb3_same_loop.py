# %% [markdown]
# # A Stable-Baselines3 agent in the same loop
#
# `fpg_gym.evaluate(agent, env_id, ...)` accepts anything with Stable-Baselines3's
# `predict(observation, state=None, episode_start=None, deterministic=False)`: our
# `FPGPolicyWrapper`, an SB3 model, a scripted expert, `RandomAgent`. Every agent then runs on
# the same episode seeds, the same maps and the same metrics, so external agents and baselines
# share one table (see [the evaluation runner](../evaluation.md)).
#
# Here we train a tiny PPO agent on `fpg/Maze2D-v0` (a few hundred steps: it will not be
# good; training a real one takes far longer) and evaluate it beside a random agent, the A\*
# expert and the FPG agent around the shipped diffusion planner.

# %%
import os
import tempfile
from pathlib import Path

import gymnasium as gym
from stable_baselines3 import PPO

import fpg_gym  # noqa: F401  (registers the fpg/* envs)
from fpg_gym.evaluation.agents import RandomAgent
from fpg_gym.evaluation.runner import evaluate
from fpg_gym.policies import load_policy
from fpg_gym.tasks.maze2d.expert import Maze2DExpertAgent
from fpg_gym.tasks.maze2d.settings import EVAL_SEED_START
from fpg_gym.wrappers import FPGConfig, FPGPolicyWrapper, TSDFGuidance

OUT = Path(os.environ.get("FPG_TUTORIAL_OUT") or tempfile.mkdtemp(prefix="fpg-tutorial-"))
OUT.mkdir(parents=True, exist_ok=True)
N_MAPS = 3
MAX_STEPS = 40
PPO_STEPS = 512  # far too few to learn Maze2D; enough to show the loop

# %% [markdown]
# ## Train PPO
#
# Maze2D's observation is a dict (position, achieved and desired goal, occupancy map), so PPO
# uses `MultiInputPolicy`; the `(64, 64)` map is flattened into the MLP's input. The env also
# follows gymnasium-robotics' GoalEnv convention (`compute_reward`), so SAC or TD3 with
# `HerReplayBuffer` work on it too.

# %%
env_kwargs = {"max_episode_steps": MAX_STEPS}
train_env = gym.make("fpg/Maze2D-v0", **env_kwargs)
ppo = PPO("MultiInputPolicy", train_env, n_steps=256, batch_size=64, n_epochs=2, seed=0, verbose=0, device="cpu")
ppo.learn(total_timesteps=PPO_STEPS)
ppo.save(OUT / "ppo_maze2d")
train_env.close()

# %% [markdown]
# ## Four agents, one loop
#
# `RandomAgent.from_env` and `Maze2DExpertAgent` need nothing but the env; the FPG agent wraps
# the shipped planner (its chunk length sets the env's `horizon`). All four are evaluated on
# the same held-out maps: episode seed `s` runs on map `s`.

# %%
policy = load_policy("builtin:maze2d")
probe = gym.make("fpg/Maze2D-v0")
agents = {
    "random": RandomAgent.from_env(probe, seed=0),
    "ppo": ppo,
    "expert (A*)": Maze2DExpertAgent(),
    "fpg-ops+tg": FPGPolicyWrapper(policy, [TSDFGuidance(margin=0.05, subsamples=3)],
                                   FPGConfig(method="fpg-ops", gamma=0.05, guidance_point="a_prev", seed=0)),
}
probe.close()
seeds = list(range(EVAL_SEED_START, EVAL_SEED_START + N_MAPS))
results = {
    name: evaluate(agent, "fpg/Maze2D-v0", seeds=seeds, num_envs=N_MAPS,
                   env_kwargs={**env_kwargs, "horizon": policy.horizon},
                   reset_options=lambda seed: {"map_seed": seed}, progress=False, agent_name=name)
    for name, agent in agents.items()
}

# %% [markdown]
# ## One table

# %%
metrics = ["success", "collision", "path_length", "episode_return"]
lines = [f"{'agent':<14}" + "".join(f"{m:>24}" for m in metrics)]
for name, res in results.items():
    cells = [f"{res.metrics[m]['mean']:>8.3f} [{res.metrics[m]['ci'][0]:6.2f}, {res.metrics[m]['ci'][1]:6.2f}]"
             for m in metrics]
    lines.append(f"{name:<14}" + "".join(f"{c:>24}" for c in cells))
text = f"{N_MAPS} held-out maps, at most {MAX_STEPS} steps; mean [95 % interval]\n" + "\n".join(lines)
print(text)
(OUT / "sb3_table.txt").write_text(text + "\n")
for name, res in results.items():
    res.save(OUT / f"sb3_{name.split()[0]}.json")
print("outputs in", OUT)
