"""The paper's Maze2D table (Table 1): open-loop planning and closed-loop driving.

Methods (same checkpoint, same seeds, same initial noise per map):

=============  ==========================================  ==================
name           sampler                                     paper row
=============  ==========================================  ==================
``none``       plain DDPM                                  Baseline
``fpg``        exact FPG on the injected noise              FPG
``fpg-ops``    FPG-OPS on the injected noise                FPG (OPS)
``tg``         raw TSDF guidance                           Baseline + TG
``fpg-ops+tg`` FPG-OPS projection of the TSDF guidance      FPG + TG
``fpg+tg``     exact FPG projection of the TSDF guidance    (reference)
``fpg-fd+tg``  FPG with the finite-difference normal        (cheaper exact)
=============  ==========================================  ==================

Every method draws K candidates and blends them with the configured rule (paper
default: TFDS + DBSCAN-typicality weighted mean).

* **Open loop** (the paper's protocol): one start-to-goal plan per held-out map
  (start/goal inpainted). A plan *collides* when the TSDF clearance along the
  polyline (sampled every quarter cell) falls to ``collision_clearance`` or below;
  it *succeeds* when it is collision-free and ends within ``goal_tolerance`` of the
  goal. ``path_length`` is the polyline length in normalised workspace units (the map spans
  ``[-1, 1]^2``: 2 units = the map's width). The fraction of colliding individual candidates is
  reported too (``candidate_collision_rate``).
* **Closed loop**: ``fpg/Maze2D-v0`` driven by :class:`FPGPolicyWrapper`
  (receding horizon: replan every ``n_action_steps`` env steps) on the same map
  seeds; collision rate = fraction of episodes with at least one collision step.

Intervals (95 %): Wilson for the rates, Student-t clipped to ``>= 0`` for the mean path length; every row
records them under ``ci_method`` (:data:`MAZE2D_CI_METHOD`).

Held-out maps use seeds from :data:`fpg_gym.tasks.maze2d.data.EVAL_SEED_START` (training data
uses seeds from 0).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from fpg_gym.core.geometry import bilinear_lookup, path_length
from fpg_gym.core.geometry import tsdf as compute_tsdf
from fpg_gym.core.jsonio import write_json_file
from fpg_gym.core.stats import t_interval, wilson_interval
from fpg_gym.policies import checkpoint_sha256, load_policy
from fpg_gym.tasks.maze2d.data import sample_episode
from fpg_gym.tasks.maze2d.settings import DEMO_CLOSED_LOOP_METHODS, DEMO_METHODS, METHOD_SPECS, EvalSettings
from fpg_gym.wrappers import FPGConfig, FPGPolicyWrapper, GuidanceContext, GuidedSampler, TSDFGuidance, blend


def dense_polyline(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points along a polyline ``(H, 2)`` at most ``spacing`` apart (endpoints included)."""
    out = [points[:1]]
    for a, b in zip(points[:-1], points[1:], strict=True):
        n = max(1, int(math.ceil(np.linalg.norm(b - a) / spacing)))
        s = np.arange(1, n + 1)[:, None] / n
        out.append(a + s * (b - a))
    return np.concatenate(out)


def score_plan(plan: np.ndarray, tsdf: np.ndarray, goal: np.ndarray, clearance: float, tolerance: float) -> dict:
    dense = dense_polyline(plan, 0.25 * 2.0 / tsdf.shape[0])
    min_clear = float(bilinear_lookup(tsdf, dense).min())
    collided = min_clear <= clearance
    reached = float(np.linalg.norm(plan[-1] - goal)) <= tolerance
    return {"collided": collided, "success": (not collided) and reached, "path_length": path_length(plan),
            "min_clearance": min_clear}


def _sampler_config(settings: EvalSettings, method: str) -> FPGConfig:
    base = settings.sampler or FPGConfig()
    return replace(base, method=METHOD_SPECS[method][0], gamma=settings.gamma, seed=settings.seed,
                   guidance_point=settings.guidance_point, guidance_step=settings.guidance_step)


def _guidance(settings: EvalSettings, method: str):
    if not METHOD_SPECS[method][1]:
        return None
    return TSDFGuidance(margin=settings.margin, temperature=settings.temperature, subsamples=settings.subsamples)


