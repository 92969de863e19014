"""The shared bar chart: units on the axes, the interval named, error bars inside the valid range."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.container import BarContainer  # noqa: E402

from fpg_gym.evaluation.plots import BarMetric, bar_data, interval_name, plot_bar_grid, plot_table_bars  # noqa: E402


def error_bars(ax) -> np.ndarray:
    """``(n, 2)`` lower and upper ends of the error bars of a panel."""
    bars = next(c for c in ax.containers if isinstance(c, BarContainer))
    segments = bars.errorbar.lines[2][0].get_segments()
    return np.array([[seg[:, 1].min(), seg[:, 1].max()] for seg in segments])


ROWS = {
    # a stored normal interval past both bounds (tables written before ci_method existed)
    "a": {"rate": 0.02, "rate_ci": [0.0, 0.1], "length": 0.05, "length_ci": [-0.2, 0.3]},
    "b": {"rate": 0.97, "rate_ci": [0.9, 1.0], "length": 1.5, "length_ci": [1.2, 1.8]},
    "c": {"rate": 0.5, "rate_ci": [0.4, 0.6]},  # no length: left out of that panel
}
METRICS = [BarMetric("rate", "rate_ci", "success rate", kind="rate"),
           BarMetric("length", "length_ci", "path length", unit="m", bounds=(0.0, None))]


def test_bar_chart_names_units_and_intervals_and_stays_in_range(tmp_path, figures):
    path = plot_table_bars(ROWS, METRICS, tmp_path / "t_bars.png", title="T", xlabel="agent")
    assert path.is_file() and path.stat().st_size > 5_000
    fig = figures[-1]
    rate_ax, length_ax = fig.axes
    assert rate_ax.get_ylabel() == "success rate" and length_ax.get_ylabel() == "path length (m)"
    assert rate_ax.get_xlabel() == "agent"
    assert "95% Wilson" in rate_ax.get_title()
    assert "95% normal, clipped to >= 0" in length_ax.get_title()  # no ci_method: what the tables used then
    rate_bars, length_bars = error_bars(rate_ax), error_bars(length_ax)
    assert len(rate_bars) == 3 and len(length_bars) == 2
    assert rate_bars.min() >= 0.0 and rate_bars.max() <= 1.0
    assert length_bars.min() >= 0.0
    np.testing.assert_allclose(length_bars, [[0.0, 0.3], [1.2, 1.8]])
    assert rate_ax.get_ylim()[0] == 0.0 and length_ax.get_ylim()[0] == 0.0


def test_ci_method_names_the_interval():
    rows = {n: {**r, "ci_method": {"rate": "wilson", "length": "t"}} for n, r in ROWS.items()}
    assert interval_name(rows, METRICS[0]) == "95% Wilson"
    assert interval_name(rows, METRICS[1]) == "95% t, clipped to >= 0"
    scores = {"a": {"s": 0.9, "s_ci": [0.8, 1.02], "ci_method": {"rate": "wilson"}}}  # s: none recorded
    assert interval_name(scores, BarMetric("s", "s_ci", "score", bounds=(0.0, 1.0))) == "95% normal, clipped to [0, 1]"
    assert interval_name(rows, ("x", "x_ci", "x")) == "95% interval"  # no row has it


def test_bar_data_clips_and_handles_missing_intervals():
    rows = {"a": {"v": 0.5, "v_ci": None}, "b": {"v": 0.2, "v_ci": [float("nan"), float("nan")]},
            "c": {"v": 0.9, "v_ci": [0.7, 1.2]}}
    data = bar_data(rows, BarMetric("v", "v_ci", "score", bounds=(0.0, 1.0)))
    assert data["names"] == ["a", "b", "c"]
    np.testing.assert_allclose(data["lo"], [0.5, 0.2, 0.7])
    np.testing.assert_allclose(data["hi"], [0.5, 0.2, 1.0])
    with pytest.raises(ValueError, match="kind"):
        BarMetric("v", "v_ci", "v", kind="median")


def test_grid_one_block_per_group_and_tuple_metrics(tmp_path, figures):
    path = plot_bar_grid([("open loop", ROWS), ("closed loop", ROWS)], METRICS, tmp_path / "g.png")
    assert path.is_file()
    assert len(figures[-1].axes) == 4
    plot_table_bars(ROWS, [("rate", "rate_ci", "rate"), *METRICS], tmp_path / "w.png", ncols=2)
    axes = figures[-1].axes
    assert len(axes) == 4 and not axes[3].axison  # 3 panels in a 2 x 2 grid, the fourth blank
    assert axes[0].get_ylabel() == "rate"
