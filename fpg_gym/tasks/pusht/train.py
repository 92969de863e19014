"""Training the low-dim (keypoint) PushT diffusion policy on a PushT replay buffer.

The recipe is Diffusion Policy's ``low_dim`` PushT U-Net policy, sized for a CPU: observations are the 20-d
``keypoints`` observation of ``fpg/PushT-v0`` (9 block keypoints then the agent position, the replay buffer's
``concat(keypoint.reshape(-1), state[:, :2])``), ``n_obs_steps = 2`` of them flattened as the global FiLM condition,
``horizon = 16`` actions predicted, ``n_action_steps = 8`` executed from index ``n_obs_steps - 1`` (Diffusion Policy's
convention, the adapter's default ``action_start``); windows with ``pad_before = n_obs_steps - 1`` and
``pad_after = n_action_steps - 1`` edge padding; observations and actions min-max normalised to ``[-1, 1]`` over the
data ('limits'); epsilon-prediction DDPM with 100 train steps and the ``squaredcos_cap_v2`` schedule.

:func:`train_pusht` reads either a store written by ``fpg-gym collect pusht`` or Diffusion Policy's original
``pusht_cchi_v7_replay.zarr``.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import torch

from fpg_gym.policies.native import DEFAULT_SCHEDULER, AffineNormalizer, LowdimDiffusionPolicy, LowdimPolicyConfig
from fpg_gym.policies.training import BatchFn, TrainConfig, resumable_policy, train_policy

if TYPE_CHECKING:
    from fpg_gym.policies.adapter import DiffusionPolicyAdapter
    from fpg_gym.tasks.pusht.data import PushTWindows
    from fpg_gym.wrappers import FPGConfig

__all__ = [
    "PUSHT_OBS_KEY",
    "PushTTrainSettings",
    "default_pusht_policy_config",
    "pusht_batch_fn",
    "quick_eval_pusht",
    "train_pusht",
]

logger = logging.getLogger(__name__)

#: The observation key of the policy: the name of the env's ``obs_type`` whose observation it consumes.
PUSHT_OBS_KEY = "keypoints"

#: U-Net of the shipped policy (``builtin:pusht``): 1.18M parameters (4.7 MB as float32).
PUSHT_UNET: dict = {"down_dims": [32, 64, 128], "diffusion_step_embed_dim": 64, "kernel_size": 5, "n_groups": 8}


def default_pusht_policy_config(unet: dict | None = None) -> LowdimPolicyConfig:
    """The ``builtin:pusht`` policy config: obs 20-d x 2 steps, horizon 16, 8 executed actions, 2-d actions."""
    return LowdimPolicyConfig(horizon=16, action_dim=2, obs_dim=20, n_obs_steps=2, n_action_steps=8,
                              obs_key=PUSHT_OBS_KEY, unet=dict(unet or PUSHT_UNET),
                              scheduler=dict(DEFAULT_SCHEDULER))


@dataclass
class PushTTrainSettings:
    """Policy-side settings of :func:`train_pusht` (the optimiser's are in :class:`TrainConfig`)."""

    unet: dict = field(default_factory=lambda: dict(PUSHT_UNET))
    max_episodes: int | None = None  # use only the first episodes of the buffer


def pusht_batch_fn(windows: PushTWindows, batch_size: int, n_obs_steps: int, obs_key: str = PUSHT_OBS_KEY) -> BatchFn:
    """Batches ``({obs_key: (B, n_obs_steps, 20)}, actions (B, horizon, 2))`` of uniformly drawn windows.

    Args:
        windows: a :class:`fpg_gym.tasks.pusht.data.PushTWindows`.
        batch_size: windows per batch.
        n_obs_steps: the first ``n_obs_steps`` observations of each window condition the policy.
        obs_key: the policy's observation key.
    """
    obs = torch.as_tensor(windows.obs, dtype=torch.float32)
    action = torch.as_tensor(windows.action, dtype=torch.float32)
    index = torch.as_tensor(windows.index)
    n = index.shape[0]

    def batch(generator: torch.Generator):
        rows = index[torch.randint(0, n, (batch_size,), generator=generator)]
        return {obs_key: obs[rows[:, :n_obs_steps]]}, action[rows]

    return batch


def train_pusht(data: str | Path, out: str | Path, cfg: TrainConfig | None = None, resume: bool = False,
                progress: bool = True, settings: PushTTrainSettings | None = None) -> dict:
    """Train the low-dim PushT diffusion policy on a PushT replay buffer; the EMA policy is saved to ``out``.

    Args:
        data: a zarr store from ``fpg-gym collect pusht`` or Diffusion Policy's ``pusht_cchi_v7_replay.zarr``.
        out: run folder (native checkpoint, ``trainer_state.pt``, ``train_summary.json``).
        cfg: optimiser settings (default :class:`TrainConfig`).
        resume: continue from ``out/trainer_state.pt`` if it exists.
        progress: show a tqdm progress bar.
        settings: U-Net size and episode limit.

    Returns:
        ``train_policy``'s summary plus ``episodes``, ``steps_in_data`` and ``windows``.
    """
    from fpg_gym.tasks.pusht.data import PushTReplay, PushTWindows, load_pusht_replay

    cfg = cfg or TrainConfig()
    settings = settings or PushTTrainSettings()
    replay = load_pusht_replay(data)
    if settings.max_episodes is not None and settings.max_episodes < replay.n_episodes:
        end = int(replay.episode_ends[settings.max_episodes - 1])
        replay = PushTReplay(replay.state[:end], replay.keypoint[:end], replay.action[:end],
                             replay.episode_ends[: settings.max_episodes], replay.attrs)
    pcfg = default_pusht_policy_config(settings.unet)
    windows = PushTWindows(replay, horizon=pcfg.horizon, pad_before=pcfg.n_obs_steps - 1,
                           pad_after=pcfg.n_action_steps - 1)
    torch.manual_seed(cfg.seed)
    policy = resumable_policy(out, resume)
    if policy is None:
        policy = LowdimDiffusionPolicy(pcfg)
        obs_norm = AffineNormalizer.from_data(torch.as_tensor(replay.obs))
        act_norm = AffineNormalizer.from_data(torch.as_tensor(replay.action))
        policy.obs_normalizer.load_state_dict(obs_norm.state_dict())
        policy.action_normalizer.load_state_dict(act_norm.state_dict())
    logger.info("PushT training: %d episodes, %d steps, %d windows", replay.n_episodes, replay.n_steps,
                len(windows))
    batch = pusht_batch_fn(windows, cfg.batch_size, pcfg.n_obs_steps, pcfg.obs_key)
    summary = train_policy(policy, batch, out, cfg, resume, progress)
    summary.update(episodes=replay.n_episodes, steps_in_data=replay.n_steps, windows=len(windows))
    return summary


def quick_eval_pusht(policy: DiffusionPolicyAdapter, seeds: Sequence[int], max_steps: int = 300,
                     sampler_config: FPGConfig | None = None, n_action_steps: int | None = None,
                     progress: bool = False) -> dict:
    """Roll a PushT policy out unguided on ``fpg/PushT-v0`` (``obs_type="keypoints"``) from each seed.

    A training-time check through the project's evaluation runner (:func:`fpg_gym.evaluate`,
    one env): one episode per seed, ``score`` = the largest reward of the episode (Diffusion
    Policy's PushT metric), ``success`` = coverage > 0.95 reached. ``fpg-gym eval pusht`` is
    the full protocol.

    Args:
        policy: a PushT policy adapter, e.g. ``load_policy("builtin:pusht")``.
        seeds: ``env.reset`` seeds.
        max_steps: steps per episode (the env's limit is 300).
        sampler_config: a :class:`~fpg_gym.wrappers.sampler.FPGConfig`; default: method ``"none"``, one candidate,
            10 DDPM steps.
        n_action_steps: executed actions per plan (default: the policy's).
        progress: show a tqdm progress bar over seeds.

    Returns:
        ``{"mean_score", "success_rate", "episodes", "results": [{"seed", "score", "success", "steps"}]}``.
    """
    from fpg_gym.evaluation.runner import evaluate
    from fpg_gym.wrappers.agent import FPGPolicyWrapper
    from fpg_gym.wrappers.sampler import FPGConfig

    config = sampler_config or FPGConfig(method="none", num_candidates=1, num_inference_steps=10, seed=0)
    agent = FPGPolicyWrapper(policy, config=config, n_action_steps=n_action_steps)
    result = evaluate(agent, "fpg/PushT-v0", seeds=[int(s) for s in seeds], progress=progress,
                      env_kwargs={"obs_type": "keypoints", "max_episode_steps": max_steps})
    results = [{"seed": e.seed, "score": e.metrics["score"], "success": e.metrics["success"], "steps": e.length}
               for e in result.episodes]
    return {"mean_score": result.mean("score"), "success_rate": result.mean("success"),
            "episodes": len(results), "results": results}
