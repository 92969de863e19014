"""fpg-gym: Fisher-Preserving Guidance for diffusion policies, and Gymnasium envs to test it.

Importing :mod:`fpg_gym` registers the ``fpg/*`` environments with Gymnasium.
"""

from fpg_gym.envs import register_envs

__version__ = "0.1.0"

register_envs()

__all__ = ["__version__", "register_envs"]
