"""``eval pusht`` on any checkpoint: the observation mapping (``obs_mapping.py``) and a few real env steps per kind.

Each committed tiny fixture runs through :func:`run_pusht_eval` (1 episode of 3 steps, unguided, 1 candidate, 2
reverse steps): native ``builtin:pusht``, LeRobot 0.6.1 state and image folders shaped like PushT
(``lerobot06_pusht_*``), and Diffusion Policy low-dim, image and hybrid ``.ckpt`` files.
"""

from __future__ import annotations

import lzma
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest

from fpg_gym.tasks.pusht.obs_mapping import PUSHT_OBS_TYPES, PushTObsMapping, pusht_obs_mapping
from fpg_gym.tasks.pusht.protocol import PushTEvalSettings, run_pusht_eval

DATA = Path(__file__).resolve().parents[2] / "data"


def unpack(name: str, dst: Path) -> Path:
    """A fixture of ``tests/data`` as its library wrote it (``.xz`` weights decompressed) under ``dst``."""
    src = DATA / name
    if src.is_dir():
        out = dst / name
        shutil.copytree(src, out)
        packed = out / "model.safetensors.xz"
        if packed.exists():
            (out / "model.safetensors").write_bytes(lzma.decompress(packed.read_bytes()))
            packed.unlink()
        return out
    if name.endswith(".xz"):
        out = dst / name[:-3]
        out.write_bytes(lzma.decompress(src.read_bytes()))
        return out
    return src


@pytest.fixture(scope="module")
def fixtures(tmp_path_factory) -> dict[str, str]:
    dst = tmp_path_factory.mktemp("pusht_ckpts")
    names = {"lerobot_state": "lerobot06_pusht_state", "lerobot_image": "lerobot06_pusht_image",
             "lerobot_two_cameras": "lerobot_image", "dp_lowdim": "dp_lowdim_tiny.ckpt",
             "dp_image": "dp_image_tiny.ckpt.xz", "dp_hybrid": "dp_hybrid_tiny.ckpt.xz"}
    return {"native": "builtin:pusht", **{key: str(unpack(name, dst)) for key, name in names.items()}}


# ------------------------------------------------------------------------------------------ the mapping, pure


def test_obs_types_are_the_envs():
    from fpg_gym.tasks.pusht.env import OBS_TYPES

    assert OBS_TYPES == PUSHT_OBS_TYPES


@pytest.mark.parametrize("keys, shapes, obs_type, mapping", [
    (("keypoints",), {"keypoints": (20,)}, "keypoints", {"keypoints": "observation"}),  # native builtin:pusht
    (("obs",), {"obs": (20,)}, "keypoints", {"obs": "observation"}),  # DP low-dim (PushTKeypointsEnv)
    (("obs",), {"obs": (5,)}, "state", {"obs": "observation"}),
    (("observation.state", "observation.environment_state"), {"observation.state": (2,),
                                                              "observation.environment_state": (16,)},
     "environment_state_agent_pos", {"observation.state": "agent_pos",
                                     "observation.environment_state": "environment_state"}),
    (("observation.image", "observation.state"), {"observation.image": (3, 96, 96), "observation.state": (2,)},
     "pixels_agent_pos", {"observation.image": "pixels (uint8 HWC -> float32 CHW / 255)",
                          "observation.state": "agent_pos"}),
    (("image", "agent_pos"), {"image": (3, 96, 96), "agent_pos": (2,)}, "pixels_agent_pos",
     {"image": "pixels (uint8 HWC -> float32 CHW / 255)", "agent_pos": "agent_pos"}),
    (("image",), {"image": (3, 96, 96)}, "pixels", {"image": "observation (uint8 HWC -> float32 CHW / 255)"}),
    (("agent_pos",), {"agent_pos": (2,)}, "environment_state_agent_pos", {"agent_pos": "agent_pos"}),
])
def test_auto_obs_type(keys, shapes, obs_type, mapping):
    m = pusht_obs_mapping(keys, shapes)
    assert m.obs_type == obs_type and m.describe()["obs_mapping"] == mapping
    assert m.env_kwargs["obs_type"] == obs_type


def test_images_follow_the_policys_size_and_are_converted_once():
    m = pusht_obs_mapping(("observation.image", "observation.state"),
                          {"observation.image": (3, 84, 72), "observation.state": (2,)})
    assert m.env_kwargs == {"obs_type": "pixels_agent_pos", "observation_height": 84, "observation_width": 72}
    pixels = np.random.default_rng(0).integers(0, 256, (84, 72, 3), dtype=np.uint8)
    out = m({"pixels": pixels, "agent_pos": np.array([1.0, 2.0])})
    assert out["observation.image"].dtype == np.float32 and out["observation.image"].shape == (3, 84, 72)
    np.testing.assert_array_equal(out["observation.image"], np.moveaxis(pixels, -1, 0).astype(np.float32) / 255)
    np.testing.assert_array_equal(out["observation.state"], [1.0, 2.0])  # low-dim values untouched
    batched = m({"pixels": np.stack([pixels, pixels]), "agent_pos": np.zeros((2, 2))})
    assert batched["observation.image"].shape == (2, 3, 84, 72)
    assert pickle.loads(pickle.dumps(m)) == m  # travels to worker processes with the agent


