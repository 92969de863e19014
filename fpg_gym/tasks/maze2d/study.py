"""The guidance-strength study on Maze2D: ``fpg-gym study guidance --env maze2d``.

For every step rule (``stable``, ``paper``; :mod:`fpg_gym.wrappers.guidance_step`), every gamma of
its log range and every guided method (``tg``, ``fpg-ops+tg``, ``fpg+tg``, ...), the open-loop
table of :func:`fpg_gym.tasks.maze2d.protocol.evaluate_open_loop` on the same validation maps,
same initial noise per map; optionally the closed loop too. Each row holds the collision rate
(95% Wilson interval), the mean path length (normal interval; workspace units, the map spans
``[-1, 1]^2``), the per-candidate collision rate, the measured Fisher drift
(:func:`~fpg_gym.tasks.maze2d.protocol.fisher_diagnostics`, on ``drift_maps`` maps) and the applied
step length (the furthest waypoint's displacement per reverse step, summed over the steps).

:func:`plot_pareto` draws collision rate against path length and against the measured Fisher
drift, one line per (method, rule), gamma written at each point.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from fpg_gym.policies import load_policy
from fpg_gym.tasks.maze2d.protocol import evaluate_closed_loop, evaluate_open_loop
from fpg_gym.tasks.maze2d.settings import EvalSettings, GuidanceStudySettings

__all__ = ["GuidanceStudySettings", "format_study", "plot_pareto", "run_guidance_study"]

_ROW_KEYS = ("collision_rate", "collision_rate_ci", "path_length", "path_length_ci", "success_rate",
             "success_rate_ci", "n", "candidate_collision_rate", "guidance_step_length", "mean_collision_steps")


def _eval_settings(settings: GuidanceStudySettings, methods: tuple[str, ...], step: str, gamma: float,
                   drift_maps: int) -> EvalSettings:
    return EvalSettings(
        checkpoint=settings.checkpoint, n_maps=settings.n_maps, map_seed_start=settings.map_seed_start,
        map_style=settings.map_style, protocols=("open_loop",), methods=methods,
        closed_loop_maps=settings.closed_loop_maps, seed=settings.seed, batch_maps=settings.batch_maps,
        gamma=gamma, guidance_step=step, guidance_point=settings.guidance_point, margin=settings.margin,
        temperature=settings.temperature, subsamples=settings.subsamples, drift_maps=drift_maps, cosine_maps=0,
    )


def _row(method: str, step: str | None, gamma: float, table_row: dict, fisher: dict | None) -> dict[str, Any]:
    row: dict[str, Any] = {"method": method, "step": step, "gamma": gamma}
    row.update({k: table_row[k] for k in _ROW_KEYS if k in table_row})
    if fisher and method in fisher.get("fisher_drift_relative", {}):
        row["fisher_drift_relative"] = fisher["fisher_drift_relative"][method]
        row["fisher_drift"] = fisher["fisher_drift"][method]
    return row


def run_guidance_study(settings: GuidanceStudySettings, policy=None, progress: bool = True) -> dict[str, Any]:
    """Run the sweep; returns the study dict (rows per protocol) that :func:`plot_pareto` draws."""
    policy = policy or load_policy(settings.checkpoint)
    grid = [(step, gamma) for step in settings.steps for gamma in settings.gammas_for(step)]
    rows: list[dict] = []
    closed: list[dict] = []
    bar = tqdm(total=len(grid) + int(settings.baseline), desc="guidance study", disable=not progress)
    expert_length = None
    if settings.baseline:
        table, _ = evaluate_open_loop(_eval_settings(settings, ("none",), "paper", 0.0, 0), policy, progress=False)
        rows.append(_row("none", None, 0.0, table["methods"]["none"], None))
        expert_length = table["expert_path_length"]
        if settings.closed_loop_maps > 0:
            result = evaluate_closed_loop(_eval_settings(settings, ("none",), "paper", 0.0, 0), policy, progress=False)
            closed.append(_row("none", None, 0.0, result["methods"]["none"], None))
        bar.update(1)
    for step, gamma in grid:
        es = _eval_settings(settings, settings.methods, step, gamma, settings.drift_maps)
        table, _ = evaluate_open_loop(es, policy, progress=False)
        expert_length = table["expert_path_length"]
        for method in settings.methods:
            rows.append(_row(method, step, gamma, table["methods"][method], table.get("fisher")))
        if settings.closed_loop_maps > 0:
            result = evaluate_closed_loop(es, policy, progress=False)
            closed += [_row(m, step, gamma, result["methods"][m], None) for m in settings.methods]
        bar.update(1)
    bar.close()
    seeds = [settings.map_seed_start, settings.map_seed_start + settings.n_maps - 1]
    study: dict[str, Any] = {
        "study": "guidance", "env": "maze2d", "checkpoint": settings.checkpoint,
        "seed_range": "validation", "map_seeds": seeds, "n_maps": settings.n_maps,
        "settings": asdict(settings), "expert_path_length": expert_length,
        "units": {"path_length": "normalised workspace units (the map spans [-1, 1]^2)",
                  "gamma": {"stable": "workspace units per reverse step (largest waypoint move of the Tweedie "
                                      "estimate)", "paper": "Algorithm 1's scale of the loss gradient"},
                  "guidance_step_length": "workspace units, summed over the reverse steps",
                  "fisher_drift_relative": "sum over reverse steps of |I(a + d) - I(a)| / I(a)"},
        "open_loop": rows,
    }
    if closed:
        study["closed_loop"] = closed
        last = settings.map_seed_start + settings.closed_loop_maps - 1
        study["closed_loop_map_seeds"] = [settings.map_seed_start, last]
    return study


def format_study(study: dict) -> str:
    """The study as text tables: one line per (rule, gamma), one column pair per method."""
    lines = []
    for protocol in ("open_loop", "closed_loop"):
        rows = study.get(protocol)
        if not rows:
            continue
        seeds = study["map_seeds"] if protocol == "open_loop" else study["closed_loop_map_seeds"]
        lines.append(f"{protocol}: collision rate / path length ({rows[0]['n']} validation maps, seeds "
                     f"{seeds[0]}..{seeds[1]})")
        methods = list(dict.fromkeys(r["method"] for r in rows if r["method"] != "none"))
        for r in rows:
            if r["method"] == "none":
                lines.append(f"  none (unguided): {r['collision_rate']:.3f} / {r['path_length']:.2f}")
        lines.append(f"  {'step':<7} {'gamma':>6}  " + "  ".join(f"{m:>17}" for m in methods))
        keys = list(dict.fromkeys((r["step"], r["gamma"]) for r in rows if r["method"] != "none"))
        for step, gamma in keys:
            cells = []
            for m in methods:
                hit = [r for r in rows if (r["step"], r["gamma"], r["method"]) == (step, gamma, m)]
                cells.append(f"{hit[0]['collision_rate']:.3f} / {hit[0]['path_length']:5.2f}" if hit else "-")
            lines.append(f"  {step:<7} {gamma:>6g}  " + "  ".join(f"{c:>17}" for c in cells))
        lines.append("")
    return "\n".join(lines)


_COLOURS = {"tg": "tab:blue", "fpg-ops+tg": "tab:orange", "fpg+tg": "tab:green", "fpg-fd+tg": "tab:purple"}


def _series(rows: list[dict]):
    keys = list(dict.fromkeys((r["method"], r["step"]) for r in rows if r["method"] != "none"))
    for method, step in keys:
        pts = sorted((r for r in rows if (r["method"], r["step"]) == (method, step)), key=lambda r: r["gamma"])
        yield method, step, pts


def _draw(ax, rows: list[dict], x_key: str, x_ci: str | None, log_x: bool = False) -> None:
    for method, step, pts in _series(rows):
        pts = [p for p in pts if p.get(x_key) is not None and math.isfinite(p[x_key])]
        if not pts:
            continue
        xs = [p[x_key] for p in pts]
        ys = [p["collision_rate"] for p in pts]
        yerr = [[y - p["collision_rate_ci"][0] for y, p in zip(ys, pts, strict=True)],
                [p["collision_rate_ci"][1] - y for y, p in zip(ys, pts, strict=True)]]
        xerr = None
        if x_ci:  # (a normal interval of a few maps can reach below 0: clipped for the log axis)
            xerr = [[x - max(p[x_ci][0], 1e-3 * x) for x, p in zip(xs, pts, strict=True)],
                    [p[x_ci][1] - x for x, p in zip(xs, pts, strict=True)]]
        colour = _COLOURS.get(method, "tab:gray")
        style = "-" if step == "stable" else "--"
        marker = "o" if step == "stable" else "s"
        ax.errorbar(xs, ys, yerr=yerr, xerr=xerr, color=colour, ls=style, marker=marker, ms=4, lw=1.2,
                    elinewidth=0.6, capsize=2, alpha=0.9, label=f"{method} ({step} step)")
        for x, y, p in zip(xs, ys, pts, strict=True):
            ax.annotate(f"{p['gamma']:g}", (x, y), textcoords="offset points", xytext=(3, 3), fontsize=6,
                        color=colour)
    for r in rows:
        if r["method"] == "none" and r.get(x_key) is not None:
            y, (lo, hi) = r["collision_rate"], r["collision_rate_ci"]
            ax.errorbar([r[x_key]], [y], yerr=[[y - lo], [hi - y]], color="black", marker="*", ms=10, ls="none",
                        capsize=2, label="none (unguided)")
    if log_x:
        ax.set_xscale("log")
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)


def plot_pareto(study: dict, path: str | Path) -> Path:
    """Collision rate against path length (and against measured Fisher drift, when measured)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    panels = [("open_loop", "path_length")]
    rows = study["open_loop"]
    has_drift = any(r.get("fisher_drift_relative") is not None for r in rows)
    if has_drift:
        panels.append(("open_loop", "fisher_drift_relative"))
    if study.get("closed_loop"):
        panels.append(("closed_loop", "path_length"))
    fig, axes = plt.subplots(1, len(panels), figsize=(6.2 * len(panels), 5.0), squeeze=False)
    for ax, (protocol, x_key) in zip(axes[0], panels, strict=True):
        data = study[protocol]
        n = data[0]["n"]
        if x_key == "path_length":
            _draw(ax, data, "path_length", "path_length_ci", log_x=True)
            ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
            ax.set_xlabel("mean path length [normalised workspace units; the map spans [-1, 1]$^2$] (95% CI, log)")
            if protocol == "open_loop" and study.get("expert_path_length"):
                ax.axvline(study["expert_path_length"], color="gray", ls=":", lw=1, label="A* expert path length")
            title = f"{protocol.replace('_', ' ')}: collision vs path length ({n} validation maps)"
        else:
            _draw(ax, data, x_key, None, log_x=True)
            drift_maps = study["settings"]["drift_maps"]
            ax.set_xlabel("measured Fisher drift, relative [sum over steps of |I(a+d) - I(a)| / I(a)] (log)")
            title = f"open loop: collision vs Fisher drift (drift on {drift_maps} maps)"
        ax.set_ylabel("collision rate [fraction of plans] (95% Wilson CI)")
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=6.5, loc="upper right")
    fig.suptitle(f"Maze2D guidance-strength study ({study['checkpoint']}); numbers at the points: gamma "
                 "(stable: workspace units per step; paper: Algorithm 1's scale)", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
