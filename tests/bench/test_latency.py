"""``fpg-gym bench latency``: every estimator's row, side by side, in one JSON-ready result."""

from __future__ import annotations

import json

import pytest

from fpg_gym.bench.latency import ROWS, bench_latency, summarize


def test_quick_bench_has_a_row_per_estimator():
    result = bench_latency(quick=True, repeats=1, progress=False)
    rows = result["rows"]
    assert [r["method"] for r in rows] == list(ROWS)
    by = {r["method"]: r for r in rows}
    assert by["none"]["ratio_vs_none"] == 1.0
    assert {by[m]["normal"] for m in ("fpg", "fpg-fd", "fpg-paper", "fpg[hutchinson-8]", "fpg[subspace-8]",
                                      "fpg[fd-1]", "fpg-ops")} == {"exact", "exact-fd", "hutchinson", "subspace",
                                                                   "fd", "ops"}
    assert by["fpg[hutchinson-8]"]["num_probes"] == 8 and by["fpg-paper"]["num_probes"] == 1
    # the exact normal is exact; the one-probe estimate is not
    assert by["fpg"]["cosine_to_exact"] == pytest.approx(1.0, abs=1e-6)
    assert by["fpg-paper"]["cosine_to_exact"] < 0.99
    assert all(r["total_ms"] > 0 and r["rounds"] == 1 for r in rows)
    json.loads(json.dumps(result))  # plain JSON, no NaN
    assert "fpg[subspace-8]" in summarize(result)


def test_bench_rejects_bad_arguments():
    with pytest.raises(ValueError, match="repeats"):
        bench_latency(quick=True, repeats=0, progress=False)
    with pytest.raises(ValueError, match="rows"):
        bench_latency(quick=True, rows=("fpg",), progress=False)


def test_slow_repeats_is_validated_and_recorded():
    with pytest.raises(ValueError, match="slow_repeats"):
        bench_latency(quick=True, repeats=1, slow_repeats=0, progress=False)
    result = bench_latency(quick=True, repeats=1, slow_repeats=2, progress=False, rows=("none", "tg"), cosines=False)
    assert result["slow_repeats"] == 2 and result["slow_row_s"] == 2.0


def test_cli_passes_slow_repeats(monkeypatch, tmp_path, capsys):
    import fpg_gym.bench.latency as latency
    from fpg_gym.cli.main import main

    seen = {}

    def fake(**kwargs):
        seen.update(kwargs)
        return {"rows": []}

    monkeypatch.setattr(latency, "bench_latency", fake)
    assert main(["bench", "latency", "--repeats", "3", "--slow-repeats", "2", "--no-progress",
                 "--json", str(tmp_path / "out.json")]) == 0
    assert seen["repeats"] == 3 and seen["slow_repeats"] == 2
    with pytest.raises(SystemExit) as exit_info:
        main(["bench", "latency", "--slow-repeats", "0"])
    assert exit_info.value.code == 2
    assert "--slow-repeats" in capsys.readouterr().err
