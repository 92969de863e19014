"""Shared fixtures: small random and small trained diffusion policies, and the scripts under ``tools/``."""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import pytest
import torch

from fpg_gym.policies import LowdimDiffusionPolicy, LowdimPolicyConfig


def make_policy(horizon: int = 8, obs_dim: int = 3, dtype=torch.float64, seed: int = 0,
                scheduler: dict | None = None) -> LowdimDiffusionPolicy:
    torch.manual_seed(seed)
    cfg = LowdimPolicyConfig(
        horizon=horizon, action_dim=2, obs_dim=obs_dim, n_obs_steps=2, n_action_steps=4,
        unet={"down_dims": (16, 32), "diffusion_step_embed_dim": 16, "kernel_size": 3, "n_groups": 4},
    )
    if scheduler is not None:
        cfg.scheduler = {**cfg.scheduler, **scheduler}
    policy = LowdimDiffusionPolicy(cfg).to(dtype).eval()
    return policy


@pytest.fixture
def policy_factory():
    """``make_policy`` as a fixture (tests do not import conftest)."""
    return make_policy


@pytest.fixture
def policy64() -> LowdimDiffusionPolicy:
    return make_policy()


@pytest.fixture
def cond64(policy64) -> torch.Tensor:
    gen = torch.Generator().manual_seed(1)
    obs = torch.randn(2, 2, 3, generator=gen, dtype=torch.float64)
    return policy64.encode({"obs": obs})


def _train_bimodal(steps: int = 300) -> LowdimDiffusionPolicy:
    """A small policy trained on a toy bimodal task: go up-right or down-right of the obstacle."""
    policy = make_policy(dtype=torch.float32, seed=3)
    policy.train()
    opt = torch.optim.AdamW(policy.parameters(), lr=3e-3)
    sched = policy.scheduler
    gen = torch.Generator().manual_seed(0)
    s = torch.linspace(0, 1, policy.horizon)
    for _ in range(steps):
        obs = torch.rand(64, 2, 3, generator=gen) * 2 - 1
        side = torch.randint(0, 2, (64, 1), generator=gen).float() * 2 - 1
        x = s[None, :] * 1.0 + obs[:, -1, :1] * 0.2
        y = side * torch.sin(torch.pi * s)[None, :] * 0.6 + obs[:, -1, 1:2] * 0.2
        actions = torch.stack([x, y], -1)
        noise = torch.randn(actions.shape, generator=gen)
        t = torch.randint(0, sched.config.num_train_timesteps, (64,), generator=gen)
        noisy = sched.add_noise(actions, noise, t)
        loss = (policy.predict_eps(noisy, t, policy.encode({"obs": obs})) - noise).pow(2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    return policy.eval()


@pytest.fixture(scope="session")
def trained_policy() -> LowdimDiffusionPolicy:
    return _train_bimodal()


@pytest.fixture
def figures(monkeypatch):
    """The matplotlib figures the plot functions close, kept open for the test to inspect."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    captured = []
    real_close = plt.close
    monkeypatch.setattr(plt, "close", lambda fig=None: captured.append(fig))
    yield captured
    for fig in captured:
        real_close(fig)


@pytest.fixture(scope="session")
def load_tool() -> Callable[[str], ModuleType]:
    """``load_tool("check_imports")``: the script ``tools/check_imports.py`` as a module (tools/ is no package)."""

    def load(name: str) -> ModuleType:
        path = Path(__file__).resolve().parents[1] / "tools" / f"{name}.py"
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module

    return load
