"""PushTEnv against reference trajectories recorded from gym-pusht 0.1.8 and Diffusion Policy.

``tests/data/pusht_reference.npz`` was made by ``tests/reference/make_pusht_reference.py`` in a separate venv with
gym-pusht from PyPI (versions in the ``.json`` sidecar). Here the same seeds and actions are replayed.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pymunk
import pytest
from gymnasium.utils.env_checker import check_env

from fpg_gym.bench.env import bench_pusht
from fpg_gym.tasks.pusht import geometry as G
from fpg_gym.tasks.pusht.env import (
    OBS_TYPES,
    VERIFIED_PYGAME,
    VERIFIED_PYMUNK,
    PushTEnv,
    _pymunk_version_ok,
    pymunk_version,
)

DATA = Path(__file__).resolve().parents[2] / "data"
REF = np.load(DATA / "pusht_reference.npz")
META = json.loads((DATA / "pusht_reference.json").read_text())
EPISODES = {ep["name"]: ep for ep in META["episodes"]}
GYM_PUSHT = [n for n, ep in EPISODES.items() if ep["source"] == "gym-pusht"]
DP = [n for n, ep in EPISODES.items() if ep["source"].startswith("diffusion_policy")]

STATE_ATOL = 1e-9  # measured: 0.0 (bit-identical) with pymunk 6.6-6.11.1 and 7.0.0-7.3.1
PIN_HINT = f"(trajectories are verified for pymunk {VERIFIED_PYMUNK}; installed {pymunk_version()})"


def ref(name: str, key: str) -> np.ndarray:
    return REF[f"{name}/{key}"]


def replay(name: str, obs_type: str = "state", every_step=None):
    """Replay episode ``name``; returns the observations (reset + steps), rewards, terminated flags and infos."""
    ep = EPISODES[name]
    env = PushTEnv(obs_type=obs_type, reset_distribution="legacy" if name in DP else "gym-pusht")
    options = {"reset_to_state": ep["reset_to_state"]} if "reset_to_state" in ep else None
    obs, info = env.reset(seed=ep["seed"], options=options)
    out = {"obs": [obs], "reward": [0.0], "terminated": [False], "info": [info]}
    for action in ref(name, "actions"):
        obs, reward, terminated, truncated, info = env.step(action)
        assert truncated is False
        out["obs"].append(obs)
        out["reward"].append(reward)
        out["terminated"].append(terminated)
        out["info"].append(info)
    out["env"] = env
    return out


@pytest.mark.parametrize("name", GYM_PUSHT)
def test_matches_gym_pusht_state_rewards_info(name):
    run = replay(name)
    np.testing.assert_allclose(np.array(run["obs"]), ref(name, "state"), rtol=0, atol=STATE_ATOL, err_msg=PIN_HINT)
    np.testing.assert_allclose(run["reward"], ref(name, "reward"), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(run["terminated"], ref(name, "terminated"))
    infos = run["info"]
    assert set(infos[0]) == {"pos_agent", "vel_agent", "block_pose", "goal_pose", "n_contacts", "is_success"}
    assert all(set(i) == set(infos[0]) | {"coverage"} for i in infos[1:])
    for key in ("pos_agent", "vel_agent", "block_pose", "goal_pose"):
        np.testing.assert_allclose(np.array([i[key] for i in infos]), ref(name, key), rtol=0, atol=STATE_ATOL)
    np.testing.assert_array_equal([i["n_contacts"] for i in infos], ref(name, "n_contacts"))
    np.testing.assert_array_equal([i["is_success"] for i in infos], ref(name, "is_success"))
    np.testing.assert_allclose([i["coverage"] for i in infos[1:]], ref(name, "coverage")[1:], rtol=0, atol=1e-12)


def test_reference_covers_contacts_and_success():
    """The reference is only evidence if the block is pushed (contacts) and an episode succeeds."""
    assert sum(int(ref(n, "n_contacts").sum()) for n in GYM_PUSHT if n.startswith("push")) > 200
    assert ref("goal", "terminated")[-1] and ref("goal", "reward")[-1] == 1.0
    moved = [np.abs(ref(n, "state")[-1, 2:4] - ref(n, "state")[0, 2:4]).max() for n in GYM_PUSHT]
    assert max(moved) > 50


@pytest.mark.parametrize("name", ["uniform0", "push0", "push2"])
def test_environment_state_agent_pos_matches_gym_pusht(name):
    run = replay(name, obs_type="environment_state_agent_pos")
    env_state = np.array([o["environment_state"] for o in run["obs"]])
    np.testing.assert_allclose(env_state, ref(name, "env_state"), rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.array([o["agent_pos"] for o in run["obs"]]), ref(name, "state")[:, :2], atol=1e-9)


@pytest.mark.parametrize("name", DP)
def test_legacy_distribution_and_keypoints_match_diffusion_policy(name):
    run = replay(name, obs_type="keypoints")
    np.testing.assert_allclose(np.array(run["obs"]), ref(name, "keypoints"), rtol=0, atol=1e-9, err_msg=PIN_HINT)
    np.testing.assert_allclose(run["reward"], ref(name, "reward"), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(run["terminated"], ref(name, "terminated"))
    state = replay(name)["obs"]
    np.testing.assert_allclose(np.array(state), ref(name, "state"), rtol=0, atol=STATE_ATOL)


def test_dp_keypoint_constants():
    np.testing.assert_array_equal(G.DP_BLOCK_KEYPOINTS, ref(DP[0], "local_keypoints"))


def pixel_diff(ours: np.ndarray, theirs: np.ndarray) -> tuple[float, float]:
    """Mean absolute difference and fraction of pixels that differ in any channel."""
    d = np.abs(ours.astype(np.int16) - theirs.astype(np.int16))
    return float(d.mean()), float((d.max(axis=-1) > 0).mean())


def assert_same_pixels(ours: np.ndarray, theirs: np.ndarray) -> None:
    """Pixel-identical (as measured with pygame 2.6.x); even pymunk's few contact-marker pixels must match."""
    mean_abs, frac = pixel_diff(ours, theirs)
    assert ours.shape == theirs.shape and mean_abs == 0.0, (
        f"mean abs diff {mean_abs:.4f}, {100 * frac:.3f}% of pixels differ (verified pygame {VERIFIED_PYGAME})"
    )


