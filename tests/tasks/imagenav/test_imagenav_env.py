"""fpg/ImageNav-v0: spaces, API checkers, determinism, client hygiene, controller, camera and input errors."""

from __future__ import annotations

import glob
import math
import os
import subprocess
import sys
import tempfile
import textwrap
import warnings

import gymnasium as gym
import numpy as np
import pybullet as p
import pytest

import fpg_gym  # noqa: F401  (registers the envs)
from fpg_gym.tasks.imagenav import render as render_module
from fpg_gym.tasks.imagenav.env import ImageNavEnv
from fpg_gym.tasks.imagenav.render import bench_render
from fpg_gym.tasks.imagenav.robot import DT, V_MAX, W_MAX, track_waypoint, waypoint_velocity
from fpg_gym.tasks.imagenav.routes import ROUTE_SUITE, SUITE_ROUTES, SUITE_SCENES, Route, list_routes
from fpg_gym.tasks.imagenav.scenes import ROBOT_RADIUS, get_scene, list_scenes

ROUTE = "indoor-1-0"
INFO_KEYS = {"pose", "goal_pose", "collisions", "path_length", "shortest_path_length", "distance_to_goal",
             "is_success", "spl", "node_index", "route_id", "scene_id"}


@pytest.fixture
def env():
    e = gym.make("fpg/ImageNav-v0")
    yield e
    e.close()


def test_suite_is_fixed_and_versioned():
    assert ROUTE_SUITE == "v0"
    assert len(list_routes("open")) == 9 and len(list_routes("indoor")) == 10
    assert list_routes() == list(SUITE_ROUTES)
    assert list_scenes() == [f"open-{i}" for i in range(3)] + [f"indoor-{i}" for i in range(5)]
    for sid, fingerprint in SUITE_SCENES.items():  # a change of the generators must bump ROUTE_SUITE
        assert get_scene(sid).fingerprint() == fingerprint, sid
    for rid in list_routes():
        r = SUITE_ROUTES[rid]
        scene = get_scene(r.scene_id)
        assert not scene.collides(r.start[:2]) and not scene.collides(r.goal[:2])


def test_validation_routes_are_fixed_and_apart_from_the_suite(env):
    from fpg_gym.tasks.imagenav.routes import get_route, list_validation_routes, validation_route
    from fpg_gym.tasks.imagenav.settings import ImageNavEvalSettings

    ids = list_validation_routes(16)
    assert ids == [f"val-{k}" for k in range(16)]
    routes = [get_route(r) for r in ids]
    assert routes == [validation_route(k) for k in range(16)]  # deterministic
    assert [r.scene_id for r in routes] == list(SUITE_SCENES) * 2  # two per suite scene
    for route in routes:
        assert route.suite == "validation" and not get_scene(route.scene_id).collides(route.start[:2])
        for test in SUITE_ROUTES.values():  # never a test route's start and goal
            assert (np.hypot(*np.subtract(route.start[:2], test.start[:2])) >= 1.0
                    or np.hypot(*np.subtract(route.goal[:2], test.goal[:2])) >= 1.0)
    obs, info = env.reset(seed=0, options={"route": "val-3"})
    assert info["route_id"] == "val-3" and info["scene_id"] == routes[3].scene_id
    assert ImageNavEvalSettings(route_set="validation", validation_routes=4).route_ids() == ids[:4]
    assert ImageNavEvalSettings(routes=("val-2", ROUTE)).route_ids() == ["val-2", ROUTE]
    with pytest.raises(ValueError, match="validation ids"):
        ImageNavEvalSettings(routes=("val-x",))
    with pytest.raises(ValueError, match="route_set must be"):
        ImageNavEvalSettings(route_set="test")
    with pytest.raises(ValueError, match="count must be an integer >= 1"):
        list_validation_routes(0)


