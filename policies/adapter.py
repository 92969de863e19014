"""The denoiser adapter: everything the guided sampler needs from a diffusion policy.

A policy of any origin (native, LeRobot, Diffusion Policy) is wrapped as a
:class:`DiffusionPolicyAdapter`. The sampler in :mod:`fpg_gym.wrappers` only ever
talks to this interface:

* ``horizon``, ``action_dim``, ``n_obs_steps``, ``n_action_steps``;
* :meth:`encode` ``obs_history -> cond``: the conditioning tensor C (batch first).
  FDS differentiates with respect to this tensor, so everything the noise
  predictor sees of the observation must flow through it;
* :meth:`eps_and_head_input` ``(noisy_actions, t, cond) -> (eps, h)``: the noise
  prediction and the input ``h`` of the final 1x1 convolution (captured with a
  forward hook, so any network with such a head works); :attr:`head_weight` is
  ``W_c`` (``action_dim x C_h``);
* :attr:`scheduler`: the diffusers scheduler built from the checkpoint's settings;
* :meth:`normalize_action` / :meth:`unnormalize_action` with the checkpoint's
  statistics (guidance losses work in env units);
* :meth:`inpainting` (fixed waypoints, e.g. Maze2D start/goal) and
  :meth:`to_env_actions` (chunk in env units -> the env's actions).
"""

from __future__ import annotations

import abc
from collections.abc import Mapping
from dataclasses import dataclass

import torch
from diffusers import DDIMScheduler, DDPMScheduler
from diffusers.schedulers.scheduling_ddim import DDIMSchedulerOutput
from diffusers.utils.torch_utils import randn_tensor
from torch import nn

ObsHistory = Mapping[str, torch.Tensor]

SCHEDULER_KEYS = (
    "num_train_timesteps",
    "beta_start",
    "beta_end",
    "beta_schedule",
    "clip_sample",
    "clip_sample_range",
    "prediction_type",
    "variance_type",
)


@dataclass
class Inpainting:
    """Entries of the normalised action chunk fixed at every reverse step.

    ``mask`` is a bool tensor ``(B, H, A)``; ``values`` holds the fixed values (in
    normalised action units) wherever ``mask`` is True.
    """

    mask: torch.Tensor
    values: torch.Tensor

    def apply(self, actions: torch.Tensor) -> torch.Tensor:
        return torch.where(self.mask, self.values, actions)

    def repeat_interleave(self, k: int) -> Inpainting:
        return Inpainting(self.mask.repeat_interleave(k, 0), self.values.repeat_interleave(k, 0))


#: how the S reverse steps are placed among the T training timesteps (diffusers' ``timestep_spacing``)
TIMESTEP_SPACINGS = ("leading", "trailing", "linspace")