@pytest.mark.parametrize("name", ["uniform0", "uniform2", "push0", "push1", "goal", "dp100001"])
def test_pixels_match_reference(name):
    """Frames drawn every step (incremental canvas), compared where the reference kept one."""
    run = replay(name, obs_type="pixels_agent_pos")
    steps = ref(name, "frame_steps") if name not in DP else np.arange(0, len(run["obs"]), 10)
    frames = np.array([run["obs"][t]["pixels"] for t in steps])
    assert frames.shape[1:] == (96, 96, 3) and frames.dtype == np.uint8
    assert_same_pixels(frames, ref(name, "frames"))
    if name in GYM_PUSHT:
        rendered = run["env"].render()
        assert rendered.shape == (680, 680, 3)
        assert_same_pixels(rendered, ref(name, "render"))


def test_pixels_obs_equal_for_pixels_and_pixels_agent_pos():
    a, b = PushTEnv(obs_type="pixels"), PushTEnv(obs_type="pixels_agent_pos")
    oa, _ = a.reset(seed=3)
    ob, _ = b.reset(seed=3)
    np.testing.assert_array_equal(oa, ob["pixels"])
    for action in ref("push1", "actions")[:5]:
        oa = a.step(action)[0]
        ob = b.step(action)[0]
    np.testing.assert_array_equal(oa, ob["pixels"])


def test_observation_sizes_and_render_size():
    env = PushTEnv(obs_type="pixels", observation_width=64, observation_height=48, visualization_width=200,
                   visualization_height=100)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (48, 64, 3) and env.observation_space.contains(obs)
    assert env.render().shape == (100, 200, 3)


