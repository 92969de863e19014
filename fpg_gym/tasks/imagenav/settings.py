"""Settings of ``fpg-gym eval imagenav`` and ``eval imagenav-uncertainty`` (no torch, no pybullet).

The method rows (:data:`IMAGENAV_METHODS`), :class:`ImageNavEvalSettings` and :class:`UncertaintySettings`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

__all__ = ["ABLATION_METHODS", "IMAGENAV_METHODS", "PERTURBATIONS", "TABLE_METHODS", "ImageNavEvalSettings",
           "UncertaintySettings"]

PERTURBATIONS = ("noise", "occlusion", "wrong_goal")

#: row name -> (policy, sampler method, blending). ``policy`` is "diffusion", "regression" or "expert".
IMAGENAV_METHODS: dict[str, tuple[str, str, str]] = {
    "expert": ("expert", "", ""),
    "vint": ("regression", "", ""),
    "nomad": ("diffusion", "none", "random"),
    "nomad+fpg": ("diffusion", "fpg-ops", "random"),
    "nomad+blend": ("diffusion", "none", "weighted"),
    "full": ("diffusion", "fpg-ops", "weighted"),
    "nomad+randblend": ("diffusion", "none", "random-weights"),
    "nomad+fpg+randblend": ("diffusion", "fpg-ops", "random-weights"),
    "nomad+tg": ("diffusion", "tg", "random"),
}
TABLE_METHODS = ("vint", "nomad", "nomad+fpg", "nomad+blend", "full")
#: FPG yes/no x blending no (random pick) / yes (TFDS) / random weights.
ABLATION_METHODS = ("nomad", "nomad+blend", "nomad+randblend", "nomad+fpg", "full", "nomad+fpg+randblend")


@dataclass
class ImageNavEvalSettings:
    """Settings of ``fpg-gym eval imagenav`` (defaults: the documented protocol)."""

    checkpoint: str = "builtin:imagenav"
    regression_checkpoint: str = "builtin:imagenav_vint"
    routes: tuple[str, ...] | None = None  # None: the whole suite
    repeats: int = 10
    methods: tuple[str, ...] = ("expert", *TABLE_METHODS, "nomad+randblend", "nomad+fpg+randblend")
    num_candidates: int = 4  # the paper's K (its hyperparameter table); NoMaD samples 8
    num_inference_steps: int = 4
    scheduler: str = "ddim"
    gamma: float = 0.5
    clearance_margin: float = 0.35
    clearance_weight: float = 1.0
    detour_weight: float = 0.5
    localization: str = "learned"
    max_episode_steps: int = 300
    seed_start: int = 0
    num_envs: int = 1
    backend: str = "local"
    workers: int | None = None
    sampler_overrides: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        unknown = [m for m in self.methods if m not in IMAGENAV_METHODS]
        if unknown:
            raise ValueError(f"unknown methods {unknown}; expected some of {sorted(IMAGENAV_METHODS)}")
        if self.localization not in ("learned", "oracle"):
            raise ValueError(f"localization must be 'learned' or 'oracle', got {self.localization!r}")
        if self.repeats < 1 or self.num_envs < 1 or self.max_episode_steps < 1:
            raise ValueError(f"repeats, num_envs and max_episode_steps must be >= 1, got {self.repeats}, "
                             f"{self.num_envs}, {self.max_episode_steps}")
        if self.routes is not None:
            from fpg_gym.tasks.imagenav.routes import list_routes

            bad = [r for r in self.routes if r not in list_routes()]
            if bad:
                raise ValueError(f"unknown routes {bad}; the suite has {list_routes()}")

    def route_ids(self) -> list[str]:
        from fpg_gym.tasks.imagenav.routes import list_routes

        return list(self.routes) if self.routes is not None else list_routes()


@dataclass
class UncertaintySettings:
    """Settings of :func:`run_uncertainty_study`."""

    checkpoint: str = "builtin:imagenav"
    routes: tuple[str, ...] = ("open-0-0", "open-1-1", "indoor-0-0", "indoor-2-1", "indoor-4-0")
    perturbations: tuple[str, ...] = PERTURBATIONS
    window: tuple[int, int] = (15, 35)
    max_steps: int = 120
    num_candidates: int = 8
    num_inference_steps: int = 4
    seed: int = 0
