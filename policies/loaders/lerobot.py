"""Load LeRobot ``DiffusionPolicy`` folders without the lerobot package and without running code from them.

A LeRobot (0.4.x, 0.5.x, 0.6.x: the layout is the same) policy folder, as
``DiffusionPolicy.save_pretrained`` and the processors' ``save_pretrained`` write it, holds:

* ``config.json``: the ``DiffusionConfig`` fields, with ``"type": "diffusion"``;
* ``model.safetensors``: the weights, keys ``diffusion.rgb_encoder.*`` (image variant) and
  ``diffusion.unet.*``;
* ``policy_preprocessor.json`` + ``policy_preprocessor_step_<i>_normalizer_processor.safetensors``:
  the input pipeline (rename, batch, device, normaliser) and the normalisation statistics, keys
  ``<feature>.<stat>`` (``mean``/``std``/``min``/``max``/``q01``/...);
* ``policy_postprocessor.json`` + ``policy_postprocessor_step_<i>_unnormalizer_processor.safetensors``:
  the action unnormaliser.

Older LeRobot versions (< 0.4) stored the statistics as ``normalize_inputs.*`` buffers inside
``model.safetensors`` and had no processor files; that layout is recognised and refused with a
clear error (LeRobot ships a migration script for it).

The network is rebuilt from fpg-gym's own modules, with parameter names that map onto LeRobot's:

* the image encoder: a ResNet-18 trunk with torchvision's module names (written out here, no
  torchvision needed), every BatchNorm replaced by ``GroupNorm(C // 16, C)`` as LeRobot's
  ``use_group_norm`` does, or kept as ``BatchNorm2d`` with its running statistics (``use_group_norm:
  false``, eval mode), a centre crop (LeRobot's eval-time crop, torchvision's rounding; none with
  ``crop_shape: null``), spatial softmax keypoints and a linear + ReLU layer; one encoder shared by all
  cameras, or one per camera (``use_separate_rgb_encoder_per_camera``, weights ``diffusion.rgb_encoder.<i>.*``);
* the global condition: per observation step ``[state, camera features..., environment state]``
  concatenated, then the ``n_obs_steps`` steps flattened (LeRobot's ``_prepare_global_conditioning``);
* the noise predictor: :class:`~fpg_gym.policies.unet1d.ConditionalUnet1D`, which is the same
  architecture (LeRobot's ``DiffusionConditionalUnet1d`` is a port of Diffusion Policy's); only the
  residual blocks' ``conv1``/``conv2`` (ours ``blocks.0``/``blocks.1``) and the down/up-sampling
  convolutions (ours wrap them as ``.conv``) are named differently.

Loading reads JSON and safetensors only: nothing in the folder is executed.
"""

from __future__ import annotations

import json
import logging
import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors import SafetensorError
from safetensors.torch import load_file
from torch import nn

from fpg_gym.policies.adapter import DiffusionPolicyAdapter, ObsHistory, make_scheduler
from fpg_gym.policies.unet1d import ConditionalUnet1D, UNet1DConfig

logger = logging.getLogger(__name__)

CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"
PREPROCESSOR_FILE = "policy_preprocessor.json"
POSTPROCESSOR_FILE = "policy_postprocessor.json"
SUPPORTED_TYPE = "diffusion"
#: LeRobot versions the loader was verified against (tests/data/lerobot*_reference.json).
TESTED_LEROBOT_VERSIONS = ("0.4.4", "0.5.1", "0.6.1")
TESTED_LEROBOT_VERSION = TESTED_LEROBOT_VERSIONS[0]  # the first fixtures' version (kept for older callers)

OBS_STATE = "observation.state"
OBS_ENV_STATE = "observation.environment_state"
ACTION = "action"
NORM_MODES = ("IDENTITY", "MEAN_STD", "MIN_MAX", "QUANTILES", "QUANTILE10")
#: statistics each normalisation mode reads (low, high) or (mean, std)
MODE_STATS = {"MEAN_STD": ("mean", "std"), "MIN_MAX": ("min", "max"), "QUANTILES": ("q01", "q99"),
              "QUANTILE10": ("q10", "q90")}
PREPROCESSOR_STEPS = ("rename_observations_processor", "to_batch_processor", "device_processor",
                      "normalizer_processor")
POSTPROCESSOR_STEPS = ("unnormalizer_processor", "device_processor")

#: config.json keys that change what the policy computes at inference (all must be present)
_MODEL_KEYS = (
    "n_obs_steps", "horizon", "n_action_steps", "input_features", "output_features", "normalization_mapping",
    "vision_backbone", "crop_shape", "use_group_norm", "spatial_softmax_num_keypoints",
    "use_separate_rgb_encoder_per_camera", "down_dims", "kernel_size", "n_groups", "diffusion_step_embed_dim",
    "use_film_scale_modulation", "noise_scheduler_type", "num_train_timesteps", "beta_schedule", "beta_start",
    "beta_end", "prediction_type", "clip_sample", "clip_sample_range", "num_inference_steps",
)
#: config.json keys known to be inert at inference, by the LeRobot version that introduced them (read and
#: ignored). Training flags: ``crop_is_random`` (train-time crop; eval always centre-crops),
#: ``drop_n_last_frames``, ``do_mask_loss_for_padding``, the optimiser / LR-scheduler settings, ``use_amp``,
#: ``use_peft``, ``compile_model`` / ``compile_mode`` (torch.compile of the same U-Net),
#: ``gradient_checkpointing`` (0.6: recomputes U-Net blocks in the backward pass, only when training);
#: hub and device fields: ``device``, ``push_to_hub``, ``repo_id``, ``private``, ``tags``, ``license``,
#: ``pretrained_path``, ``pretrained_revision`` (0.6: the hub revision to download);
#: ``pretrained_backbone_weights``: only how LeRobot *initialises* the ResNet before training; the trained
#: backbone is in ``model.safetensors``, which is what is loaded.
INERT_KEYS_BY_VERSION: dict[str, tuple[str, ...]] = {
    "0.4": ("type", "device", "use_amp", "use_peft", "push_to_hub", "repo_id", "private", "tags", "license",
            "pretrained_path", "drop_n_last_frames", "crop_is_random", "pretrained_backbone_weights",
            "compile_model", "compile_mode", "do_mask_loss_for_padding", "optimizer_lr", "optimizer_betas",
            "optimizer_eps", "optimizer_weight_decay", "scheduler_name", "scheduler_warmup_steps"),
    "0.5": (),  # 0.5.1 writes exactly 0.4.4's keys
    "0.6": ("gradient_checkpointing", "pretrained_revision"),
}
_IGNORED_KEYS = tuple(k for keys in INERT_KEYS_BY_VERSION.values() for k in keys)
#: keys that are only inert at their default value
_DEFAULT_ONLY = {"resize_shape": None, "crop_ratio": 1.0}
#: other LeRobot policy types (for a clearer error)
_OTHER_TYPES = ("act", "vqbet", "tdmpc", "pi0", "pi05", "pi0fast", "smolvla", "sac", "reward_classifier", "groot",
                "xvla")