class VisitedDDIMScheduler(DDIMScheduler):
    """DDIM (eta >= 0) whose every step ends at the next timestep the sampler visits.

    diffusers' ``DDIMScheduler.step`` goes from ``t`` to ``t - T // S`` (T training timesteps, S reverse
    steps). That is the next visited timestep with ``timestep_spacing="leading"`` (visits ``0, r, 2r, ..``
    with ``r = T // S``, from the top), but not with the other spacings unless S divides T: with T = 10,
    S = 4 ``"trailing"`` visits 9, 7, 4, 1 while its steps land on 7, 5, 2 and the clean end, so the
    network is asked about noise level 4 for a sample built at level 5. Here step ``i`` goes from
    ``timesteps[i]`` to ``timesteps[i + 1]`` (the clean sample, ``final_alpha_cumprod``, after the last):

        x0_hat = (x_t - sqrt(1 - abar_t) eps) / sqrt(abar_t)          (clipped like DDIM)
        x_prev = sqrt(abar_prev) x0_hat + sqrt(1 - abar_prev - sigma^2) eps + sigma z,
        sigma  = eta sqrt((1 - abar_prev) / (1 - abar_t) (1 - abar_t / abar_prev)),

    the same operations as ``DDIMScheduler.step`` with the previous timestep replaced, so with
    ``"leading"`` spacing both give the same samples (tested).
    """

    def set_timesteps(self, num_inference_steps: int, device: str | torch.device = None) -> None:
        super().set_timesteps(num_inference_steps, device)
        visited = [int(t) for t in self.timesteps]
        self._landing = dict(zip(visited, [*visited[1:], -1], strict=True))  # timestep -> where its step ends

    def previous_timestep(self, timestep: int | torch.Tensor) -> int:
        """The timestep the step from ``timestep`` lands on (-1: the clean sample)."""
        return self._landing[int(timestep)]

    def step(self, model_output: torch.Tensor, timestep: int | torch.Tensor, sample: torch.Tensor,
             eta: float = 0.0, use_clipped_model_output: bool = False, generator=None,
             variance_noise: torch.Tensor | None = None, return_dict: bool = True):
        if self.num_inference_steps is None:
            raise ValueError("call set_timesteps(num_inference_steps) before step()")
        if use_clipped_model_output or variance_noise is not None or self.config.thresholding \
                or self.config.prediction_type != "epsilon":
            raise ValueError("VisitedDDIMScheduler supports epsilon prediction with clipping only "
                             "(no thresholding, use_clipped_model_output or variance_noise)")
        prev_timestep = self.previous_timestep(timestep)
        alpha_prod_t = self.alphas_cumprod[int(timestep)]
        alpha_prod_t_prev = self.alphas_cumprod[prev_timestep] if prev_timestep >= 0 else self.final_alpha_cumprod
        beta_prod_t = 1 - alpha_prod_t
        pred_original_sample = (sample - beta_prod_t ** (0.5) * model_output) / alpha_prod_t ** (0.5)
        if self.config.clip_sample:
            pred_original_sample = pred_original_sample.clamp(-self.config.clip_sample_range,
                                                              self.config.clip_sample_range)
        std_dev_t = eta * self._get_variance(int(timestep), prev_timestep) ** (0.5)
        pred_sample_direction = (1 - alpha_prod_t_prev - std_dev_t**2) ** (0.5) * model_output
        prev_sample = alpha_prod_t_prev ** (0.5) * pred_original_sample + pred_sample_direction
        if eta > 0:
            noise = randn_tensor(model_output.shape, generator=generator, device=model_output.device,
                                 dtype=model_output.dtype)
            prev_sample = prev_sample + std_dev_t * noise
        if not return_dict:
            return (prev_sample, pred_original_sample)
        return DDIMSchedulerOutput(prev_sample=prev_sample, pred_original_sample=pred_original_sample)


def make_scheduler(config: Mapping, kind: str = "ddpm",
                   timestep_spacing: str = "leading") -> DDPMScheduler | DDIMScheduler:
    """Build a diffusers DDPM or DDIM scheduler from a checkpoint's scheduler settings.

    ``timestep_spacing`` places the reverse steps (see :data:`TIMESTEP_SPACINGS`, diffusers' option of that
    name): ``"leading"`` (diffusers' default, what every published table used unless it says otherwise) visits
    ``(S - 1) r, .., r, 0`` with ``r = T // S``, so with T = 10, S = 4 it starts at timestep 6 and never at the
    noisiest levels 7-9; ``"trailing"`` starts at ``T - 1``. DDPM follows the visited timesteps in diffusers
    itself; DDIM with a spacing other than ``"leading"`` is :class:`VisitedDDIMScheduler`.
    """
    unknown = set(config) - set(SCHEDULER_KEYS)
    if unknown:
        raise ValueError(f"unknown scheduler settings {sorted(unknown)}; expected {SCHEDULER_KEYS}")
    if timestep_spacing not in TIMESTEP_SPACINGS:
        raise ValueError(f"timestep_spacing must be one of {TIMESTEP_SPACINGS}, got {timestep_spacing!r}")
    cfg = dict(config)
    if cfg.get("prediction_type", "epsilon") != "epsilon":
        raise ValueError(
            f"prediction_type must be 'epsilon' (FDS is defined on the noise prediction), "
            f"got {cfg['prediction_type']!r}"
        )
    if kind == "ddpm":
        return DDPMScheduler(**cfg, timestep_spacing=timestep_spacing)
    if kind == "ddim":
        variance_type = cfg.pop("variance_type", "fixed_small")
        if variance_type not in ("fixed_small", "fixed_small_log"):
            raise ValueError(f"DDIM needs a fixed variance type, got {variance_type!r}")
        ddim = DDIMScheduler if timestep_spacing == "leading" else VisitedDDIMScheduler
        return ddim(**cfg, set_alpha_to_one=True, steps_offset=0, timestep_spacing=timestep_spacing)
    raise ValueError(f"scheduler kind must be 'ddpm' or 'ddim', got {kind!r}")


