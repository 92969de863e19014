"""The guidance-strength study (``fpg-gym study guidance --env maze2d``) and the stable step on builtin:maze2d."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from fpg_gym.cli.main import main
from fpg_gym.policies import load_policy
from fpg_gym.tasks.maze2d.protocol import EvalSettings, evaluate_open_loop
from fpg_gym.tasks.maze2d.settings import (
    EVAL_SEED_START,
    RETIRED_TEST_SEEDS,
    VALIDATION_SEED_START,
    GuidanceStudySettings,
)
from fpg_gym.tasks.maze2d.study import GAMMA_RULE, choose_gamma
from fpg_gym.wrappers import GuidanceContext, TSDFGuidance

MAPS = dict(n_maps=8, map_seed_start=VALIDATION_SEED_START + 200)  # validation maps


@pytest.fixture(scope="module")
def builtin():
    return load_policy("builtin:maze2d")


def _sweep(policy, method: str, step: str, gammas: tuple[float, ...]) -> list[dict]:
    """Per gamma (0 = unguided): mean TSDF barrier of the final candidates, colliding candidates, plan rows."""
    out = []
    for gamma in gammas:
        row = "none" if gamma == 0 else method
        settings = EvalSettings(**MAPS, protocols=("open_loop",), methods=(row,), drift_maps=0, cosine_maps=0,
                                gamma=gamma, guidance_step=step)
        table, art = evaluate_open_loop(settings, policy, progress=False)
        cands = torch.as_tensor(np.stack([p["candidates"] for p in art["plans"][row]]))  # (maps, K, H, 2)
        k = cands.shape[1]
        tsdf = np.repeat(np.stack(art["tsdfs"]), k, 0)
        barrier = TSDFGuidance(subsamples=3)(cands.flatten(0, 1), GuidanceContext(
            batch_index=torch.arange(len(tsdf)), extras={"tsdf": tsdf}))
        result = table["methods"][row]
        out.append({"gamma": gamma, "barrier": float(barrier.mean()), "path_length": result["path_length"],
                    "colliding_candidates": round(result["candidate_collision_rate"] * len(cands) * k),
                    "collision_rate": result["collision_rate"]})
    return out


@pytest.mark.parametrize("method", ["tg", "fpg-ops+tg"])
def test_stable_step_collisions_fall_monotonically_in_gamma(builtin, method):
    """8 validation maps x 4 candidates, gamma 0 (unguided), 0.03, 0.1, 0.3, 1 (workspace units).

    What holds, and is asserted: the candidates' TSDF barrier falls strictly and path length grows (the
    price) over the whole sweep; the number of colliding candidates and the blended plans' collision rate
    never rise while the path stays within +15% of unguided (the study's rule for "until path quality
    degrades"), and end below the unguided count. Collision-free is not reached: a plan that crosses a thin
    wall between two clear waypoints is a local minimum of the barrier (guidance does not reroute it), so the
    counts level off, and past the +15% path a longer step can trade one such candidate for another.
    """
    rows = _sweep(builtin, method, "stable", (0.0, 0.03, 0.1, 0.3, 1.0))
    barrier = [r["barrier"] for r in rows]
    lengths = [r["path_length"] for r in rows]
    assert all(b > a for a, b in zip(barrier[1:], barrier[:-1], strict=True)), rows
    assert all(b >= a for a, b in zip(lengths[:-1], lengths[1:], strict=True)), rows
    assert lengths[-1] < 1.5 * lengths[0], rows  # no waypoint thrown across the map
    within = [r for r in rows if r["path_length"] <= 1.15 * lengths[0]]
    assert len(within) >= 3, rows  # the sweep reaches into the rule's range
    hits = [r["colliding_candidates"] for r in within]
    plans = [r["collision_rate"] for r in within]
    assert all(b <= a for a, b in zip(hits[:-1], hits[1:], strict=True)) and hits[-1] < hits[0], rows
    assert all(b <= a for a, b in zip(plans[:-1], plans[1:], strict=True)), rows


def test_paper_step_diverges_where_the_stable_step_does_not(builtin):
    """The contrast the stable rule fixes: Algorithm 1's step at gamma = 1 collides more than at 0.03."""
    rows = _sweep(builtin, "tg", "paper", (0.03, 1.0))
    assert rows[1]["colliding_candidates"] > rows[0]["colliding_candidates"], rows
    assert rows[1]["path_length"] > 3 * rows[0]["path_length"], rows


def test_study_command_writes_json_and_pareto_figure(tmp_path, capsys):
    out = tmp_path / "study.json"
    code = main(["study", "guidance", "--env", "maze2d", "--json", str(out), "--maps", "2", "--methods", "tg",
                 "fpg-ops+tg", "--gammas", "0.1", "1", "--paper-gammas", "0.05", "--drift-maps", "1", "--no-progress"])
    assert code == 0
    study = json.loads(out.read_text())
    assert study["seed_range"] == "validation" and study["map_seeds"] == [VALIDATION_SEED_START,
                                                                         VALIDATION_SEED_START + 1]
    rows = study["open_loop"]
    assert [(r["method"], r["step"], r["gamma"]) for r in rows] == [
        ("none", None, 0.0), ("tg", "stable", 0.1), ("fpg-ops+tg", "stable", 0.1), ("tg", "stable", 1.0),
        ("fpg-ops+tg", "stable", 1.0), ("tg", "paper", 0.05), ("fpg-ops+tg", "paper", 0.05)]
    for r in rows:
        lo, hi = r["collision_rate_ci"]
        assert 0 <= lo <= r["collision_rate"] <= hi <= 1 and r["n"] == 2
        if r["method"] != "none":
            assert r["fisher_drift_relative"] >= 0 and r["guidance_step_length"] > 0
    # the applied step (furthest waypoint, summed over the reverse steps) grows with gamma
    stable = {(r["method"], r["gamma"]): r["guidance_step_length"] for r in rows if r["step"] == "stable"}
    assert stable[("tg", 1.0)] > stable[("tg", 0.1)]
    figure = tmp_path / "study_pareto.png"
    assert study["figure"] == str(figure) and figure.stat().st_size > 10_000
    assert "stable" in capsys.readouterr().out
    assert study["gamma_choice"]["rule"] == GAMMA_RULE
    assert study["gamma_choice"]["gamma"] == (choose_gamma(study) if study["gamma_choice"]["gamma"] is not None
                                              else None)


def _maze_study(rows, seed_range="validation"):
    return {"seed_range": seed_range, "open_loop": [{"method": m, "step": st, "gamma": g, "collision_rate": c,
                                                     "path_length": p} for m, st, g, c, p in rows]}


def test_choose_gamma_follows_the_declared_rule():
    base = ("none", None, 0.0, 0.4, 1.50)
    rows = [base, ("tg", "stable", 0.1, 0.3, 1.60), ("tg", "stable", 0.3, 0.2, 1.72), ("tg", "stable", 1.0, 0.1, 1.80),
            ("tg", "paper", 0.05, 0.0, 1.5), ("fpg-ops+tg", "stable", 0.1, 0.0, 1.5)]
    assert choose_gamma(_maze_study(rows)) == 0.3  # 1.0 is the lowest, but its path is +20%
    assert choose_gamma(_maze_study([base, ("tg", "stable", 0.1, 0.2, 1.6), ("tg", "stable", 0.3, 0.2, 1.6)])) == 0.1
    with pytest.raises(ValueError, match="within \\+15%"):
        choose_gamma(_maze_study([base, ("tg", "stable", 1.0, 0.1, 1.8)]))
    with pytest.raises(ValueError, match="validation study"):
        choose_gamma(_maze_study(rows, seed_range="test"))


def test_the_published_table_uses_the_gamma_the_rule_picks_on_the_committed_study():
    results = Path(__file__).resolve().parents[3] / "docs" / "results"
    study = json.loads((results / "maze2d_guidance_study_validation.json").read_text())
    table = json.loads((results / "maze2d_eval_stable.json").read_text())
    assert table["tsdf_guidance"]["guidance_step"] == "stable"
    assert table["tsdf_guidance"]["gamma"] == choose_gamma(study)


def test_study_refuses_test_seeds_and_unguided_rows():
    with pytest.raises(ValueError, match="validation maps"):
        GuidanceStudySettings(map_seed_start=EVAL_SEED_START)
    with pytest.raises(ValueError, match="validation maps"):
        GuidanceStudySettings(map_seed_start=0)
    with pytest.raises(ValueError, match="validation maps"):  # the retired test range is no validation range
        GuidanceStudySettings(map_seed_start=RETIRED_TEST_SEEDS[0])
    with pytest.raises(ValueError, match="guided rows"):
        GuidanceStudySettings(methods=("none",))
    assert main(["study", "guidance", "--env", "maze2d", "--maps", "2", "--map-seed-start", str(EVAL_SEED_START),
                 "--no-progress"]) == 2
