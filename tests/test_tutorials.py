"""The tutorials in docs/tutorials/ run, with their default small settings, and write their outputs.

They run in this process (``runpy``), one after another, so torch and the package are imported
once; each gets its own ``FPG_TUTORIAL_OUT``. A tutorial is a plain script in jupytext's percent
format, so this is exactly what ``python docs/tutorials/NAME.py`` does.
"""

from __future__ import annotations

import runpy
import time
from pathlib import Path

import matplotlib
import pytest

ROOT = Path(__file__).resolve().parents[1]
TUTORIALS = ROOT / "docs" / "tutorials"

# tutorial -> files it must write into FPG_TUTORIAL_OUT
EXPECTED = {
    "quickstart_maze2d": ["quickstart_table.txt", "quickstart_rates.png", "quickstart_render.png",
                          "quickstart_baseline.json", "quickstart_fpg-ops+tg.json"],
    "wrap_checkpoint": ["wrap_checkpoint.json"],
    "lerobot_pusht_pixels": ["lerobot_pusht_pixels.txt", "lerobot_pusht_pixels.json"],
    "custom_guidance_loss": ["custom_guidance_table.txt", "custom_guidance_plans.png"],
    "tfds_uncertainty": ["tfds_uncertainty.txt", "tfds_uncertainty.png"],
    "sb3_same_loop": ["sb3_table.txt", "ppo_maze2d.zip", "sb3_random.json", "sb3_ppo.json", "sb3_expert.json",
                      "sb3_fpg-ops+tg.json"],
}


def test_every_tutorial_is_tested():
    assert sorted(p.stem for p in TUTORIALS.glob("*.py")) == sorted(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_tutorial_runs(name, tmp_path, monkeypatch, capsys):
    matplotlib.use("Agg")
    monkeypatch.setenv("FPG_TUTORIAL_OUT", str(tmp_path))
    monkeypatch.chdir(ROOT)
    start = time.perf_counter()
    runpy.run_path(str(TUTORIALS / f"{name}.py"), run_name="__main__")
    elapsed = time.perf_counter() - start
    out = capsys.readouterr().out
    missing = [f for f in EXPECTED[name] if not (tmp_path / f).is_file() or (tmp_path / f).stat().st_size == 0]
    assert not missing, f"{name} did not write {missing}; wrote {sorted(p.name for p in tmp_path.iterdir())}"
    assert str(tmp_path) in out  # every tutorial says where its outputs went
    for table in tmp_path.glob("*.txt"):
        assert table.read_text().strip().splitlines()[0]  # a printed table, saved
    print(f"{name}: {elapsed:.1f} s")


def test_tutorial_pages_render_from_the_scripts():
    """The docs hook turns every script into markdown: cells in order, code fenced."""
    hook = runpy.run_path(str(ROOT / "docs" / "hooks" / "tutorials.py"))
    for script in TUTORIALS.glob("*.py"):
        page = hook["percent_to_markdown"](script.read_text(), script.name)
        assert page.startswith("# "), script.name
        assert "```python\n" in page and "# %%" not in page
        assert f"({script.name})" in page  # links the script
