"""Generate ``tests/data/dp_lowdim_tiny.ckpt`` and its reference outputs with the ORIGINAL Diffusion Policy code.

Not part of the test suite and not importable without Diffusion Policy: it runs in a separate
environment that has the Diffusion Policy sources (github:real-stanford/diffusion_policy) on
``sys.path`` plus hydra-core, omegaconf, einops, dill and zarr. Nothing of Diffusion Policy is
copied here: the script composes DP's own ``train_diffusion_unet_lowdim_workspace`` config with
hydra (tiny U-Net overrides), instantiates the policy with ``hydra.utils.instantiate`` exactly
as DP's workspace does, fits DP's ``LinearNormalizer`` on random data, runs three DP training
steps (``compute_loss`` + AdamW + DP's ``EMAModel``) so that the EMA weights differ from the
raw ones, and writes the file with DP's ``BaseWorkspace.save_checkpoint``.

Usage::

    python tests/reference/make_dp_lowdim_tiny.py --dp-src /work/dp_src --out tests/data

``dp_lowdim_tiny_cfg_unresolved.ckpt`` holds the same config before ``OmegaConf.resolve`` (DP's
``${eval:...}`` and node interpolations still in it), saved with the standard pickle module.

Reference outputs (``dp_lowdim_tiny_reference.npz``), all from DP's EMA policy in eval mode:

* ``obs`` ``(3, 2, 20)`` and ``cond``: ``normalizer['obs'].normalize(obs)[:, :To].reshape(B, -1)``
  (what ``predict_action`` feeds as ``global_cond``);
* ``eps_x`` ``(4, 3, 16, 2)``, ``eps_t`` ``(4, 3)`` and ``eps``: ``policy.model(x, t, global_cond=cond)``;
* ``ddpm_initial_noise``, ``ddpm_action_pred`` and ``ddpm_action``: ``predict_action`` with DP's
  DDPM scheduler and ``num_inference_steps`` from the config, drawing all noise from
  ``torch.Generator().manual_seed(DDPM_SEED)`` (passed through the policy's ``kwargs`` to
  ``conditional_sample``; its first draw is the initial noise);
* ``ddim_*``: the same with DP's ``train_diffusion_unet_ddim_lowdim_workspace`` noise scheduler
  (``DDIMScheduler``, eta 0) and its ``num_inference_steps`` (8).
"""

from __future__ import annotations

import argparse
import copy
import json
import logging
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch

logger = logging.getLogger("make_dp_lowdim_tiny")

OVERRIDES = [
    "policy.model.down_dims=[8,16]",
    "policy.model.diffusion_step_embed_dim=16",
    "policy.model.kernel_size=5",
    "policy.model.n_groups=4",
    "training.device=cpu",
]
DDPM_SEED = 1234
DDIM_SEED = 4321
OUTPUT_DIR = "data/outputs/2024.01.01/00.00.00_train_diffusion_unet_lowdim_pusht_lowdim"