@pytest.mark.parametrize("obs_type", OBS_TYPES)
def test_gymnasium_check_env(obs_type):
    env = PushTEnv(obs_type=obs_type)
    env.reset(seed=0)  # check_env's unseeded resets continue this stream (see the next test for why it matters)
    check_env(env, skip_render_check=False)


@pytest.mark.parametrize("obs_type", ["keypoints", "environment_state_agent_pos"])
def test_block_points_can_leave_the_declared_box_as_in_gym_pusht(obs_type):
    """The spaces are gym-pusht's / Diffusion Policy's Box(0, 512); block points near a wall lie outside it."""
    env = PushTEnv(obs_type=obs_type)
    obs, _ = env.reset(seed=63)
    points = obs if obs_type == "keypoints" else obs["environment_state"]
    assert obs not in env.observation_space and points.max() > 512.0
    assert points.max() < 520.0 and points.min() > -8.0  # a few units, not a broken state
    assert env.reset(seed=0)[0] in env.observation_space


def test_gym_make_spec_and_time_limit():
    """Through ``gym.make`` as ``fpg/PushT-v0`` will be registered (a test-local id here)."""
    env_id = "fpg_test/PushT-v0"
    if env_id not in gym.registry:
        gym.register(env_id, entry_point=PushTEnv, max_episode_steps=300)
    env = gym.make(env_id, obs_type="keypoints")
    check_env(env.unwrapped)
    obs, _ = env.reset(seed=0)
    hold = obs[-2:].astype(np.float32)
    for t in range(300):
        _, _, terminated, truncated, _ = env.step(hold)
        assert not terminated and truncated == (t == 299)


@pytest.mark.parametrize("obs_type", OBS_TYPES)
def test_sb3_check_env(obs_type):
    import warnings

    from stable_baselines3.common import env_checker as sb3_checker

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # sb3 advises on image spaces / action normalisation; not errors
        sb3_checker.check_env(PushTEnv(obs_type=obs_type), warn=True)


@pytest.mark.parametrize("distribution", ["gym-pusht", "legacy"])
def test_reset_deterministic_and_in_range(distribution):
    env = PushTEnv(reset_distribution=distribution)
    first = [env.reset(seed=s)[0] for s in range(20)]
    again = [env.reset(seed=s)[0] for s in range(20)]
    np.testing.assert_array_equal(first, again)
    agent = np.array(first)[:, :2]
    assert agent.min() >= 50 and agent.max() < 450 and np.all(agent == np.round(agent))
    # unseeded resets continue the seeded stream reproducibly
    env.reset(seed=7)
    a = [env.reset()[0] for _ in range(3)]
    env.reset(seed=7)
    b = [env.reset()[0] for _ in range(3)]
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[0], a[1])


def test_distributions_differ():
    s_new = PushTEnv().reset(seed=0)[0]
    s_old = PushTEnv(reset_distribution="legacy").reset(seed=0)[0]
    np.testing.assert_array_equal(s_new[:2], [390.0, 304.0])  # gym-pusht 0.1.8, seed 0
    np.testing.assert_array_equal(s_old[:2], [222.0, 97.0])  # Diffusion Policy, seed 0
    assert not np.allclose(s_new, s_old)


def test_reset_to_state_applies_angle_about_cog():
    env = PushTEnv()
    obs, info = env.reset(options={"reset_to_state": [0.0, 10.0, 20.0, 30.0, 1.0]})
    # gym-pusht's documented example: the position is set before the angle
    np.testing.assert_allclose(obs, [0.0, 10.0, 57.866196, 50.686398, 1.0], atol=1e-5)
    assert info["is_success"] is False


def test_goal_state_is_success_and_terminates():
    env = PushTEnv()
    env.reset(options={"reset_to_state": EPISODES["goal"]["reset_to_state"]})
    np.testing.assert_allclose(env.block.position, G.GOAL_POSE[:2], atol=1e-9)
    _, reward, terminated, truncated, info = env.step(np.array([100.0, 450.0]))
    assert reward == 1.0 and terminated and not truncated and info["is_success"] and info["coverage"] > 0.99


