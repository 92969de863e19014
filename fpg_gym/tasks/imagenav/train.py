"""Training the ImageNav policies (NoMaD-style diffusion, ViNT-style regression) on an ImageNav replay store.

The store is the zarr (v2) layout of ``fpg_gym.tasks.imagenav.data`` (Diffusion Policy's replay-buffer family):
``data/img`` uint8 ``(N, S, S, 3)``, ``data/pose`` float32 ``(N, 3)`` world ``[x, y, yaw]``, ``data/action``,
``meta/episode_ends`` int64 ``(E,)``. Everything is read into memory once (uint8 images); batches are built by
numpy fancy indexing and converted to float per batch inside the model.

Training windows (:class:`ImageNavWindows`), for a frame ``t`` drawn uniformly from all frames:

* context frames ``t-3 .. t`` (``context_size`` past frames + current), clamped at the episode start;
* goal frame ``t + d`` with ``d`` uniform in ``[0, max_goal_dist]``, clamped at the episode end; the temporal
  distance label is the clamped ``d`` (env steps);
* target: poses ``t+1 .. t+horizon`` (clamped at the episode end) in the robot frame at ``t``, as deltas divided
  by ``waypoint_spacing`` and clipped to ``[-1, 1]`` (the policy's normalised action);
* goal mask (True = goal hidden) with probability ``goal_mask_prob`` (NoMaD: 0.5; the regression baseline: 0);
* which frames ``t`` are drawn (``target_windows``): ``"expert"`` (the default) only frames whose next ``horizon``
  executed actions are the expert's own, so no target holds the collection's injected noise bursts (about 37 % of
  the windows of a default collection do); the frames during and right after a burst, off the expert's path,
  stay as observations whose targets are the expert's recovery. ``"all"``: every frame (the v1 checkpoints'
  training), so the targets include the injected noise, which a diffusion policy learns to reproduce.

Loss (NoMaD's form): ``(1 - alpha) * L_action + alpha * L_dist`` with ``alpha = distance_weight``. ``L_action`` is
the epsilon-prediction MSE (diffusion; DDPM with 10 train steps), the clean-chunk MSE for a diffusion policy with
``prediction = "sample"``, or, for the regression baseline, the MSE of the normalised cumulative waypoint
positions (ViNT's). ``L_dist`` is the MSE of the distance head in env steps over
the samples whose goal is *not* masked. NoMaD uses ``alpha = 1e-4`` with its long GPU schedule; the default here
is ``0.01`` so the distance head (which the topological localiser relies on) trains within a CPU budget.

Optimiser and run folder: the generic trainer's (:func:`fpg_gym.policies.training.train_policy`, with
:func:`imagenav_loss` as its loss and :meth:`ImageNavWindows.sample` as its batch function): AdamW, linear warm-up
then cosine decay to 10 % of ``lr``, gradient clipping at 1, EMA of the weights (the EMA model is what is saved). A
run folder holds the EMA policy as a native checkpoint (``config.json`` + ``model.safetensors``),
``trainer_state.pt`` (raw weights, optimiser, generator, step, loss history; loaded with ``weights_only=True``)
and ``train_summary.json``; ``resume=True`` continues from it.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import torch

from fpg_gym.core.replay import read_replay
from fpg_gym.policies.training import TrainConfig, resumable_policy, train_policy
from fpg_gym.tasks.imagenav.policy import (
    ImageNavDiffusionPolicy,
    ImageNavPolicyConfig,
    ImageNavRegressionConfig,
    ImageNavRegressionPolicy,
)

__all__ = [
    "ImageNavBatch",
    "ImageNavReplay",
    "ImageNavTrainConfig",
    "ImageNavWindows",
    "build_imagenav_policy",
    "imagenav_loss",
    "load_imagenav_store",
    "train_imagenav",
]

logger = logging.getLogger(__name__)

KINDS = ("diffusion", "regression")
TARGET_WINDOWS = ("expert", "all")


@dataclass
class ImageNavTrainConfig(TrainConfig):
    """Settings of :func:`train_imagenav`: :class:`~fpg_gym.policies.training.TrainConfig` (optimiser and run;
    ImageNav's defaults: 24000 steps (the shipped diffusion run's schedule), lr 5e-4, weight decay 1e-4, a history
    entry every 50 steps and a checkpoint every 500) plus the ImageNav fields.

    Attributes:
        kind: ``"diffusion"`` (NoMaD-style, :class:`ImageNavDiffusionPolicy`) or ``"regression"`` (ViNT-style).
        encoder: ``"small"`` (CPU) or ``"efficientnet_b0"`` (NoMaD's sizes: token_dim 256, 4 layers).
        policy: further policy-config fields (e.g. ``{"token_dim": 128, "n_layers": 4}``).
        goal_mask_prob: probability of hiding the goal (None: 0.5 for diffusion, 0 for regression).
        max_goal_dist: goals are ``d ~ U{0..max_goal_dist}`` frames ahead.
        distance_weight: alpha of ``(1 - alpha) L_action + alpha L_dist``.
        augment: random per-image brightness/contrast jitter (gain 0.8-1.2, offset +-20 levels).
        target_windows: ``"expert"`` (frames whose next ``horizon`` actions are the expert's, no injected noise
            in a target) or ``"all"`` (every frame, the v1 checkpoints' training); see the module docstring.
        max_episodes: use only the first episodes of the store.
    """

    steps: int = 24000
    lr: float = 5e-4
    weight_decay: float = 1e-4
    log_every: int = 50
    save_every: int = 500
    kind: str = "diffusion"
    encoder: str = "small"
    policy: dict = field(default_factory=dict)
    goal_mask_prob: float | None = None
    max_goal_dist: int = 20
    distance_weight: float = 0.01
    augment: bool = True
    target_windows: str = "expert"
    max_episodes: int | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {self.kind!r}")
        super().__post_init__()
        if not isinstance(self.max_goal_dist, int) or self.max_goal_dist < 0:
            raise ValueError(f"max_goal_dist must be an integer >= 0, got {self.max_goal_dist!r}")
        if not 0.0 <= self.distance_weight <= 1.0:
            raise ValueError(f"distance_weight must be in [0, 1], got {self.distance_weight}")
        if self.target_windows not in TARGET_WINDOWS:
            raise ValueError(f"target_windows must be one of {TARGET_WINDOWS}, got {self.target_windows!r}")
        if self.goal_mask_prob is not None and not 0.0 <= self.goal_mask_prob <= 1.0:
            raise ValueError(f"goal_mask_prob must be None or in [0, 1], got {self.goal_mask_prob}")

    @property
    def mask_prob(self) -> float:
        if self.goal_mask_prob is not None:
            return float(self.goal_mask_prob)
        return 0.5 if self.kind == "diffusion" else 0.0


# ---------------------------------------------------------------------------------------------------------- data
@dataclass
class ImageNavReplay:
    """An ImageNav replay store in memory: ``img`` uint8 ``(N, S, S, 3)``, ``pose`` ``(N, 3)``, ``episode_ends``;
    ``expert_step`` bool ``(N,)``, True where the executed action was the expert's own (None if the store has no
    ``data/expert_action``)."""

    img: np.ndarray
    pose: np.ndarray
    episode_ends: np.ndarray
    attrs: dict = field(default_factory=dict)
    expert_step: np.ndarray | None = None

    @property
    def n_frames(self) -> int:
        return int(self.img.shape[0])

    @property
    def n_episodes(self) -> int:
        return int(self.episode_ends.shape[0])


def load_imagenav_store(path: str | Path, max_episodes: int | None = None) -> ImageNavReplay:
    """Read ``data/img``, ``data/pose`` and ``meta/episode_ends`` of an ImageNav zarr store into memory."""
    replay = read_replay(path, "ImageNav replay store", ("data/img", "data/pose"), keys=("img", "pose"),
                         max_episodes=max_episodes)
    ends, n, attrs = replay.episode_ends, replay.num_steps, replay.attrs
    img, pose = replay.data["img"], replay.data["pose"]
    if n == 0:
        raise ValueError(f"{path} holds no frames")
    if img.dtype != np.uint8 or img.ndim != 4 or img.shape[-1] != 3 or img.shape[1] != img.shape[2]:
        raise ValueError(f"{path}: data/img must be uint8 (N, S, S, 3), got {img.dtype} {img.shape}")
    if pose.ndim != 2 or pose.shape[1] != 3 or pose.shape[0] < n or img.shape[0] < n:
        raise ValueError(f"{path}: data/pose must be (N, 3) with N = episode_ends[-1] = {n}, got {pose.shape}; "
                         f"data/img has {img.shape[0]} frames")
    expert_step = None
    try:
        actions = read_replay(path, "ImageNav replay store", ("data/action", "data/expert_action"),
                              keys=("action", "expert_action"), max_episodes=max_episodes).data
    except ValueError:
        logger.info("%s has no data/action and data/expert_action: every frame counts as an expert step", path)
    else:
        expert_step = np.all(actions["action"][:n] == actions["expert_action"][:n], axis=1)
    return ImageNavReplay(img, pose.astype(np.float64), ends, attrs, expert_step)


@dataclass
class ImageNavBatch:
    """One training batch (torch tensors)."""

    frames: torch.Tensor  # uint8 (B, T, S, S, 3), oldest first, current last
    goal: torch.Tensor  # uint8 (B, S, S, 3)
    deltas: torch.Tensor  # float32 (B, H, 2) normalised, clipped deltas
    distance: torch.Tensor  # float32 (B,) env steps to the goal frame
    goal_mask: torch.Tensor  # bool (B,), True = goal hidden


class ImageNavWindows:
    """Draws training windows from an :class:`ImageNavReplay` (see the module docstring)."""

    def __init__(self, replay: ImageNavReplay, context_size: int = 3, horizon: int = 8, max_goal_dist: int = 20,
                 waypoint_spacing: float = 0.15, goal_mask_prob: float = 0.5, augment: bool = False,
                 target_windows: str = "all"):
        if target_windows not in TARGET_WINDOWS:
            raise ValueError(f"target_windows must be one of {TARGET_WINDOWS}, got {target_windows!r}")
        self.replay = replay
        self.context_size = context_size
        self.horizon = horizon
        self.max_goal_dist = max_goal_dist
        self.waypoint_spacing = waypoint_spacing
        self.goal_mask_prob = goal_mask_prob
        self.augment = augment
        ends = replay.episode_ends
        starts = np.concatenate([[0], ends[:-1]])
        lengths = ends - starts
        self.start_of = np.repeat(starts, lengths)
        self.last_of = np.repeat(ends - 1, lengths)
        self.target_windows = target_windows
        if target_windows == "all":
            self.frames = np.arange(replay.n_frames)
        else:
            if replay.expert_step is None:
                raise ValueError("target_windows='expert' needs the store's data/action and data/expert_action "
                                 "(written by fpg-gym collect imagenav); use target_windows='all' for a store "
                                 "without them")
            self.frames = np.flatnonzero(self.expert_targets())
            if len(self.frames) == 0:
                raise ValueError("no frame has horizon expert actions ahead of it: every window holds injected noise")

    def __len__(self) -> int:
        """The number of frames windows are drawn from."""
        return len(self.frames)

    def expert_targets(self) -> np.ndarray:
        """bool ``(N,)``: True where the actions ``t .. t+horizon-1`` (the ones that lead to the target poses,
        within the episode) are all the expert's own."""
        expert = self.replay.expert_step
        n = self.replay.n_frames
        t = np.arange(n)
        steps = t[:, None] + np.arange(self.horizon)  # (N, H) actions t .. t+H-1
        inside = steps < self.last_of[:, None]  # the last frame's action leads to no target pose
        return np.all(expert[np.minimum(steps, n - 1)] | ~inside, axis=1)

    def targets(self, t: np.ndarray) -> np.ndarray:
        """Normalised clipped deltas ``(B, H, 2)`` of poses ``t+1..t+H`` (clamped) in the robot frame at ``t``."""
        pose = self.replay.pose
        future = np.minimum(t[:, None] + np.arange(1, self.horizon + 1), self.last_of[t][:, None])
        x0, y0, yaw0 = pose[t, 0], pose[t, 1], pose[t, 2]
        dx, dy = pose[future, 0] - x0[:, None], pose[future, 1] - y0[:, None]
        c, s = np.cos(yaw0)[:, None], np.sin(yaw0)[:, None]
        local = np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)  # (B, H, 2) robot frame at t
        previous = np.concatenate([np.zeros_like(local[:, :1]), local[:, :-1]], axis=1)
        return np.clip((local - previous) / self.waypoint_spacing, -1.0, 1.0)

    def sample(self, batch_size: int, generator: torch.Generator) -> ImageNavBatch:
        t = self.frames[torch.randint(0, len(self), (batch_size,), generator=generator).numpy()]
        d = torch.randint(0, self.max_goal_dist + 1, (batch_size,), generator=generator).numpy()
        masked = torch.rand(batch_size, generator=generator).numpy() < self.goal_mask_prob
        return self.batch_at(t, d, masked, generator if self.augment else None)

    def batch_at(self, t: np.ndarray, d: np.ndarray, masked: np.ndarray,
                 generator: torch.Generator | None = None) -> ImageNavBatch:
        """The windows at frames ``t`` with goal offsets ``d`` (clamped) and goal masks ``masked``."""
        t = np.asarray(t, dtype=np.int64)
        offsets = np.arange(-self.context_size, 1)
        context = np.maximum(t[:, None] + offsets, self.start_of[t][:, None])
        goal_index = np.minimum(t + np.asarray(d, dtype=np.int64), self.last_of[t])
        img = self.replay.img
        frames = torch.from_numpy(img[context])
        goal = torch.from_numpy(img[goal_index])
        if generator is not None:
            frames, goal = _jitter(frames, generator), _jitter(goal[:, None], generator)[:, 0]
        return ImageNavBatch(frames=frames, goal=goal,
                             deltas=torch.as_tensor(self.targets(t), dtype=torch.float32),
                             distance=torch.as_tensor(goal_index - t, dtype=torch.float32),
                             goal_mask=torch.as_tensor(np.asarray(masked, dtype=bool)))


