"""Settings of the Maze2D table (``fpg-gym eval maze2d``) and of the guidance-strength study
(``fpg-gym study guidance --env maze2d``): the method rows, :class:`EvalSettings` and
:class:`GuidanceStudySettings`.

Kept apart from :mod:`fpg_gym.tasks.maze2d.protocol` and :mod:`fpg_gym.tasks.maze2d.study` and free
of torch, so the command line reads its defaults without loading the models.

Map seeds (``docs/seeds.md``):

* training data: from :data:`TRAIN_SEED_START` (the shipped checkpoint: 0-19,999);
* validation, where every choice is made (architecture, checkpoint, gamma, margins):
  :data:`VALIDATION_SEED_START` up to (not including) :data:`VALIDATION_SEED_END`;
* :data:`RETIRED_TEST_SEEDS`, 1,000,000-1,999,999: the first published test range. Settings were chosen
  while looking at it, so it is no longer a test set; the previous checkpoint's tables in
  ``docs/results/history/`` were measured there;
* test, reported once per checkpoint and never used for a choice: from :data:`EVAL_SEED_START`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from fpg_gym.wrappers import FPGConfig

__all__ = ["DEMO_CLOSED_LOOP_METHODS", "DEMO_METHODS", "EVAL_SEED_START", "GUIDED_METHODS", "METHOD_SPECS",
           "RETIRED_TEST_SEEDS", "TRAIN_SEED_START", "VALIDATION_SEED_END", "VALIDATION_SEED_START",
           "EvalSettings", "GuidanceStudySettings"]

#: First map seed of training data.
TRAIN_SEED_START = 0
#: First map seed of the validation maps, where settings such as gamma are chosen: disjoint from the
#: training seeds (0-19,999 for the shipped checkpoint) and below the test seeds.
VALIDATION_SEED_START = 900_000
#: End (exclusive) of the validation map seeds.
VALIDATION_SEED_END = 1_000_000
#: The first published test range (start, end exclusive), retired: architecture and SB3 settings were
#: chosen while looking at it. Neither a test nor a validation range for new work.
RETIRED_TEST_SEEDS = (1_000_000, 2_000_000)
#: First map seed of evaluation (test) maps: never used for a choice (disjoint from all of the above).
EVAL_SEED_START = 2_000_000


METHOD_SPECS: dict[str, tuple[str, bool]] = {
    "none": ("none", False),
    "fpg": ("fpg", False),
    "fpg-ops": ("fpg-ops", False),
    "tg": ("tg", True),
    "fpg-ops+tg": ("fpg-ops", True),
    "fpg+tg": ("fpg", True),
    "fpg-fd": ("fpg-fd", False),
    "fpg-fd+tg": ("fpg-fd", True),
    "fpg-paper": ("fpg-paper", False),  # the paper's literal one-probe VJP-Fisher normal
    "fpg-paper+tg": ("fpg-paper", True),
}
#: The demo's rows: the table's, with the paper's one-probe normal for the noise-projection row (what ``fpg`` was
#: before the exact normal became its default; the exact one costs ~95 forward passes per step on builtin:maze2d).
DEMO_METHODS: tuple[str, ...] = ("none", "fpg-paper", "fpg-ops", "tg", "fpg-ops+tg")
#: The demo's closed-loop rows: without ``fpg-paper``, whose double back-propagation at every step of every replan
#: cost more than the other four closed-loop rows together (``eval maze2d`` runs it in closed loop too).
DEMO_CLOSED_LOOP_METHODS: tuple[str, ...] = ("none", "fpg-ops", "tg", "fpg-ops+tg")
#: The rows with a TSDF guidance loss (the ones gamma acts on).
GUIDED_METHODS = tuple(m for m, (_, guided) in METHOD_SPECS.items() if guided)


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
    # the step rule (FPGConfig.guidance_step): "paper" keeps the published tables; "stable" is the
    # trust-region step on the Tweedie estimate (gamma in workspace units), see docs/sampler.md
    guidance_step: str = "paper"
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


@dataclass
class GuidanceStudySettings:
    """``fpg-gym study guidance --env maze2d``: gamma swept per method and step rule, on validation maps.

    ``gammas`` are the stable rule's step lengths (workspace units: the map spans ``[-1, 1]^2``);
    ``paper_gammas`` the paper-literal rule's scales (Algorithm 1's ``gamma``; the issue's sweep).
    The paper-literal rows use the published table's loss point (``guidance_point``); the stable
    rule always evaluates the loss on the Tweedie estimate. The map seeds must lie in the validation
    range ``[VALIDATION_SEED_START, VALIDATION_SEED_END)``: the study is where gamma gets chosen.
    """

    checkpoint: str = "builtin:maze2d"
    n_maps: int = 64
    map_seed_start: int = VALIDATION_SEED_START
    map_style: str = "mixed"
    methods: tuple[str, ...] = ("tg", "fpg-ops+tg", "fpg+tg")
    steps: tuple[str, ...] = ("stable", "paper")
    gammas: tuple[float, ...] = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0)
    paper_gammas: tuple[float, ...] = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)
    baseline: bool = True  # the unguided row ("none"), once
    closed_loop_maps: int = 0  # > 0: the closed loop too, on the first maps of the same range
    drift_maps: int = 8  # maps for the measured Fisher drift per row (0: off)
    seed: int = 0
    batch_maps: int = 16
    guidance_point: str = EvalSettings.guidance_point
    margin: float = EvalSettings.margin
    temperature: float = EvalSettings.temperature
    subsamples: int = EvalSettings.subsamples

    def __post_init__(self) -> None:
        bad = [m for m in self.methods if m not in GUIDED_METHODS]
        if bad or not self.methods:
            raise ValueError(f"the study sweeps guided rows only; got {list(self.methods)}, expected some of "
                             f"{list(GUIDED_METHODS)}")
        if not self.steps or any(s not in ("stable", "paper") for s in self.steps):
            raise ValueError(f"steps must be 'stable' and/or 'paper', got {list(self.steps)}")
        for name in ("gammas", "paper_gammas"):
            values = getattr(self, name)
            if any(not (isinstance(g, (int, float)) and 0 < g < float("inf")) for g in values):
                raise ValueError(f"{name} must be finite numbers > 0, got {list(values)}")
        if self.n_maps < 1 or self.closed_loop_maps < 0 or self.drift_maps < 0:
            raise ValueError(f"need n_maps >= 1, closed_loop_maps >= 0 and drift_maps >= 0, got "
                             f"{self.n_maps}, {self.closed_loop_maps}, {self.drift_maps}")
        last = self.map_seed_start + max(self.n_maps, self.closed_loop_maps) - 1
        if self.map_seed_start < VALIDATION_SEED_START or last >= VALIDATION_SEED_END:
            raise ValueError(f"the study chooses gamma, so its maps must be validation maps, seeds in "
                             f"[{VALIDATION_SEED_START}, {VALIDATION_SEED_END}); got {self.map_seed_start}..{last}")

    def gammas_for(self, step: str) -> tuple[float, ...]:
        return tuple(self.gammas if step == "stable" else self.paper_gammas)
