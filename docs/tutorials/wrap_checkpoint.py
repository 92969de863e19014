# %% [markdown]
# # Wrapping a LeRobot or Diffusion Policy checkpoint
#
# `fpg_gym.policies.load_policy` turns a checkpoint into a `DiffusionPolicyAdapter`, the one
# interface the guided sampler and the agent need. It reads
#
# * a **LeRobot** `DiffusionPolicy` folder (`config.json`, `model.safetensors` and the
#   pre/post-processor files that LeRobot 0.4 writes; see [LeRobot checkpoints](../checkpoints_lerobot.md)),
# * an original **Diffusion Policy** workspace checkpoint `.ckpt` (low-dim U-Net policies;
#   see [Diffusion Policy checkpoints](../checkpoints_dp.md)),
# * a native fpg-gym folder, or `builtin:NAME`.
#
# Nothing in a checkpoint is executed: JSON and safetensors are read as data, and `.ckpt`
# pickles go through a restricted unpickler. Neither `lerobot` nor `diffusion_policy` is needed.
#
# This tutorial uses the tiny fixtures in the repository's `tests/data/` (randomly initialised
# networks saved by LeRobot's and Diffusion Policy's own code, so their actions mean nothing).
# **Pass your own checkpoint** by setting `FPG_LEROBOT_CHECKPOINT` to a folder such as
# `outputs/train/.../checkpoints/last/pretrained_model` and `FPG_DP_CHECKPOINT` to a `.ckpt`
# file, or by editing the two paths below.

# %%
import json
import os
import tempfile
from pathlib import Path

import numpy as np
import torch

from fpg_gym.policies import load_policy
from fpg_gym.wrappers import FPGConfig, FPGPolicyWrapper, GoalReachingLoss, GuidedSampler


def repo_file(relative: str) -> Path:
    """``relative`` under the repository root, searched upwards from this script (or the cwd)."""
    here = Path(__file__).resolve().parent if "__file__" in globals() else Path.cwd()
    for base in (here, *here.parents):
        if (base / relative).exists():
            return base / relative
    raise FileNotFoundError(f"{relative} not found above {here}: run from a checkout of fpg-gym, "
                            f"or point FPG_LEROBOT_CHECKPOINT / FPG_DP_CHECKPOINT at your own checkpoints")


LEROBOT_CHECKPOINT = os.environ.get("FPG_LEROBOT_CHECKPOINT") or repo_file("tests/data/lerobot_state")
DP_CHECKPOINT = os.environ.get("FPG_DP_CHECKPOINT") or repo_file("tests/data/dp_lowdim_tiny.ckpt")
OUT = Path(os.environ.get("FPG_TUTORIAL_OUT") or tempfile.mkdtemp(prefix="fpg-tutorial-"))
OUT.mkdir(parents=True, exist_ok=True)
summary: dict[str, dict] = {}

# %% [markdown]
# ## Load both
#
# The adapter says what the policy expects (`obs_keys`, one step's `obs_shapes`, how many
# past steps it conditions on) and what it produces (`horizon` x `action_dim` chunks, of which
# `n_action_steps` from `action_start` are executed). `sampler_defaults()` gives the
# checkpoint's own sampler settings (scheduler and number of inference steps), so an
# unguided `GuidedSampler` reproduces the source library's sampler.

# %%
policies = {"lerobot": load_policy(LEROBOT_CHECKPOINT), "diffusion_policy": load_policy(DP_CHECKPOINT)}
for name, policy in policies.items():
    print(f"{name}: {type(policy).__name__}")
    print(f"  obs_keys={policy.obs_keys} obs_shapes={policy.obs_shapes} n_obs_steps={policy.n_obs_steps}")
    print(f"  horizon={policy.horizon} action_dim={policy.action_dim} n_action_steps={policy.n_action_steps} "
          f"action_start={policy.action_start}")
    print(f"  sampler_defaults()={policy.sampler_defaults()}")
    summary[name] = {"checkpoint": str(LEROBOT_CHECKPOINT if name == "lerobot" else DP_CHECKPOINT),
                     "horizon": policy.horizon, "action_dim": policy.action_dim,
                     "sampler_defaults": policy.sampler_defaults()}

