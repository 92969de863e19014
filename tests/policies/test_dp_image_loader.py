"""Loading Diffusion Policy ``DiffusionUnetImagePolicy`` checkpoints (``policies/loaders/dp_checkpoint.py``).

``tests/data/dp_image_tiny.ckpt.xz`` and ``dp_image_tiny_reference.npz`` were written by the original
Diffusion Policy code (``tests/reference/make_dp_image_tiny.py``; commit and versions in
``dp_image_tiny_reference.json``): DP's ``train_diffusion_unet_image_workspace`` with ``task=pusht_image``
(``MultiImageObsEncoder``: GroupNorm ResNet-18, crop 76 x 76, ImageNet normalisation) and a tiny U-Net,
saved by DP's ``BaseWorkspace.save_checkpoint`` (dill), EMA weights differing from the raw ones.
"""

from __future__ import annotations

import hashlib
import json
import lzma
import pickle
from pathlib import Path

import numpy as np
import pytest
import torch

from fpg_gym.policies import load_policy
from fpg_gym.policies.loaders.dp_checkpoint import (
    DP_HYBRID_POLICY,
    DPImagePolicy,
    load_dp_checkpoint,
    read_dp_checkpoint,
)
from fpg_gym.wrappers import FPGConfig, GuidedSampler

DATA = Path(__file__).resolve().parents[1] / "data"
TOL = {"atol": 1e-5, "rtol": 0.0}
META = json.loads((DATA / "dp_image_tiny_reference.json").read_text())


def unpack_ckpt(directory: Path, stem: str, meta: dict) -> Path:
    """``tests/data/<stem>.ckpt.xz`` decompressed to ``directory/latest.ckpt``, checked against its reference sha256."""
    path = directory / "latest.ckpt"
    path.write_bytes(lzma.decompress((DATA / f"{stem}.ckpt.xz").read_bytes()))
    assert hashlib.sha256(path.read_bytes()).hexdigest() == meta["ckpt_sha256"]
    return path


def load_reference(stem: str) -> dict[str, torch.Tensor]:
    """The source library's outputs saved by the fixture generator (``<stem>_reference.npz``)."""
    with np.load(DATA / f"{stem}_reference.npz") as data:
        return {k: torch.from_numpy(data[k]) for k in data.files}


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory) -> Path:
    return unpack_ckpt(tmp_path_factory.mktemp("dp_image"), "dp_image_tiny", META)


@pytest.fixture(scope="module")
def policy(ckpt) -> DPImagePolicy:
    return load_dp_checkpoint(ckpt)


@pytest.fixture(scope="module")
def raw(ckpt) -> dict:
    return read_dp_checkpoint(ckpt)


@pytest.fixture(scope="module")
def ref() -> dict[str, torch.Tensor]:
    return load_reference("dp_image_tiny")


