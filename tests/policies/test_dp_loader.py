"""Loading original Diffusion Policy workspace checkpoints (``policies/dp_checkpoint.py``).

``tests/data/dp_lowdim_tiny.ckpt`` and ``dp_lowdim_tiny_reference.npz`` were written by the
original Diffusion Policy code (``tests/reference/make_dp_lowdim_tiny.py``; commit and versions
in ``dp_lowdim_tiny_reference.json``): a tiny ``DiffusionUnetLowdimPolicy`` (PushT-keypoints
dims, obs_as_global_cond=True) saved by DP's own ``BaseWorkspace.save_checkpoint`` with dill.
"""

from __future__ import annotations

import copy
import json
import os
import pickle
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn

from fpg_gym.policies import load_native
from fpg_gym.policies.loaders.dp_checkpoint import (
    DPLowdimPolicy,
    UnsafeCheckpointError,
    load_dp_checkpoint,
    read_dp_checkpoint,
    restricted_loads,
    safe_eval,
)
from fpg_gym.wrappers import FPGConfig, GuidedSampler

DATA = Path(__file__).resolve().parents[1] / "data"
CKPT = DATA / "dp_lowdim_tiny.ckpt"
TOL = {"atol": 1e-5, "rtol": 0.0}


@pytest.fixture(scope="module")
def ref() -> dict[str, torch.Tensor]:
    with np.load(DATA / "dp_lowdim_tiny_reference.npz") as data:
        return {k: torch.from_numpy(data[k]) for k in data.files}


@pytest.fixture(scope="module")
def policy() -> DPLowdimPolicy:
    return load_dp_checkpoint(CKPT)


@pytest.fixture(scope="module")
def raw() -> dict:
    return read_dp_checkpoint(CKPT)


def resave(tmp_path: Path, raw: dict, cfg: dict | None = None, state_dicts: dict | None = None,
           name: str = "variant.ckpt") -> Path:
    """Write a DP-layout checkpoint (plain-dict cfg) with standard pickle."""
    path = tmp_path / name
    payload = {"cfg": cfg if cfg is not None else raw["cfg"],
               "state_dicts": state_dicts if state_dicts is not None else raw["state_dicts"],
               "pickles": {}}
    torch.save(payload, path)
    return path


def with_cfg(raw: dict, **changes) -> dict:
    """Deep copy of the fixture's cfg with dotted keys changed (value ``...`` deletes the key)."""
    cfg = copy.deepcopy(raw["cfg"])
    for dotted, value in changes.items():
        *parents, leaf = dotted.split("__")
        node = cfg
        for key in parents:
            node = node[key]
        if value is ...:
            del node[leaf]
        else:
            node[leaf] = value
    return cfg


# ---------------------------------------------------------------- what is read
def test_sidecar_names_dp_commit():
    meta = json.loads((DATA / "dp_lowdim_tiny_reference.json").read_text())
    assert len(meta["diffusion_policy_commit"]) == 40
    assert meta["diffusion_policy_repo"] == "real-stanford/diffusion_policy"
    assert CKPT.stat().st_size < 1_000_000


def test_reads_dp_workspace_layout(raw):
    assert set(raw["state_dicts"]) == {"model", "ema_model", "optimizer"}
    assert raw["pickles"]["global_step"] == 3 and raw["pickles"]["epoch"] == 1
    assert raw["cfg"]["policy"]["_target_"].endswith("DiffusionUnetLowdimPolicy")
    assert raw["cfg"]["policy"]["model"]["down_dims"] == [8, 16]


def test_settings_from_cfg(policy):
    assert (policy.horizon, policy.n_obs_steps, policy.n_action_steps, policy.action_dim) == (16, 2, 8, 2)
    assert policy.obs_shapes == {"obs": (20,)}
    assert policy.action_start == 1  # oa_step_convention=True: start = n_obs_steps - 1
    assert policy.weights == "ema_model"
    assert policy.sampler_defaults() == {"num_inference_steps": 100, "scheduler": "ddpm"}
    assert policy.scheduler_config == {
        "num_train_timesteps": 100, "beta_start": 0.0001, "beta_end": 0.02, "beta_schedule": "squaredcos_cap_v2",
        "variance_type": "fixed_small", "clip_sample": True, "prediction_type": "epsilon",
    }
    assert policy.model.config.kernel_size == 5 and policy.model.config.n_groups == 4
    assert policy.model.final_conv[0].block[1].num_groups == 8  # DP's final Conv1dBlock ignores n_groups