def test_env_and_mapping_agree_on_shapes():
    import gymnasium as gym

    import fpg_gym  # noqa: F401

    m = pusht_obs_mapping(("image", "agent_pos"), {"image": (3, 64, 80), "agent_pos": (2,)})
    env = gym.make("fpg/PushT-v0", **m.env_kwargs)
    obs, _ = env.reset(seed=0)
    out = m(obs)
    assert out["image"].shape == (3, 64, 80) and out["agent_pos"].shape == (2,)
    env.close()


def test_no_fit_is_one_line_naming_the_key_and_shapes():
    with pytest.raises(ValueError) as err:
        pusht_obs_mapping(("observation.state", "observation.environment_state"),
                          {"observation.state": (4,), "observation.environment_state": (6,)})
    text = str(err.value)
    assert "\n" not in text and text.startswith("no fpg/PushT-v0 obs_type fits")
    assert "'observation.state' expects shape (4,), agent_pos gives (2,)" in text
    assert all(t in text for t in PUSHT_OBS_TYPES)
    with pytest.raises(ValueError, match=r"nothing feeds 'observation.images.front'"):
        pusht_obs_mapping(("observation.state", "observation.images.front"),
                          {"observation.state": (2,), "observation.images.front": (3, 96, 96)})
    with pytest.raises(ValueError, match=r"obs_type 'pixels' does not fit .* no low-dim array for 'obs'"):
        pusht_obs_mapping(("obs",), {"obs": (20,)}, "pixels")
    with pytest.raises(ValueError, match=r"'obs' expects shape \(20,\), state gives \(5,\)"):
        pusht_obs_mapping(("obs",), {"obs": (20,)}, "state")
    with pytest.raises(ValueError, match="obs_type must be one of"):
        pusht_obs_mapping(("obs",), {"obs": (20,)}, "rgb")
    with pytest.raises(ValueError, match="obs_type must be one of"):
        PushTEvalSettings(obs_type="rgb")


def test_a_forced_obs_type_may_leave_parts_unused():
    m = pusht_obs_mapping(("agent_pos",), {"agent_pos": (2,)}, "pixels_agent_pos")
    assert m.unused == ("pixels",) and m.describe()["obs_unused"] == ["pixels"]


# ------------------------------------------------------------------------------------- a few real env steps


def _settings(checkpoint: str, **kw) -> PushTEvalSettings:
    return PushTEvalSettings(checkpoint=checkpoint, episodes=1, methods=("none",), num_candidates=1,
                             num_inference_steps=2, max_episode_steps=3, num_envs=1, **kw)


@pytest.mark.parametrize("kind, obs_type, keys", [
    ("native", "keypoints", ["keypoints"]),
    ("lerobot_state", "environment_state_agent_pos", ["observation.state", "observation.environment_state"]),
    ("lerobot_image", "pixels_agent_pos", ["observation.state", "observation.image"]),
    ("dp_lowdim", "keypoints", ["obs"]),
    ("dp_image", "pixels_agent_pos", ["image", "agent_pos"]),
    ("dp_hybrid", "pixels_agent_pos", ["image", "agent_pos"]),
])
def test_eval_pusht_runs_every_kind_of_checkpoint(fixtures, kind, obs_type, keys):
    table = run_pusht_eval(_settings(fixtures[kind]), progress=False)
    protocol = table["protocol"]
    assert protocol["obs_type"] == obs_type and list(protocol["obs_mapping"]) == keys
    assert ("observation_size" in protocol) == obs_type.startswith("pixels")
    row = table["methods"]["none"]
    assert row["n"] == 1 and row["mean_episode_steps"] == 3 and 0.0 <= row["mean_score"] <= 1.0


def test_eval_pusht_refuses_a_policy_no_obs_type_fits(fixtures, monkeypatch):
    import gymnasium as gym

    def no_env(*args, **kwargs):
        raise AssertionError("an env was made before the mapping was checked")

    monkeypatch.setattr(gym, "make_vec", no_env)
    with pytest.raises(ValueError, match=r"no fpg/PushT-v0 obs_type fits .*'observation.images.wrist': \(3, 95, 73\)"
                                          r".*'observation.state' expects shape \(3,\), agent_pos gives \(2,\)"):
        run_pusht_eval(_settings(fixtures["lerobot_two_cameras"]), progress=False)
    with pytest.raises(ValueError, match=r"obs_type 'keypoints' does not fit"):
        run_pusht_eval(_settings(fixtures["lerobot_image"], obs_type="keypoints"), progress=False)


def test_image_policy_on_worker_processes(fixtures):
    """The mapping travels with the agent: two worker processes, two envs, two episodes."""
    settings = PushTEvalSettings(checkpoint=fixtures["dp_image"], episodes=2, methods=("none",), num_candidates=1,
                                 num_inference_steps=2, max_episode_steps=2, num_envs=2, backend="processes",
                                 workers=2)
    table = run_pusht_eval(settings, progress=False)
    assert table["methods"]["none"]["n"] == 2 and table["protocol"]["obs_type"] == "pixels_agent_pos"


def test_mapping_type_is_what_the_agent_gets(fixtures):
    from fpg_gym.policies import load_policy
    from fpg_gym.tasks.pusht.protocol import pusht_agent

    agent = pusht_agent(_settings(fixtures["dp_lowdim"]), "none", load_policy(fixtures["dp_lowdim"]))
    assert isinstance(agent.obs_adapter, PushTObsMapping) and agent.obs_adapter.obs_type == "keypoints"
