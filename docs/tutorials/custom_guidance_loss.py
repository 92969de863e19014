# %% [markdown]
# # Writing a guidance loss
#
# A guidance loss is any `GuidanceLoss` subclass whose `per_candidate(actions, context)` maps
# candidate action chunks in **env units** `(N, H, A)` to one value per candidate `(N,)`. The
# sampler differentiates the sum with respect to the noisy actions at every reverse step and,
# with `method="fpg-ops"` (or `"fpg"`), projects that gradient so that it does not change the
# policy's Fisher sensitivity. See [guidance losses](../guidance.md) for the shipped ones.
#
# Here we write a **keep-out disc**: a circular region the plan must avoid, which the planner
# never saw in training (a person standing in the corridor, say). We put one on the middle of
# the planner's own unguided plan on a few held-out Maze2D maps and compare how close the plans
# get to it without and with the loss.

# %%
import os
import tempfile
from pathlib import Path

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np
import torch
import torch.nn.functional as F

import fpg_gym  # noqa: F401  (registers the fpg/* envs)
from fpg_gym.core.geometry import bilinear_lookup
from fpg_gym.policies import load_policy
from fpg_gym.tasks.maze2d.protocol import dense_polyline
from fpg_gym.tasks.maze2d.settings import EVAL_SEED_START
from fpg_gym.wrappers import FPGConfig, FPGPolicyWrapper, GuidanceContext, GuidanceLoss, TSDFGuidance

OUT = Path(os.environ.get("FPG_TUTORIAL_OUT") or tempfile.mkdtemp(prefix="fpg-tutorial-"))
OUT.mkdir(parents=True, exist_ok=True)
N_MAPS = 4
WEIGHT = 20.0  # how hard the disc pushes, relative to a step of gamma per unit gradient
RADIUS = 0.12  # disc radius in world units (the workspace is [-1, 1]^2, one cell is 2/64)

# %% [markdown]
# ## The loss
#
# The disc's centre differs per env, so the loss reads it from the context:
# `context.get(key)` looks a per-env value up in the caller's `extras`, then in the latest
# observation, then in the `info` dicts the agent was given (`agent.act(obs, info)`). The agent
# draws K candidates per env in one batch, so `context.batch_index[n]` says which env row `n`
# belongs to. We use the same smoothed hinge as the shipped TSDF barrier, `tau * softplus(d / tau)`
# of the penetration depth `d`, whose gradient is at most 1 per waypoint, so the sampler's
# `gamma` keeps the meaning of a step length. (The library ships the same barrier for a fixed disc as
# `fpg_gym.wrappers.KeepOutLoss`, used by PushT's keep-out study; writing it here shows the pattern for a
# region that differs per env.)

# %%
class KeepOutDisc(GuidanceLoss):
    """Penalise waypoints closer than ``radius + margin`` to a disc centre read from ``center_key``."""

    def __init__(self, radius: float, margin: float = 0.03, temperature: float = 0.02,
                 center_key: str = "keepout_center", weight: float = 1.0):
        self.radius, self.margin, self.temperature = radius, margin, temperature
        self.center_key, self.weight = center_key, weight

    def per_candidate(self, actions: torch.Tensor, context: GuidanceContext) -> torch.Tensor:
        centers = torch.as_tensor(np.asarray(context.get(self.center_key)), dtype=actions.dtype)  # (B, 2)
        centers = centers[context.batch_index]  # (N, 2): one row per candidate
        dist = (actions[..., :2] - centers[:, None, :]).norm(dim=-1)  # (N, H)
        depth = self.radius + self.margin - dist
        return (self.temperature * F.softplus(depth / self.temperature)).sum(-1)


# %% [markdown]
# ## Three agents
#
# The unguided planner, FPG-OPS with the keep-out loss alone, and FPG-OPS with the keep-out
# loss plus the shipped TSDF wall barrier (losses compose with `+` or as a list). The loss'
# `weight` scales its gradient: with weight 1 a waypoint moves at most `gamma` per reverse step,
# which the denoiser, trained on plans that never avoid such discs, largely undoes.

