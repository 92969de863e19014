"""Argument types of the ``fpg-gym`` commands: every user error is caught by argparse, before any work.

argparse turns the ``ValueError`` / ``argparse.ArgumentTypeError`` of a type function into its
one-line ``fpg-gym ...: error: argument --x: ...`` message and exit status 2.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

__all__ = ["at_least", "existing_path", "non_negative_float", "non_negative_int", "output_dir", "output_file",
           "positive_float", "positive_int"]


def at_least(minimum: int):
    """An ``int`` type that refuses values below ``minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer >= {minimum}, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected an integer >= {minimum}, got {value}")
        return value

    parse.__name__ = f"int>={minimum}"
    return parse


positive_int = at_least(1)
non_negative_int = at_least(0)


def _float(text: str, ok, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
    if not ok(value) or value != value:
        raise argparse.ArgumentTypeError(f"expected {what}, got {value}")
    return value


def positive_float(text: str) -> float:
    return _float(text, lambda v: v > 0, "a number > 0")


def non_negative_float(text: str) -> float:
    return _float(text, lambda v: v >= 0, "a number >= 0")


def existing_path(text: str) -> str:
    """A file or folder that exists."""
    if not Path(text).expanduser().exists():
        raise argparse.ArgumentTypeError(f"{text!r} does not exist")
    return text


def output_dir(text: str) -> str:
    """A folder to write into: created now if missing (the command would create it anyway), so that an
    unwritable place is refused before any work is done."""
    try:
        Path(text).expanduser().mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise argparse.ArgumentTypeError(f"cannot create or use the folder {text!r}: {err.strerror or err}") from None
    if not os.access(Path(text).expanduser(), os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"cannot write to the folder {text!r}")
    return text


def output_file(text: str) -> str:
    """A file to write: its folder is created now if missing (see :func:`output_dir`)."""
    output_dir(str(Path(text).expanduser().parent))
    if Path(text).expanduser().is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder; expected a file path")
    return text
