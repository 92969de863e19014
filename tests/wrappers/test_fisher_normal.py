"""The Fisher-normal estimators (issue #15): exactness, batching, accuracy of the default, drift order.

All on small random float64 models (``conftest.make_policy``); each test takes a few seconds.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn
from torch.func import jacrev

from fpg_gym.policies import DiffusionPolicyAdapter, Inpainting
from fpg_gym.wrappers import FPGConfig, GoalReachingLoss, GuidanceContext, GuidedSampler
from fpg_gym.wrappers.fisher import (
    fds_coefficient,
    fisher_estimate,
    ops_normal,
    rademacher,
    remove_component,
    row_cosine,
    step_fds,
)


def _states(policy, cond, t: int = 30, seed: int = 2):
    gen = torch.Generator().manual_seed(seed)
    actions = torch.randn(cond.shape[0], policy.horizon, policy.action_dim, generator=gen, dtype=cond.dtype)
    return actions, torch.full((cond.shape[0],), t), policy.scheduler.alphas_cumprod[t].double()


def _jacrev_normal(policy, actions, tb, cond, ab):
    """``grad_a I_t`` row by row with torch.func.jacrev (nested), independent of the sampler's code."""
    coef = fds_coefficient(ab)

    def fds_row(a_row, c_row, t_row):
        jac = jacrev(lambda c: policy.predict_eps(a_row[None], t_row[None], c[None])[0])(c_row)
        return coef * jac.pow(2).sum()

    fds = torch.stack([fds_row(actions[i], cond[i], tb[i]) for i in range(len(actions))])
    normal = torch.stack([jacrev(fds_row)(actions[i], cond[i], tb[i]) for i in range(len(actions))])
    return fds.detach(), normal.detach()