def evaluate_open_loop(settings: EvalSettings, policy=None, progress: bool = True) -> tuple[dict, dict]:
    """Open-loop table; also returns the plans per method for the figure."""
    policy = policy or load_policy(settings.checkpoint)
    seeds = list(range(settings.map_seed_start, settings.map_seed_start + settings.n_maps))
    episodes = [sample_episode(s, horizon=policy.horizon, size=policy.config.map_size, map_style=settings.map_style)
                for s in seeds]
    tsdfs = [compute_tsdf(ep["map"].astype(bool)) for ep in episodes]
    records: dict[str, list[dict]] = {m: [] for m in settings.methods}
    plans: dict[str, list[dict]] = {m: [] for m in settings.methods}
    bar = tqdm(total=len(seeds) * len(settings.methods), desc="open loop", disable=not progress)
    for method in settings.methods:
        cfg = _sampler_config(settings, method)
        sampler = GuidedSampler(policy, cfg, _guidance(settings, method))
        for start in range(0, len(seeds), settings.batch_maps):
            chunk = range(start, min(start + settings.batch_maps, len(seeds)))
            history, cond, context = _batch_inputs(policy, episodes, tsdfs, chunk)
            gen = torch.Generator().manual_seed(settings.seed * 1_000_003 + seeds[start])
            result = sampler.sample(cond, inpainting=policy.inpainting(history), context=context, generator=gen)
            step_length = result.diagnostics.get("guidance_step_length")  # (B, K, S), env units
            with torch.no_grad():
                cands = policy.unnormalize_action(result.actions).double().numpy()
            rng = np.random.default_rng(seeds[start])
            for b, i in enumerate(chunk):
                res = blend(result.actions[b].double().numpy(), result.tfds[b].numpy(), cfg.blending,
                            cfg.blend_temperature, cfg.dbscan_eps, cfg.dbscan_min_samples, rng)
                plan = policy.unnormalize_action(torch.as_tensor(res.chunk)).numpy()
                ep = episodes[i]
                score = score_plan(plan, tsdfs[i], ep["goal"], settings.collision_clearance, settings.goal_tolerance)
                cand_hits = [score_plan(c, tsdfs[i], ep["goal"], settings.collision_clearance,
                                        settings.goal_tolerance)["collided"] for c in cands[b]]
                score["candidate_collisions"] = float(np.mean(cand_hits))
                if step_length is not None:  # summed over the reverse steps, mean over the K candidates
                    score["guidance_step_length"] = float(step_length[b].sum(-1).mean())
                score["map_seed"] = seeds[i]
                records[method].append(score)
                plans[method].append({"plan": plan, "candidates": cands[b]})
                bar.update(1)
    bar.close()
    table = {
        "protocol": "open_loop", "checkpoint": settings.checkpoint,
        "checkpoint_sha256": checkpoint_sha256(settings.checkpoint), "n_maps": len(seeds),
        "map_seeds": [seeds[0], seeds[-1]], "map_style": settings.map_style,
        "sampler": {k: v for k, v in _sampler_config(settings, "none").to_dict().items() if k != "method"},
        "tsdf_guidance": {"margin": settings.margin, "temperature": settings.temperature,
                          "subsamples": settings.subsamples, "gamma": settings.gamma,
                          "guidance_point": settings.guidance_point, "guidance_step": settings.guidance_step},
        "methods": {m: _aggregate(recs) for m, recs in records.items()},
        "expert_path_length": float(np.mean([path_length(ep["trajectory"]) for ep in episodes])),
    }
    if settings.drift_maps > 0 or settings.cosine_maps > 0:
        table["fisher"] = fisher_diagnostics(settings, policy, episodes, tsdfs, progress)
    return table, {"episodes": episodes, "tsdfs": tsdfs, "plans": plans, "map_seeds": seeds}


