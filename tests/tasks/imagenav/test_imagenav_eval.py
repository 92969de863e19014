"""``eval imagenav``, the TFDS study, trajectory figures and ``bench latency --policy``, on tiny untrained policies.

The numbers here mean nothing (random weights, a few steps per episode); the tests check the protocol: seeds and
routes, per-scene aggregation, learned localisation by goal image, the perturbations and the CLI wiring.
"""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from fpg_gym.tasks.imagenav.protocol import (
    IMAGENAV_METHODS,
    ImageNavEvalSettings,
    RouteOptions,
    TopomapLibraryAgent,
    format_imagenav_table,
    route_topomaps,
    run_imagenav_eval,
)
from fpg_gym.tasks.imagenav.study import PerturbedObservations, UncertaintySettings, run_uncertainty_study

TINY = {"token_dim": 32, "n_layers": 1, "small_channels": (8, 8, 8, 8), "unet": {
    "down_dims": [16, 32], "kernel_size": 3, "diffusion_step_embed_dim": 16, "n_groups": 4,
    "cond_predict_scale": False}}
ROUTES = ("open-0-0", "indoor-1-0")


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    import torch

    from fpg_gym.tasks.imagenav.train import ImageNavTrainConfig, build_imagenav_policy

    torch.manual_seed(0)
    root = tmp_path_factory.mktemp("imagenav_ckpt")
    diffusion = build_imagenav_policy(ImageNavTrainConfig(kind="diffusion", policy=TINY))
    regression = build_imagenav_policy(ImageNavTrainConfig(
        kind="regression", policy={k: v for k, v in TINY.items() if k != "unet"} | {"head_hidden": 32}))
    diffusion.save(root / "nav")
    regression.save(root / "vint")
    return str(root / "nav"), str(root / "vint")


def settings(checkpoints, **kw) -> ImageNavEvalSettings:
    base = {"checkpoint": checkpoints[0], "regression_checkpoint": checkpoints[1], "routes": ROUTES, "repeats": 2,
            "max_episode_steps": 4, "num_candidates": 2, "num_inference_steps": 2}
    return ImageNavEvalSettings(**{**base, **kw})


def test_table_rows_scenes_and_seeds(checkpoints, tmp_path):
    methods = ("expert", "vint", "nomad", "nomad+fpg", "full", "nomad+fpg+randblend")
    table = run_imagenav_eval(settings(checkpoints, methods=methods), out_dir=tmp_path, progress=False)
    assert list(table["methods"]) == list(methods)
    assert table["seeds"] == [0, 1001] and table["routes"] == list(ROUTES)
    for row in table["methods"].values():
        assert row["overall"]["n"] == 4 and row["env_steps"] == 16  # 2 routes x 2 repeats x 4 steps
        assert set(row["by_group"]) == {"open", "indoor"} and row["by_group"]["open"]["n"] == 2
        assert set(row["by_scene"]) == {"open-0", "indoor-1"}
        assert set(row["by_route"]) == set(ROUTES) and len(row["by_route"]["open-0-0"]["success"]) == 2
        assert {"success", "collisions", "spl", "path_length"} <= set(row["overall"])
    assert table["bars"] == str(tmp_path / "imagenav_eval_bars.png") and (tmp_path / "imagenav_eval_bars.png").is_file()
    for row in table["methods"].values():
        overall = row["overall"]
        assert overall["success"]["ci_method"] == "wilson"
        assert {overall[k]["ci_method"] for k in ("collisions", "spl", "path_length")} == {"t"}
        assert overall["collisions"]["ci"][0] >= 0.0 and overall["path_length"]["ci"][0] >= 0.0
        assert 0.0 <= overall["spl"]["ci"][0] and overall["spl"]["ci"][1] <= 1.0
    text = format_imagenav_table(table)
    assert text.count("\n") == len(methods) + 1 and "| full |" in text
    json.dumps(table)


