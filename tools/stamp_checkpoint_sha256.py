"""Record the checkpoint's sha256 in results JSON written before the commands recorded it, from git history.

Every results command now writes ``checkpoint_sha256`` itself (``policies.loading.checkpoint_sha256``). Results
written before that name their checkpoint only (``"checkpoint": "builtin:maze2d"``). This tool adds the sha256
where it can be *proven* from the repository history, and nowhere else:

* the JSON names a shipped checkpoint (``builtin:NAME``) or, through ``--alias PATH=builtin:NAME``, a run folder
  documented as byte-identical to one;
* the weights file of that checkpoint as it is now (``policies/builtin/NAME/model.safetensors``) was, byte for
  byte, in the repository's tree at the commit that last wrote the JSON (same git blob, under any path: the layout
  refactor moved the folders).

It then writes ``<key>_sha256`` next to each such ``<key>`` (``checkpoint``, ``regression_checkpoint``, ``policy``;
for a ``checkpoints`` dict, ``checkpoints_sha256`` with the same names) and one ``checkpoint_sha256_provenance``
line at the top level saying how it was derived. Nothing else in the file changes. A checkpoint it cannot prove
is reported and left alone (exit status 1).

Usage (from the repository root)::

    python tools/stamp_checkpoint_sha256.py docs/results/*.json [--alias /work/runs/pointmaze_ckpt=builtin:pointmaze]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("checkpoint", "regression_checkpoint", "policy")


def _git(root: Path, *args: str) -> str:
    return subprocess.run(["git", *args], cwd=root, check=True, capture_output=True, text=True).stdout.strip()


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


class Prover:
    """sha256 of a checkpoint named in one results JSON, when git shows the same bytes at the JSON's commit."""

    def __init__(self, json_path: Path, aliases: dict[str, str], root: Path = ROOT) -> None:
        self.root = root
        self.commit = _git(root, "log", "-1", "--format=%H", "--", str(json_path.relative_to(root)))
        if not self.commit:
            raise ValueError(f"{json_path} has no commit: commit it before stamping")
        self.tree_blobs = {line.split()[2] for line in _git(root, "ls-tree", "-r", self.commit).splitlines()}
        self.aliases = aliases
        self.failures: list[str] = []
        self.used: set[str] = set()

    def sha256(self, source: str) -> str | None:
        target = self.aliases.get(source, source)
        if not target.startswith("builtin:"):
            self.failures.append(f"{source!r}: not a shipped checkpoint (give --alias {source}=builtin:NAME if a "
                                 f"document shows it is one)")
            return None
        weights = self.root / "policies" / "builtin" / target[len("builtin:"):] / "model.safetensors"
        if not weights.is_file():
            self.failures.append(f"{source!r}: {weights} does not exist")
            return None
        blob = _git(self.root, "hash-object", str(weights))
        if blob not in self.tree_blobs:
            self.failures.append(f"{source!r}: the weights now shipped were not in the tree at {self.commit[:10]}, "
                                 f"the commit that wrote this JSON (re-run the command instead)")
            return None
        self.used.add(f"{source} -> {target}" if target != source else source)
        return _sha256(weights)

    def stamp(self, node: Any) -> Any:
        if isinstance(node, list):
            return [self.stamp(item) for item in node]
        if not isinstance(node, dict):
            return node
        out: dict[str, Any] = {}
        for key, value in node.items():
            out[key] = self.stamp(value)
            if key in KEYS and isinstance(value, str) and f"{key}_sha256" not in node:
                out[f"{key}_sha256"] = self.sha256(value)
            if key == "checkpoints" and isinstance(value, dict) and "checkpoints_sha256" not in node:
                out["checkpoints_sha256"] = {name: self.sha256(src) for name, src in value.items()
                                             if isinstance(src, str)}
        return out


def stamp_file(path: Path, aliases: dict[str, str], root: Path = ROOT) -> list[str]:
    """Stamp one results JSON in place; returns what could not be proven (empty: all stamped or nothing to do)."""
    data = json.loads(path.read_text(encoding="utf-8"))
    prover = Prover(path, aliases, root)
    stamped = prover.stamp(data)
    if prover.failures:
        return prover.failures
    if not prover.used:
        return []
    line = (f"stamped by tools/stamp_checkpoint_sha256.py from git: the weights of {sorted(prover.used)} now "
            f"shipped were byte-identical (same git blob) in the tree at commit {prover.commit[:10]}, which wrote "
            f"this JSON")
    if isinstance(stamped, dict):
        stamped["checkpoint_sha256_provenance"] = line
    else:  # a list of tables: each gets the line
        for table in stamped:
            if isinstance(table, dict):
                table["checkpoint_sha256_provenance"] = line
    path.write_text(json.dumps(stamped, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return []


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+", type=Path)
    parser.add_argument("--alias", action="append", default=[], metavar="PATH=builtin:NAME",
                        help="a run folder a document shows to be byte-identical to a shipped checkpoint")
    args = parser.parse_args(argv)
    aliases = {}
    for text in args.alias:
        source, sep, target = text.partition("=")
        if not sep or not target.startswith("builtin:"):
            parser.error(f"--alias expects PATH=builtin:NAME, got {text!r}")
        aliases[source] = target
    status = 0
    for path in args.files:
        failures = stamp_file(path.resolve(), aliases)
        for failure in failures:
            print(f"{path}: not stamped: {failure}", file=sys.stderr)
        status |= bool(failures)
    return status


if __name__ == "__main__":
    raise SystemExit(main())
