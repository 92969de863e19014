"""Every results JSON records the sha256 of the checkpoint it names, and that is the checkpoint shipped now
(or, for ``bench loaders``, the committed test fixture; or, for a run folder, a candidate that a committed
checkpoint choice evaluated: a probe's checkpoint, kept outside the package).

Results of a replaced checkpoint live in ``docs/results/history/<name>/`` beside that checkpoint's model card
(``MODEL_CARD.md``, or one ``MODEL_CARD_<name>.md`` per checkpoint where several were replaced together; each
card's title names its checkpoint and its text gives the sha256): there the recorded
sha256 is the card's for that checkpoint (under its builtin name or a folder holding the same weights), and for
every other checkpoint the shipped one or a version retired later, which another history folder's card documents
(the step-18,000 ImageNav tables ran with the v2 ViNT-style baseline, retired since).

Results commands write ``checkpoint_sha256`` themselves; results from before that were stamped from git
history by ``tools/stamp_checkpoint_sha256.py`` (tested here on a scratch repository). A retrained checkpoint
therefore fails this test until its results are re-run.
"""

from __future__ import annotations

import functools
import hashlib
import json
import re
import subprocess
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"
KEYS = ("checkpoint", "regression_checkpoint", "policy")


def _named_checkpoints(node: Any, found: list[tuple[str, Any, Any]]) -> list[tuple[str, Any, Any]]:
    """(source, recorded sha256 or a missing marker, its dict) for every checkpoint a JSON names."""
    if isinstance(node, list):
        for item in node:
            _named_checkpoints(item, found)
    elif isinstance(node, dict):
        for key, value in node.items():
            if key == "training":
                continue  # train-sb3's training record echoes its settings (the table names what it loaded)
            if key in KEYS and isinstance(value, str):
                recorded = node.get(f"{key}_sha256", node.get("checkpoint_sha256") if key == "checkpoint" else None)
                recorded = recorded or node.get("sha256")  # bench loaders: one sha256 per fixture row
                if isinstance(recorded, dict):  # {"diffusion": ..., "regression": ...}
                    recorded = recorded.get("diffusion" if key == "checkpoint" else "regression")
                found.append((value, recorded, node))
            elif key == "checkpoints" and isinstance(value, dict):
                shas = node.get("checkpoints_sha256") or node.get("checkpoint_sha256") or {}
                found.extend((src, shas.get(name), node) for name, src in value.items())
            else:
                _named_checkpoints(value, found)
    return found


def _fixture_sha256(name: str) -> str | None:
    """sha256 of the weights of a committed test fixture named by its stem (``bench loaders`` rows)."""
    import lzma

    data = ROOT / "tests" / "data"
    if (data / name / "model.safetensors").is_file():
        return hashlib.sha256((data / name / "model.safetensors").read_bytes()).hexdigest()
    if (data / name / "model.safetensors.xz").is_file():  # the bench reads the decompressed weights
        return hashlib.sha256(lzma.decompress((data / name / "model.safetensors.xz").read_bytes())).hexdigest()
    if (data / f"{name}.ckpt").is_file():
        return hashlib.sha256((data / f"{name}.ckpt").read_bytes()).hexdigest()
    if (data / f"{name}.ckpt.xz").is_file():  # the loaders read the decompressed file
        return hashlib.sha256(lzma.decompress((data / f"{name}.ckpt.xz").read_bytes())).hexdigest()
    return None


def _shipped_sha256(source: str) -> str | None:
    if not source.startswith("builtin:"):
        return None
    weights = ROOT / "policies" / "builtin" / source[len("builtin:"):] / "model.safetensors"
    return hashlib.sha256(weights.read_bytes()).hexdigest() if weights.is_file() else None


HISTORY = RESULTS / "history"


@functools.cache
@functools.cache
def _probe_sha256() -> frozenset[str]:
    """The sha256 of every candidate a committed checkpoint choice evaluated (``*_choice*.json`` rows).

    A probe's checkpoint stays outside the package, but its choice JSON records it by sha256, so results that
    describe it (its offline diagnosis, the chosen one's test row before it is shipped) can name it by its run
    folder: the sha256 still ties them to the one file the choice evaluated.
    """
    return frozenset(row["candidate_sha256"] for path in RESULTS.glob("*_choice*.json")
                     for row in json.loads(path.read_text()).get("rows", []) if "candidate_sha256" in row)


@functools.cache
def _probe_runs() -> frozenset[str]:
    """The run-folder names (``nomad_v6`` of ``nomad_v6/checkpoints/step_024000``) of every candidate a committed
    checkpoint choice evaluated.

    A schedule probe measures a run's other kept checkpoints offline (``imagenav_diagnosis_v5_step006000.json``):
    they were never candidates, so no choice records their sha256, but they come from a run whose candidate a
    choice did evaluate, and their JSON records their own sha256 (64 hex digits, checked below).
    """
    return frozenset(Path(row["candidate"]).parent.parent.name for path in RESULTS.glob("*_choice*.json")
                     for row in json.loads(path.read_text()).get("rows", [])
                     if "candidate_sha256" in row and Path(row["candidate"]).parent.name == "checkpoints")


