"""Maze2D figures: the bar charts (units, intervals, valid range) and the trajectory figure (colour bar, legend)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.container import BarContainer  # noqa: E402

from fpg_gym.core.geometry import tsdf as compute_tsdf  # noqa: E402
from fpg_gym.tasks.maze2d.data import sample_episode  # noqa: E402
from fpg_gym.tasks.maze2d.protocol import _aggregate, plot_tables, plot_trajectories  # noqa: E402


def error_bars(ax) -> np.ndarray:
    bars = next(c for c in ax.containers if isinstance(c, BarContainer))
    return np.array([[s[:, 1].min(), s[:, 1].max()] for s in bars.errorbar.lines[2][0].get_segments()])


def records(n: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    return [{"collided": bool(rng.random() < 0.1), "success": bool(rng.random() < 0.95),
             "path_length": float(rng.exponential(0.05)), "min_clearance": 0.1} for _ in range(n)]


def table(protocol: str) -> dict:
    return {"protocol": protocol, "n_maps": 6, "methods": {m: _aggregate(records(6, i)) for i, m in
                                                          enumerate(("none", "tg", "fpg-ops+tg"))}}


def test_rows_record_wilson_and_clipped_t_intervals():
    row = _aggregate(records(6, 0))
    assert row["ci_method"] == {"collision_rate": "wilson", "success_rate": "wilson", "path_length": "t"}
    assert 0.0 == row["path_length_ci"][0] <= row["path_length"] <= row["path_length_ci"][1]  # short paths: clipped
    for key in ("collision_rate", "success_rate"):
        assert 0.0 <= row[key + "_ci"][0] <= row[key] <= row[key + "_ci"][1] <= 1.0


def test_bar_chart_one_protocol(tmp_path, figures):
    t = table("closed_loop")
    path = plot_tables(t, tmp_path / "x_bars.png")
    assert path == tmp_path / "x_bars.png" and path.is_file() and t["bars"] == str(path)
    collision, success, length = figures[-1].axes
    assert length.get_ylabel() == "path length (map units; map width = 2)"
    assert "95% Wilson" in collision.get_title() and "95% Wilson" in success.get_title()
    assert "95% t, clipped to >= 0" in length.get_title()
    assert "closed loop" in figures[-1].get_suptitle()
    for ax in (collision, success):
        bars = error_bars(ax)
        assert bars.min() >= 0.0 and bars.max() <= 1.0
    assert error_bars(length).min() >= 0.0


def test_bar_chart_both_protocols_in_one_figure(tmp_path, figures):
    tables = [table("open_loop"), table("closed_loop")]
    path = plot_tables(tables, tmp_path / "both_bars.png")
    assert path.is_file() and sorted(p.name for p in tmp_path.iterdir()) == ["both_bars.png"]
    assert [t["bars"] for t in tables] == [str(path)] * 2
    assert len(figures[-1].axes) == 6
    labels = [t.get_text() for ax in figures[-1].axes for t in ax.texts]
    assert any("open loop" in s for s in labels) and any("closed loop" in s for s in labels)


def test_trajectory_figure_has_a_tsdf_colour_bar_and_a_legend(tmp_path, figures):
    episodes = [sample_episode(s, horizon=8, size=32) for s in (1_000_000, 1_000_001)]
    tsdfs = [compute_tsdf(ep["map"].astype(bool)) for ep in episodes]
    rng = np.random.default_rng(0)
    plans = {m: [{"plan": ep["trajectory"], "candidates": ep["trajectory"] + 0.02 * rng.normal(size=(3, 8, 2))}
                 for ep in episodes] for m in ("none", "tg")}
    artefacts = {"episodes": episodes, "tsdfs": tsdfs, "plans": plans, "map_seeds": [1_000_000, 1_000_001]}
    path = plot_trajectories(tmp_path / "traj.png", artefacts, ("none", "tg"), n_maps=2)
    assert path.is_file()
    fig = figures[-1]
    colour_bars = [ax for ax in fig.axes if "TSDF" in ax.get_ylabel()]
    assert len(colour_bars) == 1 and "map units" in colour_bars[0].get_ylabel()
    legend = {t.get_text() for t in fig.legends[0].get_texts()}
    assert {"sampled candidates", "start", "goal", "obstacle"} <= legend
    assert any("collision-free" in s for s in legend) and any("collides" in s for s in legend)
    assert {ax.get_ylabel() for ax in fig.axes[:4]} >= {"map 1000000", "map 1000001"}
