"""Settings of ``fpg-gym eval pusht``: the method rows, the test seeds and :class:`PushTEvalSettings` (no torch)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["PUSHT_METHODS", "PUSHT_TEST_SEED_START", "PushTEvalSettings"]


#: row name -> (sampler method, blending)
PUSHT_METHODS: dict[str, tuple[str, str]] = {
    "none": ("none", "first"),
    "none+blend": ("none", "weighted"),
    "fpg-ops": ("fpg-ops", "weighted"),
    "fpg": ("fpg", "weighted"),
    "fpg-ops+first": ("fpg-ops", "first"),
}

PUSHT_TEST_SEED_START = 100_000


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

    def __post_init__(self) -> None:
        unknown = [m for m in self.methods if m not in PUSHT_METHODS]
        if unknown:
            raise ValueError(f"unknown methods {unknown}; expected some of {sorted(PUSHT_METHODS)}")
        if self.episodes < 1 or self.num_envs < 1:
            raise ValueError(f"episodes and num_envs must be >= 1, got {self.episodes}, {self.num_envs}")
