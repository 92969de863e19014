"""Timestep spacing (``FPGConfig.timestep_spacing``): which training timesteps the reverse steps visit, and that
every step ends at the next visited one (policies/adapter.py ``VisitedDDIMScheduler``, wrappers/sampler.py)."""

from __future__ import annotations

import pytest
import torch
from diffusers import DDIMScheduler

from fpg_gym.policies.adapter import TIMESTEP_SPACINGS, VisitedDDIMScheduler, make_scheduler
from fpg_gym.wrappers import FPGConfig, GoalReachingLoss, GuidedSampler
from fpg_gym.wrappers.guidance_step import tweedie_coefficients
from fpg_gym.wrappers.sampler import inference_schedule, step_plan

#: NoMaD's schedule: 10 training timesteps; 4 reverse steps do not divide it
NOMAD = {"num_train_timesteps": 10, "beta_schedule": "squaredcos_cap_v2", "clip_sample": True,
         "prediction_type": "epsilon", "variance_type": "fixed_small"}
VISITED = {"leading": [6, 4, 2, 0], "trailing": [9, 7, 4, 1], "linspace": [9, 6, 3, 0]}


def _randn(*shape, seed=0, dtype=torch.float64):
    return torch.randn(*shape, generator=torch.Generator().manual_seed(seed), dtype=dtype)


def _scheduler(kind, spacing, steps=4, config=NOMAD):
    scheduler = make_scheduler(config, kind, spacing)
    scheduler.set_timesteps(steps)
    return scheduler


