"""Native checkpoints: round trip and clear errors for unreadable or mismatched files."""

from __future__ import annotations

import json
import os
import stat

import pytest
import torch

from fpg_gym.policies import load_policy


def test_round_trip(tmp_path, policy_factory):
    policy = policy_factory(dtype=torch.float32)
    policy.save(tmp_path / "ck")
    loaded = load_policy(tmp_path / "ck")
    x, t = torch.randn(2, 8, 2), torch.tensor([3, 50])
    cond = policy.encode({"obs": torch.randn(2, 2, 3)})
    assert torch.equal(policy.predict_eps(x, t, cond), loaded.predict_eps(x, t, cond))
    assert loaded.scheduler_config == policy.scheduler_config


def test_bad_checkpoints(tmp_path, policy_factory):
    with pytest.raises(ValueError, match="does not exist"):
        load_policy(tmp_path / "nope")
    with pytest.raises(ValueError, match="unknown builtin"):
        load_policy("builtin:does-not-exist")
    path = tmp_path / "ck"
    policy_factory(dtype=torch.float32).save(path)
    meta = json.loads((path / "config.json").read_text())

    (path / "config.json").write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_policy(path)
    (path / "config.json").write_text(json.dumps({**meta, "format": "something-else"}))
    with pytest.raises(ValueError, match="expected format"):
        load_policy(path)
    (path / "config.json").write_text(json.dumps({**meta, "version": 99}))
    with pytest.raises(ValueError, match="version"):
        load_policy(path)
    (path / "config.json").write_text(json.dumps({**meta, "kind": "transformer"}))
    with pytest.raises(ValueError, match="unknown policy kind"):
        load_policy(path)
    (path / "config.json").write_text(json.dumps({**meta, "policy": {**meta["policy"], "horizon_": 3}}))
    with pytest.raises(ValueError, match="unknown keys"):
        load_policy(path)
    (path / "config.json").write_text(json.dumps({**meta, "policy": {**meta["policy"], "obs_dim": 5}}))
    with pytest.raises(ValueError, match="shape"):
        load_policy(path)
    (path / "config.json").write_text(json.dumps(meta))
    (path / "model.safetensors").write_bytes(b"\x00" * 16)
    with pytest.raises(ValueError, match="safetensors"):
        load_policy(path)


@pytest.mark.skipif(os.name != "posix", reason="POSIX file modes")
@pytest.mark.parametrize("umask", [None, 0o002, 0o027])
def test_saved_files_are_as_readable_as_any_new_file(tmp_path, policy_factory, umask):
    """model.safetensors gets the mode of a plain file written next to it (0666 minus the umask), not 0600."""
    old = os.umask(umask) if umask is not None else None
    try:
        path = policy_factory(dtype=torch.float32).save(tmp_path / "ck")
        (path / "plain.txt").write_text("x")
    finally:
        if old is not None:
            os.umask(old)

    def mode(name: str) -> int:
        return stat.S_IMODE(os.stat(path / name).st_mode)

    assert mode("model.safetensors") == mode("plain.txt"), oct(mode("model.safetensors"))
    assert mode("config.json") == mode("plain.txt")
    assert sorted(p.name for p in path.iterdir()) == ["config.json", "model.safetensors", "plain.txt"]  # no temp left
    load_policy(path)


def test_checkpoint_sha256_names_the_weights_load_policy_reads(tmp_path):
    import hashlib

    from fpg_gym.policies import checkpoint_sha256
    from fpg_gym.policies.loading import builtin_path

    weights = builtin_path("maze2d") / "model.safetensors"
    assert checkpoint_sha256("builtin:maze2d") == hashlib.sha256(weights.read_bytes()).hexdigest()
    ckpt = tmp_path / "x.ckpt"
    ckpt.write_bytes(b"abc")
    assert checkpoint_sha256(ckpt) == hashlib.sha256(b"abc").hexdigest()
    assert checkpoint_sha256(tmp_path / "nothing") is None and checkpoint_sha256("tiny") is None