def _batch_inputs(policy, episodes: list[dict], tsdfs: list[np.ndarray], chunk: range):
    history = {
        "map": torch.as_tensor(np.stack([episodes[i]["map"] for i in chunk]))[:, None].float(),
        "observation": torch.as_tensor(np.stack([episodes[i]["start"] for i in chunk]))[:, None],
        "desired_goal": torch.as_tensor(np.stack([episodes[i]["goal"] for i in chunk]))[:, None],
    }
    with torch.no_grad():
        cond = policy.encode(history)
    context = GuidanceContext(batch_index=torch.zeros(0, dtype=torch.long),
                              extras={"tsdf": np.stack([tsdfs[i] for i in chunk])})
    return history, cond, context


def fisher_diagnostics(settings: EvalSettings, policy, episodes: list[dict], tsdfs: list[np.ndarray],
                       progress: bool = True) -> dict[str, Any]:
    """Fisher drift each method causes (Hutchinson, 8 shared probes) and the OPS-normal cosine.

    Drift: per candidate, the sum over reverse steps of ``|I_t(a_t + d) - I_t(a_t)|`` where
    ``d`` is the guidance perturbation (or the removed noise component), relative to
    ``I_t(a_t)``; averaged over ``drift_maps`` maps. Cosine: mean ``|cos(W W^T eps, g_exact)|``
    over the steps of ``fpg-ops`` runs on ``cosine_maps`` maps (exact ``g`` by double backprop).
    """
    out: dict[str, Any] = {"drift_maps": min(settings.drift_maps, len(episodes)), "fisher_drift_relative": {},
                           "fisher_drift": {}}
    n_drift = out["drift_maps"]
    methods = [m for m in settings.methods if m != "none"]
    bar = tqdm(total=len(methods) + 1, desc="fisher diagnostics", disable=not progress)
    for method in methods:
        if n_drift == 0:
            break
        cfg = replace(_sampler_config(settings, method), measure_drift=True, drift_probes=8)
        sampler = GuidedSampler(policy, cfg, _guidance(settings, method))
        rel, absolute = [], []
        for start in range(0, n_drift, settings.batch_maps):
            chunk = range(start, min(start + settings.batch_maps, n_drift))
            history, cond, context = _batch_inputs(policy, episodes, tsdfs, chunk)
            res = sampler.sample(cond, inpainting=policy.inpainting(history), context=context)
            rel.append(res.diagnostics["fisher_drift_relative"].reshape(-1))
            absolute.append(res.diagnostics["fisher_drift"].reshape(-1))
        out["fisher_drift_relative"][method] = float(torch.cat(rel).mean())
        out["fisher_drift"][method] = float(torch.cat(absolute).mean())
        bar.update(1)
    n_cos = min(settings.cosine_maps, len(episodes))
    if n_cos > 0:
        cfg = replace(_sampler_config(settings, "fpg-ops+tg"), measure_ops_cosine=True)
        history, cond, context = _batch_inputs(policy, episodes, tsdfs, range(n_cos))
        res = GuidedSampler(policy, cfg, _guidance(settings, "fpg-ops+tg")).sample(
            cond, inpainting=policy.inpainting(history), context=context)
        out["ops_cosine_to_exact"] = res.diagnostics["ops_cosine_to_exact"]
        out["ops_cosine_per_step"] = res.diagnostics["ops_cosine_per_step"]
        out["cosine_maps"] = n_cos
    bar.update(1)
    bar.close()
    return out


#: the intervals of a Maze2D row (``ci_method`` of every row; :data:`fpg_gym.core.stats.CI_METHODS` names)
MAZE2D_CI_METHOD = {"collision_rate": "wilson", "success_rate": "wilson", "path_length": "t"}


def _aggregate(records: list[dict]) -> dict[str, Any]:
    n = len(records)
    hits = sum(r["collided"] for r in records)
    wins = sum(r["success"] for r in records)
    lengths = np.array([r["path_length"] for r in records])
    out = {
        "collision_rate": hits / n, "collision_rate_ci": wilson_interval(hits, n),
        "path_length": float(lengths.mean()), "path_length_ci": t_interval(lengths, lower=0.0),
        "success_rate": wins / n, "success_rate_ci": wilson_interval(wins, n), "n": n,
        "ci_method": dict(MAZE2D_CI_METHOD),
    }
    if "candidate_collisions" in records[0]:
        out["candidate_collision_rate"] = float(np.mean([r["candidate_collisions"] for r in records]))
    if "guidance_step_length" in records[0]:
        out["guidance_step_length"] = float(np.mean([r["guidance_step_length"] for r in records]))
    if "collision_steps" in records[0]:
        out["mean_collision_steps"] = float(np.mean([r["collision_steps"] for r in records]))
        out["mean_episode_steps"] = float(np.mean([r["steps"] for r in records]))
    return out