def test_a_table_records_the_sha256_of_the_checkpoints_its_rows_load_only(checkpoints):
    from fpg_gym.policies import checkpoint_sha256
    from fpg_gym.tasks.imagenav.protocol import recorded_settings

    diffusion, regression = (checkpoint_sha256(c) for c in checkpoints)
    recorded = {methods: recorded_settings(settings(checkpoints, methods=methods))
                for methods in (("expert", "vint", "nomad"), ("nomad", "full"), ("expert", "vint"))}
    shas = {methods: (r["checkpoint_sha256"], r["regression_checkpoint_sha256"]) for methods, r in recorded.items()}
    assert shas == {("expert", "vint", "nomad"): (diffusion, regression), ("nomad", "full"): (diffusion, None),
                    ("expert", "vint"): (None, regression)}
    table = run_imagenav_eval(settings(checkpoints, methods=("nomad",), routes=ROUTES[:1], repeats=1),
                              progress=False)
    assert table["checkpoint_sha256"] == {"diffusion": diffusion, "regression": None}


def test_oracle_and_learned_localisation_both_run(checkpoints):
    for localization in ("oracle", "learned"):
        table = run_imagenav_eval(settings(checkpoints, methods=("nomad",), repeats=1, localization=localization),
                                  progress=False)
        assert table["methods"]["nomad"]["overall"]["n"] == 2


def test_topomap_library_picks_the_map_of_the_goal(checkpoints):
    from fpg_gym.policies import load_policy
    from fpg_gym.wrappers import FPGPolicyWrapper

    maps = route_topomaps(ROUTES)
    policy = load_policy(checkpoints[0])
    agent = TopomapLibraryAgent(FPGPolicyWrapper(policy, None), policy.predict_distance, maps)
    env = gym.make("fpg/ImageNav-v0")
    obs, _ = env.reset(seed=0, options={"route": "indoor-1-0"})
    agent.reset(1)
    agent.predict({k: v[None] for k, v in obs.items()}, episode_start=np.array([True]))
    localizer = agent.nav.localizers[0]
    assert localizer is not None and np.array_equal(localizer.topomap, maps["indoor-1-0"])
    obs["goal_image"] = np.zeros_like(obs["goal_image"])
    with pytest.raises(ValueError, match="matches none"):
        agent.predict({k: v[None] for k, v in obs.items()}, episode_start=np.array([True]))
    env.close()


def test_route_options_and_bad_settings():
    options = RouteOptions({5: "open-0-0"})
    assert options(5) == {"route": "open-0-0"}
    with pytest.raises(ValueError, match="unknown methods"):
        ImageNavEvalSettings(methods=("nomad", "magic"))
    with pytest.raises(ValueError, match="unknown routes"):
        ImageNavEvalSettings(routes=("open-9-9",))
    with pytest.raises(ValueError, match="localization"):
        ImageNavEvalSettings(localization="gps")
    assert set(ImageNavEvalSettings().methods) <= set(IMAGENAV_METHODS)


