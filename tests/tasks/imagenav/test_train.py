"""``train_imagenav`` as a wrapper of the generic trainer: both kinds, checkpoints, exact resume, config, CLI."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from fpg_gym.policies import load_policy
from fpg_gym.policies.training import TrainConfig
from fpg_gym.tasks.imagenav.policy import ImageNavDiffusionPolicy, ImageNavRegressionPolicy
from fpg_gym.tasks.imagenav.train import ImageNavTrainConfig, train_imagenav

S = 32
TINY = {"image_size": S, "small_channels": (8, 16, 16, 32), "token_dim": 16, "n_layers": 1, "n_heads": 2}
UNET = {"down_dims": [16, 32], "kernel_size": 3, "diffusion_step_embed_dim": 16, "n_groups": 4,
        "cond_predict_scale": False}
SUMMARY_KEYS = {"kind", "encoder", "steps", "elapsed_s", "step_time_s", "final_loss", "final_action_loss",
                "final_dist_loss", "episodes", "frames", "target_windows", "window_frames", "parameters"}


def write_store(path: Path, episodes: int = 2, length: int = 16, size: int = S) -> Path:
    """A synthetic ImageNav store (zarr v2 layout of ``fpg_gym.tasks.imagenav.data``): a robot driving arcs."""
    import zarr

    rng = np.random.default_rng(0)
    imgs, poses, ends = [], [], []
    for e in range(episodes):
        x, y, yaw, turn = 0.0, 0.0, rng.uniform(-np.pi, np.pi), rng.uniform(-0.3, 0.3)
        for _ in range(length):
            poses.append((x, y, yaw))
            img = np.full((size, size, 3), 60 * e, dtype=np.float32)
            img[..., 0] += 100 + 60 * np.sin(x + np.linspace(0, 3, size))[None, :]
            imgs.append(np.clip(img + rng.normal(0, 5, img.shape), 0, 255).astype(np.uint8))
            x, y, yaw = x + 0.1 * np.cos(yaw), y + 0.1 * np.sin(yaw), yaw + 0.25 * turn
        ends.append(len(poses))
    root = zarr.open(str(path), mode="w")
    root["data/img"] = np.stack(imgs)
    root["data/pose"] = np.asarray(poses, dtype=np.float32)
    root["data/action"] = np.zeros((len(poses), 2), dtype=np.float32)
    root["data/expert_action"] = np.zeros((len(poses), 2), dtype=np.float32)  # no injected noise
    root["meta/episode_ends"] = np.asarray(ends, dtype=np.int64)
    return path


@pytest.fixture(autouse=True)
def one_thread():
    """Tiny models: one intra-op thread is much faster than several on a busy machine (restored afterwards)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    return write_store(tmp_path_factory.mktemp("imagenav") / "d.zarr")


def config(kind: str, **kw) -> ImageNavTrainConfig:
    policy = {**TINY, "unet": UNET} if kind == "diffusion" else {**TINY, "head_hidden": 16}
    # warmup_steps > steps: the LR does not depend on ``steps``, so a 3-step run resumed to 6 is a 6-step run
    return ImageNavTrainConfig(**{"kind": kind, "policy": policy, "steps": 6, "batch_size": 4, "warmup_steps": 10,
                                  "log_every": 1, "save_every": 100, **kw})


@pytest.mark.parametrize("kind", ["diffusion", "regression"])
def test_train_imagenav_checkpoint_and_exact_resume(store, tmp_path, kind):
    full = train_imagenav(store, tmp_path / "full", config(kind), progress=False)
    assert set(full) == SUMMARY_KEYS and full["kind"] == kind and full["steps"] == 6
    assert full["episodes"] == 2 and full["frames"] == 32 and np.isfinite(full["final_dist_loss"])
    # no injected noise in this store: every frame is an expert window
    assert full["target_windows"] == "expert" and full["window_frames"] == 32
    expected = ImageNavDiffusionPolicy if kind == "diffusion" else ImageNavRegressionPolicy
    assert isinstance(load_policy(tmp_path / "full"), expected)
    record = json.loads((tmp_path / "full" / "train_summary.json").read_text())
    assert set(record) >= SUMMARY_KEYS | {"train_config"} and record["train_config"]["kind"] == kind

    first = train_imagenav(store, tmp_path / "cut", config(kind), steps=3, progress=False)
    assert first["steps"] == 3
    resumed = train_imagenav(store, tmp_path / "cut", config(kind), resume=True, progress=False)
    a = torch.load(tmp_path / "full" / "trainer_state.pt", weights_only=True)
    b = torch.load(tmp_path / "cut" / "trainer_state.pt", weights_only=True)
    assert b["step"] == 6 and len(b["history"]) == 6 and all(len(h) == 4 for h in b["history"])
    assert [tuple(h) for h in a["history"]] == [tuple(h) for h in b["history"]]
    for key in a["ema"]:
        assert torch.equal(a["ema"][key], b["ema"][key]), key
    assert resumed["final_loss"] == full["final_loss"]
    other = "regression" if kind == "diffusion" else "diffusion"
    with pytest.raises(ValueError, match="cannot resume"):
        train_imagenav(store, tmp_path / "cut", config(other), steps=7, resume=True, progress=False)