def test_spaces_obs_and_info(env):
    obs, info = env.reset(seed=0, options={"route": ROUTE})
    space = env.observation_space
    assert set(obs) == {"image", "context", "goal_image", "subgoal_image", "depth"}
    assert obs["image"].shape == (96, 96, 3) and obs["image"].dtype == np.uint8
    assert obs["context"].shape == (3, 96, 96, 3) and obs["context"].dtype == np.uint8
    assert obs["depth"].shape == (96, 96) and obs["depth"].dtype == np.float32
    assert space.contains(obs)
    assert all((obs["context"][i] == obs["image"]).all() for i in range(3))  # first frame repeated
    assert INFO_KEYS <= set(info)
    assert info["route_id"] == ROUTE and info["scene_id"] == "indoor-1"
    assert info["pose"].shape == (3,) and info["pose"].dtype == np.float64
    topo = env.unwrapped.topomap
    assert topo.dtype == np.uint8 and topo.shape[1:] == (96, 96, 3)
    assert (obs["goal_image"] == topo[-1]).all() and info["num_nodes"] == len(topo)
    # nodes at most node_spacing apart along the path
    assert info["shortest_path_length"] / (len(topo) - 1) <= 1.0 + 1e-9
    frames = [obs["image"]]
    for _ in range(4):
        obs, *_ = env.step(np.array([0.12, 0.0], np.float32))
        frames.append(obs["image"])
    assert (obs["context"] == np.stack(frames[-4:-1])).all()  # oldest first
    env_nd = gym.make("fpg/ImageNav-v0", depth=False)
    obs, _ = env_nd.reset(seed=0)
    assert "depth" not in obs and env_nd.observation_space.contains(obs)
    env_nd.close()


def test_gymnasium_check_env():
    from gymnasium.utils.env_checker import check_env

    e = ImageNavEnv(route=ROUTE, render_mode="rgb_array")
    try:
        check_env(e, skip_render_check=False)
    finally:
        e.close()


def test_sb3_check_env():
    from stable_baselines3.common import env_checker as sb3_checker
    e = gym.make("fpg/ImageNav-v0", route=ROUTE)
    try:
        with warnings.catch_warnings():
            # SB3 only *warns* that (3, 96, 96, 3) context and (96, 96) depth are neither images nor vectors
            warnings.simplefilter("ignore", UserWarning)
            sb3_checker.check_env(e, warn=True)
    finally:
        e.close()


def _rollout(seed: int, route: str | None, steps: int = 12):
    e = gym.make("fpg/ImageNav-v0", route=route)
    try:
        rng = np.random.default_rng(0)
        obs, info = e.reset(seed=seed)
        out = [(obs, info)]
        for _ in range(steps):
            obs, r, term, trunc, info = e.step(rng.uniform(-0.3, 0.3, 2).astype(np.float32))
            out.append((obs, {**info, "reward": r}))
    finally:
        e.close()
    return out


def _same(a, b) -> bool:
    for (oa, ia), (ob, ib) in zip(a, b, strict=True):
        if set(oa) != set(ob) or any(not np.array_equal(oa[k], ob[k]) for k in oa):
            return False
        if set(ia) != set(ib) or any(not np.array_equal(np.asarray(ia[k]), np.asarray(ib[k])) for k in ia):
            return False
    return True


def test_deterministic_per_seed_and_route():
    assert _same(_rollout(3, ROUTE), _rollout(3, ROUTE))
    assert _same(_rollout(5, None), _rollout(5, None))  # route drawn from the seed
    a, b = _rollout(0, None, 0), _rollout(1, None, 0)
    routes = {r[0][1]["route_id"] for r in (a, b)} | {_rollout(s, None, 0)[0][1]["route_id"] for s in range(2, 6)}
    assert len(routes) > 1  # the seed does choose among routes


def test_no_leaked_pybullet_clients():
    def connected() -> set[int]:
        return {i for i in range(256) if p.isConnected(i)}

    before = connected()  # clients other code in this process may hold
    topomap = [np.zeros((96, 96, 3), np.uint8)]  # a user map: no topological rendering, fast resets
    ids = []
    for i in range(200):
        e = gym.make("fpg/ImageNav-v0", route=list_routes()[i % 19])
        e.reset(seed=i, options={"topomap": topomap})
        cid = e.unwrapped._renderer.client
        assert p.getConnectionInfo(cid)["isConnected"] == 1
        ids.append(cid)
        e.close()
        assert p.getConnectionInfo(cid)["isConnected"] == 0
        e.close()  # idempotent
    assert all(p.getConnectionInfo(c)["isConnected"] == 0 for c in set(ids))
    assert connected() == before
    assert max(ids) < len(before) + 2  # ids are reused: nothing stayed connected
    fresh = p.connect(p.DIRECT)
    try:
        assert fresh < len(before) + 2
    finally:
        p.disconnect(fresh)


