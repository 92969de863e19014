"""NoMaD-style image-goal navigation policies for ``fpg/ImageNav-v0``.

Two policies share one observation/goal encoder (:class:`ImageNavEncoder`):

* :class:`ImageNavDiffusionPolicy` (kind ``"imagenav"``): NoMaD (Sridhar et al. 2024) as a
  :class:`~fpg_gym.policies.native.NativePolicy`, so :class:`~fpg_gym.wrappers.agent.FPGPolicyWrapper`
  samples it with any guidance method and blending;
* :class:`ImageNavRegressionPolicy` (kind ``"imagenav_regression"``): a ViNT-style baseline regressing the
  waypoints with an MLP, driven by :class:`ImageNavRegressionAgent` (SB3-style ``predict``).

Architecture (NoMaD's public description):

* an observation encoder for each frame of the context: ``context_size = 3`` past frames plus the current
  one, each ``image_size x image_size`` RGB, one token per frame;
* a goal encoder over the current frame stacked with the goal image (6 input channels), one token;
* tokens projected to ``token_dim``, sinusoidal positional encoding, a ``n_layers``-layer transformer encoder
  (``n_heads`` heads, pre-norm, GELU), the output tokens mean-pooled into the condition vector C
  (``token_dim``); goal masking: the goal token is removed from attention (key padding mask) and from the
  pooling, so with the mask C carries no goal information at all (exploration mode);
* a temporal-distance head (MLP on C) predicting the number of env steps to the goal;
* a :class:`~fpg_gym.policies.unet1d.ConditionalUnet1D` (down_dims 64, 128, 256, kernel 3) over
  ``horizon = 8`` waypoints with C as global FiLM condition; DDPM with 10 training steps (squaredcos_cap_v2),
  sampled by default with DDIM in 4 steps (:meth:`ImageNavDiffusionPolicy.sampler_defaults`). The U-Net predicts
  the noise (``prediction = "epsilon"``, NoMaD's) or the clean chunk (``prediction = "sample"``); either way
  :meth:`~ImageNavDiffusionPolicy.predict_eps` returns the noise prediction the sampler and FDS work on, for
  ``"sample"`` ``eps = (x_t - sqrt(abar_t) x0_hat) / sqrt(1 - abar_t)``.

Encoders (``encoder`` config field):

* ``"efficientnet_b0"``: the EfficientNet-B0 feature extractor (torchvision's layout: stem, 16 MBConv blocks with
  squeeze-and-excitation and stochastic depth 0.2, 1x1 head to 1280 channels, global average pool), built here
  so torchvision is not a dependency, with every BatchNorm replaced by GroupNorm (``channels // 16`` groups, as
  NoMaD does), randomly initialised; a linear layer compresses 1280 -> ``token_dim``;
* ``"small"``: a 4-layer GroupNorm CNN for 2 CPU cores: a 4x4 stride-4 patchify stem then three 3x3 stride-2
  convolutions (96 -> 24 -> 12 -> 6 -> 3), the final ``3 x 3 x C`` map flattened (so left/right layout survives)
  and projected to ``token_dim``.

Actions. The diffusion variable is the chunk of ``horizon`` 2-D waypoint *deltas* in the robot frame at the
decision time (x forward, y left), each divided by ``waypoint_spacing`` metres (NoMaD normalises its deltas by
a metric waypoint spacing); training clips them to ``[-1, 1]``. In env units (what
:meth:`~ImageNavDiffusionPolicy.unnormalize_action` returns and guidance losses see) a chunk is the
``(horizon, 2)`` waypoint *positions* in metres, the cumulative sum of the deltas. Both maps are linear.
:meth:`~ImageNavDiffusionPolicy.to_env_actions` returns waypoint ``waypoint_index`` (NoMaD executes index 2 of 8
and replans every step) clipped to ``[-1, 1]`` m: the env action of ``fpg/ImageNav-v0``; so
``n_action_steps = 1``. The waypoints carry no heading, so during a turn in place the first ones sit at the robot;
then the first later waypoint at least ``min_waypoint_distance`` away is executed instead (the env's controller
turns in place towards a waypoint behind it), see :meth:`~_ImageNavCommon.waypoint_action`.

Observations (``obs_keys``): ``"image"`` ``(S, S, 3)`` uint8, ``"context"`` ``(context_size, S, S, 3)`` uint8
(oldest first) and the goal, ``goal_key`` (default ``"subgoal_image"``: the next topological node). The env's
observation already holds the context frames, so ``n_obs_steps = 1``. With ``policy.explore = True`` the goal is
masked and not needed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
import torch
from torch import nn

from fpg_gym.policies.adapter import ObsHistory
from fpg_gym.policies.native import NativePolicy, register_policy_kind
from fpg_gym.policies.unet1d import ConditionalUnet1D, UNet1DConfig

__all__ = [
    "ENCODERS",
    "IMAGENAV_SCHEDULER",
    "EfficientNetB0Encoder",
    "ImageNavDiffusionPolicy",
    "ImageNavEncoder",
    "ImageNavPolicyConfig",
    "ImageNavRegressionAgent",
    "ImageNavRegressionConfig",
    "ImageNavRegressionPolicy",
    "PREDICTIONS",
    "SmallConvEncoder",
    "images_to_float",
    "imagenav_sampler_config",
]

ENCODERS = ("small", "efficientnet_b0")
#: what the U-Net of :class:`ImageNavDiffusionPolicy` outputs (``ImageNavPolicyConfig.prediction``)
PREDICTIONS = ("epsilon", "sample")

#: NoMaD's noise schedule: 10 DDPM training steps, squaredcos_cap_v2, x0 clipped to [-1, 1].
IMAGENAV_SCHEDULER: dict = {
    "num_train_timesteps": 10,
    "beta_schedule": "squaredcos_cap_v2",
    "clip_sample": True,
    "prediction_type": "epsilon",
    "variance_type": "fixed_small",
}

#: NoMaD's U-Net: down_dims (64, 128, 256), kernel 3, no FiLM scale.
IMAGENAV_UNET: dict = {"down_dims": [64, 128, 256], "kernel_size": 3, "diffusion_step_embed_dim": 128,
                       "n_groups": 8, "cond_predict_scale": False}


# ---------------------------------------------------------------------------------------------------------- configs
@dataclass
class ImageNavEncoderFields:
    """Fields shared by both ImageNav policies: images, encoder and fusion transformer, waypoints."""

    encoder: str = "small"
    image_size: int = 96
    context_size: int = 3
    token_dim: int = 128
    n_layers: int = 2
    n_heads: int = 4
    ff_mult: int = 4
    dropout: float = 0.0
    small_channels: tuple[int, ...] = (16, 32, 64, 128)
    drop_path: float = 0.2  # EfficientNet's stochastic depth (training only; unused by "small")
    horizon: int = 8
    waypoint_spacing: float = 0.15  # metres per normalised delta unit (> v_max * dt = 0.125 m)
    waypoint_index: int = 2
    min_waypoint_distance: float = 0.05  # metres; see waypoint_action
    goal_key: str = "subgoal_image"
    max_goal_dist: int = 20  # the largest temporal distance (env steps) seen in training

    def _check(self) -> None:
        if isinstance(self.small_channels, list):
            self.small_channels = tuple(int(c) for c in self.small_channels)
        if self.encoder not in ENCODERS:
            raise ValueError(f"encoder must be one of {ENCODERS}, got {self.encoder!r}")
        if self.token_dim % self.n_heads:
            raise ValueError(f"token_dim {self.token_dim} must be divisible by n_heads {self.n_heads}")
        if not 0 <= self.waypoint_index < self.horizon:
            raise ValueError(f"waypoint_index must be in [0, horizon={self.horizon}), got {self.waypoint_index}")
        if self.encoder == "small" and self.image_size % (4 * 2 ** (len(self.small_channels) - 1)):
            raise ValueError(f"image_size {self.image_size} must be divisible by "
                             f"{4 * 2 ** (len(self.small_channels) - 1)} for small_channels {self.small_channels}")
        if not self.waypoint_spacing > 0:
            raise ValueError(f"waypoint_spacing must be > 0, got {self.waypoint_spacing}")


@dataclass
class ImageNavPolicyConfig(ImageNavEncoderFields):
    """Config of :class:`ImageNavDiffusionPolicy` (defaults: the small CPU model; :meth:`nomad` for NoMaD's)."""

    unet: dict = field(default_factory=lambda: dict(IMAGENAV_UNET))
    scheduler: dict = field(default_factory=lambda: dict(IMAGENAV_SCHEDULER))
    inference_scheduler: str = "ddim"
    num_inference_steps: int = 4
    prediction: str = "epsilon"  # what the U-Net outputs: "epsilon" (NoMaD) or "sample" (the clean chunk)

    def __post_init__(self) -> None:
        self._check()
        if self.prediction not in PREDICTIONS:
            raise ValueError(f"prediction must be one of {PREDICTIONS}, got {self.prediction!r}")
        if self.inference_scheduler not in ("ddpm", "ddim"):
            raise ValueError(f"inference_scheduler must be 'ddpm' or 'ddim', got {self.inference_scheduler!r}")

    @classmethod
    def nomad(cls, **overrides: Any) -> ImageNavPolicyConfig:
        """NoMaD's sizes: EfficientNet-B0, token_dim 256, 4 layers x 4 heads, step embedding 256."""
        base = {"encoder": "efficientnet_b0", "token_dim": 256, "n_layers": 4, "n_heads": 4,
                "unet": {**IMAGENAV_UNET, "diffusion_step_embed_dim": 256}}
        return cls(**{**base, **overrides})


@dataclass
class ImageNavRegressionConfig(ImageNavEncoderFields):
    """Config of :class:`ImageNavRegressionPolicy` (ViNT-style: same encoder, MLP waypoint head)."""

    head_hidden: int = 256

    def __post_init__(self) -> None:
        self._check()


# ---------------------------------------------------------------------------------------------------------- encoders
def _group_norm(channels: int) -> nn.GroupNorm:
    """GroupNorm with ``channels // 16`` groups (NoMaD's BatchNorm replacement), at least 1, dividing ``channels``."""
    groups = max(1, channels // 16)
    while channels % groups:
        groups -= 1
    return nn.GroupNorm(groups, channels)


class SmallConvEncoder(nn.Module):
    """``(N, C_in, S, S)`` -> ``(N, out_dim)``: patchify stem + stride-2 3x3 convolutions with GroupNorm, flattened."""

    def __init__(self, in_channels: int, channels: tuple[int, ...], image_size: int, out_dim: int):
        super().__init__()
        factor = 4 * 2 ** (len(channels) - 1)
        if image_size % factor:
            raise ValueError(f"image_size {image_size} must be divisible by {factor} for channels {channels}")
        layers: list[nn.Module] = [nn.Conv2d(in_channels, channels[0], 4, stride=4), _group_norm(channels[0]),
                                   nn.GELU()]
        for c_in, c_out in zip(channels[:-1], channels[1:], strict=True):
            layers += [nn.Conv2d(c_in, c_out, 3, stride=2, padding=1), _group_norm(c_out), nn.GELU()]
        self.features = nn.Sequential(*layers)
        side = image_size // factor
        self.proj = nn.Linear(channels[-1] * side * side, out_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.proj(self.features(x).flatten(1))


class _SqueezeExcite(nn.Module):
    def __init__(self, channels: int, squeeze: int):
        super().__init__()
        self.fc1 = nn.Conv2d(channels, squeeze, 1)
        self.fc2 = nn.Conv2d(squeeze, channels, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        scale = x.mean((2, 3), keepdim=True)
        return x * torch.sigmoid(self.fc2(nn.functional.silu(self.fc1(scale))))


class _MBConv(nn.Module):
    """EfficientNet's inverted-residual block (expand, depthwise, squeeze-excite, project)."""

    def __init__(self, c_in: int, c_out: int, expand: int, kernel: int, stride: int, drop_path: float):
        super().__init__()
        hidden = c_in * expand
        layers: list[nn.Module] = []
        if expand != 1:
            layers += [nn.Conv2d(c_in, hidden, 1, bias=False), _group_norm(hidden), nn.SiLU()]
        layers += [nn.Conv2d(hidden, hidden, kernel, stride, kernel // 2, groups=hidden, bias=False),
                   _group_norm(hidden), nn.SiLU(), _SqueezeExcite(hidden, max(1, c_in // 4)),
                   nn.Conv2d(hidden, c_out, 1, bias=False), _group_norm(c_out)]
        self.block = nn.Sequential(*layers)
        self.residual = stride == 1 and c_in == c_out
        self.drop_path = drop_path

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = self.block(x)
        if not self.residual:
            return out
        if self.training and self.drop_path > 0:
            keep = 1.0 - self.drop_path
            mask = torch.empty(x.shape[0], 1, 1, 1, dtype=x.dtype, device=x.device).bernoulli_(keep)
            out = out * mask / keep
        return x + out


#: EfficientNet-B0 stages: (expand ratio, kernel, stride, input channels, output channels, blocks).
_B0_STAGES = ((1, 3, 1, 32, 16, 1), (6, 3, 2, 16, 24, 2), (6, 5, 2, 24, 40, 2), (6, 3, 2, 40, 80, 3),
              (6, 5, 1, 80, 112, 3), (6, 5, 2, 112, 192, 4), (6, 3, 1, 192, 320, 1))


class EfficientNetB0Encoder(nn.Module):
    """EfficientNet-B0 features with GroupNorm, global average pool, linear to ``out_dim``."""

    def __init__(self, in_channels: int, out_dim: int, drop_path: float = 0.2):
        super().__init__()
        layers: list[nn.Module] = [nn.Sequential(nn.Conv2d(in_channels, 32, 3, 2, 1, bias=False), _group_norm(32),
                                                 nn.SiLU())]
        total = sum(stage[-1] for stage in _B0_STAGES)
        index = 0
        for expand, kernel, stride, c_in, c_out, blocks in _B0_STAGES:
            stage = []
            for b in range(blocks):
                stage.append(_MBConv(c_in if b == 0 else c_out, c_out, expand, kernel, stride if b == 0 else 1,
                                     drop_path * index / total))
                index += 1
            layers.append(nn.Sequential(*stage))
        layers.append(nn.Sequential(nn.Conv2d(320, 1280, 1, bias=False), _group_norm(1280), nn.SiLU()))
        self.features = nn.Sequential(*layers)
        self.proj = nn.Linear(1280, out_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.proj(self.features(x).mean((2, 3)))


def _sinusoidal_table(length: int, dim: int) -> torch.Tensor:
    position = torch.arange(length, dtype=torch.float32)[:, None]
    freqs = torch.exp(torch.arange(0, dim, 2, dtype=torch.float32) * (-math.log(10000.0) / dim))
    table = torch.zeros(length, dim)
    table[:, 0::2] = torch.sin(position * freqs)
    table[:, 1::2] = torch.cos(position * freqs[: dim // 2])
    return table


def images_to_float(images: torch.Tensor) -> torch.Tensor:
    """uint8 ``(..., S, S, 3)`` -> float ``(..., 3, S, S)`` in ``[-1, 1]``."""
    return images.movedim(-1, -3).to(torch.float32) / 127.5 - 1.0


class ImageNavEncoder(nn.Module):
    """Observation and goal encoders, fusion transformer and temporal-distance head (see the module docstring)."""

    def __init__(self, cfg: ImageNavEncoderFields):
        super().__init__()
        self.cfg = cfg
        d = cfg.token_dim

        def make(in_channels: int) -> nn.Module:
            if cfg.encoder == "small":
                return SmallConvEncoder(in_channels, cfg.small_channels, cfg.image_size, d)
            return EfficientNetB0Encoder(in_channels, d, cfg.drop_path)

        self.obs_encoder = make(3)
        self.goal_encoder = make(6)
        self.num_tokens = cfg.context_size + 2
        self.register_buffer("pos_encoding", _sinusoidal_table(self.num_tokens, d), persistent=False)
        layer = nn.TransformerEncoderLayer(d, cfg.n_heads, cfg.ff_mult * d, cfg.dropout, activation="gelu",
                                           batch_first=True, norm_first=True)
        self.transformer = nn.TransformerEncoder(layer, cfg.n_layers, enable_nested_tensor=False)
        self.dist_head = nn.Sequential(nn.Linear(d, d // 4), nn.ReLU(), nn.Linear(d // 4, 16), nn.ReLU(),
                                       nn.Linear(16, 1))

    def obs_tokens(self, frames: torch.Tensor) -> torch.Tensor:
        """float frames ``(B, context_size + 1, 3, S, S)`` (oldest first, current last) -> ``(B, T, d)``."""
        batch, steps = frames.shape[:2]
        return self.obs_encoder(frames.flatten(0, 1)).reshape(batch, steps, -1)

    def goal_token(self, current: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """float current and goal frames ``(B, 3, S, S)`` -> goal token ``(B, 1, d)``."""
        return self.goal_encoder(torch.cat([current, goal], dim=1))[:, None]

    def fuse(self, obs_tokens: torch.Tensor, goal_token: torch.Tensor, goal_mask: torch.Tensor) -> torch.Tensor:
        """Tokens and a ``(B,)`` bool goal mask (True = goal hidden) -> C ``(B, d)``."""
        tokens = torch.cat([obs_tokens, goal_token], dim=1) + self.pos_encoding.to(obs_tokens.dtype)
        batch = tokens.shape[0]
        padding = torch.zeros(batch, self.num_tokens, dtype=torch.bool, device=tokens.device)
        padding[:, -1] = goal_mask
        out = self.transformer(tokens, src_key_padding_mask=padding)
        keep = ~padding
        # where(), not a product: the masked goal token's output never enters C, not even as 0 * value
        pooled = torch.where(keep[..., None], out, torch.zeros((), dtype=out.dtype)).sum(1)
        return pooled / keep.sum(1, keepdim=True).to(out.dtype)

    def forward(self, frames_u8: torch.Tensor, goal_u8: torch.Tensor | None, goal_mask: torch.Tensor) -> torch.Tensor:
        """uint8 frames ``(B, T, S, S, 3)`` and goal ``(B, S, S, 3)`` (None: fully masked) -> C ``(B, d)``."""
        frames = images_to_float(frames_u8).to(self.pos_encoding.dtype)
        obs = self.obs_tokens(frames)
        if goal_u8 is None:
            goal = torch.zeros(obs.shape[0], 1, obs.shape[2], dtype=obs.dtype, device=obs.device)
        else:
            goal = self.goal_token(frames[:, -1], images_to_float(goal_u8).to(frames.dtype))
        return self.fuse(obs, goal, goal_mask)

    def distance(self, cond: torch.Tensor) -> torch.Tensor:
        """C ``(B, d)`` -> predicted temporal distance ``(B,)`` in env steps."""
        return self.dist_head(cond)[:, 0]


# ---------------------------------------------------------------------------------------------------------- shared
def _as_uint8_tensor(value: Any, name: str) -> torch.Tensor:
    if isinstance(value, np.ndarray):
        if value.dtype != np.uint8:
            raise ValueError(f"{name} must be uint8 RGB (0..255), got dtype {value.dtype}")
        return torch.from_numpy(np.ascontiguousarray(value))
    if isinstance(value, torch.Tensor):
        if value.dtype != torch.uint8:
            raise ValueError(f"{name} must be uint8 RGB (0..255), got dtype {value.dtype}")
        return value
    raise ValueError(f"{name} must be a uint8 numpy array or torch tensor, got {type(value).__name__}")


def _check_image_shape(value: torch.Tensor, name: str, expected: tuple[int, ...]) -> None:
    if tuple(value.shape[-len(expected):]) != expected or value.ndim < len(expected):
        raise ValueError(f"{name} must end in shape {expected} (uint8 RGB), got {tuple(value.shape)}")


class _ImageNavCommon:
    """Observation handling shared by the diffusion and the regression policy."""

    config: ImageNavEncoderFields
    vision: ImageNavEncoder
    explore: bool

    @property
    def obs_keys(self) -> tuple[str, ...]:
        keys = ("image", "context")
        return keys if self.explore else (*keys, self.config.goal_key)

    @property
    def obs_shapes(self) -> dict[str, tuple[int, ...]]:
        s = self.config.image_size
        shapes = {"image": (s, s, 3), "context": (self.config.context_size, s, s, 3)}
        if not self.explore:
            shapes[self.config.goal_key] = (s, s, 3)
        return shapes

    def _frames_and_goal(self, obs: Mapping[str, Any], batch_dims: int
                         ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """uint8 frames ``(B, T, S, S, 3)`` and goal ``(B, S, S, 3)`` (or None) from obs with ``batch_dims``
        leading dims before each step's shape (1: ``(B, ...)``; 2: ``(B, n_obs_steps=1, ...)``)."""
        shapes = self.obs_shapes
        values = {}
        for key in self.obs_keys:
            if key not in obs:
                raise ValueError(f"observation lacks key {key!r}; expected {self.obs_keys}")
            value = _as_uint8_tensor(obs[key], f"observation {key!r}")
            if value.ndim != batch_dims + len(shapes[key]) or tuple(value.shape[batch_dims:]) != shapes[key]:
                raise ValueError(f"observation {key!r} must have shape {'(B, 1, ' if batch_dims == 2 else '(B, '}"
                                 f"{', '.join(map(str, shapes[key]))}) uint8, got {tuple(value.shape)}")
            values[key] = value.reshape(value.shape[0], *shapes[key]) if batch_dims == 2 else value
        frames = torch.cat([values["context"], values["image"][:, None]], dim=1)
        goal = None if self.explore else values[self.config.goal_key]
        return frames, goal

    def _goal_mask(self, batch: int) -> torch.Tensor:
        return torch.full((batch,), bool(self.explore), dtype=torch.bool)

    @torch.no_grad()
    def predict_distance(self, obs_batch: Mapping[str, Any], goal_images: Any) -> np.ndarray:
        """Predicted temporal distance (env steps) from observation(s) to each of ``M`` goal images.

        Args:
            obs_batch: ``{"image": (S, S, 3), "context": (T, S, S, 3)}`` uint8 (one observation) or the same
                with a leading batch dim ``N``; other keys are ignored.
            goal_images: ``(M, S, S, 3)`` uint8 (e.g. topological node images).

        Returns:
            ``(M,)`` for one observation, ``(N, M)`` for a batch (float64).
        """
        s = self.config.image_size
        goals = _as_uint8_tensor(np.asarray(goal_images) if not isinstance(goal_images, torch.Tensor)
                                 else goal_images, "goal_images")
        if goals.ndim == 3:
            goals = goals[None]
        _check_image_shape(goals, "goal_images", (s, s, 3))
        if goals.ndim != 4:
            raise ValueError(f"goal_images must be (M, {s}, {s}, 3), got {tuple(goals.shape)}")
        image = _as_uint8_tensor(obs_batch["image"], "observation 'image'")
        single = image.ndim == 3
        sub = {"image": obs_batch["image"], "context": obs_batch["context"]}
        if single:
            sub = {k: np.asarray(v)[None] if not isinstance(v, torch.Tensor) else v[None] for k, v in sub.items()}
        was_explore, self.explore = self.explore, True  # the goal comes from goal_images
        try:
            frames, _ = self._frames_and_goal(sub, batch_dims=1)
        finally:
            self.explore = was_explore
        vision = self.vision
        dtype = vision.pos_encoding.dtype
        frames_f = images_to_float(frames).to(dtype)
        n, m = frames_f.shape[0], goals.shape[0]
        obs_tokens = vision.obs_tokens(frames_f)  # (N, T, d), computed once per observation
        current = frames_f[:, -1].repeat_interleave(m, 0)
        goal_f = images_to_float(goals).to(dtype).repeat(n, 1, 1, 1)
        goal_token = vision.goal_token(current, goal_f)
        cond = vision.fuse(obs_tokens.repeat_interleave(m, 0), goal_token, torch.zeros(n * m, dtype=torch.bool))
        dist = vision.distance(cond).reshape(n, m).double().cpu().numpy()
        return dist[0] if single else dist

    def _normalised_to_positions(self, deltas: torch.Tensor) -> torch.Tensor:
        return torch.cumsum(deltas * self.config.waypoint_spacing, dim=-2)

    def _positions_to_normalised(self, positions: torch.Tensor) -> torch.Tensor:
        previous = torch.cat([torch.zeros_like(positions[..., :1, :]), positions[..., :-1, :]], dim=-2)
        return (positions - previous) / self.config.waypoint_spacing

    def waypoint_action(self, positions: torch.Tensor) -> torch.Tensor:
        """Waypoint positions ``(B, H, 2)`` (metres) -> the env action ``(B, 2)``, clipped to ``[-1, 1]`` m.

        Waypoint ``waypoint_index``, or, if that one is closer than ``min_waypoint_distance`` to the robot, the first
        later waypoint that is not (a turn in place leaves the first waypoints at the robot: the env's controller
        would stand still on them, and replanning from the same view would stand still again); if none is, waypoint
        ``waypoint_index`` after all (the chunk says: stay).
        """
        index = self.config.waypoint_index
        far = positions.norm(dim=-1) >= self.config.min_waypoint_distance  # (B, H)
        far[:, :index] = False
        first = torch.where(far.any(1), far.to(torch.int64).argmax(1), torch.full_like(far[:, 0], index,
                                                                                      dtype=torch.int64))
        return positions[torch.arange(positions.shape[0]), first].clamp(-1.0, 1.0)


# ---------------------------------------------------------------------------------------------------------- diffusion
@register_policy_kind
class ImageNavDiffusionPolicy(_ImageNavCommon, NativePolicy):
    """NoMaD-style diffusion navigation policy (see the module docstring).

    The condition C that FDS differentiates is the fused, mean-pooled transformer output ``(B, token_dim)``.
    """

    kind: ClassVar[str] = "imagenav"
    config_class = ImageNavPolicyConfig

    def __init__(self, config: ImageNavPolicyConfig):
        nn.Module.__init__(self)
        if isinstance(config, Mapping):
            config = ImageNavPolicyConfig(**config)
        config._check()
        self.config = config
        self.horizon = config.horizon
        self.action_dim = 2
        self.n_obs_steps = 1
        self.n_action_steps = 1
        self.scheduler_config = dict(config.scheduler)
        self.explore = False
        self.vision = ImageNavEncoder(config)
        unet_cfg = UNet1DConfig.from_dict({**config.unet, "input_dim": 2, "global_cond_dim": config.token_dim})
        self.model = ConditionalUnet1D(unet_cfg)
        # abar_t of the training schedule, for prediction="sample" (not saved: it follows from the config)
        self.register_buffer("alphas_cumprod", self.scheduler.alphas_cumprod.detach().clone(), persistent=False)

    def sampler_defaults(self) -> dict[str, Any]:
        """``FPGConfig`` settings of the policy's own sampler (NoMaD: DDIM, 4 steps)."""
        return {"num_inference_steps": self.config.num_inference_steps,
                "scheduler": self.config.inference_scheduler}

    def normalize_action(self, actions: torch.Tensor) -> torch.Tensor:
        """Waypoint positions (metres, robot frame) -> deltas / ``waypoint_spacing`` (not clipped)."""
        return self._positions_to_normalised(actions)

    def unnormalize_action(self, actions: torch.Tensor) -> torch.Tensor:
        """Normalised deltas -> waypoint positions in metres (cumulative sum)."""
        return self._normalised_to_positions(actions)

    def encode(self, obs_history: ObsHistory, goal_mask: torch.Tensor | None = None) -> torch.Tensor:
        """``{"image": (B, 1, S, S, 3), "context": (B, 1, T, S, S, 3), goal_key: (B, 1, S, S, 3)}`` uint8 -> C.

        ``goal_mask`` ``(B,)`` bool hides the goal per row (True = explore); default: all hidden iff
        ``self.explore``.
        """
        for key in self.obs_keys:
            if key in obs_history and isinstance(obs_history[key], torch.Tensor) and obs_history[key].ndim >= 2 \
                    and obs_history[key].shape[1] != self.n_obs_steps:
                raise ValueError(f"obs_history[{key!r}] must be (B, n_obs_steps=1, ...), "
                                 f"got {tuple(obs_history[key].shape)}")
        frames, goal = self._frames_and_goal(obs_history, batch_dims=2)
        mask = self._goal_mask(frames.shape[0]) if goal_mask is None else goal_mask.to(torch.bool)
        return self.vision(frames, goal, mask)

    def predict_eps(self, noisy_actions: torch.Tensor, timesteps: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        """The noise prediction ``(B, H, 2)`` at ``noisy_actions`` (what the sampler and FDS use).

        With ``prediction = "sample"`` the U-Net's clean-chunk estimate ``x0_hat`` is turned into the noise it
        implies, ``(x_t - sqrt(abar_t) x0_hat) / sqrt(1 - abar_t)`` (differentiable, so FDS is unchanged in form).
        The head weight ``W`` (:attr:`head_weight`) then maps the head input to ``x0_hat``, so the noise's
        dependence on it is ``-sqrt(abar_t / (1 - abar_t)) W``: FPG-OPS' normal ``W W^T eps`` has the right direction
        at every step (a per-step scalar away), and its lifted step ``W W^T u`` a per-step length factor.
        """
        output = self.model(noisy_actions, timesteps, global_cond=cond)
        if self.config.prediction == "epsilon":
            return output
        abar = self._abar(timesteps, noisy_actions)
        return (noisy_actions - abar.sqrt() * output) / (1.0 - abar).sqrt()

    def _abar(self, timesteps: torch.Tensor | int, like: torch.Tensor) -> torch.Tensor:
        """``abar_t`` as ``(B or 1, 1, 1)`` in ``like``'s dtype and device."""
        steps = torch.as_tensor(timesteps, device=self.alphas_cumprod.device).to(torch.long).reshape(-1)
        return self.alphas_cumprod[steps].to(device=like.device, dtype=like.dtype).reshape(-1, 1, 1)

    def distance_from_cond(self, cond: torch.Tensor) -> torch.Tensor:
        """Temporal distance head on C: ``(B,)`` env steps."""
        return self.vision.distance(cond)

    def to_env_actions(self, chunk: torch.Tensor, obs_history: ObsHistory) -> torch.Tensor:
        """Waypoint positions ``(B, H, 2)`` -> ``(B, 1, 2)``: the one waypoint the env tracks this step."""
        return self.waypoint_action(chunk)[:, None]


def imagenav_sampler_config(policy: ImageNavDiffusionPolicy | None = None, **overrides: Any):
    """An :class:`~fpg_gym.wrappers.sampler.FPGConfig` with NoMaD's inference settings.

    K = 8 candidates, the policy's scheduler (DDIM, 4 steps by default) with ``"trailing"`` timestep spacing
    (:data:`~fpg_gym.tasks.imagenav.settings.TIMESTEP_SPACING`: the first step at the noisiest training timestep),
    ``tail_steps`` = all steps, blending ``"first"`` (NoMaD executes its first sample); any field can be
    overridden, e.g. ``method="fpg-ops"``, ``blending="weighted"``, ``num_inference_steps=10``,
    ``timestep_spacing="leading"`` (diffusers' default, the ImageNav tables before the spacing probe).
    """
    from fpg_gym.tasks.imagenav.settings import TIMESTEP_SPACING
    from fpg_gym.wrappers.sampler import FPGConfig

    defaults = policy.sampler_defaults() if policy is not None else {"num_inference_steps": 4, "scheduler": "ddim"}
    settings: dict[str, Any] = {"method": "none", "num_candidates": 8, "blending": "first",
                                "timestep_spacing": TIMESTEP_SPACING, **defaults}
    settings.update(overrides)
    settings.setdefault("tail_steps", settings["num_inference_steps"])
    settings["tail_steps"] = min(settings["tail_steps"], settings["num_inference_steps"])
    return FPGConfig(**settings)


# ---------------------------------------------------------------------------------------------------------- regression
@register_policy_kind
class ImageNavRegressionPolicy(_ImageNavCommon, nn.Module):
    """ViNT-style baseline: the same encoder, an MLP regressing ``horizon`` normalised waypoint deltas.

    Saved and loaded like a native policy (``load_policy`` returns it); it is not a diffusion adapter, so drive
    it with :class:`ImageNavRegressionAgent`, not ``FPGPolicyWrapper``.
    """

    kind: ClassVar[str] = "imagenav_regression"
    config_class = ImageNavRegressionConfig
    save = NativePolicy.save
    from_config_dict = classmethod(NativePolicy.from_config_dict.__func__)

    def __init__(self, config: ImageNavRegressionConfig):
        nn.Module.__init__(self)
        if isinstance(config, Mapping):
            config = ImageNavRegressionConfig(**config)
        config._check()
        self.config = config
        self.horizon = config.horizon
        self.action_dim = 2
        self.explore = False
        self.vision = ImageNavEncoder(config)
        d = config.token_dim
        self.head = nn.Sequential(nn.Linear(d, config.head_hidden), nn.GELU(),
                                  nn.Linear(config.head_hidden, config.head_hidden), nn.GELU(),
                                  nn.Linear(config.head_hidden, config.horizon * 2))

    def encode(self, frames_u8: torch.Tensor, goal_u8: torch.Tensor | None,
               goal_mask: torch.Tensor | None = None) -> torch.Tensor:
        mask = self._goal_mask(frames_u8.shape[0]) if goal_mask is None else goal_mask
        return self.vision(frames_u8, goal_u8, mask)

    def forward(self, frames_u8: torch.Tensor, goal_u8: torch.Tensor | None,
                goal_mask: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """uint8 frames ``(B, T, S, S, 3)``, goal ``(B, S, S, 3)`` -> (normalised deltas ``(B, H, 2)``,
        distance ``(B,)``)."""
        cond = self.encode(frames_u8, goal_u8, goal_mask)
        return self.head(cond).reshape(-1, self.horizon, 2), self.vision.distance(cond)

    @torch.no_grad()
    def predict_waypoints(self, obs: Mapping[str, Any]) -> torch.Tensor:
        """Batched observation dict (each value ``(B, ...)``) -> waypoint positions ``(B, H, 2)`` in metres."""
        frames, goal = self._frames_and_goal(obs, batch_dims=1)
        deltas, _ = self(frames, goal)
        return self._normalised_to_positions(deltas.clamp(-1.0, 1.0))


class ImageNavRegressionAgent:
    """SB3-style agent around an :class:`ImageNavRegressionPolicy`: ``predict(obs) -> (waypoint actions, state)``.

    Accepts one observation (``image`` ``(S, S, 3)``) or a batch (``(n_envs, S, S, 3)``); the action is waypoint
    ``waypoint_index`` of the regressed chunk (robot frame, metres, clipped to ``[-1, 1]``), replanned every step.
    """

    def __init__(self, policy: ImageNavRegressionPolicy):
        if not isinstance(policy, ImageNavRegressionPolicy):
            raise ValueError(f"policy must be an ImageNavRegressionPolicy, got {type(policy).__name__}")
        self.policy = policy.eval()
        self.last_waypoints: np.ndarray | None = None

    def reset(self, n_envs: int | None = None) -> None:
        self.last_waypoints = None

    def act(self, obs: Mapping[str, Any], info: Mapping[str, Any] | None = None) -> np.ndarray:
        return self.predict(obs)[0]

    def predict(self, observation: Mapping[str, Any], state: Any = None, episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        if not isinstance(observation, Mapping):
            raise ValueError(f"observation must be a dict with keys {self.policy.obs_keys}, "
                             f"got {type(observation).__name__}")
        missing = [k for k in self.policy.obs_keys if k not in observation]
        if missing:
            raise ValueError(f"observation lacks keys {missing}; got {list(observation)}")
        s = self.policy.config.image_size
        image = np.asarray(observation["image"])
        single = image.ndim == 3
        if image.ndim not in (3, 4) or tuple(image.shape[-3:]) != (s, s, 3):
            raise ValueError(f"observation 'image' must have shape ({s}, {s}, 3) or (n_envs, {s}, {s}, 3), "
                             f"got {image.shape}")
        obs = {k: np.asarray(observation[k]) for k in self.policy.obs_keys}
        if single:
            obs = {k: v[None] for k, v in obs.items()}
        positions = self.policy.predict_waypoints(obs)
        self.last_waypoints = positions.double().numpy()
        actions = self.policy.waypoint_action(positions).numpy().astype(np.float32)
        return (actions[0] if single else actions), state