def test_ema_preferred_and_raw_weights_available(raw, policy):
    ema, model = raw["state_dicts"]["ema_model"], raw["state_dicts"]["model"]
    key = "model.final_conv.1.weight"
    assert not torch.equal(ema[key], model[key])
    torch.testing.assert_close(policy.state_dict()[key], ema[key], atol=0, rtol=0)
    raw_policy = load_dp_checkpoint(CKPT, use_ema=False)
    assert raw_policy.weights == "model"
    torch.testing.assert_close(raw_policy.state_dict()[key], model[key], atol=0, rtol=0)


# ---------------------------------------------------------------- numbers against DP
def test_cond_matches_dp(policy, ref):
    cond = policy.encode({"obs": ref["obs"]})
    torch.testing.assert_close(cond, ref["cond"], **TOL)


def test_eps_matches_dp(policy, ref):
    with torch.no_grad():
        for i in range(ref["eps_x"].shape[0]):
            eps = policy.predict_eps(ref["eps_x"][i], ref["eps_t"][i], ref["cond"])
            torch.testing.assert_close(eps, ref["eps"][i], **TOL)


def test_dp_final_groupnorm_is_what_makes_eps_match(policy, ref):
    """Building final_conv with the config's n_groups (4) instead of DP's 8 changes eps."""
    other = copy.deepcopy(policy)
    old = other.model.final_conv[0].block[1]
    other.model.final_conv[0].block[1] = nn.GroupNorm(4, old.num_channels)
    other.model.final_conv[0].block[1].load_state_dict(old.state_dict())
    with torch.no_grad():
        eps = other.predict_eps(ref["eps_x"][1], ref["eps_t"][1], ref["cond"])
    assert (eps - ref["eps"][1]).abs().max() > 1e-3


@pytest.mark.parametrize("kind, seed", [("ddpm", 1234), ("ddim", 4321)])
def test_unguided_chunk_matches_dp(policy, ref, kind, seed):
    """GuidedSampler(method='none') with DP's initial noise and DP's generator for the step noise."""
    generator = torch.Generator().manual_seed(seed)  # DP's conditional_sample draws from one generator:
    initial = torch.randn((3, policy.horizon, policy.action_dim), generator=generator)  # first the start
    torch.testing.assert_close(initial, ref[f"{kind}_initial_noise"], atol=0, rtol=0)
    steps = int(ref[f"{kind}_num_inference_steps"])
    config = FPGConfig(method="none", num_inference_steps=steps, num_candidates=1, scheduler=kind, tail_steps=0)
    result = GuidedSampler(policy, config).sample(ref["cond"], initial_noise=initial, generator=generator)
    # in normalised units (DP's chunk is in env units, up to ~480 here: 1e-5 there is below float32's resolution)
    torch.testing.assert_close(result.actions[:, 0], policy.normalize_action(ref[f"{kind}_action_pred"]), **TOL)
    chunk = policy.unnormalize_action(result.actions[:, 0])
    env_tol = {"atol": TOL["atol"] / float(policy.action_normalizer.scale.min()), "rtol": 0.0}
    torch.testing.assert_close(chunk, ref[f"{kind}_action_pred"], **env_tol)
    start = policy.action_start
    torch.testing.assert_close(chunk[:, start:start + policy.n_action_steps], ref[f"{kind}_action"], **env_tol)