class DiffusionPolicyAdapter(abc.ABC):
    """Abstract denoiser adapter (see the module docstring)."""

    horizon: int
    action_dim: int
    n_obs_steps: int
    n_action_steps: int
    scheduler_config: dict

    # ---- what a concrete adapter provides -------------------------------------------------
    @property
    @abc.abstractmethod
    def denoiser(self) -> nn.Module:
        """The noise-prediction network (used for dtype/device and eval mode)."""

    @property
    @abc.abstractmethod
    def head(self) -> nn.Conv1d:
        """The final 1x1 ``Conv1d`` of the noise predictor."""

    @abc.abstractmethod
    def encode(self, obs_history: ObsHistory) -> torch.Tensor:
        """Observation history (each value ``(B, n_obs_steps, ...)``) -> cond ``(B, ...)``."""

    @abc.abstractmethod
    def predict_eps(
        self, noisy_actions: torch.Tensor, timesteps: torch.Tensor, cond: torch.Tensor
    ) -> torch.Tensor:
        """``(B, H, A)`` noisy normalised actions, ``(B,)`` steps, cond -> eps ``(B, H, A)``."""

    @abc.abstractmethod
    def normalize_action(self, actions: torch.Tensor) -> torch.Tensor: ...

    @abc.abstractmethod
    def unnormalize_action(self, actions: torch.Tensor) -> torch.Tensor: ...

    # ---- defaults ------------------------------------------------------------------------------
    @property
    def obs_keys(self) -> tuple[str, ...]:
        return ("obs",)

    @property
    def obs_shapes(self) -> dict[str, tuple[int, ...]]:
        """Shape of one env step's observation per key (used to tell batched input apart)."""
        raise NotImplementedError(f"{type(self).__name__} does not declare obs_shapes")

    @property
    def action_start(self) -> int:
        """Index of the first executed action in a chunk (Diffusion Policy: ``n_obs_steps - 1``)."""
        return self.n_obs_steps - 1

    @property
    def scheduler(self) -> DDPMScheduler:
        return make_scheduler(self.scheduler_config, "ddpm")

    @property
    def head_weight(self) -> torch.Tensor:
        """``W_c`` of the 1x1 head, shape ``(action_dim, C_h)``."""
        weight = self.head.weight
        if weight.ndim != 3 or weight.shape[-1] != 1:
            raise ValueError(f"head must be a 1x1 Conv1d, weight shape is {tuple(weight.shape)}")
        return weight[:, :, 0]

    @property
    def dtype(self) -> torch.dtype:
        return next(self.denoiser.parameters()).dtype

    @property
    def device(self) -> torch.device:
        return next(self.denoiser.parameters()).device

    def inpainting(self, obs_history: ObsHistory) -> Inpainting | None:
        """Fixed waypoints for this observation (normalised action units), or None."""
        return None

    def to_env_actions(self, chunk: torch.Tensor, obs_history: ObsHistory) -> torch.Tensor:
        """Map an action chunk in env units ``(B, H, A)`` to env actions ``(B, H, A_env)``."""
        return chunk

    def eps_and_head_input(
        self, noisy_actions: torch.Tensor, timesteps: torch.Tensor, cond: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Noise prediction and the head input ``h`` ``(B, C_h, H)`` of the same forward pass."""
        captured: list[torch.Tensor] = []

        def hook(_module: nn.Module, inputs: tuple[torch.Tensor, ...], _output: torch.Tensor):
            captured.append(inputs[0])

        handle = self.head.register_forward_hook(hook)
        try:
            eps = self.predict_eps(noisy_actions, timesteps, cond)
        finally:
            handle.remove()
        if len(captured) != 1:
            raise RuntimeError(f"head ran {len(captured)} times in one forward pass; expected 1")
        return eps, captured[0]

    def check_obs_history(self, obs_history: ObsHistory) -> int:
        """Validate an observation history and return its batch size."""
        missing = [k for k in self.obs_keys if k not in obs_history]
        if missing:
            raise ValueError(f"observation history lacks keys {missing}; expected {self.obs_keys}")
        batch = None
        for key in self.obs_keys:
            value = obs_history[key]
            if not isinstance(value, torch.Tensor):
                raise ValueError(f"obs_history[{key!r}] must be a torch.Tensor, got {type(value)}")
            if value.ndim < 2 or value.shape[1] != self.n_obs_steps:
                raise ValueError(
                    f"obs_history[{key!r}] must be (B, n_obs_steps={self.n_obs_steps}, ...), "
                    f"got {tuple(value.shape)}"
                )
            if value.is_floating_point() and not torch.isfinite(value).all():
                raise ValueError(f"obs_history[{key!r}] contains NaN or inf")
            if batch is None:
                batch = value.shape[0]
            elif value.shape[0] != batch:
                raise ValueError(f"batch sizes differ across observation keys: {batch} vs {value.shape[0]}")
        assert batch is not None
        return batch
