"""The guidance step rule (wrappers/guidance_step.py): its scaling, its noise-level coefficient and its flow."""

from __future__ import annotations

import pytest
import torch

from fpg_gym.policies import Inpainting
from fpg_gym.policies.adapter import make_scheduler
from fpg_gym.wrappers import FPGConfig, GoalReachingLoss, GuidedSampler
from fpg_gym.wrappers.fisher import remove_component, row_cosine
from fpg_gym.wrappers.guidance_step import (
    action_units,
    guidance_perturbation,
    project_direction,
    stable_step_scale,
    tweedie_coefficients,
)
from fpg_gym.wrappers.sampler import inference_schedule

SCHEDULER = {"num_train_timesteps": 100, "beta_schedule": "squaredcos_cap_v2", "clip_sample": False,
             "prediction_type": "epsilon", "variance_type": "fixed_small"}


def _randn(*shape, seed=0):
    return torch.randn(*shape, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)


def test_paper_rule_is_algorithm_1():
    delta = _randn(3, 5, 2)
    assert torch.equal(guidance_perturbation(FPGConfig(method="tg", gamma=0.07), delta), -0.07 * delta)


@pytest.mark.parametrize("scale", [1.0, 1e-2, 270.0])
def test_stable_length_is_gamma_in_env_units_whatever_the_normaliser(scale):
    """A normaliser a = scale * x (x in env units) changes grad_a L and the step in a, not the env step."""
    grad_env = 3.0 * _randn(4, 6, 2)  # dL/dx per waypoint, mostly steeper than 1 (a saturated barrier)
    units = torch.full((1, 6, 2), 1.0 / scale, dtype=torch.float64)  # env units per normalised unit: dx/da
    grad_a = grad_env * units  # chain rule
    slope = grad_env.norm(dim=-1).amax(-1)
    for gamma in (0.01, 0.1, 1.0):
        lam = stable_step_scale(grad_a, grad_a, gamma, units)
        env_step = lam[:, None, None] * grad_a * units
        moved = env_step.norm(dim=-1).amax(-1)  # the furthest waypoint, env units
        assert torch.allclose(moved, gamma * slope.clamp(max=1.0), rtol=1e-12)
        # the env-unit step is the same on every checkpoint (its direction is grad_x for an isotropic scale)
        expected = gamma * grad_env / grad_env.norm(dim=-1).amax(-1)[:, None, None] * slope.clamp(max=1)[:, None, None]
        assert torch.allclose(env_step, expected, rtol=1e-10, atol=1e-14)


def test_stable_length_saturates_at_slope_one_and_is_zero_without_a_gradient():
    units = torch.ones(1, 4, 2, dtype=torch.float64)
    grad = torch.zeros(3, 4, 2, dtype=torch.float64)
    grad[0, 1] = torch.tensor([0.3, 0.4])  # slope 0.5: half the step
    grad[1, 2] = torch.tensor([6.0, 8.0])  # slope 10: the full step, not 10x
    lam = stable_step_scale(grad, grad, 0.2, units)
    moved = (lam[:, None, None] * grad).norm(dim=-1).amax(-1)
    assert torch.allclose(moved, torch.tensor([0.1, 0.2, 0.0], dtype=torch.float64))


def test_equal_step_length_across_projections_and_inpainted_entries_ignored():
    units = torch.ones(1, 6, 2, dtype=torch.float64)
    grad = 2.0 * _randn(2, 6, 2, seed=1)
    grad[:, 0] = 100.0  # an inpainted waypoint's gradient must not shrink the step of the others
    free = torch.ones(2, 6, 2, dtype=torch.bool)
    free[:, 0] = False
    free_grad = grad.masked_fill(~free, 0.0)
    shorter = 0.3 * remove_component(free_grad, _randn(2, 6, 2, seed=2).masked_fill(~free, 0.0))
    for direction in (free_grad, shorter):
        lam = stable_step_scale(direction, grad, 0.05, units, free)
        moved = (lam[:, None, None] * direction.masked_fill(~free, 0.0)).norm(dim=-1).amax(-1)
        assert torch.allclose(moved, torch.full((2,), 0.05, dtype=torch.float64))


@pytest.mark.parametrize("kind,eta", [("ddpm", 0.0), ("ddim", 0.0), ("ddim", 0.5)])
def test_tweedie_coefficient_is_how_a_prev_moves_with_a0_hat(kind, eta):
    """c_t = d a_{t-1} / d a0_hat at fixed a_t: shift a0_hat through the classifier-guidance noise edit."""
    scheduler = make_scheduler(SCHEDULER, kind)
    scheduler.set_timesteps(10)
    coef = tweedie_coefficients(*inference_schedule(scheduler), kind, eta)
    assert coef[-1] == pytest.approx(1.0) and bool((coef > 0).all())
    a_t, eps, shift = _randn(3, 8, 2, seed=3), _randn(3, 8, 2, seed=4), 1e-3 * _randn(3, 8, 2, seed=5)
    kw = {"eta": eta} if kind == "ddim" else {}
    for i, t in enumerate(scheduler.timesteps):
        ab = scheduler.alphas_cumprod[t].double()
        moved_eps = eps - (ab / (1 - ab)).sqrt() * shift  # a0_hat + shift at the same a_t
        base = scheduler.step(eps, t, a_t, generator=torch.Generator().manual_seed(0), **kw)
        moved = scheduler.step(moved_eps, t, a_t, generator=torch.Generator().manual_seed(0), **kw)
        assert torch.allclose(moved.pred_original_sample - base.pred_original_sample, shift, atol=1e-12)
        assert torch.allclose(moved.prev_sample - base.prev_sample, coef[i] * shift, atol=1e-12), (kind, i)


