# %% [markdown]
# # Quickstart: FPG on Maze2D
#
# This tutorial drives `fpg/Maze2D-v0` with the Maze2D diffusion planner shipped inside the
# package (`builtin:maze2d`), once without guidance and once with FPG-OPS-projected TSDF
# guidance, through the project's evaluation runner `fpg_gym.evaluate`. It prints the table,
# saves a bar chart with 95 % intervals and a render of one map.
#
# The settings are tiny so that it runs in seconds on one CPU core: a handful of held-out
# maps and short episodes. The numbers it prints are therefore noisy; raise `N_MAPS` and
# `MAX_STEPS` (or use `fpg-gym eval maze2d`, see [the evaluation runner](../evaluation.md)
# and [the measured table](../maze2d_results.md)) for a real comparison.

# %%
import os
import tempfile
from pathlib import Path

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

import fpg_gym  # noqa: F401  (registers the fpg/* envs)
from fpg_gym import evaluation
from fpg_gym.policies import load_policy
from fpg_gym.tasks.maze2d.settings import EVAL_SEED_START
from fpg_gym.wrappers import FPGConfig, FPGPolicyWrapper, TSDFGuidance

OUT = Path(os.environ.get("FPG_TUTORIAL_OUT") or tempfile.mkdtemp(prefix="fpg-tutorial-"))
OUT.mkdir(parents=True, exist_ok=True)
N_MAPS = 3  # held-out maps (the full table uses 200 open-loop, 50 closed-loop)
MAX_STEPS = 40  # env steps per episode (the env's default limit is 256)

# %% [markdown]
# ## The env and the planner
#
# Observations are goal-conditioned dicts (gymnasium-robotics' GoalEnv convention) plus the
# occupancy map. The planner is a conditional 1-D U-Net that predicts `horizon` waypoints
# from the map, the position and the goal; the agent executes `n_action_steps` of them, then
# replans (receding horizon).

# %%
env = gym.make("fpg/Maze2D-v0")
print(env.observation_space)
policy = load_policy("builtin:maze2d")
print(f"horizon={policy.horizon} n_obs_steps={policy.n_obs_steps} n_action_steps={policy.n_action_steps} "
      f"obs_keys={policy.obs_keys}")

# %% [markdown]
# ## Two agents around the same checkpoint
#
# `FPGPolicyWrapper` turns the diffusion policy into an agent with Stable-Baselines3's
# `predict`. The baseline samples K = 4 candidates with plain DDPM (`method="none"`); the FPG
# agent adds the TSDF barrier loss and projects its gradient with FPG-OPS. Both blend the
# candidates by TFDS and DBSCAN typicality (the paper's defaults). `guidance_point="a_prev"`
# and `subsamples=3` are the project's Maze2D settings (see [the sampler](../sampler.md)).

# %%
baseline = FPGPolicyWrapper(policy, guidance=None, config=FPGConfig(method="none", seed=0))
fpg_agent = FPGPolicyWrapper(
    policy,
    guidance=[TSDFGuidance(margin=0.05, subsamples=3)],
    config=FPGConfig(method="fpg-ops", gamma=0.05, num_candidates=4, tail_steps=4, guidance_point="a_prev", seed=0),
)

# %% [markdown]
# ## Evaluate both on the same held-out maps
#
# Episode `i` resets with seed `seeds[i]`; `reset_options` makes the map of episode `s`
# map number `s`, so both agents see exactly the same maps, starts and goals. Held-out maps
# start at `EVAL_SEED_START` (the training data uses seeds from 0). `num_envs` episodes run
# side by side and the agent plans them in one batch.

# %%
seeds = list(range(EVAL_SEED_START, EVAL_SEED_START + N_MAPS))
env_kwargs = {"horizon": policy.horizon, "max_episode_steps": MAX_STEPS}
results = {}
for name, agent in [("baseline", baseline), ("fpg-ops+tg", fpg_agent)]:
    results[name] = evaluation.evaluate(
        agent, "fpg/Maze2D-v0", seeds=seeds, num_envs=N_MAPS, env_kwargs=env_kwargs,
        reset_options=lambda seed: {"map_seed": seed}, progress=False, agent_name=name,
    )


def table(results: dict) -> str:
    """One row per agent: mean [95 % interval] of each metric."""
    names = ["success", "collision", "collision_steps", "path_length", "length"]
    lines = [f"{'agent':<12}" + "".join(f"{n:>24}" for n in names)]
    for agent, res in results.items():
        cells = []
        for n in names:
            m = res.metrics[n]
            cells.append(f"{m['mean']:>8.3f} [{m['ci'][0]:5.2f}, {m['ci'][1]:5.2f}]")
        lines.append(f"{agent:<12}" + "".join(f"{c:>24}" for c in cells))
    return "\n".join(lines)


text = table(results)
print(f"{N_MAPS} held-out maps, at most {MAX_STEPS} steps each")
print(text)
(OUT / "quickstart_table.txt").write_text(text + "\n")
for name, res in results.items():
    res.save(OUT / f"quickstart_{name}.json")  # per-episode records + aggregates

# %% [markdown]
# ## A bar chart with the intervals
#
# Rates (success, collision) carry Wilson intervals, means carry normal intervals; both are in
# `result.metrics[name]["ci"]`.

# %%
fig, axes = plt.subplots(1, 2, figsize=(7, 3))
for ax, metric in zip(axes, ["success", "collision"], strict=True):
    means = [res.metrics[metric]["mean"] for res in results.values()]
    lo = [m - res.metrics[metric]["ci"][0] for m, res in zip(means, results.values(), strict=True)]
    hi = [res.metrics[metric]["ci"][1] - m for m, res in zip(means, results.values(), strict=True)]
    ax.bar(list(results), means, yerr=[lo, hi], capsize=4, color=["tab:gray", "tab:green"])
    ax.set_ylim(0, 1)
    ax.set_title(f"{metric} rate ({N_MAPS} maps, 95 % CI)")
fig.tight_layout()
fig.savefig(OUT / "quickstart_rates.png", dpi=100)
plt.close(fig)

# %% [markdown]
# ## One episode by hand, rendered
#
# The same agent also runs in a plain Gymnasium loop with `act(obs, info)`. `set_plans` draws
# the candidates of the last decision on the env's render.

# %%
render_env = gym.make("fpg/Maze2D-v0", render_mode="rgb_array", **env_kwargs)
obs, info = render_env.reset(seed=seeds[0], options={"map_seed": seeds[0]})
fpg_agent.reset()
positions = [obs["observation"].copy()]
while True:
    action = fpg_agent.act(obs, info)
    obs, reward, terminated, truncated, info = render_env.step(action)
    positions.append(obs["observation"].copy())
    if terminated or truncated:
        break
render_env.unwrapped.set_plans(list(fpg_agent.last_decisions[0].candidates))
frame = render_env.render()
plt.imsave(OUT / "quickstart_render.png", frame)
travelled = float(np.linalg.norm(np.diff(positions, axis=0), axis=1).sum())
print(f"episode on map {seeds[0]}: {len(positions) - 1} steps, success={bool(info['is_success'])}, "
      f"collision steps={int(info['collisions'])}, path length={travelled:.3f}")
render_env.close()
env.close()
print("outputs in", OUT)