@pytest.mark.parametrize("kind, seed, atol", [("ddpm", 1234, 5e-5), ("ddim", 4321, 1e-5)])
def test_chunk_against_dp_on_its_pinned_diffusers(policy, kind, seed, atol):
    """Reference from DP run on its pinned diffusers 0.11.1 and dill 0.3.5.1 (same weights, same inputs).

    DDIM matches to 1e-5; DDPM to 5e-5 only, because diffusers itself changed the DDPM step between 0.11.1
    and the version installed here (one step differs by up to 1.4e-5 at t = 0 for identical inputs).
    """
    with np.load(DATA / "dp_lowdim_tiny_reference_diffusers0111.npz") as data:
        old = {k: torch.from_numpy(data[k]) for k in data.files}
    cond = policy.encode({"obs": old["obs"]})
    torch.testing.assert_close(cond, old["cond"], **TOL)
    with torch.no_grad():
        torch.testing.assert_close(policy.predict_eps(old["eps_x"][1], old["eps_t"][1], cond), old["eps"][1], **TOL)
    generator = torch.Generator().manual_seed(seed)
    initial = torch.randn((3, policy.horizon, policy.action_dim), generator=generator)
    steps = int(old[f"{kind}_num_inference_steps"])
    config = FPGConfig(method="none", num_inference_steps=steps, num_candidates=1, scheduler=kind, tail_steps=0)
    result = GuidedSampler(policy, config).sample(cond, initial_noise=initial, generator=generator)
    torch.testing.assert_close(result.actions[:, 0], policy.normalize_action(old[f"{kind}_action_pred"]),
                               atol=atol, rtol=0.0)


def test_load_policy_dispatches_ckpt(policy):
    from fpg_gym.policies import load_policy

    assert isinstance(load_policy(CKPT), DPLowdimPolicy)