def test_perturbations_act_only_inside_their_window():
    env = gym.make("fpg/ImageNav-v0", route="open-0-0")
    wrong = np.full((96, 96, 3), 7, dtype=np.uint8)
    clean = gym.make("fpg/ImageNav-v0", route="open-0-0")
    for kind in ("noise", "occlusion", "wrong_goal"):
        wrapped = PerturbedObservations(gym.make("fpg/ImageNav-v0", route="open-0-0"), kind, (1, 2), wrong_goal=wrong)
        a, _ = wrapped.reset(seed=0)
        b, _ = clean.reset(seed=0)
        assert all(np.array_equal(a[k], b[k]) for k in a)  # step 0: outside the window
        changed = []
        for _ in range(3):
            a, *_ = wrapped.step(np.array([0.1, 0.0], dtype=np.float32))
            b, *_ = clean.step(np.array([0.1, 0.0], dtype=np.float32))
            changed.append(any(not np.array_equal(a[k], b[k]) for k in a))
        assert changed == [True, True, False]
        if kind == "wrong_goal":
            wrapped.reset(seed=0)
            wrapped.step(np.zeros(2, dtype=np.float32))
        wrapped.close()
    with pytest.raises(ValueError, match="kind"):
        PerturbedObservations(env, "blur", (0, 1))
    with pytest.raises(ValueError, match="wrong_goal"):
        PerturbedObservations(env, "wrong_goal", (0, 1), wrong_goal=np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(ValueError, match="window"):
        PerturbedObservations(env, "noise", (3, 1))
    env.close()
    clean.close()


def test_uncertainty_study_and_figures(checkpoints, tmp_path):
    from fpg_gym.tasks.imagenav.study import plot_uncertainty, trajectory_figure

    study = UncertaintySettings(checkpoint=checkpoints[0], routes=ROUTES, window=(2, 4), max_steps=6,
                                num_candidates=2, num_inference_steps=2)
    summary, traces = run_uncertainty_study(study, progress=False)
    assert set(summary["auroc"]) == {"noise", "occlusion", "wrong_goal", "pooled"}
    assert all(0.0 <= v <= 1.0 for v in summary["auroc"].values())
    assert summary["n_perturbed_decisions"] == {"noise": 6, "occlusion": 6, "wrong_goal": 6}
    from fpg_gym.policies import checkpoint_sha256

    assert summary["settings"]["checkpoint_sha256"] == checkpoint_sha256(checkpoints[0])
    assert len(traces) == 8 and all(t.log_tfds.size == 6 and np.isfinite(t.log_tfds).all() for t in traces)
    # the JSON keeps what the AUROCs are computed from: recomputing them from its episodes gives the same
    from sklearn.metrics import roc_auc_score

    eps = summary["episodes"]
    negatives = np.concatenate([e["log_tfds"] for e in eps if e["perturbation"] == "none"])
    for kind in ("noise", "occlusion", "wrong_goal"):
        positives = np.concatenate([np.asarray(e["log_tfds"])[e["perturbed"]] for e in eps
                                    if e["perturbation"] == kind])
        labels = np.r_[np.ones(positives.size), np.zeros(negatives.size)]
        assert summary["auroc"][kind] == pytest.approx(roc_auc_score(labels, np.r_[positives, negatives]))
    ci = summary["auroc_ci"]
    assert set(ci) == set(summary["auroc"]) and all(0.0 <= lo <= hi <= 1.0 for lo, hi in ci.values())
    assert summary["auroc_ci_method"].startswith("percentile bootstrap over routes")
    assert traces[0].candidates[0].shape == (2, 8, 2)
    # the baseline score: the spread of the decision's candidates, kept per decision and scored the same way
    from fpg_gym.tasks.imagenav.study import candidate_spread

    assert traces[0].candidate_spread[0] == pytest.approx(candidate_spread(traces[0].candidates[0]))  # frame-invariant
    spread = summary["baseline_scores"]["candidate_spread"]
    negatives = np.concatenate([e["candidate_spread"] for e in eps if e["perturbation"] == "none"])
    assert (negatives > 0).all()
    positives = np.concatenate([np.asarray(e["candidate_spread"])[e["perturbed"]] for e in eps
                                if e["perturbation"] != "none"])
    labels = np.r_[np.ones(positives.size), np.zeros(negatives.size)]
    assert spread["auroc"]["pooled"] == pytest.approx(roc_auc_score(labels, np.r_[positives, negatives]))
    assert set(spread["auroc_ci"]) == set(summary["auroc"]) and spread["mean"]["none"] == pytest.approx(
        negatives.mean())
    assert plot_uncertainty(traces, tmp_path / "u.png").is_file()
    assert trajectory_figure({"a": traces[0], "b": traces[1]}, tmp_path / "t.png").is_file()


def test_cli_eval_and_latency(checkpoints, tmp_path, capsys):
    from fpg_gym.cli.main import main

    out = tmp_path / "t.json"
    assert main(["eval", "imagenav", "--policy", checkpoints[0], "--regression-policy", checkpoints[1],
                 "--routes", "open-0-0", "--repeats", "1", "--max-episode-steps", "3", "--methods", "vint", "full",
                 "--num-candidates", "2", "--steps", "2", "--json", str(out)]) == 0
    assert set(json.loads(out.read_text())["methods"]) == {"vint", "full"}
    assert (tmp_path / "t_bars.png").is_file()  # <json stem>_bars.png
    assert json.loads(out.read_text())["bars"] == str(tmp_path / "t_bars.png")
    lat = tmp_path / "lat.json"
    assert main(["bench", "latency", "--policy", checkpoints[0], "--quick", "--repeats", "1", "--no-progress",
                 "--json", str(lat)]) == 0
    result = json.loads(lat.read_text())
    assert {r["row"] for r in result["rows"]} == {"nomad", "vjp-fisher", "fpg-ops", "fpg-ops-no-tfds", "full"}
    assert all(r["steps"] == 4 and r["total_ms"] >= r["denoise_ms"] > 0 for r in result["rows"])
    assert main(["bench", "latency", "--policy", checkpoints[0], "--quick", "--repeats", "1", "--no-progress",
                 "--rows", "fpg-exact", "--json", str(lat)]) == 0
    result = json.loads(lat.read_text())
    assert [(r["row"], r["method"]) for r in result["rows"]] == [("nomad", "none"), ("fpg-exact", "fpg")]
    assert set(result["targets"]) == {"encode_ms", "fpg-exact / nomad at 4 steps (<= 2)"}
    capsys.readouterr()
    assert main(["bench", "latency", "--policy", checkpoints[0], "--quick", "--rows", "fpg-typo"]) == 2
    assert "rows must be some of nomad, vjp-fisher" in capsys.readouterr().err
    assert main(["eval", "imagenav", "--routes", "nowhere-1"]) == 2
    assert "unknown routes" in capsys.readouterr().err
    assert main(["eval", "imagenav", "--guidance-substep", "0.05"]) == 2
    assert "--guidance-substep applies only with --guidance-step stable" in capsys.readouterr().err


def test_cli_eval_stable_guidance_step(checkpoints, tmp_path):
    """``--guidance-step stable`` runs the guided rows with the clearance study's step rule and records it; the
    default keeps the published table's paper step."""
    from fpg_gym.cli.main import main

    common = ["eval", "imagenav", "--policy", checkpoints[0], "--regression-policy", checkpoints[1], "--routes",
              "open-0-0", "--repeats", "1", "--max-episode-steps", "3", "--methods", "nomad+fpg",
              "--num-candidates", "2", "--steps", "2"]
    paper, stable = tmp_path / "paper.json", tmp_path / "stable.json"
    assert main([*common, "--json", str(paper)]) == 0
    assert main([*common, "--guidance-step", "stable", "--gamma", "0.1", "--guidance-substep", "0.05",
                 "--json", str(stable)]) == 0
    assert json.loads(paper.read_text())["settings"]["sampler_overrides"] == {}
    recorded = json.loads(stable.read_text())["settings"]
    assert recorded["sampler_overrides"] == {"guidance_step": "stable", "guidance_substep": 0.05}
    assert recorded["gamma"] == 0.1
    from fpg_gym.policies import load_policy
    from fpg_gym.tasks.imagenav.protocol import sampler_config

    config = sampler_config(settings(checkpoints, sampler_overrides=recorded["sampler_overrides"]), "nomad+fpg",
                            load_policy(checkpoints[0]))
    assert config.guidance_step == "stable" and config.guidance_substep == 0.05


def test_cli_eval_timestep_spacing(checkpoints, tmp_path):
    """The protocol samples DDIM-4 with trailing spacing (chosen on the validation routes); ``--timestep-spacing
    leading`` (diffusers' default, the tables before that choice) reaches the sampler and the JSON."""
    from fpg_gym.cli.main import build_parser, main
    from fpg_gym.policies import load_policy
    from fpg_gym.policies.adapter import TIMESTEP_SPACINGS
    from fpg_gym.tasks.imagenav.policy import imagenav_sampler_config
    from fpg_gym.tasks.imagenav.protocol import sampler_config
    from fpg_gym.tasks.imagenav.settings import TIMESTEP_SPACING, ClearanceStudySettings, UncertaintySettings

    assert TIMESTEP_SPACING == "trailing"
    from fpg_gym.tasks.imagenav import settings as imagenav_settings

    assert imagenav_settings.TIMESTEP_SPACINGS == TIMESTEP_SPACINGS  # the light copy the settings validate with
    assert build_parser().parse_args(["eval", "imagenav"]).timestep_spacing == TIMESTEP_SPACING
    assert UncertaintySettings().timestep_spacing == ClearanceStudySettings().timestep_spacing == TIMESTEP_SPACING
    assert ClearanceStudySettings().eval_settings(("tg",), 0.1).timestep_spacing == TIMESTEP_SPACING
    assert imagenav_sampler_config(load_policy(checkpoints[0])).timestep_spacing == TIMESTEP_SPACING
    parser = build_parser()
    assert parser.parse_args(["eval", "imagenav-uncertainty"]).timestep_spacing == TIMESTEP_SPACING
    assert parser.parse_args(["study", "guidance", "--env", "imagenav", "--timestep-spacing", "leading"]
                             ).timestep_spacing == "leading"
    out = tmp_path / "leading.json"
    assert main(["eval", "imagenav", "--policy", checkpoints[0], "--regression-policy", checkpoints[1], "--routes",
                 "open-0-0", "--repeats", "1", "--max-episode-steps", "3", "--methods", "nomad", "--steps", "2",
                 "--timestep-spacing", "leading", "--json", str(out)]) == 0
    recorded = json.loads(out.read_text())["settings"]
    assert recorded["timestep_spacing"] == "leading" and recorded["sampler_overrides"] == {}
    config = sampler_config(settings(checkpoints, timestep_spacing=recorded["timestep_spacing"]), "nomad",
                            load_policy(checkpoints[0]))
    assert config.timestep_spacing == "leading"
    assert sampler_config(settings(checkpoints), "full", load_policy(checkpoints[0])).timestep_spacing == "trailing"
    for spacing in TIMESTEP_SPACINGS:  # the CLI's choices are the library's
        assert build_parser().parse_args(["eval", "imagenav", "--timestep-spacing", spacing]).timestep_spacing \
            == spacing
    with pytest.raises(ValueError, match="timestep_spacing must be one of"):
        ImageNavEvalSettings(timestep_spacing="uniform")


def test_cli_collect_and_train(tmp_path):
    from fpg_gym.cli.main import main

    store = tmp_path / "nav.zarr"
    assert main(["collect", "imagenav", "--episodes", "1", "--out", str(store), "--max-steps", "20"]) == 0
    run = tmp_path / "run"
    assert main(["train", "imagenav", "--data", str(store), "--out", str(run), "--steps", "2", "--batch-size",
                 "4"]) == 0
    assert (run / "config.json").is_file() and (run / "model.safetensors").is_file()


def test_trajectory_figure_for_every_row_and_uncertainty_cli(checkpoints, tmp_path):
    from fpg_gym.cli.main import main
    from fpg_gym.tasks.imagenav.study import figure_for_settings

    s = settings(checkpoints, methods=("expert", "vint", "full"), routes=("indoor-1-0",))
    assert figure_for_settings(s, tmp_path / "traj.png").is_file()
    out = tmp_path / "u.json"
    assert main(["eval", "imagenav-uncertainty", "--policy", checkpoints[0], "--routes", "open-0-0",
                 "--perturbations", "noise", "--window", "1", "2", "--max-steps", "4", "--num-candidates", "2",
                 "--steps", "2", "--json", str(out)]) == 0
    summary = json.loads(out.read_text())
    assert set(summary["auroc"]) == {"noise", "pooled"} and (tmp_path / "u.png").is_file()
    assert main(["bench", "env", "--env", "imagenav", "--steps", "20", "--json", str(tmp_path / "r.json")]) == 0
    assert all(r["fps"] > 0 for r in json.loads((tmp_path / "r.json").read_text())["render"])


def test_bar_chart_units_intervals_and_range(tmp_path, figures):
    from matplotlib.container import BarContainer

    from fpg_gym.tasks.imagenav.protocol import plot_imagenav_bars

    stat = {"n": 4, "kind": "mean"}
    overall = {"success": {"mean": 0.25, "ci": [0.05, 0.7], "n": 4, "kind": "rate"},
               "collisions": {**stat, "mean": 0.25, "ci": [-0.55, 1.05]},  # normal intervals below 0 / above 1
               "spl": {**stat, "mean": 0.2, "ci": [-0.4, 0.8]}, "path_length": {**stat, "mean": 3.0, "ci": [1.0, 5.0]}}
    new = {k: {**v, "ci_method": "wilson" if k == "success" else "t"} for k, v in overall.items()}
    table = {"routes": ["open-0-0"], "repeats": 4, "methods": {"old": {"overall": overall}, "new": {"overall": new}}}
    assert plot_imagenav_bars(table, tmp_path / "imagenav_eval_bars.png").is_file()
    axes = figures[-1].axes
    assert [ax.get_ylabel() for ax in axes] == ["success rate", "collisions per episode (count)", "SPL",
                                                "path length (m)"]
    assert "95% Wilson" in axes[0].get_title()
    assert "95% normal / 95% t, clipped to >= 0" in axes[1].get_title()
    assert "clipped to [0, 1]" in axes[2].get_title() and "clipped to >= 0" in axes[3].get_title()
    for ax, top in zip(axes, (1.0, None, 1.0, None), strict=True):
        bars = next(c for c in ax.containers if isinstance(c, BarContainer))
        ends = np.array([[s[:, 1].min(), s[:, 1].max()] for s in bars.errorbar.lines[2][0].get_segments()])
        assert ends.min() >= 0.0 and (top is None or ends.max() <= top)


def test_trajectory_figure_titles_apart_and_a_legend_entry_per_style(tmp_path, figures):
    from fpg_gym.tasks.imagenav.study import EpisodeTrace, trajectory_figure

    poses = np.stack([np.linspace(-2, 2, 10), np.zeros(10), np.zeros(10)], axis=1)
    cands = [np.stack([poses[i:i + 4, :2] + 0.1 * k for k in range(3)]) for i in range(6)]
    traces = {name: EpisodeTrace("open-0-1", "none", poses, np.zeros(9, bool), np.zeros(9), cands, [], False, 2)
              for name in ("nomad+fpg+randblend", "nomad+randblend", "expert", "vint", "full")}
    assert trajectory_figure(traces, tmp_path / "t.png", every=2).is_file()
    fig = figures[-1]
    renderer = fig.canvas.get_renderer()
    panels = [ax for ax in fig.axes if ax.axison]
    assert len(panels) == 5
    for ax in panels:  # no panel title runs into another panel
        title = ax.title.get_window_extent(renderer)
        assert not any(title.overlaps(other.get_window_extent(renderer)) for other in panels if other is not ax)
    assert "2 collisions" in panels[0].get_title()
    legend = {t.get_text() for t in fig.legends[0].get_texts()}
    assert {"executed path", "start", "expert (A*) path", "topological-map nodes", "first subgoal node",
            "goal (success radius)", "obstacle"} <= legend
    assert "sampled candidates (every 2 decisions)" in legend


def test_trajectory_figure_replays_the_tables_first_episode_of_its_route(checkpoints, tmp_path, monkeypatch):
    """Each panel is the episode the table counts: same env seed, same sampler seeding as the runner."""
    import fpg_gym.tasks.imagenav.study as study

    s = settings(checkpoints, methods=("nomad", "full"), repeats=1, max_episode_steps=6)
    traced = {}
    monkeypatch.setattr(study, "trajectory_figure", lambda traces, path, every: traced.update(traces) or path)
    route = ROUTES[1]  # the second route: env seed seed_start + 1000
    study.figure_for_settings(s, tmp_path / "traj.png", route=route)
    table = run_imagenav_eval(s, progress=False)
    assert set(traced) == {"nomad", "full"}
    for method, trace in traced.items():
        episode = table["methods"][method]["by_route"][route]
        assert episode["path_length"][0] == pytest.approx(trace.path_length, rel=1e-9), (method, episode)
        assert bool(episode["success"][0]) == trace.success and episode["collisions"][0] == trace.collisions


def test_cli_eval_resumes_an_interrupted_table(checkpoints, tmp_path, monkeypatch, capsys):
    """Each finished row is saved to <json>.partial; --resume keeps those rows and runs only the rest, and the
    table equals an uninterrupted run's; without --resume, or with other settings, the journal is not touched."""
    from fpg_gym.cli.main import main
    from fpg_gym.tasks.imagenav import protocol

    common = ["eval", "imagenav", "--policy", checkpoints[0], "--regression-policy", checkpoints[1], "--routes",
              "open-0-0", "--repeats", "1", "--max-episode-steps", "3", "--num-candidates", "2", "--steps", "2",
              "--methods", "expert", "vint", "nomad"]
    whole, out = tmp_path / "whole.json", tmp_path / "t.json"
    journal = tmp_path / "t.json.partial"
    assert main([*common, "--json", str(whole)]) == 0
    assert not (tmp_path / "whole.json.partial").exists()  # removed once the table is written

    make_agent = protocol.imagenav_agent

    def interrupted(settings, method, *args, **kwargs):
        if method == "nomad":
            raise KeyboardInterrupt
        return make_agent(settings, method, *args, **kwargs)

    monkeypatch.setattr(protocol, "imagenav_agent", interrupted)
    capsys.readouterr()
    assert main([*common, "--json", str(out)]) == 130  # interrupted
    assert f"2 finished row(s) saved in {journal}; the same command with --resume" in capsys.readouterr().err
    monkeypatch.setattr(protocol, "imagenav_agent", make_agent)
    assert not out.exists() and list(json.loads(journal.read_text())["rows"]) == ["expert", "vint"]

    capsys.readouterr()
    assert main([*common, "--json", str(out)]) == 2  # a journal exists: refused, and left as it was
    assert "pass --resume to continue it" in capsys.readouterr().err
    other = list(common)
    other[common.index("--repeats") + 1] = "2"
    assert main([*other, "--json", str(out), "--resume"]) == 2
    assert "other settings (repeats: 1 in the journal, 2 now)" in capsys.readouterr().err
    assert main([*common[:-4], "--methods", "vint", "--resume"]) == 2
    assert "give --json" in capsys.readouterr().err
    assert list(json.loads(journal.read_text())["rows"]) == ["expert", "vint"]

    assert main([*common, "--json", str(out), "--resume"]) == 0
    table, reference = json.loads(out.read_text()), json.loads(whole.read_text())
    assert table["resumed_methods"] == ["expert", "vint"] and "resumed_methods" not in reference
    assert not journal.exists()
    for method in ("expert", "vint", "nomad"):
        row, ref = dict(table["methods"][method]), dict(reference["methods"][method])
        row.pop("wall_time_s"), ref.pop("wall_time_s")
        assert row == ref, method


def test_mann_whitney_auroc_equals_scikit_learn_with_ties():
    from sklearn.metrics import roc_auc_score

    from fpg_gym.tasks.imagenav.study import mann_whitney_auroc

    rng = np.random.default_rng(3)
    pos, neg = rng.integers(0, 5, 40).astype(float), rng.integers(0, 6, 70).astype(float)  # many ties
    labels = np.r_[np.ones(40), np.zeros(70)]
    assert mann_whitney_auroc(pos, neg) == pytest.approx(roc_auc_score(labels, np.r_[pos, neg]))


def test_candidate_spread_is_the_mean_distance_to_the_candidates_mean():
    from fpg_gym.tasks.imagenav.study import candidate_spread

    # two candidates 2 m apart along x, the same at both waypoints: each is 1 m from the mean
    candidates = np.array([[[0.0, 0.0], [1.0, 1.0]], [[2.0, 0.0], [3.0, 1.0]]])
    assert candidate_spread(candidates) == pytest.approx(1.0)
    assert candidate_spread(candidates[:1]) == 0.0  # one candidate: no spread
    with pytest.raises(ValueError, match=r"shape \(K, H, D\)"):
        candidate_spread(np.zeros((4, 2)))


def test_route_bootstrap_auroc_resamples_routes():
    from fpg_gym.tasks.imagenav.study import route_bootstrap_auroc

    rng = np.random.default_rng(0)
    # a clear signal: every route's perturbed scores sit above its nominal ones -> the interval is near 1
    pos = {f"r{i}": rng.normal(3.0, 1.0, 20) for i in range(6)}
    neg = {f"r{i}": rng.normal(0.0, 1.0, 100) for i in range(6)}
    lo, hi = route_bootstrap_auroc(pos, neg, resamples=300)
    assert 0.9 < lo <= hi <= 1.0
    assert route_bootstrap_auroc(pos, neg, resamples=300) == [lo, hi]  # a fixed seed
    # one route carries the whole signal: the pooled AUROC is about 0.58, and since a resample leaves that route
    # out a third of the time, the interval reaches down to chance (pooled decisions would give about +-0.03)
    pos = {f"r{i}": rng.normal(5.0 if i == 0 else 0.0, 1.0, 20) for i in range(6)}
    neg = {f"r{i}": rng.normal(0.0, 1.0, 100) for i in range(6)}
    lo, hi = route_bootstrap_auroc(pos, neg, resamples=500)
    assert lo < 0.53 and hi > 0.65
    assert route_bootstrap_auroc({"r0": pos["r0"]}, {"r0": neg["r0"]}) is None  # one route: no interval
    with pytest.raises(ValueError, match="same routes"):
        route_bootstrap_auroc(pos, {"r0": neg["r0"]})
