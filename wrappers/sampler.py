"""The guided reverse-diffusion sampler: FPG, FPG-OPS, raw task guidance and TFDS.

One call of :meth:`GuidedSampler.sample` draws ``K`` candidate chunks per
observation in one batch (``N = B * K`` rows) and, at every reverse step ``t``:

1. predicts ``eps = eps_theta(C, a_t, t)`` and captures the head input ``h``;
2. estimates Step-FDS ``I_t = (1 - abar_t)/abar_t ||d eps / d C||_F^2`` (Hutchinson,
   Rademacher probes, or the exact Jacobian) where it is needed: in the TFDS tail,
   and at every step for ``method='fpg'``;
3. takes the task gradient ``u_t = grad_a L`` of the guidance losses (in env units);
4. projects it according to ``method``:

   * ``'none'``: no guidance (baseline);
   * ``'tg'``: ``Delta = u`` (raw task guidance);
   * ``'fpg'``: ``Delta = u - (u.g / |g|^2) g`` with the Fisher normal
     ``g = grad_a I_t`` by double back-propagation (the paper's "VJP-Fisher");
   * ``'fpg-fd'``: as ``'fpg'`` with ``g`` from a central finite difference of the
     condition-side VJP (:func:`~fpg_gym.wrappers.fisher.fisher_normal_fd`): no double
     backward;
   * ``'fpg-ops'``: Outer-Product-Span projection, ``p = W W^T u``,
     ``q = W W^T eps``, ``Delta = p - (q.p / q.q) q`` per time step with the head's
     small ``W_c W_c^T`` (``W^T eps = d(0.5||eps||^2)/dh = g_h`` in closed form);

5. steps ``a_{t-1} = scheduler.step(eps, t, a_t) - gamma * Delta``, re-applies the
   inpainting constraints; the scheduler's own ``clip_sample`` clips ``a0_hat``.

Without any guidance loss, ``fpg``/``fpg-ops`` remove the Fisher-normal component
(``g`` or ``q``) of the noise the DDPM / eta>0 DDIM step injects
(``project_noise``); with deterministic DDIM that is a no-op, and the diagnostics
say so (``guidance_active=False``).

TFDS accumulates ``U = sum_{t <= M} w_t I_t`` over the last ``M = tail_steps``
reverse steps; see :func:`tfds_weights` for the weightings.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
import torch

from fpg_gym.policies.adapter import DiffusionPolicyAdapter, Inpainting, make_scheduler
from fpg_gym.wrappers.fisher import (
    exact_sq_norm,
    fds_coefficient,
    fisher_normal,
    fisher_normal_fd,
    hutchinson_sq_norm,
    ops_normal,
    rademacher,
    remove_component,
    row_cosine,
    step_fds,
)
from fpg_gym.wrappers.guidance import GuidanceContext, GuidanceLoss, combine_losses
from fpg_gym.wrappers.guidance_step import (
    GUIDANCE_STEPS,
    action_units,
    guidance_perturbation,
    loss_gradient,
    project_direction,
    tweedie_coefficients,
)

logger = logging.getLogger(__name__)


Generators = torch.Generator | list[torch.Generator]


def _randn(shape: tuple[int, ...], generator: Generators, dtype: torch.dtype) -> torch.Tensor:
    """Standard normal draws; a list of generators draws row ``r`` from ``generator[r]``."""
    if isinstance(generator, torch.Generator):
        return torch.randn(shape, generator=generator, dtype=dtype)
    return torch.cat([torch.randn((1, *shape[1:]), generator=g, dtype=dtype) for g in generator])


def _rademacher(shape: tuple[int, ...], generator: Generators, dtype: torch.dtype) -> torch.Tensor:
    """Random signs; a list of generators draws row ``r`` from ``generator[r]``."""
    if isinstance(generator, torch.Generator):
        return rademacher(shape, generator, dtype)
    return torch.cat([rademacher((1, *shape[1:]), g, dtype) for g in generator])


def _row_generators(generators: Sequence[torch.Generator], k: int) -> tuple[list, list]:
    """Per-condition generators -> per-row (condition x candidate) noise and probe generators.

    Each condition's generator seeds ``2 k`` child generators, so a condition's candidates,
    injected noise and probes depend only on its own generator, never on the other
    conditions in the batch.
    """
    noise_rows, probe_rows = [], []
    for g in generators:
        seeds = torch.randint(0, 2**62, (2 * k,), generator=g).tolist()
        noise_rows += [torch.Generator().manual_seed(s) for s in seeds[:k]]
        probe_rows += [torch.Generator().manual_seed(s) for s in seeds[k:]]
    return noise_rows, probe_rows

METHODS = ("none", "tg", "fpg", "fpg-ops", "fpg-fd")
TFDS_WEIGHTINGS = ("paper", "propagation", "uniform")


@dataclass
class FPGConfig:
    """Sampler settings. Defaults are the paper's hyperparameters where it gives them.

    Attributes:
        method: ``'none'`` | ``'tg'`` | ``'fpg'`` | ``'fpg-ops'`` | ``'fpg-fd'``.
        fd_step: relative step of ``'fpg-fd'``'s finite difference.
        gamma: guidance step size (paper: 0.05). With ``guidance_step="stable"`` a length in env
            units: how far the furthest waypoint of the Tweedie estimate moves per reverse step.
        guidance_step: the step rule (:mod:`fpg_gym.wrappers.guidance_step`): ``'paper'``
            (``a_{t-1} -= gamma * Delta``, Algorithm 1 literally) or ``'stable'`` (a trust-region
            gradient flow of length ``gamma`` on the Tweedie estimate, carried into ``a_{t-1}``
            with the noise level's coefficient ``c_t``; ``guidance_point`` is then not used).
        guidance_substep: ``'stable'`` only: the longest inner step (env units); a reverse step
            takes ``ceil(gamma / guidance_substep)`` loss gradients (no network passes).
        num_inference_steps: reverse steps (paper: 10).
        scheduler: ``'ddpm'`` or ``'ddim'`` (built from the checkpoint's settings).
        ddim_eta: DDIM's eta (0 = deterministic).
        num_candidates: K samples per observation (paper: 4).
        tail_steps: M, the TFDS tail length (paper: 4).
        tfds_weighting: ``'paper'`` (main text, ``w_t = prod_{s=t+1}^{T} rho_s^2``),
            ``'propagation'`` (``prod_{s<t} rho_s^2``, the contraction applied by the
            later reverse steps) or ``'uniform'`` (Algorithm 1's plain sum).
        fds_estimator: ``'hutchinson'`` (Rademacher probes) or ``'exact'`` (full Jacobian).
        num_probes: Hutchinson probes per FDS estimate (each costs one backward pass).
        ops_fds_probe: FPG-OPS' FDS probe: ``'rademacher'`` (unbiased Hutchinson) or
            ``'eps'`` (the paper's ``g_c = J_C^T eps`` from the same backward pass).
        guidance_point: evaluate the losses at ``'a_t'`` (Algorithm 1), at the Tweedie
            estimate ``'tweedie'`` ``(a_t - sqrt(1-abar) eps)/sqrt(abar)`` (eps held fixed), or
            at ``'a_prev'``, the sample after the denoising update (the paper's Maze2D TG
            injection, "corrections after each denoising update"; the Fisher normal stays
            the one at ``a_t``).
        project_noise: project the injected noise onto the Fisher tangent space. None:
            only when there is no guidance loss and the method is fpg / fpg-ops.
        blending: ``'weighted'`` (paper) | ``'first'`` | ``'random'`` | ``'best'`` | ``'cluster'``.
        blend_temperature: eta of ``exp(-eta U)`` (paper: 5.0).
        dbscan_eps / dbscan_min_samples: DBSCAN settings on normalised chunks (paper eps 0.5).
        measure_drift: record the FDS change each guidance step causes.
        drift_probes: 0 = measure the drift with the exact FDS; n > 0 = Hutchinson with n
            Rademacher probes shared by the before/after evaluations (cheaper, for big chunks).
        measure_ops_cosine: record cos(W g_h, exact g_t) at every step (double backward; slow).
        seed: seed for the sampler's own noise and probe generators (None: random).
    """

    method: str = "fpg-ops"
    gamma: float = 0.05
    guidance_step: str = "paper"
    guidance_substep: float = 0.01
    num_inference_steps: int = 10
    scheduler: str = "ddpm"
    ddim_eta: float = 0.0
    num_candidates: int = 4
    tail_steps: int = 4
    tfds_weighting: str = "paper"
    fds_estimator: str = "hutchinson"
    num_probes: int = 1
    ops_fds_probe: str = "rademacher"
    guidance_point: str = "a_t"
    project_noise: bool | None = None
    blending: str = "weighted"
    blend_temperature: float = 5.0
    dbscan_eps: float = 0.5
    dbscan_min_samples: int = 1
    fd_step: float = 1e-3
    measure_drift: bool = False
    drift_probes: int = 0
    measure_ops_cosine: bool = False
    seed: int | None = None

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        def choice(name: str, options: tuple[str, ...]) -> None:
            if getattr(self, name) not in options:
                raise ValueError(f"{name} must be one of {options}, got {getattr(self, name)!r}")

        from fpg_gym.wrappers.blending import BLEND_MODES

        choice("method", METHODS)
        choice("scheduler", ("ddpm", "ddim"))
        choice("tfds_weighting", TFDS_WEIGHTINGS)
        choice("fds_estimator", ("hutchinson", "exact"))
        choice("ops_fds_probe", ("rademacher", "eps"))
        choice("guidance_point", ("a_t", "tweedie", "a_prev"))
        choice("guidance_step", GUIDANCE_STEPS)
        choice("blending", BLEND_MODES)
        positive_ints = ("num_inference_steps", "num_candidates", "num_probes", "dbscan_min_samples")
        for name in positive_ints:
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if not isinstance(self.tail_steps, int) or not 0 <= self.tail_steps <= self.num_inference_steps:
            raise ValueError(
                f"tail_steps must be an integer in [0, num_inference_steps={self.num_inference_steps}], "
                f"got {self.tail_steps!r}"
            )
        for name in ("gamma", "ddim_eta", "blend_temperature"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if not (isinstance(self.guidance_substep, (int, float)) and 0 < self.guidance_substep < math.inf):
            raise ValueError(f"guidance_substep must be a finite number > 0, got {self.guidance_substep!r}")
        if not self.fd_step > 0:
            raise ValueError(f"fd_step must be > 0, got {self.fd_step!r}")
        if not isinstance(self.drift_probes, int) or self.drift_probes < 0:
            raise ValueError(f"drift_probes must be an integer >= 0, got {self.drift_probes!r}")
        if self.dbscan_eps <= 0:
            raise ValueError(f"dbscan_eps must be > 0, got {self.dbscan_eps!r}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class SampleResult:
    """Output of one :meth:`GuidedSampler.sample` call (B observations x K candidates)."""

    actions: torch.Tensor  # (B, K, H, A) final normalised chunks
    tfds: torch.Tensor  # (B, K) TFDS score per candidate
    step_fds: torch.Tensor  # (B, K, S) Step-FDS where computed, NaN elsewhere
    diagnostics: dict[str, Any] = field(default_factory=dict)


def inference_schedule(scheduler) -> tuple[torch.Tensor, torch.Tensor]:
    """``(abar_t, abar_prev)`` for each inference step of a scheduler after ``set_timesteps``."""
    timesteps = scheduler.timesteps.to(torch.long)
    abar = scheduler.alphas_cumprod.to(torch.float64)
    ab_t = abar[timesteps]
    ab_prev = torch.cat([abar[timesteps[1:]], torch.ones(1, dtype=torch.float64)])
    return ab_t, ab_prev


def tfds_weights(scheduler, tail_steps: int, weighting: str = "paper") -> torch.Tensor:
    """Per-inference-step weights ``w`` (length S, 0 outside the tail).

    With the paper's indexing (``t = S`` first, ``t = 1`` last), ``rho_t = 1 - beta_t / 2``
    where ``beta_t = 1 - abar_t / abar_{t-1}`` is the effective beta of the jump, and

    * ``'paper'``: ``w_t = prod_{s=t+1}^{S} rho_s^2`` (main text and appendix, literally);
    * ``'propagation'``: ``w_t = prod_{s=1}^{t-1} rho_s^2`` (what the later steps apply);
    * ``'uniform'``: ``w_t = 1`` (Algorithm 1).
    """
    full = full_chain_weights(scheduler, weighting)
    steps = full.shape[0]
    mask = torch.arange(steps) >= steps - tail_steps
    return torch.where(mask, full, torch.zeros_like(full))


def full_chain_weights(scheduler, weighting: str = "paper") -> torch.Tensor:
    """Weights ``w_t`` for every inference step (for the truncation bound)."""
    if weighting not in TFDS_WEIGHTINGS:
        raise ValueError(f"tfds_weighting must be one of {TFDS_WEIGHTINGS}, got {weighting!r}")
    ab_t, ab_prev = inference_schedule(scheduler)
    rho_sq = (1.0 - (1.0 - ab_t / ab_prev) / 2.0) ** 2  # index i = 0 is the first (noisiest) step
    steps = rho_sq.shape[0]
    if weighting == "uniform":
        return torch.ones(steps, dtype=torch.float64)
    if weighting == "paper":  # product over the steps sampled before step i
        return torch.cat([torch.ones(1, dtype=torch.float64), torch.cumprod(rho_sq, 0)[:-1]])
    later = torch.flip(torch.cumprod(torch.flip(rho_sq, [0]), 0), [0])  # prod_{j >= i}
    return torch.cat([later[1:], torch.ones(1, dtype=torch.float64)])


def truncation_bound(weights: torch.Tensor, tail_steps: int, kappa: float = 1.0) -> float:
    """The paper's ``eta_M <= kappa * sum_{head} w_t / sum_{tail} w_t``."""
    steps = weights.shape[0]
    head, tail = weights[: steps - tail_steps].sum(), weights[steps - tail_steps :].sum()
    return float(kappa * head / tail) if tail > 0 else float("inf")


class GuidedSampler:
    """Reverse diffusion over K candidates with FPG / FPG-OPS / TG guidance and TFDS.

    Args:
        policy: a :class:`~fpg_gym.policies.DiffusionPolicyAdapter`.
        config: an :class:`FPGConfig`.
        guidance: a guidance loss, a list of them, or None.
    """

    def __init__(self, policy: DiffusionPolicyAdapter, config: FPGConfig | None = None,
                 guidance: GuidanceLoss | list | None = None):
        self.policy = policy
        self.config = config or FPGConfig()
        self.config.validate()
        self.loss = combine_losses(guidance)
        seed = self.config.seed
        self.noise_generator = torch.Generator()
        self.probe_generator = torch.Generator()
        if seed is None:
            self.noise_generator.seed()
            self.probe_generator.seed()
        else:
            self.noise_generator.manual_seed(seed)
            self.probe_generator.manual_seed(seed + 7919)
        self.network_backward_passes = 0
        self._schedule_cache: tuple | None = None

    # ------------------------------------------------------------------ helpers
    def make_scheduler(self):
        cfg = self.config
        scheduler = make_scheduler(self.policy.scheduler_config, cfg.scheduler)
        scheduler.set_timesteps(cfg.num_inference_steps)
        return scheduler

    def _schedule(self):
        """The inference scheduler and TFDS weights, built once per setting (not per decision)."""
        cfg = self.config
        key = (cfg.scheduler, cfg.num_inference_steps, cfg.tail_steps, cfg.tfds_weighting)
        if self._schedule_cache is None or self._schedule_cache[0] != key:
            scheduler = self.make_scheduler()
            self._schedule_cache = (key, scheduler, tfds_weights(scheduler, cfg.tail_steps, cfg.tfds_weighting))
        return self._schedule_cache[1], self._schedule_cache[2]

    def _fds_sq(self, eps, cond, create_graph: bool, probes=None, probe_generator: Generators | None = None
                ) -> torch.Tensor:
        cfg = self.config
        probe_generator = probe_generator if probe_generator is not None else self.probe_generator
        if cfg.fds_estimator == "exact":
            self.network_backward_passes += int(np.prod(eps.shape[1:]))
            return exact_sq_norm(eps, cond, create_graph=create_graph)
        if probes is None and not isinstance(probe_generator, torch.Generator):
            probes = torch.stack([_rademacher(eps.shape, probe_generator, eps.dtype) for _ in range(cfg.num_probes)])
        count = cfg.num_probes if probes is None else len(probes)
        self.network_backward_passes += count
        return hutchinson_sq_norm(eps, cond, cfg.num_probes, probe_generator,
                                  create_graph=create_graph, probes=probes)

    def _loss_gradient(self, actions, eps, alpha_bar, context: GuidanceContext) -> torch.Tensor:
        with torch.enable_grad():
            x = actions.detach().requires_grad_(True)
            point = x
            if self.config.guidance_point == "tweedie":
                point = (x - (1 - alpha_bar).sqrt().to(x) * eps) / alpha_bar.sqrt().to(x)
            value = self.loss(self.policy.unnormalize_action(point), context)
            if not torch.isfinite(value).all():
                raise ValueError("guidance loss returned NaN or inf")
            (grad,) = torch.autograd.grad(value.sum(), x)
        return grad

    def _eps_fn(self, t_batch):
        return lambda a, c: self.policy.predict_eps(a, t_batch, c)

    # ------------------------------------------------------------------ main loop
    def sample(
        self,
        cond: torch.Tensor,
        inpainting: Inpainting | None = None,
        context: GuidanceContext | None = None,
        initial_noise: torch.Tensor | None = None,
        generator: torch.Generator | Sequence[torch.Generator] | None = None,
        return_trajectory: bool = False,
    ) -> SampleResult:
        """Draw K guided candidates for each of the B conditions ``cond`` ``(B, ...)``.

        ``initial_noise`` (``(B*K, H, A)`` or ``(B, K, H, A)``) and ``generator`` (for the
        scheduler's injected noise) make a call reproducible; by default the sampler's own
        seeded generator is used. ``generator`` may also be a sequence of B generators, one per
        condition: condition ``b``'s candidates, injected noise and Hutchinson probes are then
        drawn from ``generator[b]`` alone, so its result does not depend on which other
        conditions share the batch (the evaluation runner relies on this). ``return_trajectory``
        records every ``a_t`` in ``diagnostics['trajectory']`` ``(B, K, S, H, A)``.
        """
        cfg, policy = self.config, self.policy
        if not isinstance(cond, torch.Tensor) or cond.ndim < 2:
            raise ValueError(f"cond must be a (B, ...) tensor, got {getattr(cond, 'shape', type(cond))}")
        if not torch.isfinite(cond).all():
            raise ValueError("cond contains NaN or inf")
        batch, k = cond.shape[0], cfg.num_candidates
        n, horizon, adim = batch * k, policy.horizon, policy.action_dim
        dtype = policy.dtype
        probe_generator: Generators = self.probe_generator
        if generator is None:
            generator = self.noise_generator
        elif not isinstance(generator, torch.Generator):
            per_condition = list(generator)
            if len(per_condition) != batch or not all(isinstance(g, torch.Generator) for g in per_condition):
                raise ValueError(f"generator must be a torch.Generator or a sequence of {batch} of them "
                                 f"(one per condition), got {len(per_condition)} items")
            generator, probe_generator = _row_generators(per_condition, k)
        scheduler, weights = self._schedule()
        timesteps = scheduler.timesteps
        steps = len(timesteps)
        tail_start = steps - cfg.tail_steps
        weight_matrix = policy.head_weight.detach()

        cond_rows = cond.detach().to(dtype).repeat_interleave(k, 0)
        batch_index = torch.arange(batch).repeat_interleave(k)
        if context is None:
            context = GuidanceContext(batch_index=batch_index)
        else:
            context = replace(context, batch_index=batch_index)
        if initial_noise is None:
            actions = _randn((n, horizon, adim), generator, dtype) * scheduler.init_noise_sigma
        else:
            actions = initial_noise.to(dtype)
            if actions.ndim == 4:
                actions = actions.reshape(-1, horizon, adim)
            if tuple(actions.shape) != (n, horizon, adim):
                raise ValueError(
                    f"initial_noise must be ({n}, {horizon}, {adim}) or ({batch}, {k}, {horizon}, {adim}), "
                    f"got {tuple(initial_noise.shape)}"
                )
        rows_inpaint = None
        if inpainting is not None:
            if tuple(inpainting.mask.shape) != (batch, horizon, adim):
                raise ValueError(
                    f"inpainting mask must be ({batch}, {horizon}, {adim}), got {tuple(inpainting.mask.shape)}"
                )
            rows_inpaint = inpainting.repeat_interleave(k)
            actions = rows_inpaint.apply(actions)

        has_loss = self.loss is not None and cfg.method != "none"
        project_noise = cfg.project_noise
        if project_noise is None:
            project_noise = self.loss is None and cfg.method in ("fpg", "fpg-ops", "fpg-fd")
        stochastic = cfg.scheduler == "ddpm" or cfg.ddim_eta > 0
        guidance_active = has_loss or (project_noise and stochastic and cfg.method != "none")
        if cfg.method in ("fpg", "fpg-ops", "fpg-fd") and not guidance_active:
            logger.info("method %r has nothing to project (no loss, deterministic sampler): no-op", cfg.method)
        step_kwargs: dict[str, Any] = {"generator": generator}
        if cfg.scheduler == "ddim":
            step_kwargs["eta"] = cfg.ddim_eta
        step_coef, units, free = torch.ones(steps, dtype=torch.float64), None, None
        if has_loss:  # the step rule's inputs (FPGConfig.guidance_step)
            units = action_units(policy, horizon, adim, dtype)
            free = None if rows_inpaint is None else ~rows_inpaint.mask
            if cfg.guidance_step == "stable":
                step_coef = tweedie_coefficients(*inference_schedule(scheduler), cfg.scheduler, cfg.ddim_eta)
        step_lengths: list[torch.Tensor] = []

        tfds = torch.zeros(n, dtype=torch.float64)
        step_fds_all = torch.full((n, steps), float("nan"), dtype=torch.float64)
        drift = torch.zeros(n, dtype=torch.float64)
        drift_rel = torch.zeros(n, dtype=torch.float64)
        cosines: list[float] = []
        normal_delta_cos: list[float] = []
        trajectory: list[torch.Tensor] = []
        backward_before = self.network_backward_passes
        start_time = time.perf_counter()
        for i, t in enumerate(timesteps):
            if return_trajectory:
                trajectory.append(actions.detach().clone())
            alpha_bar = scheduler.alphas_cumprod[t].to(torch.float64)
            coef = fds_coefficient(alpha_bar)
            t_batch = torch.full((n,), int(t), dtype=torch.long)
            in_tail = i >= tail_start
            exact_normal = cfg.method == "fpg" and guidance_active
            fd_normal = cfg.method == "fpg-fd" and guidance_active
            need_fds = in_tail or exact_normal or fd_normal
            with torch.enable_grad():
                a_in = actions.detach().requires_grad_(exact_normal)
                c_in = cond_rows.detach().requires_grad_(need_fds)
                eps, _h = policy.eps_and_head_input(a_in, t_batch, c_in)
                fds = normal = None
                if exact_normal:
                    fds = coef.to(dtype) * self._fds_sq(eps, c_in, create_graph=True, probe_generator=probe_generator)
                    (normal,) = torch.autograd.grad(fds.sum(), a_in)
                    self.network_backward_passes += 1
                elif need_fds and not fd_normal:
                    probes = None
                    if cfg.method == "fpg-ops" and cfg.ops_fds_probe == "eps":
                        probes = eps.detach()[None]
                    fds = coef.to(dtype) * self._fds_sq(eps, c_in, create_graph=False, probes=probes,
                                                        probe_generator=probe_generator)
            if fd_normal:
                probes = torch.stack([_rademacher(eps.shape, probe_generator, dtype)
                                      for _ in range(cfg.num_probes)])
                fds, normal = fisher_normal_fd(self._eps_fn(t_batch), actions, c_in, alpha_bar, probes,
                                               cfg.fd_step, eps=eps)
                self.network_backward_passes += 2 * cfg.num_probes
                if not in_tail:
                    fds = None
            eps = eps.detach()
            if cfg.method == "fpg-ops" and guidance_active:
                normal = ops_normal(eps, weight_matrix)  # q = W W^T eps
            if fds is not None:
                step_fds_all[:, i] = fds.detach().to(torch.float64)
                tfds += weights[i] * fds.detach().to(torch.float64)

            if cfg.measure_ops_cosine:
                _, exact_g = fisher_normal(self._eps_fn(t_batch), actions, cond_rows, alpha_bar, "exact")
                cosines.append(float(row_cosine(ops_normal(eps, weight_matrix), exact_g).abs().mean()))

            noise_state = None
            if project_noise and cfg.method != "none":
                noise_state = ([g.get_state() for g in generator] if isinstance(generator, list)
                               else generator.get_state())
            step_out = scheduler.step(eps, t, actions.detach(), **step_kwargs)
            prev = step_out.prev_sample
            delta = None
            if has_loss:
                step_context = replace(context, timestep=int(t), step_index=i)
                point = prev if cfg.guidance_point == "a_prev" else actions
                u = self._loss_gradient(point, eps, alpha_bar, step_context)
                if rows_inpaint is not None:
                    u = u.masked_fill(rows_inpaint.mask, 0.0)
                delta = project_direction(cfg.method, u, normal, weight_matrix)
                if normal is not None:
                    normal_delta_cos.append(float(row_cosine(normal, delta).abs().max()))

            perturbation = None
            if delta is not None:
                perturbation = guidance_perturbation(
                    cfg, delta, tweedie=step_out.pred_original_sample, coefficient=step_coef[i], units=units, free=free,
                    gradient=lambda x, c=step_context: loss_gradient(self.loss, policy.unnormalize_action, x, c),
                    project=lambda g, nrm=normal: project_direction(cfg.method, g, nrm, weight_matrix))
                step_lengths.append((perturbation * units).norm(dim=-1).amax(-1))
            if noise_state is not None and normal is not None and stochastic:
                replay = ([torch.Generator().set_state(st) for st in noise_state] if isinstance(noise_state, list)
                          else torch.Generator().set_state(noise_state))
                zeros = torch.zeros_like(actions)
                injected = scheduler.step(zeros, t, zeros, **{**step_kwargs, "generator": replay}).prev_sample
                if rows_inpaint is not None:
                    injected = injected.masked_fill(rows_inpaint.mask, 0.0)
                removed = remove_component(injected, normal) - injected  # minus the normal part of the noise
                perturbation = removed if perturbation is None else perturbation + removed
            if perturbation is not None:
                if cfg.measure_drift:
                    eps_fn = self._eps_fn(t_batch)
                    kind, probes = "exact", None
                    if cfg.drift_probes > 0:
                        kind = "hutchinson"
                        probes = torch.stack([_rademacher(actions.shape, probe_generator, dtype)
                                              for _ in range(cfg.drift_probes)])
                    before = step_fds(eps_fn, actions, cond_rows, alpha_bar, kind, probes=probes)
                    after = step_fds(eps_fn, actions + perturbation, cond_rows, alpha_bar, kind, probes=probes)
                    drift += (after - before).abs().to(torch.float64)
                    drift_rel += ((after - before).abs() / before.clamp_min(1e-30)).to(torch.float64)
                prev = prev + perturbation
            if rows_inpaint is not None:
                prev = rows_inpaint.apply(prev)
            actions = prev.detach()
        denoise_s = time.perf_counter() - start_time

        diagnostics: dict[str, Any] = {
            "method": cfg.method,
            "guidance_active": bool(guidance_active),
            "noise_projected": bool(project_noise and stochastic and cfg.method in ("fpg", "fpg-ops", "fpg-fd")),
            "network_backward_passes": self.network_backward_passes - backward_before,
            "denoise_ms": denoise_s * 1000.0,
            "tfds_weights": weights.tolist(),
        }
        if normal_delta_cos:
            diagnostics["max_abs_cos_normal_delta"] = max(normal_delta_cos)
        if step_lengths:  # env units: how far the furthest waypoint of each candidate moved, per step
            diagnostics["guidance_step_length"] = torch.stack(step_lengths, 1).double().reshape(batch, k, -1)
        if return_trajectory:
            diagnostics["trajectory"] = torch.stack(trajectory, 1).reshape(batch, k, steps, horizon, adim)
        if cfg.measure_drift:
            diagnostics["fisher_drift"] = drift.reshape(batch, k)
            diagnostics["fisher_drift_relative"] = drift_rel.reshape(batch, k)
        if cfg.measure_ops_cosine:
            diagnostics["ops_cosine_per_step"] = cosines
            diagnostics["ops_cosine_to_exact"] = float(np.mean(cosines)) if cosines else None
        return SampleResult(
            actions=actions.reshape(batch, k, horizon, adim),
            tfds=tfds.reshape(batch, k),
            step_fds=step_fds_all.reshape(batch, k, steps),
            diagnostics=diagnostics,
        )


@dataclass
class ChainFDSResult:
    """Chain-FDS analysis of one unguided sampling run (per row)."""

    cfds: torch.Tensor  # (N,) Hutchinson estimate of ||d a_0 / d C||_F^2 through the whole chain
    contributions: torch.Tensor  # (N, S) ||P_t J(C, t)||_F^2: the propagated per-step terms
    step_fds: torch.Tensor  # (N, S) Step-FDS I_t
    eta_measured: torch.Tensor  # (N,) 1 - tail / total of the propagated per-step terms
    eta_surrogate: torch.Tensor  # (N,) 1 - tail / total of w_t I_t
    eta_bound: torch.Tensor  # (N,) kappa * sum_head w / sum_tail w
    kappa: torch.Tensor  # (N,)


def chain_fds(
    policy: DiffusionPolicyAdapter,
    cond: torch.Tensor,
    config: FPGConfig | None = None,
    num_probes: int = 8,
    seed: int = 0,
    inpainting: Inpainting | None = None,
) -> ChainFDSResult:
    """Chain FDS (CFDS) and the TFDS truncation error ``eta_M`` for an unguided chain.

    Each reverse step gets its own copy ``C_t`` of the condition, so one backward pass
    of ``v . a_0`` yields every step's propagated term ``(P_t J(C,t))^T v`` separately
    (their sum is ``J(C)^T v``). This uses the sampler's true step Jacobians; the
    paper's "normalised propagation operator" would drop the scalar step coefficients.
    """
    cfg = config or FPGConfig(method="none")
    gen = torch.Generator().manual_seed(seed)
    sampler = GuidedSampler(policy, replace(cfg, method="none", seed=seed))
    scheduler = sampler.make_scheduler()
    dtype = policy.dtype
    n = cond.shape[0]
    actions = torch.randn((n, policy.horizon, policy.action_dim), generator=gen, dtype=dtype)
    if inpainting is not None:
        actions = inpainting.apply(actions)
    conds, states = [], []
    step_kwargs: dict[str, Any] = {"generator": gen}
    if cfg.scheduler == "ddim":
        step_kwargs["eta"] = cfg.ddim_eta
    fds_rows = []
    with torch.enable_grad():
        for t in scheduler.timesteps:
            c_t = cond.detach().to(dtype).clone().requires_grad_(True)
            t_batch = torch.full((n,), int(t), dtype=torch.long)
            states.append(actions.detach())
            fds_rows.append(
                step_fds(lambda a, c, tb=t_batch: policy.predict_eps(a, tb, c), actions, c_t,
                         scheduler.alphas_cumprod[t].double(), "hutchinson", num_probes, gen)
            )
            eps = policy.predict_eps(actions, t_batch, c_t)
            actions = scheduler.step(eps, t, actions, **step_kwargs).prev_sample
            if inpainting is not None:
                actions = inpainting.apply(actions)
            conds.append(c_t)
        final = actions
        steps = len(conds)
        contrib = torch.zeros(n, steps, dtype=torch.float64)
        total = torch.zeros(n, dtype=torch.float64)
        for p in range(num_probes):
            v = rademacher(final.shape, gen, final.dtype)
            grads = torch.autograd.grad(final, conds, v, retain_graph=p < num_probes - 1, allow_unused=True)
            grads = [torch.zeros_like(c) if g is None else g for g, c in zip(grads, conds, strict=True)]
            for i, g in enumerate(grads):
                contrib[:, i] += g.flatten(1).pow(2).sum(1).double()
            total += torch.stack(grads).sum(0).flatten(1).pow(2).sum(1).double()
    contrib /= num_probes
    total /= num_probes
    step_fds_mat = torch.stack(fds_rows, dim=1).double()
    m = cfg.tail_steps
    tail = slice(steps - m, steps)
    eta_measured = 1 - contrib[:, tail].sum(1) / contrib.sum(1).clamp_min(1e-300)
    w = full_chain_weights(scheduler, cfg.tfds_weighting)
    weighted = step_fds_mat * w[None]
    eta_surrogate = 1 - weighted[:, tail].sum(1) / weighted.sum(1).clamp_min(1e-300)
    head_max = step_fds_mat[:, : steps - m].max(1).values if steps > m else torch.zeros(n, dtype=torch.float64)
    tail_min = step_fds_mat[:, tail].min(1).values if m > 0 else torch.ones(n, dtype=torch.float64)
    kappa = head_max / tail_min.clamp_min(1e-300)
    ratio = truncation_bound(w, m, 1.0)
    return ChainFDSResult(total, contrib, step_fds_mat, eta_measured, eta_surrogate, kappa * ratio, kappa)
