"""Measure the Fisher-normal estimators: accuracy (cosine to the exact normal), Fisher drift order, cost.

Usage (writes one JSON; the numbers in docs/fisher_normal.md come from it)::

    OMP_NUM_THREADS=1 python tools/measure_fisher_normal.py --json docs/results/fisher_normal.json
    OMP_NUM_THREADS=1 python tools/measure_fisher_normal.py --quick --json /tmp/fisher_normal_quick.json

Models: ``nomad`` (the NoMaD-sized random U-Net of ``fpg-gym bench latency``), ``builtin:pusht``,
``builtin:maze2d`` and ``builtin:imagenav`` (conditions from their envs' first observations,
seeds 1000+), all in float64.

1. **Cosines.** Unguided trajectories with the checkpoint's own sampler settings (K candidates,
   every reverse step); at every state the exact normal ``grad_a I_t`` (all output directions,
   double back-propagation) and each estimator's normal; ``|cos|`` on the free (non-inpainted)
   entries; median, mean and 10th percentile over states. The ``subspace`` estimator is run
   along each trajectory, so its tracked subspace is the one the sampler would have.
2. **Drift order.** At states from early, middle and late steps, the gradient ``u`` of a loss
   pulling every waypoint towards a point (:class:`AttractionLoss`); each method's step direction
   (``tg``: ``u``; the FPG variants: ``u`` projected against their normal, the subspace
   estimator with its basis tracked along the trajectory up to that step; ``fpg-ops``: the OPS
   projection), normalised to unit length on the free entries; the exact
   ``|I_t(a - s d) - I_t(a)|`` averaged over states for step lengths ``s``; the slope of log drift
   against log s (least squares) over s in [0.005, 0.2] and over [3e-4, 3e-3].
3. **Cost.** Milliseconds per normal estimate at 4 rows (one decision's K), 1 thread, against one
   forward pass (median of 3, interleaved).
4. **Chunks.** Milliseconds per exact normal at 4 rows with ``probe_chunk`` output directions per
   stacked pass (:data:`CHUNKS`; median of 3, interleaved), 1 thread.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

from fpg_gym.wrappers import FPGConfig, GuidanceContext, GuidanceLoss, GuidedSampler
from fpg_gym.wrappers.fisher import (
    fisher_estimate,
    ops_lift,
    ops_normal,
    rademacher,
    remove_component,
    row_cosine,
    subspace_probes,
    track_subspace,
)

MODELS = ("nomad", "pusht", "maze2d", "imagenav")
#: the parts of a run (``--skip`` names some of them)
PARTS = ("cosines", "drift", "cost", "chunks")
#: estimator name -> (FPGConfig.normal, probes): the rows of the cosine table
ESTIMATORS = {
    "exact-fd": ("exact-fd", None),
    "hutchinson-1 (fpg-paper)": ("hutchinson", 1),
    "hutchinson-4": ("hutchinson", 4),
    "hutchinson-8": ("hutchinson", 8),
    "hutchinson-16": ("hutchinson", 16),
    "fd-1 (former fpg-fd)": ("fd", 1),
    "subspace-8": ("subspace", 8),
    "ops (fpg-ops)": ("ops", None),
    "random direction": ("random", None),
}
#: drift methods: name -> estimator key (None: tg; 'ops': OPS projection)
DRIFT_METHODS = {"tg": None, "fpg (exact)": "exact", "fpg-fd (exact-fd)": "exact-fd",
                 "fpg-paper (hutchinson-1)": "hutchinson", "subspace-8": "subspace", "fpg-ops": "ops"}


class AttractionLoss(GuidanceLoss):
    """Squared distance of every waypoint (env units) to a target point: a task gradient on all free entries
    (a goal-reaching loss on the last waypoint is zero for Maze2D, whose endpoints are inpainted)."""

    def __init__(self, target=(0.3, -0.2)):
        self.target = torch.as_tensor(target, dtype=torch.float64)

    def per_candidate(self, actions, context):
        return (actions[..., :2] - self.target.to(actions)).pow(2).sum((1, 2))


def load_model(name: str, n_conditions: int):
    """``(policy (float64), cond (B, ...), inpainting or None, sampler settings)``."""
    if name == "nomad":
        from fpg_gym.bench.latency import _build, bench_models

        model = bench_models()[0]
        policy = _build(model).to(torch.float64)
        obs = torch.randn(n_conditions, model.n_obs_steps, model.obs_dim, generator=torch.Generator().manual_seed(0),
                          dtype=torch.float64)
        return policy, policy.encode({"obs": obs}), None, {}
    import gymnasium as gym

    import fpg_gym  # noqa: F401  (registers the envs)
    from fpg_gym.policies import load_policy

    policy = load_policy(f"builtin:{name}").to(torch.float64)
    env = {"maze2d": lambda: gym.make("fpg/Maze2D-v0"),
           "pusht": lambda: gym.make("fpg/PushT-v0", obs_type="keypoints"),
           "imagenav": lambda: gym.make("fpg/ImageNav-v0")}[name]()
    observations = []
    for i in range(n_conditions):
        obs, _ = env.reset(seed=1000 + i)
        observations.append(obs if isinstance(obs, dict) else {policy.obs_keys[0]: obs})
    env.close()
    history = {k: torch.as_tensor(np.stack([np.stack([np.asarray(o[k])] * policy.n_obs_steps) for o in observations]))
               for k in policy.obs_keys}
    for k, v in history.items():
        if v.is_floating_point():
            history[k] = v.to(torch.float64)
    with torch.no_grad():
        cond = policy.encode(history)
    settings = policy.sampler_defaults() if hasattr(policy, "sampler_defaults") else {}
    return policy, cond, policy.inpainting(history), settings


def _trajectory(policy, cond, inpainting, settings, k: int):
    cfg = FPGConfig(method="none", seed=0, num_candidates=k, tail_steps=0, **settings)
    sampler = GuidedSampler(policy, cfg)
    res = sampler.sample(cond, inpainting=inpainting, return_trajectory=True)
    traj = res.diagnostics["trajectory"]  # (B, K, S, H, A)
    b, kk, s, h, a = traj.shape
    mask = None
    if inpainting is not None:
        mask = inpainting.mask.repeat_interleave(kk, 0)
    return sampler.make_scheduler(), traj.reshape(b * kk, s, h, a), cond.repeat_interleave(kk, 0), mask


def _free(x, mask):
    return x if mask is None else x.masked_fill(mask, 0.0)


def _estimate(kind, probes_n, policy, a, tb, cond, ab, gen, state):
    """One estimator's normal at ``a`` (``state`` carries the subspace basis along a trajectory)."""
    if kind == "ops":
        with torch.no_grad():
            return ops_normal(policy.predict_eps(a, tb, cond), policy.head_weight.detach())
    if kind == "random":
        return torch.randn(a.shape, generator=gen, dtype=a.dtype)
    if kind in ("exact", "exact-fd"):
        return fisher_estimate(policy.predict_eps, a, tb, cond, ab, "exact",
                               scheme="fd" if kind == "exact-fd" else "autograd").normal
    if kind in ("hutchinson", "fd"):
        probes = torch.stack([rademacher(a.shape, gen, a.dtype) for _ in range(probes_n)])
        return fisher_estimate(policy.predict_eps, a, tb, cond, ab, probes,
                               scheme="fd" if kind == "fd" else "autograd").normal
    if kind == "subspace":
        rank = probes_n // 2
        probes, _ = subspace_probes(tuple(a.shape), probes_n, rank, state.get("basis"),
                                    lambda shape: torch.randn(shape, generator=gen, dtype=a.dtype))
        if isinstance(probes, str):
            return fisher_estimate(policy.predict_eps, a, tb, cond, ab, probes, scheme="fd").normal
        est = fisher_estimate(policy.predict_eps, a, tb, cond, ab, probes, scheme="fd", reduction="sum",
                              return_jjt=True)
        state["basis"] = track_subspace(est.jjt, rank)
        return est.normal
    raise ValueError(kind)


