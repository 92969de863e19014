"""NoMaD-style ImageNav diffusion policy, ViNT-style regression baseline and their training (synthetic data)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from fpg_gym.policies import load_policy
from fpg_gym.tasks.imagenav.policy import (
    ImageNavDiffusionPolicy,
    ImageNavPolicyConfig,
    ImageNavRegressionAgent,
    ImageNavRegressionConfig,
    ImageNavRegressionPolicy,
    imagenav_sampler_config,
)
from fpg_gym.tasks.imagenav.train import (
    ImageNavTrainConfig,
    ImageNavWindows,
    imagenav_loss,
    load_imagenav_store,
    train_imagenav,
)
from fpg_gym.wrappers.agent import FPGPolicyWrapper

S = 96
#: A tiny model for tests: same structure as the shipped small one, fewer channels.
TINY = {"small_channels": (8, 16, 16, 32), "token_dim": 32, "n_layers": 1, "n_heads": 2,
        "unet": {"down_dims": [16, 32, 64], "kernel_size": 3, "diffusion_step_embed_dim": 16, "n_groups": 4,
                 "cond_predict_scale": False}}


def tiny_policy(seed: int = 0, **overrides) -> ImageNavDiffusionPolicy:
    torch.manual_seed(seed)
    return ImageNavDiffusionPolicy(ImageNavPolicyConfig(**{**TINY, **overrides})).eval()


def random_obs(rng: np.random.Generator, n: int | None = None) -> dict[str, np.ndarray]:
    lead = () if n is None else (n,)
    img = lambda *shape: rng.integers(0, 256, (*lead, *shape), dtype=np.uint8)  # noqa: E731
    return {"image": img(S, S, 3), "context": img(3, S, S, 3), "goal_image": img(S, S, 3),
            "subgoal_image": img(S, S, 3)}


def history(obs: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
    """A batched observation -> the adapter's obs history (n_obs_steps = 1)."""
    return {k: torch.as_tensor(v)[:, None] for k, v in obs.items()}


def write_store(path: Path, episodes: int = 4, length: int = 30, seed: int = 0) -> Path:
    """A synthetic store in the contract's format: a robot driving arcs; images tinted by position."""
    import zarr

    rng = np.random.default_rng(seed)
    imgs, poses, ends = [], [], []
    for e in range(episodes):
        x, y, yaw = 0.0, 0.0, rng.uniform(-np.pi, np.pi)
        turn = rng.uniform(-0.3, 0.3)
        for _ in range(length):
            poses.append((x, y, yaw))
            base = np.zeros((S, S, 3), dtype=np.float32)
            base[..., 0] = 128 + 60 * np.sin(x + np.linspace(0, 3, S))[None, :]
            base[..., 1] = 128 + 60 * np.cos(y + yaw + np.linspace(0, 3, S))[:, None]
            base[..., 2] = 30 * e
            imgs.append(np.clip(base + rng.normal(0, 5, base.shape), 0, 255).astype(np.uint8))
            x, y, yaw = x + 0.1 * np.cos(yaw), y + 0.1 * np.sin(yaw), yaw + turn * 0.25
        ends.append(len(poses))
    root = zarr.open(str(path), mode="w")
    root["data/img"] = np.stack(imgs)
    root["data/pose"] = np.asarray(poses, dtype=np.float32)
    root["data/action"] = np.zeros((len(poses), 2), dtype=np.float32)
    root["data/expert_action"] = np.zeros((len(poses), 2), dtype=np.float32)  # no injected noise
    root["meta/episode_ends"] = np.asarray(ends, dtype=np.int64)
    root.attrs.update({"route_suite": "v0", "dt": 0.25, "scene_ids": [f"train-{e}" for e in range(episodes)]})
    return path


