"""``fpg-gym bench env --env pusht``: ours per obs type, and gym-pusht's env beside it when it is importable.

gym-pusht is not a dependency, so the comparison branch runs against a stand-in ``gym_pusht`` package (our own
env under gym-pusht's obs types, which logs what it is asked to do); the real comparison's numbers are in
``docs/results/bench_env_pusht_vs_gym_pusht.json``.
"""

from __future__ import annotations

import json
import statistics
import sys
import types

import numpy as np
import pytest

import fpg_gym.tasks.pusht.env as pusht_env
from fpg_gym.bench.env import GYM_PUSHT_OBS_TYPES, _pusht_actions, bench_pusht_report
from fpg_gym.cli.main import main

OBS = ("state", "keypoints", "pixels")
OURS = pusht_env.PushTEnv  # before the fixtures patch it


@pytest.fixture
def runs(monkeypatch):
    """A log of timed runs, ``(env, obs_type)``, and the actions each env stepped; ours is patched to log too."""
    log: list[tuple[str, str]] = []
    actions: dict[tuple[str, str], list[np.ndarray]] = {}

    def logging_env(who: str, base: type) -> type:
        class Logged(base):
            def reset(self, *, seed=None, options=None):
                if seed is not None:  # step_throughput resets with the seed at the start of every run
                    log.append((who, self.obs_type))
                return super().reset(seed=seed, options=options)

            def step(self, action):
                actions.setdefault((who, self.obs_type), []).append(np.array(action))
                return super().step(action)

        return Logged

    monkeypatch.setattr(pusht_env, "PushTEnv", logging_env("ours", OURS))
    return log, actions, logging_env


@pytest.fixture
def fake_gym_pusht(monkeypatch, runs):
    """An importable ``gym_pusht`` whose ``envs.PushTEnv`` knows gym-pusht 0.1.8's obs types only."""
    _, _, logging_env = runs
    base = logging_env("gym_pusht", OURS)

    class PushTEnv(base):
        def __init__(self, obs_type="state", **kwargs):
            if obs_type not in GYM_PUSHT_OBS_TYPES:
                raise ValueError(f"Unknown obs_type {obs_type}")
            super().__init__(obs_type=obs_type, **kwargs)

    package = types.ModuleType("gym_pusht")
    package.__version__ = "0.0-fake"
    envs = types.ModuleType("gym_pusht.envs")
    envs.PushTEnv = PushTEnv
    package.envs = envs
    monkeypatch.setitem(sys.modules, "gym_pusht", package)
    monkeypatch.setitem(sys.modules, "gym_pusht.envs", envs)
    return PushTEnv


@pytest.fixture
def no_gym_pusht(monkeypatch):
    monkeypatch.setitem(sys.modules, "gym_pusht", None)  # import gym_pusht raises ImportError
    monkeypatch.setitem(sys.modules, "gym_pusht.envs", None)


