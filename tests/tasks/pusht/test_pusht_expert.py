"""PushT expert, replay-buffer store (Diffusion Policy's layout) and training windows."""

from __future__ import annotations

import numpy as np
import pytest
import zarr  # noqa: E402

from fpg_gym.tasks.pusht import geometry as G  # noqa: E402
from fpg_gym.tasks.pusht.data import (  # noqa: E402
    PushTReplay,
    PushTWindows,
    collect_pusht,
    dp_optimal_chunks,
    load_pusht_replay,
)
from fpg_gym.tasks.pusht.env import PushTEnv  # noqa: E402
from fpg_gym.tasks.pusht.expert import PushTExpert, PushTSim, WorldState, keypoint_error, run_expert_episode  # noqa: E402


@pytest.fixture(scope="module")
def expert() -> PushTExpert:
    return PushTExpert()


@pytest.mark.parametrize("seed", [3, 21])
def test_expert_solves_fixed_seeds(expert: PushTExpert, seed: int) -> None:
    ep, _ = run_expert_episode(seed, expert)
    assert ep.success and len(ep) < 300
    assert ep.max_reward == pytest.approx(1.0)
    # piecewise-smooth targets: small steps while pushing, bounded jumps (travel speed plus feed-forward lead)
    jumps = np.linalg.norm(np.diff(ep.actions, axis=0), axis=1)
    assert np.median(jumps) < 15.0 and np.max(jumps) < 6 * expert.travel_speed


def test_expert_is_deterministic(expert: PushTExpert) -> None:
    a, _ = run_expert_episode(21, expert, max_steps=60)
    b, _ = run_expert_episode(21, PushTExpert(), max_steps=60)
    np.testing.assert_array_equal(a.actions, b.actions)
    np.testing.assert_array_equal(a.states, b.states)


def test_sim_restore_reproduces_env_steps(expert: PushTExpert) -> None:
    env = PushTEnv(obs_type="state", render_mode=None)
    env.reset(seed=3)
    expert.reset(env)
    sim = PushTSim()
    worst = 0.0
    for _ in range(60):  # includes pushes (contacts)
        action = expert.act(env)
        sim.load(WorldState.of(env))
        sim.step(action)
        env.step(action)
        a = np.array([*env.agent.position, *env.block.position, env.block.angle])
        b = np.array([*sim.agent.position, *sim.block.position, sim.block.angle])
        worst = max(worst, float(np.abs(a - b).max()))
    assert worst < 1e-9


def test_keypoint_error_zero_at_goal() -> None:
    assert keypoint_error(G.GOAL_POSE[:2], G.GOAL_POSE[2]) == pytest.approx(0.0, abs=1e-12)
    assert keypoint_error((G.GOAL_POSE[0] + 3.0, G.GOAL_POSE[1]), G.GOAL_POSE[2]) == pytest.approx(3.0)


@pytest.fixture(scope="module")
def small_store(tmp_path_factory) -> tuple:
    out = tmp_path_factory.mktemp("pusht") / "demo.zarr"
    summary = collect_pusht(2, out, seed_start=5, keep_failures=True, max_steps=15, progress=False)
    return out, summary


def test_store_layout_matches_diffusion_policy(small_store) -> None:
    out, summary = small_store
    assert summary["episodes"] == 2 and summary["steps"] == 30
    root = zarr.open(str(out), mode="r")
    assert set(root["data"].keys()) == {"state", "keypoint", "action", "n_contacts"}
    shapes = {"state": (30, 5), "keypoint": (30, 9, 2), "action": (30, 2), "n_contacts": (30, 1)}
    for key, shape in shapes.items():
        arr = root["data"][key]
        assert arr.shape == shape and arr.dtype == np.float32
        assert arr.chunks == dp_optimal_chunks(shape, np.float32)
        assert arr.compressor.cname == "lz4"
    ends = root["meta/episode_ends"]
    assert ends.dtype == np.int64 and ends.compressor is None
    np.testing.assert_array_equal(ends[:], [15, 30])
    np.testing.assert_array_equal(root["meta/episode_seeds"][:], [5, 6])
    assert root.attrs["format"] == "fpg-gym-pusht-replay"


def test_store_round_trip(small_store) -> None:
    out, _ = small_store
    replay = load_pusht_replay(out)
    root = zarr.open(str(out), mode="r")
    np.testing.assert_array_equal(replay.state, root["data/state"][:])
    np.testing.assert_array_equal(replay.action, root["data/action"][:])
    assert replay.n_episodes == 2 and replay.n_steps == 30
    assert replay.obs.shape == (30, 20)


