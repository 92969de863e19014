"""The Maze2D diffusion planner (paper appendix "Maze2D policy").

A conditional DDPM noise predictor over a start-to-goal waypoint trajectory
``(H, 2)`` in the normalised workspace ``[-1, 1]^2``:

* a spatial map encoder (a small CNN, not the paper's ResNet-18: 2 CPU cores)
  turns the ``G x G`` occupancy grid (plus two coordinate channels) into
  ``(G/8)^2`` spatial tokens; their mean, projected, plus the start and goal
  coordinates form the global FiLM vector;
* a :class:`~fpg_gym.policies.unet1d.ConditionalUnet1D` with cross-attention from
  trajectory features to the map tokens at every stage; the last hidden feature map
  before the 1x1 head is what FPG-OPS uses;
* start and goal are inpainted (fixed) at every reverse step.

With ``local_dim > 0`` (the shipped checkpoint) the encoder also gives a dense
``G/2 x G/2`` feature map that is sampled under every noisy waypoint and
fed to the U-Net as Diffusion Policy's per-step ``local_cond``: each waypoint sees the
map where it is, which the planner learns far faster than from attention alone.

How the grids are read (``feature_sampling``):

* ``"bspline"`` (the default): the cubic B-spline of the grid values,
  ``f(u) = sum_k w_k(t) g[i + k]`` for ``k = -1..2``, ``u = i + t`` the continuous cell index, with
  ``w_-1 = (1-t)^3/6``, ``w_0 = (3t^3 - 6t^2 + 4)/6``, ``w_1 = (-3t^3 + 3t^2 + 3t + 1)/6``,
  ``w_2 = t^3/6`` (tensor product in x and y). It is C2 in the waypoint positions, so the noise
  predictor, and with it the Fisher information ``I_t(a)``, has a Lipschitz gradient in the actions:
  a step orthogonal to the Fisher normal changes ``I_t`` at second order (``docs/fisher_normal.md``).
* ``"bilinear"``: ``grid_sample`` bilinear, cell-centred. Continuous but with a kink wherever a
  waypoint crosses a cell-centre line, so the drift of an orthogonal step stays first order there.
  Configs written before ``feature_sampling`` existed mean this (see
  :meth:`Maze2DPlanner.from_config_dict`).

With ``segment_features`` every waypoint also sees the grids at the midpoint of its segment to the
next waypoint (the last waypoint: at itself). Collisions are scored along the segments, and an
unguided plan cuts a corner between two clear waypoints; the midpoint is where it shows.

The condition tensor C that FDS differentiates is
``[tokens.flatten(), local_map.flatten(), start, goal]``: the map features and the
endpoints, everything the noise predictor sees of the observation.

Observation keys: ``map`` ``(G, G)`` occupancy, ``observation`` (agent position
first), ``desired_goal`` ``(2,)``. :meth:`Maze2DPlanner.to_env_actions` turns a
planned trajectory into ``fpg/Maze2D-v0`` displacement actions by pursuing the
waypoints at the env's ``max_step`` per step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from fpg_gym.policies.adapter import Inpainting, ObsHistory
from fpg_gym.policies.native import DEFAULT_SCHEDULER, AffineNormalizer, NativePolicy, register_policy_kind
from fpg_gym.policies.unet1d import ConditionalUnet1D, UNet1DConfig


@dataclass
class Maze2DPolicyConfig:
    horizon: int = 32
    map_size: int = 64
    encoder_channels: tuple[int, ...] = (16, 32, 32)
    token_dim: int = 32
    global_dim: int = 64
    env_max_step: float = 0.05
    n_action_steps: int = 8
    local_dim: int = 16
    tsdf_features: bool = True
    tsdf_truncation: float = 0.2
    feature_sampling: str = "bspline"
    segment_features: bool = True
    unet: dict = field(
        default_factory=lambda: {"down_dims": (32, 64, 128), "diffusion_step_embed_dim": 32,
                                 "kernel_size": 5, "n_groups": 8, "n_heads": 4}
    )
    scheduler: dict = field(default_factory=lambda: dict(DEFAULT_SCHEDULER))


FEATURE_SAMPLING_MODES = ("bspline", "bilinear")


def _bspline_weights(t: torch.Tensor) -> torch.Tensor:
    """Cubic B-spline weights for the taps ``-1, 0, 1, 2`` at fractional offset ``t``: ``(..., 4)``."""
    t2, t3 = t * t, t * t * t
    return torch.stack([(1 - t) ** 3, 3 * t3 - 6 * t2 + 4, -3 * t3 + 3 * t2 + 3 * t + 1, t3], dim=-1) / 6.0


def sample_grid(grid: torch.Tensor, points: torch.Tensor, mode: str = "bspline") -> torch.Tensor:
    """Read a grid covering ``[-1, 1]^2`` at points: ``(B, C, S, S)``, ``(B, N, 2)`` as ``(x, y)`` -> ``(B, N, C)``.

    Cell ``j`` is centred at ``-1 + (2j + 1) / S`` (``align_corners=False``); outside the grid the
    border cells repeat. ``mode`` is ``"bspline"`` (cubic B-spline, C2 in the points, differentiable
    to any order) or ``"bilinear"`` (``F.grid_sample``). See the module docstring.
    """
    if mode not in FEATURE_SAMPLING_MODES:
        raise ValueError(f"mode must be one of {FEATURE_SAMPLING_MODES}, got {mode!r}")
    if grid.ndim != 4 or grid.shape[-1] != grid.shape[-2] or points.ndim != 3 or points.shape[-1] != 2 \
            or points.shape[0] != grid.shape[0]:
        raise ValueError(f"expected grid (B, C, S, S) and points (B, N, 2), got {tuple(grid.shape)} and "
                         f"{tuple(points.shape)}")
    if mode == "bilinear":
        sampled = F.grid_sample(grid, points[:, :, None, :], mode="bilinear", padding_mode="border",
                                align_corners=False)  # (B, C, N, 1)
        return sampled[..., 0].transpose(1, 2)
    batch, channels, side, _ = grid.shape
    index = ((points + 1.0) * side - 1.0) / 2.0  # continuous cell index, (B, N, 2)
    base = torch.floor(index).detach()
    frac = index - base  # (B, N, 2), carries the gradient
    taps = torch.arange(-1, 3, device=grid.device)
    cells = (base.long()[..., None] + taps).clamp(0, side - 1)  # (B, N, 2, 4)
    weights = _bspline_weights(frac)  # (B, N, 2, 4)
    flat = (cells[..., 1, :, None] * side + cells[..., 0, None, :]).flatten(2)  # (B, N, 16): row y, column x
    w2d = (weights[..., 1, :, None] * weights[..., 0, None, :]).flatten(2)  # (B, N, 16)
    values = torch.gather(grid.flatten(2), 2, flat.flatten(1)[:, None, :].expand(-1, channels, -1))
    values = values.reshape(batch, channels, points.shape[1], 16)
    return (values * w2d[:, None]).sum(-1).transpose(1, 2)  # (B, N, C)


class MapEncoder(nn.Module):
    """Occupancy grid ``(B, G, G)`` -> spatial tokens ``(B, (G/2^L)^2, token_dim)``.

    With ``local_dim > 0`` it also returns a dense ``(B, local_dim, G/2, G/2)`` feature map
    (from the first stage) that the planner samples at each waypoint.
    """

    def __init__(self, map_size: int, channels: tuple[int, ...], token_dim: int, local_dim: int = 0,
                 extra_channels: int = 0):
        super().__init__()
        layers: list[nn.Module] = []
        in_ch = 3 + extra_channels  # occupancy, x and y coordinate channels, then any extra (the TSDF)
        for out_ch in channels:
            layers += [nn.Conv2d(in_ch, out_ch, 3, stride=2, padding=1), nn.GroupNorm(8, out_ch), nn.Mish(),
                       nn.Conv2d(out_ch, out_ch, 3, padding=1), nn.GroupNorm(8, out_ch), nn.Mish()]
            in_ch = out_ch
        self.backbone = nn.Sequential(*layers)
        self.proj = nn.Conv2d(in_ch, token_dim, 1)
        side = map_size // 2 ** len(channels)
        if side * 2 ** len(channels) != map_size:
            raise ValueError(f"map_size {map_size} must be divisible by {2 ** len(channels)}")
        self.num_tokens = side * side
        self.pos_embedding = nn.Parameter(torch.zeros(1, self.num_tokens, token_dim))
        coords = torch.linspace(-1 + 1 / map_size, 1 - 1 / map_size, map_size)
        yy, xx = torch.meshgrid(coords, coords, indexing="ij")
        self.register_buffer("coord_channels", torch.stack([xx, yy])[None], persistent=False)
        self.local_dim = local_dim
        if local_dim > 0:
            self.local_proj = nn.Conv2d(channels[0], local_dim, 1)

    def forward(self, occupancy: torch.Tensor, extra: torch.Tensor | None = None
                ) -> tuple[torch.Tensor, torch.Tensor | None]:
        batch = occupancy.shape[0]
        channels = [occupancy[:, None] * 2 - 1, self.coord_channels.expand(batch, -1, -1, -1).to(occupancy)]
        if extra is not None:
            channels.append(extra)
        x = torch.cat(channels, 1)
        local = None
        for index, layer in enumerate(self.backbone):
            x = layer(x)
            if index == 5 and self.local_dim > 0:  # end of the first stage: (B, C0, G/2, G/2)
                local = self.local_proj(x)
        tokens = self.proj(x).flatten(2).transpose(1, 2) + self.pos_embedding  # (B, T, D)
        return tokens, local


@register_policy_kind
class Maze2DPlanner(NativePolicy):
    """Start-to-goal waypoint planner for ``fpg/Maze2D-v0`` (see the module docstring)."""

    kind = "maze2d"
    config_class = Maze2DPolicyConfig

    def __init__(self, config: Maze2DPolicyConfig):
        nn.Module.__init__(self)
        if isinstance(config.encoder_channels, list):
            config.encoder_channels = tuple(config.encoder_channels)
        self.config = config
        self.horizon = config.horizon
        self.action_dim = 2
        self.n_obs_steps = 1
        self.n_action_steps = config.n_action_steps
        self.scheduler_config = dict(config.scheduler)
        if config.feature_sampling not in FEATURE_SAMPLING_MODES:
            raise ValueError(f"feature_sampling must be one of {FEATURE_SAMPLING_MODES}, got "
                             f"{config.feature_sampling!r}")
        if not isinstance(config.segment_features, bool):
            raise ValueError(f"segment_features must be a bool, got {config.segment_features!r}")
        self.encoder = MapEncoder(config.map_size, config.encoder_channels, config.token_dim, config.local_dim,
                                  extra_channels=1 if config.tsdf_features else 0)
        self.global_proj = nn.Sequential(nn.Linear(config.token_dim, config.global_dim), nn.Mish())
        unet_cfg = UNet1DConfig.from_dict(
            {**config.unet, "input_dim": 2, "global_cond_dim": config.global_dim + 4,
             "token_dim": config.token_dim,
             "local_cond_dim": (config.local_dim + (3 if config.tsdf_features else 0))
             * (2 if config.segment_features else 1)}
        )
        self.model = ConditionalUnet1D(unet_cfg)
        self.action_normalizer = AffineNormalizer(2)  # the workspace is already [-1, 1]^2
        self._token_numel = self.encoder.num_tokens * config.token_dim
        self._local_side = config.map_size // 2
        self._local_numel = config.local_dim * self._local_side**2
        self._tsdf_numel = config.map_size**2 if config.tsdf_features else 0

    @classmethod
    def from_config_dict(cls, policy_config: dict) -> Maze2DPlanner:
        """A planner from a checkpoint's ``policy`` dict.

        Configs written before ``feature_sampling`` / ``segment_features`` existed describe the
        bilinear, waypoint-only planner they were trained as; the keys are filled in that way rather
        than with today's defaults.
        """
        legacy = {"feature_sampling": "bilinear", "segment_features": False}
        return super().from_config_dict({**{k: v for k, v in legacy.items() if k not in policy_config},
                                         **policy_config})

    @property
    def obs_keys(self) -> tuple[str, ...]:
        return ("map", "observation", "desired_goal")

    @property
    def obs_shapes(self) -> dict[str, tuple[int, ...]]:
        g = self.config.map_size
        return {"map": (g, g), "observation": (2,), "desired_goal": (2,)}

    def encode(self, obs_history: ObsHistory) -> torch.Tensor:
        self.check_obs_history(obs_history)
        occupancy = obs_history["map"][:, -1].to(self.dtype)
        g = self.config.map_size
        if occupancy.shape[1:] != (g, g):
            raise ValueError(f"map must be (B, 1, {g}, {g}), got {tuple(obs_history['map'].shape)}")
        start = obs_history["observation"][:, -1, :2].to(self.dtype)
        goal = obs_history["desired_goal"][:, -1, :2].to(self.dtype)
        tsdf = self._normalised_tsdf(obs_history, occupancy) if self.config.tsdf_features else None
        tokens, local = self.encoder(occupancy, tsdf)
        parts = [tokens.flatten(1)]
        if local is not None:
            parts.append(local.flatten(1))
        if tsdf is not None:
            parts.append(tsdf.flatten(1))
        return torch.cat([*parts, start, goal], dim=1)

    def _normalised_tsdf(self, obs_history: ObsHistory, occupancy: torch.Tensor) -> torch.Tensor:
        """``(B, 1, G, G)`` TSDF / truncation: given as ``obs_history['tsdf']`` or computed from the map."""
        g = self.config.map_size
        if "tsdf" in obs_history:
            tsdf = obs_history["tsdf"][:, -1].to(self.dtype)
            if tsdf.shape[1:] != (g, g):
                raise ValueError(f"tsdf must be (B, 1, {g}, {g}), got {tuple(obs_history['tsdf'].shape)}")
        else:
            from fpg_gym.core.geometry import tsdf as compute_tsdf

            grids = [compute_tsdf(m.detach().cpu().numpy() > 0.5, truncation=self.config.tsdf_truncation)
                     for m in occupancy]
            tsdf = torch.as_tensor(np.stack(grids)).to(self.dtype)
        return (tsdf / self.config.tsdf_truncation).clamp(-1.0, 1.0)[:, None]

    def split_cond(self, cond: torch.Tensor):
        """cond -> (tokens ``(B, T, D)``, local map ``(B, C_l, G/2, G/2)`` or None,
        normalised TSDF ``(B, 1, G, G)`` or None, endpoints ``(B, 4)``)."""
        size = self._token_numel + self._local_numel + self._tsdf_numel + 4
        if cond.ndim != 2 or cond.shape[1] != size:
            raise ValueError(f"cond must be (B, {size}), got {tuple(cond.shape)}")
        batch = cond.shape[0]
        tokens = cond[:, : self._token_numel].reshape(batch, -1, self.config.token_dim)
        offset = self._token_numel
        local = tsdf = None
        if self._local_numel:
            side = self._local_side
            local = cond[:, offset : offset + self._local_numel].reshape(batch, self.config.local_dim, side, side)
            offset += self._local_numel
        if self._tsdf_numel:
            g = self.config.map_size
            tsdf = cond[:, offset : offset + self._tsdf_numel].reshape(batch, 1, g, g)
        return tokens, local, tsdf, cond[:, -4:]

    def _geometry_grids(self, tsdf: torch.Tensor) -> torch.Tensor:
        """``(B, 3, G, G)``: normalised TSDF and its world-unit gradient (central differences)."""
        h = 2.0 / self.config.map_size
        world = tsdf * self.config.tsdf_truncation
        padded = F.pad(world, (1, 1, 1, 1), mode="replicate")
        d_dx = (padded[..., 1:-1, 2:] - padded[..., 1:-1, :-2]) / (2 * h)  # columns run along x
        d_dy = (padded[..., 2:, 1:-1] - padded[..., :-2, 1:-1]) / (2 * h)  # rows run along y
        return torch.cat([tsdf, d_dx, d_dy], dim=1)

    def predict_eps(self, noisy_actions, timesteps, cond):
        tokens, local_map, tsdf, endpoints = self.split_cond(cond)
        global_cond = torch.cat([self.global_proj(tokens.mean(1)), endpoints], dim=1)
        # grids covering [-1, 1]^2 (any resolution): learned 32x32 features, TSDF and its gradient
        grids = [g for g in (local_map, None if tsdf is None else self._geometry_grids(tsdf)) if g is not None]
        where = noisy_actions.clamp(-1.0, 1.0)  # (B, H, 2) as (x, y)
        if self.config.segment_features:  # and the midpoint of each waypoint's segment to the next one
            midpoints = torch.cat([(where[:, :-1] + where[:, 1:]) / 2, where[:, -1:]], dim=1)
            where = torch.cat([where, midpoints], dim=1)  # (B, 2H, 2)
        mode = self.config.feature_sampling
        local_parts = [sample_grid(grid, where, mode) for grid in grids]  # each (B, H or 2H, C)
        local_cond = None
        if local_parts:
            local_cond = torch.cat(local_parts, dim=-1)
            if self.config.segment_features:  # (B, 2H, C) -> (B, H, 2C): waypoint features, then midpoint's
                local_cond = torch.cat([local_cond[:, : self.horizon], local_cond[:, self.horizon :]], dim=-1)
        return self.model(noisy_actions, timesteps, global_cond=global_cond, tokens=tokens, local_cond=local_cond)

    def inpainting(self, obs_history: ObsHistory) -> Inpainting:
        start = obs_history["observation"][:, -1, :2].to(self.dtype)
        goal = obs_history["desired_goal"][:, -1, :2].to(self.dtype)
        batch = start.shape[0]
        mask = torch.zeros(batch, self.horizon, 2, dtype=torch.bool)
        mask[:, 0] = True
        mask[:, -1] = True
        values = torch.zeros(batch, self.horizon, 2, dtype=self.dtype)
        values[:, 0] = self.normalize_action(start)
        values[:, -1] = self.normalize_action(goal)
        return Inpainting(mask, values)

    def to_env_actions(self, chunk: torch.Tensor, obs_history: ObsHistory) -> torch.Tensor:
        return pursue_waypoints(chunk, self.config.env_max_step, self.horizon)


def pursue_waypoints(waypoints: torch.Tensor, max_step: float, num_moves: int) -> torch.Tensor:
    """Displacement actions (in units of ``max_step``) that follow a polyline at full speed.

    ``waypoints`` ``(B, H, 2)`` start at the agent. Each move heads for the next waypoint
    not yet reached, at most ``max_step`` long, so the agent traces the polyline
    exactly (when nothing blocks it). Returns ``(B, num_moves, 2)`` in ``[-1, 1]``.
    """
    batch, horizon, _ = waypoints.shape
    pos = waypoints[:, 0].clone()
    target = torch.ones(batch, dtype=torch.long)
    moves = []
    rows = torch.arange(batch)
    for _ in range(num_moves):
        budget = torch.full((batch,), float(max_step), dtype=waypoints.dtype)
        start = pos.clone()
        for _ in range(horizon):  # consume waypoints within this step's budget
            goal = waypoints[rows, target.clamp(max=horizon - 1)]
            offset = goal - pos
            dist = offset.norm(dim=-1)
            done = target >= horizon
            step = torch.minimum(dist, budget)
            direction = offset / dist.clamp_min(1e-12)[:, None]
            pos = torch.where(done[:, None], pos, pos + direction * step[:, None])
            budget = torch.where(done, torch.zeros_like(budget), budget - step)
            reached = (~done) & (dist <= step + 1e-12)
            target = target + reached.long()
            if not bool(((budget > 1e-12) & (target < horizon)).any()):
                break
        moves.append((pos - start) / max_step)
    return torch.stack(moves, dim=1).clamp(-1.0, 1.0)
