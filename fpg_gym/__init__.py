"""fpg-gym: Fisher-Preserving Guidance for diffusion policies, and Gymnasium envs to test it.

Importing :mod:`fpg_gym` registers the ``fpg/*`` environments with Gymnasium.
``fpg_gym.evaluate`` is the evaluation runner (:mod:`fpg_gym.evaluation.runner`).
"""

from importlib import import_module
from typing import Any

from fpg_gym.envs import register_envs

__version__ = "0.1.0"

register_envs()

__all__ = ["__version__", "evaluate", "register_envs"]


def __getattr__(name: str) -> Any:
    # imported lazily: the runner pulls in the vector-env machinery, which `import fpg_gym` should not
    if name == "evaluate":
        return import_module("fpg_gym.evaluation.runner").evaluate
    raise AttributeError(f"module 'fpg_gym' has no attribute {name!r}")
