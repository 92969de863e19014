"""Deprecated import path, kept for one release: use :mod:`fpg_gym.tasks.pointmaze`.

``python -m fpg_gym.pointmaze eval|finetune ...`` still works; it runs :func:`fpg_gym.cli.pointmaze.main`.
"""

from importlib import import_module
from typing import Any

_MODULES = tuple(f"fpg_gym.tasks.pointmaze.{m}" for m in
                 ("env", "metrics", "control", "policy", "expert", "data", "train", "protocol"))


def __getattr__(name: str) -> Any:
    if name == "main":
        return import_module("fpg_gym.cli.pointmaze").main
    for module in _MODULES:
        mod = import_module(module)
        if hasattr(mod, name):
            return getattr(mod, name)
    raise AttributeError(f"module 'fpg_gym.pointmaze' has no attribute {name!r}")


if __name__ == "__main__":
    import_module("fpg_gym.cli.pointmaze").main()