def measure_cosines(policy, cond, inpainting, settings, k: int) -> dict:
    scheduler, traj, cond_rows, mask = _trajectory(policy, cond, inpainting, settings, k)
    n, steps = traj.shape[:2]
    per = {name: [] for name in ESTIMATORS}
    states = {name: {} for name in ESTIMATORS}
    gen = torch.Generator().manual_seed(0)
    for i, t in enumerate(scheduler.timesteps):
        a, tb = traj[:, i], torch.full((n,), int(t))
        ab = scheduler.alphas_cumprod[t].double()
        exact = _free(_estimate("exact", None, policy, a, tb, cond_rows, ab, gen, {}), mask)
        for name, (kind, probes_n) in ESTIMATORS.items():
            g = _free(_estimate(kind, probes_n, policy, a, tb, cond_rows, ab, gen, states[name]), mask)
            per[name].append(row_cosine(g, exact).abs())
    out = {}
    for name, values in per.items():
        c = torch.cat(values).double()
        out[name] = {"median": round(float(c.median()), 4), "mean": round(float(c.mean()), 4),
                     "p10": round(float(torch.quantile(c, 0.1)), 4), "states": int(c.numel())}
    out["_states"] = {"conditions": int(cond.shape[0]), "candidates": k, "steps": steps,
                      "output_dims": int(math.prod(traj.shape[2:]))}
    return out