@pytest.mark.parametrize("kind", ["ddpm", "ddim"])
@pytest.mark.parametrize("spacing", TIMESTEP_SPACINGS)
def test_visited_timesteps_and_each_step_ends_at_the_next_one(kind, spacing):
    scheduler = _scheduler(kind, spacing)
    assert [int(t) for t in scheduler.timesteps] == VISITED[spacing]
    if kind == "ddim" and not isinstance(scheduler, VisitedDDIMScheduler):  # diffusers' DDIM: t - T // S
        landing = [max(int(t) - 10 // 4, -1) for t in scheduler.timesteps]
    else:
        landing = [int(scheduler.previous_timestep(t)) for t in scheduler.timesteps]
    assert landing == VISITED[spacing][1:] + [-1]


def test_diffusers_ddim_with_trailing_spacing_lands_between_visited_timesteps():
    """Why VisitedDDIMScheduler exists: diffusers' DDIM steps to t - T // S, not to the next visited t."""
    theirs = DDIMScheduler(**{k: v for k, v in NOMAD.items() if k != "variance_type"}, set_alpha_to_one=True,
                           steps_offset=0, timestep_spacing="trailing")
    theirs.set_timesteps(4)
    ours = _scheduler("ddim", "trailing")
    x, eps = _randn(2, 8, 2, seed=1), _randn(2, 8, 2, seed=2)
    t = ours.timesteps[1]  # 7: diffusers lands on 5, the next visited timestep is 4
    assert not torch.allclose(theirs.step(eps, t, x).prev_sample, ours.step(eps, t, x).prev_sample)


@pytest.mark.parametrize("spacing", ["trailing", "linspace"])
@pytest.mark.parametrize("eta", [0.0, 0.6])
def test_visited_ddim_step_is_the_ddim_update_to_the_next_visited_timestep(spacing, eta):
    scheduler = _scheduler("ddim", spacing)
    abar = scheduler.alphas_cumprod.double()
    x = 1.5 * _randn(3, 8, 2, seed=3)
    for i, t in enumerate(scheduler.timesteps):
        eps = _randn(3, 8, 2, seed=10 + i)
        prev = VISITED[spacing][i + 1] if i + 1 < 4 else None
        ab, ab_prev = abar[int(t)], (abar[prev] if prev is not None else torch.tensor(1.0, dtype=torch.float64))
        x0 = ((x - (1 - ab).sqrt() * eps) / ab.sqrt()).clamp(-1, 1)
        sigma = eta * ((1 - ab_prev) / (1 - ab) * (1 - ab / ab_prev)).sqrt()
        noise = torch.randn(x.shape, generator=torch.Generator().manual_seed(i), dtype=x.dtype)
        expected = ab_prev.sqrt() * x0 + (1 - ab_prev - sigma**2).sqrt() * eps + sigma * noise
        out = scheduler.step(eps, t, x, eta=eta, generator=torch.Generator().manual_seed(i))
        assert torch.allclose(out.pred_original_sample, x0, atol=1e-6)  # float32 alphas_cumprod
        assert torch.allclose(out.prev_sample, expected, atol=1e-6), (spacing, i)
        x = out.prev_sample


@pytest.mark.parametrize("eta", [0.0, 0.7])
def test_visited_ddim_with_leading_spacing_is_diffusers_ddim(eta):
    theirs = _scheduler("ddim", "leading")
    assert type(theirs) is DDIMScheduler
    ours = VisitedDDIMScheduler.from_config(theirs.config)
    ours.set_timesteps(4)
    a = b = _randn(3, 8, 2, seed=4, dtype=torch.float32)
    for i, t in enumerate(theirs.timesteps):
        eps = _randn(3, 8, 2, seed=20 + i, dtype=torch.float32)
        a = theirs.step(eps, t, a, eta=eta, generator=torch.Generator().manual_seed(i)).prev_sample
        b = ours.step(eps, t, b, eta=eta, generator=torch.Generator().manual_seed(i)).prev_sample
        assert torch.equal(a, b)


@pytest.mark.parametrize("kind,eta", [("ddpm", 0.0), ("ddim", 0.0), ("ddim", 0.5)])
@pytest.mark.parametrize("spacing", TIMESTEP_SPACINGS)
def test_precomputed_plan_and_tweedie_coefficients_follow_the_spacing(kind, eta, spacing):
    scheduler = _scheduler(kind, spacing)
    assert step_plan(scheduler, kind, eta, torch.float32) is not None  # verified bitwise against scheduler.step
    ab_t, ab_prev = inference_schedule(scheduler)
    abar = scheduler.alphas_cumprod.double()
    assert torch.equal(ab_t, abar[VISITED[spacing]])
    assert torch.equal(ab_prev, torch.cat([abar[VISITED[spacing][1:]], torch.ones(1, dtype=torch.float64)]))
    # c_t = d a_{t-1} / d a0_hat (the stable guidance step) at the spacing's own steps (no clipping: linear)
    scheduler = _scheduler(kind, spacing, config={**NOMAD, "clip_sample": False})
    coef = tweedie_coefficients(*inference_schedule(scheduler), kind, eta)
    x, eps, shift = _randn(2, 8, 2, seed=5), _randn(2, 8, 2, seed=6), 1e-3 * _randn(2, 8, 2, seed=7)
    kw = {"eta": eta} if kind == "ddim" else {}
    for i, t in enumerate(scheduler.timesteps):
        ab = abar[int(t)]
        moved_eps = eps - (ab / (1 - ab)).sqrt() * shift
        base = scheduler.step(eps, t, x, generator=torch.Generator().manual_seed(0), **kw)
        moved = scheduler.step(moved_eps, t, x, generator=torch.Generator().manual_seed(0), **kw)
        assert torch.allclose(moved.prev_sample - base.prev_sample, coef[i] * shift, atol=1e-12), (kind, spacing, i)


def test_sampler_visits_the_configured_timesteps(policy64, cond64):
    for spacing in TIMESTEP_SPACINGS:
        for method in ("none", "tg", "fpg-ops"):
            cfg = FPGConfig(method=method, scheduler="ddim", num_inference_steps=4, tail_steps=2, seed=0,
                            timestep_spacing=spacing, blending="weighted")
            sampler = GuidedSampler(policy64, cfg, GoalReachingLoss(goal=[1.0, 1.0]))
            first = int(sampler.make_scheduler().timesteps[0])
            train = int(policy64.scheduler_config["num_train_timesteps"])
            assert first == (train - 1 if spacing != "leading" else (train // 4) * 3)
            res = sampler.sample(cond64)
            assert bool(torch.isfinite(res.actions).all())


def test_trailing_spacing_changes_the_samples(policy64, cond64):
    out = {}
    for spacing in ("leading", "trailing"):
        cfg = FPGConfig(method="none", scheduler="ddim", num_inference_steps=4, seed=0, timestep_spacing=spacing)
        out[spacing] = GuidedSampler(policy64, cfg).sample(cond64).actions
    assert not torch.allclose(out["leading"], out["trailing"])


def test_bad_timestep_spacing_is_a_one_line_error():
    with pytest.raises(ValueError, match="timestep_spacing must be one of"):
        FPGConfig(timestep_spacing="uniform")
    with pytest.raises(ValueError, match="timestep_spacing must be one of"):
        make_scheduler(NOMAD, "ddim", "uniform")


def test_the_docs_figures_of_nomads_schedule():
    """docs/sampler.md and docs/policies_imagenav.md quote NoMaD's schedule at the timesteps leading spacing skips."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    abar = make_scheduler(NOMAD, "ddpm").alphas_cumprod.double()
    sampler_md = (root / "docs" / "sampler.md").read_text()
    assert f"from timestep 6 (`abar` {abar[6]:.2f}), not the noisiest level 9 (`abar` {abar[9]:.5f})" in sampler_md
    assert f"`sqrt({abar[6]:.2f}) = {abar[6].sqrt():.2f}` of the clean chunk" in sampler_md
    assert f"`sqrt(abar_6)` = {abar[6].sqrt():.2f} of the clean chunk" in (root / "docs" / "policies_imagenav.md"
                                                                           ).read_text()
    abar100 = make_scheduler({**NOMAD, "num_train_timesteps": 100}, "ddpm").alphas_cumprod.double()
    assert f"starts at timestep 90, where `sqrt(abar)` is {abar100[90].sqrt():.2f}" in sampler_md.replace("\n", " ")
    for spacing, visited in VISITED.items():
        assert f"| `\"{spacing}\"`" in sampler_md and ", ".join(map(str, visited)) in sampler_md
