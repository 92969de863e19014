"""Settings of ``fpg-gym eval pusht``: the method rows, the test seeds and :class:`PushTEvalSettings` (no torch)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["PUSHT_METHODS", "PUSHT_OBS_TYPES", "PUSHT_OBS_TYPE_CHOICES", "PUSHT_TEST_SEED_START", "PushTEvalSettings"]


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
