"""``python -m fpg_gym.pointmaze eval|finetune``: the PointMaze rows and the fine-tuning run."""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path

from fpg_gym.cli.args import existing_path, output_file, positive_float, positive_int
from fpg_gym.core.jsonio import write_json_file
from fpg_gym.tasks.pointmaze.env import DEFAULT_ENV_ID

__all__ = ["main"]

logger = logging.getLogger(__name__)


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m fpg_gym.pointmaze eval --json out.json [...]`` or ``... finetune --out DIR [...]``."""
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    ev = sub.add_parser("eval", help="expert and planner rows through fpg_gym.evaluate")
    ev.add_argument("--json", type=output_file, required=True, help="output JSON")
    ev.add_argument("--checkpoint", action="append", default=None,
                    help="NAME=CHECKPOINT (repeatable; default builtin=builtin:maze2d)")
    ev.add_argument("--episodes", type=positive_int, default=50)
    ev.add_argument("--replan-every", type=positive_int, nargs="+", default=[16],
                    help="control steps between plans; several values give one condition each")
    ev.add_argument("--env-id", default=DEFAULT_ENV_ID)
    ft = sub.add_parser("finetune", help="collect PointMaze expert plans and fine-tune builtin:maze2d")
    ft.add_argument("--out", required=True, help="checkpoint folder")
    ft.add_argument("--data", type=existing_path, default=None, help="dataset folder (default OUT/data)")
    ft.add_argument("--episodes", type=positive_int, default=2000)
    ft.add_argument("--steps", type=positive_int, default=400)
    ft.add_argument("--lr", type=positive_float, default=3e-4)
    args = parser.parse_args(argv)
    from fpg_gym.tasks.pointmaze.protocol import evaluate_pointmaze
    from fpg_gym.tasks.pointmaze.train import finetune_pointmaze

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if args.command == "finetune":
        finetune_pointmaze(args.out, args.data, episodes=args.episodes, steps=args.steps, lr=args.lr)
        return
    checkpoints = dict(item.split("=", 1) for item in (args.checkpoint or ["builtin=builtin:maze2d"]))
    out = {"env_id": args.env_id, "conditions": {
        f"replan_every={k}": evaluate_pointmaze(checkpoints, episodes=args.episodes, env_id=args.env_id,
                                                 replan_every=k) for k in args.replan_every}}
    path = Path(args.json)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json_file(out, path)
    logger.info("wrote %s", path)


if __name__ == "__main__":
    main()
