"""Loading LeRobot ``DiffusionPolicy`` folders (``policies/lerobot.py``) without the lerobot package.

``tests/data/lerobot_{state,image}/`` and their ``*_reference.npz`` were written by LeRobot's own code
(``tests/reference/make_lerobot_fixtures.py``; versions in ``*_reference.json``): small random-weight
policies saved with LeRobot's ``save_pretrained``, and what the reloaded LeRobot policy computes. The
image variant's ``model.safetensors`` (45 MB, the ResNet-18 trunk) is committed xz-compressed; the
fixture below restores the exact bytes LeRobot wrote (SHA-256 checked) before loading.
"""

from __future__ import annotations

import copy
import hashlib
import json
import lzma
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors.torch import load_file, save_file

from fpg_gym.policies import load_policy
from fpg_gym.policies.loaders import lerobot as lr
from fpg_gym.policies.loaders.lerobot import LeRobotDiffusionPolicy, is_lerobot_folder, load_lerobot_policy
from fpg_gym.wrappers import FPGConfig, GuidedSampler
from fpg_gym.wrappers.guidance import GoalReachingLoss

DATA = Path(__file__).resolve().parents[1] / "data"
VARIANTS = ("state", "image")
TOL = {"atol": 1e-5, "rtol": 0.0}


def _meta(name: str) -> dict:
    return json.loads((DATA / f"lerobot_{name}_reference.json").read_text())


@pytest.fixture(scope="module")
def folders(tmp_path_factory) -> dict[str, Path]:
    """Each fixture folder as LeRobot wrote it (the image weights decompressed)."""
    out = {}
    for name in VARIANTS:
        dst = tmp_path_factory.mktemp("lerobot") / name
        shutil.copytree(DATA / f"lerobot_{name}", dst)
        packed = dst / "model.safetensors.xz"
        if packed.exists():
            (dst / "model.safetensors").write_bytes(lzma.decompress(packed.read_bytes()))
            packed.unlink()
        digest = hashlib.sha256((dst / "model.safetensors").read_bytes()).hexdigest()
        assert digest == _meta(name)["model_safetensors_sha256"]
        out[name] = dst
    return out


@pytest.fixture(scope="module")
def policies(folders) -> dict[str, LeRobotDiffusionPolicy]:
    return {name: load_lerobot_policy(folder) for name, folder in folders.items()}


@pytest.fixture(scope="module")
def refs() -> dict[str, dict[str, torch.Tensor]]:
    out = {}
    for name in VARIANTS:
        with np.load(DATA / f"lerobot_{name}_reference.npz") as data:
            out[name] = {k: torch.from_numpy(data[k]) for k in data.files}
    return out


