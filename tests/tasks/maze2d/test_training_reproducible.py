"""The shipped planner's training pipeline reproduces: ``fpg-gym collect maze2d`` then ``fpg-gym train maze2d``
with the settings recorded in ``policies/builtin/maze2d/training.json`` give the shipped run's loss curve.

A small budget (the warm-up steps, during which the learning rate does not depend on the run's total steps)
on the full recorded data; the loss logged at the end must be within 10% of the shipped run's at that step.
Slow (about 4 minutes on 2 cores: collecting 20,000 episodes is most of it).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fpg_gym.cli.main import main
from fpg_gym.policies.loading import builtin_path

RECORD = builtin_path("maze2d") / "training.json"


def test_training_record_matches_the_model_card():
    record = json.loads(RECORD.read_text())
    card = (RECORD.parent / "README.md").read_text()
    assert record["collect_command"] in card and record["train_command"] in card
    assert f"{record['final_loss']:.4f}" in card
    assert record["loss_history"][-1][0] == record["steps"]
    assert record["data_seeds"] == [0, record["episodes"] - 1]
    # a run resumed to a longer schedule: the card gives the resume command and each segment's wall time
    if "resume_command" in record:
        assert record["resume_command"] in card
        segments = record["wall_time_s_by_segment"].values()
        assert sum(segments) == pytest.approx(record["wall_time_s"], abs=0.2)
        for seconds in (*segments, record["wall_time_s"]):
            assert f"{seconds:,.0f} s" in card


@pytest.mark.slow
def test_collect_and_train_reproduce_the_shipped_loss_curve(tmp_path: Path):
    record = json.loads(RECORD.read_text())
    settings = record["train_config"]
    check_step = settings["warmup_steps"]
    assert main(["collect", "maze2d", "--episodes", str(record["episodes"]), "--out", str(tmp_path / "data")]) == 0
    assert main(["train", "maze2d", "--data", str(tmp_path / "data"), "--out", str(tmp_path / "run"),
                 "--steps", str(check_step), "--batch-size", str(settings["batch_size"]), "--lr", str(settings["lr"]),
                 "--warmup-steps", str(settings["warmup_steps"]), "--seed", str(settings["seed"])]) == 0
    summary = json.loads((tmp_path / "run" / "train_summary.json").read_text())
    reference = dict((int(step), loss) for step, loss, *_ in record["loss_history"])[check_step]
    assert summary["final_loss"] == pytest.approx(reference, rel=0.10), (summary["final_loss"], reference)
