"""The layout's rules (docs/architecture.md): import rules, lazy imports, packaging list, old-path shims."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import tomllib

ROOT = Path(__file__).resolve().parents[1]


def test_the_package_keeps_the_import_rules(load_tool):
    assert load_tool("check_imports").violations(ROOT) == []


def _write(root: Path, rel: str, text: str = "") -> None:
    path = root / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


@pytest.fixture
def broken_tree(tmp_path: Path) -> Path:
    """A tiny tree with the package's folder layout and one deliberate violation of each rule."""
    for pkg in ("fpg_gym", "fpg_gym/core", "fpg_gym/evaluation", "fpg_gym/tasks", "fpg_gym/tasks/maze2d",
                "fpg_gym/tasks/pusht", "fpg_gym/tasks/pointmaze", "fpg_gym/cli", "policies", "wrappers"):
        _write(tmp_path, f"{pkg}/__init__.py")
    _write(tmp_path, "fpg_gym/core/geometry.py", "from fpg_gym.tasks.maze2d import maps\n")  # upward
    _write(tmp_path, "fpg_gym/evaluation/runner.py", "def f():\n    from fpg_gym.policies import native\n")
    _write(tmp_path, "policies/native.py", "import numpy\n")
    _write(tmp_path, "fpg_gym/tasks/maze2d/maps.py", "import numpy\n")
    _write(tmp_path, "fpg_gym/tasks/pusht/env.py", "from fpg_gym.tasks.maze2d.maps import x\n")  # task -> task
    _write(tmp_path, "fpg_gym/tasks/pointmaze/env.py", "from fpg_gym.tasks.maze2d import maps\n")  # allowed
    _write(tmp_path, "wrappers/a.py", "from fpg_gym.wrappers import b\n")  # a cycle inside a room
    _write(tmp_path, "wrappers/b.py", "from . import a\n")
    _write(tmp_path, "fpg_gym/cli/main.py", "from fpg_gym.tasks.pusht import env\n")  # allowed: cli is on top
    return tmp_path


def test_the_checker_reports_each_broken_rule(broken_tree: Path, load_tool):
    found = load_tool("check_imports").violations(broken_tree)
    assert "fpg_gym.core.geometry -> fpg_gym.tasks.maze2d.maps: upward import (core is below tasks)" in found
    assert "fpg_gym.evaluation.runner -> fpg_gym.policies.native: evaluation never imports policies" in found
    assert "fpg_gym.tasks.pusht.env -> fpg_gym.tasks.maze2d.maps: a task never imports another task" in found
    assert "import cycle: fpg_gym.wrappers.a <-> fpg_gym.wrappers.b" in found
    assert len(found) == 4, found  # the declared pointmaze -> maze2d exception and cli -> tasks pass


def test_the_checker_exits_nonzero_on_a_violation(broken_tree: Path):
    proc = subprocess.run([sys.executable, str(ROOT / "tools" / "check_imports.py"), str(broken_tree)],
                          capture_output=True, text=True)
    assert proc.returncode == 1 and "upward import" in proc.stdout


def _loaded_after(code: str) -> set[str]:
    probe = f"{code}\nimport sys\nprint(' '.join(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    return set(out.split())


def test_import_fpg_gym_loads_no_torch_and_no_task():
    loaded = _loaded_after("import fpg_gym")
    assert "torch" not in loaded
    assert not [m for m in loaded if m.startswith(("fpg_gym.tasks", "fpg_gym.policies", "fpg_gym.wrappers"))]


def test_cli_help_loads_no_torch_and_no_simulation():
    loaded = _loaded_after("from fpg_gym.cli.main import build_parser\nbuild_parser().format_help()")
    assert not {"torch", "diffusers", "sklearn", "pybullet", "pymunk"} & loaded
    # only the tasks' settings modules (the defaults shown in --help) and what they need
    tasks = {m for m in loaded if m.startswith("fpg_gym.tasks.") and m.count(".") >= 3}
    assert tasks <= {"fpg_gym.tasks.maze2d.settings", "fpg_gym.tasks.pusht.settings",
                     "fpg_gym.tasks.imagenav.settings", "fpg_gym.tasks.maze2d.data", "fpg_gym.tasks.maze2d.expert",
                     "fpg_gym.tasks.maze2d.maps"}, tasks


def test_every_package_folder_is_installed():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    folders = {Path(folder): package for package, folder in config["package-dir"].items()}
    found = set()
    for folder in {Path(f).parts[0] for f in config["package-dir"].values()}:
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT)
            base = max((f for f in folders if rel == f or f in rel.parents), key=lambda f: len(f.parts))
            found.add(".".join((folders[base], *rel.relative_to(base).parts)))
    assert found == set(config["packages"])


def test_old_import_paths_still_work():
    import fpg_gym
    import fpg_gym.envs.imagenav
    import fpg_gym.envs.maze2d
    import fpg_gym.envs.pusht
    import fpg_gym.evaluation
    import fpg_gym.pointmaze
    from fpg_gym.evaluation.records import EvalResult
    from fpg_gym.evaluation.runner import evaluate
    from fpg_gym.policies import Maze2DPlanner, Maze2DPolicyConfig, pursue_waypoints
    from fpg_gym.tasks.maze2d import policy
    from fpg_gym.tasks.maze2d.env import Maze2DEnv
    from fpg_gym.tasks.pointmaze.env import PointMazeFrame
    from fpg_gym.tasks.pusht.env import PushTEnv

    assert fpg_gym.evaluate is evaluate and fpg_gym.evaluation.evaluate is evaluate
    assert fpg_gym.evaluation.EvalResult is EvalResult
    assert (Maze2DPlanner, Maze2DPolicyConfig, pursue_waypoints) == (
        policy.Maze2DPlanner, policy.Maze2DPolicyConfig, policy.pursue_waypoints)
    assert fpg_gym.envs.maze2d.Maze2DEnv is Maze2DEnv and fpg_gym.envs.pusht.PushTEnv is PushTEnv
    assert fpg_gym.envs.imagenav.ImageNavEnv.__module__ == "fpg_gym.tasks.imagenav.env"
    assert fpg_gym.pointmaze.PointMazeFrame is PointMazeFrame
    with pytest.raises(AttributeError):
        fpg_gym.policies.NoSuchName  # noqa: B018


def test_python_m_pointmaze_still_runs():
    proc = subprocess.run([sys.executable, "-m", "fpg_gym.pointmaze", "--help"], capture_output=True, text=True)
    assert proc.returncode == 0 and "finetune" in proc.stdout
