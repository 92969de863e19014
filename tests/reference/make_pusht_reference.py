"""Generate ``tests/data/pusht_reference.npz`` from the original PushT implementations.

Run in a separate virtual environment that has gym-pusht from PyPI (not fpg-gym), e.g.::

    python -m venv /tmp/pusht_ref && /tmp/pusht_ref/bin/pip install gym-pusht==0.1.8 scikit-image matplotlib
    git clone https://github.com/real-stanford/diffusion_policy /tmp/diffusion_policy
    /tmp/pusht_ref/bin/python tests/reference/make_pusht_reference.py --dp-root /tmp/diffusion_policy

It imports gym-pusht's ``PushTEnv`` and Diffusion Policy's ``PushTKeypointsEnv`` (which needs the
old ``gym`` package; ``gymnasium`` is aliased in its place), plays fixed seeded action sequences
and scripted pushing episodes in them, and records states, keypoints, rewards, termination flags,
info values and some 96x96 frames. ``tests/test_pusht_env.py`` replays the same seeds and actions
in :class:`fpg_gym.tasks.pusht.env.PushTEnv`. Nothing of either project is copied here.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from importlib.metadata import version
from pathlib import Path

import numpy as np

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

N_STEPS = 50
FRAME_EVERY = 10
INFO_KEYS = ("pos_agent", "vel_agent", "block_pose", "goal_pose", "n_contacts", "is_success")


def uniform_actions(seed: int, n: int = N_STEPS) -> np.ndarray:
    return np.random.default_rng(1000 + seed).uniform(0, 512, size=(n, 2)).astype(np.float32)


def pusher_action(rng: np.random.Generator, agent: np.ndarray, cog: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """A crude closed-loop pusher: aim a little behind the block's centre (seen from the goal), with noise."""
    away = cog - goal
    away /= max(np.linalg.norm(away), 1e-6)
    target = cog + 35.0 * away if np.linalg.norm(agent - cog) > 60 else cog - 25.0 * away
    return np.clip(target + rng.normal(0, 15, size=2), 0, 512).astype(np.float32)


def gym_pusht_episode(seed: int | None, actions: np.ndarray | None, n_steps: int, push_seed: int | None = None,
                      reset_to_state: list[float] | None = None) -> dict[str, np.ndarray]:
    from gym_pusht.envs.pusht import PushTEnv

    env = PushTEnv(obs_type="state", render_mode="rgb_array")
    options = None if reset_to_state is None else {"reset_to_state": reset_to_state}
    obs, info = env.reset(seed=seed, options=options)
    rec: dict[str, list] = {k: [] for k in ("state", "env_state", "reward", "terminated", "coverage", *INFO_KEYS)}
    rec["frames"], rec["frame_steps"], acts = [], [], []

    def record(o: np.ndarray, inf: dict, r: float, term: bool) -> None:
        rec["state"].append(o)
        rec["env_state"].append(env.get_keypoints(env._block_shapes).flatten())
        rec["reward"].append(r)
        rec["terminated"].append(term)
        rec["coverage"].append(inf.get("coverage", np.nan))
        for k in INFO_KEYS:
            rec[k].append(inf[k])

    record(obs, info, 0.0, False)
    rec["frames"].append(env._render())
    rec["frame_steps"].append(0)
    rng = np.random.default_rng(push_seed) if push_seed is not None else None
    for t in range(n_steps):
        if actions is not None:
            a = actions[t]
        else:
            cog = np.array(env.block.local_to_world(env.block.center_of_gravity))
            a = pusher_action(rng, np.array(env.agent.position), cog, env.goal_pose[:2])
        acts.append(a)
        obs, r, term, _, info = env.step(a)
        record(obs, info, r, term)
        if (t + 1) % FRAME_EVERY == 0 or term:
            rec["frames"].append(env._render())
            rec["frame_steps"].append(t + 1)
        if term:
            break
    out = {k: np.asarray(v) for k, v in rec.items()}
    out["actions"] = np.asarray(acts, dtype=np.float32)
    out["render"] = env.render()  # visualisation size, with the action marker
    return out


