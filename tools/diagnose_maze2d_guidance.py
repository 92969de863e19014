"""Probe why TSDF guidance leaves some Maze2D plans colliding, on validation maps.

    python tools/diagnose_maze2d_guidance.py --json out.json

The guided open loop (``fpg-gym eval maze2d --guidance-step stable --gamma 0.3 --methods none tg``) stops
improving past gamma = 0.3 (docs/guidance_study.md). This tool asks where the collisions that remain come from:

* **Each colliding candidate**, at its deepest point along the polyline: how deep it is in the wall (cells),
  the length of the segment it lies on (cells), whether both ends of that segment are clear of the walls (the
  segment jumps across a wall between two clear waypoints), and whether the unguided candidate drawn from the
  same initial noise collides too (guidance kept the route).
* **What does not change it**: the same row with a longer step (``--gammas``), a wider margin
  (``--margins``), more loss points per segment (``--subsamples``): the candidates' collision rate.
* **What blending adds**: the blended plan collides on maps where some candidate is clear; the same row
  blended by the weighted mean inside the heaviest DBSCAN cluster (``cluster``) and by the single heaviest
  candidate (``best``).

Every probe runs the published open-loop protocol with one change; same maps, same initial noise.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--checkpoint", default="builtin:maze2d")
    parser.add_argument("--json", required=True)
    parser.add_argument("--maps", type=int, default=512)
    parser.add_argument("--map-seed-start", type=int, default=901_000)
    parser.add_argument("--gamma", type=float, default=0.3, help="the stable step's gamma of the probed row")
    parser.add_argument("--gammas", type=float, nargs="*", default=[1.0, 3.0], help="longer steps to compare")
    parser.add_argument("--margins", type=float, nargs="*", default=[0.1], help="wider margins to compare")
    parser.add_argument("--subsamples", type=int, nargs="*", default=[16], help="more loss points to compare")
    parser.add_argument("--figure", default=None, help="PNG: the first maps with a colliding guided candidate")
    args = parser.parse_args(argv)

    import numpy as np
    import torch

    from fpg_gym.core.geometry import bilinear_lookup
    from fpg_gym.policies import checkpoint_sha256, load_policy
    from fpg_gym.tasks.maze2d.protocol import dense_polyline, evaluate_open_loop
    from fpg_gym.tasks.maze2d.settings import VALIDATION_SEED_END, VALIDATION_SEED_START, EvalSettings
    from fpg_gym.wrappers import FPGConfig

    last = args.map_seed_start + args.maps - 1
    if args.map_seed_start < VALIDATION_SEED_START or last >= VALIDATION_SEED_END:
        parser.error(f"a diagnosis informs choices: use validation maps in [{VALIDATION_SEED_START}, "
                     f"{VALIDATION_SEED_END}); got {args.map_seed_start}..{last}")
    if args.gamma <= 0 or any(g <= 0 for g in args.gammas):
        parser.error("gammas must be > 0 (stable step lengths in workspace units)")
    torch.set_num_threads(1)
    policy = load_policy(args.checkpoint)
    cell = 2.0 / policy.config.map_size

    def run(methods: tuple[str, ...], blending: str = "weighted", **change):
        settings = EvalSettings(checkpoint=args.checkpoint, n_maps=args.maps, map_seed_start=args.map_seed_start,
                                methods=methods, protocols=("open_loop",), drift_maps=0, cosine_maps=0,
                                guidance_step="stable", gamma=args.gamma,
                                sampler=replace(FPGConfig(), blending=blending))
        return evaluate_open_loop(replace(settings, **change), policy=policy, progress=False)

    def row(result, method: str) -> dict:
        r = result[0]["methods"][method]
        return {k: r[k] for k in ("collision_rate", "collision_rate_ci", "candidate_collision_rate", "path_length")}

    def crossings(candidates: np.ndarray, tsdf: np.ndarray) -> list[dict | None]:
        """Per candidate ``(H, 2)``: None when clear, else where along it the polyline is deepest in a wall."""
        out = []
        for plan in candidates:
            spacing = 0.25 * cell
            pieces = [dense_polyline(plan[j:j + 2], spacing) for j in range(len(plan) - 1)]
            clear = [bilinear_lookup(tsdf, p) for p in pieces]
            worst = int(np.argmin([c.min() for c in clear]))
            if clear[worst].min() > 0.0:
                out.append(None)
                continue
            ends = bilinear_lookup(tsdf, plan[worst:worst + 2])
            out.append({"segment": worst, "depth_cells": float(-clear[worst].min() / cell),
                        "segment_cells": float(np.linalg.norm(plan[worst + 1] - plan[worst]) / cell),
                        "both_ends_clear": bool((ends > 0.0).all())})
        return out

    started = time.perf_counter()
    base = run(("none", "tg"))
    episodes, tsdfs, plans = base[1]["episodes"], base[1]["tsdfs"], base[1]["plans"]
    hits, unguided_too, expert_segments = [], [], []
    for i in range(len(episodes)):
        guided = crossings(plans["tg"][i]["candidates"], tsdfs[i])
        unguided = crossings(plans["none"][i]["candidates"], tsdfs[i])
        for k, hit in enumerate(guided):
            if hit is not None:
                hits.append(hit)
                unguided_too.append(unguided[k] is not None)
        traj = episodes[i]["trajectory"]
        expert_segments.extend(np.linalg.norm(np.diff(traj, axis=0), axis=1) / cell)
    all_segments = np.concatenate([np.linalg.norm(np.diff(p["candidates"], axis=1), axis=-1).ravel()
                                   for p in plans["tg"]]) / cell
    depth = np.array([h["depth_cells"] for h in hits])
    seg = np.array([h["segment_cells"] for h in hits])
    n_maps = len(episodes)
    cand_hit = np.array([[c is not None for c in crossings(p["candidates"], tsdfs[i])]
                         for i, p in enumerate(plans["tg"])])
    plan_hit = np.array([crossings(p["plan"][None], tsdfs[i])[0] is not None for i, p in enumerate(plans["tg"])])
    out = {
        "command": "python tools/diagnose_maze2d_guidance.py " + " ".join(argv if argv is not None else sys.argv[1:]),
        "checkpoint": args.checkpoint, "checkpoint_sha256": checkpoint_sha256(args.checkpoint),
        "map_seeds": [args.map_seed_start, last], "n_maps": n_maps, "gamma": args.gamma,
        "units": {"gamma": "workspace units per reverse step (the stable step)", "cells": f"map cells ({cell} units)"},
        "rows": {"none": row(base, "none"), "tg": row(base, "tg")},
        "colliding_candidates": {"n": len(hits), "of": int(cand_hit.size), **({
            "depth_cells_median": float(np.median(depth)),
            "fraction_at_most_half_a_cell_deep": float(np.mean(depth <= 0.5 + 1e-9)),
            "segment_cells_median": float(np.median(seg)),
            "fraction_segment_longer_than_4_cells": float(np.mean(seg > 4.0)),
            "fraction_both_segment_ends_clear": float(np.mean([h["both_ends_clear"] for h in hits])),
            "fraction_unguided_same_noise_collides": float(np.mean(unguided_too)),
        } if hits else {})},
        "segments": {"expert_median_cells": float(np.median(expert_segments)),
                     "expert_max_cells": float(np.max(expert_segments)),
                     "tg_candidates_median_cells": float(np.median(all_segments)),
                     "tg_candidates_fraction_longer_than_4_cells": float(np.mean(all_segments > 4.0))},
        "maps": {"all_candidates_collide": float(cand_hit.all(1).mean()),
                 "some_candidate_collides": float(cand_hit.any(1).mean()),
                 "plan_collides_with_a_clear_candidate": float((plan_hit & ~cand_hit.all(1)).mean())},
        "probes": {},
    }
    probes = {f"gamma {g:g}": {"gamma": g} for g in args.gammas}
    probes.update({f"margin {m:g}": {"margin": m} for m in args.margins})
    probes.update({f"{s} loss points per segment": {"subsamples": s} for s in args.subsamples})
    for name, change in probes.items():
        t = time.perf_counter()
        out["probes"][name] = {**row(run(("tg",), **change), "tg"), "seconds": round(time.perf_counter() - t, 1)}
        print(name, out["probes"][name]["candidate_collision_rate"], flush=True)
    for mode in ("cluster", "best"):
        t = time.perf_counter()
        out["probes"][f"blending {mode}"] = {**row(run(("tg",), blending=mode), "tg"),
                                             "seconds": round(time.perf_counter() - t, 1)}
        print("blending", mode, out["probes"][f"blending {mode}"]["collision_rate"], flush=True)
    if args.figure:
        shown = [i for i in range(n_maps) if cand_hit[i].any()][:6]
        _figure(args.figure, shown, episodes, tsdfs, plans, crossings, [args.map_seed_start + i for i in shown],
                args.gamma)
        out["figure"] = args.figure
    out["seconds"] = round(time.perf_counter() - started, 1)
    Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    return 0


def _figure(path, shown, episodes, tsdfs, plans, crossings, seeds, gamma) -> None:
    """Each shown map: the guided candidates, the segment where a colliding one is deepest in a wall in red."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    cols = 3
    rows = (len(shown) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.2 * rows + 0.9), squeeze=False, layout="constrained")
    for ax in axes.flat[len(shown):]:
        ax.axis("off")
    for ax, i, seed in zip(axes.flat, shown, seeds, strict=False):
        ax.imshow(np.ma.masked_where(episodes[i]["map"] == 0, episodes[i]["map"]), origin="lower",
                  extent=(-1, 1, -1, 1), cmap="Greys", vmin=0, vmax=1)
        ax.plot(*episodes[i]["trajectory"].T, color="0.5", ls="--", lw=1)
        candidates = plans["tg"][i]["candidates"]
        for cand, hit in zip(candidates, crossings(candidates, tsdfs[i]), strict=True):
            ax.plot(cand[:, 0], cand[:, 1], ".-", color="tab:blue", lw=0.8, ms=2, alpha=0.7)
            if hit is not None:
                j = hit["segment"]
                ax.plot(cand[j:j + 2, 0], cand[j:j + 2, 1], color="red", lw=2.2)
        ax.plot(*episodes[i]["start"], "o", color="white", mec="black", ms=6)
        ax.plot(*episodes[i]["goal"], "*", color="gold", mec="black", ms=10)
        ax.set(xlim=(-1, 1), ylim=(-1, 1), title=f"map {seed}")
        ax.set_xlabel("x (workspace units)", fontsize=8)
        ax.set_ylabel("y (workspace units)", fontsize=8)
        ax.tick_params(labelsize=7)
    label = f"tg candidates (stable step, gamma {gamma:g})"
    handles = [Line2D([], [], color="tab:blue", marker=".", lw=0.8, label=label),
               Line2D([], [], color="red", lw=2.2, label="segment where a candidate is deepest in a wall"),
               Line2D([], [], color="0.5", ls="--", lw=1, label="A* expert"),
               Patch(facecolor="black", label="obstacle")]
    fig.legend(handles=handles, loc="outside lower center", ncol=2, fontsize=8)
    fig.suptitle("Guided Maze2D candidates that still collide (validation maps)", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
