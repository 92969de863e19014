# %% [markdown]
# # TFDS as an uncertainty signal
#
# At every decision the sampler scores each of its K candidates with the **Tail Fisher
# Divergence Score** (TFDS): the weighted sum, over the last `tail_steps` reverse steps, of how
# sensitive the noise prediction is to the conditioning, `(1 - abar_t)/abar_t * ||d eps/d C||_F^2`
# (see [the sampler](../sampler.md)). The blending step trusts low-TFDS candidates more. The
# paper also reads TFDS as an out-of-distribution signal: observations unlike the training
# data should make the policy more sensitive to its conditioning.
#
# This tutorial drives one Maze2D episode three times from the same start: with clean
# observations, with Gaussian noise on the observed position, and with a corrupted map (random
# cells flipped), and plots the TFDS of every decision along the episode, as in the paper's
# uncertainty figure. Only the agent's *observations* are perturbed; the env itself is the same.
# Whether the perturbed curves sit above the clean one is what the run measures, not something
# to assume: the printed means and the figure say what happens on this map with the small
# CPU-trained planner shipped here, which need not reproduce the paper's separation. Change
# `MAP_SEED`, the perturbation strengths or the checkpoint and compare.

# %%
import os
import tempfile
from pathlib import Path

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

import fpg_gym  # noqa: F401  (registers the fpg/* envs)
from fpg_gym.policies import load_policy
from fpg_gym.tasks.maze2d.settings import EVAL_SEED_START
from fpg_gym.wrappers import FPGConfig, FPGPolicyWrapper, TSDFGuidance

OUT = Path(os.environ.get("FPG_TUTORIAL_OUT") or tempfile.mkdtemp(prefix="fpg-tutorial-"))
OUT.mkdir(parents=True, exist_ok=True)
MAP_SEED = EVAL_SEED_START + 1  # a held-out map
MAX_STEPS = 40
REPLAN_EVERY = 4  # replan more often than the planner's 8 steps, for more TFDS samples
POSITION_NOISE = 0.1  # std of the Gaussian noise on the observed position (world units)
MAP_FLIP = 0.15  # fraction of map cells flipped in the corrupted map

# %% [markdown]
# ## Perturbations
#
# Each condition is a function from the env's observation to what the agent sees.

# %%
rng = np.random.default_rng(0)


def clean(obs: dict) -> dict:
    return obs


def noisy_position(obs: dict) -> dict:
    pos = obs["observation"] + rng.normal(0.0, POSITION_NOISE, 2)
    return {**obs, "observation": np.clip(pos, -1, 1).astype(np.float32)}


corruption = None


def corrupted_map(obs: dict) -> dict:
    global corruption
    if corruption is None:  # one fixed corruption for the whole episode
        corruption = rng.random(obs["map"].shape) < MAP_FLIP
    return {**obs, "map": np.where(corruption, 1 - obs["map"], obs["map"]).astype(obs["map"].dtype)}


conditions = {"clean": clean, "noisy position": noisy_position, "corrupted map": corrupted_map}

# %% [markdown]
# ## Drive the three episodes side by side
#
# One agent plans the three envs in one batch through its Stable-Baselines3 `predict`
# (batched observations, one history per env). After every replanning, `agent.last_decisions`
# holds one `Decision` per env that replanned, with `tfds` for each of the K candidates.
# `predict` gets no `info`, so `TSDFGuidance` computes the TSDF from the observed map, the
# corrupted one included: the agent is guided by what it believes.

# %%
policy = load_policy("builtin:maze2d")
agent = FPGPolicyWrapper(
    policy, guidance=[TSDFGuidance(margin=0.05, subsamples=3)],
    config=FPGConfig(method="fpg-ops", gamma=0.05, guidance_point="a_prev", seed=0),
    n_action_steps=REPLAN_EVERY,
)
names = list(conditions)
envs = [gym.make("fpg/Maze2D-v0", horizon=policy.horizon, max_episode_steps=MAX_STEPS) for _ in names]
raw = [env.reset(seed=MAP_SEED, options={"map_seed": MAP_SEED})[0] for env in envs]
occupancy = envs[0].unwrapped.occupancy.copy()
active = [True] * len(names)
tfds = {name: [] for name in names}  # (step, K tfds values) per decision
paths = {name: [r["observation"].copy()] for name, r in zip(names, raw, strict=True)}
agent.reset(len(names))
step = 0
while any(active):
    seen = [conditions[name](obs) for name, obs in zip(names, raw, strict=True)]
    batch = {k: np.stack([s[k] for s in seen]) for k in seen[0]}
    actions, _ = agent.predict(batch)
    for d in agent.last_decisions if step % REPLAN_EVERY == 0 else []:
        if active[d.env_index]:
            tfds[names[d.env_index]].append((step, d.tfds.copy()))
    for i, env in enumerate(envs):
        if not active[i]:
            continue
        raw[i], _, terminated, truncated, info = env.step(actions[i])
        paths[names[i]].append(raw[i]["observation"].copy())
        active[i] = not (terminated or truncated)
    step += 1
for env in envs:
    env.close()

lines = [f"map {MAP_SEED}: mean TFDS per decision (mean over K candidates)"]
for name in names:
    values = np.array([v.mean() for _, v in tfds[name]])
    lines.append(f"  {name:<15} decisions={len(values):>3}  mean={values.mean():.4g}  median={np.median(values):.4g}"
                 f"  max={values.max():.4g}")
text = "\n".join(lines)
print(text)
(OUT / "tfds_uncertainty.txt").write_text(text + "\n")

# %% [markdown]
# ## The figure
#
# Left: the map and the three executed paths (start: white dot, goal: star). Right: TFDS
# along the episode, the line is the mean over the K candidates and the band their range.

# %%
fig, (ax_map, ax_tfds) = plt.subplots(1, 2, figsize=(9, 3.8), gridspec_kw={"width_ratios": [1, 1.6]})
colors = {"clean": "tab:blue", "noisy position": "tab:orange", "corrupted map": "tab:red"}
ax_map.imshow(occupancy, origin="lower", extent=(-1, 1, -1, 1), cmap="Greys", vmin=0, vmax=1.5)
for name in names:
    p = np.asarray(paths[name])
    ax_map.plot(p[:, 0], p[:, 1], color=colors[name], lw=1.8, label=name)
start, goal = paths["clean"][0], raw[0]["desired_goal"]
ax_map.plot(*start, "o", color="white", mec="black", ms=6)
ax_map.plot(*goal, "*", color="gold", mec="black", ms=11)
ax_map.set_xticks([])
ax_map.set_yticks([])
ax_map.set_title(f"map {MAP_SEED}", fontsize=9)
for name in names:
    steps = np.array([s for s, _ in tfds[name]])
    values = np.stack([v for _, v in tfds[name]])
    ax_tfds.plot(steps, values.mean(1), "o-", color=colors[name], ms=3, label=name)
    ax_tfds.fill_between(steps, values.min(1), values.max(1), color=colors[name], alpha=0.2)
ax_tfds.set_yscale("log")
ax_tfds.set_xlabel("env step")
ax_tfds.set_ylabel("TFDS")
ax_tfds.set_title("TFDS along the episode (line: mean over K, band: range)", fontsize=9)
ax_tfds.legend(fontsize=8)
fig.tight_layout()
fig.savefig(OUT / "tfds_uncertainty.png", dpi=110)
plt.close(fig)
print("outputs in", OUT)
