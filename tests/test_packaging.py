"""The installed package works as users meet it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_gym_make_from_third_party_code(tmp_path):
    code = (
        "import gymnasium as gym\n"
        "env = gym.make('fpg_gym:fpg/Maze2D-v0')\n"
        "obs, info = env.reset(seed=0)\n"
        "print(sorted(obs))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, check=True)
    assert "desired_goal" in out.stdout


@pytest.mark.slow
def test_plain_pip_install_has_every_module_and_the_builtin_checkpoint(tmp_path):
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation", "-q",
                    "--target", str(target), str(ROOT)], check=True)
    code = (
        "import fpg_gym, fpg_gym.policies, fpg_gym.wrappers\n"
        "from fpg_gym.policies import load_policy\n"
        "p = load_policy('builtin:maze2d')\n"
        f"assert fpg_gym.policies.__file__.startswith({str(target)!r}), fpg_gym.policies.__file__\n"
        "print(type(p).__name__)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(target)}
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "Maze2DPlanner" in out.stdout