# ---------------------------------------------------------------- safety
class _Evil:
    """Pickles as ``func(*args)``."""

    def __init__(self, func, *args):
        self.func, self.args = func, args

    def __reduce__(self):
        return self.func, self.args


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    """One intra-op thread: on a busy 2-core machine two threads make this tiny U-Net ~100x slower."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.mark.parametrize("func", [os.system, eval, exec])
def test_code_in_pickle_is_refused(tmp_path, func):
    marker = tmp_path / "pwned"
    command = f"touch {marker}" if func is os.system else f"open({str(marker)!r}, 'w').close()"
    path = tmp_path / "latest.ckpt"
    torch.save({"cfg": _Evil(func, command), "state_dicts": {}, "pickles": {}}, path)
    with pytest.raises(UnsafeCheckpointError, match="refusing to unpickle global") as info:
        load_dp_checkpoint(path)
    assert str(path) in str(info.value)
    assert f"{func.__module__}.{func.__name__}" in str(info.value) or "posix.system" in str(info.value)
    assert isinstance(info.value, ValueError)
    assert not marker.exists()


def test_code_in_pickles_entry_stays_opaque(tmp_path, raw):
    marker = tmp_path / "pwned"
    path = tmp_path / "latest.ckpt"
    payload = {"cfg": raw["cfg"], "state_dicts": raw["state_dicts"],
               "pickles": {"workspace": pickle.dumps(_Evil(os.system, f"touch {marker}"))}}
    torch.save(payload, path)
    loaded = load_dp_checkpoint(path)
    assert isinstance(loaded.dp_pickles["workspace"], bytes)
    assert not marker.exists()


@pytest.mark.parametrize("data, message", [
    (b"cdill._dill\n_load_type\n(S'type'\ntR.", "refusing dill type"),
    (b"c_codecs\nencode\n(S'x'\nS'rot13'\ntR.", "refusing _codecs.encode"),
    (b"cdill._dill\n_create_function\n(tR.", "refusing to unpickle global 'dill._dill._create_function'"),
    (b"cbuiltins\ngetattr\n(tR.", "refusing to unpickle global 'builtins.getattr'"),
    (pickle.dumps(_Evil(torch._utils._rebuild_tensor_v2, "x", 0, (1,), (1,), False, None), protocol=2),
     "instead of a storage"),
    (pickle.dumps(_Evil(bytes, 10**10), protocol=2), "refusing bytes"),
])
def test_restricted_unpickler_refuses(data, message):
    with pytest.raises(UnsafeCheckpointError, match=message) as info:
        restricted_loads(data, source="blob.pkl")
    assert str(info.value).startswith("blob.pkl: ")


def test_refusal_inside_checkpoint_names_the_file(tmp_path):
    path = tmp_path / "latest.ckpt"
    torch.save({"cfg": _Evil(bytes, 10**10), "state_dicts": {}}, path)
    with pytest.raises(UnsafeCheckpointError, match=f"^{str(path)}: refusing bytes"):
        load_dp_checkpoint(path)


def test_restricted_unpickler_reads_plain_data():
    value = {"a": b"bytes", "b": {1, 2}, "c": frozenset([3]), "d": slice(1, 4), "e": [1.5, None, True], "f": (1,),
             "g": int, "h": dict, "i": b""}  # protocol 2 writes int as __builtin__.long, bytes via _codecs.encode
    for protocol in (0, 2, 4):
        assert restricted_loads(pickle.dumps(value, protocol=protocol)) == value


# ---------------------------------------------------------------- damaged files
def test_unreadable_files(tmp_path):
    data = CKPT.read_bytes()
    cases = {
        "truncated.ckpt": data[: len(data) // 2],
        "empty.ckpt": b"",
        "garbage.ckpt": os.urandom(4096),
        "text.ckpt": b"not a checkpoint\n",
    }
    for name, content in cases.items():
        path = tmp_path / name
        path.write_bytes(content)
        with pytest.raises(ValueError, match="not a torch zip checkpoint") as info:
            load_dp_checkpoint(path)
        assert str(path) in str(info.value)
    with pytest.raises(ValueError, match="no such checkpoint file"):
        load_dp_checkpoint(tmp_path / "missing.ckpt")


def test_damaged_record_inside_zip(tmp_path):
    data = bytearray(CKPT.read_bytes())
    start = data.find(b"archive/data.pkl") + 64
    data[start:start + 2000] = os.urandom(2000)
    path = tmp_path / "damaged.ckpt"
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=str(path).replace(".", r"\.")):
        load_dp_checkpoint(path)


def _deflated_bomb(path: Path, inflated: int = 64 << 20) -> None:
    """A zip laid out like a torch checkpoint whose ``archive/data.pkl`` is deflated zeros (``inflated`` bytes)."""
    info = zipfile.ZipInfo("archive/data.pkl")
    info.compress_type = zipfile.ZIP_DEFLATED
    with zipfile.ZipFile(path, "w") as archive:
        with archive.open(info, "w") as entry:
            block = bytes(1 << 20)
            for _ in range(inflated >> 20):
                entry.write(block)
        archive.writestr("archive/version", "3\n")


def test_compressed_entries_refused_before_reading(tmp_path, monkeypatch):
    path = tmp_path / "bomb.ckpt"
    _deflated_bomb(path)
    assert path.stat().st_size < 200_000  # 64 MB of zeros deflate to ~65 KB
    opened: list[str] = []
    real_open = zipfile.ZipFile.open

    def spy_open(self, name, *args, **kwargs):
        opened.append(getattr(name, "filename", name))
        return real_open(self, name, *args, **kwargs)

    def no_torch_load(*args, **kwargs):
        raise AssertionError("torch.load was reached")

    monkeypatch.setattr(zipfile.ZipFile, "open", spy_open)
    monkeypatch.setattr(torch, "load", no_torch_load)
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match=r"'archive/data\.pkl' is compressed .*torch\.save writes stored"):
            load_dp_checkpoint(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 4 << 20, peak  # Python-side allocations during the refusal: far below the 64 MB inflated size
    assert opened == []  # refused from the central directory: no entry was read, nothing inflated


def test_compression_in_local_header_refused(tmp_path):
    data = bytearray(CKPT.read_bytes())
    offset = zipfile.ZipFile(CKPT).getinfo("archive/data.pkl").header_offset
    data[offset + 8:offset + 10] = (8).to_bytes(2, "little")  # local header says deflate, central says stored
    path = tmp_path / "local.ckpt"
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="compressed in its local header"):
        load_dp_checkpoint(path)


def test_entry_sizes_capped_by_file_size(tmp_path):
    path = tmp_path / "big.ckpt"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("archive/data.pkl", b"\x80\x02}q\x00.")
    data = bytearray(path.read_bytes())
    central = data.rfind(b"PK\x01\x02")
    for at in (central + 20, central + 24):  # central directory: compressed and uncompressed size
        data[at:at + 4] = (200 << 20).to_bytes(4, "little")
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match=r"claims 209715200 bytes .* in a \d+-byte file"):
        read_dp_checkpoint(path)


def test_overlapping_entries_refused(tmp_path):
    path = tmp_path / "overlap.ckpt"
    payload = b"x" * 4000
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("archive/data.pkl", payload)
    data = bytearray(path.read_bytes())
    start = data.rfind(b"PK\x01\x02")
    end = data.rfind(b"PK\x05\x06")
    record = bytes(data[start:end])
    copies = 3
    eocd = bytearray(data[end:])
    eocd[8:10] = eocd[10:12] = copies.to_bytes(2, "little")  # entries on this disk / in total
    eocd[12:16] = (len(record) * copies).to_bytes(4, "little")  # central directory size
    records = [record] + [record.replace(b"archive/data.pkl", f"archive/data/{i:03d}".encode()) for i in (1, 2)]
    path.write_bytes(bytes(data[:start]) + b"".join(records) + bytes(eocd))  # three entries, one stored payload
    with pytest.raises(ValueError, match="overlapping entries"):
        read_dp_checkpoint(path)


@pytest.mark.filterwarnings("ignore::FutureWarning")
def test_torchscript_archive_refused(tmp_path):
    path = tmp_path / "scripted.ckpt"
    torch.jit.save(torch.jit.trace(nn.Linear(2, 2), torch.zeros(1, 2)), str(path))
    with pytest.raises(ValueError, match="TorchScript"):
        load_dp_checkpoint(path)


def test_not_a_workspace_payload(tmp_path):
    path = tmp_path / "weights.ckpt"
    torch.save({"state_dict": {"w": torch.zeros(2)}}, path)
    with pytest.raises(ValueError, match="not a Diffusion Policy workspace checkpoint"):
        load_dp_checkpoint(path)


# ---------------------------------------------------------------- tensors that do not fit
def _edited_state(raw: dict, edit) -> dict:
    state_dicts = dict(raw["state_dicts"])
    ema = dict(state_dicts["ema_model"])
    edit(ema)
    state_dicts["ema_model"] = ema
    return state_dicts


def test_missing_tensor(tmp_path, raw):
    path = resave(tmp_path, raw, state_dicts=_edited_state(raw, lambda s: s.pop("model.final_conv.1.weight")))
    with pytest.raises(ValueError, match=r"missing \['model\.final_conv\.1\.weight'\]") as info:
        load_dp_checkpoint(path)
    assert str(path) in str(info.value)


def test_missing_normalizer(tmp_path, raw):
    def drop(state):
        for key in [k for k in state if k.startswith("normalizer.params_dict.obs.")]:
            del state[key]

    path = resave(tmp_path, raw, state_dicts=_edited_state(raw, drop))
    with pytest.raises(ValueError, match=r"normalizer\.params_dict\.obs\.scale"):
        load_dp_checkpoint(path)


def test_renamed_tensor(tmp_path, raw):
    def rename(state):
        state["model.final_conv.1.kernel"] = state.pop("model.final_conv.1.weight")

    path = resave(tmp_path, raw, state_dicts=_edited_state(raw, rename))
    with pytest.raises(ValueError, match=r"unexpected \['model\.final_conv\.1\.kernel'\]"):
        load_dp_checkpoint(path)


def test_wrong_shape(tmp_path, raw):
    def reshape(state):
        state["model.final_conv.1.weight"] = torch.zeros(2, 8, 3)

    path = resave(tmp_path, raw, state_dicts=_edited_state(raw, reshape))
    with pytest.raises(ValueError, match=r"'model\.final_conv\.1\.weight' .* shape \(2, 8, 3\), the cfg expects "
                                         r"\(2, 8, 1\)"):
        load_dp_checkpoint(path)


def test_ema_choice(tmp_path, raw):
    state_dicts = {"model": raw["state_dicts"]["model"]}
    path = resave(tmp_path, raw, state_dicts=state_dicts)
    assert load_dp_checkpoint(path).weights == "model"
    with pytest.raises(ValueError, match="state_dicts has no 'ema_model'"):
        load_dp_checkpoint(path, use_ema=True)


# ---------------------------------------------------------------- configurations
@pytest.mark.parametrize("changes, message", [
    ({"policy___target_": "my.module.Policy"}, "unknown policy _target_ 'my.module.Policy'"),
    ({"policy___target_": "diffusion_policy.policy.diffusion_transformer_lowdim_policy."
                          "DiffusionTransformerLowdimPolicy"},
     "the transformer low-dim policy.*not supported; supported: "),
    ({"policy___target_": "diffusion_policy.policy.diffusion_unet_image_policy.DiffusionUnetImagePolicy"},
     r"unsupported DiffusionUnetImagePolicy settings \['action_dim', "),  # a low-dim cfg under the image target
    ({"policy__obs_as_local_cond": True, "policy__obs_as_global_cond": False}, "obs_as_local_cond=True"),
    ({"policy__obs_as_global_cond": False}, "obs_as_global_cond=False"),
    ({"policy__pred_action_steps_only": True}, "pred_action_steps_only=True"),
    ({"policy__noise_scheduler__prediction_type": "sample"}, "prediction_type 'sample'"),
    ({"policy__noise_scheduler___target_": "diffusers.EulerDiscreteScheduler"}, "unsupported noise scheduler"),
    ({"policy__noise_scheduler__timestep_spacing": "trailing"}, r"unsupported noise scheduler settings"),
    ({"policy__eta": 0.5}, r"unsupported policy settings \['eta'\]"),
    ({"policy__model___target_": "my.Unet"}, "unsupported noise network"),
    ({"policy__model__global_cond_dim": 20}, "global_cond_dim=20"),
    ({"policy__horizon": "16"}, "policy.horizon = '16' should be int"),
    ({"policy__model__down_dims": [12, 16]}, "must be divisible by 8"),
    ({"policy__horizon": 15}, "horizon 15 is not divisible by 2"),
    ({"policy__noise_scheduler": "oops"}, "policy.noise_scheduler must be a mapping"),
])
def test_unsupported_configs(tmp_path, raw, changes, message):
    path = resave(tmp_path, raw, cfg=with_cfg(raw, **changes), name="latest.ckpt")
    with pytest.raises(ValueError, match=message) as info:
        load_dp_checkpoint(path)
    assert str(path) in str(info.value)


def test_unresolved_interpolations_as_in_dp_yaml(tmp_path, raw, policy, ref):
    cfg = with_cfg(
        raw,
        policy__horizon="${horizon}",
        policy__n_obs_steps="${n_obs_steps}",
        policy__n_action_steps="${eval:'${n_action_steps}+${n_latency_steps}'}",
        policy__model__input_dim="${eval: ${task.action_dim} if ${obs_as_local_cond} or ${obs_as_global_cond} "
                                 "else ${task.obs_dim} + ${task.action_dim}}",
        policy__model__local_cond_dim="${eval: ${task.obs_dim} if ${obs_as_local_cond} else None}",
        policy__model__global_cond_dim="${eval: ${task.obs_dim}*${n_obs_steps} if ${obs_as_global_cond} else None}",
        policy__obs_dim="${obs_dim}",
        obs_dim="${task.obs_dim}",
        logging__name="${now:%Y.%m.%d}_${name}",  # never needed, never resolved
    )
    loaded = load_dp_checkpoint(resave(tmp_path, raw, cfg=cfg))
    assert (loaded.horizon, loaded.n_obs_steps, loaded.n_action_steps) == (16, 2, 8)
    with torch.no_grad():
        eps = loaded.predict_eps(ref["eps_x"][2], ref["eps_t"][2], loaded.encode({"obs": ref["obs"]}))
    torch.testing.assert_close(eps, ref["eps"][2], **TOL)


def test_unresolved_cfg_written_by_dp(tmp_path, raw, ref):
    """DP's config before OmegaConf.resolve (real omegaconf objects, standard pickle): resolved here, safely."""
    unresolved = read_dp_checkpoint(DATA / "dp_lowdim_tiny_cfg_unresolved.ckpt")["cfg"]
    assert unresolved["policy"]["model"]["input_dim"].startswith("${eval:")
    assert unresolved["policy"]["horizon"] == "${horizon}"
    loaded = load_dp_checkpoint(resave(tmp_path, raw, cfg=unresolved))
    assert (loaded.horizon, loaded.n_obs_steps, loaded.n_action_steps, loaded.action_start) == (16, 2, 8, 1)
    assert loaded.model.config.global_cond_dim == 40 and loaded.num_inference_steps == 100
    with torch.no_grad():
        eps = loaded.predict_eps(ref["eps_x"][3], ref["eps_t"][3], loaded.encode({"obs": ref["obs"]}))
    torch.testing.assert_close(eps, ref["eps"][3], **TOL)


