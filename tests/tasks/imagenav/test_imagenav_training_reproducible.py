"""The shipped ImageNav checkpoints' training reproduces: ``fpg-gym collect imagenav`` then ``fpg-gym train
imagenav`` with the settings recorded in ``policies/builtin/imagenav*/training.json`` give the shipped runs' loss
curves.

A small budget (the warm-up steps, during which the learning rate does not depend on the run's total steps); the
loss logged at the end must be within 10% of the shipped run's at that step. Both records collect with the same
command but, possibly, for the number of episodes (both are 2,400 now: ``builtin:imagenav`` v5 and
``builtin:imagenav_vint`` v3). Episode ``i`` of a collection depends only on ``i`` (its seed), so the first
``PREFIX_EPISODES`` episodes of a store are a store of their own. The test collects that prefix only (collecting
2,400 episodes took 20 to 45 minutes on the 2-core machines, most of the CI budget), and checks each record on
it; a record of no more episodes than the prefix is checked on its full data. Slow (about 7 minutes on 2 cores:
collecting the 600 episodes with images is most of it).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fpg_gym.cli.main import main
from fpg_gym.policies.loading import builtin_path

NAMES = ("imagenav", "imagenav_vint")
#: the episodes the slow test collects: a prefix of every record's data
PREFIX_EPISODES = 600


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


def _collect_args(record: dict) -> list[str]:
    """The recorded collection command without ``fpg-gym``, ``--episodes N`` and ``--out PATH``."""
    args = record["collect_command"].split()[1:]
    for flag in ("--episodes", "--out"):
        at = args.index(flag)
        del args[at:at + 2]
    return args


def test_the_two_records_collect_with_one_command_but_the_episode_count():
    records = [_record(name) for name in NAMES]
    assert _collect_args(records[0]) == _collect_args(records[1])
    for record in records:
        args = record["collect_command"].split()
        assert int(args[args.index("--episodes") + 1]) == record["episodes"]
        assert args[args.index("--seed-start") + 1] == "0"


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> tuple[Path, int]:
    """The first ``PREFIX_EPISODES`` episodes (or all, for a smaller record), collected with the records' command
    (the episode count and the output path replaced), and their count."""
    record = min((_record(name) for name in NAMES), key=lambda r: r["episodes"])
    episodes = min(PREFIX_EPISODES, record["episodes"])
    out = tmp_path_factory.mktemp("imagenav") / "imagenav_suite.zarr"
    args = record["collect_command"].split()[1:]
    args[args.index("--out") + 1] = str(out)
    args[args.index("--episodes") + 1] = str(episodes)
    assert main(args) == 0
    return out, episodes


def _recipe_args(settings: dict) -> list[str]:
    """The recorded recipe's options that change the loss at the warm-up steps: goal masking, the U-Net's output."""
    args = []
    if settings.get("goal_mask_prob") is not None:
        args += ["--goal-mask-prob", str(settings["goal_mask_prob"])]
    if "prediction" in settings.get("policy", {}):
        args += ["--prediction", settings["policy"]["prediction"]]
    return args


def test_the_recipe_args_carry_the_shipped_recipe():
    """``builtin:imagenav`` (v5) never hides the goal and predicts the clean chunk: the slow test trains that way."""
    args = _recipe_args(_record("imagenav")["train_config"])
    assert args == ["--goal-mask-prob", "0.0", "--prediction", "sample"]
    assert _recipe_args(_record("imagenav_vint")["train_config"]) == []
    assert all(arg in _record("imagenav")["train_command"] for arg in ("--goal-mask-prob 0", "--prediction sample"))


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_collect_and_train_reproduce_the_shipped_loss_curve(store: tuple[Path, int], tmp_path: Path, name: str):
    store, episodes = store
    record = _record(name)
    settings = record["train_config"]
    check_step = settings["warmup_steps"]
    assert main(["train", "imagenav", "--kind", settings["kind"], "--data", str(store), "--out", str(tmp_path / "run"),
                 "--steps", str(check_step), "--batch-size", str(settings["batch_size"]), "--lr", str(settings["lr"]),
                 "--warmup-steps", str(settings["warmup_steps"]), "--seed", str(settings["seed"]),
                 "--target-windows", settings["target_windows"], *_recipe_args(settings)]) == 0
    summary = json.loads((tmp_path / "run" / "train_summary.json").read_text())
    assert summary["episodes"] == episodes <= record["episodes"]
    if episodes == record["episodes"]:  # the full recorded data
        assert summary["frames"] == record["frames"] and summary["window_frames"] == record["window_frames"]
    reference = dict((int(step), loss) for step, loss, *_ in record["loss_history"])[check_step]
    assert summary["final_loss"] == pytest.approx(reference, rel=0.10), (summary["final_loss"], reference)
