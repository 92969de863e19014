"""Settings of ``fpg-gym eval pusht``: the method rows, the test seeds and :class:`PushTEvalSettings` (no torch)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

__all__ = ["KEEP_OUT_CENTER", "KEEP_OUT_METHODS", "KEEP_OUT_RADIUS", "PUSHT_METHODS", "PUSHT_OBS_TYPES",
           "PUSHT_OBS_TYPE_CHOICES", "PUSHT_TEST_SEED_START", "PUSHT_VALIDATION_SEEDS", "KeepOutStudySettings",
           "PushTEvalSettings"]


#: row name -> (sampler method, blending)
PUSHT_METHODS: dict[str, tuple[str, str]] = {
    "none": ("none", "first"),
    "none+blend": ("none", "weighted"),
    "fpg-ops": ("fpg-ops", "weighted"),
    "fpg": ("fpg", "weighted"),
    "fpg-ops+first": ("fpg-ops", "first"),
}

PUSHT_TEST_SEED_START = 100_000

#: the ``obs_type`` values of ``fpg/PushT-v0`` (``fpg_gym.tasks.pusht.env.OBS_TYPES`` is this tuple)
PUSHT_OBS_TYPES: tuple[str, ...] = ("state", "keypoints", "environment_state_agent_pos", "pixels", "pixels_agent_pos")
#: what ``eval pusht --obs-type`` accepts: ``auto`` (derived from the checkpoint, see
#: :func:`fpg_gym.tasks.pusht.obs_mapping.pusht_obs_mapping`) or one of the env's obs types
PUSHT_OBS_TYPE_CHOICES: tuple[str, ...] = ("auto", *PUSHT_OBS_TYPES)


@dataclass
class PushTEvalSettings:
    """Settings of ``eval pusht`` (defaults: the documented protocol)."""

    checkpoint: str = "builtin:pusht"
    episodes: int = 50
    seed_start: int = PUSHT_TEST_SEED_START
    methods: tuple[str, ...] = ("none", "fpg-ops", "fpg")
    num_candidates: int = 4
    num_inference_steps: int | None = None  # None: the checkpoint's own default, else 10
    scheduler: str = "ddpm"
    max_episode_steps: int = 300
    num_envs: int = 10
    sampler_seed: int = 0
    video_size: int = 192
    backend: str = "local"  # "processes" (local workers) or "ray": split the episodes across processes
    ray_address: str | None = None
    workers: int | None = None  # backend "processes": worker processes (default min(num_envs, cores))
    obs_type: str = "auto"  # the env's obs_type, or "auto": derived from the checkpoint's inputs

    def __post_init__(self) -> None:
        unknown = [m for m in self.methods if m not in PUSHT_METHODS]
        if unknown:
            raise ValueError(f"unknown methods {unknown}; expected some of {sorted(PUSHT_METHODS)}")
        if self.obs_type not in PUSHT_OBS_TYPE_CHOICES:
            raise ValueError(f"obs_type must be one of {list(PUSHT_OBS_TYPE_CHOICES)}, got {self.obs_type!r}")
        if self.episodes < 1 or self.num_envs < 1:
            raise ValueError(f"episodes and num_envs must be >= 1, got {self.episodes}, {self.num_envs}")


#: ``fpg/PushTKeepOut-v0``'s default keep-out disc (pixels): below the goal T, leaving the goal pose free
KEEP_OUT_CENTER: tuple[float, float] = (256.0, 416.0)
KEEP_OUT_RADIUS: float = 56.0

#: study row -> sampler method (every row but "none" adds the keep-out loss)
KEEP_OUT_METHODS: dict[str, str] = {"none": "none", "tg": "tg", "fpg-ops+tg": "fpg-ops", "fpg+tg": "fpg"}
#: PushT's validation reset seeds (docs/seeds.md): choices are made here, never on the test seeds 100,000+
PUSHT_VALIDATION_SEEDS: tuple[int, int] = (50_000, 99_999)


@dataclass
class KeepOutStudySettings:
    """Settings of ``fpg-gym study guidance --env pusht`` (:mod:`fpg_gym.tasks.pusht.study`).

    ``gammas`` are stable-step lengths in pixels per reverse step; ``margin`` and ``temperature`` are the
    loss's (pixels; the pusher's radius is 15 px, so a margin of 15 asks its target to keep the whole disc of
    the pusher out). The seeds must be validation seeds (:data:`PUSHT_VALIDATION_SEEDS`).
    """

    checkpoint: str = "builtin:pusht"
    episodes: int = 50
    seed_start: int = PUSHT_VALIDATION_SEEDS[0]
    methods: tuple[str, ...] = ("tg", "fpg-ops+tg", "fpg+tg")
    gammas: tuple[float, ...] = (2.0, 4.0, 8.0, 16.0, 32.0)
    baseline: bool = True
    keep_out_center: tuple[float, float] = KEEP_OUT_CENTER
    keep_out_radius: float = KEEP_OUT_RADIUS
    margin: float = 15.0
    temperature: float = 4.0
    guidance_substep: float = 2.0  # the stable step's longest inner step, pixels (FPGConfig.guidance_substep)
    num_candidates: int = 4
    num_inference_steps: int = 4  # the PushT table's condition (docs/pusht_results.md)
    scheduler: str = "ddpm"
    max_episode_steps: int = 300
    num_envs: int = 10
    sampler_seed: int = 0
    sampler_overrides: dict[str, Any] = field(default_factory=dict)
    seed_range: str = "validation"  # "validation" (choose gamma) or "test" (report once, one gamma)

    def __post_init__(self) -> None:
        if self.seed_range not in ("validation", "test"):
            raise ValueError(f"seed_range must be 'validation' or 'test', got {self.seed_range!r}")
        bad = [m for m in self.methods if m not in KEEP_OUT_METHODS or m == "none"]
        if bad or not self.methods:
            raise ValueError(f"methods must be guided rows, some of {[m for m in KEEP_OUT_METHODS if m != 'none']}; "
                             f"got {list(self.methods)}")
        if not self.gammas or any(not (isinstance(g, (int, float)) and 0 < g < math.inf) for g in self.gammas):
            raise ValueError(f"gammas must be finite numbers > 0 (pixels per reverse step), got {list(self.gammas)}")
        if self.episodes < 1 or self.num_envs < 1 or self.max_episode_steps < 1:
            raise ValueError(f"episodes, num_envs and max_episode_steps must be >= 1, got {self.episodes}, "
                             f"{self.num_envs}, {self.max_episode_steps}")
        last = self.seed_start + self.episodes - 1
        if self.seed_range == "test":
            if self.seed_start < PUSHT_TEST_SEED_START:
                raise ValueError(f"a test run takes PushT test seeds {PUSHT_TEST_SEED_START}+, got "
                                 f"{self.seed_start}..{last}")
            if len(self.gammas) != 1:
                raise ValueError(f"a test run reports one gamma, the one the validation study chose; got "
                                 f"{list(self.gammas)}")
        elif self.seed_start < PUSHT_VALIDATION_SEEDS[0] or last > PUSHT_VALIDATION_SEEDS[1]:
            raise ValueError(f"the study chooses gamma: its seeds must be PushT validation seeds "
                             f"{PUSHT_VALIDATION_SEEDS[0]}..{PUSHT_VALIDATION_SEEDS[1]}, got {self.seed_start}..{last}")
        if self.margin < 0 or self.temperature <= 0 or self.guidance_substep <= 0:
            raise ValueError(f"need margin >= 0, temperature > 0 and guidance_substep > 0, got {self.margin}, "
                             f"{self.temperature}, {self.guidance_substep}")
