"""The keep-out guidance study on PushT: ``fpg-gym study guidance --env pusht``.

PushT's own reward gives guidance nothing to do (the demonstrations already solve the task), so the study adds a
constraint the demonstrations never saw: a disc of the arena the pusher must stay out of
(``fpg/PushTKeepOut-v0``, :mod:`fpg_gym.tasks.pusht.keep_out`). Each guided row samples with
:class:`fpg_gym.wrappers.KeepOutLoss` on the action chunk (the pusher's target positions, pixels) with the stable
step rule (:mod:`fpg_gym.wrappers.guidance_step`: ``gamma`` is how far, in pixels, the furthest target of the
Tweedie estimate moves per reverse step), for every gamma and guided method (``tg``, ``fpg-ops+tg``,
``fpg+tg``), on the same validation seeds with the same sampler seeds as the unguided row.

Each row: the task score (mean max reward, Student-t interval clipped to ``[0, 1]``), the success rate, the
fraction of env steps that end with the pusher inside the disc (``keep_out_rate``, t interval in ``[0, 1]``)
and the fraction of episodes with at least one such step (Wilson). :func:`plot_pareto` draws score against
both.
"""

from __future__ import annotations

import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

from fpg_gym.tasks.pusht.settings import KEEP_OUT_METHODS, PUSHT_VALIDATION_SEEDS, KeepOutStudySettings

__all__ = ["GAMMA_RULE", "KEEP_OUT_METHODS", "PUSHT_VALIDATION_SEEDS", "KeepOutStudySettings", "choose_gamma",
           "format_keep_out_study", "plot_keep_out_pareto", "run_keep_out_study"]

#: how the test run's gamma is chosen from a validation study (fixed before the study ran; docs/guidance_study_pusht.md)
GAMMA_RULE = ("the smallest gamma at which tg's keep_out_rate is at most half the unguided row's with a mean score "
              "at most 0.05 below it; if none, the lowest tg keep_out_rate among gammas within 0.05 of the "
              "unguided score (ties: the smaller gamma); if none is within 0.05, the gamma of the best tg score")


def choose_gamma(study: dict[str, Any]) -> float:
    """The test run's gamma by :data:`GAMMA_RULE`, from a validation study with an unguided and a ``tg`` row."""
    from fpg_gym.evaluation.studies import baseline_and_tg_rows

    base, tg = baseline_and_tg_rows(study, study["rows"], "seeds")
    score, rate = base["mean_score"], base["keep_out_rate"]
    close = [r for r in tg if r["mean_score"] >= score - 0.05]
    halved = [r for r in close if r["keep_out_rate"] <= 0.5 * rate]
    if halved:
        return float(halved[0]["gamma"])
    if close:
        return float(min(close, key=lambda r: (r["keep_out_rate"], r["gamma"]))["gamma"])
    return float(max(tg, key=lambda r: (r["mean_score"], -r["gamma"]))["gamma"])

def _agent(settings: KeepOutStudySettings, method: str, gamma: float, policy, mapping):
    from fpg_gym.wrappers import FPGConfig, FPGPolicyWrapper, KeepOutLoss

    steps = settings.num_inference_steps
    cfg = replace(FPGConfig(), method=KEEP_OUT_METHODS[method], blending="first",
                  num_candidates=settings.num_candidates, num_inference_steps=steps, scheduler=settings.scheduler,
                  tail_steps=min(FPGConfig().tail_steps, steps), guidance_step="stable", gamma=gamma,
                  guidance_substep=settings.guidance_substep,
                  **settings.sampler_overrides)
    loss = None if method == "none" else KeepOutLoss(settings.keep_out_center, settings.keep_out_radius,
                                                     margin=settings.margin, temperature=settings.temperature)
    return FPGPolicyWrapper(policy, loss, cfg, obs_adapter=mapping)


def _row(method: str, gamma: float, result) -> dict[str, Any]:
    from fpg_gym.core.stats import t_interval, wilson_interval

    episodes = result.episodes
    scores = [float(e.metrics["score"]) for e in episodes]
    rates = [float(e.metrics["keep_out_rate"]) for e in episodes]
    violated = sum(bool(e.metrics["keep_out_violated"]) for e in episodes)
    successes = sum(bool(e.metrics["success"]) for e in episodes)
    n = len(episodes)
    return {"method": method, "gamma": gamma, "n": n,
            "mean_score": sum(scores) / n, "mean_score_ci": t_interval(scores, lower=0.0, upper=1.0),
            "success_rate": successes / n, "success_rate_ci": wilson_interval(successes, n),
            "keep_out_rate": sum(rates) / n, "keep_out_rate_ci": t_interval(rates, lower=0.0, upper=1.0),
            "violation_rate": violated / n, "violation_rate_ci": wilson_interval(violated, n),
            "wall_time_s": round(result.wall_time_s, 1), "scores": scores, "keep_out_rates": rates}


