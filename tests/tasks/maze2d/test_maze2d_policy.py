"""The Maze2D planner: shapes, inpainting, waypoint pursuit, training loop, eval and CLI."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch

from fpg_gym.policies import Maze2DPlanner, Maze2DPolicyConfig, load_policy, pursue_waypoints
from fpg_gym.tasks.maze2d.policy import sample_grid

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
    assert tables[0]["map_seeds"] == [2_000_000, 2_000_001]
    fisher = tables[0]["fisher"]
    assert set(fisher["fisher_drift_relative"]) == {"fpg-ops", "tg", "fpg-ops+tg"}
    assert 0.0 <= fisher["ops_cosine_to_exact"] <= 1.0
    assert (tmp_path / "fig.png").stat().st_size > 1000
    json.dumps(tables)
    with pytest.raises(ValueError, match="unknown methods"):
        EvalSettings(methods=("fpg++",))


def test_cli_eval_maze2d_blending(tiny_checkpoint, tmp_path):
    """``--blending`` picks FPGConfig.blending for every row; the JSON records it; the default is the paper's."""
    from fpg_gym.cli.eval import MAZE2D_BLENDING_CHOICES
    from fpg_gym.cli.main import main
    from fpg_gym.wrappers import BLEND_MODES

    assert set(MAZE2D_BLENDING_CHOICES) == set(BLEND_MODES)
    tables = {}
    for mode in ("weighted", "cluster", "best"):
        out = tmp_path / f"{mode}.json"
        extra = [] if mode == "weighted" else ["--blending", mode]
        assert main(["eval", "maze2d", "--checkpoint", str(tiny_checkpoint), "--protocol", "open_loop", "--maps", "3",
                     "--methods", "none", "--num-envs", "3", "--drift-maps", "0", "--cosine-maps", "0",
                     "--json", str(out), *extra]) == 0
        tables[mode] = json.loads(out.read_text())
        assert tables[mode]["sampler"]["blending"] == mode
    # same candidates (same noise), different plans: the candidate rate is shared, the plan may differ
    rates = {m: t["methods"]["none"]["candidate_collision_rate"] for m, t in tables.items()}
    assert len(set(rates.values())) == 1
    with pytest.raises(SystemExit):
        main(["eval", "maze2d", "--blending", "median"])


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


# ------------------------------------------------------------------ how the planner reads its grids
def _grid_points(batch=2, n=7, seed=0):
    gen = torch.Generator().manual_seed(seed)
    grid = torch.randn(batch, 3, 8, 8, generator=gen, dtype=torch.float64)
    points = torch.rand(batch, n, 2, generator=gen, dtype=torch.float64) * 1.6 - 0.8
    return grid, points


def test_bspline_sampling_reproduces_constants_and_linear_fields():
    _, points = _grid_points()
    const = torch.full((2, 1, 8, 8), 2.5, dtype=torch.float64)
    assert torch.allclose(sample_grid(const, points), torch.full((2, 7, 1), 2.5, dtype=torch.float64))
    centres = -1 + (2 * torch.arange(8, dtype=torch.float64) + 1) / 8
    linear = (3 * centres[None, :] - 2 * centres[:, None])[None, None].expand(2, 1, 8, 8)  # 3x - 2y
    inner = points.clamp(-0.6, 0.6)  # two cells from the border: the clamped taps do not matter
    assert torch.allclose(sample_grid(linear, inner)[..., 0], 3 * inner[..., 0] - 2 * inner[..., 1])


def test_bilinear_mode_is_grid_sample():
    grid, points = _grid_points()
    ref = torch.nn.functional.grid_sample(grid, points[:, :, None], mode="bilinear", padding_mode="border",
                                          align_corners=False)[..., 0].transpose(1, 2)
    assert torch.equal(sample_grid(grid, points, "bilinear"), ref)


def _reader(grid, mode: str):
    def f(x: float) -> float:
        return float(sample_grid(grid[:1, :1], torch.tensor([[[x, 0.1]]], dtype=torch.float64), mode))

    return f


KNOT = -1 + 9 / 8  # a cell-centre line of an 8-cell grid


def _slope_jump(f, h: float = 1e-5) -> float:
    """|f'(KNOT+) - f'(KNOT-)| by one-sided differences."""
    return abs((f(KNOT + h) - f(KNOT)) / h - (f(KNOT) - f(KNOT - h)) / h)


def _curvature_jump(f, d: float, h: float = 1e-4) -> float:
    """|f''(KNOT + d) - f''(KNOT - d)|: goes to 0 with d where f'' is continuous."""
    def second(x: float) -> float:
        return (f(x + h) - 2 * f(x) + f(x - h)) / h**2

    return abs(second(KNOT + d) - second(KNOT - d))