def maze2d_agent(settings: EvalSettings, method: str, policy) -> FPGPolicyWrapper:
    """The FPG agent of one table row (``method`` is a :data:`METHOD_SPECS` name)."""
    return FPGPolicyWrapper(policy, _guidance(settings, method), _sampler_config(settings, method))


def maze2d_env_kwargs(settings: EvalSettings, policy) -> dict[str, Any]:
    """``gym.make`` kwargs of the closed-loop protocol (the map comes from the episode seed)."""
    return {"map_style": settings.map_style, "horizon": policy.horizon, "goal_tolerance": settings.goal_tolerance,
            "collision_clearance": settings.collision_clearance, "max_episode_steps": settings.max_episode_steps}


def map_seed_options(seed: int) -> dict[str, int]:
    """Reset options of the closed-loop protocol: the map of episode ``seed`` is map ``seed``."""
    return {"map_seed": int(seed)}


def evaluate_closed_loop(settings: EvalSettings, policy=None, progress: bool = True,
                         num_envs: int | None = None, video_dir: str | Path | None = None) -> dict:
    """Closed-loop receding-horizon driving of ``fpg/Maze2D-v0`` with :class:`FPGPolicyWrapper`.

    Every method runs through :func:`fpg_gym.evaluate` on the same map seeds (map ``s`` and
    reset seed ``s`` for episode ``s``), ``settings.batch_maps`` envs at a time by default.
    """
    from fpg_gym.evaluation.runner import evaluate

    policy = policy or load_policy(settings.checkpoint)
    seeds = list(range(settings.map_seed_start, settings.map_seed_start + settings.closed_loop_maps))
    from fpg_gym.evaluation.workers import worker_pool

    methods: dict[str, Any] = {}
    num_envs = num_envs or settings.batch_maps
    with worker_pool(settings.backend, settings.workers, num_envs) as pool:
        for method in settings.methods:
            result = evaluate(maze2d_agent(settings, method, policy), "fpg/Maze2D-v0", seeds=seeds,
                              num_envs=num_envs, env_kwargs=maze2d_env_kwargs(settings, policy),
                              reset_options=map_seed_options, sampler_seed=settings.seed, progress=progress,
                              video_dir=video_dir, agent_name=method, backend=settings.backend,
                              ray_address=settings.ray_address, pool=pool)
            methods[method] = _closed_loop_row(result)
    return {
        "protocol": "closed_loop", "checkpoint": settings.checkpoint,
        "checkpoint_sha256": checkpoint_sha256(settings.checkpoint), "n_maps": len(seeds),
        "map_seeds": [seeds[0], seeds[-1]] if seeds else [], "map_style": settings.map_style,
        "methods": methods,
    }


def _closed_loop_row(result) -> dict[str, Any]:
    """A runner result in the ``eval maze2d`` JSON row shape (path length: clipped t interval, not the runner's)."""
    m = result.metrics
    lengths = [e.metrics["path_length"] for e in result.episodes]
    return {
        "collision_rate": m["collision"]["mean"], "collision_rate_ci": m["collision"]["ci"],
        "path_length": m["path_length"]["mean"], "path_length_ci": t_interval(lengths, lower=0.0),
        "success_rate": m["success"]["mean"], "success_rate_ci": m["success"]["ci"], "n": m["success"]["n"],
        "mean_collision_steps": m["collision_steps"]["mean"], "mean_episode_steps": m["length"]["mean"],
        "ci_method": dict(MAZE2D_CI_METHOD),
    }


