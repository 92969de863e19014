"""The shipped ImageNav checkpoints' training reproduces: ``fpg-gym collect imagenav`` then ``fpg-gym train
imagenav`` with the settings recorded in ``policies/builtin/imagenav*/training.json`` give the shipped runs' loss
curves.

A small budget (the warm-up steps, during which the learning rate does not depend on the run's total steps) on
the full recorded data; the loss logged at the end must be within 10% of the shipped run's at that step. Slow
(about 7 minutes on 2 cores: collecting the 600 episodes with images is most of it).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fpg_gym.cli.main import main
from fpg_gym.policies.loading import builtin_path

NAMES = ("imagenav", "imagenav_vint")


def _record(name: str) -> dict:
    return json.loads((builtin_path(name) / "training.json").read_text())


@pytest.mark.parametrize("name", NAMES)
def test_training_record_matches_the_model_card(name):
    record = _record(name)
    card = (builtin_path(name) / "README.md").read_text()
    assert record["collect_command"] in card and record["train_command"] in card
    if "resume_command" in record:  # a run stopped and continued: the same command with --resume
        assert record["resume_command"] == record["train_command"] + " --resume" and record["resume_command"] in card
        assert sum(record["wall_time_s_by_segment"].values()) == pytest.approx(record["wall_time_s"], abs=0.2)
    assert f"{record['final_loss']:.4f}" in card
    # the run planned run_steps (its learning-rate schedule's length) and is shipped at step "steps"
    assert record["loss_history"][-1][0] == record["steps"] <= record["run_steps"] == record["train_config"]["steps"]
    assert record["data_seeds"] == [0, record["episodes"] - 1]
    assert record["target_windows"] == record["train_config"]["target_windows"]


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    record = _record("imagenav")
    assert record["collect_command"] == _record("imagenav_vint")["collect_command"]  # one store for both
    out = tmp_path_factory.mktemp("imagenav") / "imagenav_suite.zarr"
    args = record["collect_command"].split()[1:]  # the recorded command, with the output path replaced
    args[args.index("--out") + 1] = str(out)
    assert main(args) == 0
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_collect_and_train_reproduce_the_shipped_loss_curve(store: Path, tmp_path: Path, name: str):
    record = _record(name)
    settings = record["train_config"]
    check_step = settings["warmup_steps"]
    assert main(["train", "imagenav", "--kind", settings["kind"], "--data", str(store), "--out", str(tmp_path / "run"),
                 "--steps", str(check_step), "--batch-size", str(settings["batch_size"]), "--lr", str(settings["lr"]),
                 "--warmup-steps", str(settings["warmup_steps"]), "--seed", str(settings["seed"]),
                 "--target-windows", settings["target_windows"]]) == 0
    summary = json.loads((tmp_path / "run" / "train_summary.json").read_text())
    assert summary["frames"] == record["frames"] and summary["window_frames"] == record["window_frames"]
    reference = dict((int(step), loss) for step, loss, *_ in record["loss_history"])[check_step]
    assert summary["final_loss"] == pytest.approx(reference, rel=0.10), (summary["final_loss"], reference)
