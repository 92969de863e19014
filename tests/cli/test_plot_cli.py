"""``fpg-gym plot RESULT.json``: the bar chart of a saved table, at ``<json stem>_bars.png``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from fpg_gym.cli.main import main
from fpg_gym.cli.plot import table_kind

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "docs" / "results"
RATE = {"success_rate": 0.5, "success_rate_ci": [0.2, 0.8], "collision_rate": 0.25,
        "collision_rate_ci": [0.05, 0.7], "path_length": 1.2, "path_length_ci": [0.9, 1.5], "n": 4}
TABLES = {
    "maze2d": {"protocol": "closed_loop", "n_maps": 4, "methods": {"none": RATE, "tg": RATE}},
    "maze2d-both": [{"protocol": "open_loop", "n_maps": 4, "methods": {"none": RATE}},
                    {"protocol": "closed_loop", "n_maps": 4, "methods": {"none": RATE}}],
    "pusht": {"n_episodes": 4, "methods": {"none": {"mean_score": 0.9, "mean_score_ci": [0.8, 1.0],
                                                    "success_rate": 0.5, "success_rate_ci": [0.2, 0.8]}}},
    "sb3": {"env_id": "fpg/Maze2D-v0", "n_episodes": 4, "agents": {"random": RATE}},
    "imagenav": {"env_id": "fpg/ImageNav-v0", "routes": ["open-0-0"], "repeats": 4, "methods": {"full": {"overall": {
        "success": {"mean": 0.5, "ci": [0.2, 0.8], "kind": "rate"},
        "spl": {"mean": 0.4, "ci": [0.1, 0.7], "kind": "mean"}}}}},
}


@pytest.mark.parametrize("name", sorted(TABLES))
def test_plot_writes_json_stem_bars_png(tmp_path, capsys, name):
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(TABLES[name]))
    assert table_kind(TABLES[name]) == name.split("-")[0]
    assert main(["plot", str(path)]) == 0
    out = tmp_path / f"{name}_bars.png"
    assert capsys.readouterr().out.strip() == str(out) and out.stat().st_size > 5_000
    assert json.loads(path.read_text()) == TABLES[name]  # the JSON is not changed
    assert main(["plot", str(path), "--out", str(tmp_path / "sub" / "x.png")]) == 0
    assert (tmp_path / "sub" / "x.png").is_file()


def test_plot_refuses_other_files(tmp_path, capsys):
    other = tmp_path / "u.json"
    other.write_text(json.dumps({"auroc": {"noise": 0.5}}))
    assert main(["plot", str(other)]) == 2
    err = capsys.readouterr().err
    assert "not a table fpg-gym plot knows" in err and len(err.strip().splitlines()) == 1
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    assert main(["plot", str(bad)]) == 2
    assert "is not JSON" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        main(["plot", str(tmp_path / "missing.json")])
    assert exit_info.value.code == 2


@pytest.mark.parametrize("stem", ["pusht_eval", "imagenav_eval", "sb3_comparison_maze2d", "maze2d_closed_loop_200"])
def test_committed_tables_have_their_bar_chart(tmp_path, stem):
    """Every committed bar chart is ``<json stem>_bars.png`` of a committed table that ``plot`` redraws."""
    assert (RESULTS / f"{stem}_bars.png").is_file()
    assert main(["plot", str(RESULTS / f"{stem}.json"), "--out", str(tmp_path / "x.png")]) == 0