def dp_episode(dp_root: str, seed: int, actions: np.ndarray) -> dict[str, np.ndarray]:
    """Diffusion Policy's keypoint env with its legacy set-state order (``legacy_test: True`` in its configs)."""
    import gymnasium

    sys.modules.setdefault("gym", gymnasium)
    sys.modules.setdefault("gym.spaces", gymnasium.spaces)
    sys.modules.setdefault("gym.envs", gymnasium.envs)
    sys.modules.setdefault("gym.envs.registration", gymnasium.envs.registration)
    if dp_root not in sys.path:
        sys.path.insert(0, dp_root)
    import matplotlib
    import matplotlib.cm

    if not hasattr(matplotlib.cm, "get_cmap"):  # removed in matplotlib 3.9; only used for keypoint colours
        matplotlib.cm.get_cmap = matplotlib.colormaps.get_cmap
    from diffusion_policy.env.pusht.pusht_keypoints_env import PushTKeypointsEnv

    env = PushTKeypointsEnv(legacy=True, render_action=False)
    env.seed(seed)
    obs = env.reset()
    rec: dict[str, list] = {"keypoints": [], "state": [], "reward": [], "terminated": [], "frames": []}

    def record(o: np.ndarray, r: float, done: bool) -> None:
        rec["keypoints"].append(o[:20])
        rec["state"].append([*env.agent.position, *env.block.position, env.block.angle % (2 * np.pi)])
        rec["reward"].append(r)
        rec["terminated"].append(done)

    record(obs, 0.0, False)
    rec["frames"].append(env._render_frame("rgb_array"))
    for t, a in enumerate(actions):
        obs, r, done, _ = env.step(a)
        record(obs, r, done)
        if (t + 1) % FRAME_EVERY == 0:
            rec["frames"].append(env._render_frame("rgb_array"))
        if done:
            break
    out = {k: np.asarray(v) for k, v in rec.items()}
    out["actions"] = np.asarray(actions[: len(rec["reward"]) - 1], dtype=np.float32)
    out["local_keypoints"] = env.kp_manager.local_keypoint_map["block"]
    return out


def goal_state() -> list[float]:
    """A reset_to_state that puts the block origin exactly on the goal (the angle is applied about the CoG)."""
    a = np.pi / 4
    cog = np.array([256.0, 256.0]) + np.array([-45.0 * np.sin(a), 45.0 * np.cos(a)])
    return [100.0, 450.0, float(cog[0]), float(cog[1] - 45.0), a]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dp-root", required=True, help="checkout of real-stanford/diffusion_policy")
    parser.add_argument("--dp-rev", default="unknown", help="commit of the diffusion_policy checkout (recorded only)")
    parser.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "data" / "pusht_reference.npz"))
    args = parser.parse_args()

    arrays: dict[str, np.ndarray] = {}
    episodes: list[dict] = []

    def add(name: str, ep: dict[str, np.ndarray], meta: dict) -> None:
        for k, v in ep.items():
            arrays[f"{name}/{k}"] = v
        episodes.append({"name": name, "steps": int(len(ep["reward"]) - 1), **meta})

    for seed in range(5):
        add(f"uniform{seed}", gym_pusht_episode(seed, uniform_actions(seed), N_STEPS),
            {"source": "gym-pusht", "seed": seed, "actions": "uniform"})
    for i, seed in enumerate((10, 11, 12)):
        add(f"push{i}", gym_pusht_episode(seed, None, 100, push_seed=seed),
            {"source": "gym-pusht", "seed": seed, "actions": "scripted pusher"})
    add("goal", gym_pusht_episode(None, np.array([[100.0, 450.0]], dtype=np.float32), 1, reset_to_state=goal_state()),
        {"source": "gym-pusht", "seed": None, "actions": "hold", "reset_to_state": goal_state()})
    for seed in (0, 1, 100000, 100001):
        add(f"dp{seed}", dp_episode(args.dp_root, seed, uniform_actions(seed)),
            {"source": "diffusion_policy PushTKeypointsEnv(legacy=True)", "seed": seed, "actions": "uniform"})

    np.savez_compressed(args.out, **arrays)
    versions = {p: version(p) for p in ("gym-pusht", "pymunk", "pygame", "shapely", "opencv-python", "numpy")}
    sidecar = {
        "generated_by": "tests/reference/make_pusht_reference.py",
        "command": "python tests/reference/make_pusht_reference.py --dp-root <diffusion_policy checkout> "
        "--dp-rev <commit>",
        "reference_venv": "python -m venv REF && REF/bin/pip install gym-pusht==0.1.8 scikit-image matplotlib",
        "diffusion_policy_rev": args.dp_rev,
        "python": sys.version.split()[0],
        "versions": versions,
        "episodes": episodes,
    }
    Path(args.out).with_suffix(".json").write_text(json.dumps(sidecar, indent=2) + "\n")
    print(f"wrote {args.out} ({Path(args.out).stat().st_size} bytes), {len(episodes)} episodes")


if __name__ == "__main__":
    main()
