"""Plots written next to every evaluation table: bar charts with 95 % intervals."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["plot_table_bars"]


def plot_table_bars(rows: Mapping[str, Mapping[str, Any]], metrics: Sequence[tuple[str, str, str]],
                    path: str | Path, title: str = "") -> Path:
    """One panel per metric, one bar per row (method or agent), with its interval as an error bar.

    Args:
        rows: ``{row_name: {value_key: float, ci_key: [lo, hi], ...}}`` (an ``eval`` table's
            ``"methods"`` dict).
        metrics: ``(value_key, ci_key, label)`` per panel; rows lacking a key are skipped.
        path: PNG to write.
        title: figure title.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.6 * len(metrics), 3.2), squeeze=False)
    for ax, (key, ci_key, label) in zip(axes[0], metrics, strict=True):
        names = [n for n, r in rows.items() if key in r]
        values = np.array([rows[n][key] for n in names], dtype=float)
        cis = np.array([rows[n].get(ci_key, [np.nan, np.nan]) for n in names], dtype=float).reshape(-1, 2)
        err = np.stack([values - cis[:, 0], cis[:, 1] - values])
        err = np.where(np.isfinite(err), np.clip(err, 0, None), 0.0)
        ax.bar(range(len(names)), values, yerr=err, capsize=4, color="#4C72B0")
        ax.set_xticks(range(len(names)), names, rotation=30, ha="right", fontsize=8)
        ax.set_title(label, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
