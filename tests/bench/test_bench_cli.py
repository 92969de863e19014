"""``fpg-gym bench cli`` measures the help start-up beside a bare interpreter (numbers go to JSON, not asserts)."""

from __future__ import annotations

import pytest

from fpg_gym.bench.cli import bench_cli


def test_bench_cli_reports_both_timings_and_no_torch():
    result = bench_cli(repeats=1)
    assert result["help_median_s"] > 0 and result["bare_interpreter_median_s"] > 0
    assert result["torch_imported"] is False and result["fpg_gym_modules_imported"] > 0
    with pytest.raises(ValueError, match="repeats"):
        bench_cli(repeats=0)
