"""Training native diffusion policies: epsilon-prediction DDPM loss, EMA, resumable.

:func:`train_policy` is the one training loop of the project, generic over a batch function and a loss
function; each task wires it to its data (``fpg_gym.tasks.<task>.train``). The default loss is the
epsilon-prediction DDPM loss of :func:`diffusion_loss` on ``(obs_history, actions)`` batches; a task with
another objective (the ImageNav policies' action + distance loss) passes its own ``loss_fn`` and any batch
object its ``batch_fn`` draws.

Optimiser: AdamW, linear warm-up then cosine decay to 10 % of ``lr`` (:func:`_lr_factor`), gradient
clipping at 1, EMA of the weights (:func:`ema_update`; the EMA model is what is saved).

A run folder holds the EMA policy as a native checkpoint (``config.json`` +
``model.safetensors``, what ``load_policy`` reads), ``trainer_state.pt`` (raw
weights, optimizer state, generator, step, loss history; loaded with ``weights_only=True``)
so ``--resume`` continues where it stopped, and ``train_summary.json``.
"""

from __future__ import annotations

import copy
import logging
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from fpg_gym.core.jsonio import write_json_file
from fpg_gym.policies.adapter import ObsHistory
from fpg_gym.policies.native import NativePolicy

logger = logging.getLogger(__name__)

#: ``batch_fn(generator) -> batch``: draws one training batch (any object the loss function takes; for the default
#: :func:`diffusion_loss_fn`, ``(obs_history, actions)``).
BatchFn = Callable[[torch.Generator], Any]
#: ``loss_fn(policy, batch, generator) -> (loss, logs)``: the scalar training loss and named floats to log.
LossFn = Callable[[torch.nn.Module, Any, torch.Generator], tuple[torch.Tensor, Mapping[str, float]]]

STATE_FILE = "trainer_state.pt"