# %% [markdown]
# ## Sample a chunk, unguided and guided
#
# `encode` takes the observation history in env units, each value `(B, n_obs_steps, ...)`,
# and returns the conditioning tensor that FDS differentiates. `GuidedSampler.sample` draws
# K candidates per observation and returns them normalised, with a TFDS score each;
# `unnormalize_action` brings them back to env units.
#
# Both fixtures are PushT policies: actions are target positions of the pusher in pixels
# (0..512). As a guidance loss we pull the last waypoint of each chunk towards a point with
# `GoalReachingLoss`; it works in env units, so its weight absorbs the pixel scale.

# %%
GOAL = (400.0, 100.0)
rng = np.random.default_rng(0)


def fake_history(policy, batch: int) -> dict[str, torch.Tensor]:
    """A made-up observation history with the shapes the policy expects (for the fixtures only)."""
    return {k: torch.as_tensor(rng.uniform(0, 512, (batch, policy.n_obs_steps, *shape)), dtype=torch.float32)
            for k, shape in policy.obs_shapes.items()}


def distance_to_goal(policy, actions: torch.Tensor) -> float:
    chunk = policy.unnormalize_action(actions).detach().numpy()  # (B, K, H, A)
    return float(np.linalg.norm(chunk[..., -1, :2] - np.asarray(GOAL), axis=-1).mean())


for name, policy in policies.items():
    defaults = policy.sampler_defaults()
    cond = policy.encode(fake_history(policy, batch=2))
    noise = torch.randn(2, 4, policy.horizon, policy.action_dim, generator=torch.Generator().manual_seed(0))
    plain = GuidedSampler(policy, FPGConfig(method="none", seed=0, **defaults))
    guided = GuidedSampler(policy, FPGConfig(method="fpg-ops", gamma=0.05, seed=0, **defaults),
                           guidance=GoalReachingLoss(goal=GOAL, weight=1e-4))
    out_plain = plain.sample(cond, initial_noise=noise)
    out_guided = guided.sample(cond, initial_noise=noise)
    print(f"{name}: candidates {tuple(out_plain.actions.shape)} (B, K, horizon, action_dim); "
          f"TFDS {tuple(out_plain.tfds.shape)}, first row [{', '.join(f'{v:.2e}' for v in out_plain.tfds[0])}]")
    summary[name]["goal_distance_px"] = {"none": distance_to_goal(policy, out_plain.actions),
                                         "fpg-ops": distance_to_goal(policy, out_guided.actions)}
    dist = summary[name]["goal_distance_px"]
    print(f"  mean distance of the last waypoint to {GOAL}: unguided {dist['none']:.1f} px, "
          f"FPG-OPS goal guidance {dist['fpg-ops']:.1f} px")

# %% [markdown]
# ## The same checkpoint as an agent
#
# `FPGPolicyWrapper` keeps the observation history, replans every `n_action_steps` env steps,
# blends the K candidates by TFDS and typicality, and returns one env action per call. It takes
# observations keyed like `policy.obs_keys`; an env whose observation looks different gets an
# `obs_adapter=` (a function from the env's observation to that dict). Here we feed it
# made-up PushT-like observations.

# %%
policy = policies["lerobot"]
agent = FPGPolicyWrapper(policy, guidance=GoalReachingLoss(goal=GOAL, weight=1e-4),
                         config=FPGConfig(method="fpg-ops", seed=0, **policy.sampler_defaults()))
agent.reset()
for step in range(policy.n_action_steps + 1):
    obs = {k: rng.uniform(0, 512, shape).astype(np.float32) for k, shape in policy.obs_shapes.items()}
    action = agent.act(obs)
    if agent.last_decisions and step % policy.n_action_steps == 0:
        d = agent.last_decisions[0]
        tfds = ", ".join(f"{v:.2e}" for v in d.tfds)
        print(f"step {step}: replanned; TFDS per candidate [{tfds}], blend weights {np.round(d.weights, 3)}")
print("last action", action, "decisions made", agent.decisions_made)
(OUT / "wrap_checkpoint.json").write_text(json.dumps(summary, indent=2) + "\n")
print("outputs in", OUT)
