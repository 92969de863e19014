"""``tools/choose_imagenav_checkpoint.py``: the checkpoint rule on hand-made rows, its refusals, and the committed
choice re-derived from its own rows."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]


def _row(name: str, success: float, collisions: float, seeds=(0, 1)) -> dict:
    return {"candidate": name, "candidate_sha256": name * 2, "success_rate": success, "collisions": collisions,
            "routes": ["val-0"], "repeats": 3, "seeds": list(seeds), "eval_json": f"{name}.json"}


def test_the_incumbent_stays_unless_a_candidate_is_better_on_both(load_tool):
    choose = load_tool("choose_imagenav_checkpoint").choose
    assert choose([_row("a", 0.25, 1.4), _row("b", 0.31, 0.9)])["candidate"] == "b"
    assert choose([_row("a", 0.25, 1.4), _row("b", 0.31, 1.5)])["candidate"] == "a"  # more collisions
    assert choose([_row("a", 0.25, 1.4), _row("b", 0.25, 0.5)])["candidate"] == "a"  # success not higher
    assert choose([_row("a", 0.25, 1.4), _row("b", 0.30, 1.4), _row("c", 0.30, 1.0)])["candidate"] == "b"  # tie


def test_refuses_one_eval_and_mismatched_episodes(load_tool):
    choose = load_tool("choose_imagenav_checkpoint").choose
    with pytest.raises(ValueError, match="at least one candidate"):
        choose([_row("a", 0.2, 1.0)])
    with pytest.raises(ValueError, match="seeds differ"):
        choose([_row("a", 0.2, 1.0), _row("b", 0.3, 0.5, seeds=(5, 6))])


def test_refuses_an_eval_on_the_test_suite(tmp_path, load_tool):
    path = tmp_path / "suite.json"
    path.write_text(json.dumps({"settings": {"route_set": "suite", "checkpoint": "x", "checkpoint_sha256": "y"},
                                "methods": {"nomad": {}}}))
    with pytest.raises(ValueError, match="--route-set validation"):
        load_tool("choose_imagenav_checkpoint").candidate_row(path)


def test_the_committed_choice_follows_the_rule(load_tool):
    record = json.loads((ROOT / "docs" / "results" / "imagenav_checkpoint_choice.json").read_text())
    tool = load_tool("choose_imagenav_checkpoint")
    assert record["rule"] == tool.RULE
    chosen = tool.choose(record["rows"])
    assert (chosen["candidate"], chosen["candidate_sha256"]) == (record["chosen"], record["chosen_sha256"])
    assert record["rows"][0]["train_step"] == 18000 and record["rows"][0]["episodes"] == 48
