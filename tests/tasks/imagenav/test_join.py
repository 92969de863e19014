"""``fpg-gym join``: ImageNav runs on consecutive repeats joined into the table of one run."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from fpg_gym.cli.main import main
from fpg_gym.tasks.imagenav.protocol import join_imagenav_tables

TABLE = Path(__file__).resolve().parents[3] / "docs" / "results" / "imagenav_eval_10repeats_guided.json"


def _piece(table: dict, first: int, repeats: int) -> dict:
    """Repeats ``first .. first + repeats - 1`` of a saved table, as a run with ``--seed-start first`` writes."""
    piece = copy.deepcopy(table)
    piece["settings"].update(seed_start=first, repeats=repeats)
    piece["repeats"] = repeats
    last = first + 1000 * (len(table["routes"]) - 1) + repeats - 1
    piece["seeds"] = [first, last]
    for row in piece["methods"].values():
        row["by_route"] = {route: {k: v[first:first + repeats] for k, v in values.items()}
                           for route, values in row["by_route"].items()}
        row["overall"] = row["by_group"] = row["by_scene"] = None  # the join recomputes them
        row["wall_time_s"], row["env_steps"] = 10.0 * repeats, 100 * repeats
    return piece


@pytest.fixture(scope="module")
def table() -> dict:
    return json.loads(TABLE.read_text())


def test_joined_pieces_are_the_single_run(table):
    joined = join_imagenav_tables([_piece(table, 0, 3), _piece(table, 3, 4), _piece(table, 7, 3)])
    assert joined["seeds"] == table["seeds"] and joined["repeats"] == table["repeats"] == 10
    assert joined["settings"] == table["settings"]
    for method, row in table["methods"].items():
        for key in ("overall", "by_group", "by_scene", "by_route"):
            assert joined["methods"][method][key] == row[key], (method, key)
        assert joined["methods"][method]["wall_time_s"] == 100.0 and joined["methods"][method]["env_steps"] == 1000
    assert [p["seed_start"] for p in joined["joined_from"]] == [0, 3, 7]


def test_join_refuses_pieces_that_are_not_consecutive_runs_of_one_table(table):
    a, b = _piece(table, 0, 3), _piece(table, 3, 3)
    with pytest.raises(ValueError, match="starts at seed_start 4; .* follow on, seed_start 3"):
        join_imagenav_tables([a, _piece(table, 4, 3)])  # a gap: repeat 3 is missing
    with pytest.raises(ValueError, match="starts at seed_start 0; .* seed_start 3"):
        join_imagenav_tables([a, a])  # the same episodes twice
    other = copy.deepcopy(b)
    other["settings"]["gamma"] = 0.3
    with pytest.raises(ValueError, match="other settings than table 0: gamma"):
        join_imagenav_tables([a, other])
    fewer = copy.deepcopy(b)
    fewer["methods"].pop("full")
    with pytest.raises(ValueError, match="holds rows"):
        join_imagenav_tables([a, fewer])
    with pytest.raises(ValueError, match="at least two tables"):
        join_imagenav_tables([a])
    with pytest.raises(ValueError, match="not an 'fpg-gym eval imagenav' table"):
        join_imagenav_tables([a, {"rows": []}])


def test_cli_join_writes_the_table_and_keeps_its_inputs(table, tmp_path, capsys):
    paths = []
    for first, repeats in ((0, 3), (3, 7)):
        paths.append(tmp_path / f"piece{first}.json")
        paths[-1].write_text(json.dumps(_piece(table, first, repeats)))
    out = tmp_path / "joined.json"
    assert main(["join", *map(str, paths), "--json", str(out)]) == 0
    joined = json.loads(out.read_text())
    assert joined["methods"]["nomad+fpg"]["overall"] == table["methods"]["nomad+fpg"]["overall"]
    assert [p["path"] for p in joined["joined_from"]] == list(map(str, paths))
    assert joined["bars"] == str(tmp_path / "joined_bars.png") and (tmp_path / "joined_bars.png").is_file()
    assert "nomad+fpg" in capsys.readouterr().out
    before = paths[0].read_text()
    assert main(["join", *map(str, paths), "--json", str(paths[0])]) == 2  # never over an input
    assert paths[0].read_text() == before
    assert "is one of the tables to join" in capsys.readouterr().err
    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    assert main(["join", str(paths[0]), str(broken), "--json", str(tmp_path / "x.json")]) == 2
    assert "broken.json is not JSON" in capsys.readouterr().err and not (tmp_path / "x.json").exists()
