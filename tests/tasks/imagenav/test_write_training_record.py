"""``tools/write_training_record.py``: the ``training.json`` of a shipped checkpoint, from a real (tiny) run folder
stopped part-way through its schedule, and its refusals."""

from __future__ import annotations

import json

import pytest
from test_train import config, one_thread, write_store  # noqa: F401  (one_thread: an autouse fixture)

from fpg_gym.tasks.imagenav.train import train_imagenav


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A 12-step regression run, kept every 3 steps and stopped after step 6 (the state is saved every 3 steps)."""
    root = tmp_path_factory.mktemp("record")
    store = write_store(root / "d.zarr")
    cfg = config("regression", steps=12, save_every=3, keep_every=3, log_every=3)
    train_imagenav(store, root / "run", cfg, steps=6, progress=False)  # the schedule is 12 steps, stopped at 6
    return root / "run"


def test_record_of_a_checkpoint_shipped_part_way(load_tool, run):
    record = load_tool("write_training_record").training_record(run, 6, "fpg-gym collect x", "fpg-gym train y")
    summary = json.loads((run / "checkpoints" / "step_000006" / "train_summary.json").read_text())
    assert (record["steps"], record["run_steps"]) == (6, summary["train_config"]["steps"])
    assert record["collect_command"] == "fpg-gym collect x" and record["train_command"] == "fpg-gym train y"
    assert (record["episodes"], record["frames"], record["data_seeds"]) == (2, 32, [0, 1])
    assert record["loss_history_columns"] == ["step", "loss", "action_loss", "dist_loss"]
    assert [h[0] for h in record["loss_history"]] == [3, 6]
    assert record["final_loss"] == pytest.approx(summary["final_loss"], rel=1e-5)
    assert record["final_dist_loss"] == pytest.approx(summary["final_dist_loss"], rel=1e-3)


def test_refuses_a_step_the_run_has_no_checkpoint_or_curve_for(load_tool, run, tmp_path, capsys):
    tool = load_tool("write_training_record")
    with pytest.raises(ValueError, match="is for step 6, expected 9"):
        tool.training_record(run, 9, "c", "t")
    argv = ["--run", str(run), "--step", "6", "--collect-command", "c", "--train-command", "t"]
    out = tmp_path / "training.json"
    assert tool.main([*argv, "--out", str(out)]) == 0 and json.loads(out.read_text())["steps"] == 6
    assert tool.main([*argv, "--out", str(out)]) == 2  # never overwrites a record
    assert "exists; pass --force" in capsys.readouterr().err
