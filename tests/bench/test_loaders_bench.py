"""``fpg-gym bench loaders``: our loaders and sampler beside the source libraries, one strict JSON.

The source libraries (LeRobot, Diffusion Policy) are not installed here, so the library's side of every row is
null with the reason; the numbers of ``docs/results/bench_loaders.json`` come from the scratch environments of
``tests/reference/README.md``. With ``FPG_BENCH_REFERENCE_PYTHON`` pointing at such an interpreter (LeRobot
0.6.1), the last test runs one row against it; CI has none and skips it.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import pytest

from fpg_gym.bench.loaders import FIXTURES, _match, bench_loaders, summarize
from fpg_gym.cli.main import main

QUICK = ["--repeats", "1", "--load-repeats", "1", "--warmup", "0", "--no-progress"]


def test_command_writes_strict_json_with_null_theirs_and_the_reason(tmp_path, capsys):
    out = tmp_path / "bench_loaders.json"
    code = main(["bench", "loaders", *QUICK, "--checkpoint", "lerobot06_state_ddim", "--checkpoint", "dp_lowdim_tiny",
                 "--json", str(out)])
    assert code == 0
    text = out.read_text()
    result = json.loads(text, parse_constant=lambda name: pytest.fail(f"non-strict JSON constant {name}"))
    assert json.loads(capsys.readouterr().out) == result  # the same JSON on stdout
    assert result["torch_threads"] == 1 and result["repeats"] == 1 and result["batch_sizes"] == [1, 4]
    assert result["reference_pythons"][0]["lerobot"] is None  # this environment has no lerobot
    rows = {r["checkpoint"]: r for r in result["rows"]}
    assert list(rows) == ["lerobot06_state_ddim", "dp_lowdim_tiny"]
    for row in rows.values():
        ours = row["ours"]
        assert all(isinstance(v, float) and v > 0 and math.isfinite(v) for v in ours.values())
        assert set(ours) == {"load_ms", "chunk_ms_b1", "sampler_ms_b1", "chunk_ms_b4", "sampler_ms_b4"}
        assert row["theirs"] is None and row["ratio_ours_over_theirs"] is None and row["target_met"] is None
        assert len(row["sha256"]) == 64
    assert rows["lerobot06_state_ddim"]["reason"].startswith("lerobot 0.6.x (this checkpoint was written by lerobot "
                                                             "0.6.1) is not importable in any reference python")
    assert rows["dp_lowdim_tiny"]["reason"].startswith("diffusion_policy is not importable")
    assert rows["dp_lowdim_tiny"]["scheduler"] == "ddpm" and rows["lerobot06_state_ddim"]["scheduler"] == "ddim"
    assert "not importable" in summarize(result)


@pytest.mark.parametrize(("argv", "message"), [
    (["--repeats", "0"], "argument --repeats: expected an integer >= 1, got 0"),
    (["--load-repeats", "0"], "argument --load-repeats: expected an integer >= 1, got 0"),
    (["--threads", "0"], "argument --threads: expected an integer >= 1, got 0"),
    (["--dp-src", "/no/such/folder"], "argument --dp-src: '/no/such/folder' does not exist"),
])
def test_bad_arguments_are_one_line_errors(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["bench", "loaders", *argv])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_unknown_checkpoint_and_reference_python(tmp_path, capsys):
    assert main(["bench", "loaders", *QUICK, "--checkpoint", "nope"]) == 2
    err = capsys.readouterr().err
    assert "--checkpoint 'nope' is not a fixture of bench loaders" in err and len(err.strip().splitlines()) == 1
    assert main(["bench", "loaders", *QUICK, "--reference-python", str(tmp_path / "python")]) == 2
    assert "cannot run the reference python" in capsys.readouterr().err
    with pytest.raises(ValueError, match="repeats"):
        bench_loaders(repeats=0)


def test_each_fixture_goes_to_the_library_that_wrote_it():
    lerobot05 = {"executable": "a", "lerobot": "0.5.1", "diffusion_policy": False, "robomimic": None}
    lerobot06 = {"executable": "b", "lerobot": "0.6.3", "diffusion_policy": False, "robomimic": None}
    dp = {"executable": "c", "lerobot": None, "diffusion_policy": True, "robomimic": None}
    dp_hybrid = {**dp, "executable": "d", "robomimic": "0.2.0"}
    fixtures = {f.name: f for f in FIXTURES}
    probes = [lerobot05, lerobot06, dp, dp_hybrid]
    assert _match(fixtures["lerobot06_state_ddim"], "0.6.1", probes) == (1, "")  # same minor release
    assert _match(fixtures["lerobot05_image_sep_gn"], "0.5.1", probes) == (0, "")
    assert _match(fixtures["dp_image_tiny"], "5ba07ac", probes) == (2, "")
    assert _match(fixtures["dp_hybrid_tiny"], "5ba07ac", probes) == (3, "")  # needs robomimic
    index, reason = _match(fixtures["dp_hybrid_tiny"], "5ba07ac", probes[:3])
    assert index is None and reason.startswith("diffusion_policy with robomimic is not importable")
    index, reason = _match(fixtures["lerobot06_state_ddim"], "0.6.1", [lerobot05])
    assert index is None and "a: lerobot 0.5.1" in reason


@pytest.mark.skipif(not os.environ.get("FPG_BENCH_REFERENCE_PYTHON"),
                    reason="set FPG_BENCH_REFERENCE_PYTHON to an interpreter with lerobot 0.6.1")
def test_against_lerobot():
    python = os.environ["FPG_BENCH_REFERENCE_PYTHON"]
    assert Path(python).exists()
    result = bench_loaders(repeats=1, load_repeats=1, warmup=0, reference_pythons=[python],
                           checkpoints=["lerobot06_state_ddim"], progress=False)
    row = result["rows"][0]
    assert row["reason"] is None and row["theirs"]["chunk_ms_b1"] > 0
    assert row["max_abs_action_diff"] == {"b1": 0.0, "b4": 0.0}
