"""Generate ``tests/data/dp_hybrid_tiny.ckpt.xz`` and its references with the ORIGINAL Diffusion Policy code.

``DiffusionUnetHybridImagePolicy`` (robomimic's ``VisualCore``: ResNet-18 trunk, spatial softmax,
linear; the type of DP's released PushT image checkpoint), made exactly like
``make_dp_image_tiny.py`` makes the CNN image fixture, from DP's ``train_diffusion_unet_hybrid_workspace``
(``obs_encoder_group_norm`` and ``eval_fixed_crop`` true, as in every DP hybrid config). The scratch
environment additionally needs ``pip install --no-deps robomimic==0.2.0`` (what DP pins).

The image sibling of ``make_dp_lowdim_tiny.py`` (same DP commit, same kind of scratch environment:
the DP sources on ``sys.path`` plus hydra-core, omegaconf, einops, dill and zarr; torch / torchvision /
diffusers as fpg-gym's). Nothing of Diffusion Policy is copied here: the script composes DP's own
``train_diffusion_unet_image_workspace`` config with ``task=pusht_image`` (PushT image: ``image``
3 x 96 x 96 + ``agent_pos`` 2, crop 76 x 76, ``random_crop`` true, GroupNorm ResNet-18,
ImageNet normalisation) and a tiny U-Net, instantiates the policy with ``hydra.utils.instantiate``
as DP's workspace does, installs a normaliser built as ``PushTImageDataset.get_normalizer`` builds
it (limits for ``agent_pos`` / ``action`` fitted on random data, DP's ``get_image_range_normalizer``
for the image), runs DP's ``EMAModel`` for three steps and writes the file with DP's
``BaseWorkspace.save_checkpoint``.

Size: the ResNet-18 has 11.2 M parameters and the checkpoint holds it twice (``model`` and
``ema_model``). Before saving, its convolutions from ``layer1`` on are set to *sparse* random
ternary weights (0.5% non-zero, rescaled), its GroupNorm affine parameters to seeded random values;
the U-Net's weights are random on a coarse grid (``std / 4`` steps); the three "training" steps
perturb only the 1-D parameters (norms, biases) and the final convolution, so the EMA weights differ
from the raw ones there and the rest of ``ema_model`` repeats ``model`` (xz preset 9 finds it). The checkpoint,
exactly as DP wrote it, is committed xz-compressed with its SHA-256 in the sidecar.

Usage::

    OMP_NUM_THREADS=1 /work/dp-image-venv/bin/python tests/reference/make_dp_image_tiny.py \
        --dp-src /work/dp_src --dp-commit 5ba07ac6661db573af695b419a7947ecb704690f --out tests/data

References (``dp_image_tiny_reference.npz``), from DP's EMA policy in eval mode:

* ``obs/image`` (uint8, used as ``/ 255``) and ``obs/agent_pos`` ``(B, n_obs_steps, ...)``;
* ``cond``: ``normalizer.normalize(obs)``, ``obs_encoder`` on the first ``n_obs_steps`` steps,
  reshaped to ``(B, -1)`` (what ``predict_action`` feeds as ``global_cond``);
* ``eps_x``, ``eps_t``, ``eps`` = ``policy.model(x, t, global_cond=cond)`` and ``head_input`` (the input
  of ``model.final_conv[1]``);
* ``{ddpm,ddim}_initial_noise``, ``_action_pred``, ``_action``: ``predict_action`` with the
  checkpoint's DDPM scheduler, and with the DDIM scheduler of DP's
  ``train_diffusion_unet_ddim_hybrid_workspace`` (8 steps), all noise from
  ``torch.Generator().manual_seed(seed)`` passed through ``policy.kwargs``.
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import json
import logging
import lzma
import math
import platform
import sys
from pathlib import Path

import numpy as np
import torch

logger = logging.getLogger("make_dp_image_tiny")

OVERRIDES = [
    "task=pusht_image",
    "policy.down_dims=[16,32]",
    "policy.diffusion_step_embed_dim=16",
    "policy.kernel_size=3",
    "policy.n_groups=4",
    "policy.num_inference_steps=10",
    "policy.crop_shape=[84,84]",
    "training.device=cpu",
]
#: a second camera, after agent_pos in shape_meta: sorted (MultiImageObsEncoder) and shape_meta order
#: (robomimic) then differ, and each trunk must see its own camera
SECOND_CAMERA = ["+task.shape_meta.obs.front_image.shape=[3,96,96]", "+task.shape_meta.obs.front_image.type=rgb"]
DDPM_SEED = 1234
DDIM_SEED = 4321
OUTPUT_DIR = "data/outputs/2024.01.01/00.00.00_train_diffusion_unet_hybrid_pusht_image"


def _versions() -> dict[str, str]:
    import diffusers
    import dill
    import hydra
    import omegaconf
    import robomimic
    import torchvision

    return {"python": platform.python_version(), "torch": torch.__version__, "torchvision": torchvision.__version__,
            "diffusers": diffusers.__version__, "omegaconf": omegaconf.__version__, "hydra-core": hydra.__version__,
            "dill": dill.__version__, "numpy": np.__version__, "robomimic": robomimic.__version__}


def _sparsify(encoder: torch.nn.Module, gen: torch.Generator) -> None:
    with torch.no_grad():
        for name, param in encoder.named_parameters():
            # every trunk convolution but the stem (robomimic names them backbone.nets.<i>.*, no "layer")
            if param.ndim == 4 and param.shape[1] != 3 and ".pool." not in name and ".nets.1.nets." not in name:
                fan_in = param.shape[1] * param.shape[2] * param.shape[3]
                levels = torch.randint(0, 400, param.shape, generator=gen)  # 0 -> -1, 399 -> +1, else 0
                ternary = (levels == 399).float() - (levels == 0).float()
                param.copy_(ternary * math.sqrt(2.0 / fan_in) * math.sqrt(200.0))  # E[t^2] = 1/200
        for module in encoder.modules():
            if isinstance(module, torch.nn.GroupNorm):
                module.weight.copy_(1.0 + 0.2 * torch.randn(module.weight.shape, generator=gen))
                module.bias.copy_(0.2 * torch.randn(module.bias.shape, generator=gen))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dp-src", type=Path, required=True)
    parser.add_argument("--dp-commit", required=True)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--second-camera", action="store_true",
                        help="add an rgb input 'front_image' after 'agent_pos' in shape_meta (writes dp_hybrid2_tiny*)")
    args = parser.parse_args()
    overrides = OVERRIDES + (SECOND_CAMERA if args.second_camera else [])
    stem = "dp_hybrid2_tiny" if args.second_camera else "dp_hybrid_tiny"
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    torch.set_num_threads(1)
    sys.path.insert(0, str(args.dp_src.resolve()))

    import hydra
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    OmegaConf.register_new_resolver("eval", eval, replace=True)
    from diffusion_policy.common.normalize_util import get_image_range_normalizer
    from diffusion_policy.model.common.normalizer import LinearNormalizer
    from diffusion_policy.workspace.base_workspace import BaseWorkspace

    config_dir = (args.dp_src / "diffusion_policy" / "config").resolve()
    with initialize_config_dir(config_dir=str(config_dir), version_base=None):
        cfg = compose("train_diffusion_unet_hybrid_workspace", overrides=overrides)
        ddim_cfg = compose("train_diffusion_unet_ddim_hybrid_workspace")
    OmegaConf.resolve(cfg)

    torch.manual_seed(cfg.training.seed)
    np.random.seed(cfg.training.seed)
    policy = hydra.utils.instantiate(cfg.policy)
    gen = torch.Generator().manual_seed(5)
    _sparsify(policy.obs_encoder, gen)
    with torch.no_grad():
        for param in policy.model.parameters():
            param.add_(0.3 * param.std().nan_to_num(0.1) * torch.randn(param.shape, generator=gen))
            step = float(param.std().nan_to_num(0.1).clamp(min=1e-3)) / 4  # a coarse grid: compresses well
            param.copy_(torch.round(param / step) * step)
    ema_policy = copy.deepcopy(policy)

    data_gen = torch.Generator().manual_seed(7)
    n = 64
    agent_pos = 20.0 + 450.0 * torch.rand((n, cfg.horizon, 2), generator=data_gen)
    action = 10.0 + 480.0 * torch.rand((n, cfg.horizon, 2), generator=data_gen)
    normalizer = LinearNormalizer()
    normalizer.fit(data={"action": action, "agent_pos": agent_pos}, last_n_dims=1, mode="limits")
    normalizer["image"] = get_image_range_normalizer()
    if args.second_camera:
        normalizer["front_image"] = get_image_range_normalizer()
    policy.set_normalizer(normalizer)
    ema_policy.set_normalizer(normalizer)

    ema = hydra.utils.instantiate(cfg.ema, model=ema_policy)
    trainable = [p for name, p in policy.named_parameters()  # the head, the U-Net's and the encoder's norms
                 if name.startswith("model.final_conv.")
                 or (p.ndim == 1 and name.startswith(("model.", "obs_encoder.")))]
    for step in range(3):  # "training": perturb the U-Net and the GroupNorms, then DP's EMA update
        with torch.no_grad():
            for param in trainable:
                param.add_(0.05 * torch.randn(param.shape, generator=gen))
        ema.step(policy)
        logger.info("ema step %d: decay %.4f", step, ema.decay)

    workspace = BaseWorkspace(cfg, output_dir=OUTPUT_DIR)
    workspace.include_keys = ("global_step", "epoch")
    workspace.model = policy
    workspace.ema_model = ema_policy
    workspace.optimizer = hydra.utils.instantiate(cfg.optimizer, params=policy.parameters())
    workspace.global_step = 3
    workspace.epoch = 1
    args.out.mkdir(parents=True, exist_ok=True)
    ckpt = args.out / f"{stem}.ckpt"
    workspace.save_checkpoint(path=ckpt, use_thread=False)
    raw = ckpt.read_bytes()
    digest = hashlib.sha256(raw).hexdigest()
    # preset 9: a 64 MB dictionary, so the ema_model copy (45 MB after model's) compresses against it; with
    # two cameras the copy starts 90 MB in: a 128 MB dictionary (decompressing needs about that much memory)
    filters = [{"id": lzma.FILTER_LZMA2, "preset": 9, "dict_size": 128 << 20}] if args.second_camera else None
    (args.out / f"{stem}.ckpt.xz").write_bytes(lzma.compress(raw, preset=None if filters else 9, filters=filters))
    ckpt.unlink()

    ref_policy = ema_policy.eval()
    ref: dict[str, torch.Tensor] = {}
    rgen = torch.Generator().manual_seed(11)
    batch, to = 2, cfg.n_obs_steps
    yy = torch.linspace(0, 1, 96)[:, None]
    xx = torch.linspace(0, 1, 96)[None, :]
    blobs = torch.stack([torch.exp(-((yy - float(torch.rand(1, generator=rgen))) ** 2
                                     + (xx - float(torch.rand(1, generator=rgen))) ** 2) / 0.03)
                         for _ in range(batch * to * 3)]).reshape(batch, to, 3, 96, 96)
    image = (255 * (0.5 * torch.rand((batch, to, 3, 96, 96), generator=rgen) + 0.5 * blobs)).clamp(0, 255)
    image = image.to(torch.uint8)
    obs = {"image": image.float() / 255.0, "agent_pos": agent_pos[:batch, :to] + torch.randn((batch, to, 2),
                                                                                              generator=rgen)}
    if args.second_camera:  # drawn after the first camera's and agent_pos's draws: the default run is unchanged
        front = (255 * torch.rand((batch, to, 3, 96, 96), generator=rgen) ** 2).to(torch.uint8)
        obs["front_image"] = front.float() / 255.0
        ref["obs/front_image"] = front
    with torch.no_grad():
        nobs = ref_policy.normalizer.normalize(obs)
        this = {k: v[:, :to].reshape(-1, *v.shape[2:]) for k, v in nobs.items()}
        cond = ref_policy.obs_encoder(this).reshape(batch, -1)
        eps_x = torch.randn((3, batch, cfg.horizon, 2), generator=rgen)
        eps_t = torch.tensor([[0, 5], [37, 99], [99, 60]])
        heads: list[torch.Tensor] = []
        hook = ref_policy.model.final_conv[1].register_forward_hook(lambda _m, a, _o: heads.append(a[0]))
        eps = torch.stack([ref_policy.model(eps_x[i], eps_t[i], global_cond=cond) for i in range(3)])
        hook.remove()
        ref.update({"obs/image": image, "obs/agent_pos": obs["agent_pos"], "cond": cond, "eps_x": eps_x,
                    "eps_t": eps_t, "eps": eps, "head_input": torch.stack(heads)})

        def run(tag: str, seed: int) -> None:
            ref[f"{tag}_initial_noise"] = torch.randn((batch, cfg.horizon, 2),
                                                      generator=torch.Generator().manual_seed(seed))
            ref_policy.kwargs = {"generator": torch.Generator().manual_seed(seed)}
            result = ref_policy.predict_action(obs)
            ref[f"{tag}_action_pred"] = result["action_pred"]
            ref[f"{tag}_action"] = result["action"]
            ref[f"{tag}_num_inference_steps"] = torch.tensor(ref_policy.num_inference_steps)

        run("ddpm", DDPM_SEED)
        ref_policy.noise_scheduler = hydra.utils.instantiate(ddim_cfg.policy.noise_scheduler)
        ref_policy.num_inference_steps = 8
        run("ddim", DDIM_SEED)
    arrays = {k: v.detach().cpu().numpy() for k, v in ref.items()}
    np.savez_compressed(args.out / f"{stem}_reference.npz", **arrays)
    sidecar = {
        "generator": "tests/reference/make_dp_hybrid_tiny.py",
        "diffusion_policy_repo": "real-stanford/diffusion_policy",
        "diffusion_policy_commit": args.dp_commit,
        "config": "train_diffusion_unet_hybrid_workspace",
        "overrides": overrides,
        "ddim_scheduler_from": "train_diffusion_unet_ddim_hybrid_workspace (8 steps)",
        "seeds": {"ddpm": DDPM_SEED, "ddim": DDIM_SEED},
        "ckpt_sha256": digest,
        "ckpt_bytes": len(raw),
        "versions": _versions(),
        "reference_arrays": {k: list(v.shape) for k, v in arrays.items()},
    }
    (args.out / f"{stem}_reference.json").write_text(json.dumps(sidecar, indent=2) + "\n")
    logger.info("wrote %s", sidecar)


if __name__ == "__main__":
    main()
