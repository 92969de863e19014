"""Native fpg-gym diffusion policies and their checkpoint format.

A native checkpoint is a folder with two files, neither of which can execute code:

* ``config.json``: ``{"format": "fpg-gym-native", "version": 1, "kind": ..., "policy": {...}}``
* ``model.safetensors``: all weights and the normalisation statistics.

:class:`LowdimDiffusionPolicy` is the generic state-observation policy (the
Diffusion Policy low-dim recipe: the normalised observations of the last
``n_obs_steps`` steps, flattened, are the global FiLM condition). Other kinds (the
Maze2D planner) register themselves in :data:`POLICY_KINDS`.
"""

from __future__ import annotations

import importlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import torch
from safetensors.torch import load_file, save_file
from torch import nn

from fpg_gym.core.jsonio import write_json_file
from fpg_gym.policies.adapter import DiffusionPolicyAdapter, ObsHistory
from fpg_gym.policies.unet1d import ConditionalUnet1D, UNet1DConfig

FORMAT_NAME = "fpg-gym-native"
FORMAT_VERSION = 1

DEFAULT_SCHEDULER = {
    "num_train_timesteps": 100,
    "beta_schedule": "squaredcos_cap_v2",
    "clip_sample": True,
    "prediction_type": "epsilon",
    "variance_type": "fixed_small",
}


class AffineNormalizer(nn.Module):
    """``normalized = x * scale + offset`` per feature (Diffusion Policy's 'limits' mode)."""

    def __init__(self, dim: int):
        super().__init__()
        self.register_buffer("scale", torch.ones(dim))
        self.register_buffer("offset", torch.zeros(dim))

    @classmethod
    def from_data(cls, data: torch.Tensor, margin: float = 0.0) -> AffineNormalizer:
        """Map ``[min, max]`` of ``data`` (``(..., dim)``) to ``[-1, 1]`` (widened by ``margin``)."""
        flat = data.reshape(-1, data.shape[-1]).to(torch.float32)
        lo, hi = flat.min(0).values, flat.max(0).values
        span = (hi - lo) * (1 + 2 * margin)
        mid = (hi + lo) / 2
        span = torch.where(span < 1e-6, torch.full_like(span, 2.0), span)
        norm = cls(flat.shape[-1])
        norm.scale.copy_(2.0 / span)
        norm.offset.copy_(-mid * 2.0 / span)
        return norm

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        return x * self.scale.to(x.dtype) + self.offset.to(x.dtype)

    def unnormalize(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.offset.to(x.dtype)) / self.scale.to(x.dtype)


@dataclass
class LowdimPolicyConfig:
    horizon: int = 16
    action_dim: int = 2
    obs_dim: int = 2
    n_obs_steps: int = 2
    n_action_steps: int = 8
    obs_key: str = "obs"
    unet: dict = field(default_factory=dict)
    scheduler: dict = field(default_factory=lambda: dict(DEFAULT_SCHEDULER))


class NativePolicy(DiffusionPolicyAdapter, nn.Module):
    """Base of native policies: a ``ConditionalUnet1D`` in ``self.model``, an
    ``AffineNormalizer`` in ``self.action_normalizer``, config handling, save and load."""

    kind: ClassVar[str] = ""
    config_class: ClassVar[type] = dict
    model: ConditionalUnet1D
    action_normalizer: AffineNormalizer

    @property
    def denoiser(self) -> nn.Module:
        return self.model

    @property
    def head(self) -> nn.Conv1d:
        return self.model.head

    def normalize_action(self, actions: torch.Tensor) -> torch.Tensor:
        return self.action_normalizer.normalize(actions)

    def unnormalize_action(self, actions: torch.Tensor) -> torch.Tensor:
        return self.action_normalizer.unnormalize(actions)

    def save(self, path: str | Path) -> Path:
        """Write ``config.json`` and ``model.safetensors`` into the folder ``path``."""
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        meta = {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "kind": self.kind,
            "policy": asdict(self.config),
        }
        write_json_file(meta, path / "config.json")
        tensors = {k: v.detach().contiguous().cpu() for k, v in self.state_dict().items()}
        target = path / "model.safetensors"
        save_file(tensors, str(target), metadata={"format": FORMAT_NAME})
        # safetensors writes through a private temporary file (mode 0600) that it renames into place: give the
        # checkpoint the mode of any other new file, 0666 minus the umask, so it is as readable as config.json.
        import os

        try:
            with open("/proc/self/status") as status:  # Linux: reads the umask without changing it
                umask = int(next(line.split()[1] for line in status if line.startswith("Umask:")), 8)
        except (OSError, StopIteration, ValueError, IndexError):
            umask = os.umask(0o022)
            os.umask(umask)
        os.chmod(target, 0o666 & ~umask)
        return path

    @classmethod
    def from_config_dict(cls, policy_config: dict[str, Any]) -> NativePolicy:
        known = set(cls.config_class.__dataclass_fields__)
        unknown = set(policy_config) - known
        if unknown:
            raise ValueError(
                f"{cls.kind} policy config has unknown keys {sorted(unknown)}; "
                f"expected a subset of {sorted(known)}"
            )
        return cls(cls.config_class(**policy_config))


