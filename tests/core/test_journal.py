"""``fpg_gym.core.journal.RowJournal``: rows survive an interrupt, and a journal is never mixed with other
settings or thrown away silently."""

from __future__ import annotations

import json

import pytest

from fpg_gym.core.journal import RowJournal, journal_path

SETTINGS = {"repeats": 3, "routes": ("a", "b"), "checkpoint_sha256": "ab" * 32}


def test_rows_are_saved_after_each_add_and_kept_on_resume(tmp_path):
    out = tmp_path / "table.json"
    journal = RowJournal(out, SETTINGS)
    assert journal.path == journal_path(out) == tmp_path / "table.json.partial" and not journal.path.exists()
    journal.add("nomad", {"success": 0.5})
    assert json.loads(journal.path.read_text()) == {"settings": {**SETTINGS, "routes": ["a", "b"]},
                                                    "rows": {"nomad": {"success": 0.5}}}
    again = RowJournal(out, {**SETTINGS, "routes": ["a", "b"]}, resume=True)  # tuples and lists are the same
    assert "nomad" in again and again.rows == {"nomad": {"success": 0.5}}
    again.add("full", {"success": 0.75})
    assert list(json.loads(journal.path.read_text())["rows"]) == ["nomad", "full"]
    with pytest.raises(ValueError, match="'full' is already in"):
        again.add("full", {})
    again.finish()
    assert not journal.path.exists() and not list(tmp_path.iterdir())  # no temporary file left either
    assert RowJournal(out, SETTINGS, resume=True).rows == {}  # --resume without a journal starts afresh


def test_refuses_to_drop_or_mix_a_journal(tmp_path):
    out = tmp_path / "table.json"
    RowJournal(out, SETTINGS).add("nomad", {"success": 0.5})
    with pytest.raises(FileExistsError, match=r"partial run of this table \(rows: nomad\); pass --resume"):
        RowJournal(out, SETTINGS)
    with pytest.raises(ValueError, match="other settings \\(repeats: 3 in the journal, 10 now\\)"):
        RowJournal(out, {**SETTINGS, "repeats": 10}, resume=True)
    with pytest.raises(ValueError, match="checkpoint_sha256: 'abab"):
        RowJournal(out, {**SETTINGS, "checkpoint_sha256": "cd" * 32}, resume=True)
    with pytest.raises(ValueError, match="seed_start: '<missing>' in the journal, 5 now"):
        RowJournal(out, {**SETTINGS, "seed_start": 5}, resume=True)
    assert list(json.loads(journal_path(out).read_text())["rows"]) == ["nomad"]  # untouched by the refusals
    journal_path(out).write_text("not json")
    with pytest.raises(ValueError, match="is not a row journal"):
        RowJournal(out, SETTINGS, resume=True)
    with pytest.raises(TypeError, match="resume must be a bool"):
        RowJournal(tmp_path / "other.json", SETTINGS, resume="yes")
