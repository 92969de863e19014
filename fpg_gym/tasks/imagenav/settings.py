"""Settings of ``fpg-gym eval imagenav``, ``eval imagenav-uncertainty`` and ``study guidance --env imagenav``
(no torch, no pybullet).

The method rows (:data:`IMAGENAV_METHODS`), :class:`ImageNavEvalSettings`, :class:`UncertaintySettings` and
:class:`ClearanceStudySettings`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

__all__ = ["ABLATION_METHODS", "CLEARANCE_METHODS", "IMAGENAV_METHODS", "PERTURBATIONS", "TABLE_METHODS",
           "ClearanceStudySettings", "ImageNavEvalSettings", "UncertaintySettings"]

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
    "nomad+fpg-exact": ("diffusion", "fpg", "random"),
}
TABLE_METHODS = ("vint", "nomad", "nomad+fpg", "nomad+blend", "full")
#: where NoMaD-style DDIM-4 visits the 10 training timesteps: "trailing" (9, 7, 4, 1), chosen on the validation
#: routes over diffusers' default "leading" (6, 4, 2, 0), which never visits the noisiest levels
#: (docs/policies_imagenav.md, "Probe: where DDIM-4 starts"; docs/sampler.md)
TIMESTEP_SPACING = "trailing"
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
    timestep_spacing: str = TIMESTEP_SPACING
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
        _check_spacing(self.timestep_spacing)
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
    timestep_spacing: str = TIMESTEP_SPACING
    seed: int = 0

    def __post_init__(self) -> None:
        _check_spacing(self.timestep_spacing)


#: clearance-study row -> the ``eval imagenav`` row it runs (random pick among the K candidates, NoMaD's rule)
CLEARANCE_METHODS: dict[str, str] = {"none": "nomad", "tg": "nomad+tg", "fpg-ops+tg": "nomad+fpg",
                                     "fpg+tg": "nomad+fpg-exact"}


@dataclass
class ClearanceStudySettings:
    """Settings of ``fpg-gym study guidance --env imagenav`` (:mod:`fpg_gym.tasks.imagenav.guidance_study`).

    ``gammas`` are stable-step lengths in metres per reverse step (the furthest waypoint of the Tweedie estimate;
    :mod:`fpg_gym.wrappers.guidance_step`); the losses are the table's (depth clearance + path efficiency, the
    ``clearance_*`` and ``detour_weight`` fields). ``seed_range="validation"`` (the sweep that chooses gamma) runs
    the validation routes ``val-0 .. val-{routes - 1}``; ``"test"`` (the report, once) runs the route suite and
    takes exactly one gamma, so nothing can be chosen on it.
    """

    checkpoint: str = "builtin:imagenav"
    methods: tuple[str, ...] = ("tg", "fpg-ops+tg")
    gammas: tuple[float, ...] = (0.03, 0.1, 0.3)
    baseline: bool = True
    seed_range: str = "validation"  # "validation" (choose gamma) or "test" (the route suite, one gamma)
    routes: int = 16  # validation routes (seed_range "validation")
    repeats: int = 1
    num_candidates: int = 4
    num_inference_steps: int = 4
    scheduler: str = "ddim"
    timestep_spacing: str = TIMESTEP_SPACING
    clearance_margin: float = 0.35
    clearance_weight: float = 1.0
    detour_weight: float = 0.5
    guidance_substep: float = 0.02  # the stable step's longest inner step, metres (FPGConfig.guidance_substep)
    localization: str = "learned"
    max_episode_steps: int = 300
    seed_start: int = 0
    num_envs: int = 2
    backend: str = "processes"
    workers: int | None = None

    def __post_init__(self) -> None:
        _check_spacing(self.timestep_spacing)
        if self.seed_range not in ("validation", "test"):
            raise ValueError(f"seed_range must be 'validation' or 'test', got {self.seed_range!r}")
        bad = [m for m in self.methods if m not in CLEARANCE_METHODS or m == "none"]
        if bad or not self.methods:
            raise ValueError(f"methods must be guided rows, some of {[m for m in CLEARANCE_METHODS if m != 'none']}; "
                             f"got {list(self.methods)}")
        if not self.gammas or any(isinstance(g, bool) or not isinstance(g, (int, float)) or not 0 < g < float("inf")
                                  for g in self.gammas):
            raise ValueError(f"gammas must be finite numbers > 0 (metres per reverse step), got {list(self.gammas)}")
        if self.seed_range == "test" and len(self.gammas) != 1:
            raise ValueError(f"a test run reports one gamma, the one the validation study chose; got "
                             f"{list(self.gammas)}")
        for name in ("routes", "repeats", "num_candidates", "num_inference_steps", "max_episode_steps", "num_envs"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if self.guidance_substep <= 0 or self.clearance_margin < 0:
            raise ValueError(f"need guidance_substep > 0 and clearance_margin >= 0, got {self.guidance_substep}, "
                             f"{self.clearance_margin}")

    def eval_settings(self, methods: tuple[str, ...], gamma: float) -> ImageNavEvalSettings:
        """The ``eval imagenav`` settings of the rows ``methods`` (study names) at ``gamma``."""
        return ImageNavEvalSettings(
            checkpoint=self.checkpoint, route_set="suite" if self.seed_range == "test" else "validation",
            validation_routes=self.routes, repeats=self.repeats, methods=tuple(CLEARANCE_METHODS[m] for m in methods),
            num_candidates=self.num_candidates, num_inference_steps=self.num_inference_steps,
            scheduler=self.scheduler, timestep_spacing=self.timestep_spacing, gamma=gamma,
            clearance_margin=self.clearance_margin,
            clearance_weight=self.clearance_weight, detour_weight=self.detour_weight, localization=self.localization,
            max_episode_steps=self.max_episode_steps, seed_start=self.seed_start, num_envs=self.num_envs,
            backend=self.backend, workers=self.workers,
            sampler_overrides={"guidance_step": "stable", "guidance_substep": self.guidance_substep})


#: ``fpg_gym.policies.adapter.TIMESTEP_SPACINGS``, here without importing torch (the CLI builds these settings for
#: its help; tested equal)
TIMESTEP_SPACINGS = ("leading", "trailing", "linspace")


def _check_spacing(spacing: str) -> None:
    if spacing not in TIMESTEP_SPACINGS:
        raise ValueError(f"timestep_spacing must be one of {TIMESTEP_SPACINGS}, got {spacing!r}")
