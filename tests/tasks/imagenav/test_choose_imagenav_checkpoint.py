"""``tools/choose_imagenav_checkpoint.py``: the checkpoint rule on hand-made rows, its refusals, and the committed
choice re-derived from its own rows."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]


def _tool():
    spec = importlib.util.spec_from_file_location("choose_imagenav_checkpoint",
                                                  ROOT / "tools" / "choose_imagenav_checkpoint.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _row(name: str, success: float, collisions: float, seeds=(0, 1)) -> dict:
    return {"candidate": name, "candidate_sha256": name * 2, "success_rate": success, "collisions": collisions,
            "routes": ["val-0"], "repeats": 3, "seeds": list(seeds), "eval_json": f"{name}.json"}


def test_the_incumbent_stays_unless_a_candidate_is_better_on_both():
    choose = _tool().choose
    assert choose([_row("a", 0.25, 1.4), _row("b", 0.31, 0.9)])["candidate"] == "b"
    assert choose([_row("a", 0.25, 1.4), _row("b", 0.31, 1.5)])["candidate"] == "a"  # more collisions
    assert choose([_row("a", 0.25, 1.4), _row("b", 0.25, 0.5)])["candidate"] == "a"  # success not higher
    assert choose([_row("a", 0.25, 1.4), _row("b", 0.30, 1.4), _row("c", 0.30, 1.0)])["candidate"] == "b"  # tie


def test_refuses_one_eval_and_mismatched_episodes():
    choose = _tool().choose
    with pytest.raises(ValueError, match="at least one candidate"):
        choose([_row("a", 0.2, 1.0)])
    with pytest.raises(ValueError, match="seeds differ"):
        choose([_row("a", 0.2, 1.0), _row("b", 0.3, 0.5, seeds=(5, 6))])


def test_refuses_an_eval_on_the_test_suite(tmp_path):
    path = tmp_path / "suite.json"
    path.write_text(json.dumps({"settings": {"route_set": "suite", "checkpoint": "x", "checkpoint_sha256": "y"},
                                "methods": {"nomad": {}}}))
    with pytest.raises(ValueError, match="--route-set validation"):
        _tool().candidate_row(path)


def test_the_committed_choice_follows_the_rule():
    record = json.loads((ROOT / "docs" / "results" / "imagenav_checkpoint_choice.json").read_text())
    tool = _tool()
    assert record["rule"] == tool.RULE
    chosen = tool.choose(record["rows"])
    assert (chosen["candidate"], chosen["candidate_sha256"]) == (record["chosen"], record["chosen_sha256"])
    assert record["rows"][0]["train_step"] == 18000 and record["rows"][0]["episodes"] == 48