def test_config_extends_train_config_with_the_imagenav_defaults():
    cfg = ImageNavTrainConfig()
    assert isinstance(cfg, TrainConfig)
    own = {f.name for f in dataclasses.fields(ImageNavTrainConfig)} - {f.name for f in dataclasses.fields(TrainConfig)}
    assert own == {"kind", "encoder", "policy", "goal_mask_prob", "max_goal_dist", "distance_weight", "augment",
                   "target_windows", "max_episodes"}
    assert (cfg.steps, cfg.batch_size, cfg.lr, cfg.weight_decay, cfg.warmup_steps, cfg.ema_decay, cfg.seed,
            cfg.log_every, cfg.save_every) == (24000, 64, 5e-4, 1e-4, 200, 0.999, 0, 50, 500)
    assert cfg.target_windows == "expert"
    assert (cfg.kind, cfg.mask_prob, ImageNavTrainConfig(kind="regression").mask_prob) == ("diffusion", 0.5, 0.0)
    for bad in ({"kind": "nope"}, {"steps": 0}, {"distance_weight": 2.0}, {"max_goal_dist": -1}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            ImageNavTrainConfig(**bad)


def test_cli_train_imagenav_and_resume(tmp_path, capsys):
    from fpg_gym.cli.main import main

    store = write_store(tmp_path / "d96.zarr", episodes=1, length=8, size=96)  # the CLI's small encoder: 96 px
    argv = ["train", "imagenav", "--data", str(store), "--out", str(tmp_path / "run"), "--batch-size", "2",
            "--kind", "regression"]
    capsys.readouterr()
    assert main([*argv, "--steps", "1"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert set(summary) == SUMMARY_KEYS and summary["steps"] == 1 and summary["kind"] == "regression"
    assert main([*argv, "--steps", "2", "--resume"]) == 0
    assert json.loads(capsys.readouterr().out)["steps"] == 2
    assert torch.load(tmp_path / "run" / "trainer_state.pt", weights_only=True)["step"] == 2
    assert isinstance(load_policy(tmp_path / "run"), ImageNavRegressionPolicy)
    assert main([*argv, "--steps", "3", "--resume", "--data", str(write_store(tmp_path / "d32.zarr"))]) == 2
    assert "the policy expects 96x96 images, the store holds 32x32" in capsys.readouterr().err


def test_cli_goal_mask_prob_reaches_the_training_config(tmp_path, capsys):
    from fpg_gym.cli.main import main

    store = write_store(tmp_path / "d96.zarr", episodes=1, length=8, size=96)
    out = tmp_path / "run"
    assert main(["train", "imagenav", "--data", str(store), "--out", str(out), "--batch-size", "2", "--steps", "1",
                 "--goal-mask-prob", "0"]) == 0
    record = json.loads((out / "train_summary.json").read_text())
    assert record["train_config"]["goal_mask_prob"] == 0.0 and record["kind"] == "diffusion"
    capsys.readouterr()
    assert main(["train", "maze2d", "--data", str(store), "--out", str(tmp_path / "m"), "--goal-mask-prob", "0"]) == 2
    assert "--goal-mask-prob applies only to imagenav, not maze2d" in capsys.readouterr().err
    bad = ["train", "imagenav", "--data", str(store), "--out", str(tmp_path / "b"), "--goal-mask-prob", "1.5"]
    assert main(bad) == 2
    assert "goal_mask_prob must be None or in [0, 1], got 1.5" in capsys.readouterr().err


def test_cli_prediction_reaches_the_policy_config(tmp_path, capsys):
    from fpg_gym.cli.main import main

    store = write_store(tmp_path / "d96.zarr", episodes=1, length=8, size=96)
    out = tmp_path / "run"
    assert main(["train", "imagenav", "--data", str(store), "--out", str(out), "--batch-size", "2", "--steps", "1",
                 "--prediction", "sample"]) == 0
    assert load_policy(out).config.prediction == "sample"
    assert json.loads((out / "train_summary.json").read_text())["train_config"]["policy"] == {"prediction": "sample"}
    capsys.readouterr()
    bad = ["train", "imagenav", "--kind", "regression", "--data", str(store), "--out", str(tmp_path / "r"),
           "--prediction", "sample"]
    assert main(bad) == 2
    assert "--prediction applies only to imagenav --kind diffusion, not imagenav --kind regression" in \
        capsys.readouterr().err
