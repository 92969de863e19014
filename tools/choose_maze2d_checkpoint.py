"""Choose a Maze2D planner checkpoint on validation maps: the unguided open-loop table of each candidate.

    python tools/choose_maze2d_checkpoint.py --json docs/results/maze2d_checkpoint_choice.json \
        --map-seed-start 900300 --maps 256 runs/maze2d_v4/checkpoints/step_012000 runs/maze2d_v4 ...

Each candidate (a checkpoint folder, or ``builtin:maze2d``) plans one unguided start-to-goal plan per
validation map with the published protocol (``fpg-gym eval maze2d``'s open loop: 10 DDPM steps, K = 4,
TFDS blending). The rule: the lowest collision rate; on a tie, the one listed first. The JSON records every
row with its sha256, the rule and the chosen sha256, which is what ``builtin:maze2d`` ships
(``tests/test_checkpoint_provenance.py`` ties the two together).

The maps must be validation maps (``[VALIDATION_SEED_START, VALIDATION_SEED_END)``): this is a choice.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("candidates", nargs="+", help="checkpoint folders (or builtin:NAME), in tie-break order")
    parser.add_argument("--json", required=True, help="output JSON (refuses to overwrite without --force)")
    parser.add_argument("--maps", type=int, default=256)
    parser.add_argument("--map-seed-start", type=int, default=900_300)
    parser.add_argument("--force", action="store_true")
    args = parser.parse_args(argv)

    import torch

    from fpg_gym.policies import load_policy
    from fpg_gym.tasks.maze2d.protocol import evaluate_open_loop
    from fpg_gym.tasks.maze2d.settings import VALIDATION_SEED_END, VALIDATION_SEED_START, EvalSettings

    last = args.map_seed_start + args.maps - 1
    if args.map_seed_start < VALIDATION_SEED_START or last >= VALIDATION_SEED_END:
        parser.error(f"choosing a checkpoint needs validation maps, seeds in [{VALIDATION_SEED_START}, "
                     f"{VALIDATION_SEED_END}); got {args.map_seed_start}..{last}")
    out = Path(args.json)
    if out.exists() and not args.force:
        parser.error(f"{out} exists; pass --force to replace it")
    torch.set_num_threads(1)
    rows = []
    for source in args.candidates:
        started = time.perf_counter()
        settings = EvalSettings(checkpoint=source, n_maps=args.maps, map_seed_start=args.map_seed_start,
                                protocols=("open_loop",), methods=("none",), drift_maps=0, cosine_maps=0)
        table, _ = evaluate_open_loop(settings, policy=load_policy(source), progress=False)
        row = table["methods"]["none"]
        summary_file = Path(source) / "train_summary.json"
        step = json.loads(summary_file.read_text())["step"] if summary_file.is_file() else None
        rows.append({"candidate": source, "candidate_sha256": table["checkpoint_sha256"], "train_step": step,
                     "collision_rate": row["collision_rate"], "collision_rate_ci": row["collision_rate_ci"],
                     "success_rate": row["success_rate"], "path_length": row["path_length"],
                     "candidate_collision_rate": row["candidate_collision_rate"],
                     "seconds": round(time.perf_counter() - started, 1)})
        print(f"{source}: collision {row['collision_rate']:.3f}, success {row['success_rate']:.3f}", flush=True)
    best = min(range(len(rows)), key=lambda i: (rows[i]["collision_rate"], i))
    given = argv if argv is not None else sys.argv[1:]
    result = {"command": "python tools/choose_maze2d_checkpoint.py " + " ".join(given),
              "map_seeds": [args.map_seed_start, last], "protocol": "open_loop, method none (eval maze2d's)",
              "rule": "lowest collision rate; ties: the candidate listed first",
              "rows": rows, "chosen": rows[best]["candidate"], "chosen_sha256": rows[best]["candidate_sha256"]}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print("chosen:", rows[best]["candidate"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
