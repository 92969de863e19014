# %% [markdown]
# # A LeRobot image policy on fpg/PushT-v0, with and without FPG
#
# A LeRobot `DiffusionPolicy` trained on PushT images reads `observation.image` (float, channels
# first, in [0, 1]) and `observation.state` (the pusher's position). `fpg/PushT-v0` with
# `obs_type="pixels_agent_pos"` gives what gym-pusht gives: `pixels` (uint8, 96 x 96 x 3) and
# `agent_pos`. LeRobot's `lerobot-eval` converts one into the other (`preprocess_observation`);
# here `fpg_gym.tasks.pusht.obs_mapping.pusht_obs_mapping` derives the same conversion from the
# checkpoint's inputs and hands it to `FPGPolicyWrapper` as its `obs_adapter`. The policy's own
# normalisation and centre crop stay inside the loaded adapter, as in LeRobot.
#
# This tutorial uses the tiny fixture `tests/data/lerobot06_pusht_image` (a random-weight policy of
# PushT's shapes saved by LeRobot 0.6.1's own code, so its actions mean nothing) and a few short
# episodes. **A real checkpoint goes in its place**: set `FPG_LEROBOT_PUSHT_CHECKPOINT` to a folder
# that LeRobot >= 0.4 saved (`outputs/train/.../checkpoints/last/pretrained_model`), and raise
# `EPISODES` and `MAX_STEPS` (the protocol is 50 episodes of at most 300 steps). The command line does
# the same in one call: `fpg-gym eval pusht --policy FOLDER` (see
# [LeRobot checkpoints](../checkpoints_lerobot.md#evaluating-on-fpgpusht-v0)).

# %%
import json
import lzma
import os
import shutil
import tempfile
from pathlib import Path

import gymnasium as gym
import numpy as np

import fpg_gym
from fpg_gym.policies import load_policy
from fpg_gym.tasks.pusht.obs_mapping import pusht_obs_mapping
from fpg_gym.wrappers import FPGConfig, FPGPolicyWrapper

EPISODES = 2  # the protocol: 50
MAX_STEPS = 10  # the protocol: 300
OUT = Path(os.environ.get("FPG_TUTORIAL_OUT") or tempfile.mkdtemp(prefix="fpg-tutorial-"))
OUT.mkdir(parents=True, exist_ok=True)


def tiny_fixture() -> Path:
    """The committed fixture, its weights decompressed into a scratch folder (a real folder needs none of this)."""
    here = Path(__file__).resolve().parent if "__file__" in globals() else Path.cwd()
    for base in (here, *here.parents):
        src = base / "tests" / "data" / "lerobot06_pusht_image"
        if src.is_dir():
            dst = Path(tempfile.mkdtemp(prefix="fpg-lerobot-")) / src.name
            shutil.copytree(src, dst)
            packed = dst / "model.safetensors.xz"
            (dst / "model.safetensors").write_bytes(lzma.decompress(packed.read_bytes()))
            packed.unlink()
            return dst
    raise FileNotFoundError("tests/data/lerobot06_pusht_image not found: run from a checkout of fpg-gym, or set "
                            "FPG_LEROBOT_PUSHT_CHECKPOINT to your own LeRobot policy folder")


CHECKPOINT = Path(os.environ.get("FPG_LEROBOT_PUSHT_CHECKPOINT") or tiny_fixture())

# %% [markdown]
# ## Load the folder and derive the observation mapping
#
# `load_policy` reads the folder (JSON and safetensors only; `lerobot` is not needed). The adapter
# names what it needs, one env step each: `obs_keys` and `obs_shapes`. `pusht_obs_mapping` picks the
# env's `obs_type` that provides it and says where each input comes from; it fails in one line,
# naming the key and the shapes, for a policy PushT cannot feed (two cameras, a 3-d state, ...).

