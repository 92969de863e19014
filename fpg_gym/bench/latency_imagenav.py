"""``fpg-gym bench latency --policy builtin:imagenav``: the paper's efficiency table on a real navigation policy.

Per decision of the NoMaD-style policy on a real ``fpg/ImageNav-v0`` observation (first route of the suite,
after a few expert steps), through :class:`~fpg_gym.wrappers.FPGPolicyWrapper` exactly as the evaluation runs it:

* ``nomad``: unguided, K = 8, first sample executed, no TFDS (NoMaD itself);
* ``vjp-fisher``: exact FPG (Fisher normal by double back-propagation), the navigation guidance, K = 8;
* ``fpg-ops``: FPG-OPS with the same guidance, K = 8, TFDS blending;
* ``fpg-ops-no-tfds``: the same guidance and projection, first candidate executed, no TFDS (the projection's own
  cost, without the uncertainty signal);
* ``full``: FPG-OPS + TFDS blending with K = 4 (the paper's K), the configuration of the 100 ms goal;
* ``fpg-exact`` (only when asked for, ``rows=``): the same guidance projected against the exact Fisher normal
  (sampler ``fpg``, every one of the chunk's 16 output directions by batched VJPs, K = 8, TFDS blending): the
  ``nomad+fpg-exact`` evaluation row's sampler, seconds per decision on a CPU;

each at 10 and 4 reverse steps (DDIM). Reported per row: ``encode_ms`` (observation and goal encoders plus the
transformer, measured on its own), ``denoise_ms`` (the reverse chain with guidance and TFDS), ``total_ms`` (one
whole decision: encoding, sampling, blending, conversion to the env action). Rows are interleaved round by round
and the medians over rounds are reported, so machine noise hits them alike.
"""

from __future__ import annotations

import platform
import statistics
import time
from dataclasses import replace
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

__all__ = ["DEFAULT_ROWS", "ROWS", "bench_imagenav_latency", "summarize_imagenav_latency"]

#: row -> (sampler method, blending, K, TFDS)
ROWS: dict[str, tuple[str, str, int, bool]] = {
    "nomad": ("none", "first", 8, False),
    "vjp-fisher": ("fpg-paper", "weighted", 8, True),  # the paper's VJP-Fisher: one probe, double backward
    "fpg-ops": ("fpg-ops", "weighted", 8, True),
    "fpg-ops-no-tfds": ("fpg-ops", "first", 8, False),
    "full": ("fpg-ops", "weighted", 4, True),
    "fpg-exact": ("fpg", "weighted", 8, True),  # the exact Fisher normal (16 VJPs per chunk): only when asked for
}
#: the rows run by default (the published table)
DEFAULT_ROWS = ("nomad", "vjp-fisher", "fpg-ops", "fpg-ops-no-tfds", "full")


def _observation(route: str | None, warm_steps: int) -> tuple[dict[str, np.ndarray], Any]:
    import gymnasium as gym

    import fpg_gym  # noqa: F401
    from fpg_gym.tasks.imagenav.expert import expert_waypoint
    from fpg_gym.tasks.imagenav.routes import list_routes

    env = gym.make("fpg/ImageNav-v0")
    try:
        obs, _ = env.reset(seed=0, options={"route": route or list_routes()[0]})
        for _ in range(warm_steps):
            obs, *_ = env.step(expert_waypoint(env.unwrapped))
        return {k: np.asarray(v).copy() for k, v in obs.items()}, env.unwrapped.camera
    finally:
        env.close()