@pytest.fixture
def private_tmp(tmp_path, monkeypatch):
    """A temporary-files root of this test's own (inherited by forked and spawned workers), so that texture
    folders of other processes on the machine cannot make the counts below flaky."""
    root = tmp_path / "tmp"
    root.mkdir()
    monkeypatch.setenv("TMPDIR", str(root))
    monkeypatch.setattr(tempfile, "tempdir", str(root))
    return root


def _texture_dirs(root) -> set[str]:
    return set(glob.glob(os.path.join(str(root), "fpg_imagenav_tex_*")))


def test_texture_dir_shared_while_in_use_and_removed_on_close(private_tmp):
    """Two envs of one process share one texture folder; it outlives the first close and goes with the last.

    Runs in a fresh interpreter so that a renderer left open by any other test cannot hold the folder.
    """
    code = textwrap.dedent("""
        import glob, os
        import gymnasium as gym
        import numpy as np
        import fpg_gym

        def dirs():
            return set(glob.glob(os.path.join(os.environ["TMPDIR"], "fpg_imagenav_tex_*")))

        a, b = gym.make("fpg/ImageNav-v0"), gym.make("fpg/ImageNav-v0")
        a.reset(seed=0, options={"route": "indoor-1-0"})
        first = dirs()
        assert len(first) == 1, first
        b.reset(seed=0, options={"route": "open-0-0"})  # another scene: its textures go to the same folder
        assert dirs() == first and len(os.listdir(next(iter(first)))) == 4, os.listdir(next(iter(first)))
        a.close()
        assert dirs() == first, "removed while b still uses it"
        b.reset(seed=1, options={"route": "indoor-0-0"})  # b can still load new scenes
        b.step(np.zeros(2, np.float32))
        b.close()
        assert dirs() == set(), dirs()
        b.close()  # idempotent
        a.reset(seed=0, options={"route": "indoor-1-0"})  # a closed env can be used again: a new folder
        assert len(dirs()) == 1
        a.close()
        assert dirs() == set(), dirs()
        print("ok")
    """)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         env={**os.environ, "TMPDIR": str(private_tmp)})
    assert res.returncode == 0 and res.stdout == "ok\n", res.stderr
    assert _texture_dirs(private_tmp) == set()


def test_async_vector_env_workers_remove_their_texture_dirs(private_tmp):
    envs = gym.vector.AsyncVectorEnv([lambda: gym.make("fpg/ImageNav-v0")] * 2)
    try:
        envs.reset(seed=0)
        envs.step(np.zeros((2, 2), np.float32))
        assert len(_texture_dirs(private_tmp)) == 2  # one per worker process
    finally:
        envs.close()
    assert _texture_dirs(private_tmp) == set()


def test_no_pybullet_banner_and_no_lost_output(tmp_path):
    """Making and using fpg/ImageNav-v0 in a fresh process prints nothing; output before and after is kept."""
    code = textwrap.dedent("""
        import os, sys
        print("out-before")
        print("err-before", file=sys.stderr)
        os.write(1, b"raw-before\\n")
        import gymnasium as gym
        import fpg_gym
        env = gym.make("fpg/ImageNav-v0")
        env.reset(seed=0)
        env.close()
        assert "pybullet" in sys.modules
        print("out-after")
        print("err-after", file=sys.stderr)
    """)
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    env.pop("PYTHONUNBUFFERED", None)  # block-buffered pipes, as in a real run piped to a file
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env)
    assert res.returncode == 0, res.stderr
    # (os.write bypasses Python's buffer, so it may come first: compare the lines, not their order)
    assert sorted(res.stdout.splitlines(keepends=True)) == ["out-after\n", "out-before\n", "raw-before\n"]
    assert "pybullet build time" not in res.stderr, res.stderr
    assert res.stderr.startswith("err-before\n") and res.stderr.endswith("err-after\n"), res.stderr
    quiet = subprocess.run([sys.executable, "-c", "import gymnasium as gym, fpg_gym; "
                            "gym.make('fpg/ImageNav-v0').reset(seed=0)"],
                           capture_output=True, text=True, timeout=300, env=env)
    assert quiet.returncode == 0, quiet.stderr
    assert quiet.stdout == ""


