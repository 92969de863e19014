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


@pytest.mark.parametrize("name", sorted(p.name for p in (ROOT / "docs" / "results").glob("imagenav_*choice*.json")))
def test_the_committed_choices_follow_the_rule(load_tool, name):
    record = json.loads((ROOT / "docs" / "results" / name).read_text())
    tool = load_tool("choose_imagenav_checkpoint")
    assert record["rule"] == tool.RULE
    chosen = tool.choose(record["rows"])
    assert (chosen["candidate"], chosen["candidate_sha256"]) == (record["chosen"], record["chosen_sha256"])
    assert chosen.get("sampler") == record.get("chosen_sampler")
    assert all(row["episodes"] == 48 for row in record["rows"])


def test_the_first_choice_compared_steps_18000_and_24000():
    record = json.loads((ROOT / "docs" / "results" / "imagenav_checkpoint_choice.json").read_text())
    assert [row["train_step"] for row in record["rows"]] == [18000, 24000]


def _eval_json(path: Path, method: str, checkpoint: str, success: float, collisions: float,
               sampler_overrides: dict | None = None) -> Path:
    """A minimal ``fpg-gym eval imagenav`` JSON with one ``method`` row on the validation routes."""
    key = "checkpoint" if method == "nomad" else "regression_checkpoint"
    overall = {"success": {"mean": success, "ci": [0.0, 1.0], "n": 48},
               "collisions": {"mean": collisions, "ci": [0.0, 2.0], "n": 48}}
    path.write_text(json.dumps({
        "settings": {"route_set": "validation", key: checkpoint, f"{key}_sha256": checkpoint[::-1],
                     "scheduler": "ddim", "num_inference_steps": 4, "sampler_overrides": sampler_overrides or {}},
        "methods": {method: {"overall": overall}}, "routes": ["val-0"], "repeats": 3, "seeds": [0, 1]}))
    return path


def test_method_vint_chooses_the_regression_checkpoint(tmp_path, load_tool):
    tool = load_tool("choose_imagenav_checkpoint")
    evals = [_eval_json(tmp_path / "v2.json", "vint", "builtin:imagenav_vint", 0.25, 0.7),
             _eval_json(tmp_path / "s3.json", "vint", "vint_v3/checkpoints/step_003000", 0.40, 0.5),
             _eval_json(tmp_path / "s6.json", "vint", "vint_v3/checkpoints/step_006000", 0.45, 0.9)]
    out = tmp_path / "choice.json"
    assert tool.main(["--method", "vint", "--json", str(out), *map(str, evals)]) == 0
    record = json.loads(out.read_text())
    assert record["method"] == "vint" and record["chosen"] == "vint_v3/checkpoints/step_003000"
    assert record["chosen_sha256"] == "vint_v3/checkpoints/step_003000"[::-1]
    assert [row["train_step"] for row in record["rows"]] == [None, 3000, 6000]
    with pytest.raises(ValueError, match="expected a 'nomad' row"):  # the default method reads the nomad row
        tool.candidate_row(evals[0])
    with pytest.raises(ValueError, match="method must be one of"):
        tool.candidate_row(evals[0], "expert")
    with pytest.raises(SystemExit):  # no silent overwrite
        tool.main(["--method", "vint", "--json", str(out), *map(str, evals)])


def test_the_incumbent_may_come_from_an_earlier_choice(tmp_path, load_tool):
    tool = load_tool("choose_imagenav_checkpoint")
    first = [_eval_json(tmp_path / "old.json", "nomad", "old", 0.25, 1.0),
             _eval_json(tmp_path / "mid.json", "nomad", "mid", 0.30, 0.9)]
    earlier = tmp_path / "choice_a.json"
    assert tool.main(["--json", str(earlier), *map(str, first)]) == 0  # "mid" is chosen, so it is the incumbent now
    worse = _eval_json(tmp_path / "new.json", "nomad", "new", 0.50, 1.2)  # more success, but more collisions
    out = tmp_path / "choice_b.json"
    assert tool.main(["--incumbent-from", str(earlier), "--json", str(out), str(worse)]) == 0
    record = json.loads(out.read_text())
    assert [row["candidate"] for row in record["rows"]] == ["mid", "new"] and record["chosen"] == "mid"
    assert record["rows"][0]["from_choice_json"] == "choice_a.json" and "from_choice_json" not in record["rows"][1]
    better = _eval_json(tmp_path / "better.json", "nomad", "better", 0.50, 0.5)
    assert tool.main(["--incumbent-from", str(earlier), "--json", str(tmp_path / "c.json"), str(better)]) == 0
    assert json.loads((tmp_path / "c.json").read_text())["chosen"] == "better"
    with pytest.raises(ValueError, match="expected a choice by the 'vint' row"):
        tool.incumbent_row(earlier, "vint")


