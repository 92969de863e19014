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
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

from fpg_gym.policies import checkpoint_sha256, load_policy
from fpg_gym.tasks.maze2d.protocol import evaluate_closed_loop, evaluate_open_loop
from fpg_gym.tasks.maze2d.settings import EvalSettings, GuidanceStudySettings

__all__ = ["GAMMA_RULE", "GuidanceStudySettings", "choose_gamma", "format_study", "plot_pareto", "run_guidance_study"]

#: how the test table's gamma is chosen from a validation study (fixed before the study ran; docs/guidance_study.md)
GAMMA_RULE = ("the lowest open-loop tg collision rate with the stable step among the gammas whose mean path is "
              "within +15% of the unguided row's (ties: the smaller gamma)")


def choose_gamma(study: dict[str, Any]) -> float:
    """The test table's gamma by :data:`GAMMA_RULE`, from a validation study with an unguided and stable ``tg``
    rows."""
    from fpg_gym.evaluation.studies import baseline_and_tg_rows

    base, tg = baseline_and_tg_rows(study, study["open_loop"], "maps", keep=lambda r: r["step"] == "stable")
    short = [r for r in tg if r["path_length"] <= 1.15 * base["path_length"]]
    if not short:
        raise ValueError("no stable-step tg row keeps the path within +15% of unguided")
    return float(min(short, key=lambda r: (r["collision_rate"], r["gamma"]))["gamma"])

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
    started = time.perf_counter()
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
    sha256 = checkpoint_sha256(settings.checkpoint)
    study: dict[str, Any] = {
        "study": "guidance", "env": "maze2d", "checkpoint": settings.checkpoint,
        "checkpoint_sha256": sha256, "seconds": round(time.perf_counter() - started, 1),
        "seed_range": "validation", "map_seeds": seeds, "n_maps": settings.n_maps,
        "settings": {**asdict(settings), "checkpoint_sha256": sha256},
        "expert_path_length": expert_length,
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
    if settings.baseline and "tg" in settings.methods and "stable" in settings.steps:
        try:
            study["gamma_choice"] = {"rule": GAMMA_RULE, "gamma": choose_gamma(study)}
        except ValueError as err:  # no row qualifies: the sweep is still written, with the reason
            study["gamma_choice"] = {"rule": GAMMA_RULE, "gamma": None, "why": str(err)}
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


def _draw(ax, rows: list[dict], x_key: str, x_ci: str | None, y_key: str = "collision_rate",
          with_ci: bool = True, annotate: bool = True) -> None:
    """One line per (method, rule) through the gammas; Wilson intervals on y, ``x_ci`` intervals on x."""
    for method, step, pts in _series(rows):
        pts = [p for p in pts if p.get(x_key) is not None and math.isfinite(p[x_key]) and p.get(y_key) is not None]
        if not pts:
            continue
        xs = [p[x_key] for p in pts]
        ys = [p[y_key] for p in pts]
        yerr = xerr = None
        if with_ci:
            yerr = [[y - p[f"{y_key}_ci"][0] for y, p in zip(ys, pts, strict=True)],
                    [p[f"{y_key}_ci"][1] - y for y, p in zip(ys, pts, strict=True)]]
        if x_ci:  # (a normal interval of a few maps can reach below 0: clipped for a log axis)
            xerr = [[x - max(p[x_ci][0], 1e-3 * x) for x, p in zip(xs, pts, strict=True)],
                    [p[x_ci][1] - x for x, p in zip(xs, pts, strict=True)]]
        colour = _COLOURS.get(method, "tab:gray")
        ax.errorbar(xs, ys, yerr=yerr, xerr=xerr, color=colour, ls="-" if step == "stable" else "--",
                    marker="o" if step == "stable" else "s", ms=4, lw=1.2, elinewidth=0.6, capsize=2, alpha=0.9,
                    label=f"{method}, {step} step")
        if annotate:
            for x, y, p in zip(xs, ys, pts, strict=True):
                ax.annotate(f"{p['gamma']:g}", (x, y), textcoords="offset points", xytext=(3, 3), fontsize=6,
                            color=colour, clip_on=True)
    for r in rows:
        if r["method"] == "none" and r.get(x_key) is not None:
            y = r[y_key]
            yerr = None
            if with_ci:
                lo, hi = r[f"{y_key}_ci"]
                yerr = [[y - lo], [hi - y]]
            ax.errorbar([r[x_key]], [y], yerr=yerr, color="black", marker="*", ms=10, ls="none", capsize=2,
                        label="none (unguided)")
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)


