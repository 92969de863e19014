"""``fpg-gym compare A.json:ROW B.json:ROW``: the paired difference of two rows run on the same episodes.

Reads two saved route-suite tables (``fpg-gym eval imagenav``, ``fpg-gym study guidance --env imagenav``; the
same file twice for two rows of one table), pairs the rows episode by episode and prints ``ROW_A - ROW_B`` per
metric, with two 95 % Student-t intervals: over the per-episode differences and over the per-route means (the
route as the cluster; see :mod:`fpg_gym.evaluation.paired`). Nothing is rerun.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from fpg_gym.cli.args import output_file, positive_int
from fpg_gym.cli.output import read_json, save_json

__all__ = ["DEFAULT_METRICS", "add_parser", "compare_rows", "format_comparison", "row_spec"]

#: the metrics compared when ``--metrics`` is not given
DEFAULT_METRICS = ("success", "collisions", "spl")


def row_spec(text: str) -> tuple[str, str]:
    """``PATH:ROW`` -> ``(PATH, ROW)``; the path must exist (argparse type)."""
    path, sep, row = text.rpartition(":")
    if not sep or not path or not row:
        raise argparse.ArgumentTypeError(f"expected PATH.json:ROW (e.g. docs/results/imagenav_eval.json:nomad), "
                                         f"got {text!r}")
    if not Path(path).expanduser().is_file():
        raise argparse.ArgumentTypeError(f"{path!r} is not a file")
    return path, row


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("compare", help="paired difference of two saved rows (same episodes), per episode and "
                                       "per route")
    p.add_argument("first", type=row_spec, help="PATH.json:ROW, the row A of A - B")
    p.add_argument("second", type=row_spec, help="PATH.json:ROW, the row B (a study row may be METHOD@GAMMA)")
    p.add_argument("--metrics", nargs="+", default=list(DEFAULT_METRICS),
                   help="per-episode metrics to compare (default: %(default)s)")
    p.add_argument("--first-repeats", type=positive_int, default=None, metavar="N",
                   help="compare the first N repeats of every route of both rows (runs with different --repeats "
                        "and the same --seed-start share those episodes)")
    p.add_argument("--json", type=output_file, default=None, help="also write the comparison here")
    p.set_defaults(func=run)


def _check_same_episodes(first: dict, second: dict, names: tuple[str, str], prefix: bool) -> None:
    """Refuse tables of different episodes; with ``prefix`` (``--first-repeats``) the seed ranges only need the
    same start (``seeds`` is ``[first, last]``)."""
    for key in ("env_id", "route_suite", "seeds"):
        a, b = first.get(key), second.get(key)
        if prefix and key == "seeds" and a is not None and b is not None:
            a, b = a[0], b[0]
        if a is not None and b is not None and a != b:
            raise ValueError(f"the two tables ran different episodes: {key} {a} in {names[0]}, {b} in {names[1]}")


def compare_rows(first: tuple[str, str], second: tuple[str, str],
                 metrics: list[str] | tuple[str, ...] = DEFAULT_METRICS,
                 repeats: int | None = None) -> dict[str, Any]:
    """The comparison ``fpg-gym compare`` prints, as a JSON-ready dict (``first`` / ``second``: ``(path, row)``;
    ``repeats``: only the first that many repeats of every route)."""
    from fpg_gym.evaluation.paired import PAIRED_BY, first_repeats, paired_difference, row_by_route

    if not metrics:
        raise ValueError("expected at least one metric")
    tables = read_json(first[0]), read_json(second[0])
    if all(isinstance(t, dict) for t in tables):
        _check_same_episodes(*tables, names=(first[0], second[0]), prefix=repeats is not None)
    rows = row_by_route(tables[0], first[1]), row_by_route(tables[1], second[1])
    if repeats is not None:
        rows = first_repeats(rows[0], repeats), first_repeats(rows[1], repeats)
    out: dict[str, Any] = {"first": {"json": first[0], "row": first[1]},
                           "second": {"json": second[0], "row": second[1]}, "difference": "first - second",
                           "first_repeats": repeats, "metrics": {}}
    for metric in metrics:
        out["metrics"][metric] = {by: paired_difference(*rows, metric, by=by).to_dict() for by in PAIRED_BY}
    some = next(iter(out["metrics"].values()))["route"]
    out["episodes"], out["routes"] = some["episodes"], some["routes"]
    return out


def format_comparison(result: dict[str, Any]) -> str:
    """The printed table: one line per metric, the mean and both 95 % intervals."""
    a, b = result["first"]["row"], result["second"]["row"]
    lines = [f"{a} - {b}: {result['episodes']} paired episodes on {result['routes']} routes, "
             "mean [95% Student-t interval]",
             "| metric | difference | per episode | per route (clustered) |", "|---|---|---|---|"]
    for metric, entry in result["metrics"].items():
        ep, rt = entry["episode"], entry["route"]
        lines.append(f"| {metric} | {ep['mean']:+.3f} | [{ep['ci'][0]:+.3f}, {ep['ci'][1]:+.3f}] "
                     f"| [{rt['ci'][0]:+.3f}, {rt['ci'][1]:+.3f}] |")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    result = compare_rows(args.first, args.second, args.metrics, args.first_repeats)
    save_json(result, args.json)
    print(format_comparison(result))
    return 0
