"""``fpg-gym eval pusht``: Diffusion Policy's PushT protocol for baseline and FPG rows.

Protocol (Diffusion Policy's ``PushTKeypointsRunner``): closed-loop receding horizon on
``fpg/PushT-v0``, at most 300 steps, score = the episode's max reward, fixed evaluation seeds
(Diffusion Policy's test seeds start at 100000; training data uses seeds below that). The env's
``obs_type`` and the observation handed to the policy follow from the checkpoint's inputs
(:mod:`fpg_gym.tasks.pusht.obs_mapping`: keypoints for ``builtin:pusht`` and DP low-dim policies,
``pixels_agent_pos`` for LeRobot and DP image policies, ``environment_state_agent_pos`` for LeRobot
state policies), or from ``PushTEvalSettings.obs_type``; both are recorded in the JSON's
``protocol``. Every row runs the same checkpoint with the same K, sampler and number of steps
through :func:`fpg_gym.evaluate`:

* ``none``: unguided DDPM, first candidate executed (Diffusion Policy draws one sample).
* ``none+blend``: unguided, TFDS blending of the K candidates (ablation).
* ``fpg-ops`` / ``fpg``: the Fisher-normal part of the sampler's injected noise is removed
  at every step (FPG without a task loss, as in the paper's PushT row), then TFDS blending.

Intervals (95 %, named per row under ``ci_method``): Wilson for the success rate, Student-t clipped to
``[0, 1]`` for the mean score (an episode's score is its max reward ``min(coverage / 0.95, 1)``, in ``[0, 1]``);
normal for the paired differences (unbounded).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

from fpg_gym.policies import checkpoint_sha256, load_policy
from fpg_gym.tasks.pusht.obs_mapping import PushTObsMapping, pusht_obs_mapping
from fpg_gym.tasks.pusht.settings import PUSHT_METHODS, PushTEvalSettings
from fpg_gym.wrappers import FPGConfig, FPGPolicyWrapper

__all__ = ["PUSHT_METHODS", "PushTEvalSettings", "policy_obs_mapping", "pusht_agent", "run_pusht_eval",
           "format_pusht_table", "plot_pusht_bars"]

#: the intervals of a PushT row (:data:`fpg_gym.core.stats.CI_METHODS` names)
PUSHT_CI_METHOD = {"mean_score": "t", "success_rate": "wilson"}

def _sampler_settings(settings: PushTEvalSettings, policy) -> dict[str, Any]:
    defaults = policy.sampler_defaults() if hasattr(policy, "sampler_defaults") else {}
    steps = int(settings.num_inference_steps or defaults.get("num_inference_steps", 10))
    return {"num_inference_steps": steps, "scheduler": settings.scheduler,
            "tail_steps": min(FPGConfig().tail_steps, steps)}


def policy_obs_mapping(policy, obs_type: str = "auto") -> PushTObsMapping:
    """The ``fpg/PushT-v0`` obs_type and observation mapping for ``policy`` (its ``obs_keys`` and ``obs_shapes``)."""
    try:
        shapes = policy.obs_shapes
    except NotImplementedError as err:
        raise ValueError(f"{type(policy).__name__} declares no obs_shapes, so no PushT observation can be matched to "
                         f"it") from err
    return pusht_obs_mapping(policy.obs_keys, shapes, obs_type)


def pusht_agent(settings: PushTEvalSettings, method: str, policy,
                mapping: PushTObsMapping | None = None) -> FPGPolicyWrapper:
    """The agent of one table row; ``mapping`` (default: :func:`policy_obs_mapping` of ``settings.obs_type``)
    feeds it."""
    sampler_method, blending = PUSHT_METHODS[method]
    cfg = replace(FPGConfig(), method=sampler_method, blending=blending, num_candidates=settings.num_candidates,
                  **_sampler_settings(settings, policy))
    mapping = mapping or policy_obs_mapping(policy, settings.obs_type)
    return FPGPolicyWrapper(policy, None, cfg, obs_adapter=mapping)


def run_pusht_eval(settings: PushTEvalSettings, policy=None, out_dir: str | Path | None = None,
                   video: str | Path | None = None, progress: bool = True) -> dict[str, Any]:
    """Evaluate every row of ``settings.methods``; returns the ``eval pusht`` JSON object.

    ``video`` writes a GIF of each row's first episode there; ``out_dir`` (if given) gets the
    bar chart ``pusht_eval_bars.png`` (:func:`plot_pusht_bars`; the CLI writes ``<json stem>_bars.png``).
    """
    from fpg_gym.core.stats import t_interval
    from fpg_gym.evaluation.runner import evaluate

    policy = policy or load_policy(settings.checkpoint)
    mapping = policy_obs_mapping(policy, settings.obs_type)  # before any env is made: a misfit fails here
    seeds = list(range(settings.seed_start, settings.seed_start + settings.episodes))
    env_kwargs = {**mapping.env_kwargs, "max_episode_steps": settings.max_episode_steps}
    if video is not None:
        env_kwargs.update(visualization_width=settings.video_size, visualization_height=settings.video_size)
    from fpg_gym.evaluation.workers import worker_pool

    rows: dict[str, Any] = {}
    with worker_pool(settings.backend, settings.workers, settings.num_envs) as pool:
        results = {method: evaluate(pusht_agent(settings, method, policy, mapping), "fpg/PushT-v0", seeds=seeds,
                                    num_envs=settings.num_envs, env_kwargs=env_kwargs,
                                    sampler_seed=settings.sampler_seed, progress=progress, video_dir=video,
                                    agent_name=method, backend=settings.backend, ray_address=settings.ray_address,
                                    pool=pool)
                   for method in settings.methods}
    for method, result in results.items():
        m = result.metrics
        scores = [e.metrics["score"] for e in result.episodes]
        rows[method] = {
            "mean_score": m["score"]["mean"], "mean_score_ci": t_interval(scores, lower=0.0, upper=1.0),
            "success_rate": m["success"]["mean"], "success_rate_ci": m["success"]["ci"], "n": m["score"]["n"],
            "mean_episode_steps": m["length"]["mean"], "wall_time_s": result.wall_time_s,
            "scores": scores, "ci_method": dict(PUSHT_CI_METHOD),
        }
    table: dict[str, Any] = {
        "checkpoint": settings.checkpoint, "checkpoint_sha256": checkpoint_sha256(settings.checkpoint),
        "n_episodes": len(seeds), "seeds": [seeds[0], seeds[-1]],
        "protocol": {**mapping.describe(), "max_episode_steps": settings.max_episode_steps,
                     "num_candidates": settings.num_candidates, **_sampler_settings(settings, policy),
                     "n_action_steps": policy.n_action_steps, "score": "max reward over the episode"},
        "methods": rows,
    }
    if "none" in rows:
        table["paired_difference_vs_none"] = {
            m: _paired_difference(rows["none"]["scores"], r["scores"]) for m, r in rows.items() if m != "none"
        }
    if out_dir is not None:
        table["figure"] = str(plot_pusht_bars(table, Path(out_dir) / "pusht_eval_bars.png"))
    return table


def plot_pusht_bars(table: dict[str, Any], path: str | Path) -> Path:
    """Bar chart of an ``eval pusht`` table: mean score (max reward ``min(coverage / 0.95, 1)``, in ``[0, 1]``)
    and success rate (coverage > 0.95), with their 95 % intervals."""
    from fpg_gym.evaluation.plots import BarMetric, plot_table_bars

    metrics = [BarMetric("mean_score", "mean_score_ci", "mean score", unit="coverage / 0.95, capped at 1",
                         bounds=(0.0, 1.0)),
               BarMetric("success_rate", "success_rate_ci", "success rate", kind="rate")]
    return plot_table_bars(table["methods"], metrics, path, title=f"PushT, {table['n_episodes']} episodes")


def _paired_difference(base: list[float], other: list[float]) -> dict[str, Any]:
    """Mean per-seed score difference ``other - base`` with its 95 % interval (same seeds)."""
    import numpy as np

    from fpg_gym.core.stats import mean_interval

    diff = np.asarray(other, dtype=float) - np.asarray(base, dtype=float)
    return {"mean": float(diff.mean()), "ci": mean_interval(diff), "n": int(len(diff))}


def format_pusht_table(table: dict[str, Any]) -> str:
    lines = [f"PushT ({table['n_episodes']} episodes, seeds {table['seeds'][0]}..{table['seeds'][1]}, "
             f"{table['checkpoint']})",
             f"{'method':<14} {'score':>6} {'95% CI':>15} {'success':>8}"]
    for name, r in table["methods"].items():
        lo, hi = r["mean_score_ci"]
        lines.append(f"{name:<14} {r['mean_score']:>6.3f} [{lo:5.3f}, {hi:5.3f}] {r['success_rate']:>8.3f}")
    for name, d in table.get("paired_difference_vs_none", {}).items():
        lo, hi = d["ci"]
        lines.append(f"{name} - none (paired): {d['mean']:+.3f} [{lo:+.3f}, {hi:+.3f}]")
    return "\n".join(lines)