class LowdimDiffusionPolicy(NativePolicy):
    """State-observation diffusion policy: cond = flattened normalised obs history."""

    kind = "lowdim"
    config_class = LowdimPolicyConfig

    def __init__(self, config: LowdimPolicyConfig):
        nn.Module.__init__(self)
        self.config = config
        self.horizon = config.horizon
        self.action_dim = config.action_dim
        self.n_obs_steps = config.n_obs_steps
        self.n_action_steps = config.n_action_steps
        self.scheduler_config = dict(config.scheduler)
        unet_cfg = UNet1DConfig.from_dict(
            {**config.unet, "input_dim": config.action_dim,
             "global_cond_dim": config.obs_dim * config.n_obs_steps}
        )
        self.model = ConditionalUnet1D(unet_cfg)
        self.action_normalizer = AffineNormalizer(config.action_dim)
        self.obs_normalizer = AffineNormalizer(config.obs_dim)

    @property
    def obs_keys(self) -> tuple[str, ...]:
        return (self.config.obs_key,)

    @property
    def obs_shapes(self) -> dict[str, tuple[int, ...]]:
        return {self.config.obs_key: (self.config.obs_dim,)}

    def encode(self, obs_history: ObsHistory) -> torch.Tensor:
        batch = self.check_obs_history(obs_history)
        obs = obs_history[self.config.obs_key].to(self.dtype)
        if obs.shape[2:] != (self.config.obs_dim,):
            raise ValueError(
                f"obs must be (B, {self.n_obs_steps}, {self.config.obs_dim}), got {tuple(obs.shape)}"
            )
        return self.obs_normalizer.normalize(obs).reshape(batch, -1)

    def predict_eps(self, noisy_actions, timesteps, cond):
        return self.model(noisy_actions, timesteps, global_cond=cond)


# kind -> class, or an entry-point string "package.module:Class" imported on first use (the task
# networks live with their tasks, above this layer, so they are named here and never imported)
POLICY_KINDS: dict[str, type[NativePolicy] | str] = {
    LowdimDiffusionPolicy.kind: LowdimDiffusionPolicy,
    "maze2d": "fpg_gym.tasks.maze2d.policy:Maze2DPlanner",
    "imagenav": "fpg_gym.tasks.imagenav.policy:ImageNavDiffusionPolicy",
    "imagenav_regression": "fpg_gym.tasks.imagenav.policy:ImageNavRegressionPolicy",
}


def register_policy_kind(cls: type[NativePolicy]) -> type[NativePolicy]:
    """Class decorator: make a native policy kind loadable by :func:`load_native`."""
    POLICY_KINDS[cls.kind] = cls
    return cls


def policy_kind(kind: str) -> type[NativePolicy]:
    """The class of a registered native policy kind (importing its entry point if needed)."""
    if kind not in POLICY_KINDS:
        raise ValueError(f"unknown policy kind {kind!r}; expected one of {sorted(POLICY_KINDS)}")
    entry = POLICY_KINDS[kind]
    if isinstance(entry, str):
        module_name, _, attr = entry.partition(":")
        entry = getattr(importlib.import_module(module_name), attr)
        POLICY_KINDS[kind] = entry
    return entry


def load_native(path: str | Path) -> NativePolicy:
    """Load a native checkpoint folder (``config.json`` + ``model.safetensors``).

    Raises ``ValueError`` with what was expected and what was found when the files do
    not match the format, the kind is unknown, or the weights do not fit the config.
    """
    path = Path(path)
    config_file, weights_file = path / "config.json", path / "model.safetensors"
    if not config_file.is_file() or not weights_file.is_file():
        raise ValueError(
            f"{path} is not a native fpg-gym checkpoint: expected config.json and "
            f"model.safetensors in it, found {sorted(p.name for p in path.iterdir()) if path.is_dir() else 'no folder'}"
        )
    try:
        meta = json.loads(config_file.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{config_file} is not valid JSON: {err}") from err
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        found = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise ValueError(f"{config_file}: expected format {FORMAT_NAME!r}, found {found!r}")
    if meta.get("version") != FORMAT_VERSION:
        raise ValueError(
            f"{config_file}: expected format version {FORMAT_VERSION}, found {meta.get('version')!r}"
        )
    kind = meta.get("kind")
    if kind not in POLICY_KINDS:
        raise ValueError(f"{config_file}: unknown policy kind {kind!r}; expected one of {sorted(POLICY_KINDS)}")
    policy = policy_kind(kind).from_config_dict(meta.get("policy", {}))
    try:
        state = load_file(str(weights_file))
    except Exception as err:  # safetensors raises its own error types
        raise ValueError(f"{weights_file} is not a readable safetensors file: {err}") from err
    expected = policy.state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    if missing or unexpected:
        raise ValueError(
            f"{weights_file} does not match the {kind} config: missing {missing[:5]}"
            f"{'...' if len(missing) > 5 else ''}, unexpected {unexpected[:5]}"
            f"{'...' if len(unexpected) > 5 else ''}"
        )
    bad = [(k, tuple(state[k].shape), tuple(v.shape)) for k, v in expected.items()
           if tuple(state[k].shape) != tuple(v.shape)]
    if bad:
        k, found, want = bad[0]
        raise ValueError(f"{weights_file}: tensor {k!r} has shape {found}, the config expects {want}")
    policy.load_state_dict(state)
    policy.eval()
    return policy
