"""The command line's collect / train / eval paths for PushT, end to end on tiny settings."""

from __future__ import annotations

import json

import pytest
import torch

from fpg_gym.cli.main import main
from fpg_gym.policies.training import TrainConfig, train_policy


def test_collect_train_pusht_cli(tmp_path, capsys):
    store = tmp_path / "pusht.zarr"
    assert main(["collect", "pusht", "--episodes", "1", "--out", str(store), "--seed-start", "0"]) == 0
    assert (store / "meta" / "episode_ends").exists()
    capsys.readouterr()
    run = tmp_path / "run"
    assert main(["train", "pusht", "--data", str(store), "--out", str(run), "--steps", "3", "--batch-size", "4"]) == 0
    assert (run / "config.json").is_file() and (run / "model.safetensors").is_file()
    assert main(["eval", "pusht", "--policy", str(run), "--episodes", "2", "--num-envs", "2", "--steps", "2",
                 "--methods", "none", "--json", str(tmp_path / "t.json")]) == 0
    table = json.loads((tmp_path / "t.json").read_text())
    assert table["n_episodes"] == 2 and set(table["methods"]) == {"none"}
    assert (tmp_path / "t_bars.png").is_file() and table["figure"] == str(tmp_path / "t_bars.png")


def test_cli_reports_bad_input(capsys):
    assert main(["eval", "pusht", "--policy", "builtin:nope", "--episodes", "1"]) == 2
    assert "unknown builtin checkpoint" in capsys.readouterr().err


def _lerobot_pusht_image(tmp_path):
    import lzma
    import shutil
    from pathlib import Path

    folder = tmp_path / "lerobot06_pusht_image"
    shutil.copytree(Path(__file__).resolve().parents[1] / "data" / folder.name, folder)
    packed = folder / "model.safetensors.xz"
    (folder / "model.safetensors").write_bytes(lzma.decompress(packed.read_bytes()))
    packed.unlink()
    return folder


def test_eval_pusht_any_checkpoint_cli(tmp_path, capsys):
    """A LeRobot image folder: the obs type follows from the checkpoint, and is recorded."""
    folder = _lerobot_pusht_image(tmp_path)
    argv = ["eval", "pusht", "--policy", str(folder), "--episodes", "1", "--num-envs", "1", "--steps", "2",
            "--num-candidates", "1", "--methods", "none", "--max-episode-steps", "3"]
    assert main([*argv, "--json", str(tmp_path / "t.json")]) == 0
    protocol = json.loads((tmp_path / "t.json").read_text())["protocol"]
    assert protocol["obs_type"] == "pixels_agent_pos" and protocol["max_episode_steps"] == 3
    assert protocol["obs_mapping"] == {"observation.state": "agent_pos",
                                       "observation.image": "pixels (uint8 HWC -> float32 CHW / 255)"}
    capsys.readouterr()
    assert main([*argv, "--obs-type", "keypoints"]) == 2  # a fit that is not there: one line, exit status 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("fpg-gym eval: error: obs_type 'keypoints' does not fit")
    with pytest.raises(SystemExit) as exit_info:  # an unknown obs type: argparse, before anything is loaded
        main([*argv, "--obs-type", "rgb"])
    assert exit_info.value.code == 2 and "invalid choice: 'rgb'" in capsys.readouterr().err


def test_train_refuses_to_overwrite_a_checkpoint(tmp_path, capsys):
    store = tmp_path / "d.zarr"
    assert main(["collect", "pusht", "--episodes", "1", "--out", str(store), "--seed-start", "0"]) == 0
    run = tmp_path / "run"
    argv = ["train", "pusht", "--data", str(store), "--out", str(run), "--batch-size", "4"]
    assert main([*argv, "--steps", "2"]) == 0
    weights = (run / "model.safetensors").read_bytes()
    capsys.readouterr()
    assert main([*argv, "--steps", "3"]) == 2  # neither --resume nor --force
    err = capsys.readouterr().err
    assert "already holds a checkpoint" in err and "--resume" in err and len(err.strip().splitlines()) == 1
    assert (run / "model.safetensors").read_bytes() == weights
    assert main([*argv, "--steps", "3", "--resume", "--force"]) == 2
    assert main([*argv, "--steps", "3", "--resume"]) == 0
    assert json.loads((run / "train_summary.json").read_text())["step"] == 3
    assert main([*argv, "--steps", "2", "--force"]) == 0
    assert json.loads((run / "train_summary.json").read_text())["step"] == 2


def test_interrupted_training_saves_a_resumable_checkpoint(tmp_path, policy_factory):
    policy = policy_factory(dtype=torch.float32)
    calls = {"n": 0}

    def batch_fn(generator):
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt  # Ctrl-C during step 4: three steps are done
        obs = {"obs": torch.randn(2, policy.n_obs_steps, policy.config.obs_dim, generator=generator)}
        return obs, torch.randn(2, policy.horizon, policy.action_dim, generator=generator)

    cfg = TrainConfig(steps=10, batch_size=2, save_every=100, log_every=100, warmup_steps=0)
    with pytest.raises(KeyboardInterrupt):
        train_policy(policy, batch_fn, tmp_path / "run", cfg, progress=False)
    state = torch.load(tmp_path / "run" / "trainer_state.pt", weights_only=True)
    assert state["step"] == 3 and len(state["history"]) == 1
    assert json.loads((tmp_path / "run" / "train_summary.json").read_text())["step"] == 3


def test_ctrl_c_and_user_errors_are_one_line(tmp_path, capsys, monkeypatch):
    import fpg_gym.tasks.maze2d.protocol as protocol

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(protocol, "run_demo", interrupted)
    assert main(["demo", "--out", str(tmp_path / "demo")]) == 130
    assert capsys.readouterr().err.strip() == "fpg-gym demo: interrupted"
    for argv, needle in ((["eval", "maze2d", "--num-envs", "0"], "--num-envs: expected an integer >= 1"),
                         (["train", "maze2d", "--data", str(tmp_path / "nope"), "--out", str(tmp_path / "r")],
                          "does not exist"),
                         (["bench", "latency", "--repeats", "0"], "--repeats"),
                         (["demo", "--out", "/proc/forbidden/x"], "cannot create")):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        err = capsys.readouterr().err.strip()
        assert exc.value.code == 2 and needle in err and len(err.splitlines()) == 1, (argv, err)


def test_demo_time_is_one_number_in_readme_and_help():
    """The README's set-up line and ``fpg-gym demo --help`` state the same measured time."""
    import re
    from pathlib import Path

    from fpg_gym.cli.main import build_parser

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    stated = re.search(r"fpg-gym demo +# .*\((about [0-9.]+ min on 2 cores)\)", readme).group(1)
    demo_help = next(a.help for a in build_parser()._subparsers._group_actions[0]._choices_actions if a.dest == "demo")
    assert stated in demo_help, (stated, demo_help)