def observations(ref: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The raw observations of a reference (images stored as uint8, used as ``/ 255`` floats)."""
    return {k[4:]: v.float() / 255.0 if v.dtype == torch.uint8 else v for k, v in ref.items() if k.startswith("obs/")}


def variant_copy(tmp_path: Path, folder: Path) -> Path:
    dst = tmp_path / folder.name
    shutil.copytree(folder, dst)
    return dst


def edit_pipeline(folder, name: str, edit) -> None:
    """Apply ``edit(pipeline_dict)`` to the processor JSON ``name`` in ``folder``."""
    path = folder / name
    pipeline = json.loads(path.read_text())
    edit(pipeline)
    path.write_text(json.dumps(pipeline))


def edit_json(path: Path, **changes) -> None:
    data = json.loads(path.read_text())
    for key, value in changes.items():
        if value is ...:
            del data[key]
        else:
            data[key] = value
    path.write_text(json.dumps(data))


# ---------------------------------------------------------------- what was read
def test_fixture_metadata_and_sizes():
    for name in VARIANTS:
        meta = _meta(name)
        assert meta["versions"]["lerobot"] == lr.TESTED_LEROBOT_VERSIONS[0] == lr.TESTED_LEROBOT_VERSION
        assert "model.safetensors" in meta["files"] and "policy_preprocessor.json" in meta["files"]
    total = sum(p.stat().st_size for name in VARIANTS for p in (DATA / f"lerobot_{name}").iterdir())
    assert total < 4_000_000
    assert _meta("image")["num_parameters"] > 11_000_000  # the full ResNet-18 trunk is in the file


def test_settings_from_config(policies):
    state, image = policies["state"], policies["image"]
    assert (state.horizon, state.n_obs_steps, state.n_action_steps, state.action_dim) == (16, 3, 8, 2)
    assert state.obs_keys == ("observation.state", "observation.environment_state")
    assert state.obs_shapes == {"observation.state": (4,), "observation.environment_state": (6,)}
    assert state.action_start == 2  # LeRobot: n_obs_steps - 1
    assert state.sampler_defaults() == {"num_inference_steps": 10, "scheduler": "ddpm"}
    assert state.model.config.cond_predict_scale and state.model.config.n_groups == 4
    assert state.cond_dim == 3 * (4 + 6)
    assert image.obs_keys == ("observation.state", "observation.images.front", "observation.images.wrist")
    assert image.obs_shapes["observation.images.front"] == (3, 95, 73)
    assert image.sampler_defaults() == {"num_inference_steps": 8, "scheduler": "ddim"}
    assert image.scheduler_config["clip_sample_range"] == 1.5 and image.scheduler_config["beta_schedule"] == "linear"
    assert not image.model.config.cond_predict_scale
    assert image.cond_dim == 2 * (3 + 2 * 8)
    assert image.rgb_encoder is not None and image.rgb_encoder.pool.pos_grid.shape == (3 * 2, 2)
    assert type(image.scheduler).__name__ == "DDIMScheduler"
    norms = {type(m).__name__ for m in image.rgb_encoder.modules()}
    assert "GroupNorm" in norms and "BatchNorm2d" not in norms


def test_load_policy_dispatches_lerobot_folders(folders):
    for folder in folders.values():
        assert is_lerobot_folder(folder)
        assert isinstance(load_policy(folder), LeRobotDiffusionPolicy)
    assert not is_lerobot_folder(Path(__file__).resolve().parents[2] / "policies" / "builtin" / "maze2d")


# ---------------------------------------------------------------- numbers against LeRobot
@pytest.mark.parametrize("name", VARIANTS)
def test_cond_matches_lerobot(policies, refs, name):
    with torch.no_grad():
        cond = policies[name].encode(observations(refs[name]))
    torch.testing.assert_close(cond, refs[name]["cond"], **TOL)


@pytest.mark.parametrize("name", VARIANTS)
def test_eps_matches_lerobot(policies, refs, name):
    ref = refs[name]
    with torch.no_grad():
        for i in range(ref["eps_x"].shape[0]):
            eps = policies[name].predict_eps(ref["eps_x"][i], ref["eps_t"][i], ref["cond"])
            torch.testing.assert_close(eps, ref["eps"][i], **TOL)


@pytest.mark.parametrize("name", VARIANTS)
def test_unguided_chunk_matches_lerobot(policies, refs, name):
    """GuidedSampler(method='none') with LeRobot's scheduler, steps, initial noise and step-noise generator."""
    policy, ref = policies[name], refs[name]
    config = FPGConfig(method="none", num_candidates=1, tail_steps=0, **policy.sampler_defaults())
    generator = torch.Generator().manual_seed(_meta(name)["sample_seed"])
    with torch.no_grad():
        cond = policy.encode(observations(ref))
    result = GuidedSampler(policy, config).sample(cond, initial_noise=ref["initial_noise"], generator=generator)
    chunk = result.actions[:, 0]
    torch.testing.assert_close(chunk, ref["chunk"], **TOL)
    assert (chunk.abs() < policy.scheduler_config["clip_sample_range"] - 1e-3).float().mean() > 0.5  # not all clipped
    env = policy.unnormalize_action(chunk)
    scale = float((env.abs().max() + 1).clamp(min=1))
    torch.testing.assert_close(env, ref["chunk_env"], atol=TOL["atol"] * scale, rtol=0.0)
    start = policy.action_start
    torch.testing.assert_close(env[:, start:start + policy.n_action_steps], ref["action"],
                               atol=TOL["atol"] * scale, rtol=0.0)


def test_action_normalisation_round_trip(policies, refs):
    for name in VARIANTS:
        policy, ref = policies[name], refs[name]
        torch.testing.assert_close(policy.normalize_action(ref["chunk_env"]), ref["chunk"], atol=1e-5, rtol=0.0)


def test_camera_and_step_layout_of_cond(policies, refs):
    """cond = per step [state 3, front 8, wrist 8], steps concatenated; each camera feeds only its block."""
    policy, ref = policies["image"], refs["image"]
    obs = observations(ref)
    with torch.no_grad():
        base = policy.encode(obs)
        changed = dict(obs)
        wrist = obs["observation.images.wrist"].clone()
        wrist[:, 1] = wrist[:, 1].flip(-1)
        changed["observation.images.wrist"] = wrist
        moved = (policy.encode(changed) - base).abs().amax(0)
    per_step = 3 + 8 + 8
    touched = torch.nonzero(moved > 1e-6).flatten().tolist()
    assert touched and all(per_step + 11 <= i < 2 * per_step for i in touched)
    features = base.reshape(2, 2, per_step)[..., 3:]
    assert features.std() > 1e-3  # image features are not constant


def test_crop_rounding_is_what_makes_cond_match(policies, refs, monkeypatch):
    """With floor instead of torchvision's round for the 11-pixel margin, cond no longer matches."""
    monkeypatch.setattr(lr, "center_crop_box", lambda h, w, crop: ((h - crop[0]) // 2, (w - crop[1]) // 2))
    with torch.no_grad():
        cond = policies["image"].encode(observations(refs["image"]))
    assert (cond - refs["image"]["cond"]).abs().max() > 1e-3


def test_rename_map(tmp_path, folders, refs):
    folder = variant_copy(tmp_path, folders["state"])
    edit_pipeline(folder, "policy_preprocessor.json",
                  lambda p: p["steps"][0]["config"].__setitem__("rename_map", {"robot": "observation.state"}))
    policy = load_lerobot_policy(folder)
    assert policy.obs_keys == ("robot", "observation.environment_state")
    obs = observations(refs["state"])
    obs["robot"] = obs.pop("observation.state")
    with torch.no_grad():
        torch.testing.assert_close(policy.encode(obs), refs["state"]["cond"], **TOL)


# ---------------------------------------------------------------- the sampler on a LeRobot policy
@pytest.mark.parametrize("name", VARIANTS)
def test_guided_sampler_runs(policies, refs, name):
    policy = policies[name]
    with torch.no_grad():
        cond = policy.encode(observations(refs[name]))
    centre = policy.unnormalize_action(torch.zeros(policy.action_dim))
    half_range = (policy.unnormalize_action(torch.ones(policy.action_dim)) - centre).abs().max()
    gamma = 0.05 / float(half_range) ** 2  # the loss is in env units (hundreds here)
    results = {}
    for method in ("none", "fpg-ops"):
        config = FPGConfig(method=method, num_candidates=2, tail_steps=2, seed=0, gamma=gamma,
                           **policy.sampler_defaults())
        guidance = GoalReachingLoss(goal=centre.tolist(), position_dims=list(range(policy.action_dim)))
        result = GuidedSampler(policy, config, guidance).sample(cond)
        assert result.actions.shape == (2, 2, policy.horizon, policy.action_dim)
        assert torch.isfinite(result.actions).all() and torch.isfinite(result.tfds).all()
        assert (result.tfds > 0).all()
        results[method] = result.actions
    assert not torch.allclose(results["none"], results["fpg-ops"])


# ---------------------------------------------------------------- loader errors
def test_missing_files(tmp_path, folders):
    for missing in ("model.safetensors", "config.json", "policy_preprocessor.json", "policy_postprocessor.json",
                    "policy_preprocessor_step_3_normalizer_processor.safetensors"):
        folder = tmp_path / missing
        shutil.copytree(folders["state"], folder)
        (folder / missing).unlink()
        with pytest.raises(ValueError, match=missing.replace(".", r"\.") + ".*missing|missing.*" + missing):
            load_lerobot_policy(folder)
    with pytest.raises(ValueError, match="not a folder"):
        load_lerobot_policy(tmp_path / "nowhere")


def test_unsupported_policy_type(tmp_path, folders):
    folder = variant_copy(tmp_path, folders["state"])
    edit_json(folder / "config.json", type="act")
    with pytest.raises(ValueError, match=r"config\.json: policy type 'act' \(a LeRobot policy type\) is not supp"):
        load_lerobot_policy(folder)
    assert is_lerobot_folder(folder)  # load_policy sends it here, and the error says why
    with pytest.raises(ValueError, match="policy type 'act'"):
        load_policy(folder)


@pytest.mark.parametrize("change, message", [
    ({"prediction_type": "sample"}, "prediction_type 'sample' is not supported"),
    ({"noise_scheduler_type": "DPMSolver"}, "noise_scheduler_type 'DPMSolver'"),
    ({"use_separate_rgb_encoder_per_camera": 1}, r"use_separate_rgb_encoder_per_camera = 1 is not supported "
                                                 r"\(only true or false\)"),
    ({"use_group_norm": "no"}, r"use_group_norm = 'no' is not supported \(only true or false\)"),
    ({"vision_backbone": "resnet34"}, r"vision_backbone 'resnet34' is not supported \(only vision_backbone = "
                                      r"'resnet18'\)"),
    ({"resize_shape": [64, 64]}, r"resize_shape = \[64, 64\] is not supported \(only resize_shape = None\)"),
    ({"crop_ratio": 0.9}, r"crop_ratio = 0\.9 is not supported \(only crop_ratio = 1\.0\)"),
    ({"gradient_checkpointing": "yes"}, "gradient_checkpointing = 'yes' should be a bool"),
    ({"crop_shape": [200, 60]}, "does not fit the images"),
    ({"down_dims": ...}, r"keys \['down_dims'\] are missing"),
    ({"some_new_option": 3}, r"unknown DiffusionConfig keys \['some_new_option'\]"),
])
def test_unsupported_settings(tmp_path, folders, change, message):
    folder = variant_copy(tmp_path, folders["image"])
    edit_json(folder / "config.json", **change)
    with pytest.raises(ValueError, match=message) as info:
        load_lerobot_policy(folder)
    assert "config.json" in str(info.value)


def _rewrite_weights(folder: Path, edit) -> None:
    path = folder / "model.safetensors"
    state = load_file(str(path))
    edit(state)
    save_file(state, str(path))


def test_weight_mismatches(tmp_path, folders):
    key = "diffusion.unet.down_modules.0.0.conv1.block.0.weight"
    cases = {
        "missing": (lambda s: s.pop(key), rf"missing \['{key}'\]"),
        "unexpected": (lambda s: s.update({"diffusion.unet.extra.weight": torch.zeros(3)}),
                       r"unexpected \['diffusion\.unet\.extra\.weight'\]"),
        "shape": (lambda s: s.update({key: torch.zeros(16, 2, 3)}), rf"tensor '{key}' has shape \(16, 2, 3\)"),
        "legacy": (lambda s: s.update({"normalize_inputs.buffer_observation_state.min": torch.zeros(4)}),
                   r"LeRobot < 0\.4 layout"),
        "dtype": (lambda s: s.update({key: s[key].to(torch.int32)}), "expected floating point"),
    }
    for case, (edit, message) in cases.items():
        folder = tmp_path / case
        shutil.copytree(folders["state"], folder)
        _rewrite_weights(folder, edit)
        with pytest.raises(ValueError, match=message) as info:
            load_lerobot_policy(folder)
        assert "model.safetensors" in str(info.value)


def test_config_that_does_not_fit_the_weights(tmp_path, folders):
    folder = variant_copy(tmp_path, folders["state"])
    edit_json(folder / "config.json", diffusion_step_embed_dim=32)
    with pytest.raises(ValueError, match=r"model\.safetensors: tensor 'diffusion\.unet\.diffusion_step_encoder"):
        load_lerobot_policy(folder)


def test_not_safetensors_never_unpickled(tmp_path, folders):
    folder = variant_copy(tmp_path, folders["state"])
    torch.save({"evil": 1}, folder / "model.safetensors")  # a pickle in disguise
    with pytest.raises(ValueError, match=r"model\.safetensors is not a readable safetensors file"):
        load_lerobot_policy(folder)


def test_statistics_errors(tmp_path, folders):
    stats_file = "policy_preprocessor_step_3_normalizer_processor.safetensors"
    folder = tmp_path / "nostats"
    shutil.copytree(folders["state"], folder)
    state = load_file(str(folder / stats_file))
    del state["action.min"]
    save_file(state, str(folder / stats_file))
    with pytest.raises(ValueError, match=r"policy_preprocessor\.json: feature 'action' is normalised with MIN_MAX "
                                         r"but its statistics \['action\.min'\] are missing"):
        load_lerobot_policy(folder)

    folder = tmp_path / "badshape"
    shutil.copytree(folders["state"], folder)
    state = load_file(str(folder / stats_file))
    state["observation.environment_state.mean"] = torch.zeros(5)
    save_file(state, str(folder / stats_file))
    with pytest.raises(ValueError, match=r"statistics of 'observation\.environment_state' have shape \(5,\)"):
        load_lerobot_policy(folder)

    folder = tmp_path / "step"
    shutil.copytree(folders["state"], folder)
    edit_pipeline(folder, "policy_preprocessor.json",
                  lambda p: p["steps"].insert(0, {"registry_name": "image_crop_resize_processor", "config": {}}))
    with pytest.raises(ValueError, match=r"policy_preprocessor\.json: processor steps \['image_crop_resize_proc"):
        load_lerobot_policy(folder)

    folder = tmp_path / "traversal"
    shutil.copytree(folders["state"], folder)
    edit_pipeline(folder, "policy_postprocessor.json",
                  lambda p: p["steps"][0].__setitem__("state_file", "../elsewhere.safetensors"))
    with pytest.raises(ValueError, match=r"policy_postprocessor\.json: step 'unnormalizer_processor' has state_file"):
        load_lerobot_policy(folder)


def test_observation_errors(policies, refs):
    policy = policies["image"]
    obs = observations(refs["image"])
    bad = dict(obs, **{"observation.images.front": refs["image"]["obs/observation.images.front"]})
    with pytest.raises(ValueError, match="dtype torch.uint8"):
        policy.encode(bad)
    bad = dict(obs, **{"observation.images.front": obs["observation.images.front"][..., :60]})
    with pytest.raises(ValueError, match=r"must be \(B, 2, 3, 95, 73\)"):
        policy.encode(bad)
    bad = copy.copy(obs)
    del bad["observation.images.wrist"]
    with pytest.raises(ValueError, match="lacks keys"):
        policy.encode(bad)


# ---------------------------------------------------------------- LeRobot 0.5.x / 0.6.x folders
# Written by LeRobot 0.5.1 / 0.6.1's own save_pretrained (tests/reference/make_lerobot_fixtures.py --prefix
# lerobot05 / lerobot06; how those versions were installed: tests/reference/README.md).
NEW = {
    "lerobot05_state_ddim": "0.5.1",
    "lerobot05_image_sep_gn": "0.5.1",  # one GroupNorm ResNet per camera, odd-margin centre crop
    "lerobot06_state_ddim": "0.6.1",
    "lerobot06_image_sep_bn": "0.6.1",  # one BatchNorm ResNet per camera, crop_shape null, pretrained weights set
}


def _new_meta(stem: str) -> dict:
    return json.loads((DATA / f"{stem}_reference.json").read_text())


@pytest.fixture(scope="module")
def new_folders(tmp_path_factory) -> dict[str, Path]:
    out = {}
    for stem in NEW:
        dst = tmp_path_factory.mktemp("lerobot_new") / stem
        shutil.copytree(DATA / stem, dst)
        packed = dst / "model.safetensors.xz"
        if packed.exists():
            (dst / "model.safetensors").write_bytes(lzma.decompress(packed.read_bytes()))
            packed.unlink()
        assert hashlib.sha256((dst / "model.safetensors").read_bytes()).hexdigest() == \
            _new_meta(stem)["model_safetensors_sha256"]
        out[stem] = dst
    return out


@pytest.fixture(scope="module")
def new_policies(new_folders) -> dict[str, LeRobotDiffusionPolicy]:
    return {stem: load_lerobot_policy(folder) for stem, folder in new_folders.items()}


@pytest.fixture(scope="module")
def new_refs() -> dict[str, dict[str, torch.Tensor]]:
    out = {}
    for stem in NEW:
        with np.load(DATA / f"{stem}_reference.npz") as data:
            out[stem] = {k: torch.from_numpy(data[k]) for k in data.files}
    return out


def test_new_fixture_versions_and_sizes():
    for stem, version in NEW.items():
        meta = _new_meta(stem)
        assert meta["versions"]["lerobot"] == version and version in lr.TESTED_LEROBOT_VERSIONS
    config = json.loads((DATA / "lerobot06_state_ddim" / "config.json").read_text())
    assert {"gradient_checkpointing", "pretrained_revision"} <= set(config)  # what 0.6.1 adds
    total = sum(p.stat().st_size for stem in NEW for p in (DATA / stem).iterdir())
    total += sum((DATA / f"{stem}_reference.{ext}").stat().st_size for stem in NEW for ext in ("json", "npz"))
    assert total < 4_200_000


def test_new_settings(new_policies):
    gn, bn = new_policies["lerobot05_image_sep_gn"], new_policies["lerobot06_image_sep_bn"]
    for policy in (gn, bn):
        assert isinstance(policy.rgb_encoder, torch.nn.ModuleList) and len(policy.rgb_encoder) == 2
        assert policy.image_keys == ("observation.images.front", "observation.images.wrist")
        assert policy.sampler_defaults()["scheduler"] == "ddim"
    assert gn.rgb_encoder[0].crop_shape == (84, 60)
    assert bn.rgb_encoder[0].crop_shape is None
    norms = {type(m).__name__ for m in bn.rgb_encoder.modules()}
    assert "BatchNorm2d" in norms and "GroupNorm" not in norms
    assert not any(m.training for m in bn.modules())  # eval: BatchNorm normalises with its running statistics
    first = bn.rgb_encoder[0].backbone[1]
    assert float(first.running_var.min()) >= 0.5 and float(first.running_mean.abs().max()) > 0  # loaded, not 0 / 1
    assert not torch.equal(bn.rgb_encoder[0].out.weight, bn.rgb_encoder[1].out.weight)  # two encoders


@pytest.mark.parametrize("stem", NEW)
def test_new_versions_match_lerobot(new_policies, new_refs, stem):
    """cond, eps, the head input h and the unguided DDIM chunk (LeRobot's initial noise), all to 1e-5."""
    policy, ref = new_policies[stem], new_refs[stem]
    obs = observations(ref)
    with torch.no_grad():
        cond = policy.encode(obs)
        torch.testing.assert_close(cond, ref["cond"], **TOL)
        for i in range(ref["eps_x"].shape[0]):
            eps, head_input = policy.eps_and_head_input(ref["eps_x"][i], ref["eps_t"][i], ref["cond"])
            torch.testing.assert_close(eps, ref["eps"][i], **TOL)
            torch.testing.assert_close(head_input, ref["head_input"][i], **TOL)
    assert policy.sampler_defaults()["scheduler"] == "ddim"
    config = FPGConfig(method="none", num_candidates=1, tail_steps=0, **policy.sampler_defaults())
    generator = torch.Generator().manual_seed(_new_meta(stem)["sample_seed"])
    chunk = GuidedSampler(policy, config).sample(cond, initial_noise=ref["initial_noise"],
                                                 generator=generator).actions[:, 0]
    torch.testing.assert_close(chunk, ref["chunk"], **TOL)
    env = policy.unnormalize_action(chunk)
    scale = float((env.abs().max() + 1).clamp(min=1))
    start = policy.action_start
    torch.testing.assert_close(env[:, start:start + policy.n_action_steps], ref["action"],
                               atol=TOL["atol"] * scale, rtol=0.0)


def test_batchnorm_running_statistics_are_what_makes_cond_match(new_policies, new_refs):
    """The same folder with BatchNorm in training mode (batch statistics) no longer matches LeRobot."""
    stem = "lerobot06_image_sep_bn"
    policy, ref = copy.deepcopy(new_policies[stem]), new_refs[stem]
    for module in policy.modules():
        if isinstance(module, torch.nn.BatchNorm2d):
            module.train()
    with torch.no_grad():
        cond = policy.encode(observations(ref))
    assert (cond - ref["cond"]).abs().max() > 1e-3


def test_per_camera_encoders_feed_their_own_block(new_policies, new_refs):
    stem = "lerobot05_image_sep_gn"
    policy, ref = new_policies[stem], new_refs[stem]
    obs = observations(ref)
    swapped = copy.deepcopy(policy)
    swapped.rgb_encoder = torch.nn.ModuleList([swapped.rgb_encoder[1], swapped.rgb_encoder[0]])
    with torch.no_grad():
        assert (swapped.encode(obs) - ref["cond"]).abs().max() > 1e-3  # camera i goes through encoder i


@pytest.mark.parametrize("key, value", [("gradient_checkpointing", True), ("pretrained_revision", "v1.0"),
                                        ("pretrained_backbone_weights", "ResNet18_Weights.IMAGENET1K_V1"),
                                        ("crop_is_random", False), ("compile_model", True)])
def test_inert_keys_are_accepted(tmp_path, folders, refs, key, value):
    """The documented allow-list (lr.INERT_KEYS_BY_VERSION): any of these values, the same policy."""
    assert key in {k for keys in lr.INERT_KEYS_BY_VERSION.values() for k in keys}
    folder = variant_copy(tmp_path, folders["state"])
    edit_json(folder / "config.json", **{key: value})
    with torch.no_grad():
        torch.testing.assert_close(load_lerobot_policy(folder).encode(observations(refs["state"])),
                                   refs["state"]["cond"], **TOL)


def test_inert_key_lists_per_version():
    assert lr.INERT_KEYS_BY_VERSION["0.6"] == ("gradient_checkpointing", "pretrained_revision")
    for version, stem in (("0.5", "lerobot05_state_ddim"), ("0.6", "lerobot06_state_ddim")):
        written = set(json.loads((DATA / stem / "config.json").read_text()))
        known = set(lr._MODEL_KEYS) | set(lr._DEFAULT_ONLY) | {
            k for v, keys in lr.INERT_KEYS_BY_VERSION.items() if v <= version for k in keys}
        assert written <= known, sorted(written - known)


def test_norm_layer_mismatch_names_the_weights(tmp_path, new_folders):
    """A GroupNorm folder whose config says BatchNorm: the weights do not fit, and the error says which."""
    folder = variant_copy(tmp_path, new_folders["lerobot05_image_sep_gn"])
    edit_json(folder / "config.json", use_group_norm=False)
    with pytest.raises(ValueError, match=r"model\.safetensors does not match its config\.json: missing "
                                         r"\['diffusion\.rgb_encoder\.0\.backbone\.1\.num_batches_tracked"):
        load_lerobot_policy(folder)


# ---------------------------------------------------------------- PushT-shaped LeRobot 0.6.1 folders
# lerobot06_pusht_state (observation.state 2 + observation.environment_state 16) and lerobot06_pusht_image
# (observation.image 3 x 96 x 96 + observation.state 2), written by LeRobot 0.6.1 (make_lerobot_fixtures.py --variants
# pusht_state pusht_image --prefix lerobot06): what fpg/PushT-v0 feeds (tests/tasks/pusht/test_pusht_any_checkpoint.py).
PUSHT_STEMS = ("lerobot06_pusht_state", "lerobot06_pusht_image")


@pytest.mark.parametrize("stem", PUSHT_STEMS)
def test_pusht_shaped_fixtures_match_lerobot(tmp_path, stem):
    meta = _new_meta(stem)
    assert meta["versions"]["lerobot"] == "0.6.1"
    dst = tmp_path / stem
    shutil.copytree(DATA / stem, dst)
    packed = dst / "model.safetensors.xz"
    if packed.exists():
        (dst / "model.safetensors").write_bytes(lzma.decompress(packed.read_bytes()))
        packed.unlink()
    assert hashlib.sha256((dst / "model.safetensors").read_bytes()).hexdigest() == meta["model_safetensors_sha256"]
    assert sum(p.stat().st_size for p in (DATA / stem).iterdir()) < 1_100_000
    policy = load_lerobot_policy(dst)
    with np.load(DATA / f"{stem}_reference.npz") as data:
        ref = {k: torch.from_numpy(data[k]) for k in data.files}
    with torch.no_grad():
        torch.testing.assert_close(policy.encode(observations(ref)), ref["cond"], **TOL)
        eps, head_input = policy.eps_and_head_input(ref["eps_x"][0], ref["eps_t"][0], ref["cond"])
    torch.testing.assert_close(eps, ref["eps"][0], **TOL)
    torch.testing.assert_close(head_input, ref["head_input"][0], **TOL)
