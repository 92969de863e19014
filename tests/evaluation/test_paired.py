"""Paired differences of two route-suite rows: per-episode and route-clustered Student-t intervals."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.stats import t as student_t

from fpg_gym.cli.compare import compare_rows, format_comparison
from fpg_gym.cli.main import main
from fpg_gym.evaluation.paired import paired_difference, row_by_route


def _rows(seed: int = 0, routes: int = 6, repeats: int = 4):
    rng = np.random.default_rng(seed)
    first, second = {}, {}
    for r in range(routes):
        difficulty = rng.normal()
        first[f"route-{r}"] = {"success": [bool(s) for s in rng.random(repeats) < 0.6],
                               "collisions": (difficulty + rng.normal(size=repeats)).tolist()}
        second[f"route-{r}"] = {"success": [bool(s) for s in rng.random(repeats) < 0.4],
                                "collisions": (difficulty + 0.5 + rng.normal(size=repeats)).tolist()}
    return first, second


def _t_half(values: np.ndarray) -> float:
    return float(student_t.ppf(0.975, len(values) - 1) * values.std(ddof=1) / np.sqrt(len(values)))


@pytest.mark.parametrize("metric", ["success", "collisions"])
def test_both_intervals_match_a_direct_computation(metric):
    first, second = _rows()
    diffs = np.array([np.asarray(first[r][metric], float) - np.asarray(second[r][metric], float) for r in first])
    ep = paired_difference(first, second, metric, by="episode")
    rt = paired_difference(first, second, metric, by="route")
    assert ep.mean == pytest.approx(diffs.mean()) and rt.mean == pytest.approx(diffs.mean())
    flat, means = diffs.ravel(), diffs.mean(axis=1)
    assert ep.ci == pytest.approx((flat.mean() - _t_half(flat), flat.mean() + _t_half(flat)))
    assert rt.ci == pytest.approx((means.mean() - _t_half(means), means.mean() + _t_half(means)))
    assert (ep.units, ep.episodes, ep.routes) == (24, 24, 6) and (rt.units, rt.routes) == (6, 6)


def test_route_order_does_not_matter():
    first, second = _rows()
    shuffled = dict(reversed(list(second.items())))
    assert paired_difference(first, second, "collisions") == paired_difference(first, shuffled, "collisions")


def test_identical_repeats_per_route_widen_only_the_clustered_interval():
    """Repeating every route's episodes 10 times narrows the per-episode interval, not the per-route one:
    identical repeats hold no new information about new routes."""
    first, second = _rows(repeats=1, routes=8)
    ten = [{r: {m: v * 10 for m, v in row[r].items()} for r in row} for row in (first, second)]
    ep1, ep10 = (paired_difference(*rows, "collisions", by="episode") for rows in ((first, second), ten))
    rt1, rt10 = (paired_difference(*rows, "collisions", by="route") for rows in ((first, second), ten))
    assert rt10.ci == pytest.approx(rt1.ci) and rt10.mean == pytest.approx(rt1.mean)
    assert ep10.ci[1] - ep10.ci[0] < 0.4 * (ep1.ci[1] - ep1.ci[0])


@pytest.mark.parametrize(("change", "message"), [
    (lambda a, b: b.pop("route-0"), "same routes"),
    (lambda a, b: b["route-1"]["collisions"].pop(), "same episodes"),
    (lambda a, b: b["route-1"].pop("collisions"), "no metric 'collisions'"),
    (lambda a, b: (a["route-2"]["collisions"].pop(), b["route-2"]["collisions"].pop()), "same number of repeats"),
    (lambda a, b: a["route-3"]["collisions"].__setitem__(0, float("nan")), "NaN or inf"),
])
def test_mismatched_rows_are_refused(change, message):
    first, second = _rows()
    change(first, second)
    with pytest.raises(ValueError, match=message):
        paired_difference(first, second, "collisions")


def test_bad_by_and_too_few_units_are_refused():
    first, second = _rows(routes=1)
    with pytest.raises(ValueError, match="by must be one of episode, route"):
        paired_difference(first, second, "collisions", by="scene")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="at least two routes"):
        paired_difference(first, second, "collisions", by="route")
    assert paired_difference(first, second, "collisions", by="episode").units == 4


def _eval_table(rows: dict, seeds=(0, 5003)) -> dict:
    return {"env_id": "fpg/ImageNav-v0", "route_suite": "v0", "seeds": list(seeds),
            "methods": {name: {"by_route": by_route} for name, by_route in rows.items()}}


def _study_table(rows: list[tuple[str, float | None, dict]]) -> dict:
    return {"study": "guidance", "env": "imagenav", "seeds": [0, 5003],
            "rows": [{"method": m, "gamma": g, "by_route": b} for m, g, b in rows]}


def test_row_by_route_reads_eval_tables_and_studies():
    first, second = _rows()
    assert row_by_route(_eval_table({"nomad": first, "vint": second}), "vint") is second
    study = _study_table([("none", None, first), ("tg", 0.1, second), ("tg", 0.3, first)])
    assert row_by_route(study, "none") is first and row_by_route(study, "tg@0.1") is second
    with pytest.raises(ValueError, match=r"add @gamma \(rows: none, tg@0.1, tg@0.3\)"):
        row_by_route(study, "tg")
    with pytest.raises(ValueError, match="no row 'tg@0.5'"):
        row_by_route(study, "tg@0.5")
    with pytest.raises(ValueError, match="no row 'full' in this table"):
        row_by_route(_eval_table({"nomad": first}), "full")
    with pytest.raises(ValueError, match="keeps no per-episode values"):
        row_by_route({"methods": {"nomad": {"overall": {}}}}, "nomad")


def test_compare_command_prints_and_writes_both_intervals(tmp_path, capsys):
    first, second = _rows()
    path = tmp_path / "eval.json"
    path.write_text(json.dumps(_eval_table({"nomad+fpg": first, "nomad": second})))
    out = tmp_path / "cmp" / "nomad_fpg.json"
    assert main(["compare", f"{path}:nomad+fpg", f"{path}:nomad", "--metrics", "collisions",
                 "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    saved = json.loads(out.read_text())
    route = paired_difference(first, second, "collisions", by="route")
    assert saved["metrics"]["collisions"]["route"]["ci"] == pytest.approx(list(route.ci))
    assert (saved["episodes"], saved["routes"]) == (24, 6)
    assert f"[{route.ci[0]:+.3f}, {route.ci[1]:+.3f}]" in printed
    assert printed.startswith("nomad+fpg - nomad: 24 paired episodes on 6 routes")
    assert format_comparison(saved) in printed


def test_compare_command_refuses_different_episodes_and_bad_specs(tmp_path, capsys):
    first, second = _rows()
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps(_eval_table({"nomad": first})))
    b.write_text(json.dumps(_eval_table({"nomad": second}, seeds=(0, 5009))))
    assert main(["compare", f"{a}:nomad", f"{b}:nomad"]) == 2
    assert "ran different episodes: seeds [0, 5003]" in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:
        main(["compare", str(a), f"{b}:nomad"])
    assert stop.value.code == 2 and "expected PATH.json:ROW" in capsys.readouterr().err
    with pytest.raises(ValueError, match="at least one metric"):
        compare_rows((str(a), "nomad"), (str(a), "nomad"), [])


def test_first_repeats_pairs_a_longer_run_with_a_shorter_one(tmp_path, capsys):
    from fpg_gym.evaluation.paired import first_repeats

    first, second = _rows(repeats=4)
    three = first_repeats(second, 3)
    assert all(v["collisions"] == second[r]["collisions"][:3] for r, v in three.items())
    with pytest.raises(ValueError, match="fewer than 5 episodes"):
        first_repeats(second, 5)
    with pytest.raises(ValueError, match="integer >= 1"):
        first_repeats(second, 0)
    long, short = tmp_path / "long.json", tmp_path / "short.json"
    long.write_text(json.dumps(_eval_table({"nomad": first}, seeds=(0, 5003))))
    short.write_text(json.dumps(_eval_table({"nomad": three}, seeds=(0, 5002))))
    assert main(["compare", f"{long}:nomad", f"{short}:nomad"]) == 2  # different seed ranges
    assert "ran different episodes" in capsys.readouterr().err
    assert main(["compare", f"{long}:nomad", f"{short}:nomad", "--first-repeats", "3", "--metrics", "collisions",
                 "--json", str(tmp_path / "c.json")]) == 0
    saved = json.loads((tmp_path / "c.json").read_text())
    expected = paired_difference(first_repeats(first, 3), three, "collisions", by="route")
    assert saved["first_repeats"] == 3 and saved["episodes"] == 18
    assert saved["metrics"]["collisions"]["route"]["ci"] == pytest.approx(list(expected.ci))
    other = tmp_path / "other.json"
    other.write_text(json.dumps(_eval_table({"nomad": three}, seeds=(7, 5009))))
    assert main(["compare", f"{long}:nomad", f"{other}:nomad", "--first-repeats", "3"]) == 2  # another seed start
