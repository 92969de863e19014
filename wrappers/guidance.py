"""Guidance losses: ``loss(actions_env_units, context) -> (N,)`` per candidate.

A loss sees the candidate action chunks in env units ``(N, H, A)`` and a
:class:`GuidanceContext` (which env each row belongs to, the latest observation and
info, the diffusion step). Losses compose: ``loss_a + loss_b`` or ``2.0 * loss``
give a :class:`SumLoss`; the sampler differentiates the sum with respect to the
noisy actions.

Shipped here (env independent):

* :class:`GoalReachingLoss`: squared distance of the final waypoint to a goal;
* :class:`PathLengthLoss` and :class:`SmoothnessLoss`;
* :class:`TSDFBarrierLoss`: ``sum_i phi((mu - s(p_i)) / tau)`` with ``s`` a signed
  distance grid sampled bilinearly (the paper's TG loss, Eq. tsdf_loss);
* :class:`KeepOutLoss`: the same barrier on the signed distance to the boundary of a disc
  the positions must stay out of (e.g. a keep-out region for PushT's pusher).

Positions: a chunk's ``position_dims`` are taken as absolute positions, or as
per-step displacements summed from the current position when ``cumulative=True``
(NoMaD-style delta waypoints).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F


@dataclass
class GuidanceContext:
    """What a loss may look at besides the actions.

    Attributes:
        batch_index: ``(N,)`` long, the observation (env) each candidate row belongs to.
        obs: the latest raw observation per env (dict of arrays with leading dim B, or array).
        info: per-env info dicts (list of length B) or None.
        timestep: the diffusion timestep of this reverse step.
        step_index: 0 for the first (noisiest) reverse step.
        extras: anything else a caller wants to pass.
    """

    batch_index: torch.Tensor
    obs: Any = None
    info: Sequence[Mapping[str, Any]] | None = None
    timestep: int = 0
    step_index: int = 0
    extras: dict[str, Any] = field(default_factory=dict)

    def get(self, key: str) -> Any:
        """Per-env values of ``key``, looked up in extras, then obs, then info; stacked on axis 0."""
        if key in self.extras:
            return self.extras[key]
        if isinstance(self.obs, Mapping) and key in self.obs:
            return self.obs[key]
        if self.info is not None and len(self.info) and key in self.info[0]:
            return np.stack([np.asarray(i[key]) for i in self.info])
        raise KeyError(f"guidance context has no {key!r} in extras, obs or info")


class GuidanceLoss:
    """Base class: subclasses implement :meth:`per_candidate`; ``weight`` scales it."""

    weight: float = 1.0

    def per_candidate(self, actions: torch.Tensor, context: GuidanceContext) -> torch.Tensor:
        raise NotImplementedError

    def __call__(self, actions: torch.Tensor, context: GuidanceContext) -> torch.Tensor:
        value = self.per_candidate(actions, context)
        if value.shape != (actions.shape[0],):
            raise ValueError(
                f"{type(self).__name__} must return one value per candidate ({actions.shape[0]},), "
                f"got {tuple(value.shape)}"
            )
        return self.weight * value

    def __add__(self, other: GuidanceLoss) -> SumLoss:
        return SumLoss([self, other])

    def __rmul__(self, scale: float) -> SumLoss:
        return SumLoss([self], weights=[float(scale)])


class SumLoss(GuidanceLoss):
    """Weighted sum of several losses."""

    def __init__(self, losses: Sequence[GuidanceLoss], weights: Sequence[float] | None = None):
        self.losses = list(losses)
        self.weights = list(weights) if weights is not None else [1.0] * len(self.losses)
        if len(self.weights) != len(self.losses):
            raise ValueError(f"got {len(self.losses)} losses but {len(self.weights)} weights")

    def per_candidate(self, actions, context):
        total = actions.new_zeros(actions.shape[0])
        for w, loss in zip(self.weights, self.losses, strict=True):
            total = total + w * loss(actions, context)
        return total

    def __add__(self, other: GuidanceLoss) -> SumLoss:
        return SumLoss([*self.losses, other], [*self.weights, 1.0])


def combine_losses(losses: GuidanceLoss | Sequence[GuidanceLoss] | None) -> GuidanceLoss | None:
    """None, one loss or a list of losses -> a single loss (or None)."""
    if losses is None:
        return None
    if isinstance(losses, GuidanceLoss):
        return losses
    hint = " (a loss object such as TSDFGuidance(), not its name)" if isinstance(losses, str) else ""
    problem = ValueError(f"guidance must be a GuidanceLoss, a list of them or None, "
                         f"got {type(losses).__name__} {losses!r}{hint}")
    if isinstance(losses, (str, bytes, Mapping)):
        raise problem
    if callable(losses):
        return losses
    try:
        losses = list(losses)
    except TypeError:
        raise problem from None
    if not losses:
        return None
    for loss in losses:
        if not callable(loss):
            raise ValueError(f"guidance losses must be callables (actions, context) -> (N,), got {loss!r}")
    return SumLoss(losses) if len(losses) > 1 else losses[0]


def _per_row(value: Any, context: GuidanceContext, like: torch.Tensor) -> torch.Tensor:
    """Per-env array ``(B, ...)`` -> per-candidate tensor ``(N, ...)``."""
    tensor = torch.as_tensor(np.asarray(value) if not isinstance(value, torch.Tensor) else value)
    tensor = tensor.to(device=like.device, dtype=like.dtype)
    return tensor[context.batch_index.to(tensor.device)]


class _PositionLoss(GuidanceLoss):
    def __init__(self, weight: float = 1.0, position_dims: Sequence[int] = (0, 1),
                 cumulative: bool = False, origin_key: str | None = None):
        self.weight = float(weight)
        self.position_dims = list(position_dims)
        self.cumulative = cumulative
        self.origin_key = origin_key

    def positions(self, actions: torch.Tensor, context: GuidanceContext) -> torch.Tensor:
        pos = actions[..., self.position_dims]
        if self.cumulative:
            pos = pos.cumsum(dim=1)
            if self.origin_key is not None:
                pos = pos + _per_row(context.get(self.origin_key), context, pos)[:, None, :]
        return pos


class GoalReachingLoss(_PositionLoss):
    """``||p_H - goal||^2``; ``goal`` fixed, or read per env from ``goal_key``."""

    def __init__(self, goal: Sequence[float] | None = None, goal_key: str = "desired_goal", **kw):
        super().__init__(**kw)
        self.goal = None if goal is None else torch.as_tensor(goal, dtype=torch.float32)
        self.goal_key = goal_key

    def per_candidate(self, actions, context):
        pos = self.positions(actions, context)
        if self.goal is not None:
            goal = self.goal.to(pos)[None, :].expand(pos.shape[0], -1)
        else:
            goal = _per_row(context.get(self.goal_key), context, pos)
        return (pos[:, -1] - goal).pow(2).sum(-1)


class PathLengthLoss(_PositionLoss):
    """Sum of segment lengths ``sum_i ||p_{i+1} - p_i||`` (smoothed by ``eps`` for gradients)."""

    def __init__(self, eps: float = 1e-6, **kw):
        super().__init__(**kw)
        self.eps = eps

    def per_candidate(self, actions, context):
        seg = self.positions(actions, context).diff(dim=1)
        return (seg.pow(2).sum(-1) + self.eps).sqrt().sum(-1)


class SmoothnessLoss(_PositionLoss):
    """Sum of squared second differences ``sum_i ||p_{i+1} - 2 p_i + p_{i-1}||^2``."""

    def per_candidate(self, actions, context):
        pos = self.positions(actions, context)
        return pos.diff(n=2, dim=1).pow(2).sum(dim=(-1, -2))


def bilinear_sample(grid: torch.Tensor, points: torch.Tensor,
                    bounds: tuple[float, float] = (-1.0, 1.0)) -> torch.Tensor:
    """Bilinear lookup of a cell-centred grid, differentiable in ``points``.

    ``grid`` is ``(N, G_rows, G_cols)`` (row <-> y, column <-> x; cell ``(r, c)`` centred at
    ``lo + (c + 0.5) * (hi - lo) / G``), ``points`` ``(N, P, 2)`` world ``(x, y)``. Values
    outside the grid are clamped to the border cells. Returns ``(N, P)``.
    """
    if grid.ndim != 3 or points.ndim != 3 or points.shape[-1] != 2 or grid.shape[0] != points.shape[0]:
        raise ValueError(
            f"expected grid (N, G, G) and points (N, P, 2), got {tuple(grid.shape)} and {tuple(points.shape)}"
        )
    lo, hi = bounds
    unit = (points - lo) / (hi - lo) * 2.0 - 1.0  # to grid_sample's [-1, 1] (align_corners=False)
    sampled = F.grid_sample(
        grid[:, None].to(points.dtype), unit[:, :, None, :], mode="bilinear",
        padding_mode="border", align_corners=False,
    )
    return sampled[:, 0, :, 0]


def barrier_fn(name: str, z: torch.Tensor) -> torch.Tensor:
    """Smooth non-decreasing barriers ``phi`` with ``phi(z) ~ 0`` for ``z <= 0``."""
    if name == "softplus":
        return F.softplus(z)
    if name == "relu2":
        return F.relu(z).pow(2)
    if name == "exp":
        return torch.exp(z.clamp(max=30.0))
    raise ValueError(f"barrier must be 'softplus', 'relu2' or 'exp', got {name!r}")


class TSDFBarrierLoss(_PositionLoss):
    """The paper's TSDF guidance ``sum_i phi((mu - s(p_i)) / tau)``.

    With ``scale_by_temperature=True`` (default) the sum is multiplied by ``tau``:
    ``tau * phi(d / tau)`` is a smoothed hinge of the clearance deficit ``d`` whose
    gradient is at most 1 per waypoint whatever ``tau``, so ``gamma`` keeps the meaning of
    a step length (without it a sharp barrier, tau = 0.02, has gradients of 1/tau = 50 and
    ``gamma = 0.05`` moves waypoints by 2.5 workspace units per step).

    Args:
        tsdf: a fixed ``(G, G)`` grid, or None to read per env from ``tsdf_key``
            (extras, obs or info of the context).
        margin: the clearance margin ``mu`` (world units).
        temperature: ``tau``.
        barrier: ``'softplus'`` (default), ``'relu2'`` or ``'exp'``.
        bounds: world extent of the grid (square).
        scale_by_temperature: multiply by ``tau`` (see above).
        subsamples: extra points sampled evenly on each segment between consecutive
            waypoints (0 = the waypoints only, as in the paper's sum over ``i``), so a thin wall
            between two free waypoints is seen too.
    """

    def __init__(self, tsdf: np.ndarray | torch.Tensor | None = None, margin: float = 0.05,
                 temperature: float = 0.02, barrier: str = "softplus", tsdf_key: str = "tsdf",
                 bounds: tuple[float, float] = (-1.0, 1.0), scale_by_temperature: bool = True,
                 subsamples: int = 0, **kw):
        super().__init__(**kw)
        if margin < 0 or temperature <= 0:
            raise ValueError(f"need margin >= 0 and temperature > 0, got {margin}, {temperature}")
        self.tsdf = None if tsdf is None else torch.as_tensor(np.asarray(tsdf), dtype=torch.float32)
        self.margin, self.temperature, self.barrier = margin, temperature, barrier
        self.tsdf_key, self.bounds = tsdf_key, bounds
        self.scale_by_temperature = scale_by_temperature
        if not isinstance(subsamples, int) or subsamples < 0:
            raise ValueError(f"subsamples must be an integer >= 0, got {subsamples!r}")
        self.subsamples = subsamples
        barrier_fn(barrier, torch.zeros(1))  # validate the name now

    def grid_for(self, context: GuidanceContext, like: torch.Tensor) -> torch.Tensor:
        if self.tsdf is not None:
            return self.tsdf.to(like)[None].expand(like.shape[0], -1, -1)
        return _per_row(context.get(self.tsdf_key), context, like)

    def per_candidate(self, actions, context):
        pos = self.positions(actions, context)
        if self.subsamples > 0 and pos.shape[1] > 1:
            frac = torch.arange(1, self.subsamples + 1, dtype=pos.dtype) / (self.subsamples + 1)
            between = pos[:, :-1, None] + frac[None, None, :, None] * (pos[:, 1:, None] - pos[:, :-1, None])
            pos = torch.cat([pos, between.flatten(1, 2)], dim=1)
        clearance = bilinear_sample(self.grid_for(context, pos), pos, self.bounds)
        z = (self.margin - clearance) / self.temperature
        value = barrier_fn(self.barrier, z).sum(-1)
        return value * self.temperature if self.scale_by_temperature else value


class TSDFGuidance(TSDFBarrierLoss):
    """:class:`TSDFBarrierLoss` for envs with an occupancy map (``fpg/Maze2D-v0`` and alike).

    The TSDF comes from the context's extras or info under ``tsdf_key``; when neither has
    it (e.g. SB3-style ``predict`` calls, which get no info), it is computed from the
    observation's occupancy map (``map_key``) with :func:`fpg_gym.core.geometry.tsdf` and
    cached per map.
    """

    def __init__(self, margin: float = 0.05, temperature: float = 0.02, map_key: str = "map",
                 truncation: float | None = None, cache_size: int = 64, **kw):
        super().__init__(tsdf=None, margin=margin, temperature=temperature, **kw)
        self.map_key = map_key
        self.truncation = truncation
        self.cache_size = cache_size
        self._cache: dict[bytes, np.ndarray] = {}

    def _tsdf_of(self, occupancy: np.ndarray) -> np.ndarray:
        from fpg_gym.core.geometry import DEFAULT_TRUNCATION, tsdf

        key = occupancy.tobytes() + bytes(str(occupancy.shape), "ascii")
        if key not in self._cache:
            if len(self._cache) >= self.cache_size:
                self._cache.pop(next(iter(self._cache)))
            trunc = DEFAULT_TRUNCATION if self.truncation is None else self.truncation
            self._cache[key] = tsdf(occupancy.astype(bool), truncation=trunc)
        return self._cache[key]

    def grid_for(self, context: GuidanceContext, like: torch.Tensor) -> torch.Tensor:
        try:
            return super().grid_for(context, like)
        except KeyError:
            maps = np.asarray(context.get(self.map_key))
            if maps.ndim == 2:
                maps = maps[None]
            grids = np.stack([self._tsdf_of(m) for m in maps])
            return _per_row(grids, context, like)


class KeepOutLoss(_PositionLoss):
    """A barrier keeping positions out of a disc: ``tau * sum_i phi((mu - s_i) / tau)`` with
    ``s_i = ||p_i - c|| - r`` the signed distance of waypoint ``i`` to the disc's boundary (negative inside).

    The form is :class:`TSDFBarrierLoss`'s with the disc's exact signed distance instead of a grid:
    ``tau * softplus(d / tau)`` is a smoothed hinge of the clearance deficit ``d = mu - s_i``, whose
    gradient has norm at most 1 per waypoint (pointing away from the centre), so the step rule's ``gamma``
    keeps its meaning of a length in env units. ``s_i`` is smooth except at the centre itself, where the
    gradient is taken as zero.

    Args:
        center: the disc's centre, env units (for PushT: pixels).
        radius: its radius (> 0), env units.
        margin: ``mu``, the clearance asked for beyond the boundary (>= 0), env units.
        temperature: ``tau`` (> 0), env units.
        barrier: ``'softplus'`` (default), ``'relu2'`` or ``'exp'`` (:func:`barrier_fn`).
        **kw: ``position_dims``, ``cumulative``, ``origin_key`` and ``weight``, as for every position loss.
    """

    def __init__(self, center: Sequence[float], radius: float, margin: float = 0.0, temperature: float = 1.0,
                 barrier: str = "softplus", **kw: Any):
        super().__init__(**kw)
        center_arr = np.asarray(center, dtype=np.float64)
        if center_arr.shape != (len(self.position_dims),) or not np.isfinite(center_arr).all():
            raise ValueError(f"center must be {len(self.position_dims)} finite numbers (one per position dim), "
                             f"got {center!r}")
        if not (isinstance(radius, (int, float)) and 0 < radius < float("inf")):
            raise ValueError(f"radius must be a finite number > 0, got {radius!r}")
        if not (isinstance(margin, (int, float)) and 0 <= margin < float("inf")):
            raise ValueError(f"margin must be a finite number >= 0, got {margin!r}")
        if not (isinstance(temperature, (int, float)) and 0 < temperature < float("inf")):
            raise ValueError(f"temperature must be a finite number > 0, got {temperature!r}")
        barrier_fn(barrier, torch.zeros(1))  # validate the name now
        self.center = torch.as_tensor(center_arr)
        self.radius, self.margin, self.temperature = float(radius), float(margin), float(temperature)
        self.barrier = barrier

    def signed_distance(self, positions: torch.Tensor) -> torch.Tensor:
        """``(N, H)``: distance of each position to the disc's boundary, negative inside."""
        offset = positions - self.center.to(positions)
        squared = offset.pow(2).sum(-1)
        # sqrt with a zero gradient at the centre (where the direction out of the disc is undefined)
        safe = torch.where(squared > 0, squared, torch.ones_like(squared))
        return torch.where(squared > 0, safe.sqrt(), torch.zeros_like(squared)) - self.radius

    def per_candidate(self, actions, context):
        z = (self.margin - self.signed_distance(self.positions(actions, context))) / self.temperature
        return self.temperature * barrier_fn(self.barrier, z).sum(-1)
