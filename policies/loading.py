"""``load_policy``: any supported checkpoint -> a :class:`DiffusionPolicyAdapter`."""

from __future__ import annotations

import hashlib
from importlib import resources
from pathlib import Path

from fpg_gym.policies.adapter import DiffusionPolicyAdapter
from fpg_gym.policies.loaders.dp_checkpoint import is_dp_checkpoint_path, load_dp_checkpoint
from fpg_gym.policies.loaders.lerobot import is_lerobot_folder, load_lerobot_policy
from fpg_gym.policies.native import FORMAT_NAME, load_native

BUILTIN_PREFIX = "builtin:"


def builtin_path(name: str) -> Path:
    """Folder of a checkpoint shipped inside the package (``builtin:NAME``)."""
    root = Path(str(resources.files("fpg_gym.policies").joinpath("builtin")))
    folder = root / name
    if not (folder / "config.json").is_file():
        available = sorted(p.name for p in root.iterdir() if (p / "config.json").is_file()) if root.is_dir() else []
        raise ValueError(f"unknown builtin checkpoint {name!r}; available: {available}")
    return folder


def load_policy(source: str | Path) -> DiffusionPolicyAdapter:
    """Load a policy from ``builtin:NAME``, a native or LeRobot checkpoint folder or a Diffusion Policy ``.ckpt``.

    Loading never executes code from the checkpoint: native checkpoints are JSON plus
    safetensors, LeRobot folders JSON plus safetensors (:mod:`fpg_gym.policies.loaders.lerobot`);
    Diffusion Policy pickles go through a restricted unpickler
    (:mod:`fpg_gym.policies.loaders.dp_checkpoint`).
    """
    text = str(source)
    if text.startswith(BUILTIN_PREFIX):
        return load_native(builtin_path(text[len(BUILTIN_PREFIX):]))
    path = Path(text)
    if not path.exists():
        raise ValueError(f"checkpoint {text!r} does not exist (expected 'builtin:NAME' or a path)")
    if path.is_dir() and is_lerobot_folder(path):
        return load_lerobot_policy(path)
    if path.is_dir() and (path / "config.json").is_file():
        return load_native(path)
    if path.is_file() and is_dp_checkpoint_path(path):
        return load_dp_checkpoint(path)
    raise ValueError(
        f"cannot load {text!r}: expected 'builtin:NAME', a folder with config.json "
        f"(format {FORMAT_NAME!r}, or a LeRobot DiffusionPolicy folder) and model.safetensors, or a Diffusion "
        f"Policy workspace checkpoint (.ckpt)"
    )


def checkpoint_sha256(source: str | Path) -> str | None:
    """sha256 of the weights that :func:`load_policy` reads for ``source`` (recorded in every results JSON).

    ``model.safetensors`` of a native or LeRobot folder (``builtin:NAME`` included), or the ``.ckpt`` file
    itself; None when ``source`` names no such file (a policy built in memory).
    """
    text = str(source)
    path = builtin_path(text[len(BUILTIN_PREFIX):]) if text.startswith(BUILTIN_PREFIX) else Path(text)
    weights = path / "model.safetensors" if path.is_dir() else path
    if not weights.is_file():
        return None
    digest = hashlib.sha256()
    with weights.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()
