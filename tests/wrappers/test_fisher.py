"""FDS estimators, TFDS, CFDS and the truncation error."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from fpg_gym.wrappers import FPGConfig, GuidedSampler, chain_fds, full_chain_weights, tfds_weights, truncation_bound
from fpg_gym.wrappers.fisher import exact_jacobian, exact_sq_norm, hutchinson_sq_norm, ops_normal, rademacher, step_fds


def _eps(policy, cond, t=40, seed=0):
    gen = torch.Generator().manual_seed(seed)
    actions = torch.randn(cond.shape[0], policy.horizon, policy.action_dim, generator=gen, dtype=cond.dtype)
    tb = torch.full((cond.shape[0],), t)
    c = cond.detach().requires_grad_(True)
    return actions, tb, c, policy.predict_eps(actions, tb, c)


def test_exact_matches_full_jacobian(policy64, cond64):
    _, _, c, eps = _eps(policy64, cond64)
    jac = exact_jacobian(eps, c)
    assert torch.allclose(exact_sq_norm(eps, c), jac.pow(2).sum((1, 2)))


def test_hutchinson_agrees_with_exact_within_sampling_error(policy64, cond64):
    _, _, c, eps = _eps(policy64, cond64)
    exact = exact_sq_norm(eps, c)
    gen = torch.Generator().manual_seed(0)
    probes = torch.stack([rademacher(eps.shape, gen, eps.dtype) for _ in range(2000)])
    per_probe = torch.stack(
        [hutchinson_sq_norm(eps, c, probes=probes[i : i + 1], retain_graph=True) for i in range(2000)]
    )
    mean, sem = per_probe.mean(0), per_probe.std(0) / np.sqrt(2000)
    assert torch.all((mean - exact).abs() < 4 * sem), (mean, exact, sem)
    # and a single probe is not exact: the test can tell the two apart
    assert not torch.allclose(per_probe[0], exact)


@pytest.mark.parametrize("weighting", ["paper", "propagation", "uniform"])
def test_tfds_is_the_weighted_sum_it_defines(policy64, cond64, weighting):
    cfg = FPGConfig(method="none", fds_estimator="exact", tfds_weighting=weighting, seed=0, tail_steps=4)
    sampler = GuidedSampler(policy64, cfg)
    res = sampler.sample(cond64, return_trajectory=True)
    scheduler = sampler.make_scheduler()
    w = tfds_weights(scheduler, 4, weighting)
    traj = res.diagnostics["trajectory"].reshape(-1, 10, policy64.horizon, 2)
    cond_rows = cond64.repeat_interleave(cfg.num_candidates, 0)
    expected = torch.zeros(traj.shape[0], dtype=torch.float64)
    for i, t in enumerate(scheduler.timesteps):
        if i < 6:
            assert torch.isnan(res.step_fds[..., i]).all()
            continue
        tb = torch.full((traj.shape[0],), int(t))
        fds = step_fds(lambda a, c, tb=tb: policy64.predict_eps(a, tb, c), traj[:, i], cond_rows,
                       scheduler.alphas_cumprod[t].double(), "exact")
        assert torch.allclose(fds.reshape(2, 4), res.step_fds[..., i])
        expected += w[i] * fds
    assert torch.allclose(res.tfds.reshape(-1), expected)


def test_tfds_weight_definitions():
    from diffusers import DDPMScheduler

    sched = DDPMScheduler(num_train_timesteps=100, beta_schedule="squaredcos_cap_v2")
    sched.set_timesteps(10)
    ab = sched.alphas_cumprod.double()[sched.timesteps]
    ab_prev = torch.cat([ab[1:], torch.ones(1, dtype=torch.float64)])
    rho2 = (1 - (1 - ab / ab_prev) / 2) ** 2
    paper = full_chain_weights(sched, "paper")
    prop = full_chain_weights(sched, "propagation")
    for i in range(10):
        assert paper[i] == pytest.approx(float(torch.prod(rho2[:i])))
        assert prop[i] == pytest.approx(float(torch.prod(rho2[i + 1 :])))
    assert torch.equal(full_chain_weights(sched, "uniform"), torch.ones(10, dtype=torch.float64))
    tail = tfds_weights(sched, 4, "paper")
    assert torch.all(tail[:6] == 0) and torch.allclose(tail[6:], paper[6:])
    assert truncation_bound(full_chain_weights(sched, "uniform"), 4) == pytest.approx(6 / 4)


def test_chain_fds_truncation(policy64, cond64):
    res = chain_fds(policy64, cond64, FPGConfig(method="none", tail_steps=4), num_probes=4)
    assert res.contributions.shape == (2, 10)
    assert torch.all((res.eta_measured >= 0) & (res.eta_measured <= 1))
    assert torch.all(res.kappa > 0) and torch.all(torch.isfinite(res.eta_bound))
    full = chain_fds(policy64, cond64, FPGConfig(method="none", num_inference_steps=3, tail_steps=3), num_probes=4)
    assert torch.allclose(full.eta_measured, torch.zeros(2, dtype=torch.float64), atol=1e-12)
    one = chain_fds(policy64, cond64, FPGConfig(method="none", num_inference_steps=1, tail_steps=1), num_probes=4)
    assert torch.allclose(one.cfds, one.contributions[:, 0])


def test_ops_normal_is_head_gradient(policy64, cond64):
    actions, tb, c, _ = _eps(policy64, cond64)
    eps, h = policy64.eps_and_head_input(actions, tb, c)
    (g_h,) = torch.autograd.grad(0.5 * eps.pow(2).sum(), h)
    w = policy64.head_weight
    q = ops_normal(eps, w)
    # W g_h per time step equals q = W W^T eps
    assert torch.allclose(torch.einsum("ac,bch->bha", w, g_h), q)