def test_physics_constants():
    env = PushTEnv()
    env.reset(seed=0)
    block, agent = env.block, env.agent
    assert block.mass == 1.0 and block.moment == pytest.approx(3000.0)
    assert tuple(block.center_of_gravity) == G.BLOCK_COG
    assert agent.body_type == pymunk.Body.KINEMATIC
    assert env.space.damping == 0.0 and tuple(env.space.gravity) == (0.0, 0.0)
    assert all(s.friction == 0.0 for s in env.space.shapes)
    hull = np.array([tuple(v) for shape in env._block_shapes for v in shape.get_vertices()])
    np.testing.assert_array_equal(hull, G.corner_keypoints((0.0, 0.0), 0.0))  # pymunk's vertex order
    assert G.N_SUBSTEPS == 10 and env.metadata["render_fps"] == 10


def test_block_cog_and_damping_kwargs():
    env = PushTEnv(block_cog=(0.0, 30.0), damping=0.5)
    env.reset(seed=0)
    assert tuple(env.block.center_of_gravity) == (0.0, 30.0) and env.space.damping == 0.5
    np.testing.assert_array_equal(env.reset(seed=0)[0][:2], PushTEnv().reset(seed=0)[0][:2])


def test_out_of_bounds_actions_are_not_clipped():
    env = PushTEnv()
    env.reset(seed=0)
    for _ in range(30):
        obs, *_ = env.step(np.array([-100.0, 700.0]))
    assert obs[0] < -50 and obs[1] > 650  # the kinematic agent follows the target out of the arena
    assert 0 < obs[2] < 512 and 0 < obs[3] < 512


def test_float32_and_list_actions_equivalent():
    a, b = PushTEnv(), PushTEnv()
    a.reset(seed=1)
    b.reset(seed=1)
    act = np.array([123.25, 321.5], dtype=np.float32)
    np.testing.assert_array_equal(a.step(act)[0], b.step([123.25, 321.5])[0])


@pytest.mark.parametrize("action", [np.zeros(3), np.zeros((1, 2)), 5.0, [np.nan, 1.0], [np.inf, 0.0]])
def test_bad_actions_raise(action):
    env = PushTEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"\(2,\)|finite"):
        env.step(action)


def test_step_before_reset_raises():
    with pytest.raises(RuntimeError, match="reset"):
        PushTEnv().step(np.zeros(2))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"obs_type": "rgb"},
        {"render_mode": "ansi"},
        {"reset_distribution": "dp"},
        {"block_cog": (1.0,)},
        {"block_cog": (np.nan, 0.0)},
        {"damping": -0.1},
        {"damping": math.inf},
        {"observation_width": 0},
        {"visualization_height": 2.5},
    ],
)
def test_bad_kwargs_raise_value_error(kwargs):
    with pytest.raises(ValueError):
        PushTEnv(**kwargs)


def test_unknown_kwarg_and_positional_raise_type_error():
    with pytest.raises(TypeError):
        PushTEnv(obs_typ="state")
    with pytest.raises(TypeError):
        PushTEnv("state")


@pytest.mark.parametrize("options", [{"reset_to_state": [1, 2, 3]}, {"reset_to_state": [np.nan] * 5}, {"foo": 1}])
def test_bad_reset_options_raise(options):
    with pytest.raises(ValueError):
        PushTEnv().reset(options=options)


def test_render_mode_none_returns_none():
    env = PushTEnv(render_mode=None)
    env.reset(seed=0)
    assert env.render() is None


def test_pymunk_version_guard():
    assert _pymunk_version_ok("6.6.0") and _pymunk_version_ok("7.3.1") and not _pymunk_version_ok("7.4.0")
    assert not _pymunk_version_ok("6.2.1") and not _pymunk_version_ok("dev")
    assert _pymunk_version_ok(pymunk_version()), f"installed pymunk {pymunk_version()} is not in {VERIFIED_PYMUNK}"


def test_bench_pusht_smoke():
    res = bench_pusht(steps=20, obs_types=("state", "keypoints", "pixels"))
    assert set(res) == {"state", "keypoints", "pixels"} and all(v > 0 for v in res.values())
    with pytest.raises(ValueError):
        bench_pusht(steps=0)
    with pytest.raises(ValueError):
        bench_pusht(steps=5, obs_types=("rgb",))


