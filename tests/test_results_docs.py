"""Every measured figure in the results pages matches the JSON it was copied from (``docs/results/*.json``).

The numbers in ``README.md`` and ``docs/*.md`` are copied by hand from the JSON that the commands beside
them write. This file re-derives them from the JSON:

* **Tables.** For each markdown table of a results page, a renderer below prints the table from its JSON
  with the page's column formats; the page must contain the printed block, line for line. (The project's
  own formatters, ``format_table`` & co., print plain-text console tables, not the pages' markdown, so
  the markdown renderers live here.)
* **Prose.** :data:`NUMBERS` is the table of (page, number as written, JSON file, path into the JSON,
  format): the JSON value, formatted, must equal the number as written, and the page must contain it in
  its context (``{}`` marks the number).

A re-run that changes a JSON value therefore fails here until the pages follow. The last tests perturb
loaded JSON values in memory and check that the checks catch it. No model runs: the test reads text files.

Numbers with no JSON behind them (training records, one-off speed measurements) are not checked here; the
last test only ties ``builtin:maze2d``'s model card to the shipped file (sha256, size).
"""

from __future__ import annotations

import copy
import functools
import hashlib
import json
import statistics
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"

Results = dict[str, Any]
Block = list[str]


# --------------------------------------------------------------------------------------------------------
# loading and paths


@functools.cache
def _load_results() -> Results:
    """Every JSON under docs/results, by its path relative to it (``history/<checkpoint>/...`` included)."""
    return {p.relative_to(RESULTS).as_posix(): json.loads(p.read_text(encoding="utf-8"))
            for p in sorted(RESULTS.rglob("*.json"))}


def load_results(*mutable: str) -> Results:
    """Every results JSON, by file name; the ``mutable`` ones are fresh copies that the caller may change."""
    results = dict(_load_results())
    for name in mutable:
        results[name] = copy.deepcopy(results[name])
    return results


@functools.cache
def page_text(page: str) -> str:
    return (ROOT / page).read_text(encoding="utf-8")


def _steps(path: str) -> list[str | int]:
    return [int(s) if s.isdigit() else s for s in path.split("/")] if path else []


def get(doc: Any, path: str) -> Any:
    """``path`` is ``/``-separated keys; integer steps index lists (``"0/methods/none/collision_rate"``)."""
    for step in _steps(path):
        doc = doc[str(step)] if isinstance(doc, dict) else doc[step]
    return doc


def put(doc: Any, path: str, value: Any) -> None:
    *head, last = _steps(path)
    parent = get(doc, "/".join(map(str, head)))
    parent[str(last) if isinstance(parent, dict) else last] = value


# --------------------------------------------------------------------------------------------------------
# formats: value -> the string the page writes


def fx(spec: str) -> Callable[[Any], str]:
    """``format(value, spec)``: ``fx(".3f")`` writes 0.445."""
    return lambda v: format(v, spec)


def pct(digits: int = 1, sign: str = "%") -> Callable[[float], str]:
    """A rate as a percentage: ``pct(1)`` writes 0.0351 as ``3.5%``."""
    return lambda v: f"{100 * v:.{digits}f}{sign}"


def minus(spec: str) -> Callable[[float], str]:
    """``format(value, spec)`` with a typographic minus (``−0.013``)."""
    return lambda v: format(v, spec).replace("-", "\u2212")


def word(v: int) -> str:
    return {2: "two", 3: "three", 4: "four", 5: "five", 6: "six", 7: "seven", 8: "eight"}.get(v, str(v))


def span(spec: str, sep: str = "-") -> Callable[[Sequence[float]], str]:
    """A range of values, both ends formatted with ``spec``; a single value when both ends print the same."""

    def f(values: Sequence[float]) -> str:
        lo, hi = format(min(values), spec), format(max(values), spec)
        return lo if lo == hi else f"{lo}{sep}{hi}"

    return f


def same(fmt: Callable[[Any], str]) -> Callable[[Sequence[Any]], str]:
    """One figure that stands for several values: they must all print the same."""

    def f(values: Sequence[Any]) -> str:
        printed = {fmt(v) for v in values}
        return printed.pop() if len(printed) == 1 else f"<differ: {sorted(printed)}>"

    return f


# --------------------------------------------------------------------------------------------------------
# prose numbers


@dataclass(frozen=True)
class Num:
    """One number in a page's prose.

    ``written`` is the number as the page writes it, ``json`` / ``path`` where it comes from, ``fmt`` how the
    value prints; ``context`` is the page text around it (``{}`` marks the number). A derived number (a
    ratio, a count, a range) names more inputs in ``more`` (``"file.json:path"``) and combines the values
    with ``derive(value, *more_values)`` before formatting.
    """

    page: str
    written: str
    json: str
    path: str
    fmt: Callable[[Any], str]
    context: str = "{}"
    derive: Callable[..., Any] | None = None
    more: tuple[str, ...] = field(default=())

    def inputs(self) -> list[tuple[str, str]]:
        return [(self.json, self.path)] + [tuple(ref.split(":", 1)) for ref in self.more]

    def value(self, results: Results) -> Any:
        values = [get(results[j], p) for j, p in self.inputs()]
        return self.derive(*values) if self.derive else values[0]

    def problems(self, results: Results) -> list[str]:
        out = []
        printed = self.fmt(self.value(results))
        if printed != self.written:
            out.append(f"{self.json}:{self.path} prints {printed!r}, the page writes {self.written!r}")
        if self.context.format(self.written) not in page_text(self.page):
            out.append(f"{self.page} does not contain {self.context.format(self.written)!r}")
        return out


def rel(a: float, b: float) -> float:
    """``a / b - 1``."""
    return a / b - 1


def short(a: float, b: float) -> float:
    """How much shorter ``a`` is than ``b`` (``1 - a / b``)."""
    return 1 - a / b


def count(rate: dict) -> int:
    """Successes behind a ``{'mean', 'n'}`` rate."""
    return round(rate["mean"] * rate["n"])


def n_of(rate: dict) -> str:
    """The count of successes, as the prose writes it."""
    return str(count(rate))


def lat(rows: list[dict], row: str, steps: int) -> float:
    """``total_ms`` of one row of ``bench_latency_imagenav.json``."""
    (hit,) = [r["total_ms"] for r in rows if r["row"] == row and r["steps"] == steps]
    return hit


def bench(rows: list[dict], model: str, method: str, steps: int, key: str = "total_ms") -> float:
    """``key`` of one row of ``bench_latency*.json``."""
    (hit,) = [r[key] for r in rows if (r["model"], r["method"], r["steps"]) == (model, method, steps)]
    return hit


V3 = "history/maze2d-v3/"  # the previous Maze2D planner's results (docs/history/*_v3.md)
MAZE_NOW = "maze2d_eval.json"  # the shipped planner: the open-loop table
MAZE_CL_NOW = "maze2d_eval_closed_loop.json"  # the closed-loop table, 50 maps
MAZE_STABLE_NOW = "maze2d_eval_stable.json"  # open loop, the stable step at the study's gamma
CHOICE = "maze2d_checkpoint_choice.json"
DIAG_V3 = V3 + "maze2d_diagnosis.json"
DIAG_NOW = "maze2d_diagnosis.json"
CL200_NOW = "maze2d_closed_loop_200.json"
MAZE_STABLE_EXACT_NOW = "maze2d_eval_stable_exact.json"  # + fpg+tg (exact normal), all 200 test maps
MAZE_CLUSTER_NOW = "maze2d_eval_stable_cluster.json"  # the stable table blended inside the heaviest cluster
MAZE_STABLE_EXACT50 = "maze2d_eval_stable_exact50.json"  # the same, an earlier run on the first 50 test maps
M2_NOW = "docs/maze2d_results.md"
V4 = "history/maze2d-v4/"  # the planner shipped before (v4): its results, kept as they were (docs/history/*_v4.md)
M2_V4 = "docs/history/maze2d_v4.md"
GS_V4 = "docs/history/guidance_study_v4.md"
MAZE_V4, MAZE_CL_V4, MAZE_STABLE_V4 = V4 + "maze2d_eval.json", V4 + "maze2d_eval_closed_loop.json", \
    V4 + "maze2d_eval_stable.json"
CHOICE_V4, DIAG_V4, CL200_V4 = V4 + "maze2d_checkpoint_choice.json", V4 + "maze2d_diagnosis.json", \
    V4 + "maze2d_closed_loop_200.json"
MAZE_STABLE_EXACT_V4, MAZE_STABLE_EXACT50_V4 = V4 + "maze2d_eval_stable_exact.json", \
    V4 + "maze2d_eval_stable_exact50.json"
SB3_V4, STUDY_V4, RESID_V4 = V4 + "sb3_comparison_maze2d.json", V4 + "maze2d_guidance_study_validation.json", \
    V4 + "maze2d_guidance_residuals.json"
FN_V4 = V4 + "fisher_normal.json"  # its maze2d entry is v4's (the other entries are the shipped checkpoints')
SB3_NOW = "sb3_comparison_maze2d.json"
STUDY_NOW = "maze2d_guidance_study_validation.json"
RESID_NOW = "maze2d_guidance_residuals.json"
GS_NOW = "docs/guidance_study.md"
MAZE = V3 + "maze2d_eval.json"  # [open_loop, closed_loop (50 maps)]
CL200 = V3 + "maze2d_closed_loop_200.json"
SB3 = V3 + "sb3_comparison_maze2d.json"
SAC = "sb3_sac_her_maze2d.json"  # train-sb3's long command: SAC + HER on the whole map
PUSHT = "pusht_eval.json"
PUSHT4 = "pusht_eval_steps4.json"  # the harder condition: 4 DDPM steps, test seeds
PUSHT_VAL = {steps: f"pusht_validation_steps{steps}.json" for steps in (10, 4, 2)}
PM_NOW = "pointmaze_eval.json"  # the shipped (v5) planner's rows (docs/pointmaze.md's first table)
PM = V3 + "pointmaze_eval.json"  # the same command with the v3 planner
PM_V4 = "history/maze2d-v4/pointmaze_eval.json"  # ... and with the v4 planner
NAV1 = "history/imagenav-v1/"  # the v1 ImageNav checkpoints' results (docs/history/imagenav_v1.md)
NAV = NAV1 + "imagenav_eval.json"
UNC = NAV1 + "imagenav_uncertainty.json"
NAV_DIAG_V1 = NAV1 + "imagenav_diagnosis.json"  # tools/diagnose_imagenav_policy.py on the v1 checkpoints
LAT = "bench_latency.json"
LATC = "bench_latency_contended.json"
NAVLAT = NAV1 + "bench_latency_imagenav.json"
RENDER = "bench_render_imagenav.json"
EVAL = "bench_eval.json"
ENV = "bench_env_maze2d.json"
PENV = "bench_env_pusht.json"  # our PushT env alone (main venv, pymunk 7)
PVS = "bench_env_pusht_vs_gym_pusht.json"  # beside gym-pusht 0.1.8 (scratch venv, pymunk 6)
LOADERS = "bench_loaders.json"

README = "README.md"
M2 = "docs/history/maze2d_v3.md"
PT = "docs/pusht_results.md"
IN = "docs/history/imagenav_v1.md"
PMD = "docs/pointmaze.md"
BM = "docs/benchmarks.md"
PTE = "docs/envs/pusht.md"
PI = "docs/policies_imagenav.md"
PTKO_VAL = "pusht_keep_out_study_validation.json"  # the keep-out sweep (validation seeds)
PTKO_TEST = "pusht_keep_out_study_test.json"  # its chosen gamma on the test seeds
PTKO_EXACT = "pusht_keep_out_study_test_exact.json"  # the exact-normal fpg+tg row at that gamma, the same seeds
NAV_CHOICE = "imagenav_checkpoint_choice.json"  # tools/choose_imagenav_checkpoint.py: step 18,000 vs 24,000
NAV_CHOICE_V3 = "imagenav_checkpoint_choice_v3.json"  # the v3 data probe: the shipped NoMaD-style one vs v3's
VINT_CHOICE_V3 = "imagenav_vint_choice_v3.json"  # ... and the ViNT-style baseline (--method vint)
NAV_V3_TRAIN = "imagenav_v3_probe_training.json"  # the v3 probe's collection and training summaries
NAV_CHOICE_V4 = "imagenav_checkpoint_choice_v4.json"  # the v4 probe (goal never hidden) against the shipped one
NAV_V4_TRAIN = "imagenav_v4_probe_training.json"  # ... and its training summary
NAV_CHOICE_V5 = "imagenav_checkpoint_choice_v5.json"  # the v5 probe (the U-Net predicts the clean chunk)
NAV_V5_TRAIN = "imagenav_v5_probe_training.json"  # ... its training summary
NAV_V5_NOMAD = "imagenav_eval_v5_nomad.json"  # the chosen v5 candidate's unguided row on the route suite (test)
NAV_V5_FULL = "imagenav_eval_v5_full.json"  # ... and its full row (FPG-OPS guidance, TFDS blending)
NAV_DIAG_V4 = "imagenav_diagnosis_v4.json"  # offline errors of v4's and v5's step 12,000 on the held-out frames
NAV_DIAG_V5 = "imagenav_diagnosis_v5.json"
#: (row, minus row) pairs of the paired ablation table of the step-18,000 page (docs/history/imagenav_v2_step18000.md)
NAV18_ABL_PAIRS = (("nomad+blend", "nomad"), ("nomad+randblend", "nomad"), ("nomad+blend", "nomad+randblend"),
                   ("full", "nomad+fpg+randblend"), ("nomad+fpg+randblend", "nomad+fpg"))
#: ... and of docs/imagenav_results.md's: the table's guided rows against `nomad` first
NAV_ABL_PAIRS = (("nomad+fpg", "nomad"), ("full", "nomad"), ("full", "nomad+fpg"), *NAV18_ABL_PAIRS)
GSP = "docs/guidance_study_pusht.md"
#: the NoMaD-style checkpoint shipped before (v2, step 24,000): its results and pages, kept as they were
NAV2 = "history/imagenav-v2/"
NAV2_EVAL = NAV2 + "imagenav_eval.json"  # its ImageNav table
NAV2_UNC = NAV2 + "imagenav_uncertainty.json"  # the TFDS study
NAV2_LAT = NAV2 + "bench_latency_imagenav.json"
NAV2_DIAG = NAV2 + "imagenav_diagnosis.json"  # tools/diagnose_imagenav_policy.py
NAV2_CS_VAL = NAV2 + "imagenav_clearance_study_validation.json"  # the clearance sweep (validation routes)
NAV2_CS_TEST = NAV2 + "imagenav_clearance_study_test.json"  # its chosen gamma on the route suite
NAV2_STABLE = NAV2 + "imagenav_eval_stable.json"  # the full row with the stable step at the study's gamma
NAV2_ABL = NAV2 + "imagenav_ablation.json"  # the ablation rows, the same episodes as the table's
FN_NAV2 = NAV2 + "fisher_normal.json"  # its imagenav entry is v2's (the other entries as they were then)
IN2 = "docs/history/imagenav_v2.md"
GSN2 = "docs/history/guidance_study_imagenav_v2.md"
#: the shipped NoMaD-style checkpoint (v5) and the ViNT-style one (v3)
#: ... sampled with diffusers' leading DDIM spacing (6, 4, 2, 0), before the spacing probe: history
NAV5L = "history/imagenav-v5-leading/"
NAV5L_EVAL = NAV5L + "imagenav_eval.json"  # the ImageNav table
NAV5L_ABL = NAV5L + "imagenav_ablation.json"  # the ablation rows, the same episodes as the table's
NAV5L_UNC = NAV5L + "imagenav_uncertainty.json"  # the TFDS study
IN5L = "docs/history/imagenav_v5_leading.md"
#: ... sampled with trailing spacing (9, 7, 4, 1), chosen on the validation routes: the current tables
NAV_NOW = "imagenav_eval.json"  # the ImageNav table
NAV_ABL_NOW = "imagenav_ablation.json"  # the ablation rows, the same episodes as the table's
UNC_NOW = "imagenav_uncertainty.json"  # the TFDS study
UNC_PREV = "imagenav_uncertainty_previous_run.json"  # its previous run (same settings, an earlier machine)
UNC_ALL = "imagenav_uncertainty_all_routes.json"  # the same settings on all 19 routes, with the candidate-spread score
NAVLAT_EXACT = "bench_latency_imagenav_exact.json"  # the exact-normal row beside three of the table's
NAV_SPACING_CHOICE = "imagenav_sampler_choice_v5.json"  # leading vs trailing on the validation routes
NAV_DIAG_SPACING = "imagenav_diagnosis_v5_spacing.json"  # offline errors of the three samplers
#: v5's checkpoints along its 12,000-step schedule, offline on held-out and training frames (the v6 probe's reason)
NAV_DIAG_V5_STEPS = {step: f"imagenav_diagnosis_v5_step{step:06d}.json" for step in (6000, 9000, 12000)}
#: ... and the v6 run's (v5's run resumed on a 24,000-step schedule), then its choice on the validation routes
NAV_DIAG_V6_STEPS = {step: f"imagenav_diagnosis_v6_step{step:06d}.json" for step in (18000, 24000)}
NAV_CHOICE_V6 = "imagenav_checkpoint_choice_v6.json"
NAV_V6_TRAIN = "imagenav_v6_probe_training.json"  # the resumed run's summary and loss curve
_V6_OFF = "offline/{}/diffusion DDIM-4 trailing/{}/mean"
NAVLAT_NOW = "bench_latency_imagenav.json"
NAVCS_VAL = "imagenav_clearance_study_validation.json"  # the clearance sweep (validation routes)
NAVCS_TEST = "imagenav_clearance_study_test.json"  # its chosen gamma on the route suite
NAV_STABLE = "imagenav_eval_stable.json"  # the table's full row with the stable step at the study's gamma
#: the table's five rows at the command's default 10 repeats, in two runs on the same 190 episodes
NAV10_U, NAV10_G = "imagenav_eval_10repeats_unguided.json", "imagenav_eval_10repeats_guided.json"
NAV10_ORDER = ("expert", "vint", "nomad", "nomad+fpg", "full")
NAV_CONTACTS = {"vint": "imagenav_contacts_vint.json", "nomad": "imagenav_contacts_nomad.json"}
NAV10_ABL = "imagenav_ablation_10repeats.json"  # the ablation rows on the 10-repeat table's episodes
NAV10_TG = "imagenav_eval_10repeats_tg.json"  # the guidance without projection, the same episodes
#: the exact-normal row, run in three pieces (3, 3 and 4 repeats) and joined: the 10-repeat rows' episodes
NAV_EXACT_PIECES = ("imagenav_eval_fpg_exact.json", "imagenav_eval_fpg_exact_repeats_3_5.json",
                    "imagenav_eval_fpg_exact_repeats_6_9.json")
NAV_EXACT = "imagenav_eval_fpg_exact_10repeats.json"
EXACT_REPEATS = 10
NAV_VCHECK = "imagenav_eval_vint_machine_check.json"  # vint re-run at 3 repeats beside it: the machine reproduces
NAV_EXACT_PAIRS = (("nomad+fpg-exact", "nomad+fpg"), ("nomad+fpg-exact", "nomad+tg"), ("nomad+fpg-exact", "nomad"))
NAV_LOC = {"learned": "imagenav_localisation_learned_v5.json", "oracle": "imagenav_localisation_oracle_v5.json"}
NAV10_ABL_PAIRS = (("nomad+blend", "nomad"), ("nomad+randblend", "nomad"), ("nomad+blend", "nomad+randblend"),
                   ("full", "nomad+fpg+randblend"), ("nomad+fpg+randblend", "nomad+fpg"))
#: which 10-repeat JSON holds each row
NAV10_ROW = {"nomad": NAV10_U, "vint": NAV10_U, "expert": NAV10_G, "nomad+fpg": NAV10_G, "full": NAV10_G,
             "nomad+blend": NAV10_ABL, "nomad+randblend": NAV10_ABL, "nomad+fpg+randblend": NAV10_ABL,
             "nomad+tg": NAV10_TG}


def _nav10_episodes(rows: dict, method: str) -> list[tuple[bool, float, float]]:
    """(success, contact events, path length) of every episode of a 10-repeat row."""
    return [(bool(s), c, p) for v in rows[method]["by_route"].values()
            for s, c, p in zip(v["success"], v["collisions"], v["path_length"], strict=True)]


def _after_contact(episodes: list[dict]) -> list[dict]:
    """The replayed episodes of a contact trace that touched a wall."""
    return [e for e in episodes if e["first_contact_step"] is not None]
NAVCS5L_VAL, NAVCS5L_TEST = NAV5L + NAVCS_VAL, NAV5L + NAVCS_TEST  # the same study with leading spacing (history)
GSN5L = "docs/history/guidance_study_imagenav_v5_leading.md"
IN_NOW = "docs/imagenav_results.md"
GSN = "docs/guidance_study_imagenav.md"
#: the previous NoMaD-style checkpoint (v2, step 18,000): its results and pages, kept as they were
NAV18 = "history/imagenav-v2-step18000/"
NAV18_EVAL = NAV18 + "imagenav_eval.json"
NAV18_ABL = NAV18 + "imagenav_ablation.json"
NAV18_CS_VAL = NAV18 + "imagenav_clearance_study_validation.json"
NAV18_CS_TEST = NAV18 + "imagenav_clearance_study_test.json"
NAV18_DIAG = NAV18 + "imagenav_diagnosis.json"
NAV18_UNC = NAV18 + "imagenav_uncertainty.json"
NAV18_LAT = NAV18 + "bench_latency_imagenav.json"
IN18 = "docs/history/imagenav_v2_step18000.md"
#: the previous ViNT-style baseline (v2): the table and the diagnosis as they were with it
NAV_VINT2 = "history/imagenav-vint-v2/"
NAV_VINT2_EVAL = NAV_VINT2 + "imagenav_eval.json"
NAV_VINT2_DIAG = NAV_VINT2 + "imagenav_diagnosis.json"
IN_VINT2 = "docs/history/imagenav_vint_v2.md"
GSN18 = "docs/history/guidance_study_imagenav_v2_step18000.md"
_KO = "rows/{}/{}".format  # a row's field in a study JSON

OL = "0/methods"  # maze2d_eval.json open loop
C50 = "1/methods"  # maze2d_eval.json closed loop, 50 maps
PM16 = "conditions/replan_every=16/rows"
PM32 = "conditions/replan_every=32/rows"
f0, f1, f2, f3 = fx(".0f"), fx(".1f"), fx(".2f"), fx(".3f")
d = fx("d")


def _rows_minutes(rows: dict) -> float:
    """The summed wall time of an ``eval imagenav`` JSON's rows (``methods``), in minutes."""
    return sum(row["wall_time_s"] for row in rows.values()) / 60


def _nav(m: str, key: str) -> str:
    return f"methods/{m}/overall/{key}/mean"


FN = "fisher_normal.json"
FNL = "bench_latency_fisher.json"
FNP = "docs/fisher_normal.md"
FN_MODELS = ("nomad", "pusht", "maze2d", "imagenav")
FN_HEAD = "| NoMaD-sized (random) | `builtin:pusht` | `builtin:maze2d` | `builtin:imagenav` |"


def _paired(first: dict, second: dict, key: str) -> tuple[float, float, float]:
    """Mean and 95% Student-t interval of the per-episode differences ``first - second`` of two ImageNav rows
    (``eval imagenav`` rows run on the same episodes; :func:`fpg_gym.evaluation.paired.paired_difference`,
    which tests/evaluation/test_paired.py checks against a direct computation)."""
    from fpg_gym.evaluation.paired import paired_difference

    pd = paired_difference(first["by_route"], second["by_route"], key, by="episode")
    return pd.mean, *pd.ci


def _paired_text(v: tuple[float, float, float]) -> str:
    """A paired difference as the pages write it: ``+0.18 [+0.02, +0.33]``, typographic minus."""
    sign = minus("+.2f")
    return f"{sign(v[0])} [{sign(v[1])}, {sign(v[2])}]"


#: (row, minus row) pairs of the paired table under docs/imagenav_results.md's main table
NAV_TABLE_PAIRS = (("nomad+fpg", "nomad"), ("full", "nomad"), ("full", "nomad+fpg"), ("vint", "nomad"),
                   ("vint", "full"))


def _nav_pair(page: str, text: str, first: str, second: str, key: str, context: str, table: str = NAV5L_EVAL,
              second_table: str | None = None, mean_only: bool = False, by_route: bool = False,
              episode: str = "open-0-0/0", ci_only: bool = False) -> Num:
    """A paired difference the page writes, ``first - second`` over the same episodes (``_paired_text``, or the
    mean alone); the second row comes from ``second_table`` when given (another run of the same episodes).
    ``by_route``: the route-clustered interval alone, ``[lo, hi]`` (``ci_only``: the per-episode one);
    ``episode`` (``ROUTE/J``), the first row's
    episode whose value the perturbation test changes (a flip of one success moves a route-clustered interval by
    about 0.005, so which one shows at two decimals depends on the episode)."""
    other = second_table or table
    fmt = (lambda v: minus("+.2f")(v[0])) if mean_only else _paired_text
    if ci_only:  # the per-episode interval alone, ``[lo, hi]``
        fmt = lambda v: f"[{minus('+.2f')(v[1])}, {minus('+.2f')(v[2])}]"  # noqa: E731
    if by_route:
        from fpg_gym.evaluation.paired import paired_difference

        sign = minus("+.2f")
        route, repeat = episode.split("/")
        return Num(page, text, table, f"methods/{first}/by_route/{route}/{key}/{repeat}",
                   lambda ci: f"[{sign(ci[0])}, {sign(ci[1])}]", context,
                   derive=lambda _, ms, ms2: paired_difference(ms[first]["by_route"], ms2[second]["by_route"], key).ci,
                   more=(f"{table}:methods", f"{other}:methods"))
    # (success per episode is a bool: the first input is one episode's, so the perturbation test flips it)
    route, repeat = episode.split("/")
    return Num(page, text, table, f"methods/{first}/by_route/{route}/{key}/{repeat}", fmt, context,
               derive=lambda _, ms, ms2: _paired(ms[first], ms2[second], key),
               more=(f"{table}:methods", f"{other}:methods"))


def _nav10_pair(text: str, first: str, second: str, key: str, kind: str, context: str,
                episode: str = "open-0-0/0") -> Num:
    """A paired difference of two 10-repeat rows on docs/imagenav_results.md (each row from its own JSON):
    ``kind`` is ``"mean"``, ``"episode"`` (the per-episode interval) or ``"route"`` (the per-route one)."""
    return _nav_pair(IN_NOW, text, first, second, key, context, table=NAV10_ROW[first], second_table=NAV10_ROW[second],
                     mean_only=kind == "mean", ci_only=kind == "episode", by_route=kind == "route", episode=episode)


def _first_n(rows: dict, method: str, key: str, repeats: int = EXACT_REPEATS) -> float:
    """The mean of ``key`` over the first ``repeats`` repeats of every route of a row (by default the exact-normal
    row's episodes)."""
    from fpg_gym.evaluation.paired import first_repeats

    by_route = first_repeats(rows[method]["by_route"], repeats)
    return statistics.fmean(float(v) for route in by_route.values() for v in route[key])


def _exact_pair(text: str, second: str, key: str, kind: str, context: str, episode: str = "open-0-0/0",
                page: str = IN_NOW, table: str = NAV_EXACT, repeats: int = EXACT_REPEATS) -> Num:
    """``nomad+fpg-exact - second`` over the first ``repeats`` repeats of every route of the exact-normal row
    (``table``) and of the 10-repeat row ``second`` (the same episodes): ``kind`` is ``"mean"``, ``"episode"`` or
    ``"route"`` (the interval alone, ``[lo, hi]``), or ``"both"`` (the mean and the per-episode interval)."""
    from fpg_gym.evaluation.paired import first_repeats, paired_difference

    sign = minus("+.2f")
    route, repeat = episode.split("/")

    def derive(_, exact: dict, other: dict) -> Any:
        pd = paired_difference(first_repeats(exact["nomad+fpg-exact"]["by_route"], repeats),
                               first_repeats(other[second]["by_route"], repeats), key,
                               by="route" if kind == "route" else "episode")
        return pd.mean if kind == "mean" else (pd.mean, *pd.ci) if kind == "both" else pd.ci

    fmt = sign if kind == "mean" else _paired_text if kind == "both" else (lambda ci: f"[{sign(ci[0])}, {sign(ci[1])}]")
    return Num(page, text, table, f"methods/nomad+fpg-exact/by_route/{route}/{key}/{repeat}", fmt, context,
               derive=derive, more=(f"{table}:methods", f"{NAV10_ROW[second]}:methods"))


def _same_episodes(_, check: dict, table: dict) -> int:
    """How many of the check run's vint episodes equal the 10-repeat row's first 3 repeats in success, collisions
    and path length."""
    from fpg_gym.evaluation.paired import first_repeats

    first = first_repeats(table["vint"]["by_route"], 3)
    return sum(all(check["vint"]["by_route"][r][k][j] == first[r][k][j] for k in ("success", "collisions",
                                                                                    "path_length"))
               for r in first for j in range(3))


def _spearman(a: Sequence[float], b: Sequence[float]) -> float:
    from scipy.stats import spearmanr

    return float(spearmanr(a, b).statistic)


def _capped(row: dict) -> tuple[int, int, int, int]:
    """(episodes with a collision, episodes at the collision cap, their collisions, all collisions) of a row."""
    import inspect

    from fpg_gym.tasks.imagenav.env import ImageNavEnv

    cap = inspect.signature(ImageNavEnv.__init__).parameters["max_collisions"].default  # the eval keeps the default
    episodes = _nav_episodes(row, "collisions")
    capped = [c for c in episodes if c >= cap]
    return sum(c > 0 for c in episodes), len(capped), int(sum(capped)), int(sum(episodes))


def _fn(models: dict, *keys: str, only: Sequence[str] = FN_MODELS) -> list[Any]:
    """One value per model of fisher_normal.json (``keys`` into each model's entry)."""
    return [functools.reduce(lambda doc, k: doc[k], keys, models[m]) for m in only]


def _imagenav_protocol_numbers(page: str, table: str) -> list[Num]:
    """The protocol figures an ImageNav results page (current or history) writes, from its table's JSON."""
    return [
        Num(page, "19", table, "routes", d, "the fixed suite `v0`, {} routes:", derive=len),
        Num(page, "3", table, "repeats", d, "* **Repeats:** {} per route"),
        Num(page, "57", table, "methods/nomad/overall/n", d, "so {} episodes per row"),
        Num(page, "57", table, "methods/nomad/overall/n", d, "## The table (overall, {} episodes per row)"),
        Num(page, "27", table, "methods/nomad/by_group/open/n", d, "By route group (open: {} episodes; indoor: 30)"),
        Num(page, "30", table, "methods/nomad/by_group/indoor/n", d, "By route group (open: 27 episodes; indoor: {})"),
        Num(page, "300", table, "settings/max_episode_steps", d, "10 collisions, or {} steps"),
        Num(page, "4", table, "settings/num_candidates", d, "* **Sampler:** K = {} candidates"),
        Num(page, "4", table, "settings/num_inference_steps", d, "DDIM with {} steps"),
        Num(page, "0.35", table, "settings/clearance_margin", fx("g"), "DepthClearanceGuidance(camera, margin={})"),
        Num(page, "0.5", table, "settings/detour_weight", fx("g"), "plus `{} * DetourLoss()`"),
        Num(page, "0.5", table, "settings/gamma", fx("g"), "The step size is γ = {}, and"),
    ]


def _clearance_test_numbers(page: str, study: str) -> list[Num]:
    """The settings an ImageNav clearance study page (current or history) writes of its test run, from its JSON."""
    return [
        Num(page, "0.3", study, "settings/gammas/0", fx("g"), "## Results on the route suite, at gamma = {} m"),
        Num(page, "0.3", study, "settings/gammas/0", fx("g"), "--gammas {} --repeats 3"),
        Num(page, "19", study, "routes", d, "({} suite routes x 3", derive=len),
        Num(page, "3", study, "settings/repeats", d, "suite routes x {}\nepisodes"),
    ]


def _clearance_paired(page: str, study: str, table: str,
                      entries: Sequence[tuple[str, int, str, str | None, str]]) -> list[Num]:
    """Paired differences a clearance study page writes of its test rows: ``(text, row, key, other, context)``
    is row ``row`` of ``study`` minus the ``other`` row of the ImageNav table ``table`` (the same episodes), or
    minus the study's row 0 (``tg``) when ``other`` is None."""
    return [Num(page, text, study, f"rows/{i}/by_route/open-0-0/{key}/0", _paired_text, context,
                derive=lambda _, rows, ms, i=i, key=key, other=other: _paired(rows[i], ms[other], key) if other
                else _paired(rows[i], rows[0], key), more=(f"{study}:rows", f"{table}:methods"))
            for text, i, key, other, context in entries]


def _imagenav_render_numbers(page: str) -> list[Num]:
    """The rendering speed an ImageNav results page quotes (``bench env --env imagenav``)."""
    return [
        Num(page, "284", RENDER, "render/0/fps", f0, "single process: **{}** frames/s\n(indoor-0)"),
        Num(page, "260", RENDER, "render/1/fps", f0, "and **{}** frames/s (open-0)"),
        Num(page, "indoor-0", RENDER, "render/0/scene_id", str, "frames/s\n({}) and"),
        Num(page, "open-0", RENDER, "render/1/scene_id", str, "frames/s ({}). The target"),
    ]


NUMBERS: list[Num] = [
    # ---- README.md, "Measured so far"
    Num(README, "200", MAZE_NOW, "n_maps", d, "open loop on {} maps: collision"),
    Num(README, "0.165", MAZE_NOW, "methods/none/collision_rate", f3, "maps: collision {},"),
    Num(README, "0.835", MAZE_NOW, "methods/none/success_rate", f3, "success {} (the v4 planner"),
    Num(README, "0.265", MAZE_V4, "methods/none/collision_rate", f3, "(the v4 planner: {} / 0.735)"),
    Num(README, "0.735", MAZE_V4, "methods/none/success_rate", f3, "(the v4 planner: 0.265 / {})"),
    Num(README, "0.125", MAZE_STABLE_NOW, "methods/tg/collision_rate", f3, "TSDF guidance: {};"),
    Num(README, "0.120", MAZE_STABLE_NOW, "methods/fpg-ops+tg/collision_rate", f3, "guidance: {}, at the same"),
    Num(README, "0.120", MAZE_STABLE_EXACT_NOW, "methods/fpg+tg/collision_rate", f3, "exact Fisher normal: {}, at"),
    Num(README, "0.115", MAZE_CLUSTER_NOW, "methods/none/collision_rate", f3, "lowers every row: {} unguided"),
    Num(README, "0.080", MAZE_CLUSTER_NOW, "methods/tg/collision_rate", f3, "unguided, {} with TSDF guidance"),
    Num(README, "0.075", MAZE_CLUSTER_NOW, "methods/fpg-ops+tg/collision_rate", f3, "guidance, {} with FPG-OPS"),
    Num(README, "0.190", MAZE_NOW, "methods/tg/collision_rate", f3, "does not lower collisions ({})"),
    Num(README, "0.160", MAZE_CL_NOW, "methods/none/collision_rate", f3, "none {}, TSDF guidance 0.240"),
    Num(README, "0.240", MAZE_CL_NOW, "methods/tg/collision_rate", f3, "TSDF guidance {}, FPG-OPS"),
    Num(README, "0.160", MAZE_CL_NOW, "methods/fpg-ops+tg/collision_rate", f3, "TSDF guidance {}; on all 200"),
    Num(README, "200", CL200_NOW, "n_maps", d, "on all {} maps the two guided"),
    Num(README, "0.245", CL200_NOW, "methods/tg/collision_rate", f3, "guided rows are\n  {} and 0.185"),
    Num(README, "0.185", CL200_NOW, "methods/fpg-ops+tg/collision_rate", f3, "rows are\n  0.245 and {}, with"),
    Num(README, "50", PUSHT, "n_episodes", d, "PushT, {} held-out episodes"),
    Num(README, "4", PUSHT4, "protocol/num_inference_steps", d, "With {} DDPM steps instead of 10"),
    Num(README, "0.835", PUSHT4, "methods/none/mean_score", f3, "the baseline scores {} and FPG-OPS"),
    Num(README, "0.854", PUSHT4, "methods/fpg-ops/mean_score", f3, "and FPG-OPS {}; that difference"),
    Num(README, "0.968", PUSHT, "methods/none/mean_score", f3, "The baseline scores {}, FPG-OPS"),
    Num(README, "0.955", PUSHT, "methods/fpg-ops/mean_score", f3, "FPG-OPS {} and FPG"),
    Num(README, "0.946", PUSHT, "methods/fpg/mean_score", f3, "and FPG\n  {}. The paired"),
    Num(README, "50", PTKO_TEST, "rows/0/n", d, "`fpg/PushTKeepOut-v0`), {} test episodes"),
    Num(README, "8", PTKO_TEST, "settings/gammas/0", f0, "chosen on validation seeds ({} px)"),
    Num(README, "0.085", PTKO_TEST, _KO(0, "keep_out_rate"), f3, "inside the disc from {} to\n  0.052"),
    Num(README, "0.052", PTKO_TEST, _KO(1, "keep_out_rate"), f3, "from 0.085 to\n  {} for 0.044"),
    Num(README, "0.044", PTKO_TEST, "rows", f3, "0.052 for {} of score",
        derive=lambda rows: rows[0]["mean_score"] - rows[1]["mean_score"]),
    Num(README, "0.054", PTKO_TEST, _KO(2, "keep_out_rate"), f3, "gives the same ({}, score 0.788)"),
    Num(README, "0.788", PTKO_TEST, _KO(2, "mean_score"), f3, "(0.054, score {})"),
    Num(README, "0.054", PTKO_EXACT, _KO(0, "keep_out_rate"), f3, "exact Fisher normal ({}, score 0.810)"),
    Num(README, "0.810", PTKO_EXACT, _KO(0, "mean_score"), f3, "normal (0.054, score {})"),
    Num(README, "50/50", PM_NOW, f"{PM16}/finetuned none/metrics/success", same(lambda r: f"{count(r)}/{r['n']}"),
        "reaches the goal in\n  {} episodes with and without FPG",
        derive=lambda *rates: rates,
        more=(f"{PM_NOW}:{PM16}/finetuned fpg-ops+tg/metrics/success",
              f"{PM_NOW}:{PM32}/finetuned none/metrics/success",
              f"{PM_NOW}:{PM32}/finetuned fpg-ops+tg/metrics/success")),
    Num(README, "50", PM_NOW, "conditions/replan_every=16/settings/episodes", d,
        "PointMaze (gymnasium-robotics), {} episodes"),
    Num(README, "16", PM_NOW, "conditions/replan_every=16/settings/replan_every", d, "replanning every {} steps"),
    Num(README, "0.94", PM_NOW, f"{PM16}/builtin none/metrics/success/mean", f2,
        "reaches the goal in {} of the episodes"),
    Num(README, "25.2%", PM_NOW, f"{PM16}/builtin none/plans_through_walls_rate", pct(1), "through walls ({} to"),
    Num(README, "12.7%", PM_NOW, f"{PM16}/builtin fpg-ops+tg/plans_through_walls_rate", pct(1), "(25.2% to\n  {})"),
    Num(README, "0.82", PM_NOW, f"{PM16}/builtin fpg-ops+tg/metrics/success/mean", f2, "lowers success to {}."),
    Num(README, "19", NAV_NOW, "routes", d, "ImageNav (pybullet), {} routes x 3 repeats", derive=len),
    Num(README, "3", NAV_NOW, "repeats", d, "19 routes x {} repeats"),
    Num(README, "61.4%", NAV_NOW, _nav("nomad", "success"), pct(1), "NoMaD-style baseline: {} / 0.91"),
    Num(README, "0.91", NAV_NOW, _nav("nomad", "collisions"), f2, "NoMaD-style baseline: 61.4% / {}"),
    Num(README, "56.1%", NAV5L_EVAL, _nav("nomad", "success"), pct(1), "leading spacing: {} / 1.47"),
    Num(README, "1.47", NAV5L_EVAL, _nav("nomad", "collisions"), f2, "leading spacing: 56.1% / {}"),
    Num(README, "21.1%", NAV2_EVAL, _nav("nomad", "success"), pct(1), "v2: {} / 1.16;"),
    Num(README, "1.16", NAV2_EVAL, _nav("nomad", "collisions"), f2, "v2: 21.1% / {};"),
    Num(README, "3.5%", NAV, _nav("nomad", "success"), pct(1), "v1: {} / 4.72)"),
    Num(README, "4.72", NAV, _nav("nomad", "collisions"), f2, "v1: 3.5% / {})"),
    Num(README, "61.4%", NAV_NOW, _nav("nomad+fpg", "success"), pct(1), "+ FPG-OPS guidance: {} / 0.40;"),
    Num(README, "0.40", NAV_NOW, _nav("nomad+fpg", "collisions"), f2, "+ FPG-OPS guidance: 61.4% / {};"),
    Num(README, "68.4%", NAV_NOW, _nav("full", "success"), pct(1), "(+ TFDS blending): {} / 0.35,"),
    Num(README, "0.35", NAV_NOW, _nav("full", "collisions"), f2, "(+ TFDS blending): 68.4% / {},"),
    _nav_pair(README, "+0.07 [−0.06, +0.20]", "full", "nomad", "success", "0.35, {} success and", table=NAV_NOW),
    _nav_pair(README, "−0.56 [−1.16, +0.04]", "full", "nomad", "collisions", "success and {}\n    collisions",
              table=NAV_NOW),
    _nav_pair(README, "+0.14 [+0.00, +0.28]", "full", "nomad", "success", "spacing\n    {} and"),
    _nav_pair(README, "−1.09 [−1.78, −0.39]", "full", "nomad", "collisions", "[+0.00, +0.28] and {}: a better"),
    _nav_pair(README, "+0.12 [−0.01, +0.26]", "vint", "nomad", "success", "NoMaD-style policy by {} success",
              table=NAV_NOW),
    Num(README, "190", NAV10_U, "methods/nomad/overall/n", d, "default 10 repeats ({} episodes per row)"),
    Num(README, "10", NAV10_G, "repeats", d, "At the command's default {} repeats"),
    _nav_pair(README, "+0.07 [+0.01, +0.14]", "nomad+fpg", "nomad", "success", "these routes: {} success",
              table=NAV10_G, second_table=NAV10_U),
    _nav_pair(README, "−0.38 [−0.63, −0.13]", "nomad+fpg", "nomad", "collisions", "success and {} collisions per",
              table=NAV10_G, second_table=NAV10_U),
    _nav_pair(README, "+0.01 [−0.25, +0.26]", "nomad+fpg", "nomad+tg", "collisions", "(FPG-OPS − TG: {})",
              table=NAV10_G, second_table=NAV10_TG),
    Num(README, "56.3%", NAV10_U, _nav("nomad", "success"), pct(1), "({} / 0.86\n  unguided)"),
    Num(README, "0.86", NAV10_U, _nav("nomad", "collisions"), f2, "(56.3% / {}\n  unguided)"),
    _nav_pair(README, "[−0.01, +0.15]", "nomad+fpg", "nomad", "success", "intervals reach zero ({} and",
              table=NAV10_G, second_table=NAV10_U, by_route=True, episode="open-2-1/0"),
    _nav_pair(README, "[−0.79, +0.03]", "nomad+fpg", "nomad", "collisions", "+0.15] and {}; `fpg-gym",
              table=NAV10_G, second_table=NAV10_U, by_route=True),
    _nav_pair(README, "+0.07 [+0.01, +0.13]", "vint", "nomad", "success", "unguided policy by {} success (per",
              table=NAV10_U),
    _nav_pair(README, "[−0.07, +0.20]", "vint", "nomad", "success", "(per route\n  {}).", table=NAV10_U,
              by_route=True, episode="open-2-1/0"),
    Num(README, "0.3", NAVCS_TEST, "settings/gammas/0", fx("g"), "chosen on validation routes ({} m), collisions"),
    Num(README, "0.14", NAVCS_TEST, _KO(0, "collisions"), f2, "collisions fall to {}\n  (TSDF-style"),
    Num(README, "0.16", NAVCS_TEST, _KO(1, "collisions"), f2, "guidance) and {} (FPG-OPS-projected)"),
    Num(README, "68.4%", NAVCS_TEST, _KO(0, "success"), pct(1), "per episode, at {} and 61.4% success"),
    Num(README, "61.4%", NAVCS_TEST, _KO(1, "success"), pct(1), "at 68.4% and {} success:"),
    Num(README, "57.9%", NAV_STABLE, _nav("full", "success"), pct(1), "with the stable step: {} / 0.28)"),
    Num(README, "0.28", NAV_STABLE, _nav("full", "collisions"), f2, "stable step: 57.9% / {})."),
    Num(README, "2,400", NAV_V3_TRAIN, "data/episodes", fx(","), "trained on the same {} episodes"),
    Num(README, "73.7%", NAV_NOW, _nav("vint", "success"), pct(1), "reaches {} / 0.26: ahead of"),
    Num(README, "0.26", NAV_NOW, _nav("vint", "collisions"), f2, "reaches 73.7% / {}: ahead of"),
    Num(README, "0.502", UNC_NOW, "auroc/pooled", f3, "no usable signal (pooled\n  AUROC {} ["),
    Num(README, "[0.40, 0.63]", UNC_NOW, "auroc_ci/pooled", lambda ci: f"[{ci[0]:.2f}, {ci[1]:.2f}]",
        "AUROC 0.502 {});"),
    Num(README, "0.600", UNC_ALL, "auroc/occlusion", f3, "detects occlusion weakly ({} ["),
    Num(README, "[0.53, 0.67]", UNC_ALL, "auroc_ci/occlusion", lambda ci: f"[{ci[0]:.2f}, {ci[1]:.2f}]",
        "weakly (0.600 {}), and"),
    Num(README, "0.591", UNC_ALL, "baseline_scores/candidate_spread/auroc/occlusion", f3, "does as well ({})."),
    Num(README, "19", UNC_ALL, "settings/routes", d, "on all {} routes it detects", derive=len),
    Num(README, "16.5", NAVLAT_EXACT, "rows", f1, "({}x the unguided decision on this CPU; run in",
        derive=lambda rows: lat(rows, "fpg-exact", 4) / lat(rows, "nomad", 4)),
    Num(README, "10", NAV_EXACT, "repeats", d, "to the same {} repeats)"),
    Num(README, "0.30", NAV_EXACT, "methods/nomad+fpg-exact/overall/collisions/mean", f2, "collides least: {}\n  per"),
    Num(README, "0.48", NAV10_G, _nav("nomad+fpg", "collisions"), f2, "against {} with FPG-OPS"),
    Num(README, "190", NAV_EXACT, "methods/nomad+fpg-exact/overall/n", d, "on the same {} episodes"),
    _exact_pair("−0.18 [−0.37, +0.02]", "nomad+fpg", "collisions", "both", "episodes, {}: the paper's",
                page=README, episode="indoor-0-0/0"),
    Num(README, "108", NAVLAT_NOW, "rows", f0, "The full method takes {} ms per decision",
        derive=lambda rows: lat(rows, "full", 4)),
    Num(IN18, "16.0", NAV18_ABL, "methods/nomad+fpg+randblend/overall/path_length_successful/mean", f1,
        "paths are longer ({} m against"),
    Num(IN18, "14.3", NAV18_EVAL, "methods/full/overall/path_length_successful/mean", f1, "m against {} m); the"),
    Num(IN18, "0.60", NAV18_ABL, _nav("nomad+blend", "collisions"), f2, "lowers collisions by {} per episode",
        derive=lambda a, b: b - a, more=(f"{NAV18_EVAL}:{_nav('nomad', 'collisions')}",)),
    Num(IN18, "0.53", NAV18_ABL, _nav("nomad+randblend", "collisions"), f2, "with random weights by {};",
        derive=lambda a, b: b - a, more=(f"{NAV18_EVAL}:{_nav('nomad', 'collisions')}",)),
    Num(IN18, "0.70", NAV18_ABL, _nav("nomad+fpg+randblend", "collisions"), f2, "lowers them by {}. All",
        derive=lambda a, b: b - a, more=(f"{NAV18_EVAL}:{_nav('nomad+fpg', 'collisions')}",)),
    Num(README, "1.9", EVAL, "ratio_to_num_envs_1/2-processes", f1, "({}x on\n2 cores for two envs"),
    # ---- docs/maze2d_results.md: the shipped (v4) planner
    Num(M2_NOW, "1.61", MAZE_NOW, "expert_path_length", f2, "mean on these maps: {}, JSON field"),
    Num(M2_NOW, "0.94", MAZE_NOW, "fisher/fisher_drift_relative/fpg-paper", f2, "fpg-paper {},"),
    Num(M2_NOW, "1.27", MAZE_NOW, "fisher/fisher_drift_relative/fpg-ops", f2, "fpg-ops {}, tg"),
    Num(M2_NOW, "0.39", MAZE_NOW, "fisher/fisher_drift_relative/tg", f2, "tg {}, fpg-ops+tg"),
    Num(M2_NOW, "0.32", MAZE_NOW, "fisher/fisher_drift_relative/fpg-ops+tg", f2, "fpg-ops+tg {}, fpg-paper+tg"),
    Num(M2_NOW, "0.33", MAZE_NOW, "fisher/fisher_drift_relative/fpg-paper+tg", f2, "fpg-paper+tg {}. As before"),
    Num(M2_NOW, "0.174", MAZE_NOW, "fisher/ops_cosine_to_exact", f3, "= **{}** over the reverse steps"),
    Num(M2_NOW, "0.200", MAZE_V4, "fisher/ops_cosine_to_exact", f3, "maps (v4: {}): the OPS"),
    Num(M2_NOW, "0.363", CHOICE_V4, "rows/2/collision_rate", f3, "still falling ({} at step 16,000"),
    Num(M2_NOW, "0.324", CHOICE_V4, "rows/3/collision_rate", f3, "16,000, {} at 18,000 and 20,000"),
    Num(M2_NOW, "0.297", DIAG_V4, "probes/published (DDPM-10, K=4)/collision_rate", f3,
        "published protocol from {} to 0.172"),
    Num(M2_NOW, "0.172", DIAG_NOW, "probes/published (DDPM-10, K=4)/collision_rate", f3,
        "protocol from 0.297 to {} on these"),
    Num(M2_NOW, "0.359", DIAG_V4, "training_maps/collision_rate", f3, "training maps from {} to 0.297"),
    Num(M2_NOW, "0.297", DIAG_NOW, "training_maps/collision_rate", f3, "from 0.359 to {}. It still"),
    Num(M2_NOW, "0.094", DIAG_NOW, "probes/one candidate (K=1)/collision_rate", f3, "collides on {} of these maps"),
    Num(M2_NOW, "0.172", DIAG_NOW, "probes/published (DDPM-10, K=4)/collision_rate", f3, "plan of four on {}. The"),
    Num(M2_NOW, "0.172", DIAG_NOW, "probes/published (DDPM-10, K=4)/collision_rate", f3,
        "help little ({} with 10 DDPM"),
    Num(M2_NOW, "0.141", DIAG_NOW, "probes/DDPM-100/collision_rate", f3, "steps, {} with 100)"),
    Num(M2_NOW, "0.1", MAZE_STABLE_NOW, "tsdf_guidance/gamma", fx("g"),
        "--guidance-step stable --gamma {} --methods none"),
    Num(M2_NOW, "0.1", STUDY_NOW, "gamma_choice/gamma", fx("g"),
        "units per reverse step, on the Tweedie estimate. Gamma = {} was"),
    Num(M2_NOW, "0.165", MAZE_STABLE_NOW, "methods/none/collision_rate", f3, "lowers open-loop collisions from {} to"),
    Num(M2_NOW, "0.125", MAZE_STABLE_NOW, "methods/tg/collision_rate", f3, "from 0.165 to {}, with paths"),
    Num(M2_NOW, "6%", MAZE_STABLE_NOW, "methods/tg/path_length", pct(0), "with paths {} longer",
        derive=rel, more=(f"{MAZE_STABLE_NOW}:methods/none/path_length",)),
    Num(M2_NOW, "1.68", MAZE_STABLE_NOW, "methods/tg/path_length", f2, "longer\n  ({} against 1.59)"),
    Num(M2_NOW, "1.59", MAZE_STABLE_NOW, "methods/none/path_length", f2, "(1.68 against {}). With the"),
    Num(M2_NOW, "0.190", MAZE_NOW, "methods/tg/collision_rate", f3, "it did not ({}, table above)"),
    Num(M2_NOW, "0.120", MAZE_STABLE_NOW, "methods/fpg-ops+tg/collision_rate", f3,
        "FPG-OPS + TG: {}, at the same"),
    Num(M2_NOW, "0.33", MAZE_STABLE_NOW, "methods/fpg-ops+tg/guidance_step_length", f2,
        "as raw guidance's ({} against"),
    Num(M2_NOW, "0.33", MAZE_STABLE_NOW, "methods/tg/guidance_step_length", f2, "against\n  {} workspace units"),
    Num(M2_NOW, "0.098", MAZE_STABLE_NOW, "methods/tg/candidate_collision_rate", f3, "plans ({} against 0.125"),
    Num(M2_NOW, "0.125", MAZE_STABLE_NOW, "methods/tg/collision_rate", f3, "(0.098 against {} for `tg`)"),
    Num(M2_NOW, "0.115", MAZE_CLUSTER_NOW, "methods/none/collision_rate", f3, "less: unguided {}, TSDF"),
    Num(M2_NOW, "0.080", MAZE_CLUSTER_NOW, "methods/tg/collision_rate", f3, "TSDF guidance {} and"),
    Num(M2_NOW, "0.075", MAZE_CLUSTER_NOW, "methods/fpg-ops+tg/collision_rate", f3, "FPG-OPS + TG {}, with"),
    Num(M2_NOW, "6%", MAZE_CLUSTER_NOW, "methods/tg/path_length", pct(0), "with paths {} longer than unguided",
        derive=rel, more=(f"{MAZE_CLUSTER_NOW}:methods/none/path_length",)),
    Num(M2_NOW, "1.69", MAZE_CLUSTER_NOW, "methods/tg/path_length", f2, "unguided ({} against 1.60)"),
    Num(M2_NOW, "1.60", MAZE_CLUSTER_NOW, "methods/none/path_length", f2, "(1.69 against {}). The cluster"),
    Num(M2_NOW, "0.098", MAZE_CLUSTER_NOW, "methods/tg/candidate_collision_rate", f3, "candidate rates\n  {} and"),
    Num(M2_NOW, "0.099", MAZE_CLUSTER_NOW, "methods/fpg-ops+tg/candidate_collision_rate", f3, "0.098 and {});"),
    Num(M2_NOW, "16", MAZE_NOW, "fisher/drift_maps", d, "## Fisher diagnostics (from the open-loop run, {} maps)"),
    Num(M2_NOW, "10,000", SAC, "training/timesteps", fx(",d"), "the sparse reward, {} steps"),
    Num(M2_NOW, "2,377", SAC, "training/train_time_s", fx(",.0f"), "steps: {} s of training"),
    Num(M2_NOW, "40", SAC, "training/train_time_s", f0, "({} min; 2 cores", derive=lambda v: v / 60),
    Num(M2_NOW, "30", SAC, "n_episodes", d, "then {} maps of the retired range"),
    Num(M2_NOW, "1,000,000", SAC, "seeds/0", fx(",d"), "retired range {}-1,000,029"),
    Num(M2_NOW, "1,000,029", SAC, "seeds/1", fx(",d"), "range 1,000,000-{} (no SAC"),
    Num(M2_NOW, "0.000", SAC, "agents/sb3-sac-her/success_rate", f3, "(success {}, collision 0.967"),
    Num(M2_NOW, "0.967", SAC, "agents/sb3-sac-her/collision_rate", f3, "collision {}, path 0.56)"),
    Num(M2_NOW, "0.56", SAC, "agents/sb3-sac-her/path_length", f2, "path {}). The local view"),
    Num(M2_NOW, "900,200", DIAG_NOW, "map_seeds/0", fx(",d"), "Validation maps {}-900,263; each probe"),
    Num(M2_NOW, "900,263", DIAG_NOW, "map_seeds/1", fx(",d"), "Validation maps 900,200-{}; each probe"),
    Num(M2_NOW, "101", FN, "models/maze2d/cost_per_estimate/exact/x_forward", f0, "`fpg` costs about {} forward"),
    Num(M2_NOW, "101", FN, "models/maze2d/cost_per_estimate/exact/x_forward", f0, "about\n{} forward passes per"),
    Num(M2_NOW, "210", SB3_NOW, "training/train_time_s", f0, "for 500,000 steps: {} s of training"),
    Num(M2_NOW, "2000000", SB3_NOW, "seeds/0", d, "(reset seeds\n{}-2000029, 256 steps;"),
    Num(M2_NOW, "2000029", SB3_NOW, "seeds/1", d, "2000000-{}, 256 steps;"),
    Num(M2_NOW, "256", SB3_NOW, "env_kwargs/max_episode_steps", d, "2000000-2000029, {} steps;"),
    Num(M2_NOW, "30", SB3_NOW, "n_episodes", d, "all on the first {} test maps"),
    Num(M2_NOW, "0.267", SB3_NOW, "agents/sb3-ppo/success_rate", f3, "success\n  {}, collision 0.033"),
    Num(M2_NOW, "0.033", SB3_NOW, "agents/sb3-ppo/collision_rate", f3, "collision {}, the lowest"),
    Num(M2_NOW, "8.88", SB3_NOW, "agents/sb3-ppo/path_length", f2, "Its paths are long ({})"),
    Num(M2_NOW, "0.933", SB3_NOW, "agents/diffusion:none/success_rate", str, "more often ({}, unguided and with",
        derive=lambda *v: same(f3)(v), more=(f"{SB3_NOW}:agents/diffusion:fpg-ops+tg/success_rate",)),
    Num(M2_NOW, "0.200", SB3_NOW, "agents/diffusion:none/collision_rate", f3, "collides more\n  ({} unguided"),
    Num(M2_NOW, "0.100", SB3_NOW, "agents/diffusion:fpg-ops+tg/collision_rate", f3, "unguided, {} with FPG-OPS + TG)."),
    Num(M2_NOW, "0.120", MAZE_STABLE_EXACT_NOW, "methods/fpg+tg/collision_rate", f3, "exact projection gives {},"),
    Num(M2_NOW, "0.125", MAZE_STABLE_EXACT_NOW, "methods/tg/collision_rate", f3, "against {} for raw guidance and"),
    Num(M2_NOW, "0.120", MAZE_STABLE_EXACT_NOW, "methods/fpg-ops+tg/collision_rate", f3,
        "guidance and\n{} for FPG-OPS"),
    Num(M2_NOW, "0.33", MAZE_STABLE_EXACT_NOW, "methods/fpg+tg/guidance_step_length", f2, "applied step ({} against"),
    Num(M2_NOW, "0.33", MAZE_STABLE_EXACT_NOW, "methods/tg/guidance_step_length", f2,
        "against {} workspace units\nfor raw"),
    Num(M2_NOW, "200", MAZE_STABLE_EXACT_NOW, "n_maps", d, "here), on all {} test maps, beside"),
    Num(M2_NOW, "all but one", RESID_NOW, "colliding_candidates/fraction_unguided_same_noise_collides", str,
        "undo ({} of them collide",
        derive=lambda f, n: {0: "all", 1: "all but one"}.get(n - round(f * n), f"{n - round(f * n)} fewer"),
        more=(f"{RESID_NOW}:colliding_candidates/n",)),
    Num(M2_NOW, "0.160", MAZE_CL_NOW, "methods/fpg-ops+tg/collision_rate", f3, "FPG-OPS + TG at {} against"),
    Num(M2_NOW, "0.240", MAZE_CL_NOW, "methods/tg/collision_rate", f3, "0.160 against {} for raw guidance"),
    Num(M2_NOW, "200", CL200_NOW, "n_maps", d, "On all {} test maps, for those two rows"),
    Num(M2_NOW, "0.185", CL200_NOW, "methods/fpg-ops+tg/collision_rate", f3, "less than raw TG ({} against 0.245)"),
    Num(M2_NOW, "0.245", CL200_NOW, "methods/tg/collision_rate", f3, "(0.185 against {}) with"),
    Num(M2_NOW, "2.01", CL200_NOW, "methods/fpg-ops+tg/path_length", f2, "shorter paths ({} against\n2.18)"),
    Num(M2_NOW, "2.18", CL200_NOW, "methods/tg/path_length", f2, "(2.01 against\n{}), but"),
    Num(M2_NOW, "0.210", CL200_V4, "methods/fpg-ops+tg/collision_rate", f3, "the same picture ({} against 0.265)"),
    Num(M2_NOW, "0.265", CL200_V4, "methods/tg/collision_rate", f3, "(0.210 against {})."),
    Num(M2_NOW, "0.165", MAZE_NOW, "methods/none/collision_rate", f3, "v5 collides\non {} of the test maps"),
    Num(M2_NOW, "0.265", MAZE_V4, "methods/none/collision_rate", f3, "of the test maps (v4: {}), below"),
    Num(M2_NOW, "0.165", MAZE_STABLE_NOW, "methods/none/collision_rate", f3, "in the open loop ({} -> 0.125)"),
    Num(M2_NOW, "0.125", MAZE_STABLE_NOW, "methods/tg/collision_rate", f3, "(0.165 -> {}), and blending"),
    Num(M2_NOW, "0.080", MAZE_CLUSTER_NOW, "methods/tg/collision_rate", f3, "further\n({} with TSDF guidance)"),
    Num(M2_NOW, "0.120", MAZE_STABLE_EXACT_NOW, "methods/fpg+tg/collision_rate", f3,
        "exact Fisher normal\n({}), although"),
    # ---- docs/guidance_study.md (the shipped planner)
    Num(GS_NOW, "512", RESID_NOW, "n_maps", str, "on {} other validation maps"),
    Num(GS_NOW, "901,000-901,511", RESID_NOW, "map_seeds/0", str, "(seeds {}), with",
        derive=lambda a, b: f"{a:,}-{b:,}", more=(f"{RESID_NOW}:map_seeds/1",)),
    Num(GS_NOW, "0.1", RESID_NOW, "gamma", fx("g"), "Past gamma = {} the collision"),
    Num(GS_NOW, "7.3", RESID_NOW, "colliding_candidates/segment_cells_median", f1, "(median {} cells, where"),
    Num(GS_NOW, "5.8", RESID_NOW, "segments/expert_max_cells", f1, "the expert's longest is {})"),
    Num(GS_NOW, "0.113-0.117", RESID_NOW, "probes/gamma 1/candidate_collision_rate", str, "where it is ({}), and",
        derive=lambda *v: f"{min(v):.3f}-{max(v):.3f}",
        more=tuple(f"{RESID_NOW}:probes/{k}/candidate_collision_rate"
                   for k in ("gamma 3", "margin 0.1", "16 loss points per segment"))),
    Num(GS_NOW, "233", RESID_NOW, "colliding_candidates/fraction_unguided_same_noise_collides", str,
        "(0.113-0.117), and {} of these 234",
        derive=lambda f, n: f"{round(f * n)}", more=(f"{RESID_NOW}:colliding_candidates/n",)),
    Num(GS_NOW, "234", RESID_NOW, "colliding_candidates/n", str, "and 233 of these {}\n  candidates"),
    Num(GS_NOW, "0.152", RESID_NOW, "rows/tg/collision_rate", f3, "collides on\n  {} of the maps"),
    Num(GS_NOW, "0.114", RESID_NOW, "rows/tg/candidate_collision_rate", f3, "own candidates do ({})"),
    Num(GS_NOW, "0.084", RESID_NOW, "probes/blending cluster/collision_rate", str, "candidate, gives {} on\n  these",
        derive=lambda *v: same(f3)(v), more=(f"{RESID_NOW}:probes/blending best/collision_rate",)),
    Num(GS_NOW, "101", FN, "models/maze2d/cost_per_estimate/exact/x_forward", f0,
        "the exact normal, about {} forward"),
    Num(GS_NOW, "1.53", STUDY_NOW, "expert_path_length", f2, "expert's mean path on these\nmaps is {}."),
    Num(GS_NOW, "0.188", STUDY_NOW, "open_loop/0/collision_rate", f3, "collision **{}** ["),
    Num(GS_NOW, "[0.11, 0.30]", STUDY_NOW, "open_loop/0/collision_rate_ci", lambda v: _ci(v, ".2f"), "**0.188** {},"),
    Num(GS_NOW, "0.207", STUDY_NOW, "open_loop/0/candidate_collision_rate", f3, "candidates {}, path 1.50"),
    Num(GS_NOW, "1.50", STUDY_NOW, "open_loop/0/path_length", f2, "candidates 0.207, path {}."),
    Num(GS_NOW, "0.172", STUDY_NOW, "open_loop/1/collision_rate", f3, "from {} at 0.01 to"),
    Num(GS_NOW, "0.109", STUDY_NOW, "open_loop/5/collision_rate", f3, "to\n  {} at 0.1, and"),
    Num(GS_NOW, "0.109 and 0.125", STUDY_NOW, "open_loop/5/collision_rate", str, "stay between {} while",
        derive=lambda *v: f"{min(v):.3f} and {max(v):.3f}",
        more=tuple(f"{STUDY_NOW}:open_loop/{i}/collision_rate" for i in (7, 9, 11))),
    Num(GS_NOW, "0.109", STUDY_NOW, "open_loop/15/collision_rate", f3, "best at\n  0.02 ({})"),
    Num(GS_NOW, "0.906", STUDY_NOW, "open_loop/25/collision_rate", f3, "diverges: {} at gamma = 1"),
    Num(GS_NOW, "0.281", STUDY_NOW, "open_loop/20/collision_rate", f3, "damage of too large a gamma ({} against"),
    Num(GS_NOW, "0.359", STUDY_NOW, "open_loop/19/collision_rate", f3, "0.281 against {} at\n  gamma = 0.1"),
    Num(GS_NOW, "0.1", STUDY_NOW, "gamma_choice/gamma", fx("g"), "That is **gamma = {}** (0.109"),
    Num(GS_NOW, "0.109", STUDY_NOW, "open_loop/5/collision_rate", f3, "**gamma = 0.1** ({}, path 1.61"),
    Num(GS_NOW, "1.61", STUDY_NOW, "open_loop/5/path_length", f2, "(0.109, path {} against 1.50"),
    Num(GS_NOW, "1.50", STUDY_NOW, "open_loop/0/path_length", f2, "path 1.61 against {} unguided)"),
    Num(GS_NOW, "0.3", STUDY_V4, "open_loop/7/gamma", fx("g"), "the same rule had picked {} ("),
    # ---- docs/history/maze2d_v3.md (the previous planner)
    Num(M2, "1.65", MAZE, "0/expert_path_length", f2, "mean on these maps: {}, JSON field"),
    Num(M2, "0.475", CL200, "methods/none/collision_rate", f3, "cuts collisions from {} to 0.33"),
    Num(M2, "0.33", CL200, "methods/tg/collision_rate", f2, "from 0.475 to {} and raises"),
    Num(M2, "0.72", CL200, "methods/none/success_rate", f2, "raises success from {} to 0.895"),
    Num(M2, "0.895", CL200, "methods/tg/success_rate", f3, "from 0.72 to {}."),
    Num(M2, "9%", CL200, "methods/fpg-ops+tg/path_length", pct(0), "with {} shorter paths (2.34 vs 2.57)",
        derive=short, more=(f"{CL200}:methods/tg/path_length",)),
    Num(M2, "2.34", CL200, "methods/fpg-ops+tg/path_length", f2, "shorter paths ({} vs 2.57)"),
    Num(M2, "2.57", CL200, "methods/tg/path_length", f2, "shorter paths (2.34 vs {})"),
    Num(M2, "0.445", MAZE, f"{OL}/none/collision_rate", f3, "| Baseline collision | 0.243 | {} | — |"),
    Num(M2, "0.480", MAZE, f"{OL}/fpg-paper/collision_rate", f3, "| fpg-paper {}, fpg-ops 0.420 |"),
    Num(M2, "0.420", MAZE, f"{OL}/fpg-ops/collision_rate", f3, "| fpg-paper 0.480, fpg-ops {} |"),
    Num(M2, "+0.035", MAZE, f"{OL}/fpg-paper/collision_rate", fx("+.3f"), "for `fpg-paper` ({})",
        derive=lambda a, b: a - b, more=(f"{MAZE}:{OL}/none/collision_rate",)),
    Num(M2, "-0.025", MAZE, f"{OL}/fpg-ops/collision_rate", fx("+.3f"), "CI for `fpg-ops` ({})",
        derive=lambda a, b: a - b, more=(f"{MAZE}:{OL}/none/collision_rate",)),
    Num(M2, "0.310", MAZE, f"{OL}/tg/collision_rate", f3, "| Baseline + TG collision | 0.071 | {} | — |"),
    Num(M2, "0.295", MAZE, f"{OL}/fpg-ops+tg/collision_rate", f3, "| fpg-ops+tg {}, fpg-paper+tg 0.320 |"),
    Num(M2, "0.320", MAZE, f"{OL}/fpg-paper+tg/collision_rate", f3, "fpg-ops+tg 0.295, fpg-paper+tg {} |"),
    Num(M2, "0.155", MAZE, f"{OL}/tg/collision_rate", f3, "at most half of Baseline+TG ({})",
        derive=lambda v: v / 2),
    Num(M2, "1.57", MAZE, f"{OL}/fpg-ops+tg/path_length", f2, "| 2.43 vs 2.48 | {} vs 1.62 |"),
    Num(M2, "1.62", MAZE, f"{OL}/tg/path_length", f2, "| 2.43 vs 2.48 | 1.57 vs {} |"),
    Num(M2, "-3%", MAZE, f"{OL}/fpg-ops+tg/path_length", pct(0), "within 10%: met ({})",
        derive=rel, more=(f"{MAZE}:{OL}/tg/path_length",)),
    Num(M2, "0.475", CL200, "methods/none/collision_rate", f3, "Closed loop, 200 maps: collision none {},"),
    Num(M2, "0.490", CL200, "methods/fpg-ops/collision_rate", f3, "collision none 0.475, fpg-ops {},"),
    Num(M2, "0.330", CL200, "methods/tg/collision_rate", f3, "fpg-ops 0.490, tg {}, fpg-ops+tg"),
    Num(M2, "0.325", CL200, "methods/fpg-ops+tg/collision_rate", f3, "tg 0.330, fpg-ops+tg {}."),
    Num(M2, "0.325", CL200, "methods/fpg-ops+tg/collision_rate", f3, "**not met** ({} vs 0.330)"),
    Num(M2, "0.330", CL200, "methods/tg/collision_rate", f3, "**not met** (0.325 vs {})"),
    Num(M2, "0.490", CL200, "methods/fpg-ops/collision_rate", f3, "**not met** ({} vs 0.475)"),
    Num(M2, "0.475", CL200, "methods/none/collision_rate", f3, "**not met** (0.490 vs {})"),
    Num(M2, "2.34", CL200, "methods/fpg-ops+tg/path_length", f2, "met ({} vs 2.57, −9%)"),
    Num(M2, "2.57", CL200, "methods/tg/path_length", f2, "met (2.34 vs {}, −9%)"),
    Num(M2, "−9%", CL200, "methods/fpg-ops+tg/path_length", lambda v: pct(0)(v).replace("-", "\u2212"),
        "met (2.34 vs 2.57, {})", derive=rel, more=(f"{CL200}:methods/tg/path_length",)),
    Num(M2, "six", MAZE, C50, word, "The 50-map closed-loop run ({} methods", derive=len),
    Num(M2, "0.24", MAZE, f"{C50}/fpg-ops+tg/collision_rate", f2, "({} vs 0.32). The\n200-map"),
    Num(M2, "0.32", MAZE, f"{C50}/tg/collision_rate", f2, "(0.24 vs {}). The\n200-map"),
    Num(M2, "0.445", MAZE, f"{OL}/none/collision_rate", f3, "reduces collisions ({} -> 0.31)"),
    Num(M2, "0.31", MAZE, f"{OL}/tg/collision_rate", f2, "reduces collisions (0.445 -> {})"),
    Num(M2, "3%", MAZE, f"{OL}/fpg-ops+tg/path_length", pct(0), "with {} shorter paths and a lower",
        derive=short, more=(f"{MAZE}:{OL}/tg/path_length",)),
    Num(M2, "0.266", MAZE, f"{OL}/fpg-ops+tg/candidate_collision_rate", f3, "collision rate ({} vs 0.294)"),
    Num(M2, "0.294", MAZE, f"{OL}/tg/candidate_collision_rate", f3, "collision rate (0.266 vs {})"),
    Num(M2, "16", MAZE, "0/fisher/drift_maps", d, "## Fisher diagnostics (from the same run, {} maps)"),
    Num(M2, "0.87", MAZE, "0/fisher/fisher_drift_relative/fpg-paper", f2, "fisher-drift)): fpg-paper {},"),
    Num(M2, "0.99", MAZE, "0/fisher/fisher_drift_relative/fpg-ops", f2, "fpg-ops {}, tg 0.47,"),
    Num(M2, "0.47", MAZE, "0/fisher/fisher_drift_relative/tg", f2, "fpg-ops 0.99, tg {}, fpg-ops+tg"),
    Num(M2, "0.30", MAZE, "0/fisher/fisher_drift_relative/fpg-ops+tg", f2, "tg 0.47, fpg-ops+tg {}, fpg-paper+tg"),
    Num(M2, "0.46", MAZE, "0/fisher/fisher_drift_relative/fpg-paper+tg", f2, "fpg-paper+tg {}. The"),
    Num(M2, "30.0", MAZE, "0/fisher/fisher_drift/fpg-paper", f1, "(absolute drift {} for fpg-paper"),
    Num(M2, "32.3", MAZE, "0/fisher/fisher_drift/fpg-ops", f1, "and {} for fpg-ops, against"),
    Num(M2, "2.5", MAZE, "0/fisher/fisher_drift/tg", f1, "against {} for tg)"),
    Num(M2, "0.30", MAZE, "0/fisher/fisher_drift_relative/fpg-ops+tg", f2, "drifts least ({} against tg's 0.47)"),
    Num(M2, "0.47", MAZE, "0/fisher/fisher_drift_relative/tg", f2, "against tg's {}), while"),
    Num(M2, "0.46", MAZE, "0/fisher/fisher_drift_relative/fpg-paper+tg", f2, "barely lowers it ({})"),
    Num(M2, "0.136", MAZE, "0/fisher/ops_cosine_to_exact", f3, "grad_a I_t)| = **{}** over the reverse"),
    Num(M2, "4", MAZE, "0/fisher/cosine_maps", d, "steps on {} maps: on this trained planner"),
    Num(README, "210", SB3_NOW, "training/train_time_s", f0, "500k steps ({} s), then"),
    Num(README, "30", SB3_NOW, "n_episodes", d, "one table on {} held-out maps"),
    Num(README, "0.267", SB3_NOW, "agents/sb3-ppo/success_rate", f3, "fewest collisions ({} / 0.033"),
    Num(README, "0.033", SB3_NOW, "agents/sb3-ppo/collision_rate", f3, "fewest collisions (0.267 / {}"),
    Num(README, "2,000,000", SB3_NOW, "seeds/0", fx(",d"), "on test maps\n{}-2,000,029)"),
    Num(README, "2,000,029", SB3_NOW, "seeds/1", fx(",d"), "2,000,000-{});"),
    Num(README, "0.933", SB3_NOW, "agents/diffusion:none/success_rate", str, "more often ({}, unguided and with",
        derive=lambda *v: same(f3)(v), more=(f"{SB3_NOW}:agents/diffusion:fpg-ops+tg/success_rate",)),
    Num(README, "40", SAC, "training/train_time_s", f0, "took {} min on a shared machine", derive=lambda v: v / 60),
    Num(M2, "500,000", SB3, "training/timesteps", fx(",d"), "for {} steps: 211 s of training"),
    Num(M2, "211", SB3, "training/train_time_s", f0, "for 500,000 steps: {} s of training"),
    Num(M2, "9 x 9", SB3, "training/settings/patch_size", lambda v: f"{v} x {v}", "its position and the {} occupancy"),
    Num(M2, "8", SB3, "training/settings/train_envs", d, "over {}\nvectorised envs"),
    Num(M2, "100", SB3, "training/settings/max_episode_steps", d, "with {}-step episodes"),
    Num(M2, "30", SB3, "n_episodes", d, "all on the same {} held-out maps"),
    Num(M2, "1100000", SB3, "seeds/0", d, "(reset seeds\n{}-1100029, 256 steps)"),
    Num(M2, "1100029", SB3, "seeds/1", d, "1100000-{}, 256 steps)"),
    Num(M2, "256", SB3, "env_kwargs/max_episode_steps", d, "1100000-1100029, {} steps)"),
    Num(M2, "0.8", SB3, "training/machine/load_average_1min/0", f1, "load average {} when"),
    Num(M2, "0.267", SB3, "agents/sb3-ppo/success_rate", f3, "a quarter of the maps: success {},"),
    Num(M2, "0.067", SB3, "agents/sb3-ppo/collision_rate", f3, "collision {}, the lowest"),
    Num(M2, "7.89", SB3, "agents/sb3-ppo/path_length", f2, "Its paths are long ({})"),
    Num(M2, "0.767", SB3, "agents/diffusion:none/success_rate", f3, "succeeds more often ({} unguided"),
    Num(M2, "0.933", SB3, "agents/diffusion:fpg-ops+tg/success_rate", f3, "unguided, {} with FPG-OPS"),
    Num(M2, "0.400", SB3, "agents/diffusion:none/collision_rate", f3, "({}, 0.200)"),
    Num(M2, "0.200", SB3, "agents/diffusion:fpg-ops+tg/collision_rate", f3, "(0.400, {})"),
    Num(M2, "10,000", SAC, "training/timesteps", fx(",d"), "the sparse reward, {} steps"),
    Num(M2, "2,377", SAC, "training/train_time_s", fx(",.0f"), "steps: {} s of training"),
    Num(M2, "40", SAC, "training/train_time_s", f0, "({} min;", derive=lambda v: v / 60),
    Num(M2, "4", SAC, "training/train_time_s", f0, "so about {} steps/s", derive=lambda v: 10_000 / v),
    Num(M2, "30", SAC, "n_episodes", d, "then {} maps of the test range"),
    Num(M2, "0.000", SAC, "agents/sb3-sac-her/success_rate", f3, "(success {}, collision 0.967"),
    Num(M2, "0.967", SAC, "agents/sb3-sac-her/collision_rate", f3, "collision {}, path 0.56)"),
    Num(M2, "0.56", SAC, "agents/sb3-sac-her/path_length", f2, "path {}). The local view"),
    # ---- docs/pusht_results.md
    Num(PT, "50,000", PUSHT_VAL[4], "seeds/0", fx(",d"), "validation reset seeds {}-50,049"),
    Num(PT, "50,049", PUSHT_VAL[4], "seeds/1", fx(",d"), "validation reset seeds 50,000-{}"),
    Num(PT, "0.835", PUSHT4, "methods/none/mean_score", f3, "the baseline scores {} on the test seeds"),
    Num(PT, "0.854", PUSHT4, "methods/fpg-ops/mean_score", f3, "FPG-OPS {}; the paired difference"),
    Num(PT, "+0.019", PUSHT4, "paired_difference_vs_none/fpg-ops/mean", minus("+.3f"), "difference is {} ["),
    Num(PT, "0.965", PUSHT_VAL[10], "methods/none/mean_score", f3, "(10 steps: {}; 2 steps: 0.484)"),
    Num(PT, "0.484", PUSHT_VAL[2], "methods/none/mean_score", f3, "(10 steps: 0.965; 2 steps: {})"),
    Num(PT, "100000", PUSHT, "seeds/0", d, "held-out reset seeds {}–100049"),
    Num(PT, "100049", PUSHT, "seeds/1", d, "held-out reset seeds 100000–{}"),
    Num(PT, "300", PUSHT, "protocol/max_episode_steps", d, "at most {} steps;"),
    Num(PT, "10", PUSHT, "protocol/num_inference_steps", d, "the same sampler: {} DDPM steps"),
    Num(PT, "4", PUSHT, "protocol/num_candidates", d, "10 DDPM steps, K = {}, a TFDS tail"),
    Num(PT, "4", PUSHT, "protocol/tail_steps", d, "a TFDS tail of {} steps"),
    Num(PT, "8", PUSHT, "protocol/n_action_steps", d, "and {} executed actions per plan"),
    Num(PT, "0.968", PUSHT, "methods/none/mean_score", f3, "| Baseline score | 0.91 | {} | — |"),
    Num(PT, "0.955", PUSHT, "methods/fpg-ops/mean_score", f3, "| fpg-ops {}, fpg 0.946 |"),
    Num(PT, "0.946", PUSHT, "methods/fpg/mean_score", f3, "| fpg-ops 0.955, fpg {} |"),
    Num(PT, "0.968", PUSHT, "methods/none/mean_score", f3, "already near the ceiling: {}, with"),
    Num(PT, "49", PUSHT, "methods/none/scores", d, "with {} of 50 episodes above 0.5",
        derive=lambda s: sum(x > 0.5 for x in s)),
    Num(PT, "50", PUSHT, "methods/none/n", d, "with 49 of {} episodes above 0.5"),
    Num(PT, "−0.013", PUSHT, "paired_difference_vs_none/fpg-ops/mean", minus(".3f"),
        "the paired differences are {}\n  and −0.021"),
    Num(PT, "−0.021", PUSHT, "paired_difference_vs_none/fpg/mean", minus(".3f"),
        "the paired differences are −0.013\n  and {}, and both"),
    Num(PT, "172", PUSHT, "methods/fpg-ops/wall_time_s", f0, "baseline ({} s vs 165 s)"),
    Num(PT, "165", PUSHT, "methods/none/wall_time_s", f0, "baseline (172 s vs {} s)"),
    Num(PT, "5.8", PUSHT, "methods/fpg/wall_time_s", f1, "Exact FPG costs {}× as",
        derive=lambda a, b: a / b, more=(f"{PUSHT}:methods/none/wall_time_s",)),
    Num(PT, "952", PUSHT, "methods/fpg/wall_time_s", f0, "much ({} s)."),
    Num("docs/envs/pusht_data.md", "0.968", PUSHT, "methods/none/mean_score", f3, "mean score {} over seeds"),
    # ---- docs/imagenav_results.md
    Num(IN, "19", NAV, "routes", d, "the fixed suite `v0`, {} routes:", derive=len),
    Num(IN, "3", NAV, "repeats", d, "* **Repeats:** {} per route"),
    Num(IN, "57", NAV, _nav("nomad", "success").replace("/mean", "/n"), d, "so {} episodes per row"),
    Num(IN, "300", NAV, "settings/max_episode_steps", d, "10 collisions, or {} steps"),
    Num(IN, "4", NAV, "settings/num_candidates", d, "* **Sampler:** K = {} candidates"),
    Num(IN, "4", NAV, "settings/num_inference_steps", d, "DDIM with {} steps"),
    Num(IN, "0.35", NAV, "settings/clearance_margin", fx("g"), "DepthClearanceGuidance(camera, margin={})"),
    Num(IN, "0.5", NAV, "settings/detour_weight", fx("g"), "plus `{} * DetourLoss()`"),
    Num(IN, "0.5", NAV, "settings/gamma", fx("g"), "The step size is γ = {}, and"),
    Num(IN, "57", NAV, "methods/nomad/overall/n", d, "## The table (overall, {} episodes per row)"),
    Num(IN, "27", NAV, "methods/nomad/by_group/open/n", d, "By route group (open: {} episodes; indoor: 30)"),
    Num(IN, "30", NAV, "methods/nomad/by_group/indoor/n", d, "By route group (open: 27 episodes; indoor: {})"),
    Num(IN, "2", NAV, "methods/nomad/overall/success", n_of, "it reaches {} of 57 goals"),
    Num(IN, "57", NAV, "methods/nomad/overall/n", d, "it reaches 2 of {} goals"),
    Num(IN, "3.5%", NAV, _nav("nomad", "success"), pct(1), "goals\n  ({}), with 4.7"),
    Num(IN, "4.7", NAV, _nav("nomad", "collisions"), f1, "with {} collisions per episode. The ViNT"),
    Num(IN, "37%", NAV, _nav("vint", "success"), pct(0), "data, reaches {} with 0.5 collisions"),
    Num(IN, "0.5", NAV, _nav("vint", "collisions"), f1, "reaches 37% with {} collisions"),
    Num(IN, "3.5%", NAV, _nav("nomad", "success"), pct(1), "raises success from {} to 14.0%"),
    Num(IN, "14.0%", NAV, _nav("nomad+fpg", "success"), pct(1), "from 3.5% to {} and halves"),
    Num(IN, "4.72", NAV, _nav("nomad", "collisions"), f2, "collisions ({} to 2.39)"),
    Num(IN, "2.39", NAV, _nav("nomad+fpg", "collisions"), f2, "collisions (4.72 to {})"),
    Num(IN, "1.33", NAV, _nav("nomad+blend", "collisions"), f2, "cuts collisions to {} (averaged"),
    Num(IN, "1.8%", NAV, _nav("nomad+blend", "success"), pct(1), "not raise\n    success ({})"),
    Num(IN, "15.8%", NAV, _nav("full", "success"), pct(1), "reaches **{}** success"),
    Num(IN, "1.44", NAV, _nav("full", "collisions"), f2, "with **{}** collisions per episode"),
    Num(IN, "0.103", NAV, _nav("full", "spl"), f3, "(SPL {} against 0.031)"),
    Num(IN, "0.031", NAV, _nav("nomad", "spl"), f3, "(SPL 0.103 against {})"),
    Num(IN, "+12.3", NAV, _nav("full", "success"), fx("+.1f"), "We measured {} points",
        derive=lambda a, b: 100 * (a - b), more=(f"{NAV}:{_nav('nomad', 'success')}",)),
    Num(IN, "3.5%", NAV, _nav("nomad", "success"), pct(1), "points ({} to 15.8%)"),
    Num(IN, "15.8%", NAV, _nav("full", "success"), pct(1), "points (3.5% to {})"),
    Num(IN, "4.72", NAV, _nav("nomad", "collisions"), f2, "collisions falling from {} to 1.44"),
    Num(IN, "1.44", NAV, _nav("full", "collisions"), f2, "collisions falling from 4.72 to {}"),
    Num(IN, "7.0%", NAV, _nav("nomad+randblend", "success"), pct(1), "random weights {} success with 1.70"),
    Num(IN, "1.70", NAV, _nav("nomad+randblend", "collisions"), f2, "success with {} collisions, against"),
    Num(IN, "1.8%", NAV, _nav("nomad+blend", "success"), pct(1), "against {} and 1.33 for TFDS"),
    Num(IN, "1.33", NAV, _nav("nomad+blend", "collisions"), f2, "against 1.8% and {} for TFDS"),
    Num(IN, "15.8%", NAV, _nav("full", "success"), same(pct(1)), "with FPG: {} for both",
        derive=lambda *v: v, more=(f"{NAV}:{_nav('nomad+fpg+randblend', 'success')}",)),
    Num(IN, "1.91", NAV, _nav("nomad+fpg+randblend", "collisions"), f2, "{} collisions for random weights"),
    Num(IN, "1.44", NAV, _nav("full", "collisions"), f2, "random weights against {} for TFDS"),
    Num(IN, "4.72", NAV, _nav("nomad", "collisions"), f2, "at all ({} with a random pick"),
    Num(IN, "1.70", NAV, _nav("nomad+randblend", "collisions"), f2, "a random pick, {}\n  with random weights"),
    Num(IN, "1.33", NAV, _nav("nomad+blend", "collisions"), f2, "a little further (to {} and 1.44)"),
    Num(IN, "1.44", NAV, _nav("full", "collisions"), f2, "a little further (to 1.33 and {})"),
    Num(IN, "16–20", NAV, "methods/nomad+fpg/overall/path_length_successful/mean", span(".0f", "–"),
        "for the guided rows ({} m, against", derive=lambda *v: v,
        more=(f"{NAV}:methods/full/overall/path_length_successful/mean",
              f"{NAV}:methods/nomad+fpg+randblend/overall/path_length_successful/mean")),
    Num(IN, "12.5", NAV, "methods/expert/overall/path_length_successful/mean", f1, "against {} m for the\n  expert"),
    Num(IN, "5", UNC, "settings/routes", d, "The study covers {} routes", derive=len),
    Num(IN, "open-0-0, open-1-1, indoor-0-0, indoor-2-1, indoor-4-0", UNC, "settings/routes", str, "routes ({})",
        derive=", ".join),
    Num(IN, "120", UNC, "settings/max_steps", d, "Episodes last {} steps"),
    Num(IN, "8", UNC, "settings/num_candidates", d, "unguided policy, K = {}, DDIM 4"),
    Num(IN, "4", UNC, "settings/num_inference_steps", d, "K = 8, DDIM {} and TFDS"),
    Num(IN, "15", UNC, "settings/window/0", d, "steps {}–35:"),
    Num(IN, "35", UNC, "settings/window/1", d, "steps 15–{}:"),
    Num(IN, "105", UNC, "n_perturbed_decisions/noise", same(d), "perturbation windows ({} per perturbation)",
        derive=lambda *v: v,
        more=(f"{UNC}:n_perturbed_decisions/occlusion", f"{UNC}:n_perturbed_decisions/wrong_goal")),
    Num(IN, "600", UNC, "n_nominal_decisions", d, "from all {} decisions of the nominal"),
    Num(IN, "15", NAVLAT, "repeats", d, "the median of {} rounds"),
    Num(IN, "3.4", NAVLAT, "encode_ms", f1, "Encoding\ntakes {} ms;"),
    Num(IN, "90.8", NAVLAT, "rows", f1, "FPG-OPS at 4 steps ({} ms)", derive=lambda r: lat(r, "fpg-ops", 4)),
    Num(IN, "107.9", NAVLAT, "rows", f1, "NoMaD at 10 steps\n  ({} ms)", derive=lambda r: lat(r, "nomad", 10)),
    Num(IN, "2.02", NAVLAT, "rows", f2, "FPG-OPS costs {}x (10 steps)",
        derive=lambda r: lat(r, "fpg-ops", 10) / lat(r, "nomad", 10)),
    Num(IN, "1.84", NAVLAT, "rows", f2, "  {}x (4 steps) of unguided",
        derive=lambda r: lat(r, "fpg-ops", 4) / lat(r, "nomad", 4)),
    Num(IN, "1.17", NAVLAT, "rows", f2, "  {}x / 1.11x\n",
        derive=lambda r: lat(r, "fpg-ops-no-tfds", 10) / lat(r, "nomad", 10)),
    Num(IN, "1.11", NAVLAT, "rows", f2, "  1.17x / {}x\n",
        derive=lambda r: lat(r, "fpg-ops-no-tfds", 4) / lat(r, "nomad", 4)),
    Num(IN, "581", NAVLAT, "rows", f0, "costs {} ms at 10 steps", derive=lambda r: lat(r, "vjp-fisher", 10)),
    Num(IN, "2.7", NAVLAT, "rows", f1, "  {}x FPG-OPS.",
        derive=lambda r: lat(r, "vjp-fisher", 10) / lat(r, "fpg-ops", 10)),
    Num(IN, "84.0", NAVLAT, "rows", f1, "4 steps) takes **{} ms**", derive=lambda r: lat(r, "full", 4)),
    # ---- docs/imagenav_results.md (the shipped v2 checkpoints)
    Num(PI, "1,183", NAV_V3_TRAIN, "data/seconds", fx(",.0f"), "budget: {} s in the probe's run"),
    Num(IN_VINT2, "21.1%", NAV_VINT2_EVAL, _nav("nomad", "success"), pct(1), "policy reached {} success with 1.16"),
    Num(IN_VINT2, "1.16", NAV_VINT2_EVAL, _nav("nomad", "collisions"), f2, "success with {} collisions per episode"),
    Num(IN_VINT2, "21.1%", NAV_VINT2_EVAL, _nav("vint", "success"), pct(1), "the ViNT-style baseline {} with 0.74"),
    Num(IN_VINT2, "0.74", NAV_VINT2_EVAL, _nav("vint", "collisions"), f2, "baseline 21.1% with {}: a tie"),
    Num(IN_VINT2, "57", NAV_VINT2_EVAL, "methods/vint/overall/n", d, "19 suite routes x 3 repeats, {} episodes"),
    *_imagenav_protocol_numbers(IN18, NAV18_EVAL),
    Num(IN18, "26.3%", NAV18_EVAL, _nav("nomad", "success"), pct(1), "it reaches {} success with 1.39"),
    Num(IN18, "1.39", NAV18_EVAL, _nav("nomad", "collisions"), f2, "success with {} collisions per episode"),
    Num(IN18, "3.5%", NAV, _nav("nomad", "success"), pct(1), "against {} / 4.72 for v1"),
    Num(IN18, "4.72", NAV, _nav("nomad", "collisions"), f2, "against 3.5% / {} for v1"),
    Num(IN18, "21.1%", NAV18_EVAL, _nav("vint", "success"), pct(1), "windows reaches {} / 0.74 here"),
    Num(IN18, "0.74", NAV18_EVAL, _nav("vint", "collisions"), f2, "windows reaches 21.1% / {} here"),
    Num(IN18, "36.8%", NAV, _nav("vint", "success"), pct(1), "trained on every frame, reached {} on the same"),
    Num(IN18, "33.3%", NAV18_EVAL, _nav("nomad+fpg", "success"), pct(1), "raises\n  success to {} and lowers"),
    Num(IN18, "1.09", NAV18_EVAL, _nav("nomad+fpg", "collisions"), f2, "lowers collisions to {}; the full"),
    Num(IN18, "0.65", NAV18_EVAL, _nav("full", "collisions"), f2, "collisions, {} per episode, at 28.1%"),
    Num(IN18, "28.1%", NAV18_EVAL, _nav("full", "success"), pct(1), "per episode, at {} success"),
    Num(IN18, "0.22–1.08", NAV18_EVAL, "methods/full/overall/collisions/ci", span(".2f", "–"),
        "intervals of `full` ({}) and"),
    Num(IN18, "0.93–1.84", NAV18_EVAL, "methods/nomad/overall/collisions/ci", span(".2f", "–"), "and `nomad` ({})"),
    Num(IN18, "26.3%", NAV18_EVAL, _nav("nomad", "success"), pct(1), "Success >= 50% (measured {})"),
    Num(IN18, "21.1%", NAV18_EVAL, _nav("vint", "success"), pct(1), "(met against the retrained one, {};"),
    Num(IN18, "36.8%", NAV, _nav("vint", "success"), pct(1), "not against v1's {}); collisions"),
    Num(IN18, "1.39", NAV18_EVAL, _nav("nomad", "collisions"), f2, "per episode (measured {}; the"),
    Num(IN18, "0.65", NAV18_EVAL, _nav("full", "collisions"), f2, "the `full` row reaches {})."),
    Num(IN18, "12.5", NAV18_EVAL, "methods/expert/overall/path_length_successful/mean", f1, "the expert's ({} m)"),
    Num(IN18, "12.9–14.3", NAV18_EVAL, "methods", span(".1f", "–"), "for every row ({} m)",
        derive=lambda ms: [v["overall"]["path_length_successful"]["mean"] for k, v in ms.items() if k != "expert"]),
    Num(IN18, "15", NAV18_LAT, "repeats", d, "median of {} rounds, with the rows interleaved"),
    Num(IN18, "3.1", NAV18_LAT, "encode_ms", f1, "Encoding\ntakes {} ms;"),
    Num(IN18, "72.8", NAV18_LAT, "rows", f1, "FPG-OPS at 4 steps ({} ms)", derive=lambda r: lat(r, "fpg-ops", 4)),
    Num(IN18, "76.5", NAV18_LAT, "rows", f1, "NoMaD at 10 steps ({} ms)", derive=lambda r: lat(r, "nomad", 10)),
    Num(IN18, "2.27", NAV18_LAT, "rows", f2, "FPG-OPS costs {}x (10 steps)",
        derive=lambda r: lat(r, "fpg-ops", 10) / lat(r, "nomad", 10)),
    Num(IN18, "2.08", NAV18_LAT, "rows", f2, "and {}x (4 steps) of unguided",
        derive=lambda r: lat(r, "fpg-ops", 4) / lat(r, "nomad", 4)),
    Num(IN18, "1.20", NAV18_LAT, "rows", f2, "  {}x / 1.18x without it",
        derive=lambda r: lat(r, "fpg-ops-no-tfds", 10) / lat(r, "nomad", 10)),
    Num(IN18, "1.18", NAV18_LAT, "rows", f2, "  1.20x / {}x without it",
        derive=lambda r: lat(r, "fpg-ops-no-tfds", 4) / lat(r, "nomad", 4)),
    Num(IN18, "554", NAV18_LAT, "rows", f0, "VJP-Fisher costs {} ms at 10 steps",
        derive=lambda r: lat(r, "vjp-fisher", 10)),
    Num(IN18, "3.2", NAV18_LAT, "rows", f1, "at 10 steps, {}x FPG-OPS.",
        derive=lambda r: lat(r, "vjp-fisher", 10) / lat(r, "fpg-ops", 10)),
    Num(IN18, "66.2", NAV18_LAT, "rows", f1, "4 steps) takes **{} ms**", derive=lambda r: lat(r, "full", 4)),
    *_imagenav_render_numbers(IN18),
    Num(IN, "73", NAV, "methods", f0, "The eight rows took {} minutes",
        derive=lambda m: sum(r["wall_time_s"] for r in m.values()) / 60),
    # ---- docs/envs/imagenav.md
    Num("docs/envs/imagenav.md", "284", RENDER, "render/0/fps", f0, "**{} frames/s** (indoor-0)"),
    Num("docs/envs/imagenav.md", "260", RENDER, "render/1/fps", f0, "**{} frames/s** (open-0)"),
    # ---- docs/pointmaze.md
    Num(PMD, "0.94", PM_NOW, f"{PM16}/builtin none/metrics/success/mean", f2, "goal in {} and 0.98 of the"),
    Num(PMD, "0.98", PM_NOW, f"{PM32}/builtin none/metrics/success/mean", f2, "goal in 0.94 and {} of the"),
    Num(PMD, "25.2", PM_NOW, f"{PM16}/builtin none/plans_through_walls_rate", pct(1, ""), "walls ({} % and 25.9 %"),
    Num(PMD, "25.9", PM_NOW, f"{PM32}/builtin none/plans_through_walls_rate", pct(1, ""), "(25.2 % and {} %; v4"),
    Num(PMD, "41.6", PM_V4, f"{PM16}/builtin none/plans_through_walls_rate", pct(1, ""), "v4: {} % and 44.3 %)"),
    Num(PMD, "44.3", PM_V4, f"{PM32}/builtin none/plans_through_walls_rate", pct(1, ""), "v4: 41.6 % and {} %)"),
    Num(PMD, "12.7", PM_NOW, f"{PM16}/builtin fpg-ops+tg/plans_through_walls_rate", pct(1, ""),
        "again ({} % and 15.1 %)"),
    Num(PMD, "15.1", PM_NOW, f"{PM32}/builtin fpg-ops+tg/plans_through_walls_rate", pct(1, ""),
        "again (12.7 % and {} %)"),
    Num(PMD, "41", PM_NOW, f"{PM16}/builtin fpg-ops+tg/metrics/success", n_of, "lowers success ({} and 46 of 50"),
    Num(PMD, "46", PM_NOW, f"{PM32}/builtin fpg-ops+tg/metrics/success", n_of, "lowers success (41 and {} of 50"),
    Num(PMD, "47", PM_NOW, f"{PM16}/builtin none/metrics/success", n_of, "against {} and 49)"),
    Num(PMD, "49", PM_NOW, f"{PM32}/builtin none/metrics/success", n_of, "against 47 and {})"),
    Num(PMD, "241.9", PM_NOW, f"{PM16}/builtin fpg-ops+tg/metrics/length/mean", fx(".1f"), "longer ({} against 163.3"),
    Num(PMD, "163.3", PM_NOW, f"{PM16}/builtin none/metrics/length/mean", fx(".1f"), "against {} steps, replanning"),
    Num(PMD, "0.05", PM_NOW, "conditions/replan_every=16/settings/gamma", fx("g"), "guidance settings (gamma {}, the"),
    Num(PMD, "0.05", PM_NOW, "conditions/replan_every=16/settings/tsdf_margin", fx("g"), "paper's step, margin {})"),
    Num(PMD, "600", PM_NOW, "conditions/replan_every=16/settings/max_episode_steps", d, "reach the {}-step limit"),
    Num(PMD, "0.98", PM_V4, f"{PM16}/builtin none/metrics/success/mean", f2,
        "reaches the goal in {} and 0.96 of"),
    Num(PMD, "0.96", PM_V4, f"{PM32}/builtin none/metrics/success/mean", f2, "in 0.98 and {} of the episodes"),
    Num(PMD, "41.6", PM_V4, f"{PM16}/builtin none/plans_through_walls_rate", pct(1, ""), "through walls ({} % and"),
    Num(PMD, "40", PM_V4, f"{PM16}/builtin fpg-ops+tg/metrics/success", n_of, "lowers success ({} of 50 episodes)"),
    Num(PMD, "44.3", PM_V4, f"{PM32}/builtin none/plans_through_walls_rate", pct(1, ""), "(41.6 % and {} %"),
    Num(PMD, "50", PM_NOW, "conditions/replan_every=16/settings/episodes", d, "{} episodes per row, reset seeds"),
    Num(PMD, "1,000,000", PM_NOW, "conditions/replan_every=16/settings/seeds/0", fx(","),
        "reset seeds {}-1,000,049 (the same"),
    Num(PMD, "1,000,049", PM_NOW, "conditions/replan_every=16/settings/seeds/1", fx(","),
        "reset seeds 1,000,000-{} (the same"),
    Num(PMD, "600", PM_NOW, "conditions/replan_every=16/settings/max_episode_steps", d, "the goal), {} steps at most"),
    Num(PMD, "1", PM_NOW, "conditions/replan_every=16/settings/num_envs", d, "`num_envs={}`, K = 4"),
    Num(PMD, "4", PM_NOW, "conditions/replan_every=16/settings/candidates", d, "`num_envs=1`, K = {} candidates"),
    Num(PMD, "0.05", PM_NOW, "conditions/replan_every=16/settings/tsdf_margin", fx("g"), "guidance (margin {}, gamma"),
    Num(PMD, "0.05", PM_NOW, "conditions/replan_every=16/settings/gamma", fx("g"), "margin 0.05, gamma {})."),
    Num(PMD, "80-84", PM, f"{PM16}/builtin none/metrics/success/mean", span(".0f"), "reaches the goal in {} % of",
        derive=lambda *v: [100 * x for x in v],
        more=tuple(f"{PM}:{c}/builtin {m}/metrics/success/mean" for c, m in
                   [(PM16, "fpg-ops+tg"), (PM32, "none"), (PM32, "fpg-ops+tg")])),
    Num(PMD, "67.9", PM, f"{PM16}/builtin none/plans_through_walls_rate", pct(1, ""), "({} % -> 49.5 % and"),
    Num(PMD, "49.5", PM, f"{PM16}/builtin fpg-ops+tg/plans_through_walls_rate", pct(1, ""), "-> {} % and 68.0"),
    Num(PMD, "68.0", PM, f"{PM32}/builtin none/plans_through_walls_rate", pct(1, ""), "and {} % -> 52.6 %)"),
    Num(PMD, "52.6", PM, f"{PM32}/builtin fpg-ops+tg/plans_through_walls_rate", pct(1, ""), "68.0 % -> {} %)"),
    Num(PMD, "41", PM, f"{PM16}/builtin fpg-ops+tg/metrics/success", n_of, "n = 50 ({} vs 40 and"),
    Num(PMD, "40", PM, f"{PM16}/builtin none/metrics/success", n_of, "n = 50 (41 vs {} and"),
    Num(PMD, "42", PM, f"{PM32}/builtin fpg-ops+tg/metrics/success", n_of, "and {} vs 41 successes"),
    Num(PMD, "41", PM, f"{PM32}/builtin none/metrics/success", n_of, "and 42 vs {} successes"),
    Num(PMD, "126", PM, f"{PM16}/finetuned none/metrics/length/mean", f0, "(mean length {} vs 126 steps)"),
    Num(PMD, "126", PM, f"{PM16}/expert (A* on maze_map)/metrics/length/mean", f0, "(mean length 126 vs {} steps)"),
    Num(PMD, "5-6", PM, f"{PM16}/finetuned none/plans_through_walls_rate", span(".0f"), "with {} % wall-crossing",
        derive=lambda *v: [100 * x for x in v], more=(f"{PM}:{PM32}/finetuned none/plans_through_walls_rate",)),
    Num(PMD, "3", PM, f"{PM16}/finetuned fpg-ops+tg/plans_through_walls_rate", span(".0f"),
        "lowers that to about {} %", derive=lambda *v: [100 * x for x in v],
        more=(f"{PM}:{PM32}/finetuned fpg-ops+tg/plans_through_walls_rate",)),
    Num(PMD, "13-14", PM, f"{PM16}/finetuned fpg-ops+tg/metrics/length/mean", span(".0f"),
        "episodes about {} % longer", derive=lambda a, b, c, e: [100 * rel(a, b), 100 * rel(c, e)],
        more=(f"{PM}:{PM16}/finetuned none/metrics/length/mean",
              f"{PM}:{PM32}/finetuned fpg-ops+tg/metrics/length/mean",
              f"{PM}:{PM32}/finetuned none/metrics/length/mean")),
    Num(PMD, "143", PM, f"{PM16}/finetuned fpg-ops+tg/metrics/length/mean", f0, "longer ({} vs 126 and"),
    Num(PMD, "126", PM, f"{PM16}/finetuned none/metrics/length/mean", f0, "longer (143 vs {} and"),
    Num(PMD, "155", PM, f"{PM32}/finetuned fpg-ops+tg/metrics/length/mean", f0, "and {} vs 137\nsteps)"),
    Num(PMD, "137", PM, f"{PM32}/finetuned none/metrics/length/mean", f0, "and 155 vs {}\nsteps)"),
    # ---- docs/benchmarks.md
    Num(BM, "cpu (x86_64), 2 threads, torch 2.14.1+cu130", LAT, "device", str, "Device: `{}`, 10 rounds"),
    Num(BM, "10", LAT, "repeats", d, "torch 2.14.1+cu130`, {} rounds"),
    Num(BM, "1.02x-1.15", LAT, "rows", span(".2f", "x-"), "`fpg-ops` costs {}x `none`",
        derive=lambda rows: [r["ratio_vs_none"] for r in rows if r["method"] == "fpg-ops"]),
    Num(BM, "2.6x-4.9", LAT, "rows", span(".1f", "x-"), "is {}x slower than `fpg-ops`",
        derive=lambda rows: [bench(rows, m, "fpg", s) / bench(rows, m, "fpg-ops", s)
                             for m in ("nomad", "diffusion_policy") for s in (10, 4)]),
    Num(BM, "0.91x-1.36", LATC, "rows", span(".2f", "x-"), "measured {}x for fpg-ops / none",
        derive=lambda rows: [r["ratio_vs_none"] for r in rows if r["method"] == "fpg-ops"]),
    Num(BM, "0.74", LATC, "rows", f2, "with `tg`\n  at {}x `none` in one row",
        derive=lambda rows: min(r["ratio_vs_none"] for r in rows if r["method"] == "tg")),
    Num(BM, "0.227", LAT, "rows", f3, "  averaged {} (NoMaD-sized)",
        derive=lambda rows: bench(rows, "nomad", "fpg-ops", 10, "ops_cosine_to_exact")),
    Num(BM, "0.132", LAT, "rows", f3, "  {} (DP-sized) over the reverse",
        derive=lambda rows: bench(rows, "diffusion_policy", "fpg-ops", 10, "ops_cosine_to_exact")),
    Num(BM, "0.136", MAZE, "0/fisher/ops_cosine_to_exact", f3, "steps, and {} on the trained Maze2D planner"),
    Num(BM, "121,642", ENV, "steps_per_second", fx(",.0f"), "  {} steps/s (target: 20,000)."),
    Num(BM, "121,642", ENV, "steps_per_second", fx(",.0f"), "the env's steps take well under 1% of it ({} raw"),
    Num(BM, "8", EVAL, "episodes", d, "`fpg-ops+tg` ({} held-out maps"),
    Num(BM, "64", EVAL, "max_episode_steps", d, "episodes capped at {} steps"),
    Num(BM, "416", EVAL, "env_steps_per_setting", d, "{} env steps per\nsetting"),
    Num(BM, "2", EVAL, "torch_threads_in_process", d, "one env in this process ({} torch threads)"),
    Num(BM, "1", EVAL, "torch_threads_per_worker", d, "of the agent ({} torch thread each)"),
    Num(BM, "1.3", EVAL, "pool_start_s", f1, "Starting the pool took {} s."),
    Num(BM, "1.84", EVAL, "load_average_at_end/0", f2, "(load average {} at the end of the run)"),
    Num(BM, "42.7", EVAL, "steps_per_second/0/1", f1, "The first round's `1` ({}) and"),
    Num(BM, "34.8", EVAL, "steps_per_second/1/1", f1, "and the second's ({}) show"),
    # ---- docs/benchmarks.md, bench loaders (rows: lerobot06 state, image; lerobot05 state, image; dp lowdim,
    # image, hybrid)
    Num(BM, "cpu (x86_64), 1 threads, torch 2.14.1+cu130", LOADERS, "device", str, "Device: `{}`, 30 rounds"),
    Num(BM, "30", LOADERS, "repeats", d, "torch 2.14.1+cu130`, {} rounds after"),
    Num(BM, "2", LOADERS, "warmup", d, "rounds after {} warm-up"),
    Num(BM, "7", LOADERS, "load_repeats", d, "{} timed loads per side"),
    Num(BM, "6", LOADERS, "rows", d, "**Met in {} of the 7 rows.**",
        derive=lambda rows: sum(all(v <= 1.0 for v in r["ratio_ours_over_theirs"].values()) for r in rows)),
    Num(BM, "7", LOADERS, "rows", d, "Met in 6 of the {} rows", derive=len),
    Num(BM, "0.88-1.09", LOADERS, "rows/3/ratio_paired_quartiles/chunk_b1", span(".2f"),
        "ratio, e.g. {} for `lerobot05_image_sep_gn` at batch 1)"),
    Num(BM, "1.07", LOADERS, "rows/4/ratio_ours_over_theirs/load", f2, "the load is at\nparity ({})"),
    Num(BM, "2.0x-23", LOADERS, "rows", lambda v: f"{min(v):.1f}x-{max(v):.0f}", "Ours is {}x faster",
        derive=lambda rows: [1 / r["ratio_ours_over_theirs"]["load"] for r in rows if r["family"] != "dp-lowdim"]),
    Num(BM, "0.40-0.80", LOADERS, "rows/2/theirs/load_ms", span(".2f"), "is the slowest ({} s)",
        derive=lambda a, b: [a / 1000, b / 1000], more=(f"{LOADERS}:rows/3/theirs/load_ms",)),
    Num(BM, "0.58-0.66", LOADERS, "rows", span(".2f"), "met, {} for the image policies",
        derive=lambda rows: [r["ratio_ours_over_theirs"]["chunk_b4"] for r in rows if "image" in r["family"]
                             or r["family"] == "dp-hybrid"]),
    Num(BM, "0.88-0.99", LOADERS, "rows", span(".2f"), "image policies, {} for the state",
        derive=lambda rows: [r["ratio_ours_over_theirs"]["chunk_b4"] for r in rows
                             if r["family"] in ("lerobot-state", "dp-lowdim")]),
    Num(BM, "0.75-0.99", LOADERS, "rows", span(".2f"), "Chunk at batch 1: met, {}.**",
        derive=lambda rows: [r["ratio_ours_over_theirs"]["chunk_b1"] for r in rows]),
    Num(BM, "0.00034", LOADERS, "rows", fx(".5f"), "differ by at most {} in env units",
        derive=lambda rows: max(max(r["max_abs_action_diff"].values()) for r in rows)),
    # ---- docs/evaluation.md
    Num("docs/evaluation.md", "1.3", EVAL, "pool_start_s", f1, "({} s for two workers here, measured"),
    Num("docs/evaluation.md", "1.91", EVAL, "ratio_to_num_envs_1/2-processes", f2, "give **{}x** the throughput"),
    Num("docs/evaluation.md", "1.12", EVAL, "ratio_to_num_envs_1/2-local", f2, "one process give {}x ("),
    # ---- docs/benchmarks.md, PushT env speed
    Num(BM, "2000", PENV, "steps", d, "unwrapped env, {} uniform random actions per run"),
    Num(BM, "3", PENV, "rounds", d, "excluded), median of {} rounds, pymunk"),
    Num(BM, "7.3.1", PENV, "versions/pymunk", str, "median of 3 rounds, pymunk {}: 2,549"),
    Num(BM, "2,549", PENV, "steps_per_second/state", fx(",.0f"), "pymunk 7.3.1: {} (`state`)"),
    Num(BM, "3,236", PENV, "steps_per_second/keypoints", fx(",.0f"), "{} (`keypoints`),"),
    Num(BM, "2,655", PENV, "steps_per_second/environment_state_agent_pos", fx(",.0f"),
        "{} (`environment_state_agent_pos`), 647"),
    Num(BM, "647", PENV, "steps_per_second/pixels", fx(",.0f"), "{} (`pixels`), 570"),
    Num(BM, "570", PENV, "steps_per_second/pixels_agent_pos", fx(",.0f"), "{} (`pixels_agent_pos`) steps/s. This run"),
    Num(BM, "5.23", PENV, "load_average_at_start/0", f2, "(load average {} at the start, 4.95"),
    Num(BM, "4.95", PENV, "load_average_at_end/0", f2, "at the start, {} at the end), so these absolute"),
    # ---- docs/envs/pusht.md, "Speed" (both runs share the protocol)
    Num(PTE, "2000", PVS, "steps", same(d), "Every run steps the same {} actions", derive=lambda *v: v,
        more=(f"{PENV}:steps",)),
    Num(PTE, "300", PVS, "episode_steps", same(d), "on termination and every\n{} steps) are not timed",
        derive=lambda *v: v, more=(f"{PENV}:episode_steps",)),
    Num(PTE, "50", PVS, "warmup_steps", same(d), "each env first takes {} untimed steps", derive=lambda *v: v,
        more=(f"{PENV}:warmup_steps",)),
    Num(PTE, "3", PVS, "rounds", same(d), "The figures are medians over {}\nrounds.", derive=lambda *v: v,
        more=(f"{PENV}:rounds",)),
    Num(PTE, "6.11.1", PVS, "versions/pymunk", str, "so pip installed pymunk {} in the venv"),
    Num(PTE, "0.1.8", PVS, "gym_pusht/version", str, "pip install gym-pusht=={}"),
    Num(PTE, "0.1.8", PVS, "gym_pusht/version", str, "Both envs ran in one process, on gym-pusht {}, pymunk"),
    Num(PTE, "6.11.1", PVS, "versions/pymunk", str, "on gym-pusht 0.1.8, pymunk {}, pygame"),
    Num(PTE, "2.6.1", PVS, "versions/pygame", str, "pymunk 6.11.1, pygame {} and OpenCV"),
    Num(PTE, "4.14.0", PVS, "versions/opencv", str, "pygame 2.6.1 and OpenCV {}, on 2"),
    Num(PTE, "4.34", PVS, "load_average_at_start/0", f2, "(load average {} at the start, 5.16"),
    Num(PTE, "5.16", PVS, "load_average_at_end/0", f2, "at the start, {} at the end), so the absolute"),
    Num(PTE, "7.3.1", PENV, "versions/pymunk", str, "With pymunk {} (the main venv"),
    Num(PTE, "5.23", PENV, "load_average_at_start/0", f2, "load average {} at the start), ours ran"),
    Num(PTE, "2,549", PENV, "steps_per_second/state", fx(",.0f"), "ours ran at {} (`state`)"),
    Num(PTE, "3,236", PENV, "steps_per_second/keypoints", fx(",.0f"), "\n{} (`keypoints`), 2,655"),
    Num(PTE, "2,655", PENV, "steps_per_second/environment_state_agent_pos", fx(",.0f"),
        "{} (`environment_state_agent_pos`), 647"),
    Num(PTE, "647", PENV, "steps_per_second/pixels", fx(",.0f"), "{} (`pixels`) and 570"),
    Num(PTE, "570", PENV, "steps_per_second/pixels_agent_pos", fx(",.0f"), "570\n(`pixels_agent_pos`) steps/s"),
    # ---- docs/envs/maze2d.md
    Num("docs/envs/maze2d.md", "121,642", ENV, "steps_per_second", fx(",.0f"), "excluding resets: {} steps/s with"),
    # ---- docs/policies_imagenav.md, the training windows and the diagnosis
    Num(PI, "37%", NAV2_DIAG, "offline/training/windows_with_injected_noise", pct(0),
        "default collection {} of the frames have a burst step"),
    Num(PI, "37%", NAV2_DIAG, "offline/training/windows_with_injected_noise", pct(0),
        "the targets of {} of the training frames"),
    Num(PI, "3.5%", NAV, _nav("nomad", "success"), pct(1), "checkpoint reached {} success on the route suite"),
    Num(PI, "37%", NAV, _nav("vint", "success"), pct(0), "against {} for the ViNT-style regression"),
    Num(PI, "512", NAV2_DIAG, "offline/held_out/frames", d, "Offline, on {} frames drawn once"),
    Num(PI, "16", NAV2_DIAG, "closed_loop/nomad, DDPM-10/n", d, "runs rows of `fpg-gym eval imagenav` on the {}\n"),
    Num("docs/history/imagenav_v1.md", "37%", NAV_DIAG_V1, "offline/training/windows_with_injected_noise", pct(0),
        "injected noise in {} of the targets"),
    Num("docs/results/history/imagenav-v1/MODEL_CARD_imagenav.md", "37%", NAV_DIAG_V1,
        "offline/training/windows_with_injected_noise", pct(0), "so {} of the targets held"),
    # ---- docs/policies_imagenav.md, "Measured speed"
    Num(PI, "cpu (x86_64)", NAVLAT_NOW, "device", str, "the evaluation's guidance on the guided rows: {},"),
    Num(PI, "2", NAVLAT_NOW, "torch_threads", d, "{} torch threads, median of 15 rounds"),
    Num(PI, "15", NAVLAT_NOW, "repeats", d, "median of {} rounds with the rows interleaved"),
    Num(PI, "4.8", NAVLAT_NOW, "encode_ms", f1, "plus the transformer) takes {} ms and is included"),
    Num(PI, "6", NAV_VINT2_DIAG, "elapsed_s", f0, "the same command re-run,\n{} minutes", derive=lambda s: s / 60),
    Num(PI, "8", NAV2_DIAG, "elapsed_s", f0, "copies the earlier rows ({} minutes; the JSON", derive=lambda s: s / 60),
    Num(PI, "0.055", NAV2_DIAG, "offline/held_out/diffusion DDIM-4/mean_exec_err/mean", f3,
        "(executed waypoint {} m against 0.062 m"),
    Num(PI, "0.062", NAV2_DIAG, "offline/held_out/diffusion DDIM-4/exec_err/mean", f3, "against {} m with DDIM-4)"),
    Num(PI, "0.042", NAV2_DIAG, "offline/held_out/regression/exec_err/mean", f3, "regression's prediction\n  ({} m)"),
    Num(PI, "0.125", NAV2_DIAG, "closed_loop/nomad, noise drawn once per episode/success/mean", f3,
        "not less: {} success with 1.44"),
    Num(PI, "1.44", NAV2_DIAG, "closed_loop/nomad, noise drawn once per episode/collisions/mean", f2,
        "success with {} collisions per episode, against 0.312"),
    Num(PI, "0.312 / 0.88", NAV2_DIAG, "closed_loop/nomad, published (DDIM-4, waypoint 2, learned)",
        lambda v: f"{v['success']['mean']:.3f} / {v['collisions']['mean']:.2f}", "episode, against {} (16"),
    Num(PI, "16", NAV2_DIAG, "closed_loop/nomad, noise drawn once per episode/n", d, "against 0.312 / 0.88 ({}"),
    Num(PI, "0.068", NAV2_DIAG, "offline/held_out/regression/ade/mean", f3, "(0.068 m against 0.102 m".replace(
        "0.068", "{}")),
    Num(PI, "0.102", NAV2_DIAG, "offline/held_out/diffusion DDIM-4/ade/mean", f3, "against {} m with DDIM-4)"),
    Num(PI, "0.048", NAV2_DIAG, "offline/held_out/diffusion DDIM-4/min_ade/mean", f3, "best of 8 samples ({} m)"),
    Num(PI, "0.750", NAV2_DIAG, "closed_loop/vint, learned localisation/success/mean", f3,
        "and it reaches {} success with 0.25 collisions"),
    Num(PI, "0.25", NAV2_DIAG, "closed_loop/vint, learned localisation/collisions/mean", f2,
        "success with {} collisions per episode on the validation"),
    Num(PI, "0.250", NAV2_DIAG, "closed_loop/nomad, oracle localisation/success/mean", f3,
        "policy reaches {} success with 0.94"),
    Num(PI, "0.94", NAV2_DIAG, "closed_loop/nomad, oracle localisation/collisions/mean", f2,
        "success with {} collisions per episode, against"),
    Num(PI, "0.312 / 0.88", NAV2_DIAG, "closed_loop/nomad, published (DDIM-4, waypoint 2, learned)",
        lambda v: f"{v['success']['mean']:.3f} / {v['collisions']['mean']:.2f}", "against\n  {} with learned"),
    Num(PI, "0.688 / 0.31", NAV2_DIAG, "closed_loop/vint, oracle localisation",
        lambda v: f"{v['success']['mean']:.3f} / {v['collisions']['mean']:.2f}", "with the oracle either\n  ({})."),
    Num(PI, "0.063", NAV18_DIAG, "offline/training/diffusion DDIM-4/ade/mean", f3, "further (DDIM-4\n{} to 0.048)"),
    Num(PI, "0.048", NAV2_DIAG, "offline/training/diffusion DDIM-4/ade/mean", f3, "(DDIM-4\n0.063 to {})"),
    Num(PI, "0.106", NAV18_DIAG, "offline/held_out/diffusion DDIM-4/ade/mean", f3, "on held-out frames ({} to 0.102)"),
    Num(PI, "0.102", NAV2_DIAG, "offline/held_out/diffusion DDIM-4/ade/mean", f3, "(0.106 to {}): the gap"),
    Num(PI, "0.188 / 1.69", NAV18_DIAG, "closed_loop/nomad, published (DDIM-4, waypoint 2, learned)",
        lambda row: f"{row['success']['mean']:.3f} / {row['collisions']['mean']:.2f}", "row goes from {} to"),
    Num(PI, "0.312 / 0.88", NAV2_DIAG, "closed_loop/nomad, published (DDIM-4, waypoint 2, learned)",
        lambda row: f"{row['success']['mean']:.3f} / {row['collisions']['mean']:.2f}", "to {}, the same direction"),
    # ---- docs/fisher_normal.md (fisher_normal.json: tools/measure_fisher_normal.py; bench_latency_fisher.json)
    Num(FNP, "4", FN, "models/nomad/cosines/_states/candidates", same(d), "K = {} candidates, every reverse step",
        derive=lambda *v: v, more=tuple(f"{FN}:models/{m}/cosines/_states/candidates" for m in FN_MODELS[1:])),
    Num(FNP, "4", FN, "models/imagenav/cosines/_states/steps", d, "`builtin:imagenav`: DDIM {}\nsteps"),
    Num(FNP, "10", FN, "models/nomad/cosines/_states/steps", same(d), "the others DDPM {} steps",
        derive=lambda *v: v,
        more=(f"{FN}:models/pusht/cosines/_states/steps", f"{FN}:models/maze2d/cosines/_states/steps")),
    Num(FNP, "0.895", FN, "models/pusht/cosines/hutchinson-16/median", f3, "hutchinson-16 reaches only {} there"),
    Num(FNP, "0.973", FN, "models/pusht/cosines/subspace-8/median", f3, "and subspace-8 {})"),
    Num(FNP, "0.111–0.226", FN, "models", span(".3f", "–"), "direction on any model ({} against",
        derive=lambda ms: _fn(ms, "cosines", "ops (fpg-ops)", "median")),
    Num(FNP, "0.087–0.182", FN, "models", span(".3f", "–"), "against {} for a\nrandom direction",
        derive=lambda ms: _fn(ms, "cosines", "random direction", "median")),
    Num(FNP, "0.046", FN, "models", same(f3), "drift relative to `tg`'s at step length {} (the grid",
        derive=lambda ms: [s[7] for s in _fn(ms, "drift", "step_lengths")]),
    Num(FNP, "12", FN, "models/nomad/drift/rows", same(d), "States: {} rows x 3 reverse steps (NoMaD-sized, PushT)",
        derive=lambda *v: v, more=(f"{FN}:models/pusht/drift/rows",)),
    Num(FNP, "3", FN, "models/nomad/drift/reverse_steps", d, "12 rows x {} reverse steps", derive=len),
    Num(FNP, "3", FN, "models/pusht/drift/reverse_steps", d, "{} reverse steps (NoMaD-sized, PushT)", derive=len),
    Num(FNP, "3", FN, "models/maze2d/drift/reverse_steps", d, "4 x {} (Maze2D)", derive=len),
    Num(FNP, "3", FN, "models/imagenav/drift/reverse_steps", d, "16 x {} (ImageNav", derive=len),
    Num(FNP, "4", FN, "models/maze2d/drift/rows", d, "(NoMaD-sized, PushT), {} x 3 (Maze2D)"),
    Num(FNP, "16", FN, "models/imagenav/drift/rows", d, "(Maze2D), {} x 3 (ImageNav"),
    Num(FNP, "2.00", FN, "models", same(f2), "slope is {} on every model",
        derive=lambda ms: _fn(ms, "drift", "fpg (exact)", "slope_3e-4_3e-3")),
    Num(FNP, "1.75", FN_V4, "models/maze2d/drift/fpg (exact)/slope_3e-4_3e-3", f2, "it had been {} on Maze2D"),
    Num(FNP, "1.95–2.00", FN, "models", span(".2f", "–"), "slopes {} over\nthe whole range on every model",
        derive=lambda ms: _fn(ms, "drift", "fpg (exact)", "slope_0.005_0.2")),
    Num(FNP, "0.8–23.0%", FN, "models", lambda v: span(".1f", "–")(v) + "%", "with {} of `tg`'s drift",
        derive=lambda ms: [100 * v for v in _fn(ms, "drift", "fpg (exact)", "drift_vs_tg_at_0.05")]),
    Num(FNP, "1.48", V3 + "fisher_normal_maze2d.json", "models/maze2d/drift/fpg (exact)/slope_0.005_0.2", f2,
        "exact-normal slope over the whole range was {}"),
    Num(FNP, "1.01–1.73", FN, "models", span(".2f", "–"), "floor at the smallest steps ({} on",
        derive=lambda ms: _fn(ms, "drift", "fpg-fd (exact-fd)", "slope_3e-4_3e-3", only=("pusht", "maze2d"))),
    Num(FNP, "0.90–1.46x", FN, "models", lambda v: span(".2f", "–")(v) + "x", "drifts about as much as `tg` ({};",
        derive=lambda ms: _fn(ms, "drift", "fpg-ops", "drift_vs_tg_at_0.05")),
    Num(FNP, "0.961–0.999", FN, "models", span(".3f", "–"), "At cosine {} (subspace-8",
        derive=lambda ms: _fn(ms, "cosines", "subspace-8", "median")),
    Num(FNP, "1.00–1.31", FN, "models", span(".2f", "–"), "still first\norder (slopes {});",
        derive=lambda ms: _fn(ms, "drift", "subspace-8", "slope_0.005_0.2") + _fn(ms, "drift", "subspace-8",
                                                                                "slope_3e-4_3e-3")),
    Num(FNP, "1.8–2.7x", FN, "models", lambda v: span(".1f", "–")(v) + "x", "8 probes costs\n{} one probe",
        derive=lambda ms: [c["hutchinson-8"]["ms"] / c["hutchinson-1"]["ms"] for c in _fn(ms, "cost_per_estimate")]),
    Num(FNP, "16", FN, "models/nomad/cosines/_states/output_dims", same(d), "ImageNav, `D` = {}: one",
        derive=lambda *v: v, more=(f"{FN}:models/imagenav/cosines/_states/output_dims",)),
    Num(FNP, "2.3–2.8x", FN, "models", lambda v: span(".1f", "–")(v) + "x", "stacked pass) {} the one-probe estimate",
        derive=lambda ms: [c["exact"]["ms"] / c["hutchinson-1"]["ms"]
                           for c in _fn(ms, "cost_per_estimate", only=("nomad", "imagenav"))]),
    Num(FNP, "12–101", FN, "models", span(".0f", "–"), "it costs {} forward passes per",
        derive=lambda ms: _fn(ms, "cost_per_estimate", "exact", "x_forward")),
    Num(FNP, "64", FN, "models/maze2d/cosines/_states/output_dims", d, "with `D` (Maze2D: {}). Per decision"),
    Num(FNP, "1.7", FN, "models/maze2d/exact_ms_by_probe_chunk/8/ms", f1, "4 rows: {} s with `probe_chunk=8`",
        derive=lambda v: v / 1000),
    Num(FNP, "1.7", FN, "models/maze2d/exact_ms_by_probe_chunk/16/ms", f1, "`probe_chunk=8`, {} s with 16",
        derive=lambda v: v / 1000),
    Num(FNP, "1.4", FN, "models/maze2d/exact_ms_by_probe_chunk/64/ms", f1, "{} s with 64;",
        derive=lambda v: v / 1000),
    Num(FNP, "4", FNL, "rows/0/candidates", same(d), "per decision to the unguided row's (K = {}, TFDS",
        derive=lambda first, rows: [first] + [r["candidates"] for r in rows], more=(f"{FNL}:rows",)),
    Num(FNP, "3", FNL, "repeats", d, "blending), median of {} decisions"),
    Num(FNP, "2", FNL, "slow_repeats", d, "median of 3 decisions ({} for rows slower than 2 s"),
    Num(FNP, "2", FNL, "slow_row_s", fx("g"), "for rows slower than {} s, warm-up"),
    Num(FNP, "1", FNL, "torch_threads", d, "CPU, {}\nthread, on 2 cores shared"),
    Num(FNP, "3", FNL, "repeats", d, "With {} decisions per row on a busy machine"),
    Num(FNP, "11.3x", FNL, "rows", lambda v: f"{v:.1f}x", "10 steps — **not met**\n({} NoMaD-sized",
        derive=lambda rows: bench(rows, "nomad", "fpg", 10, "ratio_vs_none")),
    Num(FNP, "39x", FNL, "rows", lambda v: f"{v:.0f}x", "NoMaD-sized, {} DP-sized",
        derive=lambda rows: bench(rows, "diffusion_policy", "fpg", 10, "ratio_vs_none")),
    Num(FNP, "0.77–1.01x", FNL, "rows", lambda v: span(".2f", "–")(v) + "x", "at most 1.3x — met ({} in the four",
        derive=lambda rows: [r["ratio_vs_none"] for r in rows if r["method"] == "fpg-ops"]),
    Num(FNP, "4.0–5.3x", FNL, "rows", lambda v: span(".1f", "–")(v) + "x", "VJP-Fisher is {} here at 10 steps",
        derive=lambda rows: [bench(rows, m, "fpg-paper", 10, "ratio_vs_none") for m in ("nomad", "diffusion_policy")]),
    Num(FNP, "0.54", FNL, "rows", f2, "(hutchinson-8 {},",
        derive=lambda rows: bench(rows, "diffusion_policy", "fpg[hutchinson-8]", 4, "cosine_to_exact")),
    Num(FNP, "0.57", FNL, "rows", f2, "subspace-8 {}); on the shipped",
        derive=lambda rows: bench(rows, "diffusion_policy", "fpg[subspace-8]", 4, "cosine_to_exact")),
    Num(FNP, "0.973–0.999", FN, "models", span(".3f", "–"), "checkpoints subspace-8 is {} (table above)",
        derive=lambda ms: _fn(ms, "cosines", "subspace-8", "median", only=("pusht", "maze2d", "imagenav"))),
    Num(FNP, "64", FN, "models/maze2d/cosines/_states/output_dims", d, "on Maze2D (`D` = {})"),
    Num(FNP, "7x", FN, "models/maze2d/cost_per_estimate/exact/ms", lambda v: f"{v:.0f}x",
        "is {} cheaper than the exact",
        derive=lambda a, b: a / b, more=(f"{FN}:models/maze2d/cost_per_estimate/subspace-8/ms",)),
    Num(FNP, "0.995", FN, "models/maze2d/cosines/subspace-8/median", f3, "at cosine {} and first-order drift"),
    Num(FNP, "0.60", FN, "models/maze2d/drift/subspace-8/drift_vs_tg_at_0.05", f2, "drift ({} of `tg`'s there)"),
    Num(FNP, "1161", FN, "models", f0, "{} s for the first",
        derive=lambda ms: sum(m["seconds"] for m in ms.values())),
    Num(FNP, "272, 282, 411 and 197", FN, "models",
        lambda v: ", ".join(f"{x:.0f}" for x in v[:-1]) + f" and {v[-1]:.0f}", "first ({} s for the NoMaD-sized",
        derive=lambda ms: _fn(ms, "seconds")),
    Num(FNP, "18", FN, "models/maze2d/seconds_updates/0", f0, "ImageNav), {} s for the update"),
    Num(FNP, "366", FN, "models/maze2d/seconds_updates/1", f0, "`--models maze2d --update`, {} s)"),
    Num(FNP, "374", FN, "models/maze2d/seconds_updates/2", f0, "(the same command, {} s)"),
    Num(FNP, "171", FN, "models/imagenav/seconds_updates/0", f0, "`--models imagenav --update`:\n{} s for v2"),
    Num(FNP, "171", FN, "models/imagenav/seconds_updates/1", f0, "step 18,000, {} s for step 24,000"),
    Num(FNP, "252", FN, "models/imagenav/seconds_updates/2", f0, "and {} s for v5, the shipped one"),
    Num(FNP, "0.998", FN_NAV2, "models/imagenav/cosines/subspace-8/median", f3, "median cosine was {}, v5's"),
    Num(FNP, "0.999", FN, "models/imagenav/cosines/subspace-8/median", f3, "v5's is {})."),
    Num(FNP, "636", FNL, "seconds", f0, "{} s for the latency rows"),
    Num(FNP, "16", FN, "models/nomad/cosines/_states/output_dims", d, "the exact normal over {} directions"),
    Num(FNP, "10", LAT, "repeats", d, "`docs/results/bench_latency.json`, with {}\nrounds"),
    Num(FNP, "0.77", FNL, "rows", f2, "ratios\nas far from 1 as {} are noise",
        derive=lambda rows: min(r["ratio_vs_none"] for r in rows if r["method"] in ("tg", "fpg-ops"))),
]

# ---- docs/guidance_study_pusht.md: the keep-out study (validation seeds), then its gamma on the test seeds
NUMBERS += [
    Num(GSP, "25.1", FN, "models/pusht/cost_per_estimate/exact/x_forward", f1, "one exact normal costs {} forward"),
    Num(GSP, "41", PTKO_VAL, "seconds", f0, "seeds 50,000-50,049; {} minutes on 2 shared cores",
        derive=lambda s: s / 60),
    Num(GSP, "0.070", PTKO_VAL, _KO(0, "keep_out_rate"), f3, "falls at every gamma, from {} unguided"),
    Num(GSP, "0.003", PTKO_VAL, _KO(9, "keep_out_rate"), f3, "unguided to {} at 32 px"),
    Num(GSP, "0.893", PTKO_VAL, _KO(0, "mean_score"), f3, "The score falls with it, from {} to"),
    Num(GSP, "0.783", PTKO_VAL, _KO(9, "mean_score"), f3, "0.893 to\n  {}: keeping"),
    Num(GSP, "0.024", PTKO_VAL, _KO(5, "keep_out_rate"), f3, "halves the steps inside\n  ({} against 0.070)"),
    Num(GSP, "0.874", PTKO_VAL, _KO(5, "mean_score"), f3, "the score within 0.05 ({} against 0.893)"),
    Num(GSP, "8", PTKO_VAL, "rows", f0, "**The rule picks gamma = {} px.**",
        derive=lambda rows: _choose_pusht_gamma(rows)),
    Num(GSP, "0.032", PTKO_VAL, _KO(6, "keep_out_rate"), f3, "8 px, {} against 0.024 steps inside"),
    Num(GSP, "0.888", PTKO_VAL, _KO(6, "mean_score"), f3, "with scores of {} against 0.874"),
    Num(GSP, "0.860", PTKO_VAL, _KO(0, "violation_rate"), f3, "most episodes touch the disc ({})"),
    Num(GSP, "8", PTKO_TEST, "settings/gammas/0", f0, "## Results on the test seeds, at gamma = {} px"),
    Num(GSP, "8.0", PTKO_TEST, "settings/gammas/0", f1, "--gammas {} \\"),
    Num(GSP, "38%", PTKO_TEST, "rows", pct(0), "cuts the steps inside the disc by {} (0.085 to 0.052)",
        derive=lambda rows: 1 - rows[1]["keep_out_rate"] / rows[0]["keep_out_rate"]),
    Num(GSP, "0.085", PTKO_TEST, _KO(0, "keep_out_rate"), f3, "by 38% ({} to 0.052)"),
    Num(GSP, "0.052", PTKO_TEST, _KO(1, "keep_out_rate"), f3, "(0.085 to {}), less than"),
    Num(GSP, "0.044", PTKO_TEST, "rows", f3, "validation seeds, for {} of score",
        derive=lambda rows: rows[0]["mean_score"] - rows[1]["mean_score"]),
    Num(GSP, "0.054", PTKO_TEST, _KO(2, "keep_out_rate"), f3, "TG** ({} steps inside, score 0.788)"),
    Num(GSP, "0.788", PTKO_TEST, _KO(2, "mean_score"), f3, "steps inside, score {})"),
    Num(GSP, "0.054", PTKO_EXACT, _KO(0, "keep_out_rate"), f3, "either: {} of the steps inside"),
    Num(GSP, "0.810", PTKO_EXACT, _KO(0, "mean_score"), f3, "a\nscore of {}, against"),
    Num(GSP, "0.052", PTKO_TEST, _KO(1, "keep_out_rate"), f3, "against {} and 0.792 for raw"),
    Num(GSP, "0.792", PTKO_TEST, _KO(1, "mean_score"), f3, "0.052 and {} for raw"),
    Num(GSP, "8", PTKO_EXACT, "settings/gammas/0", f0, "--methods fpg+tg --gammas {} --no-baseline"),
    Num(GSP, "993", PTKO_EXACT, "seconds", f0, "The row took {} s, against"),
    Num(GSP, "219", PTKO_TEST, "seconds", f0, "s, against {} s for the three rows"),
    Num(GSP, "0.835", PUSHT4, "methods/none/mean_score", f3, "none` row on the same seeds (score {} in"),
    # ---- docs/guidance_study_imagenav.md: the clearance study (validation routes), then its gamma on the suite
    Num(GSN18, "16", NAV18_CS_VAL, "routes", d, "(16\nroutes, one episode each", derive=len),
    Num(GSN18, "21", NAV18_CS_VAL, "seconds", f0, "one episode each; {} minutes on 2 cores", derive=lambda s: s / 60),
    Num(GSN18, "1.69", NAV18_CS_VAL, _KO(0, "collisions"), f2, "from {} per episode unguided"),
    Num(GSN18, "0.38", NAV18_CS_VAL, _KO(5, "collisions"), f2, "unguided to {} at 0.3 m"),
    Num(GSN18, "0.312", NAV18_CS_VAL, _KO(5, "success"), f3, "Success does not fall with them ({} and 0.438"),
    Num(GSN18, "0.438", NAV18_CS_VAL, _KO(6, "success"), f3, "(0.312 and {} at 0.3 m"),
    Num(GSN18, "0.188", NAV18_CS_VAL, _KO(0, "success"), f3, "against {} unguided)"),
    Num(GSN18, "22.1", NAV18_CS_VAL, _KO(5, "path_length"), f1, "({} m for `tg` at 0.3 m"),
    Num(GSN18, "14.3", NAV18_CS_VAL, _KO(0, "path_length"), f1, "at 0.3 m against {} m)"),
    Num(GSN18, "0.3", NAV18_CS_VAL, "gamma_choice/gamma", fx("g"), "**The rule picks gamma = {} m**"),
    *_clearance_test_numbers(GSN18, NAV18_CS_TEST),
    Num(GSN18, "33", NAV18_CS_TEST, "seconds", f0, "after the choice above; {} minutes; figure",
        derive=lambda s: s / 60),
    Num(GSN18, "26.3%", NAV18_EVAL, _nav("nomad", "success"), pct(1), "imagenav_v2_step18000.md): {} success"),
    Num(GSN18, "1.39", NAV18_EVAL, _nav("nomad", "collisions"), f2, "26.3% success, {} collisions per episode"),
    Num(GSN18, "0.18", NAV18_CS_TEST, _KO(0, "collisions"), f2, "collisions on the test routes**: {} and 0.19"),
    Num(GSN18, "0.19", NAV18_CS_TEST, _KO(1, "collisions"), f2, "0.18 and {}\n  per episode against 1.39"),
    Num(GSN18, "1.39", NAV18_EVAL, _nav("nomad", "collisions"), f2, "per episode against {} unguided"),
    Num(GSN18, "1.09", NAV18_EVAL, _nav("nomad+fpg", "collisions"), f2, "`nomad+fpg` had {}."),
    Num(GSN18, "0.281", NAV18_CS_TEST, _KO(0, "success"), f3, "cost success**: {} (`tg`)"),
    Num(GSN18, "0.351", NAV18_CS_TEST, _KO(1, "success"), f3, "and {} (`fpg-ops+tg`) against"),
    Num(GSN18, "0.263", NAV18_EVAL, _nav("nomad", "success"), f3, "against {} unguided. The paths"),
    Num(GSN18, "24.9", NAV18_CS_TEST, _KO(0, "path_length"), f1, "longer ({} and 22.4 m"),
    Num(GSN18, "22.4", NAV18_CS_TEST, _KO(1, "path_length"), f1, "(24.9 and {} m against"),
    Num(GSN18, "13.0", NAV18_EVAL, _nav("nomad", "path_length"), f1, "against {} m unguided)"),
    Num(GSN18, "0.351", NAV18_CS_TEST, _KO(1, "success"), f3, "same step length: {} against 0.281"),
    Num(GSN18, "57", NAV18_CS_TEST, _KO(1, "n"), d, "not shown by {} episodes"),
    # ---- docs/imagenav_results.md with the shipped checkpoint (v2, step 24,000): protocol and table
    *_imagenav_protocol_numbers(IN2, NAV2_EVAL),
    Num(IN2, "57", NAV2_EVAL, "methods/nomad/overall/n", d, "of these rows, over the same {} episodes"),
    Num(IN2, "21.1%", NAV2_EVAL, _nav("nomad", "success"), pct(1), "it reaches {} success with\n  1.16"),
    Num(IN2, "1.16", NAV2_EVAL, _nav("nomad", "collisions"), f2, "success with\n  {} collisions per episode"),
    Num(IN2, "26.3%", NAV18_EVAL, _nav("nomad", "success"), pct(1), "Step 18,000 reached {} / 1.39"),
    Num(IN2, "1.39", NAV18_EVAL, _nav("nomad", "collisions"), f2, "reached 26.3% / {} on the same"),
    Num(IN2, "3.5%", NAV, _nav("nomad", "success"), pct(1), "and v1 {} / 4.72"),
    Num(IN2, "4.72", NAV, _nav("nomad", "collisions"), f2, "and v1 3.5% / {} ([history]"),
    # ---- docs/policies_imagenav.md: the v3 data probe
    Num(PI, "1,183", NAV_V3_TRAIN, "data/seconds", fx(",.0f"), "The collection took {} s (2,400"),
    Num(PI, "2,400", NAV_V3_TRAIN, "data/episodes", fx(","), "took 1,183 s ({} episodes"),
    Num(PI, "217,805", NAV_V3_TRAIN, "data/steps", fx(","), "episodes, {} frames, 2,395"),
    Num(PI, "2,395", NAV_V3_TRAIN, "data/successes", fx(","), "frames, {} reach the goal)"),
    Num(PI, "4,601", NAV_V3_TRAIN, "nomad/elapsed_s", fx(",.0f"), "run took {} s for 24,000 steps"),
    Num(PI, "24,000", NAV_V3_TRAIN, "nomad/steps", fx(","), "4,601 s for {} steps on 2 cores"),
    Num(PI, "0.0730", NAV_V3_TRAIN, "nomad/final_loss", fx(".4f"), "(final loss {}, action 0.0257)"),
    Num(PI, "0.0257", NAV_V3_TRAIN, "nomad/final_action_loss", fx(".4f"), "0.0730, action {})"),
    Num(PI, "1,250", NAV_V3_TRAIN, "vint/elapsed_s", fx(",.0f"), "the ViNT-style run {} s"),
    Num(PI, "12,000", NAV_V3_TRAIN, "vint/steps", fx(","), "for {} steps (final loss 0.2219)"),
    Num(PI, "0.2219", NAV_V3_TRAIN, "vint/final_loss", fx(".4f"), "steps (final loss {}). On the 48"),
    Num(PI, "48", NAV_CHOICE_V3, "rows/0/episodes", d, "On the {} validation episodes:"),
    Num(PI, "5,130", NAV_V4_TRAIN, "nomad/elapsed_s", fx(",.0f"), "The run took {} s for 12,000 steps"),
    Num(PI, "12,000", NAV_V4_TRAIN, "nomad/steps", fx(","), "5,130 s for {} steps on 2 cores"),
    Num(PI, "0.0718", NAV_V4_TRAIN, "nomad/final_loss", fx(".4f"), "final loss {}, action 0.0238"),
    Num(PI, "0.0238", NAV_V4_TRAIN, "nomad/final_action_loss", fx(".4f"), "0.0718, action {}, against"),
    Num(PI, "0.0730", NAV_V3_TRAIN, "nomad/final_loss", fx(".4f"), "against v3's\n{} and 0.0257"),
    Num(PI, "0.0257", NAV_V3_TRAIN, "nomad/final_action_loss", fx(".4f"), "0.0730 and {} after 24,000"),
    Num(PI, "0", NAV_V4_TRAIN, "nomad/train_config/goal_mask_prob", f0, "--keep-every 3000 --goal-mask-prob {}\n"),
    Num(PI, "48", NAV_CHOICE_V4, "rows/1/episodes", d, "On the {}\nvalidation episodes, beside"),
    Num(PI, "3,947", NAV_V5_TRAIN, "nomad/elapsed_s", fx(",.0f"), "The run took {} s for 12,000 steps"),
    Num(PI, "12,000", NAV_V5_TRAIN, "nomad/steps", fx(","), "3,947 s for {} steps on 2 cores"),
    Num(PI, "0.0639", NAV_V5_TRAIN, "nomad/final_loss", fx(".4f"), "(final loss {}, action 0.0159;"),
    Num(PI, "0.0159", NAV_V5_TRAIN, "nomad/final_action_loss", fx(".4f"), "0.0639, action {}; the action loss"),
    Num(PI, "0", NAV_V5_TRAIN, "nomad/train_config/goal_mask_prob", f0, "--goal-mask-prob {} --prediction sample"),
    Num(PI, "0.000024", NAV_V5_TRAIN, "schedule/abar_last", fx(".6f"), "training step `abar` is {}, so the"),
    Num(PI, "204", NAV_V5_TRAIN, "schedule/x0_amplification_last", fx(".0f"), "error\namplified {} times"),
    Num(PI, "48", NAV_CHOICE_V5, "rows/1/episodes", d, "On the {} validation episodes, beside v4's"),
    Num(PI, "0.562", NAV_CHOICE_V5, "rows/1/success_rate", f3, "`builtin:imagenav` ({} against 0.312) and"),
    Num(PI, "0.312", NAV_CHOICE_V5, "rows/0/success_rate", f3, "(0.562 against {}) and\n  does not"),
    Num(PI, "0.96", NAV_CHOICE_V5, "rows/1/collisions", f2, "collide more ({} against 0.98 per episode)"),
    Num(PI, "0.98", NAV_CHOICE_V5, "rows/0/collisions", f2, "(0.96 against {} per episode), so the rule"),
    Num(PI, "0.562", NAV_CHOICE_V5, "rows/1/success_rate", f3, "keeps v4's success ({}\n  against 0.521)"),
    Num(PI, "0.521", NAV_CHOICE_V4, "rows/1/success_rate", f3, "(0.562\n  against {}) and halves"),
    Num(PI, "0.96", NAV_CHOICE_V5, "rows/1/collisions", f2, "halves its collisions ({} against 2.06 per"),
    Num(PI, "2.06", NAV_CHOICE_V4, "rows/1/collisions", f2, "(0.96 against {} per episode). Fewer"),
    Num(PI, "0.417", NAV_CHOICE_V5, "rows/1/collision_episodes", f3, "touch a wall ({}\n  against 0.479)"),
    Num(PI, "0.479", NAV_CHOICE_V4, "rows/1/collision_episodes", f3, "(0.417\n  against {}), and far"),
    Num(PI, "10", NAV_CHOICE_V5, "rows/1/collision_cap", d, "collision cap of {} contacts"),
    Num(PI, "0.042", NAV_CHOICE_V5, "rows/1/capped_episodes", f3, "contacts ({} against 0.125)"),
    Num(PI, "0.125", NAV_CHOICE_V4, "rows/1/capped_episodes", f3, "(0.042 against {}). Those capped"),
    Num(PI, "61%", NAV_CHOICE_V4, "rows/1/collisions_in_capped", fx(".0%"), "episodes held {} of v4's collisions"),
    Num(PI, "0.750", VINT_CHOICE_V3, "rows/2/success_rate", f3, "baseline reaches {} on the same validation"),
    Num(PI, "512", NAV_DIAG_V5, "offline/held_out/frames", d, "On the same {} held-out frames"),
    Num(PI, "0.561", NAV_V5_NOMAD, _nav("nomad", "success"), f3, "It reaches {} [0.433, 0.682] success"),
    Num(PI, "[0.433, 0.682]", NAV_V5_NOMAD, "methods/nomad/overall/success/ci", lambda v: _ci(v, ".3f"),
        "0.561 {} success with"),
    Num(PI, "1.47", NAV_V5_NOMAD, _nav("nomad", "collisions"), f2, "success with {} [0.70, 2.24] collisions"),
    Num(PI, "[0.70, 2.24]", NAV_V5_NOMAD, "methods/nomad/overall/collisions/ci", lambda v: _ci(v, ".2f"),
        "1.47 {} collisions per episode"),
    Num(PI, "57", NAV_V5_NOMAD, "methods/nomad/overall/n", d, "per episode over {} episodes, against"),
    Num(PI, "0.211", NAV2_EVAL, _nav("nomad", "success"), f3, "v2's {} / 1.16 (shipped then)"),
    Num(PI, "1.16", NAV2_EVAL, _nav("nomad", "collisions"), f2, "v2's 0.211 / {} (shipped then)"),
    Num(PI, "0.737", NAV2_EVAL, _nav("vint", "success"), f3, "baseline's {} / 0.26 on the same"),
    Num(PI, "0.26", NAV2_EVAL, _nav("vint", "collisions"), f2, "0.737 / {} on the same episodes"),
    Num(PI, "57", NAV_V5_FULL, "methods/full/overall/n", d, "run once\non the same {} episodes:"),
    Num(PI, "0.702", NAV_V5_FULL, _nav("full", "success"), f3, "It reaches {} [0.573, 0.805] success"),
    Num(PI, "[0.573, 0.805]", NAV_V5_FULL, "methods/full/overall/success/ci", lambda v: _ci(v, ".3f"),
        "0.702 {} success with 0.39"),
    Num(PI, "0.39", NAV_V5_FULL, _nav("full", "collisions"), f2, "success with {} [0.01, 0.76] collisions"),
    Num(PI, "[0.01, 0.76]", NAV_V5_FULL, "methods/full/overall/collisions/ci", lambda v: _ci(v, ".2f"),
        "0.39 {} collisions per episode. Paired"),
    Num(PI, "+0.14 [+0.00, +0.28]", NAV_V5_FULL, "methods/full/by_route/open-0-0/success/0",
        lambda v: f"{v[0]:+.2f} [{v[1]:+.2f}, {v[2]:+.2f}]", "that is {} success and",
        derive=lambda _, full, nomad: _paired(full, nomad, "success"),
        more=(f"{NAV_V5_FULL}:methods/full", f"{NAV_V5_NOMAD}:methods/nomad")),
    Num(PI, "-1.09 [-1.78, -0.39]", NAV_V5_FULL, "methods/full/by_route/open-0-0/collisions/0",
        lambda v: f"{v[0]:+.2f} [{v[1]:+.2f}, {v[2]:+.2f}]", "success and {} collisions per episode",
        derive=lambda _, full, nomad: _paired(full, nomad, "collisions"),
        more=(f"{NAV_V5_FULL}:methods/full", f"{NAV_V5_NOMAD}:methods/nomad")),
    Num(PI, "0.737", NAV2_EVAL, _nav("vint", "success"), f3, "the ViNT-style baseline's {} / 0.26. Bar chart"),
    Num(PI, "0.26", NAV2_EVAL, _nav("vint", "collisions"), f2, "baseline's 0.737 / {}. Bar chart"),
    Num(PI, "0.042", NAV_DIAG_V5, "offline/held_out/diffusion DDPM-10/mean_exec_err/mean", f3,
        "baseline's prediction ({} m both)"),
    Num(PI, "0.042", NAV_DIAG_V5, "offline/held_out/regression/exec_err/mean", f3, "prediction ({} m both)"),
    Num(PI, "0.050", NAV_DIAG_V5, "offline/held_out/diffusion DDIM-4/mean_exec_err/mean", f3,
        "closer than v4's and v2's ({} m against 0.059"),
    Num(PI, "0.059", NAV_DIAG_V4, "offline/held_out/diffusion DDIM-4/mean_exec_err/mean", f3,
        "(0.050 m against {}\nand 0.055)"),
    Num(PI, "0.055", NAV2_DIAG, "offline/held_out/diffusion DDIM-4/mean_exec_err/mean", f3, "0.059\nand {}). This is"),
    Num(PI, "0.521", NAV_CHOICE_V4, "rows/1/success_rate", f3, "more often than `builtin:imagenav` ({} against"),
    Num(PI, "0.312", NAV_CHOICE_V4, "rows/0/success_rate", f3, "(0.521 against {}) but collides"),
    Num(PI, "2.06", NAV_CHOICE_V4, "rows/1/collisions", f2, "more ({} against 0.98 per episode)"),
    Num(PI, "0.98", NAV_CHOICE_V4, "rows/0/collisions", f2, "(2.06 against {} per episode)"),
    Num(PI, "0.521", NAV_CHOICE_V3, "rows/2/success_rate", f3, "validation success\n  exactly ({} both)"),
    Num(PI, "2.06", NAV_CHOICE_V4, "rows/1/collisions", f2, "collisions either ({} against v3's 1.77"),
    Num(PI, "1.77", NAV_CHOICE_V3, "rows/2/collisions", f2, "(2.06 against v3's {}; the intervals"),
    Num(PI, "0.312", NAV_CHOICE_V3, "rows/0/success_rate", f3, "validation success from {} to 0.521"),
    Num(PI, "0.521", NAV_CHOICE_V3, "rows/2/success_rate", f3, "from 0.312 to {} at step 24,000"),
    Num(PI, "0.98", NAV_CHOICE_V3, "rows/0/collisions", f2, "from {} to 1.77 per episode"),
    Num(PI, "1.77", NAV_CHOICE_V3, "rows/2/collisions", f2, "from 0.98 to {} per episode"),
    Num(PI, "48", NAV_CHOICE_V3, "rows/2/episodes", d, "intervals overlap at {} episodes"),
    Num(PI, "0.250", VINT_CHOICE_V3, "rows/0/success_rate", f3, "from {} /\n  0.69 to 0.750"),
    Num(PI, "0.69", VINT_CHOICE_V3, "rows/0/collisions", f2, "0.250 /\n  {} to 0.750 / 0.25"),
    Num(PI, "0.750", VINT_CHOICE_V3, "rows/2/success_rate", f3, "0.69 to {} / 0.25 at step"),
    Num(PI, "0.25", VINT_CHOICE_V3, "rows/2/collisions", f2, "0.750 / {} at step 6,000"),
    Num(PI, "6,000", VINT_CHOICE_V3, "rows/2/train_step", fx(","), "0.25 at step {} (steps"),
    Num(PI, "0.312", NAV_CHOICE_V3, "rows/0/success_rate", f3, "baseline ({} against 0.250)"),
    Num(PI, "0.250", VINT_CHOICE_V3, "rows/0/success_rate", f3, "baseline (0.312 against {})"),
    Num(PI, "0.521", NAV_CHOICE_V3, "rows/2/success_rate", f3, "trails it ({} against 0.750)"),
    Num(PI, "0.750", VINT_CHOICE_V3, "rows/2/success_rate", f3, "trails it (0.521 against {})"),
    Num(PI, "1.77", NAV_CHOICE_V3, "rows/2/collisions", f2, "allows ({} against at most 1)"),
    Num(IN2, "0.312", NAV_CHOICE, "rows/1/success_rate", f3, "on both counts ({} against 0.250 success)"),
    Num(IN2, "0.250", NAV_CHOICE, "rows/0/success_rate", f3, "(0.312 against {} success)"),
    Num(IN2, "[0.17, 0.39]", NAV18_EVAL, "methods/nomad/overall/success/ci", lambda ci: _ci(ci, ".2f"),
        "success interval was {})"),
    Num(IN2, "793", NAV2_EVAL, "methods/nomad/wall_time_s", f0, "the re-run `nomad` row took {} s here"),
    Num(IN2, "448", NAV_VINT2_EVAL, "methods/nomad/wall_time_s", f0, "took 793 s here, against {} s there"),
    Num(IN2, "73.7%", NAV2_EVAL, _nav("vint", "success"), pct(1), "(v3), it reaches {} success with\n  0.26"),
    Num(IN2, "0.26", NAV2_EVAL, _nav("vint", "collisions"), f2, "success with\n  {} collisions per episode"),
    Num(IN2, "21.1%", NAV2_EVAL, _nav("nomad", "success"), pct(1), "NoMaD-style policy's {} / 1.16"),
    Num(IN2, "1.16", NAV2_EVAL, _nav("nomad", "collisions"), f2, "policy's 21.1% / {}. The v2"),
    Num(IN2, "21.1%", NAV_VINT2_EVAL, _nav("vint", "success"), pct(1), "reached {} / 0.74 on these episodes"),
    Num(IN2, "0.74", NAV_VINT2_EVAL, _nav("vint", "collisions"), f2, "reached 21.1% / {} on these episodes"),
    Num(IN2, "36.8%", NAV, _nav("vint", "success"), pct(1), "trained on every frame, {}. On the"),
    Num(IN2, "0.521", NAV_CHOICE_V3, "rows/2/success_rate", f3, "2,400 episodes reached {} success"),
    Num(IN2, "0.750", VINT_CHOICE_V3, "rows/2/success_rate", f3, "against the baseline's {}, and"),
    Num(IN2, "38.6%", NAV2_EVAL, _nav("full", "success"), pct(1), "blending reaches {} success with 0.35"),
    Num(IN2, "0.35", NAV2_EVAL, _nav("full", "collisions"), f2, "success with {} collisions\n  per episode"),
    # (success per episode is a bool: the first input is one episode's, so the perturbation test flips it)
    Num(IN2, "+0.18 [+0.02, +0.33]", NAV2_EVAL, "methods/full/by_route/open-0-0/success/0",
        lambda v: f"{v[0]:+.2f} [{v[1]:+.2f}, {v[2]:+.2f}]", "it gains {} success",
        derive=lambda _, ms: _paired(ms["full"], ms["nomad"], "success"), more=(f"{NAV2_EVAL}:methods",)),
    Num(IN2, "0.81 [0.36, 1.25]", NAV2_EVAL, "methods", lambda v: f"{-v[0]:.2f} [{-v[2]:.2f}, {-v[1]:.2f}]",
        "cuts {} collisions per episode", derive=lambda ms: _paired(ms["full"], ms["nomad"], "collisions")),
    Num(IN2, "0.77", NAV2_EVAL, _nav("nomad+fpg", "collisions"), f2, "lowers collisions to {} and leaves"),
    Num(IN2, "22.8%", NAV2_EVAL, _nav("nomad+fpg", "success"), pct(1), "leaves success at {}; its paired"),
    Num(IN2, "21.1%", NAV2_EVAL, _nav("nomad", "success"), pct(1), "Success >= 50% (measured {})"),
    Num(IN2, "73.7%", NAV2_EVAL, _nav("vint", "success"), pct(1), ">= the ViNT-style baseline ({});"),
    Num(IN2, "1.16", NAV2_EVAL, _nav("nomad", "collisions"), f2, "(measured {}; the `full` row reaches 0.35)"),
    Num(IN2, "0.35", NAV2_EVAL, _nav("full", "collisions"), f2, "the `full` row reaches {})."),
    Num(IN2, "12.7–16.0", NAV2_EVAL, "methods", span(".1f", "–"), "successful episodes are {} m against",
        derive=lambda ms: [v["overall"]["path_length_successful"]["mean"] for k, v in ms.items() if k != "expert"]),
    Num(IN2, "12.5", NAV2_EVAL, "methods/expert/overall/path_length_successful/mean", f1, "the expert's {} m."),
    Num(IN2, "15", NAV2_LAT, "repeats", d, "median of {} rounds, with the rows interleaved"),
    Num(IN2, "105", NAV2_UNC, "n_perturbed_decisions/noise", d, "separates the {} decisions inside"),
    Num(IN2, "589", NAV2_UNC, "n_nominal_decisions", d, "windows from the {}\ndecisions"),
    Num(IN2, "0.619", NAV2_UNC, "auroc/occlusion", f3, "rises under occlusion (AUROC {})"),
    Num(IN2, "0.543", NAV2_UNC, "auroc/noise", f3, "a little under camera noise ({})"),
    Num(IN2, "0.466", NAV2_UNC, "auroc/wrong_goal", f3, "falls under a wrong goal image ({})"),
    Num(IN2, "0.615", NAV18_UNC, "auroc/noise", f3, "Step 18,000 gave {}, 0.640 and 0.536"),
    Num(IN2, "0.640", NAV18_UNC, "auroc/occlusion", f3, "gave 0.615, {} and 0.536"),
    Num(IN2, "0.536", NAV18_UNC, "auroc/wrong_goal", f3, "0.615, 0.640 and {}\n([history]"),
    Num(IN2, "0.430", UNC, "auroc/noise", f3, "v1 {}, 0.503 and 0.471"),
    Num(IN2, "0.503", UNC, "auroc/occlusion", f3, "v1 0.430, {} and 0.471"),
    Num(IN2, "0.471", UNC, "auroc/wrong_goal", f3, "0.430, 0.503 and {}."),
    Num(IN2, "0.543", NAV2_UNC, "auroc/pooled", f3, "Pooled, {}: on 5 routes"),
    Num(IN2, "3.0", NAV2_LAT, "encode_ms", f1, "Encoding\ntakes {} ms;"),
    Num(IN2, "76.8", NAV2_LAT, "rows", f1, "FPG-OPS at 4 steps ({} ms)", derive=lambda r: lat(r, "fpg-ops", 4)),
    Num(IN2, "74.9", NAV2_LAT, "rows", f1, "NoMaD at 10 steps ({} ms)", derive=lambda r: lat(r, "nomad", 10)),
    Num(IN2, "1.9", NAV2_LAT, "rows", f1, "**Not met**, by {} ms",
        derive=lambda r: lat(r, "fpg-ops", 4) - lat(r, "nomad", 10)),
    Num(IN2, "2.48", NAV2_LAT, "rows", f2, "FPG-OPS costs {}x (10 steps)",
        derive=lambda r: lat(r, "fpg-ops", 10) / lat(r, "nomad", 10)),
    Num(IN2, "2.11", NAV2_LAT, "rows", f2, "and {}x (4 steps) of unguided",
        derive=lambda r: lat(r, "fpg-ops", 4) / lat(r, "nomad", 4)),
    Num(IN2, "1.28", NAV2_LAT, "rows", f2, "  {}x / 1.15x without it",
        derive=lambda r: lat(r, "fpg-ops-no-tfds", 10) / lat(r, "nomad", 10)),
    Num(IN2, "1.15", NAV2_LAT, "rows", f2, "  1.28x / {}x without it",
        derive=lambda r: lat(r, "fpg-ops-no-tfds", 4) / lat(r, "nomad", 4)),
    Num(IN2, "573", NAV2_LAT, "rows", f0, "VJP-Fisher costs {} ms at 10 steps",
        derive=lambda r: lat(r, "vjp-fisher", 10)),
    Num(IN2, "3.1", NAV2_LAT, "rows", f1, "at 10 steps, {}x FPG-OPS.",
        derive=lambda r: lat(r, "vjp-fisher", 10) / lat(r, "fpg-ops", 10)),
    Num(IN2, "66.9", NAV2_LAT, "rows", f1, "4 steps) takes **{} ms**", derive=lambda r: lat(r, "full", 4)),
    *_imagenav_render_numbers(IN2),
    Num(IN2, "57", NAV2_ABL, "methods/nomad+blend/overall/n", d, "Dirichlet) instead, without and with "
        "FPG-OPS guidance. {} episodes per row"),
    Num(IN2, "+0.16", NAV2_EVAL, "methods/full/by_route/open-0-0/success/0", lambda v: f"{v[0]:+.2f}",
        "raises success by {} (TFDS weights", derive=lambda _, ms: _paired(ms["full"], ms["nomad+fpg"], "success"),
        more=(f"{NAV2_EVAL}:methods",)),
    Num(IN2, "+0.18", NAV2_ABL, "methods/nomad+fpg+randblend/by_route/open-0-0/success/0",
        lambda v: f"{v[0]:+.2f}", "and {} (random weights) over",
        derive=lambda _, abl, ms: _paired(abl["nomad+fpg+randblend"], ms["nomad+fpg"], "success"),
        more=(f"{NAV2_ABL}:methods", f"{NAV2_EVAL}:methods")),
    Num(IN2, "−0.11 [−0.51, +0.30]", NAV2_ABL, "methods/nomad+blend/by_route/open-0-0/collisions",
        lambda v: minus("+.2f")(v[0]).lstrip("+") + f" [{minus('+.2f')(v[1])}, {minus('+.2f')(v[2])}]",
        "(TFDS weights: {} collisions)",
        derive=lambda _, abl, ms: _paired(abl["nomad+blend"], ms["nomad"], "collisions"),
        more=(f"{NAV2_ABL}:methods", f"{NAV2_EVAL}:methods")),
    # ---- docs/imagenav_results.md: the full row with the stable step
    Num(IN2, "0.3", NAV2_STABLE, "settings/gamma", fx("g"), "--guidance-step stable --gamma {} --repeats 3"),
    Num(IN2, "0.3", NAV2_CS_VAL, "gamma_choice/gamma", fx("g"), "gamma it chose on the validation routes ({} m"),
    Num(IN2, "0.5", NAV2_EVAL, "settings/gamma", fx("g"), "of the paper step at γ = {}; the same"),
    Num(IN2, "57", NAV2_STABLE, "methods/full/overall/n", d, "the same {} episodes and seeds"),
    Num(IN2, "16", NAV2_STABLE, "methods/full/wall_time_s", f0, "run once ({} minutes)", derive=lambda s: s / 60),
    Num(IN2, "+0.00 [−0.17, +0.17]", NAV2_STABLE, "methods/full/by_route/open-0-0/success/0", _paired_text,
        "(paper step): success {}, collisions",
        derive=lambda _, st, ms: _paired(st["full"], ms["full"], "success"),
        more=(f"{NAV2_STABLE}:methods", f"{NAV2_EVAL}:methods")),
    Num(IN2, "−0.09 [−0.28, +0.11]", NAV2_STABLE, "methods/full/by_route/open-0-0/collisions", _paired_text,
        "collisions per\nepisode {}; against",
        derive=lambda _, st, ms: _paired(st["full"], ms["full"], "collisions"),
        more=(f"{NAV2_STABLE}:methods", f"{NAV2_EVAL}:methods")),
    Num(IN2, "+0.18 [+0.02, +0.33]", NAV2_STABLE, "methods/full/by_route/open-0-0/success/0", _paired_text,
        "`nomad` row: success {}, collisions",
        derive=lambda _, st, ms: _paired(st["full"], ms["nomad"], "success"),
        more=(f"{NAV2_STABLE}:methods", f"{NAV2_EVAL}:methods")),
    Num(IN2, "−0.89 [−1.35, −0.44]", NAV2_STABLE, "methods/full/by_route/open-0-0/collisions", _paired_text,
        "collisions {}\n(per-comparison",
        derive=lambda _, st, ms: _paired(st["full"], ms["nomad"], "collisions"),
        more=(f"{NAV2_STABLE}:methods", f"{NAV2_EVAL}:methods")),
    # ---- docs/guidance_study_imagenav.md with the shipped checkpoint (v2, step 24,000)
    Num(GSN2, "16", NAV2_CS_VAL, "routes", d, "(16\nroutes, one episode each", derive=len),
    Num(GSN2, "21", NAV2_CS_VAL, "seconds", f0, "one episode each; {} minutes on 2 cores", derive=lambda s: s / 60),
    Num(GSN2, "0.88", NAV2_CS_VAL, _KO(0, "collisions"), f2, "from {} per episode unguided"),
    Num(GSN2, "0.12", NAV2_CS_VAL, _KO(5, "collisions"), f2, "unguided to {} (`tg`) and 0.38"),
    Num(GSN2, "0.38", NAV2_CS_VAL, _KO(6, "collisions"), f2, "(`tg`) and {}\n  (`fpg-ops+tg`) at 0.3 m"),
    Num(GSN2, "0.500", NAV2_CS_VAL, _KO(5, "success"), f3, "Success does not fall with them ({} and 0.312"),
    Num(GSN2, "0.312", NAV2_CS_VAL, _KO(6, "success"), f3, "(0.500 and {} at 0.3 m"),
    Num(GSN2, "0.312", NAV2_CS_VAL, _KO(0, "success"), f3, "at 0.3 m against {} unguided)"),
    Num(GSN2, "19.7–21.9", NAV2_CS_VAL, "rows", span(".1f", "–"), "paths are longer ({} m against 13.4 m)",
        derive=lambda rows: [row["path_length"] for row in rows if row["method"] != "none"]),
    Num(GSN2, "13.4", NAV2_CS_VAL, _KO(0, "path_length"), f1, "m against {} m): the robot"),
    Num(GSN2, "0.3", NAV2_CS_VAL, "gamma_choice/gamma", fx("g"), "**The rule picks gamma = {} m** again"),
    Num(GSN2, "0.500", NAV2_CS_VAL, _KO(5, "success"), f3, "at 0.3 m ({} against 0.312\n  success"),
    Num(GSN2, "0.312", NAV2_CS_VAL, _KO(6, "success"), f3, "(0.500 against {}\n  success"),
    Num(GSN2, "0.12", NAV2_CS_VAL, _KO(5, "collisions"), f2, "success, {} against 0.38 collisions)"),
    Num(GSN2, "0.38", NAV2_CS_VAL, _KO(6, "collisions"), f2, "0.12 against {} collisions)"),
    *_clearance_test_numbers(GSN2, NAV2_CS_TEST),
    Num(GSN2, "27", NAV2_CS_TEST, "seconds", f0, "after the choice above; {} minutes; figure", derive=lambda s: s / 60),
    Num(GSN2, "21.1%", NAV2_EVAL, _nav("nomad", "success"), pct(1), "imagenav_v2.md): {} success"),
    Num(GSN2, "1.16", NAV2_EVAL, _nav("nomad", "collisions"), f2, "21.1% success, {} collisions per episode"),
    Num(GSN2, "0.19", NAV2_CS_TEST, _KO(0, "collisions"), f2, "collisions on the test routes**: {} and 0.25"),
    Num(GSN2, "0.25", NAV2_CS_TEST, _KO(1, "collisions"), f2, "0.19 and {}\n  per episode against 1.16"),
    Num(GSN2, "1.16", NAV2_EVAL, _nav("nomad", "collisions"), f2, "per episode against {} unguided"),
    Num(GSN2, "0.77", NAV2_EVAL, _nav("nomad+fpg", "collisions"), f2, "`nomad+fpg` had {}."),
    Num(GSN2, "0.351", NAV2_CS_TEST, "rows", same(f3), "**It does not cost success**: {} for both rows",
        derive=lambda rows: [row["success"] for row in rows]),
    Num(GSN2, "0.211", NAV2_EVAL, _nav("nomad", "success"), f3, "for both rows against {} unguided"),
    Num(GSN2, "23.7", NAV2_CS_TEST, _KO(0, "path_length"), f1, "The paths are longer ({} and\n  23.9 m"),
    Num(GSN2, "23.9", NAV2_CS_TEST, _KO(1, "path_length"), f1, "(23.7 and\n  {} m against 14.8 m"),
    Num(GSN2, "14.8", NAV2_EVAL, _nav("nomad", "path_length"), f1, "m against {} m unguided)"),
    Num(GSN2, "0.25", NAV2_CS_TEST, _KO(1, "collisions"), f2, "the same success, {} against 0.19 collisions"),
    Num(GSN2, "0.19", NAV2_CS_TEST, _KO(0, "collisions"), f2, "0.25 against {} collisions; the"),
    Num(GSN2, "57", NAV2_CS_TEST, _KO(1, "n"), d, "so {} episodes show no effect"),
    Num(GSN2, "0.351", NAV18_CS_TEST, _KO(1, "success"), f3, "ahead on success instead ({} against 0.281"),
    Num(GSN2, "0.281", NAV18_CS_TEST, _KO(0, "success"), f3, "(0.351 against {},\n  [history]"),
    # ---- docs/imagenav_results.md: the TFDS uncertainty study on the v2 checkpoint
    Num(IN18, "105", NAV18_UNC, "n_perturbed_decisions/noise", d, "separates the {} decisions inside"),
    Num(IN18, "590", NAV18_UNC, "n_nominal_decisions", d, "windows from the {}\ndecisions"),
    Num(IN18, "0.615", NAV18_UNC, "auroc/noise", f3, "occlusion (AUROC {} and 0.640"),
    Num(IN18, "0.640", NAV18_UNC, "auroc/occlusion", f3, "(AUROC 0.615 and {}, against"),
    Num(IN18, "0.430", UNC, "auroc/noise", f3, "against {} and\n0.503 for v1"),
    Num(IN18, "0.503", UNC, "auroc/occlusion", f3, "0.430 and\n{} for v1"),
    Num(IN18, "0.536", NAV18_UNC, "auroc/wrong_goal", f3, "a wrong goal image ({})"),
    Num(IN18, "0.597", NAV18_UNC, "auroc/pooled", f3, "weak detector: pooled {}, on 5"),
]



#: docs/imagenav_results.md with the shipped checkpoints (NoMaD-style v5, ViNT-style v3)
NAV5L_NUMBERS: list[Num] = [
    *_imagenav_protocol_numbers(IN5L, NAV5L_EVAL),
    Num(IN5L, "2,400", NAV_V3_TRAIN, "data/episodes", fx(","), "trained on the same {} collection"),
    Num(IN5L, "28", NAV5L_EVAL, "methods", f0, "({} minutes for the five)",
        derive=_rows_minutes),
    Num(IN5L, "56.1%", NAV5L_EVAL, _nav("nomad", "success"), pct(1), "Unguided, v5 reaches {}"),
    Num(IN5L, "[43.3%, 68.2%]", NAV5L_EVAL, "methods/nomad/overall/success/ci",
        lambda ci: f"[{100 * ci[0]:.1f}%, {100 * ci[1]:.1f}%]", "success {} with 1.47"),
    Num(IN5L, "1.47", NAV5L_EVAL, _nav("nomad", "collisions"), f2, "with {} collisions per episode [0.70"),
    Num(IN5L, "[0.70, 2.24]", NAV5L_EVAL, "methods/nomad/overall/collisions/ci", lambda ci: _ci(ci, ".2f"),
        "collisions per episode {}. Success"),
    Num(IN5L, "73.7%", NAV5L_EVAL, _nav("vint", "success"), pct(1), "the ViNT-style baseline ({}): not met"),
    _nav_pair(IN5L, "+0.18 [+0.02, +0.33]", "vint", "nomad", "success", "the baseline is ahead by {}."),
    Num(IN5L, "21.1%", NAV2_EVAL, _nav("nomad", "success"), pct(1), "step 24,000 reached {} / 1.16"),
    Num(IN5L, "1.16", NAV2_EVAL, _nav("nomad", "collisions"), f2, "reached 21.1% / {} ([history]"),
    _nav_pair(IN5L, "+0.35 [+0.19, +0.51]", "nomad", "nomad", "success", "paired, v5 gains {}\n  success",
              second_table=NAV2_EVAL),
    _nav_pair(IN5L, "+0.32 [−0.52, +1.16]", "nomad", "nomad", "collisions", "collisions differ by {} per",
              second_table=NAV2_EVAL),
    Num(IN5L, "25", NAV5L_EVAL, "methods/nomad", d, "concentrated: {} of the 57", derive=lambda m: _capped(m)[0]),
    Num(IN5L, "57", NAV5L_EVAL, "methods/nomad/overall/n", d, "25 of the {}\n  episodes"),
    Num(IN5L, "4", NAV5L_EVAL, "methods/nomad", d, "and the {} that end at the cap", derive=lambda m: _capped(m)[1]),
    Num(IN5L, "10", NAV5L_EVAL, "methods/nomad", d, "the cap of {} contacts",
        derive=lambda m: int(min(c for c in _nav_episodes(m, "collisions") if c >= 10))),
    Num(IN5L, "40", NAV5L_EVAL, "methods/nomad", d, "hold {} of the 84", derive=lambda m: _capped(m)[2]),
    Num(IN5L, "84", NAV5L_EVAL, "methods/nomad", d, "of the {} collisions", derive=lambda m: _capped(m)[3]),
    Num(IN5L, "70.2%", NAV5L_EVAL, _nav("full", "success"), pct(1), "blending reaches {} success with 0.39"),
    Num(IN5L, "0.39", NAV5L_EVAL, _nav("full", "collisions"), f2, "success with {} collisions per episode."),
    _nav_pair(IN5L, "+0.14 [+0.00, +0.28]", "full", "nomad", "success", "it gains\n  {} success"),
    _nav_pair(IN5L, "−1.09 [−1.78, −0.39]", "full", "nomad", "collisions", "episode by {}; against"),
    _nav_pair(IN5L, "+0.04 [−0.11, +0.18]", "vint", "full", "success", "differences are\n  {} success"),
    _nav_pair(IN5L, "−0.12 [−0.47, +0.22]", "vint", "full", "collisions", "success and {} collisions, both"),
    Num(IN5L, "38.6%", NAV2_EVAL, _nav("full", "success"), pct(1), "the baseline ({} against 73.7%)"),
    Num(IN5L, "73.7%", NAV2_EVAL, _nav("vint", "success"), pct(1), "(38.6% against {})"),
    Num(IN5L, "0.75", NAV5L_EVAL, _nav("nomad+fpg", "collisions"), f2, "`nomad+fpg` has {} collisions"),
    Num(IN5L, "1.47", NAV5L_EVAL, _nav("nomad", "collisions"), f2, "episode against {}, paired"),
    _nav_pair(IN5L, "−0.72 [−1.63, +0.20]", "nomad+fpg", "nomad", "collisions", "paired {}, at the same"),
    _nav_pair(IN5L, "+0.02 [−0.12, +0.15]", "nomad+fpg", "nomad", "success", "the same success ({})"),
    _nav_pair(IN5L, "+0.12 [−0.02, +0.27]", "full", "nomad+fpg", "success", "blending\n  adds {} success"),
    Num(IN5L, "12.7–13.4", NAV5L_EVAL, "methods", span(".1f", "–"), "successful episodes are {} m against",
        derive=lambda ms: [m["overall"]["path_length_successful"]["mean"] for k, m in ms.items() if k != "expert"]),
    Num(IN5L, "12.5", NAV5L_EVAL, "methods/expert/overall/path_length_successful/mean", f1, "the expert's {} m."),
    # ---- the ablation
    Num(IN5L, "57", NAV5L_ABL, "methods/nomad+blend/overall/n", d, "Dirichlet) instead, without and with "
        "FPG-OPS guidance. {} episodes per row"),
    _nav_pair(IN5L, "−0.04 [−0.19, +0.12]", "nomad+blend", "nomad+randblend", "success",
              "`nomad+randblend`\n  is {} success", table=NAV5L_ABL),
    _nav_pair(IN5L, "−0.23 [−0.88, +0.42]", "nomad+blend", "nomad+randblend", "collisions",
              "success and {} collisions, `full`", table=NAV5L_ABL),
    _nav_pair(IN5L, "+0.04", "full", "nomad+fpg+randblend", "success", "`nomad+fpg+randblend` {}\n  [",
              second_table=NAV5L_ABL, mean_only=True),
    Num(IN5L, "[−0.09, +0.16]", NAV5L_EVAL, "methods/full/by_route/open-0-0/success/0",
        lambda v: f"[{minus('+.2f')(v[1])}, {minus('+.2f')(v[2])}]", "+0.04\n  {} and −0.11",
        derive=lambda _, ms, abl: _paired(ms["full"], abl["nomad+fpg+randblend"], "success"),
        more=(f"{NAV5L_EVAL}:methods", f"{NAV5L_ABL}:methods")),
    _nav_pair(IN5L, "−0.11 [−0.55, +0.34]", "full", "nomad+fpg+randblend", "collisions", "and {}. The paper's",
              second_table=NAV5L_ABL),
    _nav_pair(IN5L, "−0.07", "nomad+blend", "nomad", "success", "blending gives {}\n  [",
              table=NAV5L_ABL, second_table=NAV5L_EVAL, mean_only=True),
    Num(IN5L, "[−0.22, +0.08]", NAV5L_ABL, "methods/nomad+blend/by_route/open-0-0/success/0",
        lambda v: f"[{minus('+.2f')(v[1])}, {minus('+.2f')(v[2])}]", "−0.07\n  {} success",
        derive=lambda _, abl, ms: _paired(abl["nomad+blend"], ms["nomad"], "success"),
        more=(f"{NAV5L_ABL}:methods", f"{NAV5L_EVAL}:methods")),
    _nav_pair(IN5L, "−0.67 [−1.55, +0.22]", "nomad+blend", "nomad", "collisions", "success and {} collisions against",
              table=NAV5L_ABL, second_table=NAV5L_EVAL),
    _nav_pair(IN5L, "+0.09 [−0.05, +0.22]", "nomad+fpg+randblend", "nomad+fpg", "success",
              "random-weight blending adds {} success", table=NAV5L_ABL, second_table=NAV5L_EVAL),
    Num(IN5L, "+0.12", NAV5L_EVAL, "methods/full/by_route/open-0-0/success/0", lambda v: f"{v[0]:+.2f}",
        "(TFDS weights: {}, in the table's", derive=lambda _, ms: _paired(ms["full"], ms["nomad+fpg"], "success"),
        more=(f"{NAV5L_EVAL}:methods",)),
    Num(IN5L, "847", NAV5L_ABL, "methods/nomad+blend/wall_time_s", f0, "`nomad+blend` took {} s against"),
    Num(IN5L, "459", NAV5L_ABL, "methods/nomad+randblend/wall_time_s", f0, "against {} s for `nomad+randblend`"),
    # ---- the TFDS uncertainty study
    Num(IN5L, "105", NAV5L_UNC, "n_perturbed_decisions/noise", d, "separates the {} decisions inside"),
    Num(IN5L, "589", NAV5L_UNC, "n_nominal_decisions", d, "windows from the {}\ndecisions"),
    Num(IN5L, "0.567", NAV5L_UNC, "auroc/occlusion", f3, "under occlusion (AUROC {})"),
    Num(IN5L, "0.499", NAV5L_UNC, "auroc/noise", f3, "separate camera noise ({})"),
    Num(IN5L, "0.529", NAV5L_UNC, "auroc/wrong_goal", f3, "wrong goal image ({}) from"),
    Num(IN5L, "0.543", NAV2_UNC, "auroc/noise", f3, "24,000 gave {}, 0.619 and 0.466"),
    Num(IN5L, "0.619", NAV2_UNC, "auroc/occlusion", f3, "gave 0.543, {} and 0.466"),
    Num(IN5L, "0.466", NAV2_UNC, "auroc/wrong_goal", f3, "0.543, 0.619 and {} ([history]"),
    Num(IN5L, "0.430", UNC, "auroc/noise", f3, "v1\n{}, 0.503 and 0.471"),
    Num(IN5L, "0.503", UNC, "auroc/occlusion", f3, "0.430, {} and 0.471. Pooled"),
    Num(IN5L, "0.471", UNC, "auroc/wrong_goal", f3, "0.503 and {}. Pooled"),
    Num(IN5L, "0.532", NAV5L_UNC, "auroc/pooled", f3, "Pooled, {}: on 5 routes"),
    # ---- docs/guidance_study_imagenav.md (v5, trailing spacing): the validation sweep
    Num(GSN, "16", NAVCS_VAL, "routes", d, "(16\nroutes, one episode each", derive=len),
    Num(GSN, "17", NAVCS_VAL, "seconds", f0, "one episode each; {} minutes on 2 cores", derive=lambda s: s / 60),
    Num(GSN, "trailing", NAVCS_VAL, "settings/timestep_spacing", str, "`builtin:imagenav` v5, {} spacing)"),
    Num(GSN, "0.00–0.38", NAVCS_VAL, "rows", span(".2f", "–"), "unguided one** ({} per episode against 0.62)",
        derive=lambda rows: [row["collisions"] for row in rows[1:]]),
    Num(GSN, "0.62", NAVCS_VAL, _KO(0, "collisions"), f2, "per episode against {}), and succeeds"),
    Num(GSN, "0.750–0.812", NAVCS_VAL, "rows", span(".3f", "–"), "at least as often ({} against 0.688)",
        derive=lambda rows: [row["success"] for row in rows[1:]]),
    Num(GSN, "0.688", NAVCS_VAL, _KO(0, "success"), f3, "(0.750–0.812 against {}), within"),
    Num(GSN, "16", NAVCS_VAL, _KO(0, "n"), d, "within wide intervals on {} episodes."),
    *[Num(GSN, text, NAVCS_VAL, _KO(i, "collisions"), f2, context) for text, i, context in [
        ("0.25", 1, "`tg` goes {}, 0.38, 0.19 per episode"), ("0.38", 3, "goes 0.25, {}, 0.19 per episode"),
        ("0.19", 5, "0.25, 0.38, {} per episode over"), ("0.12", 2, "`fpg-ops+tg` {}, 0.25, 0.00. With"),
        ("0.25", 4, "`fpg-ops+tg` 0.12, {}, 0.00. With"), ("0.00", 6, "0.12, 0.25, {}. With 16"),
        ("0.12", 2, "at every gamma** ({} against 0.25, 0.25"), ("0.25", 1, "(0.12 against {}, 0.25 against"),
        ("0.25", 4, "0.12 against 0.25, {} against 0.38"), ("0.38", 3, "0.25 against {}, 0.00 against"),
        ("0.00", 6, "0.38, {} against\n  0.19)"), ("0.19", 5, "0.00 against\n  {}) and succeeds")]],
    *[Num(GSN, text, NAVCS_VAL, f"settings/gammas/{i}", fx("g"), context) for text, i, context in [
        ("0.03", 0, "per episode over\n  {}, 0.1, 0.3 m"), ("0.1", 1, "over\n  0.03, {}, 0.3 m"),
        ("0.3", 2, "0.03, 0.1, {} m, `fpg-ops+tg`")]],
    Num(GSN, "16", NAVCS_VAL, _KO(0, "n"), d, "With {} episodes one or two collisions"),
    Num(GSN, "0.06–0.12", NAVCS_VAL, _KO(0, "n"), span(".2f", "–"), "move a row by\n  {}. The paths",
        derive=lambda n: [1 / n, 2 / n]),
    Num(GSN, "0.3", NAVCS_VAL, "settings/gammas/2", fx("g"), "The paths are longest at {} m"),
    Num(GSN, "13.2", NAVCS_VAL, _KO(5, "path_length"), f1, "at 0.3 m ({} and 13.9 m"),
    Num(GSN, "13.9", NAVCS_VAL, _KO(6, "path_length"), f1, "(13.2 and {} m against 11.5 m"),
    Num(GSN, "11.5", NAVCS_VAL, _KO(0, "path_length"), f1, "m against {} m unguided)"),
    Num(GSN, "16", NAVCS_VAL, _KO(0, "n"), d, "On {} episodes per row, none"),
    Num(GSN, "0.3", NAVCS_VAL, "gamma_choice/gamma", fx("g"), "**The rule picks gamma = {} m**, the largest"),
    # ---- ... and its test run on the suite, against the ImageNav table's rows (the same episodes)
    *_clearance_test_numbers(GSN, NAVCS_TEST),
    Num(GSN, "11", NAVCS_TEST, "seconds", f0, "after the choice above; {} minutes on 2 cores", derive=lambda s: s / 60),
    Num(GSN, "61.4%", NAV_NOW, _nav("nomad", "success"), pct(1), "(imagenav_results.md): {} success"),
    Num(GSN, "0.91", NAV_NOW, _nav("nomad", "collisions"), f2, "61.4% success, {}\ncollisions per episode)"),
    Num(GSN, "0.14", NAVCS_TEST, _KO(0, "collisions"), f2, "test routes**: {} (`tg`) and 0.16"),
    Num(GSN, "0.16", NAVCS_TEST, _KO(1, "collisions"), f2, "and {}\n  (`fpg-ops+tg`) per episode"),
    Num(GSN, "0.91", NAV_NOW, _nav("nomad", "collisions"), f2, "per episode against {} unguided, paired"),
    Num(GSN, "0.40", NAV_NOW, _nav("nomad+fpg", "collisions"), f2, "(`nomad+fpg`, {}):\n  paired"),
    *_clearance_paired(GSN, NAVCS_TEST, NAV_NOW, [
        ("−0.77 [−1.29, −0.25]", 0, "collisions", "nomad", "unguided, paired {} and"),
        ("−0.75 [−1.25, −0.26]", 1, "collisions", "nomad", "and {}.\n  It also beats"),
        ("−0.26 [−0.46, −0.07]", 0, "collisions", "nomad+fpg", "0.40):\n  paired {}"),
        ("−0.25 [−0.45, −0.04]", 1, "collisions", "nomad+fpg", "−0.07] and {}.\n* **It does not"),
        ("+0.07 [−0.06, +0.20]", 0, "success", "nomad", "unguided, paired\n  {} and"),
        ("+0.00 [−0.11, +0.11]", 1, "success", "nomad", "and {}. The paths"),
        ("−0.07 [−0.20, +0.06]", 1, "success", None, "step length is {}\n  success"),
        ("+0.02 [−0.09, +0.12]", 1, "collisions", None, "success and {} collisions per episode. Both")]),
    Num(GSN, "0.684", NAVCS_TEST, _KO(0, "success"), f3, "measurably**: {} and 0.614"),
    Num(GSN, "0.614", NAVCS_TEST, _KO(1, "success"), f3, "0.684 and {} against 0.614"),
    Num(GSN, "0.614", NAV_NOW, _nav("nomad", "success"), f3, "and 0.614 against {} unguided, paired"),
    Num(GSN, "16.8", NAVCS_TEST, _KO(0, "path_length"), f1, "The paths are longer ({} and 16.7 m"),
    Num(GSN, "16.7", NAVCS_TEST, _KO(1, "path_length"), f1, "(16.8 and {} m against 13.7 m"),
    Num(GSN, "13.7", NAV_NOW, _nav("nomad", "path_length"), f1, "m against {} m\n  unguided)"),
    *_clearance_paired(GSN, NAVCS5L_TEST, NAV5L_EVAL, [
        ("−0.07 [−0.17, +0.03]", 1, "success", None, "the two rows gave {} and"),
        ("+0.11 [−0.07, +0.28]", 1, "collisions", None, "−0.17, +0.03] and {}\n  ([history]")]),
    Num(GSN, "0.25", NAV2_CS_TEST, _KO(1, "collisions"), f2, "the same success and {} against 0.19\n  collisions"),
    Num(GSN, "0.19", NAV2_CS_TEST, _KO(0, "collisions"), f2, "0.25 against {}\n  collisions ([history]"),
    # ---- docs/imagenav_results.md: the full row with the stable step at the clearance study's gamma
    Num(IN_NOW, "0.3", NAV_STABLE, "settings/gamma", fx("g"), "--guidance-step stable --gamma {} --repeats 3"),
    Num(IN_NOW, "stable", NAV_STABLE, "settings/sampler_overrides/guidance_step", str, "--guidance-step {} --gamma"),
    Num(IN_NOW, "0.3", NAVCS_VAL, "gamma_choice/gamma", fx("g"), "gamma it chose on the validation routes ({} m,"),
    Num(IN_NOW, "0.5", NAV_NOW, "settings/gamma", fx("g"), "of the paper step at γ = {}; the same"),
    Num(IN_NOW, "57", NAV_STABLE, "methods/full/overall/n", d, "the same {} episodes and seeds"),
    Num(IN_NOW, "9", NAV_STABLE, "methods/full/wall_time_s", f0, "run once ({} minutes)", derive=lambda s: s / 60),
    _nav_pair(IN_NOW, "−0.11 [−0.21, +0.00]", "full", "full", "success", "(paper step)**: success {}, collisions",
              table=NAV_STABLE, second_table=NAV_NOW),
    _nav_pair(IN_NOW, "−0.07 [−0.35, +0.21]", "full", "full", "collisions", "collisions per episode\n  {}. The",
              table=NAV_STABLE, second_table=NAV_NOW),
    _nav_pair(IN_NOW, "−0.04 [−0.16, +0.09]", "full", "nomad", "success", "`nomad` row**: success {}, collisions",
              table=NAV_STABLE, second_table=NAV_NOW),
    _nav_pair(IN_NOW, "−0.63 [−1.10, −0.16]", "full", "nomad", "collisions", "+0.09], collisions {}.\n* **Against the",
              table=NAV_STABLE, second_table=NAV_NOW),
    *[Num(IN_NOW, text, NAV_STABLE, f"methods/full/by_route/open-0-0/{key}/0", _paired_text, context,
          derive=lambda _, st, rows, key=key: _paired(st["full"], rows[1], key),
          more=(f"{NAV_STABLE}:methods", f"{NAVCS_TEST}:rows"))
      for text, key, context in [("−0.04 [−0.16, +0.09]", "success", "at random): success {}, collisions"),
                                 ("+0.12 [+0.01, +0.24]", "collisions", "collisions {}. With the stable")]],
    # ---- docs/imagenav_results.md: the table at 10 repeats
    Num(IN_NOW, "10", NAV10_U, "repeats", d, "eval imagenav --repeats {} --methods vint nomad"),
    Num(IN_NOW, "10", NAV10_G, "repeats", d, "eval imagenav --repeats {} --methods expert nomad+fpg full"),
    Num(IN_NOW, "190", NAV10_U, "methods/nomad/overall/n", d, "## The table at 10 repeats ({} episodes per row)"),
    Num(IN_NOW, "190", NAV10_G, "methods/full/overall/n", d, "guided rows) on the same {} episodes"),
    *[Num(IN_NOW, text, name, "methods", f0, context,
          derive=_rows_minutes)
      for text, name, context in [("15", NAV10_U, "machine ({} and 34 minutes"),
                                  ("34", NAV10_G, "(15 and {} minutes")]],
    Num(IN_NOW, "90", NAV10_U, "methods/nomad/by_group/open/n", d, "By route group (open: {} episodes; indoor: 100)"),
    Num(IN_NOW, "100", NAV10_U, "methods/nomad/by_group/indoor/n", d, "(open: 90 episodes; indoor: {})"),
    Num(IN_NOW, "190", NAV10_U, "methods/vint/overall/n", d, "Paired over the same {} episodes"),
    Num(IN_NOW, "190", NAV10_U, "methods/vint/overall/n", d, "over the {} per-episode\ndifferences"),
    Num(IN_NOW, "19", NAV10_U, "routes", d, "and over the {} per-route mean differences", derive=len),
    Num(IN_NOW, "190", NAV10_U, "methods/nomad/overall/n", d, "treats the {} episodes as independent draws"),
    Num(IN_NOW, "10", NAV10_U, "repeats", d, "but\n  the {} repeats of a route share"),
    Num(IN_NOW, "19", NAV10_U, "routes", d, "\"on these {} routes, over the", derive=len),
    Num(IN_NOW, "10", NAV10_U, "repeats", d, "reaches the goal in all {} repeats of a route"),
    *[Num(IN_NOW, text, NAV10_U, "methods/vint/by_route/open-0-0/success/0", d, context,
          derive=lambda _, ms, count=derive: count(ms["vint"]["by_route"]), more=(f"{NAV10_U}:methods",))
      for text, context, derive in [
          ("12", "or in none\n  ({} of the 19 routes)", lambda br: sum(all(v["success"]) for v in br.values())),
          # every route all-or-none: the count of such routes is the page's "19"
          ("19", "(12 of the {} routes)", lambda br: sum(sum(v["success"]) in (0, len(v["success"]))
                                                          for v in br.values()))]],
    Num(IN_NOW, "19", NAV10_U, "routes", d, "the 190 episodes are {}.", derive=len),
    Num(IN_NOW, "190", NAV10_U, "methods/vint/overall/n", d, "so for it the {} episodes are 19"),
    *[_nav_pair(IN_NOW, text, first, second, key, context, table=first_table, second_table=second_table,
                by_route=by_route, episode="open-2-1/0" if by_route and key == "success" else "open-0-0/0")
      for text, first, second, key, context, first_table, second_table, by_route in [
          ("+0.07 [+0.01, +0.13]", "vint", "nomad", "success", "NoMaD-style\n  policy by {} success", NAV10_U,
           NAV10_U, False),
          ("[−0.07, +0.20]", "vint", "nomad", "success", "per route the interval is {}: the target", NAV10_U,
           NAV10_U, True),
          ("[−0.90, −0.09]", "vint", "nomad", "collisions", "(per route {}).", NAV10_U, NAV10_U, True),
          ("+0.07 [+0.01, +0.14]", "nomad+fpg", "nomad", "success", "`nomad` is {} success\n  and", NAV10_G,
           NAV10_U, False),
          ("−0.38 [−0.63, −0.13]", "nomad+fpg", "nomad", "collisions", "success\n  and {} collisions per episode;",
           NAV10_G, NAV10_U, False),
          ("[−0.01, +0.15]", "nomad+fpg", "nomad", "success", "both intervals reach zero ({} and", NAV10_G,
           NAV10_U, True),
          ("[−0.79, +0.03]", "nomad+fpg", "nomad", "collisions", "+0.15] and\n  {}). This", NAV10_G, NAV10_U, True),
          ("−0.01 [−0.08, +0.07]", "full", "nomad+fpg", "success", "(`full` − `nomad+fpg`: {} and",
           NAV10_G, NAV10_G, False),
          ("−0.06 [−0.27, +0.15]", "full", "nomad+fpg", "collisions", "+0.07] and\n  {}), and", NAV10_G, NAV10_G,
           False),
          ("+0.00 [−0.07, +0.07]", "vint", "full", "success", "ViNT-style baseline** ({}\n  and", NAV10_U, NAV10_G,
           False),
          ("−0.05 [−0.20, +0.11]", "vint", "full", "collisions", "+0.07]\n  and {}).", NAV10_U, NAV10_G, False)]],
    _nav_pair(IN_NOW, "−0.49", "vint", "nomad", "collisions", "The baseline's lower\n  collisions ({}) hold",
              table=NAV10_U, mean_only=True),
    _nav_pair(IN_NOW, "+0.07 [+0.01, +0.13]", "vint", "nomad", "success",
              "#the-table-at-10-repeats-190-episodes-per-row), by {}).", table=NAV10_U),
    Num(IN_NOW, "56.3%", NAV10_U, _nav("nomad", "success"), pct(1), "the policy reaches {}\n  success"),
    Num(IN_NOW, "[49.2%, 63.2%]", NAV10_U, "methods/nomad/overall/success/ci",
        lambda ci: f"[{ci[0]:.1%}, {ci[1]:.1%}]", "56.3%\n  success {} (>= 50%"),
    Num(IN_NOW, "0.86", NAV10_U, _nav("nomad", "collisions"), f2, "with {} collisions per episode (<= 1)"),
    _nav_pair(IN_NOW, "+0.12 [−0.01, +0.26]", "vint", "nomad", "success", "success: {} there", table=NAV_NOW),
    _nav_pair(IN_NOW, "+0.07 [+0.01, +0.13]", "vint", "nomad", "success", "there,\n  {} here)", table=NAV10_U),
    Num(IN_NOW, "0.11", NAV10_U, "methods", f2, "have moved by up to {} (`vint`",
        derive=lambda ms, ms2, ms3: max(abs(row["overall"]["success"]["mean"] - ms3[m]["overall"]["success"]["mean"])
                                        for m, row in {**ms, **ms2}.items()),
        more=(f"{NAV10_G}:methods", f"{NAV_NOW}:methods")),
    Num(IN_NOW, "0.737", NAV_NOW, _nav("vint", "success"), f3, "(`vint`: {} at 3 repeats"),
    Num(IN_NOW, "0.632", NAV10_U, _nav("vint", "success"), f3, "at 3 repeats, {}\n  here)"),
    *[Num(IN_NOW, text, table, f"methods/{m}/by_route/open-0-0/success/0", d, context,
          derive=lambda _, ms, ms3, m=m: sum(a != b for route, row in ms3[m]["by_route"].items()
                                             for a, b in zip(ms[m]["by_route"][route]["success"][:len(row["success"])],
                                                            row["success"], strict=True)),
          more=(f"{table}:methods", f"{NAV_NOW}:methods"))
      for text, table, m, context in [("5", NAV10_U, "nomad", "in success on {} of 57\n  `nomad` episodes"),
                                      ("6", NAV10_U, "vint", "episodes and {} of 57 `vint` episodes"),
                                      ("0", NAV10_G, "expert", "(the expert: {}).")]],
    # ---- docs/policies_imagenav.md: the localisation probe with the protocol's sampler
    Num(PI, "16", NAV_LOC["oracle"], "routes", d, "on the {} validation routes, 3\nrepeats", derive=len),
    Num(PI, "3", NAV_LOC["learned"], "repeats", d, "16 validation routes, {}\nrepeats"),
    Num(PI, "48", NAV_LOC["learned"], "methods/nomad/overall/n", d, "Paired over the same {} episodes"),
    *[_nav_pair(PI, text, m, m, key, context, table=NAV_LOC["oracle"], second_table=NAV_LOC["learned"],
                mean_only=kind == "mean", ci_only=kind == "episode", by_route=kind == "route", episode=flip)
      for text, m, key, kind, context, flip in [
          ("+0.00", "nomad", "success", "mean", "with learned localisation ({}, per route", "val-0/0"),
          ("[−0.15, +0.15]", "nomad", "success", "route", "(+0.00, per route {}); its", "val-0/0"),
          ("−0.12", "vint", "success", "mean", "does worse with the oracle ({}, per episode", "val-0/0"),
          ("[−0.22, −0.03]", "vint", "success", "episode", "per episode\n  {}, per route", "val-0/0"),
          ("[−0.31, +0.06]", "vint", "success", "route", "per route {}): the learned", "val-0/0")]],
    Num(PI, "0.38", NAV_LOC["oracle"], "methods/nomad/by_route/val-0/collisions/0", f2,
        "its collisions fall by {} per episode",
        derive=lambda _, ms, ms2: -_paired(ms["nomad"], ms2["nomad"], "collisions")[0],
        more=(f"{NAV_LOC['oracle']}:methods", f"{NAV_LOC['learned']}:methods")),
    Num(PI, "0.750", VINT_CHOICE_V3, "rows/2/success_rate", f3, "ViNT-style {} / 0.25, NoMaD-style"),
    Num(PI, "0.25", VINT_CHOICE_V3, "rows/2/collisions", f2, "ViNT-style 0.750 / {}, NoMaD-style"),
    Num(PI, "0.646", NAV_SPACING_CHOICE, "rows/1/success_rate", f3, "NoMaD-style {} / 0.46 on these"),
    Num(PI, "0.46", NAV_SPACING_CHOICE, "rows/1/collisions", f2, "NoMaD-style 0.646 / {} on these"),
    # ---- the 10-repeat nomad+tg row: what the projection adds
    Num(IN_NOW, "0.5", NAV10_TG, "settings/gamma", fx("g"), "paper-literal step (γ = {}) and no projection"),
    Num(IN_NOW, "190", NAV10_TG, "methods/nomad+tg/overall/n", d, "projection, on the same\n{} episodes"),
    Num(IN_NOW, "19", NAV10_TG, "methods", f0, "run once ({} minutes):", derive=_rows_minutes),
    _nav10_pair("+0.01", "nomad+fpg", "nomad+tg", "collisions", "mean", "is {} collisions per episode ("),
    _nav10_pair("[−0.25, +0.26]", "nomad+fpg", "nomad+tg", "collisions", "episode", "per episode ({}); both"),
    Num(IN_NOW, "0.39", NAV10_TG, "methods/nomad+tg/by_route/open-0-0/collisions/0", f2,
        "both rows remove about {} of", derive=lambda _, t, u, g: -_paired(t["nomad+tg"], u["nomad"], "collisions")[0],
        more=(f"{NAV10_TG}:methods", f"{NAV10_U}:methods", f"{NAV10_G}:methods")),
    Num(IN_NOW, "0.86", NAV10_U, _nav("nomad", "collisions"), f2, "the unguided row's {}."),
    _nav10_pair("+0.06", "nomad+fpg", "nomad+tg", "success", "mean", "shorter.** Success {} ([",
                episode="open-0-1/0"),
    _nav10_pair("[−0.02, +0.13]", "nomad+fpg", "nomad+tg", "success", "episode", "Success +0.06 ({}, per route",
                episode="open-2-1/0"),
    _nav10_pair("[−0.01, +0.13]", "nomad+fpg", "nomad+tg", "success", "route", "+0.13], per route {}) and SPL",
                episode="open-2-1/0"),
    _nav10_pair("+0.07", "nomad+fpg", "nomad+tg", "spl", "mean", "and SPL {}\n  (per episode"),
    _nav10_pair("[−0.00, +0.15]", "nomad+fpg", "nomad+tg", "spl", "episode", "(per episode {}, per route"),
    _nav10_pair("[+0.00, +0.15]", "nomad+fpg", "nomad+tg", "spl", "route", "per route {}; `fpg-gym"),
    Num(IN_NOW, "13.31", NAV10_TG, "methods/nomad+tg/overall/path_length_successful/mean", f2,
        "detours more ({} m against 12.58 m"),
    Num(IN_NOW, "12.58", NAV10_G, "methods/nomad+fpg/overall/path_length_successful/mean", f2,
        "(13.31 m against {} m on successes)"),
    # ---- the 10-repeat failures: counted from the table, replayed by tools/trace_imagenav_contacts.py
    # (the first input is an episode whose change the count must show: the perturbation test changes it)
    *[Num(IN_NOW, text, NAV10_U, f"methods/{m}/by_route/{episode}", fmt, context,
          derive=lambda _, ms, m=m, count=count: count(_nav10_episodes(ms, m)), more=(f"{NAV10_U}:methods",))
      for text, m, episode, fmt, context, count in [
          ("70", "vint", "open-0-0/success/0", d, "ViNT-style baseline's {} failed episodes",
           lambda eps: sum(not s for s, _, _ in eps)),
          ("70", "vint", "open-1-0/collisions/0", d, "every one of the ViNT-style baseline's {} failed",
           lambda eps: sum(not s and c == 1 for s, c, _ in eps)),  # "(exactly one contact event each)"
          ("74", "nomad", "open-0-0/success/0", d, "each), and {} of the unguided",
           lambda eps: sum(not s and c > 0 for s, c, _ in eps)),
          ("83", "nomad", "open-0-0/success/0", d, "NoMaD-style policy's {} (the other",
           lambda eps: sum(not s for s, _, _ in eps)),
          ("9", "nomad", "open-0-2/collisions/0", d, "(the other {} run out of time",
           lambda eps: sum(not s and c == 0 for s, c, _ in eps)),
          ("25.7–35.8", "nomad", "open-0-2/path_length/0", span(".1f", "–"), "collision-free paths of {} m)",
           lambda eps: [p for s, c, p in eps if not s and c == 0]),
          ("106", "nomad", "open-0-1/collisions/0", d, "m); {} of its 107 successes",
           lambda eps: sum(s and c == 0 for s, c, _ in eps)),
          ("107", "nomad", "open-0-0/success/0", d, "of its {} successes touch no wall",
           lambda eps: sum(s for s, _, _ in eps)),
          ("2–10", "nomad", "indoor-0-0/collisions/0", span(".0f", "–"), "which then\ncount {} contacts",
           lambda eps: [c for s, c, _ in eps if not s and c > 1])]],
    Num(IN_NOW, "7", NAV_CONTACTS["vint"], "episodes/0/success", d, "ViNT-style baseline's {} replayed failures",
        derive=lambda _, eps: sum(not e["success"] for e in eps), more=(f"{NAV_CONTACTS['vint']}:episodes",)),
    Num(IN_NOW, "8", NAV_CONTACTS["nomad"], "episodes/1/collisions", d, "in the {}\nreplayed NoMaD-style failures",
        derive=lambda _, eps: sum(e["collisions"] > 0 for e in eps), more=(f"{NAV_CONTACTS['nomad']}:episodes",)),
    Num(IN_NOW, "89%", NAV_CONTACTS["nomad"], "episodes/4/blocked_steps_after_first_contact", pct(0),
        "at least {} of the remaining steps are blocked", derive=lambda _, eps: min(
            e["blocked_steps_after_first_contact"] / e["steps_after_first_contact"] for e in _after_contact(eps)),
        more=(f"{NAV_CONTACTS['nomad']}:episodes",)),
    Num(IN_NOW, "0.61", NAV_CONTACTS["nomad"], "episodes/7/moved_after_first_contact_m", f2,
        "the robot moves\nat most {} m",
        derive=lambda _, eps: max(e["moved_after_first_contact_m"] for e in _after_contact(eps)),
        more=(f"{NAV_CONTACTS['nomad']}:episodes",)),
    # ---- docs/history/guidance_study_imagenav_v5_leading.md (v5, leading DDIM spacing): the validation sweep
    Num(GSN5L, "16", NAVCS5L_VAL, "routes", d, "(16\nroutes, one episode each", derive=len),
    Num(GSN5L, "23", NAVCS5L_VAL, "seconds", f0, "one episode each; {} minutes on 2 cores", derive=lambda s: s / 60),
    Num(GSN5L, "1.00", NAVCS5L_VAL, _KO(1, "collisions"), f2, "`tg` from {} per episode at 0.03 m"),
    Num(GSN5L, "0.38", NAVCS5L_VAL, _KO(3, "collisions"), f2, "at 0.03 m to {} and 0.19"),
    Num(GSN5L, "0.19", NAVCS5L_VAL, _KO(5, "collisions"), f2, "to 0.38 and {},\n  `fpg-ops+tg`"),
    Num(GSN5L, "1.25", NAVCS5L_VAL, _KO(2, "collisions"), f2, "`fpg-ops+tg` from {} to 0.50"),
    Num(GSN5L, "0.50", NAVCS5L_VAL, _KO(4, "collisions"), f2, "from 1.25 to {} and 0.00"),
    Num(GSN5L, "0.00", NAVCS5L_VAL, _KO(6, "collisions"), f2, "to 0.50 and {}. Only"),
    Num(GSN5L, "0.50", NAVCS5L_VAL, _KO(0, "collisions"), f2, "below the unguided row's {};"),
    Num(GSN5L, "0.562–0.750", NAVCS5L_VAL, "rows", span(".3f", "–"), "the unguided row ({} against 0.625)",
        derive=lambda rows: [row["success"] for row in rows[1:]]),
    Num(GSN5L, "0.625", NAVCS5L_VAL, _KO(0, "success"), f3, "against {}). Every"),
    Num(GSN5L, "11.0–15.3", NAVCS5L_VAL, "rows", span(".1f", "–"), "paths are longer ({} m against 10.1 m)",
        derive=lambda rows: [row["path_length"] for row in rows[1:]]),
    Num(GSN5L, "10.1", NAVCS5L_VAL, _KO(0, "path_length"), f1, "m against {} m): the robot"),
    Num(GSN5L, "0.3", NAVCS5L_VAL, "gamma_choice/gamma", fx("g"), "**The rule picks gamma = {} m** again"),
    Num(GSN5L, "0.00", NAVCS5L_VAL, _KO(6, "collisions"), f2, "at 0.3 m ({} against 0.19\n  collisions"),
    Num(GSN5L, "0.19", NAVCS5L_VAL, _KO(5, "collisions"), f2, "(0.00 against {}\n  collisions"),
    # ---- ... and its test run on the suite
    *_clearance_test_numbers(GSN5L, NAVCS5L_TEST),
    Num(GSN5L, "45", NAVCS5L_TEST, "seconds", f0, "after the choice above; {} minutes, the last",
        derive=lambda s: s / 60),
    Num(GSN5L, "56.1%", NAV5L_EVAL, _nav("nomad", "success"), pct(1), "imagenav_v5_leading.md):\n{} success"),
    Num(GSN5L, "1.47", NAV5L_EVAL, _nav("nomad", "collisions"), f2, "56.1% success, {} collisions per episode)"),
    Num(GSN5L, "0.18", NAVCS5L_TEST, _KO(0, "collisions"), f2, "test routes**: {} (`tg`) and 0.28"),
    Num(GSN5L, "0.28", NAVCS5L_TEST, _KO(1, "collisions"), f2, "and {}\n  (`fpg-ops+tg`) per episode"),
    Num(GSN5L, "1.47", NAV5L_EVAL, _nav("nomad", "collisions"), f2, "per episode against {} unguided, paired"),
    *_clearance_paired(GSN5L, NAVCS5L_TEST, NAV5L_EVAL, [
        ("−1.30 [−2.07, −0.53]", 0, "collisions", "nomad", "unguided, paired {} and"),
        ("−1.19 [−1.93, −0.45]", 1, "collisions", "nomad", "and {}.\n  With the table's"),
        ("+0.04 [−0.10, +0.17]", 0, "success", "nomad", "unguided, paired\n  {} and"),
        ("−0.04 [−0.17, +0.10]", 1, "success", "nomad", "and {}. The paths"),
        ("−0.07 [−0.17, +0.03]", 1, "success", None, "step length is {}\n  success"),
        ("+0.11 [−0.07, +0.28]", 1, "collisions", None, "success and {} collisions per episode")]),
    Num(GSN5L, "0.75", NAV5L_EVAL, _nav("nomad+fpg", "collisions"), f2, "`nomad+fpg` had {}."),
    Num(GSN5L, "0.596", NAVCS5L_TEST, _KO(0, "success"), f3, "measurably**: {} and 0.526"),
    Num(GSN5L, "0.526", NAVCS5L_TEST, _KO(1, "success"), f3, "0.596 and {} against 0.561"),
    Num(GSN5L, "0.561", NAV5L_EVAL, _nav("nomad", "success"), f3, "against {} unguided, paired"),
    Num(GSN5L, "17.1", NAVCS5L_TEST, _KO(0, "path_length"), f1, "The paths are longer ({} and 16.6 m"),
    Num(GSN5L, "16.6", NAVCS5L_TEST, _KO(1, "path_length"), f1, "(17.1 and {} m against 12.8 m"),
    Num(GSN5L, "12.8", NAV5L_EVAL, _nav("nomad", "path_length"), f1, "m against {} m\n  unguided)"),
    Num(GSN5L, "0.25", NAV2_CS_TEST, _KO(1, "collisions"), f2, "same success and {} against 0.19 collisions"),
    Num(GSN5L, "27", NAV2_CS_TEST, "seconds", f0, "not comparable with\nv2's {}; figure", derive=lambda s: s / 60),
    Num(GSN5L, "0.19", NAV2_CS_TEST, _KO(0, "collisions"), f2, "0.25 against {} collisions\n  ([history]"),
]
NUMBERS.extend(NAV5L_NUMBERS)

#: docs/imagenav_results.md: the current tables (v5, trailing DDIM spacing)
NAV_NOW_NUMBERS: list[Num] = [
    *_imagenav_protocol_numbers(IN_NOW, NAV_NOW),
    Num(IN_NOW, "2,400", NAV_V3_TRAIN, "data/episodes", fx(","), "trained on the same {} collection"),
    Num(IN_NOW, "35", NAV_NOW, "methods", f0, "({} minutes for the five)",
        derive=_rows_minutes),
    Num(IN_NOW, "61.4%", NAV_NOW, _nav("nomad", "success"), pct(1), "Unguided, v5 reaches {} success"),
    Num(IN_NOW, "[48.4%, 72.9%]", NAV_NOW, "methods/nomad/overall/success/ci",
        lambda ci: f"[{ci[0]:.1%}, {ci[1]:.1%}]", "61.4% success {} with"),
    Num(IN_NOW, "0.91", NAV_NOW, _nav("nomad", "collisions"), f2, "with {} collisions per episode [0.36"),
    Num(IN_NOW, "[0.36, 1.46]", NAV_NOW, "methods/nomad/overall/collisions/ci", lambda ci: _ci(ci, ".2f"),
        "collisions per episode {}. Success"),
    Num(IN_NOW, "73.7%", NAV_NOW, _nav("vint", "success"), pct(1), "the ViNT-style baseline ({}): not met"),
    _nav_pair(IN_NOW, "+0.12 [−0.01, +0.26]", "vint", "nomad", "success", "the baseline is ahead by\n  {} (at 10",
              table=NAV_NOW),
    Num(IN_NOW, "21", NAV_NOW, "methods/nomad", d, "concentrated: {} of the 57", derive=lambda m: _capped(m)[0]),
    Num(IN_NOW, "57", NAV_NOW, "methods/nomad/overall/n", d, "21 of the {} episodes"),
    Num(IN_NOW, "2", NAV_NOW, "methods/nomad", d, "and the {} that end at the", derive=lambda m: _capped(m)[1]),
    Num(IN_NOW, "10", NAV_NOW, "methods/nomad", d, "cap of {} contacts",
        derive=lambda m: int(min(c for c in _nav_episodes(m, "collisions") if c >= 10))),
    Num(IN_NOW, "20", NAV_NOW, "methods/nomad", d, "hold {} of the 52", derive=lambda m: _capped(m)[2]),
    Num(IN_NOW, "52", NAV_NOW, "methods/nomad", d, "of the {} collisions", derive=lambda m: _capped(m)[3]),
    Num(IN_NOW, "0.40", NAV_NOW, _nav("nomad+fpg", "collisions"), f2, "`nomad+fpg` has {} collisions"),
    Num(IN_NOW, "0.91", NAV_NOW, _nav("nomad", "collisions"), f2, "per episode against {}, paired"),
    _nav_pair(IN_NOW, "−0.51 [−1.09, +0.07]", "nomad+fpg", "nomad", "collisions", "paired {}, at the same",
              table=NAV_NOW),
    _nav_pair(IN_NOW, "+0.00 [−0.12, +0.12]", "nomad+fpg", "nomad", "success", "success ({}). The full",
              table=NAV_NOW),
    Num(IN_NOW, "68.4%", NAV_NOW, _nav("full", "success"), pct(1), "reaches {} with 0.35"),
    Num(IN_NOW, "0.35", NAV_NOW, _nav("full", "collisions"), f2, "reaches 68.4% with {}\n  collisions"),
    _nav_pair(IN_NOW, "+0.07 [−0.06, +0.20]", "full", "nomad", "success", "collisions: {} success and",
              table=NAV_NOW),
    _nav_pair(IN_NOW, "−0.56 [−1.16, +0.04]", "full", "nomad", "collisions", "success and {} collisions against",
              table=NAV_NOW),
    _nav_pair(IN_NOW, "+0.14 [+0.00, +0.28]", "full", "nomad", "success", "the same comparison was {} and"),
    _nav_pair(IN_NOW, "−1.09 [−1.78, −0.39]", "full", "nomad", "collisions", "[+0.00, +0.28] and {}\n  ([history]"),
    _nav_pair(IN_NOW, "+0.05 [−0.08, +0.19]", "vint", "full", "success", "`vint` − `full` is\n  {} success",
              table=NAV_NOW),
    _nav_pair(IN_NOW, "−0.09 [−0.37, +0.19]", "vint", "full", "collisions", "success and {} collisions.",
              table=NAV_NOW),
    Num(IN_NOW, "12.7–13.1", NAV_NOW, "methods", span(".1f", "–"), "successful episodes are {} m against",
        derive=lambda ms: [m["overall"]["path_length_successful"]["mean"] for k, m in ms.items() if k != "expert"]),
    Num(IN_NOW, "12.5", NAV_NOW, "methods/expert/overall/path_length_successful/mean", f1, "the expert's {} m."),
    # ---- the sampler change, paired with the leading-spacing table
    _nav_pair(IN_NOW, "+0.05 [−0.08, +0.19]", "nomad", "nomad", "success", "trailing spacing changes success by {}",
              table=NAV_NOW, second_table=NAV5L_EVAL),
    _nav_pair(IN_NOW, "−0.56 [−1.45, +0.33]", "nomad", "nomad", "collisions", "collisions per episode by\n  {}:",
              table=NAV_NOW, second_table=NAV5L_EVAL),
    Num(IN_NOW, "0.562", NAV_SPACING_CHOICE, "rows/0/success_rate", f3, "validation result ({} / 0.96"),
    Num(IN_NOW, "0.96", NAV_SPACING_CHOICE, "rows/0/collisions", f2, "(0.562 / {} to 0.646"),
    Num(IN_NOW, "0.646", NAV_SPACING_CHOICE, "rows/1/success_rate", f3, "to {} / 0.46)"),
    Num(IN_NOW, "0.46", NAV_SPACING_CHOICE, "rows/1/collisions", f2, "0.646 / {}), smaller"),
    _nav_pair(IN_NOW, "−0.02 [−0.15, +0.11]", "full", "full", "success", "(`full`: {} success,",
              table=NAV_NOW, second_table=NAV5L_EVAL),
    _nav_pair(IN_NOW, "−0.04 [−0.47, +0.40]", "full", "full", "collisions", "success, {} collisions):",
              table=NAV_NOW, second_table=NAV5L_EVAL),
    _nav_pair(IN_NOW, "−0.60 [−1.11, −0.09]", "nomad+randblend", "nomad+randblend", "collisions",
              "collides less with trailing spacing ({})", table=NAV_ABL_NOW, second_table=NAV5L_ABL),
    # ---- the ablation
    Num(IN_NOW, "27", NAV_ABL_NOW, "methods", f0, "57 episodes per row ({} minutes for the three)",
        derive=_rows_minutes),
    Num(IN_NOW, "27", NAV_ABL_NOW, "methods", f0, "the ablation took {} minutes at 3 repeats",
        derive=_rows_minutes),
    _nav_pair(IN_NOW, "−0.07 [−0.18, +0.04]", "nomad+blend", "nomad+randblend", "success",
              "`nomad+randblend`\n  is {} success", table=NAV_ABL_NOW),
    _nav_pair(IN_NOW, "+0.18 [−0.15, +0.50]", "nomad+blend", "nomad+randblend", "collisions",
              "success and {} collisions, `full`", table=NAV_ABL_NOW),
    _nav_pair(IN_NOW, "+0.07 [−0.05, +0.19]", "full", "nomad+fpg+randblend", "success",
              "`nomad+fpg+randblend`\n  {} and", table=NAV_NOW, second_table=NAV_ABL_NOW),
    _nav_pair(IN_NOW, "−0.18 [−0.62, +0.26]", "full", "nomad+fpg+randblend", "collisions",
              "+0.19] and {}. The paper's", table=NAV_NOW, second_table=NAV_ABL_NOW),
    _nav_pair(IN_NOW, "−0.07", "nomad+blend", "nomad", "success", "TFDS-weighted blending gives {}\n  [",
              table=NAV_ABL_NOW, second_table=NAV_NOW, mean_only=True),
    Num(IN_NOW, "[−0.19, +0.05]", NAV_ABL_NOW, "methods/nomad+blend/by_route/open-0-0/success/0",
        lambda v: f"[{minus('+.2f')(v[1])}, {minus('+.2f')(v[2])}]", "gives −0.07\n  {} success",
        derive=lambda _, ms, ms2: _paired(ms["nomad+blend"], ms2["nomad"], "success"),
        more=(f"{NAV_ABL_NOW}:methods", f"{NAV_NOW}:methods")),
    _nav_pair(IN_NOW, "−0.30 [−0.69, +0.09]", "nomad+blend", "nomad", "collisions", "success and {} collisions, random",
              table=NAV_ABL_NOW, second_table=NAV_NOW),
    _nav_pair(IN_NOW, "+0.00 [−0.10, +0.10]", "nomad+randblend", "nomad", "success", "random-weight blending {} and",
              table=NAV_ABL_NOW, second_table=NAV_NOW),
    _nav_pair(IN_NOW, "−0.47 [−0.95, +0.00]", "nomad+randblend", "nomad", "collisions", "+0.10] and\n  {} (the",
              table=NAV_ABL_NOW, second_table=NAV_NOW),
    _nav_pair(IN_NOW, "+0.00 [−0.13, +0.13]", "nomad+fpg+randblend", "nomad+fpg", "success",
              "`nomad+fpg`: {} success", table=NAV_ABL_NOW, second_table=NAV_NOW),
    _nav_pair(IN_NOW, "+0.12 [−0.28, +0.52]", "nomad+fpg+randblend", "nomad+fpg", "collisions",
              "success, {} collisions)", table=NAV_ABL_NOW, second_table=NAV_NOW),
    Num(IN_NOW, "844", NAV_ABL_NOW, "methods/nomad+blend/wall_time_s", f0, "`nomad+blend` took {} s against"),
    Num(IN_NOW, "426", NAV_ABL_NOW, "methods/nomad+randblend/wall_time_s", f0, "against {} s for `nomad+randblend`"),
    # ---- the ablation at 10 repeats
    Num(IN_NOW, "10", NAV10_ABL, "repeats", d, "eval imagenav --repeats {} --methods nomad+blend"),
    Num(IN_NOW, "190", NAV10_ABL, "methods/nomad+blend/overall/n", d, "## The ablation at 10 repeats ({} episodes"),
    Num(IN_NOW, "10", NAV10_ABL, "repeats", d, "rows at the command's default {} repeats, on the 190"),
    Num(IN_NOW, "190", NAV10_ABL, "methods/nomad+randblend/overall/n", d, "repeats, on the {} episodes of the"),
    Num(IN_NOW, "66", NAV10_ABL, "methods", f0, "run once ({} minutes on 2\ncores", derive=_rows_minutes),
    Num(IN_NOW, "66", NAV10_ABL, "methods", f0, "27 minutes at 3 repeats and {} at 10.", derive=_rows_minutes),
    Num(IN_NOW, "90", NAV10_ABL, "methods/nomad+blend/by_group/open/n", d,
        "By route group (open: {} episodes; indoor: 100):\n\n| row | SR open | coll. open | SPL open | SR indoor | "
        "coll. indoor | SPL indoor |\n|---|---|---|---|---|---|---|\n| nomad+blend"),
    Num(IN_NOW, "190", NAV10_ABL, "methods/nomad+fpg+randblend/overall/n", d,
        "Paired over the same {} episodes with the 10-repeat table's rows"),
    _nav10_pair("−0.43", "nomad+blend", "nomad", "collisions", "mean", "blending gives {} collisions per episode"),
    _nav10_pair("[−0.70, −0.16]", "nomad+blend", "nomad", "collisions", "episode", "(per episode {}, per route"),
    _nav10_pair("[−0.84, −0.03]", "nomad+blend", "nomad", "collisions", "route", "per route\n  {}) and random"),
    _nav10_pair("−0.34", "nomad+randblend", "nomad", "collisions", "mean", "random-weight blending {} (["),
    _nav10_pair("[−0.60, −0.09]", "nomad+randblend", "nomad", "collisions", "episode", "blending −0.34 ({}, per route"),
    _nav10_pair("[−0.71, +0.02]", "nomad+randblend", "nomad", "collisions", "route", "−0.09], per route {}); with"),
    _nav10_pair("−0.18", "nomad+fpg+randblend", "nomad+fpg", "collisions", "mean", "lowers them further ({},"),
    _nav10_pair("[−0.35, −0.02]", "nomad+fpg+randblend", "nomad+fpg", "collisions", "episode",
                "further (−0.18, {}, per"),
    _nav10_pair("[−0.31, −0.06]", "nomad+fpg+randblend", "nomad+fpg", "collisions", "route",
                "per route {}). Success does"),
    _nav10_pair("+0.06", "nomad+blend", "nomad+randblend", "success", "mean",
                "`nomad+randblend` is {} success (", episode="open-0-1/0"),
    _nav10_pair("[−0.00, +0.12]", "nomad+blend", "nomad+randblend", "success", "episode",
                "+0.06 success ({}, per route", episode="open-0-2/0"),
    _nav10_pair("[−0.01, +0.12]", "nomad+blend", "nomad+randblend", "success", "route",
                "+0.12], per route {}) and", episode="open-2-1/0"),
    _nav10_pair("−0.09", "nomad+blend", "nomad+randblend", "collisions", "mean", "and {} collisions\n  (["),
    _nav10_pair("[−0.25, +0.07]", "nomad+blend", "nomad+randblend", "collisions", "episode",
                "collisions\n  ({}); with"),
    _nav10_pair("−0.02", "full", "nomad+fpg+randblend", "success", "mean",
                "`nomad+fpg+randblend`: {} success,", episode="open-0-1/0"),
    _nav10_pair("+0.12", "full", "nomad+fpg+randblend", "collisions", "mean", "success,\n  {} collisions ["),
    _nav10_pair("[−0.05, +0.29]", "full", "nomad+fpg+randblend", "collisions", "episode", "+0.12 collisions {})."),
    Num(IN_NOW, "1864", NAV10_ABL, "methods/nomad+blend/wall_time_s", f0, "cost time: {} s for `nomad+blend`"),
    Num(IN_NOW, "1095", NAV10_ABL, "methods/nomad+randblend/wall_time_s", f0, "against {} s for `nomad+randblend` (an"),
    # ---- the TFDS uncertainty study
    Num(IN_NOW, "105", UNC_NOW, "n_perturbed_decisions/noise", d, "separates the {} decisions inside"),
    Num(IN_NOW, "589", UNC_NOW, "n_nominal_decisions", d, "windows\nfrom the {} decisions"),
    # ---- the study on all 19 routes, and the candidate-spread baseline
    Num(IN_NOW, "19", UNC_ALL, "settings/routes", d, "The study on all {} routes, with", derive=len),
    Num(IN_NOW, "76", UNC_ALL, "episodes", d, "of the suite ({} episodes),", derive=len),
    Num(IN_NOW, "8", UNC_ALL, "settings/num_candidates", d, "a decision's K = {} candidates"),
    *[Num(IN_NOW, text, UNC_ALL, f"{base}auroc/{kind}", f3, context) for text, base, kind, context in [
        ("0.600", "", "occlusion", "detects occlusion, weakly**: AUROC {} ["),
        ("0.443", "", "noise", "it falls ({} ["), ("0.553", "", "wrong_goal", "is not separated ({} ["),
        ("0.532", "", "pooled", "pooled, {} [0.47"),
        ("0.444", "baseline_scores/candidate_spread/", "noise", "perturbation by perturbation ({}, 0.591"),
        ("0.591", "baseline_scores/candidate_spread/", "occlusion", "(0.444, {}, 0.546;"),
        ("0.546", "baseline_scores/candidate_spread/", "wrong_goal", "0.591, {}; pooled"),
        ("0.527", "baseline_scores/candidate_spread/", "pooled", "pooled\n  {}), because")]],
    *[Num(IN_NOW, text, UNC_ALL, f"auroc_ci/{kind}", lambda ci: f"[{ci[0]:.2f}, {ci[1]:.2f}]", context)
      for text, kind, context in [("[0.53, 0.67]", "occlusion", "AUROC 0.600 {}, the first"),
                                  ("[0.38, 0.51]", "noise", "(0.443 {}: noisier"),
                                  ("[0.46, 0.65]", "wrong_goal", "(0.553 {}); pooled"),
                                  ("[0.47, 0.59]", "pooled", "pooled, 0.532 {}.")]],
    Num(IN_NOW, "8,042", UNC_ALL, "episodes/0/steps", fx(","), "over all {} decisions of the 76",
        derive=lambda _, eps: sum(e["steps"] for e in eps), more=(f"{UNC_ALL}:episodes",)),
    Num(IN_NOW, "76", UNC_ALL, "episodes", d, "decisions of the {} episodes", derive=len),
    Num(IN_NOW, "0.88", UNC_ALL, "episodes/0/candidate_spread", f2, "episodes is\n  {}.",
        derive=lambda _, eps: _spearman([v for e in eps for v in e["log_tfds"]],
                                        [v for e in eps for v in e["candidate_spread"]]),
        more=(f"{UNC_ALL}:episodes",)),
    *[Num(IN_NOW, text, UNC_NOW, f"auroc/{kind}", f3, context) for text, kind, context in [
        ("0.564", "occlusion", "under occlusion (AUROC {} ["), ("0.453", "noise", "camera noise\n({} ["),
        ("0.488", "wrong_goal", "wrong goal image ({} ["), ("0.502", "pooled", "pooled, {}\n[")]],
    *[Num(IN_NOW, text, UNC_NOW, f"auroc_ci/{kind}", lambda ci: f"[{ci[0]:.2f}, {ci[1]:.2f}]", context)
      for text, kind, context in [
          ("[0.43, 0.71]", "occlusion", "(AUROC 0.564 {})"), ("[0.35, 0.59]", "noise", "(0.453 {})"),
          ("[0.34, 0.66]", "wrong_goal", "(0.488 {})"), ("[0.40, 0.63]", "pooled", "0.502\n{}. Every")]],
    Num(IN_NOW, "0.5", UNC_NOW, "auroc_ci", fx(".1f"), "Every interval includes chance ({})",
        derive=lambda ci: 0.5 if all(lo <= 0.5 <= hi for lo, hi in ci.values()) else -1.0),
    Num(IN_NOW, "5", UNC_NOW, "settings/routes", d, "a percentile bootstrap over the {}\nroutes", derive=len),
    Num(IN_NOW, "2,000", UNC_NOW, "auroc_ci_method", str, "(2,000 resamples; a route's",
        derive=lambda m: "2,000" if m == "percentile bootstrap over routes, 2000 resamples" else m),
    *[Num(IN_NOW, text, UNC_PREV, f"auroc/{kind}", f3, context) for text, kind, context in [
        ("0.468", "noise", "earlier machine, gave {}, 0.554"), ("0.554", "occlusion", "gave 0.468, {} and 0.474"),
        ("0.474", "wrong_goal", "0.554 and {}, pooled"), ("0.499", "pooled", "0.474, pooled {} (the runs")]],
    Num(IN_NOW, "0.499", NAV5L_UNC, "auroc/noise", f3, "study gave {}, 0.567 and 0.529"),
    Num(IN_NOW, "0.567", NAV5L_UNC, "auroc/occlusion", f3, "gave 0.499, {} and 0.529"),
    Num(IN_NOW, "0.529", NAV5L_UNC, "auroc/wrong_goal", f3, "0.567 and {}\n([history]"),
    Num(IN_NOW, "0.543", NAV2_UNC, "auroc/noise", f3, "24,000 {}, 0.619 and\n0.466"),
    Num(IN_NOW, "0.619", NAV2_UNC, "auroc/occlusion", f3, "0.543, {} and\n0.466, v1"),
    Num(IN_NOW, "0.466", NAV2_UNC, "auroc/wrong_goal", f3, "0.619 and\n{}, v1"),
    Num(IN_NOW, "0.430", UNC, "auroc/noise", f3, "v1 {}, 0.503 and 0.471"),
    Num(IN_NOW, "0.503", UNC, "auroc/occlusion", f3, "0.430, {} and 0.471."),
    Num(IN_NOW, "0.471", UNC, "auroc/wrong_goal", f3, "0.503 and {}. On 5"),
    # ---- latency of the exact Fisher normal
    Num(IN_NOW, "5", NAVLAT_EXACT, "repeats", d, "and FPG-OPS, {} interleaved rounds"),
    Num(IN_NOW, "2", NAVLAT_EXACT, "torch_threads", d, "otherwise idle machine ({} torch threads)"),
    *[Num(IN_NOW, text, NAVLAT_EXACT, "rows", f1, context, derive=lambda rows, row=row, steps=steps: lat(
        rows, row, steps) / lat(rows, "nomad", steps))
      for text, row, steps, context in [
          ("19.4", "fpg-exact", 10, "exact normal costs {}x the unguided"),
          ("16.5", "fpg-exact", 4, "and {}x at 4 steps"),
          ("7.5", "vjp-fisher", 10, "VJP-Fisher {}x and 6.4x"), ("6.4", "vjp-fisher", 4, "VJP-Fisher 7.5x and {}x,"),
          ("2.4", "fpg-ops", 10, "FPG-OPS {}x and 2.2x"), ("2.2", "fpg-ops", 4, "FPG-OPS 2.4x and {}x, in")]],
    Num(IN_NOW, "16.5", NAVLAT_EXACT, "rows", f1, "row ({}x the unguided decision at 4 steps",
        derive=lambda rows: lat(rows, "fpg-exact", 4) / lat(rows, "nomad", 4)),
    # ---- the exact-normal row on the suite (three pieces, joined) and the machine check beside it
    *[Num(IN_NOW, text, NAV_EXACT_PIECES[i], f"settings/{key}", d, context) for text, i, key, context in [
        ("3", 0, "repeats", "in three pieces ({}, 3 and 4 repeats"), ("3", 1, "repeats", "(3, {} and 4 repeats"),
        ("4", 2, "repeats", "3 and {} repeats; the second"), ("3", 1, "seed_start", "the second on `--seed-start {}`"),
        ("6", 2, "seed_start", "the third on `--seed-start {}`")]],
    *[Num(IN_NOW, text, NAV_EXACT_PIECES[i], "methods", f0, context, derive=_rows_minutes) for text, i, context in [
        ("48", 0, "6`; {}, 55 and 66 minutes"), ("55", 1, "; 48, {} and 66 minutes"),
        ("66", 2, "48, 55 and {} minutes, the second")]],
    Num(IN_NOW, "10", NAV_EXACT, "repeats", d, "joined into one table of {} repeats"),
    Num(IN_NOW, "190", NAV_EXACT, "methods/nomad+fpg-exact/overall/n", d, "Its {} episodes are those of the 10-repeat"),
    Num(IN_NOW, "3", NAV_VCHECK, "repeats", d, "re-run at {} repeats just after"),
    Num(IN_NOW, "57", NAV_VCHECK, "methods/vint/by_route/open-0-0/success/0", d, "row in all {} episodes' success",
        derive=_same_episodes, more=(f"{NAV_VCHECK}:methods", f"{NAV10_U}:methods")),
    Num(IN_NOW, "0.30", NAV_EXACT, "methods/nomad+fpg-exact/overall/collisions/mean", f2,
        "guided rows**: {} per episode"),
    *[Num(IN_NOW, text, NAV10_ROW[row], _nav(row, key), fmt, context) for text, row, key, fmt, context in [
          ("0.48", "nomad+fpg", "collisions", f2, "against {} with FPG-OPS' proxy"),
          ("0.47", "nomad+tg", "collisions", f2, "and {} without projection"),
          ("0.637", "nomad+fpg", "success", f3, "(0.653, {}, 0.579)"),
          ("0.579", "nomad+tg", "success", f3, "(0.653, 0.637, {})")]],
    Num(IN_NOW, "0.653", NAV_EXACT, "methods/nomad+fpg-exact/overall/success/mean", f3, "same success ({}, 0.637"),
    _exact_pair("−0.18", "nomad+fpg", "collisions", "mean", "over FPG-OPS\n  ({}) and over", episode="indoor-0-0/0"),
    _exact_pair("−0.17", "nomad+tg", "collisions", "mean", "unprojected guidance ({}) has", episode="indoor-0-0/0"),
    replace(_exact_pair("+0.0004", "nomad+fpg", "collisions", "route", "upper end over FPG-OPS is {})",
                        episode="indoor-0-0/0"), fmt=lambda ci: f"{ci[1]:+.4f}"),
    *[_exact_pair(text, "nomad+fpg", "collisions", "mean", context, episode="indoor-0-0/0", repeats=repeats)
      for text, repeats, context in [("−0.40", 3, "grew: {} over FPG-OPS on the first 3"),
                                     ("−0.24", 6, "repeats, {} on the first 6"), ("−0.18", 10, "6, {} on all 10")]],
    Num(IN_NOW, "0.178", FN, "models/imagenav/cosines/ops (fpg-ops)/median", f3, "(median |cosine| {} against"),
    Num(IN_NOW, "0.182", FN, "models/imagenav/cosines/random direction/median", f3, "against {},\n  [fisher_normal"),
    _exact_pair("+0.09", "nomad", "success", "mean", "the exact-normal row is {} success"),
    _exact_pair("[+0.02, +0.16]", "nomad", "success", "episode", "(per episode {}, per route"),
    _exact_pair("[−0.03, +0.21]", "nomad", "success", "route", "per route\n  {}) and", episode="indoor-0-0/1"),
    _exact_pair("−0.56", "nomad", "collisions", "mean", "and {} collisions ([", episode="indoor-0-0/0"),
    _exact_pair("[−0.84, −0.28]", "nomad", "collisions", "episode", "collisions ({} /", episode="indoor-0-0/0"),
    _exact_pair("[−1.05, −0.08]", "nomad", "collisions", "route", "/ {}): the only", episode="indoor-0-0/0"),
    _nav_pair(IN_NOW, "[−0.79, +0.03]", "nomad+fpg", "nomad", "collisions", "per-route interval is {},",
              NAV10_G, NAV10_U, by_route=True),
    Num(IN_NOW, "16.5", NAVLAT_EXACT, "rows", f1, "**At {}x the unguided decision on this CPU**",
        derive=lambda rows: lat(rows, "fpg-exact", 4) / lat(rows, "nomad", 4)),
    Num(IN_NOW, "622", NAVLAT_EXACT, "rows", f0, "CPU** ({} ms at K = 8",
        derive=lambda rows: lat(rows, "fpg-exact", 4)),
    Num(IN_NOW, "169", NAV_EXACT, "methods", f0, "closed loop: {} minutes for 190", derive=_rows_minutes),
    Num(IN_NOW, "190", NAV_EXACT, "methods/nomad+fpg-exact/overall/n", d, "minutes for {} episodes, where"),
    Num(IN_NOW, "190", NAV10_U, "methods/nomad/overall/n", d, "unguided row's {} took 12"),
    Num(IN_NOW, "12", NAV10_U, "methods/nomad/wall_time_s", f0, "190 took {}. On a GPU", derive=lambda s: s / 60),
    # ---- latency
    Num(IN_NOW, "15", NAVLAT_NOW, "repeats", d, "median of {} rounds, with the rows interleaved"),
    Num(IN_NOW, "4.8", NAVLAT_NOW, "encode_ms", f1, "Encoding\ntakes {} ms;"),
    Num(IN_NOW, "118.3", NAVLAT_NOW, "rows", f1, "FPG-OPS at 4 steps ({} ms)", derive=lambda r: lat(r, "fpg-ops", 4)),
    Num(IN_NOW, "130.9", NAVLAT_NOW, "rows", f1, "NoMaD at 10 steps ({} ms)", derive=lambda r: lat(r, "nomad", 10)),
    Num(IN_NOW, "met", NAVLAT_NOW, "targets/fpg-ops@4 faster than nomad@10", lambda ok: "met" if ok else "not met",
        "(130.9 ms): **{}**."),
    Num(IN_NOW, "2.53", NAVLAT_NOW, "rows", f2, "FPG-OPS costs {}x (10 steps)",
        derive=lambda r: lat(r, "fpg-ops", 10) / lat(r, "nomad", 10)),
    Num(IN_NOW, "2.02", NAVLAT_NOW, "rows", f2, "and {}x (4 steps) of unguided",
        derive=lambda r: lat(r, "fpg-ops", 4) / lat(r, "nomad", 4)),
    Num(IN_NOW, "1.42", NAVLAT_NOW, "rows", f2, "  {}x / 1.13x without it",
        derive=lambda r: lat(r, "fpg-ops-no-tfds", 10) / lat(r, "nomad", 10)),
    Num(IN_NOW, "1.13", NAVLAT_NOW, "rows", f2, "  1.42x / {}x without it",
        derive=lambda r: lat(r, "fpg-ops-no-tfds", 4) / lat(r, "nomad", 4)),
    Num(IN_NOW, "1057", NAVLAT_NOW, "rows", f0, "VJP-Fisher costs {} ms at 10 steps",
        derive=lambda r: lat(r, "vjp-fisher", 10)),
    Num(IN_NOW, "3.20", NAVLAT_NOW, "rows", f2, "at 10 steps, {}x FPG-OPS.",
        derive=lambda r: lat(r, "vjp-fisher", 10) / lat(r, "fpg-ops", 10)),
    Num(IN_NOW, "108.3", NAVLAT_NOW, "rows", f1, "4 steps) takes **{} ms**", derive=lambda r: lat(r, "full", 4)),
    Num(IN_NOW, "4.8", NAVLAT_NOW, "encode_ms", f1, "(encoding {} ms against 3.0 ms there"),
    Num(IN_NOW, "3.0", NAV2_LAT, "encode_ms", f1, "against {} ms there,"),
    *_imagenav_render_numbers(IN_NOW),
]
NUMBERS.extend(NAV_NOW_NUMBERS)

#: docs/policies_imagenav.md, the timestep-spacing probe
_SPACING_HELD = "offline/held_out/diffusion DDIM-4"
NUMBERS.extend([
    Num(PI, "37", NAV_DIAG_SPACING, "elapsed_s", f0, "the same 512 held-out frames as the diagnosis above ({} s)"),
    # the v6 probe (v5's run resumed on a 24,000-step schedule)
    Num(PI, "2,731", NAV_V6_TRAIN, "nomad/resumed_elapsed_s", fx(",.0f"), "The resumed 12,000 steps took {} s on 2"),
    Num(PI, "0.278", NAV_V6_TRAIN, "nomad/step_time_s", f3, "2 cores ({} s per step over the whole run)"),
    Num(PI, "0.0503", NAV_V6_TRAIN, "nomad/final_loss", fx(".4f"), "The final\nloss is {} (action 0.0122)"),
    Num(PI, "0.0122", NAV_V6_TRAIN, "nomad/final_action_loss", fx(".4f"), "loss is 0.0503 (action {}), against"),
    Num(PI, "0.0639", NAV_V5_TRAIN, "nomad/final_loss", fx(".4f"), "against {} (action 0.0159) at the end"),
    Num(PI, "0.0159", NAV_V5_TRAIN, "nomad/final_action_loss", fx(".4f"), "0.0639 (action {}) at the end"),
    Num(PI, "0.047", NAV_DIAG_V5_STEPS[12000], _V6_OFF.format("held_out", "exec_err"), f3,
        "error goes from {} to 0.044"),
    Num(PI, "0.044", NAV_DIAG_V6_STEPS[24000], _V6_OFF.format("held_out", "exec_err"), f3, "goes from 0.047 to {} m"),
    Num(PI, "0.040", NAV_DIAG_V6_STEPS[24000], _V6_OFF.format("held_out", "mean_exec_err"), f3,
        "the mean of the 8 samples ({} m) is now"),
    Num(PI, "0.042", NAV_DIAG_V6_STEPS[24000], "offline/held_out/regression/exec_err/mean", f3,
        "baseline's prediction ({} m). The training-frame"),
    Num(PI, "0.063", NAV_DIAG_V6_STEPS[24000], _V6_OFF.format("training", "ade"), f3, "held-out one ({} against 0.074"),
    Num(PI, "0.074", NAV_DIAG_V6_STEPS[24000], _V6_OFF.format("held_out", "ade"), f3, "(0.063 against {} m per sample"),
    Num(PI, "0.077", NAV_DIAG_V5_STEPS[12000], _V6_OFF.format("training", "ade"), f3,
        "step 12,000 had {} against\n0.080"),
    Num(PI, "0.080", NAV_DIAG_V5_STEPS[12000], _V6_OFF.format("held_out", "ade"), f3, "had 0.077 against\n{} m): the"),
    Num(PI, "0.27", NAV_CHOICE_V6, "rows/1/collisions", f2, "collides less ({} against 0.46 per episode"),
    Num(PI, "0.46", NAV_CHOICE_V6, "rows/0/collisions", f2, "(0.27 against {} per episode"),
    Num(PI, "0.271", NAV_CHOICE_V6, "rows/1/collision_episodes", f3, "and {} of the episodes touch"),
    Num(PI, "0.354", NAV_CHOICE_V6, "rows/0/collision_episodes", f3, "a wall against {}), but"),
    Num(PI, "0.604", NAV_CHOICE_V6, "rows/1/success_rate", f3, "succeed more often ({} against 0.646"),
    Num(PI, "0.646", NAV_CHOICE_V6, "rows/0/success_rate", f3, "(0.604 against {}, two episodes of 48)"),
    Num(PI, "512", NAV_DIAG_SPACING, "offline/held_out/frames", d, "Offline, on the same {} held-out frames"),
    Num(PI, "0.047", NAV_DIAG_SPACING, _SPACING_HELD + " trailing/exec_err/mean", f3, "DDPM-10 sample ({} m executed"),
    Num(PI, "0.060", NAV_DIAG_SPACING, _SPACING_HELD + "/exec_err/mean", f3, "against {} m with leading spacing"),
    Num(PI, "0.042", NAV_DIAG_SPACING, _SPACING_HELD + " trailing/mean_exec_err/mean", f3,
        "baseline's prediction ({} m). The samples"),
    Num(PI, "0.042", NAV_DIAG_SPACING, "offline/held_out/regression/exec_err/mean", f3,
        "as close as the ViNT-style baseline's prediction ({} m)"),
    Num(PI, "0.022", NAV_DIAG_SPACING, _SPACING_HELD + " trailing/exec_spread/mean", f3, "as much\n({} m against"),
    Num(PI, "0.041", NAV_DIAG_SPACING, _SPACING_HELD + "/exec_spread/mean", f3, "(0.022 m against {} m)"),
    Num(PI, "0.037", NAV_DIAG_SPACING, _SPACING_HELD + " trailing/min_ade/mean", f3, "further ({} m against"),
    Num(PI, "0.033", NAV_DIAG_SPACING, _SPACING_HELD + "/min_ade/mean", f3, "(0.037 m against {} m)"),
    Num(PI, "48", NAV_SPACING_CHOICE, "rows/1/episodes", d, "3 repeats ({} episodes)"),
    Num(PI, "0.646", NAV_SPACING_CHOICE, "rows/1/success_rate", f3, "more often ({} against 0.562)"),
    Num(PI, "0.562", NAV_SPACING_CHOICE, "rows/0/success_rate", f3, "(0.646 against {})"),
    Num(PI, "0.46", NAV_SPACING_CHOICE, "rows/1/collisions", f2, "half as much\n  ({} against 0.96"),
    Num(PI, "0.96", NAV_SPACING_CHOICE, "rows/0/collisions", f2, "(0.46 against {} per episode)"),
    Num(PI, "0.042", NAV_SPACING_CHOICE, "rows/0/capped_episodes", f3, "collision cap ({} of them"),
])


def test_only_the_sampler_changed_between_the_leading_and_trailing_tables() -> None:
    """The rows that do not sample the diffusion policy (expert, vint) are the same episode for episode, and the
    recorded settings differ only in the spacing (and the provenance of the checkpoints)."""
    r = load_results()
    now, before = r[NAV_NOW], r[NAV5L_EVAL]
    for method in ("expert", "vint"):
        a, b = ({k: v for k, v in t["methods"][method].items() if k != "wall_time_s"} for t in (now, before))
        assert a == b, method
    changed = {k for k in set(now["settings"]) | set(before["settings"])
               if now["settings"].get(k) != before["settings"].get(k)}
    assert changed == {"timestep_spacing"} and now["settings"]["timestep_spacing"] == "trailing"
    assert "timestep_spacing" not in before["settings"]  # recorded since the probe; before it, diffusers' leading
    for table in (r[NAV_ABL_NOW], r[UNC_NOW]):
        assert table["settings"]["timestep_spacing"] == "trailing"


def test_the_spacing_probe_reproduces_the_v5_diagnosis() -> None:
    """The spacing probe's offline run re-measured the leading DDIM-4 and DDPM-10 samplers and the regression on the
    same frames as the v5 diagnosis: the same values, to the last digit."""
    r = load_results()
    now, before = r[NAV_DIAG_SPACING]["offline"]["held_out"], r[NAV_DIAG_V5]["offline"]["held_out"]
    assert r[NAV_DIAG_SPACING]["checkpoint_sha256"] == r[NAV_DIAG_V5]["checkpoint_sha256"]
    for key in ("diffusion DDIM-4", "diffusion DDPM-10", "regression", "stationary", "frames"):
        assert now[key] == before[key], key
    assert set(now) - set(before) == {"diffusion DDIM-4 trailing"}


def test_the_schedule_probe_measured_v5s_own_checkpoints_on_the_spacing_probes_frames() -> None:
    """The v6 probe's offline table: v5's checkpoints along one run (the shipped one last), with the held-out frames
    of the spacing probe (its step-12,000 held-out block again, to the last digit) plus the training frames."""
    r = load_results()
    runs = {r[name]["checkpoint"].rsplit("/", 1)[0] for name in NAV_DIAG_V5_STEPS.values()}
    assert len(runs) == 1
    shipped = r[NAV_DIAG_V5_STEPS[12000]]
    assert shipped["checkpoint_sha256"] == r[NAV_DIAG_SPACING]["checkpoint_sha256"]
    assert shipped["offline"]["held_out"] == r[NAV_DIAG_SPACING]["offline"]["held_out"]
    for step, name in NAV_DIAG_V5_STEPS.items():
        assert r[name]["checkpoint"].endswith(f"step_{step:06d}")
        assert set(r[name]["offline"]) == {"held_out", "training"}


def test_the_v6_probe_evaluated_the_resumed_run_it_trained() -> None:
    """v6 is v5's run resumed: its record starts from the shipped v5 weights; the offline columns and the choice's
    candidate are that run's checkpoints, by sha256; the choice compared it with v5's trailing row."""
    r = load_results()
    record, choice = r[NAV_V6_TRAIN]["nomad"], r[NAV_CHOICE_V6]
    assert record["resumed_from"]["checkpoint_sha256"] == r[NAV_DIAG_SPACING]["checkpoint_sha256"]["diffusion"]
    assert record["steps"] == 24000 and record["resumed_from"]["step"] == r[NAV_V5_TRAIN]["nomad"]["steps"]
    for step, name in NAV_DIAG_V6_STEPS.items():
        assert r[name]["checkpoint_sha256"]["diffusion"] == record["checkpoint_sha256"][f"step_{step:06d}"]
    (incumbent, candidate) = choice["rows"]
    assert candidate["candidate_sha256"] == record["checkpoint_sha256"]["step_024000"]
    assert incumbent == {**r[NAV_SPACING_CHOICE]["rows"][1], "from_choice_json": NAV_SPACING_CHOICE}
    assert incumbent["sampler"] == candidate["sampler"] and incumbent["seeds"] == candidate["seeds"]
    assert choice["chosen_sha256"] == incumbent["candidate_sha256"]


def test_the_spacing_choice_compared_one_checkpoint_on_the_same_episodes() -> None:
    choice = load_results()[NAV_SPACING_CHOICE]
    (leading, trailing) = choice["rows"]
    assert leading["candidate_sha256"] == trailing["candidate_sha256"] == choice["chosen_sha256"]
    assert leading["sampler"] == {**trailing["sampler"], "timestep_spacing": "leading"}
    assert choice["chosen_sampler"]["timestep_spacing"] == "trailing"


#: the v4 planner's model card in its history folder, and the loss curve beside it
NUMBERS.append(Num("docs/results/history/maze2d-v4/MODEL_CARD.md", "0.0085", V4 + "training.json", "final_loss",
                   fx(".4f"), "at step 18,000: **{}**."))
#: ... and the v2 NoMaD-style checkpoint's (step 24,000), with its loss curve
NUMBERS.append(Num("docs/results/history/imagenav-v2/MODEL_CARD_imagenav.md", "0.0504", NAV2 + "training.json",
                   "final_loss", fx(".4f"), "Final losses (mean of the last 50 steps): total {}, action"))


#: docs/history/maze2d_v4.md and docs/history/guidance_study_v4.md: the v4 planner's pages, kept as they were
#: (the entries of the pages before v5 replaced v4, re-pointed at the history)
V4_NUMBERS: list[Num] = [
    Num(M2_V4, "256", CHOICE_V4, "map_seeds/1", d, "checkpoints on {} validation maps",
        derive=lambda last, first: last - first + 1, more=(f"{CHOICE_V4}:map_seeds/0",)),
    Num(M2_V4, "900,300", CHOICE_V4, "map_seeds/0", fx(",d"), "(seeds {}-900,555) by"),
    Num(M2_V4, "900,555", CHOICE_V4, "map_seeds/1", fx(",d"), "(seeds 900,300-{}) by"),
    Num(M2_V4, "1.61", MAZE_V4, "expert_path_length", f2, "mean on these maps: {}, JSON field"),
    Num(M2_V4, "0.265", MAZE_STABLE_V4, "methods/none/collision_rate", f3, "collisions from {} to 0.170"),
    Num(M2_V4, "0.170", MAZE_STABLE_V4, "methods/tg/collision_rate", f3, "from 0.265 to {}, with paths"),
    Num(M2_V4, "10%", MAZE_STABLE_V4, "methods/tg/path_length", pct(0), "with paths {} longer",
        derive=lambda a, b: a / b - 1, more=(f"{MAZE_STABLE_V4}:methods/none/path_length",)),
    Num(M2_V4, "1.73", MAZE_STABLE_V4, "methods/tg/path_length", f2, "({} against 1.57)"),
    Num(M2_V4, "1.57", MAZE_STABLE_V4, "methods/none/path_length", f2, "(1.73 against {})"),
    Num(M2_V4, "0.265", MAZE_V4, "methods/tg/collision_rate", f3, "it did not ({}, table above)"),
    Num(M2_V4, "0.160", MAZE_STABLE_V4, "methods/fpg-ops+tg/collision_rate", f3, "FPG-OPS + TG: {}, at the same"),
    Num(M2_V4, "0.59", MAZE_STABLE_V4, "methods/fpg-ops+tg/guidance_step_length", f2,
        "as long as raw guidance's ({} against"),
    Num(M2_V4, "0.59", MAZE_STABLE_V4, "methods/tg/guidance_step_length", f2, "against\n  {} workspace units"),
    Num(M2_V4, "0.265", MAZE_V4, "methods/none/collision_rate", f3, "| 0.243 / — | {} / 0.735 |"),
    Num(M2_V4, "0.735", MAZE_V4, "methods/none/success_rate", f3, "| 0.243 / — | 0.265 / {} |"),
    Num(M2_V4, "[0.209, 0.330]", MAZE_V4, "methods/none/collision_rate_ci", lambda v: _ci(v, ".3f"),
        "(the interval {} contains 0.25)"),
    Num(M2_V4, "0.250", MAZE_V4, "methods/fpg-paper/collision_rate", f3, "| fpg-paper {}, fpg-ops 0.255 |"),
    Num(M2_V4, "0.255", MAZE_V4, "methods/fpg-ops/collision_rate", f3, "fpg-paper 0.250, fpg-ops {} |"),
    Num(M2_V4, "0.265", MAZE_V4, "methods/tg/collision_rate", f3, "| paper step {}, stable step 0.170 |"),
    Num(M2_V4, "0.170", MAZE_STABLE_V4, "methods/tg/collision_rate", f3, "| paper step 0.265, stable step {} |"),
    Num(M2_V4, "0.235", MAZE_V4, "methods/fpg-ops+tg/collision_rate", f3, "| paper step {}, stable step 0.160 |"),
    Num(M2_V4, "0.160", MAZE_STABLE_V4, "methods/fpg-ops+tg/collision_rate", f3,
        "| paper step 0.235, stable step {} |"),
    Num(M2_V4, "0.160", MAZE_STABLE_V4, "methods/fpg-ops+tg/collision_rate", f3, "**not met** ({} at +10%)"),
    Num(M2_V4, "+10%", MAZE_STABLE_V4, "methods/fpg-ops+tg/path_length", lambda v: f"{v:+.0%}",
        "**not met** (0.160 at {})", derive=lambda a, b: a / b - 1,
        more=(f"{MAZE_STABLE_V4}:methods/none/path_length",)),
    Num(M2_V4, "0.160", MAZE_STABLE_V4, "methods/fpg-ops+tg/collision_rate", f3, "| stable step {} (FPG-OPS) and"),
    Num(M2_V4, "0.170", MAZE_STABLE_V4, "methods/tg/collision_rate", f3, "(exact normal) vs {}, same path"),
    Num(M2_V4, "0.265", MAZE_V4, "methods/none/collision_rate", f3, "it collides on {} of the test"),
    Num(M2_V4, "0.445", MAZE, f"{OL}/none/collision_rate", f3, "maps (v3: {} on its own"),
    Num(M2_V4, "0.265", MAZE_STABLE_V4, "methods/none/collision_rate", f3, "open loop as well ({} -> 0.170)"),
    Num(M2_V4, "0.170", MAZE_STABLE_V4, "methods/tg/collision_rate", f3, "as well (0.265 -> {})"),
    Num(M2_V4, "16", MAZE_V4, "fisher/drift_maps", d, "## Fisher diagnostics (from the open-loop run, {} maps)"),
    Num(M2_V4, "0.91", MAZE_V4, "fisher/fisher_drift_relative/fpg-paper", f2, "fisher-drift)): fpg-paper {},"),
    Num(M2_V4, "1.16", MAZE_V4, "fisher/fisher_drift_relative/fpg-ops", f2, "fpg-ops {}, tg 0.42,"),
    Num(M2_V4, "0.42", MAZE_V4, "fisher/fisher_drift_relative/tg", f2, "fpg-ops 1.16, tg {}, fpg-ops+tg"),
    Num(M2_V4, "0.32", MAZE_V4, "fisher/fisher_drift_relative/fpg-ops+tg", f2,
        "tg 0.42, fpg-ops+tg {}, fpg-paper+tg"),
    Num(M2_V4, "0.33", MAZE_V4, "fisher/fisher_drift_relative/fpg-paper+tg", f2, "fpg-paper+tg {}. As for v3"),
    Num(M2_V4, "0.200", MAZE_V4, "fisher/ops_cosine_to_exact", f3, "grad_a I_t)| = **{}** over the reverse"),
    Num(M2_V4, "4", MAZE_V4, "fisher/cosine_maps", d, "steps on {}\n  maps (v3: 0.136)"),
    Num(M2_V4, "0.136", MAZE, "0/fisher/ops_cosine_to_exact", f3, "maps (v3: {}): the OPS proxy"),
    Num(M2_V4, "212", SB3_V4, "training/train_time_s", f0, "for 500,000 steps: {} s of training"),
    Num(M2_V4, "2000000", SB3_V4, "seeds/0", d, "(reset seeds\n{}-2000029, 256 steps;"),
    Num(M2_V4, "2000029", SB3_V4, "seeds/1", d, "2000000-{}, 256 steps;"),
    Num(M2_V4, "256", SB3_V4, "env_kwargs/max_episode_steps", d, "2000000-2000029, {} steps;"),
    Num(M2_V4, "30", SB3_V4, "n_episodes", d, "all on the first {} test maps"),
    Num(M2_V4, "0.267", SB3_V4, "agents/sb3-ppo/success_rate", f3, "success\n  {}, collision 0.033"),
    Num(M2_V4, "0.033", SB3_V4, "agents/sb3-ppo/collision_rate", f3, "collision {}, the lowest"),
    Num(M2_V4, "8.88", SB3_V4, "agents/sb3-ppo/path_length", f2, "Its paths are long ({})"),
    Num(M2_V4, "0.800", SB3_V4, "agents/diffusion:none/success_rate", f3, "more often ({} unguided, 0.933"),
    Num(M2_V4, "0.933", SB3_V4, "agents/diffusion:fpg-ops+tg/success_rate", f3, "unguided, {} with FPG-OPS"),
    Num(M2_V4, "0.367", SB3_V4, "agents/diffusion:none/collision_rate", f3, "collides more\n  ({}, 0.133)"),
    Num(M2_V4, "0.133", SB3_V4, "agents/diffusion:fpg-ops+tg/collision_rate", f3, "(0.367, {})."),
    Num(M2_V4, "10,000", SAC, "training/timesteps", fx(",d"), "the sparse reward, {} steps"),
    Num(M2_V4, "2,377", SAC, "training/train_time_s", fx(",.0f"), "steps: {} s of training"),
    Num(M2_V4, "40", SAC, "training/train_time_s", f0, "({} min; 2 cores", derive=lambda v: v / 60),
    Num(M2_V4, "30", SAC, "n_episodes", d, "then {} maps of the retired range"),
    Num(M2_V4, "1,000,000", SAC, "seeds/0", fx(",d"), "retired range {}-1,000,029"),
    Num(M2_V4, "1,000,029", SAC, "seeds/1", fx(",d"), "range 1,000,000-{} (no SAC"),
    Num(M2_V4, "0.000", SAC, "agents/sb3-sac-her/success_rate", f3, "(success {}, collision 0.967"),
    Num(M2_V4, "0.967", SAC, "agents/sb3-sac-her/collision_rate", f3, "collision {}, path 0.56)"),
    Num(M2_V4, "0.56", SAC, "agents/sb3-sac-her/path_length", f2, "path {}). The local view"),
    Num(M2_V4, "0.120", MAZE_CL_V4, "methods/fpg-ops+tg/collision_rate", f3, "collisions ({} against 0.220, with"),
    Num(M2_V4, "0.220", MAZE_CL_V4, "methods/tg/collision_rate", f3, "(0.120 against {}, with"),
    Num(M2_V4, "200", CL200_V4, "n_maps", d, "On all {} test maps, for those two rows"),
    Num(M2_V4, "0.210", CL200_V4, "methods/fpg-ops+tg/collision_rate", f3, "less than raw TG ({} against 0.265)"),
    Num(M2_V4, "0.265", CL200_V4, "methods/tg/collision_rate", f3, "(0.210 against {}) with"),
    Num(M2_V4, "2.03", CL200_V4, "methods/fpg-ops+tg/path_length", f2, "shorter paths ({} against 2.20)"),
    Num(M2_V4, "2.20", CL200_V4, "methods/tg/path_length", f2, "(2.03 against {}), but"),
    Num(M2_V4, "900,200", DIAG_V4, "map_seeds/0", fx(",d"), "Validation maps {}-900,263; each probe"),
    Num(M2_V4, "900,263", DIAG_V4, "map_seeds/1", fx(",d"), "Validation maps 900,200-{}; each probe"),
    Num(M2_V4, "0.297", DIAG_V4, "probes/published (DDPM-10, K=4)/collision_rate", f3, "steps ({} with 10 DDPM"),
    Num(M2_V4, "0.250", DIAG_V4, "probes/DDPM-100/collision_rate", f3, "DDPM steps, {} with 100)"),
    Num(M2_V4, "200", MAZE_STABLE_EXACT_V4, "n_maps", d, "here), on all {} test maps, beside"),
    Num(M2_V4, "0.175", MAZE_STABLE_EXACT_V4, "methods/fpg+tg/collision_rate", f3, "lower collisions: {}, against"),
    Num(M2_V4, "0.170", MAZE_STABLE_EXACT_V4, "methods/tg/collision_rate", f3, "against {} for raw\nguidance"),
    Num(M2_V4, "0.160", MAZE_STABLE_EXACT_V4, "methods/fpg-ops+tg/collision_rate", f3, "guidance and {} for FPG-OPS"),
    Num(M2_V4, "0.60", MAZE_STABLE_EXACT_V4, "methods/fpg+tg/guidance_step_length", f2, "applied step ({} against"),
    Num(M2_V4, "0.59", MAZE_STABLE_EXACT_V4, "methods/tg/guidance_step_length", f2, "(0.60 against {} workspace"),
    Num(M2_V4, "50", MAZE_STABLE_EXACT50_V4, "n_maps", d, "on the first {} maps alone (`--maps 50`"),
    Num(M2_V4, "0.120", MAZE_STABLE_EXACT50_V4, "methods/fpg+tg/collision_rate", f3, "ahead there, {} against"),
    Num(M2_V4, "0.140", MAZE_STABLE_EXACT50_V4, "methods/tg/collision_rate", f3, "0.120 against {}; on all"),
    Num(M2_V4, "0.175", MAZE_STABLE_EXACT_V4, "methods/fpg+tg/collision_rate", f3, "and {} (exact normal) vs"),
    Num(M2_V4, "0.175", MAZE_STABLE_EXACT_V4, "methods/fpg+tg/collision_rate", f3, "exact Fisher normal ({} on all"),
    Num(M2_V4, "99", FN_V4, "models/maze2d/cost_per_estimate/exact/x_forward", f0, "`fpg` costs about {} forward"),
    Num(M2_V4, "99", FN_V4, "models/maze2d/cost_per_estimate/exact/x_forward", f0, "about\n{} forward passes per"),
    Num(GS_V4, "99", FN_V4, "models/maze2d/cost_per_estimate/exact/x_forward", f0,
        "the exact normal, about {} forward"),
    Num(GS_V4, "1.53", STUDY_V4, "expert_path_length", f2, "expert's mean path on these\nmaps is {}."),
    Num(GS_V4, "0.375", STUDY_V4, "open_loop/0/collision_rate", f3, "collision **{}** ["),
    Num(GS_V4, "[0.27, 0.50]", STUDY_V4, "open_loop/0/collision_rate_ci", lambda v: _ci(v, ".2f"), "**0.375** {},"),
    Num(GS_V4, "0.336", STUDY_V4, "open_loop/0/candidate_collision_rate", f3, "candidates {}, path 1.51"),
    Num(GS_V4, "1.51", STUDY_V4, "open_loop/0/path_length", f2, "candidates 0.336, path {}."),
    Num(GS_V4, "0.312", STUDY_V4, "open_loop/1/collision_rate", f3, "from {} at 0.01 to"),
    Num(GS_V4, "0.156", STUDY_V4, "open_loop/7/collision_rate", f3, "to\n  {} at 0.3, and then"),
    Num(GS_V4, "0.203", STUDY_V4, "open_loop/17/collision_rate", f3, "best at\n  0.02-0.05 ({})"),
    Num(GS_V4, "0.938", STUDY_V4, "open_loop/25/collision_rate", f3, "diverges: {} at gamma = 1."),
    Num(GS_V4, "0.266", STUDY_V4, "open_loop/20/collision_rate", f3, "damage of too large a gamma ({} against"),
    Num(GS_V4, "0.422", STUDY_V4, "open_loop/19/collision_rate", f3, "(0.266 against {} at\n  gamma = 0.1)"),
    Num(GS_V4, "0.156", STUDY_V4, "open_loop/7/collision_rate", f3, "**gamma = 0.3** ({}, path 1.69"),
    Num(GS_V4, "1.69", STUDY_V4, "open_loop/7/path_length", f2, "(0.156, path {}\n  against 1.51"),
    Num(GS_V4, "1.51", STUDY_V4, "open_loop/0/path_length", f2, "against {} unguided)"),
    Num(GS_V4, "512", RESID_V4, "n_maps", str, "on {} other validation maps"),
    Num(GS_V4, "901,000-901,511", RESID_V4, "map_seeds/0", str, "(seeds {}), with",
        derive=lambda a, b: f"{a:,}-{b:,}", more=(f"{RESID_V4}:map_seeds/1",)),
    Num(GS_V4, "12.6", RESID_V4, "colliding_candidates/segment_cells_median", f1, "(median {} cells, where"),
    Num(GS_V4, "5.8", RESID_V4, "segments/expert_max_cells", f1, "the expert's longest is {})"),
    Num(GS_V4, "0.165-0.168", RESID_V4, "probes/gamma 1/candidate_collision_rate", str, "where it is ({}), and",
        derive=lambda *v: f"{min(v):.3f}-{max(v):.3f}",
        more=tuple(f"{RESID_V4}:probes/{k}/candidate_collision_rate"
                   for k in ("gamma 3", "margin 0.1", "16 loss points per segment"))),
    Num(GS_V4, "98%", RESID_V4, "colliding_candidates/fraction_unguided_same_noise_collides", pct(0),
        "(0.165-0.168), and {} of these"),
    Num(GS_V4, "0.205", RESID_V4, "rows/tg/collision_rate", f3, "collides on {} of the maps"),
    Num(GS_V4, "0.167", RESID_V4, "rows/tg/candidate_collision_rate", f3, "own candidates do ({})"),
    Num(GS_V4, "0.156", RESID_V4, "probes/blending cluster/collision_rate", f3, "gives {} and 0.158"),
    Num(GS_V4, "0.158", RESID_V4, "probes/blending best/collision_rate", f3, "0.156 and {} on these"),
    Num(M2_V4, "98%", RESID_V4, "colliding_candidates/fraction_unguided_same_noise_collides", pct(0),
        "undo ({} of them collide"),
]
NUMBERS += V4_NUMBERS


def _choose_pusht_gamma(rows: list[dict]) -> float:
    from fpg_gym.tasks.pusht.study import choose_gamma

    return choose_gamma({"seed_range": "validation", "rows": rows})


# --------------------------------------------------------------------------------------------------------
# tables: JSON -> the page's markdown


def _ci(ci: Sequence[float], spec: str) -> str:
    return f"[{ci[0]:{spec}}, {ci[1]:{spec}}]"


def _maze2d_heading(t: dict, suffix: str = "") -> Block:
    return [f"### {t['protocol']} — {t['n_maps']} maps, seeds {t['map_seeds'][0]}..{t['map_seeds'][1]}{suffix}"]


def _maze2d(t: dict, extra: Sequence[tuple[str, str, str]]) -> Block:
    """A Maze2D protocol table; ``extra`` adds (header, key, format spec) columns."""
    head = "| method | collision rate [95% CI] | path length [95% CI] | success rate [95% CI] | n |"
    lines = [head + "".join(f" {h} |" for h, _, _ in extra), "|---" * (5 + len(extra)) + "|"]
    for m, r in t["methods"].items():
        lines.append(f"| `{m}` | {r['collision_rate']:.3f} {_ci(r['collision_rate_ci'], '.3f')} "
                     f"| {r['path_length']:.2f} {_ci(r['path_length_ci'], '.2f')} "
                     f"| {r['success_rate']:.3f} {_ci(r['success_rate_ci'], '.3f')} | {r['n']} |"
                     + "".join(f" {r[k]:{spec}} |" for _, k, spec in extra))
    return lines


OPEN_EXTRA = [("candidate collision rate", "candidate_collision_rate", ".3f")]
CLOSED_EXTRA = [("collision steps / episode", "mean_collision_steps", ".1f")]


def maze2d_open(r: Results) -> list[Block]:
    t = r[MAZE][0]
    return [_maze2d_heading(t) + [""] + _maze2d(t, OPEN_EXTRA)]


def maze2d_closed_50(r: Results) -> list[Block]:
    t = r[MAZE][1]
    return [_maze2d_heading(t) + [""] + _maze2d(t, CLOSED_EXTRA)]


def maze2d_table(r: Results, name: str, extra: Sequence[tuple[str, str, str]] = OPEN_EXTRA) -> list[Block]:
    """docs/maze2d_results.md: one protocol's table from a JSON that holds one (``eval maze2d --protocol X``)."""
    t = r[name]
    return [_maze2d_heading(t) + [""] + _maze2d(t, extra)]


def maze2d_diagnosis(r: Results, before: str = DIAG_V4, now: str = DIAG_NOW,
                     labels: tuple[str, str] = ("v4 planner", "v5 planner (shipped)")) -> list[Block]:
    """docs/maze2d_results.md: tools/diagnose_maze2d_planner.py on the previous and the shipped planner."""
    a, b = r[before], r[now]
    lines = [f"| probe (64 validation maps unless said) | {labels[0]} | {labels[1]} |", "|---" * 3 + "|"]

    def cell(row: dict) -> str:
        return f"{row['collision_rate']:.3f} {_ci(row['collision_rate_ci'], '.2f')}"

    for name in a["probes"]:
        lines.append(f"| collision, {name} | {cell(a['probes'][name])} | {cell(b['probes'][name])} |")
    ta, tb = a["training_maps"], b["training_maps"]
    lines.append(f"| collision on training maps (seeds {ta['map_seeds'][0]}-{ta['map_seeds'][1]}) | {cell(ta)} | "
                 f"{cell(tb)} |")
    ca, cb = a["colliding_plans"], b["colliding_plans"]
    lines.append(f"| colliding plans less than half a cell deep | {ca['fraction_less_than_half_a_cell_deep']:.2f} "
                 f"of {ca['n']} | {cb['fraction_less_than_half_a_cell_deep']:.2f} of {cb['n']} |")
    lines.append(f"| colliding plans more than one cell deep | {ca['fraction_more_than_one_cell_deep']:.2f} | "
                 f"{cb['fraction_more_than_one_cell_deep']:.2f} |")
    ea, eb = a["expert"], b["expert"]
    lines.append(f"| expert plans: collision / least clearance (cells) | {ea['collision_rate']:.3f} / "
                 f"{ea['min_clearance_cells_min']:.2f} | {eb['collision_rate']:.3f} / "
                 f"{eb['min_clearance_cells_min']:.2f} |")
    return [lines]


def maze2d_closed_200_now(r: Results, name: str = CL200_NOW) -> list[Block]:
    t = r[name]
    return [_maze2d_heading(t, " (the full set)"),
            _maze2d(t, CLOSED_EXTRA + [("mean steps", "mean_episode_steps", ".0f")])]


def maze2d_against_the_paper(r: Results) -> list[Block]:
    """docs/maze2d_results.md: the paper's Table 1 figures beside the shipped planner's, and the issues' targets."""
    pub, st = r[MAZE_NOW]["methods"], r[MAZE_STABLE_NOW]["methods"]
    cl, ex = r[MAZE_CLUSTER_NOW]["methods"], r[MAZE_STABLE_EXACT_NOW]["methods"]
    none = pub["none"]

    def c(row: dict) -> str:
        return f"{row['collision_rate']:.3f}"

    def longer(rows: dict, method: str) -> str:
        return f"+{100 * (rows[method]['path_length'] / rows['none']['path_length'] - 1):.0f}%"

    met = none["collision_rate"] <= 0.25 and none["success_rate"] >= 0.75
    best = min(("tg", "fpg-ops+tg"), key=lambda m: cl[m]["collision_rate"])
    return [[
        "| | paper | here (open loop, 200 test maps) | target |", "|---|---|---|---|",
        f"| Baseline collision / success | 0.243 / — | {c(none)} / {none['success_rate']:.3f} | issue 14: <= 0.25 / "
        f">= 0.75: **{'met' if met else 'not met'}** (collision {_ci(none['collision_rate_ci'], '.3f')}) |",
        f"| FPG collision (no loss: noise projection) | 0.170 | fpg-paper {c(pub['fpg-paper'])}, fpg-ops "
        f"{c(pub['fpg-ops'])} | below Baseline: **not met** |",
        f"| Baseline + TG collision | 0.071 | paper step {c(pub['tg'])}, stable step {c(st['tg'])}, stable + cluster "
        f"blending {c(cl['tg'])} | — |",
        f"| FPG + TG collision | 0.016 | paper step {c(pub['fpg-ops+tg'])}, stable step {c(st['fpg-ops+tg'])}, stable "
        f"+ cluster blending {c(cl['fpg-ops+tg'])} | issue 15: best TG-family row <= 0.10 within +15% path: "
        f"**met with cluster blending** ({c(cl[best])} {_ci(cl[best]['collision_rate_ci'], '.3f')}, path "
        f"{longer(cl, best)}); not with the paper's blending ({c(st['fpg-ops+tg'])}) |",
        f"| FPG + TG vs Baseline + TG | 0.016 vs 0.071 | FPG-OPS {c(st['fpg-ops+tg'])} and exact normal "
        f"{c(ex['fpg+tg'])} vs {c(st['tg'])}; with cluster blending {c(cl['fpg-ops+tg'])} vs {c(cl['tg'])} | "
        "at most half: **not met** |",
    ]]

def maze2d_checkpoint_choice(r: Results, name: str = CHOICE, before: tuple[str, str] = ("v4", "18000 (v4)")) \
        -> list[Block]:
    """The candidates' validation table; ``before`` labels the planner shipped before (``builtin:maze2d`` then)."""
    t = r[name]
    lines = ["| candidate | training step | collision rate [95% CI] | path length | candidate collision rate |",
             "|---" * 5 + "|"]
    for row in t["rows"]:
        name = row["candidate"]
        label = f"{before[0]} (`builtin:maze2d` before)" if name == "builtin:maze2d" else f"`{Path(name).name}`"
        step = before[1] if row["train_step"] is None else str(row["train_step"])
        lines.append(f"| {label} | {step} | {row['collision_rate']:.3f} {_ci(row['collision_rate_ci'], '.3f')} "
                     f"| {row['path_length']:.2f} | {row['candidate_collision_rate']:.3f} |")
    return [lines]


def maze2d_closed_200(r: Results) -> list[Block]:
    t = r[CL200]
    return [_maze2d_heading(t, " (the full set)"),
            _maze2d(t, CLOSED_EXTRA + [("mean steps", "mean_episode_steps", ".0f")])]


def maze2d_algorithm1(r: Results) -> list[Block]:
    t = r[V3 + "maze2d_eval_algorithm1.json"]
    return [_maze2d_heading(t) + [""] + _maze2d(t, OPEN_EXTRA)]


def sb3_agents(r: Results, name: str = SB3) -> list[Block]:
    t = r[name]
    lines = ["| agent | success [95% CI] | collision [95% CI] | path | mean steps | wall |", "|---" * 6 + "|"]
    for name, a in t["agents"].items():
        lines.append(f"| `{name}` | {a['success_rate']:.3f} {_ci(a['success_rate_ci'], '.3f')} "
                     f"| {a['collision_rate']:.3f} {_ci(a['collision_rate_ci'], '.3f')} | {a['path_length']:.2f} "
                     f"| {a['mean_episode_steps']:.0f} | {a['wall_time_s']:.0f} s |")
    return [lines]


def pusht(r: Results, name: str = PUSHT) -> list[Block]:
    t = r[name]
    lines = ["| method | mean score [95% CI] | success rate [95% CI] | n | mean steps | wall time |", "|---" * 6 + "|"]
    for m, row in t["methods"].items():
        lines.append(f"| `{m}` | {row['mean_score']:.3f} {_ci(row['mean_score_ci'], '.3f')} "
                     f"| {row['success_rate']:.3f} {_ci(row['success_rate_ci'], '.3f')} | {row['n']} "
                     f"| {row['mean_episode_steps']:.0f} | {row['wall_time_s']:.0f} s |")
    paired = ["| | score difference |", "|---|---|"]
    sign = minus("+.3f")
    for m, diff in t["paired_difference_vs_none"].items():
        paired.append(f"| `{m}` − `none` | {sign(diff['mean'])} [{sign(diff['ci'][0])}, {sign(diff['ci'][1])}] |")
    return [lines, paired]


def pusht_condition_choice(r: Results) -> list[Block]:
    """docs/pusht_results.md: builtin:pusht unguided on validation seeds, by the number of DDPM steps."""
    lines = ["| DDPM steps | mean score [95% CI] | success rate [95% CI] | n |", "|---" * 4 + "|"]
    for steps, name in PUSHT_VAL.items():
        row = r[name]["methods"]["none"]
        assert r[name]["protocol"]["num_inference_steps"] == steps
        lines.append(f"| {steps} | {row['mean_score']:.3f} {_ci(row['mean_score_ci'], '.3f')} "
                     f"| {row['success_rate']:.3f} {_ci(row['success_rate_ci'], '.3f')} | {row['n']} |")
    return [lines]


def imagenav_overall(r: Results, name: str = NAV) -> list[Block]:
    t = r[name]
    lines = ["| row | SR [95% CI] | collisions / episode [95% CI] | SPL [95% CI] | path length on successes (m) "
             "| wall s |", "|---" * 6 + "|"]
    for m, row in t["methods"].items():
        o = row["overall"]
        pl = o["path_length_successful"]
        lines.append(f"| {m} | {o['success']['mean']:.2f} {_ci(o['success']['ci'], '.2f')} "
                     f"| {o['collisions']['mean']:.2f} {_ci(o['collisions']['ci'], '.2f')} "
                     f"| {o['spl']['mean']:.3f} {_ci(o['spl']['ci'], '.3f')} "
                     f"| {pl['mean']:.2f} ± {pl['std']:.2f} (n={pl['n']}) | {row['wall_time_s']:.0f} |")
    return [lines]


def _joined_rows(r: Results, names: Sequence[str], order: Sequence[str]) -> Results:
    """The rows of several ``eval imagenav`` JSONs run on the same episodes, as one table's, in ``order``."""
    assert len({json.dumps(r[name]["seeds"]) for name in names}) == 1, "the runs must share their episodes"
    rows = {m: row for name in names for m, row in r[name]["methods"].items()}
    return {"joined": {"methods": {m: rows[m] for m in order}}}


def imagenav_overall_joined(r: Results, names: Sequence[str], order: Sequence[str]) -> list[Block]:
    return imagenav_overall(_joined_rows(r, names, order), "joined")


def imagenav_groups_joined(r: Results, names: Sequence[str], order: Sequence[str]) -> list[Block]:
    return imagenav_groups(_joined_rows(r, names, order), "joined")


def imagenav_groups(r: Results, name: str = NAV) -> list[Block]:
    t = r[name]
    groups = ["open", "indoor"]
    lines = ["| row |" + "".join(f" SR {g} | coll. {g} | SPL {g} |" for g in groups), "|---" * 7 + "|"]
    for m, row in t["methods"].items():
        cells = "".join(f" {row['by_group'][g]['success']['mean']:.3f} | {row['by_group'][g]['collisions']['mean']:.2f}"
                        f" | {row['by_group'][g]['spl']['mean']:.3f} |" for g in groups)
        lines.append(f"| {m} |" + cells)
    return [lines]


def imagenav_scenes(r: Results, name: str = NAV) -> list[Block]:
    t = r[name]
    scenes = sorted({s for row in t["methods"].values() for s in row["by_scene"]})
    lines = ["| row |" + "".join(f" {s} |" for s in scenes), "|---" * (1 + len(scenes)) + "|"]
    for m, row in t["methods"].items():
        lines.append(f"| {m} |" + "".join(f" {row['by_scene'][s]['success']['mean']:.2f} / "
                                          f"{row['by_scene'][s]['collisions']['mean']:.1f} |" for s in scenes))
    return [lines]


def imagenav_checkpoint_choice(r: Results) -> list[Block]:
    """docs/policies_imagenav.md: the NoMaD-style run's checkpoints on the validation routes."""
    t = r[NAV_CHOICE]
    lines = ["| checkpoint | training step | success rate [95% CI] | collisions / episode [95% CI] | episodes "
             "| sha256 | chosen |", "|---" * 7 + "|"]
    for row in t["rows"]:
        chosen = "yes" if row["candidate_sha256"] == t["chosen_sha256"] else "no"
        lines.append(f"| `{Path(row['candidate']).name}` | {row['train_step']:,} "
                     f"| {row['success_rate']:.3f} {_ci(row['success_rate_ci'], '.3f')} "
                     f"| {row['collisions']:.2f} {_ci(row['collisions_ci'], '.2f')} | {row['episodes']} "
                     f"| `{row['candidate_sha256'][:12]}` | {chosen} |")
    return [lines]


def imagenav_choice_v3(r: Results, name: str) -> list[Block]:
    """docs/policies_imagenav.md, the v3 data probe: the shipped checkpoint against the v3 run's, on the
    validation routes (one table per policy kind)."""
    t = r[name]
    lines = ["| checkpoint | data (episodes) | training step | success rate [95% CI] | collisions / episode [95% CI] "
             "| episodes | sha256 | chosen |", "|---" * 8 + "|"]
    for row in t["rows"]:
        path = Path(row["candidate"])
        label = (row["candidate"] if row["candidate"].startswith("builtin:")
                 else f"{path.parent.parent.name}/{path.name}")
        data = "2,400" if label.startswith(("nomad_v3/", "vint_v3/")) else "600"  # the v3 runs' store, or v2's
        step = "—" if row["train_step"] is None else f"{row['train_step']:,}"
        chosen = "yes" if row["candidate_sha256"] == t["chosen_sha256"] else "no"
        lines.append(f"| `{label}` | {data} | {step} | {_choice_cells(row, chosen)} |")
    return [lines]


def _choice_cells(row: dict, chosen: str, after_collisions: str | None = None) -> str:
    """A choice row's success, collisions, (``after_collisions``,) episodes, sha256 and chosen cells."""
    extra = "" if after_collisions is None else f" | {after_collisions}"
    return (f"{row['success_rate']:.3f} {_ci(row['success_rate_ci'], '.3f')} "
            f"| {row['collisions']:.2f} {_ci(row['collisions_ci'], '.2f')}{extra} | {row['episodes']} "
            f"| `{row['candidate_sha256'][:12]}` | {chosen}")


def imagenav_choice_v4(r: Results) -> list[Block]:
    """docs/policies_imagenav.md, the v4 probe: the shipped checkpoint (the incumbent), v3's step 24,000 for
    comparison (from the v3 choice) and the v4 run's candidate, on the validation routes."""
    v3, v4 = r[NAV_CHOICE_V3], r[NAV_CHOICE_V4]
    lines = ["| checkpoint | data (episodes) | goal hidden in training | training step | success rate [95% CI] "
             "| collisions / episode [95% CI] | episodes | sha256 | chosen |", "|---" * 9 + "|"]
    def chosen(row: dict) -> str:
        return "yes" if row["candidate_sha256"] == v4["chosen_sha256"] else "no"

    rows = [(v4["rows"][0], "600", "0.5", chosen(v4["rows"][0])),
            (v3["rows"][2], "2,400", "0.5", "not a candidate (v3 probe)"),
            (v4["rows"][1], "2,400", "0", chosen(v4["rows"][1]))]
    for row, data, hidden, mark in rows:
        path = Path(row["candidate"])
        lines.append(f"| `{path.parent.parent.name}/{path.name}` | {data} | {hidden} | {row['train_step']:,} "
                     f"| {_choice_cells(row, mark)} |")
    return [lines]


def _collision_cells(row: dict) -> str:
    """A choice row's 'episodes with a collision' and 'ended at the cap' cells (not recorded for old evals)."""
    if "capped_episodes" not in row:
        return "not recorded | not recorded"
    return f"{row['collision_episodes']:.3f} | {row['capped_episodes']:.3f} ({row['collisions_in_capped']:.0%})"


def imagenav_choice_v5(r: Results) -> list[Block]:
    """docs/policies_imagenav.md, the v5 probe: the shipped checkpoint (the incumbent), v4's candidate for
    comparison (from the v4 choice) and the v5 run's candidate, on the validation routes."""
    v4, v5 = r[NAV_CHOICE_V4], r[NAV_CHOICE_V5]
    lines = ["| checkpoint | data (episodes) | goal hidden in training | U-Net predicts | training step "
             "| success rate [95% CI] | collisions / episode [95% CI] | episodes with a collision "
             "| episodes ended at the collision cap (their share of the collisions) | episodes | sha256 | chosen |",
             "|---" * 12 + "|"]

    def chosen(row: dict) -> str:
        return "yes" if row["candidate_sha256"] == v5["chosen_sha256"] else "no"

    rows = [(v5["rows"][0], "600", "0.5", "noise", chosen(v5["rows"][0])),
            (v4["rows"][1], "2,400", "0", "noise", "not a candidate (v4 probe)"),
            (v5["rows"][1], "2,400", "0", "clean chunk", chosen(v5["rows"][1]))]
    for row, data, hidden, predicts, mark in rows:
        path = Path(row["candidate"])
        lines.append(f"| `{path.parent.parent.name}/{path.name}` | {data} | {hidden} | {predicts} "
                     f"| {row['train_step']:,} | {_choice_cells(row, mark, _collision_cells(row))} |")
    return [lines]


def imagenav_diagnosis_v5(r: Results) -> list[Block]:
    """docs/policies_imagenav.md, the v5 probe: offline errors on the held-out frames, shipped / v4 / v5."""
    columns = [r[NAV2_DIAG]["offline"]["held_out"], r[NAV_DIAG_V4]["offline"]["held_out"],
               r[NAV_DIAG_V5]["offline"]["held_out"]]
    lines = ["| held-out frames, metres | v2, step 24,000 (shipped before v5) | v4, step 12,000 | v5, step 12,000 |",
             "|---" * 4 + "|"]
    for sampler in ("DDIM-4", "DDPM-10"):
        for key, label in (("ade", "waypoint error of a sample (mean over the 8 waypoints)"),
                           ("exec_err", "executed-waypoint error of a sample"),
                           ("mean_exec_err", "executed-waypoint error of the mean of the 8 samples"),
                           ("exec_spread", "spread of the executed waypoint across the samples")):
            cells = " | ".join(f"{c[f'diffusion {sampler}'][key]['mean']:.3f}" for c in columns)
            lines.append(f"| NoMaD-style {sampler}: {label} | {cells} |")
    cells = " | ".join(f"{c['regression']['exec_err']['mean']:.3f}" for c in columns)
    lines.append(f"| ViNT-style regression (shipped, v3): executed-waypoint error | {cells} |")
    return [lines]


SPACING_VISITS = {"leading": "6, 4, 2, 0", "trailing": "9, 7, 4, 1"}  # DDIM-4 of NoMaD's 10 training timesteps


def imagenav_spacing_choice(r: Results) -> list[Block]:
    """docs/policies_imagenav.md, the spacing probe: leading (the v5 choice's row) against trailing, validation."""
    choice = r[NAV_SPACING_CHOICE]
    lines = ["| DDIM-4 timestep spacing | visits | success rate [95% CI] | collisions / episode [95% CI] "
             "| episodes with a collision | episodes ended at the collision cap (their share of the collisions) "
             "| episodes | sha256 | chosen |", "|---" * 9 + "|"]
    for row in choice["rows"]:
        spacing = row["sampler"]["timestep_spacing"]
        mark = "yes" if row["sampler"] == choice["chosen_sampler"] else "no"
        lines.append(f"| {spacing} | {SPACING_VISITS[spacing]} | {_choice_cells(row, mark, _collision_cells(row))} |")
    return [lines]


def imagenav_spacing_offline(r: Results) -> list[Block]:
    """docs/policies_imagenav.md, the spacing probe: offline errors of the three samplers on the held-out frames."""
    held = r[NAV_DIAG_SPACING]["offline"]["held_out"]
    samplers = ("DDIM-4", "DDIM-4 trailing", "DDPM-10")
    lines = ["| held-out frames, metres | DDIM-4, leading (6, 4, 2, 0) | DDIM-4, trailing (9, 7, 4, 1) | DDPM-10 |",
             "|---" * 4 + "|"]
    for key, label in (("ade", "waypoint error of a sample (mean over the 8 waypoints)"),
                       ("min_ade", "the best of the 8 samples"),
                       ("exec_err", "executed-waypoint error of a sample"),
                       ("mean_exec_err", "executed-waypoint error of the mean of the 8 samples"),
                       ("exec_spread", "spread of the executed waypoint across the samples")):
        cells = " | ".join(f"{held[f'diffusion {name}'][key]['mean']:.3f}" for name in samplers)
        lines.append(f"| {label} | {cells} |")
    lines.append(f"| ViNT-style regression (shipped, v3): executed-waypoint error "
                 f"| {held['regression']['exec_err']['mean']:.3f} | | |")
    return [lines]


def imagenav_schedule_offline(r: Results) -> list[Block]:
    """docs/policies_imagenav.md, the v6 probe: the checkpoints along v5's schedule and v6's, trailing DDIM-4, on
    held-out and training frames."""
    columns = [(f"v5, step {step:,}", r[name]["offline"]) for step, name in NAV_DIAG_V5_STEPS.items()]
    columns += [(f"v6, step {step:,}", r[name]["offline"]) for step, name in NAV_DIAG_V6_STEPS.items()]
    lines = ["| trailing DDIM-4, metres | " + " | ".join(label for label, _ in columns) + " |",
             "|---" * (1 + len(columns)) + "|"]
    for part, frames in (("held_out", "held-out frames"), ("training", "training frames")):
        for key, label in (("ade", "waypoint error of a sample (mean over the 8 waypoints)"),
                           ("exec_err", "executed-waypoint error of a sample"),
                           ("mean_exec_err", "executed-waypoint error of the mean of the 8 samples")):
            cells = " | ".join(f"{offline[part]['diffusion DDIM-4 trailing'][key]['mean']:.3f}"
                               for _, offline in columns)
            lines.append(f"| {frames}: {label} | {cells} |")
        regression = columns[0][1][part]["regression"]
        assert all(offline[part]["regression"] == regression for _, offline in columns)
        lines.append(f"| {frames}: ViNT-style regression (shipped, v3), waypoint error / executed-waypoint error "
                     f"| {regression['ade']['mean']:.3f} / {regression['exec_err']['mean']:.3f} |"
                     + " |" * (len(columns) - 1))
    return [lines]


def imagenav_choice_v6(r: Results) -> list[Block]:
    """docs/policies_imagenav.md, the v6 probe: the shipped checkpoint (the incumbent, its row from the spacing
    choice) against the v6 run's candidate, on the validation routes."""
    t = r[NAV_CHOICE_V6]
    lines = ["| checkpoint | schedule (steps) | training step | success rate [95% CI] | collisions / episode [95% CI] "
             "| episodes with a collision | episodes ended at the collision cap (their share of the collisions) "
             "| episodes | sha256 | chosen |", "|---" * 10 + "|"]
    for row, schedule in zip(t["rows"], ("12,000", "24,000 (resumed at 12,000)"), strict=True):
        path = Path(row["candidate"])
        chosen = "yes" if row["candidate_sha256"] == t["chosen_sha256"] else "no"
        lines.append(f"| `{path.parent.parent.name}/{path.name}` | {schedule} | {row['train_step']:,} "
                     f"| {_choice_cells(row, chosen, _collision_cells(row))} |")
    return [lines]


def imagenav_spacing_paired(r: Results) -> list[Block]:
    """docs/imagenav_results.md: each diffusion row with trailing spacing against the same row with leading spacing,
    paired over the suite's episodes (the same seeds)."""
    now = {**r[NAV_NOW]["methods"], **r[NAV_ABL_NOW]["methods"]}
    before = {**r[NAV5L_EVAL]["methods"], **r[NAV5L_ABL]["methods"]}
    assert r[NAV_NOW]["seeds"] == r[NAV5L_EVAL]["seeds"] == r[NAV_ABL_NOW]["seeds"] == r[NAV5L_ABL]["seeds"]
    lines = ["| row | leading: SR / collisions | trailing: SR / collisions | success difference [95% CI] "
             "| collisions / episode difference [95% CI] |", "|---" * 5 + "|"]
    for method in (m for m in now if m not in ("expert", "vint")):
        cells = []
        for key in ("success", "collisions"):
            cells.append(_paired_text(_paired(now[method], before[method], key)))
        old, new = before[method]["overall"], now[method]["overall"]
        lines.append(f"| {method} | {old['success']['mean']:.2f} / {old['collisions']['mean']:.2f} "
                     f"| {new['success']['mean']:.2f} / {new['collisions']['mean']:.2f} | " + " | ".join(cells) + " |")
    return [lines]


def _nav_episodes(row: dict, key: str) -> list[float]:
    """One row's per-episode values, routes in name order, repeats in order."""
    return [float(v) for route in sorted(row["by_route"]) for v in row["by_route"][route][key]]


def imagenav_paired(r: Results, table: str | tuple[str, ...], ablation: str, pairs: Sequence[tuple[str, str]],
                    by_route: bool = False, first: int | None = None) -> list[Block]:
    """Paired differences over the episodes an ImageNav table's rows and its ablation's rows share (same seeds);
    ``ablation`` may be the table itself, ``table`` several runs of the same episodes. ``by_route``: the table
    with both intervals, per episode and per route (the route as the cluster,
    :func:`fpg_gym.evaluation.paired.paired_difference`). ``first``: only the first that many repeats of every
    route, in every run (runs with the same seed start, as ``fpg-gym compare --first-repeats``)."""
    from fpg_gym.evaluation.paired import first_repeats, paired_difference

    names = (table,) if isinstance(table, str) else table
    rows = {k: v for name in (*names, ablation) for k, v in r[name]["methods"].items()}
    if first is None:
        assert all(r[name]["seeds"] == r[ablation]["seeds"] for name in names)
    else:
        assert all(r[name]["seeds"][0] == r[ablation]["seeds"][0] for name in names)
        rows = {k: {**v, "by_route": first_repeats(v["by_route"], first)} for k, v in rows.items()}
    sign = minus("+.2f")
    if by_route:
        lines = ["| rows | success difference | 95% CI, per episode | 95% CI, per route | collisions / episode "
                 "difference | 95% CI, per episode | 95% CI, per route |", "|---" * 7 + "|"]
    else:
        lines = ["| rows | success difference [95% CI] | collisions / episode difference [95% CI] |",
                 "|---" * 3 + "|"]
    for first, second in pairs:
        cells = []
        for key in ("success", "collisions"):
            episode = _paired(rows[first], rows[second], key)
            if by_route:
                rlo, rhi = paired_difference(rows[first]["by_route"], rows[second]["by_route"], key).ci
                cells += [sign(episode[0]), f"[{sign(episode[1])}, {sign(episode[2])}]", f"[{sign(rlo)}, {sign(rhi)}]"]
            else:
                cells.append(_paired_text(episode))
        lines.append(f"| `{first}` − `{second}` | " + " | ".join(cells) + " |")
    return [lines]


def imagenav_first_repeats(r: Results, rows: Sequence[tuple[str, str]], repeats: int) -> list[Block]:
    """Rows of several ImageNav runs (``(json, row)``, the same seed start) on the first ``repeats`` episodes of
    every route: the episodes a shorter run shares with them."""
    lines = ["| row | run | success rate | collisions / episode | SPL | episodes |", "|---" * 6 + "|"]
    for name, method in rows:
        mean = {k: _first_n(r[name]["methods"], method, k, repeats) for k in ("success", "collisions", "spl")}
        n = repeats * len(r[name]["methods"][method]["by_route"])  # _first_n refuses a route with fewer
        run = f"{r[name]['repeats']} repeats" + (f", first {repeats}" if r[name]["repeats"] != repeats else "")
        cells = f"{mean['success']:.3f} | {mean['collisions']:.2f} | {mean['spl']:.3f}"
        lines.append(f"| {method} | {run} | {cells} | {n} |")
    return [lines]


def imagenav_localisation(r: Results) -> list[Block]:
    """The localisation probe on the validation routes: each row with learned and with oracle localisation, and
    oracle - learned paired by episode (per-episode and per-route intervals)."""
    from fpg_gym.evaluation.paired import paired_difference

    sign = minus("+.2f")
    rows = ["| row | localisation | success rate [95% CI] | collisions / episode [95% CI] | episodes |",
            "|---" * 5 + "|"]
    paired = ["| row | oracle − learned, success | 95% CI, per episode | 95% CI, per route | collisions / episode "
              "| 95% CI, per episode | 95% CI, per route |", "|---" * 7 + "|"]
    for method in ("vint", "nomad"):
        for where, name in NAV_LOC.items():
            o = r[name]["methods"][method]["overall"]
            sr, coll = o["success"], o["collisions"]
            rows.append(f"| {method} | {where} | {sr['mean']:.3f} [{sr['ci'][0]:.3f}, {sr['ci'][1]:.3f}] | "
                        f"{coll['mean']:.2f} [{coll['ci'][0]:.2f}, {coll['ci'][1]:.2f}] | {o['n']} |")
        cells = []
        for key in ("success", "collisions"):
            ep, rt = (paired_difference(r[NAV_LOC["oracle"]]["methods"][method]["by_route"],
                                        r[NAV_LOC["learned"]]["methods"][method]["by_route"], key, by=by)
                      for by in ("episode", "route"))
            cells += [sign(ep.mean), f"[{sign(ep.ci[0])}, {sign(ep.ci[1])}]", f"[{sign(rt.ci[0])}, {sign(rt.ci[1])}]"]
        paired.append(f"| {method} | " + " | ".join(cells) + " |")
    return [rows, paired]


def imagenav_uncertainty(r: Results, name: str = UNC) -> list[Block]:
    """The TFDS study's table; with the route-bootstrap interval where the JSON has one (``auroc_ci``), and the
    candidate-spread baseline's columns where it has them (``baseline_scores``)."""
    t = r[name]
    ci = t.get("auroc_ci")
    spread = t.get("baseline_scores", {}).get("candidate_spread")

    def auroc(p: str, scores: dict = t) -> str:
        c = scores.get("auroc_ci")
        return f"{scores['auroc'][p]:.3f}" + (f" [{c[p][0]:.2f}, {c[p][1]:.2f}]" if c else "")

    head = "| perturbation | mean log TFDS in the window | AUROC" + (" [95% CI] |" if ci else " |")
    if spread:
        head += " mean candidate spread in the window (m) | AUROC of the spread [95% CI] |"
    lines = [head, "|---" * (5 if spread else 3) + "|"]
    rows = [("none (all nominal decisions)", "none"), *((p, p) for p in t["settings"]["perturbations"])]
    for label, p in rows:
        line = f"| {label} | {t['mean_log_tfds'][p]:.2f} | {'–' if p == 'none' else auroc(p)} |"
        if spread:
            line += f" {spread['mean'][p]:.3f} | {'–' if p == 'none' else auroc(p, spread)} |"
        lines.append(line)
    lines.append(f"| pooled | | {auroc('pooled')} |" + (f" | {auroc('pooled', spread)} |" if spread else ""))
    return [lines]


_OFFLINE = [("waypoint error of a sample (m, mean over the 8 waypoints)", "ade"),
            ("best of the 8 samples (m)", "min_ade"),
            ("executed-waypoint error (m)", "exec_err"),
            ("spread of the executed waypoint across the samples (m)", "exec_spread"),
            ("the mean of the 8 samples: waypoint error (m, mean over the 8 waypoints)", "mean_ade"),
            ("the mean of the 8 samples: executed-waypoint error (m)", "mean_exec_err")]


def imagenav_diagnosis(r: Results) -> list[Block]:
    """docs/policies_imagenav.md: the offline and closed-loop probes of v1, v2 at step 18,000, v2 at step 24,000
    with the v2 ViNT-style baseline, and v2 at step 24,000 with the v3 one."""
    cols = [r[NAV_DIAG_V1], r[NAV18_DIAG], r[NAV_VINT2_DIAG], r[NAV2_DIAG]]
    lines = ["| probe | v1 | v2, step 18,000 | v2, step 24,000 (ViNT-style v2) "
             "| v2, step 24,000 (ViNT-style v3) |", "|---|---|---|---|---|"]

    def row(text: str, cells: list[str]) -> None:
        lines.append(f"| {text} | " + " | ".join(cells) + " |")

    for frames, label in (("held_out", "held-out"), ("training", "training")):
        for sampler in ("DDIM-4", "DDPM-10"):
            for text, key in _OFFLINE:
                if frames == "training" and key != "ade":
                    continue
                found = [x["offline"][frames][f"diffusion {sampler}"].get(key) for x in cols]
                row(f"{label} frames, NoMaD-style {sampler}: {text}",
                    ["not measured" if f is None else f"{f['mean']:.3f}" for f in found])
        for text, key in (("waypoint error of the prediction (m, mean over the 8 waypoints)", "ade"),
                          ("executed-waypoint error (m)", "exec_err")):
            row(f"{label} frames, ViNT-style regression: {text}",
                [f"{x['offline'][frames]['regression'][key]['mean']:.3f}" for x in cols])
        row(f"{label} frames, standing still: waypoint error (m)",
            [f"{x['offline'][frames]['stationary']['ade']['mean']:.3f}" for x in cols])

    def closed(x: dict, probe: str) -> str:
        found = x["closed_loop"].get(probe)
        if found is None:
            return "not run"
        return (f"{found['success']['mean']:.3f} {_ci(found['success']['ci'], '.2f')} / "
                f"{found['collisions']['mean']:.2f}")

    probes = list(dict.fromkeys(probe for x in cols for probe in x["closed_loop"]))  # first seen, in order
    for probe in probes:
        row(f"validation routes, {probe}: success [95% CI] / collisions per episode", [closed(x, probe) for x in cols])
    return [lines]


def imagenav_latency(r: Results, name: str = NAVLAT) -> list[Block]:
    t = r[name]
    lines = ["| row | method | K | steps | TFDS | denoise ms | total ms |", "|---" * 7 + "|"]
    for row in t["rows"]:
        lines.append(f"| {row['row']} | {row['method']} | {row['candidates']} | {row['steps']} "
                     f"| {'yes' if row['tfds'] else 'no'} | {row['denoise_ms']:.1f} | {row['total_ms']:.1f} |")
    return [lines]


def pointmaze(r: Results, name: str = PM) -> list[Block]:
    t = r[name]
    lines = ["| replan every | row | success (95 % CI) | mean length (steps) | plans through walls | wall time |",
             "|---" * 6 + "|"]
    for cond in t["conditions"].values():
        every = cond["settings"]["replan_every"]
        for name, row in cond["rows"].items():
            s, length = row["metrics"]["success"], row["metrics"]["length"]
            walls = (f"{row['plans_through_walls']}/{row['plans']} ({100 * row['plans_through_walls_rate']:.1f} %)"
                     if "plans" in row else "—")
            lines.append(f"| {every} | {name} | {count(s)}/{s['n']} = {s['mean']:.2f} {_ci(s['ci'], '.2f')} "
                         f"| {length['mean']:.1f} | {walls} | {row['wall_s']:.0f} s |")
    return [lines]


def latency(r: Results) -> list[Block]:
    t = r[LAT]
    lines = ["| model | method | steps | K | denoise ms | total ms | x none | OPS cos |", "|---" * 8 + "|"]
    for row in t["rows"]:
        cos = "" if row["ops_cosine_to_exact"] is None else f"{row['ops_cosine_to_exact']:.3f}"
        lines.append(f"| {row['model']} | {row['method']} | {row['steps']} | {row['candidates']} "
                     f"| {row['denoise_ms']:.1f} | {row['total_ms']:.1f} | {row['ratio_vs_none']:.2f} | {cos} |")
    return [lines]


def latency_targets(r: Results) -> list[Block]:
    rows = r[LAT]["rows"]
    lines = ["| model | steps | fpg-ops / none (target <= 1.3) | fpg / fpg-ops (target >= 2) | fpg-fd / fpg-ops "
             "| OPS cosine to exact normal |", "|---" * 6 + "|"]
    for model in dict.fromkeys(row["model"] for row in rows):
        for steps in dict.fromkeys(row["steps"] for row in rows if row["model"] == model):
            ops = bench(rows, model, "fpg-ops", steps)
            lines.append(f"| {model} | {steps} | {bench(rows, model, 'fpg-ops', steps, 'ratio_vs_none'):.2f} "
                         f"| {bench(rows, model, 'fpg', steps) / ops:.2f} "
                         f"| {bench(rows, model, 'fpg-fd', steps) / ops:.2f} "
                         f"| {bench(rows, model, 'fpg-ops', steps, 'ops_cosine_to_exact'):.3f} |")
    return [lines]


def eval_throughput(r: Results) -> list[Block]:
    t = r[EVAL]
    lines = [f"| setting | steps/s per round | ratio to `1` (target ≥ {t['target']['min_ratio']:g} for two envs) |",
             "|---|---|---|"]
    for setting, ratio in t["ratio_to_num_envs_1"].items():
        per_round = ", ".join(f"{rnd[setting]:.1f}" for rnd in t["steps_per_second"])
        cell = f"**{ratio:.2f}**" if setting == t["target"]["setting"] else f"{ratio:.2f}"
        lines.append(f"| `{setting}` | {per_round} | {cell} |")
    return [lines]


def loaders(r: Results) -> list[Block]:
    """docs/benchmarks.md's table of ``fpg-gym bench loaders``: ours vs the source library, per checkpoint."""
    lines = ["| checkpoint | source library | scheduler, steps | load ms ours / theirs | chunk ms B=1 ours / theirs "
             "| chunk ms K=4 ours / theirs | ours / theirs: load, B=1, K=4 | target |", "|---" * 8 + "|"]
    for row in r[LOADERS]["rows"]:
        o, t, q = row["ours"], row["theirs"], row["ratio_ours_over_theirs"]
        lines.append(f"| `{row['checkpoint']}` | {row['theirs_library']} | {row['scheduler']}, "
                     f"{row['num_inference_steps']} | {o['load_ms']:.1f} / {t['load_ms']:.1f} "
                     f"| {o['chunk_ms_b1']:.1f} / {t['chunk_ms_b1']:.1f} | {o['chunk_ms_b4']:.1f} / "
                     f"{t['chunk_ms_b4']:.1f} | {q['load']:.2f}, {q['chunk_b1']:.2f}, {q['chunk_b4']:.2f} "
                     f"| {'met' if row['target_met'] else '**not met**'} |")
    return [lines]


STUDY = V3 + "maze2d_guidance_study_validation.json"
GS = "docs/history/guidance_study_v3.md"
def maze2d_guidance_residuals(r: Results, name: str = RESID_NOW) -> list[Block]:
    """docs/guidance_study.md: tools/diagnose_maze2d_guidance.py, where the guided plans' collisions come from."""
    t = r[name]
    rows, cc, pr = t["rows"], t["colliding_candidates"], t["probes"]

    def rate(row: dict) -> str:
        return f"{row['collision_rate']:.3f} {_ci(row['collision_rate_ci'], '.2f')}"

    gamma = f"{t['gamma']:g}"
    return [[
        "| probe | value |", "|---|---|",
        f"| plan collision rate, unguided / `tg` at gamma = {gamma} | {rate(rows['none'])} / {rate(rows['tg'])} |",
        f"| candidates that collide, `tg` | {cc['n']} of {cc['of']} ({cc['n'] / cc['of']:.3f}) |",
        f"| of those: the deepest point lies on a segment longer than 4 cells | "
        f"{cc['fraction_segment_longer_than_4_cells']:.2f} (median segment {cc['segment_cells_median']:.1f} cells) |",
        f"| of those: both ends of that segment are clear of the walls | "
        f"{cc['fraction_both_segment_ends_clear']:.2f} |",
        f"| of those: at most half a cell deep (a one-cell wall, crossed) | "
        f"{cc['fraction_at_most_half_a_cell_deep']:.2f} |",
        f"| of those: the unguided candidate from the same noise collides too | "
        f"{cc['fraction_unguided_same_noise_collides']:.2f} |",
        f"| all segments of the `tg` candidates longer than 4 cells | "
        f"{t['segments']['tg_candidates_fraction_longer_than_4_cells']:.3f} (the expert's longest: "
        f"{t['segments']['expert_max_cells']:.1f} cells) |",
        f"| candidate collision rate, gamma 1 / gamma 3 | {pr['gamma 1']['candidate_collision_rate']:.3f} / "
        f"{pr['gamma 3']['candidate_collision_rate']:.3f} |",
        f"| candidate collision rate, margin 0.1 / 16 loss points per segment | "
        f"{pr['margin 0.1']['candidate_collision_rate']:.3f} / "
        f"{pr['16 loss points per segment']['candidate_collision_rate']:.3f} |",
        f"| maps where the blended plan collides while some candidate is clear | "
        f"{t['maps']['plan_collides_with_a_clear_candidate']:.3f} |",
        "| plan collision rate, blended inside the heaviest DBSCAN cluster (`cluster`) / heaviest candidate "
        "(`best`) | "
        f"{rate(pr['blending cluster'])} / {rate(pr['blending best'])} |",
    ]]


def guidance_study(r: Results, name: str = STUDY) -> list[Block]:
    """The two gamma x method tables of docs/guidance_study.md (stable step, paper step)."""
    t = r[name]
    rows = [row for row in t["open_loop"] if row["method"] != "none"]
    methods = list(dict.fromkeys(row["method"] for row in rows))
    blocks = []
    for step in ("stable", "paper"):
        lines = ["| gamma | " + " | ".join(methods) + " |", "|---" * (len(methods) + 1) + "|"]
        gammas = list(dict.fromkeys(row["gamma"] for row in rows if row["step"] == step))
        for gamma in gammas:
            cells = []
            for method in methods:
                (row,) = [x for x in rows if x["step"] == step and x["method"] == method and x["gamma"] == gamma]
                lo, hi = row["collision_rate_ci"]
                cells.append(f"{row['collision_rate']:.3f} [{lo:.2f}, {hi:.2f}] / {row['candidate_collision_rate']:.3f}"
                             f" / {row['path_length']:.2f}")
            lines.append(f"| {gamma:g} | " + " | ".join(cells) + " |")
        blocks.append(lines)
    return blocks


def pusht_speed(r: Results) -> list[Block]:
    """docs/envs/pusht.md: ours beside gym-pusht, interleaved in one run (ratios: medians of per-round ratios)."""
    t = r[PVS]
    g = t["gym_pusht"]
    lines = ["| obs type | gym-pusht steps/s | ours steps/s | ours / gym-pusht, per round | ours / gym-pusht, median |",
             "|---" * 5 + "|"]
    for obs, ours in t["steps_per_second"].items():
        if obs in g["obs_types"]:
            per_round = ", ".join(f"{rnd[obs]:.2f}" for rnd in g["ratio_per_round"])
            lines.append(f"| `{obs}` | {g['steps_per_second'][obs]:.0f} | {ours:.0f} | {per_round} "
                         f"| **{g['ratio_ours_to_gym_pusht'][obs]:.1f}x** |")
        else:
            lines.append(f"| `{obs}` | — (no such obs type) | {ours:.0f} | — | — |")
    return [lines]


def imagenav_policy_speed(r: Results, name: str = NAVLAT) -> list[Block]:
    """docs/policies_imagenav.md: total ms per decision, one column per number of DDIM steps."""
    rows = r[name]["rows"]
    steps = sorted({row["steps"] for row in rows}, reverse=True)
    lines = ["| row | method | K | blending | TFDS tail |" + "".join(f" total ms, DDIM {s} steps |" for s in steps),
             "|---" * (5 + len(steps)) + "|"]
    for name in dict.fromkeys(row["row"] for row in rows):
        first = next(row for row in rows if row["row"] == name)
        lines.append(f"| {name} | `{first['method']}` | {first['candidates']} | {first['blending']} "
                     f"| {'yes' if first['tfds'] else 'no'} |" + "".join(f" {lat(rows, name, s):.1f} |" for s in steps))
    return [lines]


def fisher_cosines(r: Results) -> list[Block]:
    """docs/fisher_normal.md: median |cos(estimate, exact normal)| (10th percentile), per estimator and model."""
    models = [r[FN]["models"][m] for m in FN_MODELS]
    labels = {"exact-fd": "exact-fd (`fpg-fd`)", "hutchinson-1 (fpg-paper)": "hutchinson-1 (`fpg-paper`)",
              "hutchinson-4": "hutchinson-4", "hutchinson-8": "hutchinson-8", "hutchinson-16": "hutchinson-16",
              "fd-1 (former fpg-fd)": "fd-1 (former `fpg-fd`)", "subspace-8": "subspace-8",
              "ops (fpg-ops)": "ops (`fpg-ops`)", "random direction": "a random direction"}
    lines = ["| estimator " + FN_HEAD, "|---" * 5 + "|", "| **exact (`fpg`)** | 1 (reference) | 1 | 1 | 1 |"]
    for key, label in labels.items():
        lines.append(f"| {label} |" + "".join(f" {m['cosines'][key]['median']:.3f} ({m['cosines'][key]['p10']:.2f}) |"
                                              for m in models))
    lines.append("| states (output dims D) |" + "".join(
        f" {m['cosines']['subspace-8']['states']} ({m['cosines']['_states']['output_dims']}) |" for m in models))
    return [lines]


def fisher_drift(r: Results) -> list[Block]:
    """docs/fisher_normal.md: drift slopes (0.005-0.2 / 3e-4-3e-3) and drift relative to tg's, per method."""
    models = [r[FN]["models"][m]["drift"] for m in FN_MODELS]
    labels = {"tg": "`tg`", "fpg (exact)": "**`fpg` (exact)**", "fpg-fd (exact-fd)": "`fpg-fd` (exact-fd)",
              "fpg-paper (hutchinson-1)": "`fpg-paper` (hutchinson-1)", "subspace-8": "`fpg` + subspace-8",
              "fpg-ops": "`fpg-ops`"}
    lines = ["| method | NoMaD-sized | `builtin:pusht` | `builtin:maze2d` | `builtin:imagenav` |", "|---" * 5 + "|"]
    for key, label in labels.items():
        cells = []
        for m in models:
            v = m[key]
            rel_tg = "1" if key == "tg" else format(v["drift_vs_tg_at_0.05"], ".3f" if v["drift_vs_tg_at_0.05"] < 0.1
                                                    else ".2f")
            cell = f"{v['slope_0.005_0.2']:.2f} / {v['slope_3e-4_3e-3']:.2f} / {rel_tg}"
            cells.append(f" **{cell}** |" if key == "fpg (exact)" else f" {cell} |")
        lines.append(f"| {label} |" + "".join(cells))
    return [lines]


def fisher_cost(r: Results) -> list[Block]:
    """docs/fisher_normal.md: ms per normal estimate at 4 rows, in forward passes."""
    models = [r[FN]["models"][m]["cost_per_estimate"] for m in FN_MODELS]
    lines = ["| estimate | NoMaD-sized | `builtin:pusht` | `builtin:maze2d` | `builtin:imagenav` |", "|---" * 5 + "|"]
    for key in models[0]:
        lines.append(f"| {key} |" + "".join(f" {m[key]['x_forward']:.1f} ({m[key]['ms']:.0f} ms) |" for m in models))
    return [lines]


def fisher_latency(r: Results) -> list[Block]:
    """docs/fisher_normal.md: total time per decision / the unguided row's, (cosine to exact at the 4-step column)."""
    rows = r[FNL]["rows"]
    cols = [(m, s) for m in ("nomad", "diffusion_policy") for s in (10, 4)]
    lines = ["| row | normal | NoMaD-sized, 10 steps | NoMaD-sized, 4 steps | DP-sized, 10 steps | DP-sized, 4 steps |",
             "|---" * 6 + "|"]
    for method in dict.fromkeys(row["method"] for row in rows):
        first = next(row for row in rows if row["method"] == method)
        normal = "—" if first["sampler_method"] in ("none", "tg") else (
            f"{first['normal']}-{first['num_probes']}" if first["num_probes"] else first["normal"])
        cells = []
        for m, s in cols:
            cell = f"{bench(rows, m, method, s, 'ratio_vs_none'):.2f}x"
            cos = bench(rows, m, method, s, "cosine_to_exact")
            if s == 4 and cos is not None:
                cell += f" ({cos:.2f})"
            cells.append(f" {cell} |")
        lines.append(f"| `{method}` | {normal} |" + "".join(cells))
    lines.append("| (unguided ms per decision) | |"
                 + "".join(f" {bench(rows, m, 'none', s):.0f} ms |" for m, s in cols))
    return [lines]


def keep_out_study(r: Results, name: str = PTKO_VAL) -> list[Block]:
    """docs/guidance_study_pusht.md: one line per (method, gamma) of a keep-out study."""
    lines = ["| method | gamma (px) | score [95% CI] | steps inside the disc [95% CI] | episodes entering it [95% CI] "
             "| success |", "|---" * 6 + "|"]
    for row in r[name]["rows"]:
        cells = [f"{row[k]:.3f} [{row[k + '_ci'][0]:.2f}, {row[k + '_ci'][1]:.2f}]"
                 for k in ("mean_score", "keep_out_rate", "violation_rate")]
        lines.append(f"| `{row['method']}` | {row['gamma']:g} | " + " | ".join(cells)
                     + f" | {row['success_rate']:.2f} |")
    return [lines]


def clearance_study(r: Results, name: str = NAV2_CS_VAL) -> list[Block]:
    """docs/guidance_study_imagenav.md: one line per (method, gamma) of a clearance study."""
    lines = ["| method | gamma (m) | success [95% CI] | collisions / episode [95% CI] | SPL | path length (m) | n |",
             "|---" * 7 + "|"]
    for row in r[name]["rows"]:
        lines.append(f"| `{row['method']}` | {row['gamma']:g} | {row['success']:.3f} [{row['success_ci'][0]:.2f}, "
                     f"{row['success_ci'][1]:.2f}] | {row['collisions']:.2f} [{row['collisions_ci'][0]:.2f}, "
                     f"{row['collisions_ci'][1]:.2f}] | {row['spl']:.3f} | {row['path_length']:.1f} | {row['n']} |")
    return [lines]




# the pages of the previous NoMaD-style checkpoint (v2, step 18,000)


def bound(render: Callable[..., list[Block]], *args: Any) -> Callable[[Results], list[Block]]:
    """``render(r, *args)`` as a one-argument renderer (one JSON's table on one page), named for the test ids."""

    def rendered(r: Results) -> list[Block]:
        return render(r, *args)

    rendered.__name__ = f"{render.__name__}({', '.join(Path(a).name if isinstance(a, str) else '...' for a in args)})"
    return rendered


@dataclass(frozen=True)
class Table:
    page: str
    render: Callable[[Results], list[Block]]
    json: str
    cell: str  # one value the table prints (the perturbation test changes it)


TABLES: list[Table] = [
    Table(GSN, bound(clearance_study, NAVCS_TEST), NAVCS_TEST, "rows/1/success"),
    Table(GSN, bound(clearance_study, NAVCS_VAL), NAVCS_VAL, "rows/5/collisions"),
    Table(GSN5L, bound(clearance_study, NAVCS5L_TEST), NAVCS5L_TEST, "rows/1/success"),
    Table(GSN5L, bound(clearance_study, NAVCS5L_VAL), NAVCS5L_VAL, "rows/5/collisions"),
    Table(IN5L, bound(imagenav_uncertainty, NAV5L_UNC), NAV5L_UNC, "auroc/noise"),
    Table(IN_NOW, bound(imagenav_latency, NAVLAT_NOW), NAVLAT_NOW, "rows/3/denoise_ms"),
    Table(IN_NOW, bound(imagenav_latency, NAVLAT_EXACT), NAVLAT_EXACT, "rows/3/total_ms"),
    Table(IN_NOW, bound(imagenav_overall, NAV_STABLE), NAV_STABLE, "methods/full/overall/collisions/ci/1"),
    Table(IN_NOW, bound(imagenav_overall_joined, (NAV10_U, NAV10_G), NAV10_ORDER), NAV10_G,
          "methods/full/overall/spl/ci/0"),
    Table(IN_NOW, bound(imagenav_groups_joined, (NAV10_U, NAV10_G), NAV10_ORDER), NAV10_U,
          "methods/vint/by_group/indoor/spl/mean"),
    Table(IN_NOW, bound(imagenav_paired, NAV10_U, NAV10_G, NAV_TABLE_PAIRS, True), NAV10_U,
          "methods/nomad/by_route/indoor-4-1/collisions/3"),
    Table(IN_NOW, bound(imagenav_overall, NAV10_TG), NAV10_TG, "methods/nomad+tg/overall/spl/ci/1"),
    Table(IN_NOW, bound(imagenav_paired, (NAV10_U, NAV10_G), NAV10_TG,
                        (("nomad+fpg", "nomad+tg"), ("nomad+tg", "nomad")), True), NAV10_TG,
          "methods/nomad+tg/by_route/indoor-4-1/collisions/3"),
    Table(IN_NOW, bound(imagenav_overall, NAV_EXACT), NAV_EXACT, "methods/nomad+fpg-exact/overall/spl/ci/1"),
    Table(IN_NOW, bound(imagenav_first_repeats, ((NAV10_U, "nomad"), (NAV10_TG, "nomad+tg"), (NAV10_G, "nomad+fpg"),
                                                 (NAV_EXACT, "nomad+fpg-exact")), EXACT_REPEATS), NAV_EXACT,
          "methods/nomad+fpg-exact/by_route/open-0-0/collisions/0"),
    Table(IN_NOW, bound(imagenav_paired, (NAV10_U, NAV10_G, NAV10_TG), NAV_EXACT, NAV_EXACT_PAIRS, True, EXACT_REPEATS),
          NAV_EXACT,
          "methods/nomad+fpg-exact/by_route/indoor-4-1/collisions/2"),
    Table(IN_NOW, bound(imagenav_overall, NAV10_ABL), NAV10_ABL, "methods/nomad+randblend/overall/collisions/ci/1"),
    Table(IN_NOW, bound(imagenav_groups, NAV10_ABL), NAV10_ABL, "methods/nomad+blend/by_group/indoor/spl/mean"),
    Table(IN_NOW, bound(imagenav_paired, (NAV10_U, NAV10_G), NAV10_ABL, NAV10_ABL_PAIRS, True), NAV10_ABL,
          "methods/nomad+blend/by_route/indoor-4-1/collisions/3"),
    Table(PI, imagenav_localisation, NAV_LOC["oracle"], "methods/nomad/overall/collisions/mean"),
    Table(PI, imagenav_localisation, NAV_LOC["learned"], "methods/vint/by_route/val-3/success/1"),
    Table(PI, imagenav_spacing_choice, NAV_SPACING_CHOICE, "rows/1/collisions"),
    Table(IN_NOW, imagenav_spacing_paired, NAV_NOW, "methods/full/by_route/open-0-0/collisions/0"),
    *(Table(PI, imagenav_schedule_offline, name, "offline/training/diffusion DDIM-4 trailing/ade/mean")
      for name in (*NAV_DIAG_V5_STEPS.values(), *NAV_DIAG_V6_STEPS.values())),
    Table(PI, imagenav_choice_v6, NAV_CHOICE_V6, "rows/1/collisions"),
    Table(PI, imagenav_spacing_offline, NAV_DIAG_SPACING, "offline/held_out/diffusion DDIM-4 trailing/exec_err/mean"),
    Table(IN_NOW, bound(imagenav_uncertainty, UNC_NOW), UNC_NOW, "auroc/noise"),
    Table(IN_NOW, bound(imagenav_uncertainty, UNC_ALL), UNC_ALL, "baseline_scores/candidate_spread/auroc/occlusion"),
    Table(IN_NOW, bound(imagenav_overall, NAV_ABL_NOW), NAV_ABL_NOW, "methods/nomad+randblend/overall/spl/ci/0"),
    Table(IN_NOW, bound(imagenav_groups, NAV_ABL_NOW), NAV_ABL_NOW, "methods/nomad+blend/by_group/open/spl/mean"),
    Table(IN_NOW, bound(imagenav_paired, NAV_NOW, NAV_ABL_NOW, NAV18_ABL_PAIRS), NAV_ABL_NOW,
          "methods/nomad+fpg+randblend/by_route/open-0-0/collisions/0"),
    Table(IN_NOW, bound(imagenav_overall, NAV_NOW), NAV_NOW, "methods/nomad/overall/path_length_successful/std"),
    Table(IN_NOW, bound(imagenav_groups, NAV_NOW), NAV_NOW, "methods/full/by_group/indoor/spl/mean"),
    Table(IN_NOW, bound(imagenav_scenes, NAV_NOW), NAV_NOW, "methods/nomad/by_scene/indoor-4/collisions/mean"),
    Table(IN_NOW, bound(imagenav_paired, NAV_NOW, NAV_NOW, NAV_TABLE_PAIRS), NAV_NOW,
          "methods/vint/by_route/open-0-0/collisions/0"),
    Table(IN5L, bound(imagenav_overall, NAV5L_ABL), NAV5L_ABL, "methods/nomad+randblend/overall/spl/ci/0"),
    Table(IN5L, bound(imagenav_groups, NAV5L_ABL), NAV5L_ABL, "methods/nomad+blend/by_group/open/spl/mean"),
    Table(IN5L, bound(imagenav_paired, NAV5L_EVAL, NAV5L_ABL, NAV18_ABL_PAIRS), NAV5L_ABL,
          "methods/nomad+fpg+randblend/by_route/open-0-0/collisions/0"),
    Table(IN5L, bound(imagenav_overall, NAV5L_EVAL), NAV5L_EVAL, "methods/nomad/overall/path_length_successful/std"),
    Table(IN5L, bound(imagenav_groups, NAV5L_EVAL), NAV5L_EVAL, "methods/full/by_group/indoor/spl/mean"),
    Table(IN5L, bound(imagenav_scenes, NAV5L_EVAL), NAV5L_EVAL, "methods/nomad/by_scene/indoor-4/collisions/mean"),
    Table(IN5L, bound(imagenav_paired, NAV5L_EVAL, NAV5L_EVAL, NAV_TABLE_PAIRS), NAV5L_EVAL,
          "methods/vint/by_route/open-0-0/collisions/0"),
    Table(IN2, bound(imagenav_overall, NAV2_STABLE), NAV2_STABLE, "methods/full/overall/collisions/ci/1"),
    Table(IN18, bound(imagenav_overall, NAV18_EVAL), NAV18_EVAL, "methods/nomad/overall/path_length_successful/std"),
    Table(IN_VINT2, bound(imagenav_overall, NAV_VINT2_EVAL), NAV_VINT2_EVAL, "methods/vint/overall/spl/ci/1"),
    Table(IN_VINT2, bound(imagenav_groups, NAV_VINT2_EVAL), NAV_VINT2_EVAL, "methods/vint/by_group/indoor/spl/mean"),
    Table(IN_VINT2, bound(imagenav_scenes, NAV_VINT2_EVAL), NAV_VINT2_EVAL,
          "methods/vint/by_scene/indoor-3/success/mean"),
    Table(IN18, bound(imagenav_groups, NAV18_EVAL), NAV18_EVAL, "methods/full/by_group/indoor/spl/mean"),
    Table(IN18, bound(imagenav_scenes, NAV18_EVAL), NAV18_EVAL, "methods/nomad/by_scene/indoor-4/collisions/mean"),
    Table(IN18, bound(imagenav_overall, NAV18_ABL), NAV18_ABL, "methods/nomad+randblend/overall/spl/ci/0"),
    Table(IN18, bound(imagenav_groups, NAV18_ABL), NAV18_ABL, "methods/nomad+blend/by_group/open/spl/mean"),
    Table(IN18, bound(imagenav_paired, NAV18_EVAL, NAV18_ABL, NAV18_ABL_PAIRS), NAV18_ABL,
          "methods/nomad+fpg+randblend/by_route/open-0-0/collisions/0"),
    Table(IN18, bound(imagenav_uncertainty, NAV18_UNC), NAV18_UNC, "auroc/noise"),
    Table(IN18, bound(imagenav_latency, NAV18_LAT), NAV18_LAT, "rows/3/denoise_ms"),
    Table(GSN18, bound(clearance_study, NAV18_CS_VAL), NAV18_CS_VAL, "rows/5/collisions"),
    Table(GSN18, bound(clearance_study, NAV18_CS_TEST), NAV18_CS_TEST, "rows/1/success"),
    Table(M2_NOW, maze2d_checkpoint_choice, CHOICE, "rows/3/collision_rate"),
    Table(M2_NOW, maze2d_diagnosis, DIAG_NOW, "probes/DDPM-100/collision_rate"),
    Table(M2_NOW, maze2d_diagnosis, DIAG_V4, "colliding_plans/fraction_more_than_one_cell_deep"),
    Table(M2_NOW, bound(maze2d_table, MAZE_NOW), MAZE_NOW, "methods/fpg-ops+tg/candidate_collision_rate"),
    Table(M2_NOW, bound(maze2d_table, MAZE_CL_NOW, CLOSED_EXTRA), MAZE_CL_NOW, "methods/tg/mean_collision_steps"),
    Table(M2_NOW, bound(maze2d_table, MAZE_STABLE_NOW), MAZE_STABLE_NOW, "methods/tg/collision_rate"),
    Table(M2_NOW, bound(maze2d_table, MAZE_CLUSTER_NOW), MAZE_CLUSTER_NOW, "methods/fpg-ops+tg/collision_rate"),
    Table(M2_NOW, maze2d_against_the_paper, MAZE_CLUSTER_NOW, "methods/tg/collision_rate"),
    Table(M2_NOW, maze2d_against_the_paper, MAZE_STABLE_EXACT_NOW, "methods/fpg+tg/collision_rate"),
    Table(M2_NOW, maze2d_against_the_paper, MAZE_NOW, "methods/fpg-paper/collision_rate"),
    Table(M2_NOW, bound(maze2d_table, MAZE_STABLE_EXACT_NOW), MAZE_STABLE_EXACT_NOW, "methods/fpg+tg/path_length"),
    Table("docs/policies_imagenav.md", imagenav_checkpoint_choice, NAV_CHOICE, "rows/1/collisions"),
    Table(PI, bound(imagenav_choice_v3, NAV_CHOICE_V3), NAV_CHOICE_V3, "rows/2/collisions"),
    Table(PI, bound(imagenav_choice_v3, VINT_CHOICE_V3), VINT_CHOICE_V3, "rows/2/success_rate"),
    Table(PI, imagenav_choice_v4, NAV_CHOICE_V4, "rows/1/collisions"),
    Table(PI, imagenav_choice_v5, NAV_CHOICE_V5, "rows/1/capped_episodes"),
    Table(PI, imagenav_diagnosis_v5, NAV_DIAG_V5, "offline/held_out/diffusion DDIM-4/mean_exec_err/mean"),
    Table(PI, imagenav_diagnosis_v5, NAV_DIAG_V4, "offline/held_out/diffusion DDPM-10/exec_err/mean"),
    Table(IN2, bound(imagenav_overall, NAV2_ABL), NAV2_ABL, "methods/nomad+randblend/overall/spl/ci/0"),
    Table(IN2, bound(imagenav_groups, NAV2_ABL), NAV2_ABL, "methods/nomad+blend/by_group/open/spl/mean"),
    Table(IN2, bound(imagenav_paired, NAV2_EVAL, NAV2_ABL, NAV_ABL_PAIRS), NAV2_ABL,
          "methods/nomad+fpg+randblend/by_route/open-0-0/collisions/0"),
    Table(M2_NOW, bound(sb3_agents, SB3_NOW), SB3_NOW, "agents/expert/path_length"),
    Table(M2_NOW, maze2d_closed_200_now, CL200_NOW, "methods/tg/mean_episode_steps"),
    Table(M2_NOW, bound(sb3_agents, SAC), SAC, "agents/random/path_length"),
    Table(GS_NOW, bound(guidance_study, STUDY_NOW), STUDY_NOW, "open_loop/3/path_length"),
    Table(GS_NOW, maze2d_guidance_residuals, RESID_NOW, "colliding_candidates/fraction_both_segment_ends_clear"),
    # the v4 planner's pages (docs/history/maze2d_v4.md, docs/history/guidance_study_v4.md), kept as they were
    Table(M2_V4, bound(maze2d_checkpoint_choice, CHOICE_V4, ("v3", "13000 (v3)")), CHOICE_V4, "rows/3/collision_rate"),
    Table(M2_V4, bound(maze2d_diagnosis, DIAG_V3, DIAG_V4, ("v3 planner", "v4 planner (shipped)")), DIAG_V4,
          "probes/DDPM-100/collision_rate"),
    Table(M2_V4, bound(maze2d_diagnosis, DIAG_V3, DIAG_V4, ("v3 planner", "v4 planner (shipped)")), DIAG_V3,
          "colliding_plans/fraction_more_than_one_cell_deep"),
    Table(M2_V4, bound(maze2d_table, MAZE_V4), MAZE_V4, "methods/fpg-ops+tg/candidate_collision_rate"),
    Table(M2_V4, bound(maze2d_table, MAZE_CL_V4, CLOSED_EXTRA), MAZE_CL_V4, "methods/tg/mean_collision_steps"),
    Table(M2_V4, bound(maze2d_table, MAZE_STABLE_V4), MAZE_STABLE_V4, "methods/tg/collision_rate"),
    Table(M2_V4, bound(maze2d_table, MAZE_STABLE_EXACT_V4), MAZE_STABLE_EXACT_V4, "methods/fpg+tg/path_length"),
    Table(M2_V4, bound(sb3_agents, SB3_V4), SB3_V4, "agents/expert/path_length"),
    Table(M2_V4, bound(maze2d_closed_200_now, CL200_V4), CL200_V4, "methods/tg/mean_episode_steps"),
    Table(M2_V4, bound(sb3_agents, SAC), SAC, "agents/random/path_length"),
    Table(GS_V4, bound(guidance_study, STUDY_V4), STUDY_V4, "open_loop/3/path_length"),
    Table(GS_V4, bound(maze2d_guidance_residuals, RESID_V4), RESID_V4,
          "colliding_candidates/fraction_both_segment_ends_clear"),
    Table(GSP, keep_out_study, PTKO_VAL, "rows/3/keep_out_rate"),
    Table(GSP, bound(keep_out_study, PTKO_TEST), PTKO_TEST, "rows/2/mean_score"),
    Table(GSP, bound(keep_out_study, PTKO_EXACT), PTKO_EXACT, "rows/0/keep_out_rate"),
    Table(GSN2, clearance_study, NAV2_CS_VAL, "rows/5/collisions"),
    Table(GSN2, bound(clearance_study, NAV2_CS_TEST), NAV2_CS_TEST, "rows/1/success"),
    Table(M2, maze2d_open, MAZE, f"{OL}/fpg-paper/path_length"),
    Table(M2, maze2d_closed_50, MAZE, f"{C50}/tg/mean_collision_steps"),
    Table(M2, maze2d_closed_200, CL200, "methods/none/mean_episode_steps"),
    Table(M2, maze2d_algorithm1, V3 + "maze2d_eval_algorithm1.json", "methods/tg/candidate_collision_rate"),
    Table(M2, sb3_agents, SB3, "agents/random/wall_time_s"),
    Table(M2, bound(sb3_agents, SAC), SAC, "agents/sb3-sac-her/collision_rate"),
    Table(PT, pusht, PUSHT, "paired_difference_vs_none/fpg/ci/1"),
    Table(PT, pusht_condition_choice, PUSHT_VAL[4], "methods/none/mean_score"),
    Table(PT, bound(pusht, PUSHT4), PUSHT4, "paired_difference_vs_none/fpg-ops/ci/0"),
    Table(PI, imagenav_diagnosis, NAV2_DIAG, "offline/held_out/diffusion DDIM-4/ade/mean"),
    Table(PI, imagenav_diagnosis, NAV_DIAG_V1, "closed_loop/nomad, DDPM-10/collisions/mean"),
    Table(PI, imagenav_diagnosis, NAV18_DIAG, "offline/training/regression/ade/mean"),
    Table(PI, imagenav_diagnosis, NAV_VINT2_DIAG, "offline/held_out/regression/exec_err/mean"),
    Table(IN2, bound(imagenav_overall, NAV2_EVAL), NAV2_EVAL, "methods/nomad/overall/path_length_successful/std"),
    Table(IN2, bound(imagenav_groups, NAV2_EVAL), NAV2_EVAL, "methods/full/by_group/indoor/spl/mean"),
    Table(IN2, bound(imagenav_scenes, NAV2_EVAL), NAV2_EVAL, "methods/nomad/by_scene/indoor-4/collisions/mean"),
    Table(IN, imagenav_overall, NAV, "methods/vint/overall/path_length_successful/std"),
    Table(IN, imagenav_groups, NAV, "methods/full/by_group/indoor/spl/mean"),
    Table(IN, imagenav_scenes, NAV, "methods/nomad/by_scene/indoor-4/collisions/mean"),
    Table(IN, imagenav_uncertainty, UNC, "auroc/pooled"),
    Table(IN2, bound(imagenav_uncertainty, NAV2_UNC), NAV2_UNC, "auroc/noise"),
    Table(IN, imagenav_latency, NAVLAT, "rows/3/denoise_ms"),
    Table(PMD, bound(pointmaze, PM_NOW), PM_NOW, f"{PM16}/builtin none/plans_through_walls"),
    Table(PMD, pointmaze, PM, f"{PM32}/finetuned none/plans_through_walls"),
    Table(PMD, bound(pointmaze, PM_V4), PM_V4, f"{PM16}/builtin none/plans_through_walls"),
    Table(BM, latency, LAT, "rows/12/total_ms"),
    Table(BM, latency_targets, LAT, "rows/8/ops_cosine_to_exact"),
    Table(BM, eval_throughput, EVAL, "steps_per_second/2/2-local"),
    Table(BM, loaders, LOADERS, "rows/0/ours/chunk_ms_b1"),
    Table(GS, guidance_study, STUDY, "open_loop/1/collision_rate"),
    Table(PTE, pusht_speed, PVS, "gym_pusht/ratio_per_round/2/pixels"),
    Table(PI, bound(imagenav_policy_speed, NAVLAT_NOW), NAVLAT_NOW, "rows/7/total_ms"),
    Table(IN2, bound(imagenav_latency, NAV2_LAT), NAV2_LAT, "rows/3/denoise_ms"),
    Table(FNP, fisher_cosines, FN, "models/maze2d/cosines/hutchinson-4/p10"),
    Table(FNP, fisher_drift, FN, "models/imagenav/drift/fpg-fd (exact-fd)/slope_3e-4_3e-3"),
    Table(FNP, fisher_cost, FN, "models/pusht/cost_per_estimate/subspace-8/ms"),
    Table(FNP, fisher_latency, FNL, "rows/20/ratio_vs_none"),
]


def table_problems(table: Table, results: Results) -> list[str]:
    text = page_text(table.page)
    out = []
    for block in table.render(results):
        if "\n".join(block) not in text:
            lines = text.splitlines()
            wrong = [line for line in block if line not in lines]
            out.append(f"{table.page} lacks the block {table.render.__name__} prints from {table.json}; "
                       f"lines not on the page: {wrong or '(all present, but not in this order)'}")
    return out


# --------------------------------------------------------------------------------------------------------
# the checks


def _num_id(n: Num) -> str:
    return f"{Path(n.page).name}:{n.written}:{n.path}"[:90]


@pytest.mark.parametrize("table", TABLES, ids=lambda t: f"{Path(t.page).name}:{t.render.__name__}")
def test_table_matches_json(table: Table) -> None:
    assert not table_problems(table, load_results())


@pytest.mark.parametrize("num", NUMBERS, ids=_num_id)
def test_number_matches_json(num: Num) -> None:
    assert not num.problems(load_results())


def test_every_results_json_is_checked() -> None:
    used = {t.json for t in TABLES} | {j for n in NUMBERS for j, _ in n.inputs()}
    assert sorted(set(_load_results()) - used) == []


def _perturbed(value: Any) -> Any:
    """A clearly different value of the same kind."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 7
    if isinstance(value, float):
        return value * 1.37 + 7.0
    if isinstance(value, str):
        return value + "-changed"
    return value  # None


def _perturb_all(doc: Any, path: str) -> None:
    """Change the value at ``path``; in a container, every float inside it (keys, names, counts stay)."""

    def walk(v: Any) -> Any:
        if isinstance(v, dict):
            return {k: walk(x) for k, x in v.items()}
        if isinstance(v, list):
            return [walk(x) for x in v]
        return _perturbed(v) if isinstance(v, float) else v

    value = get(doc, path)
    put(doc, path, walk(value) if isinstance(value, (dict, list)) else _perturbed(value))


def test_perturbed_json_value_fails_a_table_check() -> None:
    results = load_results(MAZE)
    table = next(t for t in TABLES if t.json == MAZE and t.render is maze2d_open)
    assert not table_problems(table, results)
    results[MAZE][0]["methods"]["none"]["collision_rate"] = 0.455  # a re-run that moves one number by 0.01
    problems = table_problems(table, results)
    assert problems and "0.455" in problems[0]


@pytest.mark.parametrize("table", TABLES, ids=lambda t: f"{Path(t.page).name}:{t.render.__name__}")
def test_each_table_catches_a_changed_cell(table: Table) -> None:
    results = load_results(table.json)
    put(results[table.json], table.cell, _perturbed(get(results[table.json], table.cell)))
    assert table_problems(table, results), f"changing {table.json}:{table.cell} went unnoticed"


@pytest.mark.parametrize("num", NUMBERS, ids=_num_id)
def test_each_number_catches_a_changed_value(num: Num) -> None:
    """Changing the JSON value behind a prose number (the first input of a derived one) fails its check."""
    json_name, path = num.inputs()[0]
    results = load_results(json_name)
    value = get(results[json_name], path)
    if num.derive in (len, ", ".join) and isinstance(value, list):
        value.append("one-more")  # a count or a list of names
    elif num.derive is len and isinstance(value, dict):
        value["one-more"] = {}
    else:
        _perturb_all(results[json_name], path)
    assert num.problems(results), f"changing {json_name}:{path} went unnoticed by {num.page}'s {num.written!r}"


@pytest.mark.parametrize(("name", "score"), [(UNC_NOW, "log_tfds"), (UNC_ALL, "log_tfds"),
                                           (UNC_ALL, "candidate_spread")])
def test_imagenav_uncertainty_aurocs_recompute_from_the_saved_scores(name: str, score: str) -> None:
    """The TFDS study's JSON keeps every decision's scores (TFDS, and the candidate spread where it has the
    baseline): its AUROCs and their route-bootstrap intervals come out of them again."""
    import numpy as np

    from fpg_gym.tasks.imagenav.study import AUROC_BOOTSTRAP, mann_whitney_auroc, route_bootstrap_auroc

    t = load_results()[name]
    eps = t["episodes"]
    kinds = t["settings"]["perturbations"]
    assert t["auroc_ci_method"] == f"percentile bootstrap over routes, {AUROC_BOOTSTRAP} resamples"
    saved = t if score == "log_tfds" else t["baseline_scores"][score]

    def scores(kind_set: Sequence[str], route: str | None = None, nominal: bool = False) -> np.ndarray:
        picked = [np.asarray(e[score]) if nominal else np.asarray(e[score])[e["perturbed"]]
                  for e in eps if e["perturbation"] in kind_set and route in (None, e["route"])]
        return np.concatenate(picked)

    routes = t["settings"]["routes"]
    negatives = {r: scores(["none"], r, nominal=True) for r in routes}
    for kind in (*kinds, "pooled"):
        kind_set = kinds if kind == "pooled" else [kind]
        point = mann_whitney_auroc(scores(kind_set), scores(["none"], nominal=True))
        assert point == pytest.approx(saved["auroc"][kind], abs=1e-12)
        ci = route_bootstrap_auroc({r: scores(kind_set, r) for r in routes}, negatives, seed=t["settings"]["seed"])
        assert ci == pytest.approx(saved["auroc_ci"][kind], abs=1e-12)


def test_imagenav_contact_replays_are_the_tables_failures() -> None:
    """The contact traces replay failed episodes of the 10-repeat table with its checkpoints (each replay equal to
    the table's episode); the ViNT-style baseline's are blocked on every step after the first contact and do not
    move, as the page says."""
    r = load_results()
    table = r[NAV10_U]
    for method, name in NAV_CONTACTS.items():
        trace = r[name]
        assert trace["checkpoint_sha256"] == table["checkpoint_sha256"] and trace["method"] == method
        assert trace["table"] == f"docs/results/{NAV10_U}"
        for e in trace["episodes"]:
            assert e["replays_the_table_episode"], (method, e["route"])
            row = table["methods"][method]["by_route"][e["route"]]
            assert not row["success"][e["repeat"]] and e["collisions"] == row["collisions"][e["repeat"]]
    for e in r[NAV_CONTACTS["vint"]]["episodes"]:
        assert e["blocked_steps_after_first_contact"] == e["steps_after_first_contact"] > 0
        assert e["moved_after_first_contact_m"] == 0.0 and e["turned_after_first_contact_rad"] == 0.0
    # the 7 are every route the baseline fails (the first repeat of each)
    failed = {route for route, v in table["methods"]["vint"]["by_route"].items() if not any(v["success"])}
    assert {e["route"] for e in r[NAV_CONTACTS["vint"]]["episodes"]} == failed


def test_imagenav_localisation_probe_pairs_the_shipped_checkpoints_with_the_earlier_rows() -> None:
    """The probe's two runs used the same checkpoints, episodes and sampler, differing only in localisation; the
    earlier-machine rows the page quotes are of the same checkpoints."""
    r = load_results()
    oracle, learned = r[NAV_LOC["oracle"]], r[NAV_LOC["learned"]]
    changed = {k for k in oracle["settings"] if oracle["settings"][k] != learned["settings"].get(k)}
    assert changed == {"localization"} and oracle["settings"]["localization"] == "oracle"
    assert oracle["seeds"] == learned["seeds"] and oracle["route_suite"] == learned["route_suite"] == "validation"
    assert r[VINT_CHOICE_V3]["rows"][2]["candidate_sha256"] == learned["checkpoint_sha256"]["regression"]
    spacing = r[NAV_SPACING_CHOICE]["rows"][1]
    assert spacing["candidate_sha256"] == learned["checkpoint_sha256"]["diffusion"]
    assert spacing["sampler"]["timestep_spacing"] == learned["settings"]["timestep_spacing"] == "trailing"


def test_imagenav_table_rows_kept_from_the_previous_run_are_that_runs() -> None:
    """The ViNT-style swap re-ran the table's vint row (and expert, nomad); the guided rows were kept from the
    previous run, whose settings differ only in the regression checkpoint, which those rows do not load."""
    now, before = load_results()[NAV2_EVAL], load_results()[NAV_VINT2_EVAL]
    changed = {k for k in set(now["settings"]) | set(before["settings"])
               if now["settings"].get(k) != before["settings"].get(k)}
    assert changed == {"regression_checkpoint_sha256"}
    assert now["kept_methods"] == ["nomad+fpg", "full"] and list(now["methods"]) == list(before["methods"])
    from fpg_gym.tasks.imagenav.settings import IMAGENAV_METHODS

    for method in now["kept_methods"]:
        assert IMAGENAV_METHODS[method][0] == "diffusion", method  # loads builtin:imagenav only
        assert now["methods"][method] == before["methods"][method], method
    for method in ("expert", "nomad"):  # re-run, loading nothing that changed: the same episodes
        a, b = ({k: v for k, v in t["methods"][method].items() if k != "wall_time_s"} for t in (now, before))
        assert a == b, method
    assert now["methods"]["vint"] != before["methods"]["vint"]


def test_the_shipped_table_reproduces_the_probe_rows_of_its_checkpoint() -> None:
    """The v5 probe ran its chosen checkpoint's nomad and full rows on the suite (from its run folder) before it
    was shipped; the table, re-run with it as builtin:imagenav, holds the same episodes, value for value."""
    r = load_results()
    now = r[NAV5L_EVAL]
    for probe_name, method in ((NAV_V5_NOMAD, "nomad"), (NAV_V5_FULL, "full")):
        probe = r[probe_name]
        assert probe["checkpoint_sha256"]["diffusion"] == now["checkpoint_sha256"]["diffusion"]
        assert probe["seeds"] == now["seeds"] and probe["routes"] == now["routes"]
        changed = {k for k in set(now["settings"]) | set(probe["settings"])
                   if now["settings"].get(k) != probe["settings"].get(k)}
        assert changed <= {"checkpoint", "regression_checkpoint_sha256"}, changed  # where the same weights came from
        a, b = ({k: v for k, v in t["methods"][method].items() if k != "wall_time_s"} for t in (now, probe))
        assert a == b, method


def test_numbers_table_has_no_duplicates() -> None:
    keys = [(n.page, n.context, n.written) for n in NUMBERS]
    assert len(keys) == len(set(keys)), [k for k in keys if keys.count(k) > 1]


def test_maze2d_exact_run_repeats_the_stable_table() -> None:
    """docs/maze2d_results.md: the exact-normal run's other rows are the stable table's (same maps and noise)."""
    stable, exact = (json.loads((RESULTS / name).read_text()) for name in (MAZE_STABLE_NOW, MAZE_STABLE_EXACT_NOW))
    assert stable["map_seeds"] == exact["map_seeds"] and stable["sampler"] == exact["sampler"]
    for method, row in stable["methods"].items():
        other = exact["methods"][method]
        assert (row["collision_rate"], row["success_rate"]) == (other["collision_rate"], other["success_rate"])
        assert abs(row["path_length"] - other["path_length"]) < 1e-4
    assert "path\nlengths that differ by less than 1e-4." in (ROOT / "docs" / "maze2d_results.md").read_text()


def test_maze2d_model_card_names_the_shipped_file() -> None:
    """The model card's sha256 and size are those of the shipped weights (a retrained file needs a new card)."""
    weights = ROOT / "policies" / "builtin" / "maze2d" / "model.safetensors"
    card = (weights.parent / "README.md").read_text(encoding="utf-8")
    assert hashlib.sha256(weights.read_bytes()).hexdigest() in card
    assert f"{weights.stat().st_size:,} bytes" in card