# ---------------------------------------------------------------------------------------------------------- model
def test_encode_shapes_and_eps():
    policy = tiny_policy()
    obs = random_obs(np.random.default_rng(0), n=3)
    cond = policy.encode(history(obs))
    assert cond.shape == (3, 32)
    noisy = torch.randn(3, 8, 2)
    eps, h = policy.eps_and_head_input(noisy, torch.tensor([0, 5, 9]), cond)
    assert eps.shape == (3, 8, 2) and h.shape[0] == 3 and h.shape[2] == 8
    assert policy.head_weight.shape == (2, 16)
    assert policy.distance_from_cond(cond).shape == (3,)
    assert policy.sampler_defaults() == {"num_inference_steps": 4, "scheduler": "ddim"}
    assert policy.scheduler.config.num_train_timesteps == 10
    assert policy.n_obs_steps == 1 and policy.n_action_steps == 1 and policy.horizon == 8


def test_goal_masking_removes_goal_information():
    policy = tiny_policy()
    rng = np.random.default_rng(1)
    obs = random_obs(rng, n=2)
    other = dict(obs, subgoal_image=rng.integers(0, 256, (2, S, S, 3), dtype=np.uint8))
    masked = torch.ones(2, dtype=torch.bool)
    with torch.no_grad():
        a = policy.encode(history(obs), goal_mask=masked)
        b = policy.encode(history(other), goal_mask=masked)
        c = policy.encode(history(obs))
        d = policy.encode(history(other))
        mixed = policy.encode(history(other), goal_mask=torch.tensor([True, False]))
    assert torch.equal(a, b)
    assert (c - d).abs().max() > 1e-4
    assert torch.equal(mixed[0], a[0]) and torch.allclose(mixed[1], d[1], atol=1e-6)
    policy.explore = True  # exploration mode: no goal key needed, same C as masking
    assert "subgoal_image" not in policy.obs_keys
    with torch.no_grad():
        e = policy.encode({k: v for k, v in history(obs).items() if k in ("image", "context")})
    assert torch.allclose(e, a, atol=1e-6)


def test_action_normalisation_is_cumulative_deltas():
    policy = tiny_policy()
    deltas = torch.rand(2, 8, 2) * 2 - 1
    positions = policy.unnormalize_action(deltas)
    assert torch.allclose(positions, torch.cumsum(deltas * policy.config.waypoint_spacing, 1))
    assert torch.allclose(policy.normalize_action(positions), deltas, atol=1e-6)
    env = policy.to_env_actions(positions * 100, {})
    assert env.shape == (2, 1, 2) and env.abs().max() <= 1.0
    idx = policy.config.waypoint_index
    far = torch.tensor([[[0.2, 0.0]]]).expand(2, 8, 2).cumsum(1)
    assert torch.allclose(policy.to_env_actions(far, {})[:, 0], far[:, idx].clamp(-1, 1))
    # a turn in place: the first 4 waypoints at the robot, then motion to the left -> the first far waypoint
    turn = torch.zeros(1, 8, 2)
    turn[0, 4:, 1] = torch.arange(1, 5) * 0.1
    assert torch.allclose(policy.to_env_actions(turn, {})[0, 0], torch.tensor([0.0, 0.1]))
    assert torch.equal(policy.to_env_actions(torch.zeros(1, 8, 2), {}), torch.zeros(1, 1, 2))  # all at the robot


@pytest.mark.parametrize("method", ["none", "fpg-ops"])
def test_wrapper_on_synthetic_obs(method):
    policy = tiny_policy()
    config = imagenav_sampler_config(policy, method=method, seed=0,
                                     **({"scheduler": "ddpm", "num_inference_steps": 10, "blending": "weighted",
                                         "tail_steps": 4} if method == "fpg-ops" else {}))
    agent = FPGPolicyWrapper(policy, config=config)
    rng = np.random.default_rng(2)
    agent.reset()
    for _ in range(2):
        action = agent.act(random_obs(rng))
        assert action.shape == (2,) and np.isfinite(action).all() and np.abs(action).max() <= 1.0
    decision = agent.last_decisions[0]
    assert decision.candidates.shape == (8, 8, 2)
    batched, _ = agent.predict(random_obs(rng, n=2))
    assert batched.shape == (2, 2) and np.isfinite(batched).all()


