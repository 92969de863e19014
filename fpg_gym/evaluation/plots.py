"""Plots written next to every evaluation table: bar charts with 95 % intervals.

Every panel names its quantity and unit on the y axis and its interval in the title: the method a row records
under ``ci_method`` (:data:`fpg_gym.core.stats.CI_METHODS`: Wilson for rates, Student-t clipped to the valid
range for bounded means), or for a table written before ``ci_method`` existed what the tables used then
(Wilson for rates, normal for means). Bars and error bars never leave the quantity's range (``[0, 1]`` for
rates, ``>= 0`` for lengths and counts): an interval stored past it is clipped, and the title says so.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fpg_gym.core.stats import CI_METHODS

__all__ = ["BarMetric", "bar_data", "interval_name", "plot_bar_grid", "plot_table_bars"]

_BLUE = "#4C72B0"


@dataclass(frozen=True)
class BarMetric:
    """One panel: the value and interval keys of a row, the quantity's name, unit, kind and valid range.

    ``kind`` is ``"rate"`` (a proportion; its range is ``[0, 1]`` whatever ``bounds`` says) or ``"mean"``.
    ``bounds`` is ``(lower, upper)`` of a mean's range, None for an open side (``(0, None)`` for lengths and
    counts, ``(0, 1)`` for scores and SPL).
    """

    key: str
    ci_key: str
    label: str
    unit: str = ""
    kind: str = "mean"
    bounds: tuple[float | None, float | None] = (None, None)

    def __post_init__(self) -> None:
        if self.kind not in ("rate", "mean"):
            raise ValueError(f"kind must be 'rate' or 'mean', got {self.kind!r}")

    @property
    def range(self) -> tuple[float | None, float | None]:
        return (0.0, 1.0) if self.kind == "rate" else self.bounds

    @property
    def ylabel(self) -> str:
        return f"{self.label} ({self.unit})" if self.unit else self.label


def _as_metric(metric: BarMetric | Sequence[str]) -> BarMetric:
    if isinstance(metric, BarMetric):
        return metric
    key, ci_key, label = metric
    return BarMetric(key, ci_key, label)


def _ci_method(row: Mapping[str, Any], metric: BarMetric) -> str:
    methods = row.get("ci_method")
    if isinstance(methods, Mapping) and metric.key in methods:
        return str(methods[metric.key])
    if isinstance(methods, str):
        return methods
    return "wilson" if metric.kind == "rate" else "normal"


def _range_text(lo: float | None, hi: float | None) -> str:
    if lo is not None and hi is not None:
        return f"[{lo:g}, {hi:g}]"
    return f">= {lo:g}" if lo is not None else f"<= {hi:g}"


def interval_name(rows: Mapping[str, Mapping[str, Any]], metric: BarMetric | Sequence[str]) -> str:
    """How the error bars of ``metric``'s panel were computed, e.g. ``"95% Wilson"``, ``"95% t, clipped to >= 0"``."""
    metric = _as_metric(metric)
    methods = sorted({_ci_method(r, metric) for r in rows.values() if metric.key in r})
    names = " / ".join(CI_METHODS.get(m, m) for m in methods) or "95% interval"
    lo, hi = metric.range
    if (lo is not None or hi is not None) and any(m != "wilson" for m in methods):
        names += f", clipped to {_range_text(lo, hi)}"
    return names


def bar_data(rows: Mapping[str, Mapping[str, Any]], metric: BarMetric | Sequence[str]) -> dict[str, Any]:
    """The bars of one panel: ``names``, ``values`` and interval ends ``lo``, ``hi``, clipped to the metric's range.

    Rows lacking the value are left out; a missing or undefined (NaN / null) interval is ``lo = hi = value``.
    """
    metric = _as_metric(metric)
    names = [n for n, r in rows.items() if metric.key in r and r[metric.key] is not None]
    values = np.array([rows[n][metric.key] for n in names], dtype=float)
    cis = np.array([[np.nan, np.nan] if rows[n].get(metric.ci_key) is None else rows[n][metric.ci_key]
                    for n in names], dtype=float).reshape(-1, 2)
    lo_bound, hi_bound = metric.range
    lo = np.where(np.isfinite(cis[:, 0]), np.minimum(cis[:, 0], values), values)
    hi = np.where(np.isfinite(cis[:, 1]), np.maximum(cis[:, 1], values), values)
    if lo_bound is not None:
        values, lo, hi = (np.maximum(a, lo_bound) for a in (values, lo, hi))
    if hi_bound is not None:
        values, lo, hi = (np.minimum(a, hi_bound) for a in (values, lo, hi))
    return {"names": names, "values": values, "lo": lo, "hi": hi}


