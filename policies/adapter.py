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


def make_scheduler(config: Mapping, kind: str = "ddpm") -> DDPMScheduler | DDIMScheduler:
    """Build a diffusers DDPM or DDIM scheduler from a checkpoint's scheduler settings."""
    unknown = set(config) - set(SCHEDULER_KEYS)
    if unknown:
        raise ValueError(f"unknown scheduler settings {sorted(unknown)}; expected {SCHEDULER_KEYS}")
    cfg = dict(config)
    if cfg.get("prediction_type", "epsilon") != "epsilon":
        raise ValueError(
            f"prediction_type must be 'epsilon' (FDS is defined on the noise prediction), "
            f"got {cfg['prediction_type']!r}"
        )
    if kind == "ddpm":
        return DDPMScheduler(**cfg)
    if kind == "ddim":
        variance_type = cfg.pop("variance_type", "fixed_small")
        if variance_type not in ("fixed_small", "fixed_small_log"):
            raise ValueError(f"DDIM needs a fixed variance type, got {variance_type!r}")
        return DDIMScheduler(**cfg, set_alpha_to_one=True, steps_offset=0)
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