def _kept_checkpoint_of_a_probe_run(source: str, recorded: str) -> bool:
    """Whether ``source`` is a ``<run>/checkpoints/step_NNNNNN`` folder of a run in :func:`_probe_runs`, recorded
    by a well-formed sha256."""
    folder = Path(source)
    return (folder.parent.name == "checkpoints" and re.fullmatch(r"step_\d{6}", folder.name) is not None
            and folder.parent.parent.name in _probe_runs() and re.fullmatch(r"[0-9a-f]{64}", recorded) is not None)


def key_of(node: dict, source: str) -> str:
    """The key under which ``node`` names ``source`` (``checkpoint``, ``regression_checkpoint`` or ``policy``)."""
    return next(key for key in KEYS if node.get(key) == source)


def _history_cards(path: Path) -> dict[str, str]:
    """{checkpoint source: sha256} of the model cards (``MODEL_CARD*.md``) of the history folder holding ``path``
    (empty outside the history)."""
    if HISTORY not in path.parents:
        return {}
    folder = HISTORY / path.relative_to(HISTORY).parts[0]
    if (folder / RETIRED_SETTING).exists():
        return {}  # a retired setting of the shipped checkpoints (no retired weights): checked as current results
    cards = {}
    for card_file in sorted(folder.glob("MODEL_CARD*.md")):
        card = card_file.read_text(encoding="utf-8")
        source = re.search(r"^# `(builtin:[\w-]+)`", card, re.M)
        sha = re.search(r"sha256\s*`?([0-9a-f]{64})`?", card)
        assert source and sha, f"{card_file} must name its checkpoint in the title and give its sha256"
        cards[source.group(1)] = sha.group(1)
    assert cards, f"{folder} holds no MODEL_CARD*.md"
    return cards


#: the note of a history folder whose results used the shipped checkpoints with a setting retired since
RETIRED_SETTING = "RETIRED_SETTING.md"


def test_a_retired_setting_folder_names_the_shipped_checkpoint_and_no_card():
    """Such a folder says which shipped checkpoint its results used (its sha256) and holds no model card."""
    folders = [f for f in HISTORY.iterdir() if (f / RETIRED_SETTING).exists()]
    assert folders  # the leading-spacing ImageNav tables
    for folder in folders:
        note = (folder / RETIRED_SETTING).read_text(encoding="utf-8")
        shipped = {_shipped_sha256(f"builtin:{p.name}") for p in (ROOT / "policies" / "builtin").iterdir()}
        assert any(sha and sha in note for sha in shipped) and not list(folder.glob("MODEL_CARD*.md")), folder


@functools.cache
def _retired_sha256(source: str) -> frozenset[str]:
    """The sha256 of every retired version of ``source`` that a history folder's model card documents."""
    return frozenset(sha for folder in HISTORY.iterdir() if folder.is_dir()
                     for name, sha in _history_cards(folder / "x.json").items() if name == source)


@pytest.mark.parametrize("path", sorted(RESULTS.rglob("*.json")), ids=lambda p: p.relative_to(RESULTS).as_posix())
def test_results_record_the_shipped_checkpoint_sha256(path):
    cards = _history_cards(path)
    for source, recorded, node in _named_checkpoints(json.loads(path.read_text()), []):
        if recorded is None and node.get("checkpoint_sha256", "missing") is None:
            continue  # recorded as null: the command did not load it (train-sb3 without diffusion rows)
        if recorded is None and node.get(f"{key_of(node, source)}_sha256", "missing") is None:
            continue  # the same for one checkpoint of several (eval imagenav without a vint row)
        assert recorded, f"{path.name}: no sha256 recorded for checkpoint {source!r}"
        card = next(((name, sha) for name, sha in cards.items() if source == name or recorded == sha), None)
        if card is not None:  # a replaced checkpoint's results
            assert recorded == card[1], f"{path}: {source} is not the checkpoint of its history folder's card"
            assert recorded != _shipped_sha256(card[0]), f"{path}: history of {card[0]} names the shipped weights"
            continue
        shipped = _shipped_sha256(source) or _fixture_sha256(source)
        if cards and recorded != shipped and recorded in _retired_sha256(source):
            continue  # history that also used another checkpoint retired since, documented in its own folder
        if shipped is not None:
            assert recorded == shipped, f"{path.name}: {source} is not the checkpoint shipped now: re-run its command"
        else:  # a run folder: byte-identical to a shipped one, a probe's candidate that a choice evaluated, or
            # another kept checkpoint of that candidate's run (a schedule probe's offline rows)
            shipped_now = {_shipped_sha256(f"builtin:{p.name}") for p in (ROOT / "policies" / "builtin").iterdir()}
            assert recorded in shipped_now | _probe_sha256() or _kept_checkpoint_of_a_probe_run(source, recorded), \
                f"{path.name}: {source!r}'s sha256 matches no shipped checkpoint and no candidate of a choice JSON"


def _git(repo: Path, *args: str) -> None:
    subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args], cwd=repo, check=True,
                   capture_output=True)