def _draw_panel(ax: Any, rows: Mapping[str, Mapping[str, Any]], metric: BarMetric, xlabel: str) -> None:
    data = bar_data(rows, metric)
    values = data["values"]
    err = np.stack([values - data["lo"], data["hi"] - values])
    x = np.arange(len(values))
    ax.bar(x, values, yerr=err, capsize=4, color=_BLUE, error_kw={"elinewidth": 1.2})
    ax.set_xticks(x, data["names"], rotation=30, ha="right", fontsize=8)
    ax.set_title(f"{metric.label}\nerror bars: {interval_name(rows, metric)}", fontsize=9)
    ax.set_ylabel(metric.ylabel, fontsize=9)
    if xlabel:
        ax.set_xlabel(xlabel, fontsize=9)
    ax.tick_params(axis="y", labelsize=8)
    lo_bound, hi_bound = metric.range
    finite = data["hi"][np.isfinite(data["hi"])]
    if lo_bound == 0 and hi_bound == 1:  # a rate or score: the whole range, room above 1 for the labels
        top = 1.0
        ax.set_yticks(np.linspace(0, 1, 6))
    else:
        top = float(finite.max()) if finite.size and finite.max() > 0 else 1.0
    ax.set_ylim(lo_bound if lo_bound is not None else min(0.0, float(np.nanmin(data["lo"], initial=0.0))),
                top * 1.12)
    for xi, v, h in zip(x, values, data["hi"], strict=True):  # the value above each bar
        if np.isfinite(v):
            ax.text(xi, h + 0.015 * top, f"{v:.2f}", ha="center", va="bottom", fontsize=7)
    ax.grid(axis="y", alpha=0.3)


def plot_bar_grid(groups: Sequence[tuple[str, Mapping[str, Mapping[str, Any]]]],
                  metrics: Sequence[BarMetric | Sequence[str]], path: str | Path, title: str = "",
                  xlabel: str = "method", ncols: int | None = None) -> Path:
    """One block of panels per ``(group_title, rows)`` group (e.g. per protocol), one panel per metric, one bar per row.

    Args:
        groups: ``[(group_title, {row_name: {value_key: float, ci_key: [lo, hi], "ci_method": {...}}})]``.
        metrics: :class:`BarMetric` per panel (or ``(value_key, ci_key, label)``: a unitless unbounded mean).
        path: PNG to write.
        title: figure title.
        xlabel: what a bar is (``"method"``, ``"agent"``).
        ncols: panels per figure row (default: all metrics of a group in one row).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = [_as_metric(m) for m in metrics]
    ncols = min(ncols or len(metrics), len(metrics))
    per_group = -(-len(metrics) // ncols)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    n_bars = max([len(rows) for _, rows in groups] + [1])
    width = max(3.6, 1.2 + 0.42 * n_bars)
    fig, axes = plt.subplots(len(groups) * per_group, ncols, figsize=(width * ncols, 3.9 * len(groups) * per_group),
                             squeeze=False)
    for g, (group_title, rows) in enumerate(groups):
        block = axes[g * per_group:(g + 1) * per_group].reshape(-1)
        for ax, metric in zip(block, metrics, strict=False):
            _draw_panel(ax, rows, metric, xlabel)
        for ax in block[len(metrics):]:
            ax.axis("off")
        if group_title:
            block[0].annotate(group_title, xy=(0, 0.5), xycoords="axes fraction", xytext=(-52, 0),
                              textcoords="offset points", rotation=90, ha="right", va="center", fontsize=10,
                              fontweight="bold")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_table_bars(rows: Mapping[str, Mapping[str, Any]], metrics: Sequence[BarMetric | Sequence[str]],
                    path: str | Path, title: str = "", xlabel: str = "method", ncols: int | None = None) -> Path:
    """One panel per metric, one bar per row (method or agent), with its interval as an error bar.

    Args:
        rows: ``{row_name: {value_key: float, ci_key: [lo, hi], ...}}`` (an ``eval`` table's ``"methods"`` dict);
            ``"ci_method": {value_key: "wilson" | "t" | "normal"}`` names the intervals.
        metrics: :class:`BarMetric` per panel (or ``(value_key, ci_key, label)``); rows lacking a key are skipped.
        path: PNG to write.
        title: figure title.
        xlabel: what a bar is.
        ncols: panels per figure row (default: all in one row).
    """
    return plot_bar_grid([("", rows)], metrics, path, title=title, xlabel=xlabel, ncols=ncols)
