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
    routes: tuple[str, ...] | None = None  # None: every route of route_set
    route_set: str = "suite"  # "suite" (the test routes) or "validation" (val-0 .. val-{validation_routes - 1})
    validation_routes: int = 16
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
        if self.route_set not in ("suite", "validation"):
            raise ValueError(f"route_set must be 'suite' or 'validation', got {self.route_set!r}")
        if isinstance(self.validation_routes, bool) or not isinstance(self.validation_routes, int) \
                or self.validation_routes < 1:
            raise ValueError(f"validation_routes must be an integer >= 1, got {self.validation_routes!r}")
        if self.routes is not None:
            from fpg_gym.tasks.imagenav.routes import get_route

            bad = []
            for route in self.routes:
                try:
                    get_route(route)
                except ValueError:
                    bad.append(route)
            if bad:
                from fpg_gym.tasks.imagenav.routes import list_routes

                raise ValueError(f"unknown routes {bad}; expected suite ids {list_routes()} or validation ids "
                                 f"'val-0', 'val-1', ...")

    def route_ids(self) -> list[str]:
        from fpg_gym.tasks.imagenav.routes import list_routes, list_validation_routes

        if self.routes is not None:
            return list(self.routes)
        return list_routes() if self.route_set == "suite" else list_validation_routes(self.validation_routes)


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