def test_stamp_tool_proves_from_git_history_or_refuses(tmp_path, load_tool):
    stamp = load_tool("stamp_checkpoint_sha256")
    repo = tmp_path / "repo"
    weights = repo / "policies" / "builtin" / "tiny" / "model.safetensors"
    weights.parent.mkdir(parents=True)
    weights.write_bytes(b"weights v1")
    results = repo / "docs" / "results"
    results.mkdir(parents=True)
    table = results / "eval.json"
    table.write_text(json.dumps({"checkpoint": "builtin:tiny", "rows": [{"policy": "builtin:tiny"}],
                                 "checkpoints": {"a": "runs/tiny", "b": "builtin:tiny"}}))
    old = results / "old.json"
    old.write_text(json.dumps({"checkpoint": "builtin:tiny"}))
    _git(repo, "init", "-q")
    _git(repo, "add", "-A")
    _git(repo, "commit", "-qm", "results")

    assert stamp.stamp_file(table, {}, root=repo)[0].startswith("'runs/tiny': not a shipped checkpoint")
    assert stamp.stamp_file(table, {"runs/tiny": "builtin:tiny"}, root=repo) == []
    stamped = json.loads(table.read_text())
    sha = hashlib.sha256(b"weights v1").hexdigest()
    assert stamped["checkpoint_sha256"] == sha and stamped["rows"][0]["policy_sha256"] == sha
    assert stamped["checkpoints_sha256"] == {"a": sha, "b": sha}
    assert "byte-identical" in stamped["checkpoint_sha256_provenance"]

    weights.write_bytes(b"weights v2")  # retrained after old.json was written: nothing can be proven for it
    _git(repo, "add", str(weights))
    _git(repo, "commit", "-qm", "new weights, old results")
    failures = stamp.stamp_file(old, {}, root=repo)
    assert failures and "re-run the command" in failures[0]
    assert "checkpoint_sha256" not in json.loads(old.read_text())  # left alone


def test_the_checkpoint_chosen_on_validation_maps_is_the_one_shipped():
    """docs/results/maze2d_checkpoint_choice.json chose builtin:maze2d among a run's checkpoints."""
    choice = json.loads((RESULTS / "maze2d_checkpoint_choice.json").read_text())
    best = min(choice["rows"], key=lambda row: row["collision_rate"])
    first_best = next(row for row in choice["rows"] if row["collision_rate"] == best["collision_rate"])
    assert choice["chosen"] == first_best["candidate"] and choice["chosen_sha256"] == first_best["candidate_sha256"]
    assert choice["chosen_sha256"] == _shipped_sha256("builtin:maze2d")
    assert 900_000 <= choice["map_seeds"][0] <= choice["map_seeds"][1] < 1_000_000  # validation maps


#: the latest checkpoint choice on validation routes (tools/choose_imagenav_checkpoint.py) -> the builtin it chose for
CHOICES = {"imagenav_checkpoint_choice_v5.json": "imagenav", "imagenav_checkpoint_choice_v6.json": "imagenav",
           "imagenav_vint_choice_v3.json": "imagenav_vint"}  # v6's probe kept the incumbent, v5
#: ... and the earlier ones, whose choice a later choice replaced
RETIRED_CHOICES = {"imagenav_checkpoint_choice.json": "imagenav", "imagenav_checkpoint_choice_v3.json": "imagenav",
                   "imagenav_checkpoint_choice_v4.json": "imagenav"}


@pytest.mark.parametrize("name", sorted(CHOICES))
def test_the_shipped_imagenav_checkpoints_are_the_ones_their_choices_chose(name):
    """A choice made on the validation routes ships the very file it evaluated: its sha256 is the builtin's."""
    choice = json.loads((RESULTS / name).read_text())
    assert choice["chosen_sha256"] == _shipped_sha256(f"builtin:{CHOICES[name]}"), (name, choice["chosen"])


@pytest.mark.parametrize("name", sorted(RETIRED_CHOICES))
def test_an_earlier_choice_chose_a_checkpoint_the_history_documents(name):
    """A replaced choice's checkpoint is not shipped any more, and a history folder's model card keeps its sha256."""
    choice = json.loads((RESULTS / name).read_text())
    source = f"builtin:{RETIRED_CHOICES[name]}"
    assert choice["chosen_sha256"] != _shipped_sha256(source), (name, "the shipped one: list it in CHOICES")
    assert choice["chosen_sha256"] in _retired_sha256(source), (name, choice["chosen"])


def test_only_kept_checkpoints_of_an_evaluated_probe_run_pass_without_a_choice():
    sha = "0" * 64
    assert _kept_checkpoint_of_a_probe_run("/work/runs18/nomad_v6/checkpoints/step_018000", sha)
    assert not _kept_checkpoint_of_a_probe_run("/work/runs18/nomad_v99/checkpoints/step_018000", sha)  # no choice
    assert not _kept_checkpoint_of_a_probe_run("/work/runs18/nomad_v6/step_018000", sha)  # not a kept checkpoint
    assert not _kept_checkpoint_of_a_probe_run("/work/runs18/nomad_v6/checkpoints/step_018000", "abc")  # no sha256