class _Distance:
    """L = |x_H - goal| (length units: slope 1), its gradient in closed form."""

    def __init__(self, goal):
        self.goal = goal

    def gradient(self, x):
        g = torch.zeros_like(x)
        offset = x[:, -1] - self.goal
        g[:, -1] = offset / offset.norm(dim=-1, keepdim=True).clamp_min(1e-30)
        return g


def test_stable_flow_walks_gamma_along_the_loss_and_stops_at_its_minimum():
    x0 = torch.zeros(2, 4, 2, dtype=torch.float64)
    goal = torch.tensor([0.3, 0.4], dtype=torch.float64)  # 0.5 away
    loss = _Distance(goal)
    cfg = FPGConfig(method="tg", guidance_step="stable", gamma=0.2, guidance_substep=0.01)
    out = guidance_perturbation(cfg, None, tweedie=x0, gradient=loss.gradient, project=lambda g: g, coefficient=0.5)
    assert torch.allclose(out[:, -1], 0.5 * 0.2 * goal / 0.5, atol=1e-12)  # c_t * gamma along the gradient
    assert torch.equal(out[:, :-1], torch.zeros_like(out[:, :-1]))
    far = guidance_perturbation(FPGConfig(method="tg", guidance_step="stable", gamma=3.0), None, tweedie=x0,
                                gradient=loss.gradient, project=lambda g: g)
    assert (far[:, -1] - goal).norm(dim=-1).max() <= 0.01 + 1e-12  # within one inner step of the minimum


def test_stable_flow_stays_in_the_fisher_tangent_space():
    normal = _randn(3, 5, 2, seed=6)
    cfg = FPGConfig(method="fpg", guidance_step="stable", gamma=0.5, guidance_substep=0.02)
    out = guidance_perturbation(cfg, None, tweedie=_randn(3, 5, 2, seed=7),
                                gradient=lambda x: torch.sin(3 * x) + x.pow(2),
                                project=lambda g: project_direction("fpg", g, normal))
    assert out.abs().max() > 0.01
    assert row_cosine(out, normal).abs().max() < 1e-10


def test_action_units_of_the_normaliser(policy64):
    shape = (1, policy64.horizon, 2)
    assert torch.equal(action_units(policy64, *shape[1:], torch.float64), torch.ones(shape, dtype=torch.float64))
    policy64.action_normalizer.scale.fill_(4.0)  # a = 4 x + offset: a quarter env unit per normalised unit
    units = action_units(policy64, *shape[1:], torch.float64)
    assert torch.allclose(units, torch.full(shape, 0.25, dtype=torch.float64))


def test_sampler_stable_steps_are_bounded_and_keep_inpainting(policy64, cond64):
    mask = torch.zeros(2, policy64.horizon, 2, dtype=torch.bool)
    mask[:, 0] = True
    values = torch.zeros(2, policy64.horizon, 2, dtype=torch.float64)
    values[:, 0] = torch.tensor([-0.5, 0.25], dtype=torch.float64)
    for method in ("tg", "fpg-ops", "fpg"):
        cfg = FPGConfig(method=method, seed=0, gamma=0.05, guidance_step="stable")
        sampler = GuidedSampler(policy64, cfg, GoalReachingLoss(goal=[3.0, 3.0]))
        res = sampler.sample(cond64, inpainting=Inpainting(mask, values))
        assert torch.equal(res.actions[:, :, 0], values[:, None, 0].expand(-1, 4, -1))
        coef = tweedie_coefficients(*inference_schedule(sampler.make_scheduler()))
        lengths = res.diagnostics["guidance_step_length"]  # (B, K, S): a_{t-1}'s furthest-waypoint move
        assert bool((lengths <= 0.05 * coef[None, None] + 1e-9).all())
        # GoalReachingLoss is far from the goal (slope > 1): every step is the full c_t * gamma
        assert torch.allclose(lengths, (0.05 * coef).expand_as(lengths), rtol=1e-3), method


def test_bad_guidance_step_settings():
    with pytest.raises(ValueError, match="guidance_step"):
        FPGConfig(guidance_step="huge")
    with pytest.raises(ValueError, match="guidance_substep"):
        FPGConfig(guidance_substep=0.0)