def test_comparison_interleaves_the_same_actions_and_takes_ratios_per_round(fake_gym_pusht, runs):
    log, actions, _ = runs
    report = bench_pusht_report(steps=6, rounds=2, obs_types=OBS, warmup_steps=2)
    g = report["gym_pusht"]
    assert g["version"] == "0.0-fake" and g["env"].endswith("PushTEnv")
    assert g["obs_types"] == ["state", "pixels"] and g["not_in_gym_pusht"] == ["keypoints"]
    assert set(report["steps_per_second"]) == set(OBS) and set(g["steps_per_second"]) == {"state", "pixels"}

    # one warm-up run per env, then per round ours and gym-pusht's back to back, the order swapped every round
    warm = [("ours", "state"), ("gym_pusht", "state"), ("ours", "keypoints"), ("ours", "pixels"),
            ("gym_pusht", "pixels")]
    round0 = warm
    round1 = [("gym_pusht", "state"), ("ours", "state"), ("ours", "keypoints"), ("gym_pusht", "pixels"),
              ("ours", "pixels")]
    assert log == warm + round0 + round1

    # every env stepped the warm-up actions, then the same timed actions in every round
    expected = np.concatenate([_pusht_actions(2, 1), _pusht_actions(6, 0), _pusht_actions(6, 0)])
    for key, stepped in actions.items():
        np.testing.assert_array_equal(np.stack(stepped), expected, err_msg=str(key))

    # ratios within rounds, medians over rounds
    ours, theirs = report["steps_per_second_per_round"], g["steps_per_second_per_round"]
    assert len(ours) == len(theirs) == len(g["ratio_per_round"]) == 2
    for i, ratio in enumerate(g["ratio_per_round"]):
        assert ratio == {k: ours[i][k] / theirs[i][k] for k in ("state", "pixels")}
    assert g["ratio_ours_to_gym_pusht"]["pixels"] == statistics.median(r["pixels"] for r in g["ratio_per_round"])
    assert report["steps_per_second"]["keypoints"] == statistics.median(r["keypoints"] for r in ours)
    assert set(report["versions"]) >= {"pymunk", "pygame", "opencv", "fpg_gym"}
    assert all(isinstance(report["versions"][k], str) for k in ("pymunk", "pygame", "opencv"))
    json.loads(json.dumps(report, allow_nan=False))


def test_without_gym_pusht_the_report_says_why_and_has_no_comparison(no_gym_pusht, runs):
    log, _, _ = runs
    report = bench_pusht_report(steps=4, rounds=1, obs_types=("state",), warmup_steps=0)
    assert report["gym_pusht"] is None and "gym_pusht is not importable" in report["gym_pusht_reason"]
    assert "ratio" not in json.dumps(report) and log == [("ours", "state")]
    assert report["steps_per_second"]["state"] > 0


def test_comparison_can_be_switched_off_and_needs_a_common_obs_type(fake_gym_pusht):
    off = bench_pusht_report(steps=3, rounds=1, obs_types="state", warmup_steps=0, compare_gym_pusht=False)
    assert off["gym_pusht"] is None and "switched off" in off["gym_pusht_reason"]
    only_ours = bench_pusht_report(steps=3, rounds=1, obs_types=("keypoints",), warmup_steps=0)
    assert only_ours["gym_pusht"] is None and "no obs type in common" in only_ours["gym_pusht_reason"]


@pytest.mark.parametrize("kwargs", [{"steps": 0}, {"rounds": 0}, {"obs_types": ("rgb",)}, {"obs_types": ()},
                                    {"warmup_steps": -1}, {"episode_steps": 0}])
def test_bad_arguments(kwargs):
    with pytest.raises(ValueError):
        bench_pusht_report(**{"steps": 2, "rounds": 1, "warmup_steps": 0, **kwargs})


def test_cli_writes_the_report(no_gym_pusht, tmp_path, capsys):
    out = tmp_path / "bench_env_pusht.json"
    assert main(["bench", "env", "--env", "pusht", "--steps", "3", "--rounds", "1", "--json", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)  # stdout is the JSON alone (no pygame banner)
    written = json.loads(out.read_text())
    assert printed == written and written["env"] == "fpg/PushT-v0" and written["steps"] == 3
    assert written["rounds"] == 1 and set(written["steps_per_second"]) == set(pusht_env.OBS_TYPES)
    assert written["gym_pusht"] is None


def test_real_gym_pusht_when_installed():
    """The real package (gym-pusht 0.1.8 and pymunk 6 in a scratch venv), a few steps."""
    pytest.importorskip("gym_pusht", reason="gym_pusht is not installed")
    report = bench_pusht_report(steps=3, rounds=1, obs_types=("state", "keypoints"), warmup_steps=0)
    g = report["gym_pusht"]
    assert g["obs_types"] == ["state"] and g["not_in_gym_pusht"] == ["keypoints"] and g["version"]
    assert g["ratio_ours_to_gym_pusht"]["state"] > 0
