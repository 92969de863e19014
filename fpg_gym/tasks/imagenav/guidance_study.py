"""The clearance guidance study on ImageNav: ``fpg-gym study guidance --env imagenav``.

The table's guidance (:mod:`fpg_gym.wrappers.nav_guidance`: depth clearance from the egocentric depth image, plus
path efficiency) with the stable step rule (:mod:`fpg_gym.wrappers.guidance_step`: ``gamma`` is how far, in
metres, the furthest waypoint of the Tweedie estimate moves per reverse step, the same for every method), swept
over gamma for ``tg`` (the ``eval imagenav`` row ``nomad+tg``) and ``fpg-ops+tg`` (``nomad+fpg``), beside the
unguided ``nomad`` row. Every row drives ``fpg/ImageNav-v0`` closed loop through
:func:`fpg_gym.tasks.imagenav.protocol.run_imagenav_eval` with learned localisation, on the validation routes
(``val-k``, :func:`fpg_gym.tasks.imagenav.routes.validation_route`) with the same episode seeds, so the rows
differ only in the guidance.

Each row: the success rate (Wilson interval), collisions per episode, SPL and path length (metres; Student-t
intervals clipped to their ranges). :func:`plot_clearance_pareto` draws success and path length against
collisions. A test run (``seed_range="test"``) repeats one gamma, the one the validation study chose, on the
route suite.
"""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from fpg_gym.tasks.imagenav.settings import CLEARANCE_METHODS, ClearanceStudySettings

__all__ = ["CLEARANCE_METHODS", "GAMMA_RULE", "ClearanceStudySettings", "choose_gamma", "format_clearance_study",
           "plot_clearance_pareto", "run_clearance_study"]

#: how the test run's gamma is chosen from a validation study (fixed before the study ran;
#: docs/guidance_study_imagenav.md)
GAMMA_RULE = ("among the gammas at which tg's success rate is at most one episode in n below the unguided row's, "
              "the one with the fewest tg collisions per episode (ties: the smaller gamma); if none, the gamma of "
              "the best tg success rate (ties: fewer collisions, then the smaller gamma)")


def choose_gamma(study: dict[str, Any]) -> float:
    """The test run's gamma by :data:`GAMMA_RULE`, from a validation study with an unguided and a ``tg`` row."""
    from fpg_gym.evaluation.studies import baseline_and_tg_rows

    base, tg = baseline_and_tg_rows(study, study["rows"], "routes")
    floor = base["success"] - 1.0 / base["n"] - 1e-9
    close = [r for r in tg if r["success"] >= floor]
    if close:
        return float(min(close, key=lambda r: (r["collisions"], r["gamma"]))["gamma"])
    return float(max(tg, key=lambda r: (r["success"], -r["collisions"], -r["gamma"]))["gamma"])

_METRICS = ("success", "collisions", "spl", "path_length")


def _row(method: str, gamma: float, table_row: dict[str, Any]) -> dict[str, Any]:
    overall = table_row["overall"]
    row: dict[str, Any] = {"method": method, "gamma": gamma, "n": overall["n"]}
    for name in _METRICS:
        metric = overall[name]
        row[name] = metric["mean"]
        row[f"{name}_ci"] = metric["ci"]
        row[f"{name}_ci_method"] = metric["ci_method"]
    row["wall_time_s"] = round(table_row["wall_time_s"], 1)
    row["by_route"] = table_row["by_route"]
    return row


