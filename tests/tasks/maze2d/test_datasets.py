"""Tests for fpg_gym.tasks.maze2d.data (Maze2D expert data on disk)."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from fpg_gym.core.geometry import inflate, line_of_sight
from fpg_gym.tasks.maze2d.data import (
    EVAL_SEED_START,
    FORMAT_NAME,
    FORMAT_VERSION,
    TRAIN_SEED_START,
    collect_maze2d,
    load_maze2d_dataset,
)
from fpg_gym.tasks.maze2d.maps import generate_map
from fpg_gym.tasks.maze2d.settings import RETIRED_TEST_SEEDS, VALIDATION_SEED_END, VALIDATION_SEED_START


def test_seed_conventions():
    """The ranges of docs/seeds.md: training < validation < retired test range < test, disjoint."""
    assert TRAIN_SEED_START == 0
    assert VALIDATION_SEED_START == 900_000 and VALIDATION_SEED_END == 1_000_000
    assert RETIRED_TEST_SEEDS == (1_000_000, 2_000_000)
    assert EVAL_SEED_START == 2_000_000 == RETIRED_TEST_SEEDS[1]


def test_round_trip(tmp_path):
    out = collect_maze2d(tmp_path / "ds", episodes=6, seed_start=10, horizon=16, progress=False)
    assert (out / "maze2d.npz").is_file() and (out / "meta.json").is_file()
    meta = json.loads((out / "meta.json").read_text())
    assert meta["format"] == FORMAT_NAME == "fpg-gym-maze2d" and meta["version"] == FORMAT_VERSION
    assert (meta["seed_start"], meta["seed_end"], meta["horizon"], meta["size"]) == (10, 16, 16, 64)
    assert meta["creation_args"]["episodes"] == 6 and meta["map_style"] == "mixed"

    ds = load_maze2d_dataset(out)
    assert len(ds) == 6 and ds.horizon == 16 and ds.size == 64
    assert ds.maps.dtype == np.uint8 and ds.maps.shape == (6, 64, 64)
    assert ds.trajectories.dtype == np.float32 and ds.trajectories.shape == (6, 16, 2)
    assert ds.starts.shape == ds.goals.shape == (6, 2)
    np.testing.assert_array_equal(ds.map_seeds, np.arange(10, 16))
    np.testing.assert_array_equal(ds.trajectories[:, 0], ds.starts)
    np.testing.assert_array_equal(ds.trajectories[:, -1], ds.goals)
    for i, seed in enumerate(ds.map_seeds):
        occ = generate_map(int(seed), 64, "mixed")
        np.testing.assert_array_equal(ds.maps[i], occ.astype(np.uint8))
        free = ~inflate(occ, meta["inflation"] * 32)
        traj = ds.trajectories[i]
        assert all(line_of_sight(free, p, q) for p, q in zip(traj[:-1], traj[1:], strict=True))
    # Loading from the npz path works too, and collection is deterministic.
    again = collect_maze2d(tmp_path / "ds2", episodes=6, seed_start=10, horizon=16, progress=False)
    ds2 = load_maze2d_dataset(again / "maze2d.npz")
    for key in ("maps", "starts", "goals", "trajectories", "map_seeds"):
        np.testing.assert_array_equal(getattr(ds, key), getattr(ds2, key))


def test_collection_speed(tmp_path):
    t0 = time.perf_counter()
    collect_maze2d(tmp_path, episodes=10, progress=False)
    assert time.perf_counter() - t0 < 1.0


def _edit_meta(path, **changes):
    meta = json.loads((path / "meta.json").read_text())
    meta.update(changes)
    (path / "meta.json").write_text(json.dumps(meta))


def test_mismatch_errors(tmp_path):
    out = collect_maze2d(tmp_path, episodes=3, horizon=8, progress=False)
    _edit_meta(out, version=2)
    with pytest.raises(ValueError, match="version 2"):
        load_maze2d_dataset(out)
    _edit_meta(out, version=1, format="something-else")
    with pytest.raises(ValueError, match="expected format 'fpg-gym-maze2d'"):
        load_maze2d_dataset(out)
    _edit_meta(out, format=FORMAT_NAME, horizon=32)
    with pytest.raises(ValueError, match="trajectories"):
        load_maze2d_dataset(out)
    _edit_meta(out, horizon=8)
    load_maze2d_dataset(out)  # restored

    with np.load(out / "maze2d.npz") as npz:
        arrays = {k: npz[k] for k in npz.files}
    np.savez(out / "maze2d.npz", **{**arrays, "starts": arrays["starts"].astype(np.float64)})
    with pytest.raises(ValueError, match="'starts' has dtype float64"):
        load_maze2d_dataset(out)
    del arrays["goals"]
    np.savez(out / "maze2d.npz", **arrays)
    with pytest.raises(ValueError, match="missing arrays"):
        load_maze2d_dataset(out)
    with pytest.raises(FileNotFoundError):
        load_maze2d_dataset(tmp_path / "nowhere")


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="episodes"):
        collect_maze2d(tmp_path, episodes=0, progress=False)
    with pytest.raises(ValueError, match="map_style"):
        collect_maze2d(tmp_path, episodes=1, map_style="caves", progress=False)
    with pytest.raises(ValueError, match="horizon"):
        collect_maze2d(tmp_path, episodes=1, horizon=1, progress=False)
