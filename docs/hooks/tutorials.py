"""MkDocs hook: render the tutorial scripts in ``docs/tutorials/*.py`` as pages.

Each tutorial is a plain Python script in jupytext's "percent" format: ``# %%`` starts a code
cell, ``# %% [markdown]`` a markdown cell whose lines are comments. The script is the single
source of truth: the test suite runs it (``tests/test_tutorials.py``), ``jupytext --to ipynb``
turns it into a notebook, and this hook turns it into ``tutorials/<name>.md`` at build time
(markdown cells as text, code cells as fenced Python), with a link to the script itself, which
the site ships as a download. Nothing is executed and nothing is fetched during the build.

It also lays out the installed package for mkdocstrings: ``policies/`` and ``wrappers/`` (and
their subpackages, e.g. ``policies/loaders``) are mapped into ``fpg_gym`` by setuptools'
``package-dir``, which griffe cannot see in a source checkout, so the hook builds a temporary
tree ``fpg_gym/{core, ..., tasks, policies/{..., loaders}, wrappers}`` laid out as the installed
package, and points the Python handler's ``paths`` at it. Every package named in ``package-dir``
is a real folder of the tree (its ``__init__.py`` copied, so griffe walks the tree, not the
source folder, for submodules); everything else is a symlink (a copy where symlinks are
unavailable). The API reference is then read statically from the source, with the import names
users see.

Every page in the nav must exist: a nav entry whose page is neither in ``docs/`` nor generated
here aborts the build (:class:`~mkdocs.exceptions.PluginError`), so a missing page fails
``mkdocs build``, strict or not, instead of leaving a hole in the nav. And every library module
must be rendered by a ``::: module`` directive of a page under ``docs/api/`` (or sit under one with
``show_submodules: true``): a module that is not logs a warning, which fails ``--strict``.
"""

from __future__ import annotations

import atexit
import logging
import os
import re
import shutil
import tempfile
from pathlib import Path

from mkdocs.exceptions import PluginError
from mkdocs.plugins import event_priority
from mkdocs.structure.files import File, Files

log = logging.getLogger("mkdocs.hooks.tutorials")

TUTORIAL_DIR = "tutorials"
API_DIR = "api"
_DIRECTIVE = re.compile(r"^::: *(?P<name>[\w.]+) *$")
_api_tree: Path | None = None  # set by on_config
_CELL = re.compile(r"^# %%(?P<rest>.*)$")
_MARKDOWN = re.compile(r"\[(markdown|md)\]")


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


def _missing_pages(nav, files: Files) -> list[str]:
    """The nav entries (``title (path)``) whose page is not among the site's files."""
    missing = []
    for item in nav or []:
        entries = item.items() if isinstance(item, dict) else [(None, item)]
        for title, value in entries:
            if isinstance(value, list):
                missing.extend(_missing_pages(value, files))
            elif "://" not in str(value) and files.get_file_from_path(str(value)) is None:
                missing.append(f"{title} ({value})" if title else str(value))
    return missing


def _tree_modules(tree: Path) -> set[str]:
    """Every module of the packages laid out in ``tree`` (folders without ``__init__.py`` are data)."""
    out: set[str] = set()
    for folder, dirs, names in os.walk(tree, followlinks=True):
        base = Path(folder)
        dirs[:] = [d for d in dirs if d != "__pycache__" and (base / d / "__init__.py").is_file()]
        prefix = base.relative_to(tree).parts
        for name in names:
            if name.endswith(".py") and prefix:
                stem = name[:-3]
                out.add(".".join(prefix if stem == "__init__" else (*prefix, stem)))
    return out