def _jitter(images: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """Brightness/contrast jitter per sample (same for all frames of a row): uint8 ``(B, T, S, S, 3)``."""
    batch = images.shape[0]
    gain = 0.8 + 0.4 * torch.rand(batch, 1, 1, 1, 1, generator=generator)
    offset = 40.0 * torch.rand(batch, 1, 1, 1, 1, generator=generator) - 20.0
    return (images.to(torch.float32) * gain + offset).clamp_(0, 255).to(torch.uint8)


# ---------------------------------------------------------------------------------------------------------- model
def build_imagenav_policy(cfg: ImageNavTrainConfig) -> ImageNavDiffusionPolicy | ImageNavRegressionPolicy:
    """A fresh policy of ``cfg.kind`` with ``cfg.encoder`` and ``cfg.policy`` overrides."""
    overrides = {"max_goal_dist": cfg.max_goal_dist, **cfg.policy, "encoder": cfg.encoder}
    if cfg.kind == "diffusion":
        pcfg = (ImageNavPolicyConfig.nomad(**overrides) if cfg.encoder == "efficientnet_b0"
                else ImageNavPolicyConfig(**overrides))
        return ImageNavDiffusionPolicy(pcfg)
    if cfg.encoder == "efficientnet_b0":
        overrides = {"token_dim": 256, "n_layers": 4, **overrides}
    return ImageNavRegressionPolicy(ImageNavRegressionConfig(**overrides))


def imagenav_loss(policy: ImageNavDiffusionPolicy | ImageNavRegressionPolicy, batch: ImageNavBatch,
                  generator: torch.Generator, distance_weight: float = 0.01, scheduler: Any = None
                  ) -> tuple[torch.Tensor, dict[str, float]]:
    """``(1 - alpha) L_action + alpha L_dist`` on one batch; returns the loss and its parts."""
    dist_weight = (~batch.goal_mask).to(torch.float32)
    if isinstance(policy, ImageNavDiffusionPolicy):
        scheduler = scheduler or policy.scheduler
        cond = policy.vision(batch.frames, batch.goal, batch.goal_mask)
        actions = batch.deltas.to(cond.dtype)
        noise = torch.randn(actions.shape, generator=generator, dtype=actions.dtype)
        t = torch.randint(0, scheduler.config.num_train_timesteps, (actions.shape[0],), generator=generator)
        noisy = scheduler.add_noise(actions, noise, t)
        if policy.config.prediction == "sample":  # the U-Net regresses the clean chunk at every noise level
            action_loss = (policy.model(noisy, t, global_cond=cond) - actions).pow(2).mean()
        else:
            action_loss = (policy.predict_eps(noisy, t, cond) - noise).pow(2).mean()
        dist_pred = policy.vision.distance(cond)
    else:
        deltas, dist_pred = policy(batch.frames, batch.goal, batch.goal_mask)
        action_loss = (deltas.cumsum(1) - batch.deltas.cumsum(1)).pow(2).mean()
    dist_err = (dist_pred - batch.distance.to(dist_pred.dtype)).pow(2)
    dist_loss = (dist_err * dist_weight).sum() / dist_weight.sum().clamp_min(1.0)
    loss = (1.0 - distance_weight) * action_loss + distance_weight * dist_loss
    return loss, {"action_loss": action_loss.item(), "dist_loss": dist_loss.item()}


# ---------------------------------------------------------------------------------------------------------- training
def train_imagenav(data: str | Path, out: str | Path, cfg: ImageNavTrainConfig | None = None, *,
                   steps: int | None = None, batch_size: int | None = None, lr: float | None = None,
                   ema_decay: float | None = None, resume: bool = False, progress: bool = True) -> dict:
    """Train an ImageNav policy on a replay store; the EMA policy is saved to ``out`` (``load_policy(out)``).

    Args:
        data: an ImageNav zarr store (``fpg-gym collect imagenav``).
        out: run folder (native checkpoint, ``trainer_state.pt``, ``train_summary.json``).
        cfg: :class:`ImageNavTrainConfig` (default: the small diffusion policy).
        steps: overrides ``cfg.steps``.
        batch_size: overrides ``cfg.batch_size``.
        lr: overrides ``cfg.lr``.
        ema_decay: overrides ``cfg.ema_decay``.
        resume: continue from ``out/trainer_state.pt`` if it exists (the policy config is the saved one).
        progress: show a tqdm progress bar.

    Returns:
        ``{"kind", "steps", "elapsed_s", "step_time_s", "final_loss", "final_action_loss", "final_dist_loss",
        "episodes", "frames", "target_windows", "window_frames", "parameters"}`` (``window_frames``: the frames
        windows were drawn from); ``final_*`` are means over the last ``log_every`` steps.
    """
    cfg = cfg or ImageNavTrainConfig()
    changes = {k: v for k, v in {"steps": steps, "batch_size": batch_size, "lr": lr, "ema_decay": ema_decay}.items()
               if v is not None}
    cfg = replace(cfg, **changes) if changes else cfg
    replay = load_imagenav_store(data, cfg.max_episodes)
    torch.manual_seed(cfg.seed)
    policy = resumable_policy(out, resume)
    if policy is None:
        policy = build_imagenav_policy(cfg)
    else:
        expected = ImageNavDiffusionPolicy if cfg.kind == "diffusion" else ImageNavRegressionPolicy
        if not isinstance(policy, expected):
            raise ValueError(f"{out} holds a {type(policy).__name__} checkpoint; cannot resume kind {cfg.kind!r}")
    pcfg = policy.config
    if pcfg.image_size != replay.img.shape[1]:
        raise ValueError(f"the policy expects {pcfg.image_size}x{pcfg.image_size} images, the store holds "
                         f"{replay.img.shape[1]}x{replay.img.shape[2]}")
    windows = ImageNavWindows(replay, pcfg.context_size, pcfg.horizon, cfg.max_goal_dist, pcfg.waypoint_spacing,
                              cfg.mask_prob, cfg.augment, cfg.target_windows)
    n_params = sum(p.numel() for p in policy.parameters())
    logger.info("ImageNav %s training (%s encoder, %d parameters): %d episodes, %d frames", cfg.kind,
                pcfg.encoder, n_params, replay.n_episodes, replay.n_frames)
    extra = {"kind": cfg.kind, "encoder": pcfg.encoder, "episodes": replay.n_episodes, "frames": replay.n_frames,
             "target_windows": cfg.target_windows, "window_frames": len(windows), "parameters": n_params}
    return train_policy(policy, partial(windows.sample, cfg.batch_size), out, cfg, resume, progress,
                        loss_fn=partial(imagenav_loss, distance_weight=cfg.distance_weight),
                        log_keys=("action_loss", "dist_loss"), summary_extra=extra,
                        desc=f"train imagenav ({cfg.kind})")
