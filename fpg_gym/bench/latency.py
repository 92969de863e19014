"""``fpg-gym bench latency``: per-decision latency of every sampling method and Fisher-normal estimator.

Two randomly initialised noise predictors stand in for the paper's models:

* ``nomad``: NoMaD-sized U-Net (down_dims 64,128,256, kernel 3), 8 waypoints x 2,
  a 256-d conditioning vector;
* ``diffusion_policy``: Diffusion-Policy-sized U-Net (down_dims 256,512,1024,
  kernel 5), horizon 16 x 2, PushT low-dim conditioning (2 x 20).

Rows (:data:`ROWS`; ``method`` is the row's unique name, ``sampler_method`` / ``normal`` /
``num_probes`` the :class:`~fpg_gym.wrappers.FPGConfig` it runs): ``none`` (unguided, TFDS and
blending on), ``tg``, ``fpg`` (the exact Fisher normal, batched VJPs + double backward),
``fpg-fd`` (the exact normal by finite differences), ``fpg-paper`` (one Hutchinson probe, the
paper's VJP-Fisher), ``fpg[hutchinson-8]``, ``fpg[subspace-8]``, ``fpg[fd-1]`` (the former
``fpg-fd``: one probe by finite differences) and ``fpg-ops``.

For each model and step count (10 and 4), every row runs one decision (K candidates, TFDS over
the tail, blending) per round, rows interleaved round by round so machine noise hits them
alike; the median over rounds is reported with ``ratio_vs_none``, the ratio of its total to the
unguided row's at the same step count. Rows whose warm-up decision takes longer than
``slow_row_s`` get at most ``slow_repeats`` timed decisions, the warm-up included (``rounds`` in
the row says how many).
Guided rows use a goal-reaching plus path-length loss. ``cosine_to_exact`` is the median
``|cos(normal used, exact normal)|`` over the states of one guided run at the smallest step count
(two candidates).
"""

from __future__ import annotations

import platform
import statistics
import time
from dataclasses import dataclass

import torch
from tqdm.auto import tqdm

from fpg_gym.policies.native import LowdimDiffusionPolicy, LowdimPolicyConfig
from fpg_gym.wrappers.blending import blend
from fpg_gym.wrappers.guidance import GoalReachingLoss, PathLengthLoss
from fpg_gym.wrappers.sampler import FPGConfig, GuidedSampler

#: row name -> (FPGConfig.method, FPGConfig.normal, FPGConfig.num_probes)
ROWS: dict[str, tuple[str, str | None, int | None]] = {
    "none": ("none", None, None),
    "tg": ("tg", None, None),
    "fpg": ("fpg", None, None),
    "fpg-fd": ("fpg-fd", None, None),
    "fpg-paper": ("fpg-paper", None, None),
    "fpg[hutchinson-8]": ("fpg", "hutchinson", 8),
    "fpg[subspace-8]": ("fpg", "subspace", 8),
    "fpg[fd-1]": ("fpg", "fd", 1),
    "fpg-ops": ("fpg-ops", None, None),
}
METHODS = tuple(ROWS)


@dataclass
class BenchModel:
    name: str
    horizon: int
    obs_dim: int
    n_obs_steps: int
    unet: dict


def bench_models(quick: bool = False) -> list[BenchModel]:
    if quick:
        small = {"down_dims": (16, 32), "diffusion_step_embed_dim": 16, "kernel_size": 3, "n_groups": 4}
        return [BenchModel("tiny", 8, 4, 1, small)]
    return [
        BenchModel("nomad", 8, 256, 1, {"down_dims": (64, 128, 256), "diffusion_step_embed_dim": 256,
                                        "kernel_size": 3, "n_groups": 8, "cond_predict_scale": False}),
        BenchModel("diffusion_policy", 16, 20, 2, {"down_dims": (256, 512, 1024), "diffusion_step_embed_dim": 256,
                                                   "kernel_size": 5, "n_groups": 8, "cond_predict_scale": True}),
    ]


def _build(model: BenchModel) -> LowdimDiffusionPolicy:
    torch.manual_seed(0)
    cfg = LowdimPolicyConfig(horizon=model.horizon, action_dim=2, obs_dim=model.obs_dim,
                             n_obs_steps=model.n_obs_steps, n_action_steps=min(8, model.horizon), unet=model.unet)
    return LowdimDiffusionPolicy(cfg).eval()


def _config(row: str, steps: int, candidates: int, **extra) -> FPGConfig:
    method, normal, probes = ROWS[row]
    return FPGConfig(method=method, normal=normal, num_probes=probes, num_inference_steps=steps,
                     tail_steps=min(4, steps), num_candidates=candidates, seed=0, **extra)


def _decision(sampler: GuidedSampler, cond: torch.Tensor, cfg: FPGConfig) -> tuple[float, float]:
    start = time.perf_counter()
    result = sampler.sample(cond)
    blend(result.actions[0].double().numpy(), result.tfds[0].numpy(), cfg.blending, cfg.blend_temperature,
          cfg.dbscan_eps)
    total = (time.perf_counter() - start) * 1000.0
    return result.diagnostics["denoise_ms"], total