@pytest.mark.parametrize("scheme,chunk", [("autograd", 16), ("autograd", 5), ("fd", 16)])
def test_exact_estimator_equals_jacrev(policy64, cond64, scheme, chunk):
    actions, tb, ab = _states(policy64, cond64)
    fds_ref, normal_ref = _jacrev_normal(policy64, actions, tb, cond64, ab)
    est = fisher_estimate(policy64.predict_eps, actions, tb, cond64, ab, "exact", scheme=scheme, chunk=chunk,
                          fd_step=1e-5)
    assert torch.allclose(est.fds, fds_ref, rtol=1e-10, atol=0)
    tol = 1e-9 if scheme == "autograd" else 1e-6
    assert torch.allclose(est.normal, normal_ref, rtol=tol, atol=tol * normal_ref.abs().max())
    # D = 16 output directions in ceil(16 / chunk) stacked chunks, two passes each
    assert est.network_passes == 2 * -(-16 // chunk)


def test_batched_probes_equal_the_loop(policy64, cond64):
    actions, tb, ab = _states(policy64, cond64)
    gen = torch.Generator().manual_seed(4)
    probes = torch.stack([rademacher(actions.shape, gen, actions.dtype) for _ in range(6)])
    # the loop: one VJP per probe on one forward graph, then one double backward
    a = actions.clone().requires_grad_(True)
    c = cond64.clone().requires_grad_(True)
    eps = policy64.predict_eps(a, tb, c)
    total = 0
    for v in probes:
        (w,) = torch.autograd.grad(eps, c, v, create_graph=True)
        total = total + w.pow(2).sum(1)
    fds_loop = fds_coefficient(ab) * total / len(probes)
    (normal_loop,) = torch.autograd.grad(fds_loop.sum(), a)
    for chunk in (6, 4, 1):
        est = fisher_estimate(policy64.predict_eps, actions, tb, cond64, ab, probes, chunk=chunk)
        assert torch.allclose(est.fds, fds_loop.detach(), rtol=1e-12)
        assert torch.allclose(est.normal, normal_loop, rtol=1e-10, atol=1e-13)
    assert fisher_estimate(policy64.predict_eps, actions, tb, cond64, ab, probes, chunk=6).network_passes == 2
    fd = fisher_estimate(policy64.predict_eps, actions, tb, cond64, ab, probes, scheme="fd", fd_step=1e-5)
    assert torch.allclose(fd.normal, normal_loop, rtol=1e-6, atol=1e-6 * normal_loop.abs().max())


def _trajectory_states(policy, cond, k: int = 4):
    cfg = FPGConfig(method="none", seed=0, num_candidates=k, tail_steps=0)
    sampler = GuidedSampler(policy, cfg)
    traj = sampler.sample(cond, return_trajectory=True).diagnostics["trajectory"]
    b, kk, s, h, a = traj.shape
    return sampler.make_scheduler(), traj.reshape(b * kk, s, h, a), cond.repeat_interleave(kk, 0)


def _estimator_cosines(policy, cond, config: FPGConfig) -> torch.Tensor:
    """|cos| of the configured estimator's normal (the sampler's own code path) to jacrev, over states."""
    scheduler, traj, cond_rows = _trajectory_states(policy, cond)
    sampler = GuidedSampler(policy, config)
    state: dict = {}
    out = []
    for i, t in enumerate(scheduler.timesteps):
        if i % 3:  # every third reverse step keeps the test fast (4 steps x 8 rows = 32 states)
            continue
        a, tb = traj[:, i], torch.full((traj.shape[0],), int(t))
        ab = scheduler.alphas_cumprod[t].double()
        _, normal, _ = sampler._normal(a, tb, ab, cond_rows, sampler.probe_generator, state)
        _, ref = _jacrev_normal(policy, a, tb, cond_rows, ab)
        out.append(row_cosine(normal, ref).abs())
    return torch.cat(out)


def test_default_fpg_estimator_reaches_cosine_0_9(policy64, cond64):
    default = FPGConfig(method="fpg", seed=0)
    assert default.resolved_normal() == "exact"
    cos = _estimator_cosines(policy64, cond64, default)
    assert cos.numel() == 32 and float(cos.median()) >= 0.9, cos
    # the paper's literal one-probe estimate does not: the test can tell them apart
    paper = _estimator_cosines(policy64, cond64, FPGConfig(method="fpg-paper", seed=0))
    assert float(paper.median()) < 0.9, paper.median()


def _drift_slope(policy, cond, config: FPGConfig | None, t: int = 30) -> float:
    """Log-log slope of the mean exact |I_t(a - s d) - I_t(a)| against s, d the unit step of ``config``."""
    actions, tb, ab = _states(policy, cond, t=t, seed=5)
    x = actions.clone().requires_grad_(True)
    loss = GoalReachingLoss(goal=[0.7, 0.3])
    (u,) = torch.autograd.grad(
        loss(policy.unnormalize_action(x), GuidanceContext(batch_index=torch.arange(len(actions)))).sum(), x)
    if config is None:  # tg
        step = u
    else:
        sampler = GuidedSampler(policy, config)
        _, normal, _ = sampler._normal(actions, tb, ab, cond, sampler.probe_generator, {})
        step = remove_component(u, normal)
    step = step / step.flatten(1).norm(dim=1)[:, None, None]
    eps_fn = lambda a, c: policy.predict_eps(a, tb, c)  # noqa: E731
    fds0 = step_fds(eps_fn, actions, cond, ab, "exact")
    lengths = np.geomspace(1e-3, 3e-2, 5)
    drifts = [(step_fds(eps_fn, actions - s * step, cond, ab, "exact") - fds0).abs().mean().item() for s in lengths]
    return float(np.polyfit(np.log(lengths), np.log(drifts), 1)[0])


def test_drift_slope_of_default_fpg_is_second_order(policy64, cond64):
    slope_fpg = _drift_slope(policy64, cond64, FPGConfig(method="fpg", seed=0))
    slope_fd = _drift_slope(policy64, cond64, FPGConfig(method="fpg-fd", seed=0, fd_step=1e-5))
    slope_paper = _drift_slope(policy64, cond64, FPGConfig(method="fpg-paper", seed=0))
    slope_tg = _drift_slope(policy64, cond64, None)
    assert slope_fpg >= 1.8 and slope_fd >= 1.8, (slope_fpg, slope_fd)
    assert slope_tg <= 1.2 and slope_paper <= 1.2, (slope_tg, slope_paper)


# ------------------------------------------------------------------ a Fisher term that ignores the actions
class _AdditivePolicy(DiffusionPolicyAdapter, nn.Module):
    """``eps = f(a, t) + L(C)``: ``d eps / dC`` does not depend on the actions (zero Fisher normal);
    with ``use_cond=False`` eps ignores C altogether (zero FDS as well)."""

    def __init__(self, use_cond: bool = True):
        nn.Module.__init__(self)
        torch.manual_seed(0)
        self.horizon, self.action_dim, self.n_obs_steps, self.n_action_steps = 8, 2, 1, 4
        self.scheduler_config = {"num_train_timesteps": 100, "beta_schedule": "squaredcos_cap_v2",
                                 "clip_sample": True, "prediction_type": "epsilon"}
        self.body = nn.Conv1d(2, 8, 3, padding=1)
        self._head = nn.Conv1d(8, 2, 1)
        self.cond_map = nn.Linear(3, 16)
        self.use_cond = use_cond
        self.double()

    @property
    def denoiser(self):
        return self

    @property
    def head(self):
        return self._head

    @property
    def obs_shapes(self):
        return {"obs": (3,)}

    def encode(self, obs_history):
        return obs_history["obs"][:, -1].double()

    def predict_eps(self, noisy_actions, timesteps, cond):
        h = torch.tanh(self.body(noisy_actions.transpose(1, 2)))
        eps = self._head(h).transpose(1, 2)
        if self.use_cond:
            eps = eps + self.cond_map(cond).reshape(-1, 8, 2)
        return eps

    def normalize_action(self, actions):
        return actions

    def unnormalize_action(self, actions):
        return actions


@pytest.mark.parametrize("use_cond", [True, False])
@pytest.mark.parametrize("method,normal", [("fpg", None), ("fpg-fd", None), ("fpg-paper", None),
                                           ("fpg", "subspace")])
def test_zero_fisher_normal_falls_back_to_no_projection(use_cond, method, normal):
    policy = _AdditivePolicy(use_cond)
    cond = torch.randn(2, 3, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    noise = torch.randn(8, 8, 2, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    loss = GoalReachingLoss(goal=[0.5, 0.5])
    kw = {"seed": 0, "num_inference_steps": 4, "tail_steps": 2, "scheduler": "ddim"}
    res = GuidedSampler(policy, FPGConfig(method=method, normal=normal, **kw), loss).sample(cond, initial_noise=noise)
    tg = GuidedSampler(policy, FPGConfig(method="tg", **kw), loss).sample(cond, initial_noise=noise)
    assert res.diagnostics["zero_normal_steps"] == 8 * 4  # every row at every step
    assert torch.allclose(res.actions, tg.actions)  # no projection: the raw task step
    # and without a loss (noise projection under DDPM) it does not crash either
    plain = GuidedSampler(policy, FPGConfig(method=method, normal=normal, seed=0, num_inference_steps=3,
                                            tail_steps=1)).sample(cond)
    assert plain.diagnostics["noise_projected"] and plain.diagnostics["zero_normal_steps"] == 8 * 3


# ------------------------------------------------------------------ where the step is projected
def _mask(policy, batch: int = 2):
    mask = torch.zeros(batch, policy.horizon, 2, dtype=torch.bool)
    mask[:, 0] = True
    mask[:, -2] = True
    values = torch.zeros(batch, policy.horizon, 2, dtype=torch.float64)
    values[:, 0] = torch.tensor([-0.5, 0.25], dtype=torch.float64)
    values[:, -2] = torch.tensor([0.3, 0.1], dtype=torch.float64)
    return Inpainting(mask, values)


@pytest.mark.parametrize("method", ["fpg", "fpg-ops"])
def test_step_is_orthogonal_to_the_normal_in_the_free_entries(policy64, cond64, method):
    """With inpainting the applied step is zero on the fixed entries and orthogonal to the normal on the rest."""
    inpaint = _mask(policy64)
    noise = torch.randn(8, policy64.horizon, 2, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    kw = {"seed": 0, "num_inference_steps": 1, "tail_steps": 0, "scheduler": "ddim", "gamma": 0.05}
    loss = GoalReachingLoss(goal=[0.9, -0.9])
    guided = GuidedSampler(policy64, FPGConfig(method=method, **kw), loss).sample(
        cond64, inpainting=inpaint, initial_noise=noise).actions.reshape(8, policy64.horizon, 2)
    plain = GuidedSampler(policy64, FPGConfig(method="none", **kw)).sample(
        cond64, inpainting=inpaint, initial_noise=noise).actions.reshape(8, policy64.horizon, 2)
    step = guided - plain
    free = ~inpaint.mask.repeat_interleave(4, 0)
    assert torch.all(step[~free] == 0) and step.abs().max() > 1e-4
    a_t = inpaint.repeat_interleave(4).apply(noise)
    t = GuidedSampler(policy64, FPGConfig(**kw)).make_scheduler().timesteps[0]
    tb = torch.full((8,), int(t))
    cond_rows = cond64.repeat_interleave(4, 0)
    if method == "fpg":
        normal = fisher_estimate(policy64.predict_eps, a_t, tb, cond_rows,
                                 policy64.scheduler.alphas_cumprod[t].double(), "exact").normal
    else:
        normal = ops_normal(policy64.predict_eps(a_t, tb, cond_rows), policy64.head_weight.detach())
    full_normal, normal = normal, normal * free
    assert row_cosine(step, normal).abs().max() < 1e-9
    # projecting over all entries and then zeroing the fixed ones (the former sampler) is not orthogonal
    x = a_t.clone().requires_grad_(True)
    (u,) = torch.autograd.grad(loss(policy64.unnormalize_action(x), GuidanceContext(
        batch_index=torch.arange(2).repeat_interleave(4))).sum(), x)
    u = u * free
    if method == "fpg-ops":
        from fpg_gym.wrappers.fisher import ops_lift

        u = ops_lift(u, policy64.head_weight.detach()) * free
    former = remove_component(u, full_normal) * free
    assert row_cosine(former, normal).abs().max() > 1e-3


def test_a_prev_normal_is_taken_where_the_step_lands(policy64, cond64):
    """guidance_point='a_prev': the step applied to the unguided next state is orthogonal to the normal there."""
    noise = torch.randn(8, policy64.horizon, 2, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    kw = {"seed": 0, "num_inference_steps": 2, "tail_steps": 0, "scheduler": "ddim", "gamma": 0.05}
    loss = GoalReachingLoss(goal=[0.9, -0.9])
    cfg = FPGConfig(method="fpg", guidance_point="a_prev", **kw)
    assert cfg.resolved_normal_point() == "a_prev"
    guided = GuidedSampler(policy64, cfg, loss).sample(cond64, initial_noise=noise, return_trajectory=True)
    plain = GuidedSampler(policy64, FPGConfig(method="none", **kw)).sample(cond64, initial_noise=noise,
                                                                          return_trajectory=True)
    landing = plain.diagnostics["trajectory"].reshape(8, 2, policy64.horizon, 2)[:, 1]
    step = guided.diagnostics["trajectory"].reshape(8, 2, policy64.horizon, 2)[:, 1] - landing
    t_next = GuidedSampler(policy64, cfg).make_scheduler().timesteps[1]
    cond_rows = cond64.repeat_interleave(4, 0)
    at_landing = fisher_estimate(policy64.predict_eps, landing, torch.full((8,), int(t_next)), cond_rows,
                                 policy64.scheduler.alphas_cumprod[t_next].double(), "exact").normal
    assert row_cosine(step, at_landing).abs().max() < 1e-9
    # the paper's placement (normal at a_t, step at a_{t-1}) is not orthogonal there
    old = GuidedSampler(policy64, FPGConfig(method="fpg", guidance_point="a_prev", normal_point="a_t", **kw), loss)
    old_step = old.sample(cond64, initial_noise=noise, return_trajectory=True).diagnostics["trajectory"]
    old_step = old_step.reshape(8, 2, policy64.horizon, 2)[:, 1] - landing
    assert row_cosine(old_step, at_landing).abs().max() > 1e-3


# ------------------------------------------------------------------ drift diagnostics and step length
def test_drift_diagnostics_measure_the_step_taken(policy64, cond64):
    loss = GoalReachingLoss(goal=[0.9, -0.9])
    out = {}
    for method in ("none", "tg", "fpg"):
        cfg = FPGConfig(method=method, seed=0, measure_drift=True, gamma=0.02, num_inference_steps=4, tail_steps=1)
        out[method] = GuidedSampler(policy64, cfg, loss).sample(cond64).diagnostics
    none, tg, fpg = out["none"], out["tg"], out["fpg"]
    # every row measures the whole step from a_t, injected noise included: none's is the noise alone
    assert torch.all(none["fisher_drift"] > 0) and torch.equal(none["fisher_drift_guidance"], torch.zeros(2, 4))
    assert torch.allclose(tg["fisher_drift"], tg["fisher_drift_unprojected"])
    assert fpg["fisher_drift_guidance"].mean() < 0.2 * tg["fisher_drift_guidance"].mean()
    assert fpg["fisher_drift_guidance"].mean() < 0.2 * fpg["fisher_drift_guidance_unprojected"].mean()
    assert torch.allclose(tg["step_length"], tg["step_length_unprojected"])
    assert torch.all(fpg["step_length"] <= fpg["step_length_unprojected"] + 1e-12)


def test_noise_projection_drift_is_of_the_noise_actually_injected(policy64, cond64):
    """Without a loss, fpg's row measures I_t(a_t + projected noise), not the removed normal component."""
    cfg = FPGConfig(method="fpg", seed=0, measure_drift=True, num_inference_steps=4, tail_steps=1)
    diag = GuidedSampler(policy64, cfg).sample(cond64).diagnostics
    assert diag["noise_projected"]
    assert diag["fisher_drift"].mean() < diag["fisher_drift_unprojected"].mean()


@pytest.mark.parametrize("method", ["fpg", "fpg-ops"])
def test_match_step_length(policy64, cond64, method):
    loss = GoalReachingLoss(goal=[0.9, -0.9])
    cfg = FPGConfig(method=method, seed=0, match_step_length=True, num_inference_steps=3, tail_steps=1)
    diag = GuidedSampler(policy64, cfg, loss).sample(cond64).diagnostics
    assert torch.allclose(diag["step_length"], diag["step_length_unprojected"])
    assert diag["max_abs_cos_normal_delta"] < 1e-9


def test_exact_tfds_is_kept_with_an_estimated_normal(policy64, cond64):
    """fds_estimator='exact' gives the exact TFDS whatever normal the projection uses."""
    noise = torch.randn(8, policy64.horizon, 2, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    kw = {"seed": 0, "num_inference_steps": 3, "tail_steps": 2, "scheduler": "ddim", "fds_estimator": "exact",
          "gamma": 0.0}
    loss = GoalReachingLoss(goal=[0.9, -0.9])
    ref = GuidedSampler(policy64, FPGConfig(method="fpg", **kw), loss).sample(cond64, initial_noise=noise)
    paper = GuidedSampler(policy64, FPGConfig(method="fpg-paper", **kw), loss).sample(cond64, initial_noise=noise)
    assert torch.allclose(paper.tfds, ref.tfds, rtol=1e-10)
