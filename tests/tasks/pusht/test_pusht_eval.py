"""``eval pusht`` on a tiny random policy: protocol, JSON shape, videos, plot."""

from __future__ import annotations

import json

import pytest
import torch

from fpg_gym.policies import LowdimDiffusionPolicy, LowdimPolicyConfig
from fpg_gym.tasks.pusht.protocol import PushTEvalSettings, format_pusht_table, pusht_agent, run_pusht_eval


def tiny_pusht_policy() -> LowdimDiffusionPolicy:
    torch.manual_seed(0)
    cfg = LowdimPolicyConfig(horizon=8, action_dim=2, obs_dim=20, n_obs_steps=2, n_action_steps=4,
                             obs_key="keypoints",
                             unet={"down_dims": (16, 32), "diffusion_step_embed_dim": 16, "kernel_size": 3,
                                   "n_groups": 4})
    policy = LowdimDiffusionPolicy(cfg).eval()
    with torch.no_grad():  # actions in [-1, 1] -> pixels around the arena's centre
        policy.action_normalizer.scale.fill_(1 / 200.0)
        policy.action_normalizer.offset.fill_(-256 / 200.0)
        policy.obs_normalizer.scale.fill_(1 / 256.0)
        policy.obs_normalizer.offset.fill_(-1.0)
    return policy


def test_pusht_table_shape_video_and_plot(tmp_path):
    settings = PushTEvalSettings(checkpoint="tiny", episodes=3, methods=("none", "fpg-ops"), num_envs=2,
                                 max_episode_steps=12, num_inference_steps=3, video_size=64)
    table = run_pusht_eval(settings, policy=tiny_pusht_policy(), out_dir=tmp_path, video=tmp_path / "vid",
                           progress=False)
    json.dumps(table)
    assert table["n_episodes"] == 3 and table["seeds"] == [100000, 100002]
    for row in table["methods"].values():
        assert set(row) >= {"mean_score", "mean_score_ci", "success_rate", "n"}
        assert row["n"] == 3
        assert 0.0 <= row["mean_score"] <= 1.0
        assert row["mean_score"] == pytest.approx(sum(row["scores"]) / 3)
    assert sorted(p.name for p in (tmp_path / "vid").glob("*.gif")) == [
        "fpg_PushT-v0_fpg-ops_ep0.gif", "fpg_PushT-v0_none_ep0.gif"]
    assert table["figure"] == str(tmp_path / "pusht_eval_bars.png") and (tmp_path / "pusht_eval_bars.png").is_file()
    for row in table["methods"].values():  # a clipped t interval of the score, a Wilson interval of the rate
        assert row["ci_method"] == {"mean_score": "t", "success_rate": "wilson"}
        assert 0.0 <= row["mean_score_ci"][0] <= row["mean_score"] <= row["mean_score_ci"][1] <= 1.0
    assert "fpg-ops - none (paired)" in format_pusht_table(table)


def test_pusht_rows_use_the_documented_sampler():
    policy = tiny_pusht_policy()
    settings = PushTEvalSettings(num_inference_steps=5)
    none, fpg = pusht_agent(settings, "none", policy), pusht_agent(settings, "fpg-ops", policy)
    assert (none.config.method, none.config.blending) == ("none", "first")
    assert (fpg.config.method, fpg.config.blending) == ("fpg-ops", "weighted")
    assert none.config.num_inference_steps == fpg.config.num_inference_steps == 5
    assert none.config.num_candidates == fpg.config.num_candidates == settings.num_candidates


def test_pusht_settings_errors():
    with pytest.raises(ValueError, match="unknown methods"):
        PushTEvalSettings(methods=("nope",))
    with pytest.raises(ValueError, match="episodes"):
        PushTEvalSettings(episodes=0)


def test_quick_eval_pusht_runs_through_the_runner():
    from fpg_gym.tasks.pusht.train import quick_eval_pusht
    from fpg_gym.wrappers import FPGConfig

    out = quick_eval_pusht(tiny_pusht_policy(), [3, 4], max_steps=10,
                           sampler_config=FPGConfig(method="none", num_candidates=1, num_inference_steps=2,
                                                    tail_steps=1))
    assert out["episodes"] == 2 and [r["seed"] for r in out["results"]] == [3, 4]
    assert all(r["steps"] == 10 and 0.0 <= r["score"] <= 1.0 for r in out["results"])
    assert out["mean_score"] == pytest.approx(sum(r["score"] for r in out["results"]) / 2)