def test_bad_observations_raise_clear_errors():
    policy = tiny_policy()
    agent = FPGPolicyWrapper(policy, config=imagenav_sampler_config(policy, seed=0))
    rng = np.random.default_rng(3)
    good = random_obs(rng)
    with pytest.raises(ValueError, match="uint8"):
        agent.act(dict(good, image=good["image"].astype(np.float32) / 255))
    with pytest.raises(ValueError, match="shape"):
        agent.act(dict(good, image=good["image"][:64, :64]))
    with pytest.raises(ValueError, match="subgoal_image"):
        agent.act({k: v for k, v in good.items() if k != "subgoal_image"})
    with pytest.raises(ValueError, match="uint8"):
        policy.encode({k: torch.as_tensor(v)[None, None].float() for k, v in good.items()})
    with pytest.raises(ValueError, match="encoder"):
        ImageNavPolicyConfig(encoder="resnet")
    with pytest.raises(ValueError, match="waypoint_index"):
        ImageNavPolicyConfig(waypoint_index=8)


def test_predict_distance_shapes():
    policy = tiny_policy()
    rng = np.random.default_rng(4)
    nodes = rng.integers(0, 256, (5, S, S, 3), dtype=np.uint8)
    single = policy.predict_distance(random_obs(rng), nodes)
    batch = policy.predict_distance(random_obs(rng, n=3), nodes)
    assert single.shape == (5,) and batch.shape == (3, 5) and np.isfinite(batch).all()
    obs = random_obs(rng)  # agrees with encoding each (obs, node) pair through the adapter path
    with torch.no_grad():
        expected = torch.stack([policy.distance_from_cond(policy.encode(history(
            {k: v[None] for k, v in dict(obs, subgoal_image=node).items()}))) for node in nodes])[:, 0]
    assert np.allclose(policy.predict_distance(obs, nodes), expected.numpy(), atol=1e-4)
    with pytest.raises(ValueError, match="goal_images"):
        policy.predict_distance(obs, nodes[:, :50])


def test_sample_prediction_returns_the_noise_its_clean_chunk_implies():
    """``prediction="sample"``: the U-Net outputs x0_hat; predict_eps inverts x_t = sqrt(abar) x0 + sqrt(1-abar) eps."""
    policy = tiny_policy(prediction="sample").double()
    assert "alphas_cumprod" not in policy.state_dict()  # follows from the config, not saved
    noisy, cond = torch.randn(3, 8, 2, dtype=torch.float64), torch.randn(3, 32, dtype=torch.float64)
    steps = torch.tensor([9, 4, 0])
    with torch.no_grad():
        clean = policy.model(noisy, steps, global_cond=cond)
        eps = policy.predict_eps(noisy, steps, cond)
    abar = policy.scheduler.alphas_cumprod.double()[steps].reshape(-1, 1, 1)
    torch.testing.assert_close(abar.sqrt() * clean + (1 - abar).sqrt() * eps, noisy, rtol=0, atol=1e-10)
    with torch.no_grad():  # one timestep for the whole batch, as the sampler passes it
        torch.testing.assert_close(policy.predict_eps(noisy, torch.tensor(4), cond)[1], eps[1])
    # the default still returns the U-Net's output as the noise
    eps_policy = tiny_policy()
    with torch.no_grad():
        x = torch.randn(2, 8, 2)
        c = torch.randn(2, 32)
        assert torch.equal(eps_policy.predict_eps(x, torch.tensor([3, 3]), c),
                           eps_policy.model(x, torch.tensor([3, 3]), global_cond=c))
    with pytest.raises(ValueError, match=r"prediction must be one of \('epsilon', 'sample'\), got 'v'"):
        ImageNavPolicyConfig(prediction="v")


