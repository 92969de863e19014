"""MkDocs hook: render the tutorial scripts in ``docs/tutorials/*.py`` as pages.

Each tutorial is a plain Python script in jupytext's "percent" format: ``# %%`` starts a code
cell, ``# %% [markdown]`` a markdown cell whose lines are comments. The script is the single
source of truth: the test suite runs it (``tests/test_tutorials.py``), ``jupytext --to ipynb``
turns it into a notebook, and this hook turns it into ``tutorials/<name>.md`` at build time
(markdown cells as text, code cells as fenced Python), with a link to the script itself, which
the site ships as a download. Nothing is executed and nothing is fetched during the build.

It also lays out the installed package for mkdocstrings: ``policies/`` and ``wrappers/`` are
mapped into ``fpg_gym`` by setuptools' ``package-dir``, which griffe cannot see in a source
checkout, so the hook builds a temporary tree ``fpg_gym/{..., policies, wrappers}`` of symlinks
(copies where symlinks are unavailable) and points the Python handler's ``paths`` at it. The
API reference is then read statically from the source, with the import names users see.

The hook also drops nav entries whose page is absent from this checkout (pages other people
are still writing), logging them, and serves a short placeholder for a page that is linked but
not written yet (``PENDING_PAGES``), so ``mkdocs build --strict`` stays green in between.
"""

from __future__ import annotations

import atexit
import logging
import os
import re
import shutil
import tempfile
from pathlib import Path

from mkdocs.plugins import event_priority
from mkdocs.structure.files import File, Files

log = logging.getLogger("mkdocs.hooks.tutorials")

TUTORIAL_DIR = "tutorials"
_CELL = re.compile(r"^# %%(?P<rest>.*)$")
_MARKDOWN = re.compile(r"\[(markdown|md)\]")

# pages the tutorials link to that are being written elsewhere: placeholder text until they exist
PENDING_PAGES = {
    "evaluation.md": (
        "# Evaluation runner\n\n"
        "This page is not written yet in this checkout. The runner is `fpg_gym.evaluate`; its\n"
        "reference is generated from the docstrings in [the API reference](api/fpg_gym.md).\n"
    ),
}


def percent_to_markdown(source: str, script_name: str) -> str:
    """The page of one percent-format script: markdown cells as text, code cells fenced."""
    cells: list[tuple[str, list[str]]] = []
    kind, lines = "code", []
    for line in source.splitlines():
        match = _CELL.match(line)
        if match:
            cells.append((kind, lines))
            kind = "markdown" if _MARKDOWN.search(match.group("rest")) else "code"
            lines = []
        else:
            lines.append(line)
    cells.append((kind, lines))

    parts: list[str] = []
    for kind, lines in cells:
        if kind == "markdown":
            text = "\n".join(_uncomment(line) for line in lines).strip()
            if text:
                parts.append(text)
        else:
            code = "\n".join(lines).strip("\n")
            if code.strip() and not _only_comments(code):
                parts.append(f"```python\n{code}\n```")
    note = (
        f'!!! note "Run it"\n'
        f"    This page is [`docs/tutorials/{script_name}`]({script_name}), a plain Python script in\n"
        f"    jupytext's percent format: `python docs/tutorials/{script_name}` runs it (outputs go to\n"
        f"    `$FPG_TUTORIAL_OUT`, a temporary folder by default), `jupytext --to ipynb` makes it a\n"
        f"    notebook, and the test suite runs it on every change."
    )
    # the note goes right after the title (the first markdown cell)
    if parts and parts[0].startswith("#"):
        parts.insert(1, note)
    else:
        parts.insert(0, note)
    return "\n\n".join(parts) + "\n"


def _uncomment(line: str) -> str:
    if line.startswith("# "):
        return line[2:]
    if line.strip() == "#":
        return ""
    return line


def _only_comments(code: str) -> bool:
    return all(not ln.strip() or ln.lstrip().startswith("#") for ln in code.splitlines())