def plot_trajectories(figure_path: str | Path, artefacts: dict, methods: tuple[str, ...], n_maps: int = 3) -> Path:
    """Map + TSDF + sampled candidates (thin) and the executed plan (thick), one row per map.

    The TSDF (clearance in map units, truncated at 0.2) has a colour bar; candidates, executed plans (black,
    red where they collide), start, goal and obstacles are in the legend. Rows are the first maps where the
    first and the last method disagree on collision, then the first maps.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    episodes, tsdfs, plans = artefacts["episodes"], artefacts["tsdfs"], artefacts["plans"]
    map_seeds = artefacts.get("map_seeds")
    # representative maps: the first ones where the baseline and a guided method disagree, then the first ones
    order = list(range(len(episodes)))
    first = methods[0]
    last = methods[-1]
    disagree = [i for i in order if _collides(plans[first][i]["plan"], tsdfs[i])
                != _collides(plans[last][i]["plan"], tsdfs[i])]
    chosen = (disagree + [i for i in order if i not in disagree])[:n_maps]
    fig, axes = plt.subplots(len(chosen), len(methods), figsize=(2.3 * len(methods) + 1.2, 2.3 * len(chosen) + 1.1),
                             squeeze=False, layout="constrained")
    image = None
    for r, i in enumerate(chosen):
        for c, method in enumerate(methods):
            ax = axes[r][c]
            image = ax.imshow(tsdfs[i], origin="lower", extent=(-1, 1, -1, 1), cmap="YlGn", vmin=0.0, vmax=0.2)
            ax.imshow(np.ma.masked_where(episodes[i]["map"] == 0, episodes[i]["map"]), origin="lower",
                      extent=(-1, 1, -1, 1), cmap="Greys", vmin=0, vmax=1)
            for cand in plans[method][i]["candidates"]:
                ax.plot(cand[:, 0], cand[:, 1], color="tab:blue", lw=0.7, alpha=0.6)
            plan = plans[method][i]["plan"]
            hit = _collides(plan, tsdfs[i])
            ax.plot(plan[:, 0], plan[:, 1], color="red" if hit else "black", lw=2)
            ax.plot(*episodes[i]["start"], "o", color="white", mec="black", ms=6)
            ax.plot(*episodes[i]["goal"], "*", color="gold", mec="black", ms=10)
            ax.set_xlim(-1, 1)
            ax.set_ylim(-1, 1)
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(method, fontsize=10)
            if c == 0 and map_seeds is not None:
                ax.set_ylabel(f"map {map_seeds[i]}", fontsize=9)
    bar = fig.colorbar(image, ax=axes, shrink=0.8, pad=0.02)
    bar.set_label("TSDF: clearance to the nearest obstacle (map units, truncated at 0.2)", fontsize=9)
    handles = [
        Line2D([], [], color="tab:blue", lw=0.7, alpha=0.6, label="sampled candidates"),
        Line2D([], [], color="black", lw=2, label="executed plan, collision-free"),
        Line2D([], [], color="red", lw=2, label="executed plan, collides"),
        Line2D([], [], ls="none", marker="o", color="white", mec="black", ms=6, label="start"),
        Line2D([], [], ls="none", marker="*", color="gold", mec="black", ms=10, label="goal"),
        Patch(facecolor="black", label="obstacle"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.suptitle("Maze2D open-loop plans, one held-out map per row (map width = 2 units)", fontsize=10)
    figure_path = Path(figure_path)
    figure_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(figure_path, dpi=110)
    plt.close(fig)
    return figure_path


def _collides(plan: np.ndarray, tsdf: np.ndarray) -> bool:
    return score_plan(plan, tsdf, plan[-1], 0.0, 1.0)["collided"]


def run_maze2d_eval(settings: EvalSettings, figure: str | Path | None = None, progress: bool = True,
                    video_dir: str | Path | None = None, policy=None):
    """Run the requested protocols. One protocol -> one table dict; both -> a list of them.

    ``policy``: the loaded ``settings.checkpoint`` (loaded here when None).
    """
    policy = policy or load_policy(settings.checkpoint)
    tables = []
    if "open_loop" in settings.protocols:
        table, artefacts = evaluate_open_loop(settings, policy, progress)
        tables.append(table)
        if figure:
            table["figure"] = str(plot_trajectories(figure, artefacts, settings.methods))
    if "closed_loop" in settings.protocols and settings.closed_loop_maps > 0:
        tables.append(evaluate_closed_loop(settings, policy, progress, video_dir=video_dir))
    return tables[0] if len(tables) == 1 else tables


def maze2d_bar_metrics() -> list:
    """The panels of the Maze2D bar charts (``eval maze2d``, ``train-sb3 maze2d``): collision rate, success rate
    and path length (normalised workspace units: the map spans ``[-1, 1]^2``, so its width is 2)."""
    from fpg_gym.evaluation.plots import BarMetric

    return [BarMetric("collision_rate", "collision_rate_ci", "collision rate", kind="rate"),
            BarMetric("success_rate", "success_rate_ci", "success rate", kind="rate"),
            BarMetric("path_length", "path_length_ci", "path length", unit="map units; map width = 2",
                      bounds=(0.0, None))]


def plot_tables(tables: dict | list[dict], path: str | Path) -> Path:
    """Bar charts of collision rate, success rate and path length with 95 % intervals, one figure row per protocol.

    One PNG at ``path`` whatever the number of protocols; every table gets ``"bars": str(path)``.
    """
    from fpg_gym.evaluation.plots import plot_bar_grid

    tables = tables if isinstance(tables, list) else [tables]
    path = Path(path)
    groups = [(f"{t['protocol'].replace('_', ' ')} ({t['n_maps']} maps)" if len(tables) > 1 else "", t["methods"])
              for t in tables]
    title = (f"Maze2D {tables[0]['protocol'].replace('_', ' ')}, {tables[0]['n_maps']} held-out maps"
             if len(tables) == 1 else "Maze2D, held-out maps")
    plot_bar_grid(groups, maze2d_bar_metrics(), path, title=title)
    for t in tables:
        t["bars"] = str(path)
    return path


def format_table(tables: dict | list[dict]) -> str:
    tables = tables if isinstance(tables, list) else [tables]
    lines = []
    for t in tables:
        lines.append(f"{t['protocol']} ({t['n_maps']} held-out maps, seeds {t['map_seeds'][0]}..{t['map_seeds'][1]})")
        lines.append(f"{'method':<12} {'collision':>9} {'95% CI':>15} {'path':>6} {'success':>8}")
        for m, r in t["methods"].items():
            lo, hi = r["collision_rate_ci"]
            lines.append(f"{m:<12} {r['collision_rate']:>9.3f} [{lo:5.3f}, {hi:5.3f}] {r['path_length']:>6.2f} "
                         f"{r['success_rate']:>8.3f}")
        lines.append("")
    return "\n".join(lines)


def run_demo(out_dir: Path, n_maps: int = 40, closed_loop_maps: int = 8, progress: bool = True,
             drift_maps: int = 0, cosine_maps: int = 0) -> dict:
    """``fpg-gym demo``: a small version of the table with the shipped checkpoint.

    Open loop on ``n_maps`` maps with :data:`DEMO_METHODS`, closed loop on ``closed_loop_maps`` maps with
    :data:`DEMO_CLOSED_LOOP_METHODS` (the one-probe ``fpg-paper`` row is open-loop only here: in closed loop its
    double back-propagation at every replan costs more than the other rows together). The Fisher diagnostics
    (drift per method, OPS-vs-exact normal cosine) are off: they cost more than the table itself;
    ``fpg-gym eval maze2d`` computes them (``--drift-maps``, ``--cosine-maps``).
    """

    out_dir.mkdir(parents=True, exist_ok=True)
    settings = EvalSettings(n_maps=n_maps, closed_loop_maps=closed_loop_maps, drift_maps=drift_maps,
                            cosine_maps=cosine_maps, methods=DEMO_METHODS, protocols=("open_loop",))
    figure = out_dir / "maze2d_trajectories.png"
    policy = load_policy(settings.checkpoint)
    tables = [run_maze2d_eval(settings, figure=figure, progress=progress, policy=policy)]
    if closed_loop_maps > 0:
        closed = replace(settings, methods=DEMO_CLOSED_LOOP_METHODS, protocols=("closed_loop",))
        tables.append(run_maze2d_eval(closed, progress=progress, policy=policy))
    json_path = out_dir / "maze2d_demo.json"
    plot_tables(tables, json_path.with_name(json_path.stem + "_bars.png"))  # the CLI's <json stem>_bars.png
    write_json_file(tables, json_path)
    return {"table": format_table(tables), "json": str(json_path), "figure": str(figure), "tables": tables}
