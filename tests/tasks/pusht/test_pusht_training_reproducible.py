"""The shipped PushT policy's training reproduces: ``fpg-gym collect pusht`` then ``fpg-gym train pusht`` with the
settings recorded in ``policies/builtin/pusht/training.json`` give the shipped run's data and loss curve.

The shipped run kept its loss only at a few steps (the model card's table); ``training.json`` holds the whole curve
of a re-run of the recorded commands and says how that re-run compares with the shipped weights. The slow test
collects the recorded data and trains the warm-up steps (during which the learning rate does not depend on the
run's total steps); the loss at step 100 must be within 10% of the shipped run's own record and the loss at the
end of the warm-up within 10% of the recorded curve. Slow (about 3 minutes on 2 cores).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from fpg_gym.cli.main import main
from fpg_gym.policies.loading import builtin_path, checkpoint_sha256

RECORD = builtin_path("pusht") / "training.json"


def _record() -> dict:
    return json.loads(RECORD.read_text())


def test_training_record_matches_the_model_card():
    record = _record()
    card = (RECORD.parent / "README.md").read_text()
    assert record["collect_command"] in card and record["train_command"] in card
    assert f"{record['final_loss']:.4f}" in card
    assert record["loss_history"][-1][0] == record["steps"] == record["train_config"]["steps"]
    assert record["data_seeds"] == [0, record["attempts"] - 1]
    assert record["episodes"] == 200 and record["attempts"] >= record["episodes"]


def test_the_recorded_curve_agrees_with_the_shipped_runs_own_record():
    """The re-run's curve passes through every loss the shipped run kept, within 10%."""
    record = _record()
    curve = dict((int(step), loss) for step, loss, *_ in record["loss_history"])
    shipped = {int(step): loss for step, loss in record["shipped_run"]["loss_history"]}
    assert set(shipped) <= set(curve) and len(shipped) >= 4
    for step, loss in shipped.items():
        assert curve[step] == pytest.approx(loss, rel=0.10), (step, curve[step], loss)
    worst = max(abs(curve[step] / loss - 1) for step, loss in shipped.items())
    card = (RECORD.parent / "README.md").read_text()
    page = (Path(__file__).parents[3] / "docs" / "envs" / "pusht_data.md").read_text()
    for text in (card, page):
        assert f"passes within {math.ceil(worst * 100)}% of every" in text, worst
    assert f"same loss ({record['final_loss']:.4f})" in page
    assert f"collection {record['rerun']['collect_seconds']:.0f} s, training {record['wall_time_s']:,.0f} s" in card


def test_the_record_names_the_shipped_weights():
    record = _record()
    assert record["shipped_run"]["model_sha256"] == checkpoint_sha256("builtin:pusht")
    rerun_equal = record["rerun"]["model_sha256"] == record["shipped_run"]["model_sha256"]
    assert record["rerun"]["bit_identical_to_shipped"] is rerun_equal


@pytest.mark.slow
def test_collect_and_train_reproduce_the_shipped_loss_curve(tmp_path: Path):
    record = _record()
    settings = record["train_config"]
    check_step = settings["warmup_steps"]
    args = record["collect_command"].split()[1:]  # the recorded command, with the output path replaced
    args[args.index("--out") + 1] = str(tmp_path / "pusht_expert.zarr")
    assert main(args) == 0
    from fpg_gym.tasks.pusht.data import load_pusht_replay

    replay = load_pusht_replay(tmp_path / "pusht_expert.zarr")
    assert (replay.n_episodes, replay.n_steps) == (record["episodes"], record["steps_in_data"])
    assert main(["train", "pusht", "--data", str(tmp_path / "pusht_expert.zarr"), "--out", str(tmp_path / "run"),
                 "--steps", str(check_step), "--batch-size", str(settings["batch_size"]), "--lr", str(settings["lr"]),
                 "--warmup-steps", str(settings["warmup_steps"]), "--seed", str(settings["seed"])]) == 0
    summary = json.loads((tmp_path / "run" / "train_summary.json").read_text())
    import torch

    history = torch.load(tmp_path / "run" / "trainer_state.pt", weights_only=True, map_location="cpu")["history"]
    losses = {int(step): float(loss) for step, loss, *_ in history}
    shipped = {int(step): loss for step, loss in record["shipped_run"]["loss_history"]}
    assert losses[100] == pytest.approx(shipped[100], rel=0.10), (losses[100], shipped[100])
    reference = dict((int(step), loss) for step, loss, *_ in record["loss_history"])[check_step]
    assert summary["final_loss"] == pytest.approx(reference, rel=0.10), (summary["final_loss"], reference)