@pytest.mark.parametrize("value, message", [
    ("${eval:'__import__(\"os\").system(\"touch PWNED\")'}", "unsupported Call"),
    ("${eval:'().__class__'}", "unsupported Attribute"),
    ("${oc.env:HOME}", "needs the resolver 'oc.env'"),
    ("${now:%H}", "needs the resolver 'now'"),
    ("${no.such.key}", "refers to a missing key"),
    ("${horizon_a}", "refers to a missing key"),
])
def test_interpolations_never_run_code(tmp_path, raw, value, message):
    cfg = with_cfg(raw, policy__horizon=value)
    cfg["horizon_a"] = "${horizon_b}"
    cfg["horizon_b"] = "${horizon_c}"
    path = resave(tmp_path, raw, cfg=cfg)
    with pytest.raises(ValueError, match=message):
        load_dp_checkpoint(path)
    assert not (Path.cwd() / "PWNED").exists()


def test_interpolation_cycle(tmp_path, raw):
    cfg = with_cfg(raw, policy__horizon="${loop}")
    cfg["loop"] = "${loop}"
    with pytest.raises(ValueError, match="nests too deeply"):
        load_dp_checkpoint(resave(tmp_path, raw, cfg=cfg))


def test_safe_eval():
    assert safe_eval("2 if False or True else 20 + 2") == 2
    assert safe_eval("20*2") == 40 and safe_eval("8+0") == 8 and safe_eval("None") is None
    assert safe_eval("3 - 1 >= 2 and not False") is True
    assert safe_eval("'a' + 'b'") == "ab"
    for bad in ("x", "print(1)", "[].pop", "10**100000", "'a' * 10", "lambda: 1", "{1: 2}"):
        with pytest.raises(ValueError, match="unsupported|cannot parse"):
            safe_eval(bad)


