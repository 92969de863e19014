"""The generic trainer (``fpg_gym.policies.training.train_policy``): custom loss, logged values, exact resume."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from fpg_gym.policies import load_policy
from fpg_gym.policies.training import TrainConfig, resumable_policy, train_policy

TARGET = torch.linspace(-0.5, 0.5, 8 * 2).reshape(1, 8, 2)


class Interrupted(Exception):
    pass


@pytest.fixture(autouse=True)
def one_thread():
    """Tiny models: one intra-op thread is much faster than several on a busy machine (restored afterwards)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def batch_fn(generator: torch.Generator, stop_at: int | None = None, calls: list | None = None):
    """A batch that is not ``(obs, actions)``: a dict with observations and a fixed regression target."""
    if calls is not None:
        calls.append(1)
        if stop_at is not None and len(calls) > stop_at:
            raise Interrupted
    return {"obs": {"obs": torch.randn(8, 2, 3, generator=generator)}, "target": TARGET.expand(8, -1, -1)}


def regression_loss(policy, batch, generator):
    """A custom objective: the denoiser at t = 0 from a noise draw regresses a fixed trajectory."""
    cond = policy.encode(batch["obs"])
    x = torch.randn(batch["target"].shape, generator=generator)
    pred = policy.predict_eps(x, torch.zeros(x.shape[0], dtype=torch.long), cond)
    loss = (pred - batch["target"]).pow(2).mean()
    return loss, {"abs_pred": float(pred.detach().abs().mean()), "half": 0.5 * loss.item()}


def cfg(**kw) -> TrainConfig:
    return TrainConfig(**{"steps": 12, "batch_size": 8, "lr": 3e-3, "warmup_steps": 2, "ema_decay": 0.9,
                          "log_every": 1, "save_every": 4, **kw})


def run(policy_factory, out, stop_at=None, resume=False, **kw):
    policy = resumable_policy(out, resume)
    if policy is None:
        policy = policy_factory(dtype=torch.float32)
    calls: list = []
    return train_policy(policy, lambda g: batch_fn(g, stop_at, calls), out, cfg(**kw), resume, progress=False,
                        loss_fn=regression_loss, log_keys=("abs_pred", "half"), summary_extra={"task": "toy"})


def test_custom_loss_trains_logs_and_saves(policy_factory, tmp_path):
    summary = run(policy_factory, tmp_path / "run")
    assert summary["steps"] == 12 and summary["task"] == "toy" and summary["step_time_s"] > 0
    assert summary["final_half"] == pytest.approx(0.5 * summary["final_loss"])
    assert np.isfinite(summary["final_abs_pred"])
    state = torch.load(tmp_path / "run" / "trainer_state.pt", weights_only=True)
    history = [tuple(h) for h in state["history"]]
    assert len(history) == 12 and [h[0] for h in history] == list(range(1, 13)) and len(history[0]) == 4
    assert np.mean([h[1] for h in history[-3:]]) < np.mean([h[1] for h in history[:3]])
    record = json.loads((tmp_path / "run" / "train_summary.json").read_text())
    assert record["step"] == 12 and record["task"] == "toy" and record["train_config"]["steps"] == 12
    loaded = load_policy(tmp_path / "run")  # the EMA weights
    for key, value in state["ema"].items():
        assert torch.equal(loaded.state_dict()[key], value), key


def test_interrupted_run_resumes_where_it_stopped(policy_factory, tmp_path):
    full = run(policy_factory, tmp_path / "full")
    with pytest.raises(Interrupted):
        run(policy_factory, tmp_path / "cut", stop_at=8)  # dies in step 9; the last checkpoint is step 8
    state = torch.load(tmp_path / "cut" / "trainer_state.pt", weights_only=True)
    assert state["step"] == 8 and len(state["history"]) == 8
    resumed = run(policy_factory, tmp_path / "cut", resume=True)
    assert resumed["steps"] == 12
    a = torch.load(tmp_path / "full" / "trainer_state.pt", weights_only=True)
    b = torch.load(tmp_path / "cut" / "trainer_state.pt", weights_only=True)
    assert len(b["history"]) == 12 and [tuple(h) for h in b["history"]] == [tuple(h) for h in a["history"]]
    for key in a["ema"]:
        assert torch.equal(a["ema"][key], b["ema"][key]), key
    assert resumed["final_loss"] == full["final_loss"]


def test_default_loss_and_config_checks(policy_factory, tmp_path):
    policy = policy_factory(dtype=torch.float32)

    def diffusion_batch(generator):
        return {"obs": torch.randn(4, 2, 3, generator=generator)}, torch.randn(4, 8, 2, generator=generator)

    summary = train_policy(policy, diffusion_batch, tmp_path / "d", cfg(steps=3, log_every=2), progress=False)
    history = torch.load(tmp_path / "d" / "trainer_state.pt", weights_only=True)["history"]
    assert [tuple(h)[0] for h in history] == [2, 3] and all(len(h) == 2 for h in history)
    assert set(summary) == {"steps", "elapsed_s", "step_time_s", "final_loss"} and np.isfinite(summary["final_loss"])
    assert resumable_policy(tmp_path / "d", resume=False) is None
    assert resumable_policy(tmp_path / "nothing", resume=True) is None
    for bad in ({"steps": 0}, {"batch_size": 0}, {"log_every": 1.5}, {"save_every": -1}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            TrainConfig(**bad)


def test_keep_every_keeps_the_checkpoints_a_choice_needs(policy_factory, tmp_path):
    run(policy_factory, tmp_path / "run", keep_every=8)  # saves at 4, 8, 12; keeps 8
    kept = tmp_path / "run" / "checkpoints"
    assert sorted(p.name for p in kept.iterdir()) == ["step_000008"]
    record = json.loads((kept / "step_000008" / "train_summary.json").read_text())
    assert record["step"] == 8
    # the kept step-8 weights are the EMA at step 8: the same as a run interrupted right after step 8
    with pytest.raises(Interrupted):
        run(policy_factory, tmp_path / "cut", stop_at=8)
    cut = load_policy(tmp_path / "cut").state_dict()
    for key, value in load_policy(kept / "step_000008").state_dict().items():
        assert torch.equal(cut[key], value), key
    for bad in (-1, 6, True):  # negative, not a multiple of save_every (4), not an int
        with pytest.raises(ValueError, match="keep_every"):
            TrainConfig(save_every=4, keep_every=bad)
