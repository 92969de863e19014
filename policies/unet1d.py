"""Conditional 1-D U-Net noise predictor.

Module and parameter names follow Diffusion Policy's ``ConditionalUnet1D``
(``diffusion_step_encoder``, ``down_modules``, ``mid_modules``, ``up_modules``,
``final_conv``, blocks with ``blocks.{0,1}.block.{0,1}`` and ``cond_encoder.1``),
so a Diffusion Policy / LeRobot state dict maps onto it key for key.

The last layer, ``final_conv[1]``, is a 1x1 ``Conv1d``: the noise prediction is
``eps[:, :, i] = W_c @ h[:, :, i] + b`` per time step ``i``, with ``h`` the output
of ``final_conv[0]``. FPG-OPS uses exactly this structure (``W_c`` is
``action_dim x C_h``; the block-diagonal ``W`` is never formed).

Optionally (``token_dim > 0``) every down/up stage ends with a cross-attention
layer from the trajectory features to a set of condition tokens (the Maze2D
planner attends to map tokens this way).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import torch
from torch import nn


@dataclass
class UNet1DConfig:
    """Architecture of :class:`ConditionalUnet1D` (names as in Diffusion Policy)."""

    input_dim: int = 2
    global_cond_dim: int = 0
    local_cond_dim: int = 0
    diffusion_step_embed_dim: int = 256
    down_dims: tuple[int, ...] = (256, 512, 1024)
    kernel_size: int = 5
    n_groups: int = 8
    cond_predict_scale: bool = True
    token_dim: int = 0
    n_heads: int = 4
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["down_dims"] = list(self.down_dims)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> UNet1DConfig:
        known = set(cls.__dataclass_fields__)
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"unknown UNet1DConfig keys {sorted(unknown)}; expected a subset of {sorted(known)}")
        d = dict(d)
        if "down_dims" in d:
            d["down_dims"] = tuple(int(x) for x in d["down_dims"])
        return cls(**d)


class SinusoidalPosEmb(nn.Module):
    def __init__(self, dim: int):
        super().__init__()
        self.dim = dim

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # x: (B,) diffusion steps, floating point (the caller casts to the model's dtype)
        half_dim = self.dim // 2
        scale = math.log(10000) / (half_dim - 1)
        freqs = torch.exp(torch.arange(half_dim, device=x.device, dtype=x.dtype) * -scale)
        args = x[:, None] * freqs[None, :]
        return torch.cat((args.sin(), args.cos()), dim=-1)


class Downsample1d(nn.Module):
    def __init__(self, dim: int):
        super().__init__()
        self.conv = nn.Conv1d(dim, dim, 3, 2, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(x)


class Upsample1d(nn.Module):
    def __init__(self, dim: int):
        super().__init__()
        self.conv = nn.ConvTranspose1d(dim, dim, 4, 2, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(x)


class Conv1dBlock(nn.Module):
    """Conv1d -> GroupNorm -> Mish."""

    def __init__(self, inp_channels: int, out_channels: int, kernel_size: int, n_groups: int = 8):
        super().__init__()
        self.block = nn.Sequential(
            nn.Conv1d(inp_channels, out_channels, kernel_size, padding=kernel_size // 2),
            nn.GroupNorm(n_groups, out_channels),
            nn.Mish(),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.block(x)


class ConditionalResidualBlock1D(nn.Module):
    """Two conv blocks with FiLM conditioning (per-channel scale and bias) in between."""

    def __init__(
        self,
        in_channels: int,
        out_channels: int,
        cond_dim: int,
        kernel_size: int = 3,
        n_groups: int = 8,
        cond_predict_scale: bool = False,
    ):
        super().__init__()
        self.blocks = nn.ModuleList(
            [
                Conv1dBlock(in_channels, out_channels, kernel_size, n_groups=n_groups),
                Conv1dBlock(out_channels, out_channels, kernel_size, n_groups=n_groups),
            ]
        )
        cond_channels = out_channels * 2 if cond_predict_scale else out_channels
        self.cond_predict_scale = cond_predict_scale
        self.out_channels = out_channels
        # Diffusion Policy's third entry, einops' Rearrange (B, C) -> (B, C, 1), has no parameters: forward
        # unsqueezes instead (one module call less per block; the state-dict keys are the same)
        self.cond_encoder = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, cond_channels))
        self.residual_conv = (
            nn.Conv1d(in_channels, out_channels, 1) if in_channels != out_channels else nn.Identity()
        )

    def forward(self, x: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        # x: (B, in_channels, H), cond: (B, cond_dim)
        first, second = self.blocks
        out = first(x)
        embed = self.cond_encoder(cond).unsqueeze(-1)  # (B, cond_channels, 1)
        if self.cond_predict_scale:
            scale, bias = embed[:, : self.out_channels], embed[:, self.out_channels :]
            out = scale * out + bias
        else:
            out = out + embed
        out = second(out)
        return out + self.residual_conv(x)


class TokenCrossAttention(nn.Module):
    """Residual multi-head cross-attention from trajectory features ``(B, C, H)`` to tokens ``(B, N, D)``.

    Written out (no fused kernel) so that it is twice differentiable, which the exact
    Fisher normal (double back-propagation) needs.
    """

    def __init__(self, channels: int, token_dim: int, n_heads: int):
        super().__init__()
        self.n_heads = n_heads if channels % n_heads == 0 else 1
        self.norm = nn.GroupNorm(1, channels)
        self.to_q = nn.Linear(channels, channels)
        self.to_kv = nn.Linear(token_dim, 2 * channels)
        self.out = nn.Linear(channels, channels)

    def forward(self, x: torch.Tensor, tokens: torch.Tensor) -> torch.Tensor:
        batch, channels, horizon = x.shape
        heads, head_dim = self.n_heads, channels // self.n_heads
        query = self.to_q(self.norm(x).transpose(1, 2))  # (B, H, C)
        key, value = self.to_kv(tokens).chunk(2, dim=-1)  # (B, N, C) each

        def split(t: torch.Tensor) -> torch.Tensor:  # (B, L, C) -> (B, heads, L, head_dim)
            return t.reshape(batch, -1, heads, head_dim).transpose(1, 2)

        scores = split(query) @ split(key).transpose(-1, -2) / head_dim**0.5  # (B, heads, H, N)
        attended = (scores.softmax(dim=-1) @ split(value)).transpose(1, 2).reshape(batch, horizon, channels)
        return x + self.out(attended).transpose(1, 2)


class ConditionalUnet1D(nn.Module):
    """Noise predictor ``eps(noisy_actions, timestep, global_cond[, tokens])``.

    Args of :meth:`forward`:
        sample: noisy action chunk ``(B, H, input_dim)``.
        timestep: ``(B,)`` or scalar diffusion step.
        global_cond: ``(B, global_cond_dim)`` FiLM conditioning vector.
        tokens: ``(B, N, token_dim)`` condition tokens for cross-attention (only if
            ``config.token_dim > 0``).
        local_cond: ``(B, H, local_cond_dim)`` per-step condition (only if ``local_cond_dim > 0``).
    Returns ``(B, H, input_dim)``.
    """

    def __init__(self, config: UNet1DConfig):
        super().__init__()
        self.config = config
        all_dims = [config.input_dim, *config.down_dims]
        start_dim = config.down_dims[0]
        dsed = config.diffusion_step_embed_dim
        self.diffusion_step_encoder = nn.Sequential(
            SinusoidalPosEmb(dsed), nn.Linear(dsed, dsed * 4), nn.Mish(), nn.Linear(dsed * 4, dsed)
        )
        cond_dim = dsed + config.global_cond_dim
        in_out = list(zip(all_dims[:-1], all_dims[1:], strict=True))
        k, g, cps = config.kernel_size, config.n_groups, config.cond_predict_scale

        def block(i: int, o: int) -> ConditionalResidualBlock1D:
            return ConditionalResidualBlock1D(i, o, cond_dim, k, g, cps)

        if config.local_cond_dim > 0:
            # as in Diffusion Policy: two blocks over the per-step local condition; the first
            # output is added after the first down block (Diffusion Policy never uses the second)
            self.local_cond_encoder = nn.ModuleList(
                [block(config.local_cond_dim, start_dim), block(config.local_cond_dim, start_dim)]
            )

        mid_dim = all_dims[-1]
        self.mid_modules = nn.ModuleList([block(mid_dim, mid_dim), block(mid_dim, mid_dim)])
        self.down_modules = nn.ModuleList()
        for ind, (dim_in, dim_out) in enumerate(in_out):
            is_last = ind >= len(in_out) - 1
            self.down_modules.append(
                nn.ModuleList(
                    [block(dim_in, dim_out), block(dim_out, dim_out),
                     Downsample1d(dim_out) if not is_last else nn.Identity()]
                )
            )
        self.up_modules = nn.ModuleList()
        for ind, (dim_in, dim_out) in enumerate(reversed(in_out[1:])):
            is_last = ind >= len(in_out) - 1
            self.up_modules.append(
                nn.ModuleList(
                    [block(dim_out * 2, dim_in), block(dim_in, dim_in),
                     Upsample1d(dim_in) if not is_last else nn.Identity()]
                )
            )
        self.final_conv = nn.Sequential(
            # Diffusion Policy builds this block with the default 8 groups whatever n_groups says
            Conv1dBlock(start_dim, start_dim, kernel_size=k),
            nn.Conv1d(start_dim, config.input_dim, 1),
        )
        if config.token_dim > 0:
            self.down_attn = nn.ModuleList(
                [TokenCrossAttention(o, config.token_dim, config.n_heads) for _, o in in_out]
            )
            self.up_attn = nn.ModuleList(
                [TokenCrossAttention(i, config.token_dim, config.n_heads)
                 for i, _ in reversed(in_out[1:])]
            )
        self.downsample_factor = 2 ** (len(config.down_dims) - 1)

    @property
    def head(self) -> nn.Conv1d:
        """The final 1x1 convolution ``eps = W_c h + b`` (FPG-OPS)."""
        return self.final_conv[1]

    def forward(
        self,
        sample: torch.Tensor,
        timestep: torch.Tensor | int,
        global_cond: torch.Tensor | None = None,
        tokens: torch.Tensor | None = None,
        local_cond: torch.Tensor | None = None,
    ) -> torch.Tensor:
        if sample.ndim != 3 or sample.shape[-1] != self.config.input_dim:
            raise ValueError(
                f"sample must be (B, H, {self.config.input_dim}), got {tuple(sample.shape)}"
            )
        if sample.shape[1] % self.downsample_factor != 0:
            raise ValueError(
                f"horizon {sample.shape[1]} must be divisible by {self.downsample_factor} "
                f"for down_dims={self.config.down_dims}"
            )
        x = sample.moveaxis(-1, -2)  # (B, input_dim, H)
        batch = x.shape[0]
        timesteps = torch.as_tensor(timestep, device=x.device)
        if timesteps.ndim == 0:
            timesteps = timesteps[None]
        timesteps = timesteps.expand(batch)
        global_feature = self.diffusion_step_encoder(timesteps.to(x.dtype))
        if self.config.global_cond_dim > 0:
            if global_cond is None or global_cond.shape != (batch, self.config.global_cond_dim):
                got = None if global_cond is None else tuple(global_cond.shape)
                raise ValueError(
                    f"global_cond must be ({batch}, {self.config.global_cond_dim}), got {got}"
                )
            global_feature = torch.cat([global_feature, global_cond], dim=-1)
        use_tokens = self.config.token_dim > 0
        if use_tokens and (tokens is None or tokens.ndim != 3 or tokens.shape[-1] != self.config.token_dim):
            got = None if tokens is None else tuple(tokens.shape)
            raise ValueError(f"tokens must be (B, N, {self.config.token_dim}), got {got}")

        local_feature = None
        if self.config.local_cond_dim > 0:
            expected = (batch, sample.shape[1], self.config.local_cond_dim)
            if local_cond is None or tuple(local_cond.shape) != expected:
                got = None if local_cond is None else tuple(local_cond.shape)
                raise ValueError(f"local_cond must be {expected}, got {got}")
            local_feature = self.local_cond_encoder[0](local_cond.moveaxis(-1, -2), global_feature)

        skips = []
        for idx, (resnet, resnet2, downsample) in enumerate(self.down_modules):
            x = resnet(x, global_feature)
            if idx == 0 and local_feature is not None:
                x = x + local_feature
            x = resnet2(x, global_feature)
            if use_tokens:
                x = self.down_attn[idx](x, tokens)
            skips.append(x)
            x = downsample(x)
        for mid_module in self.mid_modules:
            x = mid_module(x, global_feature)
        for idx, (resnet, resnet2, upsample) in enumerate(self.up_modules):
            x = torch.cat((x, skips.pop()), dim=1)
            x = resnet(x, global_feature)
            x = resnet2(x, global_feature)
            if use_tokens:
                x = self.up_attn[idx](x, tokens)
            x = upsample(x)
        x = self.final_conv(x)
        return x.moveaxis(-1, -2)