def test_bspline_sampling_is_smooth_where_bilinear_has_a_kink():
    grid, _ = _grid_points()
    bilinear, bspline = _reader(grid, "bilinear"), _reader(grid, "bspline")
    # bilinear: the first derivative jumps across a cell-centre line (by O(1) for random values)
    assert _slope_jump(bilinear) > 1e-1
    # B-spline: it does not (C1) ...
    assert _slope_jump(bspline) < 1e-3
    # ... and neither does the second derivative (C2): its jump shrinks with the distance d
    far, near = _curvature_jump(bspline, 1e-2), _curvature_jump(bspline, 1e-3)
    assert near < 0.2 * far, (near, far)


def test_bspline_sampling_has_second_derivatives_and_validates():
    grid, points = _grid_points()
    points.requires_grad_(True)
    (grad,) = torch.autograd.grad(sample_grid(grid, points).sum(), points, create_graph=True)
    (hess,) = torch.autograd.grad(grad.pow(2).sum(), points)
    assert torch.isfinite(hess).all() and hess.abs().sum() > 0
    with pytest.raises(ValueError, match="mode must be one of"):
        sample_grid(grid, points, "nearest")
    with pytest.raises(ValueError, match=r"expected grid \(B, C, S, S\)"):
        sample_grid(grid[0], points)
    with pytest.raises(ValueError, match="feature_sampling must be one of"):
        Maze2DPlanner(Maze2DPolicyConfig(feature_sampling="bicubic"))


def test_configs_without_the_sampling_keys_load_as_the_bilinear_planner():
    old_style = {k: v for k, v in dataclasses.asdict(TINY).items() if k not in ("feature_sampling", "segment_features")}
    legacy = Maze2DPlanner.from_config_dict(old_style)
    assert (legacy.config.feature_sampling, legacy.config.segment_features) == ("bilinear", False)
    assert legacy.model.config.local_cond_dim == 16 + 3
    new = Maze2DPlanner.from_config_dict(dataclasses.asdict(TINY))
    assert (new.config.feature_sampling, new.config.segment_features) == ("bspline", True)
    assert new.model.config.local_cond_dim == 2 * (16 + 3)


def test_segment_features_let_a_waypoint_see_its_segment(tiny_checkpoint):
    policy = load_policy(tiny_checkpoint)
    assert policy.config.segment_features
    cond = policy.encode(_history(1))
    waypoints = torch.linspace(-0.8, 0.8, policy.horizon)[None, :, None].repeat(1, 1, 2)
    moved = waypoints.clone()
    moved[:, 10] += 0.3
    seen = {}
    for name, wp in (("base", waypoints), ("moved", moved)):
        tokens, local_map, tsdf, endpoints = policy.split_cond(cond)
        where = torch.cat([wp, torch.cat([(wp[:, :-1] + wp[:, 1:]) / 2, wp[:, -1:]], 1)], 1)
        seen[name] = sample_grid(local_map, where)
    h = policy.horizon
    changed = (seen["base"] - seen["moved"]).abs().sum(-1)[0]
    # waypoint 10 itself, and the midpoints of segments 9-10 and 10-11, and nothing else
    assert set(torch.nonzero(changed).flatten().tolist()) == {10, h + 9, h + 10}


def test_exact_fpg_step_is_second_order_on_the_bspline_planner():
    """Issue #15 item 6: with C2 grid reads the exact-normal drift slope is ~2; bilinear reads break it."""
    from fpg_gym.wrappers import FPGConfig, GuidedSampler
    from fpg_gym.wrappers.fisher import remove_component, step_fds

    def slope(mode: str) -> float:
        torch.manual_seed(0)
        policy = Maze2DPlanner(dataclasses.replace(TINY, feature_sampling=mode)).double().eval()
        cond = policy.encode(_history(2)).double()
        gen = torch.Generator().manual_seed(3)
        actions = (torch.rand(2, policy.horizon, 2, generator=gen, dtype=torch.float64) * 1.6 - 0.8)
        t = 20
        tb, ab = torch.full((2,), t), policy.scheduler.alphas_cumprod[t].double()
        sampler = GuidedSampler(policy, FPGConfig(method="fpg", seed=0))
        _, normal, _ = sampler._normal(actions, tb, ab, cond, sampler.probe_generator, {})
        u = torch.randn(actions.shape, generator=gen, dtype=torch.float64)
        step = remove_component(u, normal)
        step = step / step.flatten(1).norm(dim=1)[:, None, None]
        eps_fn = lambda a, c: policy.predict_eps(a, tb, c)  # noqa: E731
        fds0 = step_fds(eps_fn, actions, cond, ab, "exact")
        lengths = np.geomspace(2e-3, 5e-2, 5)  # steps that cross cell-centre lines (cells are 1/32 wide)
        drifts = [(step_fds(eps_fn, actions - s * step, cond, ab, "exact") - fds0).abs().mean().item()
                  for s in lengths]
        return float(np.polyfit(np.log(lengths), np.log(drifts), 1)[0])

    smooth, kinked = slope("bspline"), slope("bilinear")
    assert smooth >= 1.8, (smooth, kinked)
    assert kinked < smooth - 0.2, (smooth, kinked)
