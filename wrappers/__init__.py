"""Guided sampling (FPG, FPG-OPS, TG), Fisher tools, guidance losses, blending and the agent.

Installed as ``fpg_gym.wrappers``.
"""

from fpg_gym.wrappers.agent import Decision, FPGPolicyWrapper
from fpg_gym.wrappers.blending import (
    BLEND_MODES,
    BlendResult,
    blend,
    blend_weights,
    cluster_typicality,
)
from fpg_gym.wrappers.guidance import (
    GoalReachingLoss,
    GuidanceContext,
    GuidanceLoss,
    KeepOutLoss,
    PathLengthLoss,
    SmoothnessLoss,
    SumLoss,
    TSDFBarrierLoss,
    TSDFGuidance,
    bilinear_sample,
)
from fpg_gym.wrappers.sampler import (
    FPG_METHODS,
    METHODS,
    NORMALS,
    ChainFDSResult,
    FPGConfig,
    GuidedSampler,
    SampleResult,
    chain_fds,
    full_chain_weights,
    tfds_weights,
    truncation_bound,
)

__all__ = [
    "BLEND_MODES",
    "FPG_METHODS",
    "METHODS",
    "NORMALS",
    "BlendResult",
    "ChainFDSResult",
    "Decision",
    "FPGConfig",
    "FPGPolicyWrapper",
    "GoalReachingLoss",
    "GuidanceContext",
    "GuidanceLoss",
    "GuidedSampler",
    "KeepOutLoss",
    "PathLengthLoss",
    "SampleResult",
    "SmoothnessLoss",
    "SumLoss",
    "TSDFBarrierLoss",
    "TSDFGuidance",
    "bilinear_sample",
    "blend",
    "blend_weights",
    "chain_fds",
    "cluster_typicality",
    "full_chain_weights",
    "tfds_weights",
    "truncation_bound",
]
