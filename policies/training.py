"""Training native diffusion policies: epsilon-prediction DDPM loss, EMA, resumable.

:func:`train_policy` is generic over a batch function; each task wires it to its data
(``fpg_gym.tasks.<task>.train``).

A run folder holds the EMA policy as a native checkpoint (``config.json`` +
``model.safetensors``, what ``load_policy`` reads) and ``trainer_state.pt`` (raw
weights, optimizer state, step, loss history; loaded with ``weights_only=True``)
so ``--resume`` continues where it stopped.
"""

from __future__ import annotations

import copy
import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from fpg_gym.policies.adapter import ObsHistory
from fpg_gym.policies.native import NativePolicy

logger = logging.getLogger(__name__)

BatchFn = Callable[[torch.Generator], tuple[ObsHistory, torch.Tensor]]


@dataclass
class TrainConfig:
    steps: int = 8000
    batch_size: int = 64
    lr: float = 1e-3
    weight_decay: float = 1e-6
    warmup_steps: int = 200
    ema_decay: float = 0.999
    seed: int = 0
    log_every: int = 100
    save_every: int = 1000


def ema_update(ema: torch.nn.Module, policy: torch.nn.Module, step: int, max_decay: float) -> None:
    """One EMA step of ``ema`` towards ``policy`` (decay warmed up as ``min(max_decay, (1 + step) / (10 + step))``);
    buffers are copied."""
    decay = min(max_decay, (1 + step) / (10 + step))
    with torch.no_grad():
        for p_ema, p in zip(ema.parameters(), policy.parameters(), strict=True):
            p_ema.lerp_(p, 1 - decay)
        for b_ema, b in zip(ema.buffers(), policy.buffers(), strict=True):
            b_ema.copy_(b)


def _lr_factor(step: int, cfg: TrainConfig) -> float:
    if step < cfg.warmup_steps:
        return (step + 1) / cfg.warmup_steps
    progress = (step - cfg.warmup_steps) / max(1, cfg.steps - cfg.warmup_steps)
    return 0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * min(progress, 1.0)))


def diffusion_loss(policy: NativePolicy, obs: ObsHistory, actions_env: torch.Tensor,
                   generator: torch.Generator) -> torch.Tensor:
    """Epsilon-prediction MSE on normalised actions at uniformly drawn train timesteps."""
    scheduler = policy.scheduler
    actions = policy.normalize_action(actions_env.to(policy.dtype))
    noise = torch.randn(actions.shape, generator=generator, dtype=actions.dtype)
    t = torch.randint(0, scheduler.config.num_train_timesteps, (actions.shape[0],), generator=generator)
    noisy = scheduler.add_noise(actions, noise, t)
    cond = policy.encode(obs)
    inpaint = policy.inpainting(obs)
    if inpaint is not None:  # the fixed entries are given at sampling time: train on the rest
        noisy = inpaint.apply(noisy)
        weight = (~inpaint.mask).to(actions.dtype)
        return ((policy.predict_eps(noisy, t, cond) - noise).pow(2) * weight).sum() / weight.sum()
    return (policy.predict_eps(noisy, t, cond) - noise).pow(2).mean()


def train_policy(policy: NativePolicy, batch_fn: BatchFn, out_dir: str | Path, cfg: TrainConfig,
                 resume: bool = False, progress: bool = True) -> dict:
    """Train ``policy`` in place (EMA copy saved to ``out_dir``). Returns a summary dict."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed)
    generator = torch.Generator().manual_seed(cfg.seed)
    ema = copy.deepcopy(policy).eval()
    opt = torch.optim.AdamW(policy.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    start_step, history, elapsed_before = 0, [], 0.0
    state_file = out_dir / "trainer_state.pt"
    if resume and state_file.is_file():
        state = torch.load(state_file, weights_only=True)
        policy.load_state_dict(state["model"])
        ema.load_state_dict(state["ema"])
        opt.load_state_dict(state["optimizer"])
        generator.set_state(state["generator"])
        start_step, history = int(state["step"]), list(state["history"])
        elapsed_before = float(state.get("elapsed_s", 0.0))
        logger.info("resumed from step %d", start_step)

    def save(step: int, elapsed: float) -> None:
        ema.save(out_dir)
        torch.save({"model": policy.state_dict(), "ema": ema.state_dict(), "optimizer": opt.state_dict(),
                    "generator": generator.get_state(), "step": step, "history": history,
                    "elapsed_s": elapsed}, state_file)
        summary = {"step": step, "elapsed_s": elapsed, "final_loss": history[-1][1] if history else None,
                   "train_config": asdict(cfg)}
        (out_dir / "train_summary.json").write_text(json.dumps(summary, indent=2) + "\n")

    policy.train()
    t0 = time.perf_counter()
    running = []
    bar = tqdm(range(start_step, cfg.steps), initial=start_step, total=cfg.steps, disable=not progress,
               desc="train", dynamic_ncols=True)
    for step in bar:
        for group in opt.param_groups:
            group["lr"] = cfg.lr * _lr_factor(step, cfg)
        obs, actions = batch_fn(generator)
        loss = diffusion_loss(policy, obs, actions, generator)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), 1.0)
        opt.step()
        ema_update(ema, policy, step, cfg.ema_decay)
        running.append(loss.item())
        if (step + 1) % cfg.log_every == 0:
            mean = float(np.mean(running))
            history.append((step + 1, mean))
            running = []
            bar.set_postfix(loss=f"{mean:.4f}")
        if (step + 1) % cfg.save_every == 0:
            save(step + 1, elapsed_before + time.perf_counter() - t0)
    elapsed = elapsed_before + time.perf_counter() - t0
    if running:
        history.append((cfg.steps, float(np.mean(running))))
    save(cfg.steps, elapsed)
    policy.eval()
    return {"steps": cfg.steps, "elapsed_s": elapsed, "final_loss": history[-1][1] if history else None}


# ---------------------------------------------------------------- Maze2D