def test_action_indexing_variants(tmp_path, raw):
    no_oa = load_dp_checkpoint(resave(tmp_path, raw, cfg=with_cfg(raw, policy__oa_step_convention=False)))
    assert no_oa.action_start == 2  # DP: start = n_obs_steps without oa_step_convention
    latency = load_dp_checkpoint(resave(tmp_path, raw, cfg=with_cfg(raw, n_latency_steps=1, policy__n_action_steps=9)))
    assert (latency.action_start, latency.n_action_steps) == (2, 8)  # DP's runner drops the latency steps
    default_steps = load_dp_checkpoint(resave(tmp_path, raw, cfg=with_cfg(raw, policy__num_inference_steps=None)))
    assert default_steps.num_inference_steps == 100  # DP: num_train_timesteps


def test_ddim_scheduler_config(tmp_path, raw):
    ddim = {"_target_": "diffusers.schedulers.scheduling_ddim.DDIMScheduler", "num_train_timesteps": 100,
            "beta_start": 0.0001, "beta_end": 0.02, "beta_schedule": "squaredcos_cap_v2", "clip_sample": True,
            "set_alpha_to_one": True, "steps_offset": 0, "prediction_type": "epsilon"}
    loaded = load_dp_checkpoint(resave(tmp_path, raw, cfg=with_cfg(raw, policy__noise_scheduler=ddim,
                                                                   policy__num_inference_steps=8)))
    assert loaded.sampler_defaults() == {"num_inference_steps": 8, "scheduler": "ddim"}
    assert "set_alpha_to_one" not in loaded.scheduler_config
    bad = dict(ddim, steps_offset=1)
    with pytest.raises(ValueError, match="steps_offset=1 is not supported"):
        load_dp_checkpoint(resave(tmp_path, raw, cfg=with_cfg(raw, policy__noise_scheduler=bad)))


def test_native_save(tmp_path, policy, ref):
    """A DP policy saved as a native checkpoint predicts exactly the same noise."""
    native = load_native(policy.save(tmp_path / "native"))
    cond = policy.encode({"obs": ref["obs"]})
    with torch.no_grad():
        torch.testing.assert_close(native.predict_eps(ref["eps_x"][1], ref["eps_t"][1], cond),
                                   policy.predict_eps(ref["eps_x"][1], ref["eps_t"][1], cond), atol=0, rtol=0)
