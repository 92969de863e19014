"""Denoiser adapters, native diffusion policies and checkpoint loading (``fpg_gym.policies``)."""

from fpg_gym.policies.adapter import DiffusionPolicyAdapter, Inpainting, make_scheduler
from fpg_gym.policies.loading import load_policy
from fpg_gym.policies.maze2d import Maze2DPlanner, Maze2DPolicyConfig, pursue_waypoints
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
    "load_native",
    "load_policy",
    "make_scheduler",
    "pursue_waypoints",
    "register_policy_kind",
]
