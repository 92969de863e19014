"""``fpg-gym bench latency``: per-decision latency of every sampling method, side by side.

Two randomly initialised noise predictors stand in for the paper's models:

* ``nomad``: NoMaD-sized U-Net (down_dims 64,128,256, kernel 3), 8 waypoints x 2,
  a 256-d conditioning vector;
* ``diffusion_policy``: Diffusion-Policy-sized U-Net (down_dims 256,512,1024,
  kernel 5), horizon 16 x 2, PushT low-dim conditioning (2 x 20).

For each model and step count (10 and 4), every method runs one decision (K
candidates, TFDS over the tail, blending) per round, methods interleaved round by
round so machine noise hits them alike; the median over rounds is reported.
Guided methods use a goal-reaching plus path-length loss; ``none`` runs without
guidance but with TFDS and blending on.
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

METHODS = ("none", "tg", "fpg", "fpg-ops", "fpg-fd")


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


def _decision(sampler: GuidedSampler, cond: torch.Tensor, cfg: FPGConfig) -> tuple[float, float]:
    start = time.perf_counter()
    result = sampler.sample(cond)
    blend(result.actions[0].double().numpy(), result.tfds[0].numpy(), cfg.blending, cfg.blend_temperature,
          cfg.dbscan_eps)
    total = (time.perf_counter() - start) * 1000.0
    return result.diagnostics["denoise_ms"], total


def bench_latency(repeats: int = 20, quick: bool = False, candidates: int = 4, step_counts=(10, 4),
                  progress: bool = True) -> dict:
    """Run the latency benchmark; returns ``{"device": str, "rows": [...]}`` (see module doc)."""
    if quick:
        repeats, step_counts = min(repeats, 3), (4,)
    rows = []
    models = bench_models(quick)
    bar = tqdm(total=len(models) * len(step_counts) * repeats, desc="bench latency", disable=not progress)
    for model in models:
        policy = _build(model)
        cond = policy.encode({"obs": torch.zeros(1, model.n_obs_steps, model.obs_dim)})
        goal = GoalReachingLoss(goal=[1.0, 0.0]) + PathLengthLoss(weight=0.1)
        for steps in step_counts:
            samplers = {}
            for method in METHODS:
                cfg = FPGConfig(method=method, num_inference_steps=steps, tail_steps=min(4, steps),
                                num_candidates=candidates, seed=0)
                samplers[method] = (GuidedSampler(policy, cfg, None if method == "none" else goal), cfg)
            for sampler, cfg in samplers.values():  # warm-up
                _decision(sampler, cond, cfg)
            timings: dict[str, list[tuple[float, float]]] = {m: [] for m in METHODS}
            for _ in range(repeats):
                for method, (sampler, cfg) in samplers.items():
                    timings[method].append(_decision(sampler, cond, cfg))
                bar.update(1)
            cosine = _ops_cosine(policy, cond, steps, candidates, goal)
            base = statistics.median(t for _, t in timings["none"])
            for method in METHODS:
                denoise = statistics.median(d for d, _ in timings[method])
                total = statistics.median(t for _, t in timings[method])
                rows.append({
                    "model": model.name, "method": method, "steps": steps, "candidates": candidates,
                    "denoise_ms": round(denoise, 3), "total_ms": round(total, 3),
                    "ratio_vs_none": round(total / base, 4),
                    "ops_cosine_to_exact": cosine if method == "fpg-ops" else None,
                })
    bar.close()
    return {"device": _device_string(), "torch_threads": torch.get_num_threads(), "repeats": repeats,
            "rows": rows}


def _ops_cosine(policy, cond, steps, candidates, loss) -> float:
    """Mean |cos(W W^T eps, exact grad_a I_t)| over the steps of one guided run."""
    cfg = FPGConfig(method="fpg-ops", num_inference_steps=steps, tail_steps=min(4, steps),
                    num_candidates=candidates, seed=1, measure_ops_cosine=True)
    return round(float(GuidedSampler(policy, cfg, loss).sample(cond).diagnostics["ops_cosine_to_exact"]), 4)


def _device_string() -> str:
    cpu = platform.processor() or platform.machine()
    return f"cpu ({cpu}), {torch.get_num_threads()} threads, torch {torch.__version__}"


def summarize(result: dict) -> str:
    """Markdown table of a ``bench latency`` result."""
    lines = ["| model | method | steps | K | denoise ms | total ms | x none | OPS cos |", "|---" * 8 + "|"]
    for r in result["rows"]:
        cos = "" if r["ops_cosine_to_exact"] is None else f"{r['ops_cosine_to_exact']:.3f}"
        lines.append(f"| {r['model']} | {r['method']} | {r['steps']} | {r['candidates']} | {r['denoise_ms']:.1f} "
                     f"| {r['total_ms']:.1f} | {r['ratio_vs_none']:.2f} | {cos} |")
    return "\n".join(lines)


__all__ = ["bench_latency", "summarize"]