def test_a_candidate_is_a_checkpoint_with_its_sampler(tmp_path, load_tool):
    """Two samplers of one checkpoint: the rule chooses between them, and a later choice takes the chosen one's row
    as its incumbent (not the other row with the same sha256)."""
    tool = load_tool("choose_imagenav_checkpoint")
    evals = [_eval_json(tmp_path / "leading.json", "nomad", "v5", 0.50, 1.0),
             _eval_json(tmp_path / "trailing.json", "nomad", "v5", 0.60, 0.8, {"timestep_spacing": "trailing"})]
    out = tmp_path / "choice.json"
    assert tool.main(["--json", str(out), *map(str, evals)]) == 0
    record = json.loads(out.read_text())
    assert record["chosen_sampler"] == {"scheduler": "ddim", "num_inference_steps": 4, "timestep_spacing": "trailing"}
    # an eval that recorded no spacing ran diffusers' default
    assert record["rows"][0]["sampler"] == {**record["chosen_sampler"], "timestep_spacing": "leading"}
    assert tool.incumbent_row(out, "nomad")["eval_json"] == "trailing.json"


def test_the_latest_choice_names_the_shipped_incumbent(load_tool):
    """The v5 choice chose the checkpoint shipped as ``builtin:imagenav``: its chosen row is the shipped one, so a
    later probe takes the incumbent from it (``--incumbent-from``); the v3 choice's chosen row (v2) is not any more."""
    from fpg_gym.policies import checkpoint_sha256

    tool = load_tool("choose_imagenav_checkpoint")
    results = ROOT / "docs" / "results"
    row = tool.incumbent_row(results / "imagenav_checkpoint_choice_v5.json", "nomad")
    assert row["candidate_sha256"] == checkpoint_sha256("builtin:imagenav") and row["episodes"] == 48
    assert row["candidate"].endswith("nomad_v5/checkpoints/step_012000")
    earlier = tool.incumbent_row(results / "imagenav_checkpoint_choice_v3.json", "nomad")
    assert earlier["candidate_sha256"] != row["candidate_sha256"]


def test_rows_say_where_the_collisions_are(tmp_path, load_tool):
    """With the eval's episodes, a row counts episodes with a collision and those ended at the env's cap."""
    tool = load_tool("choose_imagenav_checkpoint")
    assert tool.env_collision_cap() == 10
    by_route = {"val-1": {"collisions": [0.0, 10.0]}, "val-0": {"collisions": [1.0, 0.0, 12.0, 2.0]}}
    assert tool.collision_structure(by_route, 10) == {
        "collision_cap": 10, "collision_episodes": 4 / 6, "capped_episodes": 2 / 6, "collisions_in_capped": 22 / 25}
    assert tool.collision_structure({"val-0": {"collisions": [0.0]}}, 10)["collisions_in_capped"] == 0.0
    with pytest.raises(ValueError, match="at least one episode"):
        tool.collision_structure({}, 10)
    path = _eval_json(tmp_path / "e.json", "nomad", "x", 0.5, 2.0)
    assert "capped_episodes" not in tool.candidate_row(path)  # an eval without its episodes: no such keys
    table = json.loads(path.read_text())
    table["methods"]["nomad"]["by_route"] = by_route
    path.write_text(json.dumps(table))
    assert tool.candidate_row(path)["capped_episodes"] == 2 / 6