# %%
policy = load_policy("builtin:maze2d")
config = FPGConfig(method="fpg-ops", gamma=0.05, guidance_point="a_prev", seed=0)
agents = {
    "none": FPGPolicyWrapper(policy, None, FPGConfig(method="none", seed=0)),
    "fpg-ops+disc": FPGPolicyWrapper(policy, [KeepOutDisc(RADIUS, weight=WEIGHT)], config),
    "fpg-ops+disc+tsdf": FPGPolicyWrapper(
        policy, [KeepOutDisc(RADIUS, weight=WEIGHT), TSDFGuidance(margin=0.05, subsamples=3)], config),
}

# %% [markdown]
# ## Plan on held-out maps
#
# The Maze2D planner inpaints the start and the goal, so its first decision on a map is a full
# start-to-goal plan (`Decision.chunk`, `horizon` waypoints). We take the disc centre from the
# middle of the unguided plan, hand it to the agents in `info`, and measure each plan's
# smallest distance to the centre along the polyline (sampled every quarter cell) and its
# smallest wall clearance (the TSDF; `<= 0` is a collision).

# %%
env = gym.make("fpg/Maze2D-v0", horizon=policy.horizon)
rows = []
plans: dict[int, dict[str, np.ndarray]] = {}
for seed in range(EVAL_SEED_START, EVAL_SEED_START + N_MAPS):
    obs, info = env.reset(seed=seed, options={"map_seed": seed})
    tsdf = env.unwrapped.tsdf
    plans[seed] = {}
    for name, agent in agents.items():
        agent.reset()
        if name == "none":
            agent.act(obs, info)
            base = agent.last_decisions[0].chunk
            info = {**info, "keepout_center": base[len(base) // 2].copy()}
        else:
            agent.act(obs, info)
        plan = agent.last_decisions[0].chunk
        plans[seed][name] = plan
        dense = dense_polyline(plan, 0.25 * 2.0 / tsdf.shape[0])
        rows.append({
            "map": seed, "agent": name,
            "min_dist_to_center": float(np.linalg.norm(dense - info["keepout_center"], axis=1).min()),
            "min_wall_clearance": float(bilinear_lookup(tsdf, dense).min()),
        })
    plans[seed]["center"] = info["keepout_center"]
env.close()

lines = [f"{'agent':<20}{'inside disc':>12}{'min dist to centre':>20}{'wall collision':>16}"]
for name in agents:
    mine = [r for r in rows if r["agent"] == name]
    inside = np.mean([r["min_dist_to_center"] < RADIUS for r in mine])
    dist = np.mean([r["min_dist_to_center"] for r in mine])
    wall = np.mean([r["min_wall_clearance"] <= 0 for r in mine])
    lines.append(f"{name:<20}{inside:>12.2f}{dist:>20.3f}{wall:>16.2f}")
text = f"{N_MAPS} held-out maps, disc radius {RADIUS}\n" + "\n".join(lines)
print(text)
(OUT / "custom_guidance_table.txt").write_text(text + "\n")

# %% [markdown]
# ## The plans
#
# Grey: walls; red circle: the keep-out disc; one line per agent. A large `WEIGHT` moves plans
# off the disc but also away from what the planner learned (jagged plans, more wall contacts);
# try smaller weights, or `method="tg"` to see the unprojected gradient, and compare the table.

# %%
shown = list(plans)[:3]
fig, axes = plt.subplots(1, len(shown), figsize=(3.2 * len(shown), 3.2), squeeze=False)
colors = {"none": "tab:gray", "fpg-ops+disc": "tab:orange", "fpg-ops+disc+tsdf": "tab:green"}
for ax, seed in zip(axes[0], shown, strict=True):
    grid_env = gym.make("fpg/Maze2D-v0")
    grid_env.reset(seed=seed, options={"map_seed": seed})
    ax.imshow(grid_env.unwrapped.occupancy, origin="lower", extent=(-1, 1, -1, 1), cmap="Greys", vmin=0, vmax=1.5)
    grid_env.close()
    ax.add_patch(plt.Circle(plans[seed]["center"], RADIUS, color="tab:red", alpha=0.35))
    for name in agents:
        p = plans[seed][name]
        ax.plot(p[:, 0], p[:, 1], color=colors[name], lw=2, label=name)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(f"map {seed}", fontsize=9)
axes[0][0].legend(fontsize=7, loc="lower left")
fig.tight_layout()
fig.savefig(OUT / "custom_guidance_plans.png", dpi=100)
plt.close(fig)
print("outputs in", OUT)
