"""``fpg-gym demo``: the main job, a small Maze2D comparison with the shipped checkpoint."""

from __future__ import annotations

import argparse
from pathlib import Path

from fpg_gym.cli.args import output_dir

__all__ = ["add_parser", "run"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    demo = sub.add_parser("demo", help="small Maze2D comparison with the shipped checkpoint (about 1.5 min on 2 cores)")
    demo.add_argument("--out", type=output_dir, default="fpg-gym-demo", help="output folder (JSON + figure)")
    demo.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fpg_gym.tasks.maze2d.protocol import run_demo

    result = run_demo(Path(args.out))
    print(result["table"])
    print(f"\nwrote {result['json']} and {result['figure']}")
    return 0
