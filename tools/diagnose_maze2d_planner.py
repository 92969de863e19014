"""Probe what limits a Maze2D planner's unguided open-loop plans, on validation maps (and on training maps).

    python tools/diagnose_maze2d_planner.py --checkpoint builtin:maze2d --json out.json

Each probe changes one thing against the published protocol (``fpg-gym eval maze2d``'s open loop: 10 DDPM
steps, K = 4, TFDS blending) and reports the plans' collision rate: the sampler (one candidate; DDIM-10;
DDPM-25 and -100), training maps instead of validation maps (over- or under-fitting), and the expert's own
plans under the same scoring. For the published protocol it also reports how deep the colliding plans go
(their minimum TSDF clearance along the polyline, in cells).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

VARIANTS = {
    "published (DDPM-10, K=4)": {},
    "one candidate (K=1)": {"num_candidates": 1},
    "DDIM-10": {"scheduler": "ddim"},
    "DDPM-25": {"num_inference_steps": 25},
    "DDPM-100": {"num_inference_steps": 100},
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--checkpoint", default="builtin:maze2d")
    parser.add_argument("--json", required=True)
    parser.add_argument("--maps", type=int, default=64)
    parser.add_argument("--map-seed-start", type=int, default=900_200)
    parser.add_argument("--train-seed-start", type=int, default=0)
    args = parser.parse_args(argv)

    import numpy as np
    import torch

    from fpg_gym.policies import checkpoint_sha256, load_policy
    from fpg_gym.tasks.maze2d.protocol import evaluate_open_loop, score_plan
    from fpg_gym.tasks.maze2d.settings import VALIDATION_SEED_END, VALIDATION_SEED_START, EvalSettings
    from fpg_gym.wrappers import FPGConfig

    last = args.map_seed_start + args.maps - 1
    if args.map_seed_start < VALIDATION_SEED_START or last >= VALIDATION_SEED_END:
        parser.error(f"a diagnosis informs choices: use validation maps in [{VALIDATION_SEED_START}, "
                     f"{VALIDATION_SEED_END}); got {args.map_seed_start}..{last}")
    torch.set_num_threads(1)
    policy = load_policy(args.checkpoint)
    cell = 2.0 / policy.config.map_size

    def table(start: int, **sampler):
        settings = EvalSettings(checkpoint=args.checkpoint, n_maps=args.maps, map_seed_start=start,
                                methods=("none",), protocols=("open_loop",), drift_maps=0, cosine_maps=0,
                                sampler=replace(FPGConfig(), **sampler))
        return evaluate_open_loop(settings, policy=policy, progress=False)

    def rates(result) -> dict:
        row = result[0]["methods"]["none"]
        return {k: row[k] for k in ("collision_rate", "collision_rate_ci", "path_length", "candidate_collision_rate")}

    out = {"command": "python tools/diagnose_maze2d_planner.py " + " ".join(argv if argv is not None else sys.argv[1:]),
           "checkpoint": args.checkpoint, "checkpoint_sha256": checkpoint_sha256(args.checkpoint),
           "map_seeds": [args.map_seed_start, last], "probes": {}}
    for name, sampler in VARIANTS.items():
        started = time.perf_counter()
        result = table(args.map_seed_start, **sampler)
        out["probes"][name] = {**rates(result), "seconds": round(time.perf_counter() - started, 1)}
        if name.startswith("published"):
            artefacts = result[1]
            plan_clear, expert_clear, expert_hits = [], [], []
            for i, episode in enumerate(artefacts["episodes"]):
                tsdf = artefacts["tsdfs"][i]
                plan_clear.append(score_plan(artefacts["plans"]["none"][i]["plan"], tsdf, episode["goal"], 0.0,
                                             0.05)["min_clearance"])
                expert = score_plan(episode["trajectory"], tsdf, episode["goal"], 0.0, 0.05)
                expert_clear.append(expert["min_clearance"])
                expert_hits.append(expert["collided"])
            depth = -np.array([c for c in plan_clear if c <= 0.0]) / cell  # cells into the wall
            out["expert"] = {"collision_rate": float(np.mean(expert_hits)),
                             "min_clearance_cells_min": float(np.min(expert_clear) / cell),
                             "min_clearance_cells_median": float(np.median(expert_clear) / cell)}
            out["colliding_plans"] = {"n": int(depth.size),
                                      "fraction_less_than_half_a_cell_deep": float(np.mean(depth < 0.5)),
                                      "fraction_more_than_one_cell_deep": float(np.mean(depth > 1.0))}
        print(name, out["probes"][name]["collision_rate"], flush=True)
    out["training_maps"] = {"map_seeds": [args.train_seed_start, args.train_seed_start + args.maps - 1],
                            **rates(table(args.train_seed_start))}
    print("training maps", out["training_maps"]["collision_rate"])
    Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