# ---------------------------------------------------------------------------------------------
# normalisation (LeRobot's NormalizerProcessorStep / UnnormalizerProcessorStep formulas)
# ---------------------------------------------------------------------------------------------


class FeatureNormalizer(nn.Module):
    """LeRobot's per-feature (un)normalisation for one mode, with the statistics as buffers.

    ``MEAN_STD``: ``(x - mean) / (std + eps)``, inverse ``x * std + mean``; ``MIN_MAX`` / ``QUANTILES``
    / ``QUANTILE10``: ``2 (x - lo) / d - 1`` with ``d = hi - lo`` (``eps`` where ``d == 0``), inverse
    ``(x + 1) / 2 * d + lo``; ``IDENTITY``: unchanged. Statistics broadcast against the trailing
    dimensions (images: ``(C, 1, 1)``).
    """

    def __init__(self, mode: str, low: torch.Tensor | None = None, high: torch.Tensor | None = None,
                 eps: float = 1e-8):
        super().__init__()
        if mode not in NORM_MODES:
            raise ValueError(f"unknown normalisation mode {mode!r}; expected one of {NORM_MODES}")
        self.mode = mode
        self.eps = float(eps)
        if mode != "IDENTITY":
            if low is None or high is None:
                raise ValueError(f"normalisation mode {mode} needs statistics {MODE_STATS[mode]}")
            self.register_buffer("low", low.to(torch.float32).clone())
            self.register_buffer("high", high.to(torch.float32).clone())

    def _stats(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.low.to(device=x.device, dtype=x.dtype), self.high.to(device=x.device, dtype=x.dtype)

    def _denominator(self, lo: torch.Tensor, hi: torch.Tensor) -> torch.Tensor:
        denom = hi - lo
        return torch.where(denom == 0, torch.tensor(self.eps, device=denom.device, dtype=denom.dtype), denom)

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        if self.mode == "IDENTITY":
            return x
        lo, hi = self._stats(x)
        if self.mode == "MEAN_STD":
            return (x - lo) / (hi + self.eps)
        return 2 * (x - lo) / self._denominator(lo, hi) - 1

    def unnormalize(self, x: torch.Tensor) -> torch.Tensor:
        if self.mode == "IDENTITY":
            return x
        lo, hi = self._stats(x)
        if self.mode == "MEAN_STD":
            return x * hi + lo
        if self.mode == "MIN_MAX":
            return (x + 1) / 2 * self._denominator(lo, hi) + lo
        return (x + 1.0) * self._denominator(lo, hi) / 2.0 + lo

    def extra_repr(self) -> str:
        return f"mode={self.mode}, eps={self.eps}"


# ---------------------------------------------------------------------------------------------
# the image encoder (torchvision ResNet-18 names, GroupNorm, spatial softmax)
# ---------------------------------------------------------------------------------------------


def _group_norm(channels: int) -> nn.GroupNorm:
    """LeRobot's BatchNorm replacement: ``GroupNorm(num_features // 16, num_features)``."""
    return nn.GroupNorm(channels // 16, channels)


def _norm(channels: int, group_norm: bool) -> nn.Module:
    """GroupNorm (``use_group_norm: true``) or torchvision's ``BatchNorm2d`` (eval: running statistics)."""
    return _group_norm(channels) if group_norm else nn.BatchNorm2d(channels)


class BasicBlock(nn.Module):
    """torchvision's ResNet ``BasicBlock`` (same attribute names), GroupNorm or BatchNorm."""

    def __init__(self, in_channels: int, channels: int, stride: int = 1, group_norm: bool = True):
        super().__init__()
        self.conv1 = nn.Conv2d(in_channels, channels, 3, stride=stride, padding=1, bias=False)
        self.bn1 = _norm(channels, group_norm)
        self.relu = nn.ReLU(inplace=False)
        self.conv2 = nn.Conv2d(channels, channels, 3, stride=1, padding=1, bias=False)
        self.bn2 = _norm(channels, group_norm)
        self.downsample: nn.Module | None = None
        if stride != 1 or in_channels != channels:
            self.downsample = nn.Sequential(nn.Conv2d(in_channels, channels, 1, stride=stride, bias=False),
                                            _norm(channels, group_norm))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        identity = x if self.downsample is None else self.downsample(x)
        return self.relu(out + identity)


def resnet18_trunk(group_norm: bool = True) -> nn.Sequential:
    """ResNet-18 without ``avgpool`` and ``fc``: ``Sequential(conv1, bn1, relu, maxpool, layer1..4)``.

    The indices ``0..7`` are what LeRobot's ``nn.Sequential(*children[:-2])`` gives torchvision's
    modules, so the state-dict keys match (``backbone.4.0.conv1.weight`` = ``layer1[0].conv1``).
    ``group_norm=False`` keeps torchvision's ``BatchNorm2d`` layers (their running statistics are
    buffers, loaded from the checkpoint; in eval mode they normalise with them).
    """
    layers: list[nn.Module] = [nn.Conv2d(3, 64, 7, stride=2, padding=3, bias=False), _norm(64, group_norm),
                               nn.ReLU(inplace=False), nn.MaxPool2d(3, stride=2, padding=1)]
    in_channels = 64
    for channels, stride in ((64, 1), (128, 2), (256, 2), (512, 2)):
        layers.append(nn.Sequential(BasicBlock(in_channels, channels, stride, group_norm),
                                    BasicBlock(channels, channels, group_norm=group_norm)))
        in_channels = channels
    return nn.Sequential(*layers)


def resnet18_feature_shape(height: int, width: int) -> tuple[int, int, int]:
    """``(C, H, W)`` of the trunk's output for an ``height x width`` input."""

    def conv(n: int, kernel: int, stride: int, padding: int) -> int:
        return (n + 2 * padding - kernel) // stride + 1

    sizes = []
    for n in (height, width):
        n = conv(conv(n, 7, 2, 3), 3, 2, 1)  # stem conv, max pool
        for _ in range(3):  # layer2..4 halve (3x3 stride-2 conv, padding 1)
            n = conv(n, 3, 2, 1)
        sizes.append(n)
    return 512, sizes[0], sizes[1]


class SpatialSoftmax(nn.Module):
    """Keypoints: a 1x1 conv to ``num_kp`` maps, softmax over positions, expected ``(x, y)`` per map.

    ``pos_grid`` (``(H * W, 2)``, x then y, each ``linspace(-1, 1)`` as numpy computes it) is a
    buffer, as in LeRobot (it is in the checkpoint too).
    """

    def __init__(self, input_shape: tuple[int, int, int], num_kp: int):
        super().__init__()
        channels, self.height, self.width = input_shape
        self.nets = nn.Conv2d(channels, num_kp, kernel_size=1)
        self.num_kp = num_kp
        pos_x, pos_y = np.meshgrid(np.linspace(-1.0, 1.0, self.width), np.linspace(-1.0, 1.0, self.height))
        grid = np.concatenate([pos_x.reshape(-1, 1), pos_y.reshape(-1, 1)], axis=1)
        self.register_buffer("pos_grid", torch.from_numpy(grid).float())

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        maps = self.nets(features).reshape(-1, self.height * self.width)
        keypoints = torch.softmax(maps, dim=-1) @ self.pos_grid.to(maps.dtype)
        return keypoints.view(-1, self.num_kp, 2)


def center_crop_box(height: int, width: int, crop: tuple[int, int]) -> tuple[int, int]:
    """Top-left corner of torchvision's ``CenterCrop`` (``int(round((H - h) / 2))``, Python rounding)."""
    return int(round((height - crop[0]) / 2.0)), int(round((width - crop[1]) / 2.0))


class RgbEncoder(nn.Module):
    """LeRobot's ``DiffusionRgbEncoder`` at eval time: centre crop, ResNet-18 trunk, keypoints, linear + ReLU."""

    def __init__(self, image_shape: tuple[int, int, int], crop_shape: tuple[int, int] | None, num_kp: int,
                 group_norm: bool = True):
        super().__init__()
        self.image_shape = tuple(image_shape)
        self.crop_shape = tuple(crop_shape) if crop_shape is not None else None
        height, width = self.crop_shape or self.image_shape[1:]
        self.backbone = resnet18_trunk(group_norm)
        self.pool = SpatialSoftmax(resnet18_feature_shape(height, width), num_kp)
        self.feature_dim = 2 * num_kp
        self.out = nn.Linear(2 * num_kp, self.feature_dim)
        self.relu = nn.ReLU()

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """``(N, C, H, W)`` normalised images -> ``(N, feature_dim)``."""
        if self.crop_shape is not None:
            top, left = center_crop_box(images.shape[-2], images.shape[-1], self.crop_shape)
            images = images[..., top:top + self.crop_shape[0], left:left + self.crop_shape[1]]
        keypoints = self.pool(self.backbone(images))
        return self.relu(self.out(torch.flatten(keypoints, start_dim=1)))


# ---------------------------------------------------------------------------------------------
# the policy
# ---------------------------------------------------------------------------------------------


class LeRobotDiffusionPolicy(DiffusionPolicyAdapter, nn.Module):
    """A LeRobot ``DiffusionPolicy`` as a :class:`~fpg_gym.policies.adapter.DiffusionPolicyAdapter`.

    Observations are LeRobot's, in env units (images float in ``[0, 1]``, ``(B, n_obs_steps, C, H, W)``),
    under the names the checkpoint's preprocessor receives (before its rename map). :meth:`encode`
    normalises them with the preprocessor's statistics and builds LeRobot's global condition;
    :meth:`predict_eps` is the U-Net. Actions are normalised with the preprocessor's action statistics
    and unnormalised with the postprocessor's, as LeRobot does.

    Attributes besides the adapter's: ``source`` (the folder), ``lerobot_config`` (config.json),
    ``num_inference_steps`` and ``lerobot_scheduler`` (``'ddpm'`` / ``'ddim'``: what LeRobot samples with),
    ``image_keys``, ``state_key``, ``env_state_key``, ``rename_map``.
    """

    def __init__(self, *, action_dim: int, horizon: int, n_obs_steps: int, n_action_steps: int,
                 state_dim: int, image_keys: tuple[str, ...] = (), image_shape: tuple[int, int, int] | None = None,
                 crop_shape: tuple[int, int] | None = None, num_keypoints: int = 32, env_state_dim: int = 0,
                 group_norm: bool = True, separate_encoders: bool = False,
                 unet: Mapping[str, Any] | None = None, scheduler_config: Mapping[str, Any] | None = None,
                 lerobot_scheduler: str = "ddpm", num_inference_steps: int = 100,
                 rename_map: Mapping[str, str] | None = None, source: str = "",
                 lerobot_config: Mapping[str, Any] | None = None):
        nn.Module.__init__(self)
        self.action_dim, self.horizon = int(action_dim), int(horizon)
        self.n_obs_steps, self.n_action_steps = int(n_obs_steps), int(n_action_steps)
        self.state_key = OBS_STATE
        self.state_dim = int(state_dim)
        self.image_keys = tuple(image_keys)
        self.image_shape = tuple(image_shape) if image_shape is not None else None
        self.env_state_key = OBS_ENV_STATE if env_state_dim > 0 else None
        self.env_state_dim = int(env_state_dim)
        self.rename_map = dict(rename_map or {})
        self.source = source
        self.lerobot_config = dict(lerobot_config or {})
        self.lerobot_scheduler = lerobot_scheduler
        self.num_inference_steps = int(num_inference_steps)
        self.scheduler_config = dict(scheduler_config or {})
        self.rgb_encoder: RgbEncoder | nn.ModuleList | None = None
        self.separate_encoders = bool(separate_encoders)
        per_step = self.state_dim + self.env_state_dim
        if self.image_keys:
            if self.image_shape is None:
                raise ValueError("image_shape is required with image keys")
            if self.separate_encoders:  # LeRobot: nn.ModuleList, one encoder per camera in input_features order
                self.rgb_encoder = nn.ModuleList([RgbEncoder(self.image_shape, crop_shape, num_keypoints, group_norm)
                                                  for _ in self.image_keys])
                per_step += self.rgb_encoder[0].feature_dim * len(self.image_keys)
            else:
                self.rgb_encoder = RgbEncoder(self.image_shape, crop_shape, num_keypoints, group_norm)
                per_step += self.rgb_encoder.feature_dim * len(self.image_keys)
        self.cond_dim = per_step * self.n_obs_steps
        unet_cfg = UNet1DConfig.from_dict({**dict(unet or {}), "input_dim": self.action_dim,
                                           "global_cond_dim": self.cond_dim})
        self.model = ConditionalUnet1D(unet_cfg)
        # normalisers: filled by the loader; identity until then
        self.input_normalizers = nn.ModuleDict()
        self.action_normalizer = FeatureNormalizer("IDENTITY")
        self.action_unnormalizer = FeatureNormalizer("IDENTITY")
        self._policy_keys = (self.state_key, *self.image_keys, *((self.env_state_key,) if self.env_state_key else ()))
        inverse = {policy_key: env_key for env_key, policy_key in self.rename_map.items()}
        self._env_keys = tuple(inverse.get(k, k) for k in self._policy_keys)

    # ---- adapter interface --------------------------------------------------------------------
    @property
    def denoiser(self) -> nn.Module:
        return self.model

    @property
    def head(self) -> nn.Conv1d:
        return self.model.head

    @property
    def obs_keys(self) -> tuple[str, ...]:
        return self._env_keys

    @property
    def obs_shapes(self) -> dict[str, tuple[int, ...]]:
        shapes: dict[str, tuple[int, ...]] = {}
        for env_key, policy_key in zip(self._env_keys, self._policy_keys, strict=True):
            if policy_key == self.state_key:
                shapes[env_key] = (self.state_dim,)
            elif policy_key == self.env_state_key:
                shapes[env_key] = (self.env_state_dim,)
            else:
                assert self.image_shape is not None
                shapes[env_key] = self.image_shape
        return shapes

    @property
    def scheduler(self):
        """The scheduler LeRobot samples with (``noise_scheduler_type``)."""
        return make_scheduler(self.scheduler_config, self.lerobot_scheduler)

    def sampler_defaults(self) -> dict[str, Any]:
        """``FPGConfig`` settings that reproduce LeRobot's own sampler: ``num_inference_steps`` and ``scheduler``."""
        return {"num_inference_steps": self.num_inference_steps, "scheduler": self.lerobot_scheduler}

    def set_normalizers(self, inputs: Mapping[str, FeatureNormalizer], action: FeatureNormalizer,
                        action_inverse: FeatureNormalizer) -> None:
        """Install the observation normalisers (by policy feature name) and the action (un)normalisers."""
        missing = [k for k in self._policy_keys if k not in inputs]
        if missing:
            raise ValueError(f"no normaliser for the observation features {missing}")
        self.input_normalizers = nn.ModuleDict({_module_name(k): inputs[k] for k in self._policy_keys})
        self.action_normalizer = action
        self.action_unnormalizer = action_inverse

    def _normalizer(self, policy_key: str) -> FeatureNormalizer:
        return self.input_normalizers[_module_name(policy_key)]

    def normalize_action(self, actions: torch.Tensor) -> torch.Tensor:
        return self.action_normalizer.normalize(actions)

    def unnormalize_action(self, actions: torch.Tensor) -> torch.Tensor:
        return self.action_unnormalizer.unnormalize(actions)

    def encode(self, obs_history: ObsHistory) -> torch.Tensor:
        """LeRobot's preprocessor normalisation + ``_prepare_global_conditioning`` -> ``(B, cond_dim)``."""
        batch = self.check_obs_history(obs_history)
        shapes = self.obs_shapes
        feats: list[torch.Tensor] = []
        normalized: dict[str, torch.Tensor] = {}
        for env_key, policy_key in zip(self._env_keys, self._policy_keys, strict=True):
            value = obs_history[env_key]
            if not value.is_floating_point():
                raise ValueError(f"obs_history[{env_key!r}] has dtype {value.dtype}; LeRobot policies take floating "
                                 f"point observations (images in [0, 1])")
            if tuple(value.shape[2:]) != shapes[env_key]:
                raise ValueError(f"obs_history[{env_key!r}] must be (B, {self.n_obs_steps}, "
                                 f"{', '.join(map(str, shapes[env_key]))}), got {tuple(value.shape)}")
            normalized[policy_key] = self._normalizer(policy_key).normalize(value.to(self.dtype))
        feats.append(normalized[self.state_key])
        if self.image_keys and isinstance(self.rgb_encoder, nn.ModuleList):
            per_camera = []  # LeRobot: camera n's images through encoder n, then "(n b s) f -> b s (n f)"
            for key, encoder in zip(self.image_keys, self.rgb_encoder, strict=True):
                images = normalized[key]
                features = encoder(images.reshape(-1, *images.shape[2:]))  # (B * T, F)
                per_camera.append(features.reshape(batch, self.n_obs_steps, -1))
            feats.append(torch.cat(per_camera, dim=-1))
        elif self.image_keys:
            assert self.rgb_encoder is not None
            images = torch.stack([normalized[k] for k in self.image_keys], dim=2)  # (B, T, N, C, H, W)
            flat = images.reshape(-1, *images.shape[3:])  # (B * T * N, C, H, W), camera fastest
            features = self.rgb_encoder(flat)
            feats.append(features.reshape(batch, self.n_obs_steps, -1))  # cameras concatenated per step
        if self.env_state_key is not None:
            feats.append(normalized[self.env_state_key])
        return torch.cat(feats, dim=-1).flatten(start_dim=1)

    def predict_eps(self, noisy_actions: torch.Tensor, timesteps: torch.Tensor,
                    cond: torch.Tensor) -> torch.Tensor:
        return self.model(noisy_actions, timesteps, global_cond=cond)


def _module_name(feature: str) -> str:
    """A ModuleDict-safe name for a feature key (dots are not allowed there)."""
    return feature.replace(".", "__")


# ---------------------------------------------------------------------------------------------
# config.json
# ---------------------------------------------------------------------------------------------


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path} is not valid JSON: {err}") from err
    except OSError as err:
        raise ValueError(f"{path} cannot be read: {err}") from err


def is_lerobot_folder(path: str | Path) -> bool:
    """Whether ``path`` is a folder whose ``config.json`` looks like a LeRobot policy config.

    LeRobot configs carry a policy ``"type"`` and ``input_features`` / ``output_features``; fpg-gym's
    native configs have ``"format": "fpg-gym-native"`` instead.
    """
    config_file = Path(path) / CONFIG_FILE
    if not config_file.is_file():
        return False
    try:
        config = json.loads(config_file.read_text())
    except (OSError, json.JSONDecodeError):
        return False
    return (isinstance(config, dict) and "format" not in config and isinstance(config.get("type"), str)
            and ("input_features" in config or "output_features" in config))


def _features(config: Mapping, name: str, source: Path) -> dict[str, tuple[str, tuple[int, ...]]]:
    raw = config.get(name)
    if not isinstance(raw, Mapping) or not raw:
        raise ValueError(f"{source}: {name} must be a non-empty mapping, got {raw!r}")
    out: dict[str, tuple[str, tuple[int, ...]]] = {}
    for key, feature in raw.items():
        if (not isinstance(feature, Mapping) or not isinstance(feature.get("type"), str)
                or not isinstance(feature.get("shape"), list)
                or not all(isinstance(d, int) and not isinstance(d, bool) and d > 0 for d in feature["shape"])):
            raise ValueError(f"{source}: {name}[{key!r}] must be {{'type': str, 'shape': [positive ints]}}, "
                             f"got {feature!r}")
        out[key] = (feature["type"], tuple(feature["shape"]))
    return out


def _int(config: Mapping, key: str, source: Path, minimum: int = 1) -> int:
    value = config.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{source}: {key} = {value!r} should be an int >= {minimum}")
    return value


def _check_config(config: Any, source: Path) -> dict[str, Any]:
    """Validate a LeRobot ``DiffusionConfig`` and return the policy's constructor arguments."""
    if not isinstance(config, dict):
        raise ValueError(f"{source}: expected a JSON object, got {type(config).__name__}")
    policy_type = config.get("type")
    if policy_type != SUPPORTED_TYPE:
        what = "a LeRobot policy type" if policy_type in _OTHER_TYPES else "an unknown policy type"
        raise ValueError(f"{source}: policy type {policy_type!r} ({what}) is not supported; only LeRobot's "
                         f"{SUPPORTED_TYPE!r} (DiffusionPolicy) is")
    tested = ", ".join(TESTED_LEROBOT_VERSIONS)
    missing = [k for k in _MODEL_KEYS if k not in config]
    if missing:
        raise ValueError(f"{source}: DiffusionConfig keys {missing} are missing (written by a LeRobot version "
                         f"other than the tested {tested}?)")
    unknown = sorted(set(config) - set(_MODEL_KEYS) - set(_IGNORED_KEYS) - set(_DEFAULT_ONLY))
    if unknown:
        raise ValueError(f"{source}: unknown DiffusionConfig keys {unknown} (this loader knows the keys of LeRobot "
                         f"{tested}); refusing to guess what they do")
    for key, default in _DEFAULT_ONLY.items():
        if config.get(key, default) != default:
            raise ValueError(f"{source}: {key} = {config[key]!r} is not supported (only {key} = {default!r})")
    if config.get("gradient_checkpointing", False) not in (True, False):
        raise ValueError(f"{source}: gradient_checkpointing = {config['gradient_checkpointing']!r} should be a bool")

    inputs = _features(config, "input_features", source)
    outputs = _features(config, "output_features", source)
    if set(outputs) != {ACTION} or outputs[ACTION][0] != "ACTION" or len(outputs[ACTION][1]) != 1:
        raise ValueError(f"{source}: output_features must be exactly {{'action': ACTION, 1-D}}, got {outputs}")
    action_dim = outputs[ACTION][1][0]
    if inputs.get(OBS_STATE, ("", ()))[0] != "STATE" or len(inputs[OBS_STATE][1]) != 1:
        raise ValueError(f"{source}: input_features needs {OBS_STATE!r} of type STATE with a 1-D shape "
                         f"(LeRobot's DiffusionPolicy requires it), got {inputs.get(OBS_STATE)}")
    image_keys = tuple(k for k, (kind, _) in inputs.items() if kind == "VISUAL")
    env_keys = [k for k, (kind, _) in inputs.items() if kind == "ENV"]
    for key, (kind, _shape) in inputs.items():
        if kind not in ("STATE", "VISUAL", "ENV"):
            raise ValueError(f"{source}: input feature {key!r} has type {kind!r}; supported: STATE, VISUAL, ENV")
        if kind == "STATE" and key != OBS_STATE:
            raise ValueError(f"{source}: STATE input {key!r} is not supported (DiffusionPolicy only reads "
                             f"{OBS_STATE!r})")
    if env_keys and env_keys != [OBS_ENV_STATE]:
        raise ValueError(f"{source}: ENV inputs {env_keys} are not supported (only {OBS_ENV_STATE!r})")
    if env_keys and len(inputs[OBS_ENV_STATE][1]) != 1:
        raise ValueError(f"{source}: {OBS_ENV_STATE!r} must be 1-D, got {inputs[OBS_ENV_STATE][1]}")
    if not image_keys and not env_keys:
        raise ValueError(f"{source}: DiffusionPolicy needs at least one image or {OBS_ENV_STATE!r} input")

    image_shape = crop_shape = None
    num_kp = 32
    if image_keys:
        shapes = {inputs[k][1] for k in image_keys}
        image_shape = inputs[image_keys[0]][1]
        if len(shapes) != 1 or len(image_shape) != 3 or image_shape[0] != 3:
            raise ValueError(f"{source}: all images must share one (3, H, W) shape, got "
                             f"{ {k: inputs[k][1] for k in image_keys} }")
        if config["vision_backbone"] != "resnet18":
            raise ValueError(f"{source}: vision_backbone {config['vision_backbone']!r} is not supported (only "
                             f"vision_backbone = 'resnet18')")
        for key in ("use_group_norm", "use_separate_rgb_encoder_per_camera"):
            if not isinstance(config[key], bool):
                raise ValueError(f"{source}: {key} = {config[key]!r} is not supported (only true or false)")
        crop = config["crop_shape"]
        if crop is not None:
            if (not isinstance(crop, list) or len(crop) != 2
                    or not all(isinstance(c, int) and not isinstance(c, bool) and c > 0 for c in crop)):
                raise ValueError(f"{source}: crop_shape = {crop!r} should be null or [h, w]")
            if crop[0] > image_shape[1] or crop[1] > image_shape[2]:
                raise ValueError(f"{source}: crop_shape {crop} does not fit the images {image_shape}")
            crop_shape = (crop[0], crop[1])
        num_kp = _int(config, "spatial_softmax_num_keypoints", source)

    down_dims = config["down_dims"]
    if (not isinstance(down_dims, list) or not down_dims
            or not all(isinstance(d, int) and not isinstance(d, bool) and d > 0 for d in down_dims)):
        raise ValueError(f"{source}: down_dims = {down_dims!r} should be a list of positive ints")
    horizon = _int(config, "horizon", source)
    n_obs_steps = _int(config, "n_obs_steps", source)
    n_action_steps = _int(config, "n_action_steps", source)
    if n_obs_steps - 1 + n_action_steps > horizon:
        raise ValueError(f"{source}: n_obs_steps - 1 + n_action_steps = {n_obs_steps - 1 + n_action_steps} "
                         f"exceeds the horizon {horizon}")
    factor = 2 ** (len(down_dims) - 1)
    if horizon % factor:
        raise ValueError(f"{source}: horizon {horizon} is not divisible by {factor} (len(down_dims) = "
                         f"{len(down_dims)})")
    n_groups = _int(config, "n_groups", source)
    for dim in down_dims:
        if dim % n_groups:
            raise ValueError(f"{source}: down_dims {down_dims} are not all divisible by n_groups = {n_groups}")
    if down_dims[0] % 8:
        raise ValueError(f"{source}: down_dims[0] = {down_dims[0]} must be divisible by 8 (the final GroupNorm)")

    kind = config["noise_scheduler_type"]
    if kind not in ("DDPM", "DDIM"):
        raise ValueError(f"{source}: noise_scheduler_type {kind!r} is not supported (DDPM or DDIM)")
    if config["prediction_type"] != "epsilon":
        raise ValueError(f"{source}: prediction_type {config['prediction_type']!r} is not supported; FPG needs "
                         f"an epsilon-prediction policy")
    scheduler = {key: config[key] for key in ("num_train_timesteps", "beta_start", "beta_end", "beta_schedule",
                                              "clip_sample", "clip_sample_range", "prediction_type")}
    lerobot_scheduler = kind.lower()
    try:
        make_scheduler(scheduler, lerobot_scheduler)
    except (ValueError, TypeError, NotImplementedError) as err:
        raise ValueError(f"{source}: cannot build the {kind} noise scheduler from its settings: {err}") from err
    steps = config["num_inference_steps"]
    if steps is None:
        steps = scheduler["num_train_timesteps"]
    if isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= scheduler["num_train_timesteps"]:
        raise ValueError(f"{source}: num_inference_steps = {steps!r} should be null or an int in "
                         f"[1, num_train_timesteps]")
    film = config["use_film_scale_modulation"]
    if not isinstance(film, bool):
        raise ValueError(f"{source}: use_film_scale_modulation = {film!r} should be a bool")
    unet = {
        "diffusion_step_embed_dim": _int(config, "diffusion_step_embed_dim", source, minimum=4),
        "down_dims": down_dims,
        "kernel_size": _int(config, "kernel_size", source),
        "n_groups": n_groups,
        "cond_predict_scale": film,
    }
    if unet["diffusion_step_embed_dim"] % 2:
        raise ValueError(f"{source}: diffusion_step_embed_dim must be even")
    norm_map = config["normalization_mapping"]
    if not isinstance(norm_map, Mapping) or not all(v in NORM_MODES for v in norm_map.values()):
        raise ValueError(f"{source}: normalization_mapping = {norm_map!r} should map feature types to one of "
                         f"{NORM_MODES}")
    return {
        "action_dim": action_dim, "horizon": horizon, "n_obs_steps": n_obs_steps, "n_action_steps": n_action_steps,
        "state_dim": inputs[OBS_STATE][1][0], "image_keys": image_keys, "image_shape": image_shape,
        "crop_shape": crop_shape, "num_keypoints": num_kp, "group_norm": bool(config["use_group_norm"]),
        "separate_encoders": bool(config["use_separate_rgb_encoder_per_camera"]),
        "env_state_dim": inputs[OBS_ENV_STATE][1][0] if env_keys else 0,
        "unet": unet, "scheduler_config": scheduler, "lerobot_scheduler": lerobot_scheduler,
        "num_inference_steps": steps,
    }


# ---------------------------------------------------------------------------------------------
# processors (normalisation statistics)
# ---------------------------------------------------------------------------------------------


def _load_safetensors(path: Path) -> dict[str, torch.Tensor]:
    if not path.is_file():
        raise ValueError(f"{path} is missing")
    try:
        return load_file(str(path))
    except (SafetensorError, OSError, ValueError) as err:
        raise ValueError(f"{path} is not a readable safetensors file: {err}") from err


def _processor_step(folder: Path, file_name: str, wanted: str, allowed: tuple[str, ...]) -> tuple[dict, dict]:
    """The ``wanted`` step of a processor pipeline file: its config and its state tensors."""
    path = folder / file_name
    pipeline = _read_json(path)
    steps = pipeline.get("steps") if isinstance(pipeline, dict) else None
    if not isinstance(steps, list) or not all(isinstance(s, dict) for s in steps):
        raise ValueError(f"{path}: expected {{'steps': [...]}} (a LeRobot processor pipeline)")
    names = [s.get("registry_name") for s in steps]
    unknown = [n for n in names if n not in allowed]
    if unknown:
        raise ValueError(f"{path}: processor steps {unknown} are not supported (supported: {list(allowed)})")
    matches = [s for s in steps if s.get("registry_name") == wanted]
    if len(matches) != 1:
        raise ValueError(f"{path}: expected exactly one {wanted!r} step, found {len(matches)}")
    step = matches[0]
    config = step.get("config")
    if not isinstance(config, dict):
        raise ValueError(f"{path}: step {wanted!r} has no config")
    state_file = step.get("state_file")
    if not isinstance(state_file, str) or Path(state_file).name != state_file or not state_file:
        raise ValueError(f"{path}: step {wanted!r} has state_file {state_file!r}; expected a file name in {folder}")
    state = _load_safetensors(folder / state_file)
    for bad in steps:
        if bad.get("registry_name") == "rename_observations_processor":
            rename = (bad.get("config") or {}).get("rename_map", {})
            if not isinstance(rename, dict) or not all(isinstance(k, str) and isinstance(v, str)
                                                       for k, v in rename.items()):
                raise ValueError(f"{path}: rename_map {rename!r} should map names to names")
            config = {**config, "_rename_map": rename}
    return config, state


def _normalizers(step_config: dict, state: Mapping[str, torch.Tensor], keys: tuple[str, ...], source: Path,
                 wanted_types: Mapping[str, str]) -> dict[str, FeatureNormalizer]:
    """One :class:`FeatureNormalizer` per feature in ``keys`` from a (un)normaliser step."""
    features = step_config.get("features")
    norm_map = step_config.get("norm_map")
    eps = step_config.get("eps", 1e-8)
    if not isinstance(features, dict) or not isinstance(norm_map, dict):
        raise ValueError(f"{source}: the normaliser step needs 'features' and 'norm_map'")
    if isinstance(eps, bool) or not isinstance(eps, (int, float)) or not math.isfinite(eps) or eps < 0:
        raise ValueError(f"{source}: eps = {eps!r} should be a non-negative number")
    only = step_config.get("normalize_observation_keys")
    stats: dict[str, dict[str, torch.Tensor]] = {}
    for flat_key, tensor in state.items():
        feature, _, stat = flat_key.rpartition(".")
        if not feature:
            raise ValueError(f"{source}: statistics key {flat_key!r} is not '<feature>.<stat>'")
        stats.setdefault(feature, {})[stat] = tensor
    out: dict[str, FeatureNormalizer] = {}
    for key in keys:
        feature = features.get(key)
        if not isinstance(feature, dict) or feature.get("type") != wanted_types[key]:
            raise ValueError(f"{source}: the normaliser step does not list feature {key!r} as "
                             f"{wanted_types[key]} (found {feature!r})")
        mode = norm_map.get(feature["type"], "IDENTITY")
        if mode not in NORM_MODES:
            raise ValueError(f"{source}: normalisation mode {mode!r} for {key!r} is not supported ({NORM_MODES})")
        if only is not None and wanted_types[key] != "ACTION" and key not in only:
            mode = "IDENTITY"
        if mode == "IDENTITY":
            out[key] = FeatureNormalizer("IDENTITY")
            continue
        names = MODE_STATS[mode]
        have = stats.get(key, {})
        absent = [n for n in names if n not in have]
        if absent:
            raise ValueError(f"{source}: feature {key!r} is normalised with {mode} but its statistics "
                             f"{[f'{key}.{n}' for n in absent]} are missing")
        low, high = (have[n] for n in names)
        for name, tensor in zip(names, (low, high), strict=True):
            if not tensor.is_floating_point() or not torch.isfinite(tensor).all():
                raise ValueError(f"{source}: statistics {key}.{name} must be finite floats")
        out[key] = FeatureNormalizer(mode, low, high, eps=float(eps))
    return out


# ---------------------------------------------------------------------------------------------
# weights
# ---------------------------------------------------------------------------------------------

_RES_BLOCK = re.compile(r"^((?:down|up)_modules\.\d+\.[01]|mid_modules\.\d+)\.blocks\.([01])\.(.*)$")
_RESAMPLE = re.compile(r"^((?:down|up)_modules\.\d+\.2)\.conv\.(weight|bias)$")


def lerobot_key(ours: str) -> str | None:
    """LeRobot's ``model.safetensors`` key of one of our parameters (None: not stored there)."""
    if ours.startswith("model."):
        rest = ours[len("model."):]
        match = _RES_BLOCK.match(rest)
        if match:
            rest = f"{match.group(1)}.conv{int(match.group(2)) + 1}.{match.group(3)}"
        else:
            match = _RESAMPLE.match(rest)
            if match:
                rest = f"{match.group(1)}.{match.group(2)}"
        return f"diffusion.unet.{rest}"
    if ours.startswith("rgb_encoder."):
        return f"diffusion.{ours}"
    return None  # normalisers: from the processor files


def _load_weights(policy: LeRobotDiffusionPolicy, weights_file: Path) -> None:
    state = _load_safetensors(weights_file)
    legacy = sorted(k for k in state if k.startswith(("normalize_inputs.", "normalize_targets.",
                                                      "unnormalize_outputs.")))
    if legacy:
        raise ValueError(f"{weights_file}: holds normalisation buffers {legacy[:3]} (the LeRobot < 0.4 layout); "
                         f"only the processor layout of LeRobot >= 0.4 is supported (LeRobot's "
                         f"migrate_policy_normalization script converts old checkpoints)")
    expected = {lerobot_key(k): k for k in policy.state_dict() if lerobot_key(k) is not None}
    missing = sorted(k for k in expected if k not in state)
    unexpected = sorted(k for k in state if k not in expected)
    if missing or unexpected:
        raise ValueError(
            f"{weights_file} does not match its config.json: missing {missing[:6]}"
            f"{'...' if len(missing) > 6 else ''} ({len(missing)}), unexpected {unexpected[:6]}"
            f"{'...' if len(unexpected) > 6 else ''} ({len(unexpected)})"
        )
    own = policy.state_dict()
    mapped: dict[str, torch.Tensor] = {}
    for theirs, ours in expected.items():
        tensor = state[theirs]
        if tuple(tensor.shape) != tuple(own[ours].shape):
            raise ValueError(f"{weights_file}: tensor {theirs!r} has shape {tuple(tensor.shape)}, config.json "
                             f"implies {tuple(own[ours].shape)}")
        if ours.endswith(".num_batches_tracked"):  # BatchNorm's step counter (int64; unused in eval)
            if tensor.is_floating_point() or tensor.numel() != 1:
                raise ValueError(f"{weights_file}: tensor {theirs!r} should be one integer (BatchNorm's counter)")
            mapped[ours] = tensor.to(torch.int64)
            continue
        if not tensor.is_floating_point():
            raise ValueError(f"{weights_file}: tensor {theirs!r} has dtype {tensor.dtype}, expected floating point")
        mapped[ours] = tensor.to(torch.float32)
    result = policy.load_state_dict(mapped, strict=False)
    leftover = [k for k in result.missing_keys if lerobot_key(k) is not None]
    if leftover or result.unexpected_keys:  # cannot happen after the checks above
        raise RuntimeError(f"internal key mapping error: {leftover} {result.unexpected_keys}")


# ---------------------------------------------------------------------------------------------
# entry point
# ---------------------------------------------------------------------------------------------


def load_lerobot_policy(folder: str | Path) -> LeRobotDiffusionPolicy:
    """Load a LeRobot ``DiffusionPolicy`` folder (see the module docstring) as an adapter in eval mode.

    Raises ``ValueError`` naming the file and the problem for a missing or unreadable file, an
    unsupported policy type or setting, weights that do not match the config (missing or unexpected
    keys, wrong shapes) and missing or malformed normalisation statistics.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"{folder} is not a folder (expected a LeRobot policy folder)")
    found = sorted(p.name for p in folder.iterdir())
    for name in (CONFIG_FILE, WEIGHTS_FILE):
        if not (folder / name).is_file():
            raise ValueError(f"{folder}: {name} is missing (a LeRobot DiffusionPolicy folder has {CONFIG_FILE}, "
                             f"{WEIGHTS_FILE}, {PREPROCESSOR_FILE} and {POSTPROCESSOR_FILE}); found {found}")
    config_file = folder / CONFIG_FILE
    config = _read_json(config_file)
    kwargs = _check_config(config, config_file)
    for name in (PREPROCESSOR_FILE, POSTPROCESSOR_FILE):
        if not (folder / name).is_file():
            raise ValueError(f"{folder}: {name} is missing: the normalisation statistics are expected in "
                             f"LeRobot >= 0.4's processor files ({PREPROCESSOR_FILE}, {POSTPROCESSOR_FILE} and "
                             f"their .safetensors); found {found}")
    pre_config, pre_state = _processor_step(folder, PREPROCESSOR_FILE, "normalizer_processor", PREPROCESSOR_STEPS)
    post_config, post_state = _processor_step(folder, POSTPROCESSOR_FILE, "unnormalizer_processor",
                                              POSTPROCESSOR_STEPS)
    rename_map = pre_config.pop("_rename_map", {})
    policy = LeRobotDiffusionPolicy(**kwargs, rename_map=rename_map, source=str(folder), lerobot_config=config)
    types = {OBS_STATE: "STATE", OBS_ENV_STATE: "ENV", ACTION: "ACTION", **{k: "VISUAL" for k in policy.image_keys}}
    obs_keys = policy._policy_keys
    inputs = _normalizers(pre_config, pre_state, (*obs_keys, ACTION), folder / PREPROCESSOR_FILE, types)
    outputs = _normalizers(post_config, post_state, (ACTION,), folder / POSTPROCESSOR_FILE, types)
    action = inputs.pop(ACTION)
    action_inverse = outputs[ACTION]
    for name, norm in (("low", action), ("high", action)):
        value = getattr(norm, name, None)
        if value is not None and tuple(value.shape) != (policy.action_dim,):
            raise ValueError(f"{folder / PREPROCESSOR_FILE}: action statistics have shape {tuple(value.shape)}, "
                             f"expected ({policy.action_dim},)")
    for key, norm in (*inputs.items(), (ACTION, action_inverse)):
        value = getattr(norm, "low", None)
        if value is None:
            continue
        shape = (policy.action_dim,) if key == ACTION else policy.obs_shapes[policy.obs_keys[obs_keys.index(key)]]
        try:
            torch.broadcast_shapes(tuple(value.shape), shape)
        except RuntimeError as err:
            raise ValueError(f"{folder}: statistics of {key!r} have shape {tuple(value.shape)}, which does not "
                             f"broadcast to the feature shape {shape}") from err
    policy.set_normalizers(inputs, action, action_inverse)
    _load_weights(policy, folder / WEIGHTS_FILE)
    policy.eval()
    logger.info("loaded LeRobot DiffusionPolicy %s: %d camera(s), state %d, env state %d, horizon %d, "
                "n_obs_steps %d, n_action_steps %d, %s x %d", folder, len(policy.image_keys), policy.state_dim,
                policy.env_state_dim, policy.horizon, policy.n_obs_steps, policy.n_action_steps,
                policy.lerobot_scheduler, policy.num_inference_steps)
    return policy


__all__ = [
    "FeatureNormalizer",
    "LeRobotDiffusionPolicy",
    "RgbEncoder",
    "is_lerobot_folder",
    "lerobot_key",
    "load_lerobot_policy",
    "resnet18_trunk",
]