def test_quiet_import_keeps_other_output(tmp_path, monkeypatch, capfd):
    """Only the banner is dropped from what an import writes to descriptors 1 and 2."""
    (tmp_path / "fpg_fake_banner_mod.py").write_text(
        "import os\n"
        "os.write(1, b'keep-out\\npybullet build time: Jan  1 2000 00:00:00\\n')\n"
        "os.write(2, b'pybullet build time: Jan  1 2000 00:00:00\\nkeep-err\\n')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "fpg_fake_banner_mod", raising=False)
    mod = render_module._import_quietly("fpg_fake_banner_mod", render_module._PYBULLET_BANNER)
    assert mod is sys.modules["fpg_fake_banner_mod"]
    out, err = capfd.readouterr()
    assert out == "keep-out\n" and err == "keep-err\n"
    os.write(1, b"after\n")  # descriptors restored
    assert capfd.readouterr().out == "after\n"


def test_bench_render_runs():
    out = bench_render(frames=5)
    assert {"frames", "seconds", "fps", "width", "height", "scene_id", "renderer"} <= set(out)
    assert out["frames"] == 5 and out["fps"] > 0 and (out["width"], out["height"]) == (96, 96)


def test_controller_limits_and_turn_in_place():
    v, w = waypoint_velocity((0.125, 0.0))
    assert v == pytest.approx(V_MAX) and w == 0.0
    v, w = waypoint_velocity((1.0, 1.0))
    assert 0 < v <= V_MAX + 1e-12 and 0 < w <= W_MAX + 1e-12
    v, w = waypoint_velocity((-0.5, 0.1))  # behind, to the left: turn left in place
    assert v == 0.0 and w == pytest.approx(W_MAX)
    assert waypoint_velocity((0.0, 0.0)) == (0.0, 0.0)
    scene = get_scene("open-0")
    pose = np.array(SUITE_ROUTES["open-0-0"].start)
    new, blocked, moved = track_waypoint(scene, pose, (0.0, 0.05))  # arc to a point 5 cm to the left
    assert not blocked and moved > 0
    assert math.hypot(*(new[:2] - pose[:2])) <= V_MAX * DT + 1e-9


def test_collision_counts_contact_events_and_never_penetrates():
    scene = get_scene("indoor-1")
    # start 0.6 m in front of the west outer wall, facing it
    x0 = -scene.half + 0.12 + 0.6
    ys = np.linspace(-scene.half + 1, scene.half - 1, 50)
    y0 = next(y for y in ys if scene.clearance((x0, y)) > 0.55 and scene.clearance((x0 - 0.4, y)) > 0.15)
    route = Route("wall-test", "indoor-1", (x0, float(y0), math.pi), (x0 + 0.1, float(y0) + 0.1, 0.0))
    e = ImageNavEnv(route=route, max_collisions=3)
    try:
        e.reset(seed=0)
        infos = []
        for _ in range(12):  # drive into the wall: one contact event while pushing
            _, _, term, _, info = e.step(np.array([0.125, 0.0], np.float32))
            infos.append(info)
            assert scene.clearance(info["pose"][:2]) >= ROBOT_RADIUS - 1e-9
        assert infos[-1]["collisions"] == 1 and infos[-1]["collided"]
        assert not term
        # back off (turn around and leave towards the east), then come back: a second event

        def towards(x: float, y: float) -> np.ndarray:
            px, py, yaw = e._pose
            dx, dy = x - px, y - py
            local = np.array([math.cos(yaw) * dx + math.sin(yaw) * dy, -math.sin(yaw) * dx + math.cos(yaw) * dy])
            return (local * min(1.0, 0.1 / np.hypot(*local))).astype(np.float32)

        for _ in range(16):
            _, _, _, _, info = e.step(towards(x0 + 2.0, float(y0)))
        assert not info["collided"] and info["collisions"] == 1
        for _ in range(16):
            _, _, term, _, info = e.step(towards(x0 - 2.0, float(y0)))
        assert info["collisions"] == 2
    finally:
        e.close()


def test_camera_depth_and_backprojection(env):
    env.reset(seed=0, options={"route": ROUTE})
    cam = env.unwrapped.camera
    assert (cam.width, cam.height, cam.fov_deg) == (96, 96, 90.0) and cam.near < cam.far
    obs, _ = env.reset(seed=0, options={"route": ROUTE})
    pts = cam.backproject(obs["depth"])
    assert pts.shape == (96, 96, 3)
    bottom = pts[-1]  # the bottom row sees the floor (0.5 m ahead at least)
    assert np.all(np.abs(bottom[:, 2]) < 0.05)
    assert np.all(obs["depth"] > 0) and np.all(obs["depth"] <= cam.far)
    with pytest.raises(ValueError, match="depth must have shape"):
        cam.backproject(np.zeros((10, 10)))


def test_expert_run_metrics_and_monotone_subgoal():
    from fpg_gym.tasks.imagenav.expert import expert_waypoint

    e = gym.make("fpg/ImageNav-v0", route=ROUTE, render_mode="rgb_array")
    try:
        obs, info = e.reset(seed=0)
        nodes = [info["node_index"]]
        while True:
            obs, r, term, trunc, info = e.step(expert_waypoint(e))
            nodes.append(info["node_index"])
            assert (obs["subgoal_image"] == e.unwrapped.topomap[info["node_index"]]).all()
            if term or trunc:
                break
        assert info["is_success"] and term and info["collisions"] == 0
        assert np.all(np.diff(nodes) >= 0) and nodes[-1] == info["num_nodes"] - 1
        assert 0.8 < info["spl"] <= 1.0
        assert info["distance_to_goal"] <= 0.5
        frame = e.render()
        assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    finally:
        e.close()


def test_user_topomap(env):
    rng = np.random.default_rng(0)
    topo = rng.integers(0, 256, (3, 96, 96, 3), dtype=np.uint8)
    obs, info = env.reset(seed=0, options={"route": ROUTE, "topomap": list(topo)})
    assert info["num_nodes"] == 3 and (obs["goal_image"] == topo[-1]).all()
    assert (obs["subgoal_image"] == topo[1]).all()
    obs, info = env.reset(seed=0, options={"route": ROUTE, "topomap": topo[:1]})
    assert info["num_nodes"] == 1 and (obs["subgoal_image"] == topo[0]).all()


def test_bad_inputs(env):
    with pytest.raises(ValueError, match="unknown route id 'nope'.*indoor-0-0"):
        env.reset(options={"route": "nope"})
    with pytest.raises(ValueError, match="unknown route id"):
        gym.make("fpg/ImageNav-v0", route="open-9-9")
    with pytest.raises(ValueError, match="unknown scene id 'indoor-7'"):
        env.reset(options={"route": Route("x", "indoor-7", (0, 0, 0), (1, 1, 0))})
    with pytest.raises(ValueError, match="unknown scene id 'kitchen'"):
        get_scene("kitchen")
    with pytest.raises(TypeError):
        gym.make("fpg/ImageNav-v0", colour="red")
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"rout": ROUTE})
    bad_maps = {
        "wrong size": [np.zeros((64, 64, 3), np.uint8)],
        "wrong dtype": [np.zeros((96, 96, 3), np.float32)],
        "grey": np.zeros((2, 96, 96), np.uint8),
        "single image": np.zeros((96, 96, 3), np.uint8),
        "empty": [],
        "float array": np.zeros((2, 96, 96, 3), np.float64),
    }
    for name, topo in bad_maps.items():
        with pytest.raises(ValueError, match="topomap"):
            env.reset(options={"route": ROUTE, "topomap": topo})
        assert name
    with pytest.raises(RuntimeError, match="reset"):
        ImageNavEnv().step(np.zeros(2, np.float32))
    env.reset(seed=0, options={"route": ROUTE})
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0], np.float32))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([0.1, np.inf], np.float32))
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        env.step(np.zeros(3, np.float32))
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        env.step(np.zeros((1, 2), np.float32))
    for kwargs in ({"context_size": 0}, {"success_radius": -1.0}, {"max_collisions": 0},
                   {"render_mode": "human"}, {"node_spacing": float("nan")}):
        with pytest.raises(ValueError):
            ImageNavEnv(**kwargs)