def test_sample_prediction_trains_on_the_clean_chunk_and_samples(tmp_path):
    """The loss of a sample-predicting policy is the clean-chunk MSE; it saves, loads and samples like NoMaD's."""
    store = write_store(tmp_path / "d.zarr", episodes=2, length=20)
    windows = ImageNavWindows(load_imagenav_store(store), goal_mask_prob=0.0)
    batch = windows.sample(8, torch.Generator().manual_seed(1))
    policy = tiny_policy(prediction="sample")
    generator = torch.Generator().manual_seed(0)
    with torch.no_grad():
        _, parts = imagenav_loss(policy, batch, generator, 0.0)
        replay = torch.Generator().manual_seed(0)  # the same draws as the loss: noise, then timesteps
        noise = torch.randn(batch.deltas.shape, generator=replay)
        steps = torch.randint(0, 10, (8,), generator=replay)
        noisy = policy.scheduler.add_noise(batch.deltas, noise, steps)
        cond = policy.vision(batch.frames, batch.goal, batch.goal_mask)
        expected = (policy.model(noisy, steps, global_cond=cond) - batch.deltas).pow(2).mean()
    assert parts["action_loss"] == pytest.approx(float(expected), rel=1e-6)
    policy.save(tmp_path / "ckpt")
    loaded = load_policy(tmp_path / "ckpt")
    assert loaded.config.prediction == "sample"
    agent = FPGPolicyWrapper(loaded, None, imagenav_sampler_config(loaded, num_candidates=2, seed=0))
    obs = random_obs(np.random.default_rng(2), n=2)
    action, _ = agent.predict(obs)
    assert action.shape == (2, 2) and np.isfinite(action).all()


def test_save_load_round_trip(tmp_path):
    policy = tiny_policy(seed=5)
    policy.save(tmp_path / "ckpt")
    loaded = load_policy(tmp_path / "ckpt")
    assert isinstance(loaded, ImageNavDiffusionPolicy)
    for key, value in policy.state_dict().items():
        assert torch.equal(value, loaded.state_dict()[key]), key
    obs = history(random_obs(np.random.default_rng(6), n=2))
    with torch.no_grad():
        assert torch.equal(policy.encode(obs), loaded.encode(obs))
    # a config that does not fit the weights -> a clear error
    meta = json.loads((tmp_path / "ckpt" / "config.json").read_text())
    meta["policy"]["token_dim"] = 64
    (tmp_path / "ckpt" / "config.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="shape|config"):
        load_policy(tmp_path / "ckpt")
    meta["policy"]["token_dim"] = 32
    meta["policy"]["bogus"] = 1
    (tmp_path / "ckpt" / "config.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="unknown keys"):
        load_policy(tmp_path / "ckpt")
    (tmp_path / "ckpt" / "model.safetensors").write_bytes(b"not a safetensors file")
    del meta["policy"]["bogus"]
    (tmp_path / "ckpt" / "config.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="safetensors"):
        load_policy(tmp_path / "ckpt")


def test_load_policy_in_a_fresh_process(tmp_path):
    """``load_policy`` knows the imagenav kinds without the caller importing the module first."""
    import os
    import subprocess
    import sys

    tiny_policy().save(tmp_path / "ckpt")
    code = ("import sys; from fpg_gym.policies import load_policy; "
            "print(type(load_policy(sys.argv[1])).__name__)")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "ckpt")], capture_output=True, text=True,
                         check=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert out.stdout.strip() == "ImageNavDiffusionPolicy"


def test_efficientnet_encoder_builds():
    cfg = ImageNavPolicyConfig.nomad()
    assert cfg.encoder == "efficientnet_b0" and cfg.token_dim == 256 and cfg.n_layers == 4
    policy = ImageNavDiffusionPolicy(cfg).eval()
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in policy.modules())
    n_obs = sum(p.numel() for p in policy.vision.obs_encoder.parameters())
    assert 4.0e6 < n_obs < 4.7e6  # EfficientNet-B0 features (~4.0 M) + 1280 x 256 projection
    with torch.no_grad():
        cond = policy.encode(history(random_obs(np.random.default_rng(7), n=1)))
    assert cond.shape == (1, 256)