def measure_drift(policy, cond, inpainting, settings, k: int, quick: bool) -> dict:
    scheduler, traj, cond_rows, mask = _trajectory(policy, cond, inpainting, settings, k)
    n, steps = traj.shape[:2]
    step_ids = sorted({0, steps // 2, steps - 1}) if not quick else [steps // 2]
    big = np.geomspace(0.005, 0.2, 6)
    small = np.geomspace(3e-4, 3e-3, 4)
    lengths = np.concatenate([small, big])
    drifts = {m: np.zeros(len(lengths)) for m in DRIFT_METHODS}
    gen = torch.Generator().manual_seed(1)
    goal = AttractionLoss(target=(0.3, -0.2))
    tracked: dict[int, dict] = {}  # the subspace estimator's basis, tracked along the trajectory up to each step
    state: dict = {}
    for i, t in enumerate(scheduler.timesteps[: max(step_ids)]):
        ab = scheduler.alphas_cumprod[t].double()
        _estimate("subspace", 8, policy, traj[:, i], torch.full((n,), int(t)), cond_rows, ab, gen, state)
        tracked[i + 1] = dict(state)
    for i in step_ids:
        t = scheduler.timesteps[i]
        a, tb = traj[:, i], torch.full((n,), int(t))
        ab = scheduler.alphas_cumprod[t].double()
        x = a.clone().requires_grad_(True)
        value = goal(policy.unnormalize_action(x), GuidanceContext(batch_index=torch.arange(n)))
        (u,) = torch.autograd.grad(value.sum(), x)
        u = _free(u, mask)
        i0 = fisher_estimate(policy.predict_eps, a, tb, cond_rows, ab, "exact", with_normal=False).fds
        for method, kind in DRIFT_METHODS.items():
            if kind is None:
                d = u
            elif kind == "ops":
                with torch.no_grad():
                    q = _free(ops_normal(policy.predict_eps(a, tb, cond_rows), policy.head_weight.detach()), mask)
                d = remove_component(_free(ops_lift(u, policy.head_weight.detach()), mask), q)
            else:
                probes_n = 8 if kind == "subspace" else 1
                g = _free(_estimate(kind, probes_n, policy, a, tb, cond_rows, ab, gen, dict(tracked.get(i, {}))),
                          mask)
                d = remove_component(u, g)
            d = d / d.flatten(1).norm(dim=1).clamp_min(1e-300).reshape(-1, 1, 1)
            points = torch.cat([a - float(s) * d for s in lengths])
            est = fisher_estimate(policy.predict_eps, points, tb.repeat(len(lengths)),
                                  cond_rows.repeat(len(lengths), *([1] * (cond_rows.ndim - 1))), ab, "exact",
                                  with_normal=False, chunk=4)
            after = est.fds.reshape(len(lengths), n)
            drifts[method] += (after - i0[None]).abs().mean(1).double().numpy() / len(step_ids)
    out = {"step_lengths": [float(s) for s in lengths], "reverse_steps": step_ids, "rows": n}
    for method, values in drifts.items():
        sel_big = slice(len(small), None)
        slope_big = float(np.polyfit(np.log(lengths[sel_big]), np.log(values[sel_big]), 1)[0])
        slope_small = float(np.polyfit(np.log(small), np.log(values[: len(small)]), 1)[0])
        ref = drifts["tg"]
        j = len(small) + int(np.argmin(np.abs(big - 0.05)))
        out[method] = {"slope_0.005_0.2": round(slope_big, 3), "slope_3e-4_3e-3": round(slope_small, 3),
                       "drift": [float(v) for v in values],
                       "drift_vs_tg_at_0.05": round(float(values[j] / ref[j]), 4)}
    return out


def _timing_inputs(policy, cond):
    """The timing setting: the policy in float32 on 1 thread, 4 rows of one condition, reverse step t = 1."""
    torch.set_num_threads(1)
    p32 = policy.to(torch.float32)
    rows = 4
    c = cond[:1].to(torch.float32).repeat(rows, *([1] * (cond.ndim - 1)))
    a = torch.randn(rows, p32.horizon, p32.action_dim, generator=torch.Generator().manual_seed(0))
    return p32, a, torch.full((rows,), 1), c, p32.scheduler.alphas_cumprod[1]


def measure_cost(policy, cond, settings) -> dict:
    p32, a, tb, c, ab = _timing_inputs(policy, cond)
    gen = torch.Generator().manual_seed(0)
    fns = {"forward": lambda: p32.predict_eps(a, tb, c)}
    for kind, probes_n in (("exact", None), ("exact-fd", None), ("hutchinson", 1), ("hutchinson", 8), ("fd", 1),
                           ("subspace", 8), ("ops", None)):
        key = kind if probes_n is None else f"{kind}-{probes_n}"
        fns[key] = (lambda kind=kind, probes_n=probes_n, state={}:
                    _estimate(kind, probes_n, p32, a, tb, c, ab, gen, state))
    times = _timed_ms(fns)
    policy.to(torch.float64)
    base = statistics.median(times["forward"])
    return {key: {"ms": round(statistics.median(v), 2), "x_forward": round(statistics.median(v) / base, 2)}
            for key, v in times.items()}


def _timed_ms(fns: dict) -> dict:
    """Per function, 3 timings in ms (grad enabled) after one warm-up call each, the functions interleaved."""
    times: dict = {key: [] for key in fns}
    for fn in fns.values():  # warm-up
        with torch.enable_grad():
            fn()
    for _ in range(3):
        for key, fn in fns.items():
            start = time.perf_counter()
            with torch.enable_grad():
                fn()
            times[key].append((time.perf_counter() - start) * 1000)
    return times


#: probe_chunk values of the chunk timings (output directions per stacked pass of the exact normal)
CHUNKS = (8, 16, 64)


def measure_chunks(policy, cond) -> dict:
    """Exact normal at 4 rows, float32, 1 thread, for each ``probe_chunk`` in :data:`CHUNKS` (median of 3)."""
    p32, a, tb, c, ab = _timing_inputs(policy, cond)
    fns = {chunk: (lambda chunk=chunk: fisher_estimate(p32.predict_eps, a, tb, c, ab, "exact", chunk=chunk))
           for chunk in CHUNKS}
    times = _timed_ms(fns)
    policy.to(torch.float64)
    return {str(chunk): {"ms": round(statistics.median(v), 2)} for chunk, v in times.items()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", required=True, help="output JSON path")
    parser.add_argument("--models", default=",".join(MODELS), help=f"comma-separated subset of {MODELS}")
    parser.add_argument("--quick", action="store_true", help="fewer conditions and steps (a smoke run)")
    parser.add_argument("--skip", default="", help=f"comma-separated parts to skip: {','.join(PARTS)}")
    parser.add_argument("--update", action="store_true",
                        help="keep what --json already holds and replace only the parts measured now")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    models = [m.strip() for m in args.models.split(",") if m.strip()]
    unknown = [m for m in models if m not in MODELS]
    if unknown:
        parser.error(f"unknown models {unknown}; expected some of {MODELS}")
    skip = set(filter(None, (part.strip() for part in args.skip.split(","))))
    if skip - set(PARTS):
        parser.error(f"unknown parts {sorted(skip - set(PARTS))} in --skip; expected some of {PARTS}")
    result = {"command": " ".join([Path(sys.argv[0]).name, *(argv if argv is not None else sys.argv[1:])]),
              "device": f"cpu ({platform.processor() or platform.machine()}), torch {torch.__version__}, 1 thread",
              "dtype": "float64 (cost, chunks: float32)", "models": {}}
    if args.update and Path(args.json).exists():
        previous = json.loads(Path(args.json).read_text())
        result["models"] = previous.get("models", {})
        result["command"] = previous.get("command", "") + " ; " + result["command"]
    for name in models:
        started = time.perf_counter()
        n_cond = {"maze2d": 2, "imagenav": 4}.get(name, 3)
        if args.quick:
            n_cond = 1
        k = 4 if not args.quick else 2
        policy, cond, inpainting, settings = load_model(name, n_cond)
        entry: dict = {**result["models"].get(name, {}), "sampler_settings": settings}
        if name != "nomad":  # a shipped checkpoint: name it, and the weights measured
            from fpg_gym.policies import checkpoint_sha256

            entry["checkpoint"] = f"builtin:{name}"
            entry["checkpoint_sha256"] = checkpoint_sha256(f"builtin:{name}")
        if "cosines" not in skip:
            entry["cosines"] = measure_cosines(policy, cond, inpainting, settings, k)
            print(name, "cosines", {key: v["median"] for key, v in entry["cosines"].items() if key != "_states"},
                  flush=True)
        if "drift" not in skip:
            entry["drift"] = measure_drift(policy, cond, inpainting, settings, 2 if name == "maze2d" else k,
                                           args.quick)
            print(name, "drift slopes", {m: v["slope_0.005_0.2"] for m, v in entry["drift"].items()
                                         if isinstance(v, dict)}, flush=True)
        if "cost" not in skip:
            entry["cost_per_estimate"] = measure_cost(policy, cond, settings)
            print(name, "cost x forward", {key: v["x_forward"] for key, v in entry["cost_per_estimate"].items()},
                  flush=True)
        if "chunks" not in skip:
            entry["exact_ms_by_probe_chunk"] = measure_chunks(policy, cond)
            chunks = entry["exact_ms_by_probe_chunk"]
            print(name, "exact ms by probe_chunk", {key: v["ms"] for key, v in chunks.items()}, flush=True)
        elapsed = round(time.perf_counter() - started, 1)
        if args.update and "seconds" in entry:  # keep the first run's time; an update's time goes beside it
            entry["seconds_updates"] = [*entry.get("seconds_updates", []), elapsed]
        else:
            entry["seconds"] = elapsed
        result["models"][name] = entry
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    print("wrote", args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