def bench_latency(repeats: int = 20, quick: bool = False, candidates: int = 4, step_counts=(10, 4),
                  progress: bool = True, rows: tuple[str, ...] | None = None, slow_row_s: float = 2.0,
                  slow_repeats: int = 3, cosines: bool = True, models: tuple[str, ...] | None = None) -> dict:
    """Run the latency benchmark; returns ``{"device": str, "rows": [...]}`` (see module doc)."""
    if not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats must be a positive integer, got {repeats!r}")
    if not isinstance(slow_repeats, int) or isinstance(slow_repeats, bool) or slow_repeats < 1:
        raise ValueError(f"slow_repeats must be a positive integer, got {slow_repeats!r}")
    names = tuple(rows) if rows is not None else METHODS
    unknown = [r for r in names if r not in ROWS]
    if unknown or "none" not in names:
        raise ValueError(f"rows must be names from {tuple(ROWS)} including 'none', got {names}")
    if quick:
        repeats, step_counts = min(repeats, 3), (4,)
    out_rows = []
    all_models = bench_models(quick)
    chosen = [m for m in all_models if models is None or m.name in models]
    if not chosen:
        raise ValueError(f"models must name some of {[m.name for m in all_models]}, got {models}")
    models = chosen
    bar = tqdm(total=len(models) * len(step_counts) * repeats, desc="bench latency", disable=not progress)
    started = time.perf_counter()
    for model in models:
        policy = _build(model)
        cond = policy.encode({"obs": torch.zeros(1, model.n_obs_steps, model.obs_dim)})
        goal = GoalReachingLoss(goal=[1.0, 0.0]) + PathLengthLoss(weight=0.1)
        cosine = _cosines(policy, cond, min(step_counts), min(candidates, 2), goal, names) if cosines else {}
        for steps in step_counts:
            samplers = {}
            for row in names:
                cfg = _config(row, steps, candidates)
                samplers[row] = (GuidedSampler(policy, cfg, None if row == "none" else goal), cfg)
            rounds = {}
            timings: dict[str, list[tuple[float, float]]] = {m: [] for m in names}
            for row, (sampler, cfg) in samplers.items():  # warm-up, and which rows are slow
                warm = _decision(sampler, cond, cfg)
                rounds[row] = repeats
                if warm[1] >= slow_row_s * 1000:  # first-call overheads are noise here: the warm-up counts
                    timings[row].append(warm)
                    rounds[row] = min(repeats, slow_repeats) - 1
            for r in range(repeats):
                for row, (sampler, cfg) in samplers.items():
                    if r < rounds[row]:
                        timings[row].append(_decision(sampler, cond, cfg))
                bar.update(1)
            base = statistics.median(t for _, t in timings["none"])
            for row in names:
                method, normal, probes = ROWS[row]
                cfg = samplers[row][1]
                denoise = statistics.median(d for d, _ in timings[row])
                total = statistics.median(t for _, t in timings[row])
                out_rows.append({
                    "model": model.name, "method": row, "sampler_method": method,
                    "normal": cfg.resolved_normal(),
                    "num_probes": cfg.resolved_num_probes("normal") if cfg.resolved_normal() in
                    ("hutchinson", "fd", "subspace") else None,
                    "steps": steps, "candidates": candidates, "rounds": len(timings[row]),
                    "denoise_ms": round(denoise, 3), "total_ms": round(total, 3),
                    "ratio_vs_none": round(total / base, 4),
                    "cosine_to_exact": cosine.get(row),
                    "ops_cosine_to_exact": cosine.get(row) if row == "fpg-ops" else None,
                })
    bar.close()
    return {"device": _device_string(), "torch_threads": torch.get_num_threads(), "repeats": repeats,
            "slow_repeats": slow_repeats, "slow_row_s": slow_row_s,
            "seconds": round(time.perf_counter() - started, 1), "rows": out_rows}


def _cosines(policy, cond, steps, candidates, loss, names) -> dict[str, float]:
    """Median |cos(normal used, exact normal)| over the states of one guided run, per FPG row."""
    out = {}
    for row in names:
        if ROWS[row][0] not in ("fpg", "fpg-fd", "fpg-paper", "fpg-ops"):
            continue
        cfg = _config(row, steps, candidates, measure_ops_cosine=True)
        value = GuidedSampler(policy, cfg, loss).sample(cond).diagnostics["normal_cosine_to_exact"]
        out[row] = None if value is None else round(float(value), 4)
    return out


def _device_string() -> str:
    cpu = platform.processor() or platform.machine()
    return f"cpu ({cpu}), {torch.get_num_threads()} threads, torch {torch.__version__}"


def summarize(result: dict) -> str:
    """Markdown table of a ``bench latency`` result."""
    lines = ["| model | row | normal | steps | K | denoise ms | total ms | x none | cos to exact |",
             "|---" * 9 + "|"]
    for r in result["rows"]:
        cos = "" if r.get("cosine_to_exact") is None else f"{r['cosine_to_exact']:.3f}"
        normal = r.get("normal") or ""
        if r.get("num_probes"):
            normal = f"{normal}-{r['num_probes']}"
        lines.append(f"| {r['model']} | {r['method']} | {normal} | {r['steps']} | {r['candidates']} "
                     f"| {r['denoise_ms']:.1f} | {r['total_ms']:.1f} | {r['ratio_vs_none']:.2f} | {cos} |")
    return "\n".join(lines)


__all__ = ["METHODS", "ROWS", "bench_latency", "summarize"]
