"""Denoiser adapters, native diffusion policies and checkpoint loading (``fpg_gym.policies``).

``Maze2DPlanner``, ``Maze2DPolicyConfig`` and ``pursue_waypoints`` moved to
:mod:`fpg_gym.tasks.maze2d.policy`; importing them from here still works for one release.
"""

from importlib import import_module
from typing import Any

from fpg_gym.policies.adapter import DiffusionPolicyAdapter, Inpainting, make_scheduler
from fpg_gym.policies.loading import checkpoint_sha256, load_policy
from fpg_gym.policies.native import (
    AffineNormalizer,
    LowdimDiffusionPolicy,
    LowdimPolicyConfig,
    NativePolicy,
    load_native,
    register_policy_kind,
)
from fpg_gym.policies.unet1d import ConditionalUnet1D, UNet1DConfig

__all__ = [
    "AffineNormalizer",
    "ConditionalUnet1D",
    "DiffusionPolicyAdapter",
    "Inpainting",
    "LowdimDiffusionPolicy",
    "LowdimPolicyConfig",
    "Maze2DPlanner",
    "Maze2DPolicyConfig",
    "NativePolicy",
    "UNet1DConfig",
    "checkpoint_sha256",
    "load_native",
    "load_policy",
    "make_scheduler",
    "pursue_waypoints",
    "register_policy_kind",
]

_MOVED = {name: "fpg_gym.tasks.maze2d.policy" for name in ("Maze2DPlanner", "Maze2DPolicyConfig", "pursue_waypoints")}


def __getattr__(name: str) -> Any:
    # re-export shims of names that moved up into the tasks (imported lazily: this layer imports no task)
    if name in _MOVED:
        return getattr(import_module(_MOVED[name]), name)
    raise AttributeError(f"module 'fpg_gym.policies' has no attribute {name!r}")
