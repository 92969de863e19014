"""``fpg/PushTKeepOut-v0``, :class:`KeepOutLoss` and the keep-out study (``study guidance --env pusht``)."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import torch
from test_pusht_eval import tiny_pusht_policy

import fpg_gym  # noqa: F401  (registers the envs)
from fpg_gym.tasks.pusht.keep_out import DEFAULT_CENTER, DEFAULT_RADIUS, episode_metrics
from fpg_gym.tasks.pusht.study import KeepOutStudySettings, format_keep_out_study, run_keep_out_study
from fpg_gym.wrappers import GuidanceContext, KeepOutLoss


def _context(n: int) -> GuidanceContext:
    return GuidanceContext(batch_index=torch.zeros(n, dtype=torch.long))


def test_env_counts_the_steps_that_end_inside_the_disc():
    env = gym.make("fpg/PushTKeepOut-v0", keep_out_center=(256.0, 416.0), keep_out_radius=40.0)
    _, info = env.reset(seed=0)
    assert info["keep_out_steps"] == 0 and info["keep_out_radius"] == 40.0
    assert np.allclose(info["keep_out_center"], (256.0, 416.0))
    inside = []
    for _ in range(40):  # drive into the disc, then out of it
        _, _, _, _, info = env.step(np.array([256.0, 416.0]))
        inside.append(info["in_keep_out"])
    for _ in range(30):
        _, _, _, _, info = env.step(np.array([100.0, 100.0]))
        inside.append(info["in_keep_out"])
    assert info["keep_out_steps"] == sum(inside) and 0 < sum(inside) < 70 and not inside[-1]
    metrics = episode_metrics(info, [0.0] * 70)
    assert metrics["keep_out_rate"] == pytest.approx(sum(inside) / 70) and metrics["keep_out_violated"]
    frame = env.render()  # the disc is drawn in red
    red = (frame[..., 0] > 200) & (frame[..., 1] < 60) & (frame[..., 2] < 60)
    assert red.sum() > 100
    _, info = env.reset(seed=1)
    assert info["keep_out_steps"] == 0
    assert env.spec.max_episode_steps == 300
    # the same physics as fpg/PushT-v0: identical observations for the same actions
    plain = gym.make("fpg/PushT-v0")
    a, _ = plain.reset(seed=3)
    b, _ = env.reset(seed=3)
    for action in ([300.0, 200.0], [120.0, 380.0]):
        a, *_ = plain.step(np.array(action))
        b, *_ = env.step(np.array(action))
    assert np.array_equal(a, b)


@pytest.mark.parametrize("kwargs, match", [
    ({"keep_out_radius": 0.0}, "keep_out_radius must be a finite number > 0"),
    ({"keep_out_center": (1.0, 2.0, 3.0)}, "keep_out_center must be two finite numbers"),
    ({"keep_out_center": (np.nan, 2.0)}, "keep_out_center must be two finite numbers"),
])
def test_env_refuses_a_bad_region(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make("fpg/PushTKeepOut-v0", **kwargs)


def test_keep_out_loss_is_a_bounded_gradient_barrier():
    loss = KeepOutLoss((100.0, 100.0), radius=20.0, margin=5.0, temperature=2.0)
    points = torch.tensor([[[100.0, 100.0], [110.0, 100.0], [100.0, 85.0], [160.0, 100.0]]], dtype=torch.float64,
                          requires_grad=True)
    value = loss(points, _context(1))
    value.sum().backward()
    grad = points.grad[0]
    # inside: deficit (mu - s) = 5 + 10 = 15 and 5 + 5 = 10 px; tau softplus(d / tau) ~ d; the centre adds 25
    assert value.item() == pytest.approx(25 + 15 + 10, abs=0.05)
    assert torch.equal(grad[0], torch.zeros(2, dtype=torch.float64))  # no direction out of the disc at its centre
    assert grad[1, 0] < -0.99 and grad[2, 1] > 0.99  # descending the loss moves them straight out
    assert grad.norm(dim=-1).max() <= 1.0 + 1e-9
    assert grad[3].norm() < 1e-6  # far outside: nothing
    with pytest.raises(ValueError, match="radius must be"):
        KeepOutLoss((0.0, 0.0), radius=-1.0)
    with pytest.raises(ValueError, match="center must be 2 finite numbers"):
        KeepOutLoss((0.0,), radius=1.0)
    with pytest.raises(ValueError, match="barrier must be"):
        KeepOutLoss((0.0, 0.0), radius=1.0, barrier="hinge")


def test_keep_out_guidance_keeps_the_pusher_out_where_unguided_sampling_does_not():
    """A tiny random policy whose targets all lie within 5 px of the arena's centre, inside a disc centred 30 px to
    its left: unguided, the pusher sits in the disc; a long enough stable step of keep-out guidance moves the
    targets out of it (and the pusher with them), a short one does not yet."""
    policy = tiny_pusht_policy()
    with torch.no_grad():
        policy.action_normalizer.scale.fill_(1 / 5.0)
        policy.action_normalizer.offset.fill_(-256 / 5.0)
    settings = KeepOutStudySettings(checkpoint="tiny", episodes=2, methods=("tg", "fpg-ops+tg"), gammas=(8.0, 64.0),
                                    keep_out_center=(226.0, 256.0), keep_out_radius=60.0, num_envs=2,
                                    max_episode_steps=32, num_inference_steps=3)
    study = run_keep_out_study(settings, policy=policy, progress=False)
    json.dumps(study)
    rows = {(r["method"], r["gamma"]): r for r in study["rows"]}
    assert set(rows) == {("none", 0.0)} | {(m, g) for m in ("tg", "fpg-ops+tg") for g in (8.0, 64.0)}
    unguided = rows[("none", 0.0)]["keep_out_rate"]
    assert unguided > 0.8
    for method in ("tg", "fpg-ops+tg"):
        assert rows[(method, 64.0)]["keep_out_rate"] < 0.2 * unguided
        assert rows[(method, 64.0)]["keep_out_rate"] <= rows[(method, 8.0)]["keep_out_rate"] <= unguided
    for row in study["rows"]:
        assert row["n"] == 2 and row["keep_out_rate_ci"][0] <= row["keep_out_rate"] <= row["keep_out_rate_ci"][1]
        assert 0.0 <= row["violation_rate"] <= 1.0 and len(row["scores"]) == 2
    assert study["seeds"] == [50_000, 50_001] and study["seed_range"] == "validation"
    assert "keep-out study" in format_keep_out_study(study)


def test_study_refuses_test_seeds_and_unguided_rows():
    with pytest.raises(ValueError, match="validation seeds"):
        KeepOutStudySettings(seed_start=100_000)
    with pytest.raises(ValueError, match="methods must be guided rows"):
        KeepOutStudySettings(methods=("none",))
    with pytest.raises(ValueError, match="gammas must be finite numbers > 0"):
        KeepOutStudySettings(gammas=(0.0,))
    assert KeepOutStudySettings().keep_out_center == DEFAULT_CENTER
    # a test run: test seeds only, one gamma only (nothing is chosen on the test seeds)
    assert KeepOutStudySettings(seed_range="test", seed_start=100_000, gammas=(8.0,)).seed_range == "test"
    with pytest.raises(ValueError, match="a test run takes PushT test seeds 100000"):
        KeepOutStudySettings(seed_range="test", gammas=(8.0,))
    with pytest.raises(ValueError, match="a test run reports one gamma"):
        KeepOutStudySettings(seed_range="test", seed_start=100_000, gammas=(4.0, 8.0))
    with pytest.raises(ValueError, match="seed_range must be 'validation' or 'test'"):
        KeepOutStudySettings(seed_range="train")
    assert KeepOutStudySettings().keep_out_radius == DEFAULT_RADIUS


def test_study_command_writes_json_and_figure(tmp_path, capsys):
    from fpg_gym.cli.main import main

    out = tmp_path / "keep_out.json"
    code = main(["study", "guidance", "--env", "pusht", "--json", str(out), "--episodes", "2", "--methods", "tg",
                 "--gammas", "16", "--inference-steps", "2", "--keep-out", "256", "300", "50", "--no-progress"])
    assert code == 0
    study = json.loads(out.read_text())
    assert study["env"] == "pusht" and study["checkpoint"] == "builtin:pusht" and len(study["rows"]) == 2
    assert study["settings"]["keep_out_center"] == [256.0, 300.0] and study["settings"]["num_inference_steps"] == 2
    assert (tmp_path / "keep_out_pareto.png").stat().st_size > 10_000
    assert "keep-out study" in capsys.readouterr().out
    assert main(["study", "guidance", "--env", "pusht", "--maps", "3"]) == 2  # a maze2d-only option
    assert "--maps do not apply to --env pusht" in capsys.readouterr().err
    assert main(["study", "guidance", "--env", "maze2d", "--episodes", "3"]) == 2
    assert main(["study", "guidance", "--env", "pusht", "--seed-start", "100000"]) == 2  # test seeds
    assert main(["study", "guidance", "--env", "maze2d", "--test"]) == 2
    assert "--test do not apply to --env maze2d" in capsys.readouterr().err
    assert main(["study", "guidance", "--env", "pusht", "--test", "--gammas", "4", "8"]) == 2
    assert "a test run reports one gamma" in capsys.readouterr().err


def test_study_command_test_run_uses_the_test_seeds(tmp_path):
    from fpg_gym.cli.main import main

    out = tmp_path / "keep_out_test.json"
    assert main(["study", "guidance", "--env", "pusht", "--test", "--json", str(out), "--episodes", "1",
                 "--methods", "tg", "--gammas", "8", "--inference-steps", "1", "--no-progress"]) == 0
    study = json.loads(out.read_text())
    assert study["seed_range"] == "test" and study["seeds"] == [100_000, 100_000]
    assert [(r["method"], r["gamma"]) for r in study["rows"]] == [("none", 0.0), ("tg", 8.0)]


def _study(rows, seed_range="validation"):
    return {"seed_range": seed_range, "rows": [{"method": m, "gamma": g, "mean_score": s, "keep_out_rate": k}
                                               for m, g, s, k in rows]}


def test_choose_gamma_follows_the_declared_rule():
    from fpg_gym.tasks.pusht.study import choose_gamma

    base = ("none", 0.0, 0.80, 0.20)
    # the smallest gamma that halves the steps inside within 0.05 of the score (not the lowest rate)
    assert choose_gamma(_study([base, ("tg", 2, 0.80, 0.15), ("tg", 4, 0.76, 0.09), ("tg", 8, 0.78, 0.02),
                                ("fpg-ops+tg", 2, 0.9, 0.0)])) == 4
    # nothing halves it: the lowest rate among those within 0.05; a score drop of more than 0.05 is out
    assert choose_gamma(_study([base, ("tg", 2, 0.79, 0.15), ("tg", 4, 0.76, 0.12), ("tg", 8, 0.70, 0.01)])) == 4
    # nothing within 0.05: the best tg score
    assert choose_gamma(_study([base, ("tg", 2, 0.70, 0.15), ("tg", 4, 0.72, 0.12)])) == 4
    with pytest.raises(ValueError, match="validation study"):
        choose_gamma(_study([base, ("tg", 2, 0.8, 0.1)], seed_range="test"))
    with pytest.raises(ValueError, match="unguided row and its tg rows"):
        choose_gamma(_study([("tg", 2, 0.8, 0.1)]))
