"""A LeRobot env plugin: ``lerobot-eval`` on ``fpg/PushT-v0`` instead of gym-pusht's ``gym_pusht/PushT-v0``.

LeRobot's ``--env.type=pusht`` makes ``gym.make(f"gym_pusht/{task}", disable_env_checker=True, **gym_kwargs)``
(``lerobot.envs.configs.PushtEnv``; ``--env.task`` defaults to ``PushT-v0``), and imports the ``gym_pusht``
package first only when that id is not registered yet. Before it parses the rest of its command line, LeRobot
imports the packages named by ``--<field>.discover_packages_path`` (``lerobot.configs.parser.load_plugin``).
Importing this package registers :data:`GYM_PUSHT_ALIAS`, ``gym_pusht/FPG-PushT-v0``: fpg-gym's PushT under
gym-pusht's namespace, so ::

    lerobot-eval --policy.path=lerobot/diffusion_pusht --env.type=pusht --env.task=FPG-PushT-v0 \\
        --env.discover_packages_path=fpg_gym.envs.lerobot_plugin

evaluates a LeRobot PushT policy on ``fpg/PushT-v0`` (same spaces, values and frames as gym-pusht 0.1.8; see
``docs/envs/pusht.md``). Nothing of LeRobot is imported here, and gym-pusht's own ``gym_pusht/PushT-v0`` is left
alone. This is a package, not a module, because LeRobot's plugin loader walks the package's submodules.
"""

from __future__ import annotations

import gymnasium as gym

from fpg_gym.envs import ENV_SPECS, register_envs
from fpg_gym.evaluation.metrics import register_episode_metrics

__all__ = ["GYM_PUSHT_ALIAS", "register_lerobot_aliases"]

#: the id LeRobot's ``--env.type=pusht --env.task=FPG-PushT-v0`` makes
GYM_PUSHT_ALIAS = "gym_pusht/FPG-PushT-v0"
_TARGET = "fpg/PushT-v0"


def register_lerobot_aliases() -> None:
    """Register :data:`GYM_PUSHT_ALIAS` as ``fpg/PushT-v0`` (same entry point, 300-step limit, metrics; idempotent)."""
    register_envs()
    spec = ENV_SPECS[_TARGET]
    if GYM_PUSHT_ALIAS not in gym.envs.registry:
        gym.register(id=GYM_PUSHT_ALIAS, entry_point=spec["entry_point"], max_episode_steps=spec["max_episode_steps"])
    register_episode_metrics(GYM_PUSHT_ALIAS, str(spec["metrics"]))


register_lerobot_aliases()