def test_reward_is_numpy_float64_like_gym_pusht():
    """gym-pusht 0.1.8 returns ``np.clip(coverage / 0.95, 0, 1)``: a numpy.float64 (a float subclass)."""
    env = PushTEnv(obs_type="state")
    env.reset(seed=0)
    _, reward, *_ = env.step(np.array([256.0, 256.0]))
    assert type(reward) is np.float64 and isinstance(reward, float)
    import gymnasium as gym

    env = gym.make("fpg/PushT-v0")
    env.reset(seed=0)
    _, reward, *_ = env.step(np.array([256.0, 256.0]))
    assert type(reward) is np.float64
    assert PushTEnv.metadata["render_modes"] == ["rgb_array", "human"]


def test_human_render_mode_steps_and_renders(monkeypatch):
    """A pygame window (SDL's dummy video driver here, so no display is needed), as gym-pusht's human mode."""
    pytest.importorskip("pygame", reason="render_mode='human' needs pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    import gymnasium as gym

    env = gym.make("fpg/PushT-v0", obs_type="pixels_agent_pos", render_mode="human")
    obs, _ = env.reset(seed=3)
    assert obs["pixels"].shape == (96, 96, 3) and obs["pixels"].dtype == np.uint8  # pixels still observed
    window = env.unwrapped._window
    assert window is not None and window.get_size() == (512, 512)
    for _ in range(3):
        obs, reward, *_ = env.step(np.array([200.0, 300.0]))
        assert env.render() is None
    frame = np.transpose(np.array(__import__("pygame").surfarray.pixels3d(window)), (1, 0, 2))
    env.unwrapped.render_mode = "rgb_array"  # the same state, drawn into an array, is what the window shows
    canvas = env.unwrapped._image(512, 512, draw_action=False)
    np.testing.assert_array_equal(frame, canvas)
    env.close()
    assert env.unwrapped._window is None


def test_lerobot_plugin_registers_the_id_lerobot_eval_makes():
    """What ``lerobot-eval --env.type=pusht --env.task=FPG-PushT-v0 --env.discover_packages_path=PLUGIN`` does
    with our side, without LeRobot: import the package and walk its submodules (``lerobot.configs.parser.load_plugin``),
    then ``gym.make("gym_pusht/FPG-PushT-v0", disable_env_checker=True, **PushtEnv().gym_kwargs)`` with LeRobot 0.6.1's
    defaults."""
    import importlib
    import pkgutil

    plugin = importlib.import_module("fpg_gym.envs.lerobot_plugin")
    assert [m.name for m in pkgutil.iter_modules(plugin.__path__)] == []  # a package: LeRobot needs __path__
    assert plugin.GYM_PUSHT_ALIAS == "gym_pusht/FPG-PushT-v0" and "gym_pusht/PushT-v0" not in gym.registry
    lerobot_gym_kwargs = {"obs_type": "pixels_agent_pos", "render_mode": "rgb_array", "visualization_width": 384,
                          "visualization_height": 384, "max_episode_steps": 300}
    env = gym.make(plugin.GYM_PUSHT_ALIAS, disable_env_checker=True, **lerobot_gym_kwargs)
    ours = gym.make("fpg/PushT-v0", **lerobot_gym_kwargs)
    assert env.spec.max_episode_steps == 300 and env.observation_space == ours.observation_space
    assert env.observation_space["pixels"].shape == (96, 96, 3) and env.action_space == ours.action_space
    (obs, _), (obs2, _) = env.reset(seed=7), ours.reset(seed=7)
    np.testing.assert_array_equal(obs["pixels"], obs2["pixels"])
    assert env.render().shape == (384, 384, 3)
    from fpg_gym.evaluation.metrics import episode_metrics_for

    assert episode_metrics_for(plugin.GYM_PUSHT_ALIAS) is episode_metrics_for("fpg/PushT-v0")
