"""FPG / FPG-OPS projections: orthogonality, Fisher drift order, backward-pass count."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from fpg_gym.wrappers import FPGConfig, GoalReachingLoss, GuidanceContext, GuidedSampler
from fpg_gym.wrappers.fisher import fisher_normal, remove_component, step_fds


@pytest.mark.parametrize("method", ["fpg", "fpg-ops", "fpg-paper", "fpg-fd"])
def test_update_is_orthogonal_to_the_normal(policy64, cond64, method):
    sampler = GuidedSampler(policy64, FPGConfig(method=method, seed=0), guidance=GoalReachingLoss(goal=[0.5, -0.5]))
    res = sampler.sample(cond64)
    assert res.diagnostics["max_abs_cos_normal_delta"] < 1e-9


def _drift_slope(policy, cond, method: str, t: int = 30) -> float:
    gen = torch.Generator().manual_seed(5)
    actions = torch.randn(cond.shape[0], policy.horizon, 2, generator=gen, dtype=torch.float64)
    tb = torch.full((cond.shape[0],), t)
    sched = policy.scheduler
    ab = sched.alphas_cumprod[t].double()
    eps_fn = lambda a, c: policy.predict_eps(a, tb, c)  # noqa: E731
    loss = GoalReachingLoss(goal=[0.7, 0.3])
    x = actions.clone().requires_grad_(True)
    (u,) = torch.autograd.grad(
        loss(policy.unnormalize_action(x), GuidanceContext(batch_index=torch.arange(cond.shape[0]))).sum(), x
    )
    fds0, g = fisher_normal(eps_fn, actions, cond, ab, "exact")
    delta = remove_component(u, g) if method == "fpg" else u
    delta = delta / delta.flatten(1).norm(dim=1)[:, None, None]
    gammas = np.logspace(-4, -2, 5)
    drifts = []
    for gamma in gammas:
        after = step_fds(eps_fn, actions - gamma * delta, cond, ab, "exact")
        drifts.append((after - fds0).abs().mean().item())
    return float(np.polyfit(np.log(gammas), np.log(drifts), 1)[0])


def test_fisher_drift_order(policy64, cond64):
    slope_fpg = _drift_slope(policy64, cond64, "fpg")
    slope_tg = _drift_slope(policy64, cond64, "tg")
    assert 1.8 < slope_fpg < 2.2, slope_fpg
    assert 0.85 < slope_tg < 1.15, slope_tg


def test_fpg_ops_one_backward_pass_per_fds_step(policy64, cond64):
    calls = []

    def count_backward_through_head(_module, inputs, _output):
        if inputs[0].requires_grad:
            inputs[0].register_hook(lambda grad: calls.append(1))

    handle = policy64.head.register_forward_hook(count_backward_through_head)
    try:
        cfg = FPGConfig(method="fpg-ops", seed=0, num_inference_steps=10, tail_steps=4)
        sampler = GuidedSampler(policy64, cfg, guidance=GoalReachingLoss(goal=[0.5, 0.5]))
        res = sampler.sample(cond64)
    finally:
        handle.remove()
    # one network backward in each of the 4 tail steps (the FDS probe), none elsewhere:
    # g_h = W^T eps is closed form and the task gradient does not touch the network
    assert len(calls) == 4
    assert res.diagnostics["network_backward_passes"] == 4
    fpg = GuidedSampler(policy64, FPGConfig(method="fpg", seed=0), guidance=GoalReachingLoss(goal=[0.5, 0.5]))
    # fpg (exact normal, D = 16 output directions in one stacked chunk): one batched VJP with a graph
    # and one double backward for grad_a I at every step
    assert fpg.sample(cond64).diagnostics["network_backward_passes"] == 20
    paper = GuidedSampler(policy64, FPGConfig(method="fpg-paper", seed=0), guidance=GoalReachingLoss(goal=[0.5, 0.5]))
    assert paper.sample(cond64).diagnostics["network_backward_passes"] == 20


def test_ops_cosine_is_reported(trained_policy):
    cond = trained_policy.encode({"obs": torch.zeros(1, 2, 3)})
    cfg = FPGConfig(method="fpg-ops", seed=0, measure_ops_cosine=True, num_candidates=2)
    res = GuidedSampler(trained_policy, cfg, guidance=GoalReachingLoss(goal=[1.0, 0.0])).sample(cond)
    cos = res.diagnostics["ops_cosine_to_exact"]
    assert 0.0 <= cos <= 1.0 and len(res.diagnostics["ops_cosine_per_step"]) == 10


def test_fisher_drift_measured_per_method(trained_policy):
    cond = trained_policy.encode({"obs": torch.zeros(1, 2, 3)})
    drifts = {}
    for method in ("none", "tg", "fpg"):
        cfg = FPGConfig(method=method, seed=0, measure_drift=True, fds_estimator="exact", gamma=0.02)
        res = GuidedSampler(trained_policy, cfg, guidance=GoalReachingLoss(goal=[1.0, 0.0])).sample(cond)
        drifts[method] = res.diagnostics["fisher_drift_guidance"].mean().item()
    assert drifts["none"] == 0.0
    assert drifts["fpg"] < drifts["tg"]


def test_finite_difference_normal_matches_double_backprop(policy64, cond64):
    from fpg_gym.wrappers.fisher import fisher_normal_fd, rademacher

    gen = torch.Generator().manual_seed(2)
    actions = torch.randn(2, policy64.horizon, 2, generator=gen, dtype=torch.float64)
    tb = torch.full((2,), 30)
    eps_fn = lambda a, c: policy64.predict_eps(a, tb, c)  # noqa: E731
    ab = policy64.scheduler.alphas_cumprod[30].double()
    probes = torch.stack([rademacher((2, policy64.horizon, 2), gen, torch.float64) for _ in range(3)])
    fds_fd, g_fd = fisher_normal_fd(eps_fn, actions, cond64, ab, probes, fd_step=1e-4)
    fds_h, g_h = fisher_normal(eps_fn, actions, cond64, ab, "hutchinson", probes=probes)
    assert torch.allclose(fds_fd, fds_h)
    cos = torch.nn.functional.cosine_similarity(g_fd.flatten(1), g_h.flatten(1))
    assert torch.all(cos > 0.9999), cos
    for normal in (None, "fd"):  # fpg-fd: the exact normal by finite differences; normal='fd': one probe
        sampler = GuidedSampler(policy64, FPGConfig(method="fpg-fd", normal=normal, seed=0),
                                GoalReachingLoss(goal=[0.5, -0.5]))
        assert sampler.sample(cond64).diagnostics["max_abs_cos_normal_delta"] < 1e-9