def _nav_pages(nav) -> list[str]:
    out = []
    for item in nav or []:
        if isinstance(item, str):
            out.append(item)
        elif isinstance(item, dict):
            for value in item.values():
                out.extend(_nav_pages(value) if isinstance(value, list) else [value])
    return out


def _filter_nav(nav, exists):
    out = []
    for item in nav:
        if isinstance(item, str):
            if exists(item):
                out.append(item)
            continue
        if isinstance(item, dict):
            kept = {}
            for title, value in item.items():
                if isinstance(value, list):
                    sub = _filter_nav(value, exists)
                    if sub:
                        kept[title] = sub
                elif "://" in str(value) or exists(value):
                    kept[title] = value
                else:
                    log.info("nav: %s (%s) is not in this checkout; left out", title, value)
            if kept:
                out.append(kept)
    return out


def _package_dirs(root: Path) -> dict[str, str]:
    """``[tool.setuptools] package-dir`` of the project (package -> folder, relative to root)."""
    try:
        import tomllib
    except ImportError:  # Python 3.10
        return {"fpg_gym": "fpg_gym", "fpg_gym.policies": "policies", "fpg_gym.wrappers": "wrappers"}
    with open(root / "pyproject.toml", "rb") as fh:
        return dict(tomllib.load(fh)["tool"]["setuptools"]["package-dir"])


def _link(src: Path, dst: Path) -> None:
    try:
        os.symlink(src, dst, target_is_directory=src.is_dir())
    except OSError:
        if src.is_dir():
            shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(src, dst)


def build_api_tree(root: Path) -> Path:
    """A temporary folder holding the packages as installed (``package-dir`` applied)."""
    mapping = _package_dirs(root)
    tree = Path(tempfile.mkdtemp(prefix="fpg-gym-api-"))
    atexit.register(shutil.rmtree, tree, ignore_errors=True)
    # parents first, so a subpackage mapped elsewhere lands inside its parent's folder
    for name in sorted(mapping, key=lambda n: n.count(".")):
        src = (root / mapping[name]).resolve()
        dst = tree.joinpath(*name.split("."))
        if dst.exists() or dst.is_symlink():
            continue  # a subpackage that already sits in its parent's folder
        if "." not in name:
            dst.mkdir(parents=True)
            for entry in src.iterdir():
                child = ".".join([name, entry.name])
                if entry.name == "__pycache__" or child in mapping:
                    continue
                _link(entry, dst / entry.name)
        else:
            _link(src, dst)
    return tree


@event_priority(100)  # before mkdocstrings reads its handler options
def on_config(config, **kwargs):
    docs = Path(config["docs_dir"])
    root = Path(config["config_file_path"]).parent
    plugin = config["plugins"].get("mkdocstrings")
    if plugin is not None:
        handlers = plugin.config.setdefault("handlers", {})
        python = handlers.setdefault("python", {})
        python["paths"] = [str(build_api_tree(root))] + list(python.get("paths") or [])

    def exists(page: str) -> bool:
        path = docs / page
        if path.exists() or page in PENDING_PAGES:
            return True
        # generated tutorial pages exist when their script does
        return page.startswith(f"{TUTORIAL_DIR}/") and path.with_suffix(".py").exists()

    if config.get("nav"):
        config["nav"] = _filter_nav(config["nav"], exists)
    return config


def on_files(files: Files, config, **kwargs) -> Files:
    docs = Path(config["docs_dir"])
    for script in sorted((docs / TUTORIAL_DIR).glob("*.py")):
        page = f"{TUTORIAL_DIR}/{script.stem}.md"
        if files.get_file_from_path(page) is not None:
            continue  # a hand-written page wins
        content = percent_to_markdown(script.read_text(encoding="utf-8"), script.name)
        files.append(File.generated(config, page, content=content))
    for page, content in PENDING_PAGES.items():
        if files.get_file_from_path(page) is None:
            log.info("%s is not written yet; serving a placeholder", page)
            files.append(File.generated(config, page, content=content))
    return files
