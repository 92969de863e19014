"""``fpg-gym join A.json B.json ... --json OUT.json``: one ImageNav table from runs on consecutive repeats.

A row too slow to run at once (the exact Fisher normal: 48 minutes per 3 repeats on a laptop CPU) runs in pieces,
``--repeats 3`` then ``--repeats 3 --seed-start 3``, ...; this joins the pieces into the table a single run with
the first piece's seed start and the total repeats would have written (the same episodes, the aggregates
recomputed from the per-episode values, and its bar chart ``<json stem>_bars.png`` beside it), so ``fpg-gym
compare`` pairs it with longer runs. Nothing is rerun.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from fpg_gym.cli.args import existing_path, output_file
from fpg_gym.cli.output import plot_path, read_json, save_json

__all__ = ["add_parser", "run"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("join", help="one ImageNav table from runs of the same rows on consecutive repeats")
    p.add_argument("tables", nargs="+", type=existing_path,
                   help="eval imagenav JSONs, in seed order: each --seed-start is the previous one's plus its "
                        "--repeats")
    p.add_argument("--json", type=output_file, required=True, help="write the joined table here (not an input)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fpg_gym.tasks.imagenav.protocol import format_imagenav_table, join_imagenav_tables, plot_imagenav_bars

    out = Path(args.json).expanduser().resolve()
    if any(Path(t).expanduser().resolve() == out for t in args.tables):
        raise ValueError(f"--json {args.json} is one of the tables to join; write the joined table elsewhere")
    table = join_imagenav_tables([read_json(t) for t in args.tables])
    table["joined_from"] = [{**entry, "path": path} for entry, path in zip(table["joined_from"], args.tables,
                                                                            strict=True)]
    table["bars"] = str(plot_imagenav_bars(table, plot_path(args.json, "bars")))
    save_json(table, args.json)
    print(format_imagenav_table(table))
    return 0