def test_images_flag(tmp_path) -> None:
    collect_pusht(1, tmp_path / "img.zarr", seed_start=5, keep_failures=True, max_steps=3, images=True,
                  progress=False)
    img = zarr.open(str(tmp_path / "img.zarr"), mode="r")["data/img"]
    assert img.shape == (3, 96, 96, 3) and img.dtype == np.float32
    assert 0 <= float(img[:].min()) and float(img[:].max()) <= 255


def test_reader_accepts_diffusion_policy_store(tmp_path) -> None:
    """A store as Diffusion Policy's ReplayBuffer writes it (extra keys, its chunks, no attributes), also zipped."""
    import numcodecs

    rng = np.random.default_rng(0)
    n = 40
    path = tmp_path / "pusht_cchi_v7_replay.zarr"
    root = zarr.open_group(str(path), mode="w")
    data = root.create_group("data")
    cpr = numcodecs.Blosc(cname="lz4", clevel=5, shuffle=numcodecs.Blosc.NOSHUFFLE)
    for key, shape in {"state": (5,), "keypoint": (9, 2), "action": (2,), "n_contacts": (1,),
                       "img": (96, 96, 3)}.items():
        data.array(key, rng.uniform(0, 255, (n, *shape)).astype(np.float32), chunks=(16, *shape), compressor=cpr)
    root.create_group("meta").array("episode_ends", np.array([25, 40], dtype=np.int64), chunks=(2,))
    replay = load_pusht_replay(path)
    assert replay.n_episodes == 2 and replay.state.shape == (40, 5)
    np.testing.assert_array_equal(replay.keypoint, data["keypoint"][:])
    # zipped (as distributed)
    zpath = tmp_path / "replay.zarr.zip"
    with zarr.ZipStore(str(zpath), mode="w") as store:
        zarr.copy_store(zarr.DirectoryStore(str(path)), store)
    np.testing.assert_array_equal(load_pusht_replay(zpath).action, replay.action)


def test_reader_rejects_other_stores(tmp_path) -> None:
    root = zarr.open_group(str(tmp_path / "x.zarr"), mode="w")
    root.create_group("data").array("action", np.zeros((3, 2), np.float32))
    with pytest.raises(ValueError, match="lacks"):
        load_pusht_replay(tmp_path / "x.zarr")


def _synthetic_replay(lengths: list[int]) -> PushTReplay:
    n = sum(lengths)
    t = np.arange(n, dtype=np.float32)
    state = np.stack([t, t + 0.5, t, t, t], axis=1)
    keypoint = np.repeat(t[:, None, None], 9, axis=1).repeat(2, axis=2)
    return PushTReplay(state, keypoint, np.stack([t, -t], axis=1), np.cumsum(lengths).astype(np.int64), {})


def test_windows_edge_padding() -> None:
    replay = _synthetic_replay([20, 18])
    win = PushTWindows(replay, horizon=16, pad_before=1, pad_after=7)
    # Diffusion Policy's SequenceSampler: starts -pad_before .. len - horizon + pad_after per episode
    assert len(win) == (20 - 16 + 7 + 1 + 1) + (18 - 16 + 7 + 1 + 1)
    np.testing.assert_array_equal(win.index[0], [0, 0, *range(1, 15)])
    np.testing.assert_array_equal(win.index[11], [*range(10, 20), *[19] * 6])
    np.testing.assert_array_equal(win.index[12], [*range(11, 20), *[19] * 7])  # last window of episode 0
    np.testing.assert_array_equal(win.index[13], [20, 20, *range(21, 35)])  # first of episode 1
    obs, action = win[np.array([0, 12])]
    assert obs.shape == (2, 16, 20) and action.shape == (2, 16, 2)
    np.testing.assert_array_equal(action[0, :2, 0], [0, 0])
    np.testing.assert_array_equal(obs[1, -1, -2:], [19, 19.5])  # agent position = state[:, :2]


def test_dataset_obs_equals_env_keypoint_obs(small_store) -> None:
    out, _ = small_store
    replay = load_pusht_replay(out)
    seeds = zarr.open(str(out), mode="r")["meta/episode_seeds"][:]
    for i, seed in enumerate(seeds):
        sl = replay.episode_slice(i)
        env = PushTEnv(obs_type="keypoints", render_mode=None)  # same physics, keypoint observations
        obs, _ = env.reset(seed=int(seed))
        expert = PushTExpert()
        expert.reset(env)
        for t in range(sl.start, sl.stop):
            np.testing.assert_allclose(replay.obs[t], obs, rtol=0, atol=1e-3)  # stored as float32
            action = expert.act(env)
            np.testing.assert_allclose(replay.action[t], action, rtol=0, atol=1e-3)
            obs, *_ = env.step(action)
