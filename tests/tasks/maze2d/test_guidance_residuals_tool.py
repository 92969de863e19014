"""tools/diagnose_maze2d_guidance.py: the probe of the collisions TSDF guidance leaves (docs/guidance_study.md)."""

from __future__ import annotations

import json

import pytest


def test_probe_counts_match_the_protocols_scoring(tmp_path, load_tool):
    out = tmp_path / "residuals.json"
    tool = load_tool("diagnose_maze2d_guidance")
    assert tool.main(["--json", str(out), "--maps", "6", "--gammas", "0.6", "--margins", "--subsamples",
                        "--figure", str(tmp_path / "fig.png")]) == 0
    result = json.loads(out.read_text())
    assert result["map_seeds"] == [901_000, 901_005] and result["n_maps"] == 6
    assert set(result["probes"]) == {"gamma 0.6", "blending cluster", "blending best"}
    cc = result["colliding_candidates"]
    # the crossing analysis finds exactly the candidates the protocol scores as colliding
    assert cc["of"] == 6 * 4
    assert cc["n"] == round(result["rows"]["tg"]["candidate_collision_rate"] * cc["of"]) > 0
    assert 0.0 <= cc["fraction_both_segment_ends_clear"] <= 1.0 and cc["segment_cells_median"] > 0.0
    # the re-blended rows keep the same candidates: blending changes the plan, not the candidates
    for mode in ("cluster", "best"):
        assert result["probes"][f"blending {mode}"]["candidate_collision_rate"] == \
            result["rows"]["tg"]["candidate_collision_rate"]
    assert (tmp_path / "fig.png").stat().st_size > 10_000 and result["figure"] == str(tmp_path / "fig.png")
    assert 0.0 <= result["maps"]["all_candidates_collide"] <= result["maps"]["some_candidate_collides"] <= 1.0


def test_probe_refuses_test_maps(tmp_path, capsys, load_tool):
    with pytest.raises(SystemExit):
        load_tool("diagnose_maze2d_guidance").main(["--json", str(tmp_path / "x.json"), "--map-seed-start", "2000000",
                                                    "--maps", "4"])
    assert "validation maps" in capsys.readouterr().err
