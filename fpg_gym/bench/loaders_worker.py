"""The "theirs" side of ``fpg-gym bench loaders``: a checkpoint's own library, timed in its own interpreter.

Run as a script (``python loaders_worker.py``) by :mod:`fpg_gym.bench.loaders`, in a *reference python*: an
environment where LeRobot or Diffusion Policy is importable (the scratch environments of
``tests/reference/README.md``). It never imports ``fpg_gym``: in such an environment ``fpg_gym`` may resolve
to another checkout, and the source library is all this side needs. It reads one JSON request per line on
stdin and answers one JSON line on stdout (anything the libraries print goes to stderr):

* ``{"op": "probe", "dp_src": DIR | null}``: versions of python, torch and the libraries, without importing them;
* ``{"op": "setup", "threads": N}``: ``torch.set_num_threads(N)``;
* ``{"op": "load", "library": "lerobot" | "diffusion_policy", "path": P}``: load the checkpoint the way the
  library does (below), keep it; answers ``load_s``;
* ``{"op": "obs", "path": NPZ}``: the observation (batch 1, every key ``(1, n_obs_steps, ...)``, float32);
* ``{"op": "chunk", "batch": B, "seed": S}``: one action chunk for ``B`` copies of the observation, under
  ``torch.no_grad()``; answers ``seconds`` (the whole call), ``core_seconds`` (the library's sampling call alone)
  and ``action`` (the executed slice, env units, as nested lists).

LeRobot: ``DiffusionPolicy.from_pretrained(folder)`` plus its two processor pipelines
(``PolicyProcessorPipeline.from_pretrained``); a chunk is the preprocessor, the camera stacking of
``predict_action_chunk``, ``policy.diffusion.generate_actions(batch, noise=...)`` and the postprocessor.
Diffusion Policy: ``torch.load`` of the workspace payload (``pickle_module=dill``), ``hydra.utils.instantiate``
of ``cfg.policy`` and ``load_state_dict`` of the EMA weights when ``training.use_ema`` (what
``BaseWorkspace.load_payload`` does for the one model used at inference); a chunk is ``policy.predict_action``.
Noise: the initial noise is ``torch.randn((B, H, A), generator=torch.Generator().manual_seed(S))``; DP draws its
step noise from the same generator (``policy.kwargs``), LeRobot from the global generator seeded with ``S + 1``.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time
from importlib import metadata, util
from typing import Any

DISTRIBUTIONS = ("torch", "torchvision", "diffusers", "lerobot", "draccus", "huggingface_hub", "safetensors",
                 "hydra-core", "omegaconf", "dill", "robomimic", "numpy")


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def probe(dp_src: str | None) -> dict[str, Any]:
    if dp_src and dp_src not in sys.path:
        sys.path.insert(0, dp_src)
    versions = {name: _version(name) for name in DISTRIBUTIONS}
    dp = util.find_spec("diffusion_policy") is not None
    missing = [name for name in ("hydra", "omegaconf", "dill") if util.find_spec(name) is None]
    commit = None
    if dp and dp_src:
        try:
            commit = subprocess.run(["git", "-C", dp_src, "rev-parse", "HEAD"], capture_output=True, text=True,
                                    check=True).stdout.strip() or None
        except (OSError, subprocess.CalledProcessError):
            commit = None
    return {"executable": sys.executable, "python": platform.python_version(), "versions": versions,
            "lerobot": versions["lerobot"] if util.find_spec("lerobot") is not None else None,
            "diffusion_policy": dp and not missing,
            "diffusion_policy_missing": ([] if dp else ["diffusion_policy"]) + missing,
            "diffusion_policy_commit": commit, "dp_src": dp_src,
            "robomimic": versions["robomimic"] if util.find_spec("robomimic") is not None else None}


class Worker:
    def __init__(self) -> None:
        self.library: str | None = None
        self.policy: Any = None
        self.pre: Any = None
        self.post: Any = None
        self.obs: dict[str, Any] = {}

    # ---------------------------------------------------------------- loading
    def load(self, library: str, path: str) -> dict[str, Any]:
        start = time.perf_counter()
        if library == "lerobot":
            self._load_lerobot(path)
        elif library == "diffusion_policy":
            self._load_dp(path)
        else:
            raise ValueError(f"unknown library {library!r}")
        seconds = time.perf_counter() - start
        self.library = library
        return {"load_s": seconds}

    def _load_lerobot(self, folder: str) -> None:
        from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy
        from lerobot.processor import PolicyProcessorPipeline
        from lerobot.processor.converters import policy_action_to_transition, transition_to_policy_action

        policy = DiffusionPolicy.from_pretrained(folder)
        policy.eval()
        self.pre = PolicyProcessorPipeline.from_pretrained(folder, config_filename="policy_preprocessor.json")
        self.post = PolicyProcessorPipeline.from_pretrained(
            folder, config_filename="policy_postprocessor.json",
            to_transition=policy_action_to_transition, to_output=transition_to_policy_action)
        self.policy = policy

    def _load_dp(self, path: str) -> None:
        import dill
        import hydra
        import torch
        from omegaconf import OmegaConf

        if not OmegaConf.has_resolver("eval"):
            OmegaConf.register_new_resolver("eval", eval)  # as DP's train.py does
        with open(path, "rb") as handle:
            payload = torch.load(handle, pickle_module=dill, weights_only=False)
        cfg = payload["cfg"]
        policy = hydra.utils.instantiate(cfg.policy)
        which = "ema_model" if cfg.training.use_ema else "model"
        policy.load_state_dict(payload["state_dicts"][which])
        policy.eval()
        self.policy = policy
        self.dp_kwargs = dict(policy.kwargs)

    # ---------------------------------------------------------------- sampling
    def set_obs(self, path: str) -> dict[str, Any]:
        import numpy as np
        import torch

        with np.load(path) as data:
            self.obs = {k: torch.from_numpy(data[k]) for k in data.files}
        return {"keys": sorted(self.obs)}

    def chunk(self, batch: int, seed: int) -> dict[str, Any]:
        import torch

        obs = {k: v.repeat(batch, *([1] * (v.ndim - 1))) for k, v in self.obs.items()}
        gen = torch.Generator().manual_seed(seed)
        with torch.no_grad():
            if self.library == "lerobot":
                start = time.perf_counter()
                model = self.policy.diffusion
                config = self.policy.config
                noise = torch.randn((batch, config.horizon, config.action_feature.shape[0]), generator=gen)
                prepared = self.pre(obs)
                if config.image_features:  # what predict_action_chunk does with a batch of stacked steps
                    prepared["observation.images"] = torch.stack([prepared[k] for k in config.image_features],
                                                                 dim=-4)
                torch.manual_seed(seed + 1)  # generate_actions draws DDPM step noise from the global generator
                core = time.perf_counter()
                action = model.generate_actions(prepared, noise=noise)
                core = time.perf_counter() - core
                action = self.post(action)
                seconds = time.perf_counter() - start
            else:
                start = time.perf_counter()
                self.policy.kwargs = {**self.dp_kwargs, "generator": gen}
                action = self.policy.predict_action(obs)["action"]
                core = seconds = time.perf_counter() - start  # predict_action is the library's one call
        return {"seconds": seconds, "core_seconds": core, "action": action.double().tolist()}


def main() -> None:
    out = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)  # library prints go to stderr; stdout carries the answers only
    sys.stdout = sys.stderr
    worker = Worker()
    for line in sys.stdin:
        if not line.strip():
            continue
        request = json.loads(line)
        op = request.get("op")
        try:
            if op == "quit":
                break
            if op == "probe":
                answer = probe(request.get("dp_src"))
            elif op == "setup":
                import torch

                torch.set_num_threads(int(request["threads"]))
                answer = {"threads": torch.get_num_threads()}
            elif op == "load":
                answer = worker.load(request["library"], request["path"])
            elif op == "obs":
                answer = worker.set_obs(request["path"])
            elif op == "chunk":
                answer = worker.chunk(int(request["batch"]), int(request["seed"]))
            else:
                raise ValueError(f"unknown op {op!r}")
            answer = {"ok": True, **answer}
        except Exception as err:  # reported to the bench, which writes it into the row's reason
            answer = {"ok": False, "error": f"{type(err).__name__}: {err}"}
        out.write(json.dumps(answer) + "\n")
        out.flush()


if __name__ == "__main__":
    main()