_PATH_LABEL = "mean path length [normalised workspace units; the map spans [-1, 1]$^2$] (95% CI)"
_RATE_LABEL = "collision rate [fraction of plans] (95% Wilson CI)"


def plot_pareto(study: dict, path: str | Path) -> Path:
    """The Pareto figure: collision rate against path length (a zoom on useful path lengths and the full
    range), the per-candidate collision rate against path length, and collision rate against the measured
    Fisher drift (when measured); the closed loop too when it was run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator, ScalarFormatter

    rows = study["open_loop"]
    n = rows[0]["n"]
    base = next((r["path_length"] for r in rows if r["method"] == "none"), min(r["path_length"] for r in rows))
    zoom_hi = 1.5 * base  # the zoom: plans up to 50 % longer than the unguided ones
    panels = ["zoom", "full", "candidates"]
    if any(r.get("fisher_drift_relative") is not None for r in rows):
        panels.append("drift")
    if study.get("closed_loop"):
        panels.append("closed")
    ncols = 2
    nrows = math.ceil(len(panels) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(6.4 * ncols, 4.8 * nrows), squeeze=False)
    flat = [ax for line in axes for ax in line]
    for ax in flat[len(panels):]:
        ax.axis("off")
    expert = study.get("expert_path_length")
    for ax, panel in zip(flat, panels, strict=False):
        if panel in ("zoom", "full", "candidates"):
            candidates = panel == "candidates"
            _draw(ax, rows, "path_length", "path_length_ci", y_key="candidate_collision_rate" if candidates
                  else "collision_rate", with_ci=not candidates, annotate=panel != "full")
            if expert:
                ax.axvline(expert, color="gray", ls=":", lw=1)
                ax.annotate("A* expert", (expert, 0.02), fontsize=6, color="gray", rotation=90, ha="right")
            ax.set_xlabel(_PATH_LABEL)
            lo = 0.97 * min(r["path_length"] for r in rows)
            if panel == "full":
                ax.set_xscale("log")
                ax.xaxis.set_major_locator(FixedLocator([1, 1.5, 2, 3, 5, 10, 20, 50]))
                ax.xaxis.set_major_formatter(ScalarFormatter())
                ax.xaxis.set_minor_locator(NullLocator())
                ax.xaxis.set_minor_formatter(NullFormatter())
                ax.set_xlim(lo, 1.1 * max(r["path_length"] for r in rows))
                ax.set_ylabel(_RATE_LABEL)
                ax.set_title(f"open loop, full range of gamma (log x; {n} validation maps)", fontsize=9)
            else:
                ax.set_xlim(lo, zoom_hi)
                if candidates:
                    ax.set_ylabel("collision rate [fraction of candidates] (no CI)")
                    ax.set_title("open loop, each of the K candidates before blending (not independent: no CI)",
                                 fontsize=9)
                else:
                    ax.set_ylabel(_RATE_LABEL)
                    ax.set_title(f"open loop: collision vs path length, zoom to paths <= 1.5x unguided "
                                 f"({n} validation maps)", fontsize=9)
        elif panel == "drift":
            _draw(ax, rows, "fisher_drift_relative", None)
            ax.set_xscale("log")
            ax.set_xlabel("measured Fisher drift, relative [sum over steps of |I(a+d) - I(a)| / I(a)] (log)")
            ax.set_ylabel(_RATE_LABEL)
            ax.set_title(f"open loop: collision vs Fisher drift (drift on {study['settings']['drift_maps']} maps)",
                         fontsize=9)
        else:
            closed = study["closed_loop"]
            _draw(ax, closed, "path_length", "path_length_ci")
            ax.set_xlabel(_PATH_LABEL)
            ax.set_ylabel("collision rate [fraction of episodes] (95% Wilson CI)")
            ax.set_title(f"closed loop: collision vs path length ({closed[0]['n']} validation maps)", fontsize=9)
    handles, labels = flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 4), fontsize=7, frameon=False)
    fig.suptitle(f"Maze2D guidance-strength study ({study['checkpoint']}); numbers at the points: gamma "
                 "(stable step: workspace units per reverse step; paper step: Algorithm 1's scale)", fontsize=9)
    fig.tight_layout(rect=(0, 0.06 if nrows > 1 else 0.1, 1, 0.97))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
