"""The ``fpg-gym`` command line: ``demo``, ``bench``, ``collect``, ``train``, ``eval``, ``study``, ``train-sb3``,
``plot``, ``compare``, ``join``.

One module per command group (:mod:`~fpg_gym.cli.demo`, :mod:`~fpg_gym.cli.bench`,
:mod:`~fpg_gym.cli.collect`, :mod:`~fpg_gym.cli.train`, :mod:`~fpg_gym.cli.eval`,
:mod:`~fpg_gym.cli.study`, :mod:`~fpg_gym.cli.train_sb3`, :mod:`~fpg_gym.cli.plot`,
:mod:`~fpg_gym.cli.compare`, :mod:`~fpg_gym.cli.join`), each with ``add_parser(subparsers)``; the defaults
come from the torch-free settings dataclasses, and every command imports what it needs when it runs, so
``fpg-gym --help`` loads neither torch nor a task's simulation.
"""

from __future__ import annotations

import argparse
import logging
import sys

from fpg_gym.cli import bench, collect, compare, demo, join, plot, study, train, train_sb3
from fpg_gym.cli import eval as eval_cmd

__all__ = ["build_parser", "main"]


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``fpg-gym CMD: error: ... (see fpg-gym CMD --help)``, exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="fpg-gym", description=__doc__.splitlines()[0])
    parser.add_argument("-v", "--verbose", action="store_true")
    parser.add_argument("--debug", action="store_true", help="show the full traceback of an error")
    sub = parser.add_subparsers(dest="command", required=True)
    for group in (demo, bench, collect, train, eval_cmd, study, train_sb3, plot, compare, join):
        group.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING)
    try:
        return args.func(args)
    except KeyboardInterrupt:
        if args.debug:
            raise
        print(f"fpg-gym {args.command}: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError) as err:  # user errors: bad settings, checkpoints, paths; not bugs
        if args.debug:
            raise
        text = " ".join(str(err).split()) or type(err).__name__
        print(f"fpg-gym {args.command}: error: {text} (--debug shows the traceback)", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
