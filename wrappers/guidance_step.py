"""How far a guidance direction moves the sample: the step rule of the guided reverse update.

At every reverse step the sampler has a guidance direction ``Delta`` per candidate
(``u = grad_a L`` for ``tg``, its Fisher projection for ``fpg`` / ``fpg-ops`` / ``fpg-fd``:
:func:`project_direction`) and asks :func:`guidance_perturbation` for the perturbation it adds
to ``a_{t-1}``. Two rules (``FPGConfig.guidance_step``):

* ``"paper"``: ``-gamma * Delta`` (Algorithm 1 literally), with ``Delta`` taken at
  ``FPGConfig.guidance_point``. The step length then depends on the loss' gradient magnitude,
  on the normaliser (the loss is in env units, the gradient in normalised actions), on the
  projection (``W W^T u`` is shorter than ``u``) and not at all on the noise level: past a
  small gamma it throws waypoints across the map.
* ``"stable"``: a trust-region gradient flow of length ``gamma`` (env units) on the Tweedie
  estimate ``a0_hat``, carried into ``a_{t-1}`` by the posterior mean's coefficient of
  ``a0_hat`` (classifier guidance written on ``a0_hat``). Per reverse step:

  1. ``x = a0_hat`` (the scheduler's own, clipped, ``pred_original_sample``);
  2. ``n = ceil(gamma / h)`` inner iterations of length ``h = gamma / n`` (at most
     ``FPGConfig.guidance_substep``): ``g = grad_x L(x)``, ``d = P(g)`` (the method's
     projection), ``x <- x - lambda d`` with the per-candidate ``lambda`` that moves the
     furthest free waypoint by ``h * min(1, G)`` env units, ``G`` the largest per-waypoint
     norm of the unprojected env-unit gradient (:func:`stable_step_scale`);
  3. ``a_{t-1} += c_t (x - a0_hat)``, ``c_t = d a_{t-1} / d a0_hat`` at fixed ``a_t``
     (:func:`tweedie_coefficients`: about 0.23 at the first of 10 DDPM steps, 1 at the last).

  Each inner step is a per-candidate multiple of a projected direction, so the flow stays in
  the Fisher tangent space of ``a_t`` (the normal is the one at ``a_t`` throughout); every
  method moves its furthest waypoint by the same length at equal gamma; and no waypoint moves
  more than ``h`` per gradient evaluation, so the flow follows the TSDF instead of jumping
  across walls. The derivation is in ``docs/sampler.md`` ("The guidance step").
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import torch

from fpg_gym.wrappers.fisher import ops_lift, remove_component

__all__ = ["GUIDANCE_STEPS", "action_units", "guidance_perturbation", "loss_gradient", "project_direction",
           "stable_step_scale", "tweedie_coefficients"]

GUIDANCE_STEPS = ("paper", "stable")


def project_direction(method: str, u: torch.Tensor, normal: torch.Tensor | None,
                      head_weight: torch.Tensor | None = None) -> torch.Tensor:
    """The guidance direction of ``method`` for the task gradient ``u`` (``(N, H, A)``).

    ``tg``: ``u``; ``fpg`` / ``fpg-fd``: ``u`` minus its component along the Fisher normal;
    ``fpg-ops``: ``W W^T u`` minus its component along ``q = W W^T eps`` (``normal``).
    """
    if method == "tg":
        return u
    if method in ("fpg", "fpg-fd"):
        return remove_component(u, normal)
    if method == "fpg-ops":
        return remove_component(ops_lift(u, head_weight), normal)
    raise ValueError(f"no guidance direction for method {method!r}")


def loss_gradient(loss: Callable, unnormalize: Callable, actions: torch.Tensor, context: Any) -> torch.Tensor:
    """``grad_a L(unnormalize(a))`` per row at the normalised chunk ``actions`` ``(N, H, A)``."""
    with torch.enable_grad():
        x = actions.detach().requires_grad_(True)
        value = loss(unnormalize(x), context)
        if not torch.isfinite(value).all():
            raise ValueError("guidance loss returned NaN or inf")
        (grad,) = torch.autograd.grad(value.sum(), x)
    return grad


def tweedie_coefficients(alpha_bar: torch.Tensor, alpha_bar_prev: torch.Tensor, scheduler: str = "ddpm",
                         eta: float = 0.0) -> torch.Tensor:
    """``c_t = d a_{t-1} / d a0_hat`` at fixed ``a_t`` and fixed injected noise, per inference step.

    * DDPM (the posterior mean ``mu = c_t a0_hat + c'_t a_t``):
      ``c_t = sqrt(abar_prev) beta_t / (1 - abar_t)``, ``beta_t = 1 - abar_t / abar_prev``.
    * DDIM: ``a_{t-1} = sqrt(abar_prev) a0_hat + sqrt(1 - abar_prev - sigma_t^2) eps`` with
      ``eps = (a_t - sqrt(abar_t) a0_hat) / sqrt(1 - abar_t)``, so
      ``c_t = sqrt(abar_prev) - sqrt(1 - abar_prev - sigma_t^2) sqrt(abar_t / (1 - abar_t))``,
      ``sigma_t^2 = eta^2 (1 - abar_prev) / (1 - abar_t) beta_t``.

    Both are 1 at the last step (``abar_prev = 1``): the final sample is the guided ``a0_hat``.
    Shifting ``a0_hat`` by ``delta`` at fixed ``a_t`` is the same as the classifier-guidance
    noise edit ``eps_hat = eps - sqrt(abar_t / (1 - abar_t)) delta``.
    """
    ab_t = torch.as_tensor(alpha_bar, dtype=torch.float64)
    ab_prev = torch.as_tensor(alpha_bar_prev, dtype=torch.float64)
    beta = 1.0 - ab_t / ab_prev
    if scheduler == "ddpm":
        return ab_prev.sqrt() * beta / (1.0 - ab_t)
    if scheduler == "ddim":
        var = eta**2 * (1.0 - ab_prev) / (1.0 - ab_t) * beta
        return ab_prev.sqrt() - (1.0 - ab_prev - var).clamp_min(0.0).sqrt() * (ab_t / (1.0 - ab_t)).sqrt()
    raise ValueError(f"scheduler must be 'ddpm' or 'ddim', got {scheduler!r}")


def action_units(policy, horizon: int, action_dim: int, dtype: torch.dtype) -> torch.Tensor:
    """Env units per normalised action unit, per entry ``(1, H, A)``, of an affine normaliser.

    ``|unnormalize(1) - unnormalize(0)|``: ``(max - min) / 2`` per action dimension for Diffusion
    Policy's 'limits' normaliser, 1 for Maze2D (the workspace already is ``[-1, 1]^2``).
    """
    ones = torch.ones(1, horizon, action_dim, dtype=dtype)
    with torch.no_grad():
        units = policy.unnormalize_action(ones) - policy.unnormalize_action(torch.zeros_like(ones))
    units = units.to(dtype).reshape(1, horizon, action_dim).abs()
    if not (torch.isfinite(units).all() and (units > 0).all()):
        raise ValueError("the action normaliser is not an invertible affine map (unnormalize(1) - unnormalize(0))")
    return units


def _waypoint_norms(x: torch.Tensor) -> torch.Tensor:
    """``(N, H, A)`` -> ``(N, H)``: the Euclidean norm of each waypoint's entries."""
    return x.pow(2).sum(-1).sqrt()


def stable_step_scale(delta: torch.Tensor, grad: torch.Tensor, length: float, units: torch.Tensor,
                      free: torch.Tensor | None = None) -> torch.Tensor:
    """Per-candidate ``lambda`` (``(N,)``): ``lambda * delta`` moves the furthest free waypoint by
    ``length * min(1, G)`` env units, ``G = max_i |grad_x L|_i`` the largest per-waypoint norm of the
    loss gradient in env units (``grad`` is ``grad_a L`` in normalised actions).

    ``delta`` and ``grad`` are ``(N, H, A)``, ``units`` the env units per normalised unit
    (:func:`action_units`), ``free`` the entries guidance may move (None: all). For a loss in
    length units (the TSDF barrier is a smoothed clearance deficit), ``G`` is its slope: 1 inside
    the margin, ``~exp(-clearance / tau)`` well clear of it. A zero direction gets ``lambda = 0``.
    """
    if free is not None:
        delta = delta.masked_fill(~free, 0.0)
        grad = grad.masked_fill(~free, 0.0)
    reach = _waypoint_norms(delta * units).amax(-1)  # env displacement of the furthest waypoint per unit lambda
    slope = _waypoint_norms(grad / units).amax(-1)  # d L / d x: the largest per-waypoint env-unit gradient
    target = length * slope.clamp(max=1.0)
    return torch.where(reach > 0, target / reach.clamp_min(1e-30), torch.zeros_like(reach))


def guidance_perturbation(config, delta: torch.Tensor, *, tweedie: torch.Tensor | None = None,
                          gradient: Callable[[torch.Tensor], torch.Tensor] | None = None,
                          project: Callable[[torch.Tensor], torch.Tensor] | None = None,
                          coefficient: float | torch.Tensor = 1.0, units: torch.Tensor | None = None,
                          free: torch.Tensor | None = None) -> torch.Tensor:
    """The perturbation added to ``a_{t-1}`` (``(N, H, A)``) under ``config.guidance_step``.

    ``"paper"``: ``-config.gamma * delta``. ``"stable"`` (the module docstring): the inner
    flow of length ``config.gamma`` from ``tweedie`` (``a0_hat``), with ``gradient(x) = grad_a L``
    and ``project(g)`` the method's direction, times ``coefficient`` (``c_t``); ``delta`` is
    not used. ``units`` and ``free`` as in :func:`stable_step_scale`.
    """
    rule, gamma = config.guidance_step, float(config.gamma)
    if rule == "paper":
        return -gamma * delta
    if rule != "stable":
        raise ValueError(f"guidance_step must be one of {GUIDANCE_STEPS}, got {rule!r}")
    if tweedie is None or gradient is None or project is None:
        raise ValueError("the stable guidance step needs the Tweedie estimate, the loss gradient and the projection")
    units = torch.ones(1, *tweedie.shape[1:], dtype=tweedie.dtype) if units is None else units.to(tweedie.dtype)
    x = tweedie.detach().clone()
    if gamma == 0:
        return torch.zeros_like(x)
    count = max(1, math.ceil(gamma / float(config.guidance_substep) - 1e-9))
    for _ in range(count):
        grad = gradient(x)
        direction = project(grad)
        scale = stable_step_scale(direction, grad, gamma / count, units, free)
        step = scale[:, None, None].to(x.dtype) * direction
        x = x - (step if free is None else step.masked_fill(~free, 0.0))
    return torch.as_tensor(coefficient, dtype=x.dtype) * (x - tweedie.detach())