def run_clearance_study(settings: ClearanceStudySettings, policies: dict[str, Any] | None = None,
                        progress: bool = True) -> dict[str, Any]:
    """Run the sweep; returns the study dict that :func:`plot_clearance_pareto` draws.

    ``policies`` (``{"diffusion": policy}``) replaces loading ``settings.checkpoint`` (tests pass tiny ones).
    """
    from tqdm.auto import tqdm

    from fpg_gym.policies import checkpoint_sha256, load_policy
    from fpg_gym.tasks.imagenav.protocol import run_imagenav_eval

    policies = dict(policies) if policies is not None else {"diffusion": load_policy(settings.checkpoint)}
    grid: list[tuple[tuple[str, ...], float]] = [(("none",), 0.0)] if settings.baseline else []
    grid += [(tuple(settings.methods), gamma) for gamma in settings.gammas]
    started = time.perf_counter()
    rows: list[dict[str, Any]] = []
    routes: list[str] = []
    seeds: list[int] = []
    for methods, gamma in tqdm(grid, desc="clearance study", disable=not progress):
        table = run_imagenav_eval(settings.eval_settings(methods, gamma), policies=policies, progress=False)
        routes, seeds = table["routes"], table["seeds"]
        rows += [_row(method, gamma, table["methods"][CLEARANCE_METHODS[method]]) for method in methods]
    sha256 = checkpoint_sha256(settings.checkpoint)
    study = {"study": "guidance", "env": "imagenav", "task_loss": "depth clearance + path efficiency (nav_guidance)",
            "checkpoint": settings.checkpoint, "checkpoint_sha256": sha256,
            "seconds": round(time.perf_counter() - started, 1), "seed_range": settings.seed_range,
            "routes": routes, "seeds": seeds, "settings": {**asdict(settings), "checkpoint_sha256": sha256},
            "units": {"gamma": "metres per reverse step (the furthest waypoint of the Tweedie estimate; stable step)",
                      "collisions": "contact events per episode", "path_length": "metres",
                      "spl": "success weighted by path length, in [0, 1]"},
            "rows": rows}
    if settings.seed_range == "validation" and settings.baseline and "tg" in settings.methods:
        study["gamma_choice"] = {"rule": GAMMA_RULE, "gamma": choose_gamma(study)}
    return study


def format_clearance_study(study: dict[str, Any]) -> str:
    """The study as a text table, one line per row."""
    lines = [f"ImageNav clearance study: {study['rows'][0]['n']} {study['seed_range']} episodes per row "
             f"({len(study['routes'])} routes)",
             f"  {'method':<11} {'gamma':>6}  {'success':>7}  {'collisions':>10}  {'SPL':>5}  {'path m':>6}"]
    for r in study["rows"]:
        lines.append(f"  {r['method']:<11} {r['gamma']:>6g}  {r['success']:>7.3f}  {r['collisions']:>10.2f}"
                     f"  {r['spl']:>5.3f}  {r['path_length']:>6.2f}")
    if "gamma_choice" in study:
        lines.append(f"gamma for the test run (docs/guidance_study_imagenav.md): {study['gamma_choice']['gamma']:g}")
    return "\n".join(lines)


_COLOURS = {"tg": "tab:blue", "fpg-ops+tg": "tab:orange"}


def plot_clearance_pareto(study: dict[str, Any], path: str | Path) -> Path:
    """Success rate (left) and path length (right) against collisions per episode: one line per method through
    its gammas (written at each point), the unguided row as a black star; 95% intervals on both axes (Wilson
    for the success rate, t for the means)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = study["rows"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4))
    panels = [("success", "success rate (95% Wilson CI)"), ("path_length", "path length [m] (95% t CI)")]

    def err(points: list[dict[str, Any]], key: str) -> list[list[float]]:
        return [[p[key] - p[f"{key}_ci"][0] for p in points], [p[f"{key}_ci"][1] - p[key] for p in points]]

    for ax, (y_key, y_label) in zip(axes, panels, strict=True):
        for method in dict.fromkeys(r["method"] for r in rows if r["method"] != "none"):
            pts = sorted((r for r in rows if r["method"] == method), key=lambda r: r["gamma"])
            colour = _COLOURS.get(method, "tab:gray")
            ax.errorbar([p["collisions"] for p in pts], [p[y_key] for p in pts], xerr=err(pts, "collisions"),
                        yerr=err(pts, y_key), color=colour, marker="o", ms=4, lw=1.2, elinewidth=0.6, capsize=2,
                        label=f"{method}, stable step")
            for p in pts:
                ax.annotate(f"{p['gamma']:g}", (p["collisions"], p[y_key]), textcoords="offset points",
                            xytext=(3, 3), fontsize=6, color=colour)
        base = [r for r in rows if r["method"] == "none"]
        if base:
            ax.errorbar([b["collisions"] for b in base], [b[y_key] for b in base], xerr=err(base, "collisions"),
                        yerr=err(base, y_key), color="black", marker="*", ms=10, ls="none", capsize=2,
                        label="none (unguided)")
        ax.set_xlabel("collisions [contact events per episode] (95% t CI)", fontsize=8)
        ax.set_ylabel(y_label, fontsize=8)
        ax.set_xlim(left=0)
        if y_key == "success":
            ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle(f"fpg/ImageNav-v0, {study['checkpoint']}: clearance guidance over gamma "
                 f"({rows[0]['n']} {study['seed_range']} episodes per point, learned localisation; "
                 f"gamma in metres per reverse step)", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
