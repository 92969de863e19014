"""The documentation site builds offline with ``mkdocs build --strict`` and has its API reference.

The build runs with every HTTP(S) proxy pointed at a closed local port, so anything that tried
to fetch from the network at build time (remote fonts, social cards, a plugin download) fails it.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import material  # noqa: F401  (the [test] extra installs the docs tools: a broken install fails, never skips)
import mkdocs  # noqa: F401
import mkdocstrings_handlers.python  # noqa: F401
import pytest

ROOT = Path(__file__).resolve().parents[1]



@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1", "OMP_NUM_THREADS": "1"}
    for var in ("HTTP_PROXY", "HTTPS_PROXY", "http_proxy", "https_proxy", "ALL_PROXY", "all_proxy"):
        env[var] = "http://127.0.0.1:9"  # discard port: nothing answers
    env.pop("NO_PROXY", None)
    env.pop("no_proxy", None)
    proc = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(ROOT / "mkdocs.yml"),
                           "-d", str(out)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"mkdocs build --strict failed:\n{proc.stdout}\n{proc.stderr}"
    return out


def _text(path: Path) -> str:
    return re.sub(r"<[^>]+>", " ", path.read_text(encoding="utf-8"))


def test_api_reference_has_documented_symbols(site):
    expected = {
        "api/evaluation.html": ["fpg_gym.evaluation.runner.evaluate", "fpg_gym.evaluation.records.EvalResult",
                                "fpg_gym.evaluation.agents.RandomAgent"],
        "api/tasks/maze2d.html": ["fpg_gym.tasks.maze2d.expert", "fpg_gym.tasks.maze2d.data",
                                  "fpg_gym.tasks.maze2d.env.Maze2DEnv"],
        "api/policies.html": ["fpg_gym.policies.loading.load_policy", "fpg_gym.policies.adapter.DiffusionPolicyAdapter",
                              "fpg_gym.policies.native", "fpg_gym.policies.loaders.dp_checkpoint",
                              "fpg_gym.policies.loaders.lerobot"],
        "api/wrappers.html": ["fpg_gym.wrappers.agent.FPGPolicyWrapper", "fpg_gym.wrappers.sampler.GuidedSampler",
                              "fpg_gym.wrappers.sampler.FPGConfig", "fpg_gym.wrappers.guidance.GuidanceLoss",
                              "fpg_gym.wrappers.guidance.TSDFGuidance", "fpg_gym.wrappers.fisher",
                              "fpg_gym.wrappers.blending.blend"],
    }
    for page, ids in expected.items():
        html = (site / page).read_text(encoding="utf-8")
        missing = [i for i in ids if f'id="{i}"' not in html]
        assert not missing, f"{page} lacks {missing}"
    # docstring text is rendered, not only the headings
    wrappers = _text(site / "api/wrappers.html")
    assert "Receding-horizon FPG agent" in wrappers
    assert "Stable-Baselines3" in _text(site / "api/baselines.html")


def test_tutorials_and_guides_are_pages(site):
    for name in ("quickstart_maze2d", "wrap_checkpoint", "lerobot_pusht_pixels", "custom_guidance_loss",
                 "tfds_uncertainty", "sb3_same_loop"):
        page = site / "tutorials" / f"{name}.html"
        assert page.is_file(), name
        assert (site / "tutorials" / f"{name}.py").is_file()  # the script ships as a download
        assert "FPG_TUTORIAL_OUT" in _text(page)
    for page in ("index.html", "architecture.html", "sampler.html", "agent.html", "guidance.html", "policies.html",
                 "envs/maze2d.html", "envs/pusht.html", "maze2d_results.html", "benchmarks.html",
                 "checkpoints_dp.html"):
        assert (site / page).is_file(), page
    assert not (site / "hooks").exists()


def test_site_loads_nothing_remote(site):
    """No remote fonts, scripts or stylesheets: the built site works offline, from disk."""
    remote = set()
    for page in site.rglob("*.html"):
        html = page.read_text(encoding="utf-8")
        remote.update(re.findall(r'<(?:script|link|img)[^>]+(?:src|href)="(https?://[^"]+)"', html))
    assert not remote, sorted(remote)