def run_keep_out_study(settings: KeepOutStudySettings, policy=None, progress: bool = True) -> dict[str, Any]:
    """Run the sweep; returns the study dict that :func:`plot_keep_out_pareto` draws."""
    from tqdm.auto import tqdm

    from fpg_gym.evaluation.runner import evaluate
    from fpg_gym.policies import checkpoint_sha256, load_policy
    from fpg_gym.tasks.pusht.protocol import policy_obs_mapping

    policy = policy or load_policy(settings.checkpoint)
    mapping = policy_obs_mapping(policy)
    seeds = list(range(settings.seed_start, settings.seed_start + settings.episodes))
    env_kwargs = {**mapping.env_kwargs, "max_episode_steps": settings.max_episode_steps,
                  "keep_out_center": tuple(settings.keep_out_center), "keep_out_radius": settings.keep_out_radius}
    grid = ([("none", 0.0)] if settings.baseline else []) + [(m, g) for g in settings.gammas for m in settings.methods]
    started = time.perf_counter()
    rows = []
    for method, gamma in tqdm(grid, desc="keep-out study", disable=not progress):
        result = evaluate(_agent(settings, method, gamma, policy, mapping), "fpg/PushTKeepOut-v0", seeds=seeds,
                          num_envs=settings.num_envs, env_kwargs=env_kwargs, sampler_seed=settings.sampler_seed,
                          progress=False, agent_name=method)
        rows.append(_row(method, gamma, result))
    sha256 = checkpoint_sha256(settings.checkpoint)
    study = {"study": "guidance", "env": "pusht", "task_loss": "keep-out disc (KeepOutLoss)",
            "checkpoint": settings.checkpoint, "checkpoint_sha256": sha256,
            "seconds": round(time.perf_counter() - started, 1), "seed_range": settings.seed_range,
            "seeds": [seeds[0], seeds[-1]], "settings": {**asdict(settings), "checkpoint_sha256": sha256},
            "units": {"gamma": "pixels per reverse step (the furthest target of the Tweedie estimate; stable step)",
                      "keep_out_rate": "fraction of env steps ending with the pusher's centre inside the disc",
                      "violation_rate": "fraction of episodes with at least one such step",
                      "mean_score": "mean over episodes of the max reward (coverage / 0.95, capped at 1)"},
            "rows": rows}
    if settings.seed_range == "validation" and settings.baseline and "tg" in settings.methods:
        study["gamma_choice"] = {"rule": GAMMA_RULE, "gamma": choose_gamma(study)}
    return study


def format_keep_out_study(study: dict) -> str:
    """The study as a text table, one line per row."""
    lines = [f"PushT keep-out study: {study['rows'][0]['n']} {study['seed_range']} episodes per row, seeds "
             f"{study['seeds'][0]}..{study['seeds'][1]}",
             f"  {'method':<11} {'gamma':>6}  {'score':>6}  {'steps inside':>12}  {'episodes inside':>15}"]
    for r in study["rows"]:
        lines.append(f"  {r['method']:<11} {r['gamma']:>6g}  {r['mean_score']:>6.3f}  {r['keep_out_rate']:>12.3f}"
                     f"  {r['violation_rate']:>15.3f}")
    if "gamma_choice" in study:
        lines.append(f"gamma for the test run (docs/guidance_study_pusht.md): {study['gamma_choice']['gamma']:g}")
    return "\n".join(lines)


_COLOURS = {"tg": "tab:blue", "fpg-ops+tg": "tab:orange", "fpg+tg": "tab:green"}


def plot_keep_out_pareto(study: dict, path: str | Path) -> Path:
    """Score against the fraction of steps inside the disc (left) and of episodes entering it (right): one line per
    method through its gammas (written at each point), the unguided row as a black star; 95% intervals on both
    axes (t for the means, Wilson for the episode fraction)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = study["rows"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4))
    panels = [("keep_out_rate", "steps ending inside the keep-out disc [fraction of env steps] (95% t CI)"),
              ("violation_rate", "episodes entering the keep-out disc [fraction] (95% Wilson CI)")]
    for ax, (x_key, x_label) in zip(axes, panels, strict=True):
        for method in dict.fromkeys(r["method"] for r in rows if r["method"] != "none"):
            pts = sorted((r for r in rows if r["method"] == method), key=lambda r: r["gamma"])
            xs, ys = [p[x_key] for p in pts], [p["mean_score"] for p in pts]
            xerr = [[x - p[f"{x_key}_ci"][0] for x, p in zip(xs, pts, strict=True)],
                    [p[f"{x_key}_ci"][1] - x for x, p in zip(xs, pts, strict=True)]]
            yerr = [[y - p["mean_score_ci"][0] for y, p in zip(ys, pts, strict=True)],
                    [p["mean_score_ci"][1] - y for y, p in zip(ys, pts, strict=True)]]
            colour = _COLOURS.get(method, "tab:gray")
            ax.errorbar(xs, ys, xerr=xerr, yerr=yerr, color=colour, marker="o", ms=4, lw=1.2, elinewidth=0.6,
                        capsize=2, label=f"{method}, stable step")
            for x, y, p in zip(xs, ys, pts, strict=True):
                ax.annotate(f"{p['gamma']:g}", (x, y), textcoords="offset points", xytext=(3, 3), fontsize=6,
                            color=colour)
        for r in rows:
            if r["method"] == "none":
                ax.errorbar([r[x_key]], [r["mean_score"]],
                            xerr=[[r[x_key] - r[f"{x_key}_ci"][0]], [r[f"{x_key}_ci"][1] - r[x_key]]],
                            yerr=[[r["mean_score"] - r["mean_score_ci"][0]], [r["mean_score_ci"][1] - r["mean_score"]]],
                            color="black", marker="*", ms=10, ls="none", capsize=2, label="none (unguided)")
        ax.set_xlabel(x_label, fontsize=8)
        ax.set_ylabel("PushT score [mean max reward] (95% t CI)", fontsize=8)
        ax.set_ylim(0, 1)
        ax.set_xlim(left=0)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower left")
    n = rows[0]["n"]
    fig.suptitle(f"fpg/PushTKeepOut-v0, {study['checkpoint']}: score vs keep-out violations over gamma "
                 f"({n} {study['seed_range']} episodes per point; gamma in pixels per reverse step)", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