# ---------------------------------------------------------------------------------------------------------- data
def test_windows_targets_and_clamping(tmp_path):
    replay = load_imagenav_store(write_store(tmp_path / "d.zarr", episodes=2, length=12))
    windows = ImageNavWindows(replay, context_size=3, horizon=8, max_goal_dist=20, waypoint_spacing=0.15)
    t = np.array([0, 1, 11, 12, 20])
    batch = windows.batch_at(t, np.array([5, 30, 0, 3, 10]), np.zeros(5, dtype=bool))
    assert batch.frames.shape == (5, 4, S, S, 3) and batch.goal.shape == (5, S, S, 3)
    # context clamped at the episode start
    assert torch.equal(batch.frames[0, 0], torch.as_tensor(replay.img[0]))
    assert torch.equal(batch.frames[1, :3], torch.as_tensor(replay.img[[0, 0, 0]]))
    assert torch.equal(batch.frames[3, 0], torch.as_tensor(replay.img[12]))  # episode 2 starts at 12
    # goals clamped at the episode end, distance label = clamped offset
    assert batch.distance.tolist() == [5.0, 10.0, 0.0, 3.0, 3.0]
    # the robot drives 0.1 m per step straight ahead (plus a slow turn): x-deltas ~ 0.1 / 0.15
    assert np.allclose(batch.deltas[0, :, 0].numpy(), 0.1 / 0.15, atol=0.05)
    # at the episode's last frame all future poses clamp to it: zero deltas
    assert torch.allclose(batch.deltas[2], torch.zeros(8, 2), atol=1e-6)
    with pytest.raises(ValueError, match="ImageNav"):
        load_imagenav_store(tmp_path / "missing.zarr")


def test_expert_target_windows_leave_out_injected_noise(tmp_path):
    import zarr

    store = write_store(tmp_path / "d.zarr", episodes=2, length=30)
    root = zarr.open(str(store), mode="r+")
    action = root["data/action"][:]
    burst = [5, 6, 7, 40]  # noise injected at these steps (episode 1 covers frames 0..29, episode 2 30..59)
    action[burst] = 0.3
    root["data/action"] = action
    replay = load_imagenav_store(store)
    assert replay.expert_step.tolist() == [i not in burst for i in range(60)]
    windows = ImageNavWindows(replay, horizon=8, target_windows="expert")
    # frame t is kept iff none of the actions t .. t+7 that lead to its target poses (within its episode) is noisy
    expected = [t for t in range(60) if not any(s in burst for s in range(t, min(t + 8, 29 if t < 30 else 59)))]
    assert windows.frames.tolist() == expected
    assert 4 not in expected and 8 in expected and 29 in expected and 33 not in expected and 41 in expected
    drawn = windows.sample(256, torch.Generator().manual_seed(0))
    assert len(windows) == len(expected) and drawn.deltas.shape == (256, 8, 2)
    assert len(ImageNavWindows(replay, target_windows="all")) == 60
    with pytest.raises(ValueError, match="target_windows must be one of"):
        ImageNavWindows(replay, target_windows="clean")
    del root["data/expert_action"]
    with pytest.raises(ValueError, match="needs the store's data/action and data/expert_action"):
        ImageNavWindows(load_imagenav_store(store), target_windows="expert")
    with pytest.raises(ValueError, match="target_windows must be one of"):
        ImageNavTrainConfig(target_windows="noisy")


