"""``fpg-gym plot RESULT.json``: redraw the bar chart of a saved table, without rerunning anything.

The chart is a pure function of the JSON: the same figure the command that wrote the JSON draws, at the same
place (``<json stem>_bars.png`` next to it, or ``--out``). It knows the tables of ``eval maze2d`` (one or both
protocols), ``eval pusht``, ``eval imagenav`` and ``train-sb3 maze2d``; the JSON itself is not changed.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from fpg_gym.cli.args import existing_path, output_file
from fpg_gym.cli.output import plot_path

__all__ = ["TABLE_KINDS", "add_parser", "plot_result", "table_kind"]

#: the tables ``fpg-gym plot`` draws, and the command that writes each
TABLE_KINDS = {"maze2d": "eval maze2d", "pusht": "eval pusht", "imagenav": "eval imagenav",
               "sb3": "train-sb3 maze2d"}


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plot", help="redraw the bar chart of a saved eval / train-sb3 table (JSON)")
    p.add_argument("json", type=existing_path,
                   help="a table written by " + ", ".join(f"fpg-gym {c}" for c in TABLE_KINDS.values()))
    p.add_argument("--out", type=output_file, default=None, help="PNG to write (default: <json stem>_bars.png)")
    p.set_defaults(func=run)


def table_kind(obj: Any) -> str:
    """Which :data:`TABLE_KINDS` table ``obj`` (a loaded JSON) is; ``ValueError`` for anything else."""
    if isinstance(obj, list) and obj and all(isinstance(t, Mapping) and "protocol" in t for t in obj):
        return "maze2d"
    if isinstance(obj, Mapping):
        if obj.get("protocol") in ("open_loop", "closed_loop") and "methods" in obj:
            return "maze2d"
        if "agents" in obj and obj.get("env_id") == "fpg/Maze2D-v0":
            return "sb3"
        if obj.get("env_id") == "fpg/ImageNav-v0" and "methods" in obj:
            return "imagenav"
        rows = obj.get("methods")
        if isinstance(rows, Mapping) and rows and all("mean_score" in r for r in rows.values()):
            return "pusht"
    raise ValueError("not a table fpg-gym plot knows (expected the JSON of "
                     + ", ".join(f"`fpg-gym {c}`" for c in TABLE_KINDS.values()) + ")")


def plot_result(obj: Any, path: str | Path) -> Path:
    """Draw the bar chart of a loaded table ``obj`` to ``path``."""
    kind = table_kind(obj)
    if kind == "maze2d":
        from fpg_gym.tasks.maze2d.protocol import plot_tables

        return plot_tables(obj, path)
    if kind == "pusht":
        from fpg_gym.tasks.pusht.protocol import plot_pusht_bars

        return plot_pusht_bars(obj, path)
    if kind == "imagenav":
        from fpg_gym.tasks.imagenav.protocol import plot_imagenav_bars

        return plot_imagenav_bars(obj, path)
    from fpg_gym.baselines.sb3 import plot_sb3_bars

    return plot_sb3_bars(obj, path)


def run(args: argparse.Namespace) -> int:
    try:
        obj = json.loads(Path(args.json).read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{args.json} is not JSON: {err}") from err
    out = args.out or plot_path(args.json, "bars")
    print(plot_result(obj, out))
    return 0
