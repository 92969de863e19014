"""A row-by-row journal, so that a long table survives an interrupt and ``--resume`` continues it.

A table command (``fpg-gym eval imagenav --json out.json``) computes its rows one after another, each from its
own seeds, so a finished row does not depend on the rows after it. After every row the command writes the rows
so far, with the settings that made them, to ``out.json.partial`` (atomically: a temporary file, then a rename).
When the table is complete the journal is removed and the table written as usual.

* Run again without ``--resume`` while a journal exists: refused with a one-line error naming the journal and its
  rows (nothing is thrown away silently).
* ``--resume``: the journal's rows are kept and only the missing ones are run, if the journal was written with
  the same settings (checkpoint sha256s included); any difference is refused, naming the first key that differs.
  With no journal, ``--resume`` starts from the beginning.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["RowJournal", "journal_path"]

SUFFIX = ".partial"


def journal_path(output: str | Path) -> Path:
    """The journal of the table written to ``output``: ``<output>.partial`` beside it."""
    output = Path(output)
    return output.with_name(output.name + SUFFIX)


def _first_difference(old: Mapping[str, Any], new: Mapping[str, Any]) -> str | None:
    for key in sorted(set(old) | set(new)):
        if old.get(key, "<missing>") != new.get(key, "<missing>"):
            return f"{key}: {old.get(key, '<missing>')!r} in the journal, {new.get(key, '<missing>')!r} now"
    return None


class RowJournal:
    """Finished rows of one table, keyed by row name, saved after each :meth:`add`.

    Args:
        output: the table's output path; the journal is ``<output>.partial``.
        settings: everything that determines the rows (JSON-serialisable; compared as JSON, so tuples and lists
            are the same). Leave out what only orders or names the rows.
        resume: keep the rows of an existing journal written with the same settings.

    Raises:
        FileExistsError: a journal exists and ``resume`` is False.
        ValueError: ``resume`` and the journal's settings differ from ``settings``, or the journal is not one.
    """

    def __init__(self, output: str | Path, settings: Mapping[str, Any], resume: bool = False):
        if not isinstance(resume, bool):
            raise TypeError(f"resume must be a bool, got {resume!r}")
        self.path = journal_path(output)
        self.settings = json.loads(json.dumps(dict(settings)))  # normalised: tuples -> lists
        self.rows: dict[str, Any] = {}
        if not self.path.exists():
            return
        try:
            saved = json.loads(self.path.read_text())
            saved_settings, saved_rows = saved["settings"], saved["rows"]
        except (ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"{self.path} is not a row journal ({exc}); delete it to start again") from exc
        if not resume:
            raise FileExistsError(f"{self.path} holds a partial run of this table (rows: {', '.join(saved_rows)}); "
                                  "pass --resume to continue it, or delete it to start again")
        difference = _first_difference(saved_settings, self.settings)
        if difference is not None:
            raise ValueError(f"{self.path} was written with other settings ({difference}); run the same command "
                             "with --resume, or delete the journal to start again")
        self.rows = dict(saved_rows)

    def __contains__(self, name: str) -> bool:
        return name in self.rows

    def add(self, name: str, row: Any) -> None:
        """Record a finished row and save the journal (atomically)."""
        if name in self.rows:
            raise ValueError(f"row {name!r} is already in {self.path}")
        self.rows[name] = row
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(self.path.name + ".tmp")
        tmp.write_text(json.dumps({"settings": self.settings, "rows": self.rows}, default=str) + "\n")
        os.replace(tmp, self.path)

    def finish(self) -> None:
        """The table is written: remove the journal."""
        self.path.unlink(missing_ok=True)