def _documented(text: str) -> tuple[set[str], set[str]]:
    """The modules named by ``::: module`` directives, and those rendered with their submodules."""
    named, with_submodules = set(), set()
    lines = text.splitlines()
    for i, line in enumerate(lines):
        match = _DIRECTIVE.match(line)
        if not match:
            continue
        named.add(match["name"])
        for option in lines[i + 1:]:
            if not option.startswith(" "):
                break
            if re.match(r"^\s+show_submodules:\s*true\s*$", option):
                with_submodules.add(match["name"])
    return named, with_submodules


def _undocumented(files: Files, tree: Path) -> list[str]:
    """Library modules that no API page renders."""
    named, with_submodules = set(), set()
    for file in files.documentation_pages():
        if file.src_uri.startswith(f"{API_DIR}/"):
            a, b = _documented(file.content_string)
            named |= a
            with_submodules |= b
    return sorted(m for m in _tree_modules(tree)
                  if m not in named and not any(m.startswith(f"{p}.") for p in with_submodules))


def _package_dirs(root: Path) -> dict[str, str]:
    """``[tool.setuptools] package-dir`` of the project (package -> folder, relative to root)."""
    try:
        import tomllib
    except ImportError:  # Python 3.10
        return {"fpg_gym": "fpg_gym", "fpg_gym.policies": "policies", "fpg_gym.policies.loaders": "policies/loaders",
                "fpg_gym.wrappers": "wrappers"}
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
    """A temporary folder holding the packages as installed (``package-dir`` applied).

    Each package of ``package-dir`` becomes a real folder: its ``__init__.py`` is copied and its
    other entries are linked, except the subpackages that ``package-dir`` places themselves
    (wherever their source folder is). Nothing is ever written into the source tree.
    """
    mapping = _package_dirs(root)
    tree = Path(tempfile.mkdtemp(prefix="fpg-gym-api-"))
    atexit.register(shutil.rmtree, tree, ignore_errors=True)

    def place(name: str) -> None:
        src, dst = (root / mapping[name]).resolve(), tree.joinpath(*name.split("."))
        dst.mkdir(parents=True, exist_ok=True)
        for entry in src.iterdir():
            if entry.name == "__pycache__" or f"{name}.{entry.name}" in mapping:
                continue
            if entry.name == "__init__.py":
                shutil.copy2(entry, dst / entry.name)  # griffe walks the folder of the resolved __init__.py
            else:
                _link(entry, dst / entry.name)
        for sub in sorted(mapping):
            if sub.rpartition(".")[0] == name:
                place(sub)

    for name in sorted(mapping):
        if name.rpartition(".")[0] not in mapping:  # top-level packages; their subpackages recursively
            place(name)
    return tree


@event_priority(100)  # before mkdocstrings reads its handler options
def on_config(config, **kwargs):
    global _api_tree
    root = Path(config["config_file_path"]).parent
    plugin = config["plugins"].get("mkdocstrings")
    _api_tree = None
    if plugin is not None:
        handlers = plugin.config.setdefault("handlers", {})
        python = handlers.setdefault("python", {})
        _api_tree = build_api_tree(root)
        python["paths"] = [str(_api_tree)] + list(python.get("paths") or [])
    return config


def on_files(files: Files, config, **kwargs) -> Files:
    docs = Path(config["docs_dir"])
    for script in sorted((docs / TUTORIAL_DIR).glob("*.py")):
        page = f"{TUTORIAL_DIR}/{script.stem}.md"
        if files.get_file_from_path(page) is not None:
            continue  # a hand-written page wins
        content = percent_to_markdown(script.read_text(encoding="utf-8"), script.name)
        files.append(File.generated(config, page, content=content))
    missing = _missing_pages(config.get("nav"), files)
    if missing:
        raise PluginError(f"nav entries without a page in {docs}: {', '.join(missing)}")
    if _api_tree is not None:
        undocumented = _undocumented(files, _api_tree)
        if undocumented:  # a warning: `mkdocs build --strict` fails on it
            log.warning("modules missing from the API reference (docs/%s/*.md): %s", API_DIR, ", ".join(undocumented))
    return files