# %%
policy = load_policy(CHECKPOINT)
print(f"{type(policy).__name__}: obs_shapes={policy.obs_shapes}, n_obs_steps={policy.n_obs_steps}, "
      f"sampler_defaults()={policy.sampler_defaults()}")
mapping = pusht_obs_mapping(policy.obs_keys, policy.obs_shapes)
print("obs_type:", mapping.obs_type, "| env kwargs:", mapping.env_kwargs)
for key, source in mapping.describe()["obs_mapping"].items():
    print(f"  {key} <- {source}")

# %% [markdown]
# ## One observation through the mapping
#
# The env gives gym-pusht's observation; the mapping turns it into the policy's, the image as
# float32 channels first in [0, 1], the position unchanged.

# %%
env = gym.make("fpg/PushT-v0", **mapping.env_kwargs, max_episode_steps=MAX_STEPS)
obs, _ = env.reset(seed=100_000)
fed = mapping(obs)
print({k: (v.dtype.name, v.shape) for k, v in obs.items()}, "->", {k: (v.dtype.name, v.shape) for k, v in fed.items()})
print(f"image range [{fed['observation.image'].min():.2f}, {fed['observation.image'].max():.2f}]")

# %% [markdown]
# ## Two agents: LeRobot's sampler, and FPG
#
# Both use the checkpoint's own scheduler and number of steps (`sampler_defaults()`). `none` draws
# one unguided chunk, what LeRobot's `select_action` does; `fpg` removes the Fisher-normal part of
# the injected noise at every reverse step and blends K = 4 candidates by TFDS (the PushT table's
# FPG row, no task loss). Driving the env by hand looks like this:

# %%
defaults = policy.sampler_defaults()
agents = {
    "none": FPGPolicyWrapper(policy, None, FPGConfig(method="none", blending="first", num_candidates=1, seed=0,
                                                     **defaults), obs_adapter=mapping),
    "fpg": FPGPolicyWrapper(policy, None, FPGConfig(method="fpg", blending="weighted", num_candidates=4, seed=0,
                                                    **defaults), obs_adapter=mapping),
}
agent = agents["fpg"]
agent.reset()
for step in range(3):
    action = agent.act(obs)
    obs, reward, terminated, truncated, info = env.step(action)
    print(f"step {step}: action {np.round(action, 1)}, reward {reward:.3f} ({type(reward).__name__})")
env.close()

# %% [markdown]
# ## Evaluate both on the same seeds
#
# `fpg_gym.evaluate` runs each agent on the same episode seeds (Diffusion Policy's test seeds from
# 100000) and reports PushT's metrics: the score is the episode's best reward,
# `min(coverage / 0.95, 1)`.

# %%
results = {}
for name, agent in agents.items():
    result = fpg_gym.evaluate(agent, "fpg/PushT-v0", seeds=range(100_000, 100_000 + EPISODES), num_envs=EPISODES,
                              env_kwargs={**mapping.env_kwargs, "max_episode_steps": MAX_STEPS},
                              progress=False, agent_name=name)
    results[name] = {"mean_score": result.metrics["score"]["mean"], "success_rate": result.metrics["success"]["mean"],
                     "scores": [e.metrics["score"] for e in result.episodes]}
lines = [f"LeRobot image policy on fpg/PushT-v0 ({EPISODES} episodes of at most {MAX_STEPS} steps, "
         f"obs_type {mapping.obs_type})", f"{'method':<8} {'score':>6} {'success':>8}"]
lines += [f"{name:<8} {r['mean_score']:>6.3f} {r['success_rate']:>8.3f}" for name, r in results.items()]
table = "\n".join(lines)
print(table)
(OUT / "lerobot_pusht_pixels.txt").write_text(table + "\n")
(OUT / "lerobot_pusht_pixels.json").write_text(json.dumps({"checkpoint": str(CHECKPOINT), **mapping.describe(),
                                                           "methods": results}, indent=2) + "\n")
print("outputs in", OUT)