def bench_imagenav_latency(policy: str | Any = "builtin:imagenav", repeats: int = 20, step_counts=(10, 4),
                           route: str | None = None, progress: bool = True,
                           rows: tuple[str, ...] = DEFAULT_ROWS) -> dict[str, Any]:
    """Run the benchmark; returns ``{"device", "torch_threads", "repeats", "rows": [...], "targets": {...}}``.

    ``rows``: which of :data:`ROWS` to time (``nomad``, the reference of every ratio, always among them)."""
    from fpg_gym.policies import load_policy
    from fpg_gym.tasks.imagenav.policy import imagenav_sampler_config
    from fpg_gym.tasks.imagenav.protocol import ImageNavEvalSettings, _guidance
    from fpg_gym.wrappers import FPGPolicyWrapper

    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    unknown = [r for r in rows if r not in ROWS]
    if unknown or not rows:
        raise ValueError(f"rows must be some of {', '.join(ROWS)}, got {list(rows)}")
    rows = ("nomad", *[r for r in dict.fromkeys(rows) if r != "nomad"])
    adapter = load_policy(policy) if isinstance(policy, str) else policy
    if not hasattr(adapter, "predict_distance") or not hasattr(adapter, "scheduler_config"):
        raise ValueError(f"bench latency --policy needs an ImageNav diffusion policy, got {type(adapter).__name__}")
    obs, camera = _observation(route, warm_steps=5)
    guidance = _guidance(ImageNavEvalSettings(), camera)
    history = {k: torch.as_tensor(obs[k])[None, None] for k in adapter.obs_keys}
    agents: dict[tuple[str, int], FPGPolicyWrapper] = {}
    for steps in step_counts:
        for name in rows:
            method, blending, k, tfds = ROWS[name]
            cfg = imagenav_sampler_config(adapter, method=method, blending=blending, num_candidates=k,
                                          num_inference_steps=steps, scheduler="ddim", seed=0)
            cfg = replace(cfg, tail_steps=steps if tfds else 0)
            agents[(name, steps)] = FPGPolicyWrapper(adapter, None if method == "none" else guidance, cfg)
    timings: dict[tuple[str, int], list[dict[str, float]]] = {key: [] for key in agents}
    encode_ms: list[float] = []
    bar = tqdm(total=repeats + 1, desc="bench latency (imagenav)", disable=not progress)
    for round_index in range(repeats + 1):  # round 0 warms up and is dropped
        t0 = time.perf_counter()
        with torch.no_grad():
            adapter.encode(history)
        encode = (time.perf_counter() - t0) * 1000.0
        for key, agent in agents.items():
            agent.reset(1)
            agent.predict(obs)
            decision = agent.last_decisions[0]
            if round_index:
                timings[key].append(decision.timings)
        if round_index:
            encode_ms.append(encode)
        bar.update(1)
    bar.close()
    table = []
    for (name, steps), values in timings.items():
        method, blending, k, tfds = ROWS[name]
        table.append({"row": name, "method": method, "blending": blending, "candidates": k, "steps": steps,
                     "tfds": tfds,
                     "denoise_ms": round(statistics.median(v["denoise_ms"] for v in values), 2),
                     "total_ms": round(statistics.median(v["total_ms"] for v in values), 2)})
    enc = round(statistics.median(encode_ms), 2)
    by = {(r["row"], r["steps"]): r for r in table}
    targets: dict[str, Any] = {"encode_ms": enc}
    if 10 in step_counts and 4 in step_counts and "fpg-ops" in rows:
        targets["fpg-ops@4 faster than nomad@10"] = by[("fpg-ops", 4)]["total_ms"] < by[("nomad", 10)]["total_ms"]
    for steps in step_counts:
        for row in ("fpg-ops", "fpg-ops-no-tfds"):
            if row in rows:
                ratio = by[(row, steps)]["total_ms"] / by[("nomad", steps)]["total_ms"]
                targets[f"{row} / nomad at {steps} steps (<= 1.3)"] = round(ratio, 3)
        if "fpg-exact" in rows:
            ratio = by[("fpg-exact", steps)]["total_ms"] / by[("nomad", steps)]["total_ms"]
            targets[f"fpg-exact / nomad at {steps} steps (<= 2)"] = round(ratio, 3)
    if 4 in step_counts and "full" in rows:
        targets["full (K=4, 4 steps) total ms (< 100)"] = by[("full", 4)]["total_ms"]
    from fpg_gym.policies.loading import checkpoint_sha256

    return {"benchmark": "imagenav_latency", "policy": policy if isinstance(policy, str) else type(policy).__name__,
            "policy_sha256": checkpoint_sha256(policy) if isinstance(policy, str) else None,
            "device": f"cpu ({platform.processor() or platform.machine()})", "torch_threads": torch.get_num_threads(),
            "torch": torch.__version__, "repeats": repeats, "encode_ms": enc, "rows": table, "targets": targets}


def summarize_imagenav_latency(result: dict[str, Any]) -> str:
    """Markdown table of a :func:`bench_imagenav_latency` result."""
    lines = ["| row | method | K | steps | denoise ms | total ms |", "|---" * 6 + "|"]
    for r in result["rows"]:
        lines.append(f"| {r['row']} | {r['method']} | {r['candidates']} | {r['steps']} | {r['denoise_ms']:.1f} "
                     f"| {r['total_ms']:.1f} |")
    return "\n".join(lines)
