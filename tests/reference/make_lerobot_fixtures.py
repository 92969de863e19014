"""Generate ``tests/data/lerobot_*`` with LeRobot's OWN code (its ``DiffusionPolicy`` and processors).

Not part of the test suite and not importable without LeRobot: it runs in a separate virtual
environment that has ``lerobot`` installed (fpg-gym never depends on it). Nothing of LeRobot is
copied here: the script builds two small random-weight ``DiffusionPolicy`` models from LeRobot's
``DiffusionConfig``, builds their pre/post-processors with LeRobot's
``make_diffusion_pre_post_processors`` and non-trivial dataset statistics, saves all of it with
LeRobot's own ``save_pretrained`` methods, reloads it with LeRobot's ``from_pretrained`` and records
what the reloaded policy computes.

Usage (see ``docs/checkpoints_lerobot.md`` for how the environment was made)::

    OMP_NUM_THREADS=1 /work/lerobot-venv/bin/python tests/reference/make_lerobot_fixtures.py --out tests/data

Variants:

* ``lerobot_state``: ``observation.state`` (4) + ``observation.environment_state`` (6), no camera
  (LeRobot's state-only recipe, e.g. PushT keypoints); STATE min/max, ENV mean/std, ACTION min/max;
  ``n_obs_steps`` 3, FiLM scale modulation, DDPM with 10 inference steps.
* ``lerobot_image``: ``observation.state`` (3) + two cameras (3 x 95 x 73) through one shared
  ResNet-18 encoder (``pretrained_backbone_weights=None``, ``use_group_norm=True``), centre crop to
  84 x 60 (odd margins: tests torchvision's rounding), spatial softmax with 4 keypoints over a 3 x 2
  feature map; VISUAL mean/std, STATE min/max, ACTION quantiles (q01/q99); ``n_obs_steps`` 2, FiLM
  bias only, DDIM (linear betas, ``clip_sample_range`` 1.5) with 8 inference steps.

* ``state_ddim`` (the 0.5.x / 0.6.x fixtures ``lerobot05_state_ddim``, ``lerobot06_state_ddim``): the
  state variant with DDIM (linear betas, ``clip_sample_range`` 1.2, 7 steps).
* ``image_sep_gn`` (``lerobot05_image_sep_gn``): the image variant with
  ``use_separate_rgb_encoder_per_camera=True`` (weights ``diffusion.rgb_encoder.<i>.*``), GroupNorm.
* ``image_sep_bn`` (``lerobot06_image_sep_bn``): per-camera encoders with BatchNorm
  (``use_group_norm=False``; running statistics perturbed), ``crop_shape=None`` (3 keypoints over the
  3 x 3 map of the full 95 x 73 image), ``pretrained_backbone_weights="ResNet18_Weights.IMAGENET1K_V1"``
  (see ``_fake_pretrained_resnet18``).

* ``pusht_state`` / ``pusht_image`` (``lerobot06_pusht_state``, ``lerobot06_pusht_image``): PushT's shapes, so that
  ``fpg-gym eval pusht`` runs them on ``fpg/PushT-v0``: ``observation.state`` (2) + ``observation.environment_state``
  (16); ``observation.image`` (3 x 96 x 96, one shared encoder, crop 84 x 84, sparse ternary trunk) +
  ``observation.state`` (2), action (2), with PushT-range statistics.

``--prefix`` names the folders (``lerobot`` for 0.4.4's, ``lerobot05``, ``lerobot06``); how the 0.5.1 /
0.6.1 environments were made (``--no-deps``, a Python 3.11 syntax shim kept outside the repository):
``tests/reference/README.md``. Every reference also records ``head_input``: the input of the U-Net's
final 1x1 convolution (``unet.final_conv[1]``) during the eps evaluations.

Weights: LeRobot's own initialisation, then every GroupNorm affine parameter and every U-Net
tensor is perturbed with seeded noise (the defaults 1 / 0 would hide mapping mistakes). The
ResNet-18 backbone has 11.2 M parameters (45 MB as float32), too big to commit as is; its
convolutions from ``layer2`` on are therefore replaced by *dense random ternary* weights
``s * {-1, 0, +1}`` (probabilities 1/4, 1/2, 1/4; ``s`` the tensor's kaiming std), and
``model.safetensors`` (the exact bytes LeRobot's ``save_pretrained`` wrote) is committed
xz-compressed as ``model.safetensors.xz`` with its SHA-256 in the metadata. The stem and ``layer1``
keep full float32 random weights. The per-camera variants (two trunks) use *sparse* ternary weights
from ``layer1`` on (2% non-zero, rescaled) and are xz-compressed at preset 6, about 1.5 MB each.
Every weight is still used and random; the loader sees the same
float32 file LeRobot wrote.

Reference outputs (``lerobot_<variant>_reference.npz``), all from the reloaded LeRobot policy in
eval mode, float32 on CPU:

* the raw observations (images as uint8, converted with ``/ 255`` before use);
* ``cond``: LeRobot's preprocessor (normalisation) then ``DiffusionModel._prepare_global_conditioning``
  (cameras stacked as ``select_action`` does);
* ``eps_x`` ``(S, B, H, A)``, ``eps_t`` ``(S, B)`` and ``eps``: ``diffusion.unet(x, t, global_cond=cond)``;
* ``initial_noise``, ``chunk`` (normalised, full horizon) and ``chunk_env`` (LeRobot's postprocessor
  applied): ``DiffusionModel.conditional_sample(B, cond, generator=Generator().manual_seed(SEED),
  noise=initial_noise)``; ``action``: ``generate_actions(batch, noise=initial_noise)`` after
  ``torch.manual_seed(SEED)`` (the executed ``n_action_steps`` slice), postprocessed.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import lzma
import math
import platform
import re
import shutil
from importlib import metadata
from pathlib import Path

import numpy as np
import torch
from lerobot.configs.types import FeatureType, NormalizationMode, PolicyFeature
from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig
from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy
from lerobot.policies.diffusion.processor_diffusion import make_diffusion_pre_post_processors
from lerobot.processor import PolicyProcessorPipeline
from lerobot.processor.converters import policy_action_to_transition, transition_to_policy_action
from torch import nn

logger = logging.getLogger("make_lerobot_fixtures")

BATCH = 2
EPS_STEPS = (0, 37, 99)


def _versions() -> dict[str, str]:
    names = ("lerobot", "torch", "torchvision", "diffusers", "safetensors", "numpy", "draccus")
    return {**{n: metadata.version(n) for n in names}, "python": platform.python_version()}


def _state_variant() -> tuple[DiffusionConfig, dict]:
    config = DiffusionConfig(
        input_features={
            "observation.state": PolicyFeature(type=FeatureType.STATE, shape=(4,)),
            "observation.environment_state": PolicyFeature(type=FeatureType.ENV, shape=(6,)),
        },
        output_features={"action": PolicyFeature(type=FeatureType.ACTION, shape=(2,))},
        normalization_mapping={
            "STATE": NormalizationMode.MIN_MAX,
            "ENV": NormalizationMode.MEAN_STD,
            "ACTION": NormalizationMode.MIN_MAX,
        },
        n_obs_steps=3, horizon=16, n_action_steps=8,
        down_dims=(16, 32), kernel_size=5, n_groups=4, diffusion_step_embed_dim=16,
        use_film_scale_modulation=True,
        noise_scheduler_type="DDPM", num_train_timesteps=100, beta_schedule="squaredcos_cap_v2",
        clip_sample=True, clip_sample_range=1.0, num_inference_steps=10,
        device="cpu", push_to_hub=False,
    )
    stats = {
        "observation.state": {"min": torch.tensor([-1.0, 0.0, 2.0, -5.0]), "max": torch.tensor([1.0, 3.0, 2.5, 5.0]),
                              "mean": torch.zeros(4), "std": torch.ones(4)},
        "observation.environment_state": {"mean": torch.tensor([0.5, -1.0, 2.0, 0.0, 10.0, -3.0]),
                                          "std": torch.tensor([0.2, 1.5, 0.7, 3.0, 4.0, 0.05]),
                                          "min": -torch.ones(6), "max": torch.ones(6)},
        "action": {"min": torch.tensor([10.0, -200.0]), "max": torch.tensor([500.0, 40.0]),
                   "mean": torch.zeros(2), "std": torch.ones(2)},
    }
    return config, stats


def _image_variant() -> tuple[DiffusionConfig, dict]:
    config = DiffusionConfig(
        input_features={
            "observation.state": PolicyFeature(type=FeatureType.STATE, shape=(3,)),
            "observation.images.front": PolicyFeature(type=FeatureType.VISUAL, shape=(3, 95, 73)),
            "observation.images.wrist": PolicyFeature(type=FeatureType.VISUAL, shape=(3, 95, 73)),
        },
        output_features={"action": PolicyFeature(type=FeatureType.ACTION, shape=(3,))},
        normalization_mapping={
            "VISUAL": NormalizationMode.MEAN_STD,
            "STATE": NormalizationMode.MIN_MAX,
            "ACTION": NormalizationMode.QUANTILES,
        },
        n_obs_steps=2, horizon=16, n_action_steps=6,
        vision_backbone="resnet18", pretrained_backbone_weights=None, use_group_norm=True,
        crop_shape=(84, 60), crop_is_random=True, spatial_softmax_num_keypoints=4,
        use_separate_rgb_encoder_per_camera=False,
        down_dims=(16, 32, 32), kernel_size=3, n_groups=8, diffusion_step_embed_dim=32,
        use_film_scale_modulation=False,
        noise_scheduler_type="DDIM", num_train_timesteps=50, beta_schedule="linear", beta_start=0.0002,
        beta_end=0.03, clip_sample=True, clip_sample_range=1.5, num_inference_steps=8,
        device="cpu", push_to_hub=False,
    )
    image_stats = {"mean": torch.tensor([0.45, 0.5, 0.4]).reshape(3, 1, 1),
                   "std": torch.tensor([0.22, 0.25, 0.3]).reshape(3, 1, 1),
                   "min": torch.zeros(3, 1, 1), "max": torch.ones(3, 1, 1)}
    stats = {
        "observation.state": {"min": torch.tensor([-0.5, 1.0, -20.0]), "max": torch.tensor([0.5, 4.0, 60.0]),
                              "mean": torch.zeros(3), "std": torch.ones(3)},
        "observation.images.front": image_stats,
        "observation.images.wrist": {k: v * 1.1 if k in ("mean", "std") else v for k, v in image_stats.items()},
        "action": {"q01": torch.tensor([-3.0, 0.2, 100.0]), "q99": torch.tensor([3.0, 0.9, 300.0]),
                   "min": torch.tensor([-4.0, 0.0, 50.0]), "max": torch.tensor([4.0, 1.0, 350.0]),
                   "mean": torch.zeros(3), "std": torch.ones(3)},
    }
    return config, stats


def _ddim_state_variant() -> tuple[DiffusionConfig, dict]:
    """The state variant with a DDIM scheduler (the 0.5.x / 0.6.x fixtures)."""
    config, stats = _state_variant()
    config.noise_scheduler_type = "DDIM"
    config.beta_schedule = "linear"
    config.beta_start, config.beta_end = 0.0003, 0.025
    config.clip_sample_range = 1.2
    config.num_inference_steps = 7
    return config, stats


def _image_separate_variant(group_norm: bool, crop: tuple[int, int] | None, pretrained: str | None):
    """Two cameras, one ResNet-18 encoder per camera (``use_separate_rgb_encoder_per_camera``)."""
    def make() -> tuple[DiffusionConfig, dict]:
        config, stats = _image_variant()
        config.use_separate_rgb_encoder_per_camera = True
        config.use_group_norm = group_norm
        config.pretrained_backbone_weights = pretrained
        config.crop_shape = crop
        if crop is None:  # 95 x 73 -> a 3 x 3 layer4 map
            config.spatial_softmax_num_keypoints = 3
        return config, stats
    return make


def _pusht_state_variant() -> tuple[DiffusionConfig, dict]:
    """PushT-shaped, state only: what ``fpg/PushT-v0`` gives with ``obs_type="environment_state_agent_pos"``."""
    config, _ = _state_variant()
    config.input_features = {
        "observation.state": PolicyFeature(type=FeatureType.STATE, shape=(2,)),
        "observation.environment_state": PolicyFeature(type=FeatureType.ENV, shape=(16,)),
    }
    config.n_obs_steps = 2
    stats = {
        "observation.state": {"min": torch.tensor([13.0, 32.0]), "max": torch.tensor([496.0, 510.0]),
                              "mean": torch.full((2,), 256.0), "std": torch.full((2,), 100.0)},
        "observation.environment_state": {"min": torch.full((16,), 40.0), "max": torch.full((16,), 470.0),
                                          "mean": torch.full((16,), 256.0), "std": torch.full((16,), 90.0)},
        "action": {"min": torch.tensor([12.0, 25.0]), "max": torch.tensor([511.0, 511.0]),
                   "mean": torch.full((2,), 256.0), "std": torch.full((2,), 100.0)},
    }
    return config, stats


def _pusht_image_variant() -> tuple[DiffusionConfig, dict]:
    """PushT-shaped, one camera: ``observation.image`` (3 x 96 x 96) + ``observation.state`` (2), LeRobot's
    PushT recipe (``lerobot/diffusion_pusht``: crop 84 x 84, VISUAL mean/std, STATE / ACTION min/max), small."""
    config, _ = _image_variant()
    config.input_features = {
        "observation.image": PolicyFeature(type=FeatureType.VISUAL, shape=(3, 96, 96)),
        "observation.state": PolicyFeature(type=FeatureType.STATE, shape=(2,)),
    }
    config.output_features = {"action": PolicyFeature(type=FeatureType.ACTION, shape=(2,))}
    config.normalization_mapping = {"VISUAL": NormalizationMode.MEAN_STD, "STATE": NormalizationMode.MIN_MAX,
                                    "ACTION": NormalizationMode.MIN_MAX}
    config.crop_shape = (84, 84)
    config.n_action_steps = 8
    stats = {
        "observation.image": {"mean": torch.tensor([0.485, 0.456, 0.406]).reshape(3, 1, 1),
                              "std": torch.tensor([0.229, 0.224, 0.225]).reshape(3, 1, 1),
                              "min": torch.zeros(3, 1, 1), "max": torch.ones(3, 1, 1)},
        "observation.state": {"min": torch.tensor([13.0, 32.0]), "max": torch.tensor([496.0, 510.0]),
                              "mean": torch.full((2,), 256.0), "std": torch.full((2,), 100.0)},
        "action": {"min": torch.tensor([12.0, 25.0]), "max": torch.tensor([511.0, 511.0]),
                   "mean": torch.full((2,), 256.0), "std": torch.full((2,), 100.0)},
    }
    return config, stats


VARIANTS = {
    "state": _state_variant,
    "image": _image_variant,
    "state_ddim": _ddim_state_variant,
    # per-camera GroupNorm encoders with the odd-margin centre crop
    "image_sep_gn": _image_separate_variant(True, (84, 60), None),
    # per-camera BatchNorm encoders (eval: running statistics), crop_shape null, pretrained_backbone_weights set
    "image_sep_bn": _image_separate_variant(False, None, "ResNet18_Weights.IMAGENET1K_V1"),
    # PushT-shaped (``lerobot06_pusht_*``): run on fpg/PushT-v0 by ``eval pusht`` and the tutorial
    "pusht_state": _pusht_state_variant,
    "pusht_image": _pusht_image_variant,
}
#: variants whose ResNet-18 convolutions from layer1 on are *sparse* ternary (2% non-zero; see the docstring)
SPARSE_VARIANTS = ("image_sep_gn", "image_sep_bn", "pusht_image")


def _perturb(policy: DiffusionPolicy, seed: int, sparse: bool = False) -> None:
    """Seeded non-trivial weights (see the module docstring)."""
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for module in policy.modules():
            if isinstance(module, nn.GroupNorm) and module.affine:
                module.weight.copy_(1.0 + 0.2 * torch.randn(module.weight.shape, generator=gen))
                module.bias.copy_(0.2 * torch.randn(module.bias.shape, generator=gen))
            if isinstance(module, nn.BatchNorm2d):  # eval uses the running statistics: make them non-trivial
                module.weight.copy_(1.0 + 0.2 * torch.randn(module.weight.shape, generator=gen))
                module.bias.copy_(0.2 * torch.randn(module.bias.shape, generator=gen))
                module.running_mean.copy_(0.3 * torch.randn(module.running_mean.shape, generator=gen))
                module.running_var.copy_(0.5 + torch.rand(module.running_var.shape, generator=gen))
                module.num_batches_tracked.fill_(1000)
        for name, param in policy.named_parameters():
            if ".unet." in name or re.search(r"\.rgb_encoder\.(\d+\.)?(out|pool)\.", name):
                if param.ndim == 1 and "block.1" in name:
                    continue  # GroupNorm, done above
                param.add_(0.3 * param.std().nan_to_num(0.1) * torch.randn(param.shape, generator=gen))
            elif sparse and ".backbone." in name and param.ndim == 4 and ".backbone.0." not in name:
                fan_in = param.shape[1] * param.shape[2] * param.shape[3]
                levels = torch.randint(0, 100, param.shape, generator=gen)  # 0 -> -1, 99 -> +1, else 0
                ternary = (levels == 99).float() - (levels == 0).float()
                param.copy_(ternary * math.sqrt(2.0 / fan_in) * math.sqrt(50.0))  # E[t^2] = 1/50
            elif ".backbone." in name and param.ndim == 4 and not name.startswith(("diffusion.rgb_encoder.backbone.0.",
                                                                                   "diffusion.rgb_encoder.backbone.4.")):
                fan_in = param.shape[1] * param.shape[2] * param.shape[3]
                levels = torch.randint(0, 4, param.shape, generator=gen)  # 0 -> -1, 1,2 -> 0, 3 -> +1
                ternary = (levels == 3).float() - (levels == 0).float()
                param.copy_(ternary * math.sqrt(2.0 / fan_in) * math.sqrt(2.0))  # E[t^2] = 1/2


def _observations(config: DiffusionConfig, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    obs: dict[str, np.ndarray] = {}
    for key, feature in config.input_features.items():
        shape = (BATCH, config.n_obs_steps, *feature.shape)
        if feature.type is FeatureType.VISUAL:
            # smooth-ish images so the spatial softmax sees structure, stored as uint8
            base = rng.uniform(0, 255, size=shape)
            yy = np.linspace(0, 1, feature.shape[1])[:, None]
            xx = np.linspace(0, 1, feature.shape[2])[None, :]
            blob = 255 * np.exp(-((yy - rng.uniform()) ** 2 + (xx - rng.uniform()) ** 2) / 0.05)
            obs[key] = np.clip(0.5 * base + 0.5 * blob, 0, 255).astype(np.uint8)
        else:
            obs[key] = rng.normal(size=shape).astype(np.float32) * 2.0
    return obs


def _as_tensors(obs: dict[str, np.ndarray]) -> dict[str, torch.Tensor]:
    return {k: torch.from_numpy(v).float() / 255.0 if v.dtype == np.uint8 else torch.from_numpy(v)
            for k, v in obs.items()}


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _fake_pretrained_resnet18() -> None:
    """Put a seeded random ``resnet18-f37072fd.pth`` in torch hub's cache (this machine has no internet).

    ``pretrained_backbone_weights`` only decides how LeRobot *initialises* the trunk (torchvision loads
    this file); the weights that count are the ones ``save_pretrained`` writes to ``model.safetensors``.
    Set ``TORCH_HOME`` to a scratch folder before running, so no real cache is touched.
    """
    import os

    import torchvision

    if not os.environ.get("TORCH_HOME") or Path(os.environ["TORCH_HOME"]).resolve() == Path.home() / ".cache/torch":
        raise SystemExit("set TORCH_HOME to a scratch folder for the pretrained_backbone_weights variant")
    target = Path(os.environ["TORCH_HOME"]) / "hub" / "checkpoints" / "resnet18-f37072fd.pth"
    target.parent.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(7)
    torch.save(torchvision.models.resnet18().state_dict(), target)


def make_variant(name: str, out: Path, seed: int, prefix: str = "lerobot") -> None:
    config, stats = VARIANTS[name]()
    if config.pretrained_backbone_weights:
        _fake_pretrained_resnet18()
    torch.manual_seed(seed)
    policy = DiffusionPolicy(config)
    _perturb(policy, seed + 1, sparse=name in SPARSE_VARIANTS)
    preprocessor, postprocessor = make_diffusion_pre_post_processors(config, stats)
    folder = out / f"{prefix}_{name}"
    if folder.exists():
        shutil.rmtree(folder)
    policy.save_pretrained(folder)
    preprocessor.save_pretrained(folder)
    postprocessor.save_pretrained(folder)

    # reload everything with LeRobot's own loaders: the references come from what is on disk
    policy = DiffusionPolicy.from_pretrained(folder, strict=True)
    policy.eval()
    preprocessor = PolicyProcessorPipeline.from_pretrained(folder, config_filename="policy_preprocessor.json")
    postprocessor = PolicyProcessorPipeline.from_pretrained(
        folder, config_filename="policy_postprocessor.json",
        to_transition=policy_action_to_transition, to_output=transition_to_policy_action,
    )
    model = policy.diffusion
    raw = _observations(config, seed + 2)
    with torch.no_grad():
        batch = preprocessor(_as_tensors(raw))
        if config.image_features:
            batch["observation.images"] = torch.stack([batch[k] for k in config.image_features], dim=-4)
        cond = model._prepare_global_conditioning(batch)
        gen = torch.Generator().manual_seed(seed + 3)
        horizon, adim = config.horizon, config.action_feature.shape[0]
        eps_x = torch.randn((len(EPS_STEPS), BATCH, horizon, adim), generator=gen)
        eps_t = torch.tensor([[t, max(t - 5, 0)] for t in EPS_STEPS], dtype=torch.long)
        eps_t = eps_t.clamp(max=config.num_train_timesteps - 1)
        head_inputs: list[torch.Tensor] = []
        hook = model.unet.final_conv[1].register_forward_hook(lambda _m, args, _o: head_inputs.append(args[0]))
        eps = torch.stack([model.unet(eps_x[i], eps_t[i], global_cond=cond) for i in range(len(EPS_STEPS))])
        hook.remove()
        head_input = torch.stack(head_inputs)  # (S, B, C, H): the input of the final 1x1 convolution
        initial_noise = torch.randn((BATCH, horizon, adim), generator=gen)
        sample_seed = seed + 4
        chunk = model.conditional_sample(BATCH, global_cond=cond, generator=torch.Generator().manual_seed(sample_seed),
                                         noise=initial_noise.clone())
        chunk_env = postprocessor(chunk)
        torch.manual_seed(sample_seed)  # generate_actions draws the DDPM step noise from the global generator
        action = model.generate_actions(batch, noise=initial_noise.clone())
        action_env = postprocessor(action)
    start = config.n_obs_steps - 1
    if not torch.equal(action, chunk[:, start:start + config.n_action_steps]):
        raise RuntimeError("generate_actions and conditional_sample disagree")
    logger.info("%s: cond %s, |chunk| %.3f", name, tuple(cond.shape), float(chunk.abs().max()))

    arrays = {f"obs/{k}": v for k, v in raw.items()}
    arrays.update(cond=cond.numpy(), eps_x=eps_x.numpy(), eps_t=eps_t.numpy(), eps=eps.numpy(),
                  head_input=head_input.numpy(),
                  initial_noise=initial_noise.numpy(), chunk=chunk.numpy(), chunk_env=chunk_env.numpy(),
                  action=action_env.numpy())
    np.savez_compressed(out / f"{prefix}_{name}_reference.npz", **arrays)

    weights = folder / "model.safetensors"
    meta = {
        "generator": "tests/reference/make_lerobot_fixtures.py",
        "variant": name,
        "config": {k: getattr(config, k) for k in ("use_separate_rgb_encoder_per_camera", "use_group_norm",
                                                   "crop_shape", "pretrained_backbone_weights",
                                                   "noise_scheduler_type")},
        "versions": _versions(),
        "seed": seed,
        "sample_seed": sample_seed,
        "num_parameters": sum(p.numel() for p in policy.parameters()),
        "model_safetensors_sha256": _sha256(weights),
        "model_safetensors_bytes": weights.stat().st_size,
        "files": sorted(p.name for p in folder.iterdir()),
    }
    if weights.stat().st_size > 2_000_000:
        compressed = folder / "model.safetensors.xz"
        preset = 6 if name.endswith(SPARSE_VARIANTS) else 9 | lzma.PRESET_EXTREME  # 6: minutes faster, same size
        compressed.write_bytes(lzma.compress(weights.read_bytes(), preset=preset))
        weights.unlink()
        meta["compressed"] = "model.safetensors.xz"
        meta["compressed_bytes"] = compressed.stat().st_size
    (out / f"{prefix}_{name}_reference.json").write_text(json.dumps(meta, indent=2) + "\n")
    logger.info("%s: wrote %s (%s)", name, folder, meta)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "data")
    parser.add_argument("--variants", nargs="*", default=list(VARIANTS))
    parser.add_argument("--seed", type=int, default=20240)
    parser.add_argument("--prefix", default="lerobot",
                        help="folder prefix: lerobot (0.4.4's fixtures), lerobot05, lerobot06, ...")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    torch.set_num_threads(1)
    for index, name in enumerate(args.variants):
        make_variant(name, args.out, args.seed + 100 * index, args.prefix)


if __name__ == "__main__":
    main()
