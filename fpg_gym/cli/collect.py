"""``fpg-gym collect maze2d|pusht|imagenav``: expert demonstrations for training."""

from __future__ import annotations

import argparse

from fpg_gym.cli.args import non_negative_float, non_negative_int, positive_int
from fpg_gym.cli.output import write_json

__all__ = ["add_parser", "run"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    collect = sub.add_parser("collect", help="write expert demonstrations")
    collect.add_argument("env", choices=["maze2d", "pusht", "imagenav"])
    collect.add_argument("--episodes", type=positive_int, required=True)
    collect.add_argument("--out", required=True,
                         help="maze2d: .npz file; pusht, imagenav: zarr store (DP replay-buffer layout)")
    collect.add_argument("--seed-start", type=non_negative_int, default=None)
    collect.add_argument("--horizon", type=positive_int, default=32, help="maze2d: waypoints per plan")
    collect.add_argument("--map-style", default="mixed", help="maze2d: obstacle style")
    collect.add_argument("--images", action="store_true", help="pusht: also store data/img (96x96 RGB)")
    collect.add_argument("--keep-failures", action="store_true", help="pusht: keep episodes the expert fails")
    collect.add_argument("--max-steps", type=positive_int, default=None,
                         help="pusht (300), imagenav (400): episode step limit")
    collect.add_argument("--scenes", default="train", choices=["train", "suite"],
                         help="imagenav: procedural training scenes, or the suite's scenes with random start/goal")
    collect.add_argument("--noise", type=non_negative_float, default=0.3,
                         help="imagenav: waypoint noise (m) during noise bursts")
    collect.add_argument("--reset-distribution", default="gym-pusht", choices=["gym-pusht", "legacy"],
                         help="pusht: reset distribution (see docs/envs/pusht.md)")
    collect.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.env == "imagenav":
        from fpg_gym.tasks.imagenav.data import collect_imagenav

        summary = collect_imagenav(args.out, args.episodes, seed_start=args.seed_start or 0, scenes=args.scenes,
                                   noise=args.noise, max_steps=args.max_steps or 400, progress=True)
        write_json(summary)
        return 0
    from fpg_gym.tasks.maze2d.data import TRAIN_SEED_START

    seed_start = TRAIN_SEED_START if args.seed_start is None else args.seed_start
    if args.env == "pusht":
        from fpg_gym.tasks.pusht.data import collect_pusht

        summary = collect_pusht(args.episodes, args.out, seed_start, images=args.images,
                                keep_failures=args.keep_failures, max_steps=args.max_steps or 300,
                                reset_distribution=args.reset_distribution, progress=True)
        write_json(summary)
        return 0
    from fpg_gym.tasks.maze2d.data import collect_maze2d

    path = collect_maze2d(args.out, episodes=args.episodes, seed_start=seed_start, horizon=args.horizon,
                          map_style=args.map_style, progress=True)
    print(f"wrote {args.episodes} episodes to {path}")
    return 0