@dataclass
class TrainConfig:
    """Optimiser and run settings of :func:`train_policy` (tasks extend it with their own fields).

    Attributes:
        steps: optimiser steps of the whole run (a resumed run continues up to it).
        batch_size: samples per batch (the batch functions read it).
        lr, weight_decay: AdamW; ``lr`` is warmed up linearly over ``warmup_steps`` then decays by a cosine
            to 10 %.
        ema_decay: the largest EMA decay (warmed up as ``(1 + step) / (10 + step)``).
        seed: seeds torch's global RNG and the batch / loss generator.
        log_every: steps per loss-history entry (the mean over those steps).
        save_every: steps between checkpoints (one is always written at the end, and one when the run is
            interrupted with Ctrl-C).
        overwrite: start over in a run folder that already holds a checkpoint (default: refuse, so that
            nothing is lost; pass ``resume=True`` to :func:`train_policy` to continue it instead).
        keep_every: also keep the EMA checkpoint of every ``keep_every``-th step (a multiple of
            ``save_every``) in ``checkpoints/step_NNNNNN/`` of the run folder, with its ``train_summary.json``
            (0: keep only the latest, which every save replaces). For choosing a checkpoint on validation data.
    """

    steps: int = 8000
    batch_size: int = 64
    lr: float = 1e-3
    weight_decay: float = 1e-6
    warmup_steps: int = 200
    ema_decay: float = 0.999
    seed: int = 0
    log_every: int = 100
    save_every: int = 1000
    overwrite: bool = False
    keep_every: int = 0

    def __post_init__(self) -> None:
        for name in ("steps", "batch_size", "log_every", "save_every"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        for name in ("warmup_steps", "seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
        if not self.lr > 0:
            raise ValueError(f"lr must be > 0, got {self.lr!r}")
        if isinstance(self.keep_every, bool) or not isinstance(self.keep_every, int) or self.keep_every < 0 \
                or (self.keep_every and self.keep_every % self.save_every):
            raise ValueError(f"keep_every must be 0 or a positive multiple of save_every ({self.save_every}), "
                             f"got {self.keep_every!r}")


def check_run_folder(out_dir: str | Path, resume: bool, overwrite: bool = False) -> None:
    """Refuse to train into ``out_dir`` when that would silently replace a checkpoint.

    A folder holding a checkpoint (``config.json``, ``model.safetensors`` or ``trainer_state.pt``) is
    refused unless ``resume`` (and it holds a ``trainer_state.pt`` to resume from) or ``overwrite``.
    """
    out_dir = Path(out_dir)
    if overwrite or not out_dir.is_dir():
        return
    found = sorted(p.name for p in out_dir.iterdir() if p.name in ("config.json", "model.safetensors", STATE_FILE))
    if not found:
        return
    if resume and (out_dir / STATE_FILE).is_file():
        return
    if resume:
        raise ValueError(f"{out_dir} holds a checkpoint ({', '.join(found)}) but no {STATE_FILE} to resume "
                         f"from; choose another folder, or overwrite it (--force / overwrite=True)")
    raise ValueError(f"{out_dir} already holds a checkpoint ({', '.join(found)}); continue it with --resume "
                     f"(resume=True) or replace it with --force (overwrite=True)")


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


def diffusion_loss_fn(policy: NativePolicy, batch: tuple[ObsHistory, torch.Tensor],
                      generator: torch.Generator) -> tuple[torch.Tensor, dict[str, float]]:
    """The default ``loss_fn`` of :func:`train_policy`: :func:`diffusion_loss` on an ``(obs, actions)`` batch."""
    obs, actions = batch
    return diffusion_loss(policy, obs, actions, generator), {}


def resumable_policy(out_dir: str | Path, resume: bool) -> NativePolicy | None:
    """The checkpoint in ``out_dir`` when ``resume`` and it holds a ``trainer_state.pt``, else None.

    A task's trainer builds a fresh policy when this is None; otherwise it continues the saved one (whose
    config is the saved config) and :func:`train_policy` restores the raw weights, optimiser and generator.
    """
    if not (resume and (Path(out_dir) / STATE_FILE).is_file()):
        return None
    from fpg_gym.policies.native import load_native

    return load_native(out_dir)


def train_policy(policy: torch.nn.Module, batch_fn: BatchFn, out_dir: str | Path, cfg: TrainConfig,
                 resume: bool = False, progress: bool = True, *, loss_fn: LossFn | None = None,
                 log_keys: Sequence[str] = (), summary_extra: Mapping[str, Any] | None = None,
                 desc: str = "train") -> dict:
    """Train ``policy`` in place (EMA copy saved to ``out_dir``). Returns a summary dict.

    Each step draws ``batch = batch_fn(generator)`` and minimises ``loss_fn(policy, batch, generator)``; the
    one ``torch.Generator`` (seeded with ``cfg.seed``, saved in ``trainer_state.pt``) drives both, so a resumed
    run draws what an uninterrupted one would have.

    Args:
        policy: a native policy (anything with ``save(folder)`` that ``load_policy`` reads back).
        batch_fn: draws one batch from the generator.
        out_dir: run folder.
        cfg: :class:`TrainConfig` (or a task's subclass of it).
        resume: continue from ``out_dir/trainer_state.pt`` if it exists (the caller passes the policy built
            from the saved checkpoint, see :func:`resumable_policy`).
        progress: show a tqdm progress bar.
        loss_fn: ``(policy, batch, generator) -> (loss, logs)``; default :func:`diffusion_loss_fn`.
        log_keys: the ``logs`` entries to record: the loss history holds ``(step, loss, *logs[k] for k in
            log_keys)`` means over ``log_every`` steps and the summary ``final_<k>``.
        summary_extra: fields added to the returned summary and to ``train_summary.json``.
        desc: the progress bar's label.

    Returns:
        ``{"steps", "elapsed_s", "step_time_s", "final_loss", "final_<k>" for k in log_keys, **summary_extra}``;
        ``final_*`` are the last history entry's means (None before any step).
    """
    loss_fn = loss_fn or diffusion_loss_fn
    log_keys = tuple(log_keys)
    extra = dict(summary_extra or {})
    out_dir = Path(out_dir)
    check_run_folder(out_dir, resume, cfg.overwrite)
    if cfg.warmup_steps > cfg.steps:
        logger.warning("warmup_steps (%d) > steps (%d): the learning rate never reaches lr = %g",
                       cfg.warmup_steps, cfg.steps, cfg.lr)
    out_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed)
    generator = torch.Generator().manual_seed(cfg.seed)
    ema = copy.deepcopy(policy).eval()
    opt = torch.optim.AdamW(policy.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    start_step, history, elapsed_before = 0, [], 0.0
    state_file = out_dir / STATE_FILE
    if resume and state_file.is_file():
        state = torch.load(state_file, weights_only=True)
        policy.load_state_dict(state["model"])
        ema.load_state_dict(state["ema"])
        opt.load_state_dict(state["optimizer"])
        generator.set_state(state["generator"])
        start_step, history = int(state["step"]), [tuple(h) for h in state["history"]]
        elapsed_before = float(state.get("elapsed_s", 0.0))
        logger.info("resumed from step %d", start_step)

    def summary(step: int, elapsed: float) -> dict:
        last = history[-1] if history else (step,) + (None,) * (1 + len(log_keys))
        finals = {f"final_{k}": v for k, v in zip(log_keys, last[2:], strict=False)}
        return {"steps": step, "elapsed_s": elapsed, "step_time_s": elapsed / max(1, step), "final_loss": last[1],
                **finals, **extra}

    def save(step: int, elapsed: float) -> None:
        ema.save(out_dir)
        torch.save({"model": policy.state_dict(), "ema": ema.state_dict(), "optimizer": opt.state_dict(),
                    "generator": generator.get_state(), "step": step, "history": history,
                    "elapsed_s": elapsed}, state_file)
        record = {"step": step, **summary(step, elapsed), "train_config": asdict(cfg)}
        write_json_file(record, out_dir / "train_summary.json")
        if cfg.keep_every and step % cfg.keep_every == 0:
            kept = out_dir / "checkpoints" / f"step_{step:06d}"
            ema.save(kept)
            write_json_file(record, kept / "train_summary.json")

    def record_means(at: int) -> tuple[float, ...]:
        means = tuple(float(m) for m in np.mean(running, axis=0))
        history.append((at, *means))
        return means

    policy.train()
    t0 = time.perf_counter()
    running: list[tuple[float, ...]] = []
    bar = tqdm(range(start_step, cfg.steps), initial=start_step, total=cfg.steps, disable=not progress,
               desc=desc, dynamic_ncols=True)
    done = start_step  # optimiser steps completed
    show_every = max(1, cfg.log_every // 10)
    try:
        for step in bar:
            for group in opt.param_groups:
                group["lr"] = cfg.lr * _lr_factor(step, cfg)
            batch = batch_fn(generator)
            loss, logs = loss_fn(policy, batch, generator)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), 1.0)
            opt.step()
            ema_update(ema, policy, step, cfg.ema_decay)
            done = step + 1
            running.append((loss.item(), *(float(logs[k]) for k in log_keys)))
            if done % cfg.log_every == 0:
                means = record_means(done)
                running = []
                bar.set_postfix(loss=f"{means[0]:.4f}",
                                **{k: f"{m:.4g}" for k, m in zip(log_keys, means[1:], strict=True)})
            elif done % show_every == 0 or done - start_step <= 10:  # the loss from the first steps on
                bar.set_postfix(loss=f"{float(np.mean([r[0] for r in running])):.4f}")
            if done % cfg.save_every == 0:
                save(done, elapsed_before + time.perf_counter() - t0)
    except KeyboardInterrupt:
        bar.close()
        if done > start_step:
            if running:
                record_means(done)
            save(done, elapsed_before + time.perf_counter() - t0)
            logger.warning("interrupted at step %d: saved a resumable checkpoint to %s (continue with resume)",
                           done, out_dir)
        raise
    elapsed = elapsed_before + time.perf_counter() - t0
    if running:
        record_means(cfg.steps)
    save(cfg.steps, elapsed)
    policy.eval()
    return summary(cfg.steps, elapsed)
