"""The guided reverse-diffusion sampler: FPG (exact or estimated Fisher normal), FPG-OPS, raw task guidance, TFDS.

One call of :meth:`GuidedSampler.sample` draws ``K`` candidate chunks per
observation in one batch (``N = B * K`` rows) and, at every reverse step ``t``:

1. predicts ``eps = eps_theta(C, a_t, t)``;
2. estimates Step-FDS ``I_t = (1 - abar_t)/abar_t ||d eps / d C||_F^2`` where it is needed (the
   TFDS tail), from the normal computation when that runs at ``a_t``;
3. takes the task gradient ``u_t = grad_a L`` of the guidance losses (in env units);
4. projects it according to ``method`` against a Fisher normal ``g`` (``FPGConfig.normal``, see
   :mod:`fpg_gym.wrappers.fisher` and docs/fisher_normal.md):

   * ``'none'``: no guidance (baseline);
   * ``'tg'``: ``Delta = u`` (raw task guidance);
   * ``'fpg'``: ``Delta = u - (u.g / |g|^2) g`` with the exact normal ``g = grad_a I_t`` (every
     output direction of ``d eps / dC``, batched VJPs and one double backward per chunk);
   * ``'fpg-fd'``: the same exact normal with the second derivative by central finite
     differences (no double backward);
   * ``'fpg-paper'``: the paper's literal VJP-Fisher: one Hutchinson probe, double backward;
   * ``'fpg-ops'``: Outer-Product-Span projection, ``p = W W^T u``,
     ``q = W W^T eps``, ``Delta = p - (q.p / q.q) q`` per time step with the head's
     small ``W_c W_c^T`` (``W^T eps = d(0.5||eps||^2)/dh = g_h`` in closed form);

   all projections live in the free (non-inpainted) entries: ``u``, ``g`` (and ``p``, ``q``) are
   restricted to them, so the applied step stays orthogonal after the inpainting. The normal is
   taken where the step is applied (``FPGConfig.normal_point``): at ``a_t`` for losses at ``a_t``
   or at the Tweedie estimate, at the unguided next state (with the next timestep's ``I``) for
   ``guidance_point='a_prev'``. A zero normal (a Fisher term that does not depend on the actions)
   leaves the step unprojected and is counted in ``diagnostics['zero_normal_steps']``;

5. steps ``a_{t-1} = scheduler.step(eps, t, a_t) - gamma * Delta``, re-applies the
   inpainting constraints; the scheduler's own ``clip_sample`` clips ``a0_hat``.

Without any guidance loss, the FPG methods remove the Fisher-normal component of the noise the
DDPM / eta>0 DDIM step injects (``project_noise``); with deterministic DDIM that is a no-op, and
the diagnostics say so (``guidance_active=False``).

TFDS accumulates ``U = sum_{t <= M} w_t I_t`` over the last ``M = tail_steps``
reverse steps; see :func:`tfds_weights` for the weightings.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
import torch

from fpg_gym.policies.adapter import (
    TIMESTEP_SPACINGS,
    DiffusionPolicyAdapter,
    Inpainting,
    VisitedDDIMScheduler,
    make_scheduler,
)
from fpg_gym.wrappers.fisher import (
    fds_coefficient,
    fisher_estimate,
    ops_lift,
    ops_normal,
    rademacher,
    remove_component,
    row_cosine,
    step_fds,
    subspace_probes,
    track_subspace,
)
from fpg_gym.wrappers.guidance import GuidanceContext, GuidanceLoss, combine_losses
from fpg_gym.wrappers.guidance_step import (
    GUIDANCE_STEPS,
    action_units,
    guidance_perturbation,
    loss_gradient,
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


class StepPlan:
    """``scheduler.step(eps, t, x, generator=g[, eta=eta]).prev_sample`` with the per-step coefficients precomputed.

    Each reverse step of a diffusers ``DDPMScheduler`` / ``DDIMScheduler`` recomputes a dozen scalar
    coefficients from ``alphas_cumprod`` (and, for DDPM, finds the previous timestep by a search over
    ``timesteps``) before its handful of tensor operations: on a tiny network that is about a tenth of a
    step. A plan computes those coefficients once, with the library's own formulas on the library's own
    0-dim tensors, and each :meth:`step` then runs the same tensor operations in the same order, so the
    result is bitwise the same. :func:`step_plan` builds a plan only for the settings it reproduces
    (``prediction_type='epsilon'``, no thresholding; DDPM with the ``fixed_small`` / ``fixed_small_log``
    variance; DDIM without ``use_clipped_model_output``) and only after checking it against
    ``scheduler.step`` at every timestep (values and generator draws), else it returns None and the
    sampler calls ``scheduler.step``. Only the unguided steps use a plan (the guided ones need
    ``pred_original_sample`` and call the scheduler).
    """

    def __init__(self, coefficients: list[tuple], clip_range: float | None) -> None:
        self.coefficients = coefficients  # per step: (sqrt(1-abar_t), sqrt(abar_t), c_x0, c_second, noise coef or None)
        self.clip_range = clip_range
        self.ddim = False

    def step(self, i: int, eps: torch.Tensor, sample: torch.Tensor, generator: Generators) -> torch.Tensor:
        c_eps, c_div, c_x0, c_second, c_noise = self.coefficients[i]
        x0 = (sample - c_eps * eps) / c_div
        if self.clip_range is not None:
            x0 = x0.clamp(-self.clip_range, self.clip_range)
        # DDPM: c_x0 x0 + c_x x_t; DDIM: sqrt(abar_prev) x0 + sqrt(1 - abar_prev - std^2) eps
        prev = c_x0 * x0 + c_second * (eps if self.ddim else sample)
        if c_noise is not None:
            noise = _randn(tuple(eps.shape), generator, eps.dtype)
            prev = prev + c_noise * noise.to(eps.device)
        elif not self.ddim:
            prev = prev + 0  # DDPM adds its zero variance at t = 0 as well (turns -0.0 into 0.0, as it does)
        return prev


def step_plan(scheduler, kind: str, eta: float, dtype: torch.dtype) -> StepPlan | None:
    """A verified :class:`StepPlan` of ``scheduler`` (after ``set_timesteps``), or None.

    Pure: each call builds and verifies the plan (a few scheduler steps); :class:`GuidedSampler` keeps the
    plan of its own scheduler, so this runs once per sampler and setting, with no module-level cache.
    """
    config = dict(scheduler.config)
    plan = _build_step_plan(scheduler, kind, eta, config)
    if plan is not None and not _plan_matches(plan, scheduler, kind, eta, dtype):
        logger.debug("the precomputed scheduler step does not reproduce %s.step here: using the scheduler",
                     type(scheduler).__name__)
        plan = None
    return plan


def _build_step_plan(scheduler, kind: str, eta: float, config: dict) -> StepPlan | None:
    """The coefficients of diffusers' DDPM / DDIM ``step``, written as the library computes them."""
    if config.get("prediction_type", "epsilon") != "epsilon" or config.get("thresholding", False) \
            or not hasattr(scheduler, "alphas_cumprod") or scheduler.num_inference_steps is None:
        return None
    alphas_cumprod = scheduler.alphas_cumprod
    coefficients = []
    with torch.no_grad():
        if kind == "ddpm":
            if scheduler.variance_type not in ("fixed_small", "fixed_small_log") \
                    or not hasattr(scheduler, "previous_timestep"):
                return None
            for t in scheduler.timesteps:
                prev_t = scheduler.previous_timestep(t)
                alpha_prod_t = alphas_cumprod[t]
                alpha_prod_t_prev = alphas_cumprod[prev_t] if prev_t >= 0 else scheduler.one
                beta_prod_t = 1 - alpha_prod_t
                beta_prod_t_prev = 1 - alpha_prod_t_prev
                current_alpha_t = alpha_prod_t / alpha_prod_t_prev
                current_beta_t = 1 - current_alpha_t
                c_x0 = (alpha_prod_t_prev ** (0.5) * current_beta_t) / beta_prod_t
                c_x = current_alpha_t ** (0.5) * beta_prod_t_prev / beta_prod_t
                c_noise = None
                if t > 0:
                    variance = scheduler._get_variance(t)
                    c_noise = variance if scheduler.variance_type == "fixed_small_log" else variance ** 0.5
                coefficients.append((beta_prod_t ** (0.5), alpha_prod_t ** (0.5), c_x0, c_x, c_noise))
        elif kind == "ddim":
            final = scheduler.final_alpha_cumprod
            for t in scheduler.timesteps:
                prev_timestep = (scheduler.previous_timestep(t) if isinstance(scheduler, VisitedDDIMScheduler)
                                 else t - config["num_train_timesteps"] // scheduler.num_inference_steps)
                alpha_prod_t = alphas_cumprod[t]
                alpha_prod_t_prev = alphas_cumprod[prev_timestep] if prev_timestep >= 0 else final
                beta_prod_t = 1 - alpha_prod_t
                variance = scheduler._get_variance(t, prev_timestep)
                std_dev_t = eta * variance ** (0.5)
                c_dir = (1 - alpha_prod_t_prev - std_dev_t**2) ** (0.5)
                coefficients.append((beta_prod_t ** (0.5), alpha_prod_t ** (0.5), alpha_prod_t_prev ** (0.5), c_dir,
                                     std_dev_t if eta > 0 else None))
        else:
            return None
    plan = StepPlan(coefficients, float(config["clip_sample_range"]) if config.get("clip_sample") else None)
    plan.ddim = kind == "ddim"
    return plan


def _plan_matches(plan: StepPlan, scheduler, kind: str, eta: float, dtype: torch.dtype) -> bool:
    """Bitwise the scheduler's ``prev_sample`` and generator draws at every step, on random inputs."""
    probe = torch.Generator().manual_seed(20240611)
    kwargs: dict[str, Any] = {"eta": eta} if kind == "ddim" else {}
    with torch.no_grad():
        for i, t in enumerate(scheduler.timesteps):
            sample = 3.0 * torch.randn((3, 8, 2), generator=probe, dtype=dtype)  # beyond the clip range too
            eps = torch.randn((3, 8, 2), generator=probe, dtype=dtype)
            for generators in ([0], [1, 2, 3]):  # one generator, and one per row
                ours = [torch.Generator().manual_seed(s) for s in generators]
                theirs = [torch.Generator().manual_seed(s) for s in generators]
                mine = plan.step(i, eps, sample, ours[0] if len(ours) == 1 else ours)
                ref = scheduler.step(eps, t, sample, generator=theirs[0] if len(theirs) == 1 else theirs,
                                     **kwargs).prev_sample
                same_draws = all(torch.equal(a.get_state(), b.get_state()) for a, b in zip(ours, theirs, strict=True))
                if mine.dtype != ref.dtype or not torch.equal(mine, ref) \
                        or not torch.equal(mine.signbit(), ref.signbit()) or not same_draws:
                    return False
    return True


METHODS = ("none", "tg", "fpg", "fpg-ops", "fpg-fd", "fpg-paper")
#: methods that project the step against a Fisher normal
FPG_METHODS = ("fpg", "fpg-ops", "fpg-fd", "fpg-paper")
#: Fisher-normal estimators (``FPGConfig.normal``); see :mod:`fpg_gym.wrappers.fisher`
NORMALS = ("exact", "exact-fd", "hutchinson", "fd", "subspace", "ops")
#: the estimator each FPG method uses when ``normal`` is None
DEFAULT_NORMAL = {"fpg": "exact", "fpg-fd": "exact-fd", "fpg-paper": "hutchinson", "fpg-ops": "ops"}
TFDS_WEIGHTINGS = ("paper", "propagation", "uniform")


@dataclass
class FPGConfig:
    """Sampler settings. Defaults are the paper's hyperparameters where it gives them.

    Attributes:
        method: ``'none'`` | ``'tg'`` | ``'fpg'`` | ``'fpg-ops'`` | ``'fpg-fd'`` | ``'fpg-paper'``.
            ``'fpg'`` projects against the exact Fisher normal; ``'fpg-paper'`` is the paper's
            literal VJP-Fisher (one Hutchinson probe, double back-propagation); ``'fpg-fd'`` is the
            exact normal by finite differences (no double backward); ``'fpg-ops'`` is the paper's
            Outer-Product-Span projection.
        normal: the Fisher-normal estimator (None: the method's own, :data:`DEFAULT_NORMAL`):
            ``'exact'`` (every output direction, batched VJPs + one double backward per chunk),
            ``'exact-fd'`` (the same directions, the second derivative by a central finite
            difference), ``'hutchinson'`` (``num_probes`` Rademacher probes, double backward),
            ``'fd'`` (the same Rademacher estimate by finite differences: the former ``fpg-fd``),
            ``'subspace'`` (a tracked dominant subspace of ``d eps / dC`` plus orthogonal residual
            probes, ``num_probes`` in all, finite differences) or ``'ops'`` (``W W^T eps``; only with
            ``'fpg-ops'``). See docs/fisher_normal.md for accuracy and cost.
        num_probes: Hutchinson probes (None: 1 for the TFDS and for ``'hutchinson'``/``'fd'``
            normals, 8 for ``'subspace'``). All probes of one estimate run in one stacked pass.
        subspace_rank: tracked directions of ``'subspace'`` (None: half of its probes).
        probe_chunk: probes stacked along the batch in one forward/backward pass (memory bound).
        normal_point: where the normal (and the drift diagnostic) is evaluated: ``'a_t'`` (the
            current state, Algorithm 1) or ``'a_prev'`` (the unguided next state at the next
            timestep, where a step applied after the denoising update lands). None: ``'a_prev'``
            when ``guidance_point='a_prev'``, else ``'a_t'``.
        match_step_length: rescale the projected step to the length of the unprojected one (per
            row, free entries), so that equal ``gamma`` means equal applied step length across methods.
        fd_step: relative step of the finite-difference normals.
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
        timestep_spacing: where the reverse steps sit among the training timesteps (diffusers' option of that
            name, :func:`~fpg_gym.policies.adapter.make_scheduler`): ``'leading'`` (diffusers' default; with
            10 training and 4 reverse steps it starts at timestep 6, below the noisiest levels), ``'trailing'``
            (starts at the last training timestep) or ``'linspace'``. Every step ends at the next visited
            timestep.
        num_candidates: K samples per observation (paper: 4).
        tail_steps: M, the TFDS tail length (paper: 4).
        tfds_weighting: ``'paper'`` (main text, ``w_t = prod_{s=t+1}^{T} rho_s^2``),
            ``'propagation'`` (``prod_{s<t} rho_s^2``, the contraction applied by the
            later reverse steps) or ``'uniform'`` (Algorithm 1's plain sum).
        fds_estimator: the TFDS estimate where no normal is computed: ``'hutchinson'`` or ``'exact'``.
            Where the normal is computed at ``a_t`` its own FDS value is used.
        ops_fds_probe: FPG-OPS' FDS probe: ``'rademacher'`` (unbiased Hutchinson) or
            ``'eps'`` (the paper's ``g_c = J_C^T eps`` from the same backward pass).
        guidance_point: evaluate the losses at ``'a_t'`` (Algorithm 1), at the Tweedie
            estimate ``'tweedie'`` ``(a_t - sqrt(1-abar) eps)/sqrt(abar)`` (eps held fixed), or
            at ``'a_prev'``, the sample after the denoising update (the paper's Maze2D TG
            injection, "corrections after each denoising update").
        project_noise: project the injected noise onto the Fisher tangent space. None:
            only when there is no guidance loss and the method is an FPG method.
        blending: ``'weighted'`` (paper) | ``'first'`` | ``'random'`` | ``'best'`` | ``'cluster'``.
        blend_temperature: eta of ``exp(-eta U)`` (paper: 5.0).
        dbscan_eps / dbscan_min_samples: DBSCAN settings on normalised chunks (paper eps 0.5).
        measure_drift: record the exact FDS change of the steps taken (see ``GuidedSampler.sample``).
        drift_probes: 0 = measure the drift with the exact FDS; n > 0 = Hutchinson with n
            Rademacher probes shared by the before/after evaluations (cheaper, for big chunks).
        measure_ops_cosine: record |cos(normal used, exact normal)| at every step (costly).
        seed: seed (a non-negative int) for the sampler's own noise and probe generators (None: random).
        noise_per: ``'decision'`` (default: every replanning draws fresh noise, probes and random picks) or
            ``'episode'`` (:class:`~fpg_gym.wrappers.agent.FPGPolicyWrapper` restarts each env's streams from
            its episode seed before every plan, so each decision of an episode uses the same draws: the plan
            is then a fixed function of the observation history, and consecutive plans cannot switch between
            modes by chance alone). ``'episode'`` needs per-episode seeds (``seed_episode``; the evaluation
            runner sets them).
    """

    method: str = "fpg-ops"
    gamma: float = 0.05
    guidance_step: str = "paper"
    guidance_substep: float = 0.01
    num_inference_steps: int = 10
    scheduler: str = "ddpm"
    ddim_eta: float = 0.0
    timestep_spacing: str = "leading"
    num_candidates: int = 4
    tail_steps: int = 4
    tfds_weighting: str = "paper"
    fds_estimator: str = "hutchinson"
    num_probes: int | None = None
    normal: str | None = None
    subspace_rank: int | None = None
    probe_chunk: int = 16
    normal_point: str | None = None
    match_step_length: bool = False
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
    noise_per: str = "decision"

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        def choice(name: str, options: tuple) -> None:
            value = getattr(self, name)
            if not isinstance(value, (str, type(None))) or value not in options:
                raise ValueError(f"{name} must be one of {options}, got {value!r}")

        def integer(name: str, low: int, allow_none: bool = False) -> None:
            value = getattr(self, name)
            if allow_none and value is None:
                return
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                none = " or None" if allow_none else ""
                raise ValueError(f"{name} must be an integer >= {low}{none}, got {value!r}")

        def flag(name: str, allow_none: bool = False) -> None:
            value = getattr(self, name)
            if not (isinstance(value, (bool, np.bool_)) or (allow_none and value is None)):
                raise ValueError(f"{name} must be True or False{' or None' if allow_none else ''}, got {value!r}")

        def number(name: str, positive: bool = False) -> None:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
                    or not math.isfinite(value) or value < 0 or (positive and value == 0):
                raise ValueError(f"{name} must be a finite number {'> 0' if positive else '>= 0'}, got {value!r}")

        from fpg_gym.wrappers.blending import BLEND_MODES

        choice("method", METHODS)
        choice("scheduler", ("ddpm", "ddim"))
        choice("timestep_spacing", TIMESTEP_SPACINGS)
        choice("tfds_weighting", TFDS_WEIGHTINGS)
        choice("fds_estimator", ("hutchinson", "exact"))
        choice("normal", (None, *NORMALS))
        choice("normal_point", (None, "a_t", "a_prev"))
        choice("ops_fds_probe", ("rademacher", "eps"))
        choice("guidance_point", ("a_t", "tweedie", "a_prev"))
        choice("guidance_step", GUIDANCE_STEPS)
        choice("blending", BLEND_MODES)
        choice("noise_per", ("decision", "episode"))
        for name in ("num_inference_steps", "num_candidates", "dbscan_min_samples", "probe_chunk"):
            integer(name, 1)
        integer("num_probes", 1, allow_none=True)
        integer("subspace_rank", 0, allow_none=True)
        integer("seed", 0, allow_none=True)
        integer("drift_probes", 0)
        if not isinstance(self.tail_steps, int) or isinstance(self.tail_steps, bool) \
                or not 0 <= self.tail_steps <= self.num_inference_steps:
            raise ValueError(
                f"tail_steps must be an integer in [0, num_inference_steps={self.num_inference_steps}], "
                f"got {self.tail_steps!r}"
            )
        for name in ("gamma", "ddim_eta", "blend_temperature"):
            number(name)
        number("fd_step", positive=True)
        number("guidance_substep", positive=True)
        number("dbscan_eps", positive=True)
        flag("match_step_length")
        flag("measure_drift")
        flag("measure_ops_cosine")
        flag("project_noise", allow_none=True)
        if self.normal is not None and self.method in FPG_METHODS:  # none / tg ignore it
            if (self.normal == "ops") != (self.method == "fpg-ops"):
                raise ValueError(f"normal='ops' is the estimator of method='fpg-ops' and only of it; "
                                 f"got method={self.method!r}, normal={self.normal!r}")
        rank = self.resolved_subspace_rank()
        if self.resolved_normal() == "subspace" and rank >= self.resolved_num_probes("normal"):
            raise ValueError(f"subspace_rank ({rank}) must be smaller than num_probes "
                             f"({self.resolved_num_probes('normal')}): the rest are residual probes")

    # ---- resolved settings (fields stay as given, so dataclasses.replace keeps working)
    def resolved_normal(self) -> str | None:
        """The Fisher-normal estimator this configuration uses (None for ``none`` / ``tg``)."""
        if self.method not in FPG_METHODS:
            return None
        return self.normal or DEFAULT_NORMAL[self.method]

    def resolved_num_probes(self, purpose: str = "tfds") -> int:
        """Probes for the TFDS estimate (``purpose='tfds'``) or for the normal (``'normal'``)."""
        if self.num_probes is not None:
            return int(self.num_probes)
        return 8 if purpose == "normal" and self.resolved_normal() == "subspace" else 1

    def resolved_subspace_rank(self) -> int:
        if self.subspace_rank is not None:
            return int(self.subspace_rank)
        return self.resolved_num_probes("normal") // 2

    def resolved_normal_point(self) -> str:
        if self.normal_point is not None:
            return self.normal_point
        return "a_prev" if self.guidance_point == "a_prev" else "a_t"

    @classmethod
    def from_value(cls, value: FPGConfig | Mapping[str, Any] | None) -> FPGConfig:
        """An :class:`FPGConfig`, a dict of its fields, or None (paper defaults) -> :class:`FPGConfig`."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, Mapping):
            unknown = sorted(set(value) - set(cls.__dataclass_fields__))
            if unknown:
                raise ValueError(f"config has unknown FPGConfig fields {unknown}; "
                                 f"known fields: {sorted(cls.__dataclass_fields__)}")
            return cls(**value)
        raise ValueError(f"config must be an FPGConfig, a dict of its fields or None, got {type(value).__name__}")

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
        config: an :class:`FPGConfig`, a dict of its fields, or None (paper defaults).
        guidance: a guidance loss, a list of them, or None.
    """

    def __init__(self, policy: DiffusionPolicyAdapter, config: FPGConfig | Mapping[str, Any] | None = None,
                 guidance: GuidanceLoss | list | None = None):
        self.policy = policy
        self.config = FPGConfig.from_value(config)
        self.config.validate()
        train_steps = int(policy.scheduler_config.get("num_train_timesteps", 1000))
        if self.config.num_inference_steps > train_steps:
            raise ValueError(
                f"num_inference_steps={self.config.num_inference_steps} exceeds the checkpoint scheduler's "
                f"num_train_timesteps={train_steps}: use at most {train_steps} reverse steps"
            )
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
        self._plan_cache: tuple | None = None

    # ------------------------------------------------------------------ helpers
    def make_scheduler(self):
        cfg = self.config
        scheduler = make_scheduler(self.policy.scheduler_config, cfg.scheduler, cfg.timestep_spacing)
        scheduler.set_timesteps(cfg.num_inference_steps)
        return scheduler

    def _schedule(self):
        """The inference scheduler and TFDS weights, built once per setting (not per decision)."""
        cfg = self.config
        key = (cfg.scheduler, cfg.timestep_spacing, cfg.num_inference_steps, cfg.tail_steps, cfg.tfds_weighting)
        if self._schedule_cache is None or self._schedule_cache[0] != key:
            scheduler = self.make_scheduler()
            self._schedule_cache = (key, scheduler, tfds_weights(scheduler, cfg.tail_steps, cfg.tfds_weighting))
        return self._schedule_cache[1], self._schedule_cache[2]

    def _tfds(self, eps, cond, actions, t_batch, alpha_bar, probe_generator: Generators) -> torch.Tensor:
        """Step-FDS where no normal gives it: on the forward graph of ``eps`` (``cond`` requires grad).

        With ``fds_estimator='exact'`` it runs its own stacked pass (``eps`` may then be None)."""
        cfg = self.config
        if cfg.fds_estimator == "exact":
            est = fisher_estimate(self.policy.predict_eps, actions, t_batch, cond, alpha_bar, "exact",
                                  with_normal=False, chunk=cfg.probe_chunk)
            self.network_backward_passes += est.network_passes
            return est.fds
        if cfg.method == "fpg-ops" and cfg.ops_fds_probe == "eps":
            probes = eps.detach()[None]
        else:
            probes = torch.stack([_rademacher(eps.shape, probe_generator, eps.dtype)
                                  for _ in range(cfg.resolved_num_probes("tfds"))])
        if len(probes) > 1:  # stacked: all probes in one pass
            est = fisher_estimate(self.policy.predict_eps, actions, t_batch, cond, alpha_bar, probes,
                                  with_normal=False, chunk=cfg.probe_chunk)
            self.network_backward_passes += est.network_passes
            return est.fds
        self.network_backward_passes += 1
        (vjp,) = torch.autograd.grad(eps, cond, probes[0], allow_unused=True)
        if vjp is None:
            return eps.new_zeros(eps.shape[0])
        return fds_coefficient(alpha_bar).to(eps.dtype) * vjp.flatten(1).pow(2).sum(1)

    def _normal(self, point, t_batch, alpha_bar, cond_rows, probe_generator: Generators, state: dict,
                eps_point: torch.Tensor | None = None) -> tuple[torch.Tensor | None, torch.Tensor, torch.Tensor]:
        """``(I or None, normal, zero-normal rows)`` at ``point`` with the configured estimator."""
        cfg, policy = self.config, self.policy
        kind = cfg.resolved_normal()
        if kind == "ops":
            if eps_point is None:
                with torch.no_grad():
                    eps_point = policy.predict_eps(point, t_batch, cond_rows)
            normal = ops_normal(eps_point, policy.head_weight.detach())
            return None, normal, normal.flatten(1).pow(2).sum(1) == 0
        scheme = "fd" if kind in ("exact-fd", "fd", "subspace") else "autograd"
        kwargs: dict[str, Any] = {"scheme": scheme, "chunk": cfg.probe_chunk, "fd_step": cfg.fd_step}
        if kind in ("exact", "exact-fd"):
            probes: torch.Tensor | str = "exact"
        elif kind in ("hutchinson", "fd"):
            probes = torch.stack([_rademacher(point.shape, probe_generator, point.dtype)
                                  for _ in range(cfg.resolved_num_probes("normal"))])
        else:  # subspace
            probes, _used = subspace_probes(point.shape, cfg.resolved_num_probes("normal"),
                                           cfg.resolved_subspace_rank(), state.get("basis"),
                                           lambda shape: _randn(shape, probe_generator, point.dtype))
            if isinstance(probes, torch.Tensor):
                kwargs.update(reduction="sum", return_jjt=cfg.resolved_subspace_rank() > 0)
        est = fisher_estimate(policy.predict_eps, point, t_batch, cond_rows, alpha_bar, probes, **kwargs)
        self.network_backward_passes += est.network_passes
        if kind == "subspace" and est.jjt is not None:
            state["basis"] = track_subspace(est.jjt, cfg.resolved_subspace_rank())
        return est.fds, est.normal, est.zero_normal

    def _loss_gradient(self, actions, eps, alpha_bar, context: GuidanceContext) -> torch.Tensor:
        with torch.enable_grad():
            x = actions.detach().requires_grad_(True)
            point = x
            if self.config.guidance_point == "tweedie":
                point = (x - (1 - alpha_bar).sqrt().to(x) * eps) / alpha_bar.sqrt().to(x)
            value = self.loss(self.policy.unnormalize_action(point), context)
            if not torch.isfinite(value).all():
                raise ValueError("guidance loss returned NaN or inf")
            if not value.requires_grad:  # the loss ignores the actions: no guidance
                return torch.zeros_like(x)
            (grad,) = torch.autograd.grad(value.sum(), x, allow_unused=True)
        return torch.zeros_like(x) if grad is None else grad

    def _eps_fn(self, t_batch):
        return lambda a, c: self.policy.predict_eps(a, t_batch, c)

    def _fds_of_states(self, states: list[torch.Tensor], t_batch, cond_rows, alpha_bar,
                       probe_generator: Generators) -> list[torch.Tensor]:
        """Exact (or shared-probe Hutchinson) Step-FDS of several ``(N, H, A)`` states in one stacked call."""
        cfg = self.config
        m, n = len(states), states[0].shape[0]
        stacked = torch.cat(states)
        if cfg.drift_probes > 0:
            probes = torch.stack([_rademacher(states[0].shape, probe_generator, stacked.dtype)
                                  for _ in range(cfg.drift_probes)])
            probes = probes.repeat(1, m, *([1] * (probes.ndim - 2)))  # the same probes for every state
        else:
            probes = "exact"
        est = fisher_estimate(self.policy.predict_eps, stacked, t_batch.repeat(m), _stack_rows(cond_rows, m),
                              alpha_bar, probes, with_normal=False, chunk=max(1, cfg.probe_chunk // m))
        return list(est.fds.to(torch.float64).reshape(m, n))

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

        With ``measure_drift`` the diagnostics hold, per candidate and summed over the steps,
        the exact change of Step-FDS at the normal's point ``p`` (``a_t`` with ``I_t``, or for
        ``normal_point='a_prev'`` the unguided next state with ``I_{t-1}``) caused by

        * ``fisher_drift``: the step actually taken from ``p``: the guidance step as applied,
          plus (at ``p = a_t``) the injected noise as applied (projected where the method projects it);
        * ``fisher_drift_unprojected``: the same step without any projection (raw ``-gamma u``, raw noise);
        * ``fisher_drift_guidance`` / ``fisher_drift_guidance_unprojected``: the guidance step alone;

        plus ``fisher_drift_relative`` (the first, relative to ``I(p)``) and the guidance step lengths
        ``step_length`` (as applied, whatever the step rule) / ``step_length_unprojected`` (``gamma |u|``),
        summed over the steps (normalised action units, free entries). The unprojected step of the drift
        rows is the paper rule's ``-gamma u``.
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

        def free(x: torch.Tensor) -> torch.Tensor:  # zero the inpainted entries: projections live in the free ones
            return x if rows_inpaint is None else x.masked_fill(rows_inpaint.mask, 0.0)

        projector = cfg.method in FPG_METHODS
        normal_kind = cfg.resolved_normal()
        has_loss = self.loss is not None and cfg.method != "none"
        project_noise = cfg.project_noise
        if project_noise is None:
            project_noise = self.loss is None and projector
        stochastic = cfg.scheduler == "ddpm" or cfg.ddim_eta > 0
        noise_projection = bool(project_noise and stochastic and projector)
        guidance_active = has_loss or noise_projection
        if projector and not guidance_active:
            logger.info("method %r has nothing to project (no loss, deterministic sampler): no-op", cfg.method)
        # where the Fisher function is evaluated: the normal's point (for every method alike)
        at_prev = cfg.resolved_normal_point() == "a_prev" and self.loss is not None
        step_kwargs: dict[str, Any] = {"generator": generator}
        if cfg.scheduler == "ddim":
            step_kwargs["eta"] = cfg.ddim_eta
        step_coef, units, free_mask = torch.ones(steps, dtype=torch.float64), None, None
        if has_loss:  # the step rule's inputs (FPGConfig.guidance_step)
            units = action_units(policy, horizon, adim, dtype)
            free_mask = None if rows_inpaint is None else ~rows_inpaint.mask
            if cfg.guidance_step == "stable":
                step_coef = tweedie_coefficients(*inference_schedule(scheduler), cfg.scheduler, cfg.ddim_eta)
        step_lengths: list[torch.Tensor] = []

        tfds = torch.zeros(n, dtype=torch.float64)
        step_fds_all = torch.full((n, steps), float("nan"), dtype=torch.float64)
        drift_keys = ("fisher_drift", "fisher_drift_unprojected", "fisher_drift_guidance",
                      "fisher_drift_guidance_unprojected", "fisher_drift_relative")
        drift = {key: torch.zeros(n, dtype=torch.float64) for key in drift_keys}
        step_length = torch.zeros(n, dtype=torch.float64)
        step_length_raw = torch.zeros(n, dtype=torch.float64)
        zero_normal_steps = torch.zeros(n, dtype=torch.long)
        cosines = torch.full((n, steps), float("nan"), dtype=torch.float64)
        normal_delta_cos: list[float] = []
        trajectory: list[torch.Tensor] = []
        subspace_state: dict[str, Any] = {}
        backward_before = self.network_backward_passes
        # no guidance loss, no projection, no diagnostics of the steps: the lean loop (the same numbers)
        plain = not projector and not has_loss and not cfg.measure_drift and not cfg.measure_ops_cosine
        start_time = time.perf_counter()
        if plain:
            actions = self._plain_steps(actions, cond_rows, scheduler, weights, tail_start, generator,
                                        probe_generator, rows_inpaint, tfds, step_fds_all,
                                        trajectory if return_trajectory else None)
        for i, t in enumerate(() if plain else timesteps):
            if return_trajectory:
                trajectory.append(actions.detach().clone())
            alpha_bar = scheduler.alphas_cumprod[t].to(torch.float64)
            t_batch = torch.full((n,), int(t), dtype=torch.long)
            t_next = timesteps[i + 1] if i + 1 < steps else t
            alpha_next = scheduler.alphas_cumprod[t_next].to(torch.float64)
            t_next_batch = torch.full((n,), int(t_next), dtype=torch.long)
            in_tail = i >= tail_start
            # the normal at a_t: for guidance evaluated there, and for noise projection
            normal_here = projector and ((has_loss and not at_prev) or noise_projection)
            fds = normal_t = None
            if normal_here and normal_kind != "ops":
                with torch.no_grad():
                    eps = policy.predict_eps(actions, t_batch, cond_rows)
                fds, normal_t, zero = self._normal(actions, t_batch, alpha_bar, cond_rows, probe_generator,
                                                   subspace_state)
                zero_normal_steps += zero.long()
                if in_tail and cfg.fds_estimator == "exact" and normal_kind not in ("exact", "exact-fd"):
                    fds = self._tfds(None, cond_rows, actions, t_batch, alpha_bar, probe_generator)
            else:
                if in_tail:  # TFDS differentiates eps with respect to cond
                    with torch.enable_grad():
                        c_in = cond_rows.detach().requires_grad_(True)
                        eps, _h = policy.eps_and_head_input(actions.detach(), t_batch, c_in)
                        fds = self._tfds(eps, c_in, actions, t_batch, alpha_bar, probe_generator)
                else:  # nothing differentiates eps here: no autograd graph (it costs as much as the forward)
                    with torch.no_grad():
                        eps = policy.predict_eps(actions.detach(), t_batch, cond_rows)
                if normal_here:  # ops
                    normal_t = ops_normal(eps.detach(), weight_matrix)
            eps = eps.detach()
            if fds is not None:
                step_fds_all[:, i] = fds.detach().to(torch.float64)
                tfds += weights[i] * fds.detach().to(torch.float64)

            noise_state = None
            if noise_projection or (cfg.measure_drift and stochastic):
                noise_state = ([g.get_state() for g in generator] if isinstance(generator, list)
                               else generator.get_state())
            step_out = scheduler.step(eps, t, actions.detach(), **step_kwargs)
            prev = step_out.prev_sample
            injected = None
            if noise_state is not None:
                replay = ([torch.Generator().set_state(st) for st in noise_state] if isinstance(noise_state, list)
                          else torch.Generator().set_state(noise_state))
                zeros = torch.zeros_like(actions)
                injected = free(scheduler.step(zeros, t, zeros, **{**step_kwargs, "generator": replay}).prev_sample)

            delta = u = normal = None
            landing = rows_inpaint.apply(prev) if rows_inpaint is not None else prev  # unguided next state
            if has_loss:
                step_context = replace(context, timestep=int(t), step_index=i)
                point = prev if cfg.guidance_point == "a_prev" else actions
                u = free(self._loss_gradient(point, eps, alpha_bar, step_context))
                if projector:
                    if at_prev:
                        _, normal, zero = self._normal(landing.detach(), t_next_batch, alpha_next, cond_rows,
                                                       probe_generator, subspace_state)
                        zero_normal_steps += zero.long()
                    else:
                        normal = normal_t
                    normal = free(normal)
                    target = free(ops_lift(u, weight_matrix)) if cfg.method == "fpg-ops" else u
                    delta = remove_component(target, normal)
                    if cfg.match_step_length:
                        delta = _rescale_rows(delta, u)
                    normal_delta_cos.append(float(row_cosine(normal, delta).abs().max()))
                    if cfg.measure_ops_cosine:
                        cosines[:, i] = self._cosine_to_exact(normal, landing if at_prev else actions,
                                                              t_next_batch if at_prev else t_batch,
                                                              alpha_next if at_prev else alpha_bar, cond_rows, free)
                else:
                    delta = u
                step_length_raw += (cfg.gamma * u).flatten(1).norm(dim=1).to(torch.float64)

            removed = None
            if noise_projection:
                noise_normal = free(normal_t)
                removed = remove_component(injected, noise_normal) - injected  # minus the normal part of the noise
                if not has_loss:
                    normal_delta_cos.append(float(row_cosine(noise_normal, injected + removed).abs().max()))
                    if cfg.measure_ops_cosine:
                        cosines[:, i] = self._cosine_to_exact(noise_normal, actions, t_batch, alpha_bar,
                                                              cond_rows, free)

            guidance_step = None
            if delta is not None:  # the step rule (FPGConfig.guidance_step, wrappers/guidance_step.py)

                def project(g: torch.Tensor, nrm=normal) -> torch.Tensor:
                    if nrm is None:
                        return g
                    lifted = free(ops_lift(g, weight_matrix)) if cfg.method == "fpg-ops" else free(g)
                    return remove_component(lifted, nrm)

                guidance_step = guidance_perturbation(
                    cfg, delta, tweedie=step_out.pred_original_sample, coefficient=step_coef[i], units=units,
                    free=free_mask, project=project,
                    gradient=lambda x, c=step_context: loss_gradient(self.loss, policy.unnormalize_action, x, c))
                step_lengths.append((guidance_step * units).norm(dim=-1).amax(-1))
                step_length += guidance_step.flatten(1).norm(dim=1).to(torch.float64)  # as applied
            if cfg.measure_drift:
                self._measure_drift(drift, actions, landing, at_prev, guidance_step,
                                    None if u is None else -cfg.gamma * u, injected, removed,
                                    t_next_batch if at_prev else t_batch, alpha_next if at_prev else alpha_bar,
                                    cond_rows, probe_generator)
            if guidance_step is not None:
                prev = prev + guidance_step
            if removed is not None:
                prev = prev + removed
            if rows_inpaint is not None:
                prev = rows_inpaint.apply(prev)
            actions = prev.detach()
        denoise_s = time.perf_counter() - start_time

        diagnostics: dict[str, Any] = {
            "method": cfg.method,
            "normal": normal_kind,
            "normal_point": "a_prev" if at_prev else "a_t",
            "guidance_active": bool(guidance_active),
            "noise_projected": noise_projection,
            "network_backward_passes": self.network_backward_passes - backward_before,
            "denoise_ms": denoise_s * 1000.0,
            "tfds_weights": weights.tolist(),
        }
        if projector and guidance_active:
            zero_steps = int(zero_normal_steps.sum())
            diagnostics["zero_normal_steps"] = zero_steps
            if zero_steps:
                logger.info("the Fisher normal was zero in %d (row, step) pairs: no projection there", zero_steps)
        if normal_delta_cos:
            diagnostics["max_abs_cos_normal_delta"] = max(normal_delta_cos)
        if has_loss:
            diagnostics["step_length"] = step_length.reshape(batch, k)
            diagnostics["step_length_unprojected"] = step_length_raw.reshape(batch, k)
        if step_lengths:  # env units: how far the furthest waypoint of each candidate moved, per step
            diagnostics["guidance_step_length"] = torch.stack(step_lengths, 1).double().reshape(batch, k, -1)
        if return_trajectory:
            diagnostics["trajectory"] = torch.stack(trajectory, 1).reshape(batch, k, steps, horizon, adim)
        if cfg.measure_drift:
            for key in drift_keys:
                diagnostics[key] = drift[key].reshape(batch, k)
        if cfg.measure_ops_cosine:
            measured = cosines[:, ~torch.isnan(cosines).all(0)]
            per_step = measured.mean(0).tolist()
            diagnostics["normal_cosine"] = cosines.reshape(batch, k, steps)
            diagnostics["normal_cosine_to_exact"] = float(measured.median()) if measured.numel() else None
            diagnostics["ops_cosine_per_step"] = per_step  # former names: mean over rows per step, and overall
            diagnostics["ops_cosine_to_exact"] = float(np.mean(per_step)) if per_step else None
        return SampleResult(
            actions=actions.reshape(batch, k, horizon, adim),
            tfds=tfds.reshape(batch, k),
            step_fds=step_fds_all.reshape(batch, k, steps),
            diagnostics=diagnostics,
        )

    def _plain_steps(self, actions, cond_rows, scheduler, weights, tail_start, generator, probe_generator,
                     rows_inpaint, tfds, step_fds_all, trajectory) -> torch.Tensor:
        """The reverse steps without guidance: what :meth:`sample`'s general loop computes for them, leaner.

        Outside the TFDS tail a step is the network under ``no_grad`` and the scheduler update, with the
        update's coefficients precomputed (:class:`StepPlan`, bitwise ``scheduler.step``); in the tail the
        network runs under autograd for the Step-FDS, exactly as in the general loop. ``tfds`` and
        ``step_fds_all`` are filled in place; returns the final ``a_0``.
        """
        cfg, policy = self.config, self.policy
        plan = self._step_plan(scheduler, actions.dtype)
        step_kwargs: dict[str, Any] = {"generator": generator}
        if cfg.scheduler == "ddim":
            step_kwargs["eta"] = cfg.ddim_eta
        n = actions.shape[0]
        for i, t in enumerate(scheduler.timesteps):
            if trajectory is not None:
                trajectory.append(actions.detach().clone())
            t_batch = torch.full((n,), int(t), dtype=torch.long)
            if i >= tail_start:  # TFDS differentiates eps with respect to cond
                alpha_bar = scheduler.alphas_cumprod[t].to(torch.float64)
                with torch.enable_grad():
                    c_in = cond_rows.detach().requires_grad_(True)
                    eps, _h = policy.eps_and_head_input(actions.detach(), t_batch, c_in)
                    fds = self._tfds(eps, c_in, actions, t_batch, alpha_bar, probe_generator)
                step_fds_all[:, i] = fds.detach().to(torch.float64)
                tfds += weights[i] * fds.detach().to(torch.float64)
                eps = eps.detach()
                prev = (plan.step(i, eps, actions.detach(), generator) if plan is not None
                        else scheduler.step(eps, t, actions.detach(), **step_kwargs).prev_sample)
            else:
                with torch.no_grad():  # nothing differentiates eps here: no autograd graph
                    eps = policy.predict_eps(actions, t_batch, cond_rows)
                    prev = (plan.step(i, eps, actions, generator) if plan is not None
                            else scheduler.step(eps, t, actions, **step_kwargs).prev_sample)
            if rows_inpaint is not None:
                prev = rows_inpaint.apply(prev)
            actions = prev.detach()
        return actions

    def _step_plan(self, scheduler, dtype: torch.dtype) -> StepPlan | None:
        """:func:`step_plan` of the cached scheduler, looked up once per scheduler, eta and dtype."""
        cfg = self.config
        cached = self._plan_cache
        if cached is None or cached[0] is not scheduler or cached[1] != (cfg.scheduler, cfg.ddim_eta, dtype):
            cached = self._plan_cache = (scheduler, (cfg.scheduler, cfg.ddim_eta, dtype),
                                         step_plan(scheduler, cfg.scheduler, cfg.ddim_eta, dtype))
        return cached[2]

    def _cosine_to_exact(self, normal, point, t_batch, alpha_bar, cond_rows, free) -> torch.Tensor:
        """Per row |cos(normal used, exact normal)| on the free entries (not counted as work)."""
        before = self.network_backward_passes
        est = fisher_estimate(self.policy.predict_eps, point.detach(), t_batch, cond_rows, alpha_bar, "exact",
                              chunk=self.config.probe_chunk)
        self.network_backward_passes = before
        return row_cosine(normal, free(est.normal)).abs().to(torch.float64)

    def _measure_drift(self, drift, actions, landing, at_prev, guidance_step, raw_step, injected, removed,
                       t_batch, alpha_bar, cond_rows, probe_generator) -> None:
        """Accumulate the Fisher drift of the step taken and of the unprojected step (see :meth:`sample`)."""
        base = landing.detach() if at_prev else actions.detach()
        zero = torch.zeros_like(base)
        guided = zero if guidance_step is None else guidance_step
        raw = zero if raw_step is None else raw_step
        noise = zero if (at_prev or injected is None) else injected
        applied_noise = noise if (removed is None or at_prev) else noise + removed
        states = [base, base + guided + applied_noise, base + raw + noise, base + guided, base + raw]
        before = self.network_backward_passes
        i0, taken, unproj, g_taken, g_raw = self._fds_of_states(states, t_batch, cond_rows, alpha_bar,
                                                                probe_generator)
        self.network_backward_passes = before  # diagnostics are not the method's work
        drift["fisher_drift"] += (taken - i0).abs()
        drift["fisher_drift_unprojected"] += (unproj - i0).abs()
        drift["fisher_drift_guidance"] += (g_taken - i0).abs()
        drift["fisher_drift_guidance_unprojected"] += (g_raw - i0).abs()
        drift["fisher_drift_relative"] += (taken - i0).abs() / i0.clamp_min(1e-30)


def _stack_rows(x: torch.Tensor, copies: int) -> torch.Tensor:
    return x.repeat(copies, *([1] * (x.ndim - 1)))


def _rescale_rows(delta: torch.Tensor, reference: torch.Tensor) -> torch.Tensor:
    """``delta`` rescaled per row to the length of ``reference`` (rows with a zero ``delta`` unchanged)."""
    dn = delta.flatten(1).norm(dim=1)
    rn = reference.flatten(1).norm(dim=1)
    scale = torch.where(dn > 0, rn / dn.clamp_min(1e-30), torch.ones_like(dn))
    return delta * scale.reshape(-1, *([1] * (delta.ndim - 1)))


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
