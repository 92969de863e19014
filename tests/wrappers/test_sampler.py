"""The sampler against plain diffusers loops, inpainting, noise projection and bad input."""

from __future__ import annotations

import pytest
import torch
from diffusers import DDIMScheduler, DDPMScheduler

from fpg_gym.policies import Inpainting
from fpg_gym.wrappers import FPGConfig, GoalReachingLoss, GuidedSampler


def _plain_loop(policy, cond, noise, scheduler, steps, generator, **kw):
    scheduler.set_timesteps(steps)
    x = noise.clone()
    rows = cond.repeat_interleave(noise.shape[0] // cond.shape[0], 0)
    with torch.no_grad():
        for t in scheduler.timesteps:
            eps = policy.predict_eps(x, torch.full((x.shape[0],), int(t)), rows)
            x = scheduler.step(eps, t, x, generator=generator, **kw).prev_sample
    return x


@pytest.mark.parametrize("kind,eta", [("ddpm", 0.0), ("ddim", 0.0), ("ddim", 1.0)])
@pytest.mark.parametrize("steps", [10, 4])
def test_none_reproduces_diffusers_exactly(policy64, cond64, kind, eta, steps):
    noise = torch.randn(8, policy64.horizon, 2, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    cfg = FPGConfig(method="none", scheduler=kind, ddim_eta=eta, num_inference_steps=steps, tail_steps=min(4, steps))
    res = GuidedSampler(policy64, cfg).sample(cond64, initial_noise=noise, generator=torch.Generator().manual_seed(9))
    sc = policy64.scheduler_config
    if kind == "ddpm":
        plain = _plain_loop(policy64, cond64, noise, DDPMScheduler(**sc), steps, torch.Generator().manual_seed(9))
    else:
        sc = {k: v for k, v in sc.items() if k != "variance_type"}
        sched = DDIMScheduler(**sc, set_alpha_to_one=True, steps_offset=0)
        plain = _plain_loop(policy64, cond64, noise, sched, steps, torch.Generator().manual_seed(9), eta=eta)
    assert torch.equal(res.actions.reshape(8, policy64.horizon, 2), plain)


def test_inpainting_is_kept(policy64, cond64):
    mask = torch.zeros(2, policy64.horizon, 2, dtype=torch.bool)
    mask[:, 0] = True
    mask[:, -1] = True
    values = torch.zeros(2, policy64.horizon, 2, dtype=torch.float64)
    values[:, 0] = torch.tensor([-0.5, 0.25], dtype=torch.float64)
    values[:, -1] = torch.tensor([0.75, -0.1], dtype=torch.float64)
    for method in ("none", "tg", "fpg-ops"):
        res = GuidedSampler(policy64, FPGConfig(method=method, seed=0), GoalReachingLoss(goal=[1, 1])).sample(
            cond64, inpainting=Inpainting(mask, values)
        )
        out = res.actions  # (B, K, H, A)
        assert torch.equal(out[:, :, 0], values[:, None, 0].expand(-1, 4, -1))
        assert torch.equal(out[:, :, -1], values[:, None, -1].expand(-1, 4, -1))


def test_guidance_moves_samples_towards_the_goal(trained_policy):
    cond = trained_policy.encode({"obs": torch.zeros(1, 2, 3)})
    goal = torch.tensor([1.0, 0.6])
    dist = {}
    for method in ("none", "tg", "fpg-ops"):
        cfg = FPGConfig(method=method, seed=0, gamma=0.1, num_candidates=16)
        res = GuidedSampler(trained_policy, cfg, GoalReachingLoss(goal=goal.tolist())).sample(cond)
        final = trained_policy.unnormalize_action(res.actions)[0, :, -1]
        dist[method] = (final - goal).norm(dim=-1).mean().item()
    assert dist["tg"] < dist["none"]
    assert dist["fpg-ops"] < dist["none"]


def test_noise_projection_without_loss(policy64, cond64):
    noise = torch.randn(8, policy64.horizon, 2, generator=torch.Generator().manual_seed(3), dtype=torch.float64)

    def run(method, kind):
        cfg = FPGConfig(method=method, scheduler=kind, seed=0)
        gen = torch.Generator().manual_seed(1)
        return GuidedSampler(policy64, cfg).sample(cond64, initial_noise=noise, generator=gen)

    base = run("none", "ddpm")
    for method in ("fpg", "fpg-ops"):
        proj = run(method, "ddpm")
        assert proj.diagnostics["noise_projected"]
        assert not torch.allclose(proj.actions, base.actions)
        # deterministic DDIM: nothing to project, and it says so
        det = run(method, "ddim")
        assert not det.diagnostics["guidance_active"]
        assert torch.equal(det.actions, run("none", "ddim").actions)


@pytest.mark.parametrize(
    "kwargs,needle",
    [
        ({"method": "fgp"}, "method"),
        ({"gamma": -0.1}, "gamma"),
        ({"tail_steps": 11}, "tail_steps"),
        ({"num_candidates": 0}, "num_candidates"),
        ({"scheduler": "euler"}, "scheduler"),
        ({"blending": "mean"}, "blending"),
        ({"tfds_weighting": "x"}, "tfds_weighting"),
        ({"seed": "a"}, "seed"),
        ({"seed": -1}, "seed"),
        ({"seed": 1.5}, "seed"),
        ({"seed": True}, "seed"),
        ({"normal": "exakt", "method": "fpg"}, "normal"),
        ({"normal": "exact", "method": "fpg-ops"}, "normal"),
        ({"normal": "ops", "method": "fpg"}, "normal"),
        ({"num_probes": 0}, "num_probes"),
        ({"probe_chunk": 0}, "probe_chunk"),
        ({"method": "fpg", "normal": "subspace", "num_probes": 4, "subspace_rank": 4}, "subspace_rank"),
        ({"normal_point": "a_0"}, "normal_point"),
        ({"match_step_length": "yes"}, "match_step_length"),
        ({"gamma": "0.1"}, "gamma"),
        ({"fd_step": 0}, "fd_step"),
    ],
)
def test_bad_config(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        FPGConfig(**kwargs)


def test_config_names_the_estimator_and_keeps_the_methods():
    assert [FPGConfig(method=m).resolved_normal() for m in ("none", "tg", "fpg", "fpg-fd", "fpg-paper", "fpg-ops")] \
        == [None, None, "exact", "exact-fd", "hutchinson", "ops"]
    assert FPGConfig(method="fpg-paper").resolved_num_probes("normal") == 1
    assert FPGConfig(method="fpg", normal="subspace").resolved_num_probes("normal") == 8
    assert FPGConfig(method="tg", normal="exact").resolved_normal() is None  # none / tg ignore it
    assert FPGConfig(guidance_point="a_prev").resolved_normal_point() == "a_prev"
    # dataclasses.replace (how the protocols switch methods) keeps working from any base
    from dataclasses import replace

    assert replace(FPGConfig(method="fpg", normal="hutchinson", num_probes=4), method="tg").method == "tg"
    assert FPGConfig.from_value({"method": "none", "seed": 3}) == FPGConfig(method="none", seed=3)
    with pytest.raises(ValueError, match="unknown FPGConfig fields.*'sed'"):
        FPGConfig.from_value({"sed": 3})
    with pytest.raises(ValueError, match="config must be"):
        FPGConfig.from_value(["fpg"])


def test_sampler_refuses_more_steps_than_the_checkpoint_trained(policy_factory):
    policy = policy_factory(scheduler={"num_train_timesteps": 8})
    with pytest.raises(ValueError, match="num_inference_steps=10 exceeds.*num_train_timesteps=8"):
        GuidedSampler(policy, FPGConfig(method="none"))
    GuidedSampler(policy, FPGConfig(method="none", num_inference_steps=8, tail_steps=4))


@pytest.mark.parametrize("guidance", ["tsdf", {"tsdf": 1}, 3])
def test_guidance_must_be_losses(policy64, guidance):
    with pytest.raises(ValueError, match="guidance must be a GuidanceLoss"):
        GuidedSampler(policy64, FPGConfig(method="tg"), guidance)


def test_bad_shapes(policy64, cond64):
    sampler = GuidedSampler(policy64, FPGConfig(method="fpg-ops", seed=0))
    with pytest.raises(ValueError, match="global_cond"):
        sampler.sample(cond64[:, :5])
    with pytest.raises(ValueError, match="NaN"):
        sampler.sample(cond64 * float("nan"))
    with pytest.raises(ValueError, match="initial_noise"):
        sampler.sample(cond64, initial_noise=torch.zeros(3, 8, 2))
    with pytest.raises(ValueError, match="n_obs_steps"):
        policy64.encode({"obs": torch.zeros(2, 3, 3)})
    with pytest.raises(ValueError, match="NaN"):
        policy64.encode({"obs": torch.full((2, 2, 3), float("nan"))})
    with pytest.raises(ValueError, match="sample must be"):
        policy64.predict_eps(torch.zeros(2, 8, 3), torch.zeros(2, dtype=torch.long), cond64)


def test_ops_eps_probe_is_the_papers_g_c(policy64, cond64):
    """ops_fds_probe='eps': the FDS probe is eps itself, i.e. ||J_C^T eps||^2 (the paper's g_c)."""
    from fpg_gym.wrappers.fisher import fds_coefficient

    cfg = FPGConfig(method="fpg-ops", ops_fds_probe="eps", seed=0, tail_steps=1)
    sampler = GuidedSampler(policy64, cfg, GoalReachingLoss(goal=[0.5, 0.5]))
    res = sampler.sample(cond64, return_trajectory=True)
    scheduler = sampler.make_scheduler()
    t = scheduler.timesteps[-1]
    a_last = res.diagnostics["trajectory"][:, :, -1].reshape(-1, policy64.horizon, 2)
    c = cond64.repeat_interleave(4, 0).requires_grad_(True)
    eps = policy64.predict_eps(a_last, torch.full((8,), int(t)), c)
    (g_c,) = torch.autograd.grad(eps, c, eps.detach())
    expected = fds_coefficient(scheduler.alphas_cumprod[t]) * g_c.pow(2).sum(1)
    assert torch.allclose(res.step_fds[..., -1].reshape(-1), expected)


def test_tweedie_guidance_point(trained_policy):
    cond = trained_policy.encode({"obs": torch.zeros(1, 2, 3)})
    goal = torch.tensor([1.0, 0.6])
    final = {}
    for point in ("a_t", "tweedie", "a_prev"):
        cfg = FPGConfig(method="tg", guidance_point=point, seed=0, gamma=0.1, num_candidates=8)
        res = GuidedSampler(trained_policy, cfg, GoalReachingLoss(goal=goal.tolist())).sample(cond)
        final[point] = trained_policy.unnormalize_action(res.actions)[0, :, -1]
    base = GuidedSampler(trained_policy, FPGConfig(method="none", seed=0, num_candidates=8)).sample(cond)
    base_dist = (trained_policy.unnormalize_action(base.actions)[0, :, -1] - goal).norm(dim=-1).mean()
    for point in final:
        assert (final[point] - goal).norm(dim=-1).mean() < base_dist
    assert not torch.allclose(final["a_t"], final["tweedie"])


def test_project_noise_together_with_a_loss(policy64, cond64):
    noise = torch.randn(8, policy64.horizon, 2, generator=torch.Generator().manual_seed(3), dtype=torch.float64)

    def run(project):
        cfg = FPGConfig(method="fpg-ops", seed=0, project_noise=project)
        res = GuidedSampler(policy64, cfg, GoalReachingLoss(goal=[0.5, 0.5])).sample(
            cond64, initial_noise=noise, generator=torch.Generator().manual_seed(1))
        return res

    plain, both = run(None), run(True)
    assert not plain.diagnostics["noise_projected"] and both.diagnostics["noise_projected"]
    assert not torch.allclose(plain.actions, both.actions)


def _diffusers_scheduler(kind, **config):
    base = {"num_train_timesteps": 100, "beta_schedule": "squaredcos_cap_v2", "clip_sample": True}
    base.update(config)
    if kind == "ddpm":
        return DDPMScheduler(**base)
    base.pop("variance_type", None)
    return DDIMScheduler(**base, set_alpha_to_one=True, steps_offset=0)


@pytest.mark.parametrize("kind,eta,config", [
    ("ddpm", 0.0, {"variance_type": "fixed_small"}),
    ("ddpm", 0.0, {"variance_type": "fixed_small_log"}),
    ("ddpm", 0.0, {"variance_type": "fixed_small", "clip_sample": False}),
    ("ddim", 0.0, {}),
    ("ddim", 0.5, {"clip_sample_range": 0.5}),
])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_step_plan_is_bitwise_the_scheduler_step(kind, eta, config, dtype):
    from fpg_gym.wrappers.sampler import step_plan

    scheduler = _diffusers_scheduler(kind, **config)
    scheduler.set_timesteps(7)
    plan = step_plan(scheduler, kind, eta, dtype)
    assert plan is not None
    draws = torch.Generator().manual_seed(5)
    kwargs = {"eta": eta} if kind == "ddim" else {}
    for i, t in enumerate(scheduler.timesteps):
        x = 2.0 * torch.randn((4, 8, 3), generator=draws, dtype=dtype)
        eps = torch.randn((4, 8, 3), generator=draws, dtype=dtype)
        for seeds in ([1], [2, 3, 4, 5]):
            ours, theirs = ([torch.Generator().manual_seed(s) for s in seeds] for _ in range(2))
            mine = plan.step(i, eps, x, ours if len(seeds) > 1 else ours[0])
            ref = scheduler.step(eps, t, x, generator=theirs if len(seeds) > 1 else theirs[0], **kwargs).prev_sample
            assert torch.equal(mine, ref) and torch.equal(mine.signbit(), ref.signbit())
            assert all(torch.equal(a.get_state(), b.get_state()) for a, b in zip(ours, theirs, strict=True))


@pytest.mark.parametrize("kind,config", [("ddpm", {"variance_type": "fixed_large"}),
                                         ("ddpm", {"thresholding": True}),
                                         ("ddim", {"prediction_type": "sample"})])
def test_step_plan_leaves_other_settings_to_the_scheduler(kind, config):
    from fpg_gym.wrappers.sampler import step_plan

    scheduler = _diffusers_scheduler(kind, **config)
    scheduler.set_timesteps(5)
    assert step_plan(scheduler, kind, 0.0, torch.float32) is None


@pytest.mark.parametrize("kind,eta,tail", [("ddpm", 0.0, 0), ("ddpm", 0.0, 2), ("ddim", 0.0, 0), ("ddim", 0.7, 3)])
def test_unguided_steps_are_the_same_with_and_without_the_step_plan(policy64, cond64, monkeypatch, kind, eta, tail):
    import fpg_gym.wrappers.sampler as sampler_module

    cfg = FPGConfig(method="none", scheduler=kind, ddim_eta=eta, num_inference_steps=6, tail_steps=tail,
                    num_candidates=3, seed=4)
    mask = torch.zeros((cond64.shape[0], policy64.horizon, 2), dtype=torch.bool)
    mask[:, 0] = True
    inpaint = Inpainting(mask, torch.full(mask.shape, 0.3, dtype=torch.float64))

    def run(generator):
        return GuidedSampler(policy64, cfg).sample(cond64, inpainting=inpaint, generator=generator)

    fast = [run(None), run([torch.Generator().manual_seed(s) for s in range(cond64.shape[0])])]
    assert GuidedSampler(policy64, cfg)._step_plan(GuidedSampler(policy64, cfg)._schedule()[0], torch.float64)
    monkeypatch.setattr(sampler_module, "step_plan", lambda *args: None)
    slow = [run(None), run([torch.Generator().manual_seed(s) for s in range(cond64.shape[0])])]
    for a, b in zip(fast, slow, strict=True):
        assert torch.equal(a.actions, b.actions)
        assert torch.equal(a.tfds, b.tfds)
        assert torch.equal(a.step_fds.nan_to_num(-1.0), b.step_fds.nan_to_num(-1.0))
