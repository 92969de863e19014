"""The shipped Maze2D checkpoint and the demo that uses it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fpg_gym.policies import Maze2DPlanner, load_policy
from fpg_gym.tasks.maze2d.protocol import EvalSettings, evaluate_open_loop, run_demo, score_plan
from fpg_gym.tasks.maze2d.settings import DEMO_CLOSED_LOOP_METHODS, DEMO_METHODS


@pytest.fixture(scope="module")
def builtin():
    return load_policy("builtin:maze2d")


def test_builtin_checkpoint_loads(builtin):
    assert isinstance(builtin, Maze2DPlanner)
    assert builtin.horizon == 32 and builtin.config.map_size == 64


def test_unguided_open_loop_plans_on_held_out_maps(builtin):
    """Report and bound the plain planner's open-loop quality on 24 held-out maps."""
    settings = EvalSettings(n_maps=24, protocols=("open_loop",), methods=("none",), drift_maps=0, cosine_maps=0)
    table, artefacts = evaluate_open_loop(settings, builtin, progress=False)
    row = table["methods"]["none"]
    # every plan starts at the start and ends at the goal (inpainting) ...
    for ep, plan in zip(artefacts["episodes"], artefacts["plans"]["none"], strict=True):
        assert abs(plan["plan"][0] - ep["start"]).max() < 1e-5 and abs(plan["plan"][-1] - ep["goal"]).max() < 1e-5
    # ... and the plans are map-aware: fewer collide than straight start-goal lines do
    straight_hits = np.mean([
        score_plan(np.linspace(ep["start"], ep["goal"], 32), tsdf, ep["goal"], 0.0, 0.05)["collided"]
        for ep, tsdf in zip(artefacts["episodes"], artefacts["tsdfs"], strict=True)
    ])
    assert row["collision_rate"] < straight_hits, (row, straight_hits)


def test_demo_writes_json_and_figure(tmp_path):
    result = run_demo(tmp_path, n_maps=4, closed_loop_maps=2, progress=False)
    tables = json.loads((tmp_path / "maze2d_demo.json").read_text())
    assert [t["protocol"] for t in tables] == ["open_loop", "closed_loop"]
    assert list(tables[0]["methods"]) == list(DEMO_METHODS) and "fpg-paper" in DEMO_METHODS
    assert list(tables[1]["methods"]) == list(DEMO_CLOSED_LOOP_METHODS) and "fpg-paper" not in DEMO_CLOSED_LOOP_METHODS
    assert (tmp_path / "maze2d_trajectories.png").stat().st_size > 10_000
    assert (tmp_path / "maze2d_demo_bars.png").is_file()  # <json stem>_bars.png, both protocols in one figure
    assert {t["bars"] for t in tables} == {str(tmp_path / "maze2d_demo_bars.png")}
    assert "open_loop" in result["table"]