def _versions() -> dict[str, str]:
    import diffusers
    import dill
    import einops
    import huggingface_hub
    import hydra
    import omegaconf
    import zarr

    return {
        "python": platform.python_version(),
        "torch": torch.__version__,
        "diffusers": diffusers.__version__,
        "omegaconf": omegaconf.__version__,
        "hydra-core": hydra.__version__,
        "dill": dill.__version__,
        "einops": einops.__version__,
        "huggingface_hub": huggingface_hub.__version__,
        "zarr": zarr.__version__,
        "torch_threads": str(torch.get_num_threads()),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dp-src", type=Path, required=True, help="checkout of real-stanford/diffusion_policy")
    parser.add_argument("--dp-commit", default="", help="commit of that checkout (recorded in the sidecar)")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--suffix", default="", help="appended to the reference file names (e.g. _diffusers0111)")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    sys.path.insert(0, str(args.dp_src.resolve()))

    import hydra
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    # DP's train.py registers this resolver before composing; we need it to resolve DP's config
    OmegaConf.register_new_resolver("eval", eval, replace=True)
    from diffusion_policy.model.common.normalizer import LinearNormalizer
    from diffusion_policy.workspace.base_workspace import BaseWorkspace

    config_dir = (args.dp_src / "diffusion_policy" / "config").resolve()
    with initialize_config_dir(config_dir=str(config_dir), version_base=None):
        cfg = compose("train_diffusion_unet_lowdim_workspace", overrides=OVERRIDES)
        ddim_cfg = compose("train_diffusion_unet_ddim_lowdim_workspace")
    unresolved_cfg = copy.deepcopy(cfg)  # as the workspace's own __main__ would save it
    OmegaConf.resolve(cfg)  # as DP's train.py does before building the workspace

    torch.manual_seed(cfg.training.seed)
    np.random.seed(cfg.training.seed)
    policy = hydra.utils.instantiate(cfg.policy)
    ema_policy = copy.deepcopy(policy)
    optimizer = hydra.utils.instantiate(cfg.optimizer, params=policy.parameters())

    # a normaliser fitted like PushTLowdimDataset.get_normalizer, on random data (one constant obs dim)
    data_gen = torch.Generator().manual_seed(7)
    n, horizon = 64, cfg.horizon
    lo = torch.linspace(-50.0, 100.0, cfg.obs_dim)
    span = torch.linspace(10.0, 500.0, cfg.obs_dim)
    obs_data = lo + span * torch.rand((n, horizon, cfg.obs_dim), generator=data_gen)
    obs_data[..., 5] = 3.0
    action_data = 30.0 + 450.0 * torch.rand((n, horizon, cfg.action_dim), generator=data_gen)
    normalizer = LinearNormalizer()
    normalizer.fit(data={"obs": obs_data, "action": action_data}, last_n_dims=1, mode="limits")
    policy.set_normalizer(normalizer)
    ema_policy.set_normalizer(normalizer)

    ema = hydra.utils.instantiate(cfg.ema, model=ema_policy)
    for step in range(3):
        idx = torch.randint(0, n, (16,), generator=data_gen)
        loss = policy.compute_loss({"obs": obs_data[idx], "action": action_data[idx]})
        loss.backward()
        optimizer.step()
        optimizer.zero_grad()
        ema.step(policy)
        logger.info("train step %d: loss %.4f, ema decay %.4f", step, loss.item(), ema.decay)

    workspace = BaseWorkspace(cfg, output_dir=OUTPUT_DIR)
    workspace.include_keys = ("global_step", "epoch")  # as TrainDiffusionUnetLowdimWorkspace
    workspace.model = policy
    workspace.ema_model = ema_policy
    workspace.optimizer = optimizer
    workspace.global_step = 3
    workspace.epoch = 1
    args.out.mkdir(parents=True, exist_ok=True)
    ckpt_path = args.out / "dp_lowdim_tiny.ckpt"
    workspace.save_checkpoint(path=ckpt_path, use_thread=False)
    logger.info("wrote %s (%d bytes)", ckpt_path, ckpt_path.stat().st_size)
    # the same config unresolved (${eval:...} and node interpolations), standard pickle, no tensors
    cfg_path = args.out / "dp_lowdim_tiny_cfg_unresolved.ckpt"
    torch.save({"cfg": unresolved_cfg, "state_dicts": {}, "pickles": {}}, cfg_path)

    # ---- reference outputs of DP's EMA policy
    ref_policy = ema_policy.eval()
    ref: dict[str, np.ndarray] = {}
    ref_gen = torch.Generator().manual_seed(11)
    batch = 3
    obs = obs_data[:batch, : cfg.n_obs_steps].clone()
    obs += torch.randn(obs.shape, generator=ref_gen)
    with torch.no_grad():
        nobs = ref_policy.normalizer["obs"].normalize(obs)
        cond = nobs[:, : cfg.n_obs_steps].reshape(batch, -1)
        eps_x = torch.randn((4, batch, horizon, cfg.action_dim), generator=ref_gen)
        eps_t = torch.tensor([[0, 0, 0], [99, 50, 1], [37, 63, 12], [99, 99, 99]])
        eps = torch.stack([ref_policy.model(eps_x[i], eps_t[i], global_cond=cond) for i in range(4)])
        ref.update(obs=obs, cond=cond, eps_x=eps_x, eps_t=eps_t, eps=eps)

        def run(tag: str, seed: int) -> None:
            shape = (batch, horizon, cfg.action_dim)
            ref[f"{tag}_initial_noise"] = torch.randn(shape, generator=torch.Generator().manual_seed(seed))
            ref_policy.kwargs = {"generator": torch.Generator().manual_seed(seed)}
            result = ref_policy.predict_action({"obs": obs})
            ref[f"{tag}_action_pred"] = result["action_pred"]
            ref[f"{tag}_action"] = result["action"]
            ref[f"{tag}_num_inference_steps"] = torch.tensor(ref_policy.num_inference_steps)

        run("ddpm", DDPM_SEED)
        ddpm_scheduler = ref_policy.noise_scheduler
        ref_policy.noise_scheduler = hydra.utils.instantiate(ddim_cfg.policy.noise_scheduler)
        ref_policy.num_inference_steps = ddim_cfg.policy.num_inference_steps
        run("ddim", DDIM_SEED)
        ref_policy.noise_scheduler = ddpm_scheduler
        ref_policy.kwargs = {}
    arrays = {k: v.detach().cpu().numpy() if isinstance(v, torch.Tensor) else v for k, v in ref.items()}
    np.savez(args.out / f"dp_lowdim_tiny_reference{args.suffix}.npz", **arrays)

    commit = args.dp_commit
    if not commit:
        try:
            commit = subprocess.run(["git", "-C", str(args.dp_src), "rev-parse", "HEAD"], check=True,
                                    capture_output=True, text=True).stdout.strip()
        except (OSError, subprocess.CalledProcessError):
            commit = "unknown"
    sidecar = {
        "generator": "tests/reference/make_dp_lowdim_tiny.py",
        "command": "python tests/reference/make_dp_lowdim_tiny.py --dp-src DP_SRC "
                   f"--dp-commit {commit} --out tests/data" + (f" --suffix {args.suffix}" if args.suffix else ""),
        "environment": "a venv with torch, diffusers, numpy (as fpg-gym's) plus omegaconf, hydra-core, einops, "
                       "dill and zarr; DP_SRC = the DP sources at that commit (never committed here)",
        "diffusion_policy_repo": "real-stanford/diffusion_policy",
        "diffusion_policy_commit": commit,
        "config": "train_diffusion_unet_lowdim_workspace",
        "overrides": OVERRIDES,
        "ddim_scheduler_from": "train_diffusion_unet_ddim_lowdim_workspace",
        "seeds": {"ddpm": DDPM_SEED, "ddim": DDIM_SEED, "training": int(cfg.training.seed)},
        "versions": _versions(),
        "reference_arrays": {k: list(v.shape) for k, v in arrays.items()},
    }
    (args.out / f"dp_lowdim_tiny_reference{args.suffix}.json").write_text(json.dumps(sidecar, indent=2) + "\n")
    logger.info("wrote reference outputs to %s", args.out)


if __name__ == "__main__":
    main()