def test_training_lowers_loss_and_resumes(tmp_path):
    store = write_store(tmp_path / "d.zarr")
    cfg = ImageNavTrainConfig(policy=dict(TINY), steps=20, batch_size=16, lr=2e-3, warmup_steps=2, ema_decay=0.0,
                              log_every=5, save_every=10, augment=True)
    replay = load_imagenav_store(store)
    windows = ImageNavWindows(replay, goal_mask_prob=0.5)
    fixed = windows.sample(32, torch.Generator().manual_seed(123))

    def loss_of(policy):
        with torch.no_grad():
            loss, parts = imagenav_loss(policy, fixed, torch.Generator().manual_seed(0), cfg.distance_weight)
        return float(loss), parts["action_loss"]

    from fpg_gym.tasks.imagenav.train import build_imagenav_policy

    torch.manual_seed(cfg.seed)
    before = loss_of(build_imagenav_policy(cfg).eval())  # the same initial weights training starts from
    summary = train_imagenav(store, tmp_path / "run", cfg, progress=False)
    after = loss_of(load_policy(tmp_path / "run"))
    print("fixed-batch loss", before, after)
    assert after[0] < before[0] * 0.8 and after[1] < before[1], (before, after)
    assert summary["steps"] == 20 and summary["elapsed_s"] > 0 and np.isfinite(summary["final_loss"])
    assert (tmp_path / "run" / "train_summary.json").is_file()
    # resume: continuing to 24 steps from the saved state
    more = train_imagenav(store, tmp_path / "run", cfg, steps=24, resume=True, progress=False)
    assert more["steps"] == 24
    with pytest.raises(ValueError, match="resume"):
        train_imagenav(store, tmp_path / "run", ImageNavTrainConfig(kind="regression", policy=dict(TINY)),
                       steps=25, resume=True, progress=False)


# ---------------------------------------------------------------------------------------------------------- regression
def test_regression_baseline_trains_saves_and_predicts(tmp_path):
    store = write_store(tmp_path / "d.zarr", episodes=2, length=20)
    tiny = {k: v for k, v in TINY.items() if k != "unet"}
    cfg = ImageNavTrainConfig(kind="regression", policy={**tiny, "head_hidden": 32}, steps=6, batch_size=8,
                              log_every=3, save_every=100)
    assert cfg.mask_prob == 0.0
    summary = train_imagenav(store, tmp_path / "reg", cfg, progress=False)
    assert summary["kind"] == "regression" and np.isfinite(summary["final_loss"])
    model = load_policy(tmp_path / "reg")
    assert isinstance(model, ImageNavRegressionPolicy)
    agent = ImageNavRegressionAgent(model)
    rng = np.random.default_rng(8)
    action, state = agent.predict(random_obs(rng), deterministic=True)
    assert action.shape == (2,) and action.dtype == np.float32 and np.abs(action).max() <= 1.0 and state is None
    actions, _ = agent.predict(random_obs(rng, n=3))
    assert actions.shape == (3, 2) and agent.last_waypoints.shape == (3, 8, 2)
    assert model.predict_distance(random_obs(rng), rng.integers(0, 256, (4, S, S, 3), dtype=np.uint8)).shape == (4,)
    with pytest.raises(ValueError, match="uint8"):
        agent.predict(dict(random_obs(rng), context=np.zeros((3, S, S, 3), dtype=np.float32)))
    with pytest.raises(ValueError, match="DiffusionPolicyAdapter"):
        FPGPolicyWrapper(model)
    with pytest.raises(ValueError, match="ImageNavRegressionPolicy"):
        ImageNavRegressionAgent(tiny_policy())
    with pytest.raises(ValueError):
        ImageNavRegressionConfig(encoder="resnet")  # the regression config validates like the diffusion one


# ---------------------------------------------------------------------------------------------------------- real env
@pytest.mark.parametrize("method", ["none", "fpg-ops"])
def test_wrapper_and_localiser_drive_the_real_env(method):
    import gymnasium as gym

    from fpg_gym.tasks.imagenav.topomap import TopoNavAgent

    policy = tiny_policy()
    env = gym.make("fpg/ImageNav-v0")
    try:
        obs, info = env.reset(seed=0)
        wrapper = FPGPolicyWrapper(policy, config=imagenav_sampler_config(policy, method=method, seed=0,
                                                                          num_candidates=4))
        agent = TopoNavAgent(wrapper, policy, topomap=env.unwrapped.topomap)
        agent.reset()
        for _ in range(3):
            action, _ = agent.predict(obs)
            assert action.shape == (2,) and np.isfinite(action).all() and np.abs(action).max() <= 1.0
            assert env.action_space.contains(action.astype(np.float32))
            obs, _, terminated, truncated, info = env.step(action)
            assert not (terminated or truncated)
        assert agent.nodes[0] is not None and 0 <= agent.nodes[0] < len(env.unwrapped.topomap)
    finally:
        env.close()
