"""``study guidance --env imagenav``: the clearance-guidance sweep, on tiny untrained policies.

The numbers mean nothing (random weights, a few steps per episode); the tests check the protocol: the rows, the
validation routes, the stable step reaching the sampler, the figure and the CLI's refusals.
"""

from __future__ import annotations

import json

import pytest
from test_imagenav_eval import TINY

from fpg_gym.tasks.imagenav.guidance_study import (
    ClearanceStudySettings,
    format_clearance_study,
    plot_clearance_pareto,
    run_clearance_study,
)


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    import torch

    from fpg_gym.tasks.imagenav.train import ImageNavTrainConfig, build_imagenav_policy

    torch.manual_seed(0)
    root = tmp_path_factory.mktemp("imagenav_study_ckpt")
    build_imagenav_policy(ImageNavTrainConfig(kind="diffusion", policy=TINY)).save(root / "nav")
    return str(root / "nav")


def test_study_rows_routes_and_the_stable_step(tiny_checkpoint, tmp_path):
    settings = ClearanceStudySettings(checkpoint=tiny_checkpoint, gammas=(0.5,), routes=2, max_episode_steps=6,
                                      num_candidates=2, num_inference_steps=2, num_envs=1, backend="local")
    eval_settings = settings.eval_settings(("tg",), 0.5)
    assert eval_settings.methods == ("nomad+tg",) and eval_settings.route_set == "validation"
    assert eval_settings.sampler_overrides == {"guidance_step": "stable", "guidance_substep": 0.02}
    study = run_clearance_study(settings, progress=False)
    json.dumps(study)
    assert study["routes"] == ["val-0", "val-1"] and study["seed_range"] == "validation"
    assert [(r["method"], r["gamma"]) for r in study["rows"]] == [("none", 0.0), ("tg", 0.5), ("fpg-ops+tg", 0.5)]
    for row in study["rows"]:
        assert row["n"] == 2 and row["success_ci_method"] == "wilson" and row["collisions_ci_method"] == "t"
        assert row["collisions_ci"][0] <= row["collisions"] <= row["collisions_ci"][1]
        assert set(row["by_route"]) == {"val-0", "val-1"}
    # the same episode seeds: only the guidance differs, and a long step changes where the robot goes
    paths = {(r["method"], r["gamma"]): r["path_length"] for r in study["rows"]}
    assert paths[("tg", 0.5)] != paths[("none", 0.0)]
    text = format_clearance_study(study)
    assert "validation episodes per row (2 routes)" in text and text.count("\n") == 2 + len(study["rows"])
    assert study["gamma_choice"]["gamma"] == 0.5 and text.endswith("gamma for the test run "
                                                                   "(docs/guidance_study_imagenav.md): 0.5")
    assert plot_clearance_pareto(study, tmp_path / "p.png").stat().st_size > 10_000


def test_the_exact_normal_row_runs_the_same_episodes_projected_otherwise(tiny_checkpoint):
    settings = ClearanceStudySettings(checkpoint=tiny_checkpoint, methods=("fpg-ops+tg", "fpg+tg"), gammas=(0.5,),
                                      baseline=False, routes=1, max_episode_steps=6, num_candidates=2,
                                      num_inference_steps=2, num_envs=1, backend="local")
    assert settings.eval_settings(("fpg+tg",), 0.5).methods == ("nomad+fpg-exact",)
    study = run_clearance_study(settings, progress=False)
    rows = {r["method"]: r for r in study["rows"]}
    assert set(rows) == {"fpg-ops+tg", "fpg+tg"} and rows["fpg+tg"]["n"] == 1
    assert rows["fpg+tg"]["path_length"] != rows["fpg-ops+tg"]["path_length"]  # another projection, another path


def test_settings_refuse_what_they_cannot_run():
    with pytest.raises(ValueError, match="methods must be guided rows"):
        ClearanceStudySettings(methods=("none",))
    with pytest.raises(ValueError, match="gammas must be finite numbers > 0"):
        ClearanceStudySettings(gammas=(0.0,))
    with pytest.raises(ValueError, match="a test run reports one gamma"):
        ClearanceStudySettings(seed_range="test")
    with pytest.raises(ValueError, match="routes must be an integer >= 1"):
        ClearanceStudySettings(routes=0)
    test = ClearanceStudySettings(seed_range="test", gammas=(0.1,))
    assert test.eval_settings(("fpg-ops+tg",), 0.1).route_set == "suite"
    assert test.eval_settings(("fpg-ops+tg",), 0.1).methods == ("nomad+fpg",)


def test_cli_writes_the_study_and_refuses_other_envs_options(tiny_checkpoint, tmp_path, capsys):
    from fpg_gym.cli.main import main

    out = tmp_path / "clearance.json"
    assert main(["study", "guidance", "--env", "imagenav", "--checkpoint", tiny_checkpoint, "--routes", "1",
                 "--max-episode-steps", "3", "--inference-steps", "2", "--methods", "tg", "--gammas", "0.1",
                 "--workers", "1", "--no-progress", "--json", str(out)]) == 0
    study = json.loads(out.read_text())
    assert study["env"] == "imagenav" and study["routes"] == ["val-0"] and len(study["rows"]) == 2
    assert study["settings"]["num_inference_steps"] == 2 and study["settings"]["max_episode_steps"] == 3
    assert (tmp_path / "clearance_pareto.png").is_file() and study["figure"] == str(tmp_path / "clearance_pareto.png")
    assert "clearance study" in capsys.readouterr().out
    for bad, message in ((["--maps", "3"], "--maps do not apply to --env imagenav"),
                         (["--episodes", "3"], "--episodes do not apply to --env imagenav"),
                         (["--seed", "1"], "--seed do not apply to --env imagenav"),
                         (["--test", "--gammas", "0.1", "--routes", "3"], "a --test run takes the whole route suite"),
                         (["--methods", "fpg-paper+tg"], "methods must be guided rows")):
        assert main(["study", "guidance", "--env", "imagenav", *bad]) == 2
        assert message in capsys.readouterr().err
    assert main(["study", "guidance", "--env", "maze2d", "--routes", "3"]) == 2
    assert "--routes do not apply to --env maze2d" in capsys.readouterr().err


def test_choose_gamma_follows_the_declared_rule():
    from fpg_gym.tasks.imagenav.guidance_study import choose_gamma

    def study(rows, seed_range="validation"):
        return {"seed_range": seed_range, "rows": [{"method": m, "gamma": g, "success": s, "collisions": c, "n": 16}
                                                   for m, g, s, c in rows]}

    base = ("none", 0.0, 0.5, 2.0)
    # one episode in 16 below the unguided success is allowed (0.4375), two are not; fewest collisions wins
    assert choose_gamma(study([base, ("tg", 0.02, 0.5, 1.5), ("tg", 0.05, 0.4375, 0.9), ("tg", 0.1, 0.375, 0.1),
                               ("fpg-ops+tg", 0.05, 0.9, 0.0)])) == 0.05
    assert choose_gamma(study([base, ("tg", 0.02, 0.5, 1.0), ("tg", 0.05, 0.6, 1.0)])) == 0.02  # tie: smaller
    assert choose_gamma(study([base, ("tg", 0.02, 0.25, 1.0), ("tg", 0.05, 0.3125, 3.0)])) == 0.05  # best success
    with pytest.raises(ValueError, match="validation study"):
        choose_gamma(study([base, ("tg", 0.02, 0.5, 1.0)], seed_range="test"))
