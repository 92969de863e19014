"""Settings of the Maze2D table (``fpg-gym eval maze2d``): the method rows and :class:`EvalSettings`.

Kept apart from :mod:`fpg_gym.tasks.maze2d.protocol` and free of torch, so the command line reads
its defaults without loading the models.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from fpg_gym.wrappers import FPGConfig

__all__ = ["EVAL_SEED_START", "METHOD_SPECS", "TRAIN_SEED_START", "EvalSettings"]

#: First map seed of training data.
TRAIN_SEED_START = 0
#: First map seed of evaluation maps (by convention disjoint from training seeds).
EVAL_SEED_START = 1_000_000


METHOD_SPECS: dict[str, tuple[str, bool]] = {
    "none": ("none", False),
    "fpg": ("fpg", False),
    "fpg-ops": ("fpg-ops", False),
    "tg": ("tg", True),
    "fpg-ops+tg": ("fpg-ops", True),
    "fpg+tg": ("fpg", True),
    "fpg-fd": ("fpg-fd", False),
    "fpg-fd+tg": ("fpg-fd", True),
}


@dataclass
class EvalSettings:
    checkpoint: str = "builtin:maze2d"
    n_maps: int = 200
    map_seed_start: int | None = None
    map_style: str = "mixed"
    protocols: tuple[str, ...] = ("open_loop", "closed_loop")
    methods: tuple[str, ...] = ("none", "fpg", "fpg-ops", "tg", "fpg-ops+tg")
    closed_loop_maps: int = 50
    seed: int = 0
    batch_maps: int = 8
    # TSDF guidance: gamma is the paper's; the guidance point (after the denoising update, the
    # paper's Maze2D text) and 3 subsamples per segment were chosen on validation maps
    # 900000-900031 (see docs/maze2d_results.md); Algorithm 1's literal setting is
    # guidance_point="a_t", subsamples=0
    gamma: float = 0.05
    guidance_point: str = "a_prev"
    margin: float = 0.05
    temperature: float = 0.02
    subsamples: int = 3
    collision_clearance: float = 0.0
    goal_tolerance: float = 0.05
    max_episode_steps: int = 256
    drift_maps: int = 16
    cosine_maps: int = 4
    sampler: FPGConfig | None = None
    backend: str = "local"  # closed loop: "processes" (local workers) or "ray" split the maps across processes
    ray_address: str | None = None
    workers: int | None = None  # backend "processes": worker processes (default min(num_envs, cores))

    def __post_init__(self) -> None:
        unknown = [m for m in self.methods if m not in METHOD_SPECS]
        if unknown:
            raise ValueError(f"unknown methods {unknown}; expected some of {sorted(METHOD_SPECS)}")
        bad = [p for p in self.protocols if p not in ("open_loop", "closed_loop")]
        if bad:
            raise ValueError(f"unknown protocols {bad}; expected 'open_loop' and/or 'closed_loop'")
        if self.n_maps < 1 or self.closed_loop_maps < 0:
            raise ValueError(f"need n_maps >= 1 and closed_loop_maps >= 0, got {self.n_maps}, {self.closed_loop_maps}")
        if self.map_seed_start is None:
            self.map_seed_start = EVAL_SEED_START
