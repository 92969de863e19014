"""The PushT bar chart: the score's unit and range, the intervals named, error bars inside [0, 1]."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.container import BarContainer  # noqa: E402

from fpg_gym.tasks.pusht.protocol import plot_pusht_bars  # noqa: E402


def test_pusht_bar_chart(tmp_path, monkeypatch):
    figures, real_close = [], plt.close
    monkeypatch.setattr(plt, "close", lambda fig=None: figures.append(fig))  # keep the figures to inspect them
    table = {"n_episodes": 50, "methods": {
        # as in docs/results/pusht_eval.json: a normal interval of the score past 1 (written before ci_method)
        "none": {"mean_score": 0.968, "mean_score_ci": [0.926, 1.009], "success_rate": 0.76,
                 "success_rate_ci": [0.626, 0.857]},
        "fpg": {"mean_score": 0.2, "mean_score_ci": [-0.05, 0.45], "success_rate": 0.0,
                "success_rate_ci": [0.0, 0.07]},
    }}
    path = plot_pusht_bars(table, tmp_path / "pusht_eval_bars.png")
    assert path.is_file()
    score, success = figures[-1].axes
    assert "coverage / 0.95" in score.get_ylabel() and success.get_ylabel() == "success rate"
    assert "95% normal, clipped to [0, 1]" in score.get_title() and "95% Wilson" in success.get_title()
    for ax in (score, success):
        bars = next(c for c in ax.containers if isinstance(c, BarContainer))
        ends = np.array([[s[:, 1].min(), s[:, 1].max()] for s in bars.errorbar.lines[2][0].get_segments()])
        assert ends.min() >= 0.0 and ends.max() <= 1.0
    np.testing.assert_allclose(ends[:, 0], [0.626, 0.0])
    rows = {m: {**r, "ci_method": {"mean_score": "t", "success_rate": "wilson"}} for m, r in table["methods"].items()}
    plot_pusht_bars({**table, "methods": rows}, tmp_path / "b.png")
    assert "95% t, clipped to [0, 1]" in figures[-1].axes[0].get_title()
    for fig in figures:
        real_close(fig)
