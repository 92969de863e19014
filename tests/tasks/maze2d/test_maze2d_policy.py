"""The Maze2D planner: shapes, inpainting, waypoint pursuit, training loop, eval and CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from fpg_gym.policies import Maze2DPlanner, Maze2DPolicyConfig, load_policy, pursue_waypoints

TINY = Maze2DPolicyConfig(
    encoder_channels=(8, 8, 8), token_dim=8, global_dim=16,
    unet={"down_dims": (16, 32), "diffusion_step_embed_dim": 16, "kernel_size": 3, "n_groups": 8, "n_heads": 2},
)


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("ck") / "tiny_maze2d"
    Maze2DPlanner(TINY).save(path)
    return path


def _history(batch=2):
    gen = torch.Generator().manual_seed(0)
    return {
        "map": (torch.rand(batch, 1, 64, 64, generator=gen) > 0.8).float(),
        "observation": torch.rand(batch, 1, 2, generator=gen) * 2 - 1,
        "desired_goal": torch.rand(batch, 1, 2, generator=gen) * 2 - 1,
    }


def test_planner_round_trip_and_inpainting(tiny_checkpoint):
    from fpg_gym.wrappers import FPGConfig, GuidedSampler

    policy = load_policy(tiny_checkpoint)
    hist = _history()
    cond = policy.encode(hist)
    assert cond.shape == (2, 64 * 8 + 16 * 32 * 32 + 64 * 64 + 4)  # tokens, local map, TSDF, start and goal
    res = GuidedSampler(policy, FPGConfig(method="fpg-ops", seed=0, num_candidates=2)).sample(
        cond, inpainting=policy.inpainting(hist)
    )
    plans = policy.unnormalize_action(res.actions)
    assert torch.allclose(plans[:, :, 0], hist["observation"][:, None, 0].expand(-1, 2, -1))
    assert torch.allclose(plans[:, :, -1], hist["desired_goal"][:, None, 0].expand(-1, 2, -1))
    with pytest.raises(ValueError, match="map must be"):
        policy.encode({**hist, "map": torch.zeros(2, 1, 32, 32)})


def test_exact_fpg_works_through_cross_attention(tiny_checkpoint):
    """Double back-propagation through the attention layers (no fused kernel)."""
    from fpg_gym.wrappers import FPGConfig, GuidedSampler, TSDFGuidance

    policy = load_policy(tiny_checkpoint)
    hist = _history(1)
    res = GuidedSampler(policy, FPGConfig(method="fpg", seed=0, num_candidates=2, num_inference_steps=3,
                                          tail_steps=2), TSDFGuidance()).sample(
        policy.encode(hist), inpainting=policy.inpainting(hist), context=_context(hist))
    assert res.diagnostics["max_abs_cos_normal_delta"] < 1e-6


def _context(hist):
    from fpg_gym.wrappers import GuidanceContext

    return GuidanceContext(batch_index=torch.zeros(0, dtype=torch.long), obs={"map": hist["map"][:, 0].numpy()})


def test_pursue_waypoints_traces_the_polyline():
    waypoints = torch.tensor([[[0.0, 0.0], [0.12, 0.0], [0.12, 0.03], [0.2, 0.03]]], dtype=torch.float64)
    moves = pursue_waypoints(waypoints, 0.05, 6) * 0.05
    positions = torch.cumsum(moves[0], 0)
    # 0.05 of arc length per step: after 3 steps the agent is exactly at the second corner
    assert torch.allclose(positions[2], waypoints[0, 2])
    assert torch.allclose(moves[0, :2].norm(dim=-1), torch.full((2,), 0.05, dtype=torch.float64))
    assert torch.allclose(positions[-1], waypoints[0, -1])
    assert torch.all(moves.abs() <= 0.05 + 1e-12)


def test_training_reduces_the_loss_and_resumes(tmp_path):
    from fpg_gym.policies.training import TrainConfig
    from fpg_gym.tasks.maze2d.data import collect_maze2d
    from fpg_gym.tasks.maze2d.train import train_maze2d

    data = collect_maze2d(tmp_path / "data", episodes=16, progress=False)
    cfg = TrainConfig(steps=30, batch_size=8, log_every=10, save_every=20, warmup_steps=5)
    first = train_maze2d(data, tmp_path / "ck", cfg, progress=False, policy_config=TINY)
    assert first["final_loss"] is not None and np.isfinite(first["final_loss"])
    state = torch.load(tmp_path / "ck" / "trainer_state.pt", weights_only=True)
    history = [loss for _, loss in state["history"]]
    assert history[-1] < history[0]
    more = train_maze2d(data, tmp_path / "ck", TrainConfig(steps=40, batch_size=8, log_every=10, warmup_steps=5),
                        resume=True, progress=False, policy_config=TINY)
    assert more["steps"] == 40
    assert torch.load(tmp_path / "ck" / "trainer_state.pt", weights_only=True)["step"] == 40
    load_policy(tmp_path / "ck")


def test_eval_json_shape_and_figure(tiny_checkpoint, tmp_path):
    from fpg_gym.tasks.maze2d.protocol import EvalSettings, run_maze2d_eval

    settings = EvalSettings(checkpoint=str(tiny_checkpoint), n_maps=2, closed_loop_maps=1, max_episode_steps=9,
                            methods=("none", "fpg-ops", "tg", "fpg-ops+tg"), batch_maps=2, drift_maps=2,
                            cosine_maps=1)
    tables = run_maze2d_eval(settings, figure=tmp_path / "fig.png", progress=False)
    assert [t["protocol"] for t in tables] == ["open_loop", "closed_loop"]
    import hashlib

    weights_sha = hashlib.sha256((tiny_checkpoint / "model.safetensors").read_bytes()).hexdigest()
    for table in tables:
        assert set(table) >= {"protocol", "checkpoint", "n_maps", "map_seeds", "methods"}
        assert table["checkpoint_sha256"] == weights_sha
        for row in table["methods"].values():
            assert set(row) >= {"collision_rate", "collision_rate_ci", "path_length", "success_rate", "n"}
            lo, hi = row["collision_rate_ci"]
            assert 0 <= lo <= row["collision_rate"] <= hi <= 1
            assert row["ci_method"] == {"collision_rate": "wilson", "success_rate": "wilson", "path_length": "t"}
            if row["n"] >= 2:  # (one closed-loop map here: no interval of its mean)
                assert 0 <= row["path_length_ci"][0] <= row["path_length"] <= row["path_length_ci"][1]
    assert tables[0]["map_seeds"] == [1_000_000, 1_000_001]
    fisher = tables[0]["fisher"]
    assert set(fisher["fisher_drift_relative"]) == {"fpg-ops", "tg", "fpg-ops+tg"}
    assert 0.0 <= fisher["ops_cosine_to_exact"] <= 1.0
    assert (tmp_path / "fig.png").stat().st_size > 1000
    json.dumps(tables)
    with pytest.raises(ValueError, match="unknown methods"):
        EvalSettings(methods=("fpg++",))


def test_cli_bench_and_errors(tmp_path, capsys):
    from fpg_gym.cli.main import main

    out = tmp_path / "lat.json"
    assert main(["bench", "latency", "--quick", "--no-progress", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert isinstance(result["device"], str)
    from fpg_gym.bench.latency import ROWS

    methods = {r["method"] for r in result["rows"]}
    assert methods == set(ROWS)  # one row per estimator, side by side
    for row in result["rows"]:
        assert set(row) == {"model", "method", "sampler_method", "normal", "num_probes", "steps", "candidates",
                            "rounds", "denoise_ms", "total_ms", "ratio_vs_none", "cosine_to_exact",
                            "ops_cosine_to_exact"}
        assert (row["ops_cosine_to_exact"] is None) == (row["method"] != "fpg-ops")
    assert main(["bench", "env", "--steps", "2000", "--json", str(tmp_path / "env.json")]) == 0
    assert json.loads((tmp_path / "env.json").read_text())["steps_per_second"] > 0
    assert main(["eval", "maze2d", "--checkpoint", str(tmp_path / "missing")]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_local_condition_is_sampled_under_each_waypoint(tiny_checkpoint):
    policy = load_policy(tiny_checkpoint)
    hist = _history(1)
    cond = policy.encode(hist)
    tokens, local_map, tsdf, endpoints = policy.split_cond(cond)
    assert local_map.shape == (1, 16, 32, 32)
    # a waypoint's local feature depends on the map around it only: perturb one far corner of
    # the local map and waypoints far from it see the same local condition
    shifted = local_map.clone()
    shifted[..., :4, :4] += 10.0
    waypoints = torch.zeros(1, policy.horizon, 2)
    waypoints[:, :, 0] = 0.5
    with torch.no_grad():
        a = policy.predict_eps(waypoints, torch.tensor([5]), cond)
        b = policy.predict_eps(waypoints, torch.tensor([5]),
                               torch.cat([tokens.flatten(1), shifted.flatten(1), tsdf.flatten(1), endpoints], 1))
        c = policy.predict_eps(waypoints - 1.4, torch.tensor([5]),
                               torch.cat([tokens.flatten(1), shifted.flatten(1), tsdf.flatten(1), endpoints], 1))
        d = policy.predict_eps(waypoints - 1.4, torch.tensor([5]), cond)
    assert torch.allclose(a, b)
    assert not torch.allclose(c, d)
    with pytest.raises(ValueError, match="local_cond"):
        policy.model(waypoints, torch.tensor([5]), global_cond=torch.zeros(1, 20), tokens=tokens)
