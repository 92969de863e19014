"""The command line's collect / train / eval paths for PushT, end to end on tiny settings."""

from __future__ import annotations

import json

from fpg_gym.cli.main import main


def test_collect_train_pusht_cli(tmp_path, capsys):
    store = tmp_path / "pusht.zarr"
    assert main(["collect", "pusht", "--episodes", "1", "--out", str(store), "--seed-start", "0"]) == 0
    assert (store / "meta" / "episode_ends").exists()
    capsys.readouterr()
    run = tmp_path / "run"
    assert main(["train", "pusht", "--data", str(store), "--out", str(run), "--steps", "3", "--batch-size", "4"]) == 0
    assert (run / "config.json").is_file() and (run / "model.safetensors").is_file()
    assert main(["eval", "pusht", "--policy", str(run), "--episodes", "2", "--num-envs", "2", "--steps", "2",
                 "--methods", "none", "--json", str(tmp_path / "t.json")]) == 0
    table = json.loads((tmp_path / "t.json").read_text())
    assert table["n_episodes"] == 2 and set(table["methods"]) == {"none"}
    assert (tmp_path / "pusht_scores.png").is_file()


def test_cli_reports_bad_input(capsys):
    assert main(["eval", "pusht", "--policy", "builtin:nope", "--episodes", "1"]) == 2
    assert "unknown builtin checkpoint" in capsys.readouterr().err