def observations(ref: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {"image": ref["obs/image"].float() / 255.0, "agent_pos": ref["obs/agent_pos"]}


def resave(tmp_path: Path, raw: dict, cfg: dict | None = None, state: dict | None = None) -> Path:
    path = tmp_path / "variant.ckpt"
    torch.save({"cfg": cfg if cfg is not None else raw["cfg"],
                "state_dicts": {"model": state if state is not None else raw["state_dicts"]["ema_model"]},
                "pickles": {}}, path, pickle_module=pickle)
    return path


def test_fixture_written_by_dp_and_small():
    assert META["diffusion_policy_commit"] == "5ba07ac6661db573af695b419a7947ecb704690f"
    assert META["config"] == "train_diffusion_unet_image_workspace" and "task=pusht_image" in META["overrides"]
    assert (DATA / "dp_image_tiny.ckpt.xz").stat().st_size < 1_000_000
    assert META["ckpt_bytes"] > 90_000_000  # two full ResNet-18s (model and ema_model) are in the file


def test_settings_from_cfg(policy, raw):
    assert isinstance(policy, DPImagePolicy) and policy.weights == "ema_model"
    assert policy.obs_keys == ("image", "agent_pos")
    assert policy.obs_shapes == {"image": (3, 96, 96), "agent_pos": (2,)}
    assert (policy.horizon, policy.n_obs_steps, policy.n_action_steps, policy.action_start) == (16, 2, 8, 1)
    assert policy.crop_shape == (76, 76) and policy.imagenet_norm and not policy.share_rgb_model
    assert policy.cond_dim == 2 * (512 + 2)
    assert policy.sampler_defaults() == {"num_inference_steps": 10, "scheduler": "ddpm"}
    norms = {type(m).__name__ for m in policy.rgb_models.modules()}
    assert "GroupNorm" in norms and "BatchNorm2d" not in norms
    assert raw["cfg"]["policy"]["_target_"].endswith("DiffusionUnetImagePolicy")


def test_load_policy_dispatches_ckpt(ckpt):
    assert isinstance(load_policy(ckpt), DPImagePolicy)


def test_cond_eps_and_head_input_match_dp(policy, ref):
    with torch.no_grad():
        cond = policy.encode(observations(ref))
        torch.testing.assert_close(cond, ref["cond"], **TOL)
        for i in range(ref["eps_x"].shape[0]):
            eps, head_input = policy.eps_and_head_input(ref["eps_x"][i], ref["eps_t"][i], ref["cond"])
            torch.testing.assert_close(eps, ref["eps"][i], **TOL)
            torch.testing.assert_close(head_input, ref["head_input"][i], **TOL)


@pytest.mark.parametrize("kind, seed", [("ddpm", 1234), ("ddim", 4321)])
def test_unguided_chunk_and_action_slice_match_dp(policy, ref, kind, seed):
    """GuidedSampler(method='none') with DP's initial noise and generator; DP's predict_action action slice."""
    generator = torch.Generator().manual_seed(seed)  # DP's conditional_sample: initial noise, then step noise
    initial = torch.randn((2, policy.horizon, policy.action_dim), generator=generator)
    torch.testing.assert_close(initial, ref[f"{kind}_initial_noise"], atol=0, rtol=0)
    config = FPGConfig(method="none", num_candidates=1, tail_steps=0, scheduler=kind,
                       num_inference_steps=int(ref[f"{kind}_num_inference_steps"]))
    with torch.no_grad():
        cond = policy.encode(observations(ref))
    result = GuidedSampler(policy, config).sample(cond, initial_noise=initial, generator=generator)
    torch.testing.assert_close(result.actions[:, 0], policy.normalize_action(ref[f"{kind}_action_pred"]), **TOL)
    chunk = policy.unnormalize_action(result.actions[:, 0])
    env_tol = {"atol": TOL["atol"] / float(policy.action_normalizer.scale.min()), "rtol": 0.0}
    start = policy.action_start
    torch.testing.assert_close(chunk[:, start:start + policy.n_action_steps], ref[f"{kind}_action"], **env_tol)


def test_ema_and_raw_weights(ckpt, policy, ref):
    raw_policy = load_dp_checkpoint(ckpt, use_ema=False)
    assert raw_policy.weights == "model"
    with torch.no_grad():
        cond = raw_policy.encode(observations(ref))
        eps = raw_policy.predict_eps(ref["eps_x"][0], ref["eps_t"][0], cond)
    assert (eps - ref["eps"][0]).abs().max() > 1e-4  # the reference is DP's EMA policy


def test_crop_and_imagenet_norm_are_what_make_cond_match(policy, ref):
    obs = observations(ref)
    for attr, value in (("crop_shape", None), ("imagenet_norm", False)):
        old = getattr(policy, attr)
        setattr(policy, attr, value)
        try:
            with torch.no_grad():
                assert (policy.encode(obs) - ref["cond"]).abs().max() > 1e-3, attr
        finally:
            setattr(policy, attr, old)


def test_shared_rgb_model_equals_separate_for_one_camera(tmp_path, raw, ref):
    """share_rgb_model=True stores the trunk under key_model_map.rgb; with one camera it computes the same."""
    cfg = json.loads(json.dumps(raw["cfg"]))
    cfg["policy"]["obs_encoder"]["share_rgb_model"] = True
    state = {k.replace("obs_encoder.key_model_map.image.", "obs_encoder.key_model_map.rgb."): v
             for k, v in raw["state_dicts"]["ema_model"].items()}
    shared = load_dp_checkpoint(resave(tmp_path, raw, cfg, state))
    assert shared.share_rgb_model and list(shared.rgb_models) == ["rgb"]
    with torch.no_grad():
        torch.testing.assert_close(shared.encode(observations(ref)), ref["cond"], **TOL)


def test_random_crop_false_means_no_crop_as_in_dp(tmp_path, raw):
    """DP's MultiImageObsEncoder builds a CenterCrop for random_crop=False but never uses it."""
    cfg = json.loads(json.dumps(raw["cfg"]))
    cfg["policy"]["obs_encoder"]["random_crop"] = False
    assert load_dp_checkpoint(resave(tmp_path, raw, cfg)).crop_shape is None


@pytest.mark.parametrize("path, value, message", [
    ("obs_encoder.use_group_norm", False, r"use_group_norm=False \(BatchNorm\) is not supported; only "
                                          r"use_group_norm=True"),
    ("obs_encoder.resize_shape", [64, 64], r"resize_shape=\[64, 64\] is not supported; only resize_shape=null"),
    ("obs_encoder.crop_shape", {"image": [76, 76]}, r"crop_shape=.* is not supported; only null or one \[h, w\]"),
    ("obs_encoder.rgb_model.name", "resnet34", r"name='resnet34' .* only .*get_resnet with name='resnet18'"),
    ("obs_encoder.rgb_model.weights", "r3m", r"weights='r3m' is not supported"),
    ("obs_as_global_cond", False, r"obs_as_global_cond=False .* only obs_as_global_cond=True"),
    ("extra_option", 1, r"unsupported DiffusionUnetImagePolicy settings \['extra_option'\] \(supported: "),
])
def test_unsupported_settings_name_the_setting(tmp_path, raw, path, value, message):
    cfg = json.loads(json.dumps(raw["cfg"]))
    node = cfg["policy"]
    *parents, last = path.split(".")
    for part in parents:
        node = node[part]
    node[last] = value
    with pytest.raises(ValueError, match=message):
        load_dp_checkpoint(resave(tmp_path, raw, cfg))


def test_transformer_policy_refused_naming_what_is_supported(tmp_path, raw):
    cfg = json.loads(json.dumps(raw["cfg"]))
    cfg["policy"]["_target_"] = ("diffusion_policy.policy.diffusion_transformer_hybrid_image_policy."
                                 "DiffusionTransformerHybridImagePolicy")
    with pytest.raises(ValueError, match=r"\(the transformer image policy\) is not supported; supported: "
                                         r".*DiffusionUnetLowdimPolicy, .*DiffusionUnetImagePolicy, "
                                         r".*DiffusionUnetHybridImagePolicy"):
        load_dp_checkpoint(resave(tmp_path, raw, cfg))


def test_weight_mismatches(tmp_path, raw):
    state = dict(raw["state_dicts"]["ema_model"])
    key = "obs_encoder.key_model_map.image.layer2.0.conv1.weight"
    del state[key]
    with pytest.raises(ValueError, match=r"missing \['rgb_models\.image\.trunk\.5\.0\.conv1\.weight'\]"):
        load_dp_checkpoint(resave(tmp_path, raw, state=state))
    state = dict(raw["state_dicts"]["ema_model"], **{"obs_encoder.key_model_map.image.fc.weight": torch.zeros(2)})
    with pytest.raises(ValueError, match=r"unexpected \['obs_encoder\.key_model_map\.image\.fc\.weight'\]"):
        load_dp_checkpoint(resave(tmp_path, raw, state=state))


def test_guided_sampler_runs(policy, ref):
    with torch.no_grad():
        cond = policy.encode(observations(ref))
    for method in ("none", "fpg-ops"):
        config = FPGConfig(method=method, num_candidates=2, tail_steps=2, seed=0, **policy.sampler_defaults())
        result = GuidedSampler(policy, config).sample(cond)
        assert result.actions.shape == (2, 2, 16, 2) and torch.isfinite(result.actions).all()


# ---------------------------------------------------------------- DiffusionUnetHybridImagePolicy (robomimic)
# tests/data/dp_hybrid_tiny.ckpt.xz: tests/reference/make_dp_hybrid_tiny.py, DP's own code + robomimic 0.2.0
HYBRID_META = json.loads((DATA / "dp_hybrid_tiny_reference.json").read_text())


@pytest.fixture(scope="module")
def hybrid_ckpt(tmp_path_factory) -> Path:
    return unpack_ckpt(tmp_path_factory.mktemp("dp_hybrid"), "dp_hybrid_tiny", HYBRID_META)


@pytest.fixture(scope="module")
def hybrid(hybrid_ckpt) -> DPImagePolicy:
    return load_dp_checkpoint(hybrid_ckpt)


@pytest.fixture(scope="module")
def hybrid_raw(hybrid_ckpt) -> dict:
    return read_dp_checkpoint(hybrid_ckpt)


@pytest.fixture(scope="module")
def hybrid_ref() -> dict[str, torch.Tensor]:
    return load_reference("dp_hybrid_tiny")


def test_hybrid_fixture_and_settings(hybrid, hybrid_raw):
    assert HYBRID_META["versions"]["robomimic"] == "0.2.0"
    assert HYBRID_META["config"] == "train_diffusion_unet_hybrid_workspace"
    assert (DATA / "dp_hybrid_tiny.ckpt.xz").stat().st_size < 1_000_000
    assert hybrid_raw["cfg"]["policy"]["_target_"] == DP_HYBRID_POLICY
    assert hybrid.encoder_kind == "robomimic" and hybrid.weights == "ema_model"
    assert hybrid.key_order == ("image", "agent_pos") and hybrid.crop_shape == (84, 84)
    assert hybrid.cond_dim == 2 * (64 + 2) and not hybrid.imagenet_norm
    core = hybrid.rgb_models["image"]
    assert (core.height, core.width, core.num_kp) == (3, 3, 32) and core.pos_x.abs().max() == 1


def test_hybrid_matches_dp(hybrid, hybrid_ref):
    ref = hybrid_ref
    with torch.no_grad():
        cond = hybrid.encode(observations(ref))
        torch.testing.assert_close(cond, ref["cond"], **TOL)
        for i in range(ref["eps_x"].shape[0]):
            eps, head_input = hybrid.eps_and_head_input(ref["eps_x"][i], ref["eps_t"][i], ref["cond"])
            torch.testing.assert_close(eps, ref["eps"][i], **TOL)
            torch.testing.assert_close(head_input, ref["head_input"][i], **TOL)
    for kind, seed in (("ddpm", 1234), ("ddim", 4321)):
        generator = torch.Generator().manual_seed(seed)
        initial = torch.randn((2, hybrid.horizon, hybrid.action_dim), generator=generator)
        config = FPGConfig(method="none", num_candidates=1, tail_steps=0, scheduler=kind,
                           num_inference_steps=int(ref[f"{kind}_num_inference_steps"]))
        result = GuidedSampler(hybrid, config).sample(cond, initial_noise=initial, generator=generator)
        torch.testing.assert_close(result.actions[:, 0], hybrid.normalize_action(ref[f"{kind}_action_pred"]), **TOL)
        chunk = hybrid.unnormalize_action(result.actions[:, 0])
        env_tol = {"atol": TOL["atol"] / float(hybrid.action_normalizer.scale.min()), "rtol": 0.0}
        start = hybrid.action_start
        torch.testing.assert_close(chunk[:, start:start + hybrid.n_action_steps], ref[f"{kind}_action"], **env_tol)


def test_hybrid_raw_weights_and_key_order(hybrid_ckpt, hybrid, hybrid_ref):
    raw_policy = load_dp_checkpoint(hybrid_ckpt, use_ema=False)
    with torch.no_grad():
        eps = raw_policy.predict_eps(hybrid_ref["eps_x"][0], hybrid_ref["eps_t"][0], hybrid_ref["cond"])
    assert (eps - hybrid_ref["eps"][0]).abs().max() > 1e-4
    old = hybrid.key_order
    hybrid.key_order = tuple(reversed(old))  # robomimic concatenates in shape_meta order
    try:
        with torch.no_grad():
            assert (hybrid.encode(observations(hybrid_ref)) - hybrid_ref["cond"]).abs().max() > 1e-3
    finally:
        hybrid.key_order = old


@pytest.mark.parametrize("key, value, message", [
    ("eval_fixed_crop", False, r"eval_fixed_crop=False is not supported; only eval_fixed_crop=True"),
    ("obs_encoder_group_norm", False, r"obs_encoder_group_norm=False is not supported; only "
                                      r"obs_encoder_group_norm=True"),
    ("crop_shape", [80], r"crop_shape=\[80\] is not supported; only null or \[h, w\]"),
    ("extra_option", 1, r"unsupported DiffusionUnetHybridImagePolicy settings \['extra_option'\] \(supported: "),
])
def test_hybrid_unsupported_settings(tmp_path, hybrid_raw, key, value, message):
    cfg = json.loads(json.dumps(hybrid_raw["cfg"]))
    cfg["policy"][key] = value
    with pytest.raises(ValueError, match=message):
        load_dp_checkpoint(resave(tmp_path, hybrid_raw, cfg))


# ---------------------------------------------------------------- two cameras (both policy types)
# dp_{image,hybrid}2_tiny: the same generators with --second-camera: shape_meta obs = image, agent_pos, front_image
@pytest.mark.parametrize("stem, order", [
    ("dp_image2_tiny", ("front_image", "image", "agent_pos")),  # MultiImageObsEncoder: sorted rgb, then low-dim
    ("dp_hybrid2_tiny", ("image", "agent_pos", "front_image")),  # robomimic: shape_meta order
])
def test_two_cameras_match_dp(tmp_path, stem, order):
    meta = json.loads((DATA / f"{stem}_reference.json").read_text())
    path = unpack_ckpt(tmp_path, stem, meta)
    assert (DATA / f"{stem}.ckpt.xz").stat().st_size < 1_500_000
    policy = load_dp_checkpoint(path)
    assert policy.key_order == order and len(policy.rgb_models) == 2
    ref = load_reference(stem)
    obs = {k[4:]: v.float() / 255.0 if v.dtype == torch.uint8 else v for k, v in ref.items() if k.startswith("obs/")}
    assert set(obs) == {"image", "front_image", "agent_pos"}
    with torch.no_grad():
        cond = policy.encode(obs)
        torch.testing.assert_close(cond, ref["cond"], **TOL)
        for i in range(ref["eps_x"].shape[0]):
            eps, head_input = policy.eps_and_head_input(ref["eps_x"][i], ref["eps_t"][i], ref["cond"])
            torch.testing.assert_close(eps, ref["eps"][i], **TOL)
            torch.testing.assert_close(head_input, ref["head_input"][i], **TOL)
        swapped = dict(obs, image=obs["front_image"], front_image=obs["image"])
        assert (policy.encode(swapped) - ref["cond"]).abs().max() > 1e-3  # each camera has its own trunk
    for kind, seed in (("ddpm", 1234), ("ddim", 4321)):
        generator = torch.Generator().manual_seed(seed)
        initial = torch.randn((2, policy.horizon, policy.action_dim), generator=generator)
        config = FPGConfig(method="none", num_candidates=1, tail_steps=0, scheduler=kind,
                           num_inference_steps=int(ref[f"{kind}_num_inference_steps"]))
        result = GuidedSampler(policy, config).sample(cond, initial_noise=initial, generator=generator)
        torch.testing.assert_close(result.actions[:, 0], policy.normalize_action(ref[f"{kind}_action_pred"]), **TOL)
        chunk = policy.unnormalize_action(result.actions[:, 0])
        env_tol = {"atol": TOL["atol"] / float(policy.action_normalizer.scale.min()), "rtol": 0.0}
        start = policy.action_start
        torch.testing.assert_close(chunk[:, start:start + policy.n_action_steps], ref[f"{kind}_action"], **env_tol)
